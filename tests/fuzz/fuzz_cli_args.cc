// Fuzz entry point: the command line's argument parsing (cli/args.cc), as
// `circdiag VERB ARGS...` runs it before any file is opened. The input is
// the verb and its arguments separated by NUL bytes (argv as the shell hands
// it over). Besides "no crash": a refusal is one non-empty line; an accepted
// command holds only what its verb can run (finite, in range, named files).
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "args.h"
#include "fuzz_check.h"

using namespace circdiag;
using namespace circdiag::cli;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  std::vector<std::string> words(1);
  for (std::size_t i = 0; i < size; ++i) {
    if (data[i] == 0)
      words.emplace_back();
    else
      words.back() += static_cast<char>(data[i]);
  }
  if (words.size() > 64) return 0;
  const std::string verb = words[0];
  const std::vector<std::string> args(words.begin() + 1, words.end());
  std::string error;
  if (!parse_verb(verb, args, error)) {
    fuzz::check_error_line(error, "parse_verb");
    return 0;
  }
  if (verb == "simulate") {
    SimulateCommand c;
    fuzz::check(parse_simulate(args, c, error), "parse_simulate agrees with parse_verb");
    const SimOptions& o = c.options;
    fuzz::check(o.radius_mm > 0 && o.radius_mm <= 10000 && o.feed_mm_min > 0 &&
                    o.feed_mm_min <= 1e6 && o.servo_hz > 0 && o.servo_hz <= 1e6 &&
                    o.accel_mm_s2 > 0 && o.noise_um >= 0 &&
                    std::isfinite(o.center_x_mm + o.center_y_mm + o.base_lag_ms),
                "an accepted simulate has positive, finite, bounded options");
    fuzz::check(!c.out_path.empty(), "an accepted simulate names its output");
    for (const auto& [effect, params] : c.inject)
      for (const auto& [param, value] : params)
        fuzz::check(std::isfinite(value), "an injected value is finite");
  } else if (verb == "analyze" || verb == "fit") {
    AnalyzeCommand c;
    fuzz::check(parse_analyze(args, c, error), "parse_analyze agrees with parse_verb");
    fuzz::check(c.options.tolerances.circularity_um > 0 &&
                    std::isfinite(c.options.tolerances.circularity_um) &&
                    (c.options.tolerances.residual_rms_um == -1 ||  // the default: not checked
                     (c.options.tolerances.residual_rms_um > 0 &&
                      std::isfinite(c.options.tolerances.residual_rms_um))),
                "accepted tolerances are positive and finite");
  } else if (verb == "image") {
    ImageCommand c;
    fuzz::check(parse_image(args, c, error), "parse_image agrees with parse_verb");
    fuzz::check(!c.input.empty() || !c.picture, "a picture has a name");
    if (c.picture)
      fuzz::check(c.radius_mm > 0 && std::isfinite(c.radius_mm) && c.um_per_px > 0 &&
                      std::isfinite(c.um_per_px),
                  "a picture's radius and scale are positive and finite");
  } else if (verb == "train") {
    TrainCommand c;
    fuzz::check(parse_train(args, c, error), "parse_train agrees with parse_verb");
    fuzz::check(c.per_class == 0 || (c.per_class >= 4 && c.per_class <= 5000),
                "--per-class in range");
    fuzz::check(c.threads >= 0 && c.threads <= 8, "--threads in range");
  } else if (verb == "evaluate") {
    EvaluateCommand c;
    fuzz::check(parse_evaluate(args, c, error), "parse_evaluate agrees with parse_verb");
    fuzz::check(c.cases >= 5 && c.threads >= 1 && c.threads <= 8 && c.physical >= 0,
                "evaluate counts in range");
  } else if (verb == "compensate") {
    CompensateCommand c;
    fuzz::check(parse_compensate(args, c, error), "parse_compensate agrees with parse_verb");
    fuzz::check(!c.result_path.empty() && c.result_path[0] != '-' && !c.ini_path.empty(),
                "an accepted compensate names its result and its INI");
    fuzz::check(c.write || c.out_path.empty(), "--out only with --write");
  } else if (verb == "compare") {
    CompareCommand c;
    fuzz::check(parse_compare(args, c, error), "parse_compare agrees with parse_verb");
    fuzz::check(!c.before_path.empty() && !c.after_path.empty() && c.before_path[0] != '-' &&
                    c.after_path[0] != '-',
                "an accepted compare names its two results");
  }
  return 0;
}
