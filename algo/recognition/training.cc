#include "training.h"

#include <atomic>
#include <chrono>
#include <cstdio>
#include <sstream>
#include <thread>

namespace circdiag::recognition {

namespace {
double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}
}  // namespace

std::vector<FeatureVector> MachineSet::cw() const {
  std::vector<FeatureVector> x;
  x.reserve(features.size());
  for (const RunFeatures& f : features) x.push_back(f.cw);
  return x;
}

std::vector<int> MachineSet::single_labels() const {
  std::vector<int> y;
  for (const Machine& m : machines) {
    int label = -1, n = 0;
    for (int k = 0; k < kClassCount; ++k)
      if (m.truth[k]) {
        label = k;
        ++n;
      }
    y.push_back(n == 1 ? label : -1);
  }
  return y;
}

std::vector<ClassSet> MachineSet::truths() const {
  std::vector<ClassSet> t;
  for (const Machine& m : machines) t.push_back(m.truth);
  return t;
}

bool featurize(std::vector<Machine> machines, MachineSet& out, std::string& error, int threads, bool keep_traces) {
  const std::size_t n = machines.size();
  out = MachineSet{};
  out.features.assign(n, RunFeatures{});
  if (keep_traces) out.cw_traces.assign(n, ErrorTrace{});
  std::vector<std::string> errors(n);
  std::atomic<std::size_t> next{0};
  auto work = [&]() {
    for (std::size_t i = next++; i < n; i = next++) {
      Trajectory traj;
      CircleTest test;
      std::string e;
      if (!simulate_machine(machines[i], traj, test, e) || !features_from_test(test, out.features[i], e)) {
        errors[i] = e.empty() ? "failed" : e;
        continue;
      }
      if (keep_traces && !trace_from_run(test, static_cast<std::size_t>(find_run(test, Direction::cw)),
                                         out.cw_traces[i], e))
        errors[i] = e;
    }
  };
  int t = std::max(1, std::min(threads, 8));
  std::vector<std::thread> pool;
  for (int k = 1; k < t; ++k) pool.emplace_back(work);
  work();
  for (std::thread& th : pool) th.join();
  for (std::size_t i = 0; i < n; ++i)
    if (!errors[i].empty()) {
      error = "simulated machine " + std::to_string(i) + " (" + machines[i].describe() + "): " + errors[i];
      return false;
    }
  out.machines = std::move(machines);
  return true;
}

std::vector<Machine> single_error_machines(std::uint32_t seed, int per_class, const MachineRanges& ranges) {
  std::mt19937 rng(seed);
  std::vector<Machine> v;
  for (int i = 0; i < per_class; ++i)
    for (int k = 0; k < kClassCount; ++k) {
      ClassSet s{};
      s[k] = true;
      v.push_back(random_machine(rng, s, false, ranges));
    }
  return v;
}

std::vector<Machine> composite_machines(std::uint32_t seed, int count, const MachineRanges& ranges) {
  std::mt19937 rng(seed);
  std::vector<Machine> v;
  for (int i = 0; i < count; ++i) v.push_back(random_machine(rng, random_composite(rng), true, ranges));
  return v;
}

std::string TrainingSettings::describe() const {
  std::ostringstream o;
  o << "seed=" << seed << "; single-error machines=" << svm_machines_per_class << " per class"
    << "; composite machines=" << rbf_composite_machines << " (1-4 errors, shared severity)"
    << "; " << ranges.describe() << "; SVM C-SVC RBF, " << svm.folds << "-fold CV grid"
    << "; reject: novelty " << novelty_centres_per_class
    << " k-means centres per class, calibrated on " << calibration_per_class
    << " single-error machines per class + " << calibration_composites
    << " composites (seeds +4, +5), alpha " << reject_alpha << "; RBF " << rbf.hidden_units
    << " k-means centres, spread " << rbf.spread << ", goal " << rbf.goal_mse;
  return o.str();
}

TrainingSettings TrainingSettings::paper() {
  TrainingSettings s;
  s.ranges = MachineRanges::paper();
  s.rbf.hidden_units = 15;
  s.rbf.spread = 0.9;
  return s;
}

bool train_models(const TrainingSettings& s, Models& out, TrainingReport& report, std::string& error) {
  report = TrainingReport{};
  auto t0 = std::chrono::steady_clock::now();
  MachineSet singles, composites;
  if (!featurize(single_error_machines(s.seed, s.svm_machines_per_class, s.ranges), singles, error, s.threads))
    return false;
  if (!featurize(composite_machines(s.seed + 1, s.rbf_composite_machines, s.ranges), composites, error, s.threads))
    return false;
  MachineSet cal_singles, cal_composites;
  if (!featurize(single_error_machines(s.seed + 4, s.calibration_per_class, s.ranges), cal_singles,
                 error, s.threads))
    return false;
  if (!featurize(composite_machines(s.seed + 5, s.calibration_composites, s.ranges), cal_composites,
                 error, s.threads))
    return false;
  report.machines = static_cast<int>(singles.machines.size() + composites.machines.size());
  report.calibration_machines =
      static_cast<int>(cal_singles.machines.size() + cal_composites.machines.size());
  report.simulate_s = seconds_since(t0);

  auto t1 = std::chrono::steady_clock::now();
  SvmTrainOptions so = s.svm;
  so.seed = s.seed + 2;
  if (!train_svm(singles.cw(), singles.single_labels(), so, out.svm, error)) return false;
  report.svm_s = seconds_since(t1);

  auto t2 = std::chrono::steady_clock::now();
  std::vector<FeatureVector> x = singles.cw(), xc = composites.cw();
  std::vector<ClassSet> y = singles.truths(), yc = composites.truths();
  x.insert(x.end(), xc.begin(), xc.end());
  y.insert(y.end(), yc.begin(), yc.end());
  RbfTrainOptions ro = s.rbf;
  ro.seed = s.seed + 3;
  if (!train_rbf(x, y, ro, out.rbf, error)) return false;
  report.rbf_s = seconds_since(t2);

  if (!train_novelty(singles.features, singles.single_labels(), s.novelty_centres_per_class,
                     s.seed + 6, out.svm.novelty, error))
    return false;
  calibrate(cal_singles.features, cal_composites.features, s.reject_alpha, out.svm, out.rbf);

  out.svm.training = s.describe() + "; chosen C=" + std::to_string(out.svm.c) +
                     " gamma=" + std::to_string(out.svm.gamma);
  out.rbf.training = s.describe();
  report.total_s = seconds_since(t0);
  return true;
}

}  // namespace circdiag::recognition
