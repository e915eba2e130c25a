// The history's answers that the CLI, the panel and the bench share: one
// effect's trend for one machine, and the fleet's status sorted by urgency.
#pragma once
#include <string>
#include <vector>

#include "tolerances.h"
#include "store.h"
#include "trend.h"

namespace circdiag::history {

struct EffectTrend {
  std::string machine, effect, param;  // param resolved ("" given: the first)
  double limit = 0;                    // 0: none
  std::vector<TrendPoint> points;      // oldest first
  Trend trend;
};

// `effect_spec` is "effect" or "effect.param". limit <= 0: from `limits`
// (the first parameter only). False with one line (a database fault); no
// values is no fault (points empty).
bool effect_trend(Store& store, const std::string& machine, const std::string& effect_spec, double limit,
                  const Limits& limits, EffectTrend& out, std::string& error);

struct MachineStatus {
  std::string machine, time_utc;
  double time_s = 0;
  bool verdict_ok = false;
  std::string reasons;
  // The worst limited effect's last value against its limit (ratio 0: none).
  std::string worst_effect;
  double worst_value = 0, worst_limit = 0, worst_ratio = 0;
  // The earliest predicted crossing of any limited effect.
  bool has_crossing = false;
  std::string crossing_effect;
  double crossing_s = 0, crossing_u_days = 0;
};

// One entry per machine, most urgent first: a failed last verdict, then
// the soonest predicted crossing, then the worst ratio, then the name.
bool fleet_status(Store& store, const Limits& limits, std::vector<MachineStatus>& out, std::string& error);

}  // namespace circdiag::history
