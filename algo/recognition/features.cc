#include "features.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <cstdio>

namespace circdiag::recognition {

namespace {
constexpr double kPi = 3.14159265358979323846;
constexpr std::size_t kMinRunSamples = 256;
constexpr std::size_t kMinFeaturePoints = 64;
double median_of(std::vector<double> v) {
  if (v.empty()) return 0;
  std::size_t mid = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + static_cast<long>(mid), v.end());
  return v[mid];
}
// Removes the mean and the first harmonic (the least-squares circle: mean
// radius and centre offset) from deviations in uniform angle bins.
void remove_circle(std::vector<double>& dev) {
  const std::size_t bins = dev.size();
  double mean = 0, ccos = 0, csin = 0;
  for (std::size_t b = 0; b < bins; ++b) {
    double th = (b + 0.5) * 2 * kPi / bins;
    mean += dev[b];
    ccos += dev[b] * std::cos(th);
    csin += dev[b] * std::sin(th);
  }
  mean /= bins;
  ccos *= 2.0 / bins;
  csin *= 2.0 / bins;
  for (std::size_t b = 0; b < bins; ++b) {
    double th = (b + 0.5) * 2 * kPi / bins;
    dev[b] -= mean + ccos * std::cos(th) + csin * std::sin(th);
  }
}
}  // namespace

int smoothing_bins(const std::vector<double>& deviation_um) {
  const DisplayGeometry& g = display_geometry();
  const std::size_t n = deviation_um.size();
  if (n < 8) return 1;
  std::vector<double> step(n);
  double lo = deviation_um[0], hi = deviation_um[0];
  for (std::size_t b = 0; b < n; ++b) {
    step[b] = deviation_um[(b + 1) % n] - deviation_um[b];
    lo = std::min(lo, deviation_um[b]);
    hi = std::max(hi, deviation_um[b]);
  }
  double med = median_of(step);
  for (double& s : step) s = std::fabs(s - med);
  double noise_um = 1.4826 * median_of(step) / std::sqrt(2.0);
  double px_per_um = canonical_px_per_um(0.5 * (hi - lo));
  double noise_px = noise_um * px_per_um;
  int width = static_cast<int>(std::ceil(std::pow(noise_px / g.drawn_noise_px, 2)));
  width = std::clamp(width, 1, g.max_smoothing_bins);
  return width | 1;  // odd
}

const DisplayGeometry& display_geometry() {
  static const DisplayGeometry g;
  return g;
}

const FeatureSettings& feature_settings() {
  static const FeatureSettings s;
  return s;
}

std::string feature_definition() {
  const DisplayGeometry& g = display_geometry();
  const FeatureSettings& s = feature_settings();
  char buf[512];
  std::snprintf(buf, sizeof buf,
                "circdiag-features/1: trace about its least-squares circle in %d angle bins, "
                "moving average to %gpx drawn noise (at most %d bins); "
                "display R0=%gpx, max|dev| -> %gpx (floor %gum); points: pixel chain of the drawn curve; "
                "centre C by least-squares circle; corners |d_i-mean d|>=%g*std(d); "
                "16 sectors of 22.5deg clockwise from +X; [R_i=dR_i/R (16), cnt_i=CNT_i/CNT (16)]; "
                "classifiers read the cw run",
                g.angle_bins, g.drawn_noise_px, g.max_smoothing_bins, g.nominal_radius_px, g.band_px, g.min_full_scale_um, s.corner_k);
  return buf;
}

int find_run(const CircleTest& test, Direction direction) {
  for (std::size_t r = 0; r < test.runs.size(); ++r)
    if (test.runs[r].direction == direction) return static_cast<int>(r);
  return -1;
}

bool trace_from_run(const CircleTest& test, std::size_t run, ErrorTrace& out, std::string& error) {
  out = ErrorTrace{};
  if (run >= test.runs.size()) {
    error = "no such run in the circle test";
    return false;
  }
  const int bins = display_geometry().angle_bins;
  std::vector<double> sum(bins, 0.0);
  std::vector<int> count(bins, 0);
  std::size_t used = 0;
  for (std::size_t i = 0; i < test.samples(); ++i) {
    if (test.run_of[i] != static_cast<int>(run)) continue;
    double theta = std::fmod(test.theta_rad[i], 2 * kPi);
    if (theta < 0) theta += 2 * kPi;
    int b = static_cast<int>(theta / (2 * kPi) * bins);
    b = std::clamp(b, 0, bins - 1);
    if (!std::isfinite(test.radial_dev_um[i])) continue;
    sum[b] += test.radial_dev_um[i];
    ++count[b];
    ++used;
  }
  if (used < kMinRunSamples) {
    error = "run has too few samples for the recognition (" + std::to_string(used) + ", need " +
            std::to_string(kMinRunSamples) + ")";
    return false;
  }
  std::vector<double> dev(bins, 0.0);
  std::vector<int> filled;
  for (int b = 0; b < bins; ++b)
    if (count[b] > 0) {
      dev[b] = sum[b] / count[b];
      filled.push_back(b);
    }
  // Empty bins: linear interpolation between the nearest filled bins, circularly.
  for (std::size_t k = 0; k < filled.size(); ++k) {
    int a = filled[k], c = filled[(k + 1) % filled.size()];
    int gap = (c - a + bins) % bins;
    if (gap == 0) gap = bins;
    for (int j = 1; j < gap; ++j) {
      double w = static_cast<double>(j) / gap;
      dev[(a + j) % bins] = (1 - w) * dev[a] + w * dev[c];
    }
  }
  // Centre offset and mean radius out first (the least-squares circle), then
  // denoise: a circular moving average whose width brings the noise drawn on
  // the display to about `drawn_noise_px` (noise estimated from bin-to-bin
  // steps), then the least-squares circle again.
  remove_circle(dev);
  int width = smoothing_bins(dev);
  if (width > 1) {
    std::vector<double> smooth(bins, 0.0);
    const int half = width / 2;
    double acc = 0;
    for (int j = -half; j <= half; ++j) acc += dev[(j + bins) % bins];
    for (int b = 0; b < bins; ++b) {
      smooth[b] = acc / width;
      acc += dev[(b + half + 1) % bins] - dev[(b - half + bins) % bins];
    }
    dev.swap(smooth);
    remove_circle(dev);
  }
  double max_abs = 0;
  for (double v : dev) max_abs = std::max(max_abs, std::fabs(v));
  out.direction = test.runs[run].direction;
  out.radius_mm = test.radius_mm;
  out.deviation_um = std::move(dev);
  out.max_abs_deviation_um = max_abs;
  return true;
}

double canonical_px_per_um(double max_abs_deviation_um) {
  const DisplayGeometry& g = display_geometry();
  return g.band_px / std::max(max_abs_deviation_um, g.min_full_scale_um);
}

std::vector<Point2> display_polyline(const ErrorTrace& trace, double px_per_um) {
  const DisplayGeometry& g = display_geometry();
  const std::size_t n = trace.deviation_um.size();
  std::vector<Point2> pts(n);
  for (std::size_t b = 0; b < n; ++b) {
    double th = (b + 0.5) * 2 * kPi / n;
    double r = g.nominal_radius_px + px_per_um * trace.deviation_um[b];
    pts[b] = {g.center_px + r * std::cos(th), g.center_px - r * std::sin(th)};
  }
  return pts;
}

std::vector<Point2> resample_like_pixels(const std::vector<Point2>& polyline) {
  // Walk the curve in steps of a quarter pixel, note the pixel each step is
  // in, and keep the chain a one-pixel skeleton of the drawn curve would
  // have: no pixel twice in a row or within the last few (sub-pixel wiggle
  // does not add pixels), no corner pixel between two 8-neighbours.
  std::vector<Point2> out;
  const std::size_t n = polyline.size();
  if (n < 2) return polyline;
  constexpr int kRecent = 4;
  std::vector<std::pair<long, long>> chain;
  auto add = [&](double x, double y) {
    std::pair<long, long> c{std::lround(x), std::lround(y)};
    for (int k = 1; k <= kRecent && k <= static_cast<int>(chain.size()); ++k)
      if (chain[chain.size() - k] == c) return;
    if (chain.size() >= 2) {
      const auto& p = chain[chain.size() - 2];
      if (std::labs(p.first - c.first) <= 1 && std::labs(p.second - c.second) <= 1) chain.pop_back();
    }
    chain.push_back(c);
  };
  for (std::size_t k = 0; k < n; ++k) {
    const Point2& a = polyline[k];
    const Point2& b = polyline[(k + 1) % n];
    double len = std::hypot(b.x - a.x, b.y - a.y);
    int steps = std::max(1, static_cast<int>(std::ceil(len / 0.25)));
    for (int j = 0; j < steps; ++j) {
      double w = static_cast<double>(j) / steps;
      add(a.x + w * (b.x - a.x), a.y + w * (b.y - a.y));
    }
  }
  // Close the loop: drop pixels at the end that repeat the start.
  while (chain.size() > 1) {
    const auto& e = chain.back();
    bool repeat = false;
    for (int k = 0; k < kRecent && k < static_cast<int>(chain.size()) - 1; ++k) repeat = repeat || chain[k] == e;
    if (!repeat) break;
    chain.pop_back();
  }
  out.reserve(chain.size());
  for (const auto& c : chain) out.push_back({static_cast<double>(c.first), static_cast<double>(c.second)});
  return out;
}

bool fit_circle(const std::vector<Point2>& points, Point2& centre, double& radius) {
  const std::size_t n = points.size();
  if (n < 3) return false;
  double mx = 0, my = 0;
  for (const Point2& p : points) {
    mx += p.x;
    my += p.y;
  }
  mx /= n;
  my /= n;
  // Algebraic (Kasa) fit: x² + y² + D x + E y + F = 0, about the mean.
  Eigen::Matrix3d ata = Eigen::Matrix3d::Zero();
  Eigen::Vector3d atb = Eigen::Vector3d::Zero();
  for (const Point2& p : points) {
    double x = p.x - mx, y = p.y - my;
    Eigen::Vector3d row(x, y, 1.0);
    ata += row * row.transpose();
    atb -= row * (x * x + y * y);
  }
  Eigen::Vector3d sol = ata.ldlt().solve(atb);
  double cx = -sol(0) / 2, cy = -sol(1) / 2;
  double r2 = cx * cx + cy * cy - sol(2);
  if (!std::isfinite(r2) || r2 <= 0) return false;
  double r = std::sqrt(r2);
  // Gauss-Newton on the geometric distances.
  for (int it = 0; it < 10; ++it) {
    Eigen::Matrix3d jtj = Eigen::Matrix3d::Zero();
    Eigen::Vector3d jtr = Eigen::Vector3d::Zero();
    for (const Point2& p : points) {
      double dx = p.x - mx - cx, dy = p.y - my - cy, d = std::hypot(dx, dy);
      if (d < 1e-9) continue;
      Eigen::Vector3d j(-dx / d, -dy / d, -1.0);
      double res = d - r;
      jtj += j * j.transpose();
      jtr += j * res;
    }
    Eigen::Vector3d step = jtj.ldlt().solve(-jtr);
    if (!step.allFinite()) break;
    cx += step(0);
    cy += step(1);
    r += step(2);
    if (step.norm() < 1e-9) break;
  }
  if (!std::isfinite(cx + cy + r) || r <= 0) return false;
  centre = {cx + mx, cy + my};
  radius = r;
  return true;
}

int sector_of_offset(double dx, double dy) {
  // Image y grows downwards, so atan2(dy, dx) is already the clockwise angle
  // from +X as the display shows it.
  double phi = std::atan2(dy, dx);
  if (phi < 0) phi += 2 * kPi;
  int s = static_cast<int>(phi / (2 * kPi) * kSectorCount);
  return std::clamp(s, 0, kSectorCount - 1);
}

bool features_from_points(const std::vector<Point2>& points, const FeatureSettings& settings,
                          FeatureVector& out, FeatureDetail* detail, std::string& error) {
  out.fill(0.0);
  if (points.size() < kMinFeaturePoints) {
    error = "too few trace points for the features (" + std::to_string(points.size()) + ")";
    return false;
  }
  Point2 c;
  double fitted_radius = 0;
  if (!fit_circle(points, c, fitted_radius)) {
    error = "the trace points do not form a circle";
    return false;
  }
  const std::size_t n = points.size();
  std::vector<double> d(n);
  std::vector<int> sector(n);
  double mean = 0;
  for (std::size_t i = 0; i < n; ++i) {
    double dx = points[i].x - c.x, dy = points[i].y - c.y;
    d[i] = std::hypot(dx, dy);
    sector[i] = sector_of_offset(dx, dy);
    mean += d[i];
  }
  mean /= n;
  double var = 0;
  for (double di : d) var += (di - mean) * (di - mean);
  double sd = std::sqrt(var / n);
  double threshold = settings.corner_k * sd;

  std::array<double, kSectorCount> sum{};
  std::array<int, kSectorCount> pts{}, corners{};
  std::vector<bool> is_corner(n, false);
  int total_corners = 0;
  for (std::size_t i = 0; i < n; ++i) {
    sum[sector[i]] += d[i];
    ++pts[sector[i]];
    if (std::fabs(d[i] - mean) >= threshold && threshold > 0) {
      is_corner[i] = true;
      ++corners[sector[i]];
      ++total_corners;
    }
  }
  for (int s = 0; s < kSectorCount; ++s) {
    out[s] = pts[s] > 0 ? (sum[s] / pts[s] - mean) / mean : 0.0;
    out[kSectorCount + s] = total_corners > 0 ? static_cast<double>(corners[s]) / total_corners : 0.0;
  }
  if (detail) {
    detail->centre = c;
    detail->mean_distance_px = mean;
    detail->corner_threshold_px = threshold;
    detail->corner_count = total_corners;
    detail->sector_points = pts;
    detail->sector_corners = corners;
    detail->distance_px = std::move(d);
    detail->is_corner = std::move(is_corner);
    detail->sector_of = std::move(sector);
  }
  return true;
}

bool features_from_trace(const ErrorTrace& trace, const FeatureSettings& settings, FeatureVector& out,
                         FeatureDetail* detail, std::string& error) {
  std::vector<Point2> line = display_polyline(trace, canonical_px_per_um(trace.max_abs_deviation_um));
  return features_from_points(resample_like_pixels(line), settings, out, detail, error);
}

bool features_from_test(const CircleTest& test, RunFeatures& out, std::string& error) {
  out = RunFeatures{};
  for (Direction dir : {Direction::ccw, Direction::cw}) {
    int r = find_run(test, dir);
    if (r < 0) {
      error = std::string("the circle test has no ") + direction_name(dir) + " run";
      return false;
    }
    ErrorTrace trace;
    if (!trace_from_run(test, static_cast<std::size_t>(r), trace, error)) return false;
    FeatureVector& f = dir == Direction::ccw ? out.ccw : out.cw;
    if (!features_from_trace(trace, feature_settings(), f, nullptr, error)) return false;
  }
  return true;
}

}  // namespace circdiag::recognition
