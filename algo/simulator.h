// A time-domain physical model of a two-axis machine running a circle test:
// trapezoidal feed ramps, servo-rate sampling, a first-order position loop
// per axis, a real deadband for backlash, friction spikes after reversal and
// the mechanics between motor and load. Separate code from the fit: it
// knows the effect names (DESIGN.md) but none of their fit signatures.
#pragma once
#include <cstdint>
#include <functional>
#include <string>

#include "effect.h"
#include "trajectory.h"

namespace circdiag {

struct SimOptions {
  double radius_mm = 50;
  double feed_mm_min = 1000;
  double center_x_mm = 0, center_y_mm = 0;
  double servo_hz = 1000;
  double accel_mm_s2 = 500;      // trapezoidal ramps at start and end of each arc
  double base_lag_ms = 20;       // 1/Kv of both position loops (servo_mismatch splits it)
  double noise_um = 0.2;         // sensor noise, standard deviation per axis
  std::uint32_t seed = 1;
  double dwell_s = 0.25;         // between the moves
  // The test's arc (--arc START:LENGTH): CCW from arc_start_deg over
  // arc_length_deg, dwell, CW back, with the ramps on the arc and no lead
  // arcs. 0 (the default): a full circle with overtravel past 360°.
  double arc_start_deg = 0, arc_length_deg = 0;
  // The test's plane (--plane): XY, ZX or YZ. The simulated axes are its
  // first and second (center_x_mm / center_y_mm and the trajectory's x_* /
  // y_* are theirs, CCW is G3: the angle from the first towards the
  // second); an axis effect of another axis is refused.
  std::string plane = "XY";
  // Extra load error not in the library (tests use it for an unknown effect):
  // called each sample with time and load position, adds to dx_um, dy_um.
  std::function<void(double t_s, double x_mm, double y_mm, double& dx_um, double& dy_um)> extra;
};

// Simulates: rapid from the centre to the start, CCW circle with overtravel
// (or the CCW arc of arc_length_deg), dwell, CW back, rapid to the centre.
// Returns false with a message on bad options (non-positive radius or feed,
// an arc length outside 0..360, unknown effects).
bool simulate(const SimOptions& options, const EffectValues& inject, Trajectory& out,
              std::string& error);

// Radius change the first-order lag alone causes on this circle (µm, negative).
double lag_radius_loss_um(double radius_mm, double feed_mm_min, double lag_ms);

}  // namespace circdiag
