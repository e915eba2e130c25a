// The catalogue of the effect library as `circdiag effects` prints it: for
// people (text), for programs (JSON: the panel, hal/sim/run-circle-test,
// tests) and for docs/ (Markdown, `make docs-effects`). Everything here is
// read from the effects themselves (algo/effect.h).
#include <cctype>
#include <cmath>
#include <cstdio>
#include <sstream>

#include "../effect.h"
#include "../trace_format.h"
#include "../series.h"

namespace circdiag {
namespace {

std::string quote(const std::string& s) {
  std::string o = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') o += '\\';
    o += static_cast<unsigned char>(c) < 0x20 ? ' ' : c;
  }
  return o + "\"";
}

std::string number(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.10g", v);
  return b;
}

std::string sources_of(unsigned bits, const std::string& sep) {
  std::string o;
  for (std::size_t i = 0; i < source_names().size(); ++i)
    if (bits & (1u << i)) o += (o.empty() ? "" : sep) + source_names()[i];
  return o;
}

std::string json_list(const std::vector<std::string>& v) {
  std::string o = "[";
  for (std::size_t i = 0; i < v.size(); ++i) o += (i ? ", " : "") + quote(v[i]);
  return o + "]";
}

// "aes-x.scale-ppm = 0.5 ppm", "aes-x.backlash-um = |um|", "aes-x.cyclic-phase-rad = 0.7".
std::string pin_text(const SimPin& p) {
  std::string v;
  if (p.param.empty())
    v = number(p.scale);
  else if (p.magnitude)
    v = "|" + p.param + "|";
  else if (p.scale == 1)
    v = p.param;
  else
    v = number(p.scale) + " " + p.param;
  return p.pin + " = " + v + (p.positive ? " (> 0)" : "");
}

// The planes of a test (DESIGN.md "Planes, arcs and traces"), as the catalogue lists the sim's pins.
const char* const kPlaneNames[] = {"XY", "ZX", "YZ"};

PlaneAxes axes_of(const char* plane) {
  PlaneAxes axes = kPlaneXY;
  plane_axes(plane, axes);
  return axes;
}

bool same_pins(const std::vector<SimPin>& a, const std::vector<SimPin>& b) {
  if (a.size() != b.size()) return false;
  for (std::size_t i = 0; i < a.size(); ++i)
    if (a[i].pin != b[i].pin || a[i].param != b[i].param || a[i].scale != b[i].scale) return false;
  return true;
}

// The sim's pins of an effect: in an XY test, then those of the planes where
// they differ ("; in ZX: ..."); `tick` quotes each pin (Markdown's `).
std::string pins_text(const Effect& e, const std::string& sep, const std::string& tick) {
  auto join = [&](const std::vector<SimPin>& pins) {
    std::string o;
    for (std::size_t i = 0; i < pins.size(); ++i) o += (i ? sep : "") + tick + pin_text(pins[i]) + tick;
    return o.empty() ? std::string("none") : o;
  };
  const std::vector<SimPin> xy = e.sim_pins(kPlaneXY);
  std::string o = xy.empty() ? "" : join(xy);
  for (const char* plane : kPlaneNames) {
    const std::vector<SimPin> pins = e.sim_pins(axes_of(plane));
    if (!same_pins(pins, xy)) o += (o.empty() ? "" : "; ") + std::string("in ") + plane + ": " + join(pins);
  }
  return o;
}

bool simulated(const Effect& e) {
  for (const char* plane : kPlaneNames)
    if (!e.sim_pins(axes_of(plane)).empty()) return true;
  return false;
}

std::string pins_json(const std::vector<SimPin>& pins) {
  std::string o = "[";
  for (std::size_t i = 0; i < pins.size(); ++i)
    o += (i ? ", " : "") + std::string("{\"pin\": ") + quote(pins[i].pin) +
         ", \"param\": " + (pins[i].param.empty() ? "null" : quote(pins[i].param)) +
         ", \"scale\": " + number(pins[i].scale) + ", \"magnitude\": " + (pins[i].magnitude ? "true" : "false") +
         ", \"positive\": " + (pins[i].positive ? "true" : "false") + "}";
  return o + "]";
}

std::string hyphen(std::string s) {
  for (char& ch : s)
    if (ch == '_') ch = '-';
  return s;
}

std::string unit_token(const std::string& unit) {
  std::string o;
  for (std::size_t i = 0; i < unit.size(); ++i) {
    unsigned char ch = static_cast<unsigned char>(unit[i]);
    if (ch == 0xC2 && i + 1 < unit.size() &&
        static_cast<unsigned char>(unit[i + 1]) == 0xB5) {  // µ
      o += 'u';
      ++i;
    } else if (ch == '/') {
      o += '-';
    } else {
      o += static_cast<char>(std::tolower(ch));
    }
  }
  return o;
}

}  // namespace

// backlash_x.um -> backlash-x-um, center.x (µm) -> center-x-um, drift.x -> drift-x-um-min
std::string param_pin_name(const std::string& effect, const ParamSpec& p) {
  static const char* units[] = {"um", "urad", "ms", "ppm", "hz", "mm", "s", "deg"};
  std::string pn = hyphen(p.name);
  bool is_unit = false;
  for (const char* u : units) {
    std::string us = u;
    if (pn == us || (pn.size() > us.size() &&
                     pn.compare(pn.size() - us.size() - 1, us.size() + 1, "-" + us) == 0))
      is_unit = true;
  }
  return hyphen(effect) + "-" + pn + (is_unit ? "" : "-" + unit_token(p.unit));
}

std::string catalogue_json() {
  std::ostringstream o;
  o << "{\"sources\": " << json_list(source_names())
    << ",\n \"default_model\": " << json_list(default_model_names()) << ",\n \"effects\": [";
  bool first = true;
  for (const auto& e : effect_library()) {
    o << (first ? "\n  " : ",\n  ") << "{\"name\": " << quote(e->name())
      << ", \"meaning\": " << quote(e->meaning()) << ", \"signature\": " << quote(e->signature())
      << ",\n   \"params\": [";
    first = false;
    const std::vector<ParamSpec> ps = e->params();
    for (std::size_t i = 0; i < ps.size(); ++i)
      o << (i ? ", " : "") << "{\"name\": " << quote(ps[i].name)
        << ", \"unit\": " << quote(ps[i].unit) << ", \"default\": " << number(ps[i].default_value)
        << ", \"diag_pin\": " << quote(param_pin_name(e->name(), ps[i]))
        << ", \"series_pins\": " << json_list(series_pin_names(e->name(), ps[i])) << "}";
    o << "],\n   \"axis\": ";
    if (e->axis() < 0)
      o << "null";
    else
      o << quote(std::string(1, static_cast<char>('x' + e->axis())));
    std::vector<std::string> seen;
    for (std::size_t i = 0; i < source_names().size(); ++i)
      if (e->seen_by() & (1u << i)) seen.push_back(source_names()[i]);
    // Its names in a series result (squareness_xy, _zx, _yz; backlash_z: its own;
    // none for a per-test effect): the fleet history's trends take them (docs/fleet.md).
    o << ", \"series_names\": " << json_list(series_joined_names(e->name()));
    o << ", \"seen_by\": " << json_list(seen)
      << ", \"default_model\": " << (e->in_default_model() ? "true" : "false")
      << ", \"always_in_model\": " << (e->always_in_model() ? "true" : "false")
      << ", \"circle_term\": " << (e->circle_term() ? "true" : "false")
      << ", \"recognition_class\": "
      << (e->recognition_class().empty() ? "null" : quote(e->recognition_class()))
      << ", \"unknown_role\": " << (e->unknown_role().empty() ? "null" : quote(e->unknown_role()))
      << ",\n   \"sim\": {\"pins\": " << pins_json(e->sim_pins(kPlaneXY)) << ",\n    \"planes\": {";
    for (const char* plane : kPlaneNames)
      o << (plane == kPlaneNames[0] ? "" : ", ") << quote(plane) << ": " << pins_json(e->sim_pins(axes_of(plane)));
    o << "}, \"note\": " << quote(e->sim_note()) << "}}";
  }
  o << "\n]}\n";
  return o.str();
}

std::string catalogue_text() {
  std::ostringstream o;
  for (const auto& e : effect_library()) {
    o << e->name()
      << (e->always_in_model()    ? " (always in the model)"
          : e->in_default_model() ? " (default model)"
                                  : "")
      << ": " << e->meaning() << "\n  params:";
    for (const ParamSpec& p : e->params())
      o << " " << p.name << " [" << p.unit << ", default " << number(p.default_value) << "]";
    o << "\n  signature: " << e->signature() << "\n  seen by: " << sources_of(e->seen_by(), ", ");
    if (!e->recognition_class().empty()) o << "\n  recognition class: " << e->recognition_class();
    if (!e->unknown_role().empty()) o << "\n  recognition: outside the classes, unknown role " << e->unknown_role();
    o << "\n  simulated: ";
    if (!simulated(*e)) o << "no" << (e->sim_note().empty() ? "" : " (" + e->sim_note() + ")");
    else o << pins_text(*e, ", ", "");
    o << "\n";
  }
  return o.str();
}

// The table of docs/hal-reference.md (what run-circle-test --inject writes).
std::string catalogue_markdown() {
  std::ostringstream o;
  o << "| effect | parameters | seen by | setp (`inject.hal`) | signature "
       "|\n|---|---|---|---|---|\n";
  for (const auto& e : effect_library()) {
    o << "| `" << e->name() << "`" << (e->always_in_model() ? " (always)" : e->in_default_model() ? " (default)" : "")
      << " | ";
    const std::vector<ParamSpec> ps = e->params();
    for (std::size_t i = 0; i < ps.size(); ++i)
      o << (i ? ", " : "") << "`" << ps[i].name << "` " << ps[i].unit;
    o << " | " << sources_of(e->seen_by(), ", ") << " | ";
    if (!simulated(*e)) o << "not simulated" << (e->sim_note().empty() ? "" : ": " + e->sim_note());
    else o << pins_text(*e, ", ", "`");
    o << " | " << e->signature() << " |\n";
  }
  return o.str();
}

}  // namespace circdiag
