// recognize() for analyze's JSON `recognition` block, and the model folder.
#include "recognize.h"

#include <unistd.h>

#include <climits>
#include <filesystem>
#include <map>
#include <mutex>

#include "classifiers.h"
#include "features.h"
#include "machines.h"

namespace circdiag {

namespace {

bool has_models(const std::filesystem::path& dir) {
  std::error_code ec;
  return std::filesystem::is_regular_file(dir / recognition::kSvmFileName, ec);
}

std::filesystem::path executable_dir() {
  char buf[PATH_MAX];
  ssize_t n = readlink("/proc/self/exe", buf, sizeof buf - 1);
  if (n <= 0) return {};
  buf[n] = '\0';
  return std::filesystem::path(buf).parent_path();
}

// Loaded models by folder, reloaded when a file changes.
struct CachedModels {
  std::filesystem::file_time_type svm_time, rbf_time;
  recognition::Models models;
};

bool cached_models(const std::string& dir, const recognition::Models*& out, std::string& error) {
  static std::mutex mutex;
  static std::map<std::string, CachedModels> cache;
  std::lock_guard<std::mutex> lock(mutex);
  std::error_code e1, e2;
  auto t1 = std::filesystem::last_write_time(std::filesystem::path(dir) / recognition::kSvmFileName, e1);
  auto t2 = std::filesystem::last_write_time(std::filesystem::path(dir) / recognition::kRbfFileName, e2);
  auto it = cache.find(dir);
  if (it != cache.end() && !e1 && !e2 && it->second.svm_time == t1 && it->second.rbf_time == t2) {
    out = &it->second.models;
    return true;
  }
  CachedModels c;
  if (!recognition::load_models(dir, c.models, error)) return false;
  c.svm_time = t1;
  c.rbf_time = t2;
  out = &(cache[dir] = std::move(c)).models;
  return true;
}

}  // namespace

std::string default_model_dir() {
  if (const char* env = std::getenv("CIRCDIAG_MODELS"); env && *env) return env;
  std::vector<std::filesystem::path> candidates;
#ifdef CIRCDIAG_INSTALLED_MODELS
  candidates.emplace_back(CIRCDIAG_INSTALLED_MODELS);
#endif
  std::filesystem::path exe = executable_dir();
  if (!exe.empty()) candidates.push_back(exe.parent_path() / "share" / "circdiag" / "models");
#ifdef CIRCDIAG_SOURCE_MODELS
  candidates.emplace_back(CIRCDIAG_SOURCE_MODELS);
#endif
  // The source tree's models/ (this file is algo/recognition/recognize.cc).
  std::filesystem::path source = std::filesystem::path(__FILE__).parent_path().parent_path().parent_path() / "models";
  candidates.push_back(source);
  for (const auto& c : candidates)
    if (has_models(c)) return c.string();
  return source.string();
}

bool recognize(const Trajectory& traj, const CircleTest& test, const std::string& model_dir, RecognitionResult& out,
               std::string& error) {
  (void)traj;  // the circle test holds every quantity the features need
  out = RecognitionResult{};
  recognition::RunFeatures features;
  if (!recognition::features_from_test(test, features, error)) return false;
  const recognition::Models* models = nullptr;
  if (!cached_models(model_dir.empty() ? default_model_dir() : model_dir, models, error)) return false;
  for (int i = 0; i < recognition::kFeatureCount; ++i) {
    out.features_ccw[i] = features.ccw[i];
    out.features_cw[i] = features.cw[i];
  }
  out.classes = recognition::class_names_in_plane({{test.axes[0], test.axes[1]}});
  const recognition::SvmAnswer a = models->svm.answer(features);
  out.svm_nearest = out.classes[a.best];
  out.svm_class = a.answer >= 0 ? out.classes[a.answer] : "unknown";
  out.svm_confidence = a.confidence;
  out.svm_margin = a.margin;
  out.svm_distance = a.distance;
  out.rbf_confidence = models->rbf.confidence(features.cw);
  out.reject_alpha = models->svm.calibration.alpha;
  // "unknown" (either classifier): nothing is detected.
  const bool known = a.answer >= 0 && out.rbf_confidence >= models->rbf.calibration.alpha;
  std::array<double, recognition::kClassCount> y = models->rbf.predict(features.cw);
  for (int k = 0; k < recognition::kClassCount; ++k) {
    out.rbf[k] = y[k];
    if (known && y[k] >= recognition::kRbfThreshold) out.detected.push_back(out.classes[k]);
  }
  out.present = true;
  return true;
}

}  // namespace circdiag
