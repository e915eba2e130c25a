// The heart of the model workflow, on simulated machines: one effect hidden
// from the starting model must show up as a residual well above noise, be
// ranked first among the suggestions, and, once added, bring the residual to
// the noise floor with its value recovered. Every effect of the library in
// turn, on two radii and feeds.
#define BOOST_TEST_MODULE model_hidden_effect
#include <boost/test/data/test_case.hpp>
#include <boost/test/unit_test.hpp>
#include <cmath>

#include "analysis.h"
#include "sim_machine.h"
#include "simulator.h"

using namespace circdiag;
namespace bdata = boost::unit_test::data;

namespace {

struct Case {
  std::string hidden;
  std::string inject;  // injected value(s) of the hidden effect
  double expected;     // its first parameter
};

// Realistic sizes of each effect (DESIGN.md units).
std::vector<Case> cases() {
  return {{"radius", "radius=4", 4},
          {"scale_mismatch", "scale_mismatch=50", 50},
          {"squareness", "squareness=40", 40},
          {"servo_mismatch", "servo_mismatch=0.6", 0.6},
          {"backlash_x", "backlash_x=6", 6},
          {"backlash_y", "backlash_y=6", 6},
          {"reversal_spike_x", "reversal_spike_x=12,reversal_spike_x.ms=25", 12},
          {"reversal_spike_y", "reversal_spike_y=12,reversal_spike_y.ms=25", 12},
          {"lateral_play_x", "lateral_play_x=4", 4},
          {"lateral_play_y", "lateral_play_y=4", 4},
          {"cyclic_x", "cyclic_x=2,cyclic_x.pitch_mm=8", 2},
          {"cyclic_y", "cyclic_y=2,cyclic_y.pitch_mm=8", 2},
          {"straightness_x", "straightness_x=3", 3},
          {"straightness_y", "straightness_y=3", 3},
          {"vibration", "vibration=1,vibration.hz=30", 1},
          {"drift", "drift=6,drift.y=-4", 6}};
}

// Two other effects present on the machine and in the starting model.
std::vector<std::string> base_effects(const std::string& hidden) {
  if (hidden == "backlash_x" || hidden == "reversal_spike_x") return {"backlash_y=5", "squareness=25"};
  if (hidden == "squareness") return {"backlash_x=5", "scale_mismatch=30"};
  return {"backlash_x=5", "squareness=25"};
}

struct Config {
  double radius_mm, feed_mm_min;
};

}  // namespace

BOOST_DATA_TEST_CASE(hidden_effect_is_found_and_recovered, bdata::xrange(16) * bdata::xrange(2), which, cfg_index) {
  const Case c = cases()[static_cast<std::size_t>(which)];
  const Config cfg = cfg_index == 0 ? Config{50, 1000} : Config{25, 2500};
  BOOST_TEST_MESSAGE("hidden " << c.hidden << " at R " << cfg.radius_mm << " F " << cfg.feed_mm_min);
  std::string inject = c.inject;
  double injected_value = c.expected;
  if (c.hidden == "drift" && cfg_index == 1) {  // a 7.5 s test: drift must move the centre by µm to be seen
    inject = "drift=20,drift.y=-12";
    injected_value = 20;
  }
  std::string start_model = c.hidden == "radius" ? "center" : "center,radius";
  for (const auto& b : base_effects(c.hidden)) {
    inject += "," + b;
    start_model += "," + b.substr(0, b.find('='));
  }
  std::string err;
  SimOptions sim;
  sim.radius_mm = cfg.radius_mm;
  sim.feed_mm_min = cfg.feed_mm_min;
  sim.seed = 11 + static_cast<unsigned>(which) * 3 + static_cast<unsigned>(cfg_index);
  Trajectory traj = simulated_machine(inject, sim);

  AnalysisOptions opt;
  opt.effects = start_model;
  AnalysisResult before;
  BOOST_REQUIRE_MESSAGE(analyze(traj, opt, before, err), err);
  const double noise = before.noise_floor_um;
  BOOST_TEST(noise > 0.1);
  BOOST_TEST(noise < 0.3);  // the simulator's sensor noise is 0.2 µm
  BOOST_TEST_MESSAGE("  start residual " << before.fit.residual_rms_um << " noise " << noise);
  BOOST_TEST(before.fit.residual_rms_um > 2.0 * noise, "the hidden effect leaves a residual far above noise");
  BOOST_REQUIRE(!before.suggestions.empty());
  BOOST_TEST(before.suggestions.front().effect.name == c.hidden, "the missing effect is ranked first");
  BOOST_TEST(!before.unexplained.present, "a known effect explains it");

  opt.effects = start_model + "," + c.hidden;
  AnalysisResult after;
  BOOST_REQUIRE_MESSAGE(analyze(traj, opt, after, err), err);
  BOOST_TEST_MESSAGE("  with it: residual " << after.fit.residual_rms_um << " value " << *fitted_value(after, c.hidden));
  BOOST_TEST(after.fit.residual_rms_um <= 1.5 * noise, "with it added the residual is at the noise floor");
  BOOST_TEST(after.fit.residual_rms_um < before.fit.residual_rms_um);
  double expected = injected_value;
  if (c.hidden == "radius")  // the servo lag shrinks the circle too (first-order loop)
    expected += lag_radius_loss_um(cfg.radius_mm, cfg.feed_mm_min, sim.base_lag_ms);
  double got = std::fabs(*fitted_value(after, c.hidden));
  BOOST_TEST(std::fabs(got - std::fabs(expected)) <= std::max(0.1 * std::fabs(expected), 0.3),
             c.hidden << " fitted " << got << ", injected " << expected);
}
