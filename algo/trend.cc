#include "trend.h"

#include <algorithm>
#include <cmath>

namespace circdiag {

namespace {

constexpr double kDay_s = 86400.0;
constexpr double kHuber = 1.345;  // 95 % efficiency at Gaussian noise
constexpr double kMadToSigma = 1.482602218505602;

double median(std::vector<double> v) {
  if (v.empty()) return 0;
  const std::size_t m = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(m), v.end());
  double hi = v[m];
  if (v.size() % 2) return hi;
  return 0.5 * (hi + *std::max_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(m)));
}

// Weighted least squares of y = a + b x; false when singular.
bool line_fit(const std::vector<double>& x, const std::vector<double>& y, const std::vector<double>& w, double& a,
              double& b) {
  double sw = 0, sx = 0, sy = 0;
  for (std::size_t i = 0; i < x.size(); ++i) {
    sw += w[i];
    sx += w[i] * x[i];
    sy += w[i] * y[i];
  }
  if (!(sw > 0)) return false;
  const double mx = sx / sw, my = sy / sw;
  double sxx = 0, sxy = 0;
  for (std::size_t i = 0; i < x.size(); ++i) {
    sxx += w[i] * (x[i] - mx) * (x[i] - mx);
    sxy += w[i] * (x[i] - mx) * (y[i] - my);
  }
  if (!(sxx > 0)) return false;
  b = sxy / sxx;
  a = my - b * mx;
  return true;
}

}  // namespace

double student_t99(double dof) {
  static const double kTable[] = {63.657, 9.925, 5.841, 4.604, 4.032, 3.707, 3.499, 3.355, 3.250, 3.169};
  if (dof < 1) return kTable[0];
  if (dof <= 10) return kTable[static_cast<int>(dof) - 1];
  // Cornish-Fisher expansion about the normal quantile (error < 1e-3 for dof > 10).
  const double z = 2.5758293035489, n = dof;
  const double z3 = z * z * z, z5 = z3 * z * z, z7 = z5 * z * z;
  return z + (z3 + z) / (4 * n) + (5 * z5 + 16 * z3 + 3 * z) / (96 * n * n) +
         (3 * z7 + 19 * z5 + 17 * z3 - 15 * z) / (384 * n * n * n);
}

void predict_crossing(Trend& tr, double limit, double last_time_s) {
  tr.has_crossing = false;
  tr.crossing_s = tr.crossing_u_days = 0;
  if (!tr.fitted || !(limit > 0) || !tr.significant) return;
  const double a = tr.level, b = tr.slope_per_day, x_last = (last_time_s - tr.t0_s) / kDay_s;
  const double v_last = a + b * x_last;
  const double sign = v_last >= 0 ? 1.0 : -1.0;
  if (b * sign <= 0) return;  // |value| moves away from the limit
  const double xc = (sign * limit - a) / b;
  const double var = (tr.level_u * tr.level_u + xc * xc * tr.slope_u * tr.slope_u + 2 * xc * tr.cov_level_slope) / (b * b);
  tr.has_crossing = true;
  tr.crossing_s = tr.t0_s + xc * kDay_s;
  tr.crossing_u_days = std::sqrt(std::max(var, 0.0));
}

Trend fit_trend(const std::vector<TrendPoint>& points, double limit) {
  Trend tr;
  const std::size_t n = points.size();
  tr.points = n;
  if (n < 3) return tr;
  double t_sum = 0;
  for (const TrendPoint& p : points) t_sum += p.time_s;
  tr.t0_s = t_sum / static_cast<double>(n);
  std::vector<double> x(n), y(n), w(n, 1.0), r(n), absr(n);
  for (std::size_t i = 0; i < n; ++i) {
    x[i] = (points[i].time_s - tr.t0_s) / kDay_s;
    y[i] = points[i].value;
  }
  double a = 0, b = 0;
  if (!line_fit(x, y, w, a, b)) return tr;  // all at one time
  double y_scale = 0;
  for (double v : y) y_scale = std::max(y_scale, std::fabs(v));
  const double s_floor = 1e-12 * (1 + y_scale);
  // Huber's M-estimate, the scale fixed from the previous pass's MAD.
  double s = s_floor;
  for (int iter = 0; iter < 50; ++iter) {
    for (std::size_t i = 0; i < n; ++i) {
      r[i] = y[i] - (a + b * x[i]);
      absr[i] = std::fabs(r[i]);
    }
    s = std::max(kMadToSigma * median(absr), s_floor);
    for (std::size_t i = 0; i < n; ++i) {
      const double u = std::fabs(r[i]) / s;
      w[i] = u <= kHuber ? 1.0 : kHuber / u;
    }
    double a2 = a, b2 = b;
    if (!line_fit(x, y, w, a2, b2)) break;
    // Converged to far below any measurement's resolution (values in µm, µrad, ...).
    const bool done = std::fabs(a2 - a) <= 1e-9 * (1 + std::fabs(a)) && std::fabs(b2 - b) <= 1e-9 * (1 + std::fabs(b));
    a = a2;
    b = b2;
    if (done) break;
  }
  // Huber's covariance (Huber 1981, 7.6; statsmodels RLM "H1"):
  // K^2 * [sum psi^2 / (n-p)] / mean(psi')^2 * s^2 * (X'X)^-1.
  double psi2 = 0, dpsi = 0, sx = 0, sxx = 0;
  tr.residual.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    tr.residual[i] = y[i] - (a + b * x[i]);
    const double u = tr.residual[i] / s;
    const double psi = std::clamp(u, -kHuber, kHuber);
    psi2 += psi * psi;
    dpsi += std::fabs(u) <= kHuber ? 1.0 : 0.0;
    if (std::fabs(u) > 2 * kHuber) ++tr.outliers;
    sx += x[i];
    sxx += x[i] * x[i];
  }
  const double nd = static_cast<double>(n), p = 2;
  const double m = dpsi / nd;
  const double var_dpsi = m * (1 - m);  // psi' is 0 or 1
  double factor = 0;
  if (m > 0) {
    const double k = 1 + p / nd * var_dpsi / (m * m);
    factor = k * k * (psi2 / (nd - p)) / (m * m) * s * s;
  } else {
    factor = s * s;
  }
  // (X'X)^-1 for the columns [1, x].
  const double det = nd * sxx - sx * sx;
  tr.fitted = true;
  tr.level = a;
  tr.slope_per_day = b;
  tr.level_u = std::sqrt(factor * sxx / det);
  tr.slope_u = std::sqrt(factor * nd / det);
  tr.cov_level_slope = factor * -sx / det;
  tr.scatter = s == s_floor ? 0 : s;
  tr.t_value = tr.slope_u > 0 ? b / tr.slope_u : (b == 0 ? 0 : HUGE_VAL);
  tr.significant = std::fabs(tr.t_value) > student_t99(nd - p);
  double t_last_s = points[0].time_s;
  for (const TrendPoint& pt : points) t_last_s = std::max(t_last_s, pt.time_s);
  predict_crossing(tr, limit, t_last_s);
  return tr;
}

}  // namespace circdiag
