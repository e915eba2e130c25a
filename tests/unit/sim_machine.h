// Shared by the model tests: a machine from circdiag's simulator, effects
// given in the --inject syntax of DESIGN.md.
#pragma once
#include <boost/test/unit_test.hpp>
#include <string>

#include "analysis.h"
#include "simulator.h"

inline circdiag::Trajectory simulated_machine(const std::string& inject, const circdiag::SimOptions& options) {
  circdiag::EffectValues values;
  std::string err;
  BOOST_REQUIRE_MESSAGE(circdiag::parse_effect_values(inject, values, err), err);
  circdiag::Trajectory traj;
  BOOST_REQUIRE_MESSAGE(circdiag::simulate(options, values, traj, err), err);
  return traj;
}

// A simulated machine (R, F 2000 mm/min, a 10 ms servo lag) analysed as
// circle_diag does, as its result JSON text: what `compensate` reads.
inline std::string diagnosed_json(const std::string& inject, const std::string& effects, double cx_mm = 0,
                                  double cy_mm = 0, double radius_mm = 30) {
  circdiag::SimOptions o;
  o.radius_mm = radius_mm;
  o.feed_mm_min = 2000;
  o.base_lag_ms = 10;
  o.center_x_mm = cx_mm;
  o.center_y_mm = cy_mm;
  circdiag::Trajectory traj = simulated_machine(inject, o);
  circdiag::AnalysisOptions opt;
  opt.effects = effects;
  circdiag::AnalysisResult r;
  std::string err;
  BOOST_REQUIRE_MESSAGE(circdiag::analyze(traj, opt, r, err), err);
  return circdiag::to_json(r);
}
