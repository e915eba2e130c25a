// reversal_spike_<axis> (reversal_spike_x, reversal_spike_y): friction spike after the axis reverses
// (µm peak, ms time constant). Stiction holds the axis back against its new
// direction; the error decays as exp(-t/τ). τ is found by a search.
#include "effect_util.h"
#include "../remedy.h"

namespace circdiag {
namespace {
class ReversalSpike : public Effect {
 public:
  explicit ReversalSpike(int axis)
      : axis_(axis),
        name_(std::string("reversal_spike_") + effects::axis_letter(axis)),
        gap_name_(std::string("backlash_") + effects::axis_letter(axis)) {}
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
  // The spike as the load sees it behind the axis's deadband (effect_util.h
  // walk_drive_train): its push while the gap is taken up, then the decay.
  // Behind no gap (none fitted yet, or no backlash in the model) the plain
  // decay: -d exp(-age/τ) after each reversal to the new direction d.
  std::vector<std::string> shape_reads() const override {
    return {gap_name_, name_};
  }
  void design(const FitContext& ctx, double tau_ms, Eigen::Ref<Eigen::MatrixXd> cols) const override {
    const CircleTest& t = ctx.test;
    const int slot = effects::slot_of(t, axis_);  // the axis's place in the test's plane
    const double gap_um = effects::fitted_value(ctx, gap_name_, "um");
    const double spike_um = effects::fitted_value(ctx, name_, "um");
    const std::vector<double>& radial = effects::radial_of_slot(t, slot);
    const Eigen::Index rows = cols.rows();
    effects::walk_drive_train(t, slot, ctx.traj.t_s, gap_um, spike_um, tau_ms,
                              [&](Eigen::Index row, double spike_shape, double) {
                                if (row < rows) cols(row, 0) = spike_shape * radial[static_cast<std::size_t>(row)];
                              });
  }
  std::map<std::string, double> report(const Eigen::Ref<const Eigen::VectorXd>& c,
                                       double tau_ms) const override {
    return {{"um", c(0)}, {"ms", tau_ms}};
  }

 private:
  int axis_;
  std::string name_, gap_name_;  // its own name and its axis's deadband's (design() allocates nothing)
};
}  // namespace
std::unique_ptr<Effect> make_reversal_spike(char axis) {
  return std::make_unique<ReversalSpike>(effects::axis_index(axis));
}
}  // namespace circdiag
