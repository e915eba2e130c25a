#include "machines.h"

#include <algorithm>
#include <cmath>
#include <sstream>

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

// Which axes carry an axis-wise error: X only, Y only or both.
void pick_axes(std::mt19937& rng, bool& x, bool& y) {
  double u = uniform(rng, 0, 1);
  x = u < 0.75;
  y = u >= 0.25;
}
}  // namespace

const std::array<std::string, kClassCount>& class_names() {
  static const std::array<std::string, kClassCount> names{"backlash", "reversal_spike", "cyclic_x",
                                                          "cyclic_y", "scale_mismatch"};
  return names;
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
    if (e.first == "center") continue;
    for (const auto& p : e.second) o << " " << e.first << "." << p.first << "=" << p.second;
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
  m.effects["center"]["x"] = uniform(rng, -g.center_offset_max_um, g.center_offset_max_um);
  m.effects["center"]["y"] = uniform(rng, -g.center_offset_max_um, g.center_offset_max_um);

  double severity = uniform(rng, 0, 1);
  auto size = [&](double lo, double hi) {
    double u = correlated ? std::clamp(severity + uniform(rng, -0.2, 0.2), 0.0, 1.0) : uniform(rng, 0, 1);
    return lo + u * (hi - lo);
  };
  if (present[0]) {
    bool x, y;
    pick_axes(rng, x, y);
    if (x) m.effects["backlash_x"]["um"] = size(g.backlash_min_um, g.backlash_max_um);
    if (y) m.effects["backlash_y"]["um"] = size(g.backlash_min_um, g.backlash_max_um);
  }
  if (present[1]) {
    bool x, y;
    pick_axes(rng, x, y);
    double tau = uniform(rng, g.spike_tau_min_ms, g.spike_tau_max_ms);
    if (x) m.effects["reversal_spike_x"] = {{"um", size(g.spike_min_um, g.spike_max_um)}, {"ms", tau}};
    if (y) m.effects["reversal_spike_y"] = {{"um", size(g.spike_min_um, g.spike_max_um)}, {"ms", tau}};
  }
  // A cyclic error shows at least three periods across the diameter.
  double pitch_hi = std::max(g.pitch_min_mm + 1, std::min(g.pitch_max_mm, 2 * o.radius_mm / 3));
  if (present[2])
    m.effects["cyclic_x"] = {{"um", size(g.cyclic_min_um, g.cyclic_max_um)},
                             {"pitch_mm", uniform(rng, g.pitch_min_mm, pitch_hi)}};
  if (present[3])
    m.effects["cyclic_y"] = {{"um", size(g.cyclic_min_um, g.cyclic_max_um)},
                             {"pitch_mm", uniform(rng, g.pitch_min_mm, pitch_hi)}};
  if (present[4]) {
    double amp = size(g.scale_amp_min_um, g.scale_amp_max_um) * (coin(rng, 0.5) ? 1 : -1);
    m.effects["scale_mismatch"]["ppm"] = 2000.0 * amp / o.radius_mm;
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
