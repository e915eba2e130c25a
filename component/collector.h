// circle_diag's collector: the state machine between circle_capture's
// stream and the circle-diag.* pins, without HAL. Fed StreamSamples (and
// the time) by the loop of circle_diag.cc, it collects one test from the
// sample flagged first to the one flagged last into a preallocated
// capture, hands it to an AnalysisWorker, takes the outcome back, and
// decides what the pins say (ok, fault-code, ...) and when status.json is
// rewritten. What it needs from HAL comes through a CollectorPort.
#pragma once
#include <condition_variable>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "diag_config.h"
#include "faults.h"
#include "hal_adapter.h"
#include "results_store.h"
#include "test_pipeline.h"
#include "trajectory.h"

namespace circdiag {

// HAL as the collector sees it (implemented over HalAdapter by circle_diag).
class CollectorPort {
 public:
  virtual ~CollectorPort() = default;
  // One PinValues per loop.
  virtual void publish(const PinValues& pins) = 0;
  // circle-diag.machine-lost: changes on E-stop, un-homing, following error.
  virtual unsigned machine_lost() = 0;
  // circle-diag.diameter-mode: the test's program gave X in diameters (G7). The capture says so
  // (`# diameter_mode: true`); its columns are joint positions, in radius either way.
  virtual bool diameter_mode() { return false; }
  // HalAdapter::signal_writers: -1 no signal on `pin`, else its writers
  // (their pin names in `writer_pins`).
  virtual int signal_writers(const std::string& pin, std::string& signal,
                             std::vector<std::string>& writer_pins) = 0;
};

// Analyses one test at a time away from the collector's loop.
class AnalysisWorker {
 public:
  virtual ~AnalysisWorker() = default;
  // Takes the capture by swapping it with its own buffer (no allocation);
  // called only when the previous outcome was taken.
  virtual void submit(Trajectory& capture, unsigned seq, const CaptureFlags& flags) = 0;
  // The outcome of the submitted test, once it is ready (false until then).
  virtual bool take(Outcome& out) = 0;
};

// The worker of circle_diag: a thread running TestPipeline::run.
class ThreadWorker : public AnalysisWorker {
 public:
  ThreadWorker(TestPipeline& pipeline, std::size_t max_samples);
  ~ThreadWorker() override;  // stop()
  void submit(Trajectory& capture, unsigned seq, const CaptureFlags& flags) override;
  bool take(Outcome& out) override;
  // Finishes the test being analysed (if any) and ends the thread.
  void stop();

 private:
  TestPipeline& pipeline_;
  Trajectory work_;
  std::mutex mu_;
  std::condition_variable cv_;
  bool job_ = false, done_ = false, quit_ = false;
  unsigned seq_ = 0;
  CaptureFlags flags_;
  Outcome result_;
  std::thread thread_;  // last
};

class Collector {
 public:
  // Allocates the capture (MAX_SAMPLES) and the pins' vectors.
  Collector(const Config& c, ResultsStore& store, AnalysisWorker& worker, CollectorPort& port,
            std::size_t effect_pins, std::size_t class_pins);

  // Before the stream: a `.in-progress` marker left by a killed analyser is
  // a lost test (fault 15); a configuration fault is said on stderr.
  // Writes status.json. `now_s`: a steady clock, seconds.
  void start(double now_s);
  // The stream is not there yet (`error` says why): after STREAM_WAIT_S
  // fault no-stream, once. Publishes.
  void stream_missing(double now_s, const std::string& error);
  // The stream was attached.
  void attached(double now_s);
  // Samples read from the stream, in order.
  void feed(const StreamSample* samples, int n, double now_s);
  // Once per loop: takes a finished outcome, checks the writers and the
  // machine-lost count, decides the fault, publishes, writes status.json
  // when something changed.
  void step(double now_s);
  // After the worker stopped: an outcome that came in during shutdown.
  void finish();

  const PinValues& pins() const { return pins_; }
  const std::string& message() const { return message_; }
  bool collecting() const { return collecting_; }
  bool analysing() const { return analysing_; }

 private:
  void check_writers();
  // The test's plane from the command: the axis that stood still is the
  // normal; the capture's columns become the plane's (first, second) axes.
  void take_plane();
  void start_test(unsigned seq);
  void end_test(double now_s);
  bool take_finished();
  void write_status(unsigned seq) const;
  std::string busy_message() const;

  const Config& cfg_;
  ResultsStore& store_;
  AnalysisWorker& worker_;
  CollectorPort& port_;
  // The capture: X and Y in capture_'s x and y columns while collecting,
  // Z beside them; take_plane() swaps the plane's axes into place.
  Trajectory capture_;
  std::vector<double> z_cmd_mm_, z_fb_mm_;
  double cmd_min_mm_[3] = {0, 0, 0}, cmd_max_mm_[3] = {0, 0, 0};

  PinValues pins_;
  bool have_result_ = false;
  double result_time_s_ = 0, test_end_time_s_ = 0;
  double result_latency_ms_ = -1;  // from the end of the last test to its result on the pins
  Fault result_fault_ = Fault::no_result;  // fault of the last finished test (or the state)
  std::string message_ = "no test since the analyser started";
  std::string stem_;

  double started_s_ = 0, attached_s_ = 0;
  bool stream_reported_ = false;
  unsigned machine_lost_ = 0;
  bool machine_lost_pending_ = false;
  // The measured-position pins must carry a signal that something writes.
  Fault writer_fault_ = Fault::none;
  std::string step_generator_pin_, step_generator_key_;  // see CaptureFlags
  std::string writer_message_;
  bool writers_checked_ = false;

  bool collecting_ = false, lost_ = false, too_long_ = false, skipping_ = false;
  unsigned seq_ = 0, skip_seq_ = 0;
  bool analysing_ = false;
  unsigned analysed_seq_ = 0;
  bool dropped_ = false;  // a test ended while the previous one was analysed
  unsigned dropped_seq_ = 0;
};

}  // namespace circdiag
