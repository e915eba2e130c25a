// circdiag series (algo/series.h) on circdiag's own simulator, fixed seeds:
// - separation: what one test gets wrong, a two-feed series gets right
//   within ±10 % (a length error against the servo lag's shrinking, the
//   scale mismatch against the servo mismatch's high-feed ellipse);
// - consistency: backlash_x injected differently in two tests is flagged,
//   the same backlash is not (several seeds);
// - bad input is refused with a message; the command line writes the JSON
//   of docs/series.md and refuses bad input with exit 2 and one line.
#define BOOST_TEST_MODULE series
#include <sys/wait.h>

#include <boost/test/unit_test.hpp>
#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "json_read.h"

#include "series.h"
#include "simulator.h"

using namespace circdiag;

namespace {

struct TestSpec {
  double radius_mm, feed_mm_min;
  EffectValues inject;
  std::uint32_t seed;
  double length_ppm = 0;  // a length calibration error of both axes (not in the library)
  double center_x_mm = 0;
  std::string plane = "XY";
  double arc_start_deg = 0, arc_length_deg = 0;  // 0: a full circle
};

Trajectory run(const TestSpec& s) {
  SimOptions o;
  o.radius_mm = s.radius_mm;
  o.feed_mm_min = s.feed_mm_min;
  o.seed = s.seed;
  o.center_x_mm = s.center_x_mm;
  o.plane = s.plane;
  o.arc_start_deg = s.arc_start_deg;
  o.arc_length_deg = s.arc_length_deg;
  if (s.length_ppm != 0) {
    const double cx = s.center_x_mm, ppm = s.length_ppm;
    // About the test's centre: the circle grows by R ppm (µm per m).
    o.extra = [cx, ppm](double, double x_mm, double y_mm, double& dx_um, double& dy_um) {
      dx_um += ppm * 1e-3 * (x_mm - cx);
      dy_um += ppm * 1e-3 * y_mm;
    };
  }
  Trajectory t;
  std::string error;
  BOOST_REQUIRE_MESSAGE(simulate(o, s.inject, t, error), error);
  return t;
}

SeriesResult series(const std::vector<TestSpec>& specs, const std::string& effects = "default") {
  std::vector<Trajectory> trajs;
  std::vector<std::string> labels;
  for (const TestSpec& s : specs) {
    trajs.push_back(run(s));
    labels.push_back("seed" + std::to_string(s.seed) + ".csv");
  }
  SeriesOptions options;
  options.analysis.effects = effects;
  options.analysis.suggestions = false;
  SeriesResult r;
  std::string error;
  BOOST_REQUIRE_MESSAGE(analyze_series(std::move(trajs), labels, options, r, error), error);
  return r;
}

double joint(const SeriesResult& r, const std::string& name, const std::string& param) {
  const JointEffect* e = find_joint(r, name);
  BOOST_REQUIRE_MESSAGE(e, name + " not in the joint model");
  return e->fitted.params.at(param);
}

double own(const SeriesResult& r, std::size_t test, const std::string& name, const std::string& param) {
  for (const FittedEffect& f : r.tests.at(test).own.fit.effects)
    if (f.name == name) return f.params.at(param);
  BOOST_FAIL(name + " not in the test's own model");
  return 0;
}

}  // namespace

// The servo lag (20 ms) shrinks the circle by R (ωτ)²/2; a length error of
// 30 µm/m grows it by R 30e-6. One test sees only their sum; two feeds at
// one radius tell them apart.
BOOST_AUTO_TEST_CASE(radius_error_against_lag) {
  const SeriesResult r = series({{25, 2500, {}, 11, 30}, {25, 600, {}, 12, 30}});
  const double length_um = 25 * 30e-3;  // what the length error does to the radius
  // Alone, the fast test's radius error is the lag's: nothing like the length error.
  BOOST_TEST(std::fabs(own(r, 0, "radius", "dr") - length_um) > 10.0);
  BOOST_REQUIRE(r.radius_split.separable);
  BOOST_TEST(r.radius_split.length_ppm == 30.0, boost::test_tools::tolerance(0.10));
  BOOST_TEST(r.radius_split.lag_ms == 20.0, boost::test_tools::tolerance(0.10));
  BOOST_TEST(r.radius_split.length_ppm_u > 0.0);
}

// A 0.6 ms servo mismatch at R 25 / F 2500: its ellipse along the axes,
// which the model's first-order term does not quite give, reads as scale
// mismatch in that test alone; with a slow test the series learns it.
BOOST_AUTO_TEST_CASE(scale_against_high_feed_servo) {
  const EffectValues machine = {{"servo_mismatch", {{"ms", 0.6}}},
                                {"scale_mismatch", {{"ppm", 40}}},
                                {"backlash_x", {{"um", 8}}},
                                {"squareness", {{"urad", 20}}}};
  const SeriesResult r = series({{25, 2500, machine, 3}, {25, 500, machine, 4}});
  BOOST_TEST(std::fabs(own(r, 0, "scale_mismatch", "ppm") - 40) > 4.0);  // the fast test alone: > 10 % off
  BOOST_TEST(joint(r, "scale_mismatch_xy", "ppm") == 40.0, boost::test_tools::tolerance(0.10));
  BOOST_TEST(joint(r, "servo_mismatch_xy", "ms") == 0.6, boost::test_tools::tolerance(0.10));
  BOOST_TEST(joint(r, "backlash_x", "um") == 8.0, boost::test_tools::tolerance(0.10));
  BOOST_TEST(joint(r, "squareness_xy", "urad") == 20.0, boost::test_tools::tolerance(0.10));
  BOOST_REQUIRE_EQUAL(r.learned.size(), 1u);
  // Both tests saw every shared effect; the per-test set-up is per test.
  BOOST_TEST(find_joint(r, "backlash_x")->tests.size() == 2u);
  BOOST_TEST(!find_joint(r, "center"));
  BOOST_TEST(r.tests[0].per_test.size() >= 2u);
  BOOST_TEST(r.inconsistencies.empty());
}

// backlash_x 8 µm in one test, 12 µm in the other (another stretch of the
// screw): flagged, with both values; backlash_y (5 µm in both) is not.
BOOST_AUTO_TEST_CASE(different_backlash_is_flagged) {
  const SeriesResult r = series({{40, 1000, {{"backlash_x", {{"um", 8}}}, {"backlash_y", {{"um", 5}}}}, 21},
                                 {40, 1000, {{"backlash_x", {{"um", 12}}}, {"backlash_y", {{"um", 5}}}}, 22, 0, 150}});
  BOOST_REQUIRE_EQUAL(r.inconsistencies.size(), 1u);
  const Inconsistency& c = r.inconsistencies[0];
  BOOST_TEST(c.effect == "backlash_x");
  BOOST_REQUIRE_EQUAL(c.values.size(), 2u);
  BOOST_TEST(c.values[0].value == 8.0, boost::test_tools::tolerance(0.10));
  BOOST_TEST(c.values[1].value == 12.0, boost::test_tools::tolerance(0.10));
  BOOST_TEST(c.values[0].u > 0.0);
  BOOST_TEST(c.joint > 8.0);
  BOOST_TEST(c.joint < 12.0);
  BOOST_TEST(!c.note.empty());
}

// The same machine at two feeds, over several seeds: nothing is flagged.
BOOST_AUTO_TEST_CASE(same_backlash_is_not_flagged) {
  const EffectValues machine = {{"backlash_x", {{"um", 8}}},
                                {"backlash_y", {{"um", 4}}},
                                {"scale_mismatch", {{"ppm", 20}}},
                                {"servo_mismatch", {{"ms", 0.3}}}};
  for (std::uint32_t seed = 31; seed < 36; ++seed) {
    const SeriesResult r = series({{40, 1000, machine, seed}, {40, 2000, machine, seed + 100}});
    BOOST_TEST(r.inconsistencies.empty(), "seed " << seed << ": " << (r.inconsistencies.empty() ? "" : r.inconsistencies[0].note));
    BOOST_TEST(joint(r, "backlash_x", "um") == 8.0, boost::test_tools::tolerance(0.10));
  }
}

// XY a full circle, ZX and YZ 220° arcs from -20° (the ballbar's vertical
// tests): each axis's backlash is seen in two planes and is one value; each
// plane's squareness is its own.
BOOST_AUTO_TEST_CASE(three_planes) {
  const double bx = 8, by = 5, bz = 10, sxy = 20, szx = -30, syz = 40;
  auto inject = [](const char* a, double ba, const char* b, double bb, double sq) {
    return EffectValues{{a, {{"um", ba}}}, {b, {{"um", bb}}}, {"squareness", {{"urad", sq}}}};
  };
  TestSpec xy{50, 1000, inject("backlash_x", bx, "backlash_y", by, sxy), 61};
  TestSpec zx{50, 1000, inject("backlash_z", bz, "backlash_x", bx, szx), 62};
  zx.plane = "ZX";
  zx.arc_start_deg = -20;
  zx.arc_length_deg = 220;
  TestSpec yz{50, 1000, inject("backlash_y", by, "backlash_z", bz, syz), 63};
  yz.plane = "YZ";
  yz.arc_start_deg = -20;
  yz.arc_length_deg = 220;
  const SeriesResult r = series({xy, zx, yz});
  const auto within = boost::test_tools::tolerance(0.15);
  BOOST_TEST(joint(r, "squareness_xy", "urad") == sxy, within);
  BOOST_TEST(joint(r, "squareness_zx", "urad") == szx, within);
  BOOST_TEST(joint(r, "squareness_yz", "urad") == syz, within);
  BOOST_TEST(joint(r, "backlash_x", "um") == bx, within);
  BOOST_TEST(joint(r, "backlash_y", "um") == by, within);
  BOOST_TEST(joint(r, "backlash_z", "um") == bz, within);
  BOOST_TEST(find_joint(r, "backlash_z")->tests.size() == 2u);  // ZX and YZ
  BOOST_TEST(r.inconsistencies.empty());
}

BOOST_AUTO_TEST_CASE(bad_input_is_refused) {
  SeriesOptions options;
  options.analysis.suggestions = false;
  SeriesResult r;
  std::string error;
  BOOST_TEST(!analyze_series({run({50, 1000, {}, 1})}, {"one.csv"}, options, r, error));
  BOOST_TEST(error.find("at least 2") != std::string::npos);
  Trajectory line;  // a straight move: no circle test
  for (int i = 0; i < 2000; ++i) line.push_back(i * 1e-3, i * 0.01, 0, i * 0.01, 0);
  error.clear();
  BOOST_TEST(!analyze_series({run({50, 1000, {}, 1}), line}, {"a.csv", "line.csv"}, options, r, error));
  BOOST_TEST(error.find("line.csv") == 0u);
}

// A lathe's test in G7 (`# diameter_mode: true`: the program's X words were
// diameters) has its columns in radius like a G8 test's: the two are one series.
BOOST_AUTO_TEST_CASE(g7_and_g8_tests_are_one_series) {
  SeriesOptions options;
  options.analysis.suggestions = false;
  Trajectory g7 = run({50, 1000, {}, 2});
  g7.header.diameter_mode = true;
  SeriesResult mixed, plain;
  std::string error;
  BOOST_TEST_REQUIRE(analyze_series({run({50, 1000, {}, 1}), g7}, {"g8.csv", "g7.csv"}, options, mixed, error));
  BOOST_TEST_REQUIRE(analyze_series({run({50, 1000, {}, 1}), run({50, 1000, {}, 2})}, {"g8.csv", "g8b.csv"}, options,
                                    plain, error));
  BOOST_TEST_REQUIRE(mixed.effects.size() == plain.effects.size());
  for (std::size_t i = 0; i < mixed.effects.size(); ++i)
    for (const auto& [param, value] : mixed.effects[i].fitted.params)
      BOOST_TEST(value == plain.effects[i].fitted.params.at(param), boost::test_tools::tolerance(1e-9));
}

namespace {

struct Outcome {
  int exit_code;
  std::string err;
};

Outcome run_cli(const std::string& args) {
  const std::string cmd = std::string(CIRCDIAG_BINARY) + " " + args + " > series_cli/stdout.txt 2> series_cli/stderr.txt";
  const int status = std::system(cmd.c_str());
  std::ifstream in("series_cli/stderr.txt");
  std::stringstream ss;
  ss << in.rdbuf();
  return {WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status), ss.str()};
}

std::string slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

}  // namespace

BOOST_AUTO_TEST_CASE(command_line) {
  std::filesystem::create_directories("series_cli");
  const EffectValues machine = {{"backlash_x", {{"um", 6}}}, {"squareness", {{"urad", 30}}}};
  std::string error;
  BOOST_REQUIRE(write_trajectory_csv("series_cli/a.csv", run({40, 1000, machine, 51}), error));
  BOOST_REQUIRE(write_trajectory_csv("series_cli/b.csv", run({40, 2000, machine, 52}), error));
  std::filesystem::remove("series_cli/out.json");
  Outcome ok = run_cli("series series_cli/a.csv series_cli/b.csv --json series_cli/out.json");
  BOOST_TEST_REQUIRE(ok.exit_code == 0, ok.err);
  JsonValue json;
  BOOST_REQUIRE_MESSAGE(parse_json(slurp("series_cli/out.json"), json, error), error);
  const JsonValue* effects = json.find("model") ? json.find("model")->find("effects") : nullptr;
  BOOST_REQUIRE(effects && effects->is_array());
  std::map<std::string, double> value;
  for (const JsonValue& e : effects->items) {
    const JsonValue* params = e.find("params");
    BOOST_REQUIRE(params && !params->members.empty());
    value[e.string_or("name", "")] = params->members[0].second.number;
    BOOST_TEST(e.find("params_u") != nullptr);
    BOOST_TEST(e.find("tests")->items.size() == 2u);
  }
  BOOST_TEST(value["backlash_x"] == 6.0, boost::test_tools::tolerance(0.10));
  BOOST_TEST(value["squareness_xy"] == 30.0, boost::test_tools::tolerance(0.10));
  BOOST_TEST(json.find("tests")->items.size() == 2u);
  BOOST_TEST(json.find("tests")->items[0].find("iso230_4") != nullptr);  // each test's own result
  BOOST_TEST(json.find("inconsistencies")->items.empty());
  // compensate reads a series as its XY test with the joint values.
  const std::string ini = std::string(CIRCDIAG_SOURCE_DIR) + "/hal/sim/circdiag_sim.ini";
  const Outcome comp = run_cli("compensate series_cli/out.json --ini " + ini);
  BOOST_TEST(comp.exit_code == 0, comp.err);

  const std::string a_before = slurp("series_cli/a.csv");
  for (const std::string& bad : {std::string("series series_cli/a.csv"),
                                 std::string("series series_cli/a.csv series_cli/stdout.txt"),
                                 std::string("series series_cli/a.csv series_cli/b.csv --effects nonsense"),
                                 std::string("series series_cli/a.csv series_cli/b.csv --json series_cli/a.csv")}) {
    const Outcome o = run_cli(bad);
    BOOST_TEST(o.exit_code == 2, bad);
    BOOST_TEST(std::count(o.err.begin(), o.err.end(), '\n') == 1, bad << ": " << o.err);
  }
  BOOST_TEST(slurp("series_cli/a.csv") == a_before);  // no output replaced an input
}

// A 3-plane series of a machine with a 2.5 µm cyclic error of X's screw
// (pitch 6 mm), fitted with and without cyclic_x in the series' model: the
// residual's structure left by the missing effect must widen the u of
// every joint value the tests that move X see (XY, ZX: more than twice),
// less where a YZ test shares the value (backlash_y, backlash_z: by more than
// 20 %), and leave the YZ test's own values alone (within 20 %: it has
// no such residual) (docs/series.md, "Calibration").
BOOST_AUTO_TEST_CASE(missing_effect_widens) {
  auto inject = [](const char* a, double ba, const char* b, double bb, double sq) {
    return EffectValues{{a, {{"um", ba}}}, {b, {{"um", bb}}}, {"squareness", {{"urad", sq}}},
                        {"cyclic_x", {{"um", 2.5}, {"pitch_mm", 6}}}};
  };
  TestSpec xy{40, 1500, inject("backlash_x", 6, "backlash_y", 4, 25), 71};
  TestSpec zx{40, 1500, inject("backlash_z", 9, "backlash_x", 6, -30), 72};
  TestSpec yz{40, 1500, inject("backlash_y", 4, "backlash_z", 9, 40), 73};
  xy.inject.erase("cyclic_x");
  yz.inject.erase("cyclic_x");
  xy.inject["cyclic_x"] = {{"um", 2.5}, {"pitch_mm", 6}};
  zx.plane = "ZX";
  yz.plane = "YZ";
  for (TestSpec* s : {&zx, &yz}) {
    s->arc_start_deg = -20;
    s->arc_length_deg = 220;
  }
  const SeriesResult full = series({xy, zx, yz}, "default,cyclic_x"), missing = series({xy, zx, yz});
  for (const JointEffect& e : missing.effects) {
    const JointEffect* with = find_joint(full, e.fitted.name);
    BOOST_REQUIRE(with);
    for (const auto& [param, u] : e.fitted.params_u) {
      const double u_full = with->fitted.params_u.at(param);
      BOOST_TEST_MESSAGE(e.fitted.name << "." << param << ": u " << u_full << " with cyclic_x in the model, " << u
                                       << " without (x" << u / u_full << ")");
      int moving_x = 0;
      for (int t : e.tests) moving_x += t < 2 ? 1 : 0;  // tests 0 (XY) and 1 (ZX) move X
      if (e.sharing == Sharing::axis_lag) moving_x = 1;  // the lags are shared by all three planes
      if (moving_x == static_cast<int>(e.tests.size()) && e.sharing != Sharing::axis_lag)
        BOOST_TEST(u > 2 * u_full, e.fitted.name << "." << param);
      else if (moving_x > 0)
        BOOST_TEST(u > 1.2 * u_full, e.fitted.name << "." << param);
      else
        BOOST_TEST(std::fabs(u / u_full - 1) < 0.2, e.fitted.name << "." << param);
    }
  }
}
