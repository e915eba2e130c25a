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
  explicit Backlash(int axis) : axis_(axis) {}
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
  // crosses the gap.
  void design(const FitContext& ctx, double gap_um, Eigen::Ref<Eigen::MatrixXd> cols) const override {
    const CircleTest& t = ctx.test;
    const double gap_mm = std::fabs(gap_um) * 1e-3, half_mm = gap_mm / 2;
    const bool deadband = gap_mm > 1e-7;
    const int slot = effects::slot_of(t, axis_);  // the axis's place in the test's plane
    const double* motor = effects::motor_of_slot(t, slot).data();
    const double* velocity = effects::motor_velocity_of_slot(t, slot).data();
    const double* projection = effects::radial_of_slot(t, slot).data();
    const std::size_t n = t.x_motor_mm.size();
    std::size_t k = 0;  // the next trajectory sample to walk over
    if (!deadband) {    // no size yet: a step at each reversal
      int last_sign = 0;
      for (Eigen::Index row = 0; row < cols.rows(); ++row) {
        for (const std::size_t sample = t.index[static_cast<std::size_t>(row)]; k <= sample && k < n; ++k) {
          if (velocity[k] > 1e-6) last_sign = 1;
          if (velocity[k] < -1e-6) last_sign = -1;
        }
        cols(row, 0) = -0.5 * last_sign * projection[row];
      }
      return;
    }
    // Walk the deadband over the whole trajectory so its state is right when a run begins.
    double drive = n > 0 ? motor[0] : 0, last_motor = drive, edge_shape = 0;
    bool at_edge = false;
    for (Eigen::Index row = 0; row < cols.rows(); ++row) {
      const std::size_t sample = t.index[static_cast<std::size_t>(row)];
      for (; k <= sample && k < n; ++k) {
        const double m = motor[k];
        if (m - drive > half_mm) {
          drive = m - half_mm;
          at_edge = true;
          edge_shape = -0.5;
        } else if (m - drive < -half_mm) {
          drive = m + half_mm;
          at_edge = true;
          edge_shape = 0.5;
        } else if (m != last_motor) {
          at_edge = false;
        }
        last_motor = m;
      }
      const double shape = at_edge ? edge_shape : (drive - motor[sample]) / gap_mm;
      cols(row, 0) = shape * projection[row];
    }
  }
  std::map<std::string, double> report(const Eigen::Ref<const Eigen::VectorXd>& c, double) const override {
    return {{"um", c(0)}};
  }

 private:
  int axis_;
};
}  // namespace
std::unique_ptr<Effect> make_backlash(char axis) { return std::make_unique<Backlash>(effects::axis_index(axis)); }
}  // namespace circdiag
