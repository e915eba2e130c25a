// circle_diag's collector without HAL (issue 14 §3): the state machine fed
// StreamSamples of simulated circle tests, with the real per-test pipeline
// (checks, analysis, plot) and the real results store in a temporary
// folder. HAL is replaced by a port that records the published pins (the
// real one is exercised end to end by tests/e2e). Every fault code of
// algo/faults.h is reached here, and what a user checks is asserted: the
// pins (ok, fault-code, values), status.json and the files of the test.
#define BOOST_TEST_MODULE collector
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <boost/test/unit_test.hpp>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <map>
#include <memory>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "analysis.h"
#include "capture_checks.h"
#include "collector.h"
#include "diag_config.h"
#include "json_read.h"
#include "results_store.h"
#include "record.h"
#include "series.h"
#include "store.h"
#include "sim_machine.h"
#include "test_pipeline.h"

using namespace circdiag;

namespace {

// HAL as the collector sees it: the published pins, the machine-lost
// counter of circle_capture, the writers of the measured-position signals.
class TestPort : public CollectorPort {
 public:
  void publish(const PinValues& pins) override {
    last = pins;
    ++published;
  }
  unsigned machine_lost() override { return lost_count; }
  bool diameter_mode() override { return g7; }
  bool program_armed() override { return armed; }
  int signal_writers(const std::string& pin, std::string& signal,
                     std::vector<std::string>& writer_pins) override {
    if (pin == unlinked_pin) return -1;  // e.g. a lathe's circle-capture.y-meas
    signal = "circdiag-x-meas";
    writer_pins.assign(static_cast<std::size_t>(std::max(writers, 0)), writer_pin);
    return writers;
  }
  PinValues last;
  int published = 0;
  unsigned lost_count = 0;
  bool g7 = false;  // circle-diag.diameter-mode
  bool armed = false;  // circle-capture.armed: a program that captured runs on
  int writers = 1;
  std::string writer_pin = "aes-x.load-pos";
  std::string unlinked_pin;
};

// Runs the pipeline in the caller's thread; `hold` keeps the outcome back
// until release() (an analysis still running).
class InlineWorker : public AnalysisWorker {
 public:
  explicit InlineWorker(TestPipeline& p) : pipeline_(p) {}
  void submit(Trajectory& capture, unsigned seq, const CaptureFlags& flags) override {
    std::swap(capture, work_);
    seq_ = seq;
    flags_ = flags;
    pending_ = true;
    ++submitted;
    if (!hold) release();
  }
  bool take(Outcome& out) override {
    if (!ready_) return false;
    ready_ = false;
    out = std::move(result_);
    return true;
  }
  void release() {
    if (!pending_) return;
    pending_ = false;
    result_ = pipeline_.run(work_, seq_, flags_);
    ready_ = true;
  }
  bool hold = false;
  int submitted = 0;

 private:
  TestPipeline& pipeline_;
  Trajectory work_;
  unsigned seq_ = 0;
  CaptureFlags flags_;
  bool pending_ = false, ready_ = false;
  Outcome result_;
};

std::string temp_folder() {
  char tmpl[] = "/tmp/circdiag-collector-XXXXXX";
  BOOST_REQUIRE(::mkdtemp(tmpl));
  return tmpl;
}

// Fixed seeds: the same machines every run.
const Trajectory& machine(const std::string& inject) {
  static std::map<std::string, Trajectory> cache;
  auto it = cache.find(inject);
  if (it != cache.end()) return it->second;
  SimOptions o;
  o.radius_mm = 20;
  o.feed_mm_min = 2000;
  o.seed = 7;
  Trajectory t;
  if (inject.empty()) {
    std::string err;
    BOOST_REQUIRE_MESSAGE(simulate(o, {}, t, err), err);
  } else {
    t = simulated_machine(inject, o);
  }
  return cache[inject] = t;
}

// The stream circle_capture writes for a test: the first sample flagged
// first, then the samples, then one flagged last (not part of the test).
std::vector<StreamSample> stream_of(const Trajectory& t, unsigned seq, std::size_t from = 0,
                                    std::size_t to = static_cast<std::size_t>(-1)) {
  std::vector<StreamSample> v;
  to = std::min(to, t.size());
  for (std::size_t i = from; i < to; ++i) {
    StreamSample s;
    s.t = t.t_s[i];
    s.x_cmd = t.x_cmd_mm[i];
    s.y_cmd = t.y_cmd_mm[i];
    s.x_meas = t.x_fb_mm[i];
    s.y_meas = t.y_fb_mm[i];
    s.seq = seq;
    s.flags = i == from && from == 0 ? kFlagFirst : 0;
    v.push_back(s);
  }
  StreamSample end = v.back();
  end.flags = kFlagLast;
  v.push_back(end);
  return v;
}

// The index of circle-diag.<pin> among the effect pins.
std::size_t slot_index(const TestPipeline& p, const std::string& pin) {
  const auto& s = p.slots();
  for (std::size_t i = 0; i < s.size(); ++i)
    if (s[i].pin == pin) return i;
  BOOST_FAIL("no effect pin " + pin);
  return 0;
}

struct Rig {
  explicit Rig(Config c = base_config()) : cfg(std::move(c)) {
    if (cfg.results.empty()) cfg.results = temp_folder();
    std::string err;
    BOOST_REQUIRE_MESSAGE(ResultsStore::prepare(cfg.results, err), err);
    store = std::make_unique<ResultsStore>(cfg.results, cfg.measured_by);
    store->on_written = [this](const std::string& path, bool complete) {
      written.push_back(path);
      complete_written += complete;
    };
    pipeline = std::make_unique<TestPipeline>(cfg, *store);
    worker = std::make_unique<InlineWorker>(*pipeline);
    collector = std::make_unique<Collector>(cfg, *store, *worker, port, pipeline->slots().size(),
                                            recognition_pins().size());
  }
  ~Rig() { std::system(("rm -rf '" + cfg.results + "'").c_str()); }

  static Config base_config() {
    Config c;
    c.analysis.tolerances.circularity_um = 1000;
    c.max_samples = 200000;
    return c;
  }
  void start_and_attach() {
    collector->start(now);
    collector->attached(now);
    step();
  }
  // Feeds the samples as circle_diag's loop does (4096 per read), a step per read.
  void feed(const std::vector<StreamSample>& v) {
    for (std::size_t i = 0; i < v.size(); i += 4096) {
      const int n = static_cast<int>(std::min<std::size_t>(4096, v.size() - i));
      now += n * 0.001;
      collector->feed(v.data() + i, n, now);
      step();
    }
  }
  void step(double dt_s = 0.005) {
    now += dt_s;
    collector->step(now);
  }
  int fault() const { return port.last.fault_code; }
  JsonValue status() const { return json_file(cfg.results + "/status.json"); }
  static std::string read_text(const std::string& path) {
    std::ifstream f(path, std::ios::binary);
    std::stringstream ss;
    ss << f.rdbuf();
    return ss.str();
  }
  static JsonValue json_file(const std::string& path) {
    JsonValue v;
    std::string err;
    BOOST_REQUIRE_MESSAGE(parse_json(read_text(path), v, err), path + ": " + err);
    return v;
  }
  bool exists(const std::string& name) const {
    struct stat st {};
    return ::stat((cfg.results + "/" + name).c_str(), &st) == 0;
  }
  // The newest .fault.json written.
  JsonValue last_fault_file() const {
    for (auto it = written.rbegin(); it != written.rend(); ++it)
      if (it->size() > 11 && it->compare(it->size() - 11, 11, ".fault.json") == 0)
        return json_file(*it);
    BOOST_FAIL("no .fault.json written");
    return {};
  }
  std::size_t slot(const std::string& pin) const { return slot_index(*pipeline, pin); }

  Config cfg;
  TestPort port;
  std::unique_ptr<ResultsStore> store;
  std::unique_ptr<TestPipeline> pipeline;
  std::unique_ptr<InlineWorker> worker;
  std::unique_ptr<Collector> collector;
  std::vector<std::string> written;
  int complete_written = 0;
  double now = 100;
};

// The pins and status.json agree on one fault, by code and by name.
void expect_fault(const Rig& r, Fault f) {
  BOOST_TEST(r.port.last.fault_code == code(f));
  BOOST_TEST(r.port.last.ok == (f == Fault::none));
  const JsonValue st = r.status();
  BOOST_TEST(st.number_or("fault_code", -1) == code(f));
  BOOST_TEST(st.string_or("fault", "") == fault_name(f));
  BOOST_TEST(st.string_or("fault_kind", "") == fault_kind_name(fault_kind(f)));
}

// A test that gave no result: its capture and a .fault.json with the fault, no latest.*.
void expect_fault_file(const Rig& r, Fault f, const std::string& words) {
  const JsonValue fj = r.last_fault_file();
  BOOST_TEST(fj.number_or("fault_code", -1) == code(f));
  BOOST_TEST(fj.string_or("fault", "") == fault_name(f));
  BOOST_TEST(fj.string_or("message", "").find(words) != std::string::npos,
             fj.string_or("message", ""));
  BOOST_TEST(r.exists(fj.string_or("capture_csv", "?")));
  BOOST_TEST(!r.exists("latest.json"));
}

// One test fed to a fresh collector gives no result: fault `f` on the pins,
// in status.json and in its .fault.json (whose message has `words`).
void expect_refused(const Config& c, const std::vector<StreamSample>& test, Fault f,
                    const std::string& words) {
  Rig r(c);
  r.start_and_attach();
  r.feed(test);
  expect_fault(r, f);
  expect_fault_file(r, f, words);
  BOOST_TEST(!r.port.last.result_ready);
}

}  // namespace

BOOST_AUTO_TEST_CASE(vocabulary_codes_and_names_are_those_of_the_docs) {
  // docs/hal-reference.md, "Fault codes": the codes stay, each name once.
  const std::vector<std::pair<int, std::string>> documented = {{0, "none"},
                                                               {1, "no-result"},
                                                               {2, "out-of-tolerance"},
                                                               {3, "stale"},
                                                               {4, "testing"},
                                                               {10, "overrun"},
                                                               {11, "partial-test"},
                                                               {12, "too-long"},
                                                               {13, "analysis-failed"},
                                                               {14, "write-failed"},
                                                               {15, "lost-test"},
                                                               {16, "busy"},
                                                               {17, "bad-tolerance"},
                                                               {18, "bad-model"},
                                                               {19, "wrong-wiring"},
                                                               {20, "test-mismatch"},
                                                               {21, "no-writer"},
                                                               {22, "cannot-judge"},
                                                               {23, "machine-lost"},
                                                               {24, "no-stream"},
                                                               {25, "series-incomplete"},
                                                               {26, "series-test-fault"}};
  BOOST_TEST(all_faults().size() == documented.size());
  for (const auto& d : documented) {
    Fault by_code, by_name;
    BOOST_TEST_REQUIRE(fault_from_code(d.first, by_code));
    BOOST_TEST_REQUIRE(fault_from_name(d.second, by_name));
    BOOST_TEST(code(by_name) == d.first);
    BOOST_TEST(fault_name(by_code) == d.second);
  }
  Fault f;
  BOOST_TEST(!fault_from_code(5, f));
  BOOST_TEST(!fault_from_name("partial", f));
}

BOOST_AUTO_TEST_CASE(staleness_is_decided_once) {
  BOOST_TEST(code(with_staleness(Fault::none, true, 11, 10)) == code(Fault::stale));
  BOOST_TEST(code(with_staleness(Fault::out_of_tolerance, true, 11, 10)) == code(Fault::stale));
  BOOST_TEST(code(with_staleness(Fault::none, true, 9, 10)) == code(Fault::none));
  BOOST_TEST(code(with_staleness(Fault::partial_test, true, 11, 10)) == code(Fault::partial_test));
  BOOST_TEST(code(with_staleness(Fault::none, false, 11, 10)) == code(Fault::none));
}

BOOST_AUTO_TEST_CASE(no_result_at_start_then_testing_then_a_good_result) {
  Rig r;
  r.start_and_attach();
  expect_fault(r, Fault::no_result);  // 1
  BOOST_TEST(!r.port.last.result_ready);

  const Trajectory& t = machine("backlash_x=8");
  std::vector<StreamSample> s = stream_of(t, 3);
  r.feed(std::vector<StreamSample>(s.begin(), s.begin() + 5000));
  expect_fault(r, Fault::testing);  // 4: while captured
  BOOST_TEST(r.port.last.testing);
  BOOST_TEST(r.exists(".in-progress"));
  r.feed(std::vector<StreamSample>(s.begin() + 5000, s.end()));
  expect_fault(r, Fault::none);  // 0
  BOOST_TEST(r.port.last.result_ready);
  BOOST_TEST(!r.port.last.testing);
  BOOST_TEST(r.port.last.last_seq == 3);
  BOOST_TEST(r.port.last.tests == 1);
  BOOST_TEST(r.port.last.samples == static_cast<int>(t.size()));
  BOOST_TEST(!r.exists(".in-progress"));

  // The pins carry the analysis of the capture.
  AnalysisResult direct;
  std::string err;
  BOOST_REQUIRE_MESSAGE(analyze(t, r.cfg.analysis, direct, err), err);
  BOOST_TEST(r.port.last.circularity_um == direct.iso.G_bidirectional_um,
             boost::test_tools::tolerance(1e-9));
  BOOST_TEST(std::fabs(r.port.last.effects[r.slot("backlash-x-um")] - 8.0) < 0.5);  // injected 8 um
  BOOST_TEST(r.port.last.radius_mm == 20.0, boost::test_tools::tolerance(1e-3));

  // The files: latest.json is this result, named by status.json, with the verdict by code and name.
  const JsonValue st = r.status();
  BOOST_TEST(r.complete_written == 1);
  const JsonValue res = Rig::json_file(r.cfg.results + "/latest.json");
  BOOST_TEST(st.string_or("result", "") == r.written.back().substr(r.cfg.results.size() + 1));
  const JsonValue* verdict = res.find("verdict");
  BOOST_TEST_REQUIRE(verdict);
  BOOST_TEST(verdict->string_or("fault", "") == "none");
  BOOST_TEST(verdict->number_or("fault_code", -1) == 0);
  BOOST_TEST(r.exists("latest.png"));
  BOOST_TEST(r.exists("latest.csv"));
  BOOST_TEST(st.number_or("result_latency_ms", -1) >= 0);
}

BOOST_AUTO_TEST_CASE(out_of_tolerance_then_stale_then_machine_lost) {
  Config c = Rig::base_config();
  c.analysis.tolerances.circularity_um = 3;
  c.max_age_s = 60;
  Rig r(c);
  r.start_and_attach();
  r.feed(stream_of(machine("backlash_x=8"), 1));
  expect_fault(r, Fault::out_of_tolerance);  // 2
  BOOST_TEST(r.port.last.result_ready);
  BOOST_TEST(r.port.last.circularity_um > 3.0);
  BOOST_TEST(r.status().string_or("message", "").find("circularity") != std::string::npos);
  const JsonValue res = Rig::json_file(r.cfg.results + "/latest.json");
  BOOST_TEST(res.find("verdict")->string_or("fault", "") == "out-of-tolerance");

  r.step(59);
  expect_fault(r, Fault::out_of_tolerance);
  BOOST_TEST(r.port.last.age_s == 59.0, boost::test_tools::tolerance(0.01));
  r.step(2);
  expect_fault(r, Fault::stale);  // 3
  BOOST_TEST(r.status().string_or("message", "").find("MAX_AGE_S") != std::string::npos);

  r.port.lost_count = 1;  // E-stop
  r.step();
  expect_fault(r, Fault::machine_lost);  // 23
  BOOST_TEST(!r.port.last.result_ready);
}

BOOST_AUTO_TEST_CASE(machine_lost_waits_for_the_test_in_progress) {
  Rig r;
  r.start_and_attach();
  r.feed(stream_of(machine(""), 1));
  expect_fault(r, Fault::none);
  std::vector<StreamSample> s = stream_of(machine(""), 2);
  r.feed(std::vector<StreamSample>(s.begin(), s.begin() + 100));
  r.port.lost_count = 5;
  r.step();
  expect_fault(r, Fault::testing);  // the test runs on
  r.feed(std::vector<StreamSample>(s.begin() + 100, s.end()));
  // The count changed before that test ended: the new result does not outlive it.
  expect_fault(r, Fault::machine_lost);
}

BOOST_AUTO_TEST_CASE(overrun_when_samples_were_lost) {
  std::vector<StreamSample> s = stream_of(machine(""), 4);
  s[2000].flags |= kFlagLost;
  expect_refused(Rig::base_config(), s, Fault::overrun, "samples were lost");  // 10
}

BOOST_AUTO_TEST_CASE(overrun_when_a_new_test_starts_before_the_end) {
  Rig r;
  r.start_and_attach();
  std::vector<StreamSample> a = stream_of(machine(""), 1), b = stream_of(machine(""), 2);
  a.pop_back();  // the last sample of test 1 never came
  a.insert(a.end(), b.begin(), b.begin() + 10);
  r.feed(a);
  BOOST_TEST(r.worker->submitted == 1);
  expect_fault(r, Fault::testing);  // test 2 is being captured
  r.feed(std::vector<StreamSample>(b.begin() + 10, b.end()));
  expect_fault(r, Fault::none);  // test 2 is good
  BOOST_TEST(r.port.last.tests == 2);
  BOOST_TEST(r.last_fault_file().string_or("fault", "") == "overrun");  // test 1 was cut off
}

BOOST_AUTO_TEST_CASE(partial_test_when_the_circle_is_cut_short) {
  const Trajectory& t = machine("");
  // aborted in the first circle
  expect_refused(Rig::base_config(), stream_of(t, 5, 0, t.size() / 3), Fault::partial_test,
                 "");  // 11
}

BOOST_AUTO_TEST_CASE(too_long_beyond_max_samples) {
  Config c = Rig::base_config();
  c.max_samples = 3000;
  expect_refused(c, stream_of(machine(""), 6), Fault::too_long, "more than 3000 samples");  // 12
}

BOOST_AUTO_TEST_CASE(analysis_failed_on_a_model_the_analysis_refuses) {
  Config c = Rig::base_config();
  c.analysis.effects = "backlash_x,no_such_effect";  // configure() refuses it as bad-model first
  expect_refused(c, stream_of(machine(""), 7), Fault::analysis_failed, "no_such_effect");  // 13
}

BOOST_AUTO_TEST_CASE(write_failed_when_a_link_cannot_be_replaced) {
  Rig r;
  r.start_and_attach();
  BOOST_REQUIRE(::mkdir((r.cfg.results + "/latest.json").c_str(), 0755) ==
                0);  // not replaceable by a link
  r.feed(stream_of(machine(""), 8));
  expect_fault(r, Fault::write_failed);  // 14
  BOOST_TEST(r.status().string_or("message", "").find("latest.json") != std::string::npos);
  BOOST_TEST(!r.port.last.result_ready);
}

BOOST_AUTO_TEST_CASE(lost_test_after_a_restart_during_a_test) {
  Rig first;
  first.start_and_attach();
  std::vector<StreamSample> s = stream_of(machine(""), 9);
  first.feed(std::vector<StreamSample>(s.begin(), s.begin() + 3000));  // killed here
  BOOST_TEST(first.exists(".in-progress"));
  Config c = first.cfg;
  Rig again(c);
  again.start_and_attach();
  expect_fault(again, Fault::lost_test);  // 15
  BOOST_TEST(!again.exists(".in-progress"));
  // The rest of the test arrives: joined mid-way, not analysed.
  again.feed(std::vector<StreamSample>(s.begin() + 3000, s.end()));
  expect_fault(again, Fault::lost_test);
  BOOST_TEST(again.port.last.last_seq == 9);
  BOOST_TEST(again.worker->submitted == 0);
  // The next whole test clears it.
  again.feed(stream_of(machine(""), 10));
  expect_fault(again, Fault::none);
  first.cfg.results.clear();  // one folder, removed once
}

BOOST_AUTO_TEST_CASE(busy_when_a_test_ends_during_the_analysis) {
  Rig r;
  r.start_and_attach();
  r.worker->hold = true;  // the analysis of test 1 takes long
  r.feed(stream_of(machine(""), 1));
  expect_fault(r, Fault::testing);
  r.feed(stream_of(machine(""), 2));
  BOOST_TEST(r.worker->submitted == 1);  // test 2 was not analysed
  expect_fault(r, Fault::testing);
  r.worker->release();
  r.step();
  // Test 1's result is written, but the newest test was dropped: not ok.
  expect_fault(r, Fault::busy);  // 16
  BOOST_TEST(r.complete_written == 1);
  BOOST_TEST(r.port.last.tests == 2);
  BOOST_TEST(r.port.last.last_seq == 2);
  BOOST_TEST(r.status().string_or("message", "").find("test 2") != std::string::npos);
  r.worker->hold = false;
  r.feed(stream_of(machine(""), 3));
  expect_fault(r, Fault::none);
}

// configure() with a real INI read by LinuxCNC's IniFile.
Config configured(const std::string& circdiag_section, std::string& dir) {
  dir = temp_folder();
  const std::string ini = dir + "/machine.ini";
  std::ofstream(ini) << "[EMC]\nMACHINE = test\n\n[TRAJ]\nLINEAR_UNITS = mm\n\n[CIRCDIAG]\n"
                     << circdiag_section << "\n";
  std::string results = dir + "/results", ini_arg = ini;
  std::vector<std::string> args = {"circle_diag", "--results", results, "--ini", ini_arg};
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  Config c;
  bool help = false;
  std::string err;
  BOOST_REQUIRE_MESSAGE(configure(static_cast<int>(argv.size()), argv.data(), c, help, err), err);
  return c;
}

BOOST_AUTO_TEST_CASE(configure_reads_the_ini_with_linuxcnc_iniFile) {
  std::string dir;
  Config c = configured(
      "CIRCULARITY_UM = 12.5\nRESIDUAL_RMS_UM = 3\nMAX_AGE_S = 600\nTEST_RADIUS_MM = 20\n"
      "EFFECT_MAX = backlash_x=4, servo_mismatch=0.5\nMEASURED_BY = linear-scale\n"
      "X_MEAS_SIGNAL = xscale\nSTREAM_KEY = 0x10\nCIRCULARITY_UM = 99",
      dir);
  BOOST_TEST(code(c.config_fault) == code(Fault::none), c.config_message);
  BOOST_TEST(c.analysis.tolerances.circularity_um == 12.5);  // the first value wins, as in LinuxCNC
  BOOST_TEST(c.analysis.tolerances.residual_rms_um == 3.0);
  BOOST_TEST(c.max_age_s == 600.0);
  BOOST_TEST(c.expect.test_radius_mm == 20.0);
  BOOST_TEST(c.analysis.tolerances.effect_max.at("backlash_x") == 4.0);
  BOOST_TEST(c.analysis.tolerances.effect_max.at("servo_mismatch") == 0.5);
  BOOST_TEST(c.measured_by == "linear-scale");
  BOOST_TEST(c.expect.x_meas_signal == "xscale");
  BOOST_TEST(c.key == 16);
  std::system(("rm -rf '" + dir + "'").c_str());
}

// EFFECT_MAX against the planes the machine has (the joints [CIRCDIAG] names):
// a lathe's limit on Y, or a limit on Z where no Z is sampled, is a fault
// naming it; a mill's limits of its XY and ZX tests live side by side.
BOOST_AUTO_TEST_CASE(effect_max_against_the_machines_planes) {
  struct Case {
    const char* joints;
    const char* limits;
    const char* refused;  // "" none
  };
  for (const Case& k : {Case{"X_JOINT = 0\nZ_JOINT = 1", "backlash_z=5, backlash_x=4, squareness=30", ""},
                        Case{"X_JOINT = 0\nZ_JOINT = 1", "backlash_z=5, backlash_y=4, cyclic_y=2", "backlash_y, cyclic_y"},
                        Case{"X_JOINT = 0\nY_JOINT = 1\nZ_JOINT = 2", "backlash_y=4, backlash_z=5", ""},
                        Case{"X_JOINT = 0\nY_JOINT = 1", "backlash_y=4, backlash_z=5", "backlash_z"},
                        Case{"", "backlash_z=5", ""}}) {  // no joints named: nothing to check against
    BOOST_TEST_CONTEXT(k.joints << " / " << k.limits) {
      std::string dir;
      Config c = configured(std::string("CIRCULARITY_UM = 10\nMEASURED_BY = instrument\n") + k.joints +
                                "\nEFFECT_MAX = " + k.limits,
                            dir);
      if (*k.refused) {
        BOOST_TEST(code(c.config_fault) == code(Fault::bad_tolerance));
        BOOST_TEST(c.config_message.find(std::string("limits ") + k.refused + ", which no test") != std::string::npos,
                   c.config_message);
        BOOST_TEST(c.config_message.find('\n') == std::string::npos);
      } else {
        BOOST_TEST(code(c.config_fault) == code(Fault::none), c.config_message);
      }
      std::system(("rm -rf '" + dir + "'").c_str());
    }
  }
}

BOOST_AUTO_TEST_CASE(bad_tolerance_and_bad_model_stay_through_tests) {
  BOOST_TEST_REQUIRE(!std::getenv("CIRCDIAG_MODELS"));
  struct Case {
    const char* section;
    Fault fault;
    const char* words;
  };
  for (const Case& k :
       {Case{"EFFECTS = default", Fault::bad_tolerance, "CIRCULARITY_UM is missing"},
        Case{"CIRCULARITY_UM = -3", Fault::bad_tolerance, "positive number"},
        Case{"CIRCULARITY_UM = 10\nEFFECT_MAX = backlash_x=abc", Fault::bad_tolerance,
             "EFFECT_MAX"},
        Case{"CIRCULARITY_UM = 10\nEFFECT_MAX = squareness=20", Fault::bad_tolerance, "cannot see"},
        Case{"CIRCULARITY_UM = 10\nEFFECTS = backlash_x,bogus", Fault::bad_model, "EFFECTS"},
        Case{"CIRCULARITY_UM = 10\nMODELS = /nonexistent/models", Fault::bad_model, "MODELS"}}) {
    BOOST_TEST_CONTEXT(k.section) {
      std::string dir;
      Config c = configured(k.section, dir);
      BOOST_TEST(code(c.config_fault) == code(k.fault));
      BOOST_TEST(c.config_message.find(k.words) != std::string::npos, c.config_message);
      {
        Rig r(c);
        r.start_and_attach();
        expect_fault(r, k.fault);  // 17, 18 from the start
        r.feed(stream_of(machine(""), 1));
        expect_fault(r, k.fault);  // and after a good test
        expect_fault_file(r, k.fault, k.words);
      }
      // MODELS reaches the analysis in its options, not through the environment.
      BOOST_TEST(!std::getenv("CIRCDIAG_MODELS"));
      if (std::string(k.section).find("MODELS") != std::string::npos)
        BOOST_TEST(c.analysis.models_dir == "/nonexistent/models");
      std::system(("rm -rf '" + dir + "'").c_str());
    }
  }
}

BOOST_AUTO_TEST_CASE(configure_refuses_bad_input_with_one_line) {
  for (const char* section :
       {"CIRCULARITY_UM = 10\nMEASURED_BY = laser", "CIRCULARITY_UM = 10\nMAX_SAMPLES = 12x",
        "CIRCULARITY_UM = 10\nMAX_SAMPLES = 10"}) {
    BOOST_TEST_CONTEXT(section) {
      const std::string dir = temp_folder(), ini = dir + "/m.ini";
      std::ofstream(ini) << "[CIRCDIAG]\n" << section << "\n";
      std::vector<std::string> args = {"circle_diag", "--results", dir, "--ini", ini};
      std::vector<char*> argv;
      for (auto& a : args) argv.push_back(a.data());
      Config c;
      bool help = false;
      std::string err;
      BOOST_TEST(!configure(static_cast<int>(argv.size()), argv.data(), c, help, err));
      BOOST_TEST(!err.empty());
      BOOST_TEST(err.find('\n') == std::string::npos);
      std::system(("rm -rf '" + dir + "'").c_str());
    }
  }
}

BOOST_AUTO_TEST_CASE(wrong_wiring_when_a_measurement_carries_another_axis) {
  Config c = Rig::base_config();
  c.expect.y_meas_signal = "xpos";
  Trajectory t = machine("");
  t.y_fb_mm = t.x_fb_mm;  // Y_MEAS_SIGNAL names X's feedback
  expect_refused(c, stream_of(t, 11), Fault::wrong_wiring, "Y_MEAS_SIGNAL (xpos)");  // 19
}

BOOST_AUTO_TEST_CASE(wrong_wiring_when_x_and_y_are_one_joint) {
  Trajectory t = machine("");
  t.y_cmd_mm = t.x_cmd_mm;
  t.y_fb_mm = t.x_fb_mm;
  expect_refused(Rig::base_config(), stream_of(t, 12), Fault::wrong_wiring, "same joint");
}

BOOST_AUTO_TEST_CASE(test_mismatch_against_the_configured_test) {
  Config c = Rig::base_config();
  c.expect.test_radius_mm = 25;
  expect_refused(c, stream_of(machine(""), 13), Fault::test_mismatch, "radius 20.000");  // 20
  Config f = Rig::base_config();
  f.expect.test_feed_mm_min = 3000;
  expect_refused(f, stream_of(machine(""), 14), Fault::test_mismatch, "TEST_FEED_MM_MIN is 3000");
}

BOOST_AUTO_TEST_CASE(no_writer_at_start_and_at_every_test) {
  Rig r;
  r.port.writers = 0;  // X_MEAS_SIGNAL names a signal nothing drives
  r.start_and_attach();
  expect_fault(r, Fault::no_result);  // the nets are not made yet
  r.step(3.5);
  expect_fault(r, Fault::no_writer);  // 21
  BOOST_TEST(r.status().string_or("message", "").find("has no writer") != std::string::npos);
  r.feed(stream_of(machine(""), 1));
  expect_fault(r, Fault::no_writer);  // a good test does not hide it
  r.port.writers = 1;                 // fixed; checked again at the next test
  r.feed(stream_of(machine(""), 2));
  expect_fault(r, Fault::none);
  r.port.writers = -1;  // linked to no signal
  r.feed(stream_of(machine(""), 3));
  expect_fault(r, Fault::no_writer);
  BOOST_TEST(r.status().string_or("message", "").find("linked to no signal") != std::string::npos);
}

BOOST_AUTO_TEST_CASE(cannot_judge_when_the_measurement_is_the_command) {
  Trajectory t = machine("");
  t.x_fb_mm = t.x_cmd_mm;  // a stepgen's position-fb
  t.y_fb_mm = t.y_cmd_mm;
  expect_refused(Rig::base_config(), stream_of(t, 15), Fault::cannot_judge, "cannot judge");  // 22
}

BOOST_AUTO_TEST_CASE(cannot_judge_when_a_step_generator_writes_the_measurement) {
  // LinuxCNC's stepgen in position mode: its position-fb follows the command
  // through stepgen's own loop (delayed, in steps), so the capture is no echo
  // sample by sample, yet it never sees the machine.
  Rig r;
  r.port.writer_pin = "stepgen.0.position-fb";
  r.start_and_attach();
  r.feed(stream_of(machine("backlash_x=10"), 1));
  expect_fault(r, Fault::cannot_judge);  // 22
  expect_fault_file(r, Fault::cannot_judge, "stepgen.0.position-fb");
  BOOST_TEST(!r.port.last.result_ready);
  BOOST_TEST(!r.port.last.ok);
  r.port.writer_pin = "hm2_7i76e.0.encoder.00.position";  // scales fitted: judged again at the next test
  r.feed(stream_of(machine(""), 2));
  expect_fault(r, Fault::none);
}

BOOST_AUTO_TEST_CASE(step_generator_feedback_pins_are_recognised_by_name) {
  for (const char* pin : {"stepgen.0.position-fb", "hm2_7i76e.0.stepgen.00.position-fb",
                          "hm2_5i25.0.stepgen.03.position-fb", "pluto-step.stepgen.1.position-fb"})
    BOOST_TEST(is_step_generator_feedback(pin), pin);
  for (const char* pin : {"stepgen.0.position-cmd", "hm2_5i25.0.encoder.00.position", "aes-x.load-pos",
                          "mystepgen2.position-fb", "joint.0.motor-pos-fb", "stepgen"})
    BOOST_TEST(!is_step_generator_feedback(pin), pin);
}

BOOST_AUTO_TEST_CASE(no_stream_after_stream_wait_then_cleared_on_attach) {
  Config c = Rig::base_config();
  c.stream_wait_s = 2;
  Rig r(c);
  r.collector->start(r.now);
  r.collector->stream_missing(r.now + 1, "no stream 0x63646731");
  BOOST_TEST(r.port.last.fault_code == code(Fault::no_result));
  r.collector->stream_missing(r.now + 2.5, "no stream 0x63646731");
  expect_fault(r, Fault::no_stream);  // 24
  BOOST_TEST(r.status().string_or("message", "").find("STREAM_WAIT_S") != std::string::npos);
  BOOST_TEST(r.port.published == 2);  // one PinValues per loop, heartbeat counting
  BOOST_TEST(r.port.last.heartbeat == 2u);
  r.now += 3;
  r.collector->attached(r.now);
  r.step();
  expect_fault(r, Fault::no_result);
}

BOOST_AUTO_TEST_CASE(units_of_the_machine_become_mm) {
  Config c = Rig::base_config();
  c.mm_per_unit = 25.4;  // [TRAJ]LINEAR_UNITS = inch
  Rig r(c);
  r.start_and_attach();
  Trajectory t = machine("backlash_x=8");
  for (auto* v : {&t.x_cmd_mm, &t.y_cmd_mm, &t.x_fb_mm, &t.y_fb_mm})
    for (double& x : *v) x /= 25.4;
  r.feed(stream_of(t, 1));
  expect_fault(r, Fault::none);
  BOOST_TEST(r.port.last.radius_mm == 20.0, boost::test_tools::tolerance(1e-3));
  BOOST_TEST(std::fabs(r.port.last.effects[r.slot("backlash-x-um")] - 8.0) < 0.5);
}

// circle_diag's own worker: the analysis on a second thread while the loop
// goes on; the loop sees testing until the outcome is in.
BOOST_AUTO_TEST_CASE(thread_worker_analyses_beside_the_loop) {
  Config c = Rig::base_config();
  c.results = temp_folder();
  ResultsStore store(c.results, c.measured_by);
  TestPipeline pipeline(c, store);
  ThreadWorker worker(pipeline, c.max_samples);
  TestPort port;
  Collector collector(c, store, worker, port, pipeline.slots().size(), recognition_pins().size());
  double now = 10;
  collector.start(now);
  collector.attached(now);
  const std::vector<StreamSample> s = stream_of(machine("backlash_x=8"), 1);
  collector.feed(s.data(), static_cast<int>(s.size()), now);
  collector.step(now);
  BOOST_TEST(port.last.testing);  // analysing, or just finished: never ok before the outcome
  // Steps until the outcome is in (bounded: the analysis takes well under a second).
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  while (collector.analysing() && std::chrono::steady_clock::now() < deadline) {
    std::this_thread::yield();
    collector.step(now += 0.001);
  }
  BOOST_TEST_REQUIRE(!collector.analysing());
  BOOST_TEST(port.last.fault_code == code(Fault::none));
  BOOST_TEST(std::fabs(port.last.effects[slot_index(pipeline, "backlash-x-um")] - 8.0) < 0.5);
  // A test pending when the loop stops is finished by stop(), then taken by finish().
  const std::vector<StreamSample> s2 = stream_of(machine(""), 2);
  collector.feed(s2.data(), static_cast<int>(s2.size()), now);
  worker.stop();
  collector.finish();
  BOOST_TEST(!collector.analysing());
  BOOST_TEST(Rig::json_file(c.results + "/status.json").number_or("test_seq", 0) == 2);
  BOOST_TEST(Rig::json_file(c.results + "/status.json").number_or("tests", 0) == 2);
  std::system(("rm -rf '" + c.results + "'").c_str());
}

// ------------------------------------------------------------ planes (issue 15)
namespace {

// The stream of a test in `plane`: the simulated circle's first and second
// axis on the plane's axes, the third axis standing still at `still_mm`
// (commanded and measured), LinuxCNC's compensation `comp_mm` on every axis.
std::vector<StreamSample> stream_in_plane(const Trajectory& t, const std::string& plane, double still_mm,
                                          double comp_mm = 0) {
  std::vector<StreamSample> v = stream_of(t, 1);
  for (std::size_t i = 0; i < v.size(); ++i) {
    StreamSample& s = v[i];
    const double a_cmd = s.x_cmd, b_cmd = s.y_cmd, a_fb = s.x_meas, b_fb = s.y_meas;
    if (plane == "ZX") {
      s.z_cmd = a_cmd, s.x_cmd = b_cmd, s.z_meas = a_fb, s.x_meas = b_fb;
      s.y_cmd = s.y_meas = still_mm;
    } else if (plane == "YZ") {
      s.y_cmd = a_cmd, s.z_cmd = b_cmd, s.y_meas = a_fb, s.z_meas = b_fb;
      s.x_cmd = s.x_meas = still_mm;
    } else {
      s.z_cmd = s.z_meas = still_mm;
    }
    s.x_comp = s.y_comp = s.z_comp = comp_mm;
  }
  return v;
}

// The capture CSV of the (only) test in the results folder, read back with
// circdiag's own reader; `columns` gets its column names.
Trajectory capture_of(const Rig& r, std::vector<std::string>& columns) {
  std::string name;
  for (const std::string& w : r.written)
    if (w.size() > 11 && w.compare(w.size() - 11, 11, ".fault.json") == 0)
      name = Rig::json_file(w).string_or("capture_csv", "");
  if (name.empty()) name = "latest.csv";
  const std::string path = r.cfg.results + "/" + name;
  Trajectory back;
  std::string err;
  BOOST_REQUIRE_MESSAGE(load_trajectory(path, back, err), path + ": " + err);
  std::ifstream f(path);
  std::string line;
  while (std::getline(f, line) && (line.empty() || line[0] == '#')) {
  }
  columns.clear();
  std::stringstream ss(line);
  for (std::string c; std::getline(ss, c, ',');) columns.push_back(c);
  return back;
}

// The test's plane is the two axes the command moves in: the capture's
// columns are that plane's (first, second) axes, the values those fed, the
// still axis left out, and the reader finds the plane again.
void expect_capture_in_plane(const std::string& plane, const std::vector<std::string>& want_columns) {
  Config c = Rig::base_config();
  c.measured_by = "joint-feedback";
  Rig r(c);
  r.start_and_attach();
  const Trajectory& t = machine("backlash_x=8");
  const double comp_mm = 0.004;  // BACKLASH's share of the motor command: joint feedback loses it
  r.feed(stream_in_plane(t, plane, 12.5, comp_mm));
  BOOST_TEST(r.port.last.tests == 1);
  std::vector<std::string> cols;
  const Trajectory back = capture_of(r, cols);
  BOOST_TEST(cols == want_columns, boost::test_tools::per_element());
  BOOST_TEST(back.plane == plane);
  BOOST_TEST_REQUIRE(back.size() == t.size());
  double worst_mm = 0;
  for (std::size_t i = 0; i < t.size(); ++i)
    for (double d : {back.x_cmd_mm[i] - t.x_cmd_mm[i], back.y_cmd_mm[i] - t.y_cmd_mm[i],
                     back.x_fb_mm[i] - (t.x_fb_mm[i] - comp_mm), back.y_fb_mm[i] - (t.y_fb_mm[i] - comp_mm)})
      worst_mm = std::max(worst_mm, std::fabs(d));
  BOOST_TEST(worst_mm < 1e-6);  // the CSV's 7 decimals
  // The commanded path spans the 20 mm circle's diameter on both axes of the plane.
  const auto span = [](const std::vector<double>& v) {
    const auto mm = std::minmax_element(v.begin(), v.end());
    return *mm.second - *mm.first;
  };
  BOOST_TEST(span(back.x_cmd_mm) == 40.0, boost::test_tools::tolerance(1e-3));
  BOOST_TEST(span(back.y_cmd_mm) == 40.0, boost::test_tools::tolerance(1e-3));
}

}  // namespace

BOOST_AUTO_TEST_CASE(a_zx_test_is_captured_as_zx) {
  expect_capture_in_plane("ZX", {"t", "z_cmd", "x_cmd", "z_fb", "x_fb"});
}

BOOST_AUTO_TEST_CASE(a_yz_test_is_captured_as_yz) {
  expect_capture_in_plane("YZ", {"t", "y_cmd", "z_cmd", "y_fb", "z_fb"});
}

// The recognition pins of a test in each plane: the five classes of its
// plane (recognition-cyclic-z and recognition-cyclic-x in ZX), the one its
// plane lacks 0. The same screw error of the plane's first axis lights
// recognition-cyclic-x in XY and recognition-cyclic-z in ZX.
BOOST_AUTO_TEST_CASE(recognition_pins_follow_the_tests_plane) {
  const std::vector<std::string> pins = recognition_pins();
  const std::vector<std::string> want{"recognition-backlash",       "recognition-reversal-spike",
                                      "recognition-cyclic-x",       "recognition-cyclic-y",
                                      "recognition-scale-mismatch", "recognition-cyclic-z"};
  BOOST_TEST(pins == want, boost::test_tools::per_element());
  auto value = [&](const PinValues& p, const std::string& pin) {
    const auto it = std::find(pins.begin(), pins.end(), pin);
    BOOST_REQUIRE(it != pins.end());
    BOOST_REQUIRE(p.classes.size() == pins.size());
    return p.classes[static_cast<std::size_t>(it - pins.begin())];
  };
  // first: the pin of the first axis's screw class; second: of the other axis of the plane; absent:
  // the third axis's.
  struct Case {
    const char *plane, *first, *second, *absent;
  };
  for (const Case& c :
       {Case{"XY", "recognition-cyclic-x", "recognition-cyclic-y", "recognition-cyclic-z"},
        Case{"ZX", "recognition-cyclic-z", "recognition-cyclic-x", "recognition-cyclic-y"},
        Case{"YZ", "recognition-cyclic-y", "recognition-cyclic-z", "recognition-cyclic-x"}}) {
    Rig r;
    r.start_and_attach();
    r.feed(stream_in_plane(machine("cyclic_x=4,cyclic_x.pitch_mm=6"), c.plane, 12.5));
    BOOST_TEST(r.port.last.tests == 1);
    const PinValues& p = r.port.last;
    BOOST_TEST(value(p, c.first) >= 0.7, c.plane);
    BOOST_TEST(value(p, c.second) < 0.7, c.plane);
    BOOST_TEST(value(p, c.absent) == 0.0, c.plane);
    // The pins are the result's RBF outputs, by class name.
    const JsonValue rbf =
        *Rig::json_file(r.cfg.results + "/latest.json").find("recognition")->find("rbf");
    BOOST_TEST(rbf.members.size() == 5u);
    for (const auto& m : rbf.members) {
      std::string pin = "recognition-" + m.first;
      std::replace(pin.begin(), pin.end(), '_', '-');
      BOOST_TEST(value(p, pin) == m.second.number, boost::test_tools::tolerance(1e-4));
    }
  }
}

// A lathe's test in G7 (circle-diag.diameter-mode on): the capture says what
// the program used, `# diameter_mode: true`, and its columns and values are
// the joints' as in G8 (radius); a G8 test's capture has no such line.
BOOST_AUTO_TEST_CASE(a_g7_test_says_so_in_its_capture) {
  const Trajectory& t = machine("backlash_x=8");
  std::vector<double> x_fb[2];
  for (bool g7 : {false, true}) {
    Config c = Rig::base_config();
    Rig r(c);
    r.port.g7 = g7;
    r.start_and_attach();
    r.feed(stream_in_plane(t, "ZX", 0.0));
    BOOST_TEST(r.port.last.tests == 1);
    std::vector<std::string> cols;
    const Trajectory back = capture_of(r, cols);
    BOOST_TEST(back.header.diameter_mode == g7);
    BOOST_TEST(cols == (std::vector<std::string>{"t", "z_cmd", "x_cmd", "z_fb", "x_fb"}),
               boost::test_tools::per_element());
    x_fb[g7 ? 1 : 0] = back.y_fb_mm;  // X, the plane's second axis
  }
  BOOST_TEST_REQUIRE(x_fb[0].size() == x_fb[1].size());
  double worst_mm = 0;
  for (std::size_t i = 0; i < x_fb[0].size(); ++i) worst_mm = std::max(worst_mm, std::fabs(x_fb[0][i] - x_fb[1][i]));
  BOOST_TEST(worst_mm < 1e-9);  // the same radius values in both modes
}

// Z standing still (or its pins unlinked: 0) is the XY test of before: its
// result and CSV as they were.
BOOST_AUTO_TEST_CASE(an_xy_test_with_z_still_stays_xy) {
  Rig r;
  r.start_and_attach();
  r.feed(stream_in_plane(machine("backlash_x=8"), "XY", -30.0));
  expect_fault(r, Fault::none);
  BOOST_TEST(std::fabs(r.port.last.effects[r.slot("backlash-x-um")] - 8.0) < 0.5);
  std::vector<std::string> cols;
  const Trajectory back = capture_of(r, cols);
  BOOST_TEST(cols == (std::vector<std::string>{"t", "x_cmd", "y_cmd", "x_fb", "y_fb"}),
             boost::test_tools::per_element());
  BOOST_TEST(back.plane == "XY");
  BOOST_TEST(back.header.plane.empty());  // no `# plane:` line in an XY capture
}

// A lathe: X and Z named in the INI, no Y, circle-capture.y-meas linked to
// nothing. Only X's and Z's writers are checked; the ZX test is captured as
// ZX. The same unlinked pin on a mill (Y_MEAS_SIGNAL given) is no-writer.
BOOST_AUTO_TEST_CASE(a_lathe_checks_the_writers_of_x_and_z_only) {
  Config c = Rig::base_config();
  c.expect.x_meas_signal = "circdiag-x-load";
  c.expect.z_meas_signal = "circdiag-z-load";
  Rig r(c);
  r.port.unlinked_pin = "circle-capture.y-meas";
  r.start_and_attach();
  r.feed(stream_in_plane(machine("backlash_x=8"), "ZX", 0.0));
  BOOST_TEST(r.port.last.tests == 1);
  BOOST_TEST(r.port.last.fault_code != code(Fault::no_writer));
  std::vector<std::string> cols;
  BOOST_TEST(capture_of(r, cols).plane == "ZX");

  Config mill = c;
  mill.expect.y_meas_signal = "circdiag-y-load";
  Rig m(mill);
  m.port.unlinked_pin = "circle-capture.y-meas";
  m.start_and_attach();
  m.feed(stream_in_plane(machine("backlash_x=8"), "ZX", 0.0));
  BOOST_TEST(m.port.last.fault_code == code(Fault::no_writer));
}

// ------------------------------------------------------------ series (SERIES_TESTS)
namespace {

// A test of the series in its plane on circdiag's simulator (R 30, F 1500;
// ZX and YZ 220 deg arcs from -20 deg, as nc/circle_series.ngc runs them),
// fixed seeds.
Trajectory plane_machine(const std::string& plane, const std::string& inject, std::uint32_t seed) {
  SimOptions o;
  o.radius_mm = 30;  // at R 20 F 2000 the arcs' ramps leave under 200 deg
  o.feed_mm_min = 1500;
  o.seed = seed;
  o.plane = plane;
  if (plane != "XY") {
    o.arc_start_deg = -20;
    o.arc_length_deg = 220;
  }
  return simulated_machine(inject, o);
}

// circle_capture's stream of a test in its plane: the plane's (first,
// second) columns on their machine axes, the third axis standing still.
std::vector<StreamSample> plane_stream(const Trajectory& t, const std::string& plane, unsigned seq,
                                       std::size_t to = static_cast<std::size_t>(-1)) {
  std::vector<StreamSample> v = stream_of(t, seq, 0, to);
  for (StreamSample& s : v) {
    const double a_cmd = s.x_cmd, b_cmd = s.y_cmd, a_fb = s.x_meas, b_fb = s.y_meas;
    if (plane == "ZX") {  // first Z, second X
      s.z_cmd = a_cmd, s.z_meas = a_fb, s.x_cmd = b_cmd, s.x_meas = b_fb, s.y_cmd = s.y_meas = 0;
    } else if (plane == "YZ") {  // first Y, second Z
      s.y_cmd = a_cmd, s.y_meas = a_fb, s.z_cmd = b_cmd, s.z_meas = b_fb, s.x_cmd = s.x_meas = 0;
    }
  }
  return v;
}

const char* const kPlanes[3] = {"XY", "ZX", "YZ"};
// One machine seen in its three planes: squareness per plane, each axis's backlash.
const std::string kInject[3] = {"backlash_x=8,backlash_y=5,squareness=20",
                                "backlash_z=10,backlash_x=8,squareness=-30",
                                "backlash_y=5,backlash_z=10,squareness=40"};

const std::vector<std::vector<StreamSample>>& series_streams() {
  static std::vector<std::vector<StreamSample>> v;
  if (v.empty())
    for (int k = 0; k < 3; ++k)
      v.push_back(plane_stream(plane_machine(kPlanes[k], kInject[k], 61 + k), kPlanes[k], 11 + k));
  return v;
}

Config series_config(int tests = 3) {
  Config c = Rig::base_config();
  c.series_tests = tests;
  return c;
}

// The value of circle-diag.series.<pin> (and its u).
double series_pin(const Rig& r, const std::string& pin, bool u = false) {
  const auto& slots = r.pipeline->series();
  for (std::size_t i = 0; i < slots.size(); ++i)
    if (slots[i].pin == pin) return r.port.last.series.at(2 * i + (u ? 1 : 0));
  BOOST_FAIL("no series pin " + pin);
  return 0;
}

// The program run: armed with its first capture, idle after the last.
void run_program(Rig& r, const std::vector<std::vector<StreamSample>>& tests, bool ends = true) {
  r.port.armed = true;
  for (const auto& t : tests) {
    r.feed(t);
    r.step(1.0);  // the next test's approach
  }
  if (!ends) return;
  r.port.armed = false;
  r.step();
}

}  // namespace

BOOST_AUTO_TEST_CASE(a_series_of_one_program_run_is_analysed_jointly) {
  Rig r(series_config());
  r.start_and_attach();
  const auto& streams = series_streams();
  // Between the tests of the series: testing, never one test's result.
  run_program(r, {streams[0]}, false);
  expect_fault(r, Fault::testing);
  BOOST_TEST(r.port.last.testing);
  BOOST_TEST(!r.port.last.series_active);
  BOOST_TEST(r.exists("latest.json"));  // the test's own result, as without a series
  run_program(r, {streams[1], streams[2]});

  // The series is the result: ok from its verdict, the joint values on the pins.
  expect_fault(r, Fault::none);
  BOOST_TEST(r.port.last.series_active);
  BOOST_TEST(r.port.last.series_ok);
  BOOST_TEST(r.port.last.series_tests == 3);
  BOOST_TEST(r.port.last.tests == 3);
  BOOST_TEST(r.port.last.series_inconsistencies == 0);
  struct Want {
    const char* pin;
    double value;
  };
  for (const Want& w :
       {Want{"series.squareness-xy-urad", 20}, Want{"series.squareness-zx-urad", -30},
        Want{"series.squareness-yz-urad", 40}, Want{"series.backlash-x-um", 8},
        Want{"series.backlash-y-um", 5}, Want{"series.backlash-z-um", 10}}) {
    const double v = series_pin(r, w.pin), u = series_pin(r, w.pin, true);
    BOOST_TEST(std::fabs(v - w.value) < 0.15 * std::fabs(w.value),
               w.pin << " " << v << " (injected " << w.value << ")");
    BOOST_TEST((u > 0 && u < 0.1 * std::fabs(w.value)), w.pin << " u " << u);
  }
  // The single-test pins are the last test's own (YZ), as before.
  BOOST_TEST(std::fabs(r.port.last.effects[r.slot("squareness-urad")] - 40) < 6);

  // The files: series-<stamp>.json in `circdiag series --json`'s shape, its plot, linked;
  // status.json names it; each test kept its own result.
  const JsonValue st = r.status();
  const JsonValue sj = Rig::json_file(r.cfg.results + "/latest-series.json");
  BOOST_TEST(st.string_or("series_result", "").rfind("series-", 0) == 0);
  BOOST_TEST(r.exists(st.string_or("series_result", "?")));
  BOOST_TEST(st.string_or("result", "").rfind("circdiag-", 0) ==
             0);  // the last test's own, as before
  BOOST_TEST(r.exists("latest-series.png"));
  BOOST_TEST(sj.find("verdict")->string_or("fault", "") == "none");
  BOOST_TEST_REQUIRE(sj.find("tests"));
  BOOST_TEST(sj.find("tests")->items.size() == 3u);
  BOOST_TEST(sj.find("series")->number_or("tests", 0) == 3);
  BOOST_TEST(r.complete_written == 3);

  // The same code as `circdiag series`: its joint values from the three captures.
  std::vector<std::string> csvs;
  for (const JsonValue& f : sj.find("circdiag")->find("test_results")->items)
    csvs.push_back(r.cfg.results + "/" + f.text.substr(0, f.text.size() - 5) + ".csv");
  SeriesOptions so;
  so.analysis = r.cfg.analysis;
  so.analysis.suggestions = false;
  SeriesResult direct;
  std::string err;
  BOOST_REQUIRE_MESSAGE(analyze_series(csvs, so, direct, err), err);
  for (const char* name : {"squareness_zx", "backlash_z"}) {
    const JointEffect* e = find_joint(direct, name);
    BOOST_TEST_REQUIRE(e);
    const std::string pin =
        std::string("series.") + (name[0] == 's' ? "squareness-zx-urad" : "backlash-z-um");
    BOOST_TEST(series_pin(r, pin) == e->fitted.params.begin()->second,
               boost::test_tools::tolerance(1e-9));
  }

  // A test alone in the next program: its own result, the series no longer the latest.
  run_program(r, {stream_of(machine("backlash_x=8"), 20)});
  expect_fault(r, Fault::none);
  BOOST_TEST(!r.port.last.series_active);
  BOOST_TEST(!r.port.last.series_ok);
  BOOST_TEST((r.status().find("series_result")->kind == JsonValue::Kind::null));
}

// The fleet (docs/fleet.md, "Series"): the series result names its machine,
// time and its tests' results by their ids (the SHA-256 of each file), is
// queued for MQTT after them like a single result, and the history links it
// to its tests by those ids (no `# time:` in circle_diag's captures).
BOOST_AUTO_TEST_CASE(a_series_names_its_tests_results_and_is_queued_for_the_fleet) {
  Config c = series_config();
  c.machine_name = "mill-4";
  c.mqtt_url = "tcp://127.0.0.1:9";  // no broker: everything stays queued on disk
  Rig r(c);
  r.start_and_attach();
  run_program(r, series_streams());
  expect_fault(r, Fault::none);
  const std::string series_text = Rig::read_text(r.cfg.results + "/latest-series.json");
  const JsonValue sj = Rig::json_file(r.cfg.results + "/latest-series.json");
  BOOST_TEST(sj.find("series")->string_or("machine", "") == "mill-4");
  double t = 0;
  BOOST_TEST(history::parse_iso_time(sj.find("series")->string_or("time", ""), t));
  const JsonValue* files = sj.find("circdiag")->find("test_results");
  const JsonValue* ids = sj.find("circdiag")->find("test_result_ids");
  BOOST_TEST_REQUIRE(ids);
  BOOST_TEST_REQUIRE(ids->items.size() == 3u);
  std::vector<std::string> test_texts;
  for (std::size_t i = 0; i < 3; ++i) {
    test_texts.push_back(Rig::read_text(r.cfg.results + "/" + files->items[i].text));
    BOOST_TEST(ids->items[i].text == history::content_hash(test_texts.back()));
  }
  // The queue: the three tests' results, then the series', each as written.
  std::vector<std::string> queued;
  for (int k = 1; k <= 4; ++k) {
    char name[32];
    std::snprintf(name, sizeof name, "/mqtt-queue/%012d.json", k);
    queued.push_back(Rig::read_text(r.cfg.results + name));
  }
  for (std::size_t i = 0; i < 3; ++i) BOOST_TEST((queued[i] == test_texts[i]), "queued test " << i);
  BOOST_TEST((queued[3] == series_text));
  // The history stores the series linked to its three tests.
  const std::string db = r.cfg.results + "/history.db";
  std::string err;
  auto store = history::open_store(db, false, err);
  BOOST_TEST_REQUIRE(static_cast<bool>(store), err);
  std::vector<history::ResultRecord> records(4);
  for (std::size_t i = 0; i < 4; ++i) {
    bool not_a_result = false;
    BOOST_TEST_REQUIRE(history::parse_result(queued[i], "", 0, records[i], not_a_result, err), err);
  }
  BOOST_TEST(records[3].kind == "series");
  BOOST_TEST(records[3].machine == "mill-4");
  BOOST_TEST(records[3].plane == "XY+ZX+YZ");
  std::size_t added = 0;
  BOOST_TEST_REQUIRE(store->insert(records, added, err), err);
  BOOST_TEST(added == 4u);
  std::vector<history::ResultRecord> rows;
  BOOST_TEST_REQUIRE(store->list({}, rows, err), err);
  for (const history::ResultRecord& row : rows)
    BOOST_TEST(row.member_of == (row.kind == "series" ? std::string() : records[3].id), row.plane);
  std::string param;
  std::vector<history::SeriesValue> points;
  BOOST_TEST_REQUIRE(store->series("mill-4", "backlash_z", param, points, err), err);
  BOOST_TEST(points.size() == 1u);  // the joint value; ZX's and YZ's own superseded
}

BOOST_AUTO_TEST_CASE(a_faulty_series_gives_a_named_fault_never_half_a_result) {
  const auto& streams = series_streams();
  {  // the program ends after two of three tests
    Rig r(series_config());
    r.start_and_attach();
    run_program(r, {streams[0], streams[1]});
    expect_fault(r, Fault::series_incomplete);  // 25
    BOOST_TEST(!r.port.last.series_active);
    BOOST_TEST(!r.port.last.result_ready);
    BOOST_TEST(!r.exists("latest-series.json"));
    BOOST_TEST(r.status().string_or("message", "").find("2 of 3") != std::string::npos);
  }
  {  // a test of the series cut short (an abort): its own fault named, no series
    Rig r(series_config());
    r.start_and_attach();
    const Trajectory zx = plane_machine("ZX", kInject[1], 62);
    run_program(r, {streams[0], plane_stream(zx, "ZX", 12, zx.size() / 3), streams[2]});
    expect_fault(r, Fault::series_test_fault);  // 26
    const std::string m = r.status().string_or("message", "");
    BOOST_TEST(m.find("test 2 of the series") != std::string::npos, m);
    BOOST_TEST(m.find("partial-test") != std::string::npos, m);
    BOOST_TEST(!r.exists("latest-series.json"));
    BOOST_TEST(!r.port.last.ok);
  }
  {  // a series out of tolerance (EFFECT_MAX squareness=35: YZ's 40): the gate's ok is the series'
    Config c = series_config();
    c.analysis.tolerances.effect_max["squareness"] = 35;
    Rig r(c);
    r.start_and_attach();
    run_program(r, streams);
    expect_fault(r, Fault::out_of_tolerance);
    BOOST_TEST(r.port.last.series_active);
    BOOST_TEST(!r.port.last.series_ok);
    const JsonValue sj = Rig::json_file(r.cfg.results + "/latest-series.json");
    BOOST_TEST(sj.find("verdict")->string_or("fault", "") == "out-of-tolerance");
    BOOST_TEST(r.status().string_or("message", "").find("series squareness_yz") !=
               std::string::npos);
  }
  {  // without SERIES_TESTS (a configuration from before): each test alone, as today
    Rig r;
    r.start_and_attach();
    run_program(r, {streams[0], streams[1]}, false);
    expect_fault(r, Fault::none);
    BOOST_TEST(r.port.last.result_ready);
    BOOST_TEST(!r.port.last.series_active);
    BOOST_TEST(!r.exists("latest-series.json"));
    BOOST_TEST(r.status().string_or("result", "").rfind("circdiag-", 0) == 0);
    BOOST_TEST((r.status().find("series_result")->kind == JsonValue::Kind::null));
  }
  {  // SERIES_TESTS set, one test in its program (run_circle_test.ngc): that test alone
    Rig r(series_config());
    r.start_and_attach();
    run_program(r, {streams[0]});
    expect_fault(r, Fault::none);
    BOOST_TEST(!r.port.last.series_active);
  }
  {  // SERIES_TESTS = 2 and a program of three tests: a series of the first two, then the third
     // alone
    Rig r(series_config(2));
    r.start_and_attach();
    run_program(r, {streams[0], streams[1]}, false);
    expect_fault(r, Fault::none);
    BOOST_TEST(r.port.last.series_active);
    BOOST_TEST(r.port.last.series_tests == 2);
    BOOST_TEST(std::fabs(series_pin(r, "series.backlash-x-um") - 8) < 1.2);
    run_program(r, {streams[2]});
    expect_fault(r, Fault::none);
    BOOST_TEST(!r.port.last.series_active);
    BOOST_TEST(r.port.last.tests == 3);
  }
  {  // SERIES_TESTS with circdiag.hal's program-armed net missing: no-writer, named
    Rig r(series_config());
    r.port.unlinked_pin = "circle-diag.program-armed";
    r.start_and_attach();
    r.step(4);
    expect_fault(r, Fault::no_writer);
    BOOST_TEST(r.status().string_or("message", "").find("program-armed") != std::string::npos);
  }
  {  // SERIES_TESTS read from the INI; a bad value is a configuration fault
    std::string dir;
    Config c = configured("CIRCULARITY_UM = 20\nSERIES_TESTS = 6", dir);
    BOOST_TEST(c.series_tests == 6);
    std::system(("rm -rf '" + dir + "'").c_str());
    c = configured("CIRCULARITY_UM = 20\nSERIES_TESTS = 1", dir);
    BOOST_TEST(code(c.config_fault) == code(Fault::bad_tolerance));
    BOOST_TEST(c.config_message.find("SERIES_TESTS") != std::string::npos);
    BOOST_TEST(c.series_tests == 0);
    std::system(("rm -rf '" + dir + "'").c_str());
  }
}
