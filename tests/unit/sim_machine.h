// Shared by the model tests: a machine from circdiag's simulator, effects
// given in the --inject syntax of DESIGN.md.
#pragma once
#include <boost/test/unit_test.hpp>
#include <string>

#include "simulator.h"

inline circdiag::Trajectory simulated_machine(const std::string& inject, const circdiag::SimOptions& options) {
  circdiag::EffectValues values;
  std::string err;
  BOOST_REQUIRE_MESSAGE(circdiag::parse_effect_values(inject, values, err), err);
  circdiag::Trajectory traj;
  BOOST_REQUIRE_MESSAGE(circdiag::simulate(options, values, traj, err), err);
  return traj;
}
