// The paper's error classes come from the effect catalogue
// (Effect::recognition_class): which effects a class's training machines
// get, which class an injected effect is, and what the paper's sample
// machines are.
#define BOOST_TEST_MODULE recognition_classes
#include <boost/test/unit_test.hpp>
#include <unistd.h>

#include <cstdlib>
#include <random>
#include <set>

#include "analysis.h"
#include "effect.h"
#include "recognition/recognize.h"
#include "simulator.h"
#include "recognition/evaluation.h"
#include "recognition/machines.h"

using namespace circdiag;
using namespace circdiag::recognition;

BOOST_AUTO_TEST_CASE(each_class_has_its_effects_of_the_plane) {
  const std::vector<std::vector<std::string>> expected = {{"backlash_x", "backlash_y"},
                                                          {"reversal_spike_x", "reversal_spike_y"},
                                                          {"cyclic_x"},
                                                          {"cyclic_y"},
                                                          {"scale_mismatch"}};
  for (int k = 0; k < kClassCount; ++k)
    BOOST_TEST(class_effects(k) == expected[k], class_names()[k]);
  for (const auto& e : effect_library()) {
    const std::string c = e->recognition_class();
    BOOST_TEST((c.empty() || class_index(c) >= 0), e->name() << " has an unknown class " << c);
    // The paper's classes are of the plane XY: a Z effect joins none.
    if (e->axis() == 2) BOOST_TEST(c.empty(), e->name() << " joins class " << c);
    BOOST_TEST(class_of_effect(e->name()) == class_index(c), e->name());
  }
  BOOST_TEST(class_of_effect("no_such_effect") == -1);
}

// A machine drawn for one class carries only that class's effects (besides
// the set-up's centre offset), and over many draws each of them.
BOOST_AUTO_TEST_CASE(training_machines_get_their_class_effects) {
  std::mt19937 rng(20261215);
  for (int k = 0; k < kClassCount; ++k) {
    ClassSet present{};
    present[k] = true;
    std::set<std::string> seen;
    for (int i = 0; i < 40; ++i) {
      const Machine m = random_machine(rng, present, false);
      BOOST_TEST(m.truth == present);
      for (const auto& e : m.effects) {
        if (e.first == "center") continue;
        BOOST_TEST(class_of_effect(e.first) == k, class_names()[k] << " machine has " << e.first);
        seen.insert(e.first);
      }
    }
    const std::set<std::string> want(class_effects(k).begin(), class_effects(k).end());
    BOOST_CHECK_MESSAGE(seen == want,
                        class_names()[k] << " machines do not get all of its effects");
  }
}

// The errors outside the five classes come from the catalogue too
// (Effect::unknown_role): effects of no class, of the plane XY.
BOOST_AUTO_TEST_CASE(unknown_roles_are_outside_the_classes) {
  BOOST_TEST(unknown_role_effects("straightness_x") == std::vector<std::string>{"straightness_x"});
  BOOST_TEST(unknown_role_effects("lateral_play") == (std::vector<std::string>{"lateral_play_x", "lateral_play_y"}));
  BOOST_TEST(unknown_role_effects("vibration") == std::vector<std::string>{"vibration"});
  BOOST_TEST(unknown_role_effects("backlash").empty());  // a class, not an unknown role
  BOOST_TEST(unknown_role_effects("").empty());
  for (const auto& e : effect_library()) {
    if (e->unknown_role().empty()) continue;
    BOOST_TEST(e->recognition_class().empty(), e->name() << " is both in a class and unknown");
    BOOST_TEST(class_index(e->unknown_role()) == -1, e->name() << "'s unknown role is a class's name");
    BOOST_TEST(effect_in_plane(*e, kPlaneXY), e->name());
  }
}

BOOST_AUTO_TEST_CASE(sample_machines_name_their_classes) {
  BOOST_TEST(sample_machines().size() == 10u);
  for (const SampleMachine& s : sample_machines()) {
    EffectValues values;
    std::string error;
    BOOST_TEST(sample_effects(s, values, error), s.name << ": " << error);
    BOOST_TEST(!values.empty(), s.name);
  }
  EffectValues values;
  std::string error;
  BOOST_TEST(!sample_effects({"bad", {{"no_such_error", 1}}, 1}, values, error));
  BOOST_TEST(error.find("no_such_error") != std::string::npos, error);
  // A class's amplitude reaches each of its effects: backlash on X and Y.
  const Machine t1 = sample_machine("table1");
  BOOST_TEST(t1.effects.size() == 2u);
  BOOST_TEST(t1.effects.at("backlash_x").at("um") == 8.0);
  BOOST_TEST(t1.effects.at("backlash_y").at("um") == 8.0);
  const Machine vib = sample_machine("vibration");  // outside the classes: 3 µm at 5 Hz
  BOOST_TEST(vib.truth == ClassSet{});
  BOOST_TEST(vib.effects.at("vibration").at("um") == 3.0);
  BOOST_TEST(vib.effects.at("vibration").at("hz") == 5.0);
  BOOST_TEST(sample_machine("lateral_play").extra_effects == "lateral_play_x+lateral_play_y");
  const Machine s5 = sample_machine("s5");  // the paper's sample 5: cyclic_x + straightness_x
  ClassSet cyclic_x{};
  cyclic_x[class_index("cyclic_x")] = true;
  BOOST_TEST(s5.truth == cyclic_x);
  BOOST_TEST(s5.extra_effects == "straightness_x");
  BOOST_TEST(s5.sim.radius_mm == 150.0);
  BOOST_TEST(s5.effects.at("cyclic_x").at("pitch_mm") == 10.0);
  const Machine s1 = sample_machine("s1");
  BOOST_TEST(class_list(s1.truth) == "backlash+reversal_spike+cyclic_x");
  BOOST_TEST(s1.extra_effects.empty());
}

// The recognition models' folder reaches the analysis in its options
// ([CIRCDIAG]MODELS), not through the environment: a folder without models
// gives no recognition block, the shipped models one that names the class.
BOOST_AUTO_TEST_CASE(models_folder_in_the_analysis_options) {
  BOOST_TEST_REQUIRE(!std::getenv("CIRCDIAG_MODELS"));
  const Machine m = sample_machine("table1");  // backlash X and Y
  Trajectory traj;
  std::string error;
  BOOST_TEST_REQUIRE(simulate(m.sim, m.effects, traj, error), error);
  char folder[] = "/tmp/circdiag-nomodels-XXXXXX";
  BOOST_TEST_REQUIRE(::mkdtemp(folder) != nullptr);
  AnalysisOptions options;
  options.suggestions = false;
  options.models_dir = folder;
  AnalysisResult without;
  BOOST_TEST_REQUIRE(analyze(traj, options, without, error), error);
  BOOST_TEST(!without.recognition.present);
  options.models_dir = default_model_dir();
  AnalysisResult with;
  BOOST_TEST_REQUIRE(analyze(traj, options, with, error), error);
  BOOST_TEST_REQUIRE(with.recognition.present);
  BOOST_TEST(with.recognition.svm_class == "backlash");
  BOOST_TEST(with.recognition.rbf[class_index("backlash")] >= kRbfThreshold);
  ::rmdir(folder);
}

// The training machines' background effects come from the catalogue
// (background_param()): those of the plane XY, each at the parameter
// background_value() gives for its radial amplitude, which is the largest
// deviation its own signature draws on that circle.
BOOST_AUTO_TEST_CASE(background_effects_come_from_the_catalogue_at_their_radial_amplitude) {
  SimOptions o;
  o.radius_mm = 50;
  o.feed_mm_min = 1000;
  o.noise_um = 0;
  Trajectory traj;
  CircleTest test;
  std::string error;
  BOOST_REQUIRE_MESSAGE(simulate(o, {}, traj, error) && find_circle_test(traj, test, error), error);
  const FitContext ctx{traj, test};
  std::set<std::string> background;
  for (const auto& e : effect_library()) {
    if (e->background_param().empty() || !effect_in_plane(*e, kPlaneXY)) continue;
    background.insert(e->name());
    const double amplitude_um = 2.0;
    const double value = e->background_value(amplitude_um, test.radius_mm, test.feed_mm_min);
    Eigen::MatrixXd cols(test.samples(), e->columns());
    e->design(ctx, 0, cols);
    BOOST_TEST(cols.col(0).cwiseAbs().maxCoeff() * value == amplitude_um, boost::test_tools::tolerance(0.1));
  }
  BOOST_TEST((background == std::set<std::string>{"squareness", "servo_mismatch", "lateral_play_x", "lateral_play_y"}));

  // Drawn: only those (besides the class's own effects and the centre), X
  // and Y both over the draws, a gap positive, the others of both signs.
  MachineRanges ranges = MachineRanges::widened();
  ranges.background_probability = 1;
  std::mt19937 rng(20261216);
  ClassSet backlash{};
  backlash[class_index("backlash")] = true;
  std::set<std::string> drawn;
  std::map<std::string, std::set<int>> signs;
  for (int i = 0; i < 40; ++i) {
    const Machine m = random_machine(rng, backlash, false, ranges);
    for (const auto& [name, params] : m.effects) {
      if (name == "center" || class_of_effect(name) == class_index("backlash")) continue;
      drawn.insert(name);
      const double v = params.at(find_effect(name)->background_param());
      signs[name].insert(v > 0 ? 1 : -1);
    }
  }
  BOOST_TEST((drawn == background));
  BOOST_TEST((signs["squareness"] == std::set<int>{-1, 1}));
  BOOST_TEST((signs["servo_mismatch"] == std::set<int>{-1, 1}));
  BOOST_TEST((signs["lateral_play_x"] == std::set<int>{1}));
}
