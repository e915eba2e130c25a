// Finding the CCW and CW runs of a circle test in a trajectory, and the
// per-sample quantities every later stage uses (angle, direction, radial
// deviation, estimated motor position). No HAL, no GUI.
#pragma once
#include <string>
#include <vector>

#include "trajectory.h"

namespace circdiag {

enum class Direction : int { ccw = 1, cw = -1 };
const char* direction_name(Direction d);

// One run in one direction, a full revolution or the test's arc: samples
// [begin, end) of the trajectory.
struct Run {
  Direction direction = Direction::ccw;
  std::size_t begin = 0, end = 0;
  double start_angle_rad = 0;  // commanded angle at `begin`
  double span_deg = 0;         // angle covered (360 after trimming a full circle)
};

// The arc both runs cover, in the plane's (first, second) axes: from
// start_deg counter-clockwise over arc_deg (360 for a full circle).
struct TestArc {
  double start_deg = 0, arc_deg = 360;
  bool partial = false;  // under 360°
  std::string note;      // why the arc is shorter than the program's (ramps on it), or ""
};

// Why a trajectory is not a usable circle test.
enum class TestProblem { none, too_few_samples, no_circle, incomplete };

constexpr double kMinArcDeg = 180.0;  // the shortest arc analysed

// A circle test as found from the commanded path.
struct CircleTest {
  TestProblem problem = TestProblem::none;  // set when find_circle_test fails
  double center_x_mm = 0, center_y_mm = 0;  // nominal centre (from the command)
  double radius_mm = 0;                     // nominal radius (from the command)
  double feed_mm_min = 0;                   // constant feed of the runs
  double servo_period_s = 0;                // median sample spacing
  double lag_s = 0;  // mean following lag of the measured path behind the command
  double lag_x_s = 0, lag_y_s = 0;  // per axis (their difference is the servo mismatch)
  // Centre of the measured circle (geometric least squares over both runs)
  // minus the nominal centre; the radial deviation is taken about it.
  double measured_center_offset_x_um = 0, measured_center_offset_y_um = 0;
  std::vector<Run> runs;  // the first full CCW run and the first full CW run, in time order
  TestArc arc;            // what the runs cover
  std::string plane = "XY";            // DESIGN.md "Planes, arcs and traces"
  char axes[2] = {'x', 'y'};           // the plane's first and second axis
  TraceKind kind = TraceKind::commanded;  // measured or radial only: no command to time the servo against

  // Derived over the whole trajectory (same length as it):
  std::vector<double> vx_cmd_mm_s, vy_cmd_mm_s;    // commanded velocity
  std::vector<double> x_motor_mm, y_motor_mm;      // command through the measured lag
  std::vector<double> vx_motor_mm_s, vy_motor_mm_s;  // backward differences

  // The samples inside the runs, in run order (the rows of every fit):
  std::vector<std::size_t> index;    // into the trajectory
  std::vector<int> run_of;           // 0 .. runs.size()-1
  std::vector<int> dir;              // +1 CCW, -1 CW
  std::vector<double> theta_rad;     // commanded angle about the nominal centre
  std::vector<double> radial_dev_um; // |p_fb - measured centre| - nominal radius, in µm
  std::vector<double> cos_theta, sin_theta;
  std::vector<double> cos_theta_fb, sin_theta_fb;  // direction of the measured point from the centre

  std::size_t samples() const { return index.size(); }
};

// Finds the runs: samples on the commanded circle, at constant feed, turning
// one way; lead-in/out arcs, ramps, dwells and rapids are left out. A full
// CCW and a full CW run are each trimmed to exactly 360° (centred in the
// constant-feed part). Without full runs, a CCW and a CW run of at least
// kMinArcDeg over the same arc are cut to the arc they share, less the
// servo's settling after the ramp that starts each run (test.arc says
// which arc, with a note). Returns false with a one-line message on an arc
// under kMinArcDeg, a single run, runs over different arcs (an interrupted
// test), an axis that does not move, too few samples, or no circle at all.
bool find_circle_test(const Trajectory& traj, CircleTest& out, std::string& error);

}  // namespace circdiag
