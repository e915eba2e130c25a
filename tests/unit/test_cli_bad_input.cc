// Bad input through the real command line: exit code 2 and one clear line
// on stderr, never a crash, for every kind of broken file a user may have.
#define BOOST_TEST_MODULE cli_bad_input
#include <sys/wait.h>

#include <boost/test/data/test_case.hpp>
#include <boost/test/unit_test.hpp>
#include <cstdlib>
#include <fstream>
#include <sstream>

#include "json_read.h"
#include "simulator.h"
#include "trajectory.h"
#include "cli_run.h"

using namespace circdiag;
namespace bdata = boost::unit_test::data;

namespace {

const std::string kDir = "cli_bad_input_files";

Outcome run(const std::string& args) { return run_cli(kDir, args); }

void write(const std::string& name, const std::string& content) {
  std::ofstream(kDir + "/" + name, std::ios::binary) << content;
}

// `columns` rewrites a row's positions (x_cmd, y_cmd, x_fb, y_fb) as a
// wrongly wired capture would hold them.
std::string sim_csv(std::size_t keep_rows, void (*columns)(double*) = nullptr) {
  Trajectory t;
  std::string err;
  SimOptions o;
  o.radius_mm = 10;
  o.feed_mm_min = 2000;
  simulate(o, {}, t, err);
  std::ostringstream s;
  s << "t,x_cmd,y_cmd,x_fb,y_fb\n";
  for (std::size_t i = 0; i < t.size() && i < keep_rows; ++i) {
    double p[4] = {t.x_cmd_mm[i], t.y_cmd_mm[i], t.x_fb_mm[i], t.y_fb_mm[i]};
    if (columns) columns(p);
    s << t.t_s[i] << "," << p[0] << "," << p[1] << "," << p[2] << "," << p[3] << "\n";
  }
  return s.str();
}

struct Setup {
  Setup() {
    std::system(("mkdir -p " + kDir).c_str());
    write("empty.csv", "");
    write("header_only.csv", "t,x_cmd,y_cmd,x_fb,y_fb\n");
    write("missing_column.csv", "t,x_cmd,y_cmd,x_fb\n0,1,2,3\n");
    write("nan.csv", "t,x_cmd,y_cmd,x_fb,y_fb\n0,1,2,3,4\n0.001,1,2,nan,4\n");
    write("unsorted.csv", "t,x_cmd,y_cmd,x_fb,y_fb\n0,1,2,3,4\n0.002,1,2,3,4\n0.001,1,2,3,4\n");
    std::string garbage(4096, '\0');
    for (std::size_t i = 0; i < garbage.size(); ++i) garbage[i] = static_cast<char>((i * 7919 + 13) % 256);
    write("garbage.bin", garbage);
    write("long_line.csv", "t,x_cmd,y_cmd,x_fb,y_fb\n" + std::string(10 * 1024 * 1024, '1') + "\n");
    std::string full = sim_csv(1u << 30);
    std::size_t rows = static_cast<std::size_t>(std::count(full.begin(), full.end(), '\n'));
    write("partial.csv", sim_csv(rows / 4));       // stops inside the CCW circle
    write("single_run.csv", sim_csv(rows * 55 / 100));  // CCW complete, CW cut
    write("good.csv", full);
    write("echo.csv", sim_csv(rows, [](double* p) {
      p[2] = p[0];
      p[3] = p[1];
    }));  // stepgen position-fb
    // The servo lag's radius loss of good.csv is 22 um, its backlash about 0 (limit 5).
    write("tight.ini", "[CIRCDIAG]\nCIRCULARITY_UM = 0.5\nEFFECT_MAX = radius=10, backlash_x=5\n"
                       "MEASURED_BY = linear-scale\n");
    write("loose.ini", "[CIRCDIAG]\nCIRCULARITY_UM = 500\n");
    write("blind.ini", "[CIRCDIAG]\nCIRCULARITY_UM = 10\nEFFECT_MAX = backlash_x=3\n");  // joint feedback
    write("bad_tolerance.ini", "[CIRCDIAG]\nCIRCULARITY_UM = tight\n");
    write("y_is_x.csv", sim_csv(rows, [](double* p) { p[3] = p[2]; }));            // y_fb holds X
  }
};

struct BadCase {
  const char* name;
  const char* args;
};
const BadCase kBad[] = {
    {"empty file", "analyze cli_bad_input_files/empty.csv"},
    {"header only", "analyze cli_bad_input_files/header_only.csv"},
    {"missing column", "analyze cli_bad_input_files/missing_column.csv"},
    {"NaN", "analyze cli_bad_input_files/nan.csv"},
    {"unsorted time", "analyze cli_bad_input_files/unsorted.csv"},
    {"binary garbage", "analyze cli_bad_input_files/garbage.bin"},
    {"10 MB line", "analyze cli_bad_input_files/long_line.csv"},
    {"partial circle", "analyze cli_bad_input_files/partial.csv"},
    {"single run", "fit cli_bad_input_files/single_run.csv --effects center,backlash_x"},
    {"no such file", "analyze cli_bad_input_files/does_not_exist.csv"},
    {"unknown effect", "fit cli_bad_input_files/good.csv --effects center,no_such_effect"},
    {"bad inject", "simulate --radius 50 --feed 1000 --inject backlash_x=abc -o cli_bad_input_files/x.csv"},
    {"negative radius", "simulate --radius -5 --feed 1000 -o cli_bad_input_files/x.csv"},
    {"unknown option", "analyze cli_bad_input_files/good.csv --frobnicate 3"},
    {"unknown verb", "frobnicate"},
    {"feedback is the command", "analyze cli_bad_input_files/echo.csv"},
    {"y_fb holds X", "analyze cli_bad_input_files/y_is_x.csv"},
    {"another radius", "analyze cli_bad_input_files/good.csv --test-radius-mm 12"},
    {"another feed", "fit cli_bad_input_files/good.csv --effects center --test-feed-mm-min 2500"},
    {"bad INI tolerance", "analyze cli_bad_input_files/good.csv --ini cli_bad_input_files/bad_tolerance.ini"},
    {"INI limit the source cannot see", "analyze cli_bad_input_files/good.csv --ini cli_bad_input_files/blind.ini"},
    {"no such INI", "analyze cli_bad_input_files/good.csv --ini cli_bad_input_files/none.ini"},
};

// The checks before the analysis (algo/capture_checks.h) say which fault of
// circle_diag's vocabulary the capture has, and the column or option to look at.
struct CheckedCase {
  const char* args;
  const char* fault;
  const char* names;
};
const CheckedCase kChecked[] = {
    {"analyze cli_bad_input_files/echo.csv", "(cannot-judge)", "column x_fb"},
    {"analyze cli_bad_input_files/y_is_x.csv", "(wrong-wiring)", "column y_fb"},
    {"analyze cli_bad_input_files/good.csv --test-radius-mm 12", "(test-mismatch)", "radius 10.000 mm"},
    {"analyze cli_bad_input_files/good.csv --test-feed-mm-min 2500", "(test-mismatch)", "feed is 2000 mm/min"},
};

}  // namespace

BOOST_TEST_GLOBAL_FIXTURE(Setup);

BOOST_DATA_TEST_CASE(bad_input_gives_exit_2_and_one_line, bdata::xrange(sizeof kBad / sizeof kBad[0]), i) {
  const BadCase& c = kBad[i];
  Outcome o = run(c.args);
  BOOST_TEST_MESSAGE(c.name << ": exit " << o.exit_code << ", " << o.err);
  BOOST_TEST(o.exit_code == 2, c.name << ": exit " << o.exit_code);
  std::size_t lines = static_cast<std::size_t>(std::count(o.err.begin(), o.err.end(), '\n'));
  BOOST_TEST(lines == 1u, c.name << ": stderr has " << lines << " lines: " << o.err);
  BOOST_TEST(o.err.size() > 10u);
  BOOST_TEST(o.err.size() < 400u);
}

BOOST_AUTO_TEST_CASE(good_file_passes_and_writes_json) {
  Outcome o = run("analyze cli_bad_input_files/good.csv --json cli_bad_input_files/good.json");
  BOOST_TEST(o.exit_code == 0, o.err);
  std::ifstream in(kDir + "/good.json");
  std::stringstream ss;
  ss << in.rdbuf();
  BOOST_TEST(ss.str().find("\"verdict\"") != std::string::npos);
}

BOOST_DATA_TEST_CASE(checks_before_the_analysis_name_the_fault, bdata::xrange(sizeof kChecked / sizeof kChecked[0]),
                     i) {
  const CheckedCase& c = kChecked[i];
  Outcome o = run(c.args);
  BOOST_TEST(o.exit_code == 2, c.args << ": exit " << o.exit_code);
  BOOST_TEST(o.err.find(c.fault) != std::string::npos, o.err);
  BOOST_TEST(o.err.find(c.names) != std::string::npos, o.err);
}

BOOST_AUTO_TEST_CASE(the_configured_test_passes_its_checks) {
  Outcome o = run("analyze cli_bad_input_files/good.csv --test-radius-mm 10 --test-feed-mm-min 2000");
  BOOST_TEST(o.exit_code == 0, o.err);
}

// --ini: the verdict with the machine's [CIRCDIAG] policy, as circle_diag gives it.
BOOST_AUTO_TEST_CASE(the_machines_policy_judges_the_refit) {
  auto verdict = [](const std::string& options) {
    Outcome o = run("analyze cli_bad_input_files/good.csv --json cli_bad_input_files/policy.json " + options);
    BOOST_TEST(o.exit_code == 0, o.err);
    std::ifstream in(kDir + "/policy.json");
    std::stringstream ss;
    ss << in.rdbuf();
    JsonValue doc;
    std::string err;
    BOOST_TEST_REQUIRE(parse_json(ss.str(), doc, err), err);
    const JsonValue* v = doc.find("verdict");
    BOOST_TEST_REQUIRE(v);
    return *v;
  };
  const JsonValue tight = verdict("--ini cli_bad_input_files/tight.ini");
  BOOST_TEST(tight.string_or("fault", "") == "out-of-tolerance");
  BOOST_TEST(tight.find("reasons")->items.size() == 2u);  // circularity and radius; backlash_x within 5
  const JsonValue loose = verdict("--ini cli_bad_input_files/loose.ini");
  BOOST_TEST(loose.string_or("fault", "") == "none");
  // An option given on the command line wins over the INI.
  const JsonValue wider = verdict("--ini cli_bad_input_files/tight.ini --tol-circularity 500");
  BOOST_TEST(wider.find("reasons")->items.size() == 1u);
}
