// make bench: 200 machines x 500 results through a real mosquitto into
// PostgreSQL (issue 17): each machine's Publisher (circle_diag's own: the
// disk queue, QoS 1, the retained verdict) on its own connection, one
// `circdiag history collect` storing them; results/s from the first queued
// result to the collector's exit after the last one stored.
//   circdiag_bench_broker OUT_DIR MQTT_URL CREDENTIALS_FILE postgresql://...
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "bench_results.h"
#include "mqtt.h"
#include "store.h"

using namespace circdiag::history;
using namespace bench;

namespace {

// `circdiag history collect` until `count` are stored; its stderr on `log`.
pid_t start_collector(const std::string& mqtt, const std::string& credentials, const std::string& db,
                      std::size_t count, int& log) {
  int fds[2];
  if (::pipe(fds) != 0) return -1;
  const pid_t pid = ::fork();
  if (pid == 0) {
    ::dup2(fds[1], 2);
    ::close(fds[0]);
    const std::string n = std::to_string(count);
    ::execl(CIRCDIAG_BINARY, CIRCDIAG_BINARY, "history", "collect", "--mqtt", mqtt.c_str(), "--credentials",
            credentials.c_str(), "--db", db.c_str(), "--client-id", "circdiag-bench", "--max-messages", n.c_str(),
            static_cast<char*>(nullptr));
    ::_exit(127);
  }
  ::close(fds[1]);
  log = fds[0];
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
  if (argc != 5) {
    std::fprintf(stderr, "usage: circdiag_bench_broker OUT_DIR MQTT_URL CREDENTIALS_FILE postgresql://...\n");
    return 2;
  }
  const std::string out = argv[1], mqtt = argv[2], credentials = argv[3], db = argv[4];
  const std::size_t total = static_cast<std::size_t>(kMachines) * kResults;
  int log = -1;
  const pid_t collector = start_collector(mqtt, credentials, db, total, log);
  if (collector < 0 || !wait_subscribed(log)) return 1;
  std::string err;
  MqttSettings settings;
  if (!mqtt_settings(mqtt, credentials, settings, err)) {
    std::fprintf(stderr, "bench_broker: %s\n", err.c_str());
    return 1;
  }
  std::mt19937 rng(7);
  const auto t0 = std::chrono::steady_clock::now();
  std::vector<std::unique_ptr<Publisher>> machines;
  for (int m = 0; m < kMachines; ++m) {
    MqttSettings s = settings;
    s.client_id = "bench-machine-" + std::to_string(m);
    machines.push_back(std::make_unique<Publisher>(out + "/queue-" + std::to_string(m), s));
  }
  // Round by round, as the machines' tests come: every machine's k-th result, then the next.
  for (int k = 0; k < kResults; ++k)
    for (int m = 0; m < kMachines; ++m)
      if (!machines[m]->enqueue(result_json(m, k, rng), err)) {
        std::fprintf(stderr, "bench_broker: %s\n", err.c_str());
        ::kill(collector, SIGTERM);
        return 1;
      }
  const double queued_ms = ms_since(t0);
  int status = 0;
  ::waitpid(collector, &status, 0);
  const double stored_ms = ms_since(t0);
  machines.clear();
  auto store = open_store(db, true, err);
  std::vector<ResultRecord> rows;
  if (!store || !store->list({}, rows, err)) {
    std::fprintf(stderr, "bench_broker: %s\n", err.c_str());
    return 1;
  }
  std::printf("%-44s %10.0f results/s  (%zu of %zu in PostgreSQL, %d publishers, all queued after %.0f ms%s)\n",
              "MQTT broker -> collector -> PostgreSQL", rows.size() / (stored_ms / 1000), rows.size(), total,
              kMachines, queued_ms, WIFEXITED(status) && WEXITSTATUS(status) == 0 ? "" : ", collector FAILED");
  return rows.size() == total ? 0 : 1;
}
