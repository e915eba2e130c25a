// lateral_play_<axis> (lateral_play_x, lateral_play_y): total sideways shift of that axis when the
// other axis reverses (µm). lateral_play_x: X shifts by -um/2 * sign(vy),
// a kink at 90° and 270° whose sign flips with the direction of the run.
#include "effect_util.h"
#include "../remedy.h"

namespace circdiag {
namespace {
class LateralPlay : public Effect {
 public:
  explicit LateralPlay(int axis) : axis_(axis) {}
  std::string name() const override { return std::string("lateral_play_") + effects::axis_letter(axis_); }
  std::vector<ParamSpec> params() const override { return {{"um", "µm", 0}}; }
  std::string meaning() const override { return "sideways shift of the axis when the other axis reverses"; }
  int columns() const override { return 1; }
  int axis() const override { return axis_; }
  unsigned seen_by() const override { return kGeometrySources; }
  // X's and Y's together (an unknown machine has both gibs loose).
  std::string unknown_role() const override { return axis_ < 2 ? "lateral_play" : ""; }
  // A radial amplitude um/2, drawn without a sign.
  std::string background_param() const override { return "um"; }
  double background_value(double amplitude_um, double, double) const override { return 2.0 * amplitude_um; }
  bool background_signed() const override { return false; }
  std::string disagreement_hint(bool, bool, const std::string&) const override {
    return std::string("the ") + static_cast<char>('X' + axis_) + " axis's play depends on where: a gib set unevenly";
  }
  std::string signature() const override {
    return "a kink where the other axis reverses, opposite in CCW and CW";
  }
  std::vector<SimPin> sim_pins(const PlaneAxes&) const override {
    return {{effects::sim_instance(axis_) + "lateral-play-um", "um"}};
  }
  void remedy(RemedyContext& ctx) const override {
    const char ax = remedy::axis_name(axis_), other = remedy::other_axis_name(ctx);
    ctx.proposal.reason = std::string("mechanical: ") + ax + " shifts " +
                          remedy::fmt("%.2f", std::fabs(ctx.proposal.value)) + " um sideways when " + other +
                          " reverses; adjust the gibs / guideway preload";
  }
  void design(const FitContext& ctx, double, Eigen::Ref<Eigen::MatrixXd> cols) const override {
    const CircleTest& t = ctx.test;
    const int slot = effects::slot_of(t, axis_);  // the axis's place in the test's plane
    const std::vector<double>& v = effects::motor_velocity_of_slot(t, 1 - slot);  // the plane's other axis
    int last_sign = 0;
    Eigen::Index row = 0;
    for (std::size_t k = 0; k < v.size() && row < cols.rows(); ++k) {
      if (v[k] > 1e-6) last_sign = 1;
      if (v[k] < -1e-6) last_sign = -1;
      while (row < cols.rows() && t.index[row] == k) {
        cols(row, 0) = -0.5 * last_sign * effects::radial_of_slot(t, slot, row);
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
std::unique_ptr<Effect> make_lateral_play(char axis) {
  return std::make_unique<LateralPlay>(effects::axis_index(axis));
}
}  // namespace circdiag
