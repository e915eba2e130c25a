#include "simulator.h"

#include <array>
#include <cmath>
#include <cstdio>
#include <random>
#include <vector>

#include "file_safety.h"

namespace circdiag {

namespace {

constexpr double kPi = 3.14159265358979323846;

// One move of the command: a straight line or an arc about the test centre,
// with a trapezoidal speed profile along its length.
struct Move {
  bool arc = false;
  double x0 = 0, y0 = 0, x1 = 0, y1 = 0;  // line
  double a0 = 0, a1 = 0;                  // arc angles (rad)
  double speed = 0;                       // mm/s
  double dwell_after_s = 0;
};

// Distance along a trapezoidal profile at time t (length L, speed v, accel a).
double trapezoid(double t, double L, double v, double a, double& duration) {
  double t_ramp = v / a, d_ramp = 0.5 * v * t_ramp;
  if (2 * d_ramp > L) {  // triangle
    t_ramp = std::sqrt(L / a);
    v = a * t_ramp;
    d_ramp = L / 2;
  }
  double t_flat = (L - 2 * d_ramp) / v;
  duration = 2 * t_ramp + t_flat;
  if (t <= 0) return 0;
  if (t < t_ramp) return 0.5 * a * t * t;
  if (t < t_ramp + t_flat) return d_ramp + v * (t - t_ramp);
  if (t < duration) {
    double td = duration - t;
    return L - 0.5 * a * td * td;
  }
  return L;
}

// One axis from motor command to load: servo lag, friction spike, vibration,
// deadband. Cross-axis mechanics are applied by the caller.
struct AxisModel {
  double lag_s = 0.02;
  double spike_um = 0, spike_tau_s = 0.01;
  double vib_um = 0, vib_hz = 0, vib_phase = 0;
  double backlash_mm = 0;
  // state
  double motor = 0, motor_prev = 0;
  int motor_dir = 0;          // sign of the motor's last motion
  double spike_state_um = 0;  // decaying friction error
  double drive = 0;           // load side of the deadband

  void reset(double pos) {
    motor = motor_prev = drive = pos;
    motor_dir = 0;
    spike_state_um = 0;
  }
  // Advances one servo period; returns the motor position (as its encoder reads it).
  double step(double cmd, double dt, double t) {
    double alpha = lag_s > 0 ? 1 - std::exp(-dt / lag_s) : 1.0;
    motor += (cmd - motor) * alpha;
    double v = motor - motor_prev;
    motor_prev = motor;
    int d = v > 1e-9 ? 1 : (v < -1e-9 ? -1 : 0);
    if (d != 0 && motor_dir != 0 && d != motor_dir) spike_state_um = spike_um;  // reversal
    if (d != 0) motor_dir = d;
    spike_state_um *= spike_tau_s > 0 ? std::exp(-dt / spike_tau_s) : 0.0;
    double motor_actual = motor - motor_dir * spike_state_um * 1e-3 +
                          vib_um * 1e-3 * std::sin(2 * kPi * vib_hz * t + vib_phase);
    // Deadband: the load moves only once the motor has taken up the gap.
    double half = backlash_mm / 2;
    if (motor_actual - drive > half) drive = motor_actual - half;
    if (motor_actual - drive < -half) drive = motor_actual + half;
    return motor_actual;
  }
};

// The phase of an axis's screw error: fixed per machine axis, so that the errors of two axes differ.
double cyclic_phase(char axis) { return axis == 'x' ? 0.7 : (axis == 'y' ? 1.3 : 1.9); }

}  // namespace

double lag_radius_loss_um(double radius_mm, double feed_mm_min, double lag_ms) {
  double omega = feed_mm_min / 60.0 / radius_mm, wt = omega * lag_ms * 1e-3;
  return radius_mm * 1000.0 * (1.0 / std::sqrt(1 + wt * wt) - 1.0);
}

bool simulate(const SimOptions& o, const EffectValues& inject, Trajectory& out, std::string& error) {
  out.clear();
  if (!(o.radius_mm > 0) || !(o.feed_mm_min > 0) || !(o.servo_hz > 0) || !(o.accel_mm_s2 > 0) ||
      !(o.noise_um >= 0) || !std::isfinite(o.radius_mm + o.feed_mm_min + o.center_x_mm + o.center_y_mm)) {
    error = "simulate: radius, feed, servo rate and acceleration must be positive, noise not negative";
    return false;
  }
  if (!(o.arc_length_deg >= 0 && o.arc_length_deg <= 360) || !(std::fabs(o.arc_start_deg) <= 360)) {
    error = "simulate: the arc's length must be 0 to 360 deg and its start -360 to 360 deg";
    return false;
  }
  std::array<char, 2> axes;
  if (!plane_axes(o.plane, axes)) {
    error = "simulate: the plane is XY, ZX or YZ";
    return false;
  }
  for (const auto& kv : inject) {
    const Effect* e = find_effect(kv.first);
    if (!e) {
      error = "simulate: unknown effect '" + kv.first + "'";
      return false;
    }
    if (!effect_in_plane(*e, axes)) {
      error = "simulate: " + not_in_plane_message(kv.first, axes);
      return false;
    }
  }
  // Axis effects by the letter of the plane's first (x_ below) and second (y_) axis.
  const std::string first(1, axes[0]), second(1, axes[1]);
  auto val = [&](const std::string& e, const char* p) {
    return inject.count(e) ? effect_value(inject, e, p) : 0.0;
  };
  auto val_or_default = [&](const std::string& e, const char* p) { return effect_value(inject, e, p); };

  const double R = o.radius_mm, cx = o.center_x_mm, cy = o.center_y_mm;
  const double v = o.feed_mm_min / 60.0, dt = 1.0 / o.servo_hz;
  const double lag_s = o.base_lag_ms * 1e-3;

  AxisModel ax, ay;
  double mismatch_s = val("servo_mismatch", "ms") * 1e-3;
  ax.lag_s = std::max(0.0, lag_s + mismatch_s / 2);
  ay.lag_s = std::max(0.0, lag_s - mismatch_s / 2);
  ax.backlash_mm = std::fabs(val("backlash_" + first, "um")) * 1e-3;
  ay.backlash_mm = std::fabs(val("backlash_" + second, "um")) * 1e-3;
  ax.spike_um = val("reversal_spike_" + first, "um");
  ax.spike_tau_s = val_or_default("reversal_spike_" + first, "ms") * 1e-3;
  ay.spike_um = val("reversal_spike_" + second, "um");
  ay.spike_tau_s = val_or_default("reversal_spike_" + second, "ms") * 1e-3;
  ax.vib_um = ay.vib_um = val("vibration", "um");
  ax.vib_hz = ay.vib_hz = val_or_default("vibration", "hz");
  ax.vib_phase = 0.4;
  ay.vib_phase = 1.9;
  const double scale_x = 0.5e-6 * val("scale_mismatch", "ppm"), scale_y = -scale_x;
  const double square_rad = 1e-6 * val("squareness", "urad");
  const double radius_gain = 1e-3 * val("radius", "dr") / R;
  const double center_x = 1e-3 * val("center", "x"), center_y = 1e-3 * val("center", "y");
  const double cyc_x = 1e-3 * val("cyclic_" + first, "um"), pitch_x = val_or_default("cyclic_" + first, "pitch_mm");
  const double cyc_y = 1e-3 * val("cyclic_" + second, "um"), pitch_y = val_or_default("cyclic_" + second, "pitch_mm");
  const double straight_x = 1e-3 * val("straightness_" + first, "um");
  const double straight_y = 1e-3 * val("straightness_" + second, "um");
  const double play_x = 1e-3 * val("lateral_play_" + first, "um"), play_y = 1e-3 * val("lateral_play_" + second, "um");
  const double drift_x = 1e-3 * val("drift", "x") / 60.0, drift_y = 1e-3 * val("drift", "y") / 60.0;
  if (!(pitch_x > 0) || !(pitch_y > 0) || !(ax.spike_tau_s > 0) || !(ay.spike_tau_s > 0)) {
    error = "simulate: pitch and spike time constant must be positive";
    return false;
  }

  // The path: overtravel past the 360° so that the ramps and the settling of
  // the position loop lie outside one full revolution at constant feed.
  double ramp_mm = v * v / (2 * o.accel_mm_s2);
  double margin_rad = (ramp_mm + 10 * lag_s * v) / R + 5 * kPi / 180;
  // The arc's ends: a full circle with the margin at both ends, or the given arc.
  double a_start = -margin_rad, a_end = 2 * kPi + margin_rad;
  if (o.arc_length_deg != 0) {
    a_start = o.arc_start_deg * kPi / 180;
    a_end = a_start + o.arc_length_deg * kPi / 180;
  }
  std::vector<Move> moves;
  double sx = cx + R * std::cos(a_start), sy = cy + R * std::sin(a_start);
  double rapid = std::max(v, 50.0);
  moves.push_back({false, cx, cy, sx, sy, 0, 0, rapid, o.dwell_s});
  moves.push_back({true, 0, 0, 0, 0, a_start, a_end, v, o.dwell_s});
  moves.push_back({true, 0, 0, 0, 0, a_end, a_start, v, o.dwell_s});
  moves.push_back({false, sx, sy, cx, cy, 0, 0, rapid, o.dwell_s});

  // Bounded before any sample is made: the number of samples the moves and
  // dwells take at the servo rate.
  {
    double total_s = 0;
    for (const Move& m : moves) {
      double L = m.arc ? std::fabs(m.a1 - m.a0) * R : std::hypot(m.x1 - m.x0, m.y1 - m.y0),
             duration = 0;
      trapezoid(0, L, m.speed, o.accel_mm_s2, duration);
      total_s += duration + m.dwell_after_s + 2 * dt;
    }
    const double samples = total_s * o.servo_hz;
    const std::uint64_t limit = max_samples();
    if (!std::isfinite(samples) || samples > static_cast<double>(limit)) {
      char buf[160];
      std::snprintf(buf, sizeof buf,
                    "simulate: this test (R %g mm, F %g mm/min, %g Hz) would take %.3g s, %.3g "
                    "samples, more than",
                    R, o.feed_mm_min, o.servo_hz, total_s, samples);
      error = buf + (" " + limit_text(limit, "CIRCDIAG_MAX_SAMPLES", "samples"));
      return false;
    }
    out.reserve(static_cast<std::size_t>(samples) + 16);
  }
  std::mt19937 rng(o.seed);
  std::normal_distribution<double> noise(0.0, o.noise_um * 1e-3);
  ax.reset(cx);
  ay.reset(cy);
  int lateral_dir_x = 0, lateral_dir_y = 0;  // reversal state of the other axis
  double t = 0;
  std::size_t k = 0;
  auto emit = [&](double xc, double yc) {
    double mx = ax.step(xc, dt, t), my = ay.step(yc, dt, t);
    (void)mx;
    (void)my;
    if (ay.motor_dir != 0) lateral_dir_x = ay.motor_dir;
    if (ax.motor_dir != 0) lateral_dir_y = ax.motor_dir;
    double xd = ax.drive, yd = ay.drive;  // load side of the deadbands
    double xl = xd + scale_x * xd + square_rad * yd + cyc_x * std::sin(2 * kPi * xd / pitch_x + cyclic_phase(axes[0])) +
                straight_y * std::pow((yd - cy) / R, 2) - 0.5 * play_x * lateral_dir_x +
                radius_gain * (xd - cx) + center_x + drift_x * t;
    double yl = yd + scale_y * yd + cyc_y * std::sin(2 * kPi * yd / pitch_y + cyclic_phase(axes[1])) +
                straight_x * std::pow((xd - cx) / R, 2) - 0.5 * play_y * lateral_dir_y +
                radius_gain * (yd - cy) + center_y + drift_y * t;
    if (o.extra) {
      double ex = 0, ey = 0;
      o.extra(t, xl, yl, ex, ey);
      xl += ex * 1e-3;
      yl += ey * 1e-3;
    }
    out.push_back(t, xc, yc, xl + noise(rng), yl + noise(rng));
    ++k;
    t = static_cast<double>(k) * dt;
  };

  double xc = cx, yc = cy;
  for (const Move& m : moves) {
    double L = m.arc ? std::fabs(m.a1 - m.a0) * R : std::hypot(m.x1 - m.x0, m.y1 - m.y0);
    double duration = 0;
    trapezoid(0, L, m.speed, o.accel_mm_s2, duration);
    double t0 = t;
    while (t - t0 < duration) {
      double s = trapezoid(t - t0, L, m.speed, o.accel_mm_s2, duration);
      if (m.arc) {
        double a = m.a0 + (m.a1 > m.a0 ? 1 : -1) * s / R;
        xc = cx + R * std::cos(a);
        yc = cy + R * std::sin(a);
      } else {
        xc = m.x0 + (m.x1 - m.x0) * s / L;
        yc = m.y0 + (m.y1 - m.y0) * s / L;
      }
      emit(xc, yc);
    }
    double t_end = t + m.dwell_after_s;
    while (t < t_end) emit(xc, yc);
  }
  out.plane = o.plane;
  out.axes = axes;
  return true;
}

}  // namespace circdiag
