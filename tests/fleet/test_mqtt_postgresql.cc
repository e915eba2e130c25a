// No loss on the way from the machine to the plant's database, with a real
// mosquitto broker (fixture `mosquitto`, mqtt_fixture.py: username and
// password required) and a real PostgreSQL (fixture `postgresql`):
// circle_diag (--replay, no HAL) with the broker stopped while 20 results
// are made, the collector killed and restarted, PostgreSQL down, and the
// credentials' rules.
#define BOOST_TEST_MODULE mqtt_postgresql
#include <dirent.h>
#include <signal.h>
#include <sys/stat.h>

#include <chrono>
#include <thread>

#include "fleet_helpers.h"
#include "pg_helpers.h"
#include "trajectory.h"

using namespace circdiag;
using namespace fleet_test;

namespace {

std::map<std::string, std::string> mqtt_state() {
  const char* path = std::getenv("CIRCDIAG_MQTT_STATE");
  BOOST_REQUIRE_MESSAGE(path, "CIRCDIAG_MQTT_STATE is not set (run through ctest: the fixture starts mosquitto)");
  std::map<std::string, std::string> state;
  std::istringstream lines(slurp(path));
  for (std::string line; std::getline(lines, line);)
    if (line.find('=') != std::string::npos) state[line.substr(0, line.find('='))] = line.substr(line.find('=') + 1);
  return state;
}

void fixture(const char* script, const std::string& command, const char* state_env) {
  const std::string cmd = std::string("/usr/bin/python3 ") + script + " " + command + " " + std::getenv(state_env) + " > /dev/null";
  BOOST_REQUIRE_MESSAGE(std::system(cmd.c_str()) == 0, cmd);
}
void broker(const std::string& command) { fixture(MQTT_FIXTURE, command, "CIRCDIAG_MQTT_STATE"); }
void database(const std::string& command) { fixture(PG_FIXTURE, command, "CIRCDIAG_PG_STATE"); }

// Waits (bounded) until `done` holds; false on the deadline.
template <class F>
bool eventually(F done, double seconds = 60) {
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  while (std::chrono::steady_clock::now() < end) {
    if (done()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  return done();
}

// The collector in the background, ended (SIGTERM) when the test leaves,
// whatever failed.
struct Collector {
  pid_t pid = 0;
  ~Collector() {
    if (pid > 0) ::kill(pid, SIGTERM);
  }
};

// Its pid.
pid_t start_collector(const std::string& db, const std::string& dir, const std::string& log) {
  auto m = mqtt_state();
  const std::string pid_file = dir + "/collector.pid";
  const std::string cmd = std::string(CIRCDIAG_BINARY) + " history collect --mqtt " + m["URL"] + " --db " + db +
                          " --credentials " + m["CREDENTIALS"] + " --client-id collector-" + dir + " 2>> " + dir +
                          "/" + log + " & echo $! > " + pid_file;
  BOOST_REQUIRE(std::system(cmd.c_str()) == 0);
  BOOST_REQUIRE(eventually([&] { return slurp(dir + "/" + log).find("subscribed") != std::string::npos; }, 30));
  return static_cast<pid_t>(std::atol(slurp(pid_file).c_str()));
}

void end_process(pid_t pid, int sig) {
  ::kill(pid, sig);
  BOOST_REQUIRE(eventually([&] { return ::kill(pid, 0) != 0; }, 30));
}

// A capture of machine `machine` on day `d` (its `# time:` header line).
void write_capture(const std::string& path, double backlash_um, std::uint32_t seed, double d) {
  SimOptions o;
  o.radius_mm = 10;
  o.feed_mm_min = 3000;
  o.servo_hz = 500;
  o.seed = seed;
  EffectValues inject;
  inject["backlash_x"]["um"] = backlash_um;
  Trajectory traj;
  std::string err;
  BOOST_REQUIRE_MESSAGE(simulate(o, inject, traj, err), err);
  traj.header.time = day_iso(d);
  BOOST_REQUIRE_MESSAGE(write_trajectory_csv(path, traj, err), err);
}

// The results waiting in a queue folder (history/mqtt.h: NNNNNNNNNNNN.json).
std::size_t queued(const std::string& queue_dir) {
  std::size_t n = 0;
  if (DIR* d = ::opendir(queue_dir.c_str())) {
    while (dirent* e = ::readdir(d)) {
      const std::string name = e->d_name;
      n += name.size() == 17 && name.compare(12, 5, ".json") == 0 ? 1 : 0;
    }
    ::closedir(d);
  }
  return n;
}

std::vector<std::string> times_in(const std::string& db, const std::string& dir) {
  Outcome o = run_circdiag("history list --db " + db + " --json", dir);
  BOOST_REQUIRE_MESSAGE(o.exit_code == 0, o.err);
  std::vector<std::string> times;
  const JsonValue list = json_of(o.out);
  for (const JsonValue& r : list.find("results")->items) times.push_back(r.string_or("time", ""));
  return times;
}

}  // namespace

BOOST_AUTO_TEST_CASE(broker_stopped_while_20_results_are_made_all_arrive_once_in_order) {
  const std::string dir = fresh_dir("mqtt_broker_down");
  const std::string db = fresh_database("broker_down");
  auto m = mqtt_state();
  write_text(dir + "/machine.ini", "[CIRCDIAG]\nMACHINE_NAME = mill-7\nCIRCULARITY_UM = 40\nMQTT_URL = " + m["URL"] +
                                       "\nMQTT_CREDENTIALS = " + m["CREDENTIALS"] + "\n");
  Collector guard;
  const pid_t collector = guard.pid = start_collector(db, dir, "collector.log");
  broker("pause");
  // 20 tests on the machine, each a circle_diag run (--replay: no HAL):
  // each finishes with its result on disk, the broker away.
  for (int i = 0; i < 20; ++i) {
    const std::string csv = dir + "/capture-" + std::to_string(i) + ".csv";
    write_capture(csv, 4 + 0.1 * i, 50 + static_cast<std::uint32_t>(i), i);
    const std::string cmd = std::string(CIRCLE_DIAG_BINARY) + " --replay " + csv + " --results " + dir +
                            "/results --ini " + dir + "/machine.ini > /dev/null 2>> " + dir + "/circle_diag.log";
    BOOST_REQUIRE_MESSAGE(std::system(cmd.c_str()) == 0, slurp(dir + "/circle_diag.log"));
  }
  BOOST_TEST(queued(dir + "/results/mqtt-queue") == 20u);  // all kept on disk
  BOOST_TEST(pg_count(db, "results") == 0);
  broker("resume");
  // The next result's publisher sends the 20 in order, then its own.
  const std::string csv = dir + "/capture-20.csv";
  write_capture(csv, 6.5, 70, 20);
  BOOST_REQUIRE(std::system((std::string(CIRCLE_DIAG_BINARY) + " --replay " + csv + " --results " + dir +
                             "/results --ini " + dir + "/machine.ini > /dev/null 2>> " + dir + "/circle_diag.log")
                                .c_str()) == 0);
  BOOST_TEST(eventually([&] { return pg_count(db, "results") == 21; }), slurp(dir + "/collector.log"));
  // A --replay circle_diag awaits the collector's confirmations for its
  // drain (3 s) only: a confirmation that comes later leaves its result
  // queued for the next publisher of that queue, which sends it again (and
  // the collector stores it once). Be that next publisher when some are left.
  if (queued(dir + "/results/mqtt-queue") != 0u) {
    const Outcome again = run_circdiag("history publish " + dir + "/results/latest.json --queue " + dir +
                                           "/results/mqtt-queue --mqtt " + m["URL"] + " --credentials " +
                                           m["CREDENTIALS"] + " --wait 60 --confirm-wait 60",
                                       dir);
    BOOST_TEST(again.exit_code == 0, again.err);
  }
  BOOST_TEST(queued(dir + "/results/mqtt-queue") == 0u);
  BOOST_TEST(pg_count(db, "results") == 21);  // the resent ones stored once
  const std::vector<std::string> times = times_in(db, dir);
  BOOST_REQUIRE(times.size() == 21u);
  for (int i = 0; i < 21; ++i) BOOST_TEST(times[static_cast<std::size_t>(i)] == day_iso(i));
  end_process(collector, SIGTERM);
  guard.pid = 0;
}

BOOST_AUTO_TEST_CASE(collector_killed_and_restarted_no_duplicate_no_gap) {
  const std::string dir = fresh_dir("mqtt_collector_killed");
  const std::string db = fresh_database("collector_killed");
  auto m = mqtt_state();
  std::string batch1, batch2;
  for (int i = 0; i < 20; ++i) {
    const std::string f = dir + "/r" + std::to_string(i) + ".json";
    write_text(f, simulated_result(3 + 0.05 * i, 300 + static_cast<std::uint32_t>(i), "lathe-3", day_iso(i)));
    (i < 10 ? batch1 : batch2) += " " + f;
  }
  const std::string publish = " --mqtt " + m["URL"] + " --credentials " + m["CREDENTIALS"] + " --queue " + dir + "/queue";
  Collector guard;
  pid_t collector = guard.pid = start_collector(db, dir, "collector.log");
  Outcome first = run_circdiag("history publish" + batch1 + publish, dir);
  BOOST_REQUIRE_MESSAGE(first.exit_code == 0, first.err);
  BOOST_REQUIRE(eventually([&] { return pg_count(db, "results") == 10; }));
  end_process(collector, SIGKILL);  // no goodbye: its session stays on the broker
  guard.pid = 0;
  // While it is dead: with the broker (exit 0), kept in the queue until a collector confirms them.
  Outcome second = run_circdiag("history publish" + batch2 + publish + " --confirm-wait 0", dir);
  BOOST_REQUIRE_MESSAGE(second.exit_code == 0, second.err);
  BOOST_TEST(queued(dir + "/queue") == 10u);
  // And the first ten once more (a publisher that retried): stored once.
  BOOST_REQUIRE(run_circdiag("history publish" + batch1 + publish + " --confirm-wait 0", dir).exit_code == 0);
  collector = guard.pid = start_collector(db, dir, "collector.log");
  BOOST_TEST(eventually([&] { return pg_count(db, "results") >= 20; }), slurp(dir + "/collector.log"));
  const std::vector<std::string> times = times_in(db, dir);
  BOOST_REQUIRE(times.size() == 20u);  // no duplicate
  for (int i = 0; i < 20; ++i) BOOST_TEST(times[static_cast<std::size_t>(i)] == day_iso(i));  // no gap
  end_process(collector, SIGTERM);
  guard.pid = 0;
}

// QoS 1's window: Paho acknowledges a message before the collector has
// stored it. A lock on `results` held by the test stops the collector after
// it has the message and before its commit (deterministic: the test waits
// for its backend to wait on the lock); killed there, the broker has
// nothing left for it, but the publisher keeps each result until the
// collector's confirmation (circdiag/<machine>/stored) and sends it again
// when a collector comes online.
BOOST_AUTO_TEST_CASE(collector_killed_between_the_brokers_delivery_and_its_commit_loses_nothing) {
  const std::string dir = fresh_dir("mqtt_commit_window");
  const std::string db = fresh_database("commit_window");
  auto m = mqtt_state();
  std::vector<std::string> files;
  for (int i = 0; i < 5; ++i) {
    files.push_back(dir + "/r" + std::to_string(i) + ".json");
    write_text(files.back(), simulated_result(3 + 0.1 * i, 500 + static_cast<std::uint32_t>(i), "mill-9", day_iso(i)));
  }
  const std::string publish = " --mqtt " + m["URL"] + " --credentials " + m["CREDENTIALS"] + " --queue " + dir + "/queue";
  Collector guard;
  pid_t collector = guard.pid = start_collector(db, dir, "collector.log");
  // The first result confirmed: the file leaves the queue only then (and the collector's database is open).
  Outcome first = run_circdiag("history publish " + files[0] + publish, dir);
  BOOST_REQUIRE_MESSAGE(first.exit_code == 0, first.err);
  BOOST_TEST(pg_count(db, "results") == 1);
  BOOST_TEST(queued(dir + "/queue") == 0u);

  PGconn* lock = PQconnectdb(db.c_str());
  BOOST_REQUIRE_MESSAGE(PQstatus(lock) == CONNECTION_OK, PQerrorMessage(lock));
  PGresult* r = PQexec(lock, "BEGIN; LOCK TABLE results IN ACCESS EXCLUSIVE MODE");
  BOOST_REQUIRE_MESSAGE(PQresultStatus(r) == PGRES_COMMAND_OK, PQresultErrorMessage(r));
  PQclear(r);
  // The other four by one publisher that stays (up to 60 s) for their confirmations.
  const std::string cmd = "(" + std::string(CIRCDIAG_BINARY) + " history publish " + files[1] + " " + files[2] + " " +
                          files[3] + " " + files[4] + publish + " --wait 60 --confirm-wait 60 > " + dir +
                          "/publish.out 2> " + dir + "/publish.err; echo $? > " + dir + "/publish.rc) &";
  BOOST_REQUIRE(std::system(cmd.c_str()) == 0);
  // The collector has the second result from the broker (acknowledged) and waits on the lock.
  BOOST_REQUIRE(eventually([&] { return pg_waiting_on_lock(db) == 1; }, 30));
  end_process(collector, SIGKILL);
  guard.pid = 0;
  r = PQexec(lock, "ROLLBACK");
  PQclear(r);
  PQfinish(lock);
  BOOST_TEST(pg_count(db, "results") == 1);          // its transaction never committed
  BOOST_TEST(queued(dir + "/queue") == 4u);          // nothing confirmed: all four kept
  BOOST_TEST(slurp(dir + "/publish.rc").empty());    // the publisher still waits

  collector = guard.pid = start_collector(db, dir, "collector.log");
  BOOST_REQUIRE(eventually([&] { return !slurp(dir + "/publish.rc").empty(); }, 60));
  BOOST_TEST(std::atoi(slurp(dir + "/publish.rc").c_str()) == 0, slurp(dir + "/publish.err"));
  BOOST_TEST(queued(dir + "/queue") == 0u);  // every one confirmed
  const std::vector<std::string> times = times_in(db, dir);
  BOOST_REQUIRE(times.size() == 5u);  // each once
  for (int i = 0; i < 5; ++i) BOOST_TEST(times[static_cast<std::size_t>(i)] == day_iso(i));  // in order, no gap
  // The fleet's summary counted each result once too (a result sent again adds nothing).
  BOOST_TEST(pg_count(db, "series WHERE machine = 'mill-9' AND effect = 'backlash_x' AND points = 5") == 1);
  end_process(collector, SIGTERM);
  guard.pid = 0;
}

BOOST_AUTO_TEST_CASE(postgresql_down_the_collector_retries_and_drops_nothing) {
  const std::string dir = fresh_dir("mqtt_pg_down");
  const std::string db = fresh_database("pg_down");
  auto m = mqtt_state();
  std::string files;
  for (int i = 0; i < 5; ++i) {
    const std::string f = dir + "/r" + std::to_string(i) + ".json";
    write_text(f, simulated_result(5, 400 + static_cast<std::uint32_t>(i), "mill-2", day_iso(i)));
    files += " " + f;
  }
  Collector guard;
  const pid_t collector = guard.pid = start_collector(db, dir, "collector.log");
  database("pause");
  Outcome sent = run_circdiag("history publish" + files + " --mqtt " + m["URL"] + " --credentials " + m["CREDENTIALS"] +
                                  " --queue " + dir + "/queue", dir);
  BOOST_TEST(sent.exit_code == 0, sent.err);
  BOOST_TEST(eventually([&] { return slurp(dir + "/collector.log").find("retrying") != std::string::npos; }));
  database("resume");
  BOOST_TEST(eventually([&] { return pg_count(db, "results") == 5; }), slurp(dir + "/collector.log"));
  end_process(collector, SIGTERM);
  guard.pid = 0;
  BOOST_TEST(times_in(db, dir).size() == 5u);
}

BOOST_AUTO_TEST_CASE(credentials_from_a_file_or_the_environment_never_the_command_line) {
  const std::string dir = fresh_dir("mqtt_credentials");
  const std::string db = "sqlite://" + dir + "/h.db";
  auto m = mqtt_state();
  write_text(dir + "/r.json", simulated_result(4, 1, "mill-5", day_iso(0)));
  const std::string url = m["URL"];
  const std::string with_password = "tcp://circdiag:secret@127.0.0.1:" + m["PORT"];
  for (const std::string& args : {"history collect --mqtt " + with_password + " --db " + db,
                                  "history publish " + dir + "/r.json --queue " + dir + "/q --mqtt " + with_password}) {
    Outcome o = run_circdiag(args, dir);
    BOOST_TEST(o.exit_code == 2, args);
    BOOST_TEST(one_line(o.err), o.err);
  }
  // A credentials file others can read is refused.
  write_text(dir + "/open-credentials", slurp(m["CREDENTIALS"]));
  ::chmod((dir + "/open-credentials").c_str(), 0644);
  Outcome open = run_circdiag("history publish " + dir + "/r.json --queue " + dir + "/q --mqtt " + url +
                                  " --credentials " + dir + "/open-credentials", dir);
  BOOST_TEST(open.exit_code == 2);
  BOOST_TEST(open.err.find("chmod 600") != std::string::npos, open.err);
  // Without credentials the broker refuses: the result stays queued.
  Outcome anonymous = run_circdiag("history publish " + dir + "/r.json --queue " + dir + "/q --wait 1 --mqtt " + url, dir);
  BOOST_TEST(anonymous.exit_code == 2);
  BOOST_TEST(queued(dir + "/q") == 1u);
  // From the environment: sent (the queued copy and the new one; the same result).
  const std::string creds = slurp(m["CREDENTIALS"]);
  const std::string user = creds.substr(9, creds.find('\n') - 9);
  const std::string pass = creds.substr(creds.find("password=") + 9, creds.find('\n', creds.find("password=")) - creds.find("password=") - 9);
  ::setenv("CIRCDIAG_MQTT_USERNAME", user.c_str(), 1);
  ::setenv("CIRCDIAG_MQTT_PASSWORD", pass.c_str(), 1);
  // No collector here: exit 0 once the broker has both, kept until a collector confirms them.
  Outcome sent = run_circdiag("history publish " + dir + "/r.json --queue " + dir + "/q --confirm-wait 0 --mqtt " + url, dir);
  ::unsetenv("CIRCDIAG_MQTT_USERNAME");
  ::unsetenv("CIRCDIAG_MQTT_PASSWORD");
  BOOST_TEST(sent.exit_code == 0, sent.err);
  BOOST_TEST(queued(dir + "/q") == 2u);
}

BOOST_AUTO_TEST_CASE(a_series_from_circle_diag_goes_through_the_broker_into_postgresql_linked_to_its_tests) {
  const std::string dir = fresh_dir("mqtt_series");
  const std::string db = fresh_database("series_broker");
  auto m = mqtt_state();
  write_text(dir + "/machine.ini", "[CIRCDIAG]\nMACHINE_NAME = mill-9\nCIRCULARITY_UM = 100\nMQTT_URL = " + m["URL"] +
                                       "\nMQTT_CREDENTIALS = " + m["CREDENTIALS"] + "\n");
  // The three tests of a series (R 30, F 1500; ZX and YZ 220° arcs, fixed seeds), made by `circdiag simulate`.
  const char* const planes[3] = {"XY", "ZX", "YZ"};
  const std::string inject[3] = {"backlash_x=8,backlash_y=5,squareness=20", "backlash_z=10,backlash_x=8,squareness=-30",
                                 "backlash_y=5,backlash_z=10,squareness=40"};
  std::string replays;
  for (int k = 0; k < 3; ++k) {
    const std::string csv = dir + "/" + planes[k] + ".csv";
    const Outcome sim = run_circdiag("simulate --radius 30 --feed 1500 --inject '" + inject[k] + "' --seed " +
                                         std::to_string(61 + k) + " --plane " + planes[k] +
                                         (k ? " --arc=-20:220" : "") + " -o " + csv,
                                     dir);
    BOOST_REQUIRE_MESSAGE(sim.exit_code == 0, sim.err);
    replays += " --replay " + csv;
  }
  Collector guard;
  const pid_t collector = guard.pid = start_collector(db, dir, "collector.log");
  // circle_diag analyses the three as one series (as a program run of SERIES_TESTS = 3) and
  // publishes each test's result and the series' through its disk queue.
  const std::string cmd = std::string(CIRCLE_DIAG_BINARY) + replays + " --results " + dir + "/results --ini " + dir +
                          "/machine.ini > " + dir + "/status.out 2>> " + dir + "/circle_diag.log";
  BOOST_REQUIRE_MESSAGE(std::system(cmd.c_str()) == 0, slurp(dir + "/circle_diag.log") + slurp(dir + "/status.out"));
  BOOST_TEST(eventually([&] { return pg_count(db, "results") == 4; }), slurp(dir + "/collector.log"));
  // Confirmations after circle_diag's 3 s drain: be the queue's next publisher (as above).
  if (queued(dir + "/results/mqtt-queue") != 0u) {
    const Outcome again = run_circdiag("history publish " + dir + "/results/latest-series.json --queue " + dir +
                                           "/results/mqtt-queue --mqtt " + m["URL"] + " --credentials " +
                                           m["CREDENTIALS"] + " --wait 60 --confirm-wait 60",
                                       dir);
    BOOST_TEST(again.exit_code == 0, again.err);
  }
  BOOST_TEST(queued(dir + "/results/mqtt-queue") == 0u);
  BOOST_TEST(pg_count(db, "results") == 4);  // three tests and the series, each once
  BOOST_TEST(pg_count(db, "results WHERE kind = 'series' AND machine = 'mill-9' AND plane = 'XY+ZX+YZ'") == 1);
  // The series is the file circle_diag wrote, keyed by its hash; its tests linked by the ids it names.
  const std::string series_id = history::content_hash(slurp(dir + "/results/latest-series.json"));
  BOOST_TEST(pg_count(db, "results WHERE id = '" + series_id + "'") == 1);
  BOOST_TEST(pg_count(db, "series_member_results WHERE series_id = '" + series_id + "'") == 3);
  // Its joint values are the trends' points; the tests' own values of them are not.
  struct Want {
    const char* effect;
    double value;
  };
  for (const Want& w : {Want{"squareness_zx", -30}, Want{"squareness_yz", 40}, Want{"backlash_z", 10}}) {
    const Outcome t = run_circdiag("history trend --db " + db + " --machine mill-9 --effect " + w.effect + " --json", dir);
    BOOST_REQUIRE_MESSAGE(t.exit_code == 0, t.err);
    const JsonValue j = json_of(t.out);
    BOOST_TEST(j.number_or("points", 0) == 1, w.effect);
    const double v = j.find("values")->items.at(0).number_or("value", NAN);
    BOOST_TEST(std::fabs(v - w.value) < 0.15 * std::fabs(w.value), w.effect << " " << v << " (injected " << w.value << ")");
  }
  end_process(collector, SIGTERM);
  guard.pid = 0;
}
