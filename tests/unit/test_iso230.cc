// ISO 230-4 figures checked against values computed independently here: an
// exact (Kasa) least-squares circle through each run's measured points,
// distances to its centre, and the hysteresis from the two runs' radii
// compared angle by angle.
#define BOOST_TEST_MODULE iso230_4
#include <boost/test/unit_test.hpp>
#include <cmath>

#include "analysis.h"
#include "sim_machine.h"
#include "simulator.h"

using namespace circdiag;

namespace {
struct Circle {
  double cx, cy, r;
};
// Algebraic least-squares circle: x² + y² + D x + E y + F = 0.
Circle kasa(const Trajectory& t, const std::vector<std::size_t>& idx) {
  Eigen::MatrixXd a(idx.size(), 3);
  Eigen::VectorXd b(idx.size());
  for (std::size_t i = 0; i < idx.size(); ++i) {
    double x = t.x_fb_mm[idx[i]], y = t.y_fb_mm[idx[i]];
    a.row(static_cast<Eigen::Index>(i)) << x, y, 1;
    b(static_cast<Eigen::Index>(i)) = -(x * x + y * y);
  }
  Eigen::Vector3d s = a.colPivHouseholderQr().solve(b);
  double cx = -s(0) / 2, cy = -s(1) / 2;
  return {cx, cy, std::sqrt(cx * cx + cy * cy - s(2))};
}
}  // namespace

BOOST_AUTO_TEST_CASE(iso_figures_match_an_independent_computation) {
  std::string err;
  SimOptions sim;
  sim.radius_mm = 40;
  sim.feed_mm_min = 1200;
  sim.noise_um = 0.05;
  sim.center_x_mm = 10;
  sim.center_y_mm = -20;
  Trajectory traj = simulated_machine("backlash_x=6,squareness=30,servo_mismatch=0.5,center.x=12,center.y=-7", sim);
  AnalysisOptions opt;
  AnalysisResult r;
  BOOST_REQUIRE_MESSAGE(analyze(traj, opt, r, err), err);
  BOOST_TEST(r.test.radius_mm == 40.0, boost::test_tools::tolerance(1e-6));
  BOOST_TEST(r.test.center_x_mm == 10.0, boost::test_tools::tolerance(1e-6));
  BOOST_TEST(r.test.feed_mm_min == 1200.0, boost::test_tools::tolerance(1e-3));

  std::vector<std::size_t> both;
  std::array<double, 2> g{}, fmax{}, fmin{};
  std::array<std::vector<double>, 2> radius_at_deg{std::vector<double>(360, 0), std::vector<double>(360, 0)};
  std::array<std::vector<int>, 2> count{std::vector<int>(360, 0), std::vector<int>(360, 0)};
  for (const Run& run : r.test.runs) {
    std::vector<std::size_t> idx;
    for (std::size_t k = run.begin; k < run.end; ++k) idx.push_back(k);
    both.insert(both.end(), idx.begin(), idx.end());
    Circle c = kasa(traj, idx);
    double hi = -1e9, lo = 1e9;
    for (std::size_t k : idx) {
      double d_um = (std::hypot(traj.x_fb_mm[k] - c.cx, traj.y_fb_mm[k] - c.cy) - 40.0) * 1000;
      hi = std::max(hi, d_um);
      lo = std::min(lo, d_um);
    }
    int d = run.direction == Direction::ccw ? 0 : 1;
    g[d] = hi - lo;
    fmax[d] = hi;
    fmin[d] = lo;
  }
  Circle common = kasa(traj, both);
  double hi = -1e9, lo = 1e9;
  for (const Run& run : r.test.runs)
    for (std::size_t k = run.begin; k < run.end; ++k) {
      double d_um = (std::hypot(traj.x_fb_mm[k] - common.cx, traj.y_fb_mm[k] - common.cy) - 40.0) * 1000;
      hi = std::max(hi, d_um);
      lo = std::min(lo, d_um);
      double ang = std::atan2(traj.y_cmd_mm[k] - 10 * 0 - (-20), traj.x_cmd_mm[k] - 10) * 180 / M_PI;
      int bin = static_cast<int>(ang < 0 ? ang + 360 : ang) % 360;
      int d = run.direction == Direction::ccw ? 0 : 1;
      radius_at_deg[d][bin] += d_um;
      count[d][bin]++;
    }
  double h = 0;
  for (int b = 0; b < 360; ++b)
    if (count[0][b] && count[1][b])
      h = std::max(h, std::fabs(radius_at_deg[0][b] / count[0][b] - radius_at_deg[1][b] / count[1][b]));

  const double tol_um = 0.05;  // linearised centre fit vs exact circle fit
  BOOST_TEST(std::fabs(r.iso.ccw.G_um - g[0]) < tol_um, r.iso.ccw.G_um << " vs " << g[0]);
  BOOST_TEST(std::fabs(r.iso.cw.G_um - g[1]) < tol_um, r.iso.cw.G_um << " vs " << g[1]);
  BOOST_TEST(std::fabs(r.iso.ccw.F_max_um - fmax[0]) < tol_um);
  BOOST_TEST(std::fabs(r.iso.ccw.F_min_um - fmin[0]) < tol_um);
  BOOST_TEST(std::fabs(r.iso.cw.F_max_um - fmax[1]) < tol_um);
  BOOST_TEST(std::fabs(r.iso.cw.F_min_um - fmin[1]) < tol_um);
  BOOST_TEST(std::fabs(r.iso.G_bidirectional_um - (hi - lo)) < tol_um, r.iso.G_bidirectional_um << " vs " << hi - lo);
  BOOST_TEST(std::fabs(r.iso.H_um - h) < tol_um, r.iso.H_um << " vs " << h);
  // Backlash of 6 µm makes the two runs differ by about that much at the X reversals.
  BOOST_TEST(r.iso.H_um > 4.0);
  // Least-squares centres do not minimise max-min, so per-run G may exceed the common one slightly.
  BOOST_TEST(r.iso.G_bidirectional_um >= std::max(r.iso.ccw.G_um, r.iso.cw.G_um) - 0.05);
}

BOOST_AUTO_TEST_CASE(a_large_setup_offset_makes_no_false_ellipse) {
  // A ballbar or ring set up 0.58 mm off the commanded centre: the distance
  // to the nominal centre would carry offset²/4R = 1.7 µm of cos 2θ (a false
  // 68 ppm scale mismatch); about the measured centre it carries none.
  std::string err;
  SimOptions sim;
  sim.seed = 2;
  Trajectory traj = simulated_machine("center=500,center.y=-300", sim);
  AnalysisOptions opt;
  AnalysisResult r;
  BOOST_REQUIRE_MESSAGE(analyze(traj, opt, r, err), err);
  BOOST_TEST(std::fabs(*fitted_value(r, "scale_mismatch")) < 2.0);  // ppm
  BOOST_TEST(std::fabs(*fitted_value(r, "squareness")) < 2.0);      // µrad
  BOOST_TEST(std::fabs(r.fit.effects.front().params.at("x") - 500) < 0.3);
  BOOST_TEST(std::fabs(r.fit.effects.front().params.at("y") + 300) < 0.3);
  BOOST_TEST(r.fit.residual_rms_um <= 1.5 * r.noise_floor_um);
}
