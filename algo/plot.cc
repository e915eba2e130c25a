#include "plot.h"

#include <cctype>

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <opencv2/imgproc.hpp>
#include <thread>

#include "png.h"

namespace circdiag {

namespace {

const cv::Scalar kWhite(255, 255, 255), kGrey(190, 190, 190), kDark(60, 60, 60);
const cv::Scalar kCcw(200, 90, 20), kCw(30, 40, 210), kModel(40, 160, 40);
constexpr double kPi = 3.14159265358979323846;

// A "nice" scale-bar length (1, 2, 5 × 10^k) near `target`.
double nice(double target) {
  double p = std::pow(10.0, std::floor(std::log10(std::max(target, 1e-6))));
  for (double m : {1.0, 2.0, 5.0, 10.0})
    if (m * p >= target) return m * p;
  return 10 * p;
}

// "+Z": the plane's first (slot 0) or second (slot 1) axis, as the plot's axes are labelled.
std::string axis_label(const CircleTest& t, int slot) {
  return std::string("+") + static_cast<char>(std::toupper(static_cast<unsigned char>(t.axes[slot])));
}

void text(cv::Mat& img, const std::string& s, cv::Point at, double scale = 0.5, cv::Scalar c = kDark,
          int thick = 1) {
  cv::putText(img, s, at, cv::FONT_HERSHEY_SIMPLEX, scale, c, thick, cv::LINE_AA);
}

// Polar panel: nominal circle radius `nominal_px`, deviation magnified by
// `px_per_um`; `series` drawn per direction.
void polar_panel(cv::Mat& img, cv::Rect area, const AnalysisResult& r, const Eigen::VectorXd& a,
                 const Eigen::VectorXd* b, double px_per_um, const std::string& title, bool is_residual) {
  const CircleTest& t = r.test;
  cv::Point2d c(area.x + area.width / 2.0, area.y + area.height / 2.0 + 10);
  double nominal_px = 0.36 * std::min(area.width, area.height);
  cv::circle(img, c, static_cast<int>(nominal_px), kGrey, 1, cv::LINE_AA);
  double bar_um = nice(0.12 * nominal_px / px_per_um);
  for (int ring : {-1, 1})
    cv::circle(img, c, static_cast<int>(nominal_px + ring * bar_um * px_per_um), cv::Scalar(225, 225, 225), 1,
               cv::LINE_AA);
  cv::line(img, c + cv::Point2d(-nominal_px - 20, 0), c + cv::Point2d(nominal_px + 20, 0), cv::Scalar(225, 225, 225));
  cv::line(img, c + cv::Point2d(0, -nominal_px - 20), c + cv::Point2d(0, nominal_px + 20), cv::Scalar(225, 225, 225));
  text(img, axis_label(t, 0), c + cv::Point2d(nominal_px + 22, 5), 0.45);
  text(img, axis_label(t, 1), c + cv::Point2d(-10, -nominal_px - 24), 0.45);
  // A run is drawn through at most ~2 x 1200 points: the lowest and the
  // highest deviation of each bucket of samples, in their order, so a spike
  // a sample wide still shows while the line costs a fraction to draw.
  auto trace = [&](const Eigen::VectorXd& v, int dir, cv::Scalar colour, int thick) {
    std::vector<cv::Point> pts;
    auto point = [&](std::size_t i) {
      double rad = nominal_px + px_per_um * v(static_cast<Eigen::Index>(i));
      return cv::Point(static_cast<int>(std::lround(c.x + rad * t.cos_theta[i])),
                       static_cast<int>(std::lround(c.y - rad * t.sin_theta[i])));
    };
    std::size_t rows = 0;
    for (std::size_t i = 0; i < t.samples(); ++i) rows += t.dir[i] == dir;
    const std::size_t bucket = std::max<std::size_t>(1, rows / 1200);
    pts.reserve(2 * rows / bucket + 2);
    std::size_t lo = 0, hi = 0, in_bucket = 0;
    for (std::size_t i = 0; i < t.samples(); ++i) {
      if (t.dir[i] != dir) continue;
      const auto row = static_cast<Eigen::Index>(i);
      if (in_bucket == 0 || v(row) < v(static_cast<Eigen::Index>(lo))) lo = i;
      if (in_bucket == 0 || v(row) > v(static_cast<Eigen::Index>(hi))) hi = i;
      if (++in_bucket == bucket) {
        pts.push_back(point(std::min(lo, hi)));
        if (lo != hi) pts.push_back(point(std::max(lo, hi)));
        in_bucket = 0;
      }
    }
    if (in_bucket > 0) pts.push_back(point(lo));
    if (pts.size() > 1) cv::polylines(img, pts, false, colour, thick, cv::LINE_AA);
  };
  trace(a, 1, kCcw, 1);
  trace(a, -1, kCw, 1);
  if (b) {
    trace(*b, 1, kModel, 1);
    trace(*b, -1, kModel, 1);
  }
  text(img, title, cv::Point(area.x + 10, area.y + 22), 0.6, kDark, 1);
  // Scale bar: bar_um of deviation.
  int bar_px = static_cast<int>(std::lround(bar_um * px_per_um));
  cv::Point s0(area.x + 15, area.y + area.height - 20);
  cv::line(img, s0, s0 + cv::Point(bar_px, 0), kDark, 2);
  char buf[128];
  std::snprintf(buf, sizeof buf, "%g um (rings at nominal +/- %g um)", bar_um, bar_um);
  text(img, buf, s0 + cv::Point(bar_px + 8, 5), 0.42);
  std::snprintf(buf, sizeof buf, "magnification x%.0f", px_per_um * 1000.0 * (t.radius_mm / nominal_px));
  text(img, buf, cv::Point(area.x + 15, area.y + area.height - 40), 0.42);
  int ly = area.y + 44;
  text(img, "CCW", cv::Point(area.x + 10, ly), 0.45, kCcw, 2);
  text(img, "CW", cv::Point(area.x + 60, ly), 0.45, kCw, 2);
  if (b) text(img, "model", cv::Point(area.x + 100, ly), 0.45, kModel, 2);
  if (is_residual) {
    std::snprintf(buf, sizeof buf, "residual RMS %.2f um, noise %.2f um", r.fit.residual_rms_um, r.noise_floor_um);
    text(img, buf, cv::Point(area.x + 10, ly + 20), 0.42);
  } else {
    std::snprintf(buf, sizeof buf, "G %.2f um  H %.2f um", r.iso.G_bidirectional_um, r.iso.H_um);
    text(img, buf, cv::Point(area.x + 10, ly + 20), 0.42);
  }
}

void sector_panel(cv::Mat& img, cv::Rect area, const AnalysisResult& r) {
  text(img, "residual RMS by sector", cv::Point(area.x + 10, area.y + 22), 0.6);
  double mx = r.noise_floor_um * 2;
  for (int k = 0; k < kSectors; ++k) mx = std::max({mx, r.sectors.ccw_rms_um[k], r.sectors.cw_rms_um[k]});
  int left = area.x + 50, bottom = area.y + area.height - 70, top = area.y + 60;
  double w = (area.width - 70) / static_cast<double>(kSectors);
  double px_per_um = (bottom - top) / mx;
  cv::line(img, cv::Point(left, bottom), cv::Point(area.x + area.width - 10, bottom), kDark);
  cv::line(img, cv::Point(left, bottom), cv::Point(left, top), kDark);
  double tick = nice(mx / 4);
  char buf[64];
  for (double v = 0; v <= mx * 1.001; v += tick) {
    int y = static_cast<int>(bottom - v * px_per_um);
    cv::line(img, cv::Point(left - 4, y), cv::Point(left, y), kDark);
    std::snprintf(buf, sizeof buf, "%g", v);
    text(img, buf, cv::Point(area.x + 5, y + 4), 0.38);
  }
  int ny = static_cast<int>(bottom - r.noise_floor_um * px_per_um);
  for (int x = left; x < area.x + area.width - 10; x += 8) cv::line(img, cv::Point(x, ny), cv::Point(x + 4, ny), kModel);
  text(img, "noise floor", cv::Point(area.x + area.width - 95, ny - 4), 0.38, kModel);
  for (int k = 0; k < kSectors; ++k) {
    int x0 = static_cast<int>(left + k * w + 2);
    int bw = static_cast<int>(w / 2 - 2);
    cv::rectangle(img, cv::Point(x0, bottom), cv::Point(x0 + bw, static_cast<int>(bottom - r.sectors.ccw_rms_um[k] * px_per_um)), kCcw, cv::FILLED);
    cv::rectangle(img, cv::Point(x0 + bw + 1, bottom), cv::Point(x0 + 2 * bw + 1, static_cast<int>(bottom - r.sectors.cw_rms_um[k] * px_per_um)), kCw, cv::FILLED);
    if (k % 2 == 0) {
      std::snprintf(buf, sizeof buf, "%g", k * 22.5);
      text(img, buf, cv::Point(x0, bottom + 16), 0.36);
    }
  }
  text(img, "sector start, deg CCW from " + axis_label(r.test, 0) + ";  um on the left", cv::Point(left, bottom + 36), 0.4);
  text(img, "CCW", cv::Point(area.x + 10, area.y + 44), 0.45, kCcw, 2);
  text(img, "CW", cv::Point(area.x + 60, area.y + 44), 0.45, kCw, 2);
  std::string where = (r.where.rfind("nowhere", 0) == 0 ? "" : "model fails ") + r.where;
  for (std::size_t p; (p = where.find("\xC2\xB0")) != std::string::npos;) where.replace(p, 2, " deg");
  if (r.unexplained.present) where = "UNEXPLAINED: " + where;
  std::size_t cut = where.size() > 70 ? where.rfind(' ', 70) : std::string::npos;
  cv::Scalar colour = r.unexplained.present ? kCw : kDark;
  text(img, where.substr(0, cut), cv::Point(area.x + 10, area.y + area.height - 14), 0.4, colour);
  if (cut != std::string::npos) text(img, where.substr(cut + 1, 75), cv::Point(area.x + 10, area.y + area.height + 2), 0.4, colour);
}

// Encodes on the machine's cores (at most 4) and writes atomically.
// The measured deviation and the model without the set-up's centre offset:
// the plot shows the shape, as a ballbar plot does.
void without_centre(const AnalysisResult& r, Eigen::VectorXd& shown, Eigen::VectorXd& model) {
  Eigen::VectorXd measured = Eigen::Map<const Eigen::VectorXd>(
      r.test.radial_dev_um.data(), static_cast<Eigen::Index>(r.test.samples()));
  Eigen::VectorXd centre = Eigen::VectorXd::Zero(measured.size());
  for (const auto& e : r.fit.effects)  // the catalogue's plot_offset_um(): the set-up's centre offset
    if (const Effect* effect = find_effect(e.name))
      for (Eigen::Index i = 0; i < measured.size(); ++i)
        centre(i) += effect->plot_offset_um(e.params, r.test.cos_theta_fb[i], r.test.sin_theta_fb[i]);
  shown = measured - centre;
  model = r.fit.model_um - centre;
}

bool plottable(const AnalysisResult& r) {
  return r.test.samples() != 0 &&
         r.fit.residual_um.size() == static_cast<Eigen::Index>(r.test.samples());
}

bool write_png(const cv::Mat& img, const std::string& path, std::string& error) {
  std::vector<unsigned char> png;
  const int threads = static_cast<int>(std::clamp(std::thread::hardware_concurrency(), 1u, 4u));
  if (!encode_png(img, threads, png, error)) return false;
  return write_file_atomic(path, std::string(png.begin(), png.end()), error);
}

}  // namespace

bool write_plots(const AnalysisResult& r, const std::string& path, std::string& error) {
  if (!plottable(r)) {
    error = "nothing to plot";
    return false;
  }
  const int panel = 560;
  cv::Mat img(panel + 40, 3 * panel, CV_8UC3, kWhite);
  Eigen::VectorXd shown, model;
  without_centre(r, shown, model);
  double span = std::max(1e-3, shown.cwiseAbs().maxCoeff());
  double nominal_px = 0.36 * panel;
  double px_per_um = 0.25 * nominal_px / span;
  // The panels are drawn side by side at once, each into its own part of
  // the image (a view that clips what it draws to the panel): the measured
  // trace on a second thread, the residual and the sectors on this one.
  auto panel_view = [&](int k) { return img(cv::Rect(k * panel, 40, panel, panel)); };
  const cv::Rect own_area(0, 0, panel, panel);
  std::string measured_error;
  std::thread measured_panel([&] {
    try {
      cv::Mat view = panel_view(0);
      polar_panel(view, own_area, r, shown, &model, px_per_um, "measured and model", false);
    } catch (const cv::Exception& e) {
      measured_error = e.err;
    } catch (const std::exception& e) {  // nothing may leave a thread
      measured_error = e.what();
    }
  });
  double residual_span = std::max({1e-3, r.fit.residual_um.cwiseAbs().maxCoeff(), 3 * r.noise_floor_um});
  try {
    cv::Mat residual_view = panel_view(1), sector_view = panel_view(2);
    polar_panel(residual_view, own_area, r, r.fit.residual_um, nullptr, 0.25 * nominal_px / residual_span,
                "residual (measured - model)", true);
    sector_panel(sector_view, own_area, r);
  } catch (const cv::Exception& e) {
    measured_panel.join();
    error = "cannot draw the plot: " + e.err;
    return false;
  }
  measured_panel.join();
  if (!measured_error.empty()) {
    error = "cannot draw the plot: " + measured_error;
    return false;
  }
  char title[256];
  std::snprintf(title, sizeof title, "circdiag  R %.1f mm  F %.0f mm/min  %s", r.test.radius_mm, r.test.feed_mm_min,
                r.verdict.ok ? "OK" : "NOT OK");
  text(img, title, cv::Point(10, 28), 0.75, r.verdict.ok ? kModel : kCw, 2);
  return write_png(img, path, error);
}

bool write_series_plot(const std::vector<const AnalysisResult*>& tests,
                       const std::vector<std::string>& labels, const std::string& title,
                       const std::string& path, std::string& error) {
  for (const AnalysisResult* r : tests)
    if (!r || !plottable(*r)) {
      error = "nothing to plot";
      return false;
    }
  if (tests.empty() || labels.size() != tests.size()) {
    error = "nothing to plot";
    return false;
  }
  const int panel = 480;
  cv::Mat img(panel + 40, panel * static_cast<int>(tests.size()), CV_8UC3, kWhite);
  try {
    for (std::size_t k = 0; k < tests.size(); ++k) {
      const AnalysisResult& r = *tests[k];
      Eigen::VectorXd shown, model;
      without_centre(r, shown, model);
      const double span = std::max(1e-3, shown.cwiseAbs().maxCoeff());
      cv::Mat view = img(cv::Rect(static_cast<int>(k) * panel, 40, panel, panel));
      std::string label = labels[k];  // OpenCV's Hershey fonts draw ASCII only
      for (std::size_t at; (at = label.find("°")) != std::string::npos;)
        label.replace(at, std::string("°").size(), " deg");
      polar_panel(view, cv::Rect(0, 0, panel, panel), r, shown, &model, 0.25 * 0.36 * panel / span,
                  label, false);
    }
  } catch (const cv::Exception& e) {
    error = "cannot draw the plot: " + e.err;
    return false;
  }
  text(img, title, cv::Point(10, 28), 0.75, kDark, 2);
  return write_png(img, path, error);
}

bool write_polar_overlay(const CircleTest& first, const CircleTest& second, const std::string& first_label,
                         const std::string& second_label, const std::string& path, std::string& error) {
  if (first.samples() == 0 || second.samples() == 0) {
    error = "nothing to plot";
    return false;
  }
  const int size = 760;
  cv::Mat img(size + 40, size, CV_8UC3, kWhite);
  cv::Point2d c(size / 2.0, 40 + size / 2.0 + 10);
  const double nominal_px = 0.33 * size;
  double span = 1e-3;
  for (const CircleTest* t : {&first, &second})
    for (double v : t->radial_dev_um) span = std::max(span, std::fabs(v));
  const double px_per_um = 0.3 * nominal_px / span;
  cv::circle(img, c, static_cast<int>(nominal_px), kGrey, 1, cv::LINE_AA);
  double bar_um = nice(0.12 * nominal_px / px_per_um);
  for (int ring : {-1, 1})
    cv::circle(img, c, static_cast<int>(nominal_px + ring * bar_um * px_per_um), cv::Scalar(225, 225, 225), 1, cv::LINE_AA);
  cv::line(img, c + cv::Point2d(-nominal_px - 30, 0), c + cv::Point2d(nominal_px + 30, 0), cv::Scalar(225, 225, 225));
  cv::line(img, c + cv::Point2d(0, -nominal_px - 30), c + cv::Point2d(0, nominal_px + 30), cv::Scalar(225, 225, 225));
  text(img, axis_label(first, 0), c + cv::Point2d(nominal_px + 32, 5), 0.45);
  text(img, axis_label(first, 1), c + cv::Point2d(-10, -nominal_px - 34), 0.45);
  // before: light red (CCW) / light orange (CW); after: blue (CCW) / green (CW)
  const cv::Scalar colours[2][2] = {{cv::Scalar(120, 120, 240), cv::Scalar(80, 170, 250)},
                                    {cv::Scalar(200, 90, 20), cv::Scalar(40, 150, 40)}};
  const CircleTest* tests[2] = {&first, &second};
  const std::string labels[2] = {first_label, second_label};
  char buf[160];
  for (int k = 0; k < 2; ++k) {
    const CircleTest& t = *tests[k];
    for (int dir : {1, -1}) {
      std::vector<cv::Point> pts;
      for (std::size_t i = 0; i < t.samples(); i += 2) {
        if (t.dir[i] != dir) continue;
        double rad = nominal_px + px_per_um * t.radial_dev_um[i];
        pts.emplace_back(static_cast<int>(std::lround(c.x + rad * t.cos_theta[i])),
                         static_cast<int>(std::lround(c.y - rad * t.sin_theta[i])));
      }
      if (pts.size() > 1) cv::polylines(img, pts, false, colours[k][dir > 0 ? 0 : 1], k == 0 ? 1 : 2, cv::LINE_AA);
    }
    Iso230 iso = iso230_4(t);
    std::snprintf(buf, sizeof buf, "%s: G %.2f um (CCW %.2f, CW %.2f)", labels[k].c_str(), iso.G_bidirectional_um,
                  iso.ccw.G_um, iso.cw.G_um);
    int y = 72 + 24 * k;
    cv::line(img, cv::Point(14, y - 5), cv::Point(34, y - 5), colours[k][0], 2);
    cv::line(img, cv::Point(36, y - 5), cv::Point(56, y - 5), colours[k][1], 2);
    text(img, buf, cv::Point(64, y), 0.5);
  }
  text(img, "CCW / CW", cv::Point(14, 122), 0.42);
  int bar_px = static_cast<int>(std::lround(bar_um * px_per_um));
  cv::Point s0(15, size + 20);
  cv::line(img, s0, s0 + cv::Point(bar_px, 0), kDark, 2);
  std::snprintf(buf, sizeof buf, "%g um (rings at nominal +/- %g um)", bar_um, bar_um);
  text(img, buf, s0 + cv::Point(bar_px + 8, 5), 0.42);
  std::snprintf(buf, sizeof buf, "circdiag  before / after compensation  R %.1f mm  F %.0f mm/min", first.radius_mm,
                first.feed_mm_min);
  text(img, buf, cv::Point(10, 28), 0.65, kDark, 2);
  return write_png(img, path, error);
}

}  // namespace circdiag
