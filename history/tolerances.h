// The tolerances the fleet's trends are held against: [CIRCDIAG]EFFECT_MAX
// (`backlash_x=5,squareness=30`, each effect's first parameter) and
// [CIRCDIAG]CIRCULARITY_UM (ISO 230-4's G, kept as "circularity").
#pragma once
#include <map>
#include <string>

namespace circdiag::history {

using Limits = std::map<std::string, double>;  // effect -> limit of |first parameter|

// `name=limit,...` (EFFECT_MAX's syntax); names: the library's effects and
// "circularity". False with one line.
bool parse_limits(const std::string& text, Limits& out, std::string& error);

// EFFECT_MAX and CIRCULARITY_UM of the [CIRCDIAG] section of an INI file
// (first value wins, as LinuxCNC reads it). False with one line.
bool read_ini_limits(const std::string& ini_path, Limits& out, std::string& error);

}  // namespace circdiag::history
