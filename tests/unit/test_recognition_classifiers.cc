// The shipped models (models/, trained by `circdiag train` with its fixed
// seeds on the widened ranges, MachineRanges::widened()) on held-out
// simulated machines never seen in training or calibration:
// - the SVM on 500 single-error machines from the widened ranges (radius
//   10-250 mm, feed 300-6000 mm/min, noise 0.05-1 µm, spike time constants
//   5-80 ms, pitches 2-25 mm, scale 10-200 ppm, background squareness,
//   servo mismatch and lateral play): at least 97 % right when forced, and
//   its reject option calls at most 3 % of them "unknown";
// - the same on 250 machines from the paper's original ranges;
// - the paper's sample 5 and three machines with an error outside the five
//   classes (a guideway dent, a vibration, lateral play): "unknown";
// - the RBF network's exact-match rate on 300 composite machines (1-4
//   errors) against the floor measured when it was built (see kRbfExactFloor).
#define BOOST_TEST_MODULE recognition_classifiers
#include <boost/test/unit_test.hpp>

#include "recognition/evaluation.h"
#include "recognition/recognize.h"

using namespace circdiag;
using namespace circdiag::recognition;

namespace {
// Measured with the shipped models on this held-out set: see
// docs/recognition.md. The floor leaves a margin of a few points.
// (240 centres, spread 3, on composites from the widened ranges; the
// paper's 15 / 0.9 measured 15.8 % on such machines in `circdiag evaluate`.)
constexpr double kRbfExactFloor = 0.35;  // measured 39.3 % (118 / 300)
constexpr std::uint32_t kSingleSeed = 9090001, kCompositeSeed = 9090002;

const Models& shipped() {
  static Models m;
  static bool loaded = false;
  if (!loaded) {
    std::string error;
    BOOST_REQUIRE_MESSAGE(load_models(std::string(CIRCDIAG_SOURCE_DIR) + "/models", m, error),
                          error << " (retrain: circdiag train --out models)");
    loaded = true;
  }
  return m;
}
}  // namespace

namespace {
// Forced accuracy, and the share the reject option calls "unknown".
void check_singles(const MachineRanges& ranges, int per_class, double min_accuracy) {
  const Models& models = shipped();
  MachineSet singles;
  std::string error;
  BOOST_REQUIRE_MESSAGE(
      featurize(single_error_machines(kSingleSeed, per_class, ranges), singles, error, 2), error);
  SvmScore s = score_svm(models.svm, singles);
  int rejected = 0, answered_right = 0;
  std::vector<int> truth = singles.single_labels();
  for (std::size_t i = 0; i < singles.features.size(); ++i) {
    SvmAnswer a = models.svm.answer(singles.features[i]);
    BOOST_TEST(a.confidence >= 0.0);
    BOOST_TEST(a.confidence <= 1.0);
    if (a.answer < 0)
      ++rejected;
    else
      answered_right += a.answer == truth[i];
  }
  BOOST_TEST_MESSAGE(ranges.name << ": SVM " << s.correct << " / " << s.cases << " = "
                                 << 100 * s.accuracy() << " %; rejected " << rejected
                                 << ", right of the answered " << answered_right);
  for (int t = 0; t < kClassCount; ++t) {
    std::string row = "  " + class_names()[t] + ":";
    for (int k = 0; k < kClassCount; ++k) row += " " + std::to_string(s.confusion[t][k]);
    BOOST_TEST_MESSAGE(row);
  }
  BOOST_TEST(s.cases == kClassCount * per_class);
  BOOST_TEST(s.accuracy() >= min_accuracy);
  BOOST_TEST(rejected <= 0.03 * s.cases);  // known single errors called "unknown" in at most 3 %
  BOOST_TEST(answered_right >= 0.97 * (s.cases - rejected));
}
}  // namespace

BOOST_AUTO_TEST_CASE(svm_on_500_held_out_machines_from_the_widened_ranges) {
  check_singles(MachineRanges::widened(), 100, 0.97);
}

BOOST_AUTO_TEST_CASE(svm_on_250_held_out_machines_from_the_paper_ranges) {
  check_singles(MachineRanges::paper(), 50, 0.97);
}

BOOST_AUTO_TEST_CASE(errors_outside_the_five_classes_are_unknown) {
  const Models& models = shipped();
  for (const NamedMachine& nm : unknown_machines()) {
    RunFeatures f;
    std::string error;
    BOOST_REQUIRE_MESSAGE(machine_features(nm.machine, f, error), error);
    SvmAnswer a = models.svm.answer(f);
    BOOST_TEST_MESSAGE(nm.name << ": nearest " << class_names()[a.best] << ", margin " << a.margin
                               << ", distance " << a.distance << ", confidence " << a.confidence);
    BOOST_TEST(a.answer == -1, nm.name << " named " << class_names()[a.best]);
    BOOST_TEST(a.confidence < models.svm.calibration.alpha, nm.name);
    // Through analyze's path: class "unknown", nothing detected.
    Trajectory traj;
    CircleTest test;
    BOOST_REQUIRE(simulate_machine(nm.machine, traj, test, error));
    RecognitionResult r;
    BOOST_REQUIRE_MESSAGE(
        recognize(traj, test, std::string(CIRCDIAG_SOURCE_DIR) + "/models", r, error), error);
    BOOST_TEST(r.svm_class == "unknown", nm.name);
    BOOST_TEST(r.svm_nearest == class_names()[a.best]);
    BOOST_TEST(r.svm_confidence == a.confidence, boost::test_tools::tolerance(1e-12));
    BOOST_TEST(r.detected.empty(), nm.name);
  }
}

BOOST_AUTO_TEST_CASE(rbf_exact_match_on_held_out_composite_machines) {
  const Models& models = shipped();
  MachineSet composites;
  std::string error;
  BOOST_REQUIRE_MESSAGE(featurize(composite_machines(kCompositeSeed, 300, MachineRanges::widened()),
                                  composites, error, 2),
                        error);
  MultiLabelScore s = score_rbf(models.rbf, composites);
  BOOST_TEST_MESSAGE("RBF exact match: " << s.exact << " / " << s.cases << " = " << 100 * s.exact_rate()
                                         << " % (floor " << 100 * kRbfExactFloor << " %)");
  for (int k = 0; k < kClassCount; ++k)
    BOOST_TEST_MESSAGE("  " << class_names()[k] << ": precision " << s.precision(k) << ", recall " << s.recall(k));
  BOOST_TEST(s.exact_rate() >= kRbfExactFloor);
  // What it does say, it mostly says right: precision of every output.
  for (int k = 0; k < kClassCount; ++k)
    BOOST_TEST(s.precision(k) >= 0.85, class_names()[k]);  // measured 0.93 .. 1.0
}

BOOST_AUTO_TEST_CASE(recognize_fills_the_json_block) {
  Machine m = single_error_machines(kSingleSeed + 7, 1)[3];  // cyclic_y
  Trajectory traj;
  CircleTest test;
  std::string error;
  BOOST_REQUIRE(simulate_machine(m, traj, test, error));
  RecognitionResult r;
  BOOST_REQUIRE_MESSAGE(recognize(traj, test, std::string(CIRCDIAG_SOURCE_DIR) + "/models", r, error), error);
  BOOST_TEST(r.present);
  BOOST_TEST(r.svm_class == "cyclic_y");
  BOOST_TEST(r.svm_nearest == "cyclic_y");
  BOOST_TEST(r.svm_confidence >= r.reject_alpha);
  BOOST_TEST(r.reject_alpha > 0.0);
  double sum_cnt = 0;
  for (int s = 0; s < kSectorCount; ++s) sum_cnt += r.features_cw[kSectorCount + s];
  BOOST_TEST(sum_cnt == 1.0, boost::test_tools::tolerance(1e-9));
  for (const std::string& d : r.detected) BOOST_TEST(class_index(d) >= 0);
  // Missing models: false with one line, nothing filled.
  RecognitionResult none;
  BOOST_TEST(!recognize(traj, test, "/nonexistent/models", none, error));
  BOOST_TEST(!none.present);
  BOOST_TEST(error.find('\n') == std::string::npos);
}
