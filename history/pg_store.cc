// The history in PostgreSQL through libpq: the same schema and statements
// as SQLite (history/schema.h), `?` numbered $1, $2, ..., each statement
// prepared once per connection (PQprepare) and every value bound with its
// type (PQexecPrepared), never written into the SQL. The
// password comes from PGPASSWORD, PGPASSFILE or ~/.pgpass (libpq's own
// rules); a URL that carries one is refused: a command line is visible to
// every user of the machine (ps).
#include <libpq-fe.h>

#include <cstdio>
#include <cstdlib>
#include <map>

#include "sql_store.h"

namespace circdiag::history {

namespace {

constexpr unsigned kText = 25, kFloat8 = 701, kInt8 = 20;  // pg_type OIDs

std::string numbered(const char* sql) {
  std::string out;
  int n = 0;
  bool quoted = false;
  for (const char* p = sql; *p; ++p) {
    if (*p == '\'') quoted = !quoted;
    if (*p == '?' && !quoted)
      out += "$" + std::to_string(++n);
    else
      out += *p;
  }
  return out;
}

class PgRow : public SqlRow {
 public:
  PgRow(PGresult* r, int row) : r_(r), row_(row) {}
  std::string text(int c) const override {
    return std::string(PQgetvalue(r_, row_, c), static_cast<std::size_t>(PQgetlength(r_, row_, c)));
  }
  double real(int c) const override { return std::strtod(PQgetvalue(r_, row_, c), nullptr); }
  long long integer(int c) const override { return std::strtoll(PQgetvalue(r_, row_, c), nullptr, 10); }

 private:
  PGresult* r_;
  int row_;
};

class PgStore : public SqlStore {
 public:
  explicit PgStore(PGconn* c) : conn_(c) {}
  ~PgStore() override { PQfinish(conn_); }

 protected:
  bool exec(const char* sql, const std::vector<SqlValue>& params, const RowHandler& row, long long* changed,
            std::string& error) override {
    std::string& text = statements_[sql];
    if (text.empty()) text = numbered(sql);
    std::vector<std::string> values(params.size());
    std::vector<const char*> pointers(params.size());
    std::vector<unsigned> types(params.size());
    for (std::size_t i = 0; i < params.size(); ++i) {
      const SqlValue& v = params[i];
      char buf[40];
      if (v.kind == SqlValue::Kind::text) {
        values[i] = v.text;
        types[i] = kText;
      } else if (v.kind == SqlValue::Kind::real) {
        std::snprintf(buf, sizeof buf, "%.17g", v.real);
        values[i] = buf;
        types[i] = kFloat8;
      } else {
        values[i] = std::to_string(v.integer);
        types[i] = kInt8;
      }
      pointers[i] = values[i].c_str();
    }
    // Each statement parsed and planned once per connection (its name: its number).
    auto prepared = names_.find(sql);
    if (prepared == names_.end()) {
      const std::string name = "circdiag_" + std::to_string(names_.size());
      PGresult* p = PQprepare(conn_, name.c_str(), text.c_str(), static_cast<int>(params.size()), types.data());
      const bool ok = PQresultStatus(p) == PGRES_COMMAND_OK;
      if (!ok) error = std::string("PostgreSQL: ") + first_line(PQresultErrorMessage(p));
      PQclear(p);
      if (!ok) return false;
      prepared = names_.emplace(sql, name).first;
    }
    PGresult* r = PQexecPrepared(conn_, prepared->second.c_str(), static_cast<int>(params.size()), pointers.data(),
                                 nullptr, nullptr, 0);
    const ExecStatusType status = PQresultStatus(r);
    if (status != PGRES_COMMAND_OK && status != PGRES_TUPLES_OK) {
      error = std::string("PostgreSQL: ") + first_line(PQresultErrorMessage(r));
      PQclear(r);
      return false;
    }
    if (row)
      for (int i = 0, n = PQntuples(r); i < n; ++i) row(PgRow(r, i));
    if (changed) *changed = std::atoll(PQcmdTuples(r));
    PQclear(r);
    return true;
  }

 private:
  static std::string first_line(const char* message) {
    std::string m = message ? message : "";
    const std::size_t nl = m.find('\n');
    return nl == std::string::npos ? m : m.substr(0, nl);
  }
  PGconn* conn_;
  std::map<const char*, std::string> statements_;
  std::map<const char*, std::string> names_;  // prepared statements
};

}  // namespace

std::unique_ptr<Store> open_postgresql(const std::string& url, std::string& error) {
  // postgresql://user:password@host/...: the password would be on the command line.
  PQconninfoOption* options = PQconninfoParse(url.c_str(), nullptr);
  if (!options) {
    error = "--db: not a PostgreSQL URL (postgresql://user@host:port/database)";
    return nullptr;
  }
  bool has_password = false;
  for (PQconninfoOption* o = options; o->keyword; ++o)
    if (std::string(o->keyword) == "password" && o->val && *o->val) has_password = true;
  PQconninfoFree(options);
  if (has_password) {
    error = "--db: the URL holds a password; put it in PGPASSWORD, PGPASSFILE or ~/.pgpass instead";
    return nullptr;
  }
  PGconn* conn = PQconnectdb(url.c_str());
  if (PQstatus(conn) != CONNECTION_OK) {
    std::string m = PQerrorMessage(conn);
    while (!m.empty() && (m.back() == '\n' || m.back() == ' ')) m.pop_back();
    for (char& c : m)
      if (c == '\n') c = ' ';
    error = "cannot reach the PostgreSQL history: " + m;
    PQfinish(conn);
    return nullptr;
  }
  PQsetNoticeProcessor(conn, [](void*, const char*) {}, nullptr);  // "relation exists, skipping"
  auto store = std::make_unique<PgStore>(conn);
  std::string e;
  if (!store->create_schema(e)) {
    error = "PostgreSQL history: " + e;
    return nullptr;
  }
  return store;
}

}  // namespace circdiag::history
