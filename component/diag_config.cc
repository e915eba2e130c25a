#include "diag_config.h"

#include <sys/stat.h>

#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdlib>
#include <vector>

#include "circdiag_policy.h"
#include "effect.h"
#include "linuxcnc_ini.h"
#include "recognition/classifiers.h"
#include "recognition/recognize.h"

namespace circdiag {

const char* const kUsage =
    "usage: circle_diag --results DIR [--ini FILE] [--config FILE] [--key N] [--name NAME]\n"
    "                   [--max-age-s S] [--replay CAPTURE.csv]...\n"
    "(--replay more than once: the captures are the tests of one series)\n";

namespace {

// A positive int, decimal or 0x-hexadecimal (the stream key).
bool parse_key(const std::string& text, int& key) {
  const bool hex = text.size() > 2 && text[0] == '0' && (text[1] == 'x' || text[1] == 'X');
  const char* first = text.data() + (hex ? 2 : 0);
  const char* last = text.data() + text.size();
  long v = 0;
  auto [end, ec] = std::from_chars(first, last, v, hex ? 16 : 10);
  if (ec != std::errc() || end != last || first == last || v <= 0 || v > 0x7fffffff) return false;
  key = static_cast<int>(v);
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

// [CIRCDIAG] and [TRAJ] as LinuxCNC reads them: its own IniFile (first value wins).
bool apply_ini(Config& c, const std::string& path, std::string& error) {
  LinuxcncIni file;
  if (!file.open(path, error)) return false;
  const IniValue kv = file.section("CIRCDIAG"), traj = file.section("TRAJ");
  c.config_read = true;
  if (!traj("LINEAR_UNITS").empty()) {
    c.linear_units = traj("LINEAR_UNITS");
    c.mm_per_unit = mm_per_unit_of(c.linear_units);
    if (c.mm_per_unit <= 0) {
      error = "[TRAJ]LINEAR_UNITS = '" + c.linear_units +
              "': expected mm, metric, in, inch or imperial";
      return false;
    }
  }
  auto num = [&](const char* k, double& dst) {
    const std::string v = kv(k);
    if (v.empty()) return true;
    if (!parse_number(v, dst)) {
      error = std::string("[CIRCDIAG]") + k + ": not a number: '" + v + "'";
      return false;
    }
    return true;
  };
  // A tolerance that is wrong does not stop the analyser (LinuxCNC would not start):
  // it runs with ok false and fault bad-tolerance, saying which line to fix.
  std::string fault;
  c.circularity_given |= read_tolerances(kv, c.analysis.tolerances, fault);
  read_tolerance(kv, "MAX_AGE_S", true,
                 "the result's age limit must be a positive number of seconds", c.max_age_s, fault);
  read_tolerance(kv, "TEST_RADIUS_MM", false,
                 "the test's radius must be a number of mm (0: not checked)",
                 c.expect.test_radius_mm, fault);
  read_tolerance(kv, "TEST_FEED_MM_MIN", false,
                 "the test's feed must be a number of mm/min (0: not checked)",
                 c.expect.test_feed_mm_min, fault);
  double series_tests = 0;
  const char* series_what = "the number of tests of a series must be 0 (no series) or 2 to 60";
  if (read_tolerance(kv, "SERIES_TESTS", false, series_what, series_tests, fault)) {
    if (series_tests == 0 ||
        (series_tests == std::floor(series_tests) && series_tests >= 2 && series_tests <= 60))
      c.series_tests = static_cast<int>(series_tests);
    else if (fault.empty())
      fault = "[CIRCDIAG]SERIES_TESTS = '" + kv("SERIES_TESTS") + "': " + series_what;
  }
  if (!fault.empty()) c.fault(Fault::bad_tolerance, fault);
  struct Name {
    const char* key;
    std::string& dst;
  };
  for (const Name& n : {Name{"X_JOINT", c.expect.x_joint}, Name{"Y_JOINT", c.expect.y_joint},
                        Name{"X_MEAS_SIGNAL", c.expect.x_meas_signal},
                        Name{"Y_MEAS_SIGNAL", c.expect.y_meas_signal},
                        Name{"Z_JOINT", c.expect.z_joint},
                        Name{"Z_MEAS_SIGNAL", c.expect.z_meas_signal}})
    if (!kv(n.key).empty() && n.dst == "?") n.dst = kv(n.key);
  if (c.models.empty()) c.models = kv("MODELS");
  if (c.machine_name.empty()) c.machine_name = kv("MACHINE_NAME");
  if (c.mqtt_url.empty()) c.mqtt_url = kv("MQTT_URL");
  if (c.mqtt_credentials.empty()) c.mqtt_credentials = kv("MQTT_CREDENTIALS");
  double max_samples = static_cast<double>(c.max_samples);
  int key = c.key;
  if (!num("MAX_SAMPLES", max_samples)) return false;
  if (!kv("STREAM_KEY").empty() && !parse_key(kv("STREAM_KEY"), key)) {
    error = "[CIRCDIAG]STREAM_KEY: not a number: '" + kv("STREAM_KEY") + "'";
    return false;
  }
  if (!num("STREAM_WAIT_S", c.stream_wait_s)) return false;
  if (max_samples < 1000 || max_samples > 2e7) {
    error = "[CIRCDIAG]MAX_SAMPLES must be between 1000 and 20000000";
    return false;
  }
  c.max_samples = static_cast<std::size_t>(max_samples);
  if (!c.key_given) c.key = key;
  if (!kv("EFFECTS").empty()) c.analysis.effects = kv("EFFECTS");
  if (!kv("MEASURED_BY").empty()) c.measured_by = kv("MEASURED_BY");
  if (c.results.empty()) c.results = kv("RESULTS");
  std::string effect_fault;
  read_effect_max(kv, c.analysis.tolerances, effect_fault);
  if (!effect_fault.empty()) c.fault(Fault::bad_tolerance, effect_fault);
  return true;
}

// The recognition models must be the ones of this version's features: a
// model file for other features (or a corrupt one) is a configuration
// fault, not a silent absence of the recognition block.
void check_recognition_models(Config& c) {
  const std::string dir = c.models.empty() ? default_model_dir() : c.models;
  struct stat st {};
  bool present = ::stat((dir + "/" + recognition::kSvmFileName).c_str(), &st) == 0 ||
                 ::stat((dir + "/" + recognition::kRbfFileName).c_str(), &st) == 0;
  if (!present && c.models.empty())
    return;  // no recognition installed: the JSON has no recognition block
  recognition::Models m;
  std::string err;
  if (!recognition::load_models(dir, m, err))
    c.fault(Fault::bad_model, std::string("recognition models") +
                                  (c.models.empty() ? "" : " ([CIRCDIAG]MODELS)") + ": " + err);
}

// A gate limit on an effect the source cannot see: refused (fault bad-tolerance).
void check_visible_limits(Config& c) {
  const std::string blind = blind_limits(c.analysis.tolerances, c.measured_by);
  if (!blind.empty()) c.fault(Fault::bad_tolerance, blind);
}

// A gate limit on an effect no test of this machine has (backlash_y on a
// lathe, backlash_z where Z is not sampled) would pass any machine: refused
// (fault bad-tolerance). The machine's axes are those [CIRCDIAG] names a
// joint for; its planes those of two of them. A test in one plane is judged
// on that plane's effects only (analyze: a limit on another plane's effect
// has no value in it), so a mill's XY and ZX limits live side by side.
void check_limits_in_planes(Config& c) {
  std::string axes;
  for (const auto& [letter, joint] :
       {std::pair<char, const std::string*>{'x', &c.expect.x_joint}, {'y', &c.expect.y_joint}, {'z', &c.expect.z_joint}})
    if (*joint != "?") axes += letter;
  std::vector<PlaneAxes> planes;
  for (const PlaneAxes& p : {kPlaneXY, PlaneAxes{{'z', 'x'}}, PlaneAxes{{'y', 'z'}}})
    if (axes.find(p[0]) != std::string::npos && axes.find(p[1]) != std::string::npos) planes.push_back(p);
  if (planes.empty()) return;  // the INI names no two joints: nothing to check against
  std::string names, plane_names;
  for (const PlaneAxes& p : planes)
    plane_names += (plane_names.empty() ? "" : ", ") + std::string{static_cast<char>(std::toupper(p[0])),
                                                                    static_cast<char>(std::toupper(p[1]))};
  for (const auto& limit : c.analysis.tolerances.effect_max) {
    const Effect* e = find_effect(limit.first);
    bool of_a_plane = false;
    for (const PlaneAxes& p : planes) of_a_plane = of_a_plane || (e && effect_in_plane(*e, p));
    if (!of_a_plane) names += (names.empty() ? "" : ", ") + limit.first;
  }
  if (names.empty()) return;
  std::string joints;
  for (char a : axes) joints += (joints.empty() ? "" : ", ") + std::string(1, static_cast<char>(std::toupper(a))) + "_JOINT";
  c.fault(Fault::bad_tolerance, "[CIRCDIAG]EFFECT_MAX limits " + names + ", which no test on this machine has (its " +
                                    "planes: " + plane_names + "; [CIRCDIAG] names " + joints +
                                    "): the gate would pass any value; remove them");
}

}  // namespace

bool configure(int argc, char** argv, Config& c, bool& help, std::string& error) {
  help = false;
  std::string config_file;
  bool max_age_given = false;
  double max_age_cli = c.max_age_s;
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
      if (!value(v)) return false;
      if (c.replay.empty()) c.replay = v;
      c.replays.push_back(v);
    } else if (a == "--name") {
      if (!value(c.name)) return false;
    } else if (a == "--key") {
      if (!value(v)) return false;
      if (!parse_key(v, c.key)) {
        error = "--key: expected a positive integer, got '" + v + "'";
        return false;
      }
      c.key_given = true;
    } else if (a == "--max-age-s") {
      double s = 0;
      if (!value(v) || !parse_number(v, s) || s <= 0) {
        error = "--max-age-s: expected a positive number";
        return false;
      }
      max_age_cli = s;
      max_age_given = true;
    } else if (a == "-h" || a == "--help") {
      help = true;
      return true;
    } else {
      error = "unknown argument '" + a + "'";
      return false;
    }
  }
  if (c.ini.empty() && config_file.empty()) {
    const char* env = std::getenv("INI_FILE_NAME");
    if (env && *env) c.ini = env;
  }
  if (!c.ini.empty() && !apply_ini(c, c.ini, error)) return false;
  if (!config_file.empty() && !apply_ini(c, config_file, error)) return false;
  if (max_age_given) c.max_age_s = max_age_cli;
  if (c.results.empty()) {
    error = "no results folder: give --results DIR or [CIRCDIAG]RESULTS";
    return false;
  }
  if (c.config_read && !c.circularity_given)
    c.fault(Fault::bad_tolerance,
            "[CIRCDIAG]CIRCULARITY_UM is missing: set the circularity tolerance (um)");
  std::vector<ModelTerm> terms;
  bool all = false;
  std::string model_error;
  if (!parse_model_terms(c.analysis.effects, terms, all, model_error))
    c.fault(Fault::bad_model, "[CIRCDIAG]EFFECTS = '" + c.analysis.effects + "': " + model_error);
  c.analysis.models_dir = c.models;  // analyze() hands it to recognize()
  check_recognition_models(c);
  if (c.measured_by != "joint-feedback" && c.measured_by != "linear-scale" &&
      c.measured_by != "instrument") {
    error = "[CIRCDIAG]MEASURED_BY must be joint-feedback, linear-scale or instrument, not '" +
            c.measured_by + "'";
    return false;
  }
  check_visible_limits(c);
  check_limits_in_planes(c);
  return true;
}

}  // namespace circdiag
