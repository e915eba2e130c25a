// Tests in the ZX (G18) and YZ (G19) planes (issue 15, DESIGN.md "Planes,
// arcs and traces"): effects injected on a plane's axes are recovered,
// angles and CCW are taken in the plane's (first, second) axes so G18's
// handedness flips no sign, an arc names what it cannot see, and broken
// plane captures are refused with one line and nothing written. On
// circdiag's simulator (fixed seeds), through the library and the real
// command line.
#define BOOST_TEST_MODULE planes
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
#include "compensation.h"
#include "json_read.h"
#include "simulator.h"
#include "trajectory.h"

using namespace circdiag;
namespace bdata = boost::unit_test::data;
namespace tt = boost::test_tools;

namespace {

const std::string kDir = "planes_files";

Trajectory simulated(const std::string& plane, const std::string& inject, std::uint32_t seed, double arc_start_deg = 0,
                     double arc_length_deg = 0) {
  SimOptions o;
  o.plane = plane;
  o.seed = seed;
  o.arc_start_deg = arc_start_deg;
  o.arc_length_deg = arc_length_deg;
  EffectValues values;
  std::string err;
  BOOST_REQUIRE_MESSAGE(parse_effect_values(inject, values, err), err);
  Trajectory traj;
  BOOST_REQUIRE_MESSAGE(simulate(o, values, traj, err), err);
  return traj;
}

Outcome run(const std::string& args) { return run_cli(kDir, args); }

std::string text_of(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

}  // namespace

// ZX: Z's own effects and the plane effects between Z and X, in one test.
BOOST_AUTO_TEST_CASE(zx_recovers_the_effects_of_its_axes) {
  const Trajectory traj = simulated("ZX", "backlash_z=10,backlash_x=6,servo_mismatch=0.8,squareness=20,cyclic_z=3", 11);
  BOOST_TEST(traj.plane == "ZX");
  const AnalysisResult r = analysed(traj, "default,cyclic_z");
  BOOST_TEST(r.test.plane == "ZX");
  BOOST_TEST(r.test.axes[0] == 'z');
  BOOST_TEST(r.test.axes[1] == 'x');
  BOOST_TEST(!r.test.arc.partial);
  BOOST_TEST(value(r, "backlash_z") == 10.0, tt::tolerance(0.15));
  BOOST_TEST(value(r, "backlash_x") == 6.0, tt::tolerance(0.15));
  BOOST_TEST(value(r, "servo_mismatch") == 0.8, tt::tolerance(0.15));  // Z's lag minus X's
  BOOST_TEST(value(r, "squareness") == 20.0, tt::tolerance(0.15));
  BOOST_TEST(value(r, "cyclic_z") == 3.0, tt::tolerance(0.15));
  // Y is not in a ZX test: none of its effects is fitted or suggested.
  for (const FittedEffect& e : r.fit.effects) BOOST_TEST(e.name.back() != 'y', e.name);
  for (const Suggestion& s : r.suggestions) BOOST_TEST(s.effect.name.back() != 'y', s.effect.name);
  // The paper's recognition by axis role: its classes named for ZX
  // (tests/unit/test_recognition_planes.cc checks what they answer).
  BOOST_TEST(r.recognition.present);
  BOOST_TEST(r.recognition_skipped.empty());
  JsonValue j;
  std::string err;
  BOOST_REQUIRE_MESSAGE(parse_json(to_json(r), j, err), err);
  BOOST_TEST(j.find("recognition_skipped") == nullptr);
  const JsonValue* rec = j.find("recognition");
  BOOST_REQUIRE(rec);
  for (const char* k : {"backlash", "reversal_spike", "cyclic_z", "cyclic_x", "scale_mismatch"})
    BOOST_TEST(rec->find("rbf")->find(k) != nullptr, k);
  BOOST_TEST(rec->find("rbf")->find("cyclic_y") == nullptr);
}

// Z's reversal spike (a friction spike as Z reverses, at 0° and 180° in
// ZX), beside X's backlash. (Beside a backlash of Z itself the spike and
// the deadband's take-up share the rows after Z's reversal, in any plane:
// the fit then tells them apart only to ~50 %.)
BOOST_AUTO_TEST_CASE(zx_recovers_the_reversal_spike_of_z) {
  const AnalysisResult r =
      analysed(simulated("ZX", "backlash_x=6,reversal_spike_z=12,reversal_spike_z.ms=25", 18), "default,reversal_spike_z");
  BOOST_TEST(value(r, "reversal_spike_z") == 12.0, tt::tolerance(0.15));
  BOOST_TEST(value(r, "backlash_x") == 6.0, tt::tolerance(0.15));
}

// YZ: squareness of Y to Z (negative here) and Z's screw error.
BOOST_AUTO_TEST_CASE(yz_recovers_the_effects_of_its_axes) {
  const Trajectory traj = simulated("YZ", "squareness=-15,backlash_y=5,backlash_z=9,cyclic_z=3,servo_mismatch=-0.6", 12);
  const AnalysisResult r = analysed(traj, "default,cyclic_z");
  BOOST_TEST(r.test.plane == "YZ");
  BOOST_TEST(value(r, "squareness") == -15.0, tt::tolerance(0.15));
  BOOST_TEST(value(r, "backlash_y") == 5.0, tt::tolerance(0.15));
  BOOST_TEST(value(r, "backlash_z") == 9.0, tt::tolerance(0.15));
  BOOST_TEST(value(r, "cyclic_z") == 3.0, tt::tolerance(0.15));
  BOOST_TEST(value(r, "servo_mismatch") == -0.6, tt::tolerance(0.15));  // Y's lag minus Z's
  for (const FittedEffect& e : r.fit.effects) BOOST_TEST(e.name.back() != 'x', e.name);
}

// G18 seen from +Y: G3 turns from +Z towards +X. A capture of all three
// axes in machine order (x, y, z) with `# plane: ZX`, whose first run is
// the G3 one, is read with Z first: its first run is CCW, and a Z axis that
// leans along X (Z's load off by +20 µrad times X's position) and a Z
// that lags X by 0.8 ms give the signs DESIGN.md defines (squareness
// first += angle * second; servo_mismatch first's lag minus second's).
BOOST_AUTO_TEST_CASE(g18_handedness_flips_no_sign) {
  SimOptions o;
  o.plane = "ZX";
  o.seed = 13;
  // The machine's physics in machine axes: slot 0 is Z, slot 1 is X.
  o.extra = [](double, double, double x_mm, double& dz_um, double&) { dz_um += 20e-6 * x_mm * 1e3; };
  EffectValues values;
  std::string err;
  BOOST_REQUIRE(parse_effect_values("servo_mismatch=0.8", values, err));
  Trajectory zx;
  BOOST_REQUIRE_MESSAGE(simulate(o, values, zx, err), err);
  std::ostringstream csv;
  csv << "# plane: ZX\nt,x_cmd,y_cmd,z_cmd,x_fb,y_fb,z_fb\n";
  csv.precision(9);
  for (std::size_t k = 0; k < zx.size(); ++k)
    csv << zx.t_s[k] << "," << zx.y_cmd_mm[k] << ",12.5," << zx.x_cmd_mm[k] << "," << zx.y_fb_mm[k] << ",12.5,"
        << zx.x_fb_mm[k] << "\n";
  Trajectory traj;
  BOOST_REQUIRE_MESSAGE(parse_trajectory(csv.str(), traj, err), err);
  const AnalysisResult r = analysed(traj);
  BOOST_REQUIRE(r.test.runs.size() == 2u);
  const Run& first = r.test.runs[0];
  BOOST_TEST((first.direction == Direction::ccw));
  // The G3 run: from +Z towards +X, so X grows where Z is at its top.
  const std::size_t k = first.begin;
  BOOST_TEST(traj.y_cmd_mm[k + 10] > traj.y_cmd_mm[k]);  // X (second) grows
  BOOST_TEST(std::cos(r.test.theta_rad[0]) > 0.9);       // starting near +Z
  BOOST_TEST(value(r, "squareness") == 20.0, tt::tolerance(0.15));
  BOOST_TEST(value(r, "servo_mismatch") == 0.8, tt::tolerance(0.15));
}

// The ballbar's vertical test: a 220° ZX arc from -20°. Z reverses at 0°
// and 180°, X at 90°: both backlashes and the squareness are there; X's
// travel is not whole (from -0.34 R to R), so its bow is not identifiable.
BOOST_AUTO_TEST_CASE(zx_arc_of_220_deg_recovers_squareness_and_both_backlashes) {
  const AnalysisResult r = analysed(simulated("ZX", "backlash_z=8,backlash_x=6,squareness=20", 14, -20, 220));
  BOOST_TEST(r.test.arc.partial);
  BOOST_TEST(r.iso.partial);
  BOOST_TEST(r.test.arc.arc_deg > 200.0);
  BOOST_TEST(value(r, "backlash_z") == 8.0, tt::tolerance(0.15));
  BOOST_TEST(value(r, "backlash_x") == 6.0, tt::tolerance(0.15));
  BOOST_TEST(value(r, "squareness") == 20.0, tt::tolerance(0.15));
  BOOST_TEST(!listed(r, "backlash_z"));
  BOOST_TEST(!listed(r, "backlash_x"));
  BOOST_TEST(listed(r, "straightness_x"));
  BOOST_TEST(!listed(r, "straightness_z"));  // Z covers -R to +R in the arc
  BOOST_TEST(!listed(r, "backlash_y"));      // not of this plane at all
}

// An arc from 85° over 190°: both of X's reversals (90°, 270°) at its ends.
BOOST_AUTO_TEST_CASE(zx_arc_ending_on_a_reversal_names_that_effect_not_identifiable) {
  const AnalysisResult r =
      analysed(simulated("ZX", "backlash_z=8,backlash_x=6", 15, 85, 190), "default,straightness_x,straightness_z");
  for (const std::string name : {"backlash_x", "reversal_spike_x", "lateral_play_z"}) {
    BOOST_TEST(listed(r, name), name);
    BOOST_TEST(!in_model(r, name), name);
  }
  BOOST_TEST(!listed(r, "backlash_z"));
  BOOST_TEST(value(r, "backlash_z") > 0.0);
  // Z covers only part of its travel (from cos 85° down to -R): its bow is
  // not identifiable even when named; X's travel is whole.
  BOOST_TEST(listed(r, "straightness_z"));
  BOOST_TEST(!in_model(r, "straightness_z"));
  BOOST_TEST(!listed(r, "straightness_x"));
  BOOST_TEST(in_model(r, "straightness_x"));
}

// Broken plane captures: exit 2, one line, nothing written.
struct BadCase {
  const char* name;
  const char* header;  // the column line
  int drop;            // -1: none; else a column whose value is held (one axis not moving)
  const char* args;    // extra command-line arguments
  const char* expect;  // in the message
};
const BadCase kBad[] = {
    {"axis_named_twice", "t,z_cmd,x_cmd,z_fb,z_fb", -1, "", "twice"},
    {"unknown_axis", "t,z_cmd,w_cmd,z_fb,w_fb", -1, "", "unknown axis"},
    {"x_not_moving", "t,z_cmd,x_cmd,z_fb,x_fb", 2, "", "x_cmd"},
    {"effect_of_another_plane", "t,z_cmd,x_cmd,z_fb,x_fb", -1, "--effects default,backlash_y", "backlash_y"},
};

BOOST_DATA_TEST_CASE(bad_plane_input_exit_2_one_line_nothing_written, bdata::xrange(sizeof kBad / sizeof kBad[0]),
                     i) {
  const BadCase& c = kBad[i];
  std::filesystem::create_directories(kDir);
  const std::string csv = kDir + "/" + c.name + ".csv", json = kDir + "/" + c.name + ".json",
                    png = kDir + "/" + c.name + ".png";
  std::filesystem::remove(json);
  std::filesystem::remove(png);
  {
    const Trajectory t = simulated("ZX", "backlash_z=5", 16);
    std::ofstream out(csv);
    out << c.header << "\n";
    out.precision(9);
    const double held = t.x_cmd_mm.empty() ? 0 : t.y_cmd_mm[0];
    for (std::size_t k = 0; k < t.size(); ++k) {
      double f[5] = {t.t_s[k], t.x_cmd_mm[k], t.y_cmd_mm[k], t.x_fb_mm[k], t.y_fb_mm[k]};
      if (c.drop >= 0) f[c.drop] = f[c.drop + 2] = held;
      out << f[0] << "," << f[1] << "," << f[2] << "," << f[3] << "," << f[4] << "\n";
    }
  }
  const std::string before = text_of(csv);
  const Outcome o = run("analyze " + csv + " " + c.args + " --json " + json + " --plot " + png);
  BOOST_TEST(o.exit_code == 2, c.name << ": " << o.err);
  BOOST_TEST(o.err.find(c.expect) != std::string::npos, c.name << ": " << o.err);
  BOOST_TEST(std::count(o.err.begin(), o.err.end(), '\n') == 1, o.err);
  BOOST_TEST(!std::filesystem::exists(json));
  BOOST_TEST(!std::filesystem::exists(png));
  BOOST_TEST(text_of(csv) == before);  // the input is left as it was
}

// circdiag simulate --plane: the CSV names the plane's columns, analyze reads them back.
BOOST_AUTO_TEST_CASE(simulate_plane_on_the_command_line) {
  std::filesystem::create_directories(kDir);
  const std::string csv = kDir + "/yz.csv", json = kDir + "/yz.json";
  const Outcome s = run("simulate --plane YZ --arc -20:220 --inject backlash_z=7 --seed 17 -o " + csv);
  BOOST_REQUIRE_MESSAGE(s.exit_code == 0, s.err);
  std::ifstream in(csv);
  // `# key: value` lines may come first (DESIGN.md); the first other line names the columns
  std::string header, plane_line;
  while (std::getline(in, header) && header.rfind("#", 0) == 0)
    if (header.rfind("# plane:", 0) == 0) plane_line = header;
  BOOST_TEST(header == "t,y_cmd,z_cmd,y_fb,z_fb");
  BOOST_TEST((plane_line.empty() || plane_line.find("YZ") != std::string::npos), plane_line);
  const Outcome a = run("analyze " + csv + " --json " + json);
  BOOST_REQUIRE_MESSAGE(a.exit_code == 0, a.err);
  JsonValue j;
  std::string err;
  BOOST_REQUIRE_MESSAGE(parse_json(text_of(json), j, err), err);
  const JsonValue* test = j.find("test");
  BOOST_REQUIRE(test);
  BOOST_TEST(test->string_or("plane", "") == "YZ");
  const JsonValue* axes = test->find("axes");
  BOOST_REQUIRE((axes && axes->items.size() == 2u));
  BOOST_TEST(axes->items[0].text == "y");
  BOOST_TEST(axes->items[1].text == "z");
  BOOST_TEST(test->find("partial")->boolean);
  BOOST_TEST(j.find("recognition") == nullptr);  // a partial arc has none (in any plane)
  Trajectory traj;
  BOOST_REQUIRE_MESSAGE(load_trajectory(csv, traj, err), err);
  BOOST_TEST(value(analysed(traj), "backlash_z") == 7.0, tt::tolerance(0.15));
  const Outcome bad = run("simulate --plane ZX --inject backlash_y=3 -o " + kDir + "/never.csv");
  BOOST_TEST(bad.exit_code == 2);
  BOOST_TEST(!std::filesystem::exists(kDir + "/never.csv"));
}

// circdiag compensate on a ZX test: Z's joint from the coordinates (no
// [CIRCDIAG] Z_JOINT), Z's BACKLASH and COMP_FILE, X's BACKLASH; the
// squareness between Z and X is advice. A lathe's INI (coordinates XZ) has
// Z on joint 1.
BOOST_AUTO_TEST_CASE(zx_compensation_uses_the_z_joint) {
  std::filesystem::create_directories(kDir);
  const AnalysisResult r =
      analysed(simulated("ZX", "backlash_z=10,backlash_x=6,squareness=20,cyclic_z=3", 19), "default,cyclic_z");
  JsonValue doc;
  std::string err;
  BOOST_REQUIRE_MESSAGE(parse_json(to_json(r), doc, err), err);
  auto joint = [](int n, double backlash_mm) {
    return "[JOINT_" + std::to_string(n) + "]\nTYPE = LINEAR\nBACKLASH = " + std::to_string(backlash_mm) +
           "\nMIN_LIMIT = -254\nMAX_LIMIT = 254\nP = 100\nFF1 = 0\n\n";
  };
  auto plan_of = [&](const std::string& ini_text, const std::string& name, CompensationPlan& plan) {
    const std::string path = kDir + "/" + name;
    std::ofstream(path) << ini_text;
    IniText ini;
    BOOST_REQUIRE_MESSAGE(ini.load(path, err), err);
    return plan_compensation(doc, kDir + "/zx.json", ini, path, plan, err);
  };
  const std::string mill = "[KINS]\nKINEMATICS = trivkins coordinates=XYZ\nJOINTS = 3\n\n[CIRCDIAG]\nX_JOINT = 0\n\n" +
                           joint(0, 0) + joint(1, 0) + joint(2, 0.002);
  CompensationPlan plan;
  BOOST_REQUIRE_MESSAGE(plan_of(mill, "mill.ini", plan), err);
  BOOST_TEST(plan.plane == "ZX");
  BOOST_REQUIRE(plan.joints.size() >= 2u);
  BOOST_TEST(plan.joints[0].joint == 2);  // Z, from the coordinates
  BOOST_TEST(plan.joints[0].axis == 'z');
  BOOST_TEST(plan.joints[1].joint == 0);  // X
  // Z had 2 µm; the 10 µm still seen come on top (in its table: Z needs one for cyclic_z).
  BOOST_TEST(plan.joints[0].new_backlash_mm() == 0.012, tt::tolerance(0.1));
  BOOST_TEST(plan.joints[0].needs_table());
  BOOST_TEST(plan.joints[0].cyclic_um == 3.0, tt::tolerance(0.15));
  BOOST_TEST(plan.joints[1].new_backlash_mm() == 0.006, tt::tolerance(0.15));
  BOOST_TEST(!plan.joints[1].needs_table());
  for (const Proposal& p : plan.proposals)
    if (p.effect == "squareness") {
      BOOST_TEST(!p.compensated);
      BOOST_TEST(!p.reason.empty());
    }
  // A lathe: X and Z only, Z on joint 1.
  const std::string lathe = "[KINS]\nKINEMATICS = trivkins coordinates=XZ\nJOINTS = 2\n\n[CIRCDIAG]\n\n" +
                            joint(0, 0) + joint(1, 0);
  BOOST_REQUIRE_MESSAGE(plan_of(lathe, "lathe.ini", plan), err);
  BOOST_TEST(plan.joints[0].joint == 1);
  BOOST_TEST(plan.joints[1].joint == 0);
  // Z_JOINT naming a Y joint is refused with one line.
  const std::string wrong = "[KINS]\nKINEMATICS = trivkins coordinates=XYZ\nJOINTS = 3\n\n[CIRCDIAG]\nZ_JOINT = 1\n\n" +
                            joint(0, 0) + joint(1, 0) + joint(2, 0);
  BOOST_TEST(!plan_of(wrong, "wrong.ini", plan));
  BOOST_TEST(err.find("Z_JOINT") != std::string::npos, err);
  BOOST_TEST(err.find('\n') == std::string::npos);
}
