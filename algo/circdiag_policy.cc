#include "circdiag_policy.h"

#include <charconv>
#include <cmath>
#include <sstream>
#include <vector>

#include "effect.h"
#include "measurement_source.h"

namespace circdiag {
std::string trim_blanks(const std::string& s) {
  std::size_t a = s.find_first_not_of(" \t\r\n"), b = s.find_last_not_of(" \t\r\n");
  return a == std::string::npos ? "" : s.substr(a, b - a + 1);
}

bool parse_number(const std::string& text, double& value) {
  const char* first = text.data();
  const char* last = text.data() + text.size();
  if (last - first > 1 && *first == '+' && first[1] != '-') ++first;
  double v = 0;
  auto [end, ec] = std::from_chars(first, last, v);
  if (ec != std::errc() || end != last || !std::isfinite(v)) return false;
  value = v;
  return true;
}

bool parse_effect_max(const std::string& text, std::map<std::string, double>& out,
                      std::string& error) {
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) {
    item = trim_blanks(item);
    if (item.empty()) continue;
    std::size_t eq = item.find('=');
    double v = 0;
    if (eq == std::string::npos || !parse_number(trim_blanks(item.substr(eq + 1)), v) || v < 0) {
      error = "EFFECT_MAX: expected name=limit, got '" + item + "'";
      return false;
    }
    std::string name = trim_blanks(item.substr(0, eq));
    if (!find_effect(name)) {
      error = "EFFECT_MAX: unknown effect '" + name + "'";
      return false;
    }
    out[name] = v;
  }
  return true;
}

bool read_tolerance(const IniValue& ini, const char* key, bool positive, const char* what,
                    double& value, std::string& fault) {
  const std::string text = ini(key);
  if (text.empty()) return false;
  double v = 0;
  if (!parse_number(text, v) || (positive && v <= 0)) {
    if (fault.empty()) fault = std::string("[CIRCDIAG]") + key + " = '" + text + "': " + what;
    return false;
  }
  value = v;
  return true;
}

bool read_tolerances(const IniValue& ini, Tolerances& t, std::string& fault) {
  read_tolerance(ini, "CIRCULARITY_UM", true,
                 "the circularity tolerance must be a positive number of um", t.circularity_um,
                 fault);
  read_tolerance(ini, "RESIDUAL_RMS_UM", false,
                 "the residual tolerance must be a number of um (-1: not checked)",
                 t.residual_rms_um, fault);
  return !ini("CIRCULARITY_UM").empty();
}

void read_effect_max(const IniValue& ini, Tolerances& t, std::string& fault) {
  const std::string text = ini("EFFECT_MAX");
  std::string error;
  if (!text.empty() && !parse_effect_max(text, t.effect_max, error) && fault.empty())
    fault = "[CIRCDIAG]" + error;
}

std::string blind_limits(const Tolerances& t, const std::string& measured_by) {
  std::vector<std::string> sees, blind;
  visibility(measured_by, sees, blind);
  std::string names;
  for (const auto& kv : t.effect_max)
    for (const auto& b : blind)
      if (kv.first == b) names += (names.empty() ? "" : ", ") + b;
  if (names.empty()) return "";
  return "[CIRCDIAG]EFFECT_MAX limits " + names + ", which " + measured_by +
         " (MEASURED_BY) cannot see: the gate would pass any value; remove them or measure with a "
         "linear scale or "
         "an instrument";
}

}  // namespace circdiag
