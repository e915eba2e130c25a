// The coverage count of the uncertainty calibrations (test_uncertainty.cc,
// test_series_calibration.cc): per reported value, how often the truth lies
// within ±2u of the fitted value and the mean (error/u)², and the table of
// both that the tests print (docs/uncertainty.md, docs/series.md).
#pragma once
#include <boost/test/unit_test.hpp>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <string>

namespace coverage {

struct Tally {
  int cases = 0, within = 0;
  double sum_z2 = 0;  // mean (error/u)^2: 1 when u is right
};

// One case of `param`: a phase's error is taken modulo a turn; a u that is
// not finite (or 0) counts as outside, with (error/u)² capped at 100.
inline void count(Tally& t, const std::string& param, double value, double truth, double u) {
  double error = value - truth;
  if (param == "phase_rad") error = std::remainder(error, 2 * 3.14159265358979323846);
  ++t.cases;
  t.within += std::isfinite(u) && std::fabs(error) <= 2 * u ? 1 : 0;
  t.sum_z2 += std::isfinite(u) && u > 0 ? std::min(100.0, error * error / (u * u)) : 100.0;
}

// The Markdown table of the tally, its first column headed `what`.
inline void print_table(const std::map<std::string, Tally>& tally, const std::string& what) {
  BOOST_TEST_MESSAGE("| " << what << " | cases | truth within ±2u | mean (error/u)² |");
  BOOST_TEST_MESSAGE("|---|---:|---:|---:|");
  for (const auto& [name, t] : tally) {
    char line[160];
    std::snprintf(line, sizeof line, "| %s | %d | %.1f %% | %.2f |", name.c_str(), t.cases,
                  100.0 * t.within / t.cases, t.sum_z2 / t.cases);
    BOOST_TEST_MESSAGE(line);
  }
}

}  // namespace coverage
