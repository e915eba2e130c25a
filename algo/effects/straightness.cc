// straightness_x, straightness_y: bow of the axis's travel seen across it
// (µm at ±R from the middle of the test). straightness_x moves Y by
// um * ((x - xc)/R)^2: mostly a 3θ lobe once the centre is fitted.
#include "effect_util.h"

namespace circdiag {
namespace {
class Straightness : public Effect {
 public:
  explicit Straightness(int axis) : axis_(axis) {}
  std::string name() const override { return std::string("straightness_") + effects::axis_letter(axis_); }
  std::vector<ParamSpec> params() const override { return {{"um", "µm", 0}}; }
  std::string meaning() const override { return "bow of the axis's travel, seen across it"; }
  int columns() const override { return 1; }
  void design(const FitContext& ctx, double, Eigen::Ref<Eigen::MatrixXd> cols) const override {
    const CircleTest& t = ctx.test;
    const double mid = axis_ == 0 ? t.center_x_mm : t.center_y_mm;
    for (Eigen::Index r = 0; r < cols.rows(); ++r) {
      double u = (effects::motor_pos(t, axis_, t.index[r]) - mid) / t.radius_mm;
      cols(r, 0) = u * u * effects::radial_of_axis(t, 1 - axis_, r);
    }
  }
  std::map<std::string, double> report(const Eigen::Ref<const Eigen::VectorXd>& c, double) const override {
    return {{"um", c(0)}};
  }

 private:
  int axis_;
};
}  // namespace
std::unique_ptr<Effect> make_straightness_x() { return std::make_unique<Straightness>(0); }
std::unique_ptr<Effect> make_straightness_y() { return std::make_unique<Straightness>(1); }
}  // namespace circdiag
