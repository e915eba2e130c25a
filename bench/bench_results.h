// The bench's plant: 200 machines x 500 results, each a circdiag JSON
// reduced to what the history reads (bench_history, bench_broker).
#pragma once
#include <chrono>
#include <cstdio>
#include <random>
#include <string>

#include "record.h"

namespace bench {

constexpr int kMachines = 200, kResults = 500;
constexpr double kStart_s = 1767225600;  // 2026-01-01

inline double ms_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

// A result as circdiag writes it, reduced to what the history reads.
inline std::string result_json(int machine, int k, std::mt19937& rng) {
  std::normal_distribution<double> noise(0, 0.3);
  const double backlash = 3 + 0.01 * machine * k / kResults + noise(rng), g = 8 + noise(rng);
  char buf[600];
  std::snprintf(buf, sizeof buf,
                "{\"test\": {\"radius_mm\": 50, \"feed_mm_min\": 1000, \"machine\": \"machine-%03d\", \"time\": \"%s\"},"
                " \"iso230_4\": {\"G_bidirectional_um\": %.4f}, \"model\": {\"effects\": ["
                "{\"name\": \"center\", \"params\": {\"x\": %.4f, \"y\": %.4f}},"
                "{\"name\": \"backlash_x\", \"params\": {\"um\": %.4f}},"
                "{\"name\": \"squareness\", \"params\": {\"urad\": %.4f}}]},"
                " \"verdict\": {\"ok\": %s, \"reasons\": []}}",
                machine, circdiag::history::format_iso_time(kStart_s + k * 86400.0 * 365 / kResults + machine).c_str(), g, noise(rng),
                noise(rng), backlash, 10 + noise(rng), backlash < 12 ? "true" : "false");
  return buf;
}

}  // namespace bench
