// circdiag: the command line of DESIGN.md. Exit 0 on success, 2 on bad
// input (one line on stderr), 1 on internal error.
#include <cmath>
#include <cstdlib>
#include <exception>
#include <iostream>
#include <string>
#include <vector>

#include "allocator.h"
#include "analysis.h"
#include "args.h"
#include "commands.h"
#include "file_safety.h"
#include "linuxcnc_ini.h"
#include "plot.h"
#include "simulator.h"
#include "trajectory.h"

namespace circdiag::cli {

namespace {

// The one line of a refusal: names from the command line and from files
// alike go through printable_message (a newline or a control byte in a file
// name cannot break the line).
int bad(const std::string& msg) {
  std::cerr << "circdiag: " << printable_message(msg, 400) << "\n";
  return 2;
}

}  // namespace

int cmd_simulate(const std::vector<std::string>& args) {
  SimulateCommand c;
  std::string err;
  if (!parse_simulate(args, c, err)) return bad("simulate: " + err);
  if (!check_outputs({c.out_path}, {}, err)) return bad("simulate: " + err);
  Trajectory traj;
  if (!simulate(c.options, c.inject, traj, err)) return bad(err);
  if (!write_trajectory_csv(c.out_path, traj, err)) return bad(err);
  const SimOptions& o = c.options;
  std::cout << "wrote " << c.out_path << ": " << traj.size() << " samples, R " << o.radius_mm
            << " mm, F " << o.feed_mm_min << " mm/min; the servo lag alone changes the radius by "
            << lag_radius_loss_um(o.radius_mm, o.feed_mm_min, o.base_lag_ms) << " um\n";
  return 0;
}

// `circdiag effects [--json|--markdown]`: the catalogue of the effect library.
int cmd_effects(const std::vector<std::string>& args) {
  if (args.empty()) {
    std::cout << catalogue_text();
    return 0;
  }
  if (args.size() == 1 && args[0] == "--json") {
    std::cout << catalogue_json();
    return 0;
  }
  if (args.size() == 1 && args[0] == "--markdown") {
    std::cout << catalogue_markdown();
    return 0;
  }
  return bad("effects: expected no argument, --json or --markdown, got '" + args[0] + "'");
}

int cmd_analyze(const std::vector<std::string>& args, bool fit_verb) {
  const std::string verb = fit_verb ? "fit" : "analyze";
  AnalyzeCommand c;
  std::string err;
  if (!parse_analyze(args, c, err)) return bad(verb + ": " + err);
  // Before any work: no output may be the input, or not a regular file.
  if (!check_outputs({c.json_path, c.plot_path}, {c.input}, err)) return bad(verb + ": " + err);
  if (!c.ini_path.empty()) {  // the verdict as circle_diag gives it on this machine
    Tolerances ini;
    if (!read_ini_tolerances(c.ini_path, ini, err)) return bad(verb + ": " + err);
    if (c.circularity_given) ini.circularity_um = c.options.tolerances.circularity_um;
    if (c.residual_given) ini.residual_rms_um = c.options.tolerances.residual_rms_um;
    c.options.tolerances = ini;
  }
  Trajectory traj;
  if (!load_trajectory(c.input, traj, err)) return bad(err);
  // Validate before work, as circle_diag does: a capture that cannot show
  // the machine's errors, or of another test than the one asked for.
  CheckOutcome refused = check_capture(traj, c.expect);
  CircleTest test;
  if (!refused && (c.expect.test_radius_mm > 0 || c.expect.test_feed_mm_min > 0) &&
      find_circle_test(traj, test, err))
    refused = check_test(test, c.expect);
  if (refused) return bad(c.input + ": " + refused.message + " (" + fault_name(refused.fault) + ")");
  AnalysisResult result;
  if (!analyze(traj, c.options, result, err)) return bad(c.input + ": " + err);
  std::cout << to_text(result);
  // A result's files as a set: the plot first, then the JSON, which names
  // its plot ("files": {"plot": ...}). A JSON on disk never names a plot
  // of another run; a kill in between leaves a new plot beside the old JSON,
  // which names no plot or its own older one.
  if (!c.plot_path.empty()) {
    if (!write_plots(result, c.plot_path, err)) return bad(err);
    std::cout << "plot: " << c.plot_path << "\n";
  }
  if (!c.json_path.empty()) {
    const std::string json =
        c.plot_path.empty() ? to_json(result) : json_with_plot_name(to_json(result), c.plot_path);
    if (!write_file_atomic(c.json_path, json, err)) return bad(err);
  }
  return 0;
}

}  // namespace circdiag::cli

static void usage() {
  std::cerr << "usage: circdiag effects [--json|--markdown]\n"
               "       circdiag simulate --radius R --feed F --inject 'backlash_x=8,...' [--noise 0.2] [--seed N] [--plane XY|ZX|YZ] [--arc START:LENGTH] -o run.csv\n"
               "       circdiag analyze  run.csv [--effects LIST|default|all] [--json out.json] [--plot out.png]\n"
               "                         [--ini machine.ini] [--test-radius-mm R] [--test-feed-mm-min F]\n"
               "       circdiag fit      run.csv --effects center,backlash_x,... [--json out.json] [--plot out.png]\n"
               "       circdiag train    [--out DIR]\n"
               "       circdiag evaluate [--cases N]\n"
               "       circdiag image    screenshot.png --radius R --scale UM_PER_PX\n"
               "       circdiag compensate RESULT.json --ini machine.ini [--write] [--out NEW.ini]\n"
               "       circdiag compare  BEFORE.json AFTER.json [--plot overlay.png]\n"
               "       circdiag history  ingest DIR... | list | trend --machine M --effect E | fleet | collect --mqtt URL | publish  [--db URL]\n";
}

int main(int argc, char** argv) {
  using namespace circdiag::cli;
  circdiag::tune_malloc_for_analysis();
  if (argc < 2) {
    usage();
    return 2;
  }
  std::string verb = argv[1];
  std::vector<std::string> args(argv + 2, argv + argc);
  try {
    if (verb == "simulate") return cmd_simulate(args);
    if (verb == "effects") return cmd_effects(args);
    if (verb == "analyze") return cmd_analyze(args, false);
    if (verb == "fit") return cmd_analyze(args, true);
    if (verb == "train") return cmd_train(args);
    if (verb == "evaluate") return cmd_evaluate(args);
    if (verb == "image") return cmd_image(args);
    if (verb == "compensate") return cmd_compensate(args);
    if (verb == "compare") return cmd_compare(args);
    if (verb == "history") return cmd_history(args);
    if (verb == "--help" || verb == "-h" || verb == "help") {
      usage();
      return 0;
    }
    std::cerr << "circdiag: unknown verb '" << verb << "' (verbs: effects, simulate, analyze, fit, train, evaluate, image, compensate, compare, history)\n";
    return 2;
  } catch (const std::bad_alloc&) {
    std::cerr << "circdiag: out of memory (CIRCDIAG_MAX_SAMPLES and CIRCDIAG_MAX_PIXELS bound the "
                 "input)\n";
    return 1;
  } catch (const std::exception& e) {
    std::cerr << "circdiag: internal error: " << circdiag::printable_message(e.what(), 400) << "\n";
    return 1;
  }
}
