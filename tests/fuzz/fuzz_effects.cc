// Fuzz entry point: the effect lists a user types, `--effects LIST` of
// analyze/fit (parse_model_terms, then the analysis options it becomes) and
// `--inject name=value,...` of simulate (parse_effect_values).
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "effect.h"
#include "fit.h"
#include "fuzz_check.h"

using namespace circdiag;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  std::vector<ModelTerm> terms;
  bool all = false;
  std::string error;
  if (parse_model_terms(text, terms, all, error)) {
    for (const ModelTerm& t : terms) {
      fuzz::check(find_effect(t.name) != nullptr, "parse_model_terms returns only known effects");
      fuzz::check(std::isfinite(t.nonlinear), "a fixed nonlinear parameter is finite");
    }
  } else {
    fuzz::check_error_line(error, "parse_model_terms");
  }
  EffectValues values;
  error.clear();
  if (parse_effect_values(text, values, error)) {
    for (const auto& [effect, params] : values) {
      fuzz::check(find_effect(effect) != nullptr, "parse_effect_values returns only known effects");
      for (const auto& [param, value] : params) {
        (void)param;
        fuzz::check(std::isfinite(value), "an injected value is finite");
      }
    }
  } else {
    fuzz::check_error_line(error, "parse_effect_values");
  }
  return 0;
}
