// The paper's recognition in every plane (issue 15, DESIGN.md "Planes,
// arcs and traces": the 16 sectors start at the first axis). The features
// are taken in the plane's (first, second) coordinates, so the models
// trained on XY machines answer for ZX and YZ by axis role: the class of
// the first axis's screw is cyclic_z in ZX, cyclic_y in YZ.
// - held-out single-error machines (the widened ranges, fixed seeds), each
//   tested in XY, ZX and YZ with its X effects on the plane's first axis
//   and its Y effects on the second: the SVM right as often as in XY, and
//   where the plane changes nothing of the physics (every class but the
//   screws, whose simulated phase is the machine axis's own) the very same
//   SVM answer and RBF outputs;
// - composite machines: the RBF network's exact-match rate as in XY;
// - G18's handedness: a ZX capture in machine column order names a screw
//   error of Z cyclic_z and one of X cyclic_x (analyze's JSON, by value);
// - a partial arc: no recognition, and the reason why.
#define BOOST_TEST_MODULE recognition_planes
#include <boost/test/unit_test.hpp>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "analysis.h"
#include "cli_run.h"
#include "json_read.h"
#include "recognition/recognize.h"
#include "recognition/training.h"
#include "simulator.h"
#include "trace_format.h"

using namespace circdiag;
using namespace circdiag::recognition;
namespace tt = boost::test_tools;

namespace {

const std::string kDir = "recognition_planes_files";
constexpr std::uint32_t kSingleSeed = 15150001, kCompositeSeed = 15150002;
const char* const kPlanes[] = {"XY", "ZX", "YZ"};

std::string models_dir() { return std::string(CIRCDIAG_SOURCE_DIR) + "/models"; }

PlaneAxes axes_of(const std::string& plane) {
  PlaneAxes axes{};
  BOOST_REQUIRE(plane_axes(plane, axes));
  return axes;
}

// The recognition of one machine tested in `plane` (what analyze reports).
RecognitionResult recognised(const Machine& xy_machine, const std::string& plane) {
  Trajectory traj;
  CircleTest test;
  std::string error;
  BOOST_REQUIRE_MESSAGE(simulate_machine(machine_in_plane(xy_machine, plane), traj, test, error),
                        error);
  BOOST_REQUIRE(test.plane == plane);
  RecognitionResult r;
  BOOST_REQUIRE_MESSAGE(recognize(traj, test, models_dir(), r, error), error);
  return r;
}

int class_of(const RecognitionResult& r, const std::string& name) {
  for (int k = 0; k < kClassCount; ++k)
    if (r.classes[static_cast<std::size_t>(k)] == name) return k;
  return -1;
}

bool is_screw_class(int k) {
  return class_names()[static_cast<std::size_t>(k)].rfind("cyclic_", 0) == 0;
}

std::string text_of(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

JsonValue json_of(const std::string& path) {
  JsonValue j;
  std::string err;
  BOOST_REQUIRE_MESSAGE(parse_json(text_of(path), j, err), path << ": " << err);
  return j;
}

}  // namespace

BOOST_AUTO_TEST_CASE(classes_are_named_by_the_axis_in_each_role) {
  const auto xy = class_names_in_plane(axes_of("XY"));
  for (int k = 0; k < kClassCount; ++k) BOOST_TEST(xy[k] == class_names()[k]);
  const std::array<std::string, kClassCount> zx{"backlash", "reversal_spike", "cyclic_z",
                                                "cyclic_x", "scale_mismatch"};
  const std::array<std::string, kClassCount> yz{"backlash", "reversal_spike", "cyclic_y",
                                                "cyclic_z", "scale_mismatch"};
  const auto zx_got = class_names_in_plane(axes_of("ZX")),
             yz_got = class_names_in_plane(axes_of("YZ"));
  for (int k = 0; k < kClassCount; ++k) {
    BOOST_TEST(zx_got[k] == zx[k]);
    BOOST_TEST(yz_got[k] == yz[k]);
  }
  // The machine in another plane: X's effects on the first axis, Y's on the second.
  Machine m;
  m.effects["backlash_x"]["um"] = 8;
  m.effects["cyclic_y"]["um"] = 3;
  m.effects["scale_mismatch"]["ppm"] = 40;
  const Machine zx_machine = machine_in_plane(m, "ZX");
  BOOST_TEST(zx_machine.sim.plane == "ZX");
  BOOST_TEST(zx_machine.effects.count("backlash_z") == 1u);
  BOOST_TEST(zx_machine.effects.count("cyclic_x") == 1u);
  BOOST_TEST(zx_machine.effects.count("scale_mismatch") == 1u);
  BOOST_TEST(zx_machine.effects.size() == 3u);
  BOOST_TEST(zx_machine.effects.at("backlash_z").at("um") == 8.0, tt::tolerance(1e-12));
}

// 40 held-out machines per class from the widened ranges (the shipped
// models' ranges), the same machines in the three planes.
BOOST_AUTO_TEST_CASE(single_errors_are_recognised_in_every_plane_as_in_xy) {
  constexpr int kPerClass = 40;
  const std::vector<Machine> machines =
      single_error_machines(kSingleSeed, kPerClass, MachineRanges::widened());
  BOOST_REQUIRE(machines.size() == static_cast<std::size_t>(kClassCount * kPerClass));
  std::vector<RecognitionResult> xy;
  for (const Machine& m : machines) xy.push_back(recognised(m, "XY"));
  auto truth_of = [](const Machine& m) {
    for (int k = 0; k < kClassCount; ++k)
      if (m.truth[static_cast<std::size_t>(k)]) return k;
    return -1;
  };
  int xy_right = 0;
  for (std::size_t i = 0; i < machines.size(); ++i)
    xy_right += xy[i].svm_nearest == class_names()[truth_of(machines[i])];
  for (const char* plane : kPlanes) {
    int right = 0, answered_right = 0, same_answer = 0, unscrewed = 0;
    std::array<int, kClassCount> right_by_class{};
    double max_rbf_difference = 0;
    for (std::size_t i = 0; i < machines.size(); ++i) {
      const int truth = truth_of(machines[i]);
      const RecognitionResult r = recognised(machines[i], plane);
      const std::string want =
          class_names_in_plane(axes_of(plane))[static_cast<std::size_t>(truth)];
      right += r.svm_nearest == want;  // forced: the class the SVM votes for
      answered_right += r.svm_class == want;
      right_by_class[static_cast<std::size_t>(truth)] += r.svm_nearest == want;
      if (!is_screw_class(truth)) {
        // The physics is the XY machine's by role: the same answer, the same outputs.
        ++unscrewed;
        same_answer += class_of(r, r.svm_nearest) == class_of(xy[i], xy[i].svm_nearest);
        for (int k = 0; k < kClassCount; ++k)
          max_rbf_difference = std::max(max_rbf_difference, std::fabs(r.rbf[k] - xy[i].rbf[k]));
      }
    }
    const int cases = static_cast<int>(machines.size());
    std::string row;
    for (int k = 0; k < kClassCount; ++k)
      row +=
          " " + class_names_in_plane(axes_of(plane))[k] + " " + std::to_string(right_by_class[k]);
    BOOST_TEST_MESSAGE(plane << ": SVM right " << right << " / " << cases << " (XY " << xy_right
                             << "), answered right " << answered_right << "; by class" << row
                             << "; RBF off XY by at most " << max_rbf_difference
                             << " outside the screws");
    BOOST_TEST(right >= 0.95 * cases);
    BOOST_TEST(std::abs(right - xy_right) <= 0.03 * cases);
    BOOST_TEST(answered_right >= 0.90 * cases);
    for (int k = 0; k < kClassCount; ++k)
      BOOST_TEST(right_by_class[k] >= 0.85 * kPerClass, plane << " class " << k);
    BOOST_TEST(same_answer == unscrewed);
    BOOST_TEST(max_rbf_difference <= 1e-6);
  }
}

// Composite machines (1 to 4 errors of one severity): the RBF network's
// set of detected classes, exactly right as often as in XY.
BOOST_AUTO_TEST_CASE(composite_errors_are_detected_in_every_plane_as_in_xy) {
  const std::vector<Machine> machines =
      composite_machines(kCompositeSeed, 120, MachineRanges::widened());
  std::array<int, 3> exact{};
  for (std::size_t p = 0; p < 3; ++p) {
    for (const Machine& m : machines) {
      const RecognitionResult r = recognised(m, kPlanes[p]);
      ClassSet got{};
      for (int k = 0; k < kClassCount; ++k) got[k] = r.rbf[k] >= kRbfThreshold;
      exact[p] += got == m.truth;
      // Each detected class is named for the plane.
      for (const std::string& d : r.detected) BOOST_TEST(class_of(r, d) >= 0, d);
    }
    BOOST_TEST_MESSAGE(kPlanes[p] << ": RBF exact " << exact[p] << " / " << machines.size());
  }
  const double cases = static_cast<double>(machines.size());
  BOOST_TEST(exact[0] >= 0.30 * cases);
  for (std::size_t p = 1; p < 3; ++p)
    BOOST_TEST(std::abs(exact[p] - exact[0]) <= 0.06 * cases, kPlanes[p]);
}

// G18 seen from +Y turns from +Z towards +X: a ZX capture in machine
// column order (x, y, z) with `# plane: ZX` is read Z first, so a screw
// error of Z is the first axis's class, named cyclic_z, and X's is
// cyclic_x; were the handedness flipped (X taken first), the names would
// swap. Through the command line, as a user runs it.
BOOST_AUTO_TEST_CASE(g18_handedness_cannot_swap_the_screw_classes) {
  std::filesystem::create_directories(kDir);
  struct Case {
    const char* inject;
    const char* want;
  };
  for (const Case& c : {Case{"cyclic_z=4,cyclic_z.pitch_mm=8", "cyclic_z"},
                        Case{"cyclic_x=4,cyclic_x.pitch_mm=8", "cyclic_x"}}) {
    SimOptions o;
    o.plane = "ZX";
    o.seed = 21;
    EffectValues values;
    std::string err;
    BOOST_REQUIRE(parse_effect_values(c.inject, values, err));
    Trajectory zx;
    BOOST_REQUIRE_MESSAGE(simulate(o, values, zx, err), err);
    std::ostringstream csv;
    csv << "# plane: ZX\nt,x_cmd,y_cmd,z_cmd,x_fb,y_fb,z_fb\n";
    csv.precision(10);
    for (std::size_t k = 0; k < zx.size(); ++k)
      csv << zx.t_s[k] << "," << zx.y_cmd_mm[k] << ",12.5," << zx.x_cmd_mm[k] << ","
          << zx.y_fb_mm[k] << ",12.5," << zx.x_fb_mm[k] << "\n";
    const std::string path = kDir + "/g18-" + c.want + ".csv",
                      json = kDir + "/g18-" + c.want + ".json";
    {
      std::ofstream out(path);
      out << csv.str();
    }
    const Outcome a = run_cli(kDir, "analyze " + path + " --json " + json);
    BOOST_REQUIRE_MESSAGE(a.exit_code == 0, a.err);
    const JsonValue j = json_of(json);
    BOOST_TEST(j.find("recognition_skipped") == nullptr);
    const JsonValue* rec = j.find("recognition");
    BOOST_REQUIRE(rec);
    BOOST_TEST(rec->find("svm")->string_or("class", "") == c.want);
    const JsonValue* rbf = rec->find("rbf");
    BOOST_REQUIRE(rbf);
    BOOST_TEST(rbf->members.size() == 5u);
    BOOST_TEST(rbf->find("cyclic_y") == nullptr);  // no Y in a ZX test
    const std::string other = std::string(c.want) == "cyclic_z" ? "cyclic_x" : "cyclic_z";
    BOOST_TEST(rbf->number_or(c.want, -1) >= kRbfThreshold);
    BOOST_TEST(rbf->number_or(other, 2) < kRbfThreshold);
    bool detected = false;
    for (const JsonValue& d : rec->find("detected")->items) detected = detected || d.text == c.want;
    BOOST_TEST(detected);
  }
}

// YZ (G19): Y first, Z second, through `circdiag simulate --plane YZ`.
BOOST_AUTO_TEST_CASE(yz_names_the_screw_classes_y_and_z) {
  std::filesystem::create_directories(kDir);
  for (const char* axis : {"y", "z"}) {
    const std::string name = std::string("cyclic_") + axis;
    const std::string csv = kDir + "/yz-" + name + ".csv", json = kDir + "/yz-" + name + ".json";
    const Outcome s = run_cli(kDir, "simulate --plane YZ --inject " + name + "=4," + name +
                                        ".pitch_mm=8 --seed 22 -o " + csv);
    BOOST_REQUIRE_MESSAGE(s.exit_code == 0, s.err);
    const Outcome a = run_cli(kDir, "analyze " + csv + " --json " + json);
    BOOST_REQUIRE_MESSAGE(a.exit_code == 0, a.err);
    const JsonValue j = json_of(json);
    const JsonValue* rec = j.find("recognition");
    BOOST_REQUIRE(rec);
    BOOST_TEST(rec->find("svm")->string_or("class", "") == name);
    BOOST_TEST(rec->find("rbf")->find("cyclic_x") == nullptr);
    BOOST_TEST(rec->find("rbf")->number_or(name, -1) >= kRbfThreshold);
  }
}

// A partial arc does not cover the 16 sectors: no recognition, and why.
BOOST_AUTO_TEST_CASE(a_partial_arc_says_why_it_has_no_recognition) {
  std::filesystem::create_directories(kDir);
  for (const char* plane : kPlanes) {
    const std::string csv = kDir + "/arc-" + plane + ".csv",
                      json = kDir + "/arc-" + plane + ".json";
    const Outcome s = run_cli(
        kDir, std::string("simulate --plane ") + plane + " --arc -20:220 --seed 23 -o " + csv);
    BOOST_REQUIRE_MESSAGE(s.exit_code == 0, s.err);
    const Outcome a = run_cli(kDir, "analyze " + csv + " --json " + json);
    BOOST_REQUIRE_MESSAGE(a.exit_code == 0, a.err);
    const JsonValue j = json_of(json);
    BOOST_TEST(j.find("recognition") == nullptr);
    BOOST_TEST(!j.string_or("recognition_skipped", "").empty(), plane);
  }
  TestArc arc;
  arc.start_deg = -20;
  arc.arc_deg = 220;
  BOOST_TEST(!covers_every_sector(arc));
  BOOST_TEST(sectors_covered(arc) == 8);  // 0-22.5 ... 157.5-180 lie whole in -20..200
  arc.arc_deg = 360;
  BOOST_TEST(covers_every_sector(arc));
  BOOST_TEST(sectors_covered(arc) == 16);
}
