// Partial arcs and circles without lead-in arcs (issue 15, DESIGN.md
// "Planes, arcs and traces"): what an arc identifies is recovered, what it
// cannot see is named with its reason, and broken arc tests are refused
// with one line and nothing written. On circdiag's simulator, through the
// library and through the real command line.
#define BOOST_TEST_MODULE arcs
#include <sys/wait.h>

#include <boost/test/data/test_case.hpp>
#include <boost/test/unit_test.hpp>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "analysis.h"
#include "analysis_values.h"
#include "cli_run.h"
#include "json_read.h"
#include "sim_machine.h"
#include "simulator.h"
#include "trajectory.h"

using namespace circdiag;
namespace bdata = boost::unit_test::data;
namespace tt = boost::test_tools;

namespace {

const std::string kDir = "arcs_files";

SimOptions arc_options(double radius_mm, double feed_mm_min, double start_deg, double length_deg) {
  SimOptions o;
  o.radius_mm = radius_mm;
  o.feed_mm_min = feed_mm_min;
  o.arc_start_deg = start_deg;
  o.arc_length_deg = length_deg;
  o.seed = 7;
  return o;
}

Outcome run(const std::string& args) { return run_cli(kDir, args); }

JsonValue read_json(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  JsonValue v;
  std::string err;
  BOOST_REQUIRE_MESSAGE(parse_json(ss.str(), v, err), path << ": " << err);
  return v;
}

// The rows of a CSV of circdiag simulate, with `edit` applied to each
// sample row's fields (t, x_cmd, y_cmd, x_fb, y_fb) and the first `keep`
// fraction of the rows kept.
void write_edited(const std::string& from, const std::string& to, double keep,
                  void (*edit)(std::vector<std::string>&)) {
  std::ifstream in(from);
  std::vector<std::string> lines;
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  std::ofstream out(to);
  const std::size_t rows = static_cast<std::size_t>(keep * static_cast<double>(lines.size()));
  for (std::size_t i = 0; i < rows; ++i) {
    if (i == 0 || !edit) {
      out << lines[i] << "\n";
      continue;
    }
    std::vector<std::string> f;
    std::stringstream ls(lines[i]);
    for (std::string field; std::getline(ls, field, ',');) f.push_back(field);
    edit(f);
    for (std::size_t k = 0; k < f.size(); ++k) out << (k ? "," : "") << f[k];
    out << "\n";
  }
}

struct Files {
  Files() {
    std::filesystem::create_directories(kDir);
    const std::string sim = std::string(CIRCDIAG_BINARY) + " simulate --radius 50 --feed 1000 --seed 5 ";
    BOOST_REQUIRE(std::system((sim + "--inject 'backlash_x=8,backlash_y=6,squareness=20' --arc -20:220 -o " + kDir +
                               "/arc220.csv > /dev/null")
                                  .c_str()) == 0);
    BOOST_REQUIRE(std::system((sim + "--inject 'backlash_x=8' -o " + kDir + "/full.csv > /dev/null").c_str()) == 0);
    BOOST_REQUIRE(std::system((sim + "--arc 0:150 -o " + kDir + "/arc150.csv > /dev/null").c_str()) == 0);
    // The Y scale unplugged: its feedback stands still.
    write_edited(kDir + "/arc220.csv", kDir + "/y_stuck.csv", 1.0, [](std::vector<std::string>& f) { f[4] = "0.25"; });
    // The program moves X only: a line.
    write_edited(kDir + "/arc220.csv", kDir + "/y_still.csv", 1.0, [](std::vector<std::string>& f) {
      f[2] = "0";
      f[4] = "0";
    });
    // Stopped in the CW run, 190° into its 216°.
    write_edited(kDir + "/arc220.csv", kDir + "/interrupted.csv", 0.88, nullptr);
  }
};

}  // namespace

BOOST_TEST_GLOBAL_FIXTURE(Files);

// The ballbar's vertical test as an arc in XY: 220° from -20°. Both axes
// reverse inside it, so squareness and both backlashes are recovered.
BOOST_AUTO_TEST_CASE(arc_of_220_deg_recovers_squareness_and_both_backlashes) {
  const Trajectory traj =
      simulated_machine("backlash_x=8,backlash_y=6,squareness=20", arc_options(50, 1000, -20, 220));
  const AnalysisResult r = analysed(traj);
  BOOST_TEST(r.test.arc.partial);
  BOOST_TEST(r.iso.partial);
  // The constant-feed part after the servo settled: a little less than programmed.
  BOOST_TEST(r.test.arc.arc_deg > 205.0);
  BOOST_TEST(r.test.arc.arc_deg < 220.0);
  BOOST_TEST(r.test.arc.start_deg > -20.0);
  BOOST_TEST(r.test.arc.start_deg < -10.0);
  BOOST_TEST(!r.test.arc.note.empty());
  BOOST_TEST(value(r, "squareness") == 20.0, tt::tolerance(0.15));
  BOOST_TEST(value(r, "backlash_x") == 8.0, tt::tolerance(0.15));
  BOOST_TEST(value(r, "backlash_y") == 6.0, tt::tolerance(0.15));
  BOOST_TEST(!listed(r, "backlash_x"));
  BOOST_TEST(!listed(r, "backlash_y"));
  BOOST_TEST(r.fit.residual_rms_um < 1.5 * r.noise_floor_um + 0.05);
  // Both runs cover the same arc.
  BOOST_REQUIRE(r.test.runs.size() == 2u);
  BOOST_TEST(r.test.runs[0].span_deg == r.test.runs[1].span_deg, tt::tolerance(0.01));
}

// An arc from 85° over 190°: after the ramps, Y's reversals at 90° and 270°
// sit at its ends. Y's backlash (and what hangs on Y's reversal) is named
// not identifiable and left out; X's, reversing at 180°, is still found.
BOOST_AUTO_TEST_CASE(arc_ending_on_a_reversal_names_that_effect_not_identifiable) {
  const Trajectory traj = simulated_machine("backlash_x=8,backlash_y=6", arc_options(50, 1000, 85, 190));
  const AnalysisResult r = analysed(traj);
  BOOST_TEST(r.test.arc.partial);
  BOOST_TEST(r.test.arc.arc_deg >= 180.0);
  for (const char* hidden : {"backlash_y", "reversal_spike_y", "lateral_play_x"}) {
    BOOST_TEST(listed(r, hidden), hidden);
    BOOST_TEST(!in_model(r, hidden), hidden);
    for (const Suggestion& s : r.suggestions) BOOST_TEST(s.effect.name != hidden);
  }
  BOOST_TEST(!listed(r, "backlash_x"));
  BOOST_TEST(in_model(r, "backlash_x"));
  // Asked for by name, it is still not fitted.
  const AnalysisResult asked = analysed(traj, "center,radius,backlash_x,backlash_y");
  BOOST_TEST(!in_model(asked, "backlash_y"));
  BOOST_TEST(listed(asked, "backlash_y"));
}

// The example: a 25 mm circle at 2 000 mm/min without lead-in arcs,
// its ramps 2.5° at each end on the circle (refused before: "longest arc
// 355 deg of the needed 357"). Analysed over its constant-feed part.
BOOST_AUTO_TEST_CASE(circle_without_lead_in_is_analysed_over_its_constant_feed_part) {
  SimOptions o = arc_options(25, 2000, 0, 360);
  o.accel_mm_s2 = 500;  // ramps of v²/2a = 1.1 mm = 2.5° on R 25
  const Trajectory traj = simulated_machine("backlash_x=8,squareness=20", o);
  const AnalysisResult r = analysed(traj);
  BOOST_TEST(!r.test.arc.note.empty());
  BOOST_TEST(r.test.arc.partial);
  // 360° less the two 2.5° ramps, less five lags of settling at the start of each run.
  const double settle_deg = 5 * r.test.lag_s * 2000.0 / 60 / 25 * 180 / 3.14159265358979;
  BOOST_TEST(r.test.arc.arc_deg == 355.0 - 2 * settle_deg, tt::tolerance(0.01));
  BOOST_TEST(r.test.feed_mm_min == 2000.0, tt::tolerance(0.01));
  BOOST_TEST(value(r, "backlash_x") == 8.0, tt::tolerance(0.15));
  BOOST_TEST(value(r, "squareness") == 20.0, tt::tolerance(0.15));
}

// Through the command line: the JSON's new keys with their values, the old
// ones kept, and a full circle unchanged (360°, nothing hidden).
BOOST_AUTO_TEST_CASE(json_of_an_arc_and_of_a_full_circle) {
  BOOST_REQUIRE(run("analyze " + kDir + "/arc220.csv --json " + kDir + "/arc220.json").exit_code == 0);
  const JsonValue arc = read_json(kDir + "/arc220.json");
  const JsonValue* test = arc.find("test");
  BOOST_REQUIRE(test);
  BOOST_TEST(test->string_or("plane", "") == "XY");
  const JsonValue* axes = test->find("axes");
  BOOST_REQUIRE(axes);
  BOOST_REQUIRE(axes->items.size() == 2u);
  BOOST_TEST(axes->items[0].text == "x");
  BOOST_TEST(axes->items[1].text == "y");
  BOOST_TEST(test->number_or("start_deg", 1e9) == -17.5, tt::tolerance(0.15));
  BOOST_TEST(test->number_or("arc_deg", 0) == 215.0, tt::tolerance(0.03));
  BOOST_TEST(test->find("partial")->boolean);
  BOOST_TEST(test->number_or("radius_mm", 0) == 50.0, tt::tolerance(1e-6));
  BOOST_TEST(arc.find("iso230_4")->find("partial")->boolean);
  BOOST_TEST(arc.find("iso230_4")->number_or("G_bidirectional_um", 0) > 0);
  // cyclic_y: Y travels from sin(-17.5°) R to R in this arc.
  const JsonValue* hidden = arc.find("model")->find("not_identifiable");
  BOOST_REQUIRE(hidden && hidden->is_array());
  double y_travel_mm = 0;
  for (const JsonValue& n : hidden->items)
    if (n.string_or("effect", "") == "cyclic_y") y_travel_mm = n.number_or("pitch_over_mm", 0);
  BOOST_TEST(y_travel_mm == 50 * (1 + std::sin(17.5 * 3.14159265358979 / 180)), tt::tolerance(0.02));

  BOOST_REQUIRE(run("analyze " + kDir + "/full.csv --json " + kDir + "/full.json").exit_code == 0);
  const JsonValue full = read_json(kDir + "/full.json");
  BOOST_TEST(!full.find("test")->find("partial")->boolean);
  BOOST_TEST(full.find("test")->number_or("arc_deg", 0) == 360.0, tt::tolerance(1e-9));
  BOOST_TEST(full.find("model")->find("not_identifiable")->items.empty());
  BOOST_TEST(!full.find("iso230_4")->find("partial")->boolean);
  BOOST_TEST(full.find("recognition") != nullptr);
  for (const char* key : {"test", "iso230_4", "model", "suggestions", "unexplained", "verdict"})
    BOOST_TEST(full.find(key) != nullptr, key);
}

struct BadArc {
  const char* name;
  const char* args;  // output files in kDir named out.*
};
const BadArc kBad[] = {
    {"arc under 180 deg", "analyze arcs_files/arc150.csv --json arcs_files/out.json --plot arcs_files/out.png"},
    {"measured Y stands still", "analyze arcs_files/y_stuck.csv --json arcs_files/out.json"},
    {"commanded Y does not move", "analyze arcs_files/y_still.csv --json arcs_files/out.json"},
    {"CW run interrupted", "analyze arcs_files/interrupted.csv --json arcs_files/out.json"},
    {"--arc without a length", "simulate --radius 50 --feed 1000 --arc 20 -o arcs_files/out.csv"},
    {"--arc of 0 deg", "simulate --radius 50 --feed 1000 --arc 20:0 -o arcs_files/out.csv"},
    {"--arc over 360 deg", "simulate --radius 50 --feed 1000 --arc 0:400 -o arcs_files/out.csv"},
};

BOOST_DATA_TEST_CASE(bad_arc_gives_exit_2_one_line_and_writes_nothing, bdata::xrange(sizeof kBad / sizeof kBad[0]),
                     i) {
  for (const char* f : {"out.json", "out.png", "out.csv"}) std::filesystem::remove(kDir + "/" + f);
  const Outcome o = run(kBad[i].args);
  BOOST_TEST_MESSAGE(kBad[i].name << ": exit " << o.exit_code << ", " << o.err);
  BOOST_TEST(o.exit_code == 2, kBad[i].name);
  BOOST_TEST(std::count(o.err.begin(), o.err.end(), '\n') == 1, kBad[i].name << ": " << o.err);
  for (const char* f : {"out.json", "out.png", "out.csv"})
    BOOST_TEST(!std::filesystem::exists(kDir + "/" + f), kBad[i].name << " wrote " << f);
}
