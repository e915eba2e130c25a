// The effect catalogue (algo/effects/, `circdiag effects`): every effect
// states what the rest of the system reads, consistently with its own
// parameters, and the measurement sources see what DESIGN.md ("What is
// measured") says they see: the table that was in circle_diag.cc.
#define BOOST_TEST_MODULE catalogue
#include <algorithm>
#include <boost/test/unit_test.hpp>
#include <set>

#include "effect.h"
#include "fit.h"
#include "json_read.h"
#include "measurement_source.h"

using namespace circdiag;

namespace {
std::set<std::string> as_set(const std::vector<std::string>& v) { return {v.begin(), v.end()}; }
bool has_param(const Effect& e, const std::string& name) {
  for (const ParamSpec& p : e.params())
    if (p.name == name) return true;
  return false;
}
}  // namespace

BOOST_AUTO_TEST_CASE(every_entry_names_its_own_parameters) {
  for (const auto& e : effect_library()) {
    BOOST_TEST_CONTEXT(e->name()) {
      BOOST_TEST(!e->signature().empty());
      BOOST_TEST(e->seen_by() != 0u);
      BOOST_TEST((e->seen_by() & ~(kJointFeedback | kLinearScale | kInstrument)) == 0u);
      for (const SimPin& p : e->sim_pins(kPlaneXY)) {
        BOOST_TEST((p.pin.rfind("aes-x.", 0) == 0 || p.pin.rfind("aes-y.", 0) == 0 || p.pin.rfind("aes-z.", 0) == 0),
                   p.pin);
        BOOST_TEST((p.param.empty() || has_param(*e, p.param)), p.pin << " <- " << p.param);
      }
      // a limit is on a reported parameter (cyclic's phase_rad is reported, not a parameter)
      const Eigen::VectorXd zero = Eigen::VectorXd::Zero(e->columns());
      const std::map<std::string, double> reported = e->report(zero, 1.0);
      for (const ParamLimit& l : e->limits()) {
        BOOST_TEST(reported.count(l.param) == 1u, l.param);
        BOOST_TEST(l.lo < l.hi);
      }
      if (e->sim_pins(kPlaneXY).empty())  // the only one the LinuxCNC sim lacks, and Z's bow (Z stands still in XY)
        BOOST_TEST((e->name() == "radius" || e->name() == "straightness_z"), e->name());
      if (e->axis() >= 0) BOOST_TEST(e->name().back() == static_cast<char>('x' + e->axis()));
    }
  }
}

BOOST_AUTO_TEST_CASE(default_model_as_designed) {
  const std::vector<std::string> want = {"center",     "radius",         "scale_mismatch",
                                         "squareness", "servo_mismatch", "backlash_x",
                                         "backlash_y"};
  BOOST_TEST(default_model() == want, boost::test_tools::per_element());
}

BOOST_AUTO_TEST_CASE(what_each_source_sees) {
  const std::set<std::string> servo = {"radius", "servo_mismatch", "reversal_spike_x",
                                       "reversal_spike_y", "vibration"};
  const std::set<std::string> drive = {"backlash_x", "backlash_y",     "cyclic_x",
                                       "cyclic_y",   "scale_mismatch", "drift"};
  const std::set<std::string> geometry = {"squareness", "straightness_x", "straightness_y",
                                          "lateral_play_x", "lateral_play_y"};
  auto join = [](std::set<std::string> a, const std::set<std::string>& b) {
    a.insert(b.begin(), b.end());
    return a;
  };
  std::vector<std::string> sees, blind;
  visibility("joint-feedback", sees, blind);
  BOOST_TEST((as_set(sees) == servo));
  BOOST_TEST((as_set(blind) == join(drive, geometry)));
  visibility("linear-scale", sees, blind);
  BOOST_TEST((as_set(sees) == join(servo, drive)));
  BOOST_TEST((as_set(blind) == geometry));
  visibility("instrument", sees, blind);
  BOOST_TEST((as_set(sees) == join(join(servo, drive), geometry)));
  BOOST_TEST(blind.empty());
  // servo effects first, then the drive train's, then the geometry's
  BOOST_TEST(servo.count(sees.front()) == 1u);
  BOOST_TEST(geometry.count(sees.back()) == 1u);
}

BOOST_AUTO_TEST_CASE(axis_effects_once_per_letter) {
  for (const std::string base :
       {"backlash_", "reversal_spike_", "lateral_play_", "cyclic_", "straightness_"}) {
    const Effect* x = find_effect(base + "x");
    const Effect* y = find_effect(base + "y");
    const Effect* z = find_effect(base + "z");
    BOOST_TEST_REQUIRE((x && y && z), base);
    BOOST_TEST(x->axis() == 0);
    BOOST_TEST(y->axis() == 1);
    BOOST_TEST(z->axis() == 2);
    for (const Effect* e : {y, z}) {
      BOOST_TEST(x->seen_by() == e->seen_by());
      BOOST_TEST(x->in_default_model() == e->in_default_model());
      BOOST_TEST((!e->sim_pins(kPlaneXY).empty() || e == z));
    }
    for (const SimPin& p : z->sim_pins(PlaneAxes{{'z', 'x'}}))  // on the sim mill's instances
      BOOST_TEST((p.pin.rfind("aes-", 0) == 0 && p.pin.size() > 6), p.pin);
  }
}

// An axis effect belongs to a test in a plane that has its axis; an effect
// of the plane to every plane. The others are no candidates there: not in
// `default`, `all`, sees/blind_to, and naming one is refused.
BOOST_AUTO_TEST_CASE(effects_of_a_plane) {
  const PlaneAxes zx{{'z', 'x'}}, yz{{'y', 'z'}};
  auto has = [](const std::vector<std::string>& v, const std::string& n) {
    return std::find(v.begin(), v.end(), n) != v.end();
  };
  const std::vector<std::string> xy_default = default_model_names(), zx_default = default_model_names(zx);
  BOOST_TEST(has(xy_default, "backlash_x"));
  BOOST_TEST(has(xy_default, "backlash_y"));
  BOOST_TEST(!has(xy_default, "backlash_z"));
  BOOST_TEST(has(zx_default, "backlash_z"));
  BOOST_TEST(has(zx_default, "backlash_x"));
  BOOST_TEST(!has(zx_default, "backlash_y"));
  BOOST_TEST(has(zx_default, "squareness"));
  BOOST_TEST(has(zx_default, "servo_mismatch"));
  const std::vector<std::string> yz_all = effect_names_in_plane(yz);
  for (const std::string n : {"cyclic_y", "cyclic_z", "straightness_z", "lateral_play_y", "scale_mismatch", "drift"})
    BOOST_TEST(has(yz_all, n), n);
  for (const std::string n : {"cyclic_x", "backlash_x", "reversal_spike_x", "straightness_x"}) BOOST_TEST(!has(yz_all, n), n);
  std::vector<std::string> sees, blind;
  effects_seen_by("linear-scale", sees, blind, zx);
  BOOST_TEST(has(sees, "backlash_z"));
  BOOST_TEST(has(blind, "straightness_z"));
  BOOST_TEST(!has(sees, "backlash_y"));
  BOOST_TEST(!has(blind, "straightness_y"));
  effects_seen_by("linear-scale", sees, blind);  // XY as before
  BOOST_TEST(!has(sees, "backlash_z"));
  BOOST_TEST(!has(blind, "straightness_z"));
  std::vector<ModelTerm> terms;
  bool all = false;
  std::string err;
  BOOST_TEST(!parse_model_terms("default,backlash_y", terms, all, err, &zx));
  BOOST_TEST(err.find("backlash_y") != std::string::npos);
  BOOST_TEST(err.find('\n') == std::string::npos);
  BOOST_TEST_REQUIRE(parse_model_terms("all", terms, all, err, &zx));
  for (const ModelTerm& t : terms) BOOST_TEST(effect_in_plane(*find_effect(t.name), zx), t.name);
  BOOST_TEST(parse_model_terms("default,backlash_z", terms, all, err));  // no plane yet: any effect
}

BOOST_AUTO_TEST_CASE(injection_of_the_sim) {
  const Effect* sm = find_effect("scale_mismatch");
  BOOST_TEST_REQUIRE(sm);
  const std::vector<SimPin> pins = sm->sim_pins(kPlaneXY);
  BOOST_TEST_REQUIRE(pins.size() == 2u);
  BOOST_TEST(pins[0].scale + pins[1].scale == 0.0,
             boost::test_tools::tolerance(1e-12));  // half on each, opposite
  const Effect* bl = find_effect("backlash_y");
  BOOST_TEST_REQUIRE(bl);
  BOOST_TEST(bl->sim_pins(kPlaneXY).at(0).pin == "aes-y.backlash-um");
  BOOST_TEST(bl->sim_pins(kPlaneXY).at(0).magnitude);
  const Effect* st = find_effect("straightness_x");  // the bow of X is seen on Y
  BOOST_TEST_REQUIRE(st);
  BOOST_TEST(st->sim_pins(kPlaneXY).at(0).pin == "aes-y.straightness-um");
}

// The sim's pins follow the test's plane (DESIGN.md: a plane effect between
// the plane's first and second axis), so hal/sim/run-circle-test needs no
// table of its own: ZX's first axis is Z, YZ's second is Z.
BOOST_AUTO_TEST_CASE(sim_pins_of_a_plane) {
  const PlaneAxes zx{{'z', 'x'}}, yz{{'y', 'z'}};
  auto pins_of = [](const std::string& name, const PlaneAxes& axes) {
    std::vector<std::string> out;
    for (const SimPin& p : find_effect(name)->sim_pins(axes)) out.push_back(p.pin);
    return out;
  };
  using V = std::vector<std::string>;
  BOOST_TEST(pins_of("squareness", zx) == V{"aes-z.squareness-urad"}, boost::test_tools::per_element());
  BOOST_TEST(pins_of("squareness", yz) == V{"aes-y.squareness-urad"}, boost::test_tools::per_element());
  BOOST_TEST(pins_of("servo_mismatch", zx) == (V{"aes-z.lag-ms", "aes-x.lag-ms"}), boost::test_tools::per_element());
  BOOST_TEST(pins_of("scale_mismatch", yz) == (V{"aes-y.scale-ppm", "aes-z.scale-ppm"}),
             boost::test_tools::per_element());
  BOOST_TEST(find_effect("servo_mismatch")->sim_pins(zx).at(0).scale == 0.5);  // Z lags by + ms / 2
  BOOST_TEST(pins_of("center", zx) == (V{"aes-z.offset-um", "aes-x.offset-um"}), boost::test_tools::per_element());
  // axis effects stay on their axis in every plane; a bow shows on the plane's other axis
  BOOST_TEST(pins_of("backlash_z", yz) == V{"aes-z.backlash-um"}, boost::test_tools::per_element());
  BOOST_TEST(pins_of("backlash_y", zx) == V{"aes-y.backlash-um"}, boost::test_tools::per_element());
  BOOST_TEST(pins_of("straightness_x", zx) == V{"aes-z.straightness-um"}, boost::test_tools::per_element());
  BOOST_TEST(pins_of("straightness_z", yz) == V{"aes-y.straightness-um"}, boost::test_tools::per_element());
  BOOST_TEST(pins_of("straightness_y", zx).empty());  // Y does not travel in a ZX test
  // the JSON the runner reads: sim.planes per plane, sim.pins an XY test's (as before)
  JsonValue doc;
  std::string err;
  BOOST_TEST_REQUIRE(parse_json(catalogue_json(), doc, err), err);
  for (const JsonValue& e : doc.find("effects")->items) {
    const JsonValue* sim = e.find("sim");
    BOOST_TEST_REQUIRE((sim && sim->find("planes") && sim->find("pins")));
    const std::string name = e.string_or("name", "");
    for (const char* plane : {"XY", "ZX", "YZ"}) {
      const JsonValue* pins = sim->find("planes")->find(plane);
      BOOST_TEST_REQUIRE((pins && pins->is_array()), name << " " << plane);
      const PlaneAxes axes = plane[0] == 'X' ? kPlaneXY : (plane[0] == 'Z' ? zx : yz);
      BOOST_TEST(pins->items.size() == find_effect(name)->sim_pins(axes).size(), name << " " << plane);
    }
    BOOST_TEST(sim->find("pins")->items.size() == sim->find("planes")->find("XY")->items.size(), name);
  }
  for (const JsonValue& e : doc.find("effects")->items)
    if (e.string_or("name", "") == "squareness")
      BOOST_TEST(e.find("sim")->find("planes")->find("ZX")->items.at(0).string_or("pin", "") ==
                 "aes-z.squareness-urad");
}

// circle_diag's effect pins (docs/hal-reference.md): the names with '-', the
// unit added when the parameter's name is not one; all distinct.
BOOST_AUTO_TEST_CASE(pin_names_of_the_parameters) {
  auto pin = [](const std::string& effect, const std::string& param) {
    const Effect* e = find_effect(effect);
    BOOST_TEST_REQUIRE(e);
    for (const ParamSpec& p : e->params())
      if (p.name == param) return param_pin_name(effect, p);
    return std::string("(no parameter ") + param + ")";
  };
  BOOST_TEST(pin("backlash_x", "um") == "backlash-x-um");
  BOOST_TEST(pin("cyclic_y", "pitch_mm") == "cyclic-y-pitch-mm");
  BOOST_TEST(pin("center", "x") == "center-x-um");
  BOOST_TEST(pin("radius", "dr") == "radius-dr-um");
  BOOST_TEST(pin("drift", "x") == "drift-x-um-min");
  BOOST_TEST(pin("vibration", "hz") == "vibration-hz");
  std::set<std::string> all;
  std::size_t n = 0;
  for (const auto& e : effect_library())
    for (const ParamSpec& p : e->params()) {
      all.insert(param_pin_name(e->name(), p));
      ++n;
    }
  BOOST_TEST(all.size() == n);
}
