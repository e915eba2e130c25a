// What compensate does with one diagnosed effect: the context an effect's
// remedy() (algo/effects/) sees, and the shared helpers for the machine's
// terms (BACKLASH, COMP_FILE tables, the position loop's P/FF1). The
// effects hold the decisions; algo/compensation.cc walks them.
#pragma once
#include <map>
#include <string>

#include "compensation.h"

namespace circdiag {

struct RemedyContext {
  CompensationPlan& plan;
  Proposal& proposal;  // effect, value, unit set; fill compensated/change/reason
  const std::map<std::string, double>& params;  // as diagnosed
  bool significant;                             // it explains at least significant_um
  double significant_um, explains_um;
  double lag_ms;  // the test's mean servo lag
  int axis;       // the effect's axis's slot in the test's plane (0 first, 1 second; 0 for an effect of the plane)

  // The first joint of the test's axis in slot `axis_index` (0 first, 1 second: X, Y in XY).
  JointCompensation& joint(int axis_index) {
    return plan.joints[static_cast<std::size_t>(axis_index)];
  }
  JointCompensation& own_joint() { return joint(axis < 0 ? 0 : axis); }
  double param_or(const std::string& name, double fallback) const {
    auto it = params.find(name);
    return it == params.end() ? fallback : it->second;
  }
  // The reason for leaving an effect below the significance alone.
  void not_significant();
};

namespace remedy {

std::string fmt(const char* format, double v);
// A squareness of `urad` between the plane's first and second axis ("XY",
// "ZX", "YZ") as mechanical advice: p.reason, and p.shim_um when the plan
// has the plane's [CIRCDIAG] SHIM_SPAN_<plane> (the angle times the span);
// a shim above comp_limits::kMaxShimUm is no shim: p.reason says realign.
void squareness_advice(const CompensationPlan& plan, const std::string& plane, double urad, Proposal& p);
std::string joint_key(const JointCompensation& j, const std::string& key);
char axis_name(int axis_index);  // 'X', 'Y', 'Z' (a machine axis: Effect::axis())
// The name of the test's other axis than the effect's own (lateral play, straightness).
char other_axis_name(const RemedyContext& ctx);

// Lost motion on the effect's axis: BACKLASH, or forward/reverse trims of
// the joint's COMP_FILE when it needs a table (written once the plan's
// tables are known: finish_backlash()).
void backlash(RemedyContext& ctx);
// After every remedy: the change text of each backlash proposal.
void finish_backlash(CompensationPlan& plan);
// The X-minus-Y scale error split half on each joint's COMP_FILE.
void scale_difference(RemedyContext& ctx);
// A periodic error of the effect's axis as COMP_FILE trims over the tested span.
void cyclic_table(RemedyContext& ctx);
// An X-minus-Y lag difference by the position loop's P (or advice).
void position_loop_gain(RemedyContext& ctx);

}  // namespace remedy
}  // namespace circdiag
