// Small helpers shared by the effect files: per-row access and reversal
// state of the estimated motor position. Internal to algo/effects/.
#pragma once
#include <cmath>
#include <string>
#include <vector>

#include "../effect.h"

namespace circdiag::effects {

constexpr double kPi = 3.14159265358979323846;

inline char axis_letter(int axis) { return static_cast<char>('x' + axis); }
// The axis index of an axis letter of all_effects.def: x 0, y 1, z 2.
inline int axis_index(char letter) { return letter - 'x'; }

// The slot of a machine axis (0 X, 1 Y, 2 Z) in the test's plane: 0 its
// first axis, 1 its second (CircleTest's x_* / y_* hold them), -1 when the
// plane has no such axis (the effect is then no candidate: effect_in_plane).
inline int slot_of(const CircleTest& test, int axis) {
  const char letter = axis_letter(axis);
  return test.axes[0] == letter ? 0 : (test.axes[1] == letter ? 1 : -1);
}

// The radial projection of a displacement along the plane's first (slot 0)
// or second (slot 1) axis, per row.
inline double radial_of_slot(const CircleTest& test, int slot, Eigen::Index row) {
  return slot == 0 ? test.cos_theta[row] : test.sin_theta[row];
}
inline const std::vector<double>& radial_of_slot(const CircleTest& test, int slot) {
  return slot == 0 ? test.cos_theta : test.sin_theta;
}
// The estimated motor position and velocity of a slot's axis, per trajectory sample.
inline const std::vector<double>& motor_of_slot(const CircleTest& test, int slot) {
  return slot == 0 ? test.x_motor_mm : test.y_motor_mm;
}
inline const std::vector<double>& motor_velocity_of_slot(const CircleTest& test, int slot) {
  return slot == 0 ? test.vx_motor_mm_s : test.vy_motor_mm_s;
}
// The nominal centre's coordinate along a slot's axis.
inline double centre_of_slot(const CircleTest& test, int slot) {
  return slot == 0 ? test.center_x_mm : test.center_y_mm;
}

// sin and cos of a phase that changes steadily from one row to the next (a
// screw's phase along the path, a vibration's in time): each row rotates
// the last (sin, cos) by the phase step, with an exact sincos every 32 rows
// (and for a step that is not finite or over 1000 rad), so the error never
// accumulates beyond ~1e-9. The step's sin and cos: for steps up to 0.25
// rad from their Taylor polynomials (error below 1e-11); for larger steps
// (a vibration of more than 0.04 periods per sample) from an exact sincos
// of the step kept while the step stays within 1e-6 rad of it, corrected to
// first order (error below 1e-12). Several times faster than a sincos per
// row.
class PhaseSeries {
 public:
  void next(double phase_rad, double& sin_out, double& cos_out) {
    const double step = phase_rad - last_phase_;
    const bool small_step = std::fabs(step) <= 0.25;
    if (rows_since_exact_ >= 32 || !(small_step || std::fabs(step) < 1e3)) {
      sin_ = std::sin(phase_rad);
      cos_ = std::cos(phase_rad);
      rows_since_exact_ = 0;
    } else {
      double sin_step, cos_step;
      if (small_step) {
        const double d2 = step * step;
        // Horner form with the reciprocals as constants (a division per term would cost more than sincos).
        constexpr double i6 = 1.0 / 6, i20 = 1.0 / 20, i42 = 1.0 / 42, i72 = 1.0 / 72;
        constexpr double i12 = 1.0 / 12, i30 = 1.0 / 30, i56 = 1.0 / 56, i90 = 1.0 / 90;
        sin_step = step * (1 - d2 * i6 * (1 - d2 * i20 * (1 - d2 * i42 * (1 - d2 * i72))));
        cos_step = 1 - d2 * 0.5 * (1 - d2 * i12 * (1 - d2 * i30 * (1 - d2 * i56 * (1 - d2 * i90))));
      } else {
        if (!(std::fabs(step - large_step_) <= 1e-6)) {
          large_step_ = step;
          sin_large_ = std::sin(step);
          cos_large_ = std::cos(step);
        }
        const double off = step - large_step_;
        sin_step = sin_large_ + off * cos_large_;
        cos_step = cos_large_ - off * sin_large_;
      }
      const double s = sin_ * cos_step + cos_ * sin_step;
      cos_ = cos_ * cos_step - sin_ * sin_step;
      sin_ = s;
      ++rows_since_exact_;
    }
    last_phase_ = phase_rad;
    sin_out = sin_;
    cos_out = cos_;
  }

 private:
  double last_phase_ = 0, sin_ = 0, cos_ = 1;
  double large_step_ = 0, sin_large_ = 0, cos_large_ = 1;  // the last step over 0.25 rad and its sin, cos
  int rows_since_exact_ = 32;
};

// The simulated machine's instance for an axis (hal/sim: aes-x, aes-y, aes-z).
inline std::string sim_instance(int axis) { return std::string("aes-") + axis_letter(axis) + "."; }
// The instance of a plane's first (slot 0) or second (slot 1) axis: where an
// effect of the plane acts in a test in that plane (aes-z. for ZX's first).
inline std::string sim_instance(const PlaneAxes& axes, int slot) {
  return std::string("aes-") + axes[slot == 0 ? 0 : 1] + ".";
}

// Log-spaced grid from lo to hi, `per_decade` points per decade.
inline std::vector<double> log_grid(double lo, double hi, int per_decade) {
  std::vector<double> g;
  double step = std::pow(10.0, 1.0 / per_decade);
  for (double v = lo; v <= hi * 1.0000001; v *= step) g.push_back(v);
  return g;
}

}  // namespace circdiag::effects
