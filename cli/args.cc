#include "args.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdlib>
#include <filesystem>

#include <CLI/CLI.hpp>

namespace circdiag::cli {

bool Args::get(const std::string& name, std::string& v) const {
  for (const auto& kv : values)
    if (kv.first == name) {
      v = kv.second;
      return true;
    }
  return false;
}

bool Args::flag(const std::string& name) const {
  return std::find(flags.begin(), flags.end(), name) != flags.end();
}

namespace {
// A word the hand-written parser took for an option (a '-' and no number):
// CLI11 takes "---x" or "-.5" otherwise; refused by name, as before.
bool looks_like_option(const std::string& a) {
  return a.size() > 1 && a[0] == '-' && !std::isdigit(static_cast<unsigned char>(a[1])) &&
         a[1] != '.';
}
std::string quoted_option(const std::string& a) { return "'" + printable_message(a, 60) + "'"; }
}  // namespace

bool parse_args(const std::vector<std::string>& args, const std::vector<std::string>& with_value,
                const std::vector<std::string>& flags, Args& out, std::string& error) {
  out = Args{};
  // CLI11 (libcli11-dev) reads the words; its own messages and exit codes
  // are mapped to circdiag's one line (the verb exits 2). A verb has no
  // --help of its own: `circdiag --help` prints the usage.
  CLI::App app;
  app.set_help_flag();
  app.allow_extras();  // an unknown option is refused below, by its name
  std::vector<std::string> values(with_value.size());
  std::vector<CLI::Option*> value_options, flag_options;
  for (std::size_t i = 0; i < with_value.size(); ++i) {
    CLI::Option* o = app.add_option(with_value[i], values[i]);
    value_options.push_back(o->multi_option_policy(CLI::MultiOptionPolicy::TakeLast));
  }
  for (const std::string& f : flags) flag_options.push_back(app.add_flag(f));
  app.add_option("positional", out.positional);
  for (const std::string& a : args)  // CLI11 would read `--flag=VALUE` as a flag
    for (const std::string& f : flags)
      if (a.rfind(f + "=", 0) == 0) {
        error = "option " + quoted_option(f) + " takes no value";
        return false;
      }
  std::vector<std::string> reversed(args.rbegin(), args.rend());  // CLI11 reads from the back
  try {
    app.parse(reversed);
  } catch (const CLI::ArgumentMismatch& e) {
    // A value can be missing only after the last word: it is the option.
    const std::string what = e.what();
    std::string name = args.empty() ? "" : args.back();
    for (const std::string& o : with_value)
      if (what.rfind(o + ":", 0) == 0) name = o;
    error = "option " + quoted_option(name) + " needs a value";
    return false;
  } catch (const CLI::ParseError& e) {
    error = "cannot read the arguments: " + printable_message(e.what(), 200);
    return false;
  }
  for (const std::string& extra : app.remaining()) {
    if (looks_like_option(extra)) {
      error = "unknown option " + quoted_option(extra);
      return false;
    }
    out.positional.push_back(extra);  // "-.5": a number
  }
  for (const std::string& p : out.positional)
    if (looks_like_option(p)) {
      error = "unknown option " + quoted_option(p);
      return false;
    }
  for (std::size_t i = 0; i < with_value.size(); ++i) {
    if (value_options[i]->count() > 1) {
      error = "option " + quoted_option(with_value[i]) + " is given twice";
      return false;
    }
    if (value_options[i]->count() > 0) out.values.emplace_back(with_value[i], values[i]);
  }
  for (std::size_t i = 0; i < flags.size(); ++i) {
    if (flag_options[i]->count() > 1) {
      error = "option " + quoted_option(flags[i]) + " is given twice";
      return false;
    }
    if (flag_options[i]->count() > 0) out.flags.push_back(flags[i]);
  }
  return true;
}

bool parse_number_arg(const std::string& s, double& v) {
  char* end = nullptr;
  v = std::strtod(s.c_str(), &end);
  return !s.empty() && end == s.c_str() + s.size() && std::isfinite(v);
}

namespace {

bool count_value(const std::string& s, int lo, int hi, int& v) {
  char* end = nullptr;
  const long x = std::strtol(s.c_str(), &end, 10);
  if (s.empty() || end != s.c_str() + s.size() || x < lo || x > hi) return false;
  v = static_cast<int>(x);
  return true;
}

bool positive_number(const std::string& s, double& v) { return parse_number_arg(s, v) && v > 0; }

}  // namespace

bool parse_simulate(const std::vector<std::string>& args, SimulateCommand& cmd,
                    std::string& error) {
  cmd = SimulateCommand{};
  Args a;
  if (!parse_args(args,
                  {"--radius", "--feed", "--inject", "--noise", "--seed", "-o", "--center",
                   "--servo-hz", "--accel", "--lag-ms", "--arc", "--plane"},
                  {}, a, error))
    return false;
  if (!a.positional.empty()) {
    error = "unexpected argument '" + printable_message(a.positional.front(), 60) + "'";
    return false;
  }
  SimOptions& o = cmd.options;
  std::string v;
  double seed = 1;
  for (const auto& [name, target] :
       std::vector<std::pair<const char*, double*>>{{"--radius", &o.radius_mm},
                                                    {"--feed", &o.feed_mm_min},
                                                    {"--noise", &o.noise_um},
                                                    {"--seed", &seed},
                                                    {"--servo-hz", &o.servo_hz},
                                                    {"--accel", &o.accel_mm_s2},
                                                    {"--lag-ms", &o.base_lag_ms}})
    if (a.get(name, v) && !parse_number_arg(v, *target)) {
      error = std::string(name) + " '" + printable_message(v, 60) + "' is not a number";
      return false;
    }
  if (a.get("--center", v)) {
    const std::size_t comma = v.find(',');
    if (comma == std::string::npos || !parse_number_arg(v.substr(0, comma), o.center_x_mm) ||
        !parse_number_arg(v.substr(comma + 1), o.center_y_mm)) {
      error = "--center wants A,B in mm (the plane's first and second axis)";
      return false;
    }
  }
  if (a.get("--arc", v)) {
    const std::size_t colon = v.find(':');
    if (colon == std::string::npos || !parse_number_arg(v.substr(0, colon), o.arc_start_deg) ||
        !parse_number_arg(v.substr(colon + 1), o.arc_length_deg) || !(o.arc_length_deg > 0) ||
        o.arc_length_deg > 360 || std::fabs(o.arc_start_deg) > 360) {
      error = "--arc wants START_DEG:LENGTH_DEG, the start -360 to 360, the length over 0 up to 360";
      return false;
    }
  }
  if (a.get("--plane", v)) {
    std::array<char, 2> axes;
    if (!plane_axes(v, axes)) {
      error = "--plane '" + printable_message(v, 20) + "': the plane is XY (G17), ZX (G18) or YZ (G19)";
      return false;
    }
    o.plane = v;
  }
  if (!(seed >= 0 && seed <= 4294967295.0)) {
    error = "--seed takes a whole number from 0 to 4294967295";
    return false;
  }
  o.seed = static_cast<std::uint32_t>(seed);
  if (a.get("--inject", v) && !parse_effect_values(v, cmd.inject, error)) {
    error = "--inject: " + error;
    return false;
  }
  if (!a.get("-o", cmd.out_path) || cmd.out_path.empty()) {
    error = "give the output file with -o run.csv";
    return false;
  }
  if (o.radius_mm > 10000 || o.feed_mm_min > 1e6 || o.servo_hz > 1e6 ||
      std::fabs(o.center_x_mm) > 1e6 || std::fabs(o.center_y_mm) > 1e6 || o.noise_um > 1e6 ||
      std::fabs(o.base_lag_ms) > 1e4 || o.accel_mm_s2 > 1e9) {
    error = "radius, feed or servo rate out of range";
    return false;
  }
  if (!(o.radius_mm > 0) || !(o.feed_mm_min > 0) || !(o.servo_hz > 0) || !(o.accel_mm_s2 > 0) ||
      !(o.noise_um >= 0)) {
    error = "radius, feed, servo rate and acceleration must be positive, noise not negative";
    return false;
  }
  return true;
}

bool parse_analyze(const std::vector<std::string>& args, AnalyzeCommand& cmd, std::string& error) {
  cmd = AnalyzeCommand{};
  Args a;
  cmd.expect.from_ini = false;
  if (!parse_args(args, {"--effects", "--json", "--plot", "--tol-circularity", "--tol-residual", "--test-radius-mm",
                         "--test-feed-mm-min", "--ini"},
                  {}, a, error))
    return false;
  if (a.positional.size() != 1) {
    error = "give one trajectory file";
    return false;
  }
  cmd.input = a.positional[0];
  std::string v;
  if (a.get("--effects", v)) cmd.options.effects = v;
  if (a.get("--json", cmd.json_path) && cmd.json_path.empty()) {
    error = "--json needs a file name";
    return false;
  }
  if (a.get("--plot", cmd.plot_path) && cmd.plot_path.empty()) {
    error = "--plot needs a file name";
    return false;
  }
  // The machine's [CIRCDIAG] policy (algo/circdiag_policy.h), as circle_diag
  // applies it; the --tol-* options below replace its values. The file is
  // read by the command (this parse opens nothing).
  if (a.get("--ini", cmd.ini_path) && cmd.ini_path.empty()) {
    error = "--ini needs a file name";
    return false;
  }
  cmd.circularity_given = a.get("--tol-circularity", v);
  cmd.residual_given = a.get("--tol-residual", v);
  if (a.get("--tol-circularity", v) &&
      !(parse_number_arg(v, cmd.options.tolerances.circularity_um) &&
        cmd.options.tolerances.circularity_um > 0)) {
    error = "--tol-circularity wants a positive number of µm";
    return false;
  }
  if (a.get("--tol-residual", v) && !(parse_number_arg(v, cmd.options.tolerances.residual_rms_um) &&
                                      cmd.options.tolerances.residual_rms_um > 0)) {
    error = "--tol-residual wants a positive number of µm";
    return false;
  }
  if (a.get("--test-radius-mm", v) && !(parse_number_arg(v, cmd.expect.test_radius_mm) && cmd.expect.test_radius_mm > 0)) {
    error = "--test-radius-mm wants a positive number of mm";
    return false;
  }
  if (a.get("--test-feed-mm-min", v) &&
      !(parse_number_arg(v, cmd.expect.test_feed_mm_min) && cmd.expect.test_feed_mm_min > 0)) {
    error = "--test-feed-mm-min wants a positive number of mm/min";
    return false;
  }
  return true;
}

bool parse_train(const std::vector<std::string>& args, TrainCommand& cmd, std::string& error) {
  cmd = TrainCommand{};
  Args a;
  if (!parse_args(args,
                  {"--out", "--per-class", "--composites", "--threads", "--config", "--rbf-centres",
                   "--rbf-spread", "--calibration"},
                  {}, a, error))
    return false;
  if (!a.positional.empty()) {
    error = "unexpected argument '" + printable_message(a.positional[0], 60) + "'";
    return false;
  }
  std::string v;
  if (a.get("--per-class", v) && !count_value(v, 4, 5000, cmd.per_class)) {
    error = "--per-class takes a whole number from 4 to 5000";
    return false;
  }
  if (a.get("--composites", v) && !count_value(v, 0, 20000, cmd.composites)) {
    error = "--composites takes a whole number from 0 to 20000";
    return false;
  }
  if (a.get("--threads", v) && !count_value(v, 1, 8, cmd.threads)) {
    error = "--threads takes 1 to 8";
    return false;
  }
  if (a.get("--out", cmd.out_dir) && cmd.out_dir.empty()) {
    error = "--out needs a folder";
    return false;
  }
  if (a.get("--config", cmd.config) && cmd.config != "paper" && cmd.config != "widened") {
    error = "--config takes 'paper' or 'widened'";
    return false;
  }
  if (a.get("--rbf-centres", v) && !count_value(v, 1, 500, cmd.rbf_centres)) {
    error = "--rbf-centres takes a whole number from 1 to 500";
    return false;
  }
  if (a.get("--calibration", v) && !count_value(v, 2, 5000, cmd.calibration)) {
    error = "--calibration takes a whole number from 2 to 5000 (machines per class)";
    return false;
  }
  if (a.get("--rbf-spread", v)) {
    char* end = nullptr;
    cmd.rbf_spread = std::strtod(v.c_str(), &end);
    if (v.empty() || *end != '\0' || !(cmd.rbf_spread >= 0.05 && cmd.rbf_spread <= 100)) {
      error = "--rbf-spread takes a number from 0.05 to 100";
      return false;
    }
  }
  return true;
}

bool parse_evaluate(const std::vector<std::string>& args, EvaluateCommand& cmd,
                    std::string& error) {
  cmd = EvaluateCommand{};
  Args a;
  if (!parse_args(args, {"--cases", "--models", "--physical", "--threads"}, {"--no-sweep"}, a,
                  error))
    return false;
  if (!a.positional.empty()) {
    error = "unexpected argument '" + printable_message(a.positional[0], 60) + "'";
    return false;
  }
  std::string v;
  if (a.get("--cases", v) && !count_value(v, 5, 100000, cmd.cases)) {
    error = "--cases takes a whole number from 5";
    return false;
  }
  if (a.get("--physical", v) && !count_value(v, 0, 10000, cmd.physical)) {
    error = "--physical takes a whole number";
    return false;
  }
  if (a.get("--threads", v) && !count_value(v, 1, 8, cmd.threads)) {
    error = "--threads takes 1 to 8";
    return false;
  }
  a.get("--models", cmd.models);
  cmd.no_sweep = a.flag("--no-sweep");
  return true;
}

bool is_picture_path(const std::string& p) {
  std::string ext = std::filesystem::path(p).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return std::tolower(c); });
  for (const char* e : {".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".webp", ".pgm", ".ppm"})
    if (ext == e) return true;
  return false;
}

bool parse_image(const std::vector<std::string>& args, ImageCommand& cmd, std::string& error) {
  cmd = ImageCommand{};
  Args a;
  if (!parse_args(args, {"--radius", "--scale", "--trace", "--models", "--render"}, {}, a, error))
    return false;
  if (a.positional.size() != 1) {
    error =
        "give one picture (or trajectory CSV): circdiag image shot.png --radius R --scale "
        "UM_PER_PX";
    return false;
  }
  cmd.input = a.positional[0];
  a.get("--models", cmd.models);
  if (a.get("--render", cmd.render_path) && cmd.render_path.empty()) {
    error = "--render needs a file name";
    return false;
  }
  a.get("--trace", cmd.trace);
  if (cmd.trace != "auto" && cmd.trace != "red" && cmd.trace != "cw" && cmd.trace != "blue" &&
      cmd.trace != "ccw" && cmd.trace != "dark") {
    error = "--trace takes auto, red (cw), blue (ccw) or dark";
    return false;
  }
  cmd.picture = is_picture_path(cmd.input);
  if (!cmd.picture) return true;
  std::string v;
  if (!a.get("--radius", v)) {
    error = "a picture needs --radius R (mm, the test's radius)";
    return false;
  }
  if (!positive_number(v, cmd.radius_mm) || cmd.radius_mm > 1e5) {
    error = "--radius takes a positive number of millimetres";
    return false;
  }
  if (!a.get("--scale", v)) {
    error = "a picture needs --scale UM_PER_PX (um of deviation per pixel)";
    return false;
  }
  if (!positive_number(v, cmd.um_per_px) || cmd.um_per_px > 1e6) {
    error = "--scale takes a positive number of um per pixel";
    return false;
  }
  return true;
}

namespace {
// The results compensate and compare read are files, never numbers: a word
// starting with '-' is an option (a refusal by its name), as "-5" is.
bool refuse_dash_words(const std::vector<std::string>& positional, std::string& error) {
  for (const std::string& p : positional)
    if (!p.empty() && p[0] == '-') {
      error = "unknown option " + quoted_option(p);
      return false;
    }
  return true;
}
}  // namespace

bool parse_compensate(const std::vector<std::string>& args, CompensateCommand& cmd, std::string& error) {
  cmd = CompensateCommand{};
  Args a;
  if (!parse_args(args, {"--ini", "--out"}, {"--write"}, a, error) || !refuse_dash_words(a.positional, error))
    return false;
  if (a.positional.size() > 1) {
    error = "unexpected argument " + quoted_option(a.positional[1]);
    return false;
  }
  if (!a.positional.empty()) cmd.result_path = a.positional[0];
  a.get("--ini", cmd.ini_path);
  a.get("--out", cmd.out_path);
  cmd.write = a.flag("--write");
  if (cmd.result_path.empty() || cmd.ini_path.empty()) {
    error = "usage: circdiag compensate RESULT.json --ini machine.ini [--write] [--out NEW.ini]";
    return false;
  }
  if (!cmd.out_path.empty() && !cmd.write) {
    error = "--out needs --write";
    return false;
  }
  return true;
}

bool parse_compare(const std::vector<std::string>& args, CompareCommand& cmd, std::string& error) {
  cmd = CompareCommand{};
  Args a;
  if (!parse_args(args, {"--plot"}, {}, a, error) || !refuse_dash_words(a.positional, error)) return false;
  if (a.positional.size() != 2 || a.positional[0].empty() || a.positional[1].empty()) {
    error = "usage: circdiag compare BEFORE.json AFTER.json [--plot overlay.png]";
    return false;
  }
  cmd.before_path = a.positional[0];
  cmd.after_path = a.positional[1];
  a.get("--plot", cmd.plot_path);
  return true;
}

bool parse_verb(const std::string& verb, const std::vector<std::string>& args, std::string& error) {
  if (verb == "simulate") {
    SimulateCommand c;
    return parse_simulate(args, c, error);
  }
  if (verb == "analyze" || verb == "fit") {
    AnalyzeCommand c;
    return parse_analyze(args, c, error);
  }
  if (verb == "train") {
    TrainCommand c;
    return parse_train(args, c, error);
  }
  if (verb == "evaluate") {
    EvaluateCommand c;
    return parse_evaluate(args, c, error);
  }
  if (verb == "image") {
    ImageCommand c;
    return parse_image(args, c, error);
  }
  if (verb == "compensate") {
    CompensateCommand c;
    return parse_compensate(args, c, error);
  }
  if (verb == "compare") {
    CompareCommand c;
    return parse_compare(args, c, error);
  }
  error = "unknown verb '" + printable_message(verb, 60) + "'";
  return false;
}

}  // namespace circdiag::cli
