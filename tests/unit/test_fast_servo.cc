// A fast servo's capture (10 kHz): the suggestion search scores candidates
// on rows 1 ms apart where the effect's signature allows it, and fits the
// value found on every row. What a user checks: the hidden effect is still
// found, ranked first and sized right, and the search falls back to every
// row where the thinned rows would not resolve the signature.
#define BOOST_TEST_MODULE fast_servo
#include <boost/test/unit_test.hpp>
#include <cmath>

#include "analysis.h"
#include "simulator.h"

using namespace circdiag;

namespace {

struct Capture {
  Trajectory traj;
  CircleTest test;
};

Capture simulated(double servo_hz, const std::string& inject) {
  EffectValues values;
  std::string err;
  BOOST_REQUIRE_MESSAGE(parse_effect_values(inject, values, err), err);
  SimOptions o;
  o.radius_mm = 40;
  o.feed_mm_min = 3000;
  o.servo_hz = servo_hz;
  o.seed = 11;  // fixed
  Capture c;
  BOOST_REQUIRE_MESSAGE(simulate(o, values, c.traj, err), err);
  BOOST_REQUIRE_MESSAGE(find_circle_test(c.traj, c.test, err), err);
  return c;
}

FitResult default_fit(const FitContext& ctx) {
  std::vector<ModelTerm> terms;
  bool all = false;
  std::string err;
  BOOST_REQUIRE(parse_model_terms("default", terms, all, err));
  FitResult fit = fit_model(ctx, terms);
  BOOST_REQUIRE(fit.status == FitStatus::ok);
  return fit;
}

}  // namespace

BOOST_AUTO_TEST_CASE(hidden_cyclic_error_found_on_thinned_rows_and_sized_on_all) {
  Capture c = simulated(10000, "backlash_x=5,cyclic_y=2,cyclic_y.pitch_mm=8");
  FitContext ctx{c.traj, c.test};
  FitResult fit = default_fit(ctx);
  ModelExtender extender(ctx, fit);
  BOOST_REQUIRE(extender.ready());
  // The cyclic error's candidates (pitches of several mm at 50 mm/s) allow rows 1 ms apart: every 10th row.
  const Effect* cyclic = find_effect("cyclic_y");
  BOOST_TEST(extender.search_stride(*cyclic, {4.0, 8.0, 16.0}) == 10);
  // A reversal spike of 1 ms does not: every row.
  BOOST_TEST(extender.search_stride(*find_effect("reversal_spike_x"), {1.0, 25.0}) == 1);
  FittedEffect found;
  double residual_rms_um = 0;
  BOOST_REQUIRE(extender.try_add({"cyclic_y", false, 0}, found, residual_rms_um));
  BOOST_TEST(found.params.at("pitch_mm") == 8.0, boost::test_tools::tolerance(0.01));
  BOOST_TEST(found.params.at("um") == 2.0, boost::test_tools::tolerance(0.05));
  // With it, the residual is at the sensor noise.
  BOOST_TEST(residual_rms_um < 2 * estimate_noise_floor_um(c.test) + 0.05);
}

BOOST_AUTO_TEST_CASE(the_whole_analysis_at_10_khz_ranks_the_hidden_effect_first) {
  Capture c = simulated(10000, "squareness=20,cyclic_x=1.5,cyclic_x.pitch_mm=5");
  AnalysisOptions options;
  AnalysisResult r;
  std::string err;
  BOOST_REQUIRE_MESSAGE(analyze(c.traj, options, r, err), err);
  BOOST_REQUIRE(!r.suggestions.empty());
  BOOST_TEST(r.suggestions.front().effect.name == "cyclic_x");
  BOOST_TEST(r.suggestions.front().effect.params.at("pitch_mm") == 5.0, boost::test_tools::tolerance(0.01));
  BOOST_TEST(r.suggestions.front().effect.params.at("um") == 1.5, boost::test_tools::tolerance(0.07));
  BOOST_TEST(!r.unexplained.present);
}

BOOST_AUTO_TEST_CASE(a_1_khz_capture_is_searched_on_every_row) {
  Capture c = simulated(1000, "cyclic_y=2,cyclic_y.pitch_mm=8");
  FitContext ctx{c.traj, c.test};
  FitResult fit = default_fit(ctx);
  ModelExtender extender(ctx, fit);
  BOOST_REQUIRE(extender.ready());
  BOOST_TEST(extender.search_stride(*find_effect("cyclic_y"), {4.0, 8.0, 16.0}) == 1);
  BOOST_TEST(extender.search_stride(*find_effect("vibration"), {10.0}) == 1);
}
