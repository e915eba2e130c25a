// radius: mean radius error (µm): equal servo lag, length calibration.
#include "effect_util.h"

namespace circdiag {
namespace {
class Radius : public Effect {
 public:
  std::string name() const override { return "radius"; }
  std::vector<ParamSpec> params() const override { return {{"dr", "µm", 0}}; }
  std::string meaning() const override { return "mean radius error: equal servo lag, length calibration"; }
  int columns() const override { return 1; }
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
