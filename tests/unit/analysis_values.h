// Shared by the arc, plane and trace tests: a fitted effect's reported size,
// whether the analysis named an effect not identifiable (with a reason), and
// an analysis that must succeed.
#pragma once
#include <boost/test/unit_test.hpp>
#include <optional>
#include <string>

#include "analysis.h"

inline double value(const circdiag::AnalysisResult& r, const std::string& effect) {
  std::optional<double> v = circdiag::fitted_value(r, effect);
  BOOST_REQUIRE_MESSAGE(v.has_value(), effect << " is not in the model");
  return *v;
}

inline bool listed(const circdiag::AnalysisResult& r, const std::string& effect) {
  for (const circdiag::NotIdentifiable& n : r.not_identifiable)
    if (n.effect == effect) return !n.reason.empty();
  return false;
}

inline circdiag::AnalysisResult analysed(const circdiag::Trajectory& traj, const std::string& effects = "default") {
  circdiag::AnalysisOptions options;
  options.effects = effects;
  circdiag::AnalysisResult r;
  std::string err;
  BOOST_REQUIRE_MESSAGE(circdiag::analyze(traj, options, r, err), err);
  return r;
}

inline bool in_model(const circdiag::AnalysisResult& r, const std::string& effect) {
  return circdiag::fitted_value(r, effect).has_value();
}
