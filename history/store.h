// The fleet history's database: one interface, the same schema and the same
// SQL for every backend (history/schema.h). `sqlite:///path` (the default,
// nothing to set up) and `postgresql://...` (a plant's server). Every value
// reaches the SQL through bound parameters, never through the text.
#pragma once
#include <memory>
#include <string>
#include <vector>

#include "record.h"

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
  // The latest result of every machine (without json and values).
  virtual bool latest_per_machine(std::vector<ResultRecord>& out, std::string& error) = 0;
  // The first parameter of each of `effects` for every machine, ordered by
  // effect, machine, time (param left empty).
  virtual bool first_params(const std::vector<std::string>& effects, std::vector<SeriesValue>& out,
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
