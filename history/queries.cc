#include "queries.h"

#include <algorithm>
#include <cmath>
#include <map>

#include "series.h"

namespace circdiag::history {

namespace {

// The limit of an effect's first parameter: its own, else its library
// effect's (squareness=30 limits a series' squareness_xy, _zx and _yz, as
// series_verdict does). 0: none.
double limit_of(const Limits& limits, const std::string& effect) {
  auto it = limits.find(effect);
  if (it == limits.end())
    if (const Effect* e = library_effect_of(effect)) it = limits.find(e->name());
  return it == limits.end() ? 0 : it->second;
}

}  // namespace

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
  if (!(limit > 0) && first_param) out.limit = limit_of(limits, out.effect);
  for (const SeriesValue& v : series) out.points.push_back({v.time_s, v.value});
  out.trend = fit_trend(out.points, out.limit);
  return true;
}

bool fleet_status(Store& store, const Limits& limits, std::vector<MachineStatus>& out, std::string& error) {
  out.clear();
  // What an ingest left unfitted (normally nothing: ingest and collect refit).
  std::size_t refitted = 0;
  if (!store.refresh_summaries(refitted, error)) return false;
  std::vector<ResultRecord> latest;
  std::vector<SeriesSummary> series;
  if (!store.summaries(latest, series, error)) return false;
  // Each machine's series with a limit, in the effects' order.
  std::map<std::string, std::map<std::string, std::pair<const SeriesSummary*, double>>> limited;
  for (const SeriesSummary& s : series)
    if (const double limit = limit_of(limits, s.effect); limit > 0 && s.points > 0)
      limited[s.machine][s.effect] = {&s, limit};
  for (const ResultRecord& r : latest) {
    MachineStatus m;
    m.machine = r.machine;
    m.time_utc = r.time_utc;
    m.time_s = r.time_s;
    m.verdict_ok = r.verdict_ok;
    m.reasons = r.reasons;
    for (const auto& [effect, entry] : limited[r.machine]) {
      const SeriesSummary& s = *entry.first;
      const double limit = entry.second;
      const double ratio = std::fabs(s.last_value) / limit;
      if (ratio > m.worst_ratio) {
        m.worst_ratio = ratio;
        m.worst_effect = effect;
        m.worst_value = s.last_value;
        m.worst_limit = limit;
      }
      Trend t = s.fit;
      predict_crossing(t, limit, s.fit_last_s);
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
