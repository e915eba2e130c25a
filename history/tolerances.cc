#include "tolerances.h"

#include <cmath>
#include <cstdlib>
#include <sstream>

#include "effect.h"
#include "trajectory.h"

namespace circdiag::history {

namespace {

std::string stripped(const std::string& s) {
  const std::size_t a = s.find_first_not_of(" \t\r"), b = s.find_last_not_of(" \t\r");
  return a == std::string::npos ? std::string() : s.substr(a, b - a + 1);
}

bool positive_number(const std::string& s, double& v) {
  char* end = nullptr;
  v = std::strtod(s.c_str(), &end);
  return !s.empty() && *end == '\0' && std::isfinite(v) && v > 0;
}

}  // namespace

bool parse_limits(const std::string& text, Limits& out, std::string& error) {
  std::istringstream items(text);
  std::string item;
  while (std::getline(items, item, ',')) {
    item = stripped(item);
    if (item.empty()) continue;
    const std::size_t eq = item.find('=');
    const std::string name = stripped(item.substr(0, eq));
    double v = 0;
    if (eq == std::string::npos || !positive_number(stripped(item.substr(eq + 1)), v)) {
      error = "limits: expected effect=limit (a number > 0), got '" + printable_message(item, 80) + "'";
      return false;
    }
    if (name != "circularity" && !find_effect(name)) {
      error = "limits: unknown effect '" + printable_message(name, 80) + "'";
      return false;
    }
    out[name] = v;
  }
  return true;
}

bool read_ini_limits(const std::string& ini_path, Limits& out, std::string& error) {
  std::string text;
  if (!read_file_text(ini_path, text, error)) return false;
  std::istringstream lines(text);
  std::string line, section, effect_max, circularity;
  bool have_effect_max = false, have_circularity = false;
  while (std::getline(lines, line)) {
    line = stripped(line);
    if (line.empty() || line[0] == '#' || line[0] == ';') continue;
    if (line[0] == '[') {
      section = stripped(line.substr(1, line.find(']') - 1));
    } else if (section == "CIRCDIAG" && line.find('=') != std::string::npos) {
      const std::string key = stripped(line.substr(0, line.find('='))), value = stripped(line.substr(line.find('=') + 1));
      if (key == "EFFECT_MAX" && !have_effect_max) {
        effect_max = value;
        have_effect_max = true;
      } else if (key == "CIRCULARITY_UM" && !have_circularity) {
        circularity = value;
        have_circularity = true;
      }
    }
  }
  if (!parse_limits(effect_max, out, error)) {
    error = ini_path + ": [CIRCDIAG]EFFECT_MAX: " + error;
    return false;
  }
  double g = 0;
  if (have_circularity) {
    if (!positive_number(circularity, g)) {
      error = ini_path + ": [CIRCDIAG]CIRCULARITY_UM must be a number > 0";
      return false;
    }
    out["circularity"] = g;
  }
  return true;
}

}  // namespace circdiag::history
