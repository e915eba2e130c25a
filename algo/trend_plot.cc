#include "trend_plot.h"

#include <algorithm>
#include <cmath>
#include <ctime>
#include <opencv2/imgproc.hpp>

#include "png.h"
#include "trajectory.h"

namespace circdiag {

namespace {

const cv::Scalar kWhite(255, 255, 255), kGrid(228, 228, 228), kDark(60, 60, 60);
const cv::Scalar kPoint(200, 90, 20), kOutlier(30, 140, 240), kLine(40, 150, 40), kLimit(30, 40, 210);
constexpr double kDay_s = 86400.0;

void text(cv::Mat& img, const std::string& s, cv::Point at, double scale = 0.45, cv::Scalar c = kDark) {
  cv::putText(img, s, at, cv::FONT_HERSHEY_SIMPLEX, scale, c, 1, cv::LINE_AA);
}

std::string date_of(double unix_s) {
  const time_t t = static_cast<time_t>(std::floor(unix_s));
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[16];
  std::strftime(buf, sizeof buf, "%Y-%m-%d", &tm);
  return buf;
}

std::string fixed(double v, int digits) {
  char buf[48];
  std::snprintf(buf, sizeof buf, "%.*f", digits, v);
  return buf;
}

// A "nice" tick step (1, 2, 5 x 10^k) for about `count` ticks over `span`.
double tick_step(double span, int count) {
  const double raw = std::max(span, 1e-9) / count;
  const double p = std::pow(10.0, std::floor(std::log10(raw)));
  for (double m : {1.0, 2.0, 5.0})
    if (m * p >= raw) return m * p;
  return 10 * p;
}

bool write_png(const cv::Mat& img, const std::string& path, std::string& error) {
  std::vector<unsigned char> png;
  if (!encode_png(img, 2, png, error)) return false;
  return write_file_atomic(path, std::string(png.begin(), png.end()), error);
}

}  // namespace

bool write_trend_plot(const std::vector<TrendPoint>& points, const Trend& tr, double limit, const std::string& title,
                      const std::string& unit, const std::string& png_path, std::string& error) {
  if (points.empty()) {
    error = "nothing to plot (no values)";
    return false;
  }
  const int width = 1000, height = 560, left = 80, right = 30, top = 50, bottom = 70;
  cv::Mat img(height, width, CV_8UC3, kWhite);
  double t_min = points[0].time_s, t_max = t_min, v_min = points[0].value, v_max = v_min;
  for (const TrendPoint& p : points) {
    t_min = std::min(t_min, p.time_s);
    t_max = std::max(t_max, p.time_s);
    v_min = std::min(v_min, p.value);
    v_max = std::max(v_max, p.value);
  }
  // The crossing widens the time axis (up to a year past the last test).
  if (tr.has_crossing) t_max = std::max(t_max, std::min(tr.crossing_s + 2 * tr.crossing_u_days * kDay_s, t_max + 365 * kDay_s));
  if (limit > 0) {
    const double sign = (tr.fitted ? tr.level : v_max) >= 0 ? 1 : -1;
    v_min = std::min(v_min, sign * limit);
    v_max = std::max(v_max, sign * limit);
  }
  if (t_max - t_min < kDay_s) t_max = t_min + kDay_s;
  t_max += 0.05 * (t_max - t_min);
  const double v_pad = std::max(0.08 * (v_max - v_min), 1e-3);
  v_min -= v_pad;
  v_max += v_pad;
  const cv::Rect area(left, top, width - left - right, height - top - bottom);
  auto px = [&](double t_s, double v) {
    return cv::Point2d(area.x + (t_s - t_min) / (t_max - t_min) * area.width,
                       area.y + area.height - (v - v_min) / (v_max - v_min) * area.height);
  };
  // Grid and axes: value ticks, date ticks.
  const double v_step = tick_step(v_max - v_min, 6);
  for (double v = std::ceil(v_min / v_step) * v_step; v <= v_max; v += v_step) {
    const cv::Point2d a = px(t_min, v), b = px(t_max, v);
    cv::line(img, a, b, kGrid);
    text(img, fixed(v, v_step < 1 ? 1 : 0), cv::Point(5, static_cast<int>(a.y) + 4));
  }
  const double d_step = tick_step((t_max - t_min) / kDay_s, 6);
  for (double d = std::ceil(t_min / kDay_s / d_step) * d_step; d * kDay_s <= t_max; d += d_step) {
    const cv::Point2d a = px(d * kDay_s, v_min), b = px(d * kDay_s, v_max);
    cv::line(img, a, b, kGrid);
    text(img, date_of(d * kDay_s), cv::Point(static_cast<int>(a.x) - 40, area.y + area.height + 20));
  }
  cv::rectangle(img, area, kDark);
  text(img, title, cv::Point(left, 30), 0.6);
  text(img, unit, cv::Point(5, top - 10));
  // Tolerance.
  if (limit > 0) {
    const double sign = (tr.fitted ? tr.level : v_max) >= 0 ? 1 : -1;
    const cv::Point2d a = px(t_min, sign * limit), b = px(t_max, sign * limit);
    for (double x = a.x; x < b.x; x += 14) cv::line(img, cv::Point2d(x, a.y), cv::Point2d(std::min(x + 8, b.x), a.y), kLimit, 2);
    text(img, "limit " + fixed(limit, 2) + " " + unit, cv::Point(static_cast<int>(a.x) + 6, static_cast<int>(a.y) - 6), 0.45, kLimit);
  }
  // The line with its 95 % band (the line's own uncertainty).
  if (tr.fitted) {
    std::vector<cv::Point> band_hi, band_lo, line;
    for (int k = 0; k <= 100; ++k) {
      const double t = t_min + (t_max - t_min) * k / 100.0, x = (t - tr.t0_s) / kDay_s;
      const double v = tr.level + tr.slope_per_day * x;
      const double u = std::sqrt(std::max(0.0, tr.level_u * tr.level_u + x * x * tr.slope_u * tr.slope_u + 2 * x * tr.cov_level_slope));
      line.push_back(px(t, v));
      band_hi.push_back(px(t, v + 1.96 * u));
      band_lo.push_back(px(t, v - 1.96 * u));
    }
    std::vector<cv::Point> band(band_hi);
    band.insert(band.end(), band_lo.rbegin(), band_lo.rend());
    cv::Mat overlay = img.clone();
    cv::fillPoly(overlay, std::vector<std::vector<cv::Point>>{band}, cv::Scalar(190, 230, 190), cv::LINE_AA);
    cv::addWeighted(overlay, 0.5, img, 0.5, 0, img);
    cv::polylines(img, line, false, kLine, 2, cv::LINE_AA);
  }
  // Crossing: the date and its +-2 u span.
  if (tr.has_crossing) {
    const double sign = tr.level >= 0 ? 1 : -1;
    const cv::Point2d c = px(tr.crossing_s, sign * limit);
    const double du = 2 * tr.crossing_u_days * kDay_s;
    cv::line(img, px(tr.crossing_s - du, sign * limit), px(tr.crossing_s + du, sign * limit), kLimit, 5, cv::LINE_AA);
    cv::line(img, cv::Point2d(c.x, area.y), cv::Point2d(c.x, area.y + area.height), kLimit, 1, cv::LINE_AA);
    text(img, "crosses " + date_of(tr.crossing_s) + " +- " + fixed(tr.crossing_u_days, 0) + " d",
         cv::Point(c.x + 260 < width ? static_cast<int>(c.x) + 6 : static_cast<int>(c.x) - 250, area.y + 18), 0.5,
         kLimit);
  }
  // Points (outliers, down-weighted by the robust fit, in orange).
  for (std::size_t i = 0; i < points.size(); ++i) {
    const bool outlier = tr.fitted && tr.scatter > 0 && i < tr.residual.size() && std::fabs(tr.residual[i]) > 2.69 * tr.scatter;
    cv::circle(img, px(points[i].time_s, points[i].value), 4, outlier ? kOutlier : kPoint, cv::FILLED, cv::LINE_AA);
  }
  std::string summary = std::to_string(points.size()) + " tests; ";
  if (!tr.fitted)
    summary += "too few for a trend";
  else if (!tr.significant)
    summary += "no significant trend (" + fixed(tr.slope_per_day, 4) + " +- " + fixed(tr.slope_u, 4) + " " + unit + "/day)";
  else
    summary += "trend " + fixed(tr.slope_per_day, 4) + " +- " + fixed(tr.slope_u, 4) + " " + unit + "/day";
  text(img, summary, cv::Point(left, height - 20), 0.5);
  return write_png(img, png_path, error);
}

bool write_fleet_plot(const std::vector<FleetBar>& bars, const std::string& png_path, std::string& error) {
  if (bars.empty()) {
    error = "nothing to plot (no machines)";
    return false;
  }
  const std::size_t shown = std::min<std::size_t>(bars.size(), 40);
  const int row = 24, top = 50, left = 190, bar_width = 420;
  const int height = top + static_cast<int>(shown) * row + 40, width = 1280;
  cv::Mat img(height, width, CV_8UC3, kWhite);
  text(img, "fleet: worst effect against its limit (most urgent first)", cv::Point(10, 30), 0.6);
  double max_ratio = 1.2;
  for (std::size_t i = 0; i < shown; ++i) max_ratio = std::max(max_ratio, std::min(bars[i].ratio, 3.0));
  const int limit_x = left + static_cast<int>(bar_width / max_ratio);
  for (std::size_t i = 0; i < shown; ++i) {
    const FleetBar& b = bars[i];
    const int y = top + static_cast<int>(i) * row;
    text(img, b.machine.substr(0, 24), cv::Point(10, y + 16), 0.45, b.verdict_ok ? kDark : kLimit);
    const int w = static_cast<int>(bar_width * std::min(b.ratio, max_ratio) / max_ratio);
    const cv::Scalar colour = !b.verdict_ok || b.ratio >= 1 ? kLimit : b.ratio >= 0.8 ? kOutlier : kLine;
    cv::rectangle(img, cv::Rect(left, y + 4, std::max(w, 1), row - 8), colour, cv::FILLED);
    text(img, b.label.substr(0, 80), cv::Point(left + bar_width + 12, y + 16), 0.42);
  }
  cv::line(img, cv::Point(limit_x, top - 4), cv::Point(limit_x, top + static_cast<int>(shown) * row), kLimit, 1);
  text(img, "limit", cv::Point(limit_x - 18, top - 8), 0.4, kLimit);
  if (shown < bars.size())
    text(img, std::to_string(bars.size() - shown) + " more machines not shown", cv::Point(10, height - 12), 0.45);
  return write_png(img, png_path, error);
}

}  // namespace circdiag
