// center: set-up offset of the circle centre (µm). Always in the model. It
// moves the measured point along its own direction from the centre.
#include "effect_util.h"
#include "../remedy.h"

namespace circdiag {
namespace {
class Center : public Effect {
 public:
  std::string name() const override { return "center"; }
  std::vector<ParamSpec> params() const override { return {{"x", "µm", 0}, {"y", "µm", 0}}; }
  std::string meaning() const override { return "set-up offset of the circle centre"; }
  int columns() const override { return 2; }
  unsigned seen_by() const override { return kServoSources; }
  bool in_default_model() const override { return true; }
  bool always_in_model() const override { return true; }
  bool circle_term() const override { return true; }
  bool per_test() const override { return true; }
  std::string signature() const override { return "one lobe: the plot shifted along the offset"; }
  std::vector<SimPin> sim_pins(const PlaneAxes& axes) const override {
    return {{effects::sim_instance(axes, 0) + "offset-um", "x"}, {effects::sim_instance(axes, 1) + "offset-um", "y"}};
  }
  bool in_machine_model() const override { return false; }
  void remedy(RemedyContext& ctx) const override {
    ctx.proposal.reason = "the set-up offset of the test circle, not a machine error";
  }
  void design(const FitContext& ctx, double, Eigen::Ref<Eigen::MatrixXd> cols) const override {
    for (Eigen::Index r = 0; r < cols.rows(); ++r) {
      cols(r, 0) = ctx.test.cos_theta_fb[r];
      cols(r, 1) = ctx.test.sin_theta_fb[r];
    }
  }
  std::map<std::string, double> report(const Eigen::Ref<const Eigen::VectorXd>& c, double) const override {
    return {{"x", c(0)}, {"y", c(1)}};
  }
  // Fitted about the measured centre: the offset of the circle as run adds that centre's.
  void about_commanded_centre(const CircleTest& test, std::map<std::string, double>& params) const override {
    params["x"] += test.measured_center_offset_x_um;
    params["y"] += test.measured_center_offset_y_um;
  }
  // The set-up, not the machine: the polar plot shows the shape without it.
  double plot_offset_um(const std::map<std::string, double>& params, double cos_fb, double sin_fb) const override {
    return params.at("x") * cos_fb + params.at("y") * sin_fb;
  }
};
}  // namespace
std::unique_ptr<Effect> make_center() { return std::make_unique<Center>(); }
}  // namespace circdiag
