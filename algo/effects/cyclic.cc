// cyclic_<axis> (cyclic_x, cyclic_y): periodic error along the axis with its position (µm
// amplitude, half peak-to-peak; mm period, e.g. the screw lead). Two linear
// coefficients (sine and cosine phase) per period; the period is searched.
#include <opencv2/core.hpp>

#include "effect_util.h"
#include "../compensation_limits.h"
#include "../remedy.h"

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
  int axis() const override { return axis_; }
  // One class per axis (the paper tells X from Y); a Z axis joins none.
  std::string recognition_class() const override {
    return axis_ < 2 ? std::string("cyclic_") + effects::axis_letter(axis_) : "";
  }
  unsigned seen_by() const override { return kAxisSources; }
  std::string disagreement_hint(bool, bool, const std::string&) const override {
    return std::string("the ") + static_cast<char>('X' + axis_) +
           " screw's cyclic error differs along the travel: a bent screw, a worn nut";
  }
  std::string signature() const override {
    return "ripples along the axis, one per pitch of travel, the same in CCW and CW";
  }
  // A fixed phase per axis, so that the X and Y errors differ.
  std::vector<SimPin> sim_pins(const PlaneAxes&) const override {
    const std::string a = effects::sim_instance(axis_);
    const double phase_rad[] = {0.7, 1.3, 1.9};
    return {{a + "cyclic-um", "um"}, {a + "cyclic-pitch-mm", "pitch_mm", 1, false, true},
            {a + "cyclic-phase-rad", "", phase_rad[axis_ % 3]}};
  }
  std::vector<ParamLimit> limits() const override {
    namespace lim = comp_limits;
    return {{"um", -lim::kMaxCyclicUm, lim::kMaxCyclicUm, true, "um"},
            {"pitch_mm", lim::kMinPitchMm, lim::kMaxPitchMm, false, "mm"},
            {"phase_rad", -1000, 1000, false, "rad"}};
  }
  // The joint's COMP_FILE over the tested span.
  void remedy(RemedyContext& ctx) const override { remedy::cyclic_table(ctx); }
  std::vector<double> search_grid(const FitContext& ctx) const override {
    // From 1 mm to the diameter: longer periods are not periodic on this circle.
    return effects::log_grid(1.0, 2 * ctx.test.radius_mm, 80);
  }
  // Periods to try: the peaks of the residual's spectrum along the axis
  // (projected on the axis, binned by position, an FFT on a grid of wave
  // numbers a quarter of the resolution 2π/(2R) apart), each with a fine
  // neighbourhood; the exact fit then decides between them.
  std::vector<double> candidates(const FitContext& ctx, const Eigen::VectorXd& residual) const override {
    const CircleTest& t = ctx.test;
    const int slot = effects::slot_of(t, axis_);  // the axis's place in the test's plane
    const double lo = effects::centre_of_slot(t, slot) - 1.05 * t.radius_mm;
    const double bin_mm = 0.05;
    const int bins = static_cast<int>(2.1 * t.radius_mm / bin_mm) + 1;
    std::vector<double> weight(static_cast<std::size_t>(bins), 0.0);
    for (Eigen::Index r = 0; r < residual.size(); ++r) {
      int b = static_cast<int>((effects::motor_of_slot(t, slot)[t.index[r]] - lo) / bin_mm);
      if (b >= 0 && b < bins) weight[static_cast<std::size_t>(b)] += residual(r) * effects::radial_of_slot(t, slot, r);
    }
    // The power on a grid of wave numbers at most a quarter of the
    // resolution 2π/(2R) apart: one FFT of the bins, zero-padded to 8R.
    const double k_min = 2 * effects::kPi / (2 * t.radius_mm), k_max = 2 * effects::kPi / 1.0;
    const int fft_size = cv::getOptimalDFTSize(std::max(bins, static_cast<int>(std::ceil(8 * t.radius_mm / bin_mm))));
    cv::Mat padded = cv::Mat::zeros(1, fft_size, CV_64F), spectrum;
    for (int b = 0; b < bins; ++b) padded.at<double>(b) = weight[static_cast<std::size_t>(b)];
    cv::dft(padded, spectrum, cv::DFT_COMPLEX_OUTPUT);
    const double k_step = 2 * effects::kPi / (fft_size * bin_mm);
    std::vector<std::pair<double, double>> power;  // (power, k)
    for (int m = static_cast<int>(std::ceil(k_min / k_step)); m <= static_cast<int>(k_max / k_step) && m < fft_size / 2; ++m) {
      const cv::Vec2d f = spectrum.at<cv::Vec2d>(m);
      power.push_back({f[0] * f[0] + f[1] * f[1], m * k_step});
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
  // Eight rows per period at the feed (an axis never moves faster than the path).
  double coarsest_row_spacing_s(const FitContext& ctx, double pitch_mm) const override {
    const double feed_mm_s = ctx.test.feed_mm_min / 60;
    return feed_mm_s > 0 ? pitch_mm / (8 * feed_mm_s) : 0;
  }
  void design(const FitContext& ctx, double pitch_mm, Eigen::Ref<Eigen::MatrixXd> cols) const override {
    const CircleTest& t = ctx.test;
    const double k_rad_mm = 2 * effects::kPi / std::max(pitch_mm, 1e-3);
    const int slot = effects::slot_of(t, axis_);  // the axis's place in the test's plane
    const std::vector<double>& motor = effects::motor_of_slot(t, slot);
    effects::PhaseSeries phase;
    for (Eigen::Index r = 0; r < cols.rows(); ++r) {
      double s, c;
      phase.next(k_rad_mm * motor[t.index[r]], s, c);
      double proj = effects::radial_of_slot(t, slot, r);
      cols(r, 0) = s * proj;
      cols(r, 1) = c * proj;
    }
  }
  std::map<std::string, double> report(const Eigen::Ref<const Eigen::VectorXd>& c,
                                       double pitch_mm) const override {
    // phase_rad: the error along the axis is um * sin(2π x / pitch_mm + phase_rad),
    // x the joint position in mm (what a compensation table needs).
    return {{"um", std::hypot(c(0), c(1))}, {"pitch_mm", pitch_mm}, {"phase_rad", std::atan2(c(1), c(0))}};
  }

 private:
  int axis_;
};
}  // namespace
std::unique_ptr<Effect> make_cyclic(char axis) { return std::make_unique<Cyclic>(effects::axis_index(axis)); }
}  // namespace circdiag
