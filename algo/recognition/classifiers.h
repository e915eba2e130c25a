// The paper's two classifiers over the 32 features of the cw run:
// an SVM (OpenCV ml::SVM, C-SVC, RBF kernel; OpenCV's multi-class is
// one-vs-one, the paper's pairwise scheme) for single errors, and an RBF
// network (k-means centres and widths, least-squares output layer) with five
// outputs coded as Table 3 for composite errors, read against 0.7.
// Model files: versioned YAML written through cv::FileStorage, with the
// feature definition and the training settings inside.
#pragma once
#include <Eigen/Dense>
#include <array>
#include <cstdint>
#include <opencv2/ml.hpp>
#include <string>
#include <vector>

#include "features.h"
#include "machines.h"

namespace circdiag::recognition {

constexpr int kModelFormatVersion = 1;
constexpr double kRbfThreshold = 0.7;
extern const char* const kSvmFileName;  // "recognition-svm.yml"
extern const char* const kRbfFileName;  // "recognition-rbf.yml"

// ---- SVM -----------------------------------------------------------------

struct SvmTrainOptions {
  int folds = 5;
  std::uint32_t seed = 1;
  std::vector<double> c_grid{0.3, 1, 3, 10, 30, 100, 300, 1000};
  std::vector<double> gamma_grid{0.1, 0.3, 1, 3, 10, 30, 100};
};

struct SvmModel {
  cv::Ptr<cv::ml::SVM> svm;
  double c = 0, gamma = 0;
  double cv_accuracy = -1;  // of the chosen (C, gamma), k-fold; -1 when not cross-validated
  std::string training;     // settings text, stored in the file
  int predict(const FeatureVector& f) const;  // class index
};

// Grid search over (C, gamma) by k-fold cross-validation (folds stratified
// by class, shuffled with the seed), then a final fit on all samples.
bool train_svm(const std::vector<FeatureVector>& x, const std::vector<int>& label, const SvmTrainOptions& options,
               SvmModel& out, std::string& error);
// Fixed (C, gamma), no cross-validation (the paper's 15-sample experiment).
bool train_svm_fixed(const std::vector<FeatureVector>& x, const std::vector<int>& label, double c, double gamma,
                     SvmModel& out, std::string& error);

// ---- RBF network -----------------------------------------------------------

struct RbfTrainOptions {
  int hidden_units = 15;
  double spread = 0.9;       // width = spread × the k-means width of the cluster
  double goal_mse = 0.001;   // target mean squared output error
  int kmeans_iterations = 100;
  std::uint32_t seed = 1;
};

struct RbfNetwork {
  Eigen::MatrixXd centres;    // hidden_units × 32
  Eigen::VectorXd widths;     // hidden_units
  Eigen::MatrixXd weights;    // hidden_units × 5
  Eigen::VectorXd theta;      // 5 (output offsets: Y_k = Σ_j w_jk Z_j − θ_k)
  double train_mse = -1;
  bool goal_reached = false;
  std::string training;
  std::array<double, kClassCount> predict(const FeatureVector& f) const;
  Eigen::VectorXd hidden(const FeatureVector& f) const;
};

bool train_rbf(const std::vector<FeatureVector>& x, const std::vector<ClassSet>& target,
               const RbfTrainOptions& options, RbfNetwork& out, std::string& error);

// ---- Model files -------------------------------------------------------------

struct Models {
  SvmModel svm;
  RbfNetwork rbf;
};

// Writes both files into `dir` (created if missing), atomically.
bool save_models(const std::string& dir, const Models& models, std::string& error);
// Reads both; false with one line naming the file on a missing, corrupt,
// wrong-version or other-features model.
bool load_models(const std::string& dir, Models& models, std::string& error);
// Same, from the files' text (paths only name them in messages).
bool load_models_from_text(const std::string& svm_text, const std::string& svm_path, const std::string& rbf_text,
                           const std::string& rbf_path, Models& models, std::string& error);

// A short hash of a text (FNV-1a, hex), used to name feature definitions.
std::string short_hash(const std::string& text);

}  // namespace circdiag::recognition
