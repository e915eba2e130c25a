// The treatment of one captured test, without HAL (circle_diag's worker
// thread, and --replay): checks before work (algo/capture_checks.h), the
// analysis, and the files of the results store; the result's part of the
// pins. The names of the effect and recognition pins are made here.
#pragma once
#include <string>
#include <vector>

#include "analysis.h"
#include "diag_config.h"
#include "faults.h"
#include "hal_adapter.h"
#include "results_store.h"
#include "trajectory.h"

namespace circdiag {

// One float pin per effect parameter: circle-diag.<pin>.
struct EffectSlot {
  std::string effect, param, pin;
};
std::vector<EffectSlot> effect_slots();
// The series' joint values: circle-diag.series.<pin> and its standard
// uncertainty circle-diag.series.<pin>-u, one pair per joined name of each
// effect parameter (algo/series.h series_pin_names: squareness-xy-urad, ...).
struct SeriesSlot {
  std::string joined, param, pin;
};
std::vector<SeriesSlot> series_slots();
// Their pin names, value and u interleaved (PinValues::series's order).
std::vector<std::string> series_pin_list(const std::vector<SeriesSlot>& slots);
// The recognition classes of every plane, one pin each: XY's five
// (backlash, reversal_spike, cyclic_x, cyclic_y, scale_mismatch), then
// those another plane adds (cyclic_z). A test sets the five of its plane
// (recognition::class_names_in_plane: ZX cyclic_z and cyclic_x); a class its
// plane does not have is 0.
const std::vector<std::string>& recognition_classes();
// The pin names of the recognition classes: recognition-backlash, ...
std::vector<std::string> recognition_pins();

// What the collector knows of a capture besides its samples.
struct CaptureFlags {
  bool lost = false;      // samples lost (the stream was full)
  bool too_long = false;  // more than MAX_SAMPLES
  // The pin writing a measured-position signal when it is a step
  // generator's feedback (stepgen.N.position-fb): the steps it was told to
  // make, not the machine. "" otherwise.
  std::string step_generator_pin;
  std::string step_generator_key;  // X_MEAS_SIGNAL or Y_MEAS_SIGNAL
  // This test completes a series (SERIES_TESTS): the stems of the series'
  // earlier tests, whose captures are analysed with this one's jointly.
  // Empty: a test alone.
  std::vector<std::string> series_stems;
};

// What the series completed by a test gave (Outcome::series).
struct SeriesOutcome {
  bool ran = false;  // the test completed a series
  Fault fault = Fault::no_result;
  std::string message;
  bool have_result = false;  // series-<stamp>.json written
  std::string stem;          // series-<stamp>
  int tests = 0, inconsistencies = 0;
  double residual_rms_um = 0;
  std::vector<double> values;  // PinValues::series
};

struct Outcome {
  Fault fault = Fault::no_result;
  std::string message;
  bool have_result = false;
  PinValues pins;  // result part (circularity, effects, ...)
  std::string stem;
  SeriesOutcome series;
};

class TestPipeline {
 public:
  TestPipeline(const Config& c, ResultsStore& store);

  // CSV, checks, analysis, JSON, plot, links (or .fault.json).
  Outcome run(const Trajectory& traj, unsigned seq, const CaptureFlags& flags);

  const std::vector<EffectSlot>& slots() const { return slots_; }
  const std::vector<SeriesSlot>& series() const { return series_slots_; }

 private:
  Outcome& write_failed(Outcome& o, const std::string& err);
  Outcome checked(const Trajectory& traj, const CaptureFlags& flags);
  void fill_pins(const AnalysisResult& r, PinValues& p) const;
  // The series this test completes: its captures analysed jointly
  // (algo/series, as `circdiag series`), series-<stamp>.json and .png.
  SeriesOutcome run_series(const std::vector<std::string>& stems, unsigned seq);

  const Config& cfg_;
  ResultsStore& store_;
  std::vector<EffectSlot> slots_;
  std::vector<SeriesSlot> series_slots_;
};

}  // namespace circdiag
