// Fuzz entry point: the recognition model files (models/recognition-*.yml)
// as `circdiag recognize/image` and circle_diag load them. The first byte
// picks the file the rest replaces (even: the SVM file, odd: the RBF file);
// the other one is the shipped model. A model that loads must predict.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string>

#include "fuzz_check.h"
#include "recognition/classifiers.h"

using namespace circdiag;
using namespace circdiag::recognition;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const std::string svm_file = fuzz::read_source_file(std::string("models/") + kSvmFileName),
                           rbf_file = fuzz::read_source_file(std::string("models/") + kRbfFileName);
  fuzz::check(!svm_file.empty() && !rbf_file.empty(), "the shipped model files are readable");
  if (size < 1) return 0;
  const bool fuzz_svm = (data[0] & 1) == 0;
  const std::string text(reinterpret_cast<const char*>(data + 1), size - 1);
  Models models;
  std::string error;
  const bool ok = fuzz_svm ? load_models_from_text(text, "svm.yml", rbf_file, "rbf.yml", models, error)
                           : load_models_from_text(svm_file, "svm.yml", text, "rbf.yml", models, error);
  if (!ok) {
    fuzz::check_error_line(error, "load_models");
    return 0;
  }
  FeatureVector f{};
  for (int i = 0; i < kFeatureCount; ++i) f[i] = i < kSectorCount ? 0.01 * (i % 5) : 1.0 / kSectorCount;
  const int c = models.svm.predict(f);
  fuzz::check(c >= 0 && c < kClassCount, "a loaded SVM answers one of the five classes");
  for (double y : models.rbf.predict(f)) fuzz::check(std::isfinite(y), "a loaded RBF network answers finite outputs");
  RunFeatures both;
  both.cw = f;
  both.ccw = f;
  const SvmAnswer a = models.svm.answer(both);
  fuzz::check(a.best >= 0 && a.best < kClassCount && a.answer >= -1 && a.answer < kClassCount,
              "the reject option answers one of the five classes or unknown");
  fuzz::check(a.confidence > 0 && a.confidence <= 1, "the SVM confidence is a p-value");
  const double rc = models.rbf.confidence(f);
  fuzz::check(rc > 0 && rc <= 1, "the RBF confidence is a p-value");
  return 0;
}
