// make bench: the fleet history at plant scale (issue 17): 200 machines x
// 500 results stored (results/s), then `history fleet` and `history
// trend` over those 100 000 results (ms; target < 100 ms each), on SQLite
// and, given a URL, PostgreSQL.
//   circdiag_bench_history OUT_DIR [postgresql://... [RESULTS_PER_MACHINE]]
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "bench_results.h"
#include "queries.h"
#include "record.h"
#include "store.h"

using namespace circdiag::history;
using namespace bench;

namespace {

int run(const std::string& label, const std::string& url, int per_machine) {
  std::string err;
  auto store = open_store(url, false, err);
  if (!store) {
    std::fprintf(stderr, "bench_history: %s\n", err.c_str());
    return 1;
  }
  std::mt19937 rng(7);
  std::size_t added_total = 0;
  double insert_ms = 0;
  std::vector<ResultRecord> batch;
  for (int k = 0; k < per_machine; ++k) {
    batch.clear();
    for (int m = 0; m < kMachines; ++m) {
      ResultRecord r;
      bool not_a_result = false;
      if (!parse_result(result_json(m, k, rng), "", 0, r, not_a_result, err)) return 1;
      batch.push_back(std::move(r));
    }
    const auto t0 = std::chrono::steady_clock::now();
    std::size_t added = 0;
    if (!store->insert(batch, added, err)) {
      std::fprintf(stderr, "bench_history: %s\n", err.c_str());
      return 1;
    }
    insert_ms += ms_since(t0);
    added_total += added;
  }
  std::printf("%-44s %10.0f results/s  (%zu results, %d machines, batches of %d)\n",
              (label + ": ingest").c_str(), added_total / (insert_ms / 1000), added_total, kMachines, kMachines);
  // The fleet's summaries: one fit per changed series, as ingest does at its end.
  auto t0 = std::chrono::steady_clock::now();
  std::size_t refitted = 0;
  if (!store->refresh_summaries(refitted, err)) {
    std::fprintf(stderr, "bench_history: %s\n", err.c_str());
    return 1;
  }
  std::printf("%-44s %10.1f ms   (%zu series refitted once at the end of the ingest)\n",
              (label + ": summaries refit").c_str(), ms_since(t0), refitted);
  Limits limits{{"backlash_x", 12.0}, {"circularity", 20.0}};
  double fleet_ms = 1e9, trend_ms = 1e9;
  std::vector<MachineStatus> fleet;
  EffectTrend trend;
  for (int rep = 0; rep < 5; ++rep) {
    t0 = std::chrono::steady_clock::now();
    if (!fleet_status(*store, limits, fleet, err)) return 1;
    fleet_ms = std::min(fleet_ms, ms_since(t0));
    t0 = std::chrono::steady_clock::now();
    if (!effect_trend(*store, "machine-150", "backlash_x", 12, limits, trend, err)) return 1;
    trend_ms = std::min(trend_ms, ms_since(t0));
  }
  std::printf("%-44s %10.1f ms   (%zu machines, 2 limited effects, best of 5; target < 100 ms)\n",
              (label + ": history fleet").c_str(), fleet_ms, fleet.size());
  std::printf("%-44s %10.1f ms   (%zu points of one machine, best of 5; target < 100 ms)\n",
              (label + ": history trend").c_str(), trend_ms, trend.points.size());
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  std::setvbuf(stdout, nullptr, _IOLBF, 0);  // each figure as it is measured
  if (argc < 2) {
    std::fprintf(stderr, "usage: circdiag_bench_history OUT_DIR [postgresql://...]\n");
    return 2;
  }
  const int per_machine = argc > 3 ? std::atoi(argv[3]) : kResults;
  if (per_machine < 1 || per_machine > kResults) return 2;
  int rc = run("history SQLite", std::string("sqlite://") + argv[1] + "/bench-history.db", per_machine);
  if (argc > 2 && rc == 0) rc = run("history PostgreSQL", argv[2], per_machine);
  return rc;
}
