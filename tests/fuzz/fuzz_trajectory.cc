// Fuzz entry point: a trajectory file (CSV of DESIGN.md or halsampler
// output) as `circdiag analyze run.csv` reads it: parse_trajectory, then,
// when it parses, the circle-test detection and the default analysis and its
// JSON (what a user's file reaches next).
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string>

#include "analysis.h"
#include "fuzz_check.h"
#include "trajectory.h"

using namespace circdiag;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  Trajectory traj;
  std::string error;
  if (!parse_trajectory(text, traj, error)) {
    fuzz::check_error_line(error, "parse_trajectory");
    return 0;
  }
  fuzz::check(traj.size() > 0, "a parsed trajectory holds samples");
  fuzz::check(traj.x_cmd_mm.size() == traj.size() && traj.y_cmd_mm.size() == traj.size() &&
                  traj.x_fb_mm.size() == traj.size() && traj.y_fb_mm.size() == traj.size(),
              "all columns have one value per sample");
  for (std::size_t i = 0; i < traj.size(); ++i) {
    fuzz::check(std::isfinite(traj.t_s[i]) && std::isfinite(traj.x_cmd_mm[i]) && std::isfinite(traj.y_cmd_mm[i]) &&
                    std::isfinite(traj.x_fb_mm[i]) && std::isfinite(traj.y_fb_mm[i]),
                "parsed values are finite");
    fuzz::check(i == 0 || traj.t_s[i] > traj.t_s[i - 1], "parsed time increases");
  }
  AnalysisOptions options;
  AnalysisResult result;
  error.clear();
  if (!analyze(traj, options, result, error)) {
    fuzz::check_error_line(error, "analyze");
    return 0;
  }
  const std::string json = to_json(result);
  fuzz::check(!json.empty() && json.front() == '{', "analysis JSON is an object");
  fuzz::check(std::isfinite(result.measured_rms_um) && std::isfinite(result.fit.residual_rms_um) &&
                  std::isfinite(result.iso.G_bidirectional_um),
              "a successful analysis reports finite circularity and residual");
  return 0;
}
