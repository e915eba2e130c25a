#include "compensation.h"

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

#include "analysis.h"
#include "circle_test.h"
#include "effect.h"
#include "simulator.h"
#include "trajectory.h"

namespace circdiag {

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr std::size_t kMaxCompRows = 250;  // EMCMOT_COMP_SIZE of LinuxCNC 2.9 is 256

std::string trim(const std::string& s) {
  std::size_t a = s.find_first_not_of(" \t\r\n"), b = s.find_last_not_of(" \t\r\n");
  return a == std::string::npos ? "" : s.substr(a, b - a + 1);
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

std::string fmt(const char* f, double v) {
  char b[64];
  std::snprintf(b, sizeof b, f, v);
  return b;
}

}  // namespace

// ---------------------------------------------------------------- IniText

bool IniText::load(const std::string& path, std::string& error) {
  std::string text;
  if (!read_file_text(path, text, error)) {
    error = "cannot read the INI file '" + path + "'";
    return false;
  }
  set_text(text);
  bool any_section = false;
  for (const auto& l : lines_) any_section = any_section || !section_of(l).empty();
  if (!any_section) {
    error = "'" + path + "' is not an INI file (no [SECTION])";
    return false;
  }
  return true;
}

void IniText::set_text(const std::string& text) {
  lines_.clear();
  std::stringstream in(text);
  for (std::string l; std::getline(in, l);) lines_.push_back(l);
}

bool IniText::has_section(const std::string& section) const {
  for (const auto& l : lines_)
    if (section_of(l) == section) return true;
  return false;
}

std::optional<std::string> IniText::get(const std::string& section, const std::string& key) const {
  std::string cur, k, v;
  for (const auto& l : lines_) {
    std::string s = section_of(l);
    if (!s.empty()) {
      cur = s;
      continue;
    }
    if (cur == section && key_of(l, k, v) && k == key) return v;
  }
  return std::nullopt;
}

std::optional<double> IniText::get_number(const std::string& section, const std::string& key) const {
  auto v = get(section, key);
  if (!v) return std::nullopt;
  char* end = nullptr;
  double d = std::strtod(v->c_str(), &end);
  if (end == v->c_str() || !std::isfinite(d)) return std::nullopt;
  return d;
}

void IniText::set(const std::string& section, const std::string& key, const std::string& value,
                  const std::string& comment) {
  std::string cur, k, v;
  std::ptrdiff_t last_key = -1, header = -1;
  for (std::size_t i = 0; i < lines_.size(); ++i) {
    std::string s = section_of(lines_[i]);
    if (!s.empty()) {
      cur = s;
      if (s == section) header = static_cast<std::ptrdiff_t>(i);
      continue;
    }
    if (cur != section || !key_of(lines_[i], k, v)) continue;
    last_key = static_cast<std::ptrdiff_t>(i);
    if (k == key) {
      lines_[i] = key + " = " + value;
      if (!comment.empty()) lines_.insert(lines_.begin() + static_cast<std::ptrdiff_t>(i), "# " + comment);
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

bool read_comp_file(const std::string& path, int type, std::vector<CompPoint>& out, std::string& error) {
  out.clear();
  std::ifstream in(path);
  if (!in) {
    error = "cannot read the compensation file '" + path + "' (COMP_FILE)";
    return false;
  }
  if (type != 0 && type != 1) {
    error = "COMP_FILE_TYPE must be 0 or 1 for '" + path + "'";
    return false;
  }
  for (std::string l; std::getline(in, l);) {
    double nom, fwd, rev;
    if (std::sscanf(l.c_str(), "%lf %lf %lf", &nom, &fwd, &rev) != 3) break;  // as LinuxCNC: stop at the first other line
    if (type == 0) {
      fwd = nom - fwd;
      rev = nom - rev;
    }
    out.push_back({nom, fwd, rev});
  }
  std::sort(out.begin(), out.end(), [](const CompPoint& a, const CompPoint& b) { return a.nominal_mm < b.nominal_mm; });
  return true;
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

std::vector<CompPoint> JointCompensation::new_table() const {
  std::vector<double> xs = {min_limit_mm, max_limit_mm};
  for (const auto& p : table) xs.push_back(p.nominal_mm);
  double lo = 0, hi = 0;
  if (cyclic_um != 0 && cyclic_pitch_mm > 0) {
    lo = std::max(min_limit_mm, cyclic_from_mm - cyclic_pitch_mm);
    hi = std::min(max_limit_mm, cyclic_to_mm + cyclic_pitch_mm);
    std::size_t budget = kMaxCompRows > xs.size() + 2 ? kMaxCompRows - xs.size() - 2 : 2;
    double step = std::max(cyclic_pitch_mm / 16.0, (hi - lo) / static_cast<double>(budget - 1));
    for (double x = lo; x <= hi + 1e-9; x += step) xs.push_back(x);
  }
  std::sort(xs.begin(), xs.end());
  std::vector<double> uniq;
  for (double x : xs)
    if (uniq.empty() || x - uniq.back() > 1e-6) uniq.push_back(x);
  // The cyclic correction holds over the tested span and fades to zero over
  // one pitch outside it (the fit knows nothing beyond).
  auto window = [&](double x) {
    if (x >= cyclic_from_mm && x <= cyclic_to_mm) return 1.0;
    double d = x < cyclic_from_mm ? cyclic_from_mm - x : x - cyclic_to_mm;
    return std::max(0.0, 1.0 - d / cyclic_pitch_mm);
  };
  std::vector<CompPoint> out;
  for (double x : uniq) {
    double fwd = table.empty() ? 0.5 * backlash_mm : comp_trim_at(table, x, true);
    double rev = table.empty() ? -0.5 * backlash_mm : comp_trim_at(table, x, false);
    double add = -scale_ppm * 1e-6 * x;
    if (cyclic_um != 0 && cyclic_pitch_mm > 0)
      add -= window(x) * cyclic_um * 1e-3 * std::sin(2 * kPi * x / cyclic_pitch_mm + cyclic_phase_rad);
    out.push_back({x, fwd + 0.5 * add_backlash_mm + add, rev - 0.5 * add_backlash_mm + add});
  }
  return out;
}

// ---------------------------------------------------------------- plan

namespace {

struct Diagnosed {
  std::string name;
  std::map<std::string, double> params;
  double explains_um = 0;
};

// The bidirectional G of the model's effects on an ideal machine (no noise).
bool model_circularity(const CompensationPlan& plan, const std::vector<Diagnosed>& effects, double lag_ms,
                       double servo_hz, double& g_um) {
  SimOptions o;
  o.radius_mm = plan.radius_mm;
  o.feed_mm_min = plan.feed_mm_min;
  o.center_x_mm = plan.center_x_mm;
  o.center_y_mm = plan.center_y_mm;
  o.base_lag_ms = lag_ms;
  o.servo_hz = servo_hz;
  o.accel_mm_s2 = 1000;
  o.noise_um = 0;
  EffectValues inject;
  for (const auto& e : effects) {
    if (e.name == "center" || e.name == "drift") continue;
    const Effect* ef = find_effect(e.name);
    if (!ef) continue;
    for (const auto& spec : ef->params()) {
      auto it = e.params.find(spec.name);
      if (it != e.params.end()) inject[e.name][spec.name] = it->second;
    }
  }
  if (inject.count("servo_mismatch") && std::fabs(inject["servo_mismatch"]["ms"]) > 2 * lag_ms)
    inject["servo_mismatch"]["ms"] = std::copysign(2 * lag_ms, inject["servo_mismatch"]["ms"]);
  Trajectory traj;
  std::string err;
  if (!simulate(o, inject, traj, err)) return false;
  CircleTest test;
  if (!find_circle_test(traj, test, err)) return false;
  g_um = iso230_4(test).G_bidirectional_um;
  return true;
}

std::string joint_key(const JointCompensation& j, const std::string& key) { return "[" + j.section + "] " + key; }

}  // namespace

bool plan_compensation(const JsonValue& result, const std::string& result_path, const IniText& ini,
                       const std::string& ini_path, CompensationPlan& plan, std::string& error) {
  plan = CompensationPlan{};
  plan.result_path = result_path;
  std::error_code ec;
  std::filesystem::path real = std::filesystem::weakly_canonical(result_path, ec);
  plan.test_name = (ec ? std::filesystem::path(result_path) : real).stem().string();
  const JsonValue* test = result.find("test");
  const JsonValue* model = result.find("model");
  const JsonValue* effects = model ? model->find("effects") : nullptr;
  const JsonValue* iso = result.find("iso230_4");
  if (!test || !model || !effects || !effects->is_array() || !iso) {
    error = "'" + result_path + "' is not a circdiag result (no test, model.effects or iso230_4)";
    return false;
  }
  plan.radius_mm = test->number_or("radius_mm", 0);
  plan.feed_mm_min = test->number_or("feed_mm_min", 0);
  if (!(plan.radius_mm > 0) || !(plan.feed_mm_min > 0)) {
    error = "'" + result_path + "': test.radius_mm and test.feed_mm_min must be positive";
    return false;
  }
  if (const JsonValue* c = test->find("center_mm"); c && c->is_array() && c->items.size() == 2) {
    plan.center_x_mm = c->items[0].number;
    plan.center_y_mm = c->items[1].number;
  }
  const double lag_ms = test->number_or("lag_ms", 10);
  const double period_s = test->number_or("servo_period_s", 0.001);
  plan.circularity_um = iso->number_or("G_bidirectional_um", 0);
  const double noise_um = model->number_or("noise_floor_um", 0.2);
  if (const JsonValue* cd = result.find("circdiag")) plan.measured_by = cd->string_or("measured_by", "");

  // The joints of the test and what the INI compensates now.
  const int joint_of[2] = {static_cast<int>(ini.get_number("CIRCDIAG", "X_JOINT").value_or(0)),
                           static_cast<int>(ini.get_number("CIRCDIAG", "Y_JOINT").value_or(1))};
  const std::string ini_dir = std::filesystem::path(ini_path).parent_path().string();
  for (int a = 0; a < 2; ++a) {
    JointCompensation& j = plan.joints[a];
    j.joint = joint_of[a];
    j.axis = a == 0 ? 'x' : 'y';
    j.section = "JOINT_" + std::to_string(j.joint);
    if (!ini.has_section(j.section)) {
      error = "'" + ini_path + "' has no [" + j.section + "] section (the " + std::string(1, a == 0 ? 'X' : 'Y') +
              " joint of the test; [CIRCDIAG] " + (a == 0 ? "X_JOINT" : "Y_JOINT") + ")";
      return false;
    }
    j.backlash_mm = ini.get_number(j.section, "BACKLASH").value_or(0);
    j.p_gain = ini.get_number(j.section, "P");
    j.ff1 = ini.get_number(j.section, "FF1");
    j.min_limit_mm = ini.get_number(j.section, "MIN_LIMIT").value_or(-1000);
    j.max_limit_mm = ini.get_number(j.section, "MAX_LIMIT").value_or(1000);
    if (!(j.max_limit_mm > j.min_limit_mm)) {
      error = "[" + j.section + "] MIN_LIMIT must be below MAX_LIMIT";
      return false;
    }
    if (auto f = ini.get(j.section, "COMP_FILE"); f && !f->empty()) {
      j.comp_file = *f;
      auto type = ini.get_number(j.section, "COMP_FILE_TYPE");
      if (!type) {
        error = "[" + j.section + "] has COMP_FILE but no COMP_FILE_TYPE";
        return false;
      }
      j.comp_file_type = static_cast<int>(*type);
      std::filesystem::path p(*f);
      if (p.is_relative()) p = std::filesystem::path(ini_dir.empty() ? "." : ini_dir) / p;
      if (!read_comp_file(p.string(), j.comp_file_type, j.table, error)) return false;
    }
    const double c = a == 0 ? plan.center_x_mm : plan.center_y_mm;
    j.cyclic_from_mm = c - plan.radius_mm;
    j.cyclic_to_mm = c + plan.radius_mm;
  }

  std::vector<Diagnosed> diagnosed;
  for (const JsonValue& e : effects->items) {
    Diagnosed d;
    d.name = e.string_or("name", "");
    if (d.name.empty() || !find_effect(d.name)) {
      error = "'" + result_path + "': model.effects has an unknown effect '" + d.name + "'";
      return false;
    }
    if (const JsonValue* ps = e.find("params"); ps && ps->is_object())
      for (const auto& m : ps->members)
        if (m.second.is_number()) d.params[m.first] = m.second.number;
    d.explains_um = e.number_or("explains_um", 0);
    diagnosed.push_back(d);
  }

  const double significant_um = std::max(0.2, noise_um);
  if (const JsonValue* sugg = result.find("suggestions"); sugg && sugg->is_array())
    for (const JsonValue& e : sugg->items) {
      double explains = e.number_or("explains_um", 0);
      if (explains >= significant_um) plan.suggested.push_back({e.string_or("effect", "?"), explains});
    }
  const bool blind_load = plan.measured_by == "joint-feedback";
  std::vector<std::string> removed;
  for (const Diagnosed& d : diagnosed) {
    const Effect* ef = find_effect(d.name);
    Proposal p;
    p.effect = d.name;
    const ParamSpec p0 = ef->params().front();
    p.value = d.params.count(p0.name) ? d.params.at(p0.name) : 0;
    p.unit = p0.unit;
    const bool significant = d.explains_um >= significant_um;
    auto not_significant = [&]() {
      p.reason = "not significant (explains " + fmt("%.2f", d.explains_um) + " um, below " + fmt("%.2f", significant_um) +
                 " um): nothing to change";
    };
    const int axis = d.name.size() > 2 && d.name.compare(d.name.size() - 2, 2, "_y") == 0 ? 1 : 0;
    JointCompensation& j = plan.joints[axis];
    if (d.name == "center") {
      p.reason = "the set-up offset of the test circle, not a machine error";
    } else if (d.name == "radius") {
      p.reason = "mean radius error: the servo lag of both axes alike (FF1 on both joints lowers it) and the "
                 "mean length calibration (a laser); a circle test cannot tell them apart";
    } else if (d.name == "backlash_x" || d.name == "backlash_y") {
      if (!significant) {
        not_significant();
      } else {
        p.compensated = true;
        j.add_backlash_mm = p.value * 1e-3;
      }
    } else if (d.name == "scale_mismatch") {
      if (!significant) {
        not_significant();
      } else {
        p.compensated = true;
        plan.joints[0].scale_ppm = 0.5 * p.value;
        plan.joints[1].scale_ppm = -0.5 * p.value;
        p.change = "COMP_FILE tables: " + joint_key(plan.joints[0], "") + "trim " + fmt("%+.2f", -0.5 * p.value) +
                   " um/m x, " + joint_key(plan.joints[1], "") + "trim " + fmt("%+.2f", 0.5 * p.value) +
                   " um/m y (a circle test sees only X minus Y: half on each; the absolute scale needs a laser)";
      }
    } else if (d.name == "cyclic_x" || d.name == "cyclic_y") {
      if (!significant) {
        not_significant();
      } else if (!d.params.count("phase_rad")) {
        p.reason = "the result has no phase for it (made by an older circdiag): analyse the capture again";
      } else {
        p.compensated = true;
        j.cyclic_um = p.value;
        j.cyclic_pitch_mm = d.params.count("pitch_mm") ? d.params.at("pitch_mm") : 10;
        j.cyclic_phase_rad = d.params.at("phase_rad");
        p.change = joint_key(j, "COMP_FILE") + ": trim -" + fmt("%.2f", p.value) + " um * sin(2 pi pos / " +
                   fmt("%.3f", j.cyclic_pitch_mm) + " mm " + fmt("%+.3f", j.cyclic_phase_rad) + " rad) over " +
                   fmt("%.1f", j.cyclic_from_mm) + ".." + fmt("%.1f", j.cyclic_to_mm) + " mm (the tested span)";
      }
    } else if (d.name == "servo_mismatch") {
      const double m_s = p.value * 1e-3;
      const int slow = m_s > 0 ? 0 : 1, fast = 1 - slow;
      JointCompensation &js = plan.joints[slow], &jf = plan.joints[fast];
      const char slow_axis = slow == 0 ? 'X' : 'Y', fast_axis = fast == 0 ? 'X' : 'Y';
      if (!significant) {
        not_significant();
      } else if (js.p_gain && jf.p_gain && *js.p_gain > 0 && *jf.p_gain > 0) {
        const double ff_s = js.ff1.value_or(0), ff_f = jf.ff1.value_or(0);
        const double tau_s = (1 - ff_s) / *js.p_gain, tau_f = (1 - ff_f) / *jf.p_gain;
        p.compensated = true;
        if (tau_s - std::fabs(m_s) > 0.5 * tau_s) {  // raise the slow axis's gain by at most 2x
          js.new_p_gain = (1 - ff_s) / (tau_s - std::fabs(m_s));
          p.change = std::string(1, slow_axis) + " lags " + fmt("%.3f", std::fabs(p.value)) + " ms more: " +
                     joint_key(js, "P") + " " + fmt("%.4g", *js.p_gain) + " -> " + fmt("%.4g", *js.new_p_gain) +
                     " (lag (1-FF1)/P " + fmt("%.2f", tau_s * 1e3) + " -> " + fmt("%.2f", (tau_s - std::fabs(m_s)) * 1e3) +
                     " ms); or FF1 " + fmt("%.3f", ff_s) + " -> " + fmt("%.3f", ff_s + std::fabs(m_s) * *js.p_gain);
        } else {
          jf.new_p_gain = (1 - ff_f) / (tau_f + std::fabs(m_s));
          p.change = std::string(1, slow_axis) + " lags " + fmt("%.3f", std::fabs(p.value)) + " ms more: " +
                     joint_key(jf, "P") + " " + fmt("%.4g", *jf.p_gain) + " -> " + fmt("%.4g", *jf.new_p_gain) +
                     " (" + std::string(1, fast_axis) + " slowed to match; raising " + std::string(1, slow_axis) +
                     " would more than double its gain)";
        }
      } else {
        const double tau_s = (lag_ms + 0.5 * std::fabs(p.value)) * 1e-3;
        p.reason = "the INI has no P for [" + js.section + "] and [" + jf.section + "] (the loop is in the drive): raise " +
                   std::string(1, slow_axis) + "'s position-loop gain Kv so its lag 1/Kv falls by " +
                   fmt("%.3f", std::fabs(p.value)) + " ms (about " + fmt("%.1f", 1 / tau_s) + " -> " +
                   fmt("%.1f", 1 / (tau_s - std::fabs(m_s))) + " 1/s), or its velocity feed-forward";
        p.change = "drive gain (by hand)";
      }
    } else if (d.name == "squareness") {
      p.reason = "mechanical: X and Y are " + fmt("%.1f", std::fabs(p.value)) + " urad out of square (moving Y +100 mm moves X " +
                 fmt("%+.2f", p.value * 0.1) + " um); realign (shim) the ways; LinuxCNC's trivkins cannot correct it";
    } else if (d.name == "straightness_x" || d.name == "straightness_y") {
      const char ax = axis == 0 ? 'X' : 'Y', other = axis == 0 ? 'Y' : 'X';
      p.reason = std::string("mechanical: ") + ax + "'s travel bows " + fmt("%+.2f", p.value) + " um along " + other +
                 " at +-" + fmt("%.0f", plan.radius_mm) + " mm from the middle; scrape or shim the " + ax +
                 " ways (a cross-axis error: a joint's own table cannot correct it)";
    } else if (d.name == "lateral_play_x" || d.name == "lateral_play_y") {
      const char ax = axis == 0 ? 'X' : 'Y', other = axis == 0 ? 'Y' : 'X';
      p.reason = std::string("mechanical: ") + ax + " shifts " + fmt("%.2f", std::fabs(p.value)) + " um sideways when " +
                 other + " reverses; adjust the gibs / guideway preload";
    } else if (d.name == "reversal_spike_x" || d.name == "reversal_spike_y") {
      p.reason = "friction at reversal: lubrication and guideway preload, or the drive's friction feed-forward / more "
                 "integral gain; not a position compensation";
    } else if (d.name == "vibration") {
      p.reason = "vibration at " + fmt("%.1f", d.params.count("hz") ? d.params.at("hz") : 0) +
                 " Hz: find the source (servo tuning, a resonance, a spindle); not compensated";
    } else if (d.name == "drift") {
      p.reason = "thermal drift during the test: warm the machine up; a static table cannot follow it";
    } else {
      p.reason = "no compensation known for this effect";
    }
    if (blind_load && !p.compensated && p.reason.empty()) p.reason = "the measurement (joint feedback) cannot see it";
    if (p.compensated) removed.push_back(d.name);
    plan.proposals.push_back(p);
  }

  // A joint that needs a table gets its backlash in the table too.
  for (auto& p : plan.proposals) {
    if (!p.compensated || (p.effect != "backlash_x" && p.effect != "backlash_y")) continue;
    const JointCompensation& j = plan.joints[p.effect == "backlash_x" ? 0 : 1];
    p.change = j.needs_table() ? joint_key(j, "COMP_FILE") + ": forward trims " + fmt("%+.4f", 0.5 * j.add_backlash_mm) +
                                     ", reverse trims " + fmt("%+.4f", -0.5 * j.add_backlash_mm) + " mm"
                               : joint_key(j, "BACKLASH") + " " + fmt("%.4f", j.backlash_mm) + " -> " +
                                     fmt("%.4f", j.new_backlash_mm()) + " mm";
  }

  // Expected effect: the model's circularity on an ideal machine with and
  // without the compensated effects (and without each one alone).
  const double servo_hz = period_s > 0 ? 1.0 / period_s : 1000;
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
  plan.expected_after_um =
      std::max(2 * noise_um, plan.circularity_um - (plan.model_circularity_um - plan.model_after_um));
  return true;
}

std::string plan_text(const CompensationPlan& plan) {
  std::ostringstream o;
  char b[512];
  std::snprintf(b, sizeof b, "compensation from %s (R %.1f mm, F %.0f mm/min%s%s): circularity G %.2f um\n",
                plan.test_name.c_str(), plan.radius_mm, plan.feed_mm_min, plan.measured_by.empty() ? "" : ", measured by ",
                plan.measured_by.c_str(), plan.circularity_um);
  o << b << "\ncompensated:\n";
  bool any = false;
  for (const auto& p : plan.proposals)
    if (p.compensated) {
      std::snprintf(b, sizeof b, "  %-17s %9.3f %-5s  model G %+.2f um alone\n      %s\n", p.effect.c_str(), p.value,
                    p.unit.c_str(), -p.model_gain_um, p.change.c_str());
      o << b;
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
    o << "\nsuggested by the analysis, not in its model (analyse again with them in --effects / [CIRCDIAG] EFFECTS to "
         "compensate them):\n";
    for (const auto& sg : plan.suggested) {
      std::snprintf(b, sizeof b, "  %-17s would explain %.2f um\n", sg.first.c_str(), sg.second);
      o << b;
    }
  }
  std::snprintf(b, sizeof b,
                "\nexpected: circularity G %.2f -> about %.2f um (the fitted model on an ideal machine: %.2f -> %.2f um)\n",
                plan.circularity_um, plan.expected_after_um, plan.model_circularity_um, plan.model_after_um);
  o << b;
  return o.str();
}

std::string default_compensated_ini_path(const std::string& ini_path, const std::string& test_name) {
  std::filesystem::path p(ini_path);
  return (p.parent_path() / (p.stem().string() + "." + test_name + ".ini")).string();
}

bool write_compensation(const CompensationPlan& plan, const IniText& ini, const std::string& new_ini_path,
                        std::vector<std::string>& written, std::string& error) {
  written.clear();
  IniText out = ini;
  std::filesystem::path np(new_ini_path);
  const std::string origin = "circdiag compensate: from test " + plan.test_name + " (" + plan.result_path + ")";
  for (const JointCompensation& j : plan.joints) {
    bool touched = false;
    if (j.needs_table()) {
      std::vector<CompPoint> t = j.new_table();
      std::string name = np.stem().string() + ".joint" + std::to_string(j.joint) + ".comp";
      std::string body;
      char b[128];
      for (const auto& r : t) {
        std::snprintf(b, sizeof b, "%.6f %.7f %.7f\n", r.nominal_mm, r.forward_mm, r.reverse_mm);
        body += b;
      }
      body += "# " + origin + "\n# COMP_FILE_TYPE 1: nominal, trim moving up, trim moving down (mm, added to the "
              "motor command)\n";
      if (!j.comp_file.empty()) body += "# includes the earlier table " + j.comp_file + "\n";
      if (j.table.empty() && j.backlash_mm != 0)
        body += "# includes the earlier BACKLASH " + fmt("%.4f", j.backlash_mm) + " mm\n";
      std::string path = (np.parent_path() / name).string();
      if (!write_file_atomic(path, body, error)) return false;
      written.push_back(path);
      out.set(j.section, "COMP_FILE", name, origin + " (was " + (j.comp_file.empty() ? "none" : j.comp_file) + ")");
      out.set(j.section, "COMP_FILE_TYPE", "1", "");
      if (j.backlash_mm != 0 || j.add_backlash_mm != 0)
        out.set(j.section, "BACKLASH", "0.0",
                "the backlash (" + fmt("%.4f", j.table.empty() ? j.new_backlash_mm() : j.add_backlash_mm) +
                    " mm) is in the COMP_FILE: LinuxCNC does not use BACKLASH with one");
      touched = true;
    } else if (j.add_backlash_mm != 0) {
      out.set(j.section, "BACKLASH", fmt("%.5f", j.new_backlash_mm()),
              origin + " (was " + fmt("%.5f", j.backlash_mm) + ")");
      touched = true;
    }
    if (j.new_p_gain) {
      out.set(j.section, "P", fmt("%.6g", *j.new_p_gain), origin + " (was " + fmt("%.6g", j.p_gain.value_or(0)) + ")");
      touched = true;
    }
    (void)touched;
  }
  out.prepend_comment(origin + "\nexpected circularity G " + fmt("%.2f", plan.circularity_um) + " -> about " +
                      fmt("%.2f", plan.expected_after_um) + " um; the original INI is unchanged");
  if (!write_file_atomic(new_ini_path, out.text(), error)) return false;
  written.push_back(new_ini_path);
  return true;
}

}  // namespace circdiag
