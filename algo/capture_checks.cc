#include "capture_checks.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <vector>

namespace circdiag {
namespace {

double stddev(const std::vector<double>& v) {
  if (v.size() < 2) return 0;
  double mean = 0, sq = 0;
  for (double x : v) mean += x;
  mean /= static_cast<double>(v.size());
  for (double x : v) sq += (x - mean) * (x - mean);
  return std::sqrt(sq / static_cast<double>(v.size()));
}

CheckOutcome refused(Fault f, const char* text) { return CheckOutcome{f, text}; }

// A measured position that is the command itself (a stepgen's position-fb
// counts the steps it was told to make): no error can show, the verdict is
// "cannot judge", never ok.
CheckOutcome echoes_command(const Trajectory& traj, const CaptureExpectations& c) {
  const std::size_t n = traj.size();
  if (n < 200) return {};
  double worst = 0;
  for (std::size_t i = 0; i < n; ++i)
    worst = std::max({worst, std::fabs(traj.x_fb_mm[i] - traj.x_cmd_mm[i]),
                      std::fabs(traj.y_fb_mm[i] - traj.y_cmd_mm[i])});
  if (worst > c.echo_tolerance_mm) return {};
  char b[400];
  std::snprintf(b, sizeof b,
                "cannot judge: the measured positions (%s, %s) never differ from the command by "
                "more than %.2g um "
                "over the whole test - they are the command itself (a stepper's stepgen "
                "position-fb, or a loopback): "
                "measure with a linear scale or an instrument",
                c.from_ini ? c.x_meas_signal.c_str() : ("column " + std::string(1, traj.axes[0]) + "_fb").c_str(),
                c.from_ini ? c.y_meas_signal.c_str() : ("column " + std::string(1, traj.axes[1]) + "_fb").c_str(),
                worst * 1000);
  return refused(Fault::cannot_judge, b);
}

// A capture wired to the wrong joints or signals: the commanded X or Y does
// not move (X_JOINT/Y_JOINT name another joint), X and Y are the same joint,
// or a measured position does not follow its command (X_MEAS_SIGNAL or
// Y_MEAS_SIGNAL carries another axis, a fixed value, or other units). The
// servo lag of a real test leaves the measurement within a few % of the
// commanded motion; these are off by tens of %.
CheckOutcome wiring_fault(const Trajectory& traj, const CaptureExpectations& c) {
  const std::size_t n = traj.size();
  if (n < 200) return {};  // too short to tell (a partial test reports itself)
  const double sx = stddev(traj.x_cmd_mm), sy = stddev(traj.y_cmd_mm);
  const double larger = std::max(sx, sy);
  if (larger < 0.1) return {};  // nothing moved: not a circle test, said by the analysis
  char b[400];
  // The plane's first and second axis (x_* and y_* of the trajectory), as names and column stems.
  const char up[2] = {static_cast<char>(std::toupper(static_cast<unsigned char>(traj.axes[0]))),
                      static_cast<char>(std::toupper(static_cast<unsigned char>(traj.axes[1])))};
  const std::string name[2] = {std::string(1, up[0]), std::string(1, up[1])};
  const std::string cmd_col[2] = {std::string(1, traj.axes[0]) + "_cmd", std::string(1, traj.axes[1]) + "_cmd"};
  if (n >= 1000 && std::min(sx, sy) < 0.02 * larger) {
    const bool x_still = sx < sy;
    if (!c.from_ini) {
      std::snprintf(b, sizeof b,
                    "the commanded %s (column %s) hardly moves during the test (%.3f mm rms, %s "
                    "%.3f mm): the "
                    "column holds another joint",
                    name[x_still ? 0 : 1].c_str(), cmd_col[x_still ? 0 : 1].c_str(), std::min(sx, sy),
                    name[x_still ? 1 : 0].c_str(), larger);
      return refused(Fault::wrong_wiring, b);
    }
    std::snprintf(b, sizeof b,
                  "the commanded %s (joint.%s.pos-cmd) hardly moves during the test (%.3f mm rms, "
                  "%s %.3f mm): "
                  "[CIRCDIAG]%s_JOINT names the wrong joint",
                  name[x_still ? 0 : 1].c_str(), (x_still ? c.x_joint : c.y_joint).c_str(), std::min(sx, sy),
                  name[x_still ? 1 : 0].c_str(), larger, name[x_still ? 0 : 1].c_str());
    return refused(Fault::wrong_wiring, b);
  }
  std::vector<double> d(n);
  for (std::size_t i = 0; i < n; ++i) d[i] = traj.x_cmd_mm[i] - traj.y_cmd_mm[i];
  if (n >= 1000 && stddev(d) < 1e-3 * larger) {
    if (!c.from_ini) {
      std::snprintf(b, sizeof b, "the commanded %c and %c are the same motion: columns %s and %s hold the same joint",
                    up[0], up[1], cmd_col[0].c_str(), cmd_col[1].c_str());
      return refused(Fault::wrong_wiring, b);
    }
    std::snprintf(
        b, sizeof b,
        "the commanded %c and %c are the same motion: [CIRCDIAG]%c_JOINT (%s) and %c_JOINT (%s) "
        "name the same joint",
        up[0], up[1], up[0], c.x_joint.c_str(), up[1], c.y_joint.c_str());
    return refused(Fault::wrong_wiring, b);
  }
  struct Axis {
    char name;
    const std::vector<double>& cmd;
    const std::vector<double>& meas;
    const std::string& signal;
    double cmd_rms;
  };
  for (const Axis& a : {Axis{up[0], traj.x_cmd_mm, traj.x_fb_mm, c.x_meas_signal, sx},
                        Axis{up[1], traj.y_cmd_mm, traj.y_fb_mm, c.y_meas_signal, sy}}) {
    if (a.cmd_rms < 0.1) continue;
    for (std::size_t i = 0; i < n; ++i) d[i] = a.meas[i] - a.cmd[i];
    const double off = stddev(d) / a.cmd_rms;
    if (off > 0.3 && !c.from_ini) {
      std::snprintf(b, sizeof b,
                    "the measured %c does not follow the commanded %c (difference %.0f %% of the "
                    "motion): column "
                    "%c_fb carries another axis, a fixed value or other units",
                    a.name, a.name, 100 * off, static_cast<char>(std::tolower(static_cast<unsigned char>(a.name))));
      return refused(Fault::wrong_wiring, b);
    }
    if (off > 0.3) {
      std::snprintf(
          b, sizeof b,
          "the measured %c does not follow the commanded %c (difference %.0f %% of the motion): "
          "[CIRCDIAG]%c_MEAS_SIGNAL (%s) carries another axis, a fixed value or other units",
          a.name, a.name, 100 * off, a.name, a.signal.c_str());
      return refused(Fault::wrong_wiring, b);
    }
  }
  return {};
}

}  // namespace

bool is_step_generator_feedback(const std::string& pin) {
  const std::string tail = ".position-fb";
  if (pin.size() <= tail.size() || pin.compare(pin.size() - tail.size(), tail.size(), tail) != 0)
    return false;
  // a component or instance named stepgen (stepgen.0, hm2_7i76e.0.stepgen.00, pluto-step's)
  for (std::size_t at = pin.find("stepgen"); at != std::string::npos; at = pin.find("stepgen", at + 1))
    if ((at == 0 || pin[at - 1] == '.' || pin[at - 1] == '-' || pin[at - 1] == '_') &&
        pin[at + 7] == '.')
      return true;
  return false;
}

CheckOutcome check_capture(const Trajectory& traj, const CaptureExpectations& expect) {
  CheckOutcome o = echoes_command(traj, expect);
  return o ? o : wiring_fault(traj, expect);
}

CheckOutcome check_test(const CircleTest& t, const CaptureExpectations& c) {
  char b[400];
  const char* radius_key = c.from_ini ? "[CIRCDIAG]TEST_RADIUS_MM" : "--test-radius-mm";
  const char* feed_key = c.from_ini ? "[CIRCDIAG]TEST_FEED_MM_MIN" : "--test-feed-mm-min";
  if (c.test_radius_mm > 0 &&
      std::fabs(t.radius_mm - c.test_radius_mm) > std::max(0.01, 0.005 * c.test_radius_mm)) {
    std::snprintf(b, sizeof b,
                  "the captured circle has radius %.3f mm, %s is %g: the G-code "
                  "does not run the configured test",
                  t.radius_mm, radius_key, c.test_radius_mm);
    return refused(Fault::test_mismatch, b);
  }
  if (c.test_feed_mm_min > 0 &&
      std::fabs(t.feed_mm_min - c.test_feed_mm_min) > 0.02 * c.test_feed_mm_min) {
    std::snprintf(b, sizeof b,
                  "the captured feed is %.0f mm/min, %s is %g: the G-code "
                  "does not run the configured test (or the feed override was not 100 %%)",
                  t.feed_mm_min, feed_key, c.test_feed_mm_min);
    return refused(Fault::test_mismatch, b);
  }
  return {};
}

}  // namespace circdiag
