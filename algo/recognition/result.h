// What the paper's graphic recognition says about one analysed test (the
// `recognition` block of the result JSON, DESIGN.md). Filled by
// recognize() (recognize.h); carried by AnalysisResult.
#pragma once
#include <array>
#include <string>
#include <vector>

namespace circdiag {

struct RecognitionResult {
  bool present = false;
  std::array<double, 32> features_ccw{}, features_cw{};
  // The five classes named for the test's plane, in the order of `rbf`
  // (recognition::class_names_in_plane: XY backlash, reversal_spike,
  // cyclic_x, cyclic_y, scale_mismatch; ZX ... cyclic_z, cyclic_x ...).
  std::array<std::string, 5> classes;
  std::string svm_class;      // one of the five, or "unknown" (the reject option)
  std::string svm_nearest;    // the class the SVM votes for, also when it says "unknown"
  double svm_confidence = 1;  // calibrated p-value: min(margin's, distance's)
  double svm_margin = 0, svm_distance = 0;
  double rbf_confidence = 1;    // calibrated p-value of the largest hidden activation
  double reject_alpha = 0;      // an answer below this confidence is "unknown"
  std::array<double, 5> rbf{};  // one per class of `classes`
  std::vector<std::string> detected;  // empty when the SVM or the RBF network says "unknown"
};

}  // namespace circdiag
