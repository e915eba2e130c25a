// cyclic_x, cyclic_y: periodic error along the axis with its position (µm
// amplitude, half peak-to-peak; mm period, e.g. the screw lead). Two linear
// coefficients (sine and cosine phase) per period; the period is searched.
#include <complex>

#include "effect_util.h"

namespace circdiag {
namespace {
class Cyclic : public Effect {
 public:
  explicit Cyclic(int axis) : axis_(axis) {}
  std::string name() const override { return std::string("cyclic_") + effects::axis_letter(axis_); }
  std::vector<ParamSpec> params() const override { return {{"um", "µm", 0}, {"pitch_mm", "mm", 10}}; }
  std::string meaning() const override { return "periodic error along the axis (screw, scale)"; }
  int columns() const override { return 2; }
  std::string nonlinear_param() const override { return "pitch_mm"; }
  std::vector<double> search_grid(const FitContext& ctx) const override {
    // From 1 mm to the diameter: longer periods are not periodic on this circle.
    return effects::log_grid(1.0, 2 * ctx.test.radius_mm, 80);
  }
  // Periods to try: the peaks of the residual's spectrum along the axis
  // (projected on the axis, binned by position, a plain DFT per wave number
  // on a grid a quarter of the resolution 2π/(2R) apart), each with a fine
  // neighbourhood; the exact fit then decides between them.
  std::vector<double> candidates(const FitContext& ctx, const Eigen::VectorXd& residual) const override {
    const CircleTest& t = ctx.test;
    const double lo = (axis_ == 0 ? t.center_x_mm : t.center_y_mm) - 1.05 * t.radius_mm;
    const double bin_mm = 0.05;
    const int bins = static_cast<int>(2.1 * t.radius_mm / bin_mm) + 1;
    std::vector<double> weight(static_cast<std::size_t>(bins), 0.0);
    for (Eigen::Index r = 0; r < residual.size(); ++r) {
      int b = static_cast<int>((effects::motor_pos(t, axis_, t.index[r]) - lo) / bin_mm);
      if (b >= 0 && b < bins) weight[static_cast<std::size_t>(b)] += residual(r) * effects::radial_of_axis(t, axis_, r);
    }
    const double k_step = effects::kPi / (4 * t.radius_mm);
    const double k_min = 2 * effects::kPi / (2 * t.radius_mm), k_max = 2 * effects::kPi / 1.0;
    std::vector<std::pair<double, double>> power;  // (power, k)
    for (double k = k_min; k <= k_max; k += k_step) {
      // Phasor e^{ikx} advanced bin by bin by rotation: two sincos per k.
      const std::complex<double> step(std::cos(k * bin_mm), std::sin(k * bin_mm));
      std::complex<double> phasor(std::cos(k * (lo + 0.5 * bin_mm)), std::sin(k * (lo + 0.5 * bin_mm)));
      std::complex<double> sum(0, 0);
      for (int b = 0; b < bins; ++b) {
        sum += weight[static_cast<std::size_t>(b)] * phasor;
        phasor *= step;
      }
      power.push_back({std::norm(sum), k});
    }
    std::vector<double> out;
    for (int pick = 0; pick < 3 && !power.empty(); ++pick) {
      auto best = std::max_element(power.begin(), power.end());
      double k = best->second;
      for (int step = -2; step <= 2; ++step) out.push_back(2 * effects::kPi / (k + 0.5 * step * k_step));
      for (auto& p : power)  // suppress the neighbourhood of this peak
        if (std::fabs(p.second - k) < 2 * k_step) p.first = -1;
    }
    return out;
  }
  void design(const FitContext& ctx, double pitch_mm, Eigen::Ref<Eigen::MatrixXd> cols) const override {
    const CircleTest& t = ctx.test;
    const double k_rad_mm = 2 * effects::kPi / std::max(pitch_mm, 1e-3);
    effects::PhaseSeries phase;
    for (Eigen::Index r = 0; r < cols.rows(); ++r) {
      double s, c;
      phase.next(k_rad_mm * effects::motor_pos(t, axis_, t.index[r]), s, c);
      double proj = effects::radial_of_axis(t, axis_, r);
      cols(r, 0) = s * proj;
      cols(r, 1) = c * proj;
    }
  }
  std::map<std::string, double> report(const Eigen::Ref<const Eigen::VectorXd>& c,
                                       double pitch_mm) const override {
    return {{"um", std::hypot(c(0), c(1))}, {"pitch_mm", pitch_mm}};
  }

 private:
  int axis_;
};
}  // namespace
std::unique_ptr<Effect> make_cyclic_x() { return std::make_unique<Cyclic>(0); }
std::unique_ptr<Effect> make_cyclic_y() { return std::make_unique<Cyclic>(1); }
}  // namespace circdiag
