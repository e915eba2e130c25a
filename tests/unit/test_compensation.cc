// circdiag compensate: the proposal from a diagnosed machine, its signs
// against the injected errors (the correction is the error's negative), what
// an existing BACKLASH / COMP_FILE adds, the files --write leaves, and bad
// input through the real command line.
#define BOOST_TEST_MODULE compensation
#include <sys/wait.h>

#include <boost/test/unit_test.hpp>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "analysis.h"
#include "compensation.h"
#include "compensation_files.h"
#include "json_read.h"
#include "sim_machine.h"

using namespace circdiag;
namespace fs = std::filesystem;

namespace {

const double kPi = 3.14159265358979323846;
const std::string kDir = "compensation_files";

const char* kIni =
    "[EMC]\nMACHINE = test\n\n[CIRCDIAG]\nX_JOINT = 0\nY_JOINT = 1\nPID_MODEL = position-1/s\n\n"
    "[JOINT_0]\nTYPE = LINEAR\nBACKLASH = 0.000\nMIN_LIMIT = -254\nMAX_LIMIT = 254\nP = 96.15\nFF1 "
    "= 0\n\n"
    "[JOINT_1]\nTYPE = LINEAR\nBACKLASH = 0.003\nMIN_LIMIT = -254\nMAX_LIMIT = 254\nP = "
    "104.17\nFF1 = 0\n";

// A machine from the simulator (R 40 mm), analysed as circle_diag does, as its JSON.
JsonValue diagnose(const std::string& inject, const std::string& effects) {
  JsonValue doc;
  std::string err;
  BOOST_REQUIRE_MESSAGE(parse_json(diagnosed_json(inject, effects, 0, 0, 40), doc, err), err);
  return doc;
}

CompensationPlan plan_for(const JsonValue& doc, const std::string& ini_text,
                          const std::string& ini_path) {
  fs::create_directories(kDir);
  write(ini_path, ini_text);
  IniText ini;
  std::string err;
  BOOST_REQUIRE_MESSAGE(ini.load(ini_path, err), err);
  CompensationPlan plan;
  BOOST_REQUIRE_MESSAGE(plan_compensation(doc, kDir + "/test-0001.json", ini, ini_path, plan, err),
                        err);
  BOOST_TEST_MESSAGE(plan_text(plan));
  return plan;
}

const Proposal* find(const CompensationPlan& p, const std::string& effect) {
  for (const auto& q : p.proposals)
    if (q.effect == effect) return &q;
  return nullptr;
}

int run_cli(const std::string& args, std::string& err) { return ::run_cli(args, kDir, err); }

}  // namespace

BOOST_AUTO_TEST_CASE(backlash_adds_to_the_ini_value) {
  CompensationPlan plan =
      plan_for(diagnose("backlash_x=8,backlash_y=5", "default"), kIni, kDir + "/a.ini");
  const Proposal* bx = find(plan, "backlash_x");
  BOOST_REQUIRE(bx && bx->compensated);
  BOOST_TEST(plan.joints[0].new_backlash_mm() == 0.008, boost::test_tools::tolerance(0.1));
  // JOINT_1 had 3 µm already: the 5 µm still seen come on top of it
  BOOST_TEST(plan.joints[1].new_backlash_mm() == 0.008, boost::test_tools::tolerance(0.1));
  BOOST_TEST(!plan.joints[0].needs_table());
  BOOST_TEST(plan.expected_after_um < plan.circularity_um * 0.5);
  const Proposal* sq = find(plan, "squareness");
  BOOST_REQUIRE(sq);
  BOOST_TEST(!sq->compensated);
  BOOST_TEST(!sq->reason.empty());
}

BOOST_AUTO_TEST_CASE(scale_and_cyclic_trims_are_the_errors_negative) {
  CompensationPlan plan =
      plan_for(diagnose("scale_mismatch=40,cyclic_x=3,cyclic_x.pitch_mm=10", "default,cyclic_x"),
               kIni, kDir + "/b.ini");
  BOOST_REQUIRE(find(plan, "scale_mismatch") && find(plan, "scale_mismatch")->compensated);
  BOOST_REQUIRE(find(plan, "cyclic_x") && find(plan, "cyclic_x")->compensated);
  const JointCompensation& jx = plan.joints[0];
  const JointCompensation& jy = plan.joints[1];
  BOOST_TEST(jx.needs_table());
  std::vector<CompPoint> tx = jx.new_table(), ty = jy.new_table();
  BOOST_TEST(tx.size() <= 256u);
  // The simulator's load error on X: +20 µm/m x + 3 µm sin(2πx/10 + 0.7); on Y -20 µm/m y.
  double worst = 0;
  for (double x = -35; x <= 35; x += 1.3) {
    double error_mm = 20e-6 * x + 3e-3 * std::sin(2 * kPi * x / 10 + 0.7);
    double trim = comp_trim_at(tx, x, true);
    worst = std::max(worst, std::fabs(trim + error_mm));
    BOOST_TEST(comp_trim_at(tx, x, false) == trim, boost::test_tools::tolerance(1e-9));
  }
  BOOST_TEST_MESSAGE("X table against the injected error: worst " << worst * 1e3 << " um");
  BOOST_TEST(worst < 0.6e-3);
  BOOST_TEST(0.5 * (comp_trim_at(ty, 100, true) + comp_trim_at(ty, 100, false)) == 20e-6 * 100,
             boost::test_tools::tolerance(0.1));
  // JOINT_1's 3 µm BACKLASH moves into its table (LinuxCNC ignores BACKLASH with a COMP_FILE)
  BOOST_TEST(comp_trim_at(ty, 0, true) - comp_trim_at(ty, 0, false) == 0.003,
             boost::test_tools::tolerance(0.05));
}

BOOST_AUTO_TEST_CASE(an_effect_only_suggested_is_named_not_compensated) {
  CompensationPlan plan =
      plan_for(diagnose("backlash_x=6,cyclic_y=3", "default"), kIni, kDir + "/e.ini");
  BOOST_TEST(!find(plan, "cyclic_y"));
  bool named = false;
  for (const auto& sg : plan.suggested) named = named || sg.first == "cyclic_y";
  BOOST_TEST(named);
  BOOST_TEST(plan_text(plan).find("cyclic_y") != std::string::npos);
  BOOST_TEST(!plan.joints[1].needs_table());
}

BOOST_AUTO_TEST_CASE(servo_mismatch_raises_the_slower_axis_gain) {
  CompensationPlan plan =
      plan_for(diagnose("servo_mismatch=0.8", "default"), kIni, kDir + "/c.ini");
  const Proposal* s = find(plan, "servo_mismatch");
  BOOST_REQUIRE(s && s->compensated);
  BOOST_TEST(s->value > 0);  // X lags more
  BOOST_REQUIRE(plan.joints[0].new_p_gain.has_value());
  BOOST_TEST(*plan.joints[0].new_p_gain > 96.15);
  BOOST_TEST(!plan.joints[1].new_p_gain.has_value());
  // the new X lag matches Y's: 1/104.17 s
  BOOST_TEST(1.0 / *plan.joints[0].new_p_gain == 1.0 / 104.17, boost::test_tools::tolerance(0.03));
}

BOOST_AUTO_TEST_CASE(an_existing_table_is_kept_and_added_to) {
  fs::create_directories(kDir);
  // type 0: nominal, actual moving up, actual moving down
  write(kDir + "/old.comp", "-300 -300.002 -299.998\n0 -0.002 0.002\n300 299.998 300.002\n");
  std::string ini = kIni;
  ini.replace(ini.find("BACKLASH = 0.000"), 16,
              "BACKLASH = 0.000\nCOMP_FILE = old.comp\nCOMP_FILE_TYPE = 0");
  CompensationPlan plan = plan_for(diagnose("backlash_x=6", "default"), ini, kDir + "/d.ini");
  std::vector<CompPoint> t = plan.joints[0].new_table();
  // the old table's 4 µm of reversal plus the 6 µm seen
  BOOST_TEST(comp_trim_at(t, 10, true) - comp_trim_at(t, 10, false) == 0.010,
             boost::test_tools::tolerance(0.1));
  std::vector<std::string> written;
  std::string err;
  IniText text;
  BOOST_REQUIRE(text.load(kDir + "/d.ini", err));
  BOOST_REQUIRE_MESSAGE(write_compensation(plan, text, kDir + "/d.new.ini", written, err), err);
  BOOST_TEST(read(kDir + "/d.ini") == ini);  // the original is untouched
  IniText out;
  BOOST_REQUIRE(out.load(kDir + "/d.new.ini", err));
  BOOST_TEST(out.get("JOINT_0", "COMP_FILE").value_or("") == "d.new.joint0.comp");
  BOOST_TEST(out.get("JOINT_0", "COMP_FILE_TYPE").value_or("") == "1");
  BOOST_TEST(read(kDir + "/d.new.ini").find("test-0001") != std::string::npos);
  std::vector<CompPoint> back;
  BOOST_REQUIRE(read_comp_file(kDir + "/d.new.joint0.comp", 1, back, err));
  BOOST_TEST(back.size() == t.size());
}

BOOST_AUTO_TEST_CASE(bad_input_is_one_line_and_exit_2) {
  fs::create_directories(kDir);
  write(kDir + "/good.ini", kIni);
  write(kDir + "/broken.json", "{\"test\": {\"radius_mm\": 40,");
  write(kDir + "/other.json", "{\"hello\": 1}");
  write(kDir + "/noy.ini", "[JOINT_0]\nBACKLASH = 0\n");
  SimOptions o;
  o.radius_mm = 30;
  o.feed_mm_min = 2000;
  Trajectory traj = simulated_machine("backlash_x=4", o);
  AnalysisResult r;
  std::string err;
  BOOST_REQUIRE(analyze(traj, AnalysisOptions{}, r, err));
  write(kDir + "/good.json", to_json(r));
  const std::vector<std::string> cases = {
      kDir + "/missing.json --ini " + kDir + "/good.ini",
      kDir + "/broken.json --ini " + kDir + "/good.ini",
      kDir + "/other.json --ini " + kDir + "/good.ini",
      kDir + "/good.json --ini " + kDir + "/missing.ini",
      kDir + "/good.json --ini " + kDir + "/broken.json",
      kDir + "/good.json --ini " + kDir + "/noy.ini",
      kDir + "/good.json",
      kDir + "/good.json --ini " + kDir + "/good.ini --write --out " + kDir + "/good.ini",
  };
  for (const auto& c : cases) {
    int code = run_cli("compensate " + c, err);
    BOOST_TEST_MESSAGE("compensate " << c << " -> " << code << ": " << err);
    BOOST_TEST(code == 2);
    BOOST_TEST(std::count(err.begin(), err.end(), '\n') == 1);
  }
  BOOST_TEST(read(kDir + "/good.ini") == kIni);
  BOOST_TEST(
      run_cli("compensate " + kDir + "/good.json --ini " + kDir + "/good.ini --write", err) == 0);
  BOOST_TEST(fs::exists(kDir + "/good.good.ini"));
  BOOST_TEST(read(kDir + "/good.ini") == kIni);
}
