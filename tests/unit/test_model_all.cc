// `--effects all` on random machines (fixed seeds): every injected effect is
// recovered, and the guard against overfitting reports no effect that was
// not injected.
#define BOOST_TEST_MODULE model_all_effects
#include <boost/test/data/test_case.hpp>
#include <boost/test/unit_test.hpp>
#include <cmath>
#include <random>

#include "analysis.h"
#include "sim_machine.h"
#include "simulator.h"

using namespace circdiag;
namespace bdata = boost::unit_test::data;

namespace {
struct Pick {
  std::string name, inject;
  double value;
};
// A random machine: 3 to 5 effects from the library with random sizes.
std::vector<Pick> random_machine(std::mt19937& rng) {
  std::uniform_real_distribution<double> u(0, 1);
  std::vector<std::function<Pick()>> pool = {
      [&] { double v = 20 + 60 * u(rng); return Pick{"scale_mismatch", "scale_mismatch=" + std::to_string(v), v}; },
      [&] { double v = 15 + 40 * u(rng); return Pick{"squareness", "squareness=" + std::to_string(v), v}; },
      [&] { double v = 0.3 + 0.6 * u(rng); return Pick{"servo_mismatch", "servo_mismatch=" + std::to_string(v), v}; },
      [&] { double v = 3 + 6 * u(rng); return Pick{"backlash_x", "backlash_x=" + std::to_string(v), v}; },
      [&] { double v = 3 + 6 * u(rng); return Pick{"backlash_y", "backlash_y=" + std::to_string(v), v}; },
      [&] { double v = 8 + 8 * u(rng); return Pick{"reversal_spike_x", "reversal_spike_x=" + std::to_string(v) + ",reversal_spike_x.ms=20", v}; },
      [&] { double v = 3 + 3 * u(rng); return Pick{"lateral_play_y", "lateral_play_y=" + std::to_string(v), v}; },
      [&] { double v = 1.5 + 2 * u(rng), p = 5 + 10 * u(rng);
            return Pick{"cyclic_x", "cyclic_x=" + std::to_string(v) + ",cyclic_x.pitch_mm=" + std::to_string(p), v}; },
      [&] { double v = 1.5 + 2 * u(rng), p = 5 + 10 * u(rng);
            return Pick{"cyclic_y", "cyclic_y=" + std::to_string(v) + ",cyclic_y.pitch_mm=" + std::to_string(p), v}; },
      [&] { double v = 2 + 3 * u(rng); return Pick{"straightness_y", "straightness_y=" + std::to_string(v), v}; },
      [&] { double v = 0.8 + 1 * u(rng); return Pick{"vibration", "vibration=" + std::to_string(v) + ",vibration.hz=" + std::to_string(15 + 30 * u(rng)), v}; },
  };
  std::shuffle(pool.begin(), pool.end(), rng);
  int count = 3 + static_cast<int>(u(rng) * 3);
  std::vector<Pick> picks;
  for (int i = 0; i < count; ++i) picks.push_back(pool[static_cast<std::size_t>(i)]());
  return picks;
}
}  // namespace

BOOST_DATA_TEST_CASE(all_effects_recovered_without_extras, bdata::xrange(6), machine) {
  std::mt19937 rng(1000 + static_cast<unsigned>(machine));
  std::vector<Pick> picks = random_machine(rng);
  std::string inject;
  for (const auto& p : picks) inject += (inject.empty() ? "" : ",") + p.inject;
  BOOST_TEST_MESSAGE("machine " << machine << ": " << inject);
  std::string err;
  SimOptions sim;
  sim.radius_mm = machine % 2 ? 40 : 60;
  sim.feed_mm_min = machine % 3 ? 1500 : 800;
  sim.seed = 77 + static_cast<unsigned>(machine);
  Trajectory traj = simulated_machine(inject, sim);
  AnalysisOptions opt;
  opt.effects = "all";
  AnalysisResult r;
  BOOST_REQUIRE_MESSAGE(analyze(traj, opt, r, err), err);
  for (const auto& p : picks) {
    std::optional<double> got = fitted_value(r, p.name);
    BOOST_TEST(got.has_value(), p.name << " was injected but is not in the model");
    if (got)
      BOOST_TEST(std::fabs(std::fabs(*got) - p.value) <= std::max(0.1 * p.value, 0.3),
                 p.name << " fitted " << *got << ", injected " << p.value);
  }
  for (const FittedEffect& e : r.fit.effects) {
    if (e.name == "center" || e.name == "radius") continue;  // the lag always shrinks the circle
    bool injected = std::any_of(picks.begin(), picks.end(), [&](const Pick& p) { return p.name == e.name; });
    BOOST_TEST(injected, e.name << " reported (" << e.contribution_um << " µm) but not injected");
  }
  BOOST_TEST(r.fit.residual_rms_um <= 1.5 * r.noise_floor_um);
  BOOST_TEST(!r.unexplained.present);
}
