// circle_diag: the userspace analyser of circdiag's circle test.
//
// Reads the hal_stream of circle_capture, collects one test from enable's
// rising to its falling edge, analyses it with circdiag_algo in a worker
// thread, writes the capture CSV, the JSON and the plot of each test
// atomically into the results folder (latest.* links to the newest good
// analysis, status.json holds the current state), and publishes the
// circle-diag.* pins. `ok` is true only while a fresh, complete result
// within tolerance exists. Fault codes: see kFault* below and
// docs/hal-reference.md.
//
// Configure phase (arguments, INI, pins, buffers) may allocate and fail;
// the read loop only copies samples into preallocated buffers.
//
// Usage (in a HAL file, see hal/circdiag.hal):
//   loadusr -Wn circle-diag circle_diag --results DIR [--ini FILE] [--key N]
// Without HAL, for checking a capture and the result writing:
//   circle_diag --replay capture.csv --results DIR [--ini FILE]
#include <dirent.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <fstream>
#include <map>
#include <mutex>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "allocator.h"
#include "analysis.h"
#include "effect.h"
#include "hal_adapter.h"
#include "mqtt.h"
#include "plot.h"
#include "recognition/classifiers.h"
#include "recognition/recognize.h"
#include "trajectory.h"

namespace circdiag {
namespace {

// ------------------------------------------------------------ fault codes
constexpr int kFaultNone = 0;            // fresh, complete result within tolerance: ok
constexpr int kFaultNoResult = 1;        // no test analysed since the analyser started
constexpr int kFaultOutOfTolerance = 2;  // complete test, the machine is out of tolerance
constexpr int kFaultStale = 3;           // the last result is older than MAX_AGE_S
constexpr int kFaultTesting = 4;         // a test is being captured or analysed
constexpr int kFaultOverrun = 10;        // samples were lost (stream full: analyser too slow or stopped)
constexpr int kFaultPartial = 11;        // no full CCW+CW run at constant feed: aborted, feed hold, override
constexpr int kFaultTooLong = 12;        // the test had more samples than MAX_SAMPLES
constexpr int kFaultAnalysis = 13;       // the analysis failed for another reason
constexpr int kFaultWrite = 14;          // the results could not be written
constexpr int kFaultLostTest = 15;       // the analyser was restarted during a test / joined one mid-way
constexpr int kFaultBusy = 16;           // a test ended while the previous one was still analysed
// Configuration faults: the analyser runs, but ok stays false until the configuration is fixed.
constexpr int kFaultBadTolerance = 17;   // tolerances missing or invalid (CIRCULARITY_UM, EFFECT_MAX, ...)
constexpr int kFaultBadModel = 18;       // EFFECTS invalid, or recognition models refused (other features, corrupt)
constexpr int kFaultWrongWiring = 19;    // the captured positions are not an X-Y circle and its measurement
constexpr int kFaultTestMismatch = 20;   // the captured radius/feed differ from TEST_RADIUS_MM/TEST_FEED_MM_MIN
constexpr int kFaultNoWriter = 21;       // a measured-position pin is linked to no signal, or to one nothing writes
constexpr int kFaultCannotJudge = 22;    // the measured position is the command (stepgen feedback): nothing to judge
constexpr int kFaultMachineLost = 23;    // E-stop, un-homed or following error since the last result: test again
constexpr int kFaultNoStream = 24;       // circle_capture's stream did not appear within STREAM_WAIT_S

const char* fault_name(int code) {
  switch (code) {
    case kFaultNone: return "none";
    case kFaultNoResult: return "no-result";
    case kFaultOutOfTolerance: return "out-of-tolerance";
    case kFaultStale: return "stale";
    case kFaultTesting: return "testing";
    case kFaultOverrun: return "overrun";
    case kFaultPartial: return "partial-test";
    case kFaultTooLong: return "too-long";
    case kFaultAnalysis: return "analysis-failed";
    case kFaultWrite: return "write-failed";
    case kFaultLostTest: return "lost-test";
    case kFaultBusy: return "busy";
    case kFaultBadTolerance: return "bad-tolerance";
    case kFaultBadModel: return "bad-model";
    case kFaultWrongWiring: return "wrong-wiring";
    case kFaultTestMismatch: return "test-mismatch";
    case kFaultNoWriter: return "no-writer";
    case kFaultCannotJudge: return "cannot-judge";
    case kFaultMachineLost: return "machine-lost";
    case kFaultNoStream: return "no-stream";
  }
  return "unknown";
}

std::atomic<bool> g_stop{false};
void on_signal(int) { g_stop = true; }

// ------------------------------------------------------------ configuration
struct Config {
  std::string name = "circle-diag";
  std::string results;
  std::string ini;
  std::string replay;
  int key = 0x63646731;
  bool key_given = false;
  double max_age_s = 86400;
  std::size_t max_samples = 1200000;  // 20 min at 1 kHz
  std::string measured_by = "joint-feedback";
  // [TRAJ]LINEAR_UNITS: the capture's positions are in machine units; the
  // analysis, the CSV, the JSON and the pins are in mm (DESIGN.md).
  double mm_per_unit = 1.0;
  std::string linear_units = "mm";
  // How long to wait for circle_capture's stream (TWOPASS loads circle_diag first).
  double stream_wait_s = 30;
  // A source whose feedback never leaves the command by more than this is
  // the command itself (stepgen position-fb): "cannot judge" (mm).
  double echo_tolerance_mm = 0.0002;
  AnalysisOptions analysis;
  // The test the configuration expects (0: not checked).
  double test_radius_mm = 0, test_feed_mm_min = 0;
  std::string machine_name;  // MACHINE_NAME: JSON test.machine (the fleet history's key)
  std::string mqtt_url, mqtt_credentials;  // MQTT_URL, MQTT_CREDENTIALS (docs/fleet.md)
  std::string models;  // MODELS: folder of the recognition models ("" = the default place)
  // For messages: how the capture is wired (circdiag.hal).
  std::string x_joint = "?", y_joint = "?", x_meas_signal = "?", y_meas_signal = "?";
  // A configuration fault (bad-tolerance, bad-model): the analyser runs, ok stays false.
  int config_fault = kFaultNone;
  std::string config_message;
  bool circularity_given = false;
  bool config_read = false;

  void fault(int code, const std::string& message) {
    if (config_fault != kFaultNone) return;  // the first one is reported
    config_fault = code;
    config_message = message;
  }
};

std::string trim(const std::string& s) {
  std::size_t a = s.find_first_not_of(" \t\r\n"), b = s.find_last_not_of(" \t\r\n");
  return a == std::string::npos ? "" : s.substr(a, b - a + 1);
}

// The [section] of an INI file as LinuxCNC reads it (first value wins).
bool read_ini_section(const std::string& path, const std::string& section,
                      std::map<std::string, std::string>& out, std::string& error) {
  std::ifstream in(path);
  if (!in) {
    error = "cannot read INI file '" + path + "'";
    return false;
  }
  std::string line, current;
  while (std::getline(in, line)) {
    std::string l = trim(line);
    if (l.empty() || l[0] == '#' || l[0] == ';') continue;
    if (l[0] == '[') {
      current = trim(l.substr(1, l.find(']') - 1));
      continue;
    }
    if (current != section) continue;
    std::size_t eq = l.find('=');
    if (eq == std::string::npos) continue;
    std::string k = trim(l.substr(0, eq)), v = trim(l.substr(eq + 1));
    if (!out.count(k)) out[k] = v;
  }
  return true;
}

bool parse_number(const std::string& s, double& v) {
  char* end = nullptr;
  v = std::strtod(s.c_str(), &end);
  return !s.empty() && end && *end == '\0' && std::isfinite(v);
}

// EFFECT_MAX = backlash_x=5,squareness=30
bool parse_effect_max(const std::string& text, std::map<std::string, double>& out, std::string& error) {
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) {
    item = trim(item);
    if (item.empty()) continue;
    std::size_t eq = item.find('=');
    double v = 0;
    if (eq == std::string::npos || !parse_number(trim(item.substr(eq + 1)), v) || v < 0) {
      error = "EFFECT_MAX: expected name=limit, got '" + item + "'";
      return false;
    }
    std::string name = trim(item.substr(0, eq));
    if (!find_effect(name)) {
      error = "EFFECT_MAX: unknown effect '" + name + "'";
      return false;
    }
    out[name] = v;
  }
  return true;
}

// LinuxCNC's spellings of [TRAJ]LINEAR_UNITS (emc/ini/initraj.cc): mm per unit, 0 if unknown.
double mm_per_unit_of(const std::string& units) {
  std::string u;
  for (char ch : units) u += static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
  if (u == "mm" || u == "metric") return 1.0;
  if (u == "in" || u == "inch" || u == "imperial") return 25.4;
  if (u == "cm") return 10.0;
  return 0;
}

bool apply_ini(Config& c, const std::string& path, std::string& error) {
  std::map<std::string, std::string> kv, traj;
  if (!read_ini_section(path, "CIRCDIAG", kv, error)) return false;
  if (!read_ini_section(path, "TRAJ", traj, error)) return false;
  c.config_read = true;
  if (traj.count("LINEAR_UNITS") && !traj["LINEAR_UNITS"].empty()) {
    c.linear_units = traj["LINEAR_UNITS"];
    c.mm_per_unit = mm_per_unit_of(c.linear_units);
    if (c.mm_per_unit <= 0) {
      error = "[TRAJ]LINEAR_UNITS = '" + c.linear_units + "': expected mm, metric, in, inch or imperial";
      return false;
    }
  }
  auto num = [&](const char* k, double& dst) {
    if (!kv.count(k) || kv[k].empty()) return true;
    if (!parse_number(kv[k], dst)) {
      error = std::string("[CIRCDIAG]") + k + ": not a number: '" + kv[k] + "'";
      return false;
    }
    return true;
  };
  // A tolerance that is wrong does not stop the analyser (LinuxCNC would not start):
  // it runs with ok false and fault bad-tolerance, saying which line to fix.
  auto tolerance = [&](const char* k, double& dst, bool positive, const char* what) {
    if (!kv.count(k) || kv[k].empty()) return false;
    double v = 0;
    if (!parse_number(kv[k], v) || (positive && v <= 0)) {
      c.fault(kFaultBadTolerance, std::string("[CIRCDIAG]") + k + " = '" + kv[k] + "': " + what);
      return false;
    }
    dst = v;
    return true;
  };
  c.circularity_given |= tolerance("CIRCULARITY_UM", c.analysis.tolerances.circularity_um, true,
                                   "the circularity tolerance must be a positive number of um") ||
                         (kv.count("CIRCULARITY_UM") && !kv["CIRCULARITY_UM"].empty());
  tolerance("RESIDUAL_RMS_UM", c.analysis.tolerances.residual_rms_um, false,
            "the residual tolerance must be a number of um (-1: not checked)");
  tolerance("MAX_AGE_S", c.max_age_s, true, "the result's age limit must be a positive number of seconds");
  tolerance("TEST_RADIUS_MM", c.test_radius_mm, false, "the test's radius must be a number of mm (0: not checked)");
  tolerance("TEST_FEED_MM_MIN", c.test_feed_mm_min, false,
            "the test's feed must be a number of mm/min (0: not checked)");
  for (const char* k : {"X_JOINT", "Y_JOINT", "X_MEAS_SIGNAL", "Y_MEAS_SIGNAL"})
    if (kv.count(k) && !kv[k].empty()) {
      std::string& dst = k[0] == 'X' ? (k[2] == 'J' ? c.x_joint : c.x_meas_signal)
                                     : (k[2] == 'J' ? c.y_joint : c.y_meas_signal);
      if (dst == "?") dst = kv[k];
    }
  if (c.models.empty() && kv.count("MODELS")) c.models = kv["MODELS"];
  if (c.machine_name.empty() && kv.count("MACHINE_NAME")) c.machine_name = kv["MACHINE_NAME"];
  for (auto [key, dst] : {std::pair{"MQTT_URL", &c.mqtt_url}, std::pair{"MQTT_CREDENTIALS", &c.mqtt_credentials}})
    if (dst->empty() && kv.count(key)) *dst = kv[key];
  double max_samples = static_cast<double>(c.max_samples), key = c.key;
  if (!num("MAX_SAMPLES", max_samples) || !num("STREAM_KEY", key) || !num("STREAM_WAIT_S", c.stream_wait_s))
    return false;
  if (max_samples < 1000 || max_samples > 2e7) {
    error = "[CIRCDIAG]MAX_SAMPLES must be between 1000 and 20000000";
    return false;
  }
  c.max_samples = static_cast<std::size_t>(max_samples);
  if (!c.key_given) c.key = static_cast<int>(key);
  if (kv.count("EFFECTS") && !kv["EFFECTS"].empty()) c.analysis.effects = kv["EFFECTS"];
  if (kv.count("MEASURED_BY") && !kv["MEASURED_BY"].empty()) c.measured_by = kv["MEASURED_BY"];
  if (c.results.empty() && kv.count("RESULTS")) c.results = kv["RESULTS"];
  std::string effect_error;
  if (kv.count("EFFECT_MAX") && !parse_effect_max(kv["EFFECT_MAX"], c.analysis.tolerances.effect_max, effect_error))
    c.fault(kFaultBadTolerance, "[CIRCDIAG]" + effect_error);
  return true;
}

// The recognition models must be the ones of this version's features: a
// model file for other features (or a corrupt one) is a configuration
// fault, not a silent absence of the recognition block.
void check_recognition_models(Config& c) {
  if (!c.models.empty()) ::setenv("CIRCDIAG_MODELS", c.models.c_str(), 1);  // recognize() reads it
  const std::string dir = c.models.empty() ? default_model_dir() : c.models;
  struct stat st{};
  bool present = ::stat((dir + "/" + recognition::kSvmFileName).c_str(), &st) == 0 ||
                 ::stat((dir + "/" + recognition::kRbfFileName).c_str(), &st) == 0;
  if (!present && c.models.empty()) return;  // no recognition installed: the JSON has no recognition block
  recognition::Models m;
  std::string err;
  if (!recognition::load_models(dir, m, err))
    c.fault(kFaultBadModel, std::string("recognition models") +
                                (c.models.empty() ? "" : " ([CIRCDIAG]MODELS)") + ": " + err);
}

const char* kUsage =
    "usage: circle_diag --results DIR [--ini FILE] [--config FILE] [--key N] [--name NAME]\n"
    "                   [--max-age-s S] [--replay CAPTURE.csv]\n";

void visibility(const std::string& source, std::vector<std::string>& sees, std::vector<std::string>& blind);

// A gate limit on an effect the source cannot see passes whatever that
// effect is: refused (fault bad-tolerance) with the effects named.
void check_visible_limits(Config& c) {
  std::vector<std::string> sees, blind;
  visibility(c.measured_by, sees, blind);
  std::string names;
  for (const auto& kv : c.analysis.tolerances.effect_max)
    for (const auto& b : blind)
      if (kv.first == b) names += (names.empty() ? "" : ", ") + b;
  if (!names.empty())
    c.fault(kFaultBadTolerance, "[CIRCDIAG]EFFECT_MAX limits " + names + ", which " + c.measured_by +
                                    " (MEASURED_BY) cannot see: the gate would pass any value; remove them or "
                                    "measure with a linear scale or an instrument");
}

bool parse_args(int argc, char** argv, Config& c, std::string& error) {
  std::string config_file;
  for (int i = 1; i < argc; ++i) {
    std::string a = argv[i];
    auto value = [&](std::string& dst) {
      if (i + 1 >= argc) {
        error = a + " needs a value";
        return false;
      }
      dst = argv[++i];
      return true;
    };
    std::string v;
    if (a == "--results") {
      if (!value(c.results)) return false;
    } else if (a == "--ini") {
      if (!value(c.ini)) return false;
    } else if (a == "--config") {
      if (!value(config_file)) return false;
    } else if (a == "--replay") {
      if (!value(c.replay)) return false;
    } else if (a == "--name") {
      if (!value(c.name)) return false;
    } else if (a == "--key") {
      if (!value(v)) return false;
      char* end = nullptr;
      long kl = std::strtol(v.c_str(), &end, 0);
      if (!end || *end || kl <= 0 || kl > 0x7fffffff) {
        error = "--key: expected a positive integer, got '" + v + "'";
        return false;
      }
      c.key = static_cast<int>(kl);
      c.key_given = true;
    } else if (a == "--max-age-s") {
      double s;
      if (!value(v) || !parse_number(v, s) || s <= 0) {
        error = "--max-age-s: expected a positive number";
        return false;
      }
      c.max_age_s = s;
    } else if (a == "-h" || a == "--help") {
      std::fputs(kUsage, stdout);
      std::exit(0);
    } else {
      error = "unknown argument '" + a + "'";
      return false;
    }
  }
  if (c.ini.empty() && config_file.empty()) {
    const char* env = std::getenv("INI_FILE_NAME");
    if (env && *env) c.ini = env;
  }
  double max_age_cli = c.max_age_s;
  bool max_age_given = false;
  for (int i = 1; i < argc; ++i) max_age_given |= std::string(argv[i]) == "--max-age-s";
  if (!c.ini.empty() && !apply_ini(c, c.ini, error)) return false;
  if (!config_file.empty() && !apply_ini(c, config_file, error)) return false;
  if (max_age_given) c.max_age_s = max_age_cli;
  if (c.results.empty()) {
    error = "no results folder: give --results DIR or [CIRCDIAG]RESULTS";
    return false;
  }
  if (c.config_read && !c.circularity_given)
    c.fault(kFaultBadTolerance, "[CIRCDIAG]CIRCULARITY_UM is missing: set the circularity tolerance (um)");
  std::vector<ModelTerm> terms;
  bool all = false;
  std::string model_error;
  if (!parse_model_terms(c.analysis.effects, terms, all, model_error))
    c.fault(kFaultBadModel, "[CIRCDIAG]EFFECTS = '" + c.analysis.effects + "': " + model_error);
  check_recognition_models(c);
  if (c.measured_by != "joint-feedback" && c.measured_by != "linear-scale" && c.measured_by != "instrument") {
    error = "[CIRCDIAG]MEASURED_BY must be joint-feedback, linear-scale or instrument, not '" + c.measured_by + "'";
    return false;
  }
  check_visible_limits(c);
  return true;
}

// ------------------------------------------------------------ what a source sees
// (DESIGN.md, "What is measured"; docs/linuxcnc.md explains.)
void visibility(const std::string& source, std::vector<std::string>& sees, std::vector<std::string>& blind) {
  const std::vector<std::string> servo = {"radius", "servo_mismatch", "reversal_spike_x", "reversal_spike_y",
                                          "vibration"};
  const std::vector<std::string> axis = {"backlash_x", "backlash_y", "cyclic_x", "cyclic_y", "scale_mismatch",
                                         "drift"};
  const std::vector<std::string> geometry = {"squareness", "straightness_x", "straightness_y", "lateral_play_x",
                                             "lateral_play_y"};
  sees = servo;
  blind.clear();
  auto add = [](std::vector<std::string>& d, const std::vector<std::string>& s) { d.insert(d.end(), s.begin(), s.end()); };
  if (source == "joint-feedback") {
    add(blind, axis);
    add(blind, geometry);
  } else if (source == "linear-scale") {
    add(sees, axis);
    add(blind, geometry);
  } else {
    add(sees, axis);
    add(sees, geometry);
  }
}

std::string json_list(const std::vector<std::string>& v) {
  std::string s = "[";
  for (std::size_t i = 0; i < v.size(); ++i) s += (i ? ", \"" : "\"") + v[i] + "\"";
  return s + "]";
}

std::string json_escape(const std::string& s) {
  std::string o;
  for (char ch : s) {
    if (ch == '"' || ch == '\\') {
      o += '\\';
      o += ch;
    } else if (static_cast<unsigned char>(ch) < 0x20) {
      o += ' ';
    } else {
      o += ch;
    }
  }
  return o;
}

// ------------------------------------------------------------ pin names
std::string hyphen(std::string s) {
  for (char& ch : s)
    if (ch == '_') ch = '-';
  return s;
}

std::string unit_token(const std::string& unit) {
  std::string o;
  for (std::size_t i = 0; i < unit.size(); ++i) {
    unsigned char ch = static_cast<unsigned char>(unit[i]);
    if (ch == 0xC2 && i + 1 < unit.size() && static_cast<unsigned char>(unit[i + 1]) == 0xB5) {  // µ
      o += 'u';
      ++i;
    } else if (ch == '/') {
      o += '-';
    } else {
      o += static_cast<char>(std::tolower(ch));
    }
  }
  return o;
}

// backlash_x.um -> backlash-x-um, center.x (µm) -> center-x-um, drift.x -> drift-x-um-min
std::string effect_pin_name(const std::string& effect, const ParamSpec& p) {
  static const char* units[] = {"um", "urad", "ms", "ppm", "hz", "mm", "s", "deg"};
  std::string pn = hyphen(p.name);
  bool is_unit = false;
  for (const char* u : units) {
    std::string us = u;
    if (pn == us || (pn.size() > us.size() && pn.compare(pn.size() - us.size() - 1, us.size() + 1, "-" + us) == 0))
      is_unit = true;
  }
  return hyphen(effect) + "-" + pn + (is_unit ? "" : "-" + unit_token(p.unit));
}

struct EffectSlot {
  std::string effect, param, pin;
};

std::vector<EffectSlot> effect_slots() {
  std::vector<EffectSlot> v;
  for (const auto& e : effect_library())
    for (const ParamSpec& p : e->params()) v.push_back({e->name(), p.name, effect_pin_name(e->name(), p)});
  return v;
}

const std::vector<std::string> kClasses = {"backlash", "reversal_spike", "cyclic_x", "cyclic_y", "scale_mismatch"};

// ------------------------------------------------------------ files
// Local time now in a strftime format.
std::string local_time(const char* format) {
  std::time_t t = std::time(nullptr);
  std::tm tm{};
  localtime_r(&t, &tm);
  char b[40];
  std::strftime(b, sizeof b, format, &tm);
  return b;
}
std::string stamp_now() { return local_time("%Y%m%d-%H%M%S"); }
std::string iso_now() { return local_time("%Y-%m-%dT%H:%M:%S%z"); }

// latest.* -> target, atomically (a new symlink renamed over the old one).
bool link_atomic(const std::string& dir, const std::string& link, const std::string& target, std::string& error) {
  std::string tmp = dir + "/" + link + ".tmp." + std::to_string(static_cast<long>(getpid()));
  ::unlink(tmp.c_str());
  if (::symlink(target.c_str(), tmp.c_str()) != 0 || ::rename(tmp.c_str(), (dir + "/" + link).c_str()) != 0) {
    ::unlink(tmp.c_str());
    error = "cannot update " + dir + "/" + link;
    return false;
  }
  return true;
}

bool ensure_dir(const std::string& dir, std::string& error) {
  struct stat st{};
  if (::stat(dir.c_str(), &st) == 0) {
    if (S_ISDIR(st.st_mode) && ::access(dir.c_str(), W_OK) == 0) return true;
    error = "results folder '" + dir + "' is not a writable folder";
    return false;
  }
  std::string partial;
  std::stringstream ss(dir);
  std::string part;
  if (!dir.empty() && dir[0] == '/') partial = "/";
  while (std::getline(ss, part, '/')) {
    if (part.empty()) continue;
    partial += part + "/";
    ::mkdir(partial.c_str(), 0755);
  }
  if (::stat(dir.c_str(), &st) != 0 || !S_ISDIR(st.st_mode)) {
    error = "cannot create results folder '" + dir + "'";
    return false;
  }
  return true;
}

// Leftovers of a process killed while writing: temp files are never results.
void remove_temp_files(const std::string& dir) {
  DIR* d = ::opendir(dir.c_str());
  if (!d) return;
  std::vector<std::string> gone;
  while (dirent* e = ::readdir(d)) {
    std::string n = e->d_name;
    if (n.find(".tmp.") != std::string::npos) gone.push_back(dir + "/" + n);
  }
  ::closedir(d);
  for (const auto& p : gone) ::unlink(p.c_str());
}

// ------------------------------------------------------------ one test's outcome
struct Outcome {
  int fault = kFaultNoResult;
  std::string message;
  bool have_result = false;
  PinValues pins;  // result part (circularity, effects, ...)
  std::string stem;
};

// ------------------------------------------------------------ wiring check
// A capture wired to the wrong joints or signals: the commanded X or Y does
// not move (X_JOINT/Y_JOINT name another joint), X and Y are the same joint,
// or a measured position does not follow its command (X_MEAS_SIGNAL or
// Y_MEAS_SIGNAL carries another axis, a fixed value, or other units). The
// servo lag of a real test leaves the measurement within a few % of the
// commanded motion; these are off by tens of %.
double stddev(const std::vector<double>& v) {
  if (v.size() < 2) return 0;
  double mean = 0, sq = 0;
  for (double x : v) mean += x;
  mean /= static_cast<double>(v.size());
  for (double x : v) sq += (x - mean) * (x - mean);
  return std::sqrt(sq / static_cast<double>(v.size()));
}

bool wiring_fault(const Trajectory& traj, const Config& c, std::string& message) {
  const std::size_t n = traj.size();
  if (n < 200) return false;  // too short to tell (a partial test reports itself)
  const double sx = stddev(traj.x_cmd_mm), sy = stddev(traj.y_cmd_mm);
  const double larger = std::max(sx, sy);
  if (larger < 0.1) return false;  // nothing moved: not a circle test, said by the analysis
  char b[400];
  if (n >= 1000 && std::min(sx, sy) < 0.02 * larger) {
    const bool x_still = sx < sy;
    std::snprintf(b, sizeof b,
                  "the commanded %s (joint.%s.pos-cmd) hardly moves during the test (%.3f mm rms, %s %.3f mm): "
                  "[CIRCDIAG]%s_JOINT names the wrong joint",
                  x_still ? "X" : "Y", (x_still ? c.x_joint : c.y_joint).c_str(), std::min(sx, sy),
                  x_still ? "Y" : "X", larger, x_still ? "X" : "Y");
    message = b;
    return true;
  }
  std::vector<double> d(n);
  for (std::size_t i = 0; i < n; ++i) d[i] = traj.x_cmd_mm[i] - traj.y_cmd_mm[i];
  if (n >= 1000 && stddev(d) < 1e-3 * larger) {
    std::snprintf(b, sizeof b, "the commanded X and Y are the same motion: [CIRCDIAG]X_JOINT (%s) and Y_JOINT (%s) "
                  "name the same joint", c.x_joint.c_str(), c.y_joint.c_str());
    message = b;
    return true;
  }
  struct Axis {
    const char* name;
    const std::vector<double>& cmd;
    const std::vector<double>& meas;
    const std::string& signal;
    double cmd_rms;
  };
  for (const Axis& a : {Axis{"X", traj.x_cmd_mm, traj.x_fb_mm, c.x_meas_signal, sx},
                        Axis{"Y", traj.y_cmd_mm, traj.y_fb_mm, c.y_meas_signal, sy}}) {
    if (a.cmd_rms < 0.1) continue;
    for (std::size_t i = 0; i < n; ++i) d[i] = a.meas[i] - a.cmd[i];
    const double off = stddev(d) / a.cmd_rms;
    if (off > 0.3) {
      std::snprintf(b, sizeof b,
                    "the measured %s does not follow the commanded %s (difference %.0f %% of the motion): "
                    "[CIRCDIAG]%s_MEAS_SIGNAL (%s) carries another axis, a fixed value or other units",
                    a.name, a.name, 100 * off, a.name, a.signal.c_str());
      message = b;
      return true;
    }
  }
  return false;
}

// A measured position that is the command itself (a stepgen's position-fb
// counts the steps it was told to make): no error can show, the verdict is
// "cannot judge", never ok.
bool echoes_command(const Trajectory& traj, const Config& c, std::string& message) {
  const std::size_t n = traj.size();
  if (n < 200) return false;
  double worst = 0;
  for (std::size_t i = 0; i < n; ++i)
    worst = std::max({worst, std::fabs(traj.x_fb_mm[i] - traj.x_cmd_mm[i]), std::fabs(traj.y_fb_mm[i] - traj.y_cmd_mm[i])});
  if (worst > c.echo_tolerance_mm) return false;
  char b[400];
  std::snprintf(b, sizeof b,
                "cannot judge: the measured positions (%s, %s) never differ from the command by more than %.2g um "
                "over the whole test - they are the command itself (a stepper's stepgen position-fb, or a loopback): "
                "measure with a linear scale or an instrument",
                c.x_meas_signal.c_str(), c.y_meas_signal.c_str(), worst * 1000);
  message = b;
  return true;
}

// The test found in the capture against the test the configuration expects.
bool test_mismatch(const CircleTest& t, const Config& c, std::string& message) {
  char b[400];
  if (c.test_radius_mm > 0 && std::fabs(t.radius_mm - c.test_radius_mm) > std::max(0.01, 0.005 * c.test_radius_mm)) {
    std::snprintf(b, sizeof b, "the captured circle has radius %.3f mm, [CIRCDIAG]TEST_RADIUS_MM is %g: the G-code "
                  "does not run the configured test", t.radius_mm, c.test_radius_mm);
    message = b;
    return true;
  }
  if (c.test_feed_mm_min > 0 && std::fabs(t.feed_mm_min - c.test_feed_mm_min) > 0.02 * c.test_feed_mm_min) {
    std::snprintf(b, sizeof b, "the captured feed is %.0f mm/min, [CIRCDIAG]TEST_FEED_MM_MIN is %g: the G-code "
                  "does not run the configured test (or the feed override was not 100 %%)", t.feed_mm_min,
                  c.test_feed_mm_min);
    message = b;
    return true;
  }
  return false;
}

// The fault code of a failed analysis: an aborted, held or otherwise
// incomplete circle is a partial test; anything else an analysis failure.
int fault_of(AnalysisFailure failure) {
  switch (failure) {
    case AnalysisFailure::incomplete_test:
    case AnalysisFailure::not_a_circle_test: return kFaultPartial;
    default: return kFaultAnalysis;
  }
}

// Writes a capture CSV on its own thread; wait() gives the outcome (once
// joined, again the same). The destructor joins, so no path leaves it running.
class CaptureWriter {
 public:
  CaptureWriter(std::string path, const Trajectory& traj)
      : thread_([this, path = std::move(path), &traj] { ok_ = write_trajectory_csv(path, traj, error_); }) {}
  ~CaptureWriter() {
    if (thread_.joinable()) thread_.join();
  }
  bool wait(std::string& error) {
    if (thread_.joinable()) thread_.join();
    if (!ok_) error = error_;
    return ok_;
  }

 private:
  bool ok_ = false;
  std::string error_;
  std::thread thread_;  // last: starts after ok_ and error_ exist
};

class Analyser {
 public:
  explicit Analyser(const Config& c) : cfg_(c), slots_(effect_slots()) {}

  // The whole treatment of a captured test (worker thread): CSV, analysis,
  // JSON, plot, links, status. `lost`/`too_long` come from the capture.
  Outcome run(const Trajectory& traj, unsigned seq, bool lost, bool too_long) {
    Outcome o;
    o.stem = "circdiag-" + stamp_now() + "-" + std::to_string(seq);
    const std::string base = cfg_.results + "/" + o.stem;
    std::string err;
    // The capture is kept whatever the analysis says. It is written on a
    // second thread while the analysis runs; nothing is published before
    // it is on disk (wait() before any result file or link).
    CaptureWriter csv(base + ".csv", traj);
    std::string wiring;
    if (cfg_.config_fault != kFaultNone) {
      o.fault = cfg_.config_fault;
      o.message = cfg_.config_message;
    } else if (lost) {
      o.fault = kFaultOverrun;
      o.message = "samples were lost during the capture (the stream was full): the test is not used";
    } else if (too_long) {
      o.fault = kFaultTooLong;
      o.message = "the test had more than " + std::to_string(cfg_.max_samples) + " samples (MAX_SAMPLES)";
    } else if (echoes_command(traj, cfg_, wiring)) {
      o.fault = kFaultCannotJudge;
      o.message = wiring;
    } else if (wiring_fault(traj, cfg_, wiring)) {
      o.fault = kFaultWrongWiring;
      o.message = wiring;
    } else {
      AnalysisResult r;
      std::string mismatch;
      if (!analyze(traj, cfg_.analysis, r, err)) {
        o.fault = fault_of(r.failure);
        o.message = err;
      } else if (test_mismatch(r.test, cfg_, mismatch)) {
        o.fault = kFaultTestMismatch;
        o.message = mismatch;
      } else {
        fill_pins(r, o.pins);
        o.pins.samples = static_cast<int>(traj.size());
        if (!cfg_.machine_name.empty()) r.machine = cfg_.machine_name;
        if (r.time_utc.empty()) r.time_utc = iso_now();
        std::string json = to_json(r);
        std::size_t brace = json.find('{');
        std::vector<std::string> sees, blind;
        visibility(cfg_.measured_by, sees, blind);
        std::string extra = "\n  \"circdiag\": {\"test_seq\": " + std::to_string(seq) + ", \"captured_at\": \"" +
                            iso_now() + "\", \"capture_csv\": \"" + o.stem + ".csv\", \"plot\": \"" + o.stem +
                            ".png\", \"measured_by\": \"" + cfg_.measured_by + "\", \"sees\": " + json_list(sees) +
                            ", \"blind_to\": " + json_list(blind) + "},";
        if (brace != std::string::npos) json.insert(brace + 1, extra);
        if (!csv.wait(err)) return write_failed(o, err);
        if (!write_plots(r, base + ".png", err)) return write_failed(o, "plot: " + err);
        if (!write_file_atomic(base + ".json", json, err)) return write_failed(o, err);
        if (!link_atomic(cfg_.results, "latest.png", o.stem + ".png", err) ||
            !link_atomic(cfg_.results, "latest.csv", o.stem + ".csv", err) ||
            !link_atomic(cfg_.results, "latest.json", o.stem + ".json", err))
          return write_failed(o, err);
        // The fleet (docs/fleet.md): queued on disk, sent by its own thread; the gate never waits.
        if (!history::publish_result(cfg_.results, cfg_.mqtt_url, cfg_.mqtt_credentials, json, err))
          std::fprintf(stderr, "circle_diag: MQTT: %s\n", err.c_str());
        o.have_result = true;
        o.fault = r.verdict.ok ? kFaultNone : kFaultOutOfTolerance;
        for (std::size_t i = 0; i < r.verdict.reasons.size(); ++i)
          o.message += (i ? "; " : "") + r.verdict.reasons[i];
        if (o.message.empty()) o.message = "within tolerance";
      }
    }
    if (!csv.wait(err)) return write_failed(o, err);
    if (!o.have_result) {
      std::string fj = "{\"test_seq\": " + std::to_string(seq) + ", \"fault_code\": " + std::to_string(o.fault) +
                       ", \"fault\": \"" + fault_name(o.fault) + "\", \"message\": \"" + json_escape(o.message) +
                       "\", \"capture_csv\": \"" + o.stem + ".csv\", \"samples\": " + std::to_string(traj.size()) +
                       "}\n";
      if (!write_file_atomic(base + ".fault.json", fj, err)) return write_failed(o, err);
    }
    return o;
  }

  const std::vector<EffectSlot>& slots() const { return slots_; }

 private:
  Outcome& write_failed(Outcome& o, const std::string& err) {
    o.fault = kFaultWrite;
    o.message = "cannot write the results: " + err;
    o.have_result = false;
    return o;
  }

  void fill_pins(const AnalysisResult& r, PinValues& p) const {
    p.circularity_um = r.iso.G_bidirectional_um;
    p.hysteresis_um = r.iso.H_um;
    p.residual_rms_um = r.fit.residual_rms_um;
    p.measured_rms_um = r.measured_rms_um;
    p.noise_floor_um = r.noise_floor_um;
    p.radius_mm = r.test.radius_mm;
    p.feed_mm_min = r.test.feed_mm_min;
    p.unexplained = r.unexplained.present;
    p.effects.assign(slots_.size(), 0.0);
    for (std::size_t i = 0; i < slots_.size(); ++i)
      for (const FittedEffect& e : r.fit.effects)
        if (e.name == slots_[i].effect && e.params.count(slots_[i].param)) p.effects[i] = e.params.at(slots_[i].param);
    p.classes.assign(kClasses.size(), 0.0);
    if (r.recognition.present)
      for (std::size_t i = 0; i < kClasses.size() && i < r.recognition.rbf.size(); ++i)
        p.classes[i] = r.recognition.rbf[i];
  }

  const Config& cfg_;
  std::vector<EffectSlot> slots_;
};

// ------------------------------------------------------------ state shown on the pins
struct State {
  PinValues pins;
  bool have_result = false;
  std::chrono::steady_clock::time_point result_time{};
  std::chrono::steady_clock::time_point test_end_time{};  // the last sample of the test was read
  double result_latency_ms = -1;  // from the end of the last test to its result on the pins
  int result_fault = kFaultNoResult;  // fault of the last finished test
  std::string message = "no test since the analyser started";
  std::string stem;
};

std::string status_json(const State& s, const Config& c, unsigned seq) {
  std::ostringstream o;
  o << "{\"ok\": " << (s.pins.ok ? "true" : "false") << ", \"fault_code\": " << s.pins.fault_code
    << ", \"fault\": \"" << fault_name(s.pins.fault_code) << "\", \"message\": \"" << json_escape(s.message)
    << "\", \"test_seq\": " << seq << ", \"tests\": " << s.pins.tests << ", \"result\": "
    << (s.have_result ? "\"" + s.stem + ".json\"" : std::string("null")) << ", \"measured_by\": \""
    << c.measured_by << "\", \"result_latency_ms\": " << s.result_latency_ms << ", \"updated_at\": \"" << iso_now()
    << "\"}\n";
  return o.str();
}

void write_status(const State& s, const Config& c, unsigned seq) {
  std::string err;
  if (!write_file_atomic(c.results + "/status.json", status_json(s, c, seq), err))
    std::fprintf(stderr, "circle_diag: %s\n", err.c_str());
}

// ------------------------------------------------------------ replay (no HAL)
int replay(const Config& c) {
  Trajectory traj;
  std::string err;
  if (c.config_fault != kFaultNone) {  // CLI: one line, exit 2; status.json says it too
    State s;
    s.pins.fault_code = c.config_fault;
    s.message = c.config_message;
    write_status(s, c, 0);
    std::fprintf(stderr, "circle_diag: %s (fault %d %s)\n", c.config_message.c_str(), c.config_fault,
                 fault_name(c.config_fault));
    return 2;
  }
  if (!load_trajectory(c.replay, traj, err)) {
    std::fprintf(stderr, "circle_diag: %s\n", err.c_str());
    return 2;
  }
  Analyser an(c);
  Outcome o = an.run(traj, 0, false, false);
  State s;
  s.pins.fault_code = o.fault;
  s.pins.ok = o.fault == kFaultNone;
  s.pins.tests = 1;
  s.have_result = o.have_result;
  s.stem = o.stem;
  s.message = o.message;
  write_status(s, c, 0);
  std::printf("%s", status_json(s, c, 0).c_str());
  return o.fault == kFaultNone || o.fault == kFaultOutOfTolerance ? 0 : 1;
}

// ------------------------------------------------------------ the HAL loop
int run_hal(const Config& c) {
  Analyser an(c);
  std::vector<std::string> effect_pins, class_pins;
  for (const auto& s : an.slots()) effect_pins.push_back(s.pin);
  for (const auto& k : kClasses) class_pins.push_back("recognition-" + hyphen(k));

  HalAdapter hal;
  std::string err;
  if (!hal.init(c.name, effect_pins, class_pins, err)) {
    std::fprintf(stderr, "circle_diag: %s\n", err.c_str());
    return 1;
  }

  // Buffers: the collector fills `capture`, the worker analyses `work`;
  // they are swapped (no allocation) when a test ends.
  Trajectory capture, work;
  capture.reserve(c.max_samples);
  work.reserve(c.max_samples);
  std::vector<StreamSample> buf(4096);

  State st;
  st.pins.effects.assign(an.slots().size(), 0.0);
  st.pins.classes.assign(kClasses.size(), 0.0);
  st.pins.fault_code = kFaultNoResult;
  if (c.config_fault != kFaultNone) {
    st.pins.fault_code = st.result_fault = c.config_fault;
    st.message = c.config_message;
    std::fprintf(stderr, "circle_diag: %s: ok stays false (fault %d %s)\n", c.config_message.c_str(), c.config_fault,
                 fault_name(c.config_fault));
  }
  const std::string marker = c.results + "/.in-progress";
  if (::access(marker.c_str(), F_OK) == 0) {
    st.pins.fault_code = st.result_fault = kFaultLostTest;
    st.message = "the analyser was restarted during a test: that test is lost, run it again";
    ::unlink(marker.c_str());
  }

  // Worker thread.
  std::mutex mu;
  std::condition_variable cv;
  bool job = false, done = false, quit = false;
  unsigned job_seq = 0;
  bool job_lost = false, job_long = false;
  Outcome result;
  std::thread worker([&] {
    std::unique_lock<std::mutex> lk(mu);
    for (;;) {
      cv.wait(lk, [&] { return job || quit; });
      if (quit && !job) return;
      lk.unlock();
      Outcome o = an.run(work, job_seq, job_lost, job_long);
      lk.lock();
      result = std::move(o);
      job = false;
      done = true;
    }
  });

  // Ready at once: under TWOPASS `loadusr -Wn` runs (and waits for this)
  // before any loadrt, so circle_capture's stream may not exist yet. It is
  // attached below, retried until it appears (fault no-stream after
  // STREAM_WAIT_S, retrying still).
  hal.ready();
  write_status(st, c, 0);
  const auto started = std::chrono::steady_clock::now();
  auto since = [](std::chrono::steady_clock::time_point t) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
  };
  bool stream_reported = false;
  while (!g_stop && !hal.attach(c.key, err)) {
    if (since(started) > c.stream_wait_s && !stream_reported) {
      stream_reported = true;
      st.pins.fault_code = st.result_fault = kFaultNoStream;
      st.message = err + "; waited " + std::to_string(static_cast<int>(c.stream_wait_s)) +
                   " s ([CIRCDIAG]STREAM_WAIT_S), still trying";
      std::fprintf(stderr, "circle_diag: %s (fault %d %s)\n", st.message.c_str(), kFaultNoStream,
                   fault_name(kFaultNoStream));
      write_status(st, c, 0);
    }
    ++st.pins.heartbeat;
    hal.publish(st.pins);
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
  }
  if (stream_reported) {
    st.pins.fault_code = st.result_fault = kFaultNoResult;
    st.message = "no test since the analyser started";
  }
  const auto attached_at = std::chrono::steady_clock::now();
  unsigned machine_lost = hal.machine_lost();
  bool machine_lost_pending = false;
  // The measured-position pins must carry a signal that something writes
  // (a misspelt X_MEAS_SIGNAL makes a new, empty signal). Checked once the
  // configuration's nets are made (a few seconds after the stream exists:
  // TWOPASS links after loading) and again at every test.
  int writer_fault = kFaultNone;
  std::string writer_message;
  bool writers_checked = false;
  auto check_writers = [&]() {
    writers_checked = true;
    writer_fault = kFaultNone;
    writer_message.clear();
    struct M {
      const char* pin;
      const std::string& key_value;
      const char* key;
    };
    for (const M& m : {M{"circle-capture.x-meas", c.x_meas_signal, "X_MEAS_SIGNAL"},
                       M{"circle-capture.y-meas", c.y_meas_signal, "Y_MEAS_SIGNAL"}}) {
      std::string sig;
      int w = HalAdapter::signal_writers(m.pin, sig);
      if (w > 0) continue;
      writer_fault = kFaultNoWriter;
      writer_message = w < 0 ? std::string(m.pin) + " is linked to no signal: [CIRCDIAG]" + m.key +
                                   " names nothing to measure (is circdiag.hal loaded after your feedback's HAL file?)"
                             : std::string("signal '") + sig + "' on " + m.pin + " has no writer: [CIRCDIAG]" + m.key +
                                   " = '" + m.key_value + "' names a signal nothing drives (misspelt, or made by "
                                   "circdiag.hal itself); name the signal of your feedback, scale or instrument";
      std::fprintf(stderr, "circle_diag: %s: ok stays false (fault %d %s)\n", writer_message.c_str(), kFaultNoWriter,
                   fault_name(kFaultNoWriter));
      break;
    }
  };

  // Collector.
  bool collecting = false, lost = false, too_long = false, skipping = false;
  unsigned seq = 0, skip_seq = 0;
  bool analysing = false;
  unsigned analysed_seq = 0;

  auto start_test = [&](unsigned s) {
    check_writers();
    capture.clear();
    collecting = true;
    lost = too_long = false;
    seq = s;
    st.pins.testing = true;
    st.message = "test " + std::to_string(s) + " running";
    std::string e;
    write_file_atomic(marker, std::to_string(s) + "\n", e);
    write_status(st, c, s);
  };
  auto end_test = [&]() {
    collecting = false;
    st.test_end_time = std::chrono::steady_clock::now();
    std::lock_guard<std::mutex> lk(mu);
    if (job || analysing) {
      st.result_fault = kFaultBusy;
      st.message = "test " + std::to_string(seq) + " ended while the previous one was still analysed: dropped";
      ++st.pins.tests;
      st.pins.last_seq = static_cast<int>(seq);
      return;
    }
    std::swap(capture, work);
    job_seq = seq;
    job_lost = lost;
    job_long = too_long;
    job = true;
    analysing = true;
    analysed_seq = seq;
    cv.notify_one();
  };

  auto take_finished = [&]() {
    bool finished = false;
    Outcome o;
    {
      std::lock_guard<std::mutex> lk(mu);
      if (done) {
        done = false;
        analysing = false;
        finished = true;
        o = std::move(result);
      }
    }
    if (finished) {
      st.result_fault = o.fault;
      st.message = o.message;
      st.pins.last_seq = static_cast<int>(analysed_seq);
      ++st.pins.tests;
      if (o.have_result) {
        PinValues keep = st.pins;
        st.pins = o.pins;
        st.pins.tests = keep.tests;
        st.pins.last_seq = keep.last_seq;
        st.pins.heartbeat = keep.heartbeat;
        st.have_result = true;
        st.stem = o.stem;
        st.result_time = std::chrono::steady_clock::now();
      } else {
        st.have_result = false;
      }
      if (!collecting) ::unlink(marker.c_str());
    }
    return finished;
  };

  while (!g_stop) {
    int n = hal.read(buf.data(), static_cast<int>(buf.size()));
    for (int i = 0; i < n; ++i) {
      const StreamSample& s = buf[i];
      bool first = s.flags & kFlagFirst, last = s.flags & kFlagLast;
      if (collecting && s.seq != seq) {  // a new test without the end of the last: treat it as cut off
        lost = true;
        end_test();
      }
      if (!collecting) {
        if (first && !last) {
          skipping = false;
          start_test(s.seq);
        } else if (!skipping || s.seq != skip_seq) {  // joined a test mid-way (analyser started late)
          skipping = true;
          skip_seq = s.seq;
          st.result_fault = kFaultLostTest;
          st.have_result = false;
          st.message = "joined test " + std::to_string(s.seq) + " mid-way: it is not analysed";
          st.pins.last_seq = static_cast<int>(s.seq);
        }
      }
      if (!collecting) continue;
      if (s.flags & kFlagLost) lost = true;
      if (last) {
        end_test();
        continue;
      }
      // Machine units to mm at this boundary; a joint's feedback without
      // LinuxCNC's own compensation (BACKLASH, COMP_FILE moved the motor by
      // it: the path is pos-cmd, what the joint did is motor-pos-fb -
      // motor-offset - compensation, i.e. joint.N.pos-fb). A scale or an
      // instrument sees the load, which the compensation really moved.
      const double k = c.mm_per_unit;
      const bool joint = c.measured_by == "joint-feedback";
      if (capture.size() < c.max_samples)
        capture.push_back(s.t, k * s.x_cmd, k * s.y_cmd, k * (s.x_meas - (joint ? s.x_comp : 0.0)),
                          k * (s.y_meas - (joint ? s.y_comp : 0.0)));
      else
        too_long = true;
    }

    bool finished = take_finished();

    if (!writers_checked && since(attached_at) > 3.0) check_writers();
    // E-stop, un-homing or a following error since the result: it no
    // longer describes this machine's state (circle_capture counts them).
    const unsigned ml = hal.machine_lost();
    if (ml != machine_lost) {
      machine_lost = ml;
      machine_lost_pending = true;
    }
    if (machine_lost_pending && !collecting && !analysing) {
      machine_lost_pending = false;
      if (st.have_result || st.result_fault == kFaultNone || st.result_fault == kFaultOutOfTolerance) {
        st.have_result = false;
        st.result_fault = kFaultMachineLost;
        st.message = "E-stop, un-homed or following error since the last result: run the circle test again";
      }
    }

    // What the pins say now.
    int fault = st.result_fault;
    double age = 0;
    if (st.have_result) {
      age = std::chrono::duration<double>(std::chrono::steady_clock::now() - st.result_time).count();
      if (age > c.max_age_s && (fault == kFaultNone || fault == kFaultOutOfTolerance)) fault = kFaultStale;
    }
    bool busy = collecting || analysing;
    st.pins.testing = busy;
    if (busy) fault = kFaultTesting;
    if (writer_fault != kFaultNone && !busy) {
      fault = writer_fault;
      st.message = writer_message;
    }
    if (c.config_fault != kFaultNone) fault = c.config_fault;  // until the configuration is fixed
    int previous = st.pins.fault_code;
    st.pins.fault_code = fault;
    st.pins.age_s = age;
    st.pins.ok = fault == kFaultNone;
    st.pins.result_ready = st.have_result && !busy;
    ++st.pins.heartbeat;
    hal.publish(st.pins);
    if (finished)
      st.result_latency_ms =
          std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - st.test_end_time).count();
    if (finished || fault != previous) {
      if (fault == kFaultStale) st.message = "the last result is older than MAX_AGE_S: run the circle test again";
      write_status(st, c, collecting ? seq : analysed_seq);
    }
    if (n == 0) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }

  {
    std::lock_guard<std::mutex> lk(mu);
    quit = true;
  }
  cv.notify_one();
  worker.join();
  if (take_finished()) {  // a result that came in during shutdown
    st.pins.fault_code = st.result_fault;
    st.pins.ok = st.result_fault == kFaultNone;
    write_status(st, c, analysed_seq);
  }
  hal.shutdown();
  return 0;
}

}  // namespace
}  // namespace circdiag

int main(int argc, char** argv) {
  using namespace circdiag;
  tune_malloc_for_analysis();
  Config c;
  std::string err;
  if (!parse_args(argc, argv, c, err)) {
    std::fprintf(stderr, "circle_diag: %s (see --help)\n", err.c_str());
    return 2;
  }
  if (!ensure_dir(c.results, err)) {
    std::fprintf(stderr, "circle_diag: %s\n", err.c_str());
    return 2;
  }
  remove_temp_files(c.results);
  std::signal(SIGTERM, on_signal);
  std::signal(SIGINT, on_signal);
  if (!c.replay.empty()) return replay(c);
  return run_hal(c);
}
