// reversal_spike_<axis> (reversal_spike_x, reversal_spike_y): friction spike after the axis reverses
// (µm peak, ms time constant). Stiction holds the axis back against its new
// direction; the error decays as exp(-t/τ). τ is found by a search.
#include "effect_util.h"
#include "../remedy.h"

namespace circdiag {
namespace {
class ReversalSpike : public Effect {
 public:
  explicit ReversalSpike(int axis) : axis_(axis) {}
  std::string name() const override {
    return std::string("reversal_spike_") + effects::axis_letter(axis_);
  }
  std::vector<ParamSpec> params() const override { return {{"um", "µm", 0}, {"ms", "ms", 15}}; }
  std::string meaning() const override { return "friction spike after the axis reverses"; }
  int columns() const override { return 1; }
  std::string nonlinear_param() const override { return "ms"; }
  int axis() const override { return axis_; }
  std::string recognition_class() const override { return axis_ < 2 ? "reversal_spike" : ""; }
  unsigned seen_by() const override { return kServoSources; }
  std::string disagreement_hint(bool feeds, bool, const std::string& where) const override {
    return std::string("the friction at the ") + static_cast<char>('X' + axis_) + " axis's reversal changes" +
           (feeds ? std::string(" with the feed") : where) + ": lubrication, a tight gib or seal";
  }
  std::string signature() const override {
    return "a spike just after the axis reverses, decaying in time, opposite in CCW and CW";
  }
  std::vector<SimPin> sim_pins(const PlaneAxes&) const override {
    const std::string a = effects::sim_instance(axis_);
    return {{a + "spike-um", "um"}, {a + "spike-ms", "ms", 1, false, true}};
  }
  void remedy(RemedyContext& ctx) const override {
    ctx.proposal.reason =
        "friction at reversal: lubrication and guideway preload, or the drive's friction "
        "feed-forward / more "
        "integral gain; not a position compensation";
  }
  std::vector<double> search_grid(const FitContext&) const override {
    return effects::log_grid(1.0, 200.0, 12);
  }
  // Four rows per time constant of the decay.
  double coarsest_row_spacing_s(const FitContext&, double tau_ms) const override { return tau_ms * 1e-3 / 4; }
  void design(const FitContext& ctx, double tau_ms, Eigen::Ref<Eigen::MatrixXd> cols) const override {
    const CircleTest& t = ctx.test;
    const int slot = effects::slot_of(t, axis_);  // the axis's place in the test's plane
    const std::vector<double>& v = effects::motor_velocity_of_slot(t, slot);
    const double tau_s = std::max(tau_ms, 1e-3) * 1e-3;
    int last_sign = 0;
    double t_reversal = -1e30;
    // exp(-age / tau) advanced sample by sample: the factor of one servo
    // period is computed once, an exact exp only where the spacing differs
    // (a dropped sample) or at a reversal; below 1e-12 the spike is over.
    const double period_factor = std::exp(-t.servo_period_s / tau_s);
    double decay = 0, t_decay = -1e30;
    Eigen::Index row = 0;
    for (std::size_t k = 0; k < v.size() && row < cols.rows(); ++k) {
      int s = v[k] > 1e-6 ? 1 : (v[k] < -1e-6 ? -1 : 0);
      if (s != 0) {
        if (last_sign != 0 && s != last_sign) {
          t_reversal = ctx.traj.t_s[k];
          t_decay = -1e30;  // start again from an exact value
        }
        last_sign = s;
      }
      while (row < cols.rows() && t.index[row] == k) {
        // The reversal lies within the period before the first sample that moved back.
        const double now = ctx.traj.t_s[k];
        if (decay > 1e-12 || t_decay < -1e29) {
          const double since_last = now - t_decay;
          if (std::fabs(since_last - t.servo_period_s) < 1e-6 * t.servo_period_s)
            decay *= period_factor;
          else if (since_last != 0)
            decay = std::exp(-(now - t_reversal + t.servo_period_s) / tau_s);
          t_decay = now;
        }
        const double shown = decay > 1e-12 ? decay : 0.0;
        cols(row, 0) = -last_sign * shown * effects::radial_of_slot(t, slot, row);
        ++row;
      }
    }
  }
  std::map<std::string, double> report(const Eigen::Ref<const Eigen::VectorXd>& c,
                                       double tau_ms) const override {
    return {{"um", c(0)}, {"ms", tau_ms}};
  }

 private:
  int axis_;
};
}  // namespace
std::unique_ptr<Effect> make_reversal_spike(char axis) {
  return std::make_unique<ReversalSpike>(effects::axis_index(axis));
}
}  // namespace circdiag
