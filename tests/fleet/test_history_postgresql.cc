// The history on a real PostgreSQL server (the CTest fixture `postgresql`,
// tests/fleet/pg_fixture.py): the same results give the same answers as on
// SQLite, ingest is idempotent, a hostile machine name is data, and the
// password comes from a file, never the command line.
#define BOOST_TEST_MODULE history_postgresql
#include <cmath>
#include <map>

#include "fleet_helpers.h"
#include "pg_helpers.h"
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
