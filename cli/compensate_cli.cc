// circdiag compensate: from a circle test's result to the compensation
// LinuxCNC can apply (algo/compensation.h), and circdiag compare: two
// results side by side (a test before and after compensation).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>

#include "analysis.h"
#include "args.h"
#include "commands.h"
#include "compensation.h"
#include "effect.h"
#include "file_safety.h"
#include "json_read.h"
#include "plot.h"
#include "series_compensation.h"
#include "trajectory.h"

namespace circdiag::cli {

namespace {

// One line, whatever a name from the command line or a file holds.
int bad(const std::string& msg) {
  std::cerr << "circdiag: " << printable_message(msg, 400) << "\n";
  return 2;
}

bool read_json_file(const std::string& path, JsonValue& out, std::string& error) {
  std::string text;
  std::error_code ec;
  const auto st = std::filesystem::status(path, ec);
  if (!ec && std::filesystem::exists(st) && !std::filesystem::is_regular_file(st)) {
    error = "'" + printable_message(path, 200) + "' is not a regular file" +
            (std::filesystem::is_directory(st) ? " (a folder)" : "");
    return false;
  }
  if (!ec && std::filesystem::is_regular_file(st) &&
      std::filesystem::file_size(path, ec) > (16u << 20)) {
    error = "'" + printable_message(path, 200) + "' is larger than 16 MB: not a circdiag result";
    return false;
  }
  if (!read_file_text(path, text, error)) {
    error = "cannot read '" + path + "'";
    return false;
  }
  if (!parse_json(text, out, error)) {
    error = "'" + path + "': " + error;
    return false;
  }
  if (!out.is_object()) {
    error = "'" + path + "' is not a circdiag result (not a JSON object)";
    return false;
  }
  return true;
}

}  // namespace

int cmd_compensate(const std::vector<std::string>& args) {
  CompensateCommand c;
  std::string err;
  if (!parse_compensate(args, c, err)) return bad("compensate: " + err);
  const std::string &result_path = c.result_path, &ini_path = c.ini_path;
  std::string out_path = c.out_path;
  const bool write = c.write;
  JsonValue result;
  if (!read_json_file(result_path, result, err)) return bad("compensate: " + err);
  // A series is recognised by its content (docs/series.md).
  const bool series = is_series_json(result);
  JsonValue series_json = series ? result : JsonValue{};
  if (series && !series_as_result(result, err)) return bad("compensate: '" + result_path + "': " + err);
  IniText ini;
  if (!ini.load(ini_path, err)) return bad("compensate: " + err);
  CompensationPlan plan;
  if (!plan_compensation(result, result_path, ini, ini_path, plan, err))
    return bad("compensate: " + err);
  if (series && (!add_series_axes(series_json, result_path, ini, ini_path, plan, err) ||
                 !add_series_squareness(series_json, plan, err)))
    return bad("compensate: '" + result_path + "': " + err);
  if (out_path.empty()) out_path = default_compensated_ini_path(ini_path, plan.test_name);
  // Everything --write would write, checked against the limits before
  // anything is shown as a plan: a refused value is exit 2 with the reason.
  CompensationOutput output;
  if (!build_compensation(plan, ini, out_path, output, err)) return bad("compensate: " + err);
  std::cout << plan_text(plan) << output_diff_text(output, ini_path);
  if (!write) {
    std::cout << "(nothing written: add --write for a new INI and tables beside " << ini_path
              << ")\n";
    return 0;
  }
  std::error_code ec;
  if (std::filesystem::equivalent(out_path, ini_path, ec))
    return bad(
        "compensate: --out is the original INI: the new one is written beside it, never in place");
  std::vector<std::string> written;
  if (!write_compensation(plan, ini, out_path, written, err)) return bad("compensate: " + err);
  for (const auto& w : written) std::cout << "wrote " << w << "\n";
  return 0;
}

int cmd_compare(const std::vector<std::string>& args) {
  CompareCommand c;
  std::string err;
  if (!parse_compare(args, c, err)) return bad("compare: " + err);
  // Before any work: the overlay may not be one of the results it compares.
  if (!c.plot_path.empty() && !check_outputs({c.plot_path}, {c.before_path, c.after_path}, err))
    return bad("compare: " + err);
  const std::string jsons[2] = {c.before_path, c.after_path};
  const std::string& plot_path = c.plot_path;
  JsonValue doc[2];
  for (int k = 0; k < 2; ++k)
    if (!read_json_file(jsons[k], doc[k], err)) return bad("compare: " + err);
  auto g = [&](const JsonValue& d) {
    const JsonValue* iso = d.find("iso230_4");
    return iso ? iso->number_or("G_bidirectional_um", 0) : 0.0;
  };
  // value of the first parameter of each effect, in either model
  std::vector<std::string> names;
  auto value = [&](const JsonValue& d, const std::string& name, double& v) {
    const JsonValue* m = d.find("model");
    const JsonValue* es = m ? m->find("effects") : nullptr;
    if (!es || !es->is_array()) return false;
    for (const auto& e : es->items)
      if (e.string_or("name", "") == name) {
        const JsonValue* ps = e.find("params");
        if (!ps || ps->members.empty() || !ps->members.front().second.is_number()) return false;
        v = ps->members.front().second.number;
        return true;
      }
    return false;
  };
  for (int k = 0; k < 2; ++k) {
    const JsonValue* m = doc[k].find("model");
    const JsonValue* es = m ? m->find("effects") : nullptr;
    if (!es || !es->is_array())
      return bad("compare: '" + jsons[k] + "' is not a circdiag result (no model.effects)");
    for (const auto& e : es->items) {
      std::string n = e.string_or("name", "");
      if (std::find(names.begin(), names.end(), n) == names.end()) names.push_back(n);
    }
  }
  char b[256];
  std::snprintf(b, sizeof b, "%-18s %12s %12s %9s\n", "", "before", "after", "change");
  std::cout << b;
  double g0 = g(doc[0]), g1 = g(doc[1]);
  std::snprintf(b, sizeof b, "%-18s %12.3f %12.3f %+8.0f%%\n", "circularity G um", g0, g1,
                g0 != 0 ? 100.0 * (g1 - g0) / g0 : 0.0);
  std::cout << b;
  for (const auto& n : names) {
    double v0 = 0, v1 = 0;
    bool h0 = value(doc[0], n, v0), h1 = value(doc[1], n, v1);
    std::string c = h0 && h1 && v0 != 0
                        ? (std::snprintf(b, sizeof b, "%+8.0f%%",
                                         100.0 * (std::fabs(v1) - std::fabs(v0)) / std::fabs(v0)),
                           std::string(b))
                        : std::string("");
    std::string s0 =
        h0 ? (std::snprintf(b, sizeof b, "%12.3f", v0), std::string(b)) : std::string(12, ' ');
    std::string s1 =
        h1 ? (std::snprintf(b, sizeof b, "%12.3f", v1), std::string(b)) : std::string(12, ' ');
    std::snprintf(b, sizeof b, "%-18s %s %s %s\n", n.c_str(), s0.c_str(), s1.c_str(), c.c_str());
    std::cout << b;
  }
  if (plot_path.empty()) return 0;
  CircleTest tests[2];
  for (int k = 0; k < 2; ++k) {
    const JsonValue* cd = doc[k].find("circdiag");
    std::string csv = cd ? cd->string_or("capture_csv", "") : "";
    if (csv.empty())
      return bad("compare: '" + jsons[k] +
                 "' names no capture_csv (a circle_diag result is needed for --plot)");
    std::filesystem::path p(csv);
    if (p.is_relative()) p = std::filesystem::path(jsons[k]).parent_path() / p;
    Trajectory traj;
    if (!load_trajectory(p.string(), traj, err)) return bad("compare: " + err);
    if (!find_circle_test(traj, tests[k], err)) return bad("compare: " + p.string() + ": " + err);
  }
  if (!write_polar_overlay(tests[0], tests[1], "before", "after", plot_path, err))
    return bad("compare: " + err);
  std::cout << "wrote " << plot_path << "\n";
  return 0;
}

}  // namespace circdiag::cli
