// backlash_<axis> (all_effects.def: backlash_x, _y, _z): total lost motion at the axis's reversal (µm).
// The load sits behind the motor in a real deadband: after a reversal it
// stands still until the motor has taken up the gap, then follows at -gap/2.
// The shape depends on the gap itself, so the fit iterates on it.
#include "effect_util.h"
#include "../compensation_limits.h"
#include "../remedy.h"

namespace circdiag {
namespace {
class Backlash : public Effect {
 public:
  explicit Backlash(int axis)
      : axis_(axis), spike_name_(std::string("reversal_spike_") + effects::axis_letter(axis)) {}
  std::string name() const override { return std::string("backlash_") + effects::axis_letter(axis_); }
  std::vector<ParamSpec> params() const override { return {{"um", "µm", 0}}; }
  std::string meaning() const override { return "lost motion at the axis's reversal (deadband)"; }
  int columns() const override { return 1; }
  bool shape_depends_on_size() const override { return true; }
  int axis() const override { return axis_; }
  // The paper's classes are of the plane XY: a Z axis joins none.
  std::string recognition_class() const override { return axis_ < 2 ? "backlash" : ""; }
  unsigned seen_by() const override { return kAxisSources; }
  bool in_default_model() const override { return true; }
  std::string disagreement_hint(bool, bool places, const std::string& where) const override {
    const std::string axis(1, static_cast<char>('X' + axis_));
    return places ? "the " + axis + " axis behaves differently" + where +
                        ": a worn stretch of screw or a gib set unevenly"
                  : "the " + axis + " axis's lost motion changes with the feed: friction at the reversal "
                                    "(a reversal spike, a tight gib) rather than a gap, which does not";
  }
  std::string signature() const override {
    return "a step where the axis reverses, outward on the new side, opposite in CCW and CW";
  }
  std::vector<SimPin> sim_pins(const PlaneAxes&) const override {
    return {{effects::sim_instance(axis_) + "backlash-um", "um", 1, true}};
  }
  std::vector<ParamLimit> limits() const override {
    return {{"um", -comp_limits::kMaxBacklashUm, comp_limits::kMaxBacklashUm, true, "um of lost motion"}};
  }
  // The joint's BACKLASH, or its COMP_FILE's forward/reverse trims.
  void remedy(RemedyContext& ctx) const override { remedy::backlash(ctx); }
  // The shape is the load's lag behind the motor in gaps: exactly -1/2 or
  // +1/2 while the motor drags the load along (whatever the gap, so a new
  // gap changes only the take-up rows after each reversal; the fit's
  // deadband iteration relies on that), and in between while the motor
  // crosses the gap. The gap is in front of the load, behind the motor's
  // friction: a reversal spike of the same axis (fitted) pushes the load
  // before the take-up and holds the motor back during it, so the take-up
  // lasts longer (effect_util.h walk_drive_train; the spike's own part of
  // the deviation is the spike's column).
  std::vector<std::string> shape_reads() const override {
    return {spike_name_};
  }
  void design(const FitContext& ctx, double gap_um, Eigen::Ref<Eigen::MatrixXd> cols) const override {
    const CircleTest& t = ctx.test;
    const int slot = effects::slot_of(t, axis_);  // the axis's place in the test's plane
    const double spike_um = effects::fitted_value(ctx, spike_name_, "um");
    const double tau_ms = spike_um != 0 ? effects::fitted_value(ctx, spike_name_, "ms") : 0.0;
    const std::vector<double>& radial = effects::radial_of_slot(t, slot);
    const Eigen::Index rows = cols.rows();
    effects::walk_drive_train(t, slot, ctx.traj.t_s, gap_um, tau_ms > 0 ? spike_um : 0.0, tau_ms,
                              [&](Eigen::Index row, double, double deadband_shape) {
                                if (row < rows) cols(row, 0) = deadband_shape * radial[static_cast<std::size_t>(row)];
                              });
  }
  std::map<std::string, double> report(const Eigen::Ref<const Eigen::VectorXd>& c, double) const override {
    return {{"um", c(0)}};
  }

 private:
  int axis_;
  std::string spike_name_;  // its axis's reversal spike (design() allocates nothing)
};
}  // namespace
std::unique_ptr<Effect> make_backlash(char axis) { return std::make_unique<Backlash>(effects::axis_index(axis)); }
}  // namespace circdiag
