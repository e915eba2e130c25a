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
      for (const SimPin& p : e->sim_pins()) {
        BOOST_TEST((p.pin.rfind("aes-x.", 0) == 0 || p.pin.rfind("aes-y.", 0) == 0), p.pin);
        BOOST_TEST((p.param.empty() || has_param(*e, p.param)), p.pin << " <- " << p.param);
      }
      // a limit is on a reported parameter (cyclic's phase_rad is reported, not a parameter)
      const Eigen::VectorXd zero = Eigen::VectorXd::Zero(e->columns());
      const std::map<std::string, double> reported = e->report(zero, 1.0);
      for (const ParamLimit& l : e->limits()) {
        BOOST_TEST(reported.count(l.param) == 1u, l.param);
        BOOST_TEST(l.lo < l.hi);
      }
      if (e->sim_pins().empty())
        BOOST_TEST(e->name() == "radius");  // the only one the LinuxCNC sim lacks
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
    BOOST_TEST_REQUIRE((x && y), base);
    BOOST_TEST(x->axis() == 0);
    BOOST_TEST(y->axis() == 1);
    BOOST_TEST(x->seen_by() == y->seen_by());
    BOOST_TEST(x->in_default_model() == y->in_default_model());
    BOOST_TEST(x->sim_pins().size() == y->sim_pins().size());
  }
  BOOST_TEST(!find_effect("backlash_z"));  // Z waits for the planes issue
}

BOOST_AUTO_TEST_CASE(injection_of_the_sim) {
  const Effect* sm = find_effect("scale_mismatch");
  BOOST_TEST_REQUIRE(sm);
  const std::vector<SimPin> pins = sm->sim_pins();
  BOOST_TEST_REQUIRE(pins.size() == 2u);
  BOOST_TEST(pins[0].scale + pins[1].scale == 0.0,
             boost::test_tools::tolerance(1e-12));  // half on each, opposite
  const Effect* bl = find_effect("backlash_y");
  BOOST_TEST_REQUIRE(bl);
  BOOST_TEST(bl->sim_pins().at(0).pin == "aes-y.backlash-um");
  BOOST_TEST(bl->sim_pins().at(0).magnitude);
  const Effect* st = find_effect("straightness_x");  // the bow of X is seen on Y
  BOOST_TEST_REQUIRE(st);
  BOOST_TEST(st->sim_pins().at(0).pin == "aes-y.straightness-um");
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
