#include "series_compensation.h"

#include <array>
#include <cctype>
#include <cmath>

#include "effect.h"
#include "remedy.h"
#include "trace_format.h"

namespace circdiag {

bool is_series_json(const JsonValue& result) {
  const JsonValue* s = result.find("series");
  const JsonValue* t = result.find("tests");
  return s && s->is_object() && t && t->is_array();
}

// A series (`circdiag series --json`, docs/series.md) is read as one of its
// tests with the series' joint values: the first test of `want_plane` (else the first),
// its own result, each effect it has that the joint model shares replaced
// by the joint value (its joined name: backlash_x, squareness_xy, ...).
bool series_as_result(JsonValue& result, std::string& error, const std::string& want_plane) {
  const JsonValue* tests = result.find("tests");
  const JsonValue* model = result.find("model");
  const JsonValue* joint = model ? model->find("effects") : nullptr;
  if (!tests || !tests->is_array() || tests->items.empty() || !joint || !joint->is_array()) {
    error = "a series without tests or model.effects";
    return false;
  }
  // A shared value the tests disagree on is no value to compensate with.
  if (const JsonValue* inc = result.find("inconsistencies"); inc && inc->is_array() && !inc->items.empty()) {
    error = "the series is inconsistent (" + inc->items[0].string_or("note", "") +
            "): compensate from one test's own result";
    return false;
  }
  std::size_t pick = 0;
  for (std::size_t i = tests->items.size(); i-- > 0;) {
    const JsonValue* t = tests->items[i].find("test");
    if (t && t->string_or("plane", "XY") == want_plane) pick = i;
  }
  JsonValue one = tests->items[pick];
  const JsonValue* t = one.find("test");
  std::string plane = t ? t->string_or("plane", "XY") : "XY";
  for (char& c : plane) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  for (auto& [key, m] : one.members) {
    if (key != "model") continue;
    for (auto& [mkey, effects] : m.members) {
      if (mkey != "effects" || !effects.is_array()) continue;
      for (JsonValue& e : effects.items) {
        const std::string name = e.string_or("name", "");
        for (const JsonValue& j : joint->items) {
          const std::string jn = j.string_or("name", "");
          if (jn != name && jn != name + "_" + plane) continue;
          for (auto& [ekey, value] : e.members)
            if ((ekey == "params" || ekey == "params_u") && j.find(ekey)) value = *j.find(ekey);
        }
      }
    }
  }
  result = std::move(one);
  return true;
}

bool add_series_squareness(const JsonValue& series, CompensationPlan& plan, std::string& error) {
  const JsonValue* model = series.find("model");
  const JsonValue* joint = model ? model->find("effects") : nullptr;
  if (!joint || !joint->is_array()) {
    error = "a series without model.effects";
    return false;
  }
  const std::string unit = find_effect("squareness")->params().front().unit;
  for (const char* plane : {"XY", "ZX", "YZ"}) {
    if (plane == plan.plane) continue;  // the planned test's own: its remedy has it
    std::string name = std::string("squareness_") + plane;
    for (char& c : name) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    for (const JsonValue& e : joint->items) {
      if (e.string_or("name", "") != name) continue;
      const JsonValue* params = e.find("params");
      const JsonValue* urad = params ? params->find("urad") : nullptr;
      if (!urad || !urad->is_number() || !std::isfinite(urad->number) ||
          std::fabs(urad->number) > comp_limits::kMaxAnyParam) {
        error = "model.effects " + name + ".params.urad: not a finite number within ±" +
                std::to_string(static_cast<long long>(comp_limits::kMaxAnyParam));
        return false;
      }
      Proposal p;
      p.effect = name;
      p.value = urad->number;
      p.unit = unit;
      remedy::squareness_advice(plan, plane, p.value, p);
      plan.proposals.push_back(p);
    }
  }
  return true;
}

bool add_series_axes(const JsonValue& series, const std::string& result_path, const IniText& ini,
                     const std::string& ini_path, CompensationPlan& plan, std::string& error) {
  const JsonValue* tests = series.find("tests");
  for (char axis : {'x', 'y', 'z'}) {
    if (axis == plan.axes[0] || axis == plan.axes[1]) continue;
    // The first plane of the series' tests that moves this axis.
    std::string plane;
    for (const JsonValue& t : tests->items) {
      const JsonValue* test = t.find("test");
      const std::string p = test ? test->string_or("plane", "XY") : "XY";
      std::array<char, 2> axes{};
      if (plane.empty() && plane_axes(p, axes) && (axes[0] == axis || axes[1] == axis)) plane = p;
    }
    if (plane.empty()) continue;
    JsonValue one = series;
    CompensationPlan other;
    if (!series_as_result(one, error, plane) || !plan_compensation(one, result_path, ini, ini_path, other, error)) {
      error = "the " + plane + " test (for " + std::string(1, static_cast<char>(std::toupper(axis))) + "): " + error;
      return false;
    }
    for (const JointCompensation& j : other.joints)
      if (j.axis == axis) plan.joints.push_back(j);
    for (const Proposal& p : other.proposals) {
      const Effect* e = find_effect(p.effect);
      if (e && e->axis() == axis - 'x') plan.proposals.push_back(p);
    }
  }
  return true;
}

}  // namespace circdiag
