// make bench: 200 machines x N results (scripts/bench: 25, 5 000 in all)
// through a real mosquitto into PostgreSQL (issue 17). Each machine is its
// own process, as on the shop floor: `circdiag history publish` of its
// results folder (circle_diag's Publisher: the disk queue, QoS 1, the
// retained verdict, one connection, each file kept until the collector
// confirms it stored); one `circdiag history collect` stores them all.
// results/s from the publishers' start to the collector's exit after the
// last one stored.
//   circdiag_bench_broker OUT_DIR MQTT_URL CREDENTIALS_FILE postgresql://... [RESULTS_PER_MACHINE]
#include <fcntl.h>
#include <signal.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <string>
#include <vector>

#include "bench_results.h"
#include "store.h"

using namespace circdiag::history;
using namespace bench;

namespace {

// `args` run as a child with stdout (and stderr unless `err_pipe`) on /dev/null.
pid_t spawn(const std::vector<std::string>& args, int* err_pipe) {
  int fds[2] = {-1, -1};
  if (err_pipe && ::pipe(fds) != 0) return -1;
  const pid_t pid = ::fork();
  if (pid == 0) {
    const int null = ::open("/dev/null", O_WRONLY);
    ::dup2(null, 1);
    ::dup2(err_pipe ? fds[1] : null, 2);
    if (err_pipe) ::close(fds[0]);
    std::vector<char*> argv;
    for (const std::string& a : args) argv.push_back(const_cast<char*>(a.c_str()));
    argv.push_back(nullptr);
    ::execv(argv[0], argv.data());
    ::_exit(127);
  }
  if (err_pipe) {
    ::close(fds[1]);
    *err_pipe = fds[0];
  }
  return pid;
}

// Reads the collector's stderr up to the line that says it is subscribed.
bool wait_subscribed(int log) {
  std::string text;
  char buf[256];
  for (ssize_t n; (n = ::read(log, buf, sizeof buf)) > 0;) {
    text.append(buf, static_cast<std::size_t>(n));
    if (text.find("subscribed to") != std::string::npos) return true;
  }
  std::fprintf(stderr, "bench_broker: the collector did not subscribe: %s", text.c_str());
  return false;
}

}  // namespace

int main(int argc, char** argv) {
  std::setvbuf(stdout, nullptr, _IOLBF, 0);
  if (argc != 5 && argc != 6) {
    std::fprintf(stderr, "usage: circdiag_bench_broker OUT_DIR MQTT_URL CREDENTIALS_FILE postgresql://... [N]\n");
    return 2;
  }
  const std::string out = argv[1], mqtt = argv[2], credentials = argv[3], db = argv[4];
  const int per_machine = argc == 6 ? std::atoi(argv[5]) : kResults;
  if (per_machine < 1 || per_machine > kResults) return 2;
  const std::size_t total = static_cast<std::size_t>(kMachines) * per_machine;
  // Every machine's results folder, written before the clock starts.
  std::mt19937 rng(7);
  std::vector<std::vector<std::string>> commands(kMachines);
  for (int m = 0; m < kMachines; ++m) {
    const std::string dir = out + "/machine-" + std::to_string(m);
    ::mkdir(dir.c_str(), 0755);
    commands[m] = {CIRCDIAG_BINARY, "history", "publish"};
    for (int k = 0; k < per_machine; ++k) commands[m].push_back(dir + "/r" + std::to_string(1000 + k) + ".json");
    commands[m].insert(commands[m].end(), {"--mqtt", mqtt, "--credentials", credentials, "--queue",
                                           dir + "/mqtt-queue", "--wait", "3600", "--confirm-wait", "3600"});
  }
  for (int k = 0; k < per_machine; ++k)
    for (int m = 0; m < kMachines; ++m) std::ofstream(commands[m][3 + k]) << result_json(m, k, rng);
  int log = -1;
  const std::string n = std::to_string(total);
  const pid_t collector = spawn({CIRCDIAG_BINARY, "history", "collect", "--mqtt", mqtt, "--credentials", credentials,
                                 "--db", db, "--client-id", "circdiag-bench", "--max-messages", n},
                                &log);
  if (collector < 0 || !wait_subscribed(log)) return 1;
  const auto t0 = std::chrono::steady_clock::now();
  std::vector<pid_t> publishers;
  for (const auto& c : commands) publishers.push_back(spawn(c, nullptr));
  int failed = 0;
  for (pid_t p : publishers) {
    int status = 0;
    ::waitpid(p, &status, 0);
    failed += !(WIFEXITED(status) && WEXITSTATUS(status) == 0);
  }
  const double published_ms = ms_since(t0);
  int status = 0;
  ::waitpid(collector, &status, 0);
  const double stored_ms = ms_since(t0);
  std::string err;
  auto store = open_store(db, true, err);
  std::vector<ResultRecord> rows;
  if (!store || !store->list({}, rows, err)) {
    std::fprintf(stderr, "bench_broker: %s\n", err.c_str());
    return 1;
  }
  std::printf("%-44s %10.0f results/s  (%zu of %zu in PostgreSQL in %.0f s; %d publisher processes, all confirmed "
              "after %.0f s%s)\n",
              "MQTT broker -> collector -> PostgreSQL", rows.size() / (stored_ms / 1000), rows.size(), total,
              stored_ms / 1000, kMachines, published_ms / 1000,
              failed ? (", " + std::to_string(failed) + " publishers FAILED").c_str() : "");
  return rows.size() == total && !failed ? 0 : 1;
}
