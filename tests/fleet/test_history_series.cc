// A series result in the history (SQLite, docs/fleet.md "Series"): stored
// once by its hash, its joint values (squareness_xy/_zx/_yz, backlash_z,
// ...) points of the trends, its tests linked to it whichever is stored
// first, their own values of the joint effects no second point, the fleet's
// limits on the joined names, and a version-2 database file (made by the
// circdiag before series) upgraded and still readable. The series are made
// as a user makes them: `circdiag simulate` in three planes (fixed seeds),
// `circdiag analyze` of each test, `circdiag series --json`.
#define BOOST_TEST_MODULE history_series
#include <sqlite3.h>

#include <cmath>

#include "fleet_helpers.h"
#include "store.h"

using namespace circdiag;
using namespace fleet_test;
namespace tt = boost::test_tools;

namespace {

// One number (or -1e300: no row) from the SQLite file at `db_path`.
double sql_number(const std::string& db_path, const std::string& sql) {
  sqlite3* db = nullptr;
  BOOST_REQUIRE(sqlite3_open_v2(db_path.c_str(), &db, SQLITE_OPEN_READONLY, nullptr) == SQLITE_OK);
  sqlite3_stmt* s = nullptr;
  double v = -1e300;
  BOOST_REQUIRE_MESSAGE(sqlite3_prepare_v2(db, sql.c_str(), -1, &s, nullptr) == SQLITE_OK,
                        sqlite3_errmsg(db));
  if (sqlite3_step(s) == SQLITE_ROW && sqlite3_column_type(s, 0) != SQLITE_NULL)
    v = sqlite3_column_double(s, 0);
  sqlite3_finalize(s);
  sqlite3_close(db);
  return v;
}

// The three tests of a series (R 30, F 1500; ZX and YZ 220° arcs from -20°,
// as nc/circle_series.ngc runs them): squareness per plane, each axis's backlash.
struct PlaneTest {
  const char* plane;
  const char* arc;
};
constexpr PlaneTest kTests[3] = {{"XY", ""}, {"ZX", " --arc=-20:220"}, {"YZ", " --arc=-20:220"}};

struct SeriesFiles {
  std::vector<std::string> tests;  // each test's own result (circdiag analyze --json)
  std::string series;              // circdiag series --json
};

// Simulates, analyses and fits one series of machine `machine` at `time_s`
// (the tests a minute apart, the capture's `# machine:`/`# time:` lines).
SeriesFiles make_series(const std::string& dir, const std::string& name, const std::string& machine,
                        double day, double squareness_zx_urad, unsigned seed) {
  const std::string inject[3] = {
      "backlash_x=8,backlash_y=5,squareness=20",
      "backlash_z=10,backlash_x=8,squareness=" + std::to_string(squareness_zx_urad),
      "backlash_y=5,backlash_z=10,squareness=40"};
  SeriesFiles f;
  std::string csvs;
  for (int k = 0; k < 3; ++k) {
    const std::string csv = dir + "/" + name + "-" + kTests[k].plane + ".csv";
    const Outcome sim = run_circdiag("simulate --radius 30 --feed 1500 --inject '" + inject[k] +
                                         "' --seed " + std::to_string(seed + k) + " --plane " +
                                         kTests[k].plane + kTests[k].arc + " -o " + csv,
                                     dir);
    BOOST_REQUIRE_MESSAGE(sim.exit_code == 0, sim.err);
    write_text(csv, "# machine: " + machine + "\n# time: " + day_iso(day + k / 1440.0) + "\n" +
                        slurp(csv));
    const std::string json = dir + "/" + name + "-" + kTests[k].plane + ".json";
    const Outcome a = run_circdiag("analyze " + csv + " --json " + json, dir);
    BOOST_REQUIRE_MESSAGE(a.exit_code == 0, a.err);
    f.tests.push_back(json);
    csvs += " " + csv;
  }
  f.series = dir + "/series-" + name + ".json";
  const Outcome s = run_circdiag("series" + csvs + " --json " + f.series, dir);
  BOOST_REQUIRE_MESSAGE(s.exit_code == 0, s.err);
  return f;
}

// `history trend --json` of the machine's effect; points 0 when it has none (exit 2).
JsonValue trend(const std::string& db, const std::string& machine, const std::string& effect,
                const std::string& dir, const std::string& extra = "") {
  const Outcome o = run_circdiag("history trend --db " + db + " --machine " + machine +
                                     " --effect " + effect + " --json" + extra,
                                 dir);
  if (o.exit_code == 2 && o.err.find("no values") != std::string::npos)
    return json_of("{\"points\": 0}");
  BOOST_REQUIRE_MESSAGE(o.exit_code == 0, effect + ": " + o.err);
  return json_of(o.out);
}

double first_value(const JsonValue& t) {
  const JsonValue* values = t.find("values");
  BOOST_REQUIRE(values && !values->items.empty());
  return values->items[0].number_or("value", NAN);
}

std::string ingest(const std::string& db, const std::string& what, const std::string& dir) {
  const Outcome o = run_circdiag("history ingest " + what + " --db " + db, dir);
  BOOST_REQUIRE_MESSAGE(o.exit_code == 0, o.err);
  return o.out;
}

// What the history says of one series of mill-7: the joint values (one
// point each), the tests' own circularity (three), no second point.
void check_one_series(const std::string& db, const std::string& dir) {
  struct Want {
    const char* effect;
    double value;
  };
  for (const Want& w :
       {Want{"squareness_xy", 20}, Want{"squareness_zx", -30}, Want{"squareness_yz", 40},
        Want{"backlash_x", 8}, Want{"backlash_y", 5}, Want{"backlash_z", 10}}) {
    const JsonValue t = trend(db, "mill-7", w.effect, dir);
    BOOST_TEST(t.number_or("points", -1) == 1,
               w.effect);  // the joint value; the tests' own superseded
    if (t.number_or("points", 0) >= 1)
      BOOST_TEST(std::fabs(first_value(t) - w.value) < 0.15 * std::fabs(w.value),
                 w.effect << " " << first_value(t) << " (injected " << w.value << ")");
  }
  BOOST_TEST(trend(db, "mill-7", "circularity", dir).number_or("points", -1) ==
             3);  // each test's own G
  // The tests' own name of the plane's squareness: every one superseded by its plane's joint value.
  BOOST_TEST(trend(db, "mill-7", "squareness", dir).number_or("points", -1) == 0);
  // The fleet's summary counts the same points.
  BOOST_TEST(
      sql_number(
          db, "SELECT points FROM series WHERE machine = 'mill-7' AND effect = 'backlash_z'") == 1);
  BOOST_TEST(
      sql_number(
          db, "SELECT points FROM series WHERE machine = 'mill-7' AND effect = 'squareness'") == 0);
}

}  // namespace

BOOST_AUTO_TEST_CASE(
    a_series_is_one_result_its_joint_values_are_trend_points_and_its_tests_link_to_it) {
  const std::string dir = fresh_dir("history_series");
  const SeriesFiles f = make_series(dir, "a", "mill-7", 10, -30, 61);
  const std::string db = dir + "/history.db";
  ingest(db, dir, dir);
  BOOST_TEST(sql_number(db, "SELECT COUNT(*) FROM results") == 4);  // three tests and their series
  BOOST_TEST(sql_number(db, "SELECT COUNT(*) FROM results WHERE kind = 'series'") == 1);
  BOOST_TEST(sql_number(db, "SELECT COUNT(*) FROM series_member_results") == 3);

  const Outcome list = run_circdiag("history list --db " + db + " --json", dir);
  BOOST_REQUIRE_MESSAGE(list.exit_code == 0, list.err);
  const JsonValue rows = *json_of(list.out).find("results");
  BOOST_REQUIRE(rows.items.size() == 4u);
  std::string series_id;
  for (const JsonValue& r : rows.items)
    if (r.string_or("kind", "") == "series") series_id = r.string_or("id", "");
  BOOST_REQUIRE(!series_id.empty());
  BOOST_TEST(series_id == history::content_hash(slurp(f.series)));  // its key: the file's hash
  for (const JsonValue& r : rows.items) {
    BOOST_TEST(r.string_or("machine", "") == "mill-7");
    if (r.string_or("kind", "") == "series") {
      BOOST_TEST(r.number_or("tests", 0) == 3);
      BOOST_TEST(r.string_or("plane", "") == "XY+ZX+YZ");
      BOOST_TEST(r.string_or("time", "") == day_iso(10 + 2 / 1440.0));  // its last test's
      BOOST_TEST(r.find("ok")->boolean);  // every test's own verdict (the file has none)
    } else {
      BOOST_TEST(r.string_or("kind", "") == "test");
      BOOST_TEST(r.string_or("series", "") == series_id);  // linked by machine, time and plane
    }
  }
  check_one_series(db, dir);

  // Again, and the series under another name: nothing new, nothing counted twice.
  write_text(dir + "/copy.json", slurp(f.series));
  const std::string again = ingest(db, dir, dir);
  BOOST_TEST(again.find(" 0 new results") != std::string::npos, again);
  BOOST_TEST(sql_number(db, "SELECT COUNT(*) FROM results") == 4);
  BOOST_TEST(sql_number(db, "SELECT COUNT(*) FROM series_member_results") == 3);
  check_one_series(db, dir);
}

BOOST_AUTO_TEST_CASE(the_link_holds_whichever_is_stored_first) {
  const std::string dir = fresh_dir("history_series_order");
  const SeriesFiles f = make_series(dir, "b", "mill-7", 10, -30, 61);
  // The series first, then its tests one by one (another folder, a later ingest).
  const std::string db = dir + "/series-first.db";
  ingest(db, f.series, dir);
  BOOST_TEST(sql_number(db, "SELECT COUNT(*) FROM series_member_results") == 0);
  for (const std::string& t : f.tests) ingest(db, t, dir);
  BOOST_TEST(sql_number(db, "SELECT COUNT(*) FROM series_member_results") == 3);
  check_one_series(db, dir);
  // The tests first, the series in a later ingest: the same.
  const std::string db2 = dir + "/tests-first.db";
  for (const std::string& t : f.tests) ingest(db2, t, dir);
  BOOST_TEST(trend(db2, "mill-7", "backlash_z", dir).number_or("points", -1) ==
             2);  // ZX's and YZ's own, for now
  ingest(db2, f.series, dir);
  check_one_series(db2, dir);
  BOOST_TEST(first_value(trend(db, "mill-7", "squareness_zx", dir)) ==
             first_value(trend(db2, "mill-7", "squareness_zx", dir)));

  // The fleet holds the joined names against their effect's limit: squareness=35 limits
  // squareness_yz's 40 (as circle_diag's series verdict does).
  const Outcome fleet = run_circdiag(
      "history fleet --db " + db + " --effect-max squareness=35,backlash_z=20 --json", dir);
  BOOST_REQUIRE_MESSAGE(fleet.exit_code == 0, fleet.err);
  const JsonValue m = *json_of(fleet.out).find("machines");
  BOOST_REQUIRE(m.items.size() == 1u);
  const JsonValue* worst = m.items[0].find("worst");
  BOOST_REQUIRE(worst && worst->is_object());
  BOOST_TEST(worst->string_or("effect", "") == "squareness_yz");
  BOOST_TEST(worst->number_or("ratio", 0) == 40.0 / 35, tt::tolerance(0.1));
}

BOOST_AUTO_TEST_CASE(squareness_zx_over_time_trend_and_predicted_crossing) {
  const std::string dir = fresh_dir("history_series_trend");
  // Four series 30 days apart, the ZX squareness growing 0.1 µrad/day: -30 .. -39.
  for (int i = 0; i < 4; ++i)
    make_series(dir, "s" + std::to_string(i), "mill-8", 30.0 * i, -30 - 3.0 * i, 100 + 10 * i);
  const std::string db = dir + "/history.db";
  ingest(db, dir, dir);
  BOOST_TEST(sql_number(db, "SELECT COUNT(*) FROM results WHERE kind = 'series'") == 4);
  const JsonValue t = trend(db, "mill-8", "squareness_zx", dir, " --limit 45");
  BOOST_TEST(t.number_or("points", 0) == 4);
  BOOST_TEST(t.number_or("slope_per_day", 0) == -0.1, tt::tolerance(0.2));
  BOOST_TEST(t.find("significant")->boolean);
  BOOST_TEST(t.string_or("unit", "") == "urad");  // squareness's unit
  // |squareness_zx| reaches 45 µrad 60 days after the last series (day 150).
  double crossing = 0;
  BOOST_REQUIRE(t.find("crossing")->is_string());
  BOOST_REQUIRE(history::parse_iso_time(t.find("crossing")->text, crossing));
  BOOST_TEST(std::fabs((crossing - kStart_s) / 86400 - 150) <= 20);
  // The XY squareness stays: no significant trend.
  BOOST_TEST(!trend(db, "mill-8", "squareness_xy", dir).find("significant")->boolean);
  // The fleet: squareness=45 limits squareness_zx; its crossing is the machine's.
  const Outcome fleet =
      run_circdiag("history fleet --db " + db + " --effect-max squareness=45 --json", dir);
  BOOST_REQUIRE_MESSAGE(fleet.exit_code == 0, fleet.err);
  const JsonValue root = json_of(fleet.out);
  const JsonValue& m = root.find("machines")->items.at(0);
  BOOST_TEST(m.string_or("crossing_effect", "") == "squareness_zx");
}

BOOST_AUTO_TEST_CASE(an_old_database_file_is_upgraded_and_stays_readable) {
  const std::string dir = fresh_dir("history_series_upgrade");
  // A version-2 file as the circdiag before series made it (tests/fleet/data/README.md).
  const std::string db = dir + "/old.db";
  {
    sqlite3* h = nullptr;
    BOOST_REQUIRE(sqlite3_open(db.c_str(), &h) == SQLITE_OK);
    char* e = nullptr;
    const int rc = sqlite3_exec(h, slurp(HISTORY_V2_SQL).c_str(), nullptr, nullptr, &e);
    BOOST_REQUIRE_MESSAGE(rc == SQLITE_OK, std::string(e ? e : "?"));
    sqlite3_close(h);
  }
  BOOST_REQUIRE(sql_number(db, "SELECT version FROM schema_version") == 2);
  const double results = sql_number(db, "SELECT COUNT(*) FROM results");
  const double values = sql_number(db, "SELECT COUNT(*) FROM effect_values");
  BOOST_REQUIRE(results >= 3);
  const double backlash_points = sql_number(
      db, "SELECT COUNT(*) FROM effect_values WHERE machine = 'mill-1' AND effect = 'backlash_x'");
  const double backlash_sum = sql_number(
      db,
      "SELECT SUM(value) FROM effect_values WHERE machine = 'mill-1' AND effect = 'backlash_x'");
  // Read by this circdiag: migrated once, every old result and value as it was.
  const Outcome list = run_circdiag("history list --db " + db + " --json", dir);
  BOOST_REQUIRE_MESSAGE(list.exit_code == 0, list.err);
  BOOST_TEST(json_of(list.out).find("results")->items.size() == static_cast<std::size_t>(results));
  BOOST_TEST(sql_number(db, "SELECT version FROM schema_version") == 3);
  BOOST_TEST(sql_number(db, "SELECT COUNT(*) FROM results WHERE kind = 'test'") == results);
  BOOST_TEST(sql_number(db, "SELECT COUNT(*) FROM effect_values WHERE superseded_by = ''") ==
             values);
  const JsonValue t = trend(db, "mill-1", "backlash_x", dir);
  BOOST_TEST(t.number_or("points", 0) == backlash_points);
  double sum = 0;
  for (const JsonValue& v : t.find("values")->items) sum += v.number_or("value", 0);
  BOOST_TEST(sum == backlash_sum, tt::tolerance(1e-9));
  // And a series goes in beside them.
  const SeriesFiles f = make_series(dir, "u", "mill-7", 10, -30, 61);
  for (const std::string& t2 : f.tests) ingest(db, t2, dir);
  ingest(db, f.series, dir);
  BOOST_TEST(sql_number(db, "SELECT COUNT(*) FROM results") == results + 4);
  check_one_series(db, dir);
  // Opened again: no second migration, nothing changed.
  BOOST_TEST(run_circdiag("history list --db " + db, dir).exit_code == 0);
  BOOST_TEST(sql_number(db, "SELECT COUNT(*) FROM schema_version") == 1);
  BOOST_TEST(sql_number(db, "SELECT COUNT(*) FROM results") == results + 4);
}
