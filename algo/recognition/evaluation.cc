#include "evaluation.h"

#include <cmath>

#include "../analysis.h"

namespace circdiag::recognition {

SvmScore score_svm(const SvmModel& svm, const MachineSet& singles) {
  SvmScore s;
  std::vector<int> truth = singles.single_labels();
  for (std::size_t i = 0; i < singles.features.size(); ++i) {
    if (truth[i] < 0) continue;
    int answer = svm.predict(singles.features[i].cw);
    ++s.cases;
    if (answer == truth[i]) ++s.correct;
    if (answer >= 0 && answer < kClassCount) ++s.confusion[truth[i]][answer];
  }
  return s;
}

ClassSet rbf_detected(const std::array<double, kClassCount>& outputs) {
  ClassSet d{};
  for (int k = 0; k < kClassCount; ++k) d[k] = outputs[k] >= kRbfThreshold;
  return d;
}

void MultiLabelScore::add(const ClassSet& truth, const ClassSet& answer) {
  ++cases;
  int count = 0;
  bool same = true;
  for (int k = 0; k < kClassCount; ++k) {
    count += truth[k];
    if (truth[k] && answer[k]) ++tp[k];
    if (!truth[k] && answer[k]) ++fp[k];
    if (truth[k] && !answer[k]) ++fn[k];
    same = same && truth[k] == answer[k];
  }
  if (same) ++exact;
  if (count >= 1 && count <= 4) {
    ++cases_by_count[count];
    if (same) ++exact_by_count[count];
  }
}

MultiLabelScore score_rbf(const RbfNetwork& rbf, const MachineSet& machines) {
  MultiLabelScore s;
  for (std::size_t i = 0; i < machines.features.size(); ++i)
    s.add(machines.machines[i].truth, rbf_detected(rbf.predict(machines.features[i].cw)));
  return s;
}

Machine fixed_machine(double radius_mm, double feed, const EffectValues& effects,
                      std::uint32_t seed) {
  Machine m;
  m.sim.radius_mm = radius_mm;
  m.sim.feed_mm_min = feed;
  m.sim.noise_um = 0.2;
  m.sim.seed = seed;
  m.effects = effects;
  for (const auto& e : m.effects) {
    int k = class_of_effect(e.first);
    if (k >= 0)
      m.truth[k] = true;
    else
      m.extra_effects += (m.extra_effects.empty() ? "" : "+") + e.first;
  }
  return m;
}

const std::vector<SampleMachine>& sample_machines() {
  // Sizes in µm, pitches in mm (10 mm, the screw lead of the paper's machine).
  static const std::vector<SampleMachine> samples = {
      {"table1", {{"backlash", 8}}, 11},
      {"table2", {{"reversal_spike", 10}}, 12},
      {"s1", {{"reversal_spike", 8}, {"cyclic_x", 4, 10}, {"backlash", 6}}, 41},
      {"s2", {{"backlash", 10}, {"cyclic_x", 3, 10}}, 42},
      {"s3", {{"cyclic_x", 4, 10}}, 43},
      {"s4", {{"cyclic_y", 4, 10}}, 44},
      {"s5", {{"cyclic_x", 4, 10}, {"straightness_x", 8}}, 45},
      {"s6", {{"reversal_spike", 10}, {"cyclic_y", 4, 10}}, 46},
      {"vibration", {{"vibration", 3, 5}}, 62},  // 3 µm at 5 Hz
      {"lateral_play", {{"lateral_play", 8}}, 63},
  };
  return samples;
}

bool sample_effects(const SampleMachine& sample, EffectValues& out, std::string& error) {
  out.clear();
  for (const SampleError& s : sample.errors) {
    const int k = class_index(s.kind);
    const std::vector<std::string> names = k >= 0 ? class_effects(k) : unknown_role_effects(s.kind);
    if (names.empty()) {
      error = sample.name + ": '" + s.kind + "' is neither a recognition class nor an unknown role of the catalogue";
      return false;
    }
    for (const std::string& name : names) {
      const Effect& e = *find_effect(name);
      out[name][e.params().front().name] = s.size;
      if (s.nonlinear > 0 && !e.nonlinear_param().empty()) out[name][e.nonlinear_param()] = s.nonlinear;
    }
  }
  return true;
}

Machine sample_machine(const std::string& name) {
  EffectValues effects;
  std::string error;
  for (const SampleMachine& s : sample_machines())
    if (s.name == name && sample_effects(s, effects, error)) return fixed_machine(150, 3000, effects, s.seed);
  return fixed_machine(150, 3000, {}, 0);
}

std::vector<NamedMachine> unknown_machines() {
  std::vector<NamedMachine> v;
  v.push_back({"sample 5: cyclic_x + straightness_x", sample_machine("s5")});
  {
    // A dent in the X guideway at X = +60 mm, 8 mm wide: the table moves
    // 6 µm sideways (-Y) while the carriage passes it.
    Machine m = fixed_machine(150, 3000, {}, 61);
    m.sim.extra = [](double, double x_mm, double, double&, double& dy_um) {
      const double u = (x_mm - 60.0) / 4.0;
      dy_um -= 6.0 * std::exp(-u * u);
    };
    m.extra_effects = "guideway dent (6 um at X 60 mm)";
    v.push_back({"local guideway dent", m});
  }
  v.push_back({"vibration 3 um at 5 Hz", sample_machine("vibration")});
  v.push_back({"lateral play 8 um (X and Y)", sample_machine("lateral_play")});
  return v;
}

int class_of_effect(const std::string& e) {
  const Effect* effect = find_effect(e);
  return effect ? class_index(effect->recognition_class()) : -1;
}

bool physical_answer(const Machine& m, PhysicalAnswer& out, std::string& error) {
  out = PhysicalAnswer{};
  Trajectory traj;
  CircleTest test;
  if (!simulate(m.sim, m.effects, traj, error)) return false;
  AnalysisOptions options;
  options.effects = "all";
  AnalysisResult r;
  if (!analyze(traj, options, r, error)) return false;
  double best = -1;
  for (const FittedEffect& e : r.fit.effects) {
    int k = class_of_effect(e.name);
    if (k >= 0) {
      out.detected[k] = true;
      if (e.contribution_um > best) {
        best = e.contribution_um;
        out.main_class = k;
      }
    } else if (const Effect* fx = find_effect(e.name); !(fx && fx->circle_term())) {
      out.other_effects += (out.other_effects.empty() ? "" : "+") + e.name;
    }
  }
  out.unexplained = r.unexplained.present;
  return true;
}

}  // namespace circdiag::recognition
