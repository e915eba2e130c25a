#include "machines.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "../trace_format.h"

namespace circdiag::recognition {

namespace {
constexpr double kPi = 3.14159265358979323846;

double uniform(std::mt19937& rng, double lo, double hi) {
  return std::uniform_real_distribution<double>(lo, hi)(rng);
}
double log_uniform(std::mt19937& rng, double lo, double hi) {
  return std::exp(uniform(rng, std::log(lo), std::log(hi)));
}
bool coin(std::mt19937& rng, double p) { return uniform(rng, 0, 1) < p; }

// Which of a class's effects carry its error: the one, or of an X and a Y
// effect X only, Y only or both (one draw).
std::vector<std::string> pick_effects(std::mt19937& rng, const std::vector<std::string>& effects) {
  if (effects.size() < 2) return effects;
  double u = uniform(rng, 0, 1);
  std::vector<std::string> v;
  if (u < 0.75) v.push_back(effects[0]);
  if (u >= 0.25) v.push_back(effects[1]);
  return v;
}
// The name of an effect's kind: an axis effect without its `_<axis>`.
std::string kind_name(const Effect& e) {
  const std::string n = e.name();
  return e.axis() >= 0 && n.size() > 2 ? n.substr(0, n.size() - 2) : n;
}

// The catalogue's background effects (background_param()) of the plane
// XY, by kind (an axis effect's axes together), in report order.
const std::vector<std::vector<const Effect*>>& background_kinds() {
  static const std::vector<std::vector<const Effect*>> kinds = [] {
    std::vector<std::vector<const Effect*>> v;
    for (const auto& e : effect_library()) {
      if (e->background_param().empty() || !effect_in_plane(*e, kPlaneXY)) continue;
      auto same = std::find_if(v.begin(), v.end(), [&](const auto& k) { return kind_name(*k[0]) == kind_name(*e); });
      if (same == v.end())
        v.push_back({e.get()});
      else
        same->push_back(e.get());
    }
    return v;
  }();
  return kinds;
}
}  // namespace

const std::array<std::string, kClassCount>& class_names() {
  static const std::array<std::string, kClassCount> names{"backlash", "reversal_spike", "cyclic_x",
                                                          "cyclic_y", "scale_mismatch"};
  return names;
}

std::array<std::string, kClassCount> class_names_in_plane(const PlaneAxes& axes) {
  std::array<std::string, kClassCount> names = class_names();
  for (int k = 0; k < kClassCount; ++k) {
    // A class of one axis effect of X or Y is that axis's class.
    const std::vector<std::string>& effects = class_effects(k);
    const Effect* e = effects.size() == 1 ? find_effect(effects[0]) : nullptr;
    if (e && (e->axis() == 0 || e->axis() == 1) && names[k].size() > 2 &&
        names[k][names[k].size() - 2] == '_')
      names[k].back() = axes[static_cast<std::size_t>(e->axis())];
  }
  return names;
}

const std::vector<std::string>& class_effects(int k) {
  static const std::array<std::vector<std::string>, kClassCount> effects = [] {
    std::array<std::vector<std::string>, kClassCount> v;
    for (const auto& e : effect_library()) {
      const int c = class_index(e->recognition_class());
      if (c >= 0) v[c].push_back(e->name());
    }
    return v;
  }();
  return effects[k];
}

std::vector<std::string> unknown_role_effects(const std::string& role) {
  std::vector<std::string> v;
  if (role.empty()) return v;
  for (const auto& e : effect_library())
    if (e->unknown_role() == role) v.push_back(e->name());
  return v;
}

int class_index(const std::string& name) {
  for (int k = 0; k < kClassCount; ++k)
    if (class_names()[k] == name) return k;
  return -1;
}

std::string class_code(const ClassSet& set) {
  std::string s;
  for (bool b : set) s += b ? '1' : '0';
  return s;
}

std::string class_list(const ClassSet& set) {
  std::string s;
  for (int k = 0; k < kClassCount; ++k)
    if (set[k]) s += (s.empty() ? "" : "+") + class_names()[k];
  return s.empty() ? "none" : s;
}

std::string Machine::describe() const {
  std::ostringstream o;
  o.precision(3);
  o << "R=" << sim.radius_mm << "mm F=" << sim.feed_mm_min << "mm/min noise=" << sim.noise_um << "um";
  for (const auto& e : effects) {
    const Effect* effect = find_effect(e.first);
    if (effect && effect->always_in_model()) continue;  // the set-up (the centre offset)
    for (const auto& p : e.second) o << " " << e.first << "." << p.first << "=" << p.second;
  }
  return o.str();
}

MachineRanges MachineRanges::widened() {
  MachineRanges g;
  g.name = "widened";
  g.radius_min_mm = 10, g.radius_max_mm = 250;
  g.feed_min_mm_min = 300, g.feed_max_mm_min = 6000;
  g.noise_min_um = 0.05, g.noise_max_um = 1.0;
  g.lag_min_ms = 5, g.lag_max_ms = 40;
  g.spike_tau_min_ms = 5, g.spike_tau_max_ms = 80;
  g.pitch_min_mm = 2, g.pitch_max_mm = 25;
  g.scale_ppm_min = 10, g.scale_ppm_max = 200;
  g.min_signal_to_noise = 2;
  g.min_bins_per_pitch = 8;
  g.background_probability = 0.5;
  g.background_fraction = 0.2;
  return g;
}

bool ranges_by_name(const std::string& name, MachineRanges& out) {
  if (name == "paper")
    out = MachineRanges::paper();
  else if (name == "widened")
    out = MachineRanges::widened();
  else
    return false;
  return true;
}

std::string MachineRanges::describe() const {
  std::ostringstream o;
  o << name << " ranges: radius " << radius_min_mm << "-" << radius_max_mm << " mm log-uniform"
    << "; feed " << feed_min_mm_min << "-" << feed_max_mm_min << " mm/min (run <= " << max_run_s
    << " s)"
    << "; noise " << noise_min_um << "-" << noise_max_um << " um"
    << "; servo lag " << lag_min_ms << "-" << lag_max_ms << " ms"
    << "; backlash " << backlash_min_um << "-" << backlash_max_um << " um"
    << "; spike " << spike_min_um << "-" << spike_max_um << " um, " << spike_tau_min_ms << "-"
    << spike_tau_max_ms << " ms"
    << "; cyclic " << cyclic_min_um << "-" << cyclic_max_um << " um, pitch " << pitch_min_mm << "-"
    << pitch_max_mm << " mm";
  if (scale_ppm_max > 0)
    o << "; scale mismatch " << scale_ppm_min << "-" << scale_ppm_max << " ppm log-uniform";
  else
    o << "; scale mismatch " << scale_amp_min_um << "-" << scale_amp_max_um << " um radial";
  if (min_signal_to_noise > 0) o << "; noise <= smallest error / " << min_signal_to_noise;
  if (min_bins_per_pitch > 0) o << "; pitch >= " << min_bins_per_pitch << " trace bins";
  if (background_probability > 0) {
    o << "; background ";
    const std::vector<std::vector<const Effect*>>& kinds = background_kinds();
    for (std::size_t i = 0; i < kinds.size(); ++i) o << (i ? ", " : "") << kind_name(*kinds[i][0]);
    o << " (each p=" << background_probability
      << ", up to " << background_fraction << " x the smallest error)";
  }
  return o.str();
}

Machine random_machine(std::mt19937& rng, const ClassSet& present, bool correlated, const MachineRanges& g) {
  Machine m;
  m.truth = present;
  SimOptions& o = m.sim;
  o.radius_mm = log_uniform(rng, g.radius_min_mm, g.radius_max_mm);
  o.feed_mm_min = uniform(rng, g.feed_min_mm_min, g.feed_max_mm_min);
  double run_s = 2 * kPi * o.radius_mm / (o.feed_mm_min / 60.0);
  if (run_s > g.max_run_s) o.feed_mm_min = 2 * kPi * o.radius_mm * 60.0 / g.max_run_s;
  o.noise_um = uniform(rng, g.noise_min_um, g.noise_max_um);
  o.base_lag_ms = uniform(rng, g.lag_min_ms, g.lag_max_ms);
  o.seed = static_cast<std::uint32_t>(rng());
  // The set-up: the catalogue's always_in_model() terms (the centre offset), each parameter in ±center_offset_max_um.
  for (const auto& e : effect_library())
    if (e->always_in_model() && effect_in_plane(*e, kPlaneXY))
      for (const ParamSpec& p : e->params())
        m.effects[e->name()][p.name] = uniform(rng, -g.center_offset_max_um, g.center_offset_max_um);

  double severity = uniform(rng, 0, 1);
  double smallest_um = 1e9;  // the smallest error drawn (radial µm)
  auto size = [&](double lo, double hi) {
    double u = correlated ? std::clamp(severity + uniform(rng, -0.2, 0.2), 0.0, 1.0) : uniform(rng, 0, 1);
    double v = lo + u * (hi - lo);
    smallest_um = std::min(smallest_um, v);
    return v;
  };
  if (present[0])
    for (const std::string& e : pick_effects(rng, class_effects(0)))
      m.effects[e]["um"] = size(g.backlash_min_um, g.backlash_max_um);
  if (present[1]) {
    const std::vector<std::string> effects = pick_effects(rng, class_effects(1));
    double tau = uniform(rng, g.spike_tau_min_ms, g.spike_tau_max_ms);
    for (const std::string& e : effects) m.effects[e] = {{"um", size(g.spike_min_um, g.spike_max_um)}, {"ms", tau}};
  }
  // A cyclic error shows at least three periods across the diameter (and,
  // when asked, enough trace bins per period to be drawn).
  double pitch_lo = g.pitch_min_mm;
  if (g.min_bins_per_pitch > 0)
    pitch_lo = std::max(
        pitch_lo, g.min_bins_per_pitch * 2 * kPi * o.radius_mm / display_geometry().angle_bins);
  double pitch_hi = std::max(pitch_lo + 1, std::min(g.pitch_max_mm, 2 * o.radius_mm / 3));
  for (int k : {2, 3})
    if (present[k])
      for (const std::string& e : class_effects(k))
        m.effects[e] = {{"um", size(g.cyclic_min_um, g.cyclic_max_um)}, {"pitch_mm", uniform(rng, pitch_lo, pitch_hi)}};
  if (present[4]) {
    double sign = coin(rng, 0.5) ? 1 : -1;
    if (g.scale_ppm_max > 0) {
      double u = correlated ? std::clamp(severity + uniform(rng, -0.2, 0.2), 0.0, 1.0)
                            : uniform(rng, 0, 1);
      double ppm = std::exp(std::log(g.scale_ppm_min) +
                            u * (std::log(g.scale_ppm_max) - std::log(g.scale_ppm_min)));
      smallest_um = std::min(smallest_um, ppm * o.radius_mm / 2000.0);
      for (const std::string& e : class_effects(4)) m.effects[e]["ppm"] = sign * ppm;
    } else {
      double amp = size(g.scale_amp_min_um, g.scale_amp_max_um) * sign;
      for (const std::string& e : class_effects(4)) m.effects[e]["ppm"] = 2000.0 * amp / o.radius_mm;
    }
  }
  if (g.min_signal_to_noise > 0 && smallest_um < 1e9)
    o.noise_um = std::min(o.noise_um, smallest_um / g.min_signal_to_noise);
  if (g.background_probability > 0 && smallest_um < 1e9) {
    // Each kind of background effect of the catalogue: present or not, its
    // sign (when it has one), its radial amplitude, then its axis (of an
    // axis effect), in this order.
    for (const std::vector<const Effect*>& kind : background_kinds()) {
      if (!coin(rng, g.background_probability)) continue;
      const double sign = kind[0]->background_signed() ? (coin(rng, 0.5) ? 1 : -1) : 1;
      const double amplitude_um = uniform(rng, 0, g.background_fraction * smallest_um);
      const std::size_t which =
          kind.size() < 2 ? 0 : std::min(kind.size() - 1, static_cast<std::size_t>(uniform(rng, 0, 1) * kind.size()));
      const Effect& e = *kind[which];
      m.effects[e.name()][e.background_param()] =
          sign * e.background_value(amplitude_um, o.radius_mm, o.feed_mm_min);
    }
  }
  return m;
}

ClassSet random_composite(std::mt19937& rng) {
  // 1 to 4 errors: 25 %, 35 %, 25 %, 15 %.
  double u = uniform(rng, 0, 1);
  int k = u < 0.25 ? 1 : u < 0.60 ? 2 : u < 0.85 ? 3 : 4;
  std::array<int, kClassCount> order{0, 1, 2, 3, 4};
  std::shuffle(order.begin(), order.end(), rng);
  ClassSet s{};
  for (int i = 0; i < k; ++i) s[order[i]] = true;
  return s;
}

Machine machine_in_plane(const Machine& xy_machine, const std::string& plane) {
  Machine m = xy_machine;
  m.sim.plane = plane;
  PlaneAxes axes;
  if (!plane_axes(plane, axes)) return m;
  m.effects.clear();
  for (const auto& kv : xy_machine.effects) {
    const Effect* e = find_effect(kv.first);
    const int axis = e ? e->axis() : -1;
    const std::string name = axis == 0 || axis == 1
                                 ? kind_name(*e) + "_" + axes[static_cast<std::size_t>(axis)]
                                 : kv.first;
    m.effects[name] = kv.second;
  }
  return m;
}

bool simulate_machine(const Machine& m, Trajectory& traj, CircleTest& test, std::string& error) {
  if (!simulate(m.sim, m.effects, traj, error)) return false;
  return find_circle_test(traj, test, error);
}

bool machine_features(const Machine& m, RunFeatures& out, std::string& error) {
  Trajectory traj;
  CircleTest test;
  if (!simulate_machine(m, traj, test, error)) return false;
  return features_from_test(test, out, error);
}

}  // namespace circdiag::recognition
