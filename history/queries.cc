#include "queries.h"

#include <algorithm>
#include <cmath>
#include <map>

namespace circdiag::history {

bool effect_trend(Store& store, const std::string& machine, const std::string& effect_spec, double limit,
                  const Limits& limits, EffectTrend& out, std::string& error) {
  out = EffectTrend{};
  out.machine = machine;
  const std::size_t dot = effect_spec.find('.');
  out.effect = effect_spec.substr(0, dot);
  out.param = dot == std::string::npos ? "" : effect_spec.substr(dot + 1);
  const bool first_param = out.param.empty();
  std::vector<SeriesValue> series;
  if (!store.series(machine, out.effect, out.param, series, error)) return false;
  out.limit = limit;
  if (!(limit > 0) && first_param) {
    const auto it = limits.find(out.effect);
    if (it != limits.end()) out.limit = it->second;
  }
  for (const SeriesValue& v : series) out.points.push_back({v.time_s, v.value});
  out.trend = fit_trend(out.points, out.limit);
  return true;
}

bool fleet_status(Store& store, const Limits& limits, std::vector<MachineStatus>& out, std::string& error) {
  out.clear();
  std::vector<ResultRecord> latest;
  if (!store.latest_per_machine(latest, error)) return false;
  std::vector<std::string> effects;
  for (const auto& kv : limits) effects.push_back(kv.first);
  std::vector<SeriesValue> values;
  if (!store.first_params(effects, values, error)) return false;
  // The series of each (machine, effect), in time order.
  std::map<std::pair<std::string, std::string>, std::vector<TrendPoint>> series;
  for (const SeriesValue& v : values) series[{v.machine, v.effect}].push_back({v.time_s, v.value});
  for (const ResultRecord& r : latest) {
    MachineStatus m;
    m.machine = r.machine;
    m.time_utc = r.time_utc;
    m.time_s = r.time_s;
    m.verdict_ok = r.verdict_ok;
    m.reasons = r.reasons;
    for (const auto& [effect, limit] : limits) {
      const auto it = series.find({r.machine, effect});
      if (it == series.end() || it->second.empty()) continue;
      const double last = it->second.back().value, ratio = std::fabs(last) / limit;
      if (ratio > m.worst_ratio) {
        m.worst_ratio = ratio;
        m.worst_effect = effect;
        m.worst_value = last;
        m.worst_limit = limit;
      }
      const Trend t = fit_trend(it->second, limit);
      if (t.has_crossing && (!m.has_crossing || t.crossing_s < m.crossing_s)) {
        m.has_crossing = true;
        m.crossing_effect = effect;
        m.crossing_s = t.crossing_s;
        m.crossing_u_days = t.crossing_u_days;
      }
    }
    out.push_back(std::move(m));
  }
  std::stable_sort(out.begin(), out.end(), [](const MachineStatus& a, const MachineStatus& b) {
    if (a.verdict_ok != b.verdict_ok) return !a.verdict_ok;
    if (a.has_crossing != b.has_crossing) return a.has_crossing;
    if (a.has_crossing && a.crossing_s != b.crossing_s) return a.crossing_s < b.crossing_s;
    if (a.worst_ratio != b.worst_ratio) return a.worst_ratio > b.worst_ratio;
    return a.machine < b.machine;
  });
  return true;
}

}  // namespace circdiag::history
