// Placeholder until the recognition lands (issue 3): recognition is absent.
#include "recognize.h"

namespace circdiag {
bool recognize(const Trajectory&, const CircleTest&, const std::string&, RecognitionResult& out,
               std::string& error) {
  out = RecognitionResult{};
  error = "recognition not built yet";
  return false;
}
std::string default_model_dir() { return ""; }
}  // namespace circdiag
