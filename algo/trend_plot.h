// The trend plot of one effect of one machine (circdiag history trend
// --plot, docs/fleet.md): the values over time, the robust line with its
// 95 % band, the tolerance and the predicted crossing with its uncertainty.
// And the fleet's plot: one bar per machine, its worst effect against its
// limit. PNG, written atomically.
#pragma once
#include <string>
#include <vector>

#include "trend.h"

namespace circdiag {

bool write_trend_plot(const std::vector<TrendPoint>& points, const Trend& trend, double limit,
                      const std::string& title, const std::string& unit, const std::string& png_path,
                      std::string& error);

struct FleetBar {
  std::string machine, label;  // label: "backlash_x 9.1/12 um, crosses 2027-02-03"
  double ratio = 0;            // worst |value| / limit (0 when no limit)
  bool verdict_ok = true;
};
bool write_fleet_plot(const std::vector<FleetBar>& bars, const std::string& png_path, std::string& error);

}  // namespace circdiag
