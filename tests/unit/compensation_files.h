// Shared by the compensation tests: files in the test's folder and the real
// command line (CIRCDIAG_BINARY), its exit code and its standard error.
#pragma once
#include <sys/wait.h>

#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>

inline std::string read(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

inline void write(const std::string& path, const std::string& text) { std::ofstream(path) << text; }

// Runs `circdiag ARGS` (stdout discarded); `err` gets its stderr.
inline int run_cli(const std::string& args, const std::string& dir, std::string& err) {
  const std::string err_path = dir + "/stderr.txt";
  const int status = std::system(
      (std::string(CIRCDIAG_BINARY) + " " + args + " > /dev/null 2> " + err_path).c_str());
  err = read(err_path);
  return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}
