// Shared by the arc and trace tests: a fitted effect's reported size, and
// whether the analysis named an effect not identifiable (with a reason).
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
