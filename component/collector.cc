#include "collector.h"

#include <cstdio>
#include <utility>

#include "capture_checks.h"

namespace circdiag {

// ------------------------------------------------------------ worker thread
ThreadWorker::ThreadWorker(TestPipeline& pipeline, std::size_t max_samples) : pipeline_(pipeline) {
  work_.reserve(max_samples);
  thread_ = std::thread([this] {
    std::unique_lock<std::mutex> lk(mu_);
    for (;;) {
      cv_.wait(lk, [this] { return job_ || quit_; });
      if (quit_ && !job_) return;
      lk.unlock();
      Outcome o = pipeline_.run(work_, seq_, flags_);
      lk.lock();
      result_ = std::move(o);
      job_ = false;
      done_ = true;
    }
  });
}

ThreadWorker::~ThreadWorker() { stop(); }

void ThreadWorker::submit(Trajectory& capture, unsigned seq, const CaptureFlags& flags) {
  std::lock_guard<std::mutex> lk(mu_);
  std::swap(capture, work_);
  seq_ = seq;
  flags_ = flags;
  job_ = true;
  cv_.notify_one();
}

bool ThreadWorker::take(Outcome& out) {
  std::lock_guard<std::mutex> lk(mu_);
  if (!done_) return false;
  done_ = false;
  out = std::move(result_);
  return true;
}

void ThreadWorker::stop() {
  {
    std::lock_guard<std::mutex> lk(mu_);
    quit_ = true;
  }
  cv_.notify_one();
  if (thread_.joinable()) thread_.join();
}

// ------------------------------------------------------------ collector
Collector::Collector(const Config& c, ResultsStore& store, AnalysisWorker& worker,
                     CollectorPort& port, std::size_t effect_pins, std::size_t class_pins)
    : cfg_(c), store_(store), worker_(worker), port_(port) {
  capture_.reserve(c.max_samples);
  z_cmd_mm_.reserve(c.max_samples);
  z_fb_mm_.reserve(c.max_samples);
  pins_.effects.assign(effect_pins, 0.0);
  pins_.classes.assign(class_pins, 0.0);
  pins_.fault_code = code(Fault::no_result);
}

void Collector::write_status(unsigned seq) const {
  StatusReport r;
  r.ok = pins_.ok;
  if (!fault_from_code(pins_.fault_code, r.fault)) r.fault = Fault::no_result;
  r.message = message_;
  r.test_seq = seq;
  r.tests = pins_.tests;
  r.result_stem = have_result_ ? stem_ : std::string();
  r.result_latency_ms = result_latency_ms_;
  store_.write_status(r);
}

void Collector::start(double now_s) {
  started_s_ = now_s;
  if (cfg_.config_fault != Fault::none) {
    result_fault_ = cfg_.config_fault;
    pins_.fault_code = code(result_fault_);
    message_ = cfg_.config_message;
    std::fprintf(stderr, "circle_diag: %s: ok stays false (fault %d %s)\n",
                 cfg_.config_message.c_str(), code(cfg_.config_fault),
                 fault_name(cfg_.config_fault));
  }
  if (store_.marker_found()) {
    result_fault_ = Fault::lost_test;
    pins_.fault_code = code(result_fault_);
    message_ = "the analyser was restarted during a test: that test is lost, run it again";
    store_.clear_marker();
  }
  write_status(0);
}

void Collector::stream_missing(double now_s, const std::string& error) {
  if (now_s - started_s_ > cfg_.stream_wait_s && !stream_reported_) {
    stream_reported_ = true;
    result_fault_ = Fault::no_stream;
    pins_.fault_code = code(result_fault_);
    message_ = error + "; waited " + std::to_string(static_cast<int>(cfg_.stream_wait_s)) +
               " s ([CIRCDIAG]STREAM_WAIT_S), still trying";
    std::fprintf(stderr, "circle_diag: %s (fault %d %s)\n", message_.c_str(),
                 code(Fault::no_stream), fault_name(Fault::no_stream));
    write_status(0);
  }
  ++pins_.heartbeat;
  port_.publish(pins_);
}

void Collector::attached(double now_s) {
  if (stream_reported_) {
    result_fault_ = Fault::no_result;
    pins_.fault_code = code(result_fault_);
    message_ = "no test since the analyser started";
    write_status(0);  // status.json no longer says no-stream
  }
  attached_s_ = now_s;
  machine_lost_ = port_.machine_lost();
}

// Checked once the configuration's nets are made (a few seconds after the
// stream exists: TWOPASS links after loading) and again at every test. A
// misspelt X_MEAS_SIGNAL makes a new, empty signal.
void Collector::check_writers() {
  writers_checked_ = true;
  writer_fault_ = Fault::none;
  writer_message_.clear();
  step_generator_pin_.clear();
  step_generator_key_.clear();
  struct M {
    const char* pin;
    const std::string& key_value;
    const char* key;
  };
  // Z only when the INI names its signal ([CIRCDIAG]Z_MEAS_SIGNAL); Y unless
  // the INI names Z's and not Y's (a lathe: X and Z).
  const bool with_z = cfg_.expect.z_meas_signal != "?";
  const bool with_y = cfg_.expect.y_meas_signal != "?" || !with_z;
  for (const M& m : {M{"circle-capture.x-meas", cfg_.expect.x_meas_signal, "X_MEAS_SIGNAL"},
                     M{"circle-capture.y-meas", cfg_.expect.y_meas_signal, "Y_MEAS_SIGNAL"},
                     M{"circle-capture.z-meas", cfg_.expect.z_meas_signal, "Z_MEAS_SIGNAL"}}) {
    if ((m.key[0] == 'Z' && !with_z) || (m.key[0] == 'Y' && !with_y)) continue;
    std::string sig;
    std::vector<std::string> writer_pins;
    int w = port_.signal_writers(m.pin, sig, writer_pins);
    // z-meas on no signal: circdiag_z.hal is not loaded (an XY configuration,
    // perhaps from before the planes, whose INI may name Z's signal anyway):
    // Z is not sampled and every test is XY
    if (w < 0 && m.key[0] == 'Z') continue;
    for (const std::string& p : writer_pins)
      if (step_generator_pin_.empty() && is_step_generator_feedback(p)) {
        step_generator_pin_ = p;
        step_generator_key_ = std::string(m.key) + " = '" + m.key_value + "'";
      }
    if (w > 0) continue;
    writer_fault_ = Fault::no_writer;
    writer_message_ =
        w < 0 ? std::string(m.pin) + " is linked to no signal: [CIRCDIAG]" + m.key +
                    " names nothing to measure (is circdiag.hal loaded after your feedback's HAL "
                    "file?)"
              : std::string("signal '") + sig + "' on " + m.pin + " has no writer: [CIRCDIAG]" +
                    m.key + " = '" + m.key_value +
                    "' names a signal nothing drives (misspelt, or made by "
                    "circdiag.hal itself); name the signal of your feedback, scale or instrument";
    std::fprintf(stderr, "circle_diag: %s: ok stays false (fault %d %s)\n", writer_message_.c_str(),
                 code(Fault::no_writer), fault_name(Fault::no_writer));
    break;
  }
}

void Collector::start_test(unsigned s) {
  check_writers();
  capture_.clear();
  z_cmd_mm_.clear();
  z_fb_mm_.clear();
  collecting_ = true;
  lost_ = too_long_ = false;
  seq_ = s;
  pins_.testing = true;
  message_ = "test " + std::to_string(s) + " running";
  store_.set_marker(s);
  write_status(s);
}

void Collector::take_plane() {
  double range[3];
  for (int a = 0; a < 3; ++a) range[a] = cmd_max_mm_[a] - cmd_min_mm_[a];
  // An integrator's pins are theirs: the plane comes from the path alone.
  // Z still (or unlinked, or a tie): XY as before; else the stiller of X, Y.
  if (range[2] <= range[0] && range[2] <= range[1]) {
    capture_.plane = "XY";
    capture_.axes = {{'x', 'y'}};
  } else if (range[1] <= range[0]) {  // Y still: ZX, first Z, second X
    std::swap(capture_.x_cmd_mm, capture_.y_cmd_mm);  // y <- X
    std::swap(capture_.x_fb_mm, capture_.y_fb_mm);
    std::swap(capture_.x_cmd_mm, z_cmd_mm_);  // x <- Z
    std::swap(capture_.x_fb_mm, z_fb_mm_);
    capture_.plane = "ZX";
    capture_.axes = {{'z', 'x'}};
  } else {  // X still: YZ, first Y, second Z
    std::swap(capture_.x_cmd_mm, capture_.y_cmd_mm);  // x <- Y
    std::swap(capture_.x_fb_mm, capture_.y_fb_mm);
    std::swap(capture_.y_cmd_mm, z_cmd_mm_);  // y <- Z
    std::swap(capture_.y_fb_mm, z_fb_mm_);
    capture_.plane = "YZ";
    capture_.axes = {{'y', 'z'}};
  }
}

void Collector::end_test(double now_s) {
  collecting_ = false;
  take_plane();
  capture_.header.diameter_mode = port_.diameter_mode();
  test_end_time_s_ = now_s;
  if (analysing_) {
    // Dropped: once the previous one's outcome is in, the pins say busy
    // (the newest test gave no result), not that outcome.
    dropped_seq_ = seq_;
    dropped_ = true;
    result_fault_ = Fault::busy;
    message_ = busy_message();
    ++pins_.tests;
    pins_.last_seq = static_cast<int>(seq_);
    return;
  }
  analysing_ = true;
  analysed_seq_ = seq_;
  CaptureFlags flags;
  flags.lost = lost_;
  flags.too_long = too_long_;
  flags.step_generator_pin = step_generator_pin_;
  flags.step_generator_key = step_generator_key_;
  worker_.submit(capture_, seq_, flags);
}

void Collector::feed(const StreamSample* samples, int n, double now_s) {
  for (int i = 0; i < n; ++i) {
    const StreamSample& s = samples[i];
    bool first = s.flags & kFlagFirst, last = s.flags & kFlagLast;
    if (collecting_ &&
        s.seq != seq_) {  // a new test without the end of the last: treat it as cut off
      lost_ = true;
      end_test(now_s);
    }
    if (!collecting_) {
      if (first && !last) {
        skipping_ = false;
        start_test(s.seq);
      } else if (!skipping_ ||
                 s.seq != skip_seq_) {  // joined a test mid-way (analyser started late)
        skipping_ = true;
        skip_seq_ = s.seq;
        result_fault_ = Fault::lost_test;
        have_result_ = false;
        message_ = "joined test " + std::to_string(s.seq) + " mid-way: it is not analysed";
        pins_.last_seq = static_cast<int>(s.seq);
      }
    }
    if (!collecting_) continue;
    if (s.flags & kFlagLost) lost_ = true;
    if (last) {
      end_test(now_s);
      continue;
    }
    // Machine units to mm at this boundary; a joint's feedback without
    // LinuxCNC's own compensation (BACKLASH, COMP_FILE moved the motor by
    // it: the path is pos-cmd, what the joint did is motor-pos-fb -
    // motor-offset - compensation, i.e. joint.N.pos-fb). A scale or an
    // instrument sees the load, which the compensation really moved.
    const double k = cfg_.mm_per_unit;
    const bool joint = cfg_.measured_by == "joint-feedback";
    if (capture_.size() < cfg_.max_samples) {
      const double cmd[3] = {k * s.x_cmd, k * s.y_cmd, k * s.z_cmd};
      for (int a = 0; a < 3; ++a) {
        if (capture_.size() == 0 || cmd[a] < cmd_min_mm_[a]) cmd_min_mm_[a] = cmd[a];
        if (capture_.size() == 0 || cmd[a] > cmd_max_mm_[a]) cmd_max_mm_[a] = cmd[a];
      }
      capture_.push_back(s.t, cmd[0], cmd[1], k * (s.x_meas - (joint ? s.x_comp : 0.0)),
                         k * (s.y_meas - (joint ? s.y_comp : 0.0)));
      z_cmd_mm_.push_back(cmd[2]);
      z_fb_mm_.push_back(k * (s.z_meas - (joint ? s.z_comp : 0.0)));
    } else {
      too_long_ = true;
    }
  }
}

bool Collector::take_finished() {
  Outcome o;
  if (!analysing_ || !worker_.take(o)) return false;
  analysing_ = false;
  result_fault_ = o.fault;
  message_ = o.message;
  pins_.last_seq = static_cast<int>(analysed_seq_);
  ++pins_.tests;
  if (o.have_result) {
    PinValues keep = pins_;
    pins_ = o.pins;
    pins_.tests = keep.tests;
    pins_.last_seq = keep.last_seq;
    pins_.heartbeat = keep.heartbeat;
    have_result_ = true;
    stem_ = o.stem;
    result_time_s_ = -1;  // set by step(), which knows the time
  } else {
    have_result_ = false;
  }
  if (dropped_) {
    dropped_ = false;
    have_result_ = false;
    result_fault_ = Fault::busy;
    message_ = busy_message();
    pins_.last_seq = static_cast<int>(dropped_seq_);
  }
  if (!collecting_) store_.clear_marker();
  return true;
}

std::string Collector::busy_message() const {
  return "test " + std::to_string(dropped_seq_) +
         " ended while the previous one was still analysed: dropped";
}

void Collector::step(double now_s) {
  const bool finished = take_finished();
  if (finished && have_result_ && result_time_s_ < 0) result_time_s_ = now_s;

  if (!writers_checked_ && now_s - attached_s_ > 3.0) check_writers();
  // E-stop, un-homing or a following error since the result: it no
  // longer describes this machine's state (circle_capture counts them).
  const unsigned ml = port_.machine_lost();
  if (ml != machine_lost_) {
    machine_lost_ = ml;
    machine_lost_pending_ = true;
  }
  if (machine_lost_pending_ && !collecting_ && !analysing_) {
    machine_lost_pending_ = false;
    if (have_result_ || result_fault_ == Fault::none || result_fault_ == Fault::out_of_tolerance) {
      have_result_ = false;
      result_fault_ = Fault::machine_lost;
      message_ =
          "E-stop, un-homed or following error since the last result: run the circle test again";
    }
  }

  // What the pins say now.
  const double age = have_result_ ? now_s - result_time_s_ : 0;
  Fault fault = with_staleness(result_fault_, have_result_, age, cfg_.max_age_s);
  const bool busy = collecting_ || analysing_;
  pins_.testing = busy;
  if (busy) fault = Fault::testing;
  if (writer_fault_ != Fault::none && !busy) {
    fault = writer_fault_;
    message_ = writer_message_;
  }
  if (cfg_.config_fault != Fault::none)
    fault = cfg_.config_fault;  // until the configuration is fixed
  const int previous = pins_.fault_code;
  pins_.fault_code = code(fault);
  pins_.age_s = age;
  pins_.ok = fault == Fault::none;
  pins_.result_ready = have_result_ && !busy;
  ++pins_.heartbeat;
  port_.publish(pins_);
  if (finished) result_latency_ms_ = (now_s - test_end_time_s_) * 1000.0;
  if (finished || pins_.fault_code != previous) {
    if (fault == Fault::stale)
      message_ = "the last result is older than MAX_AGE_S: run the circle test again";
    write_status(collecting_ ? seq_ : analysed_seq_);
  }
}

void Collector::finish() {
  if (!take_finished()) return;  // a result that came in during shutdown
  pins_.fault_code = code(result_fault_);
  pins_.ok = result_fault_ == Fault::none;
  write_status(analysed_seq_);
}

}  // namespace circdiag
