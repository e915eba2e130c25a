// The fleet history's database: one interface, the same schema and the same
// SQL for every backend (history/schema.h). `sqlite:///path` (the default,
// nothing to set up) and `postgresql://...` (a plant's server). Every value
// reaches the SQL through bound parameters, never through the text.
#pragma once
#include <memory>
#include <string>
#include <vector>

#include "record.h"
#include "trend.h"

namespace circdiag::history {

struct ListFilter {
  std::string machine;       // "" = every machine
  double since_s = -1e300;   // Unix seconds
  std::size_t limit = 0;     // 0 = all
};

struct SeriesValue {
  std::string machine, effect, param;
  double time_s = 0, value = 0;
};

// A machine's effect (its first parameter) as the fleet reads it: point
// count, latest value, and the robust line fitted over fit_points of them
// (its last point at fit_last_s; crossing left for the caller's limit).
struct SeriesSummary {
  std::string machine, effect;
  long long points = 0, fit_points = 0;
  double last_time_s = 0, last_value = 0, fit_last_s = 0;
  Trend fit;
};

class Store {
 public:
  virtual ~Store() = default;
  // Stores the records in one transaction; a record whose id is already
  // there is left as it is. `added` counts the new ones.
  virtual bool insert(const std::vector<ResultRecord>& records, std::size_t& added, std::string& error) = 0;
  // The results (without json and values), oldest first.
  virtual bool list(const ListFilter& filter, std::vector<ResultRecord>& out, std::string& error) = 0;
  // One effect parameter of one machine over time, oldest first. param ""
  // is the effect's first parameter; `param` then names it.
  virtual bool series(const std::string& machine, const std::string& effect, std::string& param,
                      std::vector<SeriesValue>& out, std::string& error) = 0;
  // Refits the series that got points since their last fit (after an
  // ingest; the fleet query does it for what is left). `refitted` counts them.
  virtual bool refresh_summaries(std::size_t& refitted, std::string& error) = 0;
  // The latest result of every machine (without json and values) and every
  // series' summary, both ordered by machine: one row each, no result read.
  virtual bool summaries(std::vector<ResultRecord>& machines, std::vector<SeriesSummary>& series,
                         std::string& error) = 0;
  // The id's JSON, "" when absent.
  virtual bool json_of(const std::string& id, std::string& json, std::string& error) = 0;
};

// Opens (and creates the schema of) `url`: "sqlite:///abs/path",
// "sqlite://rel/path", a plain path (SQLite), or "postgresql://..." /
// "postgres://..." (libpq's URI; the password from PGPASSWORD or
// ~/.pgpass, never the command line). must_exist: a missing SQLite file
// is an error (the query verbs), not a new database. Null with one line.
std::unique_ptr<Store> open_store(const std::string& url, bool must_exist, std::string& error);

std::unique_ptr<Store> open_sqlite(const std::string& path, bool must_exist, std::string& error);
std::unique_ptr<Store> open_postgresql(const std::string& conninfo, std::string& error);

}  // namespace circdiag::history
