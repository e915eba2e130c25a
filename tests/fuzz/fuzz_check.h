// Helpers of the fuzz entry points. What every entry point checks besides "no crash, no sanitizer report":
// the bad-input contract of the project (false with one clear error line).
#pragma once
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iterator>
#include <string>

namespace circdiag::fuzz {

// A failed parse/load must say why in exactly one non-empty line.
inline void check_error_line(const std::string& error, const char* where) {
  if (error.empty() || error.find('\n') != std::string::npos) {
    std::fprintf(stderr, "fuzz check failed: %s gave %s error message: '%s'\n", where,
                 error.empty() ? "an empty" : "a multi-line", error.c_str());
    std::abort();
  }
}

inline void check(bool condition, const char* what) {
  if (!condition) {
    std::fprintf(stderr, "fuzz check failed: %s\n", what);
    std::abort();
  }
}

// A file of the source tree (CIRCDIAG_SOURCE_DIR), e.g. a shipped model.
inline std::string read_source_file(const std::string& relative) {
  std::ifstream in(std::string(CIRCDIAG_SOURCE_DIR) + "/" + relative, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

}  // namespace circdiag::fuzz
