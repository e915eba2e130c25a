// The shipped models (models/, trained by `circdiag train` with its fixed
// seeds) on held-out simulated machines never seen in training:
// - the SVM on 500 single-error machines: at least 99 % right, at realistic
//   signal-to-noise: sensor noise σ 0.1-0.5 µm per axis, error sizes backlash
//   3-15 µm, reversal spike 4-16 µm, cyclic 1.5-6 µm, scale mismatch 2-8 µm
//   radial (size / σ from 3 to 160), radius 10-150 mm, feed 500-3000 mm/min;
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
constexpr double kRbfExactFloor = 0.17;  // measured 20.7 % (62 / 300)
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

BOOST_AUTO_TEST_CASE(svm_on_500_held_out_single_error_machines) {
  const Models& models = shipped();
  MachineSet singles;
  std::string error;
  BOOST_REQUIRE_MESSAGE(featurize(single_error_machines(kSingleSeed, 100), singles, error, 2), error);
  SvmScore s = score_svm(models.svm, singles);
  BOOST_TEST_MESSAGE("SVM: " << s.correct << " / " << s.cases << " = " << 100 * s.accuracy() << " %");
  for (int t = 0; t < kClassCount; ++t) {
    std::string row = "  " + class_names()[t] + ":";
    for (int k = 0; k < kClassCount; ++k) row += " " + std::to_string(s.confusion[t][k]);
    BOOST_TEST_MESSAGE(row);
  }
  BOOST_TEST(s.cases == 500);
  BOOST_TEST(s.accuracy() >= 0.99);
}

BOOST_AUTO_TEST_CASE(rbf_exact_match_on_held_out_composite_machines) {
  const Models& models = shipped();
  MachineSet composites;
  std::string error;
  BOOST_REQUIRE_MESSAGE(featurize(composite_machines(kCompositeSeed, 300), composites, error, 2), error);
  MultiLabelScore s = score_rbf(models.rbf, composites);
  BOOST_TEST_MESSAGE("RBF exact match: " << s.exact << " / " << s.cases << " = " << 100 * s.exact_rate()
                                         << " % (floor " << 100 * kRbfExactFloor << " %)");
  for (int k = 0; k < kClassCount; ++k)
    BOOST_TEST_MESSAGE("  " << class_names()[k] << ": precision " << s.precision(k) << ", recall " << s.recall(k));
  BOOST_TEST(s.exact_rate() >= kRbfExactFloor);
  // What it does say, it mostly says right: precision of every output.
  for (int k = 0; k < kClassCount; ++k) BOOST_TEST(s.precision(k) >= 0.65, class_names()[k]);  // measured 0.71 .. 1.0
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
