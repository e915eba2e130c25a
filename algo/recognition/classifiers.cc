#include "classifiers.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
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

std::string fmt(double v) {
  char b[64];
  std::snprintf(b, sizeof b, "%.6g", v);
  return b;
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
  Eigen::MatrixXd X(n, kFeatureCount);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < kFeatureCount; ++j) X(i, j) = x[i][j];

  // k-means++ seeding, then Lloyd iterations.
  std::mt19937 rng(o.seed);
  Eigen::MatrixXd C(h, kFeatureCount);
  C.row(0) = X.row(std::uniform_int_distribution<int>(0, n - 1)(rng));
  Eigen::VectorXd nearest = Eigen::VectorXd::Constant(n, std::numeric_limits<double>::max());
  for (int j = 1; j < h; ++j) {
    for (int i = 0; i < n; ++i) nearest(i) = std::min(nearest(i), (X.row(i) - C.row(j - 1)).squaredNorm());
    std::discrete_distribution<int> pick(nearest.data(), nearest.data() + n);
    C.row(j) = X.row(nearest.sum() > 0 ? pick(rng) : std::uniform_int_distribution<int>(0, n - 1)(rng));
  }
  std::vector<int> assign(n, -1);
  for (int it = 0; it < o.kmeans_iterations; ++it) {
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
    Eigen::MatrixXd sum = Eigen::MatrixXd::Zero(h, kFeatureCount);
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
  // Widths: the RMS distance of a cluster's members to its centre (half the
  // distance to the nearest other centre for a cluster of one), × spread.
  Eigen::VectorXd width(h);
  for (int j = 0; j < h; ++j) {
    double s = 0;
    int c = 0;
    for (int i = 0; i < n; ++i)
      if (assign[i] == j) {
        s += (X.row(i) - C.row(j)).squaredNorm();
        ++c;
      }
    double w = c > 1 ? std::sqrt(s / c) : 0;
    if (!(w > 1e-6)) {
      double nn = std::numeric_limits<double>::max();
      for (int k = 0; k < h; ++k)
        if (k != j) nn = std::min(nn, (C.row(k) - C.row(j)).norm());
      w = std::max(0.5 * nn, 1e-3);
    }
    width(j) = o.spread * w;
  }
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

bool open_for_read(const std::string& path, cv::FileStorage& fs, std::string& error) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) {
    error = "model file '" + path + "' not found; run 'circdiag train' or set CIRCDIAG_MODELS";
    return false;
  }
  try {
    if (!fs.open(path, cv::FileStorage::READ | cv::FileStorage::FORMAT_YAML)) {
      error = "model file '" + path + "' cannot be read (corrupt); run 'circdiag train'";
      return false;
    }
  } catch (const cv::Exception&) {
    error = "model file '" + path + "' is corrupt (not a readable YAML model); run 'circdiag train'";
    return false;
  }
  return true;
}

}  // namespace

bool save_models(const std::string& dir, const Models& models, std::string& error) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) {
    error = "cannot create the model folder '" + dir + "': " + ec.message();
    return false;
  }
  if (models.svm.svm.empty() || models.rbf.centres.rows() == 0) {
    error = "no trained models to save";
    return false;
  }
  std::string svm_text, rbf_text;
  try {
    cv::FileStorage fs(".yml", cv::FileStorage::WRITE | cv::FileStorage::MEMORY | cv::FileStorage::FORMAT_YAML);
    write_header(fs, "circdiag-recognition-svm", models.svm.training);
    fs << "C" << models.svm.c << "gamma" << models.svm.gamma << "cv_accuracy" << models.svm.cv_accuracy;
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
  try {
    cv::FileStorage fs;
    if (!open_for_read(svm_path, fs, error) || !check_header(fs, "circdiag-recognition-svm", svm_path, error))
      return false;
    SvmModel svm;
    svm.training = fs["training"].isString() ? fs["training"].string() : "";
    svm.c = static_cast<double>(fs["C"]);
    svm.gamma = static_cast<double>(fs["gamma"]);
    svm.cv_accuracy = static_cast<double>(fs["cv_accuracy"]);
    svm.svm = cv::Algorithm::read<cv::ml::SVM>(fs["svm"]);
    if (svm.svm.empty() || !svm.svm->isTrained() || svm.svm->getVarCount() != kFeatureCount ||
        svm.svm->getKernelType() != cv::ml::SVM::RBF || svm.svm->getType() != cv::ml::SVM::C_SVC) {
      error = "model file '" + svm_path + "' holds no usable C-SVC/RBF SVM over " + std::to_string(kFeatureCount) +
              " features (corrupt); run 'circdiag train'";
      return false;
    }
    // Every class the SVM answers must be one of the five.
    cv::Mat probe(1, kFeatureCount, CV_32F, cv::Scalar(0));
    int c = static_cast<int>(std::lround(svm.svm->predict(probe)));
    if (c < 0 || c >= kClassCount) {
      error = "model file '" + svm_path + "' answers an unknown class (corrupt); run 'circdiag train'";
      return false;
    }

    cv::FileStorage fr;
    if (!open_for_read(rbf_path, fr, error) || !check_header(fr, "circdiag-recognition-rbf", rbf_path, error))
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
    error = "model files in '" + base + "' are corrupt (cannot be parsed); run 'circdiag train'";
    return false;
  } catch (const std::exception& e) {
    error = "model files in '" + base + "' cannot be read: " + e.what();
    return false;
  }
  return true;
}

}  // namespace circdiag::recognition
