// The trend of one effect of one machine over time: a robust straight line
// (Huber's M-estimator by iteratively reweighted least squares, scale from
// the median absolute deviation) with its standard uncertainty, a test of
// its significance, and the predicted date the line crosses a tolerance,
// with that prediction's uncertainty. No database, no HAL.
#pragma once
#include <cstddef>
#include <vector>

namespace circdiag {

struct TrendPoint {
  double time_s = 0;   // Unix time (UTC seconds)
  double value = 0;    // the effect's parameter in its DESIGN.md unit
};

struct Trend {
  std::size_t points = 0;
  bool fitted = false;          // at least 3 points at 2 or more distinct times
  double t0_s = 0;              // the line is value(t) = level + slope_per_day * (t - t0_s) / 86400
  double level = 0, level_u = 0;
  double slope_per_day = 0, slope_u = 0;
  double cov_level_slope = 0;   // covariance of level and slope (per day)
  double scatter = 0;           // robust standard deviation of a point about the line
  bool significant = false;     // |slope| > t(99 %, n-2) * slope_u
  double t_value = 0;           // slope / slope_u
  std::size_t outliers = 0;     // points whose Huber weight is below 0.5
  // Predicted crossing of the limit (|value| = limit) by the line, only for
  // a significant slope that moves |value| towards the limit:
  bool has_crossing = false;
  double crossing_s = 0;        // Unix time; in the past when the line is beyond it already
  double crossing_u_days = 0;   // standard uncertainty (delta method on level and slope)
  std::vector<double> residual; // per point, value - line, in input order
};

// Two-sided critical value of Student's t at 99 % for `dof` degrees of freedom.
double student_t99(double dof);

// Sets the crossing of `limit` from a fitted line (level, slope, their
// covariance, significance) whose latest point is at `last_time_s`: what
// fit_trend does last, for a line fitted before (the history's summaries).
void predict_crossing(Trend& trend, double limit, double last_time_s);

// Fits the trend of `points` (any order). limit <= 0: no crossing.
Trend fit_trend(const std::vector<TrendPoint>& points, double limit);

}  // namespace circdiag
