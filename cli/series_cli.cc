// `circdiag series FILE... [--effects LIST|default|all] [--json out] [--plot out.png]`:
// several tests of one machine fitted jointly (algo/series.h, docs/series.md).
#include <iostream>

#include "args.h"
#include "commands.h"
#include "effect.h"
#include "file_safety.h"
#include "fit.h"
#include "plot.h"
#include "series.h"

namespace circdiag::cli {

namespace {

int refuse(const std::string& msg) {
  std::cerr << "circdiag: series: " << printable_message(msg, 400) << "\n";
  return 2;
}

// out.png -> out-1.png, out-2.png, ...: one polar plot per test.
std::string plot_name(const std::string& path, std::size_t i) {
  const std::size_t slash = path.find_last_of('/'), dot = path.find_last_of('.');
  const std::size_t cut = dot != std::string::npos && (slash == std::string::npos || dot > slash) ? dot : path.size();
  return path.substr(0, cut) + "-" + std::to_string(i + 1) + path.substr(cut);
}

}  // namespace

int cmd_series(const std::vector<std::string>& args) {
  Args a;
  std::string err;
  if (!parse_args(args, {"--effects", "--json", "--plot"}, {}, a, err)) return refuse(err);
  if (a.positional.size() < 2)
    return refuse("a series needs at least 2 test files (got " + std::to_string(a.positional.size()) + ")");
  SeriesOptions options;
  options.analysis.suggestions = false;  // each test's own result: its model, not tries on top of it
  std::string json_path, plot_path, v;
  if (a.get("--effects", v)) options.analysis.effects = v;
  if (a.get("--json", json_path) && json_path.empty()) return refuse("--json needs a file name");
  if (a.get("--plot", plot_path) && plot_path.empty()) return refuse("--plot needs a file name");
  {
    std::vector<ModelTerm> terms;
    bool all = false;
    if (!parse_model_terms(options.analysis.effects, terms, all, err)) return refuse(err);
  }
  std::vector<std::string> outputs{json_path};
  if (!plot_path.empty())
    for (std::size_t i = 0; i < a.positional.size(); ++i) outputs.push_back(plot_name(plot_path, i));
  if (!check_outputs(outputs, a.positional, err)) return refuse(err);
  SeriesResult result;
  if (!analyze_series(a.positional, options, result, err)) return refuse(err);
  std::cout << series_text(result);
  if (!plot_path.empty())
    for (std::size_t i = 0; i < result.tests.size(); ++i) {
      if (!write_plots(result.tests[i].own, plot_name(plot_path, i), err)) return refuse(err);
      std::cout << "plot [" << i << "]: " << plot_name(plot_path, i) << "\n";
    }
  if (!json_path.empty() && !write_file_atomic(json_path, series_json(result), err)) return refuse(err);
  return 0;
}

}  // namespace circdiag::cli
