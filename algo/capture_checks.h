// Validate before work (as ruckig's validate_input()): checks of a capture
// and of the test found in it against what the configuration expects, run
// before analyze() by circle_diag (and by anything else that analyses a
// capture from a configured machine). Each gives a fault of algo/faults.h
// and one line saying what to fix; Fault::none when the input is fine.
#pragma once
#include <string>

#include "circle_test.h"
#include "faults.h"
#include "trajectory.h"

namespace circdiag {

// How the capture is wired and which test it should hold ([CIRCDIAG] of the
// INI; docs/hal-reference.md). The names are only used in the messages.
struct CaptureExpectations {
  std::string x_joint = "?", y_joint = "?", x_meas_signal = "?", y_meas_signal = "?";
  std::string z_joint = "?", z_meas_signal = "?";  // [CIRCDIAG]Z_JOINT, Z_MEAS_SIGNAL (a ZX or YZ test)
  double test_radius_mm = 0, test_feed_mm_min = 0;  // 0: not checked
  // A source whose feedback never leaves the command by more than this is
  // the command itself (stepgen position-fb): "cannot judge" (mm).
  double echo_tolerance_mm = 0.0002;
  // false: a capture file from elsewhere (circdiag analyze): the messages
  // name its columns (x_cmd, x_fb, ...) instead of the [CIRCDIAG] keys.
  bool from_ini = true;
};

struct CheckOutcome {
  Fault fault = Fault::none;
  std::string message;
  explicit operator bool() const { return fault != Fault::none; }  // true: refused
};

// A HAL pin that is a step generator's position feedback: LinuxCNC's
// stepgen.N.position-fb, hostmot2's hm2_<board>.N.stepgen.NN.position-fb
// and the like: the count of the steps it was told to make.
bool is_step_generator_feedback(const std::string& pin);

// The capture itself: cannot-judge (the measured positions are the command)
// or wrong-wiring (a commanded axis does not move, X and Y are the same
// joint, a measured position does not follow its command).
CheckOutcome check_capture(const Trajectory& traj, const CaptureExpectations& expect);

// The test found in the capture (find_circle_test) against TEST_RADIUS_MM
// (0.5 %, at least 0.01 mm) and TEST_FEED_MM_MIN (2 %): test-mismatch.
CheckOutcome check_test(const CircleTest& test, const CaptureExpectations& expect);

}  // namespace circdiag
