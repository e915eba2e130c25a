#include "circle_test.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <cstdio>

namespace circdiag {

const char* direction_name(Direction d) { return d == Direction::ccw ? "ccw" : "cw"; }

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kFullRunDeg = 357.0;   // a run must cover at least this much at constant feed
constexpr double kFeedTolerance = 0.02; // constant feed: within 2 % of the run's median speed

double median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::size_t mid = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + static_cast<long>(mid), v.end());
  return v[mid];
}

// Distance for millimetre-sized values: std::hypot guards against overflow
// that cannot happen here, at several times the cost, and this runs
// ~10 times per sample.
inline double dist(double dx, double dy) { return std::sqrt(dx * dx + dy * dy); }

double wrap_pi(double a) {
  while (a > kPi) a -= 2 * kPi;
  while (a < -kPi) a += 2 * kPi;
  return a;
}

// Centre of the commanded circle: the median of circumcentres of point
// triples taken along the path at a fixed spacing. Straight moves (rapids)
// and short arcs (lead-in/out) are a minority and do not move the median.
bool command_circle(const Trajectory& tr, double& cx, double& cy, double& radius) {
  double xmin = *std::min_element(tr.x_cmd_mm.begin(), tr.x_cmd_mm.end());
  double xmax = *std::max_element(tr.x_cmd_mm.begin(), tr.x_cmd_mm.end());
  double ymin = *std::min_element(tr.y_cmd_mm.begin(), tr.y_cmd_mm.end());
  double ymax = *std::max_element(tr.y_cmd_mm.begin(), tr.y_cmd_mm.end());
  double extent = std::max(xmax - xmin, ymax - ymin);
  if (!(extent > 1e-6)) return false;
  double spacing = 0.02 * extent;
  std::vector<std::size_t> kept{0};
  for (std::size_t i = 1; i < tr.size(); ++i) {
    std::size_t k = kept.back();
    if (dist(tr.x_cmd_mm[i] - tr.x_cmd_mm[k], tr.y_cmd_mm[i] - tr.y_cmd_mm[k]) >= spacing)
      kept.push_back(i);
  }
  std::vector<double> ccx, ccy;
  for (std::size_t k = 0; k + 2 < kept.size(); ++k) {
    double ax = tr.x_cmd_mm[kept[k]], ay = tr.y_cmd_mm[kept[k]];
    double bx = tr.x_cmd_mm[kept[k + 1]], by = tr.y_cmd_mm[kept[k + 1]];
    double qx = tr.x_cmd_mm[kept[k + 2]], qy = tr.y_cmd_mm[kept[k + 2]];
    double d = 2 * (ax * (by - qy) + bx * (qy - ay) + qx * (ay - by));
    if (std::fabs(d) < 1e-3 * spacing * spacing) continue;  // collinear: a straight move
    double a2 = ax * ax + ay * ay, b2 = bx * bx + by * by, q2 = qx * qx + qy * qy;
    ccx.push_back((a2 * (by - qy) + b2 * (qy - ay) + q2 * (ay - by)) / d);
    ccy.push_back((a2 * (qx - bx) + b2 * (ax - qx) + q2 * (bx - ax)) / d);
  }
  if (ccx.size() < 8) return false;
  cx = median(ccx);
  cy = median(ccy);
  std::vector<double> r;
  for (std::size_t i : kept) r.push_back(dist(tr.x_cmd_mm[i] - cx, tr.y_cmd_mm[i] - cy));
  radius = median(r);
  return radius > 1e-3;
}

struct Segment {
  std::size_t begin, end;  // [begin, end)
  int dir;
  double span_deg;
};

}  // namespace

bool find_circle_test(const Trajectory& tr, CircleTest& out, std::string& error) {
  out = CircleTest{};
  const std::size_t n = tr.size();
  if (n < 100) {
    out.problem = TestProblem::too_few_samples;
    error = "too few samples for a circle test (" + std::to_string(n) + ", need at least 100)";
    return false;
  }
  std::vector<double> dts(n - 1);
  for (std::size_t i = 0; i + 1 < n; ++i) dts[i] = tr.t_s[i + 1] - tr.t_s[i];
  out.servo_period_s = median(dts);

  // Commanded velocity, central differences.
  out.vx_cmd_mm_s.assign(n, 0);
  out.vy_cmd_mm_s.assign(n, 0);
  for (std::size_t i = 0; i < n; ++i) {
    std::size_t a = i == 0 ? 0 : i - 1, b = i + 1 == n ? i : i + 1;
    double dt = tr.t_s[b] - tr.t_s[a];
    out.vx_cmd_mm_s[i] = (tr.x_cmd_mm[b] - tr.x_cmd_mm[a]) / dt;
    out.vy_cmd_mm_s[i] = (tr.y_cmd_mm[b] - tr.y_cmd_mm[a]) / dt;
  }

  double cx, cy, radius;
  if (!command_circle(tr, cx, cy, radius)) {
    out.problem = TestProblem::no_circle;
    error = "no circle found in the commanded path";
    return false;
  }
  out.center_x_mm = cx;
  out.center_y_mm = cy;
  out.radius_mm = radius;
  const double on_circle_tol_mm = std::max(0.002, 1e-4 * radius);

  // Segments of samples on the circle turning one way.
  std::vector<Segment> segments;
  std::vector<double> theta(n);
  for (std::size_t i = 0; i < n; ++i) theta[i] = std::atan2(tr.y_cmd_mm[i] - cy, tr.x_cmd_mm[i] - cx);
  auto on_circle = [&](std::size_t i) {
    return std::fabs(dist(tr.x_cmd_mm[i] - cx, tr.y_cmd_mm[i] - cy) - radius) < on_circle_tol_mm;
  };
  std::size_t i = 0;
  while (i + 1 < n) {
    double step = wrap_pi(theta[i + 1] - theta[i]);
    int d = step > 1e-12 ? 1 : (step < -1e-12 ? -1 : 0);
    if (!on_circle(i) || !on_circle(i + 1) || d == 0) {
      ++i;
      continue;
    }
    std::size_t j = i + 1;
    while (j + 1 < n && on_circle(j + 1)) {
      double s = wrap_pi(theta[j + 1] - theta[j]);
      if ((d > 0 && !(s > 1e-12)) || (d < 0 && !(s < -1e-12))) break;
      ++j;
    }
    // [i, j] on the circle, one way. Keep the constant-feed part.
    std::vector<double> speed;
    for (std::size_t k = i; k <= j; ++k)
      speed.push_back(dist(out.vx_cmd_mm_s[k], out.vy_cmd_mm_s[k]));
    double v_med = median(speed);
    std::size_t first = i, last = j;
    auto steady = [&](std::size_t k) {
      return std::fabs(speed[k - i] - v_med) <= kFeedTolerance * v_med;
    };
    while (first < last && !steady(first)) ++first;
    while (last > first && !steady(last)) --last;
    double span = 0;
    for (std::size_t k = first; k < last; ++k) span += std::fabs(wrap_pi(theta[k + 1] - theta[k]));
    segments.push_back({first, last + 1, d, span * 180 / kPi});
    i = j + 1;
  }

  const Segment* ccw = nullptr;
  const Segment* cw = nullptr;
  double best_partial_deg = 0;
  for (const Segment& s : segments) {
    if (s.span_deg >= kFullRunDeg) {
      if (s.dir > 0 && !ccw) ccw = &s;
      if (s.dir < 0 && !cw) cw = &s;
    } else {
      best_partial_deg = std::max(best_partial_deg, s.span_deg);
    }
  }
  char msg[200];
  if (!ccw && !cw) {
    std::snprintf(msg, sizeof msg,
                  "no complete revolution at constant feed (longest arc %.0f deg of the needed %.0f)",
                  best_partial_deg, kFullRunDeg);
    out.problem = TestProblem::incomplete;
    error = msg;
    return false;
  }
  if (!ccw || !cw) {
    std::snprintf(msg, sizeof msg,
                  "only a %s run found: a circle test needs one full CCW (G3) and one full CW (G2) "
                  "revolution%s",
                  ccw ? "CCW" : "CW", best_partial_deg > 1 ? " (the other is partial)" : "");
    out.problem = TestProblem::incomplete;
    error = msg;
    return false;
  }

  std::vector<const Segment*> chosen = {ccw, cw};
  std::sort(chosen.begin(), chosen.end(),
            [](const Segment* a, const Segment* b) { return a->begin < b->begin; });
  std::vector<double> speeds;
  for (const Segment* s : chosen) {
    // Trim to exactly 360°, centred in the constant-feed part.
    double excess = (s->span_deg - 360.0) * kPi / 180;
    std::size_t b = s->begin, e = s->end;
    if (excess > 0) {
      double cut = 0;
      while (b + 1 < e && cut + std::fabs(wrap_pi(theta[b + 1] - theta[b])) <= excess / 2) {
        cut += std::fabs(wrap_pi(theta[b + 1] - theta[b]));
        ++b;
      }
      double span = 0;
      std::size_t k = b;
      while (k + 1 < e && span + std::fabs(wrap_pi(theta[k + 1] - theta[k])) < 2 * kPi) {
        span += std::fabs(wrap_pi(theta[k + 1] - theta[k]));
        ++k;
      }
      e = k + 1;
    }
    Run run;
    run.direction = s->dir > 0 ? Direction::ccw : Direction::cw;
    run.begin = b;
    run.end = e;
    run.start_angle_rad = theta[b];
    run.span_deg = 0;
    for (std::size_t k = b; k + 1 < e; ++k) run.span_deg += std::fabs(wrap_pi(theta[k + 1] - theta[k]));
    run.span_deg *= 180 / kPi;
    out.runs.push_back(run);
    for (std::size_t k = b; k < e; ++k) speeds.push_back(dist(out.vx_cmd_mm_s[k], out.vy_cmd_mm_s[k]));
  }
  out.feed_mm_min = median(speeds) * 60;

  // Following lag of each axis: its error against its commanded velocity,
  // least squares over the runs (e = -lag * v).
  double exv = 0, vxx = 0, eyv = 0, vyy = 0;
  for (const Run& r : out.runs)
    for (std::size_t k = r.begin; k < r.end; ++k) {
      exv += (tr.x_fb_mm[k] - tr.x_cmd_mm[k]) * out.vx_cmd_mm_s[k];
      vxx += out.vx_cmd_mm_s[k] * out.vx_cmd_mm_s[k];
      eyv += (tr.y_fb_mm[k] - tr.y_cmd_mm[k]) * out.vy_cmd_mm_s[k];
      vyy += out.vy_cmd_mm_s[k] * out.vy_cmd_mm_s[k];
    }
  out.lag_x_s = vxx > 0 ? std::clamp(-exv / vxx, 0.0, 1.0) : 0.0;
  out.lag_y_s = vyy > 0 ? std::clamp(-eyv / vyy, 0.0, 1.0) : 0.0;
  out.lag_s = 0.5 * (out.lag_x_s + out.lag_y_s);

  // Estimated motor position: the command through each axis's lag.
  out.x_motor_mm.assign(n, 0);
  out.y_motor_mm.assign(n, 0);
  out.x_motor_mm[0] = tr.x_cmd_mm[0];
  out.y_motor_mm[0] = tr.y_cmd_mm[0];
  for (std::size_t k = 1; k < n; ++k) {
    double dt = tr.t_s[k] - tr.t_s[k - 1];
    // Gains chosen so that this discrete filter lags a ramp by exactly the lag.
    double ax = 1.0 / (1.0 + out.lag_x_s / dt), ay = 1.0 / (1.0 + out.lag_y_s / dt);
    out.x_motor_mm[k] = out.x_motor_mm[k - 1] + (tr.x_cmd_mm[k] - out.x_motor_mm[k - 1]) * ax;
    out.y_motor_mm[k] = out.y_motor_mm[k - 1] + (tr.y_cmd_mm[k] - out.y_motor_mm[k - 1]) * ay;
  }
  out.vx_motor_mm_s.assign(n, 0);
  out.vy_motor_mm_s.assign(n, 0);
  // Backward differences, as a motor encoder's count over the last period:
  // a reversal shows at the first sample that moved the other way.
  for (std::size_t k = 1; k < n; ++k) {
    double dt = tr.t_s[k] - tr.t_s[k - 1];
    out.vx_motor_mm_s[k] = (out.x_motor_mm[k] - out.x_motor_mm[k - 1]) / dt;
    out.vy_motor_mm_s[k] = (out.y_motor_mm[k] - out.y_motor_mm[k - 1]) / dt;
  }

  // The centre of the measured circle: geometric least squares (Gauss-Newton
  // on the distance to the centre, radius free), so that a set-up offset of
  // the measured circle does not leave second-order terms (a false ellipse,
  // offset²/4R) in the radial deviation. The offset is reported by `center`.
  double mx = cx, my = cy;
  for (int it = 0; it < 5; ++it) {
    // One pass: sums of a a^T and a d with a = (dx/d, dy/d, 1); the mean
    // radius enters the right-hand side afterwards (sum a (d - r) = sum a d - r sum a).
    double uxx = 0, uxy = 0, uyy = 0, ux = 0, uy = 0, count = 0, d_sum = 0, uxd = 0, uyd = 0;
    for (const Run& run : out.runs)
      for (std::size_t k = run.begin; k < run.end; ++k) {
        double dx = tr.x_fb_mm[k] - mx, dy = tr.y_fb_mm[k] - my, d = dist(dx, dy);
        if (!(d > 0)) continue;
        double ax = dx / d, ay = dy / d;
        uxx += ax * ax;
        uxy += ax * ay;
        uyy += ay * ay;
        ux += ax;
        uy += ay;
        count += 1;
        d_sum += d;
        uxd += ax * d;
        uyd += ay * d;
      }
    if (!(count > 0)) break;
    const double r_mean = d_sum / count;
    Eigen::Matrix3d g;
    g << uxx, uxy, ux, uxy, uyy, uy, ux, uy, count;
    Eigen::Vector3d rhs(uxd - r_mean * ux, uyd - r_mean * uy, d_sum - r_mean * count);
    Eigen::Vector3d step = g.ldlt().solve(rhs);
    if (!step.allFinite()) break;
    mx += step(0);
    my += step(1);
    if (dist(step(0), step(1)) < 1e-9) break;
  }
  out.measured_center_offset_x_um = (mx - cx) * 1000.0;
  out.measured_center_offset_y_um = (my - cy) * 1000.0;

  // Per-sample rows of the fit.
  std::size_t rows = 0;
  for (const Run& run : out.runs) rows += run.end - run.begin;
  for (auto* v : {&out.theta_rad, &out.cos_theta, &out.sin_theta, &out.cos_theta_fb, &out.sin_theta_fb, &out.radial_dev_um})
    v->reserve(rows);
  out.index.reserve(rows);
  out.run_of.reserve(rows);
  out.dir.reserve(rows);
  for (std::size_t r = 0; r < out.runs.size(); ++r) {
    const Run& run = out.runs[r];
    for (std::size_t k = run.begin; k < run.end; ++k) {
      out.index.push_back(k);
      out.run_of.push_back(static_cast<int>(r));
      out.dir.push_back(static_cast<int>(run.direction));
      out.theta_rad.push_back(theta[k]);
      out.cos_theta.push_back(std::cos(theta[k]));
      out.sin_theta.push_back(std::sin(theta[k]));
      double fx = tr.x_fb_mm[k] - mx, fy = tr.y_fb_mm[k] - my, fr = dist(fx, fy);
      out.cos_theta_fb.push_back(fr > 0 ? fx / fr : std::cos(theta[k]));
      out.sin_theta_fb.push_back(fr > 0 ? fy / fr : std::sin(theta[k]));
      out.radial_dev_um.push_back((fr - radius) * 1000.0);
    }
  }
  return true;
}

}  // namespace circdiag
