// The argument parsing of the circdiag verbs simulate, analyze, fit,
// train, evaluate, image, compensate and compare, apart from their work: pure functions (no
// file is opened), so that tests and the fuzz target cli_args
// (tests/fuzz/fuzz_cli_args.cc) reach exactly what the command line runs.
// Each returns false with one line in `error` (without the "circdiag verb:"
// prefix the command adds).
#pragma once
#include <string>
#include <utility>
#include <vector>

#include "analysis.h"
#include "capture_checks.h"
#include "effect.h"
#include "simulator.h"

namespace circdiag::cli {

// `--name value` (or `--name=value`) pairs from `with_value`, bare flags
// from `flags`, the rest positional, read by CLI11. A word starting with
// '-' and a digit or '.' is a number, not an option; a value is the word
// after its option, whatever it is. Refuses an unknown option, an option
// without its value and an option given twice, with one line.
struct Args {
  std::vector<std::string> positional;
  std::vector<std::pair<std::string, std::string>> values;
  std::vector<std::string> flags;
  bool get(const std::string& name, std::string& v) const;
  bool flag(const std::string& name) const;
};
bool parse_args(const std::vector<std::string>& args, const std::vector<std::string>& with_value,
                const std::vector<std::string>& flags, Args& out, std::string& error);

// A whole finite number (strtod syntax, nothing after it).
bool parse_number_arg(const std::string& s, double& v);

struct SimulateCommand {
  SimOptions options;
  EffectValues inject;
  std::string out_path;
};
bool parse_simulate(const std::vector<std::string>& args, SimulateCommand& cmd, std::string& error);

struct AnalyzeCommand {
  std::string input, json_path, plot_path;
  std::string ini_path;  // --ini: the machine's [CIRCDIAG] tolerances and EFFECT_MAX (read by the command)
  bool circularity_given = false, residual_given = false;  // --tol-*: they win over the INI
  AnalysisOptions options;
  // Checked before the analysis (algo/capture_checks.h): the capture, and
  // the test against --test-radius-mm / --test-feed-mm-min when given.
  CaptureExpectations expect;
};
bool parse_analyze(const std::vector<std::string>& args, AnalyzeCommand& cmd, std::string& error);

struct TrainCommand {
  int per_class = 0, composites = -1, threads = 0;  // 0 / -1: the default
  std::string out_dir;                              // empty: the default folder
  std::string config = "widened";                   // --config paper|widened
  int rbf_centres = 0;                              // 0: the configuration's
  double rbf_spread = 0;                            // 0: the configuration's
  int calibration = 0;                              // per class (composites 3x); 0: the default
};
bool parse_train(const std::vector<std::string>& args, TrainCommand& cmd, std::string& error);

struct EvaluateCommand {
  int cases = 500, physical = 30, threads = 2;
  bool no_sweep = false;
  std::string models;  // empty: the default folder
};
bool parse_evaluate(const std::vector<std::string>& args, EvaluateCommand& cmd, std::string& error);

struct ImageCommand {
  std::string input, models, render_path, trace = "auto";
  bool picture = false;                 // by the file name's extension
  double radius_mm = 0, um_per_px = 0;  // a picture needs both
};
bool parse_image(const std::vector<std::string>& args, ImageCommand& cmd, std::string& error);

// circdiag compensate RESULT.json --ini machine.ini [--write] [--out NEW.ini]
struct CompensateCommand {
  std::string result_path, ini_path, out_path;  // out_path empty: beside the INI
  bool write = false;
};
bool parse_compensate(const std::vector<std::string>& args, CompensateCommand& cmd, std::string& error);

// circdiag compare BEFORE.json AFTER.json [--plot overlay.png]
struct CompareCommand {
  std::string before_path, after_path, plot_path;  // plot_path empty: no plot
};
bool parse_compare(const std::vector<std::string>& args, CompareCommand& cmd, std::string& error);

// True when the name ends in a picture extension (.png, .jpg, ...).
bool is_picture_path(const std::string& path);

// The parse of `verb` (one of the above, "fit" included); for the fuzz
// target and tests. False with one line for an unknown verb.
bool parse_verb(const std::string& verb, const std::vector<std::string>& args, std::string& error);

}  // namespace circdiag::cli
