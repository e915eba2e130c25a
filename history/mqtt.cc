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
#include <set>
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
    // Several QoS 1 messages in flight: with `reliable` (Paho's default) each
    // publication waits for the previous one's PUBACK, polled in 100 ms rounds.
    conn.reliable = 0;
    conn.maxInflightMessages = 1000;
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
std::string stored_topic(const std::string& machine) { return "circdiag/" + topic_part(machine) + "/stored"; }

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

std::size_t Publisher::unacknowledged() const {
  std::lock_guard<std::mutex> lock(mutex_);  // the files removed under it too: no file counted twice
  const std::vector<std::string> files = queue_.pending();
  return static_cast<std::size_t>(std::count_if(files.begin(), files.end(), [&](const std::string& name) {
    const auto f = in_flight_.find(name);
    return f == in_flight_.end() || !f->second.acknowledged;
  }));
}

// Paho's thread: a confirmation (an id on a `stored` topic) or a collector online.
int Publisher::on_message(void* self, char* topic, int topic_len, void* message) {
  auto* p = static_cast<Publisher*>(self);
  auto* m = static_cast<MQTTClient_message*>(message);
  const std::string t(topic, topic_len > 0 ? static_cast<std::size_t>(topic_len) : std::strlen(topic));
  {
    std::lock_guard<std::mutex> lock(p->mutex_);
    if (t == kCollectorOnlineTopic)
      p->resend_all_ = true;
    else
      p->confirmations_.emplace_back(static_cast<const char*>(m->payload), static_cast<std::size_t>(m->payloadlen));
    p->woken_ = true;
  }
  p->cv_.notify_all();
  MQTTClient_freeMessage(&m);
  MQTTClient_free(topic);
  return 1;
}

// A confirmation may have been missed while the connection was down.
void Publisher::on_connection_lost(void* self, char*) {
  auto* p = static_cast<Publisher*>(self);
  {
    std::lock_guard<std::mutex> lock(p->mutex_);
    p->resend_all_ = true;
    p->woken_ = true;
  }
  p->cv_.notify_all();
}

void Publisher::run() {
  using clock = std::chrono::steady_clock;
  clock::time_point drain_end{};
  MQTTClient client = nullptr;
  bool connected = false;
  std::set<std::string> subscribed;  // the `stored` topics of this connection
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
    const auto until = clock::now() + std::chrono::duration<double>(backoff_s);
    while (!stop_ && clock::now() < until) pause(std::chrono::duration<double>(until - clock::now()).count());
    backoff_s = std::min(backoff_s * 2, 5.0);
  };
  // The confirmed files removed; the rest (not yet sent, or due again), oldest first.
  auto to_send = [&](const std::vector<std::string>& files, clock::time_point& next_due) {
    std::vector<std::string> out;
    std::lock_guard<std::mutex> lock(mutex_);
    std::set<std::string> confirmed(confirmations_.begin(), confirmations_.end());
    confirmations_.clear();  // ids of files not in flight: another publisher's, or ours sent before this run
    const bool all_due = resend_all_ || !connected;
    resend_all_ = false;
    next_due = clock::time_point::max();
    for (const std::string& name : files) {
      auto f = in_flight_.find(name);
      if (f != in_flight_.end() && confirmed.count(f->second.id)) {
        in_flight_.erase(f);
        ::unlink((queue_.dir() + "/" + name).c_str());
        ++confirmed_;
        continue;
      }
      if (f != in_flight_.end() && all_due) f->second.due = clock::now();
      if (f == in_flight_.end() || f->second.due <= clock::now())
        out.push_back(name);
      else
        next_due = std::min(next_due, f->second.due);
    }
    return out;
  };
  while (!stop_) {
    if (draining_ && drain_end == clock::time_point{})
      drain_end = clock::now() + std::chrono::duration_cast<clock::duration>(std::chrono::duration<double>(drain_s_.load()));
    if (draining_ && clock::now() >= drain_end) break;
    clock::time_point next_due;
    const std::vector<std::string> files = to_send(queue_.pending(), next_due);
    if (files.empty()) {
      if (draining_ && queue_.pending().empty()) break;
      // Confirmations awaited: a message, a new result or the next resend wakes this.
      double wait_s = next_due == clock::time_point::max()
                          ? 1.0
                          : std::chrono::duration<double>(next_due - clock::now()).count();
      if (draining_) wait_s = std::min(wait_s, std::chrono::duration<double>(drain_end - clock::now()).count());
      pause(std::max(0.0, std::min(wait_s, 1.0)));
      continue;
    }
    if (!client) {
      if (MQTTClient_create(&client, settings_.url.c_str(), settings_.client_id.c_str(), MQTTCLIENT_PERSISTENCE_NONE,
                            nullptr) != MQTTCLIENT_SUCCESS ||
          MQTTClient_setCallbacks(client, this, &Publisher::on_connection_lost,
                                  [](void* self, char* topic, int len, MQTTClient_message* m) {
                                    return on_message(self, topic, len, m);
                                  },
                                  nullptr) != MQTTCLIENT_SUCCESS) {
        if (client) MQTTClient_destroy(&client);
        client = nullptr;
        failed("MQTT: cannot create a client for " + settings_.url);
        continue;
      }
    }
    if (!connected) {
      ConnectOptions options(settings_, true);
      int rc = MQTTClient_connect(client, &options.conn);
      if (rc == MQTTCLIENT_SUCCESS) rc = MQTTClient_subscribe(client, kCollectorOnlineTopic, 1);
      if (rc != MQTTCLIENT_SUCCESS) {
        failed(paho_error(("MQTT connect " + settings_.url).c_str(), rc));
        continue;
      }
      connected = true;
      subscribed.clear();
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
      // Subscribed (and acknowledged by the broker) before the result goes: no confirmation missed.
      int rc = MQTTCLIENT_SUCCESS;
      const std::string confirm = stored_topic(rec.machine);
      if (!subscribed.count(confirm)) {
        rc = MQTTClient_subscribe(client, confirm.c_str(), 1);
        if (rc != MQTTCLIENT_SUCCESS) {
          failed(paho_error("MQTT subscribe", rc));
          break;
        }
        subscribed.insert(confirm);
      }
      int sends = 0;
      {
        std::lock_guard<std::mutex> lock(mutex_);
        InFlight& f = in_flight_[name];  // before the publication: its confirmation finds it
        f.id = rec.id;
        sends = ++f.sends;
        f.due = clock::now() + std::chrono::duration_cast<clock::duration>(
                                   std::chrono::duration<double>(kResendAfter_s * (1 << std::min(sends - 1, 4))));
      }
      // Both messages out, then both acknowledgements awaited: Paho's synchronous
      // wait polls in 100 ms rounds, one round for the two instead of two.
      MQTTClient_deliveryToken result_token = 0, verdict_token = 0;
      rc = MQTTClient_publish(client, result_topic(rec.machine).c_str(), static_cast<int>(json.size()), json.data(), 1,
                              0, &result_token);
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
      {
        std::lock_guard<std::mutex> lock(mutex_);
        const auto f = in_flight_.find(name);  // absent: confirmed (and removed) meanwhile
        if (f != in_flight_.end()) f->second.acknowledged = true;
      }
      if (sends == 1) ++sent_;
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
constexpr std::size_t kBatch = 200;  // messages stored in one transaction at most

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
  bool connected = false, announced = false;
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
      announced = false;
      backoff_s = 0.2;
      note("subscribed to circdiag/+/result on " + mqtt.url);
    }
    // The first message waited for, then what is there already (up to kBatch):
    // stored in one transaction. Safe with QoS 1's window: a publisher sends
    // again what no `stored` confirmed.
    std::vector<std::pair<std::string, ResultRecord>> batch;  // topic, record
    int rc = MQTTCLIENT_SUCCESS;
    for (;;) {
      char* topic = nullptr;
      int topic_len = 0;
      MQTTClient_message* msg = nullptr;
      rc = MQTTClient_receive(client, &topic, &topic_len, &msg, batch.empty() ? 500 : 1);
      if (!msg || (rc != MQTTCLIENT_SUCCESS && rc != MQTTCLIENT_TOPICNAME_TRUNCATED)) {
        if (topic) MQTTClient_free(topic);
        break;
      }
      const std::string json(static_cast<const char*>(msg->payload), static_cast<std::size_t>(msg->payloadlen));
      const std::string t = topic ? std::string(topic, topic_len > 0 ? static_cast<std::size_t>(topic_len) : std::strlen(topic)) : "";
      MQTTClient_freeMessage(&msg);
      MQTTClient_free(topic);
      // circdiag/<machine>/result: the machine for a result that names none.
      const std::string machine = t.size() > 16 ? t.substr(9, t.size() - 16) : "";
      ResultRecord rec;
      bool not_a_result = false;
      if (parse_result(json, machine, static_cast<double>(std::time(nullptr)), rec, not_a_result, error))
        batch.emplace_back(t, std::move(rec));
      else
        note("message on " + t + " skipped: " + error);
      if (batch.size() >= kBatch || (o.max_messages && stored + batch.size() >= o.max_messages)) break;
    }
    if (rc != MQTTCLIENT_SUCCESS && rc != MQTTCLIENT_TOPICNAME_TRUNCATED) {
      note(paho_error("MQTT connection lost", rc));
      MQTTClient_disconnect(client, 100);
      connected = false;
      if (batch.empty()) continue;  // else stored first: the publishers' confirmations wait for the reconnection
    }
    if (batch.empty()) {
      // Idle: what the session held is read; the publishers send again what
      // no collector confirmed (a result lost in a collector killed before its commit).
      if (!announced) {
        MQTTClient_deliveryToken token = 0;
        announced = MQTTClient_publish(client, kCollectorOnlineTopic, static_cast<int>(mqtt.client_id.size()),
                                       mqtt.client_id.data(), 1, 0, &token) == MQTTCLIENT_SUCCESS;
      }
      // The fleet's summaries refitted for what came in (the fleet query would otherwise).
      std::size_t refitted = 0;
      if (unfitted && store && store->refresh_summaries(refitted, error)) unfitted = false;
      idle_s += 0.5;
      if (o.idle_exit_s > 0 && idle_s >= o.idle_exit_s) break;
      continue;
    }
    idle_s = 0;
    std::vector<ResultRecord> records;
    for (const auto& m : batch) records.push_back(m.second);
    // Held until the database has them: a fault is retried, never dropped.
    std::size_t added = 0;  // new results (a result sent again is no new one)
    for (;;) {
      if (!store) store = open_store(o.db_url, false, error);
      if (store && store->insert(records, added, error)) break;
      store.reset();
      note("database: " + error + " (retrying)");
      nap(0.5);
      if (g_collect_stop) break;
    }
    if (g_collect_stop) break;
    // Committed: the machines' publishers may remove their copies (circdiag/<machine>/stored, the id).
    // Not awaited: a lost confirmation only makes the publisher send the result again.
    for (const auto& [t, rec] : batch) {
      if (!connected || t.size() <= 7 || t.compare(t.size() - 7, 7, "/result") != 0) continue;
      const std::string confirm = t.substr(0, t.size() - 7) + "/stored";
      MQTTClient_deliveryToken token = 0;
      MQTTClient_publish(client, confirm.c_str(), static_cast<int>(rec.id.size()), rec.id.data(), 1, 0, &token);
    }
    stored += added;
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
