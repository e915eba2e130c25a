// Shared by the tests on the fixture's PostgreSQL server (pg_fixture.py).
#pragma once
#include <libpq-fe.h>

#include <map>
#include <sstream>
#include <string>

#include "fleet_helpers.h"

namespace fleet_test {

inline std::map<std::string, std::string> pg_state() {
  const char* path = std::getenv("CIRCDIAG_PG_STATE");
  BOOST_REQUIRE_MESSAGE(path, "CIRCDIAG_PG_STATE is not set (run through ctest: the fixture starts PostgreSQL)");
  std::map<std::string, std::string> state;
  std::istringstream lines(slurp(path));
  for (std::string line; std::getline(lines, line);)
    if (line.find('=') != std::string::npos) state[line.substr(0, line.find('='))] = line.substr(line.find('=') + 1);
  BOOST_REQUIRE(state.count("URL") && state.count("PGPASSFILE") && state.count("PORT"));
  ::setenv("PGPASSFILE", state["PGPASSFILE"].c_str(), 1);  // circdiag inherits it
  return state;
}

// A new empty database on the fixture's server; its URL.
inline std::string fresh_database(const std::string& name) {
  auto state = pg_state();
  PGconn* c = PQconnectdb(state["URL"].c_str());
  BOOST_REQUIRE_MESSAGE(PQstatus(c) == CONNECTION_OK, PQerrorMessage(c));
  for (const std::string& sql : {"DROP DATABASE IF EXISTS " + name, "CREATE DATABASE " + name}) {
    PGresult* r = PQexec(c, sql.c_str());
    BOOST_REQUIRE_MESSAGE(PQresultStatus(r) == PGRES_COMMAND_OK, PQresultErrorMessage(r));
    PQclear(r);
  }
  PQfinish(c);
  return "postgresql://circdiag@127.0.0.1:" + state["PORT"] + "/" + name;
}

// The rows of `table` in the database at `url` (-1: unreachable).
inline long long pg_count(const std::string& url, const std::string& table) {
  PGconn* c = PQconnectdb(url.c_str());
  long long n = -1;
  if (PQstatus(c) == CONNECTION_OK) {
    PGresult* r = PQexec(c, ("SELECT COUNT(*) FROM " + table).c_str());
    if (PQresultStatus(r) == PGRES_TUPLES_OK) n = std::atoll(PQgetvalue(r, 0, 0));
    PQclear(r);
  }
  PQfinish(c);
  return n;
}

// Backends of the database at `url` waiting for a lock (-1: unreachable);
// a new connection each time (a transaction keeps its view of the activity).
inline long long pg_waiting_on_lock(const std::string& url) {
  return pg_count(url, "pg_stat_activity WHERE wait_event_type = 'Lock' AND datname = current_database()");
}

}  // namespace fleet_test
