#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <sstream>

#include "../effect.h"
#include "../remedy.h"

namespace circdiag {

#define CIRCDIAG_EFFECT(name) std::unique_ptr<Effect> make_##name();
#define CIRCDIAG_AXIS_EFFECT(name, axis) std::unique_ptr<Effect> make_##name(char axis_letter);
#include "all_effects.def"
#undef CIRCDIAG_EFFECT
#undef CIRCDIAG_AXIS_EFFECT

const std::vector<std::unique_ptr<Effect>>& effect_library() {
  static const std::vector<std::unique_ptr<Effect>> library = [] {
    std::vector<std::unique_ptr<Effect>> v;
#define CIRCDIAG_EFFECT(name) v.push_back(make_##name());
#define CIRCDIAG_AXIS_EFFECT(name, axis) v.push_back(make_##name(#axis[0]));
#include "all_effects.def"
#undef CIRCDIAG_EFFECT
#undef CIRCDIAG_AXIS_EFFECT
    return v;
  }();
  return library;
}

void Effect::remedy(RemedyContext& ctx) const { ctx.proposal.reason = "no compensation known for this effect"; }

const std::vector<std::string>& source_names() {
  static const std::vector<std::string> names = {"joint-feedback", "linear-scale", "instrument"};
  return names;
}

bool effect_in_plane(const Effect& effect, const PlaneAxes& axes) {
  const int axis = effect.axis();
  if (axis < 0) return true;
  const char letter = static_cast<char>('x' + axis);
  return letter == axes[0] || letter == axes[1];
}

std::vector<std::string> effect_names_in_plane(const PlaneAxes& axes) {
  std::vector<std::string> names;
  for (const auto& e : effect_library())
    if (effect_in_plane(*e, axes)) names.push_back(e->name());
  return names;
}

std::string not_in_plane_message(const std::string& effect, const PlaneAxes& axes) {
  std::string plane = {static_cast<char>(std::toupper(axes[0])), static_cast<char>(std::toupper(axes[1]))};
  return "effect '" + effect + "' is not one of a test in " + plane + " (its axes are " + axes[0] + " and " +
         axes[1] + ")";
}

std::vector<std::string> default_model_names(const PlaneAxes& axes) {
  std::vector<std::string> names;
  for (const auto& e : effect_library())
    if (e->in_default_model() && effect_in_plane(*e, axes)) names.push_back(e->name());
  return names;
}

// Servo effects first (seen by every source), then those of the drive train,
// then the geometry; report order within each. The set-up (always in the
// model) is not a machine error and in neither list.
void effects_seen_by(const std::string& source, std::vector<std::string>& sees, std::vector<std::string>& blind,
                     const PlaneAxes& axes) {
  sees.clear();
  blind.clear();
  unsigned bit = 0;
  for (std::size_t i = 0; i < source_names().size(); ++i)
    if (source_names()[i] == source) bit = 1u << i;
  if (!bit) bit = kInstrument;  // as before: an unknown source counts as an instrument (refused earlier)
  for (int sources = 3; sources >= 1; --sources)
    for (const auto& e : effect_library()) {
      const unsigned s = e->seen_by();
      if (e->always_in_model() || __builtin_popcount(s) != sources || !effect_in_plane(*e, axes)) continue;
      (s & bit ? sees : blind).push_back(e->name());
    }
}

const Effect* find_effect(const std::string& name) {
  for (const auto& e : effect_library())
    if (e->name() == name) return e.get();
  return nullptr;
}

std::vector<std::string> effect_names() {
  std::vector<std::string> names;
  for (const auto& e : effect_library()) names.push_back(e->name());
  return names;
}

std::string printable_message(const std::string& message, std::size_t max_chars) {
  std::string out;
  for (unsigned char c : message) {
    if (out.size() >= max_chars) {
      out += "...";
      break;
    }
    if (c == '\n') out += "\\n";
    else if (c == '\t') out += "\\t";
    else if (c == '\r') out += "\\r";
    else if (c < 32 || c == 127) {
      char hex[8];
      std::snprintf(hex, sizeof hex, "\\x%02x", c);
      out += hex;
    } else out += static_cast<char>(c);
  }
  return out;
}

namespace {
bool parse_effect_values_raw(const std::string& text, EffectValues& out, std::string& error);
}  // namespace

bool parse_effect_values(const std::string& text, EffectValues& out, std::string& error) {
  if (parse_effect_values_raw(text, out, error)) return true;
  error = printable_message(error);
  return false;
}

namespace {
bool parse_effect_values_raw(const std::string& text, EffectValues& out, std::string& error) {
  out.clear();
  std::stringstream in(text);
  std::string item;
  while (std::getline(in, item, ',')) {
    std::size_t b = item.find_first_not_of(" \t"), e = item.find_last_not_of(" \t");
    if (b == std::string::npos) continue;
    item = item.substr(b, e - b + 1);
    std::size_t eq = item.find('=');
    if (eq == std::string::npos) {
      error = "'" + item + "' is not name=value";
      return false;
    }
    std::string key = item.substr(0, eq), number = item.substr(eq + 1);
    std::string effect = key, param;
    std::size_t dot = key.find('.');
    if (dot != std::string::npos) {
      effect = key.substr(0, dot);
      param = key.substr(dot + 1);
    }
    const Effect* ef = find_effect(effect);
    if (!ef) {
      error = "unknown effect '" + effect + "'";
      return false;
    }
    std::vector<ParamSpec> specs = ef->params();
    if (param.empty()) param = specs.front().name;
    bool known = false;
    for (const auto& s : specs) known = known || s.name == param;
    if (!known) {
      error = "effect '" + effect + "' has no parameter '" + param + "'";
      return false;
    }
    char* end = nullptr;
    double v = std::strtod(number.c_str(), &end);
    if (number.empty() || end != number.c_str() + number.size() || !std::isfinite(v)) {
      error = "'" + item + "': '" + number + "' is not a number";
      return false;
    }
    out[effect][param] = v;
  }
  return true;
}
}  // namespace

double effect_value(const EffectValues& values, const std::string& effect, const std::string& param) {
  auto it = values.find(effect);
  if (it != values.end()) {
    auto p = it->second.find(param);
    if (p != it->second.end()) return p->second;
  }
  if (const Effect* e = find_effect(effect))
    for (const auto& s : e->params())
      if (s.name == param) return s.default_value;
  return 0.0;
}

}  // namespace circdiag
