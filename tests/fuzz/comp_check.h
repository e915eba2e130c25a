// What the compensation fuzz targets check on every plan that is written
// (besides "no crash, no sanitizer report"): the output of
// build_compensation holds the bounds of algo/compensation_limits.h.
#pragma once
#include <cmath>
#include <string>

#include "compensation.h"
#include "fuzz_check.h"

namespace circdiag::fuzz {

inline void check_compensation_output(const CompensationPlan& plan, const CompensationOutput& out) {
  namespace lim = circdiag::comp_limits;
  const double upm = plan.units.per_mm;
  check(upm > 0 && std::isfinite(upm), "the INI units are a positive number");
  IniText back;
  back.set_text(out.ini_text);
  for (const IniChange& c : out.changes) {
    check(back.get(c.section, c.key).value_or("\x01") == c.new_value,
          "a changed key reads back as written");
    if (c.key == "COMP_FILE") continue;
    auto v = back.get_number(c.section, c.key);
    check(v.has_value() && std::isfinite(*v), "a written value is a finite number");
    if (c.key == "BACKLASH")
      check(*v >= 0 && *v <= lim::kMaxBacklashMm * upm * (1 + 1e-9), "BACKLASH within 0..0.5 mm");
    if (c.key == "COMP_FILE_TYPE") check(*v == 1, "COMP_FILE_TYPE 1");
    if (c.key == "P") {
      bool found = false;
      for (const auto& j : plan.joints)
        if (j.section == c.section && j.p_gain) {
          found = true;
          check(*v > 0 && *v >= lim::kMinGainRatio * *j.p_gain * (1 - 1e-6) &&
                    *v <= lim::kMaxGainRatio * *j.p_gain * (1 + 1e-6),
                "a new P is within 0.5..2 x the old one, never 0");
        }
      check(found, "a new P has an old one");
      check(plan.pid_model == "position-1/s", "P is written only with PID_MODEL = position-1/s");
    }
  }
  for (const TableOutput& t : out.tables) {
    const JointCompensation* jj = nullptr;
    for (const auto& j : plan.joints)
      if (j.joint == t.joint) jj = &j;
    check(jj != nullptr, "a table belongs to a planned joint");
    std::vector<CompPoint> rows;
    std::string err;
    check(parse_comp_text(t.text, t.name, 1, rows, err, upm), "a written table reads back");
    check(rows.size() >= 2 && rows.size() <= lim::kMaxCompRows, "a table has 2..256 rows");
    for (std::size_t i = 0; i < rows.size(); ++i) {
      const CompPoint& r = rows[i];
      check(
          std::isfinite(r.nominal_mm) && std::isfinite(r.forward_mm) && std::isfinite(r.reverse_mm),
          "a table is finite");
      check(r.nominal_mm >= jj->min_limit_mm - 1e-4 && r.nominal_mm <= jj->max_limit_mm + 1e-4,
            "a table's nominals lie within the travel");
      check(std::fabs(r.forward_mm) <= lim::kMaxTrimMm + 1e-6 &&
                std::fabs(r.reverse_mm) <= lim::kMaxTrimMm + 1e-6,
            "a table's trims are within 1 mm");
      if (i) check(r.nominal_mm > rows[i - 1].nominal_mm, "a table's nominals ascend");
    }
  }
}

// plan_compensation and build_compensation as `compensate` runs them on
// (result, ini), nothing written; a refusal must be one line, an output
// must hold the bounds. True (with `plan`, `out`) when something would be written.
inline bool plan_and_check(const JsonValue& result, const IniText& ini, CompensationPlan& plan,
                           CompensationOutput& out) {
  std::string error;
  if (!plan_compensation(result, "test-0001.json", ini, "/nonexistent-circdiag-fuzz/machine.ini",
                         plan, error)) {
    check_error_line(error, "plan_compensation");
    return false;
  }
  check(!plan_text(plan).empty(), "a plan has a text");
  error.clear();
  if (!build_compensation(plan, ini, "/nonexistent-circdiag-fuzz/new.ini", out, error)) {
    check_error_line(error, "build_compensation");
    return false;
  }
  check_compensation_output(plan, out);
  return true;
}

}  // namespace circdiag::fuzz
