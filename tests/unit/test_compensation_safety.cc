// circdiag compensate must not write anything a machine should not run
// (issues 20 and 21): every value read is checked (result JSON, INI,
// COMP_FILE), every value written is finite and within the stated bounds
// (algo/compensation_limits.h), gains change within [0.5, 2] x and only
// with a stated loop model, inch INIs get inches, a gantry's two joints the
// same correction, outputs never replace inputs, and the written INI reads
// back in LinuxCNC's own parser. Values are compared with tolerances.
#define BOOST_TEST_MODULE compensation_safety
#include <sys/stat.h>
#include <sys/wait.h>

#include <boost/test/unit_test.hpp>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>

#include "analysis.h"
#include "compensation.h"
#include "compensation_files.h"
#include "json_read.h"
#include "sim_machine.h"

using namespace circdiag;
namespace fs = std::filesystem;
namespace lim = circdiag::comp_limits;
namespace tt = boost::test_tools;

namespace {

const std::string kDir = "compensation_safety_files";

const char* kIni =
    "[EMC]\nMACHINE = test\n\n[TRAJ]\nCOORDINATES = X Y Z\nLINEAR_UNITS = mm\n\n[KINS]\nKINEMATICS "
    "= trivkins\n\n"
    "[CIRCDIAG]\nX_JOINT = 0\nY_JOINT = 1\nPID_MODEL = position-1/s\n\n"
    "[JOINT_0]\nTYPE = LINEAR\nBACKLASH = 0.000\nMIN_LIMIT = -254\nMAX_LIMIT = 254\nP = 96.15\nFF1 "
    "= 0\n\n"
    "[JOINT_1]\nTYPE = LINEAR\nBACKLASH = 0.000\nMIN_LIMIT = -254\nMAX_LIMIT = 254\nP = "
    "104.17\nFF1 = 0\n\n"
    "[JOINT_2]\nTYPE = LINEAR\nMIN_LIMIT = -50\nMAX_LIMIT = 100\n";

std::string replaced(std::string s, const std::string& from, const std::string& to) {
  std::size_t at = s.find(from);
  BOOST_REQUIRE_MESSAGE(at != std::string::npos, "'" << from << "' not in the text");
  return s.replace(at, from.size(), to);
}

const std::string& backlash_json() {
  static const std::string j = diagnosed_json("backlash_x=8,backlash_y=5", "default");
  return j;
}

// The result's value of `effect.param` replaced by `text` (any JSON).
std::string with_param(const std::string& json, const std::string& effect, const std::string& param,
                       const std::string& text) {
  std::regex re("(\"name\": \"" + effect + "\", \"params\": \\{[^}]*\"" + param + "\": )([^,}]+)");
  std::smatch m;
  BOOST_REQUIRE_MESSAGE(std::regex_search(json, m, re),
                        effect << "." << param << " not found in the result");
  const std::size_t at = static_cast<std::size_t>(m.position(2));
  return json.substr(0, at) + text + json.substr(at + static_cast<std::size_t>(m.length(2)));
}

bool plan(const std::string& json, const std::string& ini_text, const std::string& ini_name,
          CompensationPlan& p, std::string& err) {
  fs::create_directories(kDir);
  JsonValue doc;
  if (!parse_json(json, doc, err)) return false;
  const std::string ini_path = kDir + "/" + ini_name;
  write(ini_path, ini_text);
  IniText ini;
  if (!ini.load(ini_path, err)) return false;
  return plan_compensation(doc, kDir + "/test-0001.json", ini, ini_path, p, err);
}

// plan + build_compensation: what `compensate` without --write checks.
bool refused(const std::string& json, const std::string& ini_text, std::string& err) {
  CompensationPlan p;
  if (!plan(json, ini_text, "r.ini", p, err)) return true;
  IniText ini;
  ini.set_text(ini_text);
  CompensationOutput out;
  return !build_compensation(p, ini, kDir + "/r.new.ini", out, err);
}

void expect_refused(const std::string& json, const std::string& ini_text,
                    const std::string& must_name) {
  std::string err;
  BOOST_TEST(refused(json, ini_text, err));
  BOOST_TEST_MESSAGE("refused: " << err);
  BOOST_TEST(!err.empty());
  BOOST_TEST(err.find('\n') == std::string::npos);
  BOOST_TEST(err.find(must_name) != std::string::npos,
             "the message names '" << must_name << "': " << err);
}

const JointCompensation* joint(const CompensationPlan& p, int n) {
  for (const auto& j : p.joints)
    if (j.joint == n) return &j;
  return nullptr;
}

const Proposal* proposal(const CompensationPlan& p, const std::string& effect) {
  for (const auto& q : p.proposals)
    if (q.effect == effect) return &q;
  return nullptr;
}

double number_in(const std::string& ini_text, const std::string& section, const std::string& key) {
  IniText t;
  t.set_text(ini_text);
  auto v = t.get_number(section, key);
  BOOST_REQUIRE_MESSAGE(v.has_value(),
                        "[" << section << "] " << key << " is a number in the new INI");
  return *v;
}

int run_cli(const std::string& args, std::string& err) { return ::run_cli(args, kDir, err); }

std::vector<std::string> listing(const std::string& dir) {
  std::vector<std::string> names;
  for (const auto& e : fs::directory_iterator(dir)) names.push_back(e.path().filename().string());
  std::sort(names.begin(), names.end());
  return names;
}

}  // namespace

// ---------------------------------------------------------------- values read: result JSON

BOOST_AUTO_TEST_CASE(result_values_not_finite_or_not_numbers_are_refused) {
  const std::string& j = backlash_json();
  expect_refused(with_param(j, "backlash_x", "um", "1e999"), kIni, "backlash_x");  // inf
  expect_refused(with_param(j, "backlash_x", "um", "-1e999"), kIni, "params.um");
  expect_refused(with_param(j, "backlash_x", "um", "-nan"), kIni, "not valid JSON");  // not a JSON number (json_read)
  expect_refused(with_param(j, "backlash_x", "um", "\"eight\""), kIni, "\"eight\"");
  expect_refused(with_param(j, "backlash_x", "um", "null"), kIni, "null");
  expect_refused(with_param(j, "backlash_x", "um", "1e308"), kIni, "backlash_x");
  expect_refused(with_param(j, "backlash_x", "um", "600"), kIni,
                 "500");  // above the read bound (µm)
  expect_refused(with_param(j, "squareness", "urad", "1e999"), kIni,
                 "squareness");  // every effect, not only compensated ones
  // empty params, params not an object
  std::string empty = std::regex_replace(
      j, std::regex("(\"name\": \"backlash_x\", \"params\": )\\{[^}]*\\}"), "$1{}");
  BOOST_REQUIRE(empty != j);
  expect_refused(empty, kIni, "backlash_x");
  expect_refused(std::regex_replace(
                     j, std::regex("(\"name\": \"backlash_x\", \"params\": )\\{[^}]*\\}"), "$1[1]"),
                 kIni, "params");
  // test block
  expect_refused(
      std::regex_replace(j, std::regex("\"radius_mm\": [0-9.e+-]+"), "\"radius_mm\": \"30\""), kIni,
      "radius_mm");
  expect_refused(
      std::regex_replace(j, std::regex("\"radius_mm\": [0-9.e+-]+"), "\"radius_mm\": 1e999"), kIni,
      "radius_mm");
  expect_refused(
      std::regex_replace(j, std::regex("\"feed_mm_min\": [0-9.e+-]+"), "\"feed_mm_min\": -5"), kIni,
      "feed_mm_min");
  expect_refused(std::regex_replace(j, std::regex("\"G_bidirectional_um\": [0-9.e+-]+"),
                                    "\"G_bidirectional_um\": true"),
                 kIni, "G_bidirectional_um");
  expect_refused(
      std::regex_replace(j, std::regex("\"explains_um\": [0-9.e+-]+"), "\"explains_um\": \"x\""),
      kIni, "explains_um");
  // an effect twice: the second would silently win
  std::string twice =
      std::regex_replace(j, std::regex("\"name\": \"backlash_y\""), "\"name\": \"backlash_x\"");
  expect_refused(twice, kIni, "twice");
}

// ---------------------------------------------------------------- values read: INI

BOOST_AUTO_TEST_CASE(ini_values_that_do_not_read_are_refused) {
  const std::string& j = backlash_json();
  const std::string b0 = "BACKLASH = 0.000\nMIN_LIMIT = -254";
  expect_refused(j, replaced(kIni, b0, "BACKLASH = garbage\nMIN_LIMIT = -254"), "garbage");
  expect_refused(j, replaced(kIni, b0, "BACKLASH =\nMIN_LIMIT = -254"), "BACKLASH");
  expect_refused(j, replaced(kIni, b0, "BACKLASH = nan\nMIN_LIMIT = -254"), "nan");
  expect_refused(j, replaced(kIni, b0, "BACKLASH = inf\nMIN_LIMIT = -254"), "inf");
  expect_refused(j, replaced(kIni, b0, "BACKLASH = 0.005 # set in 2019\nMIN_LIMIT = -254"),
                 "inline");
  expect_refused(j, replaced(kIni, b0, "BACKLASH = -0.01\nMIN_LIMIT = -254"), "BACKLASH");
  expect_refused(j, replaced(kIni, b0, "BACKLASH = 0x10\nMIN_LIMIT = -254"), "0x10");
  expect_refused(j, replaced(kIni, b0, "BACKLASH = 0.6\nMIN_LIMIT = -254"),
                 "0.5 mm");  // above the bound already
  expect_refused(j, replaced(kIni, "MIN_LIMIT = -254", "MIN_LIMIT = 1e999"), "MIN_LIMIT");
  expect_refused(j, replaced(kIni, "P = 96.15", "P = fast"), "[JOINT_0] P");
  expect_refused(j, replaced(kIni, "FF1 = 0\n\n[JOINT_1]", "FF1 = nan\n\n[JOINT_1]"), "FF1");
  expect_refused(j, replaced(kIni, "X_JOINT = 0", "X_JOINT = 0.5"), "X_JOINT");
  expect_refused(j, replaced(kIni, "X_JOINT = 0", "X_JOINT = zero"), "X_JOINT");
  expect_refused(j, replaced(kIni, "X_JOINT = 0", "X_JOINT = 1"), "same joint");
  expect_refused(j, replaced(kIni, "LINEAR_UNITS = mm", "LINEAR_UNITS = furlong"), "LINEAR_UNITS");
  expect_refused(j, replaced(kIni, "PID_MODEL = position-1/s", "PID_MODEL = volts"), "PID_MODEL");
  expect_refused(j, replaced(kIni, "[JOINT_0]\nTYPE = LINEAR", "[JOINT_0]\nTYPE = ANGULAR"),
                 "ANGULAR");
  // LinuxCNC reads only the first of two [JOINT_0]: refused, not guessed
  expect_refused(j, std::string(kIni) + "\n[JOINT_0]\nBACKLASH = 0.01\n", "appears 2 times");
  // kinematics and [TRAJ] disagree about the joints
  expect_refused(j, replaced(kIni, "COORDINATES = X Y Z", "COORDINATES = X Y Y Z"), "disagree");
  // the INI's travel does not hold the test circle (an inch INI read as mm would look like this)
  expect_refused(j,
                 replaced(kIni, "MIN_LIMIT = -254\nMAX_LIMIT = 254\nP = 96.15",
                          "MIN_LIMIT = -10\nMAX_LIMIT = 10\nP = 96.15"),
                 "travel");
}

BOOST_AUTO_TEST_CASE(comp_files_that_do_not_read_are_refused) {
  fs::create_directories(kDir + "/a_folder.comp");
  const std::string& j = backlash_json();
  auto with_comp = [&](const std::string& name, int type) {
    return replaced(kIni, "BACKLASH = 0.000\nMIN_LIMIT = -254",
                    "BACKLASH = 0.000\nCOMP_FILE = " + name +
                        "\nCOMP_FILE_TYPE = " + std::to_string(type) + "\nMIN_LIMIT = -254");
  };
  write(kDir + "/nan.comp", "-100 0 0\n10 nan 0\n100 0 0\n");
  write(kDir + "/inf.comp", "-100 0 0\n10 inf 0\n100 0 0\n");
  write(kDir + "/down.comp", "100 0 0\n-100 0 0\n");
  write(kDir + "/empty.comp", "# nothing\n");
  write(kDir + "/huge.comp", "-100 0 0\n100 5 -5\n");
  std::string many;
  for (int i = 0; i < 300; ++i) many += std::to_string(i) + " 0 0\n";
  write(kDir + "/many.comp", many);
  expect_refused(j, with_comp("nan.comp", 1), "nan");
  expect_refused(j, with_comp("inf.comp", 1), "inf");
  expect_refused(j, with_comp("down.comp", 1), "ascend");
  expect_refused(j, with_comp("empty.comp", 1), "no table");
  expect_refused(j, with_comp("huge.comp", 1), "trim");
  expect_refused(j, with_comp("many.comp", 1), "256");
  expect_refused(j, with_comp("a_folder.comp", 1), "folder");
  expect_refused(j, with_comp("missing.comp", 1), "missing.comp");
  write(kDir + "/ok.comp", "-300 0 0\n300 0 0\n");
  expect_refused(j, with_comp("ok.comp", 2), "COMP_FILE_TYPE");
}

// ---------------------------------------------------------------- values written

BOOST_AUTO_TEST_CASE(written_backlash_is_bounded) {
  // 0.3 mm in the INI plus 0.3 mm still seen: 0.6 mm would be written -> refused
  std::string j = with_param(backlash_json(), "backlash_x", "um", "300");
  std::string ini =
      replaced(kIni, "BACKLASH = 0.000\nMIN_LIMIT = -254", "BACKLASH = 0.3\nMIN_LIMIT = -254");
  expect_refused(j, ini, "BACKLASH");
  // 0.1 + 0.3 mm is inside the bound: written, and equal to the sum
  ini = replaced(kIni, "BACKLASH = 0.000\nMIN_LIMIT = -254", "BACKLASH = 0.1\nMIN_LIMIT = -254");
  CompensationPlan p;
  std::string err;
  BOOST_REQUIRE_MESSAGE(plan(j, ini, "w.ini", p, err), err);
  IniText t;
  t.set_text(ini);
  CompensationOutput out;
  BOOST_REQUIRE_MESSAGE(build_compensation(p, t, kDir + "/w.new.ini", out, err), err);
  BOOST_TEST(number_in(out.ini_text, "JOINT_0", "BACKLASH") == 0.4, tt::tolerance(1e-6));
}

BOOST_AUTO_TEST_CASE(a_table_stays_within_the_travel_the_row_limit_and_the_measured_error) {
  CompensationPlan p;
  std::string err;
  // an old table beyond the travel (rows at +-300 for a +-254 joint) and a cyclic error
  write(kDir + "/wide.comp", "-300 -300.002 -299.998\n0 -0.002 0.002\n300 299.998 300.002\n");
  std::string ini =
      replaced(kIni, "BACKLASH = 0.000\nMIN_LIMIT = -254",
               "BACKLASH = 0.000\nCOMP_FILE = wide.comp\nCOMP_FILE_TYPE = 0\nMIN_LIMIT = -254");
  std::string j = diagnosed_json("backlash_x=6,cyclic_x=3,cyclic_x.pitch_mm=2", "default,cyclic_x");
  BOOST_REQUIRE_MESSAGE(plan(j, ini, "t.ini", p, err), err);
  IniText t;
  t.set_text(ini);
  CompensationOutput out;
  BOOST_REQUIRE_MESSAGE(build_compensation(p, t, kDir + "/t.new.ini", out, err), err);
  BOOST_REQUIRE(out.tables.size() == 1u);
  const auto& rows = out.tables[0].rows_mm;
  BOOST_TEST(rows.size() <= lim::kMaxCompRows);
  BOOST_TEST(rows.front().nominal_mm >= -254.0 - 1e-9);
  BOOST_TEST(rows.back().nominal_mm <= 254.0 + 1e-9);
  const JointCompensation* jx = joint(p, 0);
  BOOST_REQUIRE(jx);
  for (std::size_t i = 0; i < rows.size(); ++i) {
    BOOST_TEST(std::isfinite(rows[i].forward_mm));
    if (i) BOOST_TEST(rows[i].nominal_mm > rows[i - 1].nominal_mm);
    // what the table adds to the old one never exceeds what the test measured there (+ margin)
    const double added =
        std::fabs(rows[i].forward_mm - comp_trim_at(jx->table, rows[i].nominal_mm, true));
    BOOST_TEST(added <= jx->added_at(rows[i].nominal_mm) * 1.1 + 0.001);
  }
  // a trim above the bound: a scale error that would need 1.3 mm at the end of a 2.6 m travel
  std::string big = replaced(kIni, "MIN_LIMIT = -254\nMAX_LIMIT = 254\nP = 96.15",
                             "MIN_LIMIT = -2600\nMAX_LIMIT = 2600\nP = 96.15");
  big = replaced(big, "MIN_LIMIT = -254\nMAX_LIMIT = 254\nP = 104.17",
                 "MIN_LIMIT = -2600\nMAX_LIMIT = 2600\nP = 104.17");
  std::string scale =
      with_param(diagnosed_json("scale_mismatch=900", "default"), "scale_mismatch", "ppm", "999");
  expect_refused(scale, big, "trim");
}

BOOST_AUTO_TEST_CASE(a_table_needs_the_joints_travel) {
  std::string ini = replaced(kIni, "MIN_LIMIT = -254\nMAX_LIMIT = 254\nP = 96.15", "P = 96.15");
  expect_refused(diagnosed_json("cyclic_x=3", "default,cyclic_x"), ini, "MIN_LIMIT");
}

// ---------------------------------------------------------------- gains

BOOST_AUTO_TEST_CASE(ff1_of_one_never_writes_a_zero_gain) {
  // ordinary velocity-mode tuning: FF1 = 1 on both joints; the old code wrote the fast joint's P =
  // 0
  std::string ini = kIni;
  ini = replaced(ini, "P = 96.15\nFF1 = 0", "P = 96.15\nFF1 = 1");
  ini = replaced(ini, "P = 104.17\nFF1 = 0", "P = 104.17\nFF1 = 1");
  CompensationPlan p;
  std::string err;
  BOOST_REQUIRE_MESSAGE(
      plan(diagnosed_json("servo_mismatch=0.8", "default"), ini, "ff1.ini", p, err), err);
  for (const auto& j : p.joints) BOOST_TEST(!j.new_p_gain.has_value());
  const Proposal* s = proposal(p, "servo_mismatch");
  BOOST_REQUIRE(s);
  BOOST_TEST(!s->compensated);
  BOOST_TEST(s->reason.find("FF1") != std::string::npos);
}

BOOST_AUTO_TEST_CASE(gains_are_advice_without_a_stated_loop_model) {
  std::string ini = replaced(kIni, "PID_MODEL = position-1/s\n", "");
  CompensationPlan p;
  std::string err;
  BOOST_REQUIRE_MESSAGE(
      plan(diagnosed_json("servo_mismatch=0.8", "default"), ini, "nomodel.ini", p, err), err);
  for (const auto& j : p.joints) BOOST_TEST(!j.new_p_gain.has_value());
  const Proposal* s = proposal(p, "servo_mismatch");
  BOOST_REQUIRE(s);
  BOOST_TEST(!s->compensated);
  BOOST_TEST(s->reason.find("PID_MODEL") != std::string::npos);
  // with the model stated the same result writes X's P, raised by the lag difference, within 2x
  CompensationPlan q;
  BOOST_REQUIRE_MESSAGE(
      plan(diagnosed_json("servo_mismatch=0.8", "default"), kIni, "model.ini", q, err), err);
  const JointCompensation* jx = joint(q, 0);
  BOOST_REQUIRE(jx && jx->new_p_gain);
  BOOST_TEST(*jx->new_p_gain > 96.15);
  BOOST_TEST(*jx->new_p_gain <= 2 * 96.15);
}

BOOST_AUTO_TEST_CASE(a_gain_change_beyond_half_or_double_is_advice) {
  // X lag 1/20 s, Y 1/200 s: 45 ms of mismatch; matching needs X P x10 or Y P x0.1
  std::string ini = replaced(kIni, "P = 96.15", "P = 20");
  ini = replaced(ini, "P = 104.17", "P = 200");
  std::string j =
      with_param(diagnosed_json("servo_mismatch=0.8", "default"), "servo_mismatch", "ms", "45");
  CompensationPlan p;
  std::string err;
  BOOST_REQUIRE_MESSAGE(plan(j, ini, "far.ini", p, err), err);
  for (const auto& jj : p.joints) BOOST_TEST(!jj.new_p_gain.has_value());
  const Proposal* s = proposal(p, "servo_mismatch");
  BOOST_REQUIRE(s);
  BOOST_TEST(!s->compensated);
}

// ---------------------------------------------------------------- units

BOOST_AUTO_TEST_CASE(an_inch_ini_gets_inches) {
  for (const char* unit : {"inch", "in"}) {
    std::string ini = replaced(kIni, "LINEAR_UNITS = mm", std::string("LINEAR_UNITS = ") + unit);
    // travel +-10 inch; the old BACKLASH 0.0001 inch
    ini = replaced(ini, "BACKLASH = 0.000\nMIN_LIMIT = -254\nMAX_LIMIT = 254",
                   "BACKLASH = 0.0001\nMIN_LIMIT = -10\nMAX_LIMIT = 10");
    ini = replaced(ini, "MIN_LIMIT = -254\nMAX_LIMIT = 254", "MIN_LIMIT = -10\nMAX_LIMIT = 10");
    std::string j = with_param(backlash_json(), "backlash_x", "um", "8");
    CompensationPlan p;
    std::string err;
    BOOST_REQUIRE_MESSAGE(plan(j, ini, "inch.ini", p, err), err);
    IniText t;
    t.set_text(ini);
    CompensationOutput out;
    BOOST_REQUIRE_MESSAGE(build_compensation(p, t, kDir + "/inch.new.ini", out, err), err);
    // 0.0001 inch + 8 um = 0.0001 + 0.000315 inch
    BOOST_TEST(number_in(out.ini_text, "JOINT_0", "BACKLASH") == 0.0001 + 0.008 / 25.4,
               tt::tolerance(1e-4));
  }
  // a table in an inch INI: nominals and trims in inches, from MIN_LIMIT to MAX_LIMIT in inches
  std::string ini = replaced(kIni, "LINEAR_UNITS = mm", "LINEAR_UNITS = inch");
  ini = replaced(ini, "MIN_LIMIT = -254\nMAX_LIMIT = 254", "MIN_LIMIT = -10\nMAX_LIMIT = 10");
  ini = replaced(ini, "MIN_LIMIT = -254\nMAX_LIMIT = 254", "MIN_LIMIT = -10\nMAX_LIMIT = 10");
  CompensationPlan p;
  std::string err;
  BOOST_REQUIRE_MESSAGE(plan(diagnosed_json("cyclic_x=3,cyclic_x.pitch_mm=8", "default,cyclic_x"),
                             ini, "inch2.ini", p, err),
                        err);
  IniText t;
  t.set_text(ini);
  CompensationOutput out;
  BOOST_REQUIRE_MESSAGE(build_compensation(p, t, kDir + "/inch2.new.ini", out, err), err);
  BOOST_REQUIRE(!out.tables.empty());
  std::vector<CompPoint> as_inch;
  BOOST_REQUIRE_MESSAGE(parse_comp_text(out.tables[0].text, "t", 1, as_inch, err, 1.0),
                        err);  // numbers as written
  BOOST_TEST(as_inch.front().nominal_mm == -10.0, tt::tolerance(1e-9));
  BOOST_TEST(as_inch.back().nominal_mm == 10.0, tt::tolerance(1e-9));
  double worst = 0;
  for (const auto& r : as_inch) worst = std::max(worst, std::fabs(r.forward_mm));
  BOOST_TEST(worst == 0.003 / 25.4, tt::tolerance(0.15));  // 3 um amplitude, in inches
}

// ---------------------------------------------------------------- gantry

BOOST_AUTO_TEST_CASE(both_joints_of_a_gantry_axis_get_the_same_correction) {
  // LinuxCNC's own gantry sample: trivkins coordinates=xyyz, joints 1 and 2 both Y, travel Y
  // 0..2000
  const std::string sample =
      "/usr/share/doc/linuxcnc/examples/sample-configs/sim/axis/gantry/gantry_mm.ini";
  std::string ini = read(sample);
  if (ini.empty()) {
    BOOST_TEST_MESSAGE("LinuxCNC's gantry sample is not installed: using its layout written out");
    ini =
        "[KINS]\nKINEMATICS = trivkins coordinates=xyyz kinstype=BOTH\nJOINTS = "
        "4\n[TRAJ]\nCOORDINATES = X Y Y Z\n"
        "LINEAR_UNITS = mm\n[JOINT_0]\nTYPE = LINEAR\nMIN_LIMIT = 0\nMAX_LIMIT = "
        "400\n[JOINT_1]\nTYPE = LINEAR\n"
        "MIN_LIMIT = 0\nMAX_LIMIT = 2000\n[JOINT_2]\nTYPE = LINEAR\nMIN_LIMIT = 0\nMAX_LIMIT = "
        "2000\n[JOINT_3]\n"
        "TYPE = LINEAR\nMIN_LIMIT = 0\nMAX_LIMIT = 100\n";
  }
  // one side already has some backlash compensated, the other none
  ini = replaced(ini, "[JOINT_2]", "[JOINT_2]\nBACKLASH = 0.002");
  // backlash only: BACKLASH on both Y joints, the same addition
  {
    CompensationPlan p;
    std::string err;
    BOOST_REQUIRE_MESSAGE(
        plan(diagnosed_json("backlash_y=8", "default", 200, 1000), ini, "gantry.ini", p, err), err);
    const JointCompensation *j1 = joint(p, 1), *j2 = joint(p, 2), *j3 = joint(p, 3);
    BOOST_REQUIRE(j1 && j2);
    BOOST_TEST(!j3);  // Z is not touched
    BOOST_TEST(j2->follower);
    BOOST_TEST(j1->add_backlash_mm == 0.008, tt::tolerance(0.1));
    BOOST_TEST(j2->add_backlash_mm == j1->add_backlash_mm, tt::tolerance(1e-12));
    IniText t;
    t.set_text(ini);
    CompensationOutput out;
    BOOST_REQUIRE_MESSAGE(build_compensation(p, t, kDir + "/gantry.new.ini", out, err), err);
    BOOST_TEST(number_in(out.ini_text, "JOINT_1", "BACKLASH") == j1->add_backlash_mm,
               tt::tolerance(1e-3));
    BOOST_TEST(number_in(out.ini_text, "JOINT_2", "BACKLASH") == 0.002 + j1->add_backlash_mm,
               tt::tolerance(1e-3));
    IniText back;
    back.set_text(out.ini_text);
    BOOST_TEST(!back.get("JOINT_3", "BACKLASH").has_value());
  }
  // a cyclic error: both Y joints get a table with the same added trims
  {
    CompensationPlan p;
    std::string err;
    BOOST_REQUIRE_MESSAGE(
        plan(diagnosed_json("backlash_y=8,cyclic_y=3", "default,cyclic_y", 200, 1000), ini,
             "gantry2.ini", p, err),
        err);
    IniText t;
    t.set_text(ini);
    CompensationOutput out;
    BOOST_REQUIRE_MESSAGE(build_compensation(p, t, kDir + "/gantry2.new.ini", out, err), err);
    BOOST_REQUIRE(out.tables.size() == 2u);
    BOOST_TEST(out.tables[0].joint == 1);
    BOOST_TEST(out.tables[1].joint == 2);
    const JointCompensation* j2 = joint(p, 2);
    for (double y = 950; y <= 1050; y += 7) {
      const double a1 = comp_trim_at(out.tables[0].rows_mm, y, true);
      const double a2 = comp_trim_at(out.tables[1].rows_mm, y, true) - 0.5 * j2->backlash_mm;
      BOOST_TEST(std::fabs(a1 - a2) < 1e-7,
                 "y " << y << ": joint 1 adds " << a1 << " mm, joint 2 " << a2);
    }
  }
  // P: the two sides change alike, or not at all
  {
    std::string with_p = replaced(ini, "[JOINT_1]", "[JOINT_1]\nP = 100\nFF1 = 0");
    with_p = replaced(with_p, "[JOINT_0]", "[JOINT_0]\nP = 80\nFF1 = 0");
    with_p += "\n[CIRCDIAG]\nPID_MODEL = position-1/s\n";
    CompensationPlan p;
    std::string err;
    std::string j =
        diagnosed_json("servo_mismatch=-0.8", "default", 200, 1000);  // Y lags more: Y's P up
    BOOST_REQUIRE_MESSAGE(plan(j, with_p, "gantry3.ini", p, err), err);
    BOOST_TEST(!joint(p, 1)->new_p_gain.has_value());  // JOINT_2 has no P: advice only
    with_p = replaced(with_p, "[JOINT_2]", "[JOINT_2]\nP = 110\nFF1 = 0");
    BOOST_REQUIRE_MESSAGE(plan(j, with_p, "gantry4.ini", p, err), err);
    const JointCompensation *j1 = joint(p, 1), *j2 = joint(p, 2);
    BOOST_REQUIRE(j1->new_p_gain && j2->new_p_gain);
    BOOST_TEST(*j1->new_p_gain / 100 == *j2->new_p_gain / 110, tt::tolerance(1e-9));
  }
}

// ---------------------------------------------------------------- the written INI reads back in
// LinuxCNC

BOOST_AUTO_TEST_CASE(the_new_ini_reads_back_in_linuxcnc) {
  BOOST_TEST_MESSAGE("LinuxCNC's IniFile in use: " << (have_linuxcnc_ini_parser() ? "yes" : "no"));
  std::string err;
  std::vector<IniChange> ok = {{"JOINT_0", "BACKLASH", std::string("0.000"), "0.00800"}};
  BOOST_TEST(
      check_ini_reads_back("[JOINT_0]\nBACKLASH = 0.00800\n", ok, kDir + "/scratch.ini", err), err);
  BOOST_TEST(!fs::exists(kDir + "/scratch.ini"));
  // a key LinuxCNC would find elsewhere (the first of two sections) does not read back
  BOOST_TEST(!check_ini_reads_back("[JOINT_0]\nBACKLASH = 0.001\n[JOINT_0]\nBACKLASH = 0.00800\n",
                                   ok, kDir + "/scratch.ini", err));
  BOOST_TEST(err.find("BACKLASH") != std::string::npos);
  BOOST_TEST(!fs::exists(kDir + "/scratch.ini"));
}

// ---------------------------------------------------------------- the command line

BOOST_AUTO_TEST_CASE(cli_refusals_are_exit_2_one_line_nothing_written) {
  const std::string d = kDir + "/cli";
  fs::remove_all(d);
  fs::create_directories(d + "/folder.comp");
  const std::string& j = backlash_json();
  write(d + "/good.json", j);
  write(d + "/inf.json", with_param(j, "backlash_x", "um", "1e999"));
  write(d + "/big.json", with_param(j, "backlash_x", "um", "1e308"));
  write(d + "/eight.json", with_param(j, "backlash_x", "um", "\"eight\""));
  write(d + "/nan.json", with_param(j, "backlash_x", "um", "NaN"));  // not JSON
  write(d + "/m.ini", kIni);
  write(d + "/garbage.ini", replaced(kIni, "BACKLASH = 0.000\nMIN_LIMIT = -254",
                                     "BACKLASH = garbage\nMIN_LIMIT = -254"));
  write(d + "/folder.ini",
        replaced(kIni, "BACKLASH = 0.000\nMIN_LIMIT = -254",
                 "BACKLASH = 0\nCOMP_FILE = folder.comp\nCOMP_FILE_TYPE = 1\nMIN_LIMIT = -254"));
  write(d + "/nancomp.comp", "-100 0 0\n10 nan 0\n100 0 0\n");
  write(d + "/nancomp.ini",
        replaced(kIni, "BACKLASH = 0.000\nMIN_LIMIT = -254",
                 "BACKLASH = 0\nCOMP_FILE = nancomp.comp\nCOMP_FILE_TYPE = 1\nMIN_LIMIT = -254"));
  write(d + "/old.comp", "-254 0.001 -0.001\n254 0.001 -0.001\n");
  write(d + "/withcomp.ini",
        replaced(kIni, "BACKLASH = 0.000\nMIN_LIMIT = -254",
                 "BACKLASH = 0\nCOMP_FILE = old.comp\nCOMP_FILE_TYPE = 1\nMIN_LIMIT = -254"));
  fs::create_symlink("good.json", d + "/link-to-result.ini");
  fs::create_symlink("m.ini", d + "/link-to-ini.ini");
  ::mkfifo((d + "/fifo.json").c_str(), 0600);
  const std::vector<std::string> before = listing(d);
  const std::string g = d + "/good.json --ini " + d;
  const std::vector<std::string> cases = {
      d + "/inf.json --ini " + d + "/m.ini",
      d + "/big.json --ini " + d + "/m.ini",
      d + "/eight.json --ini " + d + "/m.ini",
      d + "/nan.json --ini " + d + "/m.ini",
      d + "/fifo.json --ini " + d + "/m.ini",
      d + " --ini " + d + "/m.ini",  // a folder as the result
      g + "/garbage.ini",
      g + "/folder.ini",
      g + "/nancomp.ini",
      g + "/m.ini --write --out " + d + "/good.json",           // the result it reads
      g + "/m.ini --write --out " + d + "/link-to-result.ini",  // ... through a symlink
      g + "/m.ini --write --out " + d + "/link-to-ini.ini",     // the INI through a symlink
      g + "/m.ini --write --out " + d + "/folder.comp",         // a folder
      g + "/withcomp.ini --write --out " + d + "/old.comp",     // its existing table
  };
  for (const auto& c : cases) {
    std::string err;
    const int code = run_cli("compensate " + c, err);
    BOOST_TEST_MESSAGE("compensate " << c << " -> " << code << ": " << err);
    BOOST_TEST(code == 2, c);
    BOOST_TEST(std::count(err.begin(), err.end(), '\n') == 1, c << ": " << err);
    BOOST_TEST(err.find("circdiag: compensate: ") == 0u);
  }
  BOOST_TEST(listing(d) == before, "nothing written by any refusal");
  BOOST_TEST(read(d + "/m.ini") == kIni);
  BOOST_TEST(read(d + "/good.json") == j);
  // an INI whose BACKLASH plus what the test saw exceeds 0.5 mm: refused with --write too
  write(d + "/over2.ini",
        replaced(kIni, "BACKLASH = 0.000\nMIN_LIMIT = -254", "BACKLASH = 0.497\nMIN_LIMIT = -254"));
  std::string err;
  BOOST_TEST(run_cli("compensate " + g + "/over2.ini --write", err) == 2);
  BOOST_TEST(err.find("BACKLASH") != std::string::npos);
  BOOST_TEST(!fs::exists(d + "/over2.good.ini"));
  // the good case writes, and the dry run printed the exact changed line
  BOOST_TEST(run_cli("compensate " + g + "/m.ini --write --out " + d + "/new.ini", err) == 0, err);
  BOOST_TEST(number_in(read(d + "/new.ini"), "JOINT_0", "BACKLASH") == 0.008, tt::tolerance(0.1));
  const std::string out_path = d + "/dry.txt";
  std::system((std::string(CIRCDIAG_BINARY) + " compensate " + g + "/m.ini > " + out_path + " 2>&1")
                  .c_str());
  const std::string dry = read(out_path);
  std::smatch m;
  BOOST_REQUIRE(std::regex_search(dry, m, std::regex("\\+BACKLASH = ([0-9.]+)")));
  BOOST_TEST(std::stod(m[1].str()) == number_in(read(d + "/new.ini"), "JOINT_0", "BACKLASH"),
             tt::tolerance(1e-9));
  BOOST_TEST(std::regex_search(dry, std::regex("-BACKLASH = 0\\.000")));
}

BOOST_AUTO_TEST_CASE(a_joint_with_nothing_new_keeps_its_table) {
  // JOINT_1 has a table; the test finds backlash on X only: JOINT_1's lines stay as they are
  write(kDir + "/y.comp", "-254 0.001 -0.001\n254 0.001 -0.001\n");
  std::string ini = replaced(
      kIni, "[JOINT_1]\nTYPE = LINEAR\nBACKLASH = 0.000",
      "[JOINT_1]\nTYPE = LINEAR\nBACKLASH = 0.000\nCOMP_FILE = y.comp\nCOMP_FILE_TYPE = 1");
  CompensationPlan p;
  std::string err;
  BOOST_REQUIRE_MESSAGE(plan(diagnosed_json("backlash_x=8", "default"), ini, "keep.ini", p, err),
                        err);
  IniText t;
  t.set_text(ini);
  CompensationOutput out;
  BOOST_REQUIRE_MESSAGE(build_compensation(p, t, kDir + "/keep.new.ini", out, err), err);
  BOOST_TEST(out.tables.empty());
  for (const auto& c : out.changes) BOOST_TEST(c.section != "JOINT_1", c.key);
  IniText back;
  back.set_text(out.ini_text);
  BOOST_TEST(back.get("JOINT_1", "COMP_FILE").value_or("") == "y.comp");
  BOOST_TEST(number_in(out.ini_text, "JOINT_0", "BACKLASH") == 0.008, tt::tolerance(0.1));
}
