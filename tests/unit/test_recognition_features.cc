// Corners and sector features on synthetic traces whose answer is known by
// construction: a step of known size in a known sector, a spike at a known
// angle; and the sector numbering itself.
#define BOOST_TEST_MODULE recognition_features
#include <boost/test/unit_test.hpp>

#include <cmath>

#include "recognition/features.h"

using namespace circdiag;
using namespace circdiag::recognition;

namespace {
constexpr double kPi = 3.14159265358979323846;

// A trace (one value per display angle bin) from a function of the
// clockwise display angle in degrees.
template <class F>
ErrorTrace synthetic(F deviation_of_cw_deg) {
  ErrorTrace t;
  t.direction = Direction::cw;
  t.radius_mm = 50;
  const int bins = display_geometry().angle_bins;
  t.deviation_um.resize(bins);
  for (int b = 0; b < bins; ++b) {
    double ccw_deg = (b + 0.5) * 360.0 / bins;
    double cw_deg = std::fmod(360.0 - ccw_deg, 360.0);
    t.deviation_um[b] = deviation_of_cw_deg(cw_deg);
    t.max_abs_deviation_um = std::max(t.max_abs_deviation_um, std::fabs(t.deviation_um[b]));
  }
  return t;
}
}  // namespace

BOOST_AUTO_TEST_CASE(sectors_run_clockwise_from_plus_x) {
  // Image coordinates: +y is down, so a small +dy is just clockwise of +X as displayed.
  BOOST_TEST(sector_of_offset(1.0, 0.01) == 0);
  BOOST_TEST(sector_of_offset(1.0, -0.01) == 15);
  BOOST_TEST(sector_of_offset(0.0, 1.0) == 4);    // 90° clockwise: -Y on the display
  BOOST_TEST(sector_of_offset(-1.0, -0.01) == 8);  // just past 180° clockwise
  BOOST_TEST(sector_of_offset(-0.01, -1.0) == 11); // just before 270° clockwise (+Y on the display)
  BOOST_TEST(sector_of_offset(std::cos(kPi / 8 + 0.01), std::sin(kPi / 8 + 0.01)) == 1);
}

BOOST_AUTO_TEST_CASE(step_in_sectors_5_and_13) {
  // +4 µm over the inner part of sector 5 (clockwise 92°..110.5°) and of the
  // opposite sector 13 (so the least-squares centre stays put), zero
  // elsewhere: on the display the full band, 75 px, outwards.
  const double step_um = 4.0;
  auto in_step = [](double cw) { return (cw > 92 && cw < 110.5) || (cw > 272 && cw < 290.5); };
  ErrorTrace t = synthetic([&](double cw) { return in_step(cw) ? step_um : 0.0; });
  FeatureVector f;
  FeatureDetail d;
  std::string error;
  BOOST_REQUIRE_MESSAGE(features_from_trace(t, feature_settings(), f, &d, error), error);
  BOOST_TEST(std::fabs(d.centre.x - 400) < 0.5);
  BOOST_TEST(std::fabs(d.centre.y - 400) < 0.5);
  // Every corner lies in sectors 5 and 13 (indices 4, 12), half in each.
  BOOST_TEST(d.corner_count > 0);
  BOOST_TEST(f[kSectorCount + 4] == 0.5, boost::test_tools::tolerance(0.02));
  BOOST_TEST(f[kSectorCount + 12] == 0.5, boost::test_tools::tolerance(0.02));
  for (int s = 0; s < kSectorCount; ++s)
    if (s != 4 && s != 12) BOOST_TEST(f[kSectorCount + s] == 0.0);
  // R_5 = R_13; the flat sectors all equal (300 px - R) / R; the step sector's
  // mean radius by arc length: 18.5° at 375 px, 4° at 300 px and the two
  // 75 px radial edges at 337.5 px on average.
  const double band = display_geometry().band_px, r0 = display_geometry().nominal_radius_px;
  const double deg = kPi / 180;
  double w_up = 18.5 * deg * (r0 + band), w_flat = 4 * deg * r0, w_edge = 2 * band;
  double mean5 = (w_up * (r0 + band) + w_flat * r0 + w_edge * (r0 + band / 2)) / (w_up + w_flat + w_edge);
  double expected = (mean5 - r0) / d.mean_distance_px;
  double flat = (r0 - d.mean_distance_px) / d.mean_distance_px;
  BOOST_TEST_MESSAGE("R_5 = " << f[4] << ", R_13 = " << f[12] << ", flat " << flat << "; R_5 - flat = "
                              << f[4] - flat << ", expected " << expected);
  BOOST_TEST(std::fabs(f[4] - f[12]) < 0.003);
  BOOST_TEST(std::fabs((f[4] - flat) - expected) < 0.05 * expected);
  for (int s = 0; s < kSectorCount; ++s)
    if (s != 4 && s != 12) BOOST_TEST(std::fabs(f[s] - flat) < 0.004);
  // The trace's size does not matter (canonical display): 10x larger, same features.
  ErrorTrace t10 = synthetic([&](double cw) { return in_step(cw) ? 10 * step_um : 0.0; });
  FeatureVector f10;
  BOOST_REQUIRE(features_from_trace(t10, feature_settings(), f10, nullptr, error));
  for (int i = 0; i < kFeatureCount; ++i) BOOST_TEST(f10[i] == f[i], boost::test_tools::tolerance(1e-9));
}

BOOST_AUTO_TEST_CASE(spike_at_200_degrees) {
  // A narrow outward spike (Gaussian, σ 0.5°) at 200° clockwise: sector 9.
  ErrorTrace t = synthetic([](double cw) { return 6.0 * std::exp(-0.5 * std::pow((cw - 200.0) / 0.5, 2)); });
  FeatureVector f;
  FeatureDetail d;
  std::string error;
  BOOST_REQUIRE_MESSAGE(features_from_trace(t, feature_settings(), f, &d, error), error);
  BOOST_TEST(d.corner_count > 0);
  BOOST_TEST(f[kSectorCount + 8] == 1.0, boost::test_tools::tolerance(1e-12));
  // Its sector's mean radius stands out; all others are about equal.
  for (int s = 0; s < kSectorCount; ++s)
    if (s != 8) BOOST_TEST(f[8] > f[s] + 0.005);
  // The same spike inward is found at the same place.
  ErrorTrace in = synthetic([](double cw) { return -6.0 * std::exp(-0.5 * std::pow((cw - 200.0) / 0.5, 2)); });
  BOOST_REQUIRE(features_from_trace(in, feature_settings(), f, &d, error));
  BOOST_TEST(f[kSectorCount + 8] == 1.0, boost::test_tools::tolerance(1e-12));
}

BOOST_AUTO_TEST_CASE(corner_threshold_is_k_times_std) {
  ErrorTrace t = synthetic([](double cw) { return 3.0 * std::cos(2 * cw * kPi / 180); });
  FeatureVector f;
  FeatureDetail d;
  std::string error;
  BOOST_REQUIRE(features_from_trace(t, feature_settings(), f, &d, error));
  double mean = 0, var = 0;
  for (double v : d.distance_px) mean += v;
  mean /= d.distance_px.size();
  for (double v : d.distance_px) var += (v - mean) * (v - mean);
  double sd = std::sqrt(var / d.distance_px.size());
  BOOST_TEST(d.corner_threshold_px == feature_settings().corner_k * sd, boost::test_tools::tolerance(1e-9));
  int corners = 0;
  for (std::size_t i = 0; i < d.distance_px.size(); ++i) {
    bool expect = std::fabs(d.distance_px[i] - mean) >= d.corner_threshold_px;
    BOOST_TEST(d.is_corner[i] == expect);
    corners += expect;
  }
  BOOST_TEST(corners == d.corner_count);
  // cos 2θ: the four lobes at 0°, 90°, 180°, 270° hold the corners, equally.
  double s = 0;
  for (int k = 0; k < kSectorCount; ++k) s += f[kSectorCount + k];
  BOOST_TEST(s == 1.0, boost::test_tools::tolerance(1e-9));
}

BOOST_AUTO_TEST_CASE(pixel_chain_of_a_circle) {
  // A plain circle of radius 300 px: its chain has about as many pixels as an
  // 8-connected circle (8·r/√2 ≈ 1697), every one within a pixel of the curve.
  ErrorTrace t = synthetic([](double) { return 0.0; });
  std::vector<Point2> chain = resample_like_pixels(display_polyline(t, 1.0));
  BOOST_TEST(chain.size() > 1650u);
  BOOST_TEST(chain.size() < 1760u);
  Point2 c;
  double r = 0;
  BOOST_REQUIRE(fit_circle(chain, c, r));
  BOOST_TEST(std::fabs(r - 300) < 0.5);
  BOOST_TEST(std::fabs(c.x - 400) < 0.5);
  BOOST_TEST(std::fabs(c.y - 400) < 0.5);
}
