// Shared by the fleet tests: the real command line, simulated results of a
// machine whose backlash changes over the days, files in a fresh folder.
#pragma once
#include <sys/wait.h>

#include <boost/test/unit_test.hpp>
#include <cstdlib>
#include <fstream>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "analysis.h"
#include "json_read.h"
#include "record.h"
#include "simulator.h"

namespace fleet_test {

struct Outcome {
  int exit_code = -1;
  std::string out, err;
};

inline std::string slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

inline void write_text(const std::string& path, const std::string& text) {
  std::ofstream(path, std::ios::binary) << text;
}

// A fresh empty folder (removed first) under the test's working folder.
inline std::string fresh_dir(const std::string& name) {
  BOOST_REQUIRE(std::system(("rm -rf '" + name + "' && mkdir -p '" + name + "'").c_str()) == 0);
  return name;
}

// circdiag with `args` (already quoted for sh), stdout and stderr apart.
inline Outcome run_circdiag(const std::string& args, const std::string& scratch) {
  const std::string out = scratch + "/.stdout", err = scratch + "/.stderr";
  const int status = std::system((std::string(CIRCDIAG_BINARY) + " " + args + " > " + out + " 2> " + err).c_str());
  Outcome o;
  o.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  o.out = slurp(out);
  o.err = slurp(err);
  return o;
}

inline circdiag::JsonValue json_of(const std::string& text) {
  circdiag::JsonValue v;
  std::string err;
  BOOST_REQUIRE_MESSAGE(circdiag::parse_json(text, v, err), err + ": " + text.substr(0, 200));
  return v;
}

inline bool one_line(const std::string& s) {
  return !s.empty() && s.find('\n') == s.size() - 1;
}

// The circle test of a machine with `backlash_um` of X backlash, analysed
// (centre, radius, backlash_x), as the JSON circdiag writes; `machine` and
// `time_utc` go in through the capture's header lines.
inline circdiag::AnalysisResult simulated_analysis(double backlash_um, std::uint32_t seed,
                                                   const std::string& machine, const std::string& time_utc) {
  circdiag::SimOptions o;
  o.radius_mm = 10;
  o.feed_mm_min = 3000;
  o.servo_hz = 500;  // half LinuxCNC's rate: 2700 samples, a few ms to analyse
  o.seed = seed;
  circdiag::EffectValues inject;
  inject["backlash_x"]["um"] = backlash_um;
  circdiag::Trajectory traj;
  std::string err;
  BOOST_REQUIRE_MESSAGE(circdiag::simulate(o, inject, traj, err), err);
  traj.header.machine = machine;
  traj.header.time = time_utc;
  circdiag::AnalysisOptions a;
  a.effects = "center,radius,backlash_x";
  a.suggestions = false;
  a.threads = 1;
  circdiag::AnalysisResult r;
  BOOST_REQUIRE_MESSAGE(circdiag::analyze(traj, a, r, err), err);
  return r;
}
inline std::string simulated_result(double backlash_um, std::uint32_t seed, const std::string& machine,
                                    const std::string& time_utc) {
  return circdiag::to_json(simulated_analysis(backlash_um, seed, machine, time_utc));
}

// A machine's history: `tests` circle tests at random times over `days`
// days; the true backlash 4 µm + slope * day, varying 0.25 µm from test
// to test (temperature, lubrication) and 3 µm high in 5 % of the tests (a
// chip on the ways). Fixed by `seed`.
struct SimulatedTest {
  double day = 0, true_backlash_um = 0;
};
inline std::vector<SimulatedTest> machine_history(std::uint32_t seed, double slope_um_per_day, int tests = 60,
                                                  double days = 120) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> when(0, days), unit(0, 1);
  std::normal_distribution<double> day_to_day(0, 0.25);
  std::vector<SimulatedTest> out(static_cast<std::size_t>(tests));
  for (auto& t : out) t.day = when(rng);
  std::sort(out.begin(), out.end(), [](const SimulatedTest& a, const SimulatedTest& b) { return a.day < b.day; });
  for (auto& t : out) t.true_backlash_um = 4 + slope_um_per_day * t.day + day_to_day(rng) + (unit(rng) < 0.05 ? 3 : 0);
  return out;
}

constexpr double kStart_s = 1767225600;  // 2026-01-01T00:00:00Z

// Day `d` after kStart_s, ISO 8601.
inline std::string day_iso(double d) { return circdiag::history::format_iso_time(kStart_s + d * 86400); }

}  // namespace fleet_test
