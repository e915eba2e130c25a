// The deadband iteration of the fit: a new backlash size changes its
// column only in the take-up after each reversal, and the fit corrects its
// normal equations by those rows alone. What a user checks: the sizes come
// out right, and the fit is the least-squares fit of its own design, as if
// it had been solved afresh.
#define BOOST_TEST_MODULE deadband_fit
#include <boost/test/unit_test.hpp>
#include <cmath>

#include "analysis.h"
#include "simulator.h"

using namespace circdiag;

BOOST_AUTO_TEST_CASE(backlash_sizes_and_coefficients_match_a_fresh_solve_of_the_final_design) {
  EffectValues values;
  std::string err;
  BOOST_REQUIRE(parse_effect_values("backlash_x=8,backlash_y=12,squareness=15", values, err));
  SimOptions o;
  o.radius_mm = 50;
  o.feed_mm_min = 1000;
  o.seed = 5;  // fixed
  Trajectory traj;
  CircleTest test;
  BOOST_REQUIRE_MESSAGE(simulate(o, values, traj, err), err);
  BOOST_REQUIRE_MESSAGE(find_circle_test(traj, test, err), err);
  FitContext ctx{traj, test};
  std::vector<ModelTerm> terms;
  bool all = false;
  BOOST_REQUIRE(parse_model_terms("default", terms, all, err));
  FitResult fit = fit_model(ctx, terms);
  BOOST_REQUIRE(fit.status == FitStatus::ok);
  BOOST_REQUIRE(fit.design);

  Eigen::Index col = 0, col_x = -1, col_y = -1;
  for (const FittedEffect& e : fit.effects) {
    if (e.name == "backlash_x") {
      BOOST_TEST(e.params.at("um") == 8.0, boost::test_tools::tolerance(0.05));
      col_x = col;
    }
    if (e.name == "backlash_y") {
      BOOST_TEST(e.params.at("um") == 12.0, boost::test_tools::tolerance(0.05));
      col_y = col;
    }
    col += find_effect(e.name)->columns();
  }
  BOOST_REQUIRE(col_x >= 0 && col_y >= 0);
  BOOST_REQUIRE_EQUAL(col, fit.design->cols());

  // The design holds each deadband at its final size, on every row.
  for (auto [name, c] :
       {std::pair<std::string, Eigen::Index>{"backlash_x", col_x}, {"backlash_y", col_y}}) {
    const FittedEffect& e = *std::find_if(fit.effects.begin(), fit.effects.end(),
                                          [&](const FittedEffect& f) { return f.name == name; });
    Eigen::MatrixXd fresh(fit.design->rows(), 1);
    find_effect(name)->design(ctx, e.nonlinear, fresh);
    BOOST_TEST((fresh.col(0) - fit.design->col(c)).cwiseAbs().maxCoeff() == 0.0);
  }
  // The coefficients are those of a fresh least-squares solve of that design.
  const Eigen::VectorXd measured = Eigen::Map<const Eigen::VectorXd>(
      test.radial_dev_um.data(), static_cast<Eigen::Index>(test.samples()));
  Eigen::VectorXd fresh_coef;
  BOOST_REQUIRE(solve_least_squares(*fit.design, measured, fresh_coef, nullptr));
  BOOST_TEST((fresh_coef - fit.coef).norm() <= 1e-9 * fresh_coef.norm());
  const Eigen::VectorXd fresh_residual = measured - *fit.design * fresh_coef;
  BOOST_TEST((fresh_residual - fit.residual_um).cwiseAbs().maxCoeff() < 1e-9);
}
