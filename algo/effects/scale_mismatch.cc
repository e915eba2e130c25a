// scale_mismatch: X scale error minus Y scale error (µm/m). The circle
// becomes an ellipse along the axes: dr = R (sx - sy)/2 cos 2θ.
#include "effect_util.h"
#include "../compensation_limits.h"
#include "../remedy.h"

namespace circdiag {
namespace {
class ScaleMismatch : public Effect {
 public:
  std::string name() const override { return "scale_mismatch"; }
  std::string recognition_class() const override { return "scale_mismatch"; }
  std::vector<ParamSpec> params() const override { return {{"ppm", "µm/m", 0}}; }
  std::string meaning() const override { return "X scale error minus Y scale error"; }
  int columns() const override { return 1; }
  unsigned seen_by() const override { return kAxisSources; }
  bool in_default_model() const override { return true; }
  std::string disagreement_hint(bool, bool, const std::string&) const override {
    return "the axes' scale difference changed: thermal growth between the tests, or a pitch error that varies "
           "along the travel (the tests cover different stretches)";
  }
  std::string signature() const override { return "two lobes on the axes: an ellipse along X and Y (cos 2θ)"; }
  // Half on each axis, opposite signs.
  std::vector<SimPin> sim_pins(const PlaneAxes& axes) const override {
    return {{effects::sim_instance(axes, 0) + "scale-ppm", "ppm", 0.5},
            {effects::sim_instance(axes, 1) + "scale-ppm", "ppm", -0.5}};
  }
  std::vector<ParamLimit> limits() const override {
    return {{"ppm", -comp_limits::kMaxScalePpm, comp_limits::kMaxScalePpm, true, "um/m"}};
  }
  // Half on each joint's COMP_FILE.
  void remedy(RemedyContext& ctx) const override { remedy::scale_difference(ctx); }
  void design(const FitContext& ctx, double, Eigen::Ref<Eigen::MatrixXd> cols) const override {
    const double half_radius_m = 0.5 * ctx.test.radius_mm * 1e-3;  // µm per ppm
    for (Eigen::Index r = 0; r < cols.rows(); ++r) {
      double c = ctx.test.cos_theta[r], s = ctx.test.sin_theta[r];
      cols(r, 0) = half_radius_m * (c * c - s * s);
    }
  }
  std::map<std::string, double> report(const Eigen::Ref<const Eigen::VectorXd>& c, double) const override {
    return {{"ppm", c(0)}};
  }
};
}  // namespace
std::unique_ptr<Effect> make_scale_mismatch() { return std::make_unique<ScaleMismatch>(); }
}  // namespace circdiag
