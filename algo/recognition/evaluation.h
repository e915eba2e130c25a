// Scoring the classifiers on held-out simulated machines (used by
// `circdiag evaluate` and by the tests), and the physical model's answer on
// the same machines for the side-by-side.
#pragma once
#include <array>
#include <string>
#include <vector>

#include "classifiers.h"
#include "training.h"

namespace circdiag::recognition {

// Seeds of the held-out sets (the training seeds are TrainingSettings::seed + 0..3).
constexpr std::uint32_t kHeldOutSingleSeed = 777001;
constexpr std::uint32_t kHeldOutCompositeSeed = 777002;

struct SvmScore {
  int cases = 0, correct = 0;
  std::array<std::array<int, kClassCount>, kClassCount> confusion{};  // [truth][answer]
  double accuracy() const { return cases ? static_cast<double>(correct) / cases : 0; }
};
SvmScore score_svm(const SvmModel& svm, const MachineSet& singles);

struct MultiLabelScore {
  int cases = 0, exact = 0;
  std::array<int, kClassCount> tp{}, fp{}, fn{};
  std::array<int, 5> cases_by_count{}, exact_by_count{};  // by number of true errors (index 1..4)
  double exact_rate() const { return cases ? static_cast<double>(exact) / cases : 0; }
  double precision(int k) const { return tp[k] + fp[k] ? static_cast<double>(tp[k]) / (tp[k] + fp[k]) : 1.0; }
  double recall(int k) const { return tp[k] + fn[k] ? static_cast<double>(tp[k]) / (tp[k] + fn[k]) : 1.0; }
  void add(const ClassSet& truth, const ClassSet& answer);
};
MultiLabelScore score_rbf(const RbfNetwork& rbf, const MachineSet& machines);
ClassSet rbf_detected(const std::array<double, kClassCount>& outputs);

// A machine at the paper's set-up (R, F, noise 0.2 µm, no centre offset)
// with these effects; its truth are the five classes among them, the rest
// are extra_effects.
Machine fixed_machine(double radius_mm, double feed_mm_min, const EffectValues& effects,
                      std::uint32_t seed);

// One error of a sample machine, by what it is rather than by effect
// names: a recognition class (class_names(): its class_effects()) or an
// error outside the classes (an Effect::unknown_role(): its
// unknown_role_effects()). Each of its effects gets `size` as its first
// parameter (µm) and, when `nonlinear` > 0, that as its nonlinear_param()
// (a cyclic error's pitch_mm, a vibration's hz); else the effect's default.
struct SampleError {
  std::string kind;
  double size;
  double nonlinear = 0;
};
// The paper's sample machines, as data: each at the paper's set-up
// (fixed_machine(150, 3000, ..., seed)). "table1" and "table2" (Tables 1
// and 2: backlash, reversal spike), "s1".."s6" (Table 4's mixed machines;
// s5 the paper's sample 5), and "vibration", "lateral_play" (outside the
// five classes).
struct SampleMachine {
  std::string name;
  std::vector<SampleError> errors;
  std::uint32_t seed;
};
const std::vector<SampleMachine>& sample_machines();
// The library effects of a sample's errors with their values; false with
// one line for a kind that is neither a class nor an unknown role.
bool sample_effects(const SampleMachine& sample, EffectValues& out, std::string& error);
// The sample of that name as a machine (an empty machine for another name).
Machine sample_machine(const std::string& name);

// Machines whose error is outside the five classes, at the paper's set-up
// (R 150 mm, F 3000 mm/min, noise 0.2 µm): the paper's sample 5 (cyclic_x +
// straightness_x), a local dent in the X guideway, a vibration, lateral
// play. The recognition must call them "unknown".
struct NamedMachine {
  std::string name;
  Machine machine;
};
std::vector<NamedMachine> unknown_machines();

// The physical model (analyze with --effects all) on one machine: the classes
// of the effects it keeps, the class of the largest of them, and the other
// effects it keeps (outside the five classes).
struct PhysicalAnswer {
  ClassSet detected{};
  int main_class = -1;
  std::string other_effects;
  bool unexplained = false;
};
bool physical_answer(const Machine& m, PhysicalAnswer& out, std::string& error);
// The class of a library effect (backlash_x -> backlash, ...), or -1.
int class_of_effect(const std::string& effect);

}  // namespace circdiag::recognition
