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

constexpr int kModelFormatVersion = 2;  // 2: with the reject option (issue 19)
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

// ---- Reject option ("unknown") ----------------------------------------------
//
// Conformal p-values against held-out calibration machines of the five
// classes (never used in training): how many known machines look less
// typical than this one. The SVM's is the smaller of two: its decision
// margin (the winner's smallest pairwise decision value) and the distance to
// the training data of the class it names (per-class k-means centres, the
// distance in units of the nearest centre's cluster width). The RBF
// network's is its largest hidden activation. An answer whose p-value is
// below `alpha` is "unknown".
struct RejectCalibration {
  std::vector<double> svm_margin, svm_distance, rbf_activation;  // sorted ascending
  double alpha = 0.01;
  int machines = 0;  // calibration machines
  // (1 + #{calibration value <= v}) / (n + 1); 1 when not calibrated.
  static double p_low(const std::vector<double>& sorted, double v);
  // (1 + #{calibration value >= v}) / (n + 1).
  static double p_high(const std::vector<double>& sorted, double v);
};

// Per-class k-means of the SVM's training machines over the features of
// both runs, [cw (32), ccw (32)]: the SVM reads the cw run only, but an
// error outside the five can look like one of them in one run and not in
// the other (lateral play's kinks flip with the direction of the run).
constexpr int kNoveltyDims = 2 * kFeatureCount;
Eigen::VectorXd novelty_vector(const RunFeatures& f);
struct NoveltyModel {
  Eigen::MatrixXd centres;   // rows: centres of all classes, kNoveltyDims columns
  Eigen::VectorXd widths;    // RMS distance of the cluster's members
  Eigen::VectorXi class_of;  // class of each centre
  // Smallest |x - c_j| / width_j over the centres of class k.
  double distance(const Eigen::VectorXd& x, int k) const;
};

struct SvmAnswer {
  int best = -1;        // the class the SVM votes for
  int answer = -1;      // best, or -1 when rejected ("unknown")
  double margin = 0;    // winner's smallest pairwise decision value
  double distance = 0;  // to the training data of class `best`
  double p_margin = 1, p_distance = 1;
  double confidence = 1;  // min(p_margin, p_distance)
};

struct SvmModel {
  cv::Ptr<cv::ml::SVM> svm;
  NoveltyModel novelty;
  RejectCalibration calibration;
  double c = 0, gamma = 0;
  double cv_accuracy = -1;  // of the chosen (C, gamma), k-fold; -1 when not cross-validated
  std::string training;     // settings text, stored in the file
  int predict(const FeatureVector& f) const;  // class index (forced: no reject)
  // Pairwise decision values d[i][j] (i < j; > 0 votes for i), as OpenCV's.
  std::array<std::array<double, kClassCount>, kClassCount> decisions(const FeatureVector& f) const;
  SvmAnswer answer(const RunFeatures& f) const;  // the cw run, with the reject option (both runs)
  // One run only (a picture): the margin's p-value alone, no distance (p_distance 1).
  SvmAnswer answer_one_run(const FeatureVector& cw) const;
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
  // Default by held-out results (`circdiag evaluate`'s sweep on the widened
  // ranges); the paper's 15 / 0.9 is TrainingSettings::paper() (--config paper).
  int hidden_units = 240;
  double spread = 3.0;       // width = spread × the k-means width of the cluster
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
  RejectCalibration calibration;  // rbf_activation used
  std::array<double, kClassCount> predict(const FeatureVector& f) const;
  Eigen::VectorXd hidden(const FeatureVector& f) const;
  double max_activation(const FeatureVector& f) const { return hidden(f).maxCoeff(); }
  double confidence(const FeatureVector& f) const {  // p-value of the largest activation
    return RejectCalibration::p_low(calibration.rbf_activation, max_activation(f));
  }
};

bool train_rbf(const std::vector<FeatureVector>& x, const std::vector<ClassSet>& target,
               const RbfTrainOptions& options, RbfNetwork& out, std::string& error);

// Trains the per-class novelty model on the SVM's training data.
bool train_novelty(const std::vector<RunFeatures>& x, const std::vector<int>& label,
                   int centres_per_class, std::uint32_t seed, NoveltyModel& out,
                   std::string& error);
// Fills both models' calibration from held-out machines: single-error ones
// (SVM margin and distance, RBF activation) and composite ones (RBF).
void calibrate(const std::vector<RunFeatures>& singles, const std::vector<RunFeatures>& composites,
               double alpha, SvmModel& svm, RbfNetwork& rbf);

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
