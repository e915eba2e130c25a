// The shared remedies of algo/remedy.h: what an effect's value changes in
// the machine's INI terms. The text is what `circdiag compensate` prints.
#include "remedy.h"

#include <cmath>
#include <cstdio>
#include <optional>

namespace circdiag {

namespace lim = comp_limits;

void RemedyContext::not_significant() {
  proposal.reason = "not significant (explains " + remedy::fmt("%.2f", explains_um) +
                    " um, below " + remedy::fmt("%.2f", significant_um) + " um): nothing to change";
}

namespace remedy {

std::string fmt(const char* f, double v) {
  char b[64];
  std::snprintf(b, sizeof b, f, v);
  return b;
}

void squareness_advice(const CompensationPlan& plan, const std::string& plane, double urad, Proposal& p) {
  const std::string a(1, plane[0]), b(1, plane[1]);
  const bool vertical = plane != "XY";
  p.reason = "mechanical: " + a + " and " + b + " are " + fmt("%.1f", std::fabs(urad)) +
             " urad out of square (moving " + b + " +100 mm moves " + a + " " + fmt("%+.2f", urad * 0.1) + " um); ";
  const auto span = plan.shim_span_mm.find(plane);
  if (span == plan.shim_span_mm.end()) {
    p.reason += std::string("realign (shim) the ") + (vertical ? "column or the head (a vertical plane)" : "ways") +
                " ([CIRCDIAG] SHIM_SPAN_" + plane + " gives the shim); LinuxCNC's trivkins cannot correct it";
    return;
  }
  const double shim_um = std::fabs(urad) * span->second * 1e-3;  // µrad x mm
  if (shim_um > comp_limits::kMaxShimUm) {
    p.reason += "a shim of " + fmt("%.0f", shim_um) + " um across " + fmt("%.0f", span->second) +
                " mm is no shim: realign the " + (vertical ? "column" : "ways") + " (or check the test's set-up)";
    return;
  }
  p.shim_um = shim_um;
  // A vertical plane is squared at the column (Z), a horizontal one at the second axis's guide.
  const std::string horizontal = plane == "ZX" ? "X" : "Y";
  p.reason += vertical ? "shim " + fmt("%.1f", shim_um) + " um under one foot of the column (its feet " +
                             fmt("%.0f", span->second) + " mm apart along " + horizontal + ", [CIRCDIAG] SHIM_SPAN_" +
                             plane + ") to bring Z square to " + horizontal
                       : "shim " + fmt("%.1f", shim_um) + " um under one support of the " + b + " guide (its supports " +
                             fmt("%.0f", span->second) + " mm apart, [CIRCDIAG] SHIM_SPAN_" + plane + ") to bring " + b +
                             " square to " + a;
  p.reason += "; LinuxCNC's trivkins cannot correct it";
}

std::string joint_key(const JointCompensation& j, const std::string& key) {
  return "[" + j.section + "] " + key;
}

char axis_name(int axis_index) { return static_cast<char>('X' + axis_index); }
char other_axis_name(const RemedyContext& ctx) { return ctx.plan.axis_name(1 - ctx.axis); }

void backlash(RemedyContext& ctx) {
  if (!ctx.significant) return ctx.not_significant();
  ctx.proposal.compensated = true;
  ctx.proposal.backlash_axis = ctx.axis;
  ctx.own_joint().add_backlash_mm = ctx.proposal.value * 1e-3;
}

void finish_backlash(CompensationPlan& plan) {
  // A joint that needs a table gets its backlash in the table too.
  for (auto& p : plan.proposals) {
    if (!p.compensated || p.backlash_axis < 0) continue;
    p.change.clear();
    for (const auto& j : plan.joints) {
      if (j.axis_index != p.backlash_axis) continue;
      const double u = plan.units.per_mm;
      const char* f = u == 1.0 ? "%.4f" : "%.6f";
      p.change +=
          (p.change.empty() ? "" : "; ") +
          (j.needs_table() ? joint_key(j, "COMP_FILE") + ": forward trims " +
                                 fmt(u == 1.0 ? "%+.4f" : "%+.6f", 0.5 * j.add_backlash_mm * u) +
                                 ", reverse trims " +
                                 fmt(u == 1.0 ? "%+.4f" : "%+.6f", -0.5 * j.add_backlash_mm * u) +
                                 " " + plan.units.name
                           : joint_key(j, "BACKLASH") + " " + fmt(f, j.backlash_mm * u) + " -> " +
                                 fmt(f, j.new_backlash_mm() * u) + " " + plan.units.name);
    }
  }
}

void scale_difference(RemedyContext& ctx) {
  if (!ctx.significant) return ctx.not_significant();
  Proposal& p = ctx.proposal;
  p.compensated = true;
  ctx.joint(0).scale_ppm = 0.5 * p.value;
  ctx.joint(1).scale_ppm = -0.5 * p.value;
  p.change = "COMP_FILE tables: " + joint_key(ctx.joint(0), "") + "trim " +
             fmt("%+.2f", -0.5 * p.value) + " um/m " + ctx.plan.axes[0] + ", " + joint_key(ctx.joint(1), "") +
             "trim " + fmt("%+.2f", 0.5 * p.value) + " um/m " + ctx.plan.axes[1] + " (a circle test sees only " +
             ctx.plan.axis_name(0) + " minus " + ctx.plan.axis_name(1) +
             ": half on each; the absolute scale needs a laser)";
}

void cyclic_table(RemedyContext& ctx) {
  Proposal& p = ctx.proposal;
  if (!ctx.significant) return ctx.not_significant();
  if (!ctx.params.count("phase_rad")) {
    p.reason =
        "the result has no phase for it (made by an older circdiag): analyse the capture again";
    return;
  }
  JointCompensation& j = ctx.own_joint();
  p.compensated = true;
  j.cyclic_um = p.value;
  j.cyclic_pitch_mm = ctx.param_or("pitch_mm", 10);
  j.cyclic_phase_rad = ctx.params.at("phase_rad");
  p.change = joint_key(j, "COMP_FILE") + ": trim -" + fmt("%.2f", p.value) +
             " um * sin(2 pi pos / " + fmt("%.3f", j.cyclic_pitch_mm) + " mm " +
             fmt("%+.3f", j.cyclic_phase_rad) + " rad) over " + fmt("%.1f", j.cyclic_from_mm) +
             ".." + fmt("%.1f", j.cyclic_to_mm) + " mm (the tested span)";
}

void position_loop_gain(RemedyContext& ctx) {
  Proposal& p = ctx.proposal;
  CompensationPlan& plan = ctx.plan;
  const double m_s = std::fabs(p.value) * 1e-3;
  const int slow = p.value > 0 ? 0 : 1, fast = 1 - slow;
  JointCompensation &js = ctx.joint(slow), &jf = ctx.joint(fast);
  const std::string slow_axis(1, plan.axis_name(slow)), fast_axis(1, plan.axis_name(fast));
  // every joint of an axis changes alike (a gantry's two sides), so every one needs its P
  auto all_have_p = [&](int ax) {
    for (const auto& jj : plan.joints)
      if (jj.axis_index == ax && !(jj.p_gain && *jj.p_gain > 0)) return false;
    return true;
  };
  auto ff_ok = [](const JointCompensation& jj) {
    return jj.ff1.value_or(0) >= 0 && jj.ff1.value_or(0) < 0.99;
  };
  if (!ctx.significant) {
    ctx.not_significant();
  } else if (!js.p_gain || !jf.p_gain || !(*js.p_gain > 0) || !(*jf.p_gain > 0)) {
    const double tau_s = (ctx.lag_ms + 0.5 * std::fabs(p.value)) * 1e-3;
    p.reason = "the INI has no P for [" + js.section + "] and [" + jf.section +
               "] (the loop is in the drive): raise " + slow_axis +
               "'s position-loop gain Kv so its lag 1/Kv falls by " +
               fmt("%.3f", std::fabs(p.value)) + " ms (about " + fmt("%.1f", 1 / tau_s) + " -> " +
               fmt("%.1f", tau_s - m_s > 0 ? 1 / (tau_s - m_s) : 0.0) +
               " 1/s), or its velocity feed-forward";
    p.change = "drive gain (by hand)";
  } else if (!ff_ok(js) || !ff_ok(jf)) {
    p.reason = "[" + js.section + "] FF1 " + fmt("%.3g", js.ff1.value_or(0)) + ", [" + jf.section +
               "] FF1 " + fmt("%.3g", jf.ff1.value_or(0)) +
               ": with velocity feed-forward near 1 the lag is not (1-FF1)/P; the mismatch is "
               "in the drives or "
               "FF1/FF2: tune by hand (no gain changed)";
  } else {
    const double ff_s = js.ff1.value_or(0), ff_f = jf.ff1.value_or(0);
    const double tau_s = (1 - ff_s) / *js.p_gain, tau_f = (1 - ff_f) / *jf.p_gain;
    // raise the slow axis's gain (at most 2x), or else lower the fast one's (at least 0.5x)
    std::optional<double> ratio;
    int changed_axis = slow;
    std::string how;
    if (tau_s - m_s > 0) {
      const double r = tau_s / (tau_s - m_s);
      if (r <= lim::kMaxGainRatio) {
        ratio = r;
        how = slow_axis + " lags " + fmt("%.3f", std::fabs(p.value)) + " ms more: " + slow_axis +
              " P x" + fmt("%.4f", r) + " (lag (1-FF1)/P " + fmt("%.2f", tau_s * 1e3) + " -> " +
              fmt("%.2f", (tau_s - m_s) * 1e3) + " ms); or FF1 " + fmt("%.3f", ff_s) + " -> " +
              fmt("%.3f", ff_s + m_s * *js.p_gain);
      }
    }
    if (!ratio) {
      const double r = tau_f / (tau_f + m_s);
      if (r >= lim::kMinGainRatio) {
        ratio = r;
        changed_axis = fast;
        how = slow_axis + " lags " + fmt("%.3f", std::fabs(p.value)) + " ms more: " + fast_axis +
              " P x" + fmt("%.4f", r) + " (" + fast_axis + " slowed to match; raising " +
              slow_axis + " would more than double its gain)";
      }
    }
    if (!ratio) {
      p.reason = "the mismatch (" + fmt("%.3f", std::fabs(p.value)) +
                 " ms) needs more than doubling " + slow_axis + "'s P or halving " + fast_axis +
                 "'s: beyond what circdiag changes; tune the loops by hand";
    } else if (!all_have_p(changed_axis)) {
      p.reason = how +
                 "; not written: a joint of that axis has no P in the INI (a gantry's sides "
                 "must change alike)";
    } else if (plan.pid_model != "position-1/s") {
      p.reason = how +
                 "; advice only, not written: the loop model is not stated (set [CIRCDIAG] "
                 "PID_MODEL = "
                 "position-1/s when P is in 1/s with a velocity-command drive)";
    } else {
      p.compensated = true;
      std::string list;
      for (auto& jj : plan.joints)
        if (jj.axis_index == changed_axis) {
          jj.new_p_gain = *jj.p_gain * *ratio;
          list += (list.empty() ? "" : ", ") + joint_key(jj, "P") + " " + fmt("%.4g", *jj.p_gain) +
                  " -> " + fmt("%.4g", *jj.new_p_gain);
        }
      p.change = list + " (" + how + ")";
    }
  }
}

}  // namespace remedy
}  // namespace circdiag
