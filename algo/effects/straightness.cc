// straightness_<axis> (straightness_x, _y, _z): bow of the axis's travel seen across it
// (on the other axis of the test's plane)
// (µm at ±R from the middle of the test). straightness_x moves Y by
// um * ((x - xc)/R)^2: mostly a 3θ lobe once the centre is fitted.
#include "effect_util.h"
#include "../remedy.h"

namespace circdiag {
namespace {
class Straightness : public Effect {
 public:
  explicit Straightness(int axis) : axis_(axis) {}
  std::string name() const override { return std::string("straightness_") + effects::axis_letter(axis_); }
  std::vector<ParamSpec> params() const override { return {{"um", "µm", 0}}; }
  std::string meaning() const override { return "bow of the axis's travel, seen across it"; }
  int columns() const override { return 1; }
  int axis() const override { return axis_; }
  unsigned seen_by() const override { return kGeometrySources; }
  // One per axis of the plane XY, as the paper's sample 5 has X's alone.
  std::string unknown_role() const override {
    return axis_ < 2 ? std::string("straightness_") + effects::axis_letter(axis_) : "";
  }
  std::string disagreement_hint(bool, bool, const std::string&) const override {
    return std::string("the ") + static_cast<char>('X' + axis_) +
           " guide is not straight the same way over the stretches the tests cover";
  }
  std::string signature() const override { return "mostly three lobes (3θ) once the centre is fitted"; }
  // The bow is seen across the axis: on the instance of the plane's other
  // axis (its mid and span are the run's centre and radius): X's on Y in
  // XY, on Z in ZX. In a plane without the axis it does not travel: no bow.
  std::vector<SimPin> sim_pins(const PlaneAxes& axes) const override {
    const char letter = effects::axis_letter(axis_);
    if (letter != axes[0] && letter != axes[1]) return {};
    return {{effects::sim_instance(axes, letter == axes[0] ? 1 : 0) + "straightness-um", "um"}};
  }
  void remedy(RemedyContext& ctx) const override {
    const char ax = remedy::axis_name(axis_), other = remedy::other_axis_name(ctx);
    ctx.proposal.reason = std::string("mechanical: ") + ax + "'s travel bows " +
                          remedy::fmt("%+.2f", ctx.proposal.value) + " um along " + other + " at +-" +
                          remedy::fmt("%.0f", ctx.plan.radius_mm) + " mm from the middle; scrape or shim the " +
                          ax + " ways (a cross-axis error: a joint's own table cannot correct it)";
  }
  void design(const FitContext& ctx, double, Eigen::Ref<Eigen::MatrixXd> cols) const override {
    const CircleTest& t = ctx.test;
    const int slot = effects::slot_of(t, axis_);  // the axis's place in the test's plane
    const double mid = effects::centre_of_slot(t, slot);
    const std::vector<double>& motor = effects::motor_of_slot(t, slot);
    for (Eigen::Index r = 0; r < cols.rows(); ++r) {
      double u = (motor[t.index[r]] - mid) / t.radius_mm;
      cols(r, 0) = u * u * effects::radial_of_slot(t, 1 - slot, r);  // seen on the plane's other axis
    }
  }
  std::map<std::string, double> report(const Eigen::Ref<const Eigen::VectorXd>& c, double) const override {
    return {{"um", c(0)}};
  }

 private:
  int axis_;
};
}  // namespace
std::unique_ptr<Effect> make_straightness(char axis) {
  return std::make_unique<Straightness>(effects::axis_index(axis));
}
}  // namespace circdiag
