// Property test of circdiag compensate (issues 20 §6, 21 §2): random
// results and random INIs (fixed seed) — the plan and the output either
// refuse with one line, or give an INI where every changed number is
// finite and within the bounds of compensation_limits.h, every P within
// [0.5, 2] x the old one and never 0, every table within the travel and
// LinuxCNC's row limit, and the INI reads back in LinuxCNC's IniFile.
#define BOOST_TEST_MODULE compensation_property
#include <boost/test/unit_test.hpp>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>

#include "compensation.h"
#include "json_read.h"

using namespace circdiag;
namespace fs = std::filesystem;
namespace lim = circdiag::comp_limits;

namespace {

const std::string kDir = "compensation_property_files";

struct Gen {
  std::mt19937_64 rng;
  explicit Gen(std::uint64_t seed) : rng(seed) {}
  double uni(double a, double b) { return std::uniform_real_distribution<double>(a, b)(rng); }
  int pick(int n) { return std::uniform_int_distribution<int>(0, n - 1)(rng); }
  bool chance(double p) { return uni(0, 1) < p; }
  // A number as text: mostly plausible, sometimes hostile.
  std::string num(double a, double b, double hostile = 0.08) {
    if (chance(hostile)) {
      static const char* bad[] = {"1e999", "-1e999", "1e308", "-nan", "\"eight\"",
                                  "null",  "true",   "0",     "-0",   "1e-320"};
      return bad[pick(10)];
    }
    std::ostringstream o;
    o.precision(8);
    o << uni(a, b);
    return o.str();
  }
  std::string ini_num(double a, double b, double hostile = 0.05) {
    if (chance(hostile)) {
      static const char* bad[] = {"garbage", "nan",          "inf", "",     "0x10",
                                  "1e999",   "0.005 # note", "-1",  "1e308"};
      return bad[pick(9)];
    }
    std::ostringstream o;
    o.precision(8);
    o << uni(a, b);
    return o.str();
  }
};

std::string random_result(Gen& g, double cx, double cy) {
  std::ostringstream o;
  o << "{\"test\": {\"radius_mm\": " << g.num(2, 60, 0.03)
    << ", \"feed_mm_min\": " << g.num(1500, 4000, 0.03) << ", \"center_mm\": [" << cx << ", " << cy
    << "], \"servo_period_s\": 0.001, \"lag_ms\": " << g.num(2, 20, 0.03)
    << "},\n\"iso230_4\": {\"G_bidirectional_um\": " << g.num(0, 50, 0.03)
    << "},\n\"model\": {\"noise_floor_um\": " << g.num(0.05, 0.5, 0.02) << ", \"effects\": [\n";
  struct E {
    const char* name;
    const char* params;
  };
  std::vector<std::string> effects;
  effects.push_back(
      "{\"name\": \"center\", \"params\": {\"x\": 0.1, \"y\": -0.2}, \"explains_um\": 0}");
  if (g.chance(0.7))
    effects.push_back("{\"name\": \"backlash_x\", \"params\": {\"um\": " + g.num(-50, 600) +
                      "}, \"explains_um\": " + g.num(0, 5, 0.03) + "}");
  if (g.chance(0.6))
    effects.push_back("{\"name\": \"backlash_y\", \"params\": {\"um\": " + g.num(-50, 600) +
                      "}, \"explains_um\": " + g.num(0, 5, 0.03) + "}");
  if (g.chance(0.5))
    effects.push_back("{\"name\": \"scale_mismatch\", \"params\": {\"ppm\": " + g.num(-1200, 1200) +
                      "}, \"explains_um\": " + g.num(0, 5, 0.03) + "}");
  if (g.chance(0.5))
    effects.push_back("{\"name\": \"cyclic_x\", \"params\": {\"um\": " + g.num(-120, 120) +
                      ", \"pitch_mm\": " + g.num(0.2, 40) + ", \"phase_rad\": " + g.num(-4, 4) +
                      "}, \"explains_um\": " + g.num(0, 5, 0.03) + "}");
  if (g.chance(0.5))
    effects.push_back("{\"name\": \"servo_mismatch\", \"params\": {\"ms\": " + g.num(-30, 30) +
                      "}, \"explains_um\": " + g.num(0, 20, 0.03) + "}");
  if (g.chance(0.3))
    effects.push_back("{\"name\": \"squareness\", \"params\": {\"urad\": " + g.num(-100, 100) +
                      "}, \"explains_um\": 1}");
  if (g.chance(0.03)) effects.push_back("{\"name\": \"backlash_x\", \"params\": {}}");
  for (std::size_t i = 0; i < effects.size(); ++i) o << (i ? ",\n" : "") << effects[i];
  o << "]}}\n";
  return o.str();
}

struct RandomIni {
  std::string text;
  double per_mm = 1;
  int joints = 3;
};

RandomIni random_ini(Gen& g, int index, bool& gantry) {
  RandomIni r;
  std::ostringstream o;
  const int units = g.pick(40);  // mostly mm, a third inch, rarely garbage or none
  const bool inch = units >= 25 && units <= 38;
  r.per_mm = inch ? 1 / 25.4 : 1;
  gantry = g.chance(0.35);
  o << "[EMC]\nMACHINE = random\n\n[TRAJ]\n";
  if (units != 5)
    o << "LINEAR_UNITS = "
      << (units == 39 ? "furlong"
          : inch      ? (g.chance(0.5) ? "inch" : "in")
                      : "mm")
      << "\n";
  const std::string coords = gantry ? (g.chance(0.95) ? "X Y Y Z" : "X Y Z Y") : "X Y Z";
  if (g.chance(0.9)) o << "COORDINATES = " << coords << "\n";
  o << "\n[KINS]\nKINEMATICS = trivkins" << (gantry ? " coordinates=xyyz kinstype=BOTH" : "")
    << "\n\n[CIRCDIAG]\n";
  if (g.chance(0.7)) o << "PID_MODEL = " << (g.chance(0.9) ? "position-1/s" : "advice") << "\n";
  if (g.chance(0.02)) o << "X_JOINT = " << g.ini_num(0, 3, 0.5) << "\n";
  r.joints = gantry ? 4 : 3;
  for (int j = 0; j < r.joints; ++j) {
    o << "\n[JOINT_" << j << "]\nTYPE = LINEAR\n";
    // travel: mostly around the test circle, sometimes not (refused: not this machine's test)
    const double lo_mm = g.chance(0.5) ? -g.uni(100, 1500) : 0.0;
    const double span_mm = g.chance(0.95) ? -lo_mm + g.uni(100, 2000) : g.uni(50, 200);
    const double lo = (lo_mm + (lo_mm == 0 ? -200 : 0)) * r.per_mm,
                 hi = (lo_mm + span_mm) * r.per_mm;
    if (g.chance(0.95))
      o << "MIN_LIMIT = " << (g.chance(0.02) ? g.ini_num(0, 1, 1) : std::to_string(lo)) << "\n";
    if (g.chance(0.95))
      o << "MAX_LIMIT = " << (g.chance(0.02) ? std::to_string(lo - 1) : std::to_string(hi)) << "\n";
    if (g.chance(0.6)) o << "BACKLASH = " << g.ini_num(0, 0.3 * r.per_mm) << "\n";
    if (g.chance(0.85)) o << "P = " << g.ini_num(5, 500) << "\n";
    if (g.chance(0.6)) o << "FF1 = " << (g.chance(0.15) ? "1" : g.ini_num(0, 1.2)) << "\n";
    if (g.chance(0.15)) {
      // an existing table (type 0 or 1), sometimes hostile
      const std::string name = "t" + std::to_string(index) + "_" + std::to_string(j) + ".comp";
      std::ostringstream t;
      const int type = g.pick(2);
      const int rows = g.chance(0.03) ? 300 : 2 + g.pick(20);
      for (int k = 0; k < rows; ++k) {
        const double x = (lo / r.per_mm - 50 + k * (span_mm + 300) / rows) * r.per_mm;
        const double f = g.uni(-0.02, 0.02) * r.per_mm, b = g.uni(-0.02, 0.02) * r.per_mm;
        if (g.chance(0.01)) {
          t << x << " nan 0\n";
          continue;
        }
        if (type == 0)
          t << x << " " << x - f << " " << x - b << "\n";
        else
          t << x << " " << f << " " << b << "\n";
      }
      std::ofstream(kDir + "/" + name) << t.str();
      o << "COMP_FILE = " << (g.chance(0.02) ? "missing.comp" : name)
        << "\nCOMP_FILE_TYPE = " << type << "\n";
    }
  }
  r.text = o.str();
  return r;
}

}  // namespace

BOOST_AUTO_TEST_CASE(compensate_writes_a_bounded_valid_ini_or_refuses) {
  fs::create_directories(kDir);
  Gen g(20261215);
  const int kCases = 3000;
  int written = 0, refused = 0, tables = 0, gains = 0, inch_written = 0, gantry_written = 0;
  for (int i = 0; i < kCases; ++i) {
    bool gantry = false;
    RandomIni ri = random_ini(g, i, gantry);
    const std::string json = random_result(g, g.uni(-20, 20), g.uni(-20, 20));
    const std::string ini_path = kDir + "/m" + std::to_string(i % 50) + ".ini";
    std::ofstream(ini_path) << ri.text;
    JsonValue doc;
    std::string err;
    IniText ini;
    CompensationPlan plan;
    CompensationOutput out;
    bool ok = parse_json(json, doc, err) && ini.load(ini_path, err) &&
              plan_compensation(doc, kDir + "/test.json", ini, ini_path, plan, err) &&
              build_compensation(plan, ini, kDir + "/new.ini", out, err) &&
              check_ini_reads_back(out.ini_text, out.changes, kDir + "/scratch.ini", err);
    if (!ok) {
      ++refused;
      if (std::getenv("CIRCDIAG_PROPERTY_VERBOSE")) BOOST_TEST_MESSAGE("refused: " << err);
      if (err.empty() || err.find('\n') != std::string::npos) {
        BOOST_ERROR("case " << i << ": a refusal without one line: '" << err << "'");
        break;
      }
      continue;
    }
    ++written;
    IniText back;
    back.set_text(out.ini_text);
    const double upm = plan.units.per_mm;
    bool case_ok = true;
    auto fail = [&](const std::string& what) {
      BOOST_ERROR("case " << i << ": " << what << "\nINI:\n" << ri.text << "\nresult:\n" << json);
      case_ok = false;
    };
    for (const auto& c : out.changes) {
      if (c.key == "COMP_FILE" || c.key == "COMP_FILE_TYPE") continue;
      auto v = back.get_number(c.section, c.key);
      if (!v || !std::isfinite(*v)) {
        fail("[" + c.section + "] " + c.key + " = " + c.new_value + " is not a finite number");
        continue;
      }
      if (c.key == "BACKLASH" && (*v < 0 || *v > lim::kMaxBacklashMm * upm * (1 + 1e-9)))
        fail("BACKLASH " + c.new_value + " outside 0..0.5 mm");
      if (c.key == "P") {
        ++gains;
        double old = 0;
        bool found = false;
        for (const auto& j : plan.joints)
          if (j.section == c.section && j.p_gain) old = *j.p_gain, found = true;
        if (!found || !(*v > 0) || *v < 0.5 * old * (1 - 1e-6) || *v > 2 * old * (1 + 1e-6))
          fail("P " + c.new_value + " is not within [0.5, 2] x the old " + std::to_string(old));
        if (plan.pid_model != "position-1/s") fail("P written without PID_MODEL = position-1/s");
      }
    }
    for (const auto& t : out.tables) {
      ++tables;
      const JointCompensation* jj = nullptr;
      for (const auto& j : plan.joints)
        if (j.joint == t.joint) jj = &j;
      if (!jj) {
        fail("a table for a joint not in the plan");
        continue;
      }
      std::vector<CompPoint> rows;
      std::string perr;
      if (!parse_comp_text(t.text, t.name, 1, rows, perr, upm))
        fail("the table does not read back: " + perr);
      if (rows.size() < 2 || rows.size() > lim::kMaxCompRows)
        fail("table rows " + std::to_string(rows.size()));
      for (const auto& r : rows) {
        if (r.nominal_mm < jj->min_limit_mm - 1e-4 || r.nominal_mm > jj->max_limit_mm + 1e-4)
          fail("a nominal outside the travel");
        if (std::fabs(r.forward_mm) > lim::kMaxTrimMm + 1e-6 ||
            std::fabs(r.reverse_mm) > lim::kMaxTrimMm + 1e-6)
          fail("a trim above 1 mm");
      }
    }
    // a gantry: every joint of an axis got the same additions as its first joint
    for (const auto& j : plan.joints)
      if (j.follower) {
        const JointCompensation& p0 = plan.joints[static_cast<std::size_t>(j.axis_index)];
        if (j.add_backlash_mm != p0.add_backlash_mm || j.scale_ppm != p0.scale_ppm ||
            j.cyclic_um != p0.cyclic_um)
          fail("a gantry's joints got different corrections");
        if (p0.new_p_gain.has_value() != j.new_p_gain.has_value())
          fail("one side of a gantry got a new P, not both");
        if (p0.new_p_gain && j.new_p_gain &&
            std::fabs(*p0.new_p_gain / *p0.p_gain - *j.new_p_gain / *j.p_gain) > 1e-9)
          fail("a gantry's sides got different P ratios");
      }
    if (!case_ok) break;
    if (upm != 1 && !out.changes.empty()) ++inch_written;
    if (gantry && !out.changes.empty()) ++gantry_written;
  }
  BOOST_TEST_MESSAGE("FIGURE compensation property: "
                     << kCases << " cases, " << written << " written (" << tables << " tables, "
                     << gains << " P changes, " << inch_written << " inch, " << gantry_written
                     << " gantry), " << refused << " refused");
  // the generator reaches both outcomes and every kind of output
  BOOST_TEST(written > kCases / 10);
  BOOST_TEST(refused > kCases / 10);
  BOOST_TEST(tables > 50);
  BOOST_TEST(gains > 20);
  BOOST_TEST(inch_written > 20);
  BOOST_TEST(gantry_written > 20);
}
