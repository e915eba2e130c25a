// Reading trajectories: the CSV of DESIGN.md (any column order, comments),
// halsampler output (with and without its sample number), and the round
// trip through the writer; run detection ignores lead-in, dwell and rapids.
#define BOOST_TEST_MODULE trajectory
#include <boost/test/unit_test.hpp>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <string>
#include <vector>
#include <unistd.h>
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

BOOST_AUTO_TEST_CASE(utf8_comments_are_text_control_bytes_and_utf8_numbers_are_not) {
  Trajectory t;
  std::string err;
  // A machine's name with umlauts, a dash and a µ in comment lines
  BOOST_REQUIRE_MESSAGE(parse_trajectory("# Fr\xC3\xA4se 7 \xE2\x80\x94 Halle 2, \xC2\xB5m\nt,x_cmd,y_cmd,x_fb,y_fb\n"
                                         "0.5,1,2,3,4\n# sp\xC3\xA4ter\n0.6,5,6,7,8\n", t, err), err);
  BOOST_TEST(t.size() == 2u);
  BOOST_TEST(t.x_fb_mm[1] == 7.0);
  // a NUL or an escape is binary; a non-ASCII byte in a row is not a number
  BOOST_TEST(!parse_trajectory(std::string("t,x_cmd,y_cmd,x_fb,y_fb\n0.5,1,2,3,4\n0.6,5\0,6,7,8\n", 49), t, err));
  BOOST_TEST(err.find("binary") != std::string::npos, err);
  BOOST_TEST(!parse_trajectory("t,x_cmd,y_cmd,x_fb,y_fb\n0.5,1,2,3,4\n0.6,5\xC2\xB5,6,7,8\n", t, err));
  BOOST_TEST(err.find("line 3") != std::string::npos, err);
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
  // In the temp folder, not wherever the test happens to run.
  const std::string path =
      (std::filesystem::temp_directory_path() / ("circdiag-roundtrip-" + std::to_string(::getpid()) + ".csv")).string();
  BOOST_REQUIRE(write_trajectory_csv(path, t, err));
  BOOST_REQUIRE_MESSAGE(load_trajectory(path, back, err), err);
  std::filesystem::remove(path);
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

// Files over 1 MB are read in two halves on two threads: the rows come back
// whole and in order, and an error in the second half names its line in the
// file, as the one-thread reader did.
BOOST_AUTO_TEST_CASE(large_file_read_in_halves_keeps_rows_and_line_numbers) {
  std::string text = "# a comment\nt,x_cmd,y_cmd,x_fb,y_fb\n";
  const int rows = 40000;  // ~1.6 MB
  char buf[128];
  for (int i = 0; i < rows; ++i) {
    std::snprintf(buf, sizeof buf, "%.6f,%.7f,%.7f,%.7f,%.7f\n", 0.001 * (i + 1), 0.5 * i, -0.25 * i, 1e-3 * i, 7.0);
    text += buf;
  }
  BOOST_REQUIRE(text.size() > (1u << 20));
  Trajectory t;
  std::string err;
  BOOST_REQUIRE_MESSAGE(parse_trajectory(text, t, err), err);
  BOOST_REQUIRE(t.size() == static_cast<std::size_t>(rows));
  for (int i = 0; i < rows; i += 997) {
    BOOST_TEST(t.t_s[i] == std::strtod(std::to_string(0.001 * (i + 1)).c_str(), nullptr));
    BOOST_TEST(t.x_cmd_mm[i] == 0.5 * i);
  }
  // Row 35 000 (line 35 002: a comment and a header come first) broken, far in the second half.
  std::string broken = text;
  std::size_t at = 0;
  for (int line = 1; line < 35002; ++line) at = broken.find('\n', at) + 1;
  broken.replace(at, broken.find('\n', at) - at, "35.0,1,2,x,4");
  BOOST_TEST(!parse_trajectory(broken, t, err));
  BOOST_TEST(err == "line 35002: column 'x_fb' is not a finite number ('x')");
  // Time that stops increasing in the second half.
  std::string stalled = text;
  at = 0;
  for (int line = 1; line < 30002; ++line) at = stalled.find('\n', at) + 1;
  stalled.replace(at, stalled.find('\n', at) - at, "1.0,1,2,3,4");
  BOOST_TEST(!parse_trajectory(stalled, t, err));
  BOOST_TEST(err == "line 30002: time 1.0 does not increase");
  // And around the middle of the rows' bytes, where the halves meet.
  const std::size_t body = text.find('\n', text.find("t,x_cmd")) + 1;
  int middle_line = 1;
  for (std::size_t p = 0; p < body + (text.size() - body) / 2; p = text.find('\n', p) + 1) ++middle_line;
  for (int line = middle_line - 3; line <= middle_line + 3; ++line) {
    std::string joined = text;
    at = 0;
    for (int l = 1; l < line; ++l) at = joined.find('\n', at) + 1;
    joined.replace(at, joined.find('\n', at) - at, "0.0005,1,2,3,4");
    BOOST_TEST(!parse_trajectory(joined, t, err));
    BOOST_TEST(err == "line " + std::to_string(line) + ": time 0.0005 does not increase");
  }
}
