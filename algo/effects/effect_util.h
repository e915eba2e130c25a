// Small helpers shared by the effect files: per-row access and reversal
// state of the estimated motor position. Internal to algo/effects/.
#pragma once
#include <algorithm>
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

// A fitted value from FitContext::fitted (0 when the fit has none yet).
// Allocates nothing (for a design()): give the names as strings kept by the effect.
inline double fitted_value(const FitContext& ctx, const std::string& effect, const char* param) {
  if (!ctx.fitted) return 0;
  const auto e = ctx.fitted->find(effect);
  if (e == ctx.fitted->end()) return 0;
  for (const auto& [name, value] : e->second)
    if (name == param) return std::isfinite(value) ? value : 0.0;
  return 0;
}

// One axis's drive train as the load sees it (the physics of
// algo/simulator.cc): after the motor reverses, friction holds it back
// against its new direction d by spike_um·exp(-age/τ); the load sits behind
// a deadband of gap_um on that spiked motor position m' = m - d·s. So the
// load's deviation from the motor is D = B(m') - d·s, B the deadband's lag
// (±gap/2 while m' drags the load, drive - m' while it crosses the gap).
// The walk splits D exactly into a spike part, spike_um times ∂D/∂spike_um
// (-d·exp(-age/τ) while the load follows; while it stands in the gap, the
// push the spike gave the drive before it stood: the load holds the
// spike's peak, it does not see it decay), and a deadband part, gap_um
// times `deadband_shape` (±1/2 following, the rest of D per µm of gap while
// it stands, which ends later than without the spike: the motor must also
// make up what friction holds back). With no spike the deadband part is
// the plain deadband on the motor; with no gap the spike part is the plain
// decay. D is split exactly whatever the sizes; the spike's part is its
// derivative for a spike that holds the motor back (spike_um > 0). Calls
// row_out(row, spike_shape, deadband_shape) for every row.
template <class RowOut>
void walk_drive_train(const CircleTest& t, int slot, const std::vector<double>& time_s, double gap_um,
                      double spike_um, double tau_ms, RowOut row_out) {
  const std::vector<double>& motor = motor_of_slot(t, slot);
  const std::vector<double>& velocity = motor_velocity_of_slot(t, slot);
  const std::size_t n = motor.size();
  const double gap_mm = std::fabs(gap_um) * 1e-3, half_mm = gap_mm / 2, spike_mm = spike_um * 1e-3;
  const double tau_s = std::max(tau_ms, 1e-3) * 1e-3;
  const bool deadband = gap_mm > 1e-7;
  // exp(-age/τ) advanced sample by sample: the factor of one servo period
  // once, an exact exp where the spacing differs (a dropped sample) or at a
  // reversal (the reversal lies within the period before the first sample
  // that moved back); below 1e-12 the spike is over.
  const double period_factor = std::exp(-t.servo_period_s / tau_s);
  int sign = 0;
  double t_reversal = 0, decay = 0;
  double drive = 0, drive_push = 0;  // load side of the gap; ∂drive/∂spike_um (mm per mm)
  bool following = !deadband;  // the load follows the motor (a deadband: not before the first push)
  double edge_shape = 0, last_spiked = 0;
  std::size_t k = 0;
  const Eigen::Index rows = static_cast<Eigen::Index>(t.index.size());
  for (Eigen::Index row = 0; row < rows; ++row) {
    const std::size_t sample = t.index[static_cast<std::size_t>(row)];
    for (; k <= sample && k < n; ++k) {
      const int s = velocity[k] > 1e-6 ? 1 : (velocity[k] < -1e-6 ? -1 : 0);
      bool reversed = false;
      if (s != 0) {
        reversed = sign != 0 && s != sign;
        sign = s;
      }
      const double now = time_s[k];
      if (reversed) {
        t_reversal = now;
        decay = std::exp(-t.servo_period_s / tau_s);
      } else if (decay > 0 && k > 0) {
        const double step = now - time_s[k - 1];
        decay = std::fabs(step - t.servo_period_s) < 1e-6 * t.servo_period_s
                    ? decay * period_factor
                    : std::exp(-(now - t_reversal + t.servo_period_s) / tau_s);
        if (decay < 1e-12) decay = 0;
      }
      const double spike_shape = -sign * decay;  // ∂m'/∂spike (mm per mm)
      const double spiked = motor[k] + spike_shape * spike_mm;
      // Reversing while it drags the load, the spike pushes the load on
      // (any spike above the motor's first step back, ~0.01 µm): its part
      // while the load then stands is that push, whatever size it has now
      // (so that its column does not vanish at a first guess of 0).
      if (reversed && following) drive_push = spike_shape;
      if (k == 0) {
        drive = last_spiked = spiked;
        drive_push = spike_shape;
      }
      if (!deadband) {
        drive = spiked;
        drive_push = spike_shape;
        following = true;
      } else if (spiked - drive > half_mm) {
        drive = spiked - half_mm;
        drive_push = spike_shape;
        following = true;
        edge_shape = -0.5;
      } else if (spiked - drive < -half_mm) {
        drive = spiked + half_mm;
        drive_push = spike_shape;
        following = true;
        edge_shape = 0.5;
      } else if (spiked != last_spiked) {
        following = false;
      }
      last_spiked = spiked;
    }
    const std::size_t at = std::min(sample, n - 1);
    const double spike_shape = -sign * decay;
    if (following) {
      row_out(row, spike_shape, deadband ? edge_shape : -0.5 * sign);
    } else {
      // D = drive - motor: the spike's part is its push on the drive.
      const double deviation_mm = drive - motor[at];
      row_out(row, drive_push, (deviation_mm - drive_push * spike_mm) / gap_mm);
    }
  }
}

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
