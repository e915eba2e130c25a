// radius: mean radius error (µm): equal servo lag, length calibration.
#include "effect_util.h"
#include "../remedy.h"

namespace circdiag {
namespace {
class Radius : public Effect {
 public:
  std::string name() const override { return "radius"; }
  std::vector<ParamSpec> params() const override { return {{"dr", "µm", 0}}; }
  std::string meaning() const override { return "mean radius error: equal servo lag, length calibration"; }
  int columns() const override { return 1; }
  unsigned seen_by() const override { return kServoSources; }
  bool in_default_model() const override { return true; }
  bool circle_term() const override { return true; }
  bool per_test() const override { return true; }
  std::string signature() const override { return "a constant: the whole plot larger or smaller"; }
  std::string sim_note() const override { return "the radius error is the servo lag, --lag-ms"; }
  void remedy(RemedyContext& ctx) const override {
    ctx.proposal.reason =
        "mean radius error: the servo lag of both axes alike (FF1 on both joints lowers it) and "
        "the "
        "mean length calibration (a laser); a circle test cannot tell them apart";
  }
  void design(const FitContext&, double, Eigen::Ref<Eigen::MatrixXd> cols) const override {
    cols.setOnes();
  }
  std::map<std::string, double> report(const Eigen::Ref<const Eigen::VectorXd>& c, double) const override {
    return {{"dr", c(0)}};
  }
};
}  // namespace
std::unique_ptr<Effect> make_radius() { return std::make_unique<Radius>(); }
}  // namespace circdiag
