// Results over MQTT (docs/fleet.md, "A plant"): circle_diag publishes each
// result through a queue on disk, so that nothing is lost while the broker
// is away and the machine's gate never waits for the network; the
// collector subscribes and writes the history database. Eclipse Paho's C
// client (Debian libpaho-mqtt-dev); QoS 1; the latest verdict retained.
#pragma once
#include <atomic>
#include <condition_variable>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

namespace circdiag::history {

struct MqttSettings {
  std::string url;        // tcp://host:port, or ssl://host:port (TLS)
  std::string username, password;
  std::string ca_file;    // TLS: the broker's CA (CIRCDIAG_MQTT_CA_FILE)
  std::string client_id;
};

// Credentials never come from a command line: from a file of lines
// `username=...` / `password=...` (readable by its owner only), else from
// CIRCDIAG_MQTT_USERNAME / CIRCDIAG_MQTT_PASSWORD. A URL with user:password@
// is refused. False with one line.
bool mqtt_settings(const std::string& url, const std::string& credentials_file, MqttSettings& out,
                   std::string& error);

// circdiag/<machine>/result and .../verdict; '/', '+', '#' and control
// bytes of the machine name become '_'.
std::string result_topic(const std::string& machine);
std::string verdict_topic(const std::string& machine);

// The queue: one file per result, `<12-digit sequence>.json`, written
// atomically; sent and removed oldest first.
class ResultQueue {
 public:
  explicit ResultQueue(std::string dir) : dir_(std::move(dir)) {}
  bool push(const std::string& json, std::string& error);
  std::vector<std::string> pending() const;  // file names, oldest first
  const std::string& dir() const { return dir_; }

 private:
  std::string dir_;
  std::mutex mutex_;
  unsigned long long next_ = 0;
};

// Sends the queue in order on its own thread: connect, publish QoS 1, wait
// for the broker's acknowledgement, publish the verdict retained, remove
// the file; on any failure wait (0.2 s doubling to 5 s) and retry.
class Publisher {
 public:
  Publisher(std::string queue_dir, MqttSettings settings);
  // Stops the thread: what is queued is sent for up to 3 s while the
  // broker answers; what is left stays on disk for the next publisher.
  ~Publisher();
  bool enqueue(const std::string& json, std::string& error);  // a local file write; never the network
  void wake();
  std::size_t sent() const { return sent_; }
  std::string last_error() const;

 private:
  void run();
  ResultQueue queue_;
  MqttSettings settings_;
  std::atomic<bool> stop_{false}, draining_{false};
  std::atomic<std::size_t> sent_{0};
  mutable std::mutex mutex_;
  std::condition_variable cv_;
  bool woken_ = false;
  std::string last_error_;
  std::thread thread_;
};

// circle_diag's one call where a result is written: queues `json` in
// RESULTS/mqtt-queue and wakes the process's publisher (started on first
// use for `url`). No url: nothing. Never blocks on the network; a fault is
// returned as one line (the result files are written already).
bool publish_result(const std::string& results_dir, const std::string& url, const std::string& credentials_file,
                    const std::string& json, std::string& error);

struct CollectOptions {
  MqttSettings mqtt;
  std::string db_url;
  std::size_t max_messages = 0;  // stop after this many stored (0: run until SIGTERM/SIGINT)
  double idle_exit_s = 0;        // stop after this long without a message (0: never)
};
// The collector: a persistent session (clean session off, fixed client id)
// subscribed to circdiag/+/result at QoS 1; each message is stored
// (idempotent by its hash) before the next is read; a database fault is
// retried every 0.5 s with the message held. Returns the exit code.
int collect(const CollectOptions& options, std::ostream& log);

}  // namespace circdiag::history
