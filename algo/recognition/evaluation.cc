#include "evaluation.h"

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

int class_of_effect(const std::string& e) {
  if (e == "backlash_x" || e == "backlash_y") return 0;
  if (e == "reversal_spike_x" || e == "reversal_spike_y") return 1;
  if (e == "cyclic_x") return 2;
  if (e == "cyclic_y") return 3;
  if (e == "scale_mismatch") return 4;
  return -1;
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
    } else if (e.name != "center" && e.name != "radius") {
      out.other_effects += (out.other_effects.empty() ? "" : "+") + e.name;
    }
  }
  out.unexplained = r.unexplained.present;
  return true;
}

}  // namespace circdiag::recognition
