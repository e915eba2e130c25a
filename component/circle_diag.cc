// circle_diag: the userspace analyser of circdiag's circle test.
//
// Reads the hal_stream of circle_capture, collects one test from enable's
// rising to its falling edge, analyses it with circdiag_algo in a worker
// thread, writes the capture CSV, the JSON and the plot of each test
// atomically into the results folder (latest.* links to the newest good
// analysis, status.json holds the current state), and publishes the
// circle-diag.* pins. `ok` is true only while a fresh, complete result
// within tolerance exists. Fault codes: algo/faults.h and
// docs/hal-reference.md.
//
// In parts (as a ros2_control controller): configure (diag_config.h:
// arguments, INI; may allocate and fail), the collector (collector.h: the
// state machine fed StreamSamples, no HAL), the per-test pipeline
// (test_pipeline.h), the results store (results_store.h), and the
// publisher here: one PinValues per loop through hal_adapter.cc, the only
// file that includes hal.h. The read loop only copies samples into
// preallocated buffers.
//
// Usage (in a HAL file, see hal/circdiag.hal):
//   loadusr -Wn circle-diag circle_diag --results DIR [--ini FILE] [--key N]
// Without HAL, for checking a capture and the result writing:
//   circle_diag --replay capture.csv --results DIR [--ini FILE]
//   circle_diag --replay xy.csv --replay zx.csv --replay yz.csv ...   (one series)
#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <string>
#include <thread>
#include <vector>

#include "allocator.h"
#include "collector.h"
#include "diag_config.h"
#include "hal_adapter.h"
#include "results_store.h"
#include "test_pipeline.h"
#include "trajectory.h"

namespace circdiag {
namespace {

std::atomic<bool> g_stop{false};
void on_signal(int) { g_stop = true; }

double steady_now_s() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

// The publisher: the collector's view of HAL, through the adapter.
class HalPort : public CollectorPort {
 public:
  explicit HalPort(HalAdapter& hal) : hal_(hal) {}
  void publish(const PinValues& pins) override { hal_.publish(pins); }
  unsigned machine_lost() override { return hal_.machine_lost(); }
  bool diameter_mode() override { return hal_.diameter_mode(); }
  bool program_armed() override { return hal_.program_armed(); }
  int signal_writers(const std::string& pin, std::string& signal,
                     std::vector<std::string>& writer_pins) override {
    return HalAdapter::signal_writers(pin, signal, writer_pins);
  }

 private:
  HalAdapter& hal_;
};

// ------------------------------------------------------------ replay (no HAL)
int replay(const Config& c, ResultsStore& store) {
  if (c.config_fault != Fault::none) {  // CLI: one line, exit 2; status.json says it too
    StatusReport s;
    s.fault = c.config_fault;
    s.message = c.config_message;
    store.write_status(s);
    std::fprintf(stderr, "circle_diag: %s (fault %d %s)\n", c.config_message.c_str(),
                 code(c.config_fault), fault_name(c.config_fault));
    return 2;
  }
  // One capture: one test. Several: the tests of one series, as one program
  // run makes them (the last test's run analyses the series).
  TestPipeline pipeline(c, store);
  std::vector<std::string> stems;
  Outcome o;
  StatusReport s;
  // Every capture read before any is analysed: a bad one is refused with nothing written.
  std::vector<Trajectory> trajs(c.replays.size());
  for (std::size_t i = 0; i < c.replays.size(); ++i) {
    std::string err;
    if (!load_trajectory(c.replays[i], trajs[i], err)) {
      std::fprintf(stderr, "circle_diag: %s\n", err.c_str());
      return 2;
    }
  }
  for (std::size_t i = 0; i < trajs.size(); ++i) {
    CaptureFlags flags;
    if (i + 1 == trajs.size() && i > 0) flags.series_stems = stems;
    o = pipeline.run(trajs[i], static_cast<unsigned>(i), flags);
    s.test_seq = static_cast<unsigned>(i);
    ++s.tests;
    if (!o.have_result) break;  // a series without this test: none
    stems.push_back(o.stem);
  }
  s.fault = o.fault;
  s.result_stem = o.have_result ? o.stem : std::string();
  s.message = o.message;
  if (c.replays.size() > 1 && o.have_result) {
    s.fault = o.series.fault;
    s.message = o.series.message;
    s.series_stem = o.series.have_result ? o.series.stem : std::string();
  } else if (c.replays.size() > 1) {
    s.fault = Fault::series_test_fault;
    s.message = "test " + std::to_string(s.tests) + " of the series: " + o.message;
  }
  s.ok = s.fault == Fault::none;
  store.write_status(s);
  std::printf("%s", store.status_json(s).c_str());
  return s.fault == Fault::none || s.fault == Fault::out_of_tolerance ? 0 : 1;
}

// ------------------------------------------------------------ the HAL loop
int run_hal(const Config& c, ResultsStore& store) {
  TestPipeline pipeline(c, store);
  std::vector<std::string> effect_pins;
  for (const auto& s : pipeline.slots()) effect_pins.push_back(s.pin);
  const std::vector<std::string> class_pins = recognition_pins();
  const std::vector<std::string> series_pins = series_pin_list(pipeline.series());

  HalAdapter hal;
  std::string err;
  if (!hal.init(c.name, effect_pins, class_pins, series_pins, err)) {
    std::fprintf(stderr, "circle_diag: %s\n", err.c_str());
    return 1;
  }
  HalPort port(hal);
  // Buffers: the collector fills its capture, the worker analyses its own;
  // they are swapped (no allocation) when a test ends.
  ThreadWorker worker(pipeline, c.max_samples);
  Collector collector(c, store, worker, port, effect_pins.size(), class_pins.size());
  std::vector<StreamSample> buf(4096);

  // Ready at once: under TWOPASS `loadusr -Wn` runs (and waits for this)
  // before any loadrt, so circle_capture's stream may not exist yet. It is
  // attached below, retried until it appears (fault no-stream after
  // STREAM_WAIT_S, retrying still).
  collector.start(steady_now_s());
  hal.ready();
  while (!g_stop && !hal.attach(c.key, err)) {
    collector.stream_missing(steady_now_s(), err);
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
  }
  collector.attached(steady_now_s());
  while (!g_stop) {
    int n = hal.read(buf.data(), static_cast<int>(buf.size()));
    collector.feed(buf.data(), n, steady_now_s());
    collector.step(steady_now_s());
    if (n == 0) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  worker.stop();
  collector.finish();
  hal.shutdown();
  return 0;
}

}  // namespace
}  // namespace circdiag

int main(int argc, char** argv) {
  using namespace circdiag;
  tune_malloc_for_analysis();
  Config c;
  std::string err;
  bool help = false;
  if (!configure(argc, argv, c, help, err)) {
    std::fprintf(stderr, "circle_diag: %s (see --help)\n", err.c_str());
    return 2;
  }
  if (help) {
    std::fputs(kUsage, stdout);
    return 0;
  }
  if (!ResultsStore::prepare(c.results, err)) {
    std::fprintf(stderr, "circle_diag: %s\n", err.c_str());
    return 2;
  }
  ResultsStore store(c.results, c.measured_by);
  std::signal(SIGTERM, on_signal);
  std::signal(SIGINT, on_signal);
  if (!c.replay.empty()) return replay(c, store);
  return run_hal(c, store);
}
