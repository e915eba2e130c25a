#include "compensation.h"
#include "trace_format.h"


#include <sys/stat.h>
#include <unistd.h>

#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>

#include "analysis.h"
#include "circle_test.h"
#include "effect.h"
#include "file_safety.h"
#include "linuxcnc_ini.h"
#include "remedy.h"
#include "simulator.h"
#include "trajectory.h"

namespace circdiag {

namespace {

namespace lim = comp_limits;
constexpr double kPi = 3.14159265358979323846;

std::string trim(const std::string& s) {
  std::size_t a = s.find_first_not_of(" \t\r\n"), b = s.find_last_not_of(" \t\r\n");
  return a == std::string::npos ? "" : s.substr(a, b - a + 1);
}

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

// "[NAME]" -> NAME, else "".
std::string section_of(const std::string& line) {
  std::string t = trim(line);
  if (t.size() > 2 && t.front() == '[' && t.back() == ']') return trim(t.substr(1, t.size() - 2));
  return "";
}

bool key_of(const std::string& line, std::string& key, std::string& value) {
  std::string t = trim(line);
  if (t.empty() || t[0] == '#' || t[0] == ';' || t[0] == '[') return false;
  std::size_t eq = t.find('=');
  if (eq == std::string::npos) return false;
  key = trim(t.substr(0, eq));
  value = trim(t.substr(eq + 1));
  return !key.empty();
}

using remedy::fmt;

// A user's text quoted on one line.
std::string qtext(const std::string& s) { return "'" + printable_message(s, 60) + "'"; }

// A whole number, the value as a person reads it: finite numbers by %.6g,
// the others by name.
std::string number_text(double v) {
  if (std::isnan(v)) return "NaN";
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  return fmt("%.6g", v);
}

// The whole string is one finite number (leading/trailing blanks allowed);
// no inline comment, no unit, no hex.
bool strict_number(const std::string& text, double& out) {
  std::string t = trim(text);
  if (t.empty()) return false;
  for (char c : t)
    if (!(std::isdigit(static_cast<unsigned char>(c)) || c == '+' || c == '-' || c == '.' ||
          c == 'e' || c == 'E'))
      return false;
  char* end = nullptr;
  out = std::strtod(t.c_str(), &end);
  return end == t.c_str() + t.size() && std::isfinite(out);
}

// Reads a regular file of at most kMaxFileBytes (a folder, FIFO or device refused).
bool read_regular_file(const std::string& path, const std::string& what, std::string& text,
                       std::string& error) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) {
    error = "cannot read the " + what + " " + qtext(path) + " (no such file)";
    return false;
  }
  if (!S_ISREG(st.st_mode)) {
    error = "the " + what + " " + qtext(path) + " is not a regular file" +
            (S_ISDIR(st.st_mode) ? " (a folder)" : "");
    return false;
  }
  if (static_cast<unsigned long long>(st.st_size) > lim::kMaxFileBytes) {
    error = "the " + what + " " + qtext(path) + " is larger than " +
            std::to_string(lim::kMaxFileBytes >> 20) + " MB";
    return false;
  }
  if (!read_file_text(path, text, error)) {
    error = "cannot read the " + what + " " + qtext(path);
    return false;
  }
  return true;
}

}  // namespace

// ---------------------------------------------------------------- IniText

bool IniText::load(const std::string& path, std::string& error) {
  std::string text;
  if (!read_regular_file(path, "INI file", text, error)) return false;
  set_text(text);
  bool any_section = false;
  for (const auto& l : lines_) any_section = any_section || !section_of(l).empty();
  if (!any_section) {
    error = qtext(path) + " is not an INI file (no [SECTION])";
    return false;
  }
  return true;
}

void IniText::set_text(const std::string& text) {
  reader_.reset();
  lines_.clear();
  std::stringstream in(text);
  for (std::string l; std::getline(in, l);) lines_.push_back(l);
}

bool IniText::has_section(const std::string& section) const { return section_count(section) > 0; }

int IniText::section_count(const std::string& section) const {
  int n = 0;
  for (const auto& l : lines_)
    if (section_of(l) == section) ++n;
  return n;
}

std::optional<std::string> IniText::get(const std::string& section, const std::string& key) const {
  const std::optional<std::string> written = written_value(section, key);
  if (!have_linuxcnc_ini_parser()) return written;
  if (!reader_) {
    auto reader = std::make_shared<LinuxcncIni>();
    std::string error;
    if (!reader->open_text(text(), error)) return std::nullopt;
    reader_ = reader;
  }
  const std::optional<std::string> read = reader_->find(section.c_str(), key.c_str());
  // LinuxCNC reads `KEY =` as absent (its default); a key written without a
  // value is "" here, so that compensate refuses it rather than guess.
  if (!read && written && written->empty()) return std::string();
  return read;
}

std::optional<std::string> IniText::written_value(const std::string& section, const std::string& key) const {
  // The first block of that section, its first `key` line, as written.
  std::string cur, k, v;
  bool seen = false;
  for (const auto& l : lines_) {
    std::string s = section_of(l);
    if (!s.empty()) {
      if (cur == section && seen) return std::nullopt;
      cur = s;
      seen = seen || s == section;
      continue;
    }
    if (cur == section && key_of(l, k, v) && k == key) return v;
  }
  return std::nullopt;
}

std::optional<double> IniText::get_number(const std::string& section,
                                          const std::string& key) const {
  auto v = get(section, key);
  double d = 0;
  if (!v || !strict_number(*v, d)) return std::nullopt;
  return d;
}

void IniText::set(const std::string& section, const std::string& key, const std::string& value,
                  const std::string& comment) {
  reader_.reset();
  std::string cur, k, v;
  std::ptrdiff_t last_key = -1, header = -1;
  for (std::size_t i = 0; i < lines_.size(); ++i) {
    std::string s = section_of(lines_[i]);
    if (!s.empty()) {
      if (header >= 0 && cur == section) break;  // only the first block, as LinuxCNC reads it
      cur = s;
      if (s == section) header = static_cast<std::ptrdiff_t>(i);
      continue;
    }
    if (cur != section || !key_of(lines_[i], k, v)) continue;
    last_key = static_cast<std::ptrdiff_t>(i);
    if (k == key) {
      lines_[i] = key + " = " + value;
      if (!comment.empty())
        lines_.insert(lines_.begin() + static_cast<std::ptrdiff_t>(i), "# " + comment);
      return;
    }
  }
  std::vector<std::string> add;
  if (!comment.empty()) add.push_back("# " + comment);
  add.push_back(key + " = " + value);
  if (header < 0) {
    lines_.push_back("");
    lines_.push_back("[" + section + "]");
    lines_.insert(lines_.end(), add.begin(), add.end());
    return;
  }
  std::ptrdiff_t at = (last_key >= 0 ? last_key : header) + 1;
  lines_.insert(lines_.begin() + at, add.begin(), add.end());
}

void IniText::prepend_comment(const std::string& comment) {
  reader_.reset();
  std::vector<std::string> add;
  std::stringstream in(comment);
  for (std::string l; std::getline(in, l);) add.push_back("# " + l);
  lines_.insert(lines_.begin(), add.begin(), add.end());
}

std::string IniText::text() const {
  std::string o;
  for (const auto& l : lines_) o += l + "\n";
  return o;
}

// ---------------------------------------------------------------- tables

bool parse_comp_text(const std::string& text, const std::string& path, int type,
                     std::vector<CompPoint>& out, std::string& error, double units_per_mm) {
  out.clear();
  if (type != 0 && type != 1) {
    error = "COMP_FILE_TYPE must be 0 or 1 for " + qtext(path);
    return false;
  }
  if (!(units_per_mm > 0) || !std::isfinite(units_per_mm)) {
    error = "bad LINEAR_UNITS for " + qtext(path);
    return false;
  }
  std::stringstream in(text);
  int line_no = 0;
  for (std::string l; std::getline(in, l);) {
    ++line_no;
    double v[3];
    char tail = 0;
    // As LinuxCNC (usrmotLoadComp: sscanf "%lf %lf %lf"): the table ends at
    // the first line that is not three numbers.
    if (std::sscanf(l.c_str(), "%lf %lf %lf", &v[0], &v[1], &v[2]) != 3) break;
    (void)tail;
    for (double x : v)
      if (!std::isfinite(x)) {
        error = "the compensation file " + qtext(path) + " line " + std::to_string(line_no) + " " +
                qtext(trim(l)) + ": " + number_text(x) + " is not a finite number";
        return false;
      }
    for (double& x : v) x /= units_per_mm;
    double nom = v[0], fwd = v[1], rev = v[2];
    if (type == 0) {
      fwd = nom - fwd;
      rev = nom - rev;
    }
    if (!out.empty() && !(nom > out.back().nominal_mm)) {
      error = "the compensation file " + qtext(path) + " line " + std::to_string(line_no) + " " +
              qtext(trim(l)) + ": nominals must ascend (LinuxCNC's table is sorted)";
      return false;
    }
    if (std::fabs(nom) > lim::kMaxTravelMm || std::fabs(fwd) > lim::kMaxTrimMm ||
        std::fabs(rev) > lim::kMaxTrimMm) {
      error = "the compensation file " + qtext(path) + " line " + std::to_string(line_no) + " " +
              qtext(trim(l)) + ": a trim above " + fmt("%g", lim::kMaxTrimMm) +
              " mm (or a nominal beyond " + fmt("%g", lim::kMaxTravelMm) + " mm)";
      return false;
    }
    out.push_back({nom, fwd, rev});
    if (out.size() > lim::kMaxCompRows) {
      error = "the compensation file " + qtext(path) + " has more than " +
              std::to_string(lim::kMaxCompRows) + " rows (LinuxCNC's limit per joint)";
      return false;
    }
  }
  if (out.empty()) {
    error = "the compensation file " + qtext(path) +
            " has no table (its first line is not three numbers)";
    return false;
  }
  return true;
}

bool read_comp_file(const std::string& path, int type, std::vector<CompPoint>& out,
                    std::string& error, double units_per_mm) {
  out.clear();
  std::string text;
  if (!read_regular_file(path, "compensation file (COMP_FILE)", text, error)) return false;
  return parse_comp_text(text, path, type, out, error, units_per_mm);
}

double comp_trim_at(const std::vector<CompPoint>& t, double x, bool forward) {
  if (t.empty()) return 0;
  auto val = [&](const CompPoint& p) { return forward ? p.forward_mm : p.reverse_mm; };
  if (x <= t.front().nominal_mm) return val(t.front());
  if (x >= t.back().nominal_mm) return val(t.back());
  for (std::size_t i = 0; i + 1 < t.size(); ++i)
    if (x < t[i + 1].nominal_mm) {
      double span = t[i + 1].nominal_mm - t[i].nominal_mm;
      double u = span > 0 ? (x - t[i].nominal_mm) / span : 0;
      return val(t[i]) + u * (val(t[i + 1]) - val(t[i]));
    }
  return val(t.back());
}

namespace {
// The cyclic correction holds over the tested span and fades to zero over
// one pitch outside it (the fit knows nothing beyond).
double cyclic_window(const JointCompensation& j, double x) {
  if (x >= j.cyclic_from_mm && x <= j.cyclic_to_mm) return 1.0;
  double d = x < j.cyclic_from_mm ? j.cyclic_from_mm - x : x - j.cyclic_to_mm;
  return std::max(0.0, 1.0 - d / j.cyclic_pitch_mm);
}
}  // namespace

std::vector<CompPoint> JointCompensation::new_table() const {
  // Rows from MIN_LIMIT to MAX_LIMIT; an old table's rows outside the travel
  // are folded into the end rows (LinuxCNC holds the end values beyond).
  std::vector<double> xs = {min_limit_mm, max_limit_mm};
  for (const auto& p : table)
    if (p.nominal_mm > min_limit_mm && p.nominal_mm < max_limit_mm) xs.push_back(p.nominal_mm);
  if (xs.size() > lim::kWrittenCompRows) {  // thin an old table too long to add rows to
    std::vector<double> kept = {min_limit_mm, max_limit_mm};
    const double every =
        static_cast<double>(xs.size() - 2) / static_cast<double>(lim::kWrittenCompRows / 2);
    for (double k = 2; k < static_cast<double>(xs.size()); k += every)
      kept.push_back(xs[static_cast<std::size_t>(k)]);
    xs = kept;
  }
  if (cyclic_um != 0 && cyclic_pitch_mm > 0) {
    double lo = std::max(min_limit_mm, cyclic_from_mm - cyclic_pitch_mm);
    double hi = std::min(max_limit_mm, cyclic_to_mm + cyclic_pitch_mm);
    std::size_t budget =
        lim::kWrittenCompRows > xs.size() + 2 ? lim::kWrittenCompRows - xs.size() - 2 : 2;
    if (budget < 2) budget = 2;
    if (hi > lo) {
      double step = std::max(cyclic_pitch_mm / 16.0, (hi - lo) / static_cast<double>(budget - 1));
      for (std::size_t i = 0; i < budget; ++i) {
        double x = lo + step * static_cast<double>(i);
        if (x > hi + 1e-9) break;
        xs.push_back(x);
      }
    }
  }
  std::sort(xs.begin(), xs.end());
  std::vector<double> uniq;
  for (double x : xs)
    if (uniq.empty() || x - uniq.back() > 1e-6) uniq.push_back(x);
  std::vector<CompPoint> out;
  for (double x : uniq) {
    double fwd = table.empty() ? 0.5 * backlash_mm : comp_trim_at(table, x, true);
    double rev = table.empty() ? -0.5 * backlash_mm : comp_trim_at(table, x, false);
    double add = -scale_ppm * 1e-6 * x;
    if (cyclic_um != 0 && cyclic_pitch_mm > 0)
      add -= cyclic_window(*this, x) * cyclic_um * 1e-3 *
             std::sin(2 * kPi * x / cyclic_pitch_mm + cyclic_phase_rad);
    out.push_back({x, fwd + 0.5 * add_backlash_mm + add, rev - 0.5 * add_backlash_mm + add});
  }
  return out;
}

double JointCompensation::added_at(double x) const {
  return 0.5 * std::fabs(add_backlash_mm) + std::fabs(scale_ppm * 1e-6 * x) +
         (cyclic_pitch_mm > 0 ? std::fabs(cyclic_um) * 1e-3 * cyclic_window(*this, x) : 0.0);
}

namespace {

struct Diagnosed {
  std::string name;
  std::map<std::string, double> params;
  double explains_um = 0;
};

// The bidirectional G of the model's effects on an ideal machine (no noise).
bool model_circularity(const CompensationPlan& plan, const std::vector<Diagnosed>& effects,
                       double lag_ms, double servo_hz, double& g_um) {
  SimOptions o;
  o.radius_mm = plan.radius_mm;
  o.feed_mm_min = plan.feed_mm_min;
  o.center_x_mm = plan.center_x_mm;
  o.center_y_mm = plan.center_y_mm;
  o.plane = plan.plane;
  o.base_lag_ms = lag_ms;
  o.servo_hz = servo_hz;
  o.accel_mm_s2 = 1000;
  o.noise_um = 0;
  EffectValues inject;
  for (const auto& e : effects) {
    const Effect* ef = find_effect(e.name);
    if (!ef || !ef->in_machine_model()) continue;
    for (const auto& spec : ef->params()) {
      auto it = e.params.find(spec.name);
      if (it != e.params.end()) inject[e.name][spec.name] = it->second;
    }
    if (inject.count(e.name)) ef->bound_for_model(inject[e.name], lag_ms);
  }
  // Bounded work: the model's run is skipped (no estimate) above 2 M samples.
  const double samples = 2 * 2 * kPi * plan.radius_mm / (plan.feed_mm_min / 60.0) * servo_hz;
  if (!(samples > 0) || samples > 2e6) return false;
  Trajectory traj;
  std::string err;
  if (!simulate(o, inject, traj, err)) return false;
  CircleTest test;
  if (!find_circle_test(traj, test, err)) return false;
  g_um = iso230_4(test).G_bidirectional_um;
  return true;
}

}  // namespace

namespace {

// What a JSON value is, for a message: numbers by value, strings quoted.
std::string json_text(const JsonValue& v) {
  switch (v.kind) {
    case JsonValue::Kind::number:
      return number_text(v.number);
    case JsonValue::Kind::string:
      return "\"" + printable_message(v.text, 40) + "\"";
    case JsonValue::Kind::boolean:
      return v.boolean ? "true" : "false";
    case JsonValue::Kind::null:
      return "null";
    case JsonValue::Kind::array:
      return "an array";
    case JsonValue::Kind::object:
      return "an object";
  }
  return "?";
}

// Reads `key` of `obj` as a finite number in [lo, hi]. Absent: `out` keeps
// its value (false with a message when `required`).
struct JsonReader {
  const std::string& path;
  std::string& error;
  bool number(const JsonValue& obj, const std::string& key, const std::string& where, double lo,
              double hi, bool required, double& out, const std::string& why = "") {
    const JsonValue* v = obj.find(key);
    const std::string name = where.empty() ? key : where + "." + key;
    if (!v) {
      if (!required) return true;
      error = qtext(path) + ": " + name + " is missing";
      return false;
    }
    if (!v->is_number() || !std::isfinite(v->number)) {
      error = qtext(path) + ": " + name + " = " + json_text(*v) + ": not a finite number";
      return false;
    }
    if (v->number < lo || v->number > hi) {
      error = qtext(path) + ": " + name + " = " + number_text(v->number) + ": outside " +
              number_text(lo) + ".." + number_text(hi) + (why.empty() ? "" : " (" + why + ")");
      return false;
    }
    out = v->number;
    return true;
  }
};

// Reads `[section] key` as a finite number in [lo, hi] (INI units); absent
// leaves `out` empty.
struct IniReader {
  const IniText& ini;
  const std::string& path;
  std::string& error;
  bool number(const std::string& section, const std::string& key, double lo, double hi,
              std::optional<double>& out, const std::string& why = "") {
    out.reset();
    auto v = ini.get(section, key);
    if (!v) return true;
    double d = 0;
    if (!strict_number(*v, d)) {
      error = qtext(path) + ": [" + section + "] " + key + " = " + qtext(*v) +
              (v->find('#') != std::string::npos
                   ? ": not a number (LinuxCNC keeps an inline # comment in the value)"
                   : ": not a number");
      return false;
    }
    if (d < lo || d > hi) {
      error = qtext(path) + ": [" + section + "] " + key + " = " + qtext(*v) + ": outside " +
              number_text(lo) + ".." + number_text(hi) + (why.empty() ? "" : " (" + why + ")");
      return false;
    }
    out = d;
    return true;
  }
  bool integer(const std::string& section, const std::string& key, int lo, int hi,
               std::optional<int>& out) {
    std::optional<double> d;
    if (!number(section, key, lo, hi, d)) return false;
    out.reset();
    if (!d) return true;
    if (*d != std::floor(*d)) {
      error = qtext(path) + ": [" + section + "] " + key + " = " + qtext(*ini.get(section, key)) +
              ": not a whole number";
      return false;
    }
    out = static_cast<int>(*d);
    return true;
  }
  bool unique_section(const std::string& section) {
    if (ini.section_count(section) > 1) {
      error = qtext(path) + ": [" + section + "] appears " +
              std::to_string(ini.section_count(section)) + " times (LinuxCNC reads only the first)";
      return false;
    }
    return true;
  }
};

// Axis letters of the joints: [KINS] KINEMATICS `coordinates=` (trivkins,
// identity when absent) and [TRAJ] COORDINATES; "" when neither says.
bool joint_letters(const IniText& ini, const std::string& path, std::string& letters,
                   std::string& error) {
  letters.clear();
  auto letters_of = [](const std::string& s) {
    std::string o;
    for (char c : s)
      if (!std::isspace(static_cast<unsigned char>(c)))
        o += static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
    return o;
  };
  auto valid = [](const std::string& l) {
    if (l.empty() || l.size() > static_cast<std::size_t>(lim::kMaxJoints)) return false;
    for (char c : l)
      if (std::string("XYZABCUVW").find(c) == std::string::npos) return false;
    return true;
  };
  std::string kins_letters;
  if (auto k = ini.get("KINS", "KINEMATICS")) {
    std::stringstream in(*k);
    std::string module, tok;
    in >> module;
    while (in >> tok)
      if (lower(tok).rfind("coordinates=", 0) == 0) kins_letters = letters_of(tok.substr(12));
    if (kins_letters.empty() && module == "trivkins") kins_letters = "XYZABCUVW";
    if (!kins_letters.empty() && !valid(kins_letters)) {
      error = qtext(path) + ": [KINS] KINEMATICS = " + qtext(*k) +
              ": coordinates= must be axis letters XYZABCUVW";
      return false;
    }
  }
  std::string traj_letters;
  if (auto c = ini.get("TRAJ", "COORDINATES")) {
    traj_letters = letters_of(*c);
    if (!valid(traj_letters)) {
      error =
          qtext(path) + ": [TRAJ] COORDINATES = " + qtext(*c) + ": must be axis letters XYZABCUVW";
      return false;
    }
  }
  if (!kins_letters.empty() && !traj_letters.empty()) {
    // trivkins' default names all nine; [TRAJ] the machine's own
    const bool kins_default = kins_letters == "XYZABCUVW" &&
                              ini.get("KINS", "KINEMATICS")->find('=') == std::string::npos;
    const std::string& k = kins_letters;
    if (kins_default ? k.compare(0, traj_letters.size(), traj_letters) != 0 : k != traj_letters) {
      error = qtext(path) + ": [KINS] KINEMATICS coordinates (" + k + ") and [TRAJ] COORDINATES (" +
              traj_letters + ") disagree on which joint drives which axis";
      return false;
    }
    letters = kins_default ? traj_letters : k;
    return true;
  }
  letters = !kins_letters.empty() ? kins_letters : traj_letters;
  return true;
}

}  // namespace

bool plan_compensation(const JsonValue& result, const std::string& result_path, const IniText& ini,
                       const std::string& ini_path, CompensationPlan& plan, std::string& error) {
  plan = CompensationPlan{};
  plan.result_path = result_path;
  plan.ini_path = ini_path;
  std::error_code ec;
  std::filesystem::path real = std::filesystem::weakly_canonical(result_path, ec);
  plan.test_name = (ec ? std::filesystem::path(result_path) : real).stem().string();
  if (plan.test_name.empty()) plan.test_name = "result";
  if (!result.is_object()) {
    error = qtext(result_path) + " is not a circdiag result (not a JSON object)";
    return false;
  }
  const JsonValue* test = result.find("test");
  const JsonValue* model = result.find("model");
  const JsonValue* effects = model ? model->find("effects") : nullptr;
  const JsonValue* iso = result.find("iso230_4");
  if (!test || !test->is_object() || !model || !model->is_object() || !effects ||
      !effects->is_array() || !iso || !iso->is_object()) {
    error = qtext(result_path) +
            " is not a circdiag result (no test, model.effects or iso230_4 objects)";
    return false;
  }
  JsonReader jr{result_path, error};
  if (!jr.number(*test, "radius_mm", "test", 1e-3, lim::kMaxRadiusMm, true, plan.radius_mm) ||
      !jr.number(*test, "feed_mm_min", "test", 1e-3, lim::kMaxFeedMmMin, true, plan.feed_mm_min))
    return false;
  if (const JsonValue* c = test->find("center_mm")) {
    if (!c->is_array() || c->items.size() != 2 || !c->items[0].is_number() ||
        !c->items[1].is_number() || !std::isfinite(c->items[0].number) ||
        !std::isfinite(c->items[1].number) || std::fabs(c->items[0].number) > lim::kMaxTravelMm ||
        std::fabs(c->items[1].number) > lim::kMaxTravelMm) {
      error = qtext(result_path) + ": test.center_mm = " +
              (c->is_array() && !c->items.empty()
                   ? "[" + json_text(c->items[0]) +
                         (c->items.size() > 1 ? ", " + json_text(c->items[1]) : "") +
                         (c->items.size() > 2 ? ", ..." : "") + "]"
                   : json_text(*c)) +
              ": not two finite positions (mm)";
      return false;
    }
    plan.center_x_mm = c->items[0].number;
    plan.center_y_mm = c->items[1].number;
  }
  // The test's plane (DESIGN.md "Planes, arcs and traces"): XY when the result predates planes.
  if (const JsonValue* pl = test->find("plane")) {
    std::array<char, 2> axes;
    if (!pl->is_string() || !plane_axes(pl->text, axes)) {
      error = qtext(result_path) + ": test.plane = " + json_text(*pl) + ": not XY, ZX or YZ";
      return false;
    }
    plan.plane = pl->text;
    plan.axes = axes;
  }
  double lag_ms = 10, period_s = 0.001, noise_um = 0.2;
  if (!jr.number(*test, "lag_ms", "test", 0, lim::kMaxLagMs, false, lag_ms) ||
      !jr.number(*test, "servo_period_s", "test", 1e-5, 0.1, false, period_s) ||
      !jr.number(*iso, "G_bidirectional_um", "iso230_4", 0, lim::kMaxUm, false,
                 plan.circularity_um) ||
      !jr.number(*model, "noise_floor_um", "model", 0, lim::kMaxUm, false, noise_um))
    return false;
  if (const JsonValue* cd = result.find("circdiag"); cd && cd->is_object()) {
    if (const JsonValue* mb = cd->find("measured_by"); mb && !mb->is_string()) {
      error = qtext(result_path) + ": circdiag.measured_by = " + json_text(*mb) + ": not a string";
      return false;
    }
    plan.measured_by = printable_message(cd->string_or("measured_by", ""), 40);
  }

  // ---- the INI: units, PID model, joints
  IniReader ir{ini, ini_path, error};
  for (const char* s : {"TRAJ", "KINS", "CIRCDIAG"})
    if (!ir.unique_section(s)) return false;
  if (auto u = ini.get("TRAJ", "LINEAR_UNITS")) {
    const std::string v = lower(trim(*u));
    double per_mm = 0;
    if (v == "mm" || v == "metric" || v == "millimeter" || v == "millimetre") {
      plan.units = {"mm", 1.0};
    } else if (v == "in" || v == "inch" || v == "imperial") {
      plan.units = {"inch", 1.0 / 25.4};
    } else if (strict_number(v, per_mm) && per_mm > 0) {
      // LinuxCNC takes a number too: machine units per mm
      if (std::fabs(per_mm - 1.0) < 1e-9)
        plan.units = {"mm", 1.0};
      else if (std::fabs(per_mm * 25.4 - 1.0) < 1e-6)
        plan.units = {"inch", 1.0 / 25.4};
      else {
        error = qtext(ini_path) + ": [TRAJ] LINEAR_UNITS = " + qtext(*u) +
                ": circdiag compensates mm or inch machines only";
        return false;
      }
    } else {
      error = qtext(ini_path) + ": [TRAJ] LINEAR_UNITS = " + qtext(*u) +
              ": not mm, metric, inch, in or imperial";
      return false;
    }
  }
  const double upm = plan.units.per_mm;  // INI units per mm
  if (auto pm = ini.get("CIRCDIAG", "PID_MODEL")) {
    const std::string v = lower(trim(*pm));
    if (v != "position-1/s" && v != "advice") {
      error = qtext(ini_path) + ": [CIRCDIAG] PID_MODEL = " + qtext(*pm) +
              ": known models are position-1/s (P in 1/s, velocity-command drive; gains written) "
              "and advice";
      return false;
    }
    plan.pid_model = v;
  }
  // [CIRCDIAG] SHIM_SPAN_<plane>: where a squareness is shimmed (docs/compensation.md).
  for (const char* p : {"XY", "ZX", "YZ"}) {
    std::optional<double> span;
    if (!ir.number("CIRCDIAG", std::string("SHIM_SPAN_") + p, lim::kMinShimSpanMm * upm, lim::kMaxShimSpanMm * upm,
                   span, "the distance between the supports the guide is shimmed across"))
      return false;
    if (span) plan.shim_span_mm[p] = *span / upm;
  }
  std::string letters;
  if (!joint_letters(ini, ini_path, letters, error)) return false;
  // [CIRCDIAG] X_JOINT, Y_JOINT, Z_JOINT of the plane's two axes. Absent:
  // X 0 and Y 1 as before; Z the first Z joint by the coordinates (else 2).
  const char up[2] = {plan.axis_name(0), plan.axis_name(1)};
  const std::string key[2] = {std::string(1, up[0]) + "_JOINT", std::string(1, up[1]) + "_JOINT"};
  int joint_of[2];
  for (int a = 0; a < 2; ++a) {
    std::optional<int> j;
    if (!ir.integer("CIRCDIAG", key[a].c_str(), 0, lim::kMaxJoints - 1, j)) return false;
    const std::size_t z = letters.find('Z');
    const int fallback = up[a] == 'X' ? 0 : up[a] == 'Y' ? 1 : (z != std::string::npos ? static_cast<int>(z) : 2);
    joint_of[a] = j.value_or(fallback);
  }
  if (joint_of[0] == joint_of[1]) {
    error = qtext(ini_path) + ": [CIRCDIAG] " + key[0] + " and " + key[1] + " are the same joint (" +
            std::to_string(joint_of[0]) + ")";
    return false;
  }
  // The joints to compensate: the test's two, then the other joints of each axis (a gantry).
  struct Want {
    int joint, axis_index;
    bool follower;
  };
  std::vector<Want> wanted = {{joint_of[0], 0, false}, {joint_of[1], 1, false}};
  for (int a = 0; a < 2; ++a) {
    if (letters.empty()) break;
    const char want_letter = up[a];
    const int j = joint_of[a];
    if (j >= static_cast<int>(letters.size()) ||
        letters[static_cast<std::size_t>(j)] != want_letter) {
      error = qtext(ini_path) + ": [CIRCDIAG] " + key[a] + " = " +
              std::to_string(j) + " is not a " + std::string(1, want_letter) +
              " joint by the kinematics' coordinates (" + letters + ")";
      return false;
    }
    for (std::size_t k = 0; k < letters.size(); ++k)
      if (letters[k] == want_letter && static_cast<int>(k) != j)
        wanted.push_back({static_cast<int>(k), a, true});
  }
  const std::string ini_dir = std::filesystem::path(ini_path).parent_path().string();
  for (const Want& w : wanted) {
    JointCompensation j;
    j.joint = w.joint;
    j.axis_index = w.axis_index;
    j.follower = w.follower;
    j.axis = plan.axes[static_cast<std::size_t>(w.axis_index)];
    j.section = "JOINT_" + std::to_string(j.joint);
    if (!ini.has_section(j.section)) {
      error = qtext(ini_path) + " has no [" + j.section + "] section (" +
              (w.follower ? std::string("the second ") + up[w.axis_index] + " joint by the coordinates"
                          : std::string("the ") + up[w.axis_index] + " joint of the test; [CIRCDIAG] " +
                                key[w.axis_index]) +
              ")";
      return false;
    }
    if (!ir.unique_section(j.section)) return false;
    if (auto t = ini.get(j.section, "TYPE"); t && lower(trim(*t)) != "linear") {
      error = qtext(ini_path) + ": [" + j.section + "] TYPE = " + qtext(*t) +
              ": the test's joints must be LINEAR";
      return false;
    }
    std::optional<double> v;
    const std::string u = plan.units.name;
    if (!ir.number(j.section, "BACKLASH", 0, lim::kMaxBacklashMm * upm, v,
                   "at most " + fmt("%g", lim::kMaxBacklashMm) + " mm, in " + u))
      return false;
    j.backlash_mm = v.value_or(0) / upm;
    if (!ir.number(j.section, "P", 0, lim::kMaxGain, j.p_gain) ||
        !ir.number(j.section, "FF1", -lim::kMaxFF1, lim::kMaxFF1, j.ff1))
      return false;
    std::optional<double> lo, hi;
    if (!ir.number(j.section, "MIN_LIMIT", -lim::kMaxTravelMm * upm, lim::kMaxTravelMm * upm, lo,
                   u) ||
        !ir.number(j.section, "MAX_LIMIT", -lim::kMaxTravelMm * upm, lim::kMaxTravelMm * upm, hi,
                   u))
      return false;
    j.has_limits = lo && hi;
    if (lo) j.min_limit_mm = *lo / upm;
    if (hi) j.max_limit_mm = *hi / upm;
    if (!(j.max_limit_mm > j.min_limit_mm)) {
      error = qtext(ini_path) + ": [" + j.section + "] MIN_LIMIT must be below MAX_LIMIT";
      return false;
    }
    if (auto f = ini.get(j.section, "COMP_FILE"); f && !trim(*f).empty()) {
      j.comp_file = trim(*f);
      std::optional<int> type;
      if (!ir.integer(j.section, "COMP_FILE_TYPE", 0, 1, type)) return false;
      if (!type) {
        error = qtext(ini_path) + ": [" + j.section + "] has COMP_FILE but no COMP_FILE_TYPE";
        return false;
      }
      j.comp_file_type = *type;
      std::filesystem::path p(j.comp_file);
      if (p.is_relative()) p = std::filesystem::path(ini_dir.empty() ? "." : ini_dir) / p;
      j.comp_file_path = p.string();
      if (!read_comp_file(j.comp_file_path, j.comp_file_type, j.table, error, upm)) {
        error = qtext(ini_path) + ": [" + j.section + "] COMP_FILE = " + qtext(j.comp_file) + ": " +
                error;
        return false;
      }
    }
    const double c = w.axis_index == 0 ? plan.center_x_mm : plan.center_y_mm;
    j.cyclic_from_mm = c - plan.radius_mm;
    j.cyclic_to_mm = c + plan.radius_mm;
    if (j.has_limits && test->find("center_mm") &&
        (j.cyclic_from_mm < j.min_limit_mm - 1.0 || j.cyclic_to_mm > j.max_limit_mm + 1.0)) {
      error = qtext(result_path) + ": the test circle (" +
              std::string(1, up[w.axis_index]) + " " + fmt("%.3f", j.cyclic_from_mm) +
              ".." + fmt("%.3f", j.cyclic_to_mm) + " mm) lies outside [" + j.section +
              "]'s travel " + fmt("%.3f", j.min_limit_mm) + ".." + fmt("%.3f", j.max_limit_mm) +
              " mm: not a test of this machine, or other units ([TRAJ] LINEAR_UNITS = " + u + ")";
      return false;
    }
    plan.joints.push_back(j);
  }

  // ---- the diagnosed effects
  std::vector<Diagnosed> diagnosed;
  std::set<std::string> seen;
  for (std::size_t i = 0; i < effects->items.size(); ++i) {
    const JsonValue& e = effects->items[i];
    const std::string where = "model.effects[" + std::to_string(i) + "]";
    if (!e.is_object()) {
      error = qtext(result_path) + ": " + where + " = " + json_text(e) + ": not an effect object";
      return false;
    }
    Diagnosed d;
    const JsonValue* nm = e.find("name");
    d.name = nm && nm->is_string() ? nm->text : "";
    const Effect* ef = d.name.empty() ? nullptr : find_effect(d.name);
    if (!ef) {
      error = qtext(result_path) + ": " + where +
              ".name = " + (nm ? json_text(*nm) : std::string("missing")) + ": not a known effect";
      return false;
    }
    if (!effect_in_plane(*ef, plan.axes)) {
      error = qtext(result_path) + ": " + where + ": " + not_in_plane_message(d.name, plan.axes);
      return false;
    }
    if (!seen.insert(d.name).second) {
      error = qtext(result_path) + ": " + where + ": effect '" + d.name +
              "' appears twice in model.effects";
      return false;
    }
    const std::string ew = where + " (" + d.name + ")";
    const JsonValue* ps = e.find("params");
    if (!ps || !ps->is_object() || ps->members.empty()) {
      error = qtext(result_path) + ": " + ew +
              ".params = " + (ps ? json_text(*ps) : std::string("missing")) +
              (ps && ps->is_object() ? " (empty)" : "") + ": the effect's parameters are needed";
      return false;
    }
    // Plausible sizes for what compensate turns into machine values.
    double dummy = 0;
    const std::string pw = ew + ".params";
    for (const ParamLimit& l : ef->limits())
      if (!jr.number(*ps, l.param, pw, l.lo, l.hi, l.required, dummy, l.what)) return false;
    for (const auto& m : ps->members) {
      double x = 0;
      if (!jr.number(*ps, m.first, ew + ".params", -lim::kMaxAnyParam, lim::kMaxAnyParam, true, x))
        return false;
      d.params[m.first] = x;
    }
    const std::string p0 = ef->params().front().name;
    if (!d.params.count(p0)) {
      error = qtext(result_path) + ": " + ew + ".params has no '" + p0 + "'";
      return false;
    }
    if (!jr.number(e, "explains_um", ew, 0, lim::kMaxUm, false, d.explains_um)) return false;
    diagnosed.push_back(d);
  }

  const double significant_um = std::max(0.2, noise_um);
  if (const JsonValue* sugg = result.find("suggestions"); sugg && sugg->is_array())
    for (const JsonValue& e : sugg->items) {
      if (!e.is_object()) continue;
      const JsonValue* ex = e.find("explains_um");
      if (!ex || !ex->is_number() || !std::isfinite(ex->number)) continue;
      if (ex->number >= significant_um && ex->number <= lim::kMaxUm)
        plan.suggested.push_back({printable_message(e.string_or("effect", "?"), 40), ex->number});
    }
  const bool blind_load = plan.measured_by == "joint-feedback";
  std::vector<std::string> removed;
  auto primary = [&](int axis_index) -> JointCompensation& {
    return plan.joints[static_cast<std::size_t>(axis_index)];
  };
  for (const Diagnosed& d : diagnosed) {
    const Effect* ef = find_effect(d.name);
    Proposal p;
    p.effect = d.name;
    const ParamSpec p0 = ef->params().front();
    p.value = d.params.at(p0.name);
    p.unit = p0.unit;
    RemedyContext ctx{plan, p, d.params, d.explains_um >= significant_um, significant_um, d.explains_um,
                      lag_ms, ef->axis() < 0 ? 0 : (static_cast<char>('x' + ef->axis()) == plan.axes[0] ? 0 : 1)};
    ef->remedy(ctx);
    if (blind_load && !p.compensated && p.reason.empty())
      p.reason = "the measurement (joint feedback) cannot see it";
    if (p.compensated) removed.push_back(d.name);
    plan.proposals.push_back(p);
  }

  // A gantry: the axis's other joints get the same correction as its first.
  for (auto& jj : plan.joints)
    if (jj.follower) {
      const JointCompensation& src = primary(jj.axis_index);
      jj.add_backlash_mm = src.add_backlash_mm;
      jj.scale_ppm = src.scale_ppm;
      jj.cyclic_um = src.cyclic_um;
      jj.cyclic_pitch_mm = src.cyclic_pitch_mm;
      jj.cyclic_phase_rad = src.cyclic_phase_rad;
    }

  remedy::finish_backlash(plan);

  // Expected effect: the model's circularity on an ideal machine with and
  // without the compensated effects (and without each one alone).
  const double servo_hz = 1.0 / period_s;
  if (model_circularity(plan, diagnosed, lag_ms, servo_hz, plan.model_circularity_um)) {
    auto without = [&](const std::vector<std::string>& names) {
      std::vector<Diagnosed> kept;
      for (const auto& d : diagnosed)
        if (std::find(names.begin(), names.end(), d.name) == names.end()) kept.push_back(d);
      double g = plan.model_circularity_um;
      model_circularity(plan, kept, lag_ms, servo_hz, g);
      return g;
    };
    plan.model_after_um = without(removed);
    for (auto& p : plan.proposals)
      if (p.compensated) p.model_gain_um = plan.model_circularity_um - without({p.effect});
  } else {
    plan.model_circularity_um = plan.model_after_um = plan.circularity_um;
  }
  plan.expected_after_um = std::max(
      2 * noise_um, plan.circularity_um - (plan.model_circularity_um - plan.model_after_um));
  return true;
}

std::string plan_text(const CompensationPlan& plan) {
  std::ostringstream o;
  char b[512];
  std::snprintf(b, sizeof b,
                "compensation from %s (R %.1f mm, F %.0f mm/min%s%s): circularity G %.2f um\n",
                printable_message(plan.test_name, 60).c_str(), plan.radius_mm, plan.feed_mm_min,
                plan.measured_by.empty() ? "" : ", measured by ", plan.measured_by.c_str(),
                plan.circularity_um);
  o << b;
  o << "machine: LINEAR_UNITS " << plan.units.name << " (INI values in " << plan.units.name << ")";
  for (const auto& j : plan.joints)
    if (j.follower)
      o << "; gantry: [" << j.section << "] drives " << static_cast<char>(std::toupper(j.axis))
        << " too and gets the same correction";
  o << "\n\ncompensated:\n";
  bool any = false;
  for (const auto& p : plan.proposals)
    if (p.compensated) {
      std::snprintf(b, sizeof b, "  %-17s %9.3f %-5s  model G %+.2f um alone\n", p.effect.c_str(),
                    p.value, p.unit.c_str(), -p.model_gain_um);
      o << b << "      " << p.change << "\n";
      any = true;
    }
  if (!any) o << "  nothing LinuxCNC can compensate was found\n";
  o << "\nnot compensated:\n";
  for (const auto& p : plan.proposals)
    if (!p.compensated) {
      std::snprintf(b, sizeof b, "  %-17s %9.3f %-5s  ", p.effect.c_str(), p.value, p.unit.c_str());
      o << b << p.reason << "\n";
    }
  if (!plan.suggested.empty()) {
    o << "\nsuggested by the analysis, not in its model (analyse again with them in --effects / "
         "[CIRCDIAG] EFFECTS to "
         "compensate them):\n";
    for (const auto& sg : plan.suggested) {
      std::snprintf(b, sizeof b, "  %-17s would explain %.2f um\n", sg.first.c_str(), sg.second);
      o << b;
    }
  }
  std::snprintf(b, sizeof b,
                "\nexpected: circularity G %.2f -> about %.2f um (the fitted model on an ideal "
                "machine: %.2f -> %.2f um)\n",
                plan.circularity_um, plan.expected_after_um, plan.model_circularity_um,
                plan.model_after_um);
  o << b;
  return o.str();
}

std::string default_compensated_ini_path(const std::string& ini_path,
                                         const std::string& test_name) {
  std::filesystem::path p(ini_path);
  return (p.parent_path() / (p.stem().string() + "." + test_name + ".ini")).string();
}

// ---------------------------------------------------------------- output

namespace {

bool refuse(std::string& error, const std::string& msg) {
  error = msg;
  return false;
}

// A value as LinuxCNC converts it (boost::lexical_cast<double> in IniFile::Find).
bool check_number_written(const std::string& section, const std::string& key,
                          const std::string& text, double lo, double hi, const std::string& unit,
                          std::string& error) {
  double v = 0;
  if (!strict_number(text, v))
    return refuse(error, "refused to write [" + section + "] " + key + " = " + text +
                             ": not a finite number");
  if (v < lo || v > hi)
    return refuse(error, "refused to write [" + section + "] " + key + " = " + text + ": outside " +
                             number_text(lo) + ".." + number_text(hi) + " " + unit);
  return true;
}

}  // namespace

bool build_compensation(const CompensationPlan& plan, const IniText& ini,
                        const std::string& new_ini_path, CompensationOutput& out,
                        std::string& error) {
  out = CompensationOutput{};
  out.ini_path = new_ini_path;
  IniText text = ini;
  const double upm = plan.units.per_mm;
  const bool inch = plan.units.name == "inch";
  const std::string unit = plan.units.name;
  const char* bl_fmt = inch ? "%.7f" : "%.5f";
  std::filesystem::path np(new_ini_path);
  const std::string origin = "circdiag compensate: from test " +
                             printable_message(plan.test_name, 60) + " (" +
                             printable_message(plan.result_path, 120) + ")";
  auto set = [&](const std::string& section, const std::string& key, const std::string& value,
                 const std::string& comment) {
    out.changes.push_back({section, key, ini.get(section, key), value});
    text.set(section, key, value, comment);
  };
  for (const JointCompensation& j : plan.joints) {
    // A joint whose table nothing is added to keeps its table (and INI lines) as they are.
    const bool adds = j.add_backlash_mm != 0 || j.scale_ppm != 0 || j.cyclic_um != 0;
    if (j.needs_table() && adds) {
      if (!j.has_limits)
        return refuse(error, "refused: [" + j.section +
                                 "] needs MIN_LIMIT and MAX_LIMIT for a COMP_FILE table's span");
      TableOutput t;
      t.joint = j.joint;
      t.rows_mm = j.new_table();
      t.name = np.stem().string() + ".joint" + std::to_string(j.joint) + ".comp";
      t.path = (np.parent_path() / t.name).string();
      const std::string where =
          "refused to write the table " + qtext(t.name) + " for [" + j.section + "]: ";
      if (t.rows_mm.size() < 2 || t.rows_mm.size() > lim::kMaxCompRows)
        return refuse(error, where + std::to_string(t.rows_mm.size()) +
                                 " rows (LinuxCNC takes 2.." + std::to_string(lim::kMaxCompRows) +
                                 ")");
      for (std::size_t i = 0; i < t.rows_mm.size(); ++i) {
        const CompPoint& r = t.rows_mm[i];
        const std::string row =
            "row " + std::to_string(i + 1) + " (nominal " + number_text(r.nominal_mm) + " mm): ";
        if (!std::isfinite(r.nominal_mm) || !std::isfinite(r.forward_mm) ||
            !std::isfinite(r.reverse_mm))
          return refuse(error, where + row + "a value that is not finite");
        if (r.nominal_mm < j.min_limit_mm - 1e-9 || r.nominal_mm > j.max_limit_mm + 1e-9)
          return refuse(error, where + row + "outside the joint's travel " +
                                   fmt("%.4f", j.min_limit_mm) + ".." +
                                   fmt("%.4f", j.max_limit_mm) + " mm");
        if (i > 0 && !(r.nominal_mm > t.rows_mm[i - 1].nominal_mm))
          return refuse(error, where + row + "nominals do not ascend");
        if (std::fabs(r.forward_mm) > lim::kMaxTrimMm || std::fabs(r.reverse_mm) > lim::kMaxTrimMm)
          return refuse(error, where + row + "trim " + fmt("%+.4f", r.forward_mm) + " / " +
                                   fmt("%+.4f", r.reverse_mm) + " mm above the bound of " +
                                   fmt("%g", lim::kMaxTrimMm) + " mm");
        if (std::fabs(r.forward_mm - r.reverse_mm) > lim::kMaxBacklashMm)
          return refuse(error, where + row + "forward minus reverse " +
                                   fmt("%.4f", r.forward_mm - r.reverse_mm) +
                                   " mm: backlash above the bound of " +
                                   fmt("%g", lim::kMaxBacklashMm) + " mm");
        const double old_f =
            j.table.empty() ? 0.5 * j.backlash_mm : comp_trim_at(j.table, r.nominal_mm, true);
        const double old_r =
            j.table.empty() ? -0.5 * j.backlash_mm : comp_trim_at(j.table, r.nominal_mm, false);
        const double allowed =
            j.added_at(r.nominal_mm) * (1 + lim::kAddedMarginFraction) + lim::kAddedMarginMm;
        const double added =
            std::max(std::fabs(r.forward_mm - old_f), std::fabs(r.reverse_mm - old_r));
        if (added > allowed)
          return refuse(error, where + row + "adds " + fmt("%.4f", added) +
                                   " mm, more than the test measured there (" +
                                   fmt("%.4f", j.added_at(r.nominal_mm)) + " mm) plus the margin");
      }
      char b[160];
      for (const auto& r : t.rows_mm) {
        std::snprintf(b, sizeof b, inch ? "%.7f %.8f %.8f\n" : "%.6f %.7f %.7f\n",
                      r.nominal_mm * upm, r.forward_mm * upm, r.reverse_mm * upm);
        t.text += b;
      }
      t.text += "# " + origin +
                "\n# COMP_FILE_TYPE 1: nominal, trim moving up, trim moving down (" + unit +
                ", added to the motor command)\n";
      if (!j.comp_file.empty())
        t.text += "# includes the earlier table " + printable_message(j.comp_file, 120) + "\n";
      if (j.table.empty() && j.backlash_mm != 0)
        t.text += "# includes the earlier BACKLASH " + fmt(bl_fmt, j.backlash_mm * upm) + " " +
                  unit + "\n";
      // the table as LinuxCNC will read it
      std::vector<CompPoint> back;
      std::string perr;
      if (!parse_comp_text(t.text, t.name, 1, back, perr, upm) || back.size() != t.rows_mm.size())
        return refuse(error, where + "it does not read back (" + perr + ")");
      for (std::size_t i = 0; i < back.size(); ++i)
        if (std::fabs(back[i].nominal_mm - t.rows_mm[i].nominal_mm) > 1e-5 ||
            std::fabs(back[i].forward_mm - t.rows_mm[i].forward_mm) > 1e-5 ||
            std::fabs(back[i].reverse_mm - t.rows_mm[i].reverse_mm) > 1e-5)
          return refuse(error,
                        where + "row " + std::to_string(i + 1) + " does not read back as computed");
      set(j.section, "COMP_FILE", t.name,
          origin + " (was " + (j.comp_file.empty() ? "none" : printable_message(j.comp_file, 120)) +
              ")");
      set(j.section, "COMP_FILE_TYPE", "1", "");
      if (j.backlash_mm != 0 || j.add_backlash_mm != 0)
        set(j.section, "BACKLASH", "0.0",
            "the backlash (" +
                fmt(bl_fmt, (j.table.empty() ? j.new_backlash_mm() : j.add_backlash_mm) * upm) +
                " " + unit + ") is in the COMP_FILE: LinuxCNC does not use BACKLASH with one");
      out.tables.push_back(t);
    } else if (j.add_backlash_mm != 0) {
      const std::string v = fmt(bl_fmt, j.new_backlash_mm() * upm);
      if (!check_number_written(
              j.section, "BACKLASH", v, 0, lim::kMaxBacklashMm * upm,
              unit + " (BACKLASH at most " + fmt("%g", lim::kMaxBacklashMm) + " mm)", error))
        return false;
      set(j.section, "BACKLASH", v, origin + " (was " + fmt(bl_fmt, j.backlash_mm * upm) + ")");
    }
    if (j.new_p_gain) {
      if (!j.p_gain || !(*j.p_gain > 0))
        return refuse(error, "refused to write [" + j.section +
                                 "] P: the INI has no positive P to start from");
      const std::string v = fmt("%.6g", *j.new_p_gain);
      const double old = *j.p_gain;
      if (!check_number_written(j.section, "P", v, old * lim::kMinGainRatio * (1 - 1e-6),
                                old * lim::kMaxGainRatio * (1 + 1e-6),
                                "(0.5 to 2 times the present P " + fmt("%.6g", old) + ")", error))
        return false;
      double nv = 0;
      strict_number(v, nv);
      if (!(nv > 0))
        return refuse(error,
                      "refused to write [" + j.section + "] P = " + v + ": a gain must not be 0");
      set(j.section, "P", v, origin + " (was " + fmt("%.6g", old) + ")");
    }
  }
  text.prepend_comment(origin + "\nexpected circularity G " + fmt("%.2f", plan.circularity_um) +
                       " -> about " + fmt("%.2f", plan.expected_after_um) +
                       " um; the original INI is unchanged");
  out.ini_text = text.text();
  // circdiag's own reader sees what was meant
  IniText back;
  back.set_text(out.ini_text);
  for (const auto& c : out.changes)
    if (back.get(c.section, c.key).value_or("\x01") != c.new_value)
      return refuse(error, "refused: the new INI does not read back [" + c.section + "] " + c.key +
                               " = " + c.new_value);
  return true;
}

std::string output_diff_text(const CompensationOutput& out, const std::string& old_ini_path) {
  std::ostringstream o;
  if (out.changes.empty() && out.tables.empty()) {
    o << "\nno INI line changes\n";
    return o.str();
  }
  o << "\nchanges (--- " << printable_message(old_ini_path, 200) << "  +++ "
    << printable_message(out.ini_path, 200) << "):\n";
  std::string section;
  for (const auto& c : out.changes) {
    if (c.section != section) {
      o << "  [" << c.section << "]\n";
      section = c.section;
    }
    if (c.old_value) o << "  -" << c.key << " = " << printable_message(*c.old_value, 200) << "\n";
    o << "  +" << c.key << " = " << c.new_value << "\n";
  }
  for (const auto& t : out.tables) {
    double fmin = 1e300, fmax = -1e300, rmin = 1e300, rmax = -1e300;
    for (const auto& r : t.rows_mm) {
      fmin = std::min(fmin, r.forward_mm);
      fmax = std::max(fmax, r.forward_mm);
      rmin = std::min(rmin, r.reverse_mm);
      rmax = std::max(rmax, r.reverse_mm);
    }
    char b[400];
    std::snprintf(b, sizeof b,
                  "  new table %s (COMP_FILE_TYPE 1, joint %d): %zu rows, nominal %.3f..%.3f mm, "
                  "forward trims "
                  "%+.4f..%+.4f mm, reverse trims %+.4f..%+.4f mm\n",
                  printable_message(t.path, 200).c_str(), t.joint, t.rows_mm.size(),
                  t.rows_mm.front().nominal_mm, t.rows_mm.back().nominal_mm, fmin, fmax, rmin,
                  rmax);
    o << b;
  }
  return o.str();
}

bool write_compensation(const CompensationPlan& plan, const IniText& ini,
                        const std::string& new_ini_path, std::vector<std::string>& written,
                        std::string& error) {
  written.clear();
  CompensationOutput out;
  if (!build_compensation(plan, ini, new_ini_path, out, error)) return false;
  std::vector<std::string> outputs, inputs = {plan.result_path, plan.ini_path};
  for (const auto& t : out.tables) outputs.push_back(t.path);
  outputs.push_back(new_ini_path);
  for (const auto& j : plan.joints)
    if (!j.comp_file_path.empty()) inputs.push_back(j.comp_file_path);
  if (!check_outputs(outputs, inputs, error)) return false;
  const std::string scratch =
      new_ini_path + ".check." + std::to_string(static_cast<long>(::getpid()));
  if (!check_ini_reads_back(out.ini_text, out.changes, scratch, error)) return false;
  for (const auto& t : out.tables) {
    if (!write_file_atomic(t.path, t.text, error)) {
      for (const auto& w : written) std::remove(w.c_str());
      written.clear();
      return false;
    }
    written.push_back(t.path);
  }
  if (!write_file_atomic(new_ini_path, out.ini_text, error)) {
    for (const auto& w : written) std::remove(w.c_str());
    written.clear();
    return false;
  }
  written.push_back(new_ini_path);
  return true;
}

}  // namespace circdiag
