// A series of circle tests of one machine (several feeds, radii, planes)
// fitted jointly: one least-squares problem with every test's design
// columns (Effect::design) stacked, the parameters shared where physics
// shares them and per test where it does not; the uncertainties as
// algo/uncertainty does them, per test; and the tests whose own values of
// a shared parameter disagree (docs/series.md).
#pragma once
#include <string>
#include <vector>

#include "analysis.h"
#include "trajectory.h"

namespace circdiag {

// How a joint parameter is shared (docs/series.md, "The joint model").
enum class Sharing {
  axis,      // an axis's effect: one value over every test that moves the axis (backlash_x)
  plane,     // an effect of the plane: one value per plane (squareness_xy)
  axis_lag,  // servo_mismatch: one lag per axis; per plane the difference of its two axes' lags
  per_test,  // the set-up of one test: centre, radius, drift, a vibration's phase
};

struct SeriesOptions {
  AnalysisOptions analysis;  // each test's own analysis (--effects is the series' model)
  // Two tests' own values of a shared parameter that differ by more than
  // this many combined standard uncertainties are an inconsistency.
  double inconsistency_sigma = 4;
};

struct SeriesTest {
  std::string file;   // as given
  std::string label;  // "XY R50 F1000" (with the file name when two tests share it)
  Trajectory traj;
  AnalysisResult own;  // the test alone: its single-test result
  // In the joint fit: its residual, its per-test effects (centre, radius,
  // drift, ...) with their uncertainties, and its residual's scale (the
  // weight of its rows is 1/noise_um).
  double residual_rms_um = 0;
  double noise_um = 0;
  std::vector<FittedEffect> per_test;
};

struct JointEffect {
  FittedEffect fitted;      // name joined (squareness_xy), params, params_u, contribution_um
  std::string effect;       // the library's effect (squareness)
  Sharing sharing = Sharing::axis;
  std::vector<int> tests;   // which tests saw it (had it in their model)
};

struct InconsistentValue {
  int test = 0;  // index into SeriesResult::tests
  double value = 0, u = 0;
};
struct Inconsistency {
  std::string effect;  // the joined name
  std::string param;   // its first parameter
  double joint = 0, joint_u = 0;
  std::vector<InconsistentValue> values;
  std::string note;  // what it suggests
};

// The per-test radius errors split into what scales with the radius (a
// length calibration error, ppm) and what scales with R ω² (the servo lag
// shrinks the circle by R (ωτ)²/2): separable when the tests' angular
// rates ω = F / R differ.
struct RadiusSplit {
  bool separable = false;
  double length_ppm = 0, length_ppm_u = 0;
  double lag_ms = 0, lag_ms_u = 0;  // the lag whose shrinking explains the rest
  double measured_lag_ms = 0;       // mean of the tests' measured following lag
  std::string note;
};

// The servo mismatch's ellipse along the axes beyond its own columns'
// first-order k (docs/series.md): -v²/(2R) X cos 2θ, X in ms² (τ̄Δτ).
struct LearnedEllipse {
  std::string plane;
  Eigen::Index column = 0;
  double ms2 = 0, ms2_u = 0;
};

struct SeriesResult {
  std::vector<SeriesTest> tests;
  std::vector<JointEffect> effects;  // in the library's report order, then by plane
  std::vector<Inconsistency> inconsistencies;
  RadiusSplit radius_split;
  std::vector<LearnedEllipse> learned;  // where the tests' angular rates differ
  double residual_rms_um = 0;
  std::size_t rows = 0, columns = 0;
  // The machine and time of the series when known (circle_diag's MACHINE_NAME
  // and clock): `series.machine`, `series.time` in the JSON (docs/fleet.md).
  std::string machine, time_utc;
};

// The joined name of an effect of the test `t` in a report over several
// tests: axis effects keep theirs (backlash_z), plane effects get the
// plane (squareness_zx), servo_mismatch too (a difference of two axes' lags).
std::string joined_effect_name(const std::string& effect, const CircleTest& t);
Sharing effect_sharing(const std::string& effect);

// Analyses each file alone, then jointly. Returns false with one line on
// bad input: fewer than 2 files, a file that is no circle test, tests of
// different machines, sources or units (a lathe's X in diameters), a
// model the tests cannot tell apart.
bool analyze_series(const std::vector<std::string>& files, const SeriesOptions& options,
                    SeriesResult& out, std::string& error);
// The same on trajectories already loaded (labels name them).
bool analyze_series(std::vector<Trajectory> trajs, const std::vector<std::string>& labels,
                    const SeriesOptions& options, SeriesResult& out, std::string& error);

// The JSON of docs/series.md: `series`, `model.effects` (the single-test
// shape, joined names, with `tests`), `radius_split`, `tests` (each test's
// own result), `joint_tests`, `inconsistencies`.
std::string series_json(const SeriesResult& r);
std::string series_text(const SeriesResult& r);

// Every joined name an effect of the library can have in a series: an axis
// effect its own (backlash_z), a plane effect one per plane (squareness_xy,
// squareness_zx, squareness_yz), a per-test effect none. The names of
// circle_diag's series pins (docs/hal-reference.md).
std::vector<std::string> series_joined_names(const std::string& effect);
// The library effect behind a name of a result: the name itself for a
// library effect (backlash_z), the effect a joined name was made from
// (squareness_zx -> squareness, servo_mismatch_xy -> servo_mismatch);
// null for neither. The fleet history's trends take both (docs/fleet.md).
const Effect* library_effect_of(const std::string& name);
// circle_diag's series pins of one parameter, after the instance's prefix:
// series.<joined>-<param> as param_pin_name() (series.squareness-xy-urad);
// each has a standard uncertainty beside it, the same name + "-u".
std::vector<std::string> series_pin_names(const std::string& effect, const ParamSpec& param);

// The series' verdict against one machine's tolerances: every test's own
// verdict (its reasons prefixed with its label), and each joint value whose
// library effect has an EFFECT_MAX limit (squareness=30 limits
// squareness_xy, _zx and _yz). Inconsistencies are findings, not reasons.
Verdict series_verdict(const SeriesResult& r, const Tolerances& tolerances);

// A joint value by joined name (first parameter), for tests.
const JointEffect* find_joint(const SeriesResult& r, const std::string& joined_name);

}  // namespace circdiag
