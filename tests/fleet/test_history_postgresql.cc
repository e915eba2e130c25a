// The history on a real PostgreSQL server (the CTest fixture `postgresql`,
// tests/fleet/pg_fixture.py): the same results give the same answers as on
// SQLite (the fleet table from the summaries too), ingest is idempotent, a hostile machine name is data, and the
// password comes from a file, never the command line.
#define BOOST_TEST_MODULE history_postgresql
#include <sqlite3.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>

#include "fleet_helpers.h"
#include "pg_helpers.h"
#include "queries.h"
#include "store.h"

using namespace circdiag;
using namespace fleet_test;
namespace tt = boost::test_tools;

namespace {

std::string results_folder(const std::string& dir) {
  fresh_dir(dir);
  for (int d = 0; d <= 60; d += 6) {
    write_text(dir + "/a" + std::to_string(d) + ".json", simulated_result(4 + 0.08 * d, 10 + d, "mill-1", day_iso(d)));
    write_text(dir + "/b" + std::to_string(d) + ".json", simulated_result(3, 90 + d, "lathe-2", day_iso(d + 1)));
  }
  return dir;
}

}  // namespace

BOOST_AUTO_TEST_CASE(same_answers_as_sqlite) {
  const std::string dir = results_folder("pg_same");
  const std::string pg = fresh_database("same_answers");
  const std::string lite = "sqlite://" + dir + "/history.db";
  for (const std::string& db : {pg, lite}) {
    Outcome o = run_circdiag("history ingest " + dir + " --db " + db, dir);
    BOOST_REQUIRE_MESSAGE(o.exit_code == 0, o.err);
    Outcome again = run_circdiag("history ingest " + dir + " --db " + db, dir);
    BOOST_REQUIRE(again.exit_code == 0);
  }
  auto answer = [&](const std::string& verb, const std::string& db) {
    Outcome o = run_circdiag("history " + verb + " --db " + db + " --json", dir);
    BOOST_REQUIRE_MESSAGE(o.exit_code == 0, verb + ": " + o.err);
    return json_of(o.out);
  };
  const JsonValue pg_list = *answer("list", pg).find("results"), lite_list = *answer("list", lite).find("results");
  BOOST_REQUIRE(pg_list.items.size() == 22u);  // each stored once
  BOOST_REQUIRE(lite_list.items.size() == 22u);
  for (std::size_t i = 0; i < 22; ++i) {
    BOOST_TEST(pg_list.items[i].string_or("id", "") == lite_list.items[i].string_or("id", ""));
    BOOST_TEST(pg_list.items[i].string_or("time", "") == lite_list.items[i].string_or("time", ""));
  }
  const std::string trend = "trend --machine mill-1 --effect backlash_x --limit 12";
  const JsonValue pt = answer(trend, pg), lt = answer(trend, lite);
  BOOST_TEST(pt.number_or("points", 0) == 11);
  BOOST_TEST(pt.number_or("slope_per_day", 0) == lt.number_or("slope_per_day", 1), tt::tolerance(1e-9));
  BOOST_TEST(pt.number_or("slope_per_day", 0) == 0.08, tt::tolerance(0.05));
  BOOST_TEST(pt.find("crossing")->text == lt.find("crossing")->text);
  const JsonValue pf = *answer("fleet --effect-max backlash_x=12", pg).find("machines");
  const JsonValue lf = *answer("fleet --effect-max backlash_x=12", lite).find("machines");
  BOOST_REQUIRE(pf.items.size() == 2u);
  BOOST_REQUIRE(lf.items.size() == 2u);
  for (std::size_t i = 0; i < 2; ++i) {
    BOOST_TEST(pf.items[i].string_or("machine", "") == lf.items[i].string_or("machine", ""));
    BOOST_TEST(pf.items[i].find("worst")->number_or("ratio", 0) == lf.items[i].find("worst")->number_or("ratio", 1),
               tt::tolerance(1e-9));
  }
  BOOST_TEST(pf.items[0].string_or("machine", "") == "mill-1");  // it crosses; lathe-2 does not
}

BOOST_AUTO_TEST_CASE(a_hostile_machine_name_is_stored_as_data) {
  const std::string dir = fresh_dir("pg_injection");
  const std::string name = "x'); DROP TABLE results;--";
  write_text(dir + "/a.json", simulated_result(4, 1, name, day_iso(0)));
  write_text(dir + "/b.json", simulated_result(5, 2, name, day_iso(9)));
  write_text(dir + "/c.json", simulated_result(3, 3, "mill-9", day_iso(3)));
  const std::string pg = fresh_database("injection");
  BOOST_REQUIRE(run_circdiag("history ingest " + dir + " --db " + pg, dir).exit_code == 0);
  Outcome list = run_circdiag("history list --db " + pg + " --machine \"x'); DROP TABLE results;--\" --json", dir);
  BOOST_REQUIRE_MESSAGE(list.exit_code == 0, list.err);
  const JsonValue rows = *json_of(list.out).find("results");
  BOOST_REQUIRE(rows.items.size() == 2u);
  BOOST_TEST(rows.items[1].string_or("machine", "") == name);
  Outcome all = run_circdiag("history list --db " + pg + " --json", dir);
  BOOST_REQUIRE(all.exit_code == 0);
  BOOST_TEST(json_of(all.out).find("results")->items.size() == 3u);  // the table is whole
}

BOOST_AUTO_TEST_CASE(the_password_comes_from_a_file_never_the_command_line) {
  auto state = pg_state();
  const std::string dir = fresh_dir("pg_password");
  const std::string with_password = "postgresql://circdiag:hunter2@127.0.0.1:" + state["PORT"] + "/circdiag";
  Outcome refused = run_circdiag("history list --db '" + with_password + "'", dir);
  BOOST_TEST(refused.exit_code == 2);
  BOOST_TEST(one_line(refused.err), refused.err);
  BOOST_TEST(refused.err.find("hunter2") == std::string::npos);  // not echoed either
  // A wrong password in the file: refused by the server, one line.
  write_text(dir + "/wrong.pgpass", "127.0.0.1:" + state["PORT"] + ":*:circdiag:not-the-password\n");
  BOOST_REQUIRE(std::system(("chmod 600 " + dir + "/wrong.pgpass").c_str()) == 0);
  ::setenv("PGPASSFILE", (dir + "/wrong.pgpass").c_str(), 1);
  Outcome denied = run_circdiag("history list --db " + state["URL"], dir);
  BOOST_TEST(denied.exit_code == 2);
  BOOST_TEST(one_line(denied.err), denied.err);
  BOOST_TEST(denied.err.find("password authentication failed") != std::string::npos, denied.err);
  ::setenv("PGPASSFILE", state["PGPASSFILE"].c_str(), 1);
  Outcome ok = run_circdiag("history list --db " + state["URL"], dir);
  BOOST_TEST(ok.exit_code == 0, ok.err);
}

namespace {

// A result as circdiag writes it, reduced to what the history reads.
history::ResultRecord record(const std::string& machine, double day, double backlash_um, double g_um, bool ok) {
  char buf[700];
  std::snprintf(buf, sizeof buf,
                "{\"test\": {\"radius_mm\": 50, \"machine\": \"%s\", \"time\": \"%s\"},"
                " \"iso230_4\": {\"G_bidirectional_um\": %.6f}, \"model\": {\"effects\": ["
                "{\"name\": \"center\", \"params\": {\"x\": 0.1, \"y\": -0.2}},"
                "{\"name\": \"backlash_x\", \"params\": {\"um\": %.6f}}]},"
                " \"verdict\": {\"ok\": %s, \"reasons\": [%s]}}",
                machine.c_str(), day_iso(day).c_str(), g_um, backlash_um, ok ? "true" : "false",
                ok ? "" : "\"backlash_x over its limit\"");
  history::ResultRecord r;
  bool not_a_result = false;
  std::string err;
  BOOST_REQUIRE_MESSAGE(history::parse_result(buf, "", 0, r, not_a_result, err), err);
  return r;
}

// Eight machines: growing, steady, shrinking, failed, one test only; with
// noise, a tie in time, a late-arriving old result and a repeated one.
std::vector<std::vector<history::ResultRecord>> fleet_batches() {
  std::mt19937 rng(17);
  std::normal_distribution<double> noise(0, 0.3);
  std::vector<std::vector<history::ResultRecord>> batches(3);
  for (int m = 0; m < 8; ++m) {
    const std::string name = "mill-" + std::to_string(m);
    const double slope = m % 3 == 0 ? 0.06 : m % 3 == 1 ? 0 : -0.02;
    const int tests = m == 7 ? 1 : 30;
    for (int k = 0; k < tests; ++k) {
      const double day = 4.0 * k + 0.1 * m;
      const double b = 5 + slope * day + noise(rng), g = 9 + 0.5 * slope * day + noise(rng);
      batches[k < 20 ? 0 : 1].push_back(record(name, day, b, g, !(m == 4 && k == tests - 1)));
    }
    batches[1].push_back(record(name, 4.0 * (tests - 1) + 0.1 * m, 30, 9, true));  // tie with the last test
  }
  batches[2].push_back(record("mill-2", 1.5, 40, 9, true));  // an old result arriving late
  batches[2].push_back(batches[0][3]);                        // stored before
  return batches;
}

// The fleet table from each machine's full series (effect_trend, list): what
// `history fleet` answered before the summaries.
std::vector<history::MachineStatus> fleet_from_series(history::Store& store, const history::Limits& limits) {
  std::vector<history::ResultRecord> all;
  std::string err;
  BOOST_REQUIRE(store.list({}, all, err));
  std::map<std::string, history::ResultRecord> latest;
  for (const auto& r : all) {
    auto it = latest.find(r.machine);
    if (it == latest.end() || r.time_s > it->second.time_s || (r.time_s == it->second.time_s && r.id < it->second.id))
      latest[r.machine] = r;
  }
  std::vector<history::MachineStatus> out;
  for (const auto& [machine, r] : latest) {
    history::MachineStatus m;
    m.machine = machine;
    m.verdict_ok = r.verdict_ok;
    m.time_s = r.time_s;
    for (const auto& [effect, limit] : limits) {
      history::EffectTrend t;
      BOOST_REQUIRE(history::effect_trend(store, machine, effect, limit, limits, t, err));
      if (t.points.empty()) continue;
      const double ratio = std::fabs(t.points.back().value) / limit;
      if (ratio > m.worst_ratio) {
        m.worst_ratio = ratio;
        m.worst_effect = effect;
        m.worst_value = t.points.back().value;
      }
      if (t.trend.has_crossing && (!m.has_crossing || t.trend.crossing_s < m.crossing_s)) {
        m.has_crossing = true;
        m.crossing_effect = effect;
        m.crossing_s = t.trend.crossing_s;
        m.crossing_u_days = t.trend.crossing_u_days;
      }
    }
    out.push_back(m);
  }
  return out;
}

void same_fleet(const std::vector<history::MachineStatus>& got, std::vector<history::MachineStatus> want,
                const std::string& label) {
  BOOST_TEST_CONTEXT(label) {
    BOOST_REQUIRE_EQUAL(got.size(), want.size());
    for (const history::MachineStatus& g : got) {
      const auto w = std::find_if(want.begin(), want.end(), [&](const auto& m) { return m.machine == g.machine; });
      BOOST_REQUIRE(w != want.end());
      BOOST_TEST_CONTEXT(g.machine) {
        BOOST_TEST(g.verdict_ok == w->verdict_ok);
        BOOST_TEST(g.time_s == w->time_s, tt::tolerance(1e-12));
        BOOST_TEST(g.worst_effect == w->worst_effect);
        BOOST_TEST(g.worst_value == w->worst_value, tt::tolerance(1e-12));
        BOOST_TEST(g.worst_ratio == w->worst_ratio, tt::tolerance(1e-12));
        BOOST_TEST(g.has_crossing == w->has_crossing);
        if (g.has_crossing && w->has_crossing) {
          BOOST_TEST(g.crossing_effect == w->crossing_effect);
          BOOST_TEST(std::fabs(g.crossing_s - w->crossing_s) < 1.0);  // seconds
          BOOST_TEST(g.crossing_u_days == w->crossing_u_days, tt::tolerance(1e-9));
        }
      }
    }
  }
}

}  // namespace

// The fleet's summaries (kept at ingest) give the table the full series
// give, on both engines, through batches, a late old result and a repeat,
// and on a version-1 SQLite file (no summaries) after its migration.
BOOST_AUTO_TEST_CASE(the_fleet_table_from_the_summaries_is_the_series_table_on_both_engines) {
  const std::string dir = fresh_dir("pg_fleet_summaries");
  const history::Limits limits{{"backlash_x", 12.0}, {"circularity", 14.0}};
  std::string err;
  auto pg = history::open_store(fresh_database("fleet_summaries"), false, err);
  BOOST_REQUIRE_MESSAGE(pg, err);
  const std::string lite_path = dir + "/history.db";
  auto lite = history::open_store("sqlite://" + lite_path, false, err);
  BOOST_REQUIRE_MESSAGE(lite, err);
  std::vector<history::MachineStatus> pg_fleet, lite_fleet;
  for (const auto& batch : fleet_batches()) {
    for (history::Store* store : {pg.get(), lite.get()}) {
      std::size_t added = 0;
      BOOST_REQUIRE_MESSAGE(store->insert(batch, added, err), err);
    }
    BOOST_REQUIRE_MESSAGE(history::fleet_status(*pg, limits, pg_fleet, err), err);
    BOOST_REQUIRE_MESSAGE(history::fleet_status(*lite, limits, lite_fleet, err), err);
    same_fleet(pg_fleet, fleet_from_series(*pg, limits), "PostgreSQL");
    same_fleet(lite_fleet, fleet_from_series(*lite, limits), "SQLite");
    same_fleet(pg_fleet, lite_fleet, "PostgreSQL = SQLite");
    for (std::size_t i = 0; i < pg_fleet.size(); ++i)  // and the same order
      BOOST_TEST(pg_fleet[i].machine == lite_fleet[i].machine);
  }
  // What must show: 8 machines, the failed one first, growing ones crossing.
  BOOST_REQUIRE_EQUAL(lite_fleet.size(), 8u);
  BOOST_TEST(lite_fleet[0].machine == "mill-4");
  BOOST_TEST(!lite_fleet[0].verdict_ok);
  for (const auto& m : lite_fleet)
    if (m.machine == "mill-0" || m.machine == "mill-3" || m.machine == "mill-6") BOOST_TEST(m.has_crossing, m.machine);
  // A version-1 file: no summaries (nor version 3's series columns and tables);
  // opening it builds them from the results.
  lite.reset();
  sqlite3* db = nullptr;
  BOOST_REQUIRE(sqlite3_open(lite_path.c_str(), &db) == SQLITE_OK);
  BOOST_REQUIRE(sqlite3_exec(db,
                             "DROP TABLE machines; DROP TABLE series; DROP TABLE series_member_results;"
                             " DROP TABLE series_members; ALTER TABLE results DROP COLUMN kind;"
                             " ALTER TABLE effect_values DROP COLUMN superseded_by; UPDATE schema_version SET version = 1",
                             nullptr, nullptr, nullptr) == SQLITE_OK);
  sqlite3_close(db);
  lite = history::open_store("sqlite://" + lite_path, true, err);
  BOOST_REQUIRE_MESSAGE(lite, err);
  std::vector<history::MachineStatus> migrated;
  BOOST_REQUIRE_MESSAGE(history::fleet_status(*lite, limits, migrated, err), err);
  same_fleet(migrated, lite_fleet, "SQLite version 1, migrated");
}

// A version-2 database (before series results: no results.kind, no
// effect_values.superseded_by, no series_* tables) on PostgreSQL: upgraded
// once when opened, every old result and value as it was (the same ALTER
// TABLE text as on SQLite; test_history_series upgrades a real version-2 file).
BOOST_AUTO_TEST_CASE(a_version_2_database_is_upgraded_on_postgresql) {
  const std::string dir = fresh_dir("pg_upgrade_v2");
  const std::string url = fresh_database("upgrade_v2");
  for (int i = 0; i < 3; ++i)
    write_text(dir + "/r" + std::to_string(i) + ".json", simulated_result(4 + i, 700 + i, "mill-3", day_iso(10 * i)));
  BOOST_REQUIRE(run_circdiag("history ingest " + dir + " --db " + url, dir).exit_code == 0);
  PGconn* c = PQconnectdb(url.c_str());
  BOOST_REQUIRE_MESSAGE(PQstatus(c) == CONNECTION_OK, PQerrorMessage(c));
  PGresult* r = PQexec(c,
                       "DROP TABLE series_member_results; DROP TABLE series_members;"
                       " ALTER TABLE results DROP COLUMN kind; ALTER TABLE effect_values DROP COLUMN superseded_by;"
                       " UPDATE schema_version SET version = 2");
  BOOST_REQUIRE_MESSAGE(PQresultStatus(r) == PGRES_COMMAND_OK, PQresultErrorMessage(r));
  PQclear(r);
  PQfinish(c);
  const long long values = pg_count(url, "effect_values");
  const Outcome list = run_circdiag("history list --db " + url + " --json", dir);
  BOOST_REQUIRE_MESSAGE(list.exit_code == 0, list.err);
  BOOST_TEST(json_of(list.out).find("results")->items.size() == 3u);
  BOOST_TEST(pg_count(url, "schema_version WHERE version = 3") == 1);
  BOOST_TEST(pg_count(url, "schema_version") == 1);
  BOOST_TEST(pg_count(url, "results WHERE kind = 'test'") == 3);
  BOOST_TEST(pg_count(url, "effect_values WHERE superseded_by = ''") == values);
  const Outcome trend = run_circdiag("history trend --db " + url + " --machine mill-3 --effect backlash_x --json", dir);
  BOOST_REQUIRE_MESSAGE(trend.exit_code == 0, trend.err);
  const JsonValue t = json_of(trend.out);
  BOOST_TEST(t.number_or("points", 0) == 3);
  for (std::size_t i = 0; i < 3; ++i)
    BOOST_TEST(t.find("values")->items.at(i).number_or("value", 0) == 4.0 + static_cast<double>(i),
               boost::test_tools::tolerance(0.05));
}
