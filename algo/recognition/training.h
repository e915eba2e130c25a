// Training sets of simulated machines and the training of both models, as
// `circdiag train` runs it (fixed seeds: the same models every time).
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "classifiers.h"
#include "machines.h"

namespace circdiag::recognition {

// Machines with their features (both runs) and their truth.
struct MachineSet {
  std::vector<Machine> machines;
  std::vector<RunFeatures> features;
  std::vector<ErrorTrace> cw_traces;  // kept when asked (feature experiments)
  std::vector<FeatureVector> cw() const;
  std::vector<int> single_labels() const;  // index of the one error (-1 if not single)
  std::vector<ClassSet> truths() const;
};

// Simulates the machines (on up to `threads` threads; results do not depend
// on it) and computes their features.
bool featurize(std::vector<Machine> machines, MachineSet& out, std::string& error, int threads = 2,
               bool keep_traces = false);

// `per_class` machines of each single error, sizes uniform in their ranges.
std::vector<Machine> single_error_machines(std::uint32_t seed, int per_class,
                                           const MachineRanges& ranges = MachineRanges{});
// `count` composite machines (1 to 4 errors of shared severity).
std::vector<Machine> composite_machines(std::uint32_t seed, int count, const MachineRanges& ranges = MachineRanges{});

struct TrainingSettings {
  std::uint32_t seed = 20151001;
  int svm_machines_per_class = 160;
  int rbf_composite_machines = 600;  // plus the single-error machines of the SVM
  // The reject option: per-class k-means centres of the novelty model, and
  // held-out calibration machines (other seeds, never trained on).
  int novelty_centres_per_class = 8;
  int calibration_per_class = 100;
  int calibration_composites = 300;
  double reject_alpha = 0.015;  // two p-values: known machines rejected in at most ~2 alpha
  int threads = 2;
  SvmTrainOptions svm;
  RbfTrainOptions rbf;
  MachineRanges ranges = MachineRanges::widened();
  std::string describe() const;  // stored in the model files
  // The paper's configuration: the original ranges, RBF 15 centres, spread 0.9.
  static TrainingSettings paper();
};

struct TrainingReport {
  int machines = 0;
  int calibration_machines = 0;
  double simulate_s = 0, svm_s = 0, rbf_s = 0, total_s = 0;
};

bool train_models(const TrainingSettings& settings, Models& out, TrainingReport& report, std::string& error);

}  // namespace circdiag::recognition
