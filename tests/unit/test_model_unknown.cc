// An effect the library does not have: the report must say the residual is
// unexplained and where it lives, instead of naming a wrong effect (the
// paper's sample 5 failure).
#define BOOST_TEST_MODULE model_unknown_effect
#include <boost/test/unit_test.hpp>
#include <cmath>

#include "analysis.h"
#include "sim_machine.h"
#include "simulator.h"

using namespace circdiag;

namespace {
// A dent in the X guideway at x = +35 mm, 4 mm wide, 3 µm deep, seen in Y.
void guideway_dent(double, double x_mm, double, double&, double& dy_um) {
  dy_um += 3.0 * std::exp(-std::pow((x_mm - 35.0) / 4.0, 2));
}
}  // namespace

BOOST_AUTO_TEST_CASE(made_up_effect_is_reported_as_unexplained) {
  std::string err;
  SimOptions sim;
  sim.radius_mm = 50;
  sim.feed_mm_min = 1000;
  sim.seed = 5;
  sim.extra = guideway_dent;
  Trajectory traj = simulated_machine("backlash_x=5,squareness=20", sim);
  AnalysisOptions opt;
  opt.effects = "center,radius,backlash_x,squareness";
  AnalysisResult r;
  BOOST_REQUIRE_MESSAGE(analyze(traj, opt, r, err), err);
  BOOST_TEST_MESSAGE("residual " << r.fit.residual_rms_um << " noise " << r.noise_floor_um << "; "
                                 << r.unexplained.note);
  BOOST_TEST(r.fit.residual_rms_um > 2 * r.noise_floor_um);
  BOOST_TEST(r.unexplained.present);
  for (const Suggestion& s : r.suggestions)
    BOOST_TEST(s.residual_rms_um > 1.5 * r.noise_floor_um, s.effect.name << " claims to explain it fully");
  // The dent is at x = 35 mm: about 45° and 315° on this circle.
  bool near_dent = false;
  for (double deg : r.unexplained.sector_deg)
    near_dent = near_dent || std::fabs(deg - 45) < 25 || std::fabs(deg - 315) < 25;
  BOOST_TEST(near_dent, "the unexplained residual is located at the dent: " << r.unexplained.where);
  for (double deg : r.unexplained.sector_deg) BOOST_TEST((deg < 90 || deg > 270), "sector at " << deg << " is far from the dent");

  // The same with --effects all: no effect may claim the dent.
  opt.effects = "all";
  AnalysisResult all;
  BOOST_REQUIRE_MESSAGE(analyze(traj, opt, all, err), err);
  BOOST_TEST(all.unexplained.present);
}

BOOST_AUTO_TEST_CASE(known_effects_only_are_not_unexplained) {
  std::string err;
  SimOptions sim;
  sim.seed = 6;
  Trajectory traj = simulated_machine("backlash_x=5,squareness=20,cyclic_y=2", sim);
  AnalysisOptions opt;
  opt.effects = "center,radius,backlash_x";  // two effects missing, both known
  AnalysisResult r;
  BOOST_REQUIRE_MESSAGE(analyze(traj, opt, r, err), err);
  BOOST_TEST(r.fit.residual_rms_um > 2 * r.noise_floor_um);
  BOOST_TEST(!r.unexplained.present, r.unexplained.note);
}
