// The verbs of the circdiag command line. Each returns the exit code:
// 0 success, 2 bad input (one line on stderr), 1 internal error.
#pragma once
#include <string>
#include <vector>

namespace circdiag::cli {

int cmd_simulate(const std::vector<std::string>& args);
int cmd_effects(const std::vector<std::string>& args);
int cmd_analyze(const std::vector<std::string>& args, bool fit_verb);
int cmd_train(const std::vector<std::string>& args);     // cli/recognition_cli.cc
int cmd_evaluate(const std::vector<std::string>& args);  // cli/recognition_cli.cc
int cmd_image(const std::vector<std::string>& args);     // cli/recognition_cli.cc
int cmd_compensate(const std::vector<std::string>& args);  // cli/compensate_cli.cc
int cmd_compare(const std::vector<std::string>& args);     // cli/compensate_cli.cc
int cmd_history(const std::vector<std::string>& args);     // cli/history_cli.cc
int cmd_series(const std::vector<std::string>& args);      // cli/series_cli.cc

}  // namespace circdiag::cli
