// The phase rotation behind the cyclic and vibration columns
// (effects::PhaseSeries): the same sin and cos as the C library's, to 1e-9,
// for small steps, large steps, steps that jitter in their last bits (sample
// times read from a CSV) and jumps.
#define BOOST_TEST_MODULE phase_series
#include <boost/test/unit_test.hpp>
#include <cmath>

#include "effects/effect_util.h"

using circdiag::effects::PhaseSeries;

namespace {

double worst_error(double w_rad_s, double dt_s, int rows, double jump_at = -1,
                   double jitter_s = 0) {
  PhaseSeries series;
  double worst = 0;
  unsigned noise = 12345;  // fixed
  for (int k = 0; k < rows; ++k) {
    // The sample times as a capture has them: k * dt rounded, the phase w * t
    // rounded, and optionally a clock jitter of up to jitter_s.
    noise = noise * 1103515245u + 12345u;
    double t = k * dt_s + jitter_s * ((noise >> 8) / 16777216.0 - 0.5);
    if (jump_at >= 0 && k >= jump_at) t += 0.1234;  // a gap in the capture
    const double phase = w_rad_s * t;
    double s, c;
    series.next(phase, s, c);
    worst = std::max({worst, std::fabs(s - std::sin(phase)), std::fabs(c - std::cos(phase))});
  }
  return worst;
}

}  // namespace

BOOST_AUTO_TEST_CASE(small_steps_follow_sin_and_cos) {
  BOOST_TEST(worst_error(2 * M_PI * 25, 1e-3, 100000) < 1e-9);  // 0.16 rad per row
}

BOOST_AUTO_TEST_CASE(large_steps_follow_sin_and_cos) {
  BOOST_TEST(worst_error(2 * M_PI * 300, 1e-3, 100000) < 1e-9);   // 1.9 rad per row
  BOOST_TEST(worst_error(2 * M_PI * 3000, 1e-4, 300000) < 1e-9);  // at 10 kHz, times up to 30 s
}

BOOST_AUTO_TEST_CASE(large_steps_that_jitter_follow_sin_and_cos) {
  // 1e-10 s of jitter moves a 1.9 rad step by up to 2e-7 rad.
  BOOST_TEST(worst_error(2 * M_PI * 300, 1e-3, 100000, -1, 1e-10) < 1e-9);
  // 1e-6 s moves it by 2e-3 rad: each row is then computed afresh.
  BOOST_TEST(worst_error(2 * M_PI * 300, 1e-3, 100000, -1, 1e-6) < 1e-9);
}

BOOST_AUTO_TEST_CASE(a_jump_in_the_phase_is_followed) {
  BOOST_TEST(worst_error(2 * M_PI * 300, 1e-3, 20000, 7777) < 1e-9);
  BOOST_TEST(worst_error(2 * M_PI * 25, 1e-3, 20000, 7777) < 1e-9);
}
