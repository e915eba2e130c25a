// The history on SQLite through the real command line and the library:
// the capture's machine and time reach the JSON, ingest stores a result
// once, list filters by machine and time, a hostile machine name is data,
// fleet sorts by urgency, and bad input is one line with exit 2.
#define BOOST_TEST_MODULE history_sqlite
#include <sqlite3.h>

#include <cmath>

#include "fleet_helpers.h"
#include "store.h"
#include "trajectory.h"

using namespace circdiag;
using namespace fleet_test;
namespace tt = boost::test_tools;

namespace {

long long count_rows(const std::string& db_path, const std::string& table) {
  sqlite3* db = nullptr;
  BOOST_REQUIRE(sqlite3_open_v2(db_path.c_str(), &db, SQLITE_OPEN_READONLY, nullptr) == SQLITE_OK);
  sqlite3_stmt* s = nullptr;
  long long n = -1;
  if (sqlite3_prepare_v2(db, ("SELECT COUNT(*) FROM " + table).c_str(), -1, &s, nullptr) == SQLITE_OK &&
      sqlite3_step(s) == SQLITE_ROW)
    n = sqlite3_column_int64(s, 0);
  sqlite3_finalize(s);
  sqlite3_close(db);
  return n;
}

}  // namespace

BOOST_AUTO_TEST_CASE(capture_header_lines_reach_the_json) {
  const std::string dir = fresh_dir("history_header");
  Trajectory traj;
  SimOptions o;
  o.radius_mm = 10;
  o.feed_mm_min = 3000;
  std::string err;
  BOOST_REQUIRE(simulate(o, {}, traj, err));
  traj.header.machine = "mill 3 (hall B)";
  traj.header.time = "2026-03-01T08:15:00Z";
  BOOST_REQUIRE_MESSAGE(write_trajectory_csv(dir + "/run.csv", traj, err), err);
  Outcome a = run_circdiag("analyze " + dir + "/run.csv --effects center,radius --json " + dir + "/run.json", dir);
  BOOST_REQUIRE_MESSAGE(a.exit_code == 0, a.err);
  const JsonValue j = json_of(slurp(dir + "/run.json"));
  BOOST_TEST(j.find("test")->string_or("machine", "") == "mill 3 (hall B)");
  BOOST_TEST(j.find("test")->string_or("time", "") == "2026-03-01T08:15:00Z");
  // Without the lines the JSON names neither.
  traj.header.machine.clear();
  traj.header.time.clear();
  BOOST_REQUIRE(write_trajectory_csv(dir + "/bare.csv", traj, err));
  BOOST_REQUIRE(run_circdiag("analyze " + dir + "/bare.csv --effects center,radius --json " + dir + "/bare.json", dir).exit_code == 0);
  BOOST_TEST(!json_of(slurp(dir + "/bare.json")).find("test")->find("machine"));
}

BOOST_AUTO_TEST_CASE(iso_times_in_every_spelling) {
  double t = 0;
  BOOST_REQUIRE(history::parse_iso_time("2026-01-01", t));
  BOOST_TEST(t == kStart_s);
  BOOST_REQUIRE(history::parse_iso_time("2026-01-01T01:30:00Z", t));
  BOOST_TEST(t == kStart_s + 5400);
  BOOST_REQUIRE(history::parse_iso_time("2026-01-01T01:30:00+0100", t));  // circle_diag's %z
  BOOST_TEST(t == kStart_s + 1800);
  BOOST_REQUIRE(history::parse_iso_time("2026-01-01T01:30:00.5-01:00", t));
  BOOST_TEST(t == kStart_s + 5400 + 3600 + 0.5, tt::tolerance(1e-12));
  for (const char* bad : {"", "2026", "2026-13-01", "2026-02-30", "2026-01-01T25:00", "2026-01-01Tx", "yesterday",
                          "2026-01-01T00:00:00Zjunk"})
    BOOST_TEST(!history::parse_iso_time(bad, t), bad);
  BOOST_TEST(history::format_iso_time(kStart_s + 86400 * 31) == "2026-02-01T00:00:00Z");
}

BOOST_AUTO_TEST_CASE(ingest_stores_each_result_once_and_list_filters) {
  const std::string dir = fresh_dir("history_ingest");
  BOOST_REQUIRE(std::system(("mkdir -p " + dir + "/mill-1 " + dir + "/lathe-2").c_str()) == 0);
  for (int i = 0; i < 4; ++i)
    write_text(dir + "/mill-1/r" + std::to_string(i) + ".json", simulated_result(5 + i, 10 + i, "mill-1", day_iso(i * 10)));
  for (int i = 0; i < 3; ++i)
    write_text(dir + "/lathe-2/r" + std::to_string(i) + ".json", simulated_result(2, 20 + i, "lathe-2", day_iso(5 + i * 10)));
  // What a results folder holds besides results: skipped, not stored.
  write_text(dir + "/mill-1/status.json", "{\"ok\": true, \"fault\": 0}");
  write_text(dir + "/mill-1/x.fault.json", "{\"test_seq\": 3, \"fault_code\": 5}");
  BOOST_REQUIRE(std::system(("ln -sf r0.json " + dir + "/mill-1/latest.json").c_str()) == 0);
  const std::string db = dir + "/history.db";
  Outcome first = run_circdiag("history ingest " + dir, dir);
  BOOST_REQUIRE_MESSAGE(first.exit_code == 0, first.err);
  BOOST_TEST(count_rows(db, "results") == 7);
  // Again, and with a copy of one result under another name: nothing new.
  write_text(dir + "/mill-1/copy.json", slurp(dir + "/mill-1/r2.json"));
  Outcome again = run_circdiag("history ingest " + dir + " " + dir + "/mill-1/r1.json", dir);
  BOOST_REQUIRE_MESSAGE(again.exit_code == 0, again.err);
  BOOST_TEST(count_rows(db, "results") == 7);
  // Every fitted parameter and G is a value row: 3 effects (center x/y, radius dr, backlash um) + G.
  BOOST_TEST(count_rows(db, "effect_values") == 7 * 5);

  Outcome all = run_circdiag("history list --db sqlite://" + db + " --json", dir);
  BOOST_REQUIRE_MESSAGE(all.exit_code == 0, all.err);
  const JsonValue rows = *json_of(all.out).find("results");
  BOOST_REQUIRE(rows.items.size() == 7u);
  double previous = 0;
  for (const JsonValue& r : rows.items) {  // oldest first
    double t = 0;
    BOOST_REQUIRE(history::parse_iso_time(r.string_or("time", ""), t));
    BOOST_TEST(t >= previous);
    previous = t;
  }
  Outcome mill = run_circdiag("history list --db " + db + " --machine mill-1 --since 2026-01-15 --json", dir);
  BOOST_REQUIRE_MESSAGE(mill.exit_code == 0, mill.err);
  const JsonValue mill_rows = *json_of(mill.out).find("results");
  BOOST_REQUIRE(mill_rows.items.size() == 2u);  // days 20 and 30
  for (const JsonValue& r : mill_rows.items) BOOST_TEST(r.string_or("machine", "") == "mill-1");

  // The library's series: the first parameter of backlash_x is "um".
  std::string err;
  auto store = history::open_store(db, true, err);
  BOOST_REQUIRE_MESSAGE(store, err);
  std::string param;
  std::vector<history::SeriesValue> series;
  BOOST_REQUIRE(store->series("mill-1", "backlash_x", param, series, err));
  BOOST_TEST(param == "um");
  BOOST_REQUIRE(series.size() == 4u);
  for (std::size_t i = 0; i < 4; ++i) BOOST_TEST(series[i].value == 5.0 + static_cast<double>(i), tt::tolerance(0.03));
}

BOOST_AUTO_TEST_CASE(a_hostile_machine_name_is_stored_as_data) {
  const std::string dir = fresh_dir("history_injection");
  const std::string name = "x'); DROP TABLE results;--";
  write_text(dir + "/a.json", simulated_result(4, 1, name, day_iso(0)));
  write_text(dir + "/b.json", simulated_result(6, 2, name, day_iso(30)));
  write_text(dir + "/c.json", simulated_result(3, 3, "mill-9", day_iso(10)));
  const std::string db = dir + "/history.db";
  BOOST_REQUIRE(run_circdiag("history ingest " + dir, dir).exit_code == 0);
  BOOST_TEST(count_rows(db, "results") == 3);
  Outcome list = run_circdiag("history list --db " + db + " --machine \"x'); DROP TABLE results;--\" --json", dir);
  BOOST_REQUIRE_MESSAGE(list.exit_code == 0, list.err);
  const JsonValue rows = *json_of(list.out).find("results");
  BOOST_REQUIRE(rows.items.size() == 2u);
  BOOST_TEST(rows.items[0].string_or("machine", "") == name);
  Outcome trend = run_circdiag("history trend --db " + db + " --machine \"x'); DROP TABLE results;--\" --effect backlash_x --json", dir);
  BOOST_REQUIRE_MESSAGE(trend.exit_code == 0, trend.err);
  BOOST_TEST(json_of(trend.out).number_or("points", 0) == 2);
  BOOST_TEST(count_rows(db, "results") == 3);  // the table is still there, whole
}

BOOST_AUTO_TEST_CASE(fleet_puts_the_most_urgent_machine_first) {
  const std::string dir = fresh_dir("history_fleet");
  // steady: 3 µm all along; growing: 4 -> 9 µm over 50 days (crosses 12 at
  // day ~80); failed: its last result is out of tolerance.
  for (int d = 0; d <= 50; d += 5) {
    write_text(dir + "/s" + std::to_string(d) + ".json", simulated_result(3, 100 + d, "steady", day_iso(d)));
    write_text(dir + "/g" + std::to_string(d) + ".json", simulated_result(4 + 0.1 * d, 200 + d, "growing", day_iso(d)));
  }
  std::string failed = simulated_result(5, 300, "failed", day_iso(50));
  const std::size_t ok = failed.find("\"ok\": true");
  BOOST_REQUIRE(ok != std::string::npos);
  failed.replace(ok, 10, "\"ok\": false");
  write_text(dir + "/f.json", failed);
  write_text(dir + "/plant.ini", "[CIRCDIAG]\nEFFECT_MAX = backlash_x=12\nCIRCULARITY_UM = 40\n");
  BOOST_REQUIRE(run_circdiag("history ingest " + dir, dir).exit_code == 0);
  Outcome fleet = run_circdiag("history fleet --db " + dir + "/history.db --ini " + dir + "/plant.ini --json --plot " +
                               dir + "/fleet.png", dir);
  BOOST_REQUIRE_MESSAGE(fleet.exit_code == 0, fleet.err);
  const JsonValue m = *json_of(fleet.out).find("machines");
  BOOST_REQUIRE(m.items.size() == 3u);
  BOOST_TEST(m.items[0].string_or("machine", "") == "failed");
  BOOST_TEST(m.items[1].string_or("machine", "") == "growing");
  BOOST_TEST(m.items[2].string_or("machine", "") == "steady");
  const JsonValue& growing = m.items[1];
  BOOST_TEST(growing.find("worst")->string_or("effect", "") == "backlash_x");
  BOOST_TEST(growing.find("worst")->number_or("value", 0) == 9.0, tt::tolerance(0.01));
  BOOST_TEST(growing.find("worst")->number_or("ratio", 0) == 0.75, tt::tolerance(0.01));
  double crossing = 0;
  BOOST_REQUIRE(growing.find("crossing")->is_string());
  BOOST_REQUIRE(history::parse_iso_time(growing.find("crossing")->text, crossing));
  BOOST_TEST(std::fabs((crossing - kStart_s) / 86400 - 80) <= 2.0);
  BOOST_TEST((m.items[2].find("crossing")->kind == JsonValue::Kind::null));
  BOOST_TEST(slurp(dir + "/fleet.png").substr(1, 3) == "PNG");
}

BOOST_AUTO_TEST_CASE(bad_input_is_one_line_and_exit_2) {
  const std::string dir = fresh_dir("history_bad");
  write_text(dir + "/good.json", simulated_result(4, 1, "m", day_iso(0)));
  write_text(dir + "/broken.json", "{\"test\": {\"radius_mm\": 5");
  write_text(dir + "/not-a-db.db", "hello, I am not SQLite\n");
  const std::string db = dir + "/history.db";
  // A broken file among good ones: named, the rest stored, exit 2.
  Outcome broken = run_circdiag("history ingest " + dir, dir);
  BOOST_TEST(broken.exit_code == 2);
  BOOST_TEST(broken.err.find("broken.json") != std::string::npos);
  BOOST_TEST(count_rows(db, "results") == 1);
  const std::vector<std::string> refused = {
      "history",
      "history frobnicate",
      "history ingest",
      "history list --db " + dir + "/missing.db",
      "history list --db " + dir + "/not-a-db.db",
      "history list --db " + dir,
      "history list --db " + db + " --since yesterday",
      "history list --db mysql://host/db",
      "history trend --db " + db + " --machine m",
      "history trend --db " + db + " --machine m --effect no_such_effect",
      "history trend --db " + db + " --machine m --effect backlash_x --limit -3",
      "history trend --db " + db + " --machine nobody --effect backlash_x",
      "history trend --db " + db + " --machine m --effect backlash_x --plot " + dir,
      "history fleet --db " + db + " --effect-max backlash_x=oops",
      "history fleet --db " + db + " --ini " + dir + "/missing.ini",
  };
  for (const std::string& args : refused) {
    Outcome o = run_circdiag(args, dir);
    BOOST_TEST(o.exit_code == 2, args);
    BOOST_TEST(one_line(o.err), args << ": " << o.err);
  }
  BOOST_TEST(slurp(dir + "/not-a-db.db") == "hello, I am not SQLite\n");  // not replaced
  BOOST_TEST(count_rows(db, "results") == 1);
}
