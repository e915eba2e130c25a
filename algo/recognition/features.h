// The paper's 16-sector features of an error circle (Du & Zhou 2015, §1–2):
// the trace of one run drawn as a CNC circle test shows it, its points Z_i
// and centre C, the "corners" |d_i - mean d| >= Δt, and per sector
// R_i = ΔR_i / R and cnt(i) = CNT(i) / CNT.
//
// Two paths reach the same numbers: from the samples (the run's radial
// deviation, resampled along the drawn curve the way a pixel chain samples
// it) and from a picture (algo/recognition/image.h: skeleton pixels). Both
// go through the canonical display below, so a feature does not depend on
// the circle's radius or the size of the error, only on its shape.
#pragma once
#include <array>
#include <string>
#include <vector>

#include "../circle_test.h"

namespace circdiag::recognition {

constexpr int kSectorCount = 16;
constexpr int kFeatureCount = 2 * kSectorCount;
// Layout: [R_1 .. R_16, cnt(1) .. cnt(16)], sector 1 starting at +X and
// the sectors following clockwise (as the display shows it, +Y up). In
// every plane "X" and "Y" here are the test's first and second axis (the
// circle test's angle runs from the first towards the second: DESIGN.md
// "Planes, arcs and traces"): in ZX sector 1 starts at +Z, and +X is up.
using FeatureVector = std::array<double, kFeatureCount>;

// The canonical display: the nominal circle of radius `nominal_radius_px`
// about the image centre; the radial deviation is magnified so that its
// largest absolute value (about the run's least-squares circle) reaches
// `band_px` off the nominal circle: the trace fills the band
// R0 ± band (here 300 ± 75 px, ±25 % of the radius).
struct DisplayGeometry {
  int image_px = 800;
  double center_px = 400;
  double nominal_radius_px = 300;
  double band_px = 75;
  // A trace whose largest deviation is below this is drawn at this scale
  // (a perfect machine's noise is not blown up to fill the band).
  double min_full_scale_um = 0.5;
  int angle_bins = 2048;  // the trace is drawn from this many angle bins per revolution
  // Denoising: the trace is smoothed (circular moving average) until its
  // noise, as drawn, is about this many pixels, over at most this many bins.
  double drawn_noise_px = 1.0;
  int max_smoothing_bins = 15;
};
const DisplayGeometry& display_geometry();

// Δt = corner_k · std(d): the corner threshold rule, with k chosen by the
// experiment of `circdiag evaluate` (cross-validated SVM accuracy over k;
// docs/recognition.md).
struct FeatureSettings {
  double corner_k = 1.0;
};
const FeatureSettings& feature_settings();

// The text that defines the features; stored in every model file and
// compared on load (a model trained on other features is refused).
std::string feature_definition();

// One run's radial deviation as the display draws it: `angle_bins` bins of
// equal angle (bin b centred at (b + 0.5) · 2π / bins, counter-clockwise
// from +X), the mean deviation of the samples in each bin, empty bins
// interpolated; centre offset and mean radius removed (least squares).
struct ErrorTrace {
  Direction direction = Direction::cw;
  double radius_mm = 0;             // nominal radius of the test
  std::vector<double> deviation_um; // one per angle bin
  double max_abs_deviation_um = 0;
};

// Width (odd, in bins) of the denoising moving average for a binned trace.
int smoothing_bins(const std::vector<double>& deviation_um);

// Builds the trace of run `run` (an index into test.runs). Returns false
// with a message when the run has too few samples.
bool trace_from_run(const CircleTest& test, std::size_t run, ErrorTrace& out, std::string& error);
// The run of the given direction, or -1.
int find_run(const CircleTest& test, Direction direction);

struct Point2 {
  double x = 0, y = 0;  // pixels, image convention (+y down)
};

// Pixels per µm of deviation the canonical display uses for this trace.
double canonical_px_per_um(double max_abs_deviation_um);

// The trace drawn as a closed polyline (one vertex per angle bin), image
// coordinates, with `px_per_um` magnification about the nominal circle.
std::vector<Point2> display_polyline(const ErrorTrace& trace, double px_per_um);

// Resamples a closed polyline at unit steps of max(|dx|, |dy|), the spacing
// of an 8-connected one-pixel skeleton of the same curve.
std::vector<Point2> resample_like_pixels(const std::vector<Point2>& polyline);

// Least-squares circle through points (algebraic fit, then Gauss-Newton on
// the geometric distance). Returns false when the points do not define one.
bool fit_circle(const std::vector<Point2>& points, Point2& centre, double& radius);

// Everything the feature computation found, for tables, images and tests.
struct FeatureDetail {
  Point2 centre;
  double mean_distance_px = 0;   // R
  double corner_threshold_px = 0;  // Δt
  int corner_count = 0;          // CNT
  std::array<int, kSectorCount> sector_points{}, sector_corners{};
  std::vector<double> distance_px;  // d_i
  std::vector<bool> is_corner;
  std::vector<int> sector_of;       // 0-based
};

// Sector (0..15) of a point at image offset (dx, dy) from the centre:
// clockwise angle from +X as displayed (image y grows downwards).
int sector_of_offset(double dx, double dy);

// The 32 features of a point set Z_i about its centre C (found by
// fit_circle). Returns false when there are too few points.
bool features_from_points(const std::vector<Point2>& points, const FeatureSettings& settings,
                          FeatureVector& out, FeatureDetail* detail, std::string& error);

// Sample path: trace -> canonical polyline -> pixel-like resampling -> features.
bool features_from_trace(const ErrorTrace& trace, const FeatureSettings& settings, FeatureVector& out,
                         FeatureDetail* detail, std::string& error);

// Features of both runs of a test (sample path).
struct RunFeatures {
  FeatureVector ccw{}, cw{};
};
bool features_from_test(const CircleTest& test, RunFeatures& out, std::string& error);

}  // namespace circdiag::recognition
