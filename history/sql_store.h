// The queries of the history (history/schema.h) over any SQL engine: a
// backend only runs one statement with bound parameters and hands back rows.
#pragma once
#include <functional>
#include <map>
#include <string>
#include <vector>

#include "schema.h"
#include "store.h"

namespace circdiag::history {

struct SqlValue {
  enum class Kind { text, real, integer } kind = Kind::text;
  std::string text;
  double real = 0;
  long long integer = 0;
  static SqlValue of(const std::string& s) { return {Kind::text, s, 0, 0}; }
  static SqlValue of(double d) { return {Kind::real, {}, d, 0}; }
  static SqlValue of_int(long long i) { return {Kind::integer, {}, 0, i}; }
};

class SqlRow {
 public:
  virtual ~SqlRow() = default;
  virtual std::string text(int column) const = 0;
  virtual double real(int column) const = 0;
  virtual long long integer(int column) const = 0;
};

using RowHandler = std::function<void(const SqlRow&)>;

class SqlStore : public Store {
 public:
  bool insert(const std::vector<ResultRecord>& records, std::size_t& added, std::string& error) override;
  bool list(const ListFilter& filter, std::vector<ResultRecord>& out, std::string& error) override;
  bool series(const std::string& machine, const std::string& effect, std::string& param,
              std::vector<SeriesValue>& out, std::string& error) override;
  bool refresh_summaries(std::size_t& refitted, std::string& error) override;
  bool summaries(std::vector<ResultRecord>& machines, std::vector<SeriesSummary>& series,
                 std::string& error) override;
  bool json_of(const std::string& id, std::string& json, std::string& error) override;

  // Creates the tables and indexes when missing; refuses a newer schema.
  bool create_schema(std::string& error);

 protected:
  // Runs one statement (`?` placeholders) with `params`; `row` for each row.
  // `changed` (may be null): rows inserted or changed.
  virtual bool exec(const char* sql, const std::vector<SqlValue>& params, const RowHandler& row,
                    long long* changed, std::string& error) = 0;
  bool exec(const char* sql, std::string& error) { return exec(sql, {}, nullptr, nullptr, error); }

 private:
  // `rows` rows of `statement` (the backends cache a statement by its text's
  // address: each text made once).
  const char* rows_text(const sql::RowsStatement& statement, std::size_t rows);
  // Runs `statement` over `values` (whole rows) in pieces of kRowsPerStatement rows.
  bool exec_rows(const sql::RowsStatement& statement, std::size_t columns, const std::vector<SqlValue>& values,
                 const RowHandler& row, std::string& error);
  // In insert's transaction, after the new results' rows: links the series'
  // tests to their single results, both ways (a series after its tests, or
  // before them), marks the tests' values the joint ones supersede, and
  // recounts the trends' summaries those changed.
  bool link_series(const std::vector<const ResultRecord*>& fresh, std::string& error);
  std::map<std::pair<const char*, std::size_t>, std::string> rows_texts_;
};

}  // namespace circdiag::history
