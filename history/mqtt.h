// Results over MQTT (docs/fleet.md, "A plant"): circle_diag publishes each
// result through a queue on disk, so that nothing is lost while the broker
// is away and the machine's gate never waits for the network; the
// collector subscribes and writes the history database. Eclipse Paho's C
// client (Debian libpaho-mqtt-dev); QoS 1; the latest verdict retained.
#pragma once
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <map>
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

// circdiag/<machine>/result, .../verdict and .../stored (the collector's
// confirmation: the result's id after its commit); '/', '+', '#' and
// control bytes of the machine name become '_'.
std::string result_topic(const std::string& machine);
std::string verdict_topic(const std::string& machine);
std::string stored_topic(const std::string& machine);
// The collector says it is up (its client id), once it has read what its
// session held: publishers then send again what is still unconfirmed.
constexpr const char* kCollectorOnlineTopic = "circdiag/collector/online";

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

// Sends the queue in order on its own thread: connect, subscribe to the
// machine's `stored` topic, publish QoS 1 and the verdict retained, wait
// for the broker's acknowledgements; on any failure wait (0.2 s doubling
// to 5 s) and retry. A file is removed only when the collector confirms
// that the result is in the database (its id on `stored`): a result the
// broker acknowledged but no collector stored (a collector killed before
// its commit) is sent again when a collector comes online, on a
// reconnection, and after kResendAfter_s (doubling to 16x) without a
// confirmation. The collector stores a result once (its hash).
class Publisher {
 public:
  static constexpr double kResendAfter_s = 60;
  Publisher(std::string queue_dir, MqttSettings settings);
  // Stops the thread: for up to drain_s (3 s unless set) what is queued is
  // sent and confirmations awaited while the broker answers; what is left
  // stays on disk for the next publisher, which sends it again.
  ~Publisher();
  bool enqueue(const std::string& json, std::string& error);  // a local file write; never the network
  void wake();
  void set_drain_s(double seconds) { drain_s_ = seconds; }
  std::size_t sent() const { return sent_; }            // acknowledged by the broker (each file once)
  std::size_t confirmed() const { return confirmed_; }  // stored, confirmed by the collector, removed
  std::size_t unacknowledged() const;                   // queued files the broker has not acknowledged
  std::string last_error() const;

 private:
  struct InFlight {
    std::string id;
    bool acknowledged = false;
    int sends = 0;
    std::chrono::steady_clock::time_point due;  // send again from then on
  };
  void run();
  static int on_message(void* self, char* topic, int topic_len, void* message);
  static void on_connection_lost(void* self, char* cause);
  ResultQueue queue_;
  MqttSettings settings_;
  std::atomic<bool> stop_{false}, draining_{false};
  std::atomic<double> drain_s_{3};
  std::atomic<std::size_t> sent_{0}, confirmed_{0};
  mutable std::mutex mutex_;
  std::condition_variable cv_;
  bool woken_ = false;
  std::string last_error_;
  // Under mutex_: what the broker's thread hands over, and the files in flight.
  std::vector<std::string> confirmations_;  // ids seen on `stored`
  bool resend_all_ = false;                 // a collector came online, or the connection was lost
  std::map<std::string, InFlight> in_flight_;  // by file name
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
  std::size_t max_messages = 0;  // stop after this many new results stored (0: run until SIGTERM/SIGINT)
  double idle_exit_s = 0;        // stop after this long without a message (0: never)
};
// The collector: a persistent session (clean session off, fixed client id)
// subscribed to circdiag/+/result at QoS 1; each message is stored
// (idempotent by its hash) before the next is read, then its id published
// on the machine's `stored` topic (QoS 1); a database fault is retried
// every 0.5 s with the message held. The first time it is idle after a
// connection it publishes kCollectorOnlineTopic. Returns the exit code.
int collect(const CollectOptions& options, std::ostream& log);

}  // namespace circdiag::history
