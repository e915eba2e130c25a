// Traces from elsewhere (issue 15, DESIGN.md "Planes, arcs and traces"):
// header lines, columns found by name, a measured-only and a radial-only
// trace analysed with what they cannot see named, and broken headers
// refused with one line and nothing written. Real files through the real
// command line where a user would use it.
#define BOOST_TEST_MODULE traces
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
#include "sim_machine.h"
#include "simulator.h"
#include "trajectory.h"

using namespace circdiag;
namespace bdata = boost::unit_test::data;
namespace tt = boost::test_tools;

namespace {

const std::string kDir = "traces_files";
constexpr double kPi = 3.14159265358979323846;

// A machine with backlash on X and a squareness error, R 50 mm at 1000 mm/min.
const Trajectory& machine() {
  static const Trajectory traj = [] {
    SimOptions o;
    o.seed = 11;
    return simulated_machine("backlash_x=8,squareness=20", o);
  }();
  return traj;
}

// The machine's measured positions only, as an instrument's export.
std::string measured_only_text() {
  const Trajectory& t = machine();
  std::ostringstream s;
  s.precision(10);
  s << "# exported by another control\n# plane: XY\n# centre: 0 0\n# radius: 50 mm\n# source: instrument\nt,y_fb,x_fb\n";
  for (std::size_t i = 0; i < t.size(); ++i) s << t.t_s[i] << "," << t.y_fb_mm[i] << "," << t.x_fb_mm[i] << "\n";
  return s.str();
}

// The machine's radial deviation by angle, as a ballbar gives it.
std::string radial_only_text(bool with_radius) {
  const Trajectory& t = machine();
  std::ostringstream s;
  s.precision(10);
  if (with_radius) s << "# radius: 50\n";
  s << "# feed: 1000\nt,angle_deg,dr_um\n";
  for (std::size_t i = 0; i < t.size(); ++i)
    s << t.t_s[i] << "," << std::atan2(t.y_fb_mm[i], t.x_fb_mm[i]) * 180 / kPi << ","
      << (std::hypot(t.x_fb_mm[i], t.y_fb_mm[i]) - 50) * 1000 << "\n";
  return s.str();
}

AnalysisResult analysed_text(const std::string& text) {
  Trajectory traj;
  std::string err;
  BOOST_REQUIRE_MESSAGE(parse_trajectory(text, traj, err), err);
  AnalysisResult r;
  BOOST_REQUIRE_MESSAGE(analyze(traj, AnalysisOptions{}, r, err), err);
  return r;
}

void write(const std::string& name, const std::string& content) { std::ofstream(kDir + "/" + name) << content; }

// 200 rows of a circle in the columns a header names (values only matter
// where the header is good).
std::string with_header(const std::string& header_lines) {
  std::ostringstream s;
  s << header_lines;
  const std::size_t last_line = header_lines.rfind('\n', header_lines.size() - 2);
  const std::string names = header_lines.substr(last_line == std::string::npos ? 0 : last_line + 1);
  const std::size_t columns = static_cast<std::size_t>(std::count(names.begin(), names.end(), ',')) + 1;
  for (int i = 0; i < 200; ++i) {
    for (std::size_t c = 0; c < columns; ++c) s << (c ? "," : "") << (c == 0 ? i * 0.001 : std::sin(i * 0.03 + c));
    s << "\n";
  }
  return s.str();
}

struct Files {
  Files() {
    std::filesystem::create_directories(kDir);
    write("radial_no_radius.csv", radial_only_text(false));
    write("axis_twice.csv", with_header("t,x_cmd,x_cmd,x_fb,y_fb\n"));
    write("unknown_axis.csv", with_header("t,x_cmd,w_cmd,x_fb,w_fb\n"));
    write("fb_twice.csv", with_header("t,x_cmd,y_cmd,x_fb,x_fb\n"));
    write("measured_no_centre.csv", with_header("# radius: 50\nt,x_fb,y_fb\n"));
    write("bad_radius.csv", with_header("# radius: fifty\nt,x_cmd,y_cmd,x_fb,y_fb\n"));
    write("three_axes_no_plane.csv", with_header("t,x_cmd,y_cmd,z_cmd,x_fb,y_fb,z_fb\n"));
  }
};

}  // namespace

BOOST_TEST_GLOBAL_FIXTURE(Files);

BOOST_AUTO_TEST_CASE(header_lines_are_read_and_unknown_keys_ignored) {
  Trajectory t;
  std::string err;
  const std::string text =
      "# plane: XY\n# centre: 12.5, -3\n# radius: 25\n# feed: 2000 mm/min\n# source: scale\n"
      "# machine: mill-3\n# time: 2026-12-15T08:00:00Z\n# diameter_mode: false\n# operator: Anna\n"
      "# a plain comment\nx_fb,t,y_cmd,y_fb,x_cmd\n3,0.5,2,4,1\n7,0.6,6,8,5\n";
  BOOST_REQUIRE_MESSAGE(parse_trajectory(text, t, err), err);
  BOOST_TEST(t.header.plane == "XY");
  BOOST_TEST(t.header.has_centre);
  BOOST_TEST(t.header.centre_mm[0] == 12.5, tt::tolerance(1e-12));
  BOOST_TEST(t.header.centre_mm[1] == -3.0, tt::tolerance(1e-12));
  BOOST_TEST(t.header.radius_mm == 25.0, tt::tolerance(1e-12));
  BOOST_TEST(t.header.feed_mm_min == 2000.0, tt::tolerance(1e-12));
  BOOST_TEST(t.header.source == "scale");
  BOOST_TEST(t.header.machine == "mill-3");
  BOOST_TEST(t.header.time == "2026-12-15T08:00:00Z");
  BOOST_TEST(!t.header.diameter_mode);
  BOOST_TEST((t.kind == TraceKind::commanded));
  // Columns by name, in any order.
  BOOST_TEST(t.x_cmd_mm[1] == 5.0, tt::tolerance(1e-12));
  BOOST_TEST(t.y_fb_mm[0] == 4.0, tt::tolerance(1e-12));
}

// A ZX capture is read into the plane's (first, second) order: Z first.
BOOST_AUTO_TEST_CASE(zx_columns_are_read_in_the_planes_order) {
  Trajectory t;
  std::string err;
  BOOST_REQUIRE_MESSAGE(parse_trajectory("t,x_cmd,z_cmd,x_fb,z_fb\n0.1,1,2,3,4\n0.2,5,6,7,8\n", t, err), err);
  BOOST_TEST(t.plane == "ZX");
  BOOST_TEST(t.axes[0] == 'z');
  BOOST_TEST(t.axes[1] == 'x');
  BOOST_TEST(t.x_cmd_mm[0] == 2.0, tt::tolerance(1e-12));  // z_cmd
  BOOST_TEST(t.y_fb_mm[1] == 7.0, tt::tolerance(1e-12));   // x_fb
  // A three-axis capture names its plane.
  BOOST_REQUIRE_MESSAGE(parse_trajectory("# plane: YZ\nt,x_cmd,y_cmd,z_cmd,x_fb,y_fb,z_fb\n0.1,1,2,3,4,5,6\n", t, err), err);
  BOOST_TEST(t.plane == "YZ");
  BOOST_TEST(t.x_cmd_mm[0] == 2.0, tt::tolerance(1e-12));  // y_cmd
  BOOST_TEST(t.y_fb_mm[0] == 6.0, tt::tolerance(1e-12));   // z_fb
}

BOOST_AUTO_TEST_CASE(measured_only_trace_recovers_what_it_can_see) {
  const AnalysisResult r = analysed_text(measured_only_text());
  BOOST_TEST(r.test.radius_mm == 50.0, tt::tolerance(1e-6));
  BOOST_TEST(r.test.feed_mm_min == 1000.0, tt::tolerance(0.01));
  BOOST_TEST(value(r, "backlash_x") == 8.0, tt::tolerance(0.15));
  BOOST_TEST(value(r, "squareness") == 20.0, tt::tolerance(0.15));
  BOOST_TEST(listed(r, "servo_mismatch"));
  BOOST_TEST(!fitted_value(r, "servo_mismatch").has_value());
}

BOOST_AUTO_TEST_CASE(radial_only_trace_recovers_what_it_can_see) {
  const AnalysisResult r = analysed_text(radial_only_text(true));
  BOOST_TEST(r.test.radius_mm == 50.0, tt::tolerance(1e-6));
  BOOST_REQUIRE(r.test.runs.size() == 2u);  // told apart by the sign of the angle's change
  BOOST_TEST(value(r, "backlash_x") == 8.0, tt::tolerance(0.15));
  BOOST_TEST(value(r, "squareness") == 20.0, tt::tolerance(0.15));
  BOOST_TEST(listed(r, "servo_mismatch"));
  // The same machine's ISO 230-4 circularity, seen through its radial deviation only.
  const AnalysisResult full = [] {
    AnalysisResult a;
    std::string err;
    BOOST_REQUIRE_MESSAGE(analyze(machine(), AnalysisOptions{}, a, err), err);
    return a;
  }();
  BOOST_TEST(r.iso.G_bidirectional_um == full.iso.G_bidirectional_um, tt::tolerance(0.03));
}

struct BadTrace {
  const char* name;
  const char* file;
};
const BadTrace kBad[] = {
    {"radial-only trace without a radius", "radial_no_radius.csv"},
    {"header naming x_cmd twice", "axis_twice.csv"},
    {"header naming x_fb twice", "fb_twice.csv"},
    {"header naming an unknown axis", "unknown_axis.csv"},
    {"measured-only trace without a centre", "measured_no_centre.csv"},
    {"header line with a bad radius", "bad_radius.csv"},
    {"three axes and no plane", "three_axes_no_plane.csv"},
};

BOOST_DATA_TEST_CASE(bad_trace_gives_exit_2_one_line_and_writes_nothing,
                     bdata::xrange(sizeof kBad / sizeof kBad[0]), i) {
  const std::string json = kDir + "/out.json", err_path = kDir + "/stderr.txt";
  std::filesystem::remove(json);
  const std::string cmd = std::string(CIRCDIAG_BINARY) + " analyze " + kDir + "/" + kBad[i].file + " --json " + json +
                          " > /dev/null 2> " + err_path;
  const int status = std::system(cmd.c_str());
  std::ifstream in(err_path);
  std::stringstream ss;
  ss << in.rdbuf();
  const std::string err = ss.str();
  BOOST_TEST_MESSAGE(kBad[i].name << ": " << err);
  BOOST_TEST((WIFEXITED(status) && WEXITSTATUS(status) == 2), kBad[i].name);
  BOOST_TEST(std::count(err.begin(), err.end(), '\n') == 1, kBad[i].name << ": " << err);
  BOOST_TEST(!std::filesystem::exists(json), kBad[i].name);
}
