// The history in SQLite (its own C API): one file, WAL journal so that
// circle_diag can write while a panel or `circdiag history` reads.
#include <sqlite3.h>
#include <sys/stat.h>

#include <map>

#include "sql_store.h"

namespace circdiag::history {

namespace {

class SqliteRow : public SqlRow {
 public:
  explicit SqliteRow(sqlite3_stmt* s) : s_(s) {}
  std::string text(int c) const override {
    const unsigned char* t = sqlite3_column_text(s_, c);
    return t ? std::string(reinterpret_cast<const char*>(t), static_cast<std::size_t>(sqlite3_column_bytes(s_, c)))
             : std::string();
  }
  double real(int c) const override { return sqlite3_column_double(s_, c); }
  long long integer(int c) const override { return sqlite3_column_int64(s_, c); }

 private:
  sqlite3_stmt* s_;
};

class SqliteStore : public SqlStore {
 public:
  explicit SqliteStore(sqlite3* db) : db_(db) {}
  ~SqliteStore() override {
    for (auto& kv : statements_) sqlite3_finalize(kv.second);
    sqlite3_close(db_);
  }

 protected:
  bool exec(const char* sql, const std::vector<SqlValue>& params, const RowHandler& row, long long* changed,
            std::string& error) override {
    sqlite3_stmt*& s = statements_[sql];
    if (!s && sqlite3_prepare_v2(db_, sql, -1, &s, nullptr) != SQLITE_OK) return fail(error);
    sqlite3_reset(s);
    sqlite3_clear_bindings(s);
    for (std::size_t i = 0; i < params.size(); ++i) {
      const SqlValue& v = params[i];
      const int k = static_cast<int>(i) + 1;
      const int rc = v.kind == SqlValue::Kind::text
                         ? sqlite3_bind_text(s, k, v.text.data(), static_cast<int>(v.text.size()), SQLITE_TRANSIENT)
                     : v.kind == SqlValue::Kind::real ? sqlite3_bind_double(s, k, v.real)
                                                      : sqlite3_bind_int64(s, k, v.integer);
      if (rc != SQLITE_OK) return fail(error);
    }
    SqliteRow r(s);
    for (;;) {
      const int rc = sqlite3_step(s);
      if (rc == SQLITE_DONE) break;
      if (rc != SQLITE_ROW) {
        fail(error);
        sqlite3_reset(s);
        return false;
      }
      if (row) row(r);
    }
    if (changed) *changed = sqlite3_changes(db_);
    sqlite3_reset(s);
    return true;
  }

 private:
  bool fail(std::string& error) {
    error = std::string("SQLite: ") + sqlite3_errmsg(db_);
    return false;
  }
  sqlite3* db_;
  std::map<const char*, sqlite3_stmt*> statements_;
};

}  // namespace

std::unique_ptr<Store> open_sqlite(const std::string& path, bool must_exist, std::string& error) {
  struct stat st{};
  if (must_exist && ::stat(path.c_str(), &st) != 0) {
    error = "no history database at '" + path + "' (circdiag history ingest DIR creates it)";
    return nullptr;
  }
  if (::stat(path.c_str(), &st) == 0 && !S_ISREG(st.st_mode)) {
    error = "'" + path + "' is not a regular file";
    return nullptr;
  }
  sqlite3* db = nullptr;
  const int flags = SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE | SQLITE_OPEN_NOFOLLOW;
  if (sqlite3_open_v2(path.c_str(), &db, flags, nullptr) != SQLITE_OK) {
    error = "cannot open history database '" + path + "': " + (db ? sqlite3_errmsg(db) : "out of memory");
    sqlite3_close(db);
    return nullptr;
  }
  sqlite3_busy_timeout(db, 5000);
  sqlite3_extended_result_codes(db, 1);
  auto store = std::make_unique<SqliteStore>(db);
  std::string e;
  // A file that is not SQLite fails here ("file is not a database").
  if (sqlite3_exec(db, "PRAGMA journal_mode=WAL; PRAGMA synchronous=NORMAL; PRAGMA foreign_keys=ON", nullptr,
                   nullptr, nullptr) != SQLITE_OK ||
      !store->create_schema(e)) {
    error = "history database '" + path + "': " + (e.empty() ? sqlite3_errmsg(db) : e);
    return nullptr;
  }
  return store;
}

}  // namespace circdiag::history
