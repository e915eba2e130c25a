// The image path (draw the error circle, read it back: denoise, one trace,
// binarise, thinning, Z_i and C) against the sample path, on simulated
// machines; and `circdiag image` on a drawing and on a trajectory.
//
// Stated tolerance (measured on 100 machines x 2 runs: largest differences
// 0.022 in R_i and 0.069 in cnt(i), means 0.008 and 0.011):
//   |R_i(image) - R_i(samples)| <= 0.03, |cnt_i(image) - cnt_i(samples)| <= 0.08.
#define BOOST_TEST_MODULE recognition_image
#include <boost/test/unit_test.hpp>

#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "recognition/classifiers.h"
#include "recognition/image.h"
#include "recognition/recognize.h"
#include "recognition/training.h"

using namespace circdiag;
using namespace circdiag::recognition;

namespace {
constexpr double kRadiusTolerance = 0.03, kCountTolerance = 0.08;

std::string temp_dir() {
  char tmpl[] = "/tmp/circdiag-rec-image-XXXXXX";
  char* d = mkdtemp(tmpl);
  BOOST_REQUIRE(d != nullptr);
  return d;
}

int run(const std::string& cmd, std::string& stdout_text) {
  std::string full = cmd + " 2>/dev/null";
  FILE* p = popen(full.c_str(), "r");
  BOOST_REQUIRE(p != nullptr);
  char buf[4096];
  stdout_text.clear();
  std::size_t n;
  while ((n = fread(buf, 1, sizeof buf, p)) > 0) stdout_text.append(buf, n);
  int status = pclose(p);
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

// The class the SVM line names ("backlash", or "unknown"), without its confidence.
std::string svm_line(const std::string& text) {
  std::istringstream in(text);
  std::string line;
  while (std::getline(in, line))
    if (line.rfind("SVM", 0) == 0) {
      std::istringstream words(line.substr(line.find(':') + 1));
      std::string cls;
      words >> cls;
      return cls;
    }
  return "";
}
}  // namespace

BOOST_AUTO_TEST_CASE(image_path_agrees_with_sample_path) {
  std::vector<Machine> machines = single_error_machines(31337, 2);
  std::vector<Machine> comp = composite_machines(31338, 4);
  machines.insert(machines.end(), comp.begin(), comp.end());
  Models models;
  std::string error;
  bool have_models = load_models(default_model_dir(), models, error);
  BOOST_TEST_MESSAGE("models: " << (have_models ? default_model_dir() : error));
  double worst_r = 0, worst_c = 0;
  for (const Machine& m : machines) {
    Trajectory traj;
    CircleTest test;
    BOOST_REQUIRE_MESSAGE(simulate_machine(m, traj, test, error), error);
    RunFeatures samples;
    BOOST_REQUIRE_MESSAGE(features_from_test(test, samples, error), error);
    RenderedCircle rc;
    BOOST_REQUIRE_MESSAGE(render_error_circle(test, rc, error), error);
    for (TraceColour c : {TraceColour::red, TraceColour::blue}) {
      ImageTrace it;
      FeatureVector f;
      BOOST_REQUIRE_MESSAGE(read_trace(rc.image, c, it, error), error);
      BOOST_REQUIRE_MESSAGE(features_from_image(it, rc.um_per_px, feature_settings(), f, nullptr, error), error);
      const FeatureVector& s = c == TraceColour::red ? samples.cw : samples.ccw;
      FeatureAgreement a = compare_features(f, s);
      worst_r = std::max(worst_r, a.max_radius_diff);
      worst_c = std::max(worst_c, a.max_count_diff);
      BOOST_TEST(a.max_radius_diff <= kRadiusTolerance, m.describe() << " " << trace_colour_name(c));
      BOOST_TEST(a.max_count_diff <= kCountTolerance, m.describe() << " " << trace_colour_name(c));
      // Single-error machines: the SVM says the same from either path.
      int n_errors = 0;
      for (bool b : m.truth) n_errors += b;
      if (have_models && c == TraceColour::red && n_errors == 1)
        BOOST_TEST(models.svm.predict(f) == models.svm.predict(s), m.describe());
    }
  }
  BOOST_TEST_MESSAGE("largest image-vs-samples difference: R_i " << worst_r << ", cnt(i) " << worst_c);
}

BOOST_AUTO_TEST_CASE(dark_trace_on_grey_picture) {
  // One run drawn alone, the picture turned to grey: the `dark` selection
  // (Otsu) finds the trace; the grid, circle and caption do not spoil it.
  Machine m = single_error_machines(4242, 1)[1];  // a reversal-spike machine
  Trajectory traj;
  CircleTest test;
  std::string error;
  BOOST_REQUIRE(simulate_machine(m, traj, test, error));
  ErrorTrace cw;
  BOOST_REQUIRE(trace_from_run(test, static_cast<std::size_t>(find_run(test, Direction::cw)), cw, error));
  RenderedCircle rc;
  BOOST_REQUIRE(render_traces({cw}, test.radius_mm, rc, error));
  cv::Mat grey;
  cv::cvtColor(rc.image, grey, cv::COLOR_BGR2GRAY);
  ImageTrace it;
  BOOST_REQUIRE_MESSAGE(read_trace(grey, TraceColour::automatic, it, error), error);
  BOOST_TEST(std::string(trace_colour_name(it.colour)) == "dark");
  FeatureVector f, s;
  BOOST_REQUIRE(features_from_image(it, rc.um_per_px, feature_settings(), f, nullptr, error));
  BOOST_REQUIRE(features_from_trace(cw, feature_settings(), s, nullptr, error));
  FeatureAgreement a = compare_features(f, s);
  BOOST_TEST(a.max_radius_diff <= kRadiusTolerance);
  BOOST_TEST(a.max_count_diff <= kCountTolerance);
}

BOOST_AUTO_TEST_CASE(cli_image_on_drawing_and_trajectory) {
  const std::string dir = temp_dir();
  Machine m = single_error_machines(5151, 1)[0];  // backlash
  Trajectory traj;
  CircleTest test;
  std::string error;
  BOOST_REQUIRE(simulate_machine(m, traj, test, error));
  const std::string csv = dir + "/run.csv", png = dir + "/circle.png";
  BOOST_REQUIRE(write_trajectory_csv(csv, traj, error));
  const std::string bin = CIRCDIAG_BINARY, models = " --models " + std::string(CIRCDIAG_SOURCE_DIR) + "/models";
  std::string text;
  BOOST_TEST(run(bin + " image " + csv + " --render " + png + models, text) == 0);
  std::string from_samples = svm_line(text);
  BOOST_TEST(from_samples == "backlash");
  RenderedCircle rc;
  BOOST_REQUIRE(render_error_circle(test, rc, error));
  char args[256];
  std::snprintf(args, sizeof args, " --radius %.6g --scale %.9g", test.radius_mm, rc.um_per_px);
  BOOST_TEST(run(bin + " image " + png + args + models, text) == 0);
  BOOST_TEST(svm_line(text) == from_samples);
  BOOST_TEST_MESSAGE(from_samples);
  // Bad input: exit 2.
  BOOST_TEST(run(bin + " image " + png + models, text) == 2);               // no --radius/--scale
  BOOST_TEST(run(bin + " image " + csv + ".png" + args + models, text) == 2);  // missing file
  std::ofstream(dir + "/junk.png") << "not a picture";
  BOOST_TEST(run(bin + " image " + dir + "/junk.png" + args + models, text) == 2);
  std::system(("rm -rf " + dir).c_str());
}
