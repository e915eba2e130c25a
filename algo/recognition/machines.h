// Simulated machines for training and evaluating the recognition: random
// single-error and composite-error machines with random radius, feed, noise,
// centre offset and servo lag (algo/simulator.h does the physics).
#pragma once
#include <array>
#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include "../effect.h"
#include "../simulator.h"
#include "features.h"

namespace circdiag::recognition {

constexpr int kClassCount = 5;
// The paper's five errors, in Table 3's code order.
const std::array<std::string, kClassCount>& class_names();
int class_index(const std::string& name);  // -1 when unknown
using ClassSet = std::array<bool, kClassCount>;
std::string class_code(const ClassSet& set);  // "10100"
std::string class_list(const ClassSet& set);  // "backlash+cyclic_x"

// The ranges machines are drawn from (documented in docs/recognition.md).
struct MachineRanges {
  double radius_min_mm = 10, radius_max_mm = 150;   // log-uniform
  double feed_min_mm_min = 500, feed_max_mm_min = 3000;
  double max_run_s = 20;               // feed raised so one run takes at most this
  double noise_min_um = 0.1, noise_max_um = 0.5;  // sensor noise σ per axis
  double center_offset_max_um = 20;    // set-up offset, each axis
  double lag_min_ms = 10, lag_max_ms = 30;  // 1/Kv of both loops
  // Sizes of the errors (each axis of an error independently when both):
  double backlash_min_um = 3, backlash_max_um = 15;
  double spike_min_um = 4, spike_max_um = 16, spike_tau_min_ms = 5, spike_tau_max_ms = 25;
  double cyclic_min_um = 1.5, cyclic_max_um = 6, pitch_min_mm = 4, pitch_max_mm = 20;
  double scale_amp_min_um = 2, scale_amp_max_um = 8;  // radial amplitude R·ppm/2
};

// One machine: how to simulate it and what it has.
struct Machine {
  SimOptions sim;
  EffectValues effects;
  ClassSet truth{};
  std::string extra_effects;  // effects outside the five classes (e.g. straightness_x)
  std::string describe() const;  // "R=50 F=1000 noise=0.2 backlash_x=8 ..."
};

// Draws a machine with exactly the errors in `present`. With `correlated`
// the errors share one severity (so none of them hides another: composite
// machines); otherwise each size is uniform in its range.
Machine random_machine(std::mt19937& rng, const ClassSet& present, bool correlated,
                       const MachineRanges& ranges = MachineRanges{});

// A random non-empty set of errors for a composite machine: 1 to 4 errors.
ClassSet random_composite(std::mt19937& rng);

// Simulates the machine and computes both runs' features (sample path).
bool machine_features(const Machine& m, RunFeatures& out, std::string& error);
// Same, keeping the trajectory and circle test (for images and the physical model).
bool simulate_machine(const Machine& m, Trajectory& traj, CircleTest& test, std::string& error);

}  // namespace circdiag::recognition
