#include "classifiers.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <numeric>
#include <random>

#include "../trajectory.h"

namespace circdiag::recognition {

const char* const kSvmFileName = "recognition-svm.yml";
const char* const kRbfFileName = "recognition-rbf.yml";

namespace {

cv::Mat to_mat(const std::vector<FeatureVector>& x) {
  cv::Mat m(static_cast<int>(x.size()), kFeatureCount, CV_32F);
  for (std::size_t i = 0; i < x.size(); ++i)
    for (int j = 0; j < kFeatureCount; ++j) m.at<float>(static_cast<int>(i), j) = static_cast<float>(x[i][j]);
  return m;
}

cv::Ptr<cv::ml::SVM> make_svm(double c, double gamma) {
  cv::Ptr<cv::ml::SVM> svm = cv::ml::SVM::create();
  svm->setType(cv::ml::SVM::C_SVC);
  svm->setKernel(cv::ml::SVM::RBF);
  svm->setC(c);
  svm->setGamma(gamma);
  svm->setTermCriteria(cv::TermCriteria(cv::TermCriteria::MAX_ITER + cv::TermCriteria::EPS, 20000, 1e-6));
  return svm;
}

bool fit_svm(const cv::Mat& x, const std::vector<int>& label, double c, double gamma, cv::Ptr<cv::ml::SVM>& out,
             std::string& error) {
  cv::Mat y(static_cast<int>(label.size()), 1, CV_32S);
  for (std::size_t i = 0; i < label.size(); ++i) y.at<int>(static_cast<int>(i)) = label[i];
  out = make_svm(c, gamma);
  try {
    if (!out->train(cv::ml::TrainData::create(x, cv::ml::ROW_SAMPLE, y))) {
      error = "SVM training failed";
      return false;
    }
  } catch (const cv::Exception& e) {
    error = std::string("SVM training failed: ") + e.what();
    return false;
  }
  return true;
}

// k-means++ seeding, then Lloyd iterations, on the rows of X. Returns the
// centres and each row's cluster.
void kmeans(const Eigen::MatrixXd& X, int h, int iterations, std::mt19937& rng, Eigen::MatrixXd& C,
            std::vector<int>& assign) {
  const int n = static_cast<int>(X.rows());
  C.resize(h, X.cols());
  C.row(0) = X.row(std::uniform_int_distribution<int>(0, n - 1)(rng));
  Eigen::VectorXd nearest = Eigen::VectorXd::Constant(n, std::numeric_limits<double>::max());
  for (int j = 1; j < h; ++j) {
    for (int i = 0; i < n; ++i)
      nearest(i) = std::min(nearest(i), (X.row(i) - C.row(j - 1)).squaredNorm());
    std::discrete_distribution<int> pick(nearest.data(), nearest.data() + n);
    C.row(j) =
        X.row(nearest.sum() > 0 ? pick(rng) : std::uniform_int_distribution<int>(0, n - 1)(rng));
  }
  assign.assign(n, -1);
  for (int it = 0; it < iterations; ++it) {
    bool changed = false;
    for (int i = 0; i < n; ++i) {
      int best = 0;
      double bd = std::numeric_limits<double>::max();
      for (int j = 0; j < h; ++j) {
        double d = (X.row(i) - C.row(j)).squaredNorm();
        if (d < bd) {
          bd = d;
          best = j;
        }
      }
      if (assign[i] != best) changed = true;
      assign[i] = best;
    }
    Eigen::MatrixXd sum = Eigen::MatrixXd::Zero(h, X.cols());
    Eigen::VectorXi count = Eigen::VectorXi::Zero(h);
    for (int i = 0; i < n; ++i) {
      sum.row(assign[i]) += X.row(i);
      ++count(assign[i]);
    }
    for (int j = 0; j < h; ++j) {
      if (count(j) > 0) {
        C.row(j) = sum.row(j) / count(j);
      } else {  // empty cluster: reseed at the point farthest from its centre
        int far = 0;
        double fd = -1;
        for (int i = 0; i < n; ++i) {
          double d = (X.row(i) - C.row(assign[i])).squaredNorm();
          if (d > fd) {
            fd = d;
            far = i;
          }
        }
        C.row(j) = X.row(far);
        changed = true;
      }
    }
    if (!changed) break;
  }
}

// The RMS distance of cluster j's members to its centre (half the distance
// to the nearest other centre for a cluster of one).
double cluster_width(const Eigen::MatrixXd& X, const Eigen::MatrixXd& C,
                     const std::vector<int>& assign, int j) {
  double s = 0;
  int c = 0;
  for (int i = 0; i < X.rows(); ++i)
    if (assign[i] == j) {
      s += (X.row(i) - C.row(j)).squaredNorm();
      ++c;
    }
  double w = c > 1 ? std::sqrt(s / c) : 0;
  if (!(w > 1e-6)) {
    double nn = std::numeric_limits<double>::max();
    for (int k = 0; k < C.rows(); ++k)
      if (k != j) nn = std::min(nn, (C.row(k) - C.row(j)).norm());
    w = std::max(0.5 * nn, 1e-3);
  }
  return w;
}

Eigen::MatrixXd to_eigen(const std::vector<FeatureVector>& x) {
  Eigen::MatrixXd X(static_cast<Eigen::Index>(x.size()), kFeatureCount);
  for (std::size_t i = 0; i < x.size(); ++i)
    for (int j = 0; j < kFeatureCount; ++j) X(static_cast<Eigen::Index>(i), j) = x[i][j];
  return X;
}

}  // namespace

std::string short_hash(const std::string& text) {
  std::uint64_t h = 1469598103934665603ull;
  for (unsigned char ch : text) {
    h ^= ch;
    h *= 1099511628211ull;
  }
  char b[20];
  std::snprintf(b, sizeof b, "%08llx", static_cast<unsigned long long>(h & 0xffffffffull));
  return b;
}

// ---- SVM -----------------------------------------------------------------

int SvmModel::predict(const FeatureVector& f) const {
  cv::Mat row(1, kFeatureCount, CV_32F);
  for (int j = 0; j < kFeatureCount; ++j) row.at<float>(0, j) = static_cast<float>(f[j]);
  return static_cast<int>(std::lround(svm->predict(row)));
}

std::array<std::array<double, kClassCount>, kClassCount> SvmModel::decisions(
    const FeatureVector& f) const {
  std::array<std::array<double, kClassCount>, kClassCount> d{};
  const cv::Mat sv = svm->getSupportVectors();
  std::vector<double> kernel(static_cast<std::size_t>(sv.rows));
  const double g = svm->getGamma();
  for (int s = 0; s < sv.rows; ++s) {
    double d2 = 0;
    for (int j = 0; j < kFeatureCount; ++j) {
      double e =
          static_cast<double>(sv.at<float>(s, j)) - static_cast<double>(static_cast<float>(f[j]));
      d2 += e * e;
    }
    kernel[static_cast<std::size_t>(s)] = std::exp(-g * d2);
  }
  int df = 0;
  for (int i = 0; i < kClassCount; ++i)
    for (int j = i + 1; j < kClassCount; ++j, ++df) {
      cv::Mat alpha, index;
      double sum = -svm->getDecisionFunction(df, alpha, index);
      for (int k = 0; k < alpha.rows * alpha.cols; ++k)
        sum += alpha.at<double>(k) * kernel[static_cast<std::size_t>(index.at<int>(k))];
      d[i][j] = sum;
      d[j][i] = -sum;
    }
  return d;
}

Eigen::VectorXd novelty_vector(const RunFeatures& f) {
  Eigen::VectorXd v(kNoveltyDims);
  for (int j = 0; j < kFeatureCount; ++j) {
    v(j) = f.cw[j];
    v(kFeatureCount + j) = f.ccw[j];
  }
  return v;
}

namespace {
// The vote, the margin and its p-value; the distance is the caller's.
SvmAnswer vote(const SvmModel& m, const FeatureVector& cw) {
  SvmAnswer a;
  const auto d = m.decisions(cw);
  std::array<int, kClassCount> votes{};
  for (int i = 0; i < kClassCount; ++i)
    for (int j = i + 1; j < kClassCount; ++j) ++votes[d[i][j] > 0 ? i : j];
  a.best = static_cast<int>(std::max_element(votes.begin(), votes.end()) - votes.begin());
  a.margin = std::numeric_limits<double>::max();
  for (int j = 0; j < kClassCount; ++j)
    if (j != a.best) a.margin = std::min(a.margin, d[a.best][j]);
  a.p_margin = RejectCalibration::p_low(m.calibration.svm_margin, a.margin);
  return a;
}
SvmAnswer decide(const SvmModel& m, SvmAnswer a) {
  a.confidence = std::min(a.p_margin, a.p_distance);
  a.answer = a.confidence < m.calibration.alpha ? -1 : a.best;
  return a;
}
}  // namespace

SvmAnswer SvmModel::answer(const RunFeatures& f) const {
  SvmAnswer a = vote(*this, f.cw);
  a.distance = novelty.centres.rows() ? novelty.distance(novelty_vector(f), a.best) : 0;
  a.p_distance = RejectCalibration::p_high(calibration.svm_distance, a.distance);
  return decide(*this, a);
}

SvmAnswer SvmModel::answer_one_run(const FeatureVector& cw) const {
  return decide(*this, vote(*this, cw));
}

double RejectCalibration::p_low(const std::vector<double>& sorted, double v) {
  if (sorted.empty()) return 1;
  auto n = std::upper_bound(sorted.begin(), sorted.end(), v) - sorted.begin();
  return (1.0 + static_cast<double>(n)) / (static_cast<double>(sorted.size()) + 1.0);
}

double RejectCalibration::p_high(const std::vector<double>& sorted, double v) {
  if (sorted.empty()) return 1;
  auto n = sorted.end() - std::lower_bound(sorted.begin(), sorted.end(), v);
  return (1.0 + static_cast<double>(n)) / (static_cast<double>(sorted.size()) + 1.0);
}

double NoveltyModel::distance(const Eigen::VectorXd& x, int k) const {
  double best = std::numeric_limits<double>::max();
  for (Eigen::Index j = 0; j < centres.rows(); ++j)
    if (class_of(j) == k)
      best = std::min(best, (centres.row(j) - x.transpose()).norm() / widths(j));
  return best;
}

bool train_novelty(const std::vector<RunFeatures>& x, const std::vector<int>& label, int per_class,
                   std::uint32_t seed, NoveltyModel& out, std::string& error) {
  out = NoveltyModel{};
  std::vector<Eigen::MatrixXd> cs;
  std::vector<double> ws;
  std::vector<int> ks;
  std::mt19937 rng(seed);
  for (int k = 0; k < kClassCount; ++k) {
    std::vector<Eigen::VectorXd> xk;
    for (std::size_t i = 0; i < x.size(); ++i)
      if (label[i] == k) xk.push_back(novelty_vector(x[i]));
    const int h = std::min<int>(per_class, static_cast<int>(xk.size()) / 2);
    if (h < 1) {
      error = "novelty model: too few samples of class " + class_names()[k];
      return false;
    }
    Eigen::MatrixXd X(static_cast<Eigen::Index>(xk.size()), kNoveltyDims), C;
    for (std::size_t i = 0; i < xk.size(); ++i)
      X.row(static_cast<Eigen::Index>(i)) = xk[i].transpose();
    std::vector<int> assign;
    kmeans(X, h, 100, rng, C, assign);
    for (int j = 0; j < h; ++j) {
      cs.push_back(C.row(j));
      ws.push_back(cluster_width(X, C, assign, j));
      ks.push_back(k);
    }
  }
  const Eigen::Index m = static_cast<Eigen::Index>(cs.size());
  out.centres.resize(m, kNoveltyDims);
  out.widths.resize(m);
  out.class_of.resize(m);
  for (Eigen::Index j = 0; j < m; ++j) {
    out.centres.row(j) = cs[static_cast<std::size_t>(j)];
    out.widths(j) = ws[static_cast<std::size_t>(j)];
    out.class_of(j) = ks[static_cast<std::size_t>(j)];
  }
  return true;
}

void calibrate(const std::vector<RunFeatures>& singles, const std::vector<RunFeatures>& composites,
               double alpha, SvmModel& svm, RbfNetwork& rbf) {
  RejectCalibration& c = svm.calibration;
  c = RejectCalibration{};
  c.alpha = alpha;
  for (const RunFeatures& f : singles) {
    SvmAnswer a = svm.answer(f);  // uncalibrated: p-values 1
    c.svm_margin.push_back(a.margin);
    c.svm_distance.push_back(a.distance);
  }
  std::sort(c.svm_margin.begin(), c.svm_margin.end());
  std::sort(c.svm_distance.begin(), c.svm_distance.end());
  c.machines = static_cast<int>(singles.size());
  RejectCalibration& r = rbf.calibration;
  r = RejectCalibration{};
  r.alpha = alpha;
  for (const auto* set : {&singles, &composites})
    for (const RunFeatures& f : *set) r.rbf_activation.push_back(rbf.max_activation(f.cw));
  std::sort(r.rbf_activation.begin(), r.rbf_activation.end());
  r.machines = static_cast<int>(singles.size() + composites.size());
}

bool train_svm_fixed(const std::vector<FeatureVector>& x, const std::vector<int>& label, double c, double gamma,
                     SvmModel& out, std::string& error) {
  out = SvmModel{};
  if (x.empty() || x.size() != label.size()) {
    error = "SVM training needs samples with labels";
    return false;
  }
  if (!fit_svm(to_mat(x), label, c, gamma, out.svm, error)) return false;
  out.c = c;
  out.gamma = gamma;
  return true;
}

bool train_svm(const std::vector<FeatureVector>& x, const std::vector<int>& label, const SvmTrainOptions& o,
               SvmModel& out, std::string& error) {
  out = SvmModel{};
  const std::size_t n = x.size();
  if (n < static_cast<std::size_t>(2 * o.folds) || n != label.size()) {
    error = "SVM training needs at least two samples per fold";
    return false;
  }
  // Stratified folds: each class's samples shuffled and dealt round the folds.
  std::mt19937 rng(o.seed);
  std::vector<int> fold(n, 0);
  for (int k = 0; k < kClassCount; ++k) {
    std::vector<std::size_t> idx;
    for (std::size_t i = 0; i < n; ++i)
      if (label[i] == k) idx.push_back(i);
    std::shuffle(idx.begin(), idx.end(), rng);
    for (std::size_t j = 0; j < idx.size(); ++j) fold[idx[j]] = static_cast<int>(j % o.folds);
  }
  cv::Mat all = to_mat(x);
  double best_acc = -1, best_c = 0, best_gamma = 0;
  for (double c : o.c_grid)
    for (double gamma : o.gamma_grid) {
      int right = 0;
      for (int f = 0; f < o.folds; ++f) {
        std::vector<FeatureVector> tx;
        std::vector<int> ty;
        for (std::size_t i = 0; i < n; ++i)
          if (fold[i] != f) {
            tx.push_back(x[i]);
            ty.push_back(label[i]);
          }
        cv::Ptr<cv::ml::SVM> svm;
        if (!fit_svm(to_mat(tx), ty, c, gamma, svm, error)) return false;
        for (std::size_t i = 0; i < n; ++i)
          if (fold[i] == f && static_cast<int>(std::lround(svm->predict(all.row(static_cast<int>(i))))) == label[i])
            ++right;
      }
      double acc = static_cast<double>(right) / n;
      if (acc > best_acc + 1e-12) {
        best_acc = acc;
        best_c = c;
        best_gamma = gamma;
      }
    }
  if (!fit_svm(all, label, best_c, best_gamma, out.svm, error)) return false;
  out.c = best_c;
  out.gamma = best_gamma;
  out.cv_accuracy = best_acc;
  return true;
}

// ---- RBF network -------------------------------------------------------------

Eigen::VectorXd RbfNetwork::hidden(const FeatureVector& f) const {
  Eigen::Map<const Eigen::Matrix<double, 1, kFeatureCount>> xf(f.data());
  Eigen::VectorXd z(centres.rows());
  for (int j = 0; j < centres.rows(); ++j) {
    double d2 = (centres.row(j) - xf).squaredNorm();
    z(j) = std::exp(-d2 / (widths(j) * widths(j)));
  }
  return z;
}

std::array<double, kClassCount> RbfNetwork::predict(const FeatureVector& f) const {
  Eigen::VectorXd y = weights.transpose() * hidden(f) - theta;
  std::array<double, kClassCount> out{};
  for (int k = 0; k < kClassCount; ++k) out[k] = y(k);
  return out;
}

bool train_rbf(const std::vector<FeatureVector>& x, const std::vector<ClassSet>& target, const RbfTrainOptions& o,
               RbfNetwork& out, std::string& error) {
  out = RbfNetwork{};
  const int n = static_cast<int>(x.size()), h = o.hidden_units;
  if (n < h || x.size() != target.size() || h < 1) {
    error = "RBF training needs at least as many samples as hidden units";
    return false;
  }
  Eigen::MatrixXd X = to_eigen(x);
  std::mt19937 rng(o.seed);
  Eigen::MatrixXd C;
  std::vector<int> assign;
  kmeans(X, h, o.kmeans_iterations, rng, C, assign);
  // Widths: the k-means width of each cluster × spread.
  Eigen::VectorXd width(h);
  for (int j = 0; j < h; ++j) width(j) = o.spread * cluster_width(X, C, assign, j);
  out.centres = C;
  out.widths = width;

  // Output layer: least squares (the fixed point of LMS) on [Z, -1].
  Eigen::MatrixXd A(n, h + 1), T(n, kClassCount);
  for (int i = 0; i < n; ++i) {
    A.row(i).head(h) = out.hidden(x[i]).transpose();
    A(i, h) = -1.0;
    for (int k = 0; k < kClassCount; ++k) T(i, k) = target[i][k] ? 1.0 : 0.0;
  }
  Eigen::MatrixXd AtA = A.transpose() * A;
  AtA.diagonal().array() += 1e-9 * std::max(1.0, AtA.trace());
  Eigen::MatrixXd B = AtA.ldlt().solve(A.transpose() * T);
  if (!B.allFinite()) {
    error = "RBF output layer: least squares failed";
    return false;
  }
  out.weights = B.topRows(h);
  out.theta = B.row(h).transpose();
  out.train_mse = (A * B - T).squaredNorm() / (static_cast<double>(n) * kClassCount);
  out.goal_reached = out.train_mse <= o.goal_mse;
  return true;
}

// ---- Model files -------------------------------------------------------------

namespace {

cv::Mat eigen_to_mat(const Eigen::MatrixXd& m) {
  cv::Mat out(static_cast<int>(m.rows()), static_cast<int>(m.cols()), CV_64F);
  for (int i = 0; i < m.rows(); ++i)
    for (int j = 0; j < m.cols(); ++j) out.at<double>(i, j) = m(i, j);
  return out;
}

bool mat_to_eigen(const cv::Mat& m, Eigen::MatrixXd& out) {
  if (m.empty() || m.type() != CV_64F) return false;
  out.resize(m.rows, m.cols);
  for (int i = 0; i < m.rows; ++i)
    for (int j = 0; j < m.cols; ++j) out(i, j) = m.at<double>(i, j);
  return out.allFinite();
}

void write_header(cv::FileStorage& fs, const char* format, const std::string& training) {
  fs << "format" << format;
  fs << "format_version" << kModelFormatVersion;
  fs << "feature_definition" << feature_definition();
  fs << "feature_hash" << short_hash(feature_definition());
  fs << "classes" << "backlash reversal_spike cyclic_x cyclic_y scale_mismatch";
  fs << "training" << training;
}

// Checks format, version and feature definition; the message names the file.
bool check_header(const cv::FileStorage& fs, const char* format, const std::string& path, std::string& error) {
  std::string got_format = fs["format"].isString() ? fs["format"].string() : "";
  if (got_format != format) {
    error = "model file '" + path + "' is not a " + format + " model (corrupt or wrong file); run 'circdiag train'";
    return false;
  }
  int version = fs["format_version"].isInt() ? static_cast<int>(fs["format_version"]) : -1;
  if (version != kModelFormatVersion) {
    error = "model file '" + path + "' has format version " + std::to_string(version) + ", this build reads " +
            std::to_string(kModelFormatVersion) + "; run 'circdiag train'";
    return false;
  }
  std::string def = fs["feature_definition"].isString() ? fs["feature_definition"].string() : "";
  if (def != feature_definition()) {
    error = "model file '" + path + "' was trained on other features (definition " + short_hash(def) +
            ", this build computes " + short_hash(feature_definition()) + "); run 'circdiag train'";
    return false;
  }
  return true;
}

bool read_text_file(const std::string& path, std::string& text, std::string& error) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) {
    error = "model file '" + path + "' not found; run 'circdiag train' or set CIRCDIAG_MODELS";
    return false;
  }
  std::ifstream in(path, std::ios::binary);
  text.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  if (!in || in.bad()) {
    error = "model file '" + path + "' cannot be read";
    return false;
  }
  return true;
}

// OpenCV allocates a stored matrix from its `rows`, `cols` (or `sizes`) and
// `dt` before it reads `data`: a damaged header ("cols: q", "rows: 2e9")
// makes it ask for hundreds of GB. Every matrix node of the file must have
// sane dimensions and exactly as many data values as they say, else the
// file is refused before OpenCV reads a matrix from it.
bool matrix_nodes_consistent(const cv::FileNode& node, int depth) {
  constexpr long long kMaxElements = 10'000'000;
  if (depth > 32) return false;
  if (node.isMap()) {
    const cv::FileNode data = node["data"];
    const bool has_dims = !node["rows"].empty() || !node["cols"].empty() || !node["sizes"].empty();
    if (has_dims || (!data.empty() && !node["dt"].empty())) {
      long long elements = 1;
      if (!node["sizes"].empty()) {
        const cv::FileNode sizes = node["sizes"];
        if (!sizes.isSeq() || sizes.size() == 0 || sizes.size() > 8) return false;
        for (const cv::FileNode& d : sizes) {
          if (!d.isInt() || static_cast<int>(d) < 0) return false;
          elements *= static_cast<int>(d);
          if (elements > kMaxElements) return false;
        }
      } else {
        const cv::FileNode rows = node["rows"], cols = node["cols"];
        if (!rows.isInt() || !cols.isInt()) return false;
        const int r = static_cast<int>(rows), c = static_cast<int>(cols);
        if (r < 0 || c < 0 || static_cast<long long>(r) * c > kMaxElements) return false;
        elements = static_cast<long long>(r) * c;
      }
      const cv::FileNode dt = node["dt"];
      if (!dt.isString()) return false;
      const std::string type = dt.string();
      std::size_t digits = 0;
      while (digits < type.size() && std::isdigit(static_cast<unsigned char>(type[digits]))) ++digits;
      const int channels = digits == 0 ? 1 : std::atoi(type.substr(0, std::min<std::size_t>(digits, 3)).c_str());
      if (channels < 1 || channels > 4 || digits + 1 != type.size() || std::string("ucwsifdh").find(type.back()) == std::string::npos)
        return false;
      elements *= channels;
      if (elements == 0) return data.empty() || (data.isSeq() && data.size() == 0);
      return data.isSeq() && static_cast<long long>(data.size()) == elements;
    }
    for (const cv::FileNode& child : node)
      if (!matrix_nodes_consistent(child, depth + 1)) return false;
    return true;
  }
  if (node.isSeq()) {
    for (const cv::FileNode& child : node)
      if (!matrix_nodes_consistent(child, depth + 1)) return false;
  }
  return true;
}

// OpenCV's SVM reader trusts the counts of the file: it sizes its arrays
// from `sv_total`, `var_count` and each decision function's `sv_count`, and
// prediction indexes the support vectors with `index` unchecked. Checked
// here first: the counts agree with the data and every index is in range.
bool int_in(const cv::FileNode& n, int lo, int hi) {
  return n.isInt() && static_cast<int>(n) >= lo && static_cast<int>(n) <= hi;
}

bool seq_of_numbers(const cv::FileNode& n, std::size_t count) {
  if (!n.isSeq() || n.size() != count) return false;
  for (const cv::FileNode& v : n)
    if (!v.isInt() && !v.isReal()) return false;
  return true;
}

bool svm_node_consistent(const cv::FileNode& svm) {
  constexpr int kMaxSupportVectors = 1'000'000;
  if (!svm.isMap() || !int_in(svm["var_count"], 1, 4096) || !int_in(svm["class_count"], 2, 64) ||
      !int_in(svm["sv_total"], 1, kMaxSupportVectors))
    return false;
  const int var_count = static_cast<int>(svm["var_count"]), class_count = static_cast<int>(svm["class_count"]);
  const int sv_total = static_cast<int>(svm["sv_total"]);
  const cv::FileNode sv = svm["support_vectors"];
  if (!sv.isSeq() || static_cast<int>(sv.size()) != sv_total) return false;
  for (const cv::FileNode& v : sv)
    if (!seq_of_numbers(v, static_cast<std::size_t>(var_count))) return false;
  const cv::FileNode uncompressed_total = svm["uncompressed_sv_total"];
  if (!uncompressed_total.empty()) {
    if (!int_in(uncompressed_total, 0, kMaxSupportVectors)) return false;
    const cv::FileNode u = svm["uncompressed_support_vectors"];
    const int n = static_cast<int>(uncompressed_total);
    if (n > 0 && (!u.isSeq() || static_cast<int>(u.size()) != n)) return false;
    if (n > 0)
      for (const cv::FileNode& v : u)
        if (!seq_of_numbers(v, static_cast<std::size_t>(var_count))) return false;
  }
  const cv::FileNode df = svm["decision_functions"];
  if (!df.isSeq() || static_cast<int>(df.size()) != class_count * (class_count - 1) / 2) return false;
  for (const cv::FileNode& f : df) {
    if (!f.isMap() || !int_in(f["sv_count"], 1, sv_total)) return false;
    const std::size_t sv_count = static_cast<std::size_t>(static_cast<int>(f["sv_count"]));
    if (!seq_of_numbers(f["alpha"], sv_count) || !f["index"].isSeq() || f["index"].size() != sv_count) return false;
    for (const cv::FileNode& i : f["index"])
      if (!int_in(i, 0, sv_total - 1)) return false;
  }
  return true;
}

// OpenCV's YAML parser (4.6) hangs or reads out of bounds on some damaged
// text (fuzzing found a 69-byte file with text after the `---` marker that
// loops forever; a mapping with an empty key reads one byte before the
// buffer; nesting recurses without a limit). Our files are what
// cv::FileStorage writes: the header `%YAML:1.0` and `---` on lines of their
// own, one document, printable ASCII, a few levels of nesting. Anything else
// is refused before OpenCV parses it.
bool looks_like_our_yaml(const std::string& text, std::string& why) {
  static const std::string kHeader = "%YAML:1.0\n---\n";
  if (text.compare(0, kHeader.size(), kHeader) != 0) {
    why = "does not start with the lines '%YAML:1.0' and '---'";
    return false;
  }
  constexpr int kMaxDepth = 8;
  constexpr std::size_t kMaxIndent = 32;
  int depth = 0;
  bool in_string = false, line_start = true;
  std::size_t indent = 0;
  for (std::size_t i = kHeader.size(); i < text.size(); ++i) {
    const unsigned char c = static_cast<unsigned char>(text[i]);
    if (c == '\n') {
      line_start = true;
      indent = 0;
      continue;
    }
    if (c < 32 || c > 126) {
      why = "holds a byte that is not printable ASCII at offset " + std::to_string(i);
      return false;
    }
    if (line_start) {
      if (c == ' ') {
        if (++indent > kMaxIndent) {
          why = "is nested deeper than a model file is";
          return false;
        }
        continue;
      }
      line_start = false;
      if (!in_string && (c == ':' || text.compare(i, 3, "---") == 0 || text.compare(i, 3, "...") == 0)) {
        why = "holds an empty key or a second document";
        return false;
      }
    }
    if (in_string) {
      if (c == '\\') ++i;
      else if (c == '"') in_string = false;
      continue;
    }
    if (c == '"') in_string = true;
    else if (c == '[' || c == '{') {
      if (++depth > kMaxDepth) {
        why = "is nested deeper than a model file is";
        return false;
      }
    } else if (c == ']' || c == '}') --depth;
  }
  return true;
}

// `text` is the whole file; `path` only names it in messages.
bool open_for_read(const std::string& text, const std::string& path, cv::FileStorage& fs, std::string& error) {
  std::string why;
  if (!looks_like_our_yaml(text, why)) {
    error = "model file '" + path + "' is not a model file circdiag wrote (it " + why + "); run 'circdiag train'";
    return false;
  }
  try {
    if (text.empty() || !fs.open(text, cv::FileStorage::READ | cv::FileStorage::MEMORY | cv::FileStorage::FORMAT_YAML)) {
      error = "model file '" + path + "' cannot be read (corrupt); run 'circdiag train'";
      return false;
    }
    if (!matrix_nodes_consistent(fs.root(), 0)) {
      error = "model file '" + path + "' holds a matrix whose size does not match its data (corrupt); run 'circdiag train'";
      return false;
    }
  } catch (const cv::Exception&) {
    error = "model file '" + path + "' is corrupt (not a readable YAML model); run 'circdiag train'";
    return false;
  }
  return true;
}

void write_calibration(cv::FileStorage& fs, const RejectCalibration& c) {
  fs << "reject_alpha" << c.alpha << "calibration_machines" << c.machines;
  fs << "calibration_svm_margin" << c.svm_margin;
  fs << "calibration_svm_distance" << c.svm_distance;
  fs << "calibration_rbf_activation" << c.rbf_activation;
}

// Reads what write_calibration wrote; false when a part is missing or not sorted numbers.
bool read_calibration(const cv::FileStorage& fs, RejectCalibration& c) {
  c = RejectCalibration{};
  if (!fs["reject_alpha"].isReal() || !fs["calibration_machines"].isInt()) return false;
  c.alpha = static_cast<double>(fs["reject_alpha"]);
  c.machines = static_cast<int>(fs["calibration_machines"]);
  if (!(c.alpha >= 0 && c.alpha < 1) || c.machines < 0 || c.machines > 1'000'000) return false;
  auto read = [&](const char* key, std::vector<double>& v) {
    const cv::FileNode n = fs[key];
    if (n.empty()) return true;  // an empty list is not written
    if (!n.isSeq() || n.size() > 1'000'000) return false;
    for (const cv::FileNode& x : n) {
      if (!x.isInt() && !x.isReal()) return false;
      v.push_back(static_cast<double>(x));
      if (!std::isfinite(v.back()) || (v.size() > 1 && v[v.size() - 2] > v.back())) return false;
    }
    return true;
  };
  return read("calibration_svm_margin", c.svm_margin) &&
         read("calibration_svm_distance", c.svm_distance) &&
         read("calibration_rbf_activation", c.rbf_activation);
}

}  // namespace

bool save_models(const std::string& dir, const Models& models, std::string& error) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) {
    error = "cannot create the model folder '" + dir + "': " + ec.message();
    return false;
  }
  if (models.svm.svm.empty() || models.rbf.centres.rows() == 0 ||
      models.svm.novelty.centres.rows() == 0) {
    error = "no trained models to save";
    return false;
  }
  std::string svm_text, rbf_text;
  try {
    cv::FileStorage fs(".yml", cv::FileStorage::WRITE | cv::FileStorage::MEMORY | cv::FileStorage::FORMAT_YAML);
    write_header(fs, "circdiag-recognition-svm", models.svm.training);
    fs << "C" << models.svm.c << "gamma" << models.svm.gamma << "cv_accuracy" << models.svm.cv_accuracy;
    const NoveltyModel& nv = models.svm.novelty;
    fs << "novelty_centres" << eigen_to_mat(nv.centres);
    fs << "novelty_widths" << eigen_to_mat(nv.widths);
    fs << "novelty_class" << eigen_to_mat(nv.class_of.cast<double>());
    write_calibration(fs, models.svm.calibration);
    fs << "svm" << "{";
    models.svm.svm->write(fs);
    fs << "}";
    svm_text = fs.releaseAndGetString();

    cv::FileStorage fr(".yml", cv::FileStorage::WRITE | cv::FileStorage::MEMORY | cv::FileStorage::FORMAT_YAML);
    write_header(fr, "circdiag-recognition-rbf", models.rbf.training);
    fr << "hidden_units" << static_cast<int>(models.rbf.centres.rows());
    fr << "threshold" << kRbfThreshold;
    fr << "train_mse" << models.rbf.train_mse << "goal_reached" << static_cast<int>(models.rbf.goal_reached);
    fr << "centres" << eigen_to_mat(models.rbf.centres);
    fr << "widths" << eigen_to_mat(models.rbf.widths);
    fr << "weights" << eigen_to_mat(models.rbf.weights);
    fr << "theta" << eigen_to_mat(models.rbf.theta);
    write_calibration(fr, models.rbf.calibration);
    rbf_text = fr.releaseAndGetString();
  } catch (const cv::Exception& e) {
    error = std::string("cannot serialise the models: ") + e.what();
    return false;
  }
  std::string base = dir.empty() ? std::string(".") : dir;
  return write_file_atomic(base + "/" + kSvmFileName, svm_text, error) &&
         write_file_atomic(base + "/" + kRbfFileName, rbf_text, error);
}

bool load_models(const std::string& dir, Models& models, std::string& error) {
  models = Models{};
  std::string base = dir.empty() ? std::string(".") : dir;
  const std::string svm_path = base + "/" + kSvmFileName, rbf_path = base + "/" + kRbfFileName;
  std::string svm_text, rbf_text;
  if (!read_text_file(svm_path, svm_text, error) || !read_text_file(rbf_path, rbf_text, error)) return false;
  return load_models_from_text(svm_text, svm_path, rbf_text, rbf_path, models, error);
}

bool load_models_from_text(const std::string& svm_text, const std::string& svm_path, const std::string& rbf_text,
                           const std::string& rbf_path, Models& models, std::string& error) {
  models = Models{};
  try {
    cv::FileStorage fs;
    if (!open_for_read(svm_text, svm_path, fs, error) || !check_header(fs, "circdiag-recognition-svm", svm_path, error))
      return false;
    SvmModel svm;
    svm.training = fs["training"].isString() ? fs["training"].string() : "";
    svm.c = static_cast<double>(fs["C"]);
    svm.gamma = static_cast<double>(fs["gamma"]);
    svm.cv_accuracy = static_cast<double>(fs["cv_accuracy"]);
    if (!svm_node_consistent(fs["svm"])) {
      error = "model file '" + svm_path + "' holds an SVM whose counts do not match its data (corrupt); run 'circdiag train'";
      return false;
    }
    svm.svm = cv::Algorithm::read<cv::ml::SVM>(fs["svm"]);
    if (svm.svm.empty() || !svm.svm->isTrained() || svm.svm->getVarCount() != kFeatureCount ||
        svm.svm->getKernelType() != cv::ml::SVM::RBF || svm.svm->getType() != cv::ml::SVM::C_SVC) {
      error = "model file '" + svm_path + "' holds no usable C-SVC/RBF SVM over " + std::to_string(kFeatureCount) +
              " features (corrupt); run 'circdiag train'";
      return false;
    }
    cv::Mat nc, nw, nk;
    fs["novelty_centres"] >> nc;
    fs["novelty_widths"] >> nw;
    fs["novelty_class"] >> nk;
    Eigen::MatrixXd enc, enw, enk;
    bool nok = mat_to_eigen(nc, enc) && mat_to_eigen(nw, enw) && mat_to_eigen(nk, enk) &&
               enc.rows() > 0 && enc.cols() == kNoveltyDims && enw.rows() == enc.rows() &&
               enw.cols() == 1 && enk.rows() == enc.rows() && enk.cols() == 1 &&
               (enw.array() > 0).all() && (enk.array() >= 0).all() &&
               (enk.array() < kClassCount).all() && read_calibration(fs, svm.calibration) &&
               svm.calibration.svm_margin.size() == svm.calibration.svm_distance.size();
    for (int k = 0; nok && k < kClassCount; ++k)
      nok = (enk.array() == k).any();  // every class has centres
    if (!nok) {
      error = "model file '" + svm_path +
              "' holds no consistent reject option (novelty centres, calibration); run 'circdiag "
              "train'";
      return false;
    }
    svm.novelty.centres = enc;
    svm.novelty.widths = enw.col(0);
    svm.novelty.class_of = enk.col(0).cast<int>();
    // Every class the SVM answers must be one of the five.
    cv::Mat probe(1, kFeatureCount, CV_32F, cv::Scalar(0));
    int c = static_cast<int>(std::lround(svm.svm->predict(probe)));
    if (c < 0 || c >= kClassCount) {
      error = "model file '" + svm_path + "' answers an unknown class (corrupt); run 'circdiag train'";
      return false;
    }

    cv::FileStorage fr;
    if (!open_for_read(rbf_text, rbf_path, fr, error) || !check_header(fr, "circdiag-recognition-rbf", rbf_path, error))
      return false;
    RbfNetwork rbf;
    rbf.training = fr["training"].isString() ? fr["training"].string() : "";
    rbf.train_mse = static_cast<double>(fr["train_mse"]);
    rbf.goal_reached = static_cast<int>(fr["goal_reached"]) != 0;
    cv::Mat mc, mw, mv, mt;
    fr["centres"] >> mc;
    fr["widths"] >> mw;
    fr["weights"] >> mv;
    fr["theta"] >> mt;
    Eigen::MatrixXd ec, ew, ev, et;
    bool ok = mat_to_eigen(mc, ec) && mat_to_eigen(mw, ew) && mat_to_eigen(mv, ev) && mat_to_eigen(mt, et);
    const Eigen::Index h = ec.rows();
    ok = ok && h > 0 && ec.cols() == kFeatureCount && ew.rows() == h && ew.cols() == 1 && ev.rows() == h &&
         ev.cols() == kClassCount && et.rows() == kClassCount && et.cols() == 1 && (ew.array() > 0).all();
    ok = ok && read_calibration(fr, rbf.calibration);
    if (!ok) {
      error = "model file '" + rbf_path + "' holds no consistent RBF network (corrupt); run 'circdiag train'";
      return false;
    }
    rbf.centres = ec;
    rbf.widths = ew.col(0);
    rbf.weights = ev;
    rbf.theta = et.col(0);
    models.svm = svm;
    models.rbf = rbf;
  } catch (const cv::Exception&) {
    error = "model files '" + svm_path + "', '" + rbf_path + "' are corrupt (cannot be parsed); run 'circdiag train'";
    return false;
  } catch (const std::exception& e) {
    error = "model files '" + svm_path + "', '" + rbf_path + "' cannot be read: " + e.what();
    return false;
  }
  return true;
}

}  // namespace circdiag::recognition
