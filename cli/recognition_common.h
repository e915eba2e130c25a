// Helpers shared by the recognition verbs: train and evaluate (cli/recognition_cli.cc,
// in the circdiag executable) and image (cli/image_cli.cc, the plug-in that alone
// links OpenCV's imgcodecs and ximgproc; cli/image_plugin.h).
#pragma once
#include <chrono>
#include <cstdarg>
#include <cstdio>
#include <iostream>
#include <string>

#include "effect.h"
#include "recognition/classifiers.h"
#include "recognition/features.h"

namespace circdiag::cli::recognition_verbs {

using namespace circdiag::recognition;

// One line, names escaped as in cli/main.cc.
inline int bad(const std::string& verb, const std::string& msg) {
  std::cerr << "circdiag " << verb << ": " << printable_message(msg, 400) << "\n";
  return 2;
}
inline int internal(const std::string& verb, const std::string& msg) {
  std::cerr << "circdiag " << verb << ": internal error: " << printable_message(msg, 400) << "\n";
  return 1;
}

inline void out(const char* format, ...) __attribute__((format(printf, 1, 2)));
inline void out(const char* format, ...) {
  char buf[4096];
  va_list ap;
  va_start(ap, format);
  std::vsnprintf(buf, sizeof buf, format, ap);
  va_end(ap);
  std::cout << buf;
}

inline double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// ---- printing ---------------------------------------------------------------

inline void print_feature_matrix(const char* title, const FeatureVector& f,
                                 const FeatureDetail* d) {
  out("%s\n", title);
  out("  sector  from(deg cw)   R_i = dR_i/R   cnt(i) = CNT(i)/CNT%s\n",
      d ? "   points  corners" : "");
  for (int s = 0; s < kSectorCount; ++s) {
    out("  %6d  %11.1f   %12.4f   %19.4f", s + 1, s * 22.5, f[s], f[kSectorCount + s]);
    if (d) out("   %6d  %7d", d->sector_points[s], d->sector_corners[s]);
    out("\n");
  }
  if (d)
    out("  R = %.1f px, delta_t = %.2f px (k = %.2f x std d), CNT = %d corners of %zu points\n",
        d->mean_distance_px, d->corner_threshold_px, feature_settings().corner_k, d->corner_count,
        d->distance_px.size());
}

// `both`: the features of both runs (a trajectory): the full reject option;
// null (a picture, one run): the SVM's margin only. `names`: the classes
// named for the test's plane (class_names_in_plane; a picture: XY's).
inline void print_recognition(const Models& models, const FeatureVector& cw,
                              const RunFeatures* both = nullptr,
                              const std::array<std::string, kClassCount>& names = class_names()) {
  const SvmAnswer a = both ? models.svm.answer(*both) : models.svm.answer_one_run(cw);
  if (a.answer < 0)
    out("SVM (one-vs-one, RBF kernel): unknown (none of the five errors it knows; nearest %s, "
        "confidence %.3f < %.3f%s)\n",
        names[a.best].c_str(), a.confidence, models.svm.calibration.alpha,
        both ? "" : "; one run: margin only");
  else
    out("SVM (one-vs-one, RBF kernel): %s (confidence %.3f%s)\n", names[a.answer].c_str(),
        a.confidence, both ? "" : "; one run: margin only");
  auto y = models.rbf.predict(cw);
  out("RBF network outputs (read against %.1f):\n", kRbfThreshold);
  std::string detected;
  for (int k = 0; k < kClassCount; ++k) {
    out("  %-15s %7.4f%s\n", names[k].c_str(), y[k], y[k] >= kRbfThreshold ? "  <- detected" : "");
    if (y[k] >= kRbfThreshold) detected += (detected.empty() ? "" : ", ") + names[k];
  }
  const bool known = a.answer >= 0 && models.rbf.confidence(cw) >= models.rbf.calibration.alpha;
  out("detected: %s\n", !known ? "none (unknown)" : detected.empty() ? "none" : detected.c_str());
}

}  // namespace circdiag::cli::recognition_verbs
