// lateral_play_x, lateral_play_y: total sideways shift of that axis when the
// other axis reverses (µm). lateral_play_x: X shifts by -um/2 * sign(vy),
// a kink at 90° and 270° whose sign flips with the direction of the run.
#include "effect_util.h"

namespace circdiag {
namespace {
class LateralPlay : public Effect {
 public:
  explicit LateralPlay(int axis) : axis_(axis) {}
  std::string name() const override { return std::string("lateral_play_") + effects::axis_letter(axis_); }
  std::vector<ParamSpec> params() const override { return {{"um", "µm", 0}}; }
  std::string meaning() const override { return "sideways shift of the axis when the other axis reverses"; }
  int columns() const override { return 1; }
  void design(const FitContext& ctx, double, Eigen::Ref<Eigen::MatrixXd> cols) const override {
    const CircleTest& t = ctx.test;
    std::vector<int> other = effects::motion_sign(t, 1 - axis_);
    for (Eigen::Index r = 0; r < cols.rows(); ++r)
      cols(r, 0) = -0.5 * other[t.index[r]] * effects::radial_of_axis(t, axis_, r);
  }
  std::map<std::string, double> report(const Eigen::Ref<const Eigen::VectorXd>& c, double) const override {
    return {{"um", c(0)}};
  }

 private:
  int axis_;
};
}  // namespace
std::unique_ptr<Effect> make_lateral_play_x() { return std::make_unique<LateralPlay>(0); }
std::unique_ptr<Effect> make_lateral_play_y() { return std::make_unique<LateralPlay>(1); }
}  // namespace circdiag
