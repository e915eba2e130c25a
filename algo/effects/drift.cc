// drift: thermal drift of the centre during the test (µm/min in X and Y).
#include "effect_util.h"
#include "../remedy.h"

namespace circdiag {
namespace {
class Drift : public Effect {
 public:
  std::string name() const override { return "drift"; }
  std::vector<ParamSpec> params() const override { return {{"x", "µm/min", 0}, {"y", "µm/min", 0}}; }
  std::string meaning() const override { return "thermal drift of the centre during the test"; }
  int columns() const override { return 2; }
  unsigned seen_by() const override { return kAxisSources; }
  std::string signature() const override { return "the two runs' centres apart, the start and end of each run apart"; }
  std::vector<SimPin> sim_pins(const PlaneAxes& axes) const override {
    return {{effects::sim_instance(axes, 0) + "drift-um-min", "x"}, {effects::sim_instance(axes, 1) + "drift-um-min", "y"}};
  }
  bool in_machine_model() const override { return false; }
  bool per_test() const override { return true; }
  void remedy(RemedyContext& ctx) const override {
    ctx.proposal.reason = "thermal drift during the test: warm the machine up; a static table cannot follow it";
  }
  void design(const FitContext& ctx, double, Eigen::Ref<Eigen::MatrixXd> cols) const override {
    const CircleTest& t = ctx.test;
    double t_first = ctx.traj.t_s[t.index.front()], t_last = ctx.traj.t_s[t.index.back()];
    double t_mid = 0.5 * (t_first + t_last);
    for (Eigen::Index r = 0; r < cols.rows(); ++r) {
      double minutes = (ctx.traj.t_s[t.index[r]] - t_mid) / 60.0;
      cols(r, 0) = minutes * t.cos_theta[r];
      cols(r, 1) = minutes * t.sin_theta[r];
    }
  }
  std::map<std::string, double> report(const Eigen::Ref<const Eigen::VectorXd>& c, double) const override {
    return {{"x", c(0)}, {"y", c(1)}};
  }
};
}  // namespace
std::unique_ptr<Effect> make_drift() { return std::make_unique<Drift>(); }
}  // namespace circdiag
