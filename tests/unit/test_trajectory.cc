// Reading trajectories: the CSV of DESIGN.md (any column order, comments),
// halsampler output (with and without its sample number), and the round
// trip through the writer; run detection ignores lead-in, dwell and rapids.
#define BOOST_TEST_MODULE trajectory
#include <boost/test/unit_test.hpp>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>
#include <sstream>

#include "circle_test.h"
#include "simulator.h"
#include "trajectory.h"

using namespace circdiag;

BOOST_AUTO_TEST_CASE(csv_columns_in_any_order_with_comments) {
  Trajectory t;
  std::string err;
  BOOST_REQUIRE_MESSAGE(parse_trajectory("# a comment\ny_fb, x_fb ,t,y_cmd,x_cmd\n4,3,0.5,2,1\n# mid\n8,7,0.6,6,5\n", t, err), err);
  BOOST_TEST(t.size() == 2u);
  BOOST_TEST(t.t_s[0] == 0.5);
  BOOST_TEST(t.x_cmd_mm[1] == 5.0);
  BOOST_TEST(t.y_fb_mm[0] == 4.0);
}

BOOST_AUTO_TEST_CASE(halsampler_output_with_and_without_sample_number) {
  Trajectory a, b;
  std::string err;
  BOOST_REQUIRE_MESSAGE(parse_trajectory("0.001 1.5 2.5 1.49 2.51\n0.002 1.6 2.6 1.59 2.61\n", a, err), err);
  BOOST_TEST(a.size() == 2u);
  BOOST_TEST(a.x_fb_mm[1] == 1.59);
  BOOST_REQUIRE_MESSAGE(parse_trajectory("17 0.001 1.5 2.5 1.49 2.51\n18 0.002 1.6 2.6 1.59 2.61\n", b, err), err);
  BOOST_TEST(b.t_s[1] == 0.002);
  BOOST_TEST(b.y_fb_mm[0] == 2.51);
  BOOST_TEST(!parse_trajectory("0.001 1.5 2.5\n", b, err));
}

BOOST_AUTO_TEST_CASE(round_trip_through_the_csv_writer) {
  Trajectory t, back;
  std::string err;
  SimOptions o;
  o.radius_mm = 20;
  o.feed_mm_min = 3000;
  BOOST_REQUIRE(simulate(o, {}, t, err));
  BOOST_REQUIRE(write_trajectory_csv("roundtrip.csv", t, err));
  BOOST_REQUIRE_MESSAGE(load_trajectory("roundtrip.csv", back, err), err);
  BOOST_REQUIRE(back.size() == t.size());
  double worst = 0;
  for (std::size_t i = 0; i < t.size(); ++i) worst = std::max(worst, std::fabs(back.x_fb_mm[i] - t.x_fb_mm[i]));
  BOOST_TEST(worst < 1e-6);  // 0.1 nm in the file
}

BOOST_AUTO_TEST_CASE(runs_found_from_the_commanded_path_only) {
  Trajectory t;
  std::string err;
  SimOptions o;
  o.radius_mm = 30;
  o.feed_mm_min = 1800;
  o.center_x_mm = 100;
  o.center_y_mm = -40;
  BOOST_REQUIRE(simulate(o, {}, t, err));
  CircleTest c;
  BOOST_REQUIRE_MESSAGE(find_circle_test(t, c, err), err);
  BOOST_REQUIRE(c.runs.size() == 2u);
  BOOST_TEST((c.runs[0].direction == Direction::ccw));
  BOOST_TEST((c.runs[1].direction == Direction::cw));
  for (const Run& r : c.runs) {
    BOOST_TEST(r.span_deg > 359.0);
    BOOST_TEST(r.span_deg <= 360.0);
    // Every sample of a run is on the circle at the programmed feed: no ramp, no rapid, no dwell.
    for (std::size_t k = r.begin; k < r.end; ++k) {
      double v = std::hypot(c.vx_cmd_mm_s[k], c.vy_cmd_mm_s[k]) * 60;
      BOOST_TEST(std::fabs(v - 1800) < 1800 * 0.02);
      BOOST_TEST(std::fabs(std::hypot(t.x_cmd_mm[k] - 100, t.y_cmd_mm[k] + 40) - 30) < 1e-3);
    }
  }
  BOOST_TEST(c.center_x_mm == 100.0, boost::test_tools::tolerance(1e-9));
  BOOST_TEST(c.radius_mm == 30.0, boost::test_tools::tolerance(1e-9));
  BOOST_TEST(c.lag_s * 1000 == 19.5, boost::test_tools::tolerance(0.02));  // the simulator's discrete 20 ms loop
}

// The reader's fast path for plain decimals must give the very double that
// strtod gives (the correctly rounded one), and hand everything else
// (exponents, long mantissas, signs) to the general parser.
BOOST_AUTO_TEST_CASE(numbers_read_exactly_as_strtod_reads_them) {
  std::vector<std::string> fields = {"0",          "-0.0000000", "+1.5",      "123.4567891", "-99999.9999999",
                                     "0.000000001", ".5",        "7.",        "1e-3",        "-2.5E2",
                                     "12345678901234567890.5",   "0.12345678901234567", "999999999999999"};
  unsigned long long state = 12345;  // fixed seed
  for (int i = 0; i < 20000; ++i) {
    state = state * 6364136223846793005ULL + 1442695040888963407ULL;
    const double v = (static_cast<double>(state >> 11) / 9007199254740992.0 - 0.5) * std::pow(10.0, i % 9);
    char buf[64];
    std::snprintf(buf, sizeof buf, i % 3 == 0 ? "%.7f" : (i % 3 == 1 ? "%.6f" : "%.3f"), v);
    fields.push_back(buf);
  }
  std::string text = "t,x_cmd,y_cmd,x_fb,y_fb\n";
  for (std::size_t i = 0; i < fields.size(); ++i)
    text += std::to_string(i + 1) + "," + fields[i] + ",0,0,0\n";
  Trajectory t;
  std::string err;
  BOOST_REQUIRE_MESSAGE(parse_trajectory(text, t, err), err);
  BOOST_REQUIRE(t.size() == fields.size());
  int mismatches = 0;
  for (std::size_t i = 0; i < fields.size(); ++i) {
    const double want = std::strtod(fields[i].c_str(), nullptr);
    if (std::memcmp(&want, &t.x_cmd_mm[i], sizeof want) != 0 && mismatches++ < 5)
      BOOST_ERROR("'" << fields[i] << "' read as " << t.x_cmd_mm[i] << ", strtod gives " << want);
  }
  BOOST_TEST(mismatches == 0);
}
