// backlash_x, backlash_y: total lost motion at the axis's reversal (µm).
// The load sits behind the motor in a real deadband: after a reversal it
// stands still until the motor has taken up the gap, then follows at -gap/2.
// The shape depends on the gap itself, so the fit iterates on it.
#include "effect_util.h"

namespace circdiag {
namespace {
class Backlash : public Effect {
 public:
  explicit Backlash(int axis) : axis_(axis) {}
  std::string name() const override { return std::string("backlash_") + effects::axis_letter(axis_); }
  std::vector<ParamSpec> params() const override { return {{"um", "µm", 0}}; }
  std::string meaning() const override { return "lost motion at the axis's reversal (deadband)"; }
  int columns() const override { return 1; }
  bool shape_depends_on_size() const override { return true; }
  void design(const FitContext& ctx, double gap_um, Eigen::Ref<Eigen::MatrixXd> cols) const override {
    const CircleTest& t = ctx.test;
    const double gap_mm = std::fabs(gap_um) * 1e-3;
    const std::size_t n = t.x_motor_mm.size();
    // Walk the deadband over the whole trajectory so its state is right when a run begins.
    double drive = effects::motor_pos(t, axis_, 0);
    int last_sign = 0;
    const std::vector<double>& v = axis_ == 0 ? t.vx_motor_mm_s : t.vy_motor_mm_s;
    Eigen::Index row = 0;
    for (std::size_t k = 0; k < n && row < cols.rows(); ++k) {
      double m = effects::motor_pos(t, axis_, k);
      if (m - drive > gap_mm / 2) drive = m - gap_mm / 2;
      if (m - drive < -gap_mm / 2) drive = m + gap_mm / 2;
      if (v[k] > 1e-6) last_sign = 1;
      if (v[k] < -1e-6) last_sign = -1;
      while (row < cols.rows() && t.index[row] == k) {
        double shape = gap_mm > 1e-7 ? (drive - m) / gap_mm : -0.5 * last_sign;
        cols(row, 0) = shape * effects::radial_of_axis(t, axis_, row);
        ++row;
      }
    }
  }
  std::map<std::string, double> report(const Eigen::Ref<const Eigen::VectorXd>& c, double) const override {
    return {{"um", c(0)}};
  }

 private:
  int axis_;
};
}  // namespace
std::unique_ptr<Effect> make_backlash_x() { return std::make_unique<Backlash>(0); }
std::unique_ptr<Effect> make_backlash_y() { return std::make_unique<Backlash>(1); }
}  // namespace circdiag
