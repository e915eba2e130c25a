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
#include "commands.h"
#include "plot.h"
#include "simulator.h"
#include "trajectory.h"

namespace circdiag::cli {

namespace {

int bad(const std::string& msg) {
  std::cerr << "circdiag: " << msg << "\n";
  return 2;
}

// Looks up `--name value`; returns false when absent. Sets `missing` when
// the flag has no value.
bool option(const std::vector<std::string>& args, const std::string& name, std::string& value, bool& missing) {
  for (std::size_t i = 0; i < args.size(); ++i)
    if (args[i] == name) {
      if (i + 1 >= args.size()) {
        missing = true;
        return false;
      }
      value = args[i + 1];
      return true;
    }
  return false;
}

bool number(const std::string& s, double& v) {
  char* end = nullptr;
  v = std::strtod(s.c_str(), &end);
  return !s.empty() && end == s.c_str() + s.size() && std::isfinite(v);
}

// Checks every argument is a known flag (with its value) or a positional.
bool check_flags(const std::vector<std::string>& args, const std::vector<std::string>& with_value,
                 std::vector<std::string>& positional, std::string& error) {
  for (std::size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    if (a.size() > 1 && a[0] == '-' && !(a.size() > 1 && (std::isdigit(static_cast<unsigned char>(a[1])) || a[1] == '.'))) {
      bool known = false;
      for (const auto& f : with_value) known = known || f == a;
      if (!known) {
        error = "unknown option '" + a + "'";
        return false;
      }
      if (i + 1 >= args.size()) {
        error = "option '" + a + "' needs a value";
        return false;
      }
      ++i;
    } else {
      positional.push_back(a);
    }
  }
  return true;
}

}  // namespace

int cmd_simulate(const std::vector<std::string>& args) {
  std::vector<std::string> pos;
  std::string err;
  if (!check_flags(args, {"--radius", "--feed", "--inject", "--noise", "--seed", "-o", "--center", "--servo-hz",
                          "--accel", "--lag-ms"},
                   pos, err))
    return bad("simulate: " + err);
  if (!pos.empty()) return bad("simulate: unexpected argument '" + pos.front() + "'");
  SimOptions o;
  std::string v, out_path;
  bool missing = false;
  auto num_opt = [&](const char* name, double& target) {
    if (option(args, name, v, missing) && !number(v, target)) {
      err = std::string(name) + " '" + v + "' is not a number";
      return false;
    }
    return true;
  };
  double seed = 1;
  if (!num_opt("--radius", o.radius_mm) || !num_opt("--feed", o.feed_mm_min) || !num_opt("--noise", o.noise_um) ||
      !num_opt("--seed", seed) || !num_opt("--servo-hz", o.servo_hz) || !num_opt("--accel", o.accel_mm_s2) ||
      !num_opt("--lag-ms", o.base_lag_ms))
    return bad("simulate: " + err);
  if (option(args, "--center", v, missing)) {
    std::size_t comma = v.find(',');
    if (comma == std::string::npos || !number(v.substr(0, comma), o.center_x_mm) ||
        !number(v.substr(comma + 1), o.center_y_mm))
      return bad("simulate: --center wants X,Y in mm");
  }
  o.seed = static_cast<std::uint32_t>(seed);
  EffectValues inject;
  if (option(args, "--inject", v, missing) && !parse_effect_values(v, inject, err)) return bad("simulate: --inject: " + err);
  if (!option(args, "-o", out_path, missing)) return bad("simulate: give the output file with -o run.csv");
  if (o.radius_mm > 10000 || o.feed_mm_min > 1e6 || o.servo_hz > 1e6)
    return bad("simulate: radius, feed or servo rate out of range");
  Trajectory traj;
  if (!simulate(o, inject, traj, err)) return bad(err);
  if (!write_trajectory_csv(out_path, traj, err)) return bad(err);
  std::cout << "wrote " << out_path << ": " << traj.size() << " samples, R " << o.radius_mm << " mm, F "
            << o.feed_mm_min << " mm/min; the servo lag alone changes the radius by "
            << lag_radius_loss_um(o.radius_mm, o.feed_mm_min, o.base_lag_ms) << " um\n";
  return 0;
}

int cmd_analyze(const std::vector<std::string>& args, bool fit_verb) {
  const char* verb = fit_verb ? "fit" : "analyze";
  std::vector<std::string> pos;
  std::string err;
  if (!check_flags(args, {"--effects", "--json", "--plot", "--tol-circularity", "--tol-residual"}, pos, err))
    return bad(std::string(verb) + ": " + err);
  if (pos.size() != 1) return bad(std::string(verb) + ": give one trajectory file");
  AnalysisOptions opt;
  std::string v, json_path, plot_path;
  bool missing = false;
  if (option(args, "--effects", v, missing)) opt.effects = v;
  option(args, "--json", json_path, missing);
  option(args, "--plot", plot_path, missing);
  if (option(args, "--tol-circularity", v, missing) && !number(v, opt.tolerances.circularity_um))
    return bad("--tol-circularity wants µm");
  if (option(args, "--tol-residual", v, missing) && !number(v, opt.tolerances.residual_rms_um))
    return bad("--tol-residual wants µm");
  Trajectory traj;
  if (!load_trajectory(pos[0], traj, err)) return bad(err);
  AnalysisResult result;
  if (!analyze(traj, opt, result, err)) return bad(pos[0] + ": " + err);
  std::cout << to_text(result);
  if (!json_path.empty() && !write_file_atomic(json_path, to_json(result), err)) return bad(err);
  if (!plot_path.empty()) {
    if (!write_plots(result, plot_path, err)) return bad(err);
    std::cout << "plot: " << plot_path << "\n";
  }
  return 0;
}

}  // namespace circdiag::cli

static void usage() {
  std::cerr << "usage: circdiag simulate --radius R --feed F --inject 'backlash_x=8,...' [--noise 0.2] [--seed N] -o run.csv\n"
               "       circdiag analyze  run.csv [--effects LIST|default|all] [--json out.json] [--plot out.png]\n"
               "       circdiag fit      run.csv --effects center,backlash_x,... [--json out.json] [--plot out.png]\n"
               "       circdiag train    [--out DIR]\n"
               "       circdiag evaluate [--cases N]\n"
               "       circdiag image    screenshot.png --radius R --scale UM_PER_PX\n"
               "       circdiag compensate RESULT.json --ini machine.ini [--write] [--out NEW.ini]\n"
               "       circdiag compare  BEFORE.json AFTER.json [--plot overlay.png]\n";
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
    if (verb == "analyze") return cmd_analyze(args, false);
    if (verb == "fit") return cmd_analyze(args, true);
    if (verb == "train") return cmd_train(args);
    if (verb == "evaluate") return cmd_evaluate(args);
    if (verb == "image") return cmd_image(args);
    if (verb == "compensate") return cmd_compensate(args);
    if (verb == "compare") return cmd_compare(args);
    if (verb == "--help" || verb == "-h" || verb == "help") {
      usage();
      return 0;
    }
    std::cerr << "circdiag: unknown verb '" << verb << "' (verbs: simulate, analyze, fit, train, evaluate, image, compensate, compare)\n";
    return 2;
  } catch (const std::bad_alloc&) {
    std::cerr << "circdiag: out of memory\n";
    return 1;
  } catch (const std::exception& e) {
    std::cerr << "circdiag: internal error: " << e.what() << "\n";
    return 1;
  }
}
