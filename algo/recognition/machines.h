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
// The five classes named for a test in the plane with these axes (DESIGN.md
// "Planes, arcs and traces"): the features are taken in the plane's (first,
// second) coordinates, so the XY models apply to every plane by axis role.
// A class of one axis effect (cyclic_x: the first axis's, cyclic_y: the
// second's) takes the letter of the axis in that role (ZX: cyclic_z,
// cyclic_x; YZ: cyclic_y, cyclic_z); the others keep their names
// (scale_mismatch: first axis minus second). XY: class_names().
std::array<std::string, kClassCount> class_names_in_plane(const PlaneAxes& axes);
// The library effects of class k (Effect::recognition_class), in report
// order: backlash_x, backlash_y for "backlash"; cyclic_x for "cyclic_x".
const std::vector<std::string>& class_effects(int k);
// The library effects of an error outside the five classes
// (Effect::unknown_role), in report order: straightness_x for
// "straightness_x", lateral_play_x, lateral_play_y for "lateral_play";
// empty for another name.
std::vector<std::string> unknown_role_effects(const std::string& role);
using ClassSet = std::array<bool, kClassCount>;
std::string class_code(const ClassSet& set);  // "10100"
std::string class_list(const ClassSet& set);  // "backlash+cyclic_x"

// The ranges machines are drawn from (documented in docs/recognition.md).
// The defaults are the original ("paper") configuration; widened() gives
// the ranges real machines show (issue 19), which the shipped models are
// trained on.
struct MachineRanges {
  std::string name = "paper";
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
  // Scale mismatch: a radial amplitude R·ppm/2 in this range, unless
  // scale_ppm_max > 0: then ppm log-uniform in [scale_ppm_min, scale_ppm_max].
  double scale_amp_min_um = 2, scale_amp_max_um = 8;
  double scale_ppm_min = 0, scale_ppm_max = 0;
  // Smallest error size / noise σ: a machine whose error is smaller gets
  // less noise (an error below a few σ cannot be told from noise). 0: off.
  double min_signal_to_noise = 0;
  // A pitch shows at least this many trace bins per period (so the display
  // can draw it): pitch >= R · 2π / 2048 · this. 0: off.
  double min_bins_per_pitch = 0;
  // Background effects of the physical library, each present with
  // probability background_probability, its radial size uniform up to
  // background_fraction × the machine's smallest error: the catalogue's
  // effects with a background_param() (algo/effect.h: squareness, servo
  // mismatch, lateral play of X or Y): a real "clean" machine is not clean.
  double background_probability = 0, background_fraction = 0;

  static MachineRanges paper() { return MachineRanges{}; }
  static MachineRanges widened();
  std::string describe() const;
};
// "paper" or "widened"; false for another name.
bool ranges_by_name(const std::string& name, MachineRanges& out);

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

// The same machine tested in `plane` (XY, ZX, YZ): the effects of X on the
// plane's first axis, those of Y on its second (backlash_x -> backlash_z in
// ZX), the plane's effects and the set-up as they are. (Another plane name:
// the machine as it is, with that plane, which simulate() refuses.)
Machine machine_in_plane(const Machine& xy_machine, const std::string& plane);

// Simulates the machine and computes both runs' features (sample path).
bool machine_features(const Machine& m, RunFeatures& out, std::string& error);
// Same, keeping the trajectory and circle test (for images and the physical model).
bool simulate_machine(const Machine& m, Trajectory& traj, CircleTest& test, std::string& error);

}  // namespace circdiag::recognition
