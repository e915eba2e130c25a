#include "store.h"

namespace circdiag::history {

std::unique_ptr<Store> open_store(const std::string& url, bool must_exist, std::string& error) {
  auto starts = [&](const char* prefix) { return url.rfind(prefix, 0) == 0; };
  if (starts("postgresql://") || starts("postgres://")) return open_postgresql(url, error);
  std::string path = url;
  if (starts("sqlite://")) path = url.substr(9);  // sqlite:///abs/path -> /abs/path
  if (path.empty()) {
    error = "--db: empty SQLite path (sqlite:///path/history.db)";
    return nullptr;
  }
  if (path.find("://") != std::string::npos) {
    error = "--db: unknown database '" + url.substr(0, url.find("://")) + "' (sqlite:///path or postgresql://...)";
    return nullptr;
  }
  return open_sqlite(path, must_exist, error);
}

#ifndef CIRCDIAG_HAVE_LIBPQ
std::unique_ptr<Store> open_postgresql(const std::string&, std::string& error) {
  error = "--db postgresql://: this circdiag was built without libpq (scripts/install-deps build installs libpq-dev)";
  return nullptr;
}
#endif

}  // namespace circdiag::history
