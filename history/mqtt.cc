#include "mqtt.h"

#include <MQTTClient.h>
#include <dirent.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <memory>
#include <ostream>
#include <sstream>

#include "effect.h"
#include "record.h"
#include "store.h"
#include "trajectory.h"

namespace circdiag::history {

namespace {

std::atomic<bool> g_collect_stop{false};
void on_stop_signal(int) { g_collect_stop = true; }

std::string env_or(const char* name, const std::string& fallback) {
  const char* v = std::getenv(name);
  return v && *v ? v : fallback;
}

std::string topic_part(const std::string& machine) {
  std::string t = machine.empty() ? "unknown" : machine;
  for (char& c : t)
    if (c == '/' || c == '+' || c == '#' || static_cast<unsigned char>(c) < 32) c = '_';
  return t;
}

bool queue_name(const std::string& name) {
  if (name.size() != 17 || name.compare(12, 5, ".json") != 0) return false;
  return std::all_of(name.begin(), name.begin() + 12, [](char c) { return c >= '0' && c <= '9'; });
}

// Paho's connect options from the settings (the strings must outlive the call).
struct ConnectOptions {
  MQTTClient_connectOptions conn = MQTTClient_connectOptions_initializer;
  MQTTClient_SSLOptions ssl = MQTTClient_SSLOptions_initializer;
  explicit ConnectOptions(const MqttSettings& s, bool clean_session) {
    conn.keepAliveInterval = 20;
    conn.cleansession = clean_session ? 1 : 0;
    conn.connectTimeout = 3;
    if (!s.username.empty()) conn.username = s.username.c_str();
    if (!s.password.empty()) conn.password = s.password.c_str();
    if (s.url.rfind("ssl://", 0) == 0) {
      if (!s.ca_file.empty()) ssl.trustStore = s.ca_file.c_str();
      ssl.enableServerCertAuth = 1;
      conn.ssl = &ssl;
    }
  }
};

// The broker's refusals (MQTT 3.1.1 CONNACK codes 1-5, Paho's positive
// return codes): the credentials one tells what to fix.
constexpr int kBadCredentials = 4, kNotAuthorized = 5;

std::string paho_error(const char* what, int rc) {
  static const char* const refused[] = {"", "refused: protocol version", "refused: client id",
                                        "refused: server unavailable",
                                        "refused: bad username or password (the credentials file or "
                                        "CIRCDIAG_MQTT_USERNAME/PASSWORD)",
                                        "refused: not authorized (the credentials file or "
                                        "CIRCDIAG_MQTT_USERNAME/PASSWORD)"};
  if (rc >= 1 && rc <= kNotAuthorized) return std::string(what) + ": " + refused[rc];
  return std::string(what) + ": " + MQTTClient_strerror(rc) + " (" + std::to_string(rc) + ")";
}

}  // namespace

bool mqtt_settings(const std::string& url, const std::string& credentials_file, MqttSettings& out,
                   std::string& error) {
  out = MqttSettings{};
  std::string u = url;
  if (u.rfind("mqtt://", 0) == 0) u = "tcp://" + u.substr(7);
  if (u.rfind("mqtts://", 0) == 0) u = "ssl://" + u.substr(8);
  if (u.rfind("tcp://", 0) != 0 && u.rfind("ssl://", 0) != 0) {
    error = "MQTT URL '" + printable_message(url, 80) + "': want tcp://host:port, mqtt://host:port or ssl://host:port";
    return false;
  }
  if (u.find('@') != std::string::npos) {
    error = "the MQTT URL holds credentials; put them in a credentials file or CIRCDIAG_MQTT_USERNAME/PASSWORD";
    return false;
  }
  out.url = u;
  out.ca_file = env_or("CIRCDIAG_MQTT_CA_FILE", "");
  const std::string file = credentials_file.empty() ? env_or("CIRCDIAG_MQTT_CREDENTIALS", "") : credentials_file;
  if (!file.empty()) {
    struct stat st{};
    if (::stat(file.c_str(), &st) != 0 || !S_ISREG(st.st_mode)) {
      error = "MQTT credentials file '" + file + "' cannot be read";
      return false;
    }
    if (st.st_mode & 077) {
      error = "MQTT credentials file '" + file + "' is readable by others (chmod 600 it)";
      return false;
    }
    std::string text;
    if (!read_file_text(file, text, error)) return false;
    std::istringstream lines(text);
    for (std::string line; std::getline(lines, line);) {
      if (!line.empty() && line.back() == '\r') line.pop_back();
      if (line.rfind("username=", 0) == 0) out.username = line.substr(9);
      if (line.rfind("password=", 0) == 0) out.password = line.substr(9);
    }
  } else {
    out.username = env_or("CIRCDIAG_MQTT_USERNAME", "");
    out.password = env_or("CIRCDIAG_MQTT_PASSWORD", "");
  }
  return true;
}

std::string result_topic(const std::string& machine) { return "circdiag/" + topic_part(machine) + "/result"; }
std::string verdict_topic(const std::string& machine) { return "circdiag/" + topic_part(machine) + "/verdict"; }

// ------------------------------------------------------------------- queue
bool ResultQueue::push(const std::string& json, std::string& error) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (next_ == 0) {
    ::mkdir(dir_.c_str(), 0755);
    next_ = 1;
    for (const std::string& name : pending()) next_ = std::max(next_, std::stoull(name.substr(0, 12)) + 1);
  }
  char name[32];
  std::snprintf(name, sizeof name, "%012llu.json", next_);
  if (!write_file_atomic(dir_ + "/" + name, json, error)) return false;
  ++next_;
  return true;
}

std::vector<std::string> ResultQueue::pending() const {
  std::vector<std::string> names;
  if (DIR* d = ::opendir(dir_.c_str())) {
    while (dirent* e = ::readdir(d))
      if (queue_name(e->d_name)) names.push_back(e->d_name);
    ::closedir(d);
  }
  std::sort(names.begin(), names.end());
  return names;
}

// --------------------------------------------------------------- publisher
Publisher::Publisher(std::string queue_dir, MqttSettings settings)
    : queue_(std::move(queue_dir)), settings_(std::move(settings)) {
  if (settings_.client_id.empty()) {
    char host[64] = "host";
    ::gethostname(host, sizeof host - 1);
    settings_.client_id = "circdiag-pub-" + std::string(host) + "-" + std::to_string(::getpid());
  }
  thread_ = std::thread([this] { run(); });
}

Publisher::~Publisher() {
  draining_ = true;
  wake();
  if (thread_.joinable()) thread_.join();
}

bool Publisher::enqueue(const std::string& json, std::string& error) {
  if (!queue_.push(json, error)) return false;
  wake();
  return true;
}

void Publisher::wake() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    woken_ = true;
  }
  cv_.notify_all();
}

std::string Publisher::last_error() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return last_error_;
}

void Publisher::run() {
  std::chrono::steady_clock::time_point drain_end{};
  MQTTClient client = nullptr;
  bool connected = false;
  double backoff_s = 0.2;
  auto pause = [&](double seconds) {
    std::unique_lock<std::mutex> lock(mutex_);
    cv_.wait_for(lock, std::chrono::duration<double>(seconds), [&] { return woken_ || stop_.load(); });
    woken_ = false;
  };
  auto failed = [&](const std::string& e) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      last_error_ = e;
    }
    if (connected) MQTTClient_disconnect(client, 100);
    connected = false;
    if (draining_) stop_ = true;  // leaving, the broker away: the queue waits on disk
    // A new result wakes the wait, but the broker is retried on the backoff.
    const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(backoff_s);
    while (!stop_ && std::chrono::steady_clock::now() < until)
      pause(std::chrono::duration<double>(until - std::chrono::steady_clock::now()).count());
    backoff_s = std::min(backoff_s * 2, 5.0);
  };
  while (!stop_) {
    if (draining_ && drain_end == std::chrono::steady_clock::time_point{})
      drain_end = std::chrono::steady_clock::now() + std::chrono::seconds(3);
    if (draining_ && std::chrono::steady_clock::now() > drain_end) break;
    const std::vector<std::string> files = queue_.pending();
    if (files.empty()) {
      if (draining_) break;
      pause(1.0);
      continue;
    }
    if (!client && MQTTClient_create(&client, settings_.url.c_str(), settings_.client_id.c_str(),
                                     MQTTCLIENT_PERSISTENCE_NONE, nullptr) != MQTTCLIENT_SUCCESS) {
      client = nullptr;
      failed("MQTT: cannot create a client for " + settings_.url);
      continue;
    }
    if (!connected) {
      ConnectOptions options(settings_, true);
      const int rc = MQTTClient_connect(client, &options.conn);
      if (rc != MQTTCLIENT_SUCCESS) {
        failed(paho_error(("MQTT connect " + settings_.url).c_str(), rc));
        continue;
      }
      connected = true;
    }
    for (const std::string& name : files) {
      if (stop_) break;
      const std::string path = queue_.dir() + "/" + name;
      std::string json, e;
      ResultRecord rec;
      bool not_a_result = false;
      if (!read_file_text(path, json, e) || !parse_result(json, "", 0, rec, not_a_result, e)) {
        std::rename(path.c_str(), (path + ".rejected").c_str());  // kept for a person, never sent
        continue;
      }
      // Both messages out, then both acknowledgements awaited: Paho's synchronous
      // wait polls in 100 ms rounds, one round for the two instead of two.
      MQTTClient_deliveryToken result_token = 0, verdict_token = 0;
      int rc = MQTTClient_publish(client, result_topic(rec.machine).c_str(), static_cast<int>(json.size()),
                                  json.data(), 1, 0, &result_token);
      if (rc != MQTTCLIENT_SUCCESS) {
        failed(paho_error("MQTT publish", rc));
        break;
      }
      const std::string verdict = "{\"machine\": \"" + topic_part(rec.machine) + "\", \"time\": \"" + rec.time_utc +
                                  "\", \"ok\": " + (rec.verdict_ok ? "true" : "false") + ", \"id\": \"" + rec.id + "\"}";
      rc = MQTTClient_publish(client, verdict_topic(rec.machine).c_str(), static_cast<int>(verdict.size()),
                              verdict.data(), 1, 1, &verdict_token);
      if (rc == MQTTCLIENT_SUCCESS) rc = MQTTClient_waitForCompletion(client, result_token, 5000);
      if (rc == MQTTCLIENT_SUCCESS) rc = MQTTClient_waitForCompletion(client, verdict_token, 5000);
      if (rc != MQTTCLIENT_SUCCESS) {
        failed(paho_error("MQTT publish", rc));
        break;  // the result goes again: the collector stores it once (its hash)
      }
      ::unlink(path.c_str());
      ++sent_;
      backoff_s = 0.2;
    }
  }
  if (client) {
    if (connected) MQTTClient_disconnect(client, 500);
    MQTTClient_destroy(&client);
  }
}

bool publish_result(const std::string& results_dir, const std::string& url, const std::string& credentials_file,
                    const std::string& json, std::string& error) {
  if (url.empty()) return true;
  // OpenSSL and Paho set up first: their exit handlers then run after the
  // publisher's destructor has stopped its thread (reverse order of
  // registration), never while it still hashes or connects.
  static const bool libraries_ready = [] {
    content_hash("");
    MQTTClient c = nullptr;
    if (MQTTClient_create(&c, "tcp://127.0.0.1:1", "circdiag-init", MQTTCLIENT_PERSISTENCE_NONE, nullptr) ==
        MQTTCLIENT_SUCCESS)
      MQTTClient_destroy(&c);
    return true;
  }();
  (void)libraries_ready;
  static std::mutex mutex;
  static std::unique_ptr<Publisher> publisher;
  std::lock_guard<std::mutex> lock(mutex);
  if (!publisher) {
    MqttSettings settings;
    if (!mqtt_settings(url, credentials_file, settings, error)) return false;
    publisher = std::make_unique<Publisher>(results_dir + "/mqtt-queue", settings);
  }
  return publisher->enqueue(json, error);
}

// --------------------------------------------------------------- collector
int collect(const CollectOptions& o, std::ostream& log) {
  g_collect_stop = false;
  std::signal(SIGTERM, on_stop_signal);
  std::signal(SIGINT, on_stop_signal);
  MqttSettings mqtt = o.mqtt;
  if (mqtt.client_id.empty()) mqtt.client_id = "circdiag-collector";
  MQTTClient client = nullptr;
  if (MQTTClient_create(&client, mqtt.url.c_str(), mqtt.client_id.c_str(), MQTTCLIENT_PERSISTENCE_NONE, nullptr) !=
      MQTTCLIENT_SUCCESS) {
    log << "circdiag: history collect: cannot create an MQTT client for " << mqtt.url << "\n";
    return 2;
  }
  std::unique_ptr<Store> store;
  std::string error, last_logged;
  auto note = [&](const std::string& m) {  // each new fault once, not each retry
    if (m != last_logged) log << "circdiag: history collect: " << printable_message(m, 300) << "\n" << std::flush;
    last_logged = m;
  };
  auto nap = [](double s) {
    for (double t = 0; t < s && !g_collect_stop; t += 0.05) ::usleep(50000);
  };
  bool connected = false;
  double backoff_s = 0.2, idle_s = 0;
  std::size_t stored = 0;
  bool unfitted = false;
  auto last_refit = std::chrono::steady_clock::now();
  while (!g_collect_stop) {
    if (!connected) {
      ConnectOptions options(mqtt, false);
      int rc = MQTTClient_connect(client, &options.conn);
      if (rc == MQTTCLIENT_SUCCESS) rc = MQTTClient_subscribe(client, "circdiag/+/result", 1);
      if (rc == kBadCredentials || rc == kNotAuthorized) {  // no retry fixes these
        log << "circdiag: history collect: " << paho_error(("MQTT connect " + mqtt.url).c_str(), rc) << "\n";
        MQTTClient_destroy(&client);
        return 2;
      }
      if (rc != MQTTCLIENT_SUCCESS) {
        note(paho_error(("MQTT connect " + mqtt.url).c_str(), rc));
        nap(backoff_s);
        backoff_s = std::min(backoff_s * 2, 5.0);
        continue;
      }
      connected = true;
      backoff_s = 0.2;
      note("subscribed to circdiag/+/result on " + mqtt.url);
    }
    char* topic = nullptr;
    int topic_len = 0;
    MQTTClient_message* msg = nullptr;
    const int rc = MQTTClient_receive(client, &topic, &topic_len, &msg, 500);
    if (rc != MQTTCLIENT_SUCCESS && rc != MQTTCLIENT_TOPICNAME_TRUNCATED) {
      note(paho_error("MQTT connection lost", rc));
      MQTTClient_disconnect(client, 100);
      connected = false;
      continue;
    }
    if (!msg) {
      // Idle: the fleet's summaries refitted for what came in (the fleet query would otherwise).
      std::size_t refitted = 0;
      if (unfitted && store && store->refresh_summaries(refitted, error)) unfitted = false;
      idle_s += 0.5;
      if (o.idle_exit_s > 0 && idle_s >= o.idle_exit_s) break;
      continue;
    }
    idle_s = 0;
    const std::string json(static_cast<const char*>(msg->payload), static_cast<std::size_t>(msg->payloadlen));
    const std::string t = topic ? std::string(topic, topic_len > 0 ? static_cast<std::size_t>(topic_len) : std::strlen(topic)) : "";
    MQTTClient_freeMessage(&msg);
    MQTTClient_free(topic);
    // circdiag/<machine>/result: the machine for a result that names none.
    const std::string machine = t.size() > 16 ? t.substr(9, t.size() - 16) : "";
    ResultRecord rec;
    bool not_a_result = false;
    if (!parse_result(json, machine, static_cast<double>(std::time(nullptr)), rec, not_a_result, error)) {
      note("message on " + t + " skipped: " + error);
      continue;
    }
    // Held until the database has it: a fault is retried, never dropped.
    for (;;) {
      std::size_t added = 0;
      if (!store) store = open_store(o.db_url, false, error);
      if (store && store->insert({rec}, added, error)) break;
      store.reset();
      note("database: " + error + " (retrying)");
      nap(0.5);
      if (g_collect_stop) break;
    }
    if (g_collect_stop) break;
    ++stored;
    unfitted = true;
    // A steady stream has no idle time: refit every 5 s as well.
    if (std::chrono::steady_clock::now() - last_refit > std::chrono::seconds(5)) {
      std::size_t refitted = 0;
      if (store->refresh_summaries(refitted, error)) unfitted = false;
      last_refit = std::chrono::steady_clock::now();
    }
    if (o.max_messages && stored >= o.max_messages) break;
  }
  std::size_t refitted = 0;
  if (unfitted && store) store->refresh_summaries(refitted, error);
  if (connected) MQTTClient_disconnect(client, 500);
  MQTTClient_destroy(&client);
  log << "circdiag: history collect: " << stored << " results stored\n";
  return 0;
}

}  // namespace circdiag::history
