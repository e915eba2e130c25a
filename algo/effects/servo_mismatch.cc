// servo_mismatch: X position-loop lag minus Y lag (ms). Each axis lags by
// its 1/Kv times its speed; the difference tilts the ellipse one way in CCW
// and the other way in CW: dr = -Δτ/2 (vx cos θ - vy sin θ). To second
// order the unequal lags also shrink the two axes unequally (an ellipse
// along the axes): -3/2 v²/R τ̄ Δτ cos 2θ, with τ̄ the measured mean lag.
#include "effect_util.h"
#include "../compensation_limits.h"
#include "../remedy.h"

namespace circdiag {
namespace {
class ServoMismatch : public Effect {
 public:
  std::string name() const override { return "servo_mismatch"; }
  std::vector<ParamSpec> params() const override { return {{"ms", "ms", 0}}; }
  std::string meaning() const override { return "X position-loop lag minus Y lag (1/Kv difference)"; }
  int columns() const override { return 1; }
  unsigned seen_by() const override { return kServoSources; }
  bool in_default_model() const override { return true; }
  bool axis_lag_difference() const override { return true; }
  // The lag is the measured path's delay behind the command.
  std::string needs_command() const override { return "the servo lag behind the command cannot be timed"; }
  // A radial amplitude v·Δτ/2.
  std::string background_param() const override { return "ms"; }
  double background_value(double amplitude_um, double, double feed_mm_min) const override {
    return 2.0 * amplitude_um / (feed_mm_min / 60.0);
  }
  std::string disagreement_hint(bool, bool, const std::string&) const override {
    return "the lag difference depends on the feed or radius: a drive near its limit, friction, or a loop that "
           "is not first order (tune at the feed you use)";
  }
  std::string signature() const override {
    return "two lobes on the diagonals, tilted one way in CCW and the other in CW";
  }
  // The axes' lags about the base lag (the runner sets each from the INI's P and FF1).
  std::vector<SimPin> sim_pins(const PlaneAxes& axes) const override {
    return {{effects::sim_instance(axes, 0) + "lag-ms", "ms", 0.5}, {effects::sim_instance(axes, 1) + "lag-ms", "ms", -0.5}};
  }
  // An axis cannot lag less than nothing.
  void bound_for_model(std::map<std::string, double>& params, double lag_ms) const override {
    auto it = params.find("ms");
    if (it != params.end() && std::fabs(it->second) > 2 * lag_ms) it->second = std::copysign(2 * lag_ms, it->second);
  }
  std::vector<ParamLimit> limits() const override {
    return {{"ms", -comp_limits::kMaxServoMs, comp_limits::kMaxServoMs, true, "ms"}};
  }
  // The position loop's P of the slow (or the fast) axis.
  void remedy(RemedyContext& ctx) const override { remedy::position_loop_gain(ctx); }
  // The exact derivative of the first-order loops' path along Δτ (not the
  // series in ωτ of the header, which misses ~(ωτ)² of it at high feed):
  // each axis's motor m follows the command c by τ ṁ + m = c, so ∂m/∂τ =
  // -L[ṁ] with L the same lag: the command's velocity lagged twice by the
  // mean lag τ̄. X's lag is τ̄ + Δτ/2, Y's τ̄ - Δτ/2, and the measured radius
  // moves along the measured point's direction: dr/dΔτ = -½ (L²[v_x] cos φ -
  // L²[v_y] sin φ) (mm/s times ms is µm). To second order in ωτ̄ this is the
  // header's -½ (v_x cos θ - v_y sin θ) - 3/2 v²/R τ̄ cos 2θ.
  void design(const FitContext& ctx, double, Eigen::Ref<Eigen::MatrixXd> cols) const override {
    const CircleTest& t = ctx.test;
    const std::vector<double>& time_s = ctx.traj.t_s;
    const std::size_t n = t.vx_cmd_mm_s.size();
    double x1 = n ? t.vx_cmd_mm_s[0] : 0, y1 = n ? t.vy_cmd_mm_s[0] : 0, x2 = x1, y2 = y1;
    std::size_t k = 0;
    for (Eigen::Index r = 0; r < cols.rows(); ++r) {
      const std::size_t sample = t.index[static_cast<std::size_t>(r)];
      for (; k <= sample && k < n; ++k) {
        if (k == 0) continue;
        // The discrete lag of circle_test's motor estimate (a ramp lagged by exactly τ̄).
        const double dt = time_s[k] - time_s[k - 1];
        const double gain = dt > 0 ? 1.0 / (1.0 + t.lag_s / dt) : 1.0;
        x1 += (t.vx_cmd_mm_s[k] - x1) * gain;
        y1 += (t.vy_cmd_mm_s[k] - y1) * gain;
        x2 += (x1 - x2) * gain;
        y2 += (y1 - y2) * gain;
      }
      const std::size_t row = static_cast<std::size_t>(r);
      cols(r, 0) = -0.5 * (x2 * t.cos_theta_fb[row] - y2 * t.sin_theta_fb[row]);
    }
  }
  std::map<std::string, double> report(const Eigen::Ref<const Eigen::VectorXd>& c, double) const override {
    return {{"ms", c(0)}};
  }
};
}  // namespace
std::unique_ptr<Effect> make_servo_mismatch() { return std::make_unique<ServoMismatch>(); }
}  // namespace circdiag
