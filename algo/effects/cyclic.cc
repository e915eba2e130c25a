// cyclic_x, cyclic_y: periodic error along the axis with its position (µm
// amplitude, half peak-to-peak; mm period, e.g. the screw lead). Two linear
// coefficients (sine and cosine phase) per period; the period is searched.
#include "effect_util.h"

namespace circdiag {
namespace {
class Cyclic : public Effect {
 public:
  explicit Cyclic(int axis) : axis_(axis) {}
  std::string name() const override { return std::string("cyclic_") + effects::axis_letter(axis_); }
  std::vector<ParamSpec> params() const override { return {{"um", "µm", 0}, {"pitch_mm", "mm", 10}}; }
  std::string meaning() const override { return "periodic error along the axis (screw, scale)"; }
  int columns() const override { return 2; }
  std::string nonlinear_param() const override { return "pitch_mm"; }
  std::vector<double> search_grid(const FitContext& ctx) const override {
    // From 1 mm to the diameter: longer periods are not periodic on this circle.
    return effects::log_grid(1.0, 2 * ctx.test.radius_mm, 80);
  }
  void design(const FitContext& ctx, double pitch_mm, Eigen::Ref<Eigen::MatrixXd> cols) const override {
    const CircleTest& t = ctx.test;
    const double k_rad_mm = 2 * effects::kPi / std::max(pitch_mm, 1e-3);
    for (Eigen::Index r = 0; r < cols.rows(); ++r) {
      double phase = k_rad_mm * effects::motor_pos(t, axis_, t.index[r]);
      double proj = effects::radial_of_axis(t, axis_, r);
      cols(r, 0) = std::sin(phase) * proj;
      cols(r, 1) = std::cos(phase) * proj;
    }
  }
  std::map<std::string, double> report(const Eigen::Ref<const Eigen::VectorXd>& c,
                                       double pitch_mm) const override {
    return {{"um", std::hypot(c(0), c(1))}, {"pitch_mm", pitch_mm}};
  }

 private:
  int axis_;
};
}  // namespace
std::unique_ptr<Effect> make_cyclic_x() { return std::make_unique<Cyclic>(0); }
std::unique_ptr<Effect> make_cyclic_y() { return std::make_unique<Cyclic>(1); }
}  // namespace circdiag
