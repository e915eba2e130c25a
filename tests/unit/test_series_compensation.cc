// circdiag compensate SERIES.json (docs/series.md "Compensation from a
// series", algo/series_compensation.h), on a real INI file (the shipped sim
// machine's, with [CIRCDIAG] SHIM_SPAN_XY/_ZX/_YZ added) and circdiag's own
// simulator, fixed seeds:
// - a 3-plane series: X and Y's BACKLASH from the joint values, and the
//   squareness of all three planes as mechanical advice with the shim the
//   INI's support spacing gives (angle x span);
// - bad input: a span out of bounds, a squareness out of range, an
//   inconsistent series: exit 2, one line, nothing written.
#define BOOST_TEST_MODULE series_compensation
#include <boost/test/unit_test.hpp>
#include <cmath>
#include <filesystem>
#include <map>

#include "compensation.h"
#include "compensation_files.h"
#include "series.h"
#include "series_compensation.h"
#include "simulator.h"

using namespace circdiag;

namespace {

const double kSquareness[3] = {20, -30, 40};  // XY, ZX, YZ (µrad)
const double kSpanMm[3] = {600, 400, 500};    // [CIRCDIAG] SHIM_SPAN_XY, _ZX, _YZ

// XY a full circle, ZX and YZ 220° arcs; backlash X 8, Y 5, Z 10 µm (and
// a cyclic error of Z's screw when cyclic_z_um > 0, in the model then).
std::string three_plane_series_json(double cyclic_z_um = 0) {
  const char* planes[3] = {"XY", "ZX", "YZ"};
  const std::map<char, double> backlash = {{'x', 8}, {'y', 5}, {'z', 10}};
  std::vector<Trajectory> trajs(3);
  std::vector<std::string> labels;
  for (int i = 0; i < 3; ++i) {
    SimOptions o;
    o.plane = planes[i];
    o.seed = 81 + static_cast<std::uint32_t>(i);
    if (i > 0) {
      o.arc_start_deg = -20;
      o.arc_length_deg = 220;
    }
    EffectValues inject = {{"squareness", {{"urad", kSquareness[i]}}}};
    for (int a = 0; a < 2; ++a) {
      const char axis = static_cast<char>(std::tolower(planes[i][a]));
      inject[std::string("backlash_") + axis] = {{"um", backlash.at(axis)}};
    }
    if (cyclic_z_um > 0 && i > 0) inject["cyclic_z"] = {{"um", cyclic_z_um}, {"pitch_mm", 8}};
    std::string error;
    BOOST_REQUIRE_MESSAGE(simulate(o, inject, trajs[static_cast<std::size_t>(i)], error), error);
    labels.push_back(std::string(planes[i]) + ".csv");
  }
  SeriesOptions options;
  options.analysis.suggestions = false;
  if (cyclic_z_um > 0) options.analysis.effects = "default,cyclic_z";
  SeriesResult r;
  std::string error;
  BOOST_REQUIRE_MESSAGE(analyze_series(std::move(trajs), labels, options, r, error), error);
  BOOST_REQUIRE(r.inconsistencies.empty());
  return series_json(r);
}

// The shipped sim machine's INI with the support spacings (and `extra` lines) in [CIRCDIAG].
std::string machine_ini(const std::string& dir, const std::string& extra = "") {
  std::string text = read(std::string(CIRCDIAG_SOURCE_DIR) + "/hal/sim/circdiag_sim.ini");
  const std::string section = "[CIRCDIAG]\n";
  const std::size_t at = text.find(section);
  BOOST_REQUIRE(at != std::string::npos);
  text.insert(at + section.size(), "SHIM_SPAN_XY = 600\nSHIM_SPAN_ZX = 400\nSHIM_SPAN_YZ = 500\n" + extra);
  const std::string path = dir + "/machine.ini";
  write(path, text);
  return path;
}

const Proposal* proposal(const CompensationPlan& plan, const std::string& effect) {
  for (const Proposal& p : plan.proposals)
    if (p.effect == effect) return &p;
  return nullptr;
}

}  // namespace

BOOST_AUTO_TEST_CASE(three_planes_backlash_and_shims) {
  const std::string dir = "series_compensation";
  std::filesystem::create_directories(dir);
  const std::string json_path = dir + "/series.json";
  write(json_path, three_plane_series_json());
  const std::string ini_path = machine_ini(dir);

  JsonValue series, result;
  std::string error;
  BOOST_REQUIRE_MESSAGE(parse_json(read(json_path), series, error), error);
  BOOST_TEST(is_series_json(series));
  result = series;
  BOOST_REQUIRE_MESSAGE(series_as_result(result, error), error);
  IniText ini;
  BOOST_REQUIRE_MESSAGE(ini.load(ini_path, error), error);
  CompensationPlan plan;
  BOOST_REQUIRE_MESSAGE(plan_compensation(result, json_path, ini, ini_path, plan, error), error);
  BOOST_REQUIRE_MESSAGE(add_series_axes(series, json_path, ini, ini_path, plan, error), error);
  BOOST_REQUIRE_MESSAGE(add_series_squareness(series, plan, error), error);
  BOOST_TEST(plan.shim_span_mm.at("ZX") == 400.0);

  // X, Y and Z's BACKLASH from the joint values (X and Y planned from the
  // XY test, Z from the ZX test, as a single ZX test is: [JOINT_2] by the
  // INI's COORDINATES = X Y Z).
  BOOST_REQUIRE_EQUAL(plan.joints.size(), 3u);
  const double backlash_um[3] = {8, 5, 10};
  for (int a = 0; a < 3; ++a) {
    BOOST_TEST(plan.joints[static_cast<std::size_t>(a)].axis == static_cast<char>('x' + a));
    BOOST_TEST(plan.joints[static_cast<std::size_t>(a)].joint == a);
    BOOST_TEST(plan.joints[static_cast<std::size_t>(a)].new_backlash_mm() * 1000 == backlash_um[a],
               boost::test_tools::tolerance(0.10));
  }
  const Proposal* z = proposal(plan, "backlash_z");
  BOOST_REQUIRE(z);
  BOOST_TEST(z->compensated);
  // Every plane's squareness: advice, not compensated, the shim = angle x span.
  const std::string names[3] = {"squareness", "squareness_zx", "squareness_yz"};
  for (int i = 0; i < 3; ++i) {
    const Proposal* p = proposal(plan, names[i]);
    BOOST_REQUIRE_MESSAGE(p, names[i] << " has no proposal");
    BOOST_TEST(!p->compensated);
    BOOST_TEST(p->value == kSquareness[i], boost::test_tools::tolerance(0.10));
    BOOST_REQUIRE(p->shim_um.has_value());
    BOOST_TEST(*p->shim_um == std::fabs(kSquareness[i]) * kSpanMm[i] * 1e-3, boost::test_tools::tolerance(0.10));
  }

  // The command line: the series recognised by its content; the new INI
  // has the joint backlash, written beside the old one.
  std::string err;
  const std::string out_ini = dir + "/new.ini";
  std::filesystem::remove(out_ini);
  BOOST_TEST(run_cli("compensate " + json_path + " --ini " + ini_path + " --write --out " + out_ini, dir, err) == 0,
             err);
  IniText written;
  BOOST_REQUIRE_MESSAGE(written.load(out_ini, error), error);
  for (int a = 0; a < 3; ++a) {
    const auto backlash = written.get_number("JOINT_" + std::to_string(a), "BACKLASH");
    BOOST_REQUIRE(backlash.has_value());
    BOOST_TEST(*backlash * 1000 == backlash_um[a], boost::test_tools::tolerance(0.10));
  }
}

// Z's screw error from the series' joint cyclic_z: a COMP_FILE for Z's
// joint, written beside the new INI, whose trims undo the error (3 µm).
BOOST_AUTO_TEST_CASE(z_comp_file_from_the_series) {
  const std::string dir = "series_compensation_z";
  std::filesystem::create_directories(dir);
  const std::string json_path = dir + "/series.json";
  write(json_path, three_plane_series_json(3));
  const std::string ini_path = machine_ini(dir);
  const std::string out_ini = dir + "/new.ini";
  std::filesystem::remove(out_ini);
  std::string err;
  BOOST_TEST_REQUIRE(run_cli("compensate " + json_path + " --ini " + ini_path + " --write --out " + out_ini, dir, err) == 0,
                     err);
  IniText written;
  std::string error;
  BOOST_REQUIRE_MESSAGE(written.load(out_ini, error), error);
  const auto comp_file = written.get("JOINT_2", "COMP_FILE");
  BOOST_REQUIRE_MESSAGE(comp_file.has_value(), "no COMP_FILE for Z's joint");
  const auto type = written.get_number("JOINT_2", "COMP_FILE_TYPE");
  const std::filesystem::path table_path = std::filesystem::path(out_ini).parent_path() / *comp_file;
  std::vector<CompPoint> table;
  BOOST_REQUIRE_MESSAGE(read_comp_file(table_path.string(), type ? static_cast<int>(*type) : 0, table, error), error);
  BOOST_REQUIRE(table.size() >= 10u);
  double lo = 1e9, hi = -1e9;
  for (const CompPoint& p : table) {
    lo = std::min(lo, p.forward_mm);
    hi = std::max(hi, p.forward_mm);
  }
  BOOST_TEST(0.5 * (hi - lo) * 1000 == 3.0, boost::test_tools::tolerance(0.15));  // the amplitude undone
  BOOST_TEST(!written.get("JOINT_0", "COMP_FILE").has_value());  // X and Y have no screw error
}

BOOST_AUTO_TEST_CASE(bad_input_exit_2_nothing_written) {
  const std::string dir = "series_compensation_bad";
  std::filesystem::create_directories(dir);
  const std::string json_text = three_plane_series_json();
  const std::string json_path = dir + "/series.json";
  write(json_path, json_text);
  const std::string out_ini = dir + "/new.ini";
  auto refused = [&](const std::string& json, const std::string& ini_path, const std::string& what) {
    std::filesystem::remove(out_ini);
    std::string err;
    const int code = run_cli("compensate " + json + " --ini " + ini_path + " --write --out " + out_ini, dir, err);
    BOOST_TEST(code == 2, what << ": exit " << code);
    BOOST_TEST(std::count(err.begin(), err.end(), '\n') == 1, what << ": " << err);
    BOOST_TEST(!std::filesystem::exists(out_ini), what << ": something was written");
  };
  // A support spacing below 10 mm (and one that is no number).
  {
    const std::string good = machine_ini(dir);
    std::string text = read(good);
    const std::string key = "SHIM_SPAN_ZX = 400";
    text.replace(text.find(key), key.size(), "SHIM_SPAN_ZX = 5");
    write(dir + "/small.ini", text);
    refused(json_path, dir + "/small.ini", "SHIM_SPAN_ZX = 5");
    text.replace(text.find("SHIM_SPAN_ZX = 5"), 16, "SHIM_SPAN_ZX = wide");
    write(dir + "/word.ini", text);
    refused(json_path, dir + "/word.ini", "SHIM_SPAN_ZX = wide");
  }
  const std::string ini_path = machine_ini(dir);
  // A squareness out of range in the joint model.
  {
    std::string text = json_text;
    const std::size_t at = text.find("\"name\": \"squareness_zx\"");
    BOOST_REQUIRE(at != std::string::npos);
    const std::size_t value = text.find("\"urad\": ", at) + 8;
    text.replace(value, text.find_first_of(",}", value) - value, "1e12");
    write(dir + "/huge.json", text);
    refused(dir + "/huge.json", ini_path, "squareness_zx 1e12 urad");
  }
  // An inconsistent series: a shared value the tests disagree on.
  {
    std::string text = json_text;
    const std::string empty = "\"inconsistencies\": []";
    BOOST_REQUIRE(text.find(empty) != std::string::npos);
    text.replace(text.find(empty), empty.size(),
                 "\"inconsistencies\": [{\"effect\": \"backlash_x\", \"note\": \"backlash_x differs\"}]");
    write(dir + "/inconsistent.json", text);
    refused(dir + "/inconsistent.json", ini_path, "inconsistent series");
  }
}
