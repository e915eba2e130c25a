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
  std::size_t begin, end;  // [begin, end): the constant-feed part
  int dir;
  double span_deg;        // of the constant-feed part
  double programmed_deg;  // of the whole move on the circle (with its ramps)
};

// Angle covered by samples [b, e) of a path turning one way.
double span_rad(const std::vector<double>& theta, std::size_t b, std::size_t e) {
  double span = 0;
  for (std::size_t k = b; k + 1 < e; ++k) span += std::fabs(wrap_pi(theta[k + 1] - theta[k]));
  return span;
}

// The run of samples [b, e), turning `dir` (+1 CCW, -1 CW).
Run run_over(int dir, const std::vector<double>& theta, std::size_t b, std::size_t e) {
  Run run;
  run.direction = dir > 0 ? Direction::ccw : Direction::cw;
  run.begin = b;
  run.end = e;
  run.start_angle_rad = theta[b];
  run.span_deg = span_rad(theta, b, e) * 180 / kPi;
  return run;
}

// Following lag of each axis: its error against its commanded velocity,
// least squares over the samples of `ranges` (e = -lag * v).
template <class Ranges>
void following_lags(const Trajectory& tr, const CircleTest& t, const Ranges& ranges, double& lag_x_s,
                    double& lag_y_s) {
  double exv = 0, vxx = 0, eyv = 0, vyy = 0;
  for (const auto& r : ranges)
    for (std::size_t k = r.begin; k < r.end; ++k) {
      exv += (tr.x_fb_mm[k] - tr.x_cmd_mm[k]) * t.vx_cmd_mm_s[k];
      vxx += t.vx_cmd_mm_s[k] * t.vx_cmd_mm_s[k];
      eyv += (tr.y_fb_mm[k] - tr.y_cmd_mm[k]) * t.vy_cmd_mm_s[k];
      vyy += t.vy_cmd_mm_s[k] * t.vy_cmd_mm_s[k];
    }
  lag_x_s = vxx > 0 ? std::clamp(-exv / vxx, 0.0, 1.0) : 0.0;
  lag_y_s = vyy > 0 ? std::clamp(-eyv / vyy, 0.0, 1.0) : 0.0;
}

// The servo settles within this many lags after the ramp that starts a run
// on the circle (a first-order loop's transient falls to e^-5, under 1 %).
constexpr double kSettleLags = 5.0;
// CCW and CW runs over the same arc cover the same angle to within this
// (degrees, plus 5 % of the arc); more is an interrupted test.
constexpr double kSameArcDeg = 5.0;

std::string deg_text(double deg) {
  char b[32];
  std::snprintf(b, sizeof b, "%.0f", deg);
  return b;
}

// The CCW and CW runs of a test without full revolutions: the pair of runs
// of at least kMinArcDeg (after the servo's settling) that share the
// longest arc, each cut to that arc. False with a one-line message.
bool choose_arc_runs(const Trajectory& tr, const std::vector<Segment>& segments,
                     const std::vector<double>& theta, CircleTest& out, std::string& error) {
  std::vector<Segment> candidates;
  double longest_deg = 0;
  for (const Segment& s : segments) {
    longest_deg = std::max(longest_deg, s.span_deg);
    if (s.span_deg >= kMinArcDeg) candidates.push_back(s);
  }
  bool have_ccw = false, have_cw = false;
  for (const Segment& s : candidates) (s.dir > 0 ? have_ccw : have_cw) = true;
  if (!have_ccw || !have_cw) {
    out.problem = TestProblem::incomplete;
    if (!have_ccw && !have_cw)
      error = "no arc of at least " + deg_text(kMinArcDeg) + " deg at constant feed (longest arc " +
              deg_text(longest_deg) + " deg)";
    else
      error = std::string("only a ") + (have_ccw ? "CCW" : "CW") +
              " run found: a circle test needs a CCW (G3) and a CW (G2) run over the same arc of at "
              "least " +
              deg_text(kMinArcDeg) + " deg";
    return false;
  }
  // The servo settles after the ramp that starts each run: that part is left out.
  double lag_x_s = 0, lag_y_s = 0;
  following_lags(tr, out, candidates, lag_x_s, lag_y_s);
  const double settle_s = kSettleLags * std::max(lag_x_s, lag_y_s);
  for (Segment& s : candidates) {
    const std::size_t first = s.begin;
    while (s.begin + 1 < s.end && tr.t_s[s.begin] - tr.t_s[first] < settle_s) ++s.begin;
    s.span_deg = span_rad(theta, s.begin, s.end) * 180 / kPi;
  }
  // Unwrapped angles: a CCW run covers [theta(begin), +span], a CW run [-span, theta(begin)].
  auto interval = [&](const Segment& s, double& lo, double& hi) {
    const double span = s.span_deg * kPi / 180;
    lo = s.dir > 0 ? theta[s.begin] : theta[s.begin] - span;
    hi = lo + span;
  };
  const Segment* best_ccw = nullptr;
  const Segment* best_cw = nullptr;
  double best_lo = 0, best_hi = 0, best_common = -1, mismatch_ccw = 0, mismatch_cw = 0;
  for (const Segment& c : candidates) {
    if (c.dir < 0) continue;
    for (const Segment& w : candidates) {
      if (w.dir > 0) continue;
      double clo, chi, wlo, whi;
      interval(c, clo, chi);
      interval(w, wlo, whi);
      const double turns = std::round(((clo + chi) - (wlo + whi)) / 2 / (2 * kPi));
      for (double k = turns - 1; k <= turns + 1; k += 1) {
        const double lo = std::max(clo, wlo + 2 * kPi * k), hi = std::min(chi, whi + 2 * kPi * k);
        const double common_deg = (hi - lo) * 180 / kPi;
        const bool same_arc =
            std::fabs(c.span_deg - w.span_deg) <= kSameArcDeg + 0.05 * std::max(c.span_deg, w.span_deg);
        if (!same_arc) {
          mismatch_ccw = c.span_deg;
          mismatch_cw = w.span_deg;
          continue;
        }
        if (common_deg > best_common + 1e-9) {
          best_common = common_deg;
          best_ccw = &c;
          best_cw = &w;
          best_lo = lo;
          best_hi = hi;
        }
      }
    }
  }
  if (!best_ccw) {
    out.problem = TestProblem::incomplete;
    error = "the CCW and CW runs cover different arcs (" + deg_text(mismatch_ccw) + " and " +
            deg_text(mismatch_cw) + " deg at constant feed): an interrupted test?";
    return false;
  }
  if (best_common < kMinArcDeg) {
    out.problem = TestProblem::incomplete;
    error = "the CCW and CW runs share only " + deg_text(std::max(0.0, best_common)) +
            " deg of arc at constant feed and settled servo (need " + deg_text(kMinArcDeg) + ")";
    return false;
  }
  // Cut each run to the shared arc [best_lo, best_hi] (in the CCW run's unwrapped angle).
  std::vector<const Segment*> chosen = {best_ccw, best_cw};
  std::sort(chosen.begin(), chosen.end(), [](const Segment* a, const Segment* b) { return a->begin < b->begin; });
  for (const Segment* s : chosen) {
    double lo, hi;
    interval(*s, lo, hi);
    const double shift = std::round(((best_lo + best_hi) - (lo + hi)) / 2 / (2 * kPi)) * 2 * kPi;
    double angle = theta[s->begin] + shift;  // unwrapped, in the shared arc's turn
    std::size_t b = s->end, e = s->begin;
    for (std::size_t k = s->begin; k < s->end; ++k) {
      if (k > s->begin) angle += wrap_pi(theta[k] - theta[k - 1]);
      if (angle >= best_lo - 1e-12 && angle <= best_hi + 1e-12) {
        b = std::min(b, k);
        e = k + 1;
      }
    }
    if (b >= e) {
      out.problem = TestProblem::incomplete;
      error = "no samples on the shared arc";
      return false;
    }
    out.runs.push_back(run_over(s->dir, theta, b, e));
  }
  TestArc& arc = out.arc;
  arc.arc_deg = best_common;
  arc.start_deg = wrap_pi(best_lo) * 180 / kPi;
  arc.partial = true;
  const double programmed_deg = std::min(best_ccw->programmed_deg, best_cw->programmed_deg);
  arc.note = (programmed_deg >= kFullRunDeg ? "a full circle without lead-in arcs: its acceleration ramps sit on it, so "
                                              "it is analysed over the "
                                            : "the arc's acceleration ramps and the servo's settling after them are "
                                              "left out: it is analysed over the ") +
             deg_text(best_common) + " deg of the " + deg_text(programmed_deg) +
             " deg programmed at constant feed and settled servo";
  return true;
}

// A full CCW and a full CW revolution, each trimmed to exactly 360°,
// centred in its constant-feed part; the runs in time order.
bool full_runs(const std::vector<double>& theta, const Segment* ccw, const Segment* cw, CircleTest& out) {
  std::vector<const Segment*> chosen = {ccw, cw};
  std::sort(chosen.begin(), chosen.end(),
            [](const Segment* a, const Segment* b) { return a->begin < b->begin; });
  for (const Segment* s : chosen) {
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
    out.runs.push_back(run_over(s->dir, theta, b, e));
  }
  const Run& first_ccw = out.runs[0].direction == Direction::ccw ? out.runs[0] : out.runs[1];
  out.arc = TestArc{};
  out.arc.start_deg = first_ccw.start_angle_rad * 180 / kPi;
  out.arc.arc_deg = 360;
  return true;
}

// Both axes must move in the runs, in the command and in the measurement:
// an axis whose feedback stands still (an encoder not connected, a scale
// unplugged) is not a circle test.
bool axes_follow(const Trajectory& tr, CircleTest& out, std::string& error) {
  const std::vector<double>* cmd[2] = {&tr.x_cmd_mm, &tr.y_cmd_mm};
  const std::vector<double>* fb[2] = {&tr.x_fb_mm, &tr.y_fb_mm};
  for (int a = 0; a < 2; ++a) {
    double cmin = 1e300, cmax = -1e300, fmin = 1e300, fmax = -1e300;
    for (const Run& r : out.runs)
      for (std::size_t k = r.begin; k < r.end; ++k) {
        cmin = std::min(cmin, (*cmd[a])[k]);
        cmax = std::max(cmax, (*cmd[a])[k]);
        fmin = std::min(fmin, (*fb[a])[k]);
        fmax = std::max(fmax, (*fb[a])[k]);
      }
    const double commanded = cmax - cmin, measured = fmax - fmin;
    if (!(measured >= 0.5 * commanded)) {
      char msg[200];
      std::snprintf(msg, sizeof msg,
                    "the measured %c does not follow its command (it moves %.3f mm of the %.3f mm "
                    "commanded): is its feedback connected?",
                    out.axes[a], measured, commanded);
      out.problem = TestProblem::no_circle;
      error = msg;
      return false;
    }
  }
  return true;
}

}  // namespace

bool find_circle_test(const Trajectory& tr, CircleTest& out, std::string& error) {
  out = CircleTest{};
  const std::size_t n = tr.size();
  out.plane = tr.plane;
  out.kind = tr.kind;
  out.axes[0] = tr.axes[0];
  out.axes[1] = tr.axes[1];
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

  {
    // An axis the program does not move: a line, not a circle.
    const auto [xmin, xmax] = std::minmax_element(tr.x_cmd_mm.begin(), tr.x_cmd_mm.end());
    const auto [ymin, ymax] = std::minmax_element(tr.y_cmd_mm.begin(), tr.y_cmd_mm.end());
    const double range[2] = {*xmax - *xmin, *ymax - *ymin};
    for (int a = 0; a < 2; ++a)
      if (range[1 - a] > 1e-3 && !(range[a] > 1e-3 * range[1 - a])) {
        char msg[200];
        std::snprintf(msg, sizeof msg,
                      "the commanded %c does not move (%.4f mm while %c moves %.3f mm): a circle test "
                      "moves both axes of its plane",
                      out.axes[a], range[a], out.axes[1 - a], range[1 - a]);
        out.problem = TestProblem::no_circle;
        error = msg;
        return false;
      }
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
    segments.push_back({first, last + 1, d, span_rad(theta, first, last + 1) * 180 / kPi,
                        span_rad(theta, i, j + 1) * 180 / kPi});
    i = j + 1;
  }

  const Segment* ccw = nullptr;
  const Segment* cw = nullptr;
  bool partial_seen = false;
  for (const Segment& s : segments) {
    if (s.span_deg >= kFullRunDeg) {
      if (s.dir > 0 && !ccw) ccw = &s;
      if (s.dir < 0 && !cw) cw = &s;
    } else {
      partial_seen = partial_seen || s.span_deg > 1;
    }
  }
  if (ccw && cw) {
    if (!full_runs(theta, ccw, cw, out)) return false;
  } else if (ccw || cw) {
    // One full revolution and no full other one: an interrupted full test,
    // not an arc test (whose runs cover the same arc).
    char msg[200];
    std::snprintf(msg, sizeof msg,
                  "only a %s run found: a circle test needs one full CCW (G3) and one full CW (G2) "
                  "revolution%s",
                  ccw ? "CCW" : "CW", partial_seen ? " (the other is partial)" : "");
    out.problem = TestProblem::incomplete;
    error = msg;
    return false;
  } else if (!choose_arc_runs(tr, segments, theta, out, error)) {
    return false;
  }
  std::vector<double> speeds;
  for (const Run& r : out.runs)
    for (std::size_t k = r.begin; k < r.end; ++k) speeds.push_back(dist(out.vx_cmd_mm_s[k], out.vy_cmd_mm_s[k]));
  out.feed_mm_min = median(speeds) * 60;
  if (!axes_follow(tr, out, error)) return false;

  following_lags(tr, out, out.runs, out.lag_x_s, out.lag_y_s);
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
