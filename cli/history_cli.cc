// circdiag history ingest|list|trend|fleet (docs/fleet.md): the results of
// every machine in one database, their trends and the fleet's urgency.
#include <dirent.h>
#include <unistd.h>
#include <sys/stat.h>

#include <cmath>
#include <cstdio>
#include <iostream>
#include <sstream>

#include "args.h"
#include "commands.h"
#include "effect.h"
#include "file_safety.h"
#include "mqtt.h"
#include "queries.h"
#include "series.h"
#include "trajectory.h"
#include "trend_plot.h"

namespace circdiag::cli {

namespace {

using namespace circdiag::history;

constexpr std::size_t kBatch = 500;  // results per transaction (bounded memory on big folders)
constexpr int kMaxDepth = 4;         // folders below each DIR that ingest reads

int bad(const std::string& verb, const std::string& msg) {
  std::cerr << "circdiag: history " << verb << ": " << printable_message(msg, 400) << "\n";
  return 2;
}

std::string num(double v, int digits = 6) {
  if (!std::isfinite(v)) return "null";
  char buf[48];
  std::snprintf(buf, sizeof buf, "%.*g", digits, v);
  return buf;
}

std::string quote(const std::string& s) {
  std::string o = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') {
      o += '\\';
      o += c;
    } else if (static_cast<unsigned char>(c) < 0x20) {
      char buf[8];
      std::snprintf(buf, sizeof buf, "\\u%04x", c);
      o += buf;
    } else {
      o += c;
    }
  }
  return o + "\"";
}

// The database: --db URL, else --results DIR's history.db, else `fallback`.
std::string db_url(const Args& a, const std::string& fallback) {
  std::string url, results;
  if (a.get("--db", url)) return url;
  if (a.get("--results", results)) return results + "/history.db";
  return fallback;
}

std::string unit_of(const std::string& effect, const std::string& param) {
  if (effect == "circularity") return "um";
  std::string unit = param;
  if (const Effect* e = library_effect_of(effect))  // squareness_zx: squareness's units
    for (const ParamSpec& p : e->params())
      if (p.name == param) unit = p.unit;
  // The plots' font is ASCII: µ as u.
  for (std::size_t at; (at = unit.find("\xC2\xB5")) != std::string::npos;) unit.replace(at, 2, "u");
  return unit;
}

// ------------------------------------------------------------------ ingest
struct IngestState {
  std::string machine;  // --machine: for results that name none
  std::vector<ResultRecord> batch;
  std::size_t files = 0, added = 0, known = 0, skipped = 0, faulty = 0;
};

bool flush(Store& store, IngestState& s, std::string& error) {
  std::size_t added = 0;
  if (!store.insert(s.batch, added, error)) return false;
  s.added += added;
  s.known += s.batch.size() - added;
  s.batch.clear();
  return true;
}

bool ingest_file(Store& store, const std::string& path, double mtime_s, IngestState& s, std::string& error) {
  ++s.files;
  std::string text, e;
  ResultRecord rec;
  bool not_a_result = false;
  if (!read_file_text(path, text, e) || !parse_result(text, s.machine, mtime_s, rec, not_a_result, e)) {
    if (not_a_result) {
      ++s.skipped;
    } else {
      ++s.faulty;
      std::cerr << "circdiag: history ingest: " << printable_message(path + ": " + e, 400) << " (skipped)\n";
    }
    return true;
  }
  s.batch.push_back(std::move(rec));
  return s.batch.size() < kBatch || flush(store, s, error);
}

bool ingest_path(Store& store, const std::string& path, int depth, IngestState& s, std::string& error) {
  struct stat st{};
  if (::lstat(path.c_str(), &st) != 0) {
    error = "cannot read '" + path + "'";
    return false;
  }
  if (S_ISLNK(st.st_mode)) return true;  // latest.json and friends: the file itself is read
  if (S_ISREG(st.st_mode)) return ingest_file(store, path, static_cast<double>(st.st_mtime), s, error);
  if (!S_ISDIR(st.st_mode) || depth > kMaxDepth) return true;
  DIR* dir = ::opendir(path.c_str());
  if (!dir) {
    error = "cannot read folder '" + path + "'";
    return false;
  }
  std::vector<std::string> names;
  while (dirent* d = ::readdir(dir)) {
    const std::string name = d->d_name;
    if (name == "." || name == "..") continue;
    const bool json = name.size() > 5 && name.compare(name.size() - 5, 5, ".json") == 0;
    if (json || d->d_type == DT_DIR || d->d_type == DT_UNKNOWN) names.push_back(name);
  }
  ::closedir(dir);
  std::sort(names.begin(), names.end());
  for (const std::string& name : names) {
    const std::string child = path + "/" + name;
    struct stat cst{};
    if (::lstat(child.c_str(), &cst) != 0) continue;
    const bool json = name.size() > 5 && name.compare(name.size() - 5, 5, ".json") == 0;
    if (S_ISDIR(cst.st_mode) ? !ingest_path(store, child, depth + 1, s, error)
                             : (json && S_ISREG(cst.st_mode) &&
                                !ingest_file(store, child, static_cast<double>(cst.st_mtime), s, error)))
      return false;
  }
  return true;
}

int history_ingest(const std::vector<std::string>& args) {
  Args a;
  std::string err;
  if (!parse_args(args, {"--db", "--machine"}, {}, a, err)) return bad("ingest", err);
  if (a.positional.empty()) return bad("ingest", "name the results folders or files: history ingest DIR...");
  IngestState s;
  a.get("--machine", s.machine);
  // Default: history.db in (beside, for a file) the first folder named.
  struct stat st{};
  std::string first = a.positional[0];
  if (::stat(first.c_str(), &st) == 0 && !S_ISDIR(st.st_mode))
    first = first.find('/') == std::string::npos ? "." : first.substr(0, first.rfind('/'));
  const std::string url = db_url(a, first + "/history.db");
  auto store = open_store(url, false, err);
  if (!store) return bad("ingest", err);
  for (const std::string& p : a.positional)
    if (!ingest_path(*store, p, 0, s, err)) return bad("ingest", err);
  if (!s.batch.empty() && !flush(*store, s, err)) return bad("ingest", err);
  std::size_t refitted = 0;  // the fleet's summaries, once per changed series
  if (!store->refresh_summaries(refitted, err)) return bad("ingest", err);
  std::cout << "history " << url << ": " << s.added << " new results, " << s.known << " already stored, "
            << s.skipped << " files not results" << (s.faulty ? ", " + std::to_string(s.faulty) + " unreadable" : "")
            << "\n";
  return s.faulty ? 2 : 0;
}

// -------------------------------------------------------------------- list
int history_list(const std::vector<std::string>& args) {
  Args a;
  std::string err, since;
  if (!parse_args(args, {"--db", "--results", "--machine", "--since"}, {"--json"}, a, err)) return bad("list", err);
  if (!a.positional.empty()) return bad("list", "unexpected argument '" + a.positional[0] + "'");
  ListFilter f;
  a.get("--machine", f.machine);
  if (a.get("--since", since) && !parse_iso_time(since, f.since_s))
    return bad("list", "--since '" + since + "' is not an ISO 8601 date or time (2026-03-01, 2026-03-01T08:00:00Z)");
  auto store = open_store(db_url(a, "history.db"), true, err);
  if (!store) return bad("list", err);
  std::vector<ResultRecord> rows;
  if (!store->list(f, rows, err)) return bad("list", err);
  if (a.flag("--json")) {
    std::cout << "{\"results\": [";
    for (std::size_t i = 0; i < rows.size(); ++i) {
      const ResultRecord& r = rows[i];
      std::cout << (i ? ",\n  " : "\n  ") << "{\"id\": " << quote(r.id) << ", \"machine\": " << quote(r.machine)
                << ", \"time\": " << quote(r.time_utc) << ", \"plane\": " << quote(r.plane)
                << ", \"source\": " << quote(r.source) << ", \"ok\": " << (r.verdict_ok ? "true" : "false")
                << ", \"reasons\": " << quote(r.reasons) << ", \"kind\": " << quote(r.kind);
      if (r.kind == "series") std::cout << ", \"tests\": " << r.series_tests;
      std::cout << ", \"series\": " << (r.member_of.empty() ? "null" : quote(r.member_of)) << "}";
    }
    std::cout << "]}\n";
    return 0;
  }
  for (const ResultRecord& r : rows)
    std::cout << r.time_utc << "  " << printable_message(r.machine, 40) << "  " << r.plane << "  " << r.source << "  "
              << (r.verdict_ok ? "ok" : "NOT OK") << "  " << r.id.substr(0, 12)
              << (r.kind == "series" ? "  series of " + std::to_string(r.series_tests) + " tests" : "")
              << (r.member_of.empty() ? "" : "  in series " + r.member_of.substr(0, 12))
              << (r.reasons.empty() ? "" : "  " + printable_message(r.reasons, 200)) << "\n";
  std::cout << rows.size() << " results\n";
  return 0;
}

// ------------------------------------------------------------------- trend
bool read_limits(const Args& a, Limits& limits, std::string& err) {
  std::string ini, text;
  if (a.get("--ini", ini) && !read_ini_limits(ini, limits, err)) return false;
  if (a.get("--effect-max", text) && !parse_limits(text, limits, err)) return false;
  return true;
}

int history_trend(const std::vector<std::string>& args) {
  Args a;
  std::string err, machine, effect, limit_text, plot;
  if (!parse_args(args, {"--db", "--results", "--machine", "--effect", "--limit", "--ini", "--plot"}, {"--json"}, a,
                  err))
    return bad("trend", err);
  if (!a.positional.empty()) return bad("trend", "unexpected argument '" + a.positional[0] + "'");
  if (!a.get("--machine", machine) || !a.get("--effect", effect))
    return bad("trend", "give --machine M and --effect E[.param]");
  double limit = 0;
  if (a.get("--limit", limit_text) && (!parse_number_arg(limit_text, limit) || !(limit > 0)))
    return bad("trend", "--limit must be a number > 0");
  Limits limits;
  if (!read_limits(a, limits, err)) return bad("trend", err);
  const std::string name = effect.substr(0, effect.find('.'));
  // A library effect, or a series' joined name (squareness_zx, servo_mismatch_xy).
  if (name != "circularity" && !library_effect_of(name)) return bad("trend", "unknown effect '" + name + "'");
  a.get("--plot", plot);
  if (!plot.empty() && !check_outputs({plot}, {}, err)) return bad("trend", err);
  auto store = open_store(db_url(a, "history.db"), true, err);
  if (!store) return bad("trend", err);
  EffectTrend et;
  if (!effect_trend(*store, machine, effect, limit, limits, et, err)) return bad("trend", err);
  if (et.points.empty()) return bad("trend", "no values of " + effect + " for machine '" + machine + "'");
  const Trend& t = et.trend;
  const std::string unit = unit_of(et.effect, et.param);
  if (!plot.empty()) {
    const std::string title = et.machine + ": " + et.effect + "." + et.param;
    if (!write_trend_plot(et.points, t, et.limit, title, unit, plot, err)) return bad("trend", err);
  }
  if (a.flag("--json")) {
    std::cout << "{\"machine\": " << quote(et.machine) << ", \"effect\": " << quote(et.effect)
              << ", \"param\": " << quote(et.param) << ", \"unit\": " << quote(unit) << ", \"points\": " << t.points
              << ", \"slope_per_day\": " << (t.fitted ? num(t.slope_per_day) : "null")
              << ", \"slope_u\": " << (t.fitted ? num(t.slope_u) : "null")
              << ", \"significant\": " << (t.significant ? "true" : "false")
              << ", \"crossing\": " << (t.has_crossing ? quote(format_iso_time(t.crossing_s, true)) : "null")
              << ", \"crossing_u_days\": " << (t.has_crossing ? num(t.crossing_u_days) : "null")
              << ", \"limit\": " << (et.limit > 0 ? num(et.limit) : "null")
              << ", \"level\": " << (t.fitted ? num(t.level) : "null")
              << ", \"level_time\": " << quote(format_iso_time(t.t0_s)) << ", \"scatter\": " << num(t.scatter)
              << ", \"outliers\": " << t.outliers << ", \"values\": [";
    for (std::size_t i = 0; i < et.points.size(); ++i)
      std::cout << (i ? ", " : "") << "{\"time\": " << quote(format_iso_time(et.points[i].time_s))
                << ", \"value\": " << num(et.points[i].value) << "}";
    std::cout << "]}\n";
    return 0;
  }
  std::cout << printable_message(et.machine, 60) << " " << et.effect << "." << et.param << ": " << t.points
            << " tests, " << format_iso_time(et.points.front().time_s, true) << " .. "
            << format_iso_time(et.points.back().time_s, true) << "\n";
  if (!t.fitted) {
    std::cout << "too few tests for a trend (3 at two times at least)\n";
  } else {
    std::cout << (t.significant ? "trend " : "no significant trend: ") << num(t.slope_per_day, 4) << " +- "
              << num(t.slope_u, 2) << " " << unit << "/day (robust line; scatter " << num(t.scatter, 3) << " " << unit
              << (t.outliers ? ", " + std::to_string(t.outliers) + " outliers down-weighted" : "") << ")\n";
    if (et.limit > 0) {
      if (t.has_crossing)
        std::cout << "limit " << num(et.limit, 4) << " " << unit << ": predicted crossing "
                  << format_iso_time(t.crossing_s, true) << " +- " << num(t.crossing_u_days, 2) << " days\n";
      else
        std::cout << "limit " << num(et.limit, 4) << " " << unit << ": no predicted crossing\n";
    }
  }
  if (!plot.empty()) std::cout << "plot: " << plot << "\n";
  return 0;
}

// ------------------------------------------------------------------- fleet
int history_fleet(const std::vector<std::string>& args) {
  Args a;
  std::string err, plot;
  if (!parse_args(args, {"--db", "--results", "--ini", "--effect-max", "--plot"}, {"--json"}, a, err))
    return bad("fleet", err);
  if (!a.positional.empty()) return bad("fleet", "unexpected argument '" + a.positional[0] + "'");
  Limits limits;
  if (!read_limits(a, limits, err)) return bad("fleet", err);
  a.get("--plot", plot);
  if (!plot.empty() && !check_outputs({plot}, {}, err)) return bad("fleet", err);
  auto store = open_store(db_url(a, "history.db"), true, err);
  if (!store) return bad("fleet", err);
  std::vector<MachineStatus> machines;
  if (!fleet_status(*store, limits, machines, err)) return bad("fleet", err);
  auto worst_text = [](const MachineStatus& m) {
    if (m.worst_effect.empty()) return std::string("-");
    return m.worst_effect + " " + num(m.worst_value, 3) + "/" + num(m.worst_limit, 3) + " (" +
           num(100 * m.worst_ratio, 3) + " %)";
  };
  auto crossing_text = [](const MachineStatus& m) {
    if (!m.has_crossing) return std::string("no predicted crossing");
    return m.crossing_effect + " crosses " + format_iso_time(m.crossing_s, true) + " +- " +
           num(m.crossing_u_days, 2) + " d";
  };
  if (!plot.empty()) {
    std::vector<FleetBar> bars;
    for (const MachineStatus& m : machines)
      bars.push_back({m.machine, worst_text(m) + (m.has_crossing ? ", " + crossing_text(m) : ""), m.worst_ratio,
                      m.verdict_ok});
    if (!write_fleet_plot(bars, plot, err)) return bad("fleet", err);
  }
  if (a.flag("--json")) {
    std::cout << "{\"machines\": [";
    for (std::size_t i = 0; i < machines.size(); ++i) {
      const MachineStatus& m = machines[i];
      std::cout << (i ? ",\n  " : "\n  ") << "{\"machine\": " << quote(m.machine) << ", \"time\": " << quote(m.time_utc)
                << ", \"ok\": " << (m.verdict_ok ? "true" : "false") << ", \"reasons\": " << quote(m.reasons)
                << ", \"worst\": ";
      if (m.worst_effect.empty())
        std::cout << "null";
      else
        std::cout << "{\"effect\": " << quote(m.worst_effect) << ", \"value\": " << num(m.worst_value)
                  << ", \"limit\": " << num(m.worst_limit) << ", \"ratio\": " << num(m.worst_ratio) << "}";
      std::cout << ", \"crossing\": " << (m.has_crossing ? quote(format_iso_time(m.crossing_s, true)) : "null")
                << ", \"crossing_u_days\": " << (m.has_crossing ? num(m.crossing_u_days) : "null")
                << ", \"crossing_effect\": " << (m.has_crossing ? quote(m.crossing_effect) : "null") << "}";
    }
    std::cout << "]}\n";
    return 0;
  }
  for (const MachineStatus& m : machines)
    std::cout << printable_message(m.machine, 40) << "  " << format_iso_time(m.time_s, true) << "  "
              << (m.verdict_ok ? "ok" : "NOT OK") << "  " << worst_text(m) << "  " << crossing_text(m) << "\n";
  std::cout << machines.size() << " machines" << (limits.empty() ? " (no limits: give --ini or --effect-max)" : "")
            << (plot.empty() ? "" : "; plot: " + plot) << "\n";
  return 0;
}

// ----------------------------------------------------------------- collect
int history_collect(const std::vector<std::string>& args) {
  Args a;
  std::string err, url, credentials, text;
  if (!parse_args(args, {"--mqtt", "--db", "--credentials", "--client-id", "--max-messages", "--idle-exit"}, {}, a,
                  err))
    return bad("collect", err);
  if (!a.positional.empty()) return bad("collect", "unexpected argument '" + a.positional[0] + "'");
  CollectOptions o;
  if (!a.get("--mqtt", url) || !a.get("--db", o.db_url))
    return bad("collect", "give --mqtt tcp://broker:1883 and --db postgresql://... (or sqlite:///path)");
  a.get("--credentials", credentials);
  if (!mqtt_settings(url, credentials, o.mqtt, err)) return bad("collect", err);
  a.get("--client-id", o.mqtt.client_id);
  double v = 0;
  if (a.get("--max-messages", text)) {
    if (!parse_number_arg(text, v) || v < 1 || v > 1e12 || v != std::floor(v))
      return bad("collect", "--max-messages must be a whole number >= 1");
    o.max_messages = static_cast<std::size_t>(v);
  }
  if (a.get("--idle-exit", text)) {
    if (!parse_number_arg(text, v) || !(v > 0)) return bad("collect", "--idle-exit must be seconds > 0");
    o.idle_exit_s = v;
  }
  // The database must be reachable once at the start (a wrong URL is bad input);
  // later faults are retried.
  if (!open_store(o.db_url, false, err)) return bad("collect", err);
  return collect(o, std::cerr);
}

// ----------------------------------------------------------------- publish
int history_publish(const std::vector<std::string>& args) {
  Args a;
  std::string err, url, queue, credentials, text;
  if (!parse_args(args, {"--mqtt", "--queue", "--credentials", "--wait", "--confirm-wait"}, {}, a, err))
    return bad("publish", err);
  if (!a.get("--mqtt", url) || !a.get("--queue", queue) || a.positional.empty())
    return bad("publish", "give RESULT.json... --mqtt tcp://broker:1883 --queue DIR");
  a.get("--credentials", credentials);
  double wait_s = 10, confirm_wait_s = 10;
  if (a.get("--wait", text) && (!parse_number_arg(text, wait_s) || wait_s < 0 || wait_s > 86400))
    return bad("publish", "--wait must be seconds between 0 and 86400");
  if (a.get("--confirm-wait", text) &&
      (!parse_number_arg(text, confirm_wait_s) || confirm_wait_s < 0 || confirm_wait_s > 86400))
    return bad("publish", "--confirm-wait must be seconds between 0 and 86400");
  MqttSettings settings;
  if (!mqtt_settings(url, credentials, settings, err)) return bad("publish", err);
  std::vector<std::string> texts;
  for (const std::string& path : a.positional) {
    std::string json;
    ResultRecord rec;
    bool not_a_result = false;
    if (!read_file_text(path, json, err) || !parse_result(json, "", 0, rec, not_a_result, err))
      return bad("publish", path + ": " + err);
    texts.push_back(json);
  }
  Publisher publisher(queue, settings);
  for (const std::string& json : texts)
    if (!publisher.enqueue(json, err)) return bad("publish", err);
  // Queued on disk: sent if the broker answers within --wait, removed once the
  // collector confirms them stored (within --confirm-wait of the broker's last
  // acknowledgement); what is left goes again with the next publisher.
  const ResultQueue view(queue);
  double acknowledged_s = -1;
  for (double t = 0; t < wait_s && !view.pending().empty(); t += 0.05) {
    if (publisher.unacknowledged() > 0)
      acknowledged_s = -1;
    else if (acknowledged_s < 0)
      acknowledged_s = t;
    if (acknowledged_s >= 0 && t - acknowledged_s >= confirm_wait_s) break;
    ::usleep(50000);
  }
  publisher.set_drain_s(0);  // waited here already
  const std::size_t left = publisher.unacknowledged(), queued = view.pending().size();
  const std::size_t unconfirmed = queued > left ? queued - left : 0;
  std::cout << publisher.sent() << " results sent to " << settings.url << ", " << publisher.confirmed()
            << " confirmed stored by the collector, " << unconfirmed << " awaiting its confirmation and " << left
            << " unsent, kept in " << queue << "\n";
  if (left) return bad("publish", std::to_string(left) + " results still queued: " + publisher.last_error());
  return 0;
}

}  // namespace

int cmd_history(const std::vector<std::string>& args) {
  const std::string verb = args.empty() ? "" : args[0];
  const std::vector<std::string> rest(args.begin() + (args.empty() ? 0 : 1), args.end());
  if (verb == "ingest") return history_ingest(rest);
  if (verb == "list") return history_list(rest);
  if (verb == "trend") return history_trend(rest);
  if (verb == "fleet") return history_fleet(rest);
  if (verb == "collect") return history_collect(rest);
  if (verb == "publish") return history_publish(rest);
  std::cerr << "circdiag: history: give a verb: ingest, list, trend, fleet, collect, publish (docs/fleet.md)\n";
  return 2;
}

}  // namespace circdiag::cli
