// squareness: X-Y out-of-squareness angle (µrad). X moves by angle * y:
// the circle becomes an ellipse along the diagonals, dr = R α/2 sin 2θ.
#include "effect_util.h"
#include "../remedy.h"

namespace circdiag {
namespace {
class Squareness : public Effect {
 public:
  std::string name() const override { return "squareness"; }
  std::vector<ParamSpec> params() const override { return {{"urad", "µrad", 0}}; }
  std::string meaning() const override { return "X-Y out-of-squareness angle"; }
  int columns() const override { return 1; }
  unsigned seen_by() const override { return kGeometrySources; }
  bool in_default_model() const override { return true; }
  // A radial amplitude R·α/2.
  std::string background_param() const override { return "urad"; }
  double background_value(double amplitude_um, double radius_mm, double) const override {
    return 2000.0 * amplitude_um / radius_mm;
  }
  std::string disagreement_hint(bool, bool, const std::string&) const override {
    return "the angle between the axes changed: the machine moved between the tests (temperature, levelling), "
           "or the guides are not straight (the angle depends on where)";
  }
  std::string signature() const override { return "two lobes on the diagonals: an ellipse at 45° (sin 2θ)"; }
  // The first axis moves by the angle times the second's position.
  std::vector<SimPin> sim_pins(const PlaneAxes& axes) const override {
    return {{effects::sim_instance(axes, 0) + "squareness-urad", "urad"}};
  }
  void remedy(RemedyContext& ctx) const override {
    // Between the plane's first and second axis (X-Y, Z-X, Y-Z).
    remedy::squareness_advice(ctx.plan, ctx.plan.plane, ctx.proposal.value, ctx.proposal);
  }
  void design(const FitContext& ctx, double, Eigen::Ref<Eigen::MatrixXd> cols) const override {
    const double half_radius_m = 0.5 * ctx.test.radius_mm * 1e-3;  // µm per µrad
    for (Eigen::Index r = 0; r < cols.rows(); ++r)
      cols(r, 0) = half_radius_m * 2 * ctx.test.sin_theta[r] * ctx.test.cos_theta[r];
  }
  std::map<std::string, double> report(const Eigen::Ref<const Eigen::VectorXd>& c, double) const override {
    return {{"urad", c(0)}};
  }
};
}  // namespace
std::unique_ptr<Effect> make_squareness() { return std::make_unique<Squareness>(); }
}  // namespace circdiag
