// The [CIRCDIAG] INI policy of a verdict: the tolerances (CIRCULARITY_UM,
// RESIDUAL_RMS_UM, EFFECT_MAX) as the analyser applies them, here so that
// anything judging a result (circle_diag, a panel's refit through the CLI)
// applies the same rules. The INI itself is read by the caller (LinuxCNC's
// IniFile in circle_diag); `IniValue` gives one key's value ("" if absent).
#pragma once
#include <functional>
#include <map>
#include <string>

#include "analysis.h"

namespace circdiag {

using IniValue = std::function<std::string(const char* key)>;

// `text` without the blanks (spaces, tabs, CR, LF) around it.
std::string trim_blanks(const std::string& text);

// A whole finite number (std::from_chars; a leading '+' allowed). False
// for "", "12abc", "nan", "inf".
bool parse_number(const std::string& text, double& value);

// EFFECT_MAX = backlash_x=5,squareness=30: names of the effect library,
// limits >= 0. False with one line in `error`.
bool parse_effect_max(const std::string& text, std::map<std::string, double>& out,
                      std::string& error);

// One tolerance key: absent ("") leaves `value` and returns false; a bad
// value sets `fault` (if still empty) to "[CIRCDIAG]KEY = 'v': what" and
// returns false; a good one is stored, true. `positive`: must be > 0.
bool read_tolerance(const IniValue& ini, const char* key, bool positive, const char* what,
                    double& value, std::string& fault);

// CIRCULARITY_UM and RESIDUAL_RMS_UM into `t`. `fault` gets the first bad
// line; returns whether CIRCULARITY_UM was given at all (it must be).
bool read_tolerances(const IniValue& ini, Tolerances& t, std::string& fault);
// EFFECT_MAX into `t.effect_max`; `fault` gets the bad line.
void read_effect_max(const IniValue& ini, Tolerances& t, std::string& fault);
// A gate limit on an effect the source (MEASURED_BY) cannot see passes
// whatever that effect is: the line saying so, or "" when every limit is seen.
std::string blind_limits(const Tolerances& t, const std::string& measured_by);

}  // namespace circdiag
