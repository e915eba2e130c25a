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
// The recognition classes, in the order of RecognitionResult::rbf.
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
};

struct Outcome {
  Fault fault = Fault::no_result;
  std::string message;
  bool have_result = false;
  PinValues pins;  // result part (circularity, effects, ...)
  std::string stem;
};

class TestPipeline {
 public:
  TestPipeline(const Config& c, ResultsStore& store);

  // CSV, checks, analysis, JSON, plot, links (or .fault.json).
  Outcome run(const Trajectory& traj, unsigned seq, const CaptureFlags& flags);

  const std::vector<EffectSlot>& slots() const { return slots_; }

 private:
  Outcome& write_failed(Outcome& o, const std::string& err);
  Outcome checked(const Trajectory& traj, const CaptureFlags& flags);
  void fill_pins(const AnalysisResult& r, PinValues& p) const;

  const Config& cfg_;
  ResultsStore& store_;
  std::vector<EffectSlot> slots_;
};

}  // namespace circdiag
