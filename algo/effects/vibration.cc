// vibration: vibration of both axes in time (µm amplitude per axis, Hz).
// Four linear coefficients (sine and cosine phase in X and in Y); the
// frequency is found from the spectrum of the residual, then refined.
#include <algorithm>
#include <opencv2/core.hpp>

#include "effect_util.h"
#include "../remedy.h"

namespace circdiag {
namespace {
class Vibration : public Effect {
 public:
  std::string name() const override { return "vibration"; }
  std::vector<ParamSpec> params() const override { return {{"um", "µm", 0}, {"hz", "Hz", 25}}; }
  std::string meaning() const override { return "vibration in time"; }
  int columns() const override { return 4; }
  std::string nonlinear_param() const override { return "hz"; }
  unsigned seen_by() const override { return kServoSources; }
  bool per_test() const override { return true; }
  std::string unknown_role() const override { return "vibration"; }
  std::string signature() const override { return "waves in time along the whole circle, unrelated to position"; }
  // Both axes, at different phases.
  std::vector<SimPin> sim_pins(const PlaneAxes& axes) const override {
    const std::string a = effects::sim_instance(axes, 0), b = effects::sim_instance(axes, 1);
    return {{a + "vibration-um", "um"}, {b + "vibration-um", "um"},  {a + "vibration-hz", "hz"},
            {b + "vibration-hz", "hz"}, {a + "vibration-phase-rad", "", 0.4}, {b + "vibration-phase-rad", "", 1.9}};
  }
  void remedy(RemedyContext& ctx) const override {
    ctx.proposal.reason = "vibration at " + remedy::fmt("%.1f", ctx.param_or("hz", 0)) +
                          " Hz: find the source (servo tuning, a resonance, a spindle); not compensated";
  }
  std::vector<double> search_grid(const FitContext& ctx) const override {
    return effects::log_grid(1.0, 0.25 / ctx.test.servo_period_s, 40);
  }
  std::vector<double> candidates(const FitContext& ctx, const Eigen::VectorXd& residual) const override {
    const CircleTest& t = ctx.test;
    const double dt = t.servo_period_s, t0 = ctx.traj.t_s[t.index.front()];
    const double span = ctx.traj.t_s[t.index.back()] - t0;
    int n = cv::getOptimalDFTSize(static_cast<int>(span / dt) + 1);
    cv::Mat along_x = cv::Mat::zeros(1, n, CV_64F), along_y = cv::Mat::zeros(1, n, CV_64F);
    for (Eigen::Index r = 0; r < residual.size(); ++r) {
      int slot = static_cast<int>(std::lround((ctx.traj.t_s[t.index[r]] - t0) / dt));
      if (slot < 0 || slot >= n) continue;
      along_x.at<double>(slot) = residual(r) * t.cos_theta[r];
      along_y.at<double>(slot) = residual(r) * t.sin_theta[r];
    }
    cv::Mat fx, fy;
    cv::dft(along_x, fx, cv::DFT_COMPLEX_OUTPUT);
    cv::dft(along_y, fy, cv::DFT_COMPLEX_OUTPUT);
    const double bin_hz = 1.0 / (n * dt);
    std::vector<std::pair<double, int>> power;
    for (int b = 1; b < n / 2; ++b) {
      double hz = b * bin_hz;
      if (hz < 1.0 || hz > 0.4 / dt) continue;
      cv::Vec2d a = fx.at<cv::Vec2d>(b), c = fy.at<cv::Vec2d>(b);
      power.push_back({a[0] * a[0] + a[1] * a[1] + c[0] * c[0] + c[1] * c[1], b});
    }
    // The three strongest bins only: a partial sort, not the whole spectrum.
    const std::size_t picks = std::min<std::size_t>(3, power.size());
    std::partial_sort(power.begin(), power.begin() + static_cast<std::ptrdiff_t>(picks), power.end(),
                      [](const std::pair<double, int>& a, const std::pair<double, int>& b) { return a > b; });
    std::vector<double> out;
    for (std::size_t p = 0; p < picks; ++p)
      for (int step = -2; step <= 2; ++step) out.push_back((power[p].second + 0.5 * step) * bin_hz);
    return out;
  }
  // Eight rows per period of the vibration.
  double coarsest_row_spacing_s(const FitContext&, double hz) const override { return hz > 0 ? 1 / (8 * hz) : 0; }
  void design(const FitContext& ctx, double hz, Eigen::Ref<Eigen::MatrixXd> cols) const override {
    const CircleTest& t = ctx.test;
    const double w = 2 * effects::kPi * hz;
    effects::PhaseSeries phase;
    for (Eigen::Index r = 0; r < cols.rows(); ++r) {
      double s, c;
      phase.next(w * ctx.traj.t_s[t.index[r]], s, c);
      cols(r, 0) = s * t.cos_theta[r];
      cols(r, 1) = c * t.cos_theta[r];
      cols(r, 2) = s * t.sin_theta[r];
      cols(r, 3) = c * t.sin_theta[r];
    }
  }
  std::map<std::string, double> report(const Eigen::Ref<const Eigen::VectorXd>& c, double hz) const override {
    return {{"um", std::sqrt(c.squaredNorm() / 2)}, {"hz", hz}};
  }
};
}  // namespace
std::unique_ptr<Effect> make_vibration() { return std::make_unique<Vibration>(); }
}  // namespace circdiag
