// Small helpers shared by the effect files: per-row access and reversal
// state of the estimated motor position. Internal to algo/effects/.
#pragma once
#include <cmath>
#include <vector>

#include "../effect.h"

namespace circdiag::effects {

constexpr double kPi = 3.14159265358979323846;

// The radial projection of a displacement along axis 0 (X) or 1 (Y), per row.
inline double radial_of_axis(const CircleTest& test, int axis, Eigen::Index row) {
  return axis == 0 ? test.cos_theta[row] : test.sin_theta[row];
}

inline double motor_pos(const CircleTest& test, int axis, std::size_t k) {
  return axis == 0 ? test.x_motor_mm[k] : test.y_motor_mm[k];
}

inline char axis_letter(int axis) { return axis == 0 ? 'x' : 'y'; }

// Log-spaced grid from lo to hi, `per_decade` points per decade.
inline std::vector<double> log_grid(double lo, double hi, int per_decade) {
  std::vector<double> g;
  double step = std::pow(10.0, 1.0 / per_decade);
  for (double v = lo; v <= hi * 1.0000001; v *= step) g.push_back(v);
  return g;
}

}  // namespace circdiag::effects
