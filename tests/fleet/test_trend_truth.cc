// Trend truth (issue 17): a machine whose X backlash grows 0.05 µm/day,
// tested 60 times over 120 days through the whole path (simulated capture
// -> analysis -> JSON -> history ingest -> history trend), gets its slope
// within 20 % and the crossing of a 12 µm limit within 10 days of the
// truth; a machine without growth gets "no significant trend" in at least
// 95 of 100 seeds. And the robust line itself on exact data.
#define BOOST_TEST_MODULE trend_truth
#include <cmath>

#include "fleet_helpers.h"
#include "trend.h"

using namespace circdiag;
using namespace fleet_test;
namespace tt = boost::test_tools;

BOOST_AUTO_TEST_CASE(growing_backlash_slope_and_crossing_through_the_command_line) {
  const std::string dir = fresh_dir("trend_truth_growth");
  const double slope = 0.05, limit = 12;
  const auto history = machine_history(17, slope);
  for (std::size_t i = 0; i < history.size(); ++i) {
    const double t_s = kStart_s + history[i].day * 86400;
    write_text(dir + "/result-" + std::to_string(i) + ".json",
               simulated_result(history[i].true_backlash_um, 100 + static_cast<std::uint32_t>(i), "mill-7",
                                history::format_iso_time(t_s)));
  }
  Outcome ingest = run_circdiag("history ingest " + dir, dir);
  BOOST_REQUIRE_MESSAGE(ingest.exit_code == 0, ingest.err);
  Outcome trend = run_circdiag("history trend --db " + dir + "/history.db --machine mill-7 --effect backlash_x --limit 12 --json "
                           "--plot " + dir + "/trend.png", dir);
  BOOST_REQUIRE_MESSAGE(trend.exit_code == 0, trend.err);
  const JsonValue j = json_of(trend.out);
  BOOST_TEST(j.number_or("points", 0) == 60);
  BOOST_TEST(j.find("significant")->boolean);
  BOOST_TEST(j.number_or("slope_per_day", 0) == slope, tt::tolerance(0.20));
  BOOST_TEST(j.number_or("slope_u", 0) > 0);
  // The truth: 4 + 0.05 d = 12 at day 160.
  const double truth_s = kStart_s + (limit - 4) / slope * 86400;
  double crossing_s = 0;
  BOOST_REQUIRE(j.find("crossing")->is_string());
  BOOST_REQUIRE(history::parse_iso_time(j.find("crossing")->text, crossing_s));
  BOOST_TEST(std::fabs(crossing_s - truth_s) / 86400 <= 10.0);
  BOOST_TEST(j.number_or("crossing_u_days", -1) > 0);
  BOOST_TEST(j.number_or("crossing_u_days", 1e9) < 10);
  BOOST_TEST(j.number_or("outliers", 0) >= 1);  // the chips were seen and down-weighted
  BOOST_TEST(slurp(dir + "/trend.png").substr(1, 3) == "PNG");
  BOOST_TEST_MESSAGE("growth: slope " << j.number_or("slope_per_day", 0) << " +- " << j.number_or("slope_u", 0)
                                      << " um/day, crossing " << j.find("crossing")->text << " +- "
                                      << j.number_or("crossing_u_days", 0) << " d (truth "
                                      << history::format_iso_time(truth_s, true) << ")");
}

BOOST_AUTO_TEST_CASE(steady_machine_shows_no_significant_trend_in_95_of_100_seeds) {
  int quiet = 0;
  for (std::uint32_t seed = 1; seed <= 100; ++seed) {
    const auto history = machine_history(1000 + seed, 0.0);
    std::vector<TrendPoint> points;
    for (std::size_t i = 0; i < history.size(); ++i) {
      const auto fitted = fitted_value(
          simulated_analysis(history[i].true_backlash_um, seed * 1000 + static_cast<std::uint32_t>(i), "m", ""),
          "backlash_x");
      BOOST_REQUIRE(fitted.has_value());
      points.push_back({kStart_s + history[i].day * 86400, *fitted});
    }
    const Trend t = fit_trend(points, 12);
    quiet += t.significant ? 0 : 1;
    BOOST_TEST((!t.has_crossing || t.significant));
  }
  BOOST_TEST_MESSAGE("no significant trend in " << quiet << " of 100 seeds");
  BOOST_TEST(quiet >= 95);
}

BOOST_AUTO_TEST_CASE(robust_line_on_exact_data_and_against_outliers) {
  std::vector<TrendPoint> points;
  for (int d = 0; d < 50; ++d) points.push_back({kStart_s + d * 86400.0, 2.0 + 0.1 * d + 1e-3 * std::sin(d)});
  const Trend clean = fit_trend(points, 10);
  BOOST_TEST(clean.slope_per_day == 0.1, tt::tolerance(1e-3));
  BOOST_TEST(clean.significant);
  // 2 + 0.1 d = 10 at day 80.
  BOOST_TEST((clean.crossing_s - kStart_s) / 86400 == 80.0, tt::tolerance(1e-3));
  // Eight tests 20 µm high: least squares would tilt; the robust line stays.
  for (int k = 40; k < 48; ++k) points[static_cast<std::size_t>(k)].value += 20;
  const Trend dirty = fit_trend(points, 10);
  BOOST_TEST(dirty.slope_per_day == 0.1, tt::tolerance(0.02));
  BOOST_TEST(dirty.outliers >= 8u);
  // Falling values never cross a limit of |value| they move away from;
  // too few points make no trend.
  std::vector<TrendPoint> falling;
  for (int d = 0; d < 20; ++d) falling.push_back({kStart_s + d * 86400.0, 8.0 - 0.1 * d + 0.01 * std::cos(d)});
  const Trend f = fit_trend(falling, 10);
  BOOST_TEST(f.significant);
  BOOST_TEST(!f.has_crossing);
  BOOST_TEST(!fit_trend({points[0], points[1]}, 10).fitted);
  BOOST_TEST(!fit_trend({points[0], points[0], points[0]}, 10).fitted);  // one time only
}
