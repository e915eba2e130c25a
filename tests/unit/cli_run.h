// Shared by the tests that run the circdiag binary: its exit code and what
// it printed on stderr (stdout is dropped). `dir` holds the stderr file.
#pragma once
#include <sys/wait.h>

#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>

struct Outcome {
  int exit_code;
  std::string err;
};

inline Outcome run_cli(const std::string& dir, const std::string& args) {
  const std::string err_path = dir + "/stderr.txt";
  const std::string cmd = std::string(CIRCDIAG_BINARY) + " " + args + " > /dev/null 2> " + err_path;
  const int status = std::system(cmd.c_str());
  std::ifstream in(err_path);
  std::stringstream ss;
  ss << in.rdbuf();
  return {WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status), ss.str()};
}
