#include "test_pipeline.h"

#include <algorithm>
#include <array>
#include <cctype>
#include <cmath>
#include <thread>

#include "capture_checks.h"
#include "effect.h"
#include "measurement_source.h"
#include "mqtt.h"
#include "record.h"
#include "plot.h"
#include "recognition/machines.h"
#include "series.h"
#include "trace_format.h"

namespace circdiag {
namespace {

std::string hyphen(std::string s) {
  for (char& ch : s)
    if (ch == '_') ch = '-';
  return s;
}

// The fault of a failed analysis: an aborted, held or otherwise
// incomplete circle is a partial test; anything else an analysis failure.
Fault fault_of(AnalysisFailure failure) {
  switch (failure) {
    case AnalysisFailure::incomplete_test:
    case AnalysisFailure::not_a_circle_test:
      return Fault::partial_test;
    default:
      return Fault::analysis_failed;
  }
}

// Writes a capture CSV on its own thread; wait() gives the outcome (once
// joined, again the same). The destructor joins, so no path leaves it running.
class CaptureWriter {
 public:
  CaptureWriter(std::string path, const Trajectory& traj)
      : thread_([this, path = std::move(path), &traj] {
          ok_ = write_trajectory_csv(path, traj, error_);
        }) {}
  ~CaptureWriter() {
    if (thread_.joinable()) thread_.join();
  }
  bool wait(std::string& error) {
    if (thread_.joinable()) thread_.join();
    if (!ok_) error = error_;
    return ok_;
  }

 private:
  bool ok_ = false;
  std::string error_;
  std::thread thread_;  // last: starts after ok_ and error_ exist
};

}  // namespace

std::vector<EffectSlot> effect_slots() {
  std::vector<EffectSlot> v;
  for (const auto& e : effect_library())
    for (const ParamSpec& p : e->params())
      v.push_back({e->name(), p.name, param_pin_name(e->name(), p)});
  return v;
}

std::vector<SeriesSlot> series_slots() {
  std::vector<SeriesSlot> v;
  for (const auto& e : effect_library())
    for (const ParamSpec& p : e->params()) {
      const std::vector<std::string> joined = series_joined_names(e->name());
      const std::vector<std::string> pins = series_pin_names(e->name(), p);
      for (std::size_t i = 0; i < joined.size() && i < pins.size(); ++i)
        v.push_back({joined[i], p.name, pins[i]});
    }
  return v;
}

std::vector<std::string> series_pin_list(const std::vector<SeriesSlot>& slots) {
  std::vector<std::string> v;
  for (const SeriesSlot& s : slots) {
    v.push_back(s.pin);
    v.push_back(s.pin + "-u");
  }
  return v;
}

const std::vector<std::string>& recognition_classes() {
  static const std::vector<std::string> v = [] {
    std::vector<std::string> names;
    for (const char* plane : {"XY", "ZX", "YZ"}) {
      std::array<char, 2> axes{};
      plane_axes(plane, axes);
      for (const std::string& k : recognition::class_names_in_plane(axes))
        if (std::find(names.begin(), names.end(), k) == names.end()) names.push_back(k);
    }
    return names;
  }();
  return v;
}

std::vector<std::string> recognition_pins() {
  std::vector<std::string> v;
  for (const auto& k : recognition_classes()) v.push_back("recognition-" + hyphen(k));
  return v;
}

TestPipeline::TestPipeline(const Config& c, ResultsStore& store)
    : cfg_(c), store_(store), slots_(effect_slots()), series_slots_(series_slots()) {}

// The faults found before the analysis: the configuration, the capture, the
// wiring (Fault::none: go on).
Outcome TestPipeline::checked(const Trajectory& traj, const CaptureFlags& flags) {
  Outcome o;
  o.fault = Fault::none;
  if (cfg_.config_fault != Fault::none) {
    o.fault = cfg_.config_fault;
    o.message = cfg_.config_message;
  } else if (flags.lost) {
    o.fault = Fault::overrun;
    o.message = "samples were lost during the capture (the stream was full): the test is not used";
  } else if (flags.too_long) {
    o.fault = Fault::too_long;
    o.message =
        "the test had more than " + std::to_string(cfg_.max_samples) + " samples (MAX_SAMPLES)";
  } else if (!flags.step_generator_pin.empty()) {
    o.fault = Fault::cannot_judge;
    o.message = "cannot judge: [CIRCDIAG]" + flags.step_generator_key + " is written by " +
                flags.step_generator_pin +
                ", a step generator's count of the steps it was told to make - it follows the "
                "command, not the machine: measure with a linear scale or an instrument";
  } else if (CheckOutcome c = check_capture(traj, cfg_.expect)) {
    o.fault = c.fault;
    o.message = c.message;
  }
  return o;
}

Outcome TestPipeline::run(const Trajectory& traj, unsigned seq, const CaptureFlags& flags) {
  Outcome o = checked(traj, flags);
  o.stem = store_.new_stem(seq);
  std::string err;
  // The capture is kept whatever the analysis says. It is written on a
  // second thread while the analysis runs; nothing is published before
  // it is on disk (wait() before any result file or link).
  CaptureWriter csv(store_.path(o.stem, ".csv"), traj);
  if (o.fault == Fault::none) {
    AnalysisResult r;
    CircleTest test;
    std::string test_error;
    // Validate before work: a capture of another test than the configured
    // one is refused before it is analysed.
    CheckOutcome mismatch;
    if (find_circle_test(traj, test, test_error)) mismatch = check_test(test, cfg_.expect);
    if (mismatch) {
      o.fault = mismatch.fault;
      o.message = mismatch.message;
    } else if (!analyze(traj, cfg_.analysis, r, err)) {
      o.fault = fault_of(r.failure);
      o.message = err;
    } else {
      fill_pins(r, o.pins);
      o.pins.samples = static_cast<int>(traj.size());
      if (!cfg_.machine_name.empty()) r.machine = cfg_.machine_name;
      if (r.time_utc.empty()) r.time_utc = utc_now();  // DESIGN.md: ISO 8601, UTC
      std::string json = to_json(r);
      std::size_t brace = json.find('{');
      std::vector<std::string> sees, blind;
      visibility(cfg_.measured_by, sees, blind, {{r.test.axes[0], r.test.axes[1]}});
      std::string extra = "\n  \"circdiag\": {\"test_seq\": " + std::to_string(seq) +
                          ", \"captured_at\": \"" + iso_now() + "\", \"capture_csv\": \"" + o.stem +
                          ".csv\", \"plot\": \"" + o.stem + ".png\", \"measured_by\": \"" +
                          cfg_.measured_by + "\", \"sees\": " + json_list(sees) +
                          ", \"blind_to\": " + json_list(blind) + "},";
      if (brace != std::string::npos) json.insert(brace + 1, extra);
      if (!csv.wait(err)) return write_failed(o, err);
      if (!write_plots(r, store_.path(o.stem, ".png"), err)) return write_failed(o, "plot: " + err);
      if (!store_.write_result(o.stem, json, err)) return write_failed(o, err);
      // The fleet (docs/fleet.md): queued on disk, sent by its own thread; the gate never waits.
      if (!history::publish_result(cfg_.results, cfg_.mqtt_url, cfg_.mqtt_credentials, json, err))
        std::fprintf(stderr, "circle_diag: MQTT: %s\n", err.c_str());
      o.have_result = true;
      o.fault = verdict_fault(r.verdict.ok);
      for (std::size_t i = 0; i < r.verdict.reasons.size(); ++i)
        o.message += (i ? "; " : "") + r.verdict.reasons[i];
      if (o.message.empty()) o.message = "within tolerance";
    }
  }
  if (!csv.wait(err)) return write_failed(o, err);
  if (!o.have_result && !store_.write_fault(o.stem, seq, o.fault, o.message, traj.size(), err))
    return write_failed(o, err);
  if (o.have_result && !flags.series_stems.empty()) {
    std::vector<std::string> stems = flags.series_stems;
    stems.push_back(o.stem);
    o.series = run_series(stems, seq);
  }
  return o;
}

SeriesOutcome TestPipeline::run_series(const std::vector<std::string>& stems, unsigned seq) {
  SeriesOutcome so;
  so.ran = true;
  so.stem = store_.new_series_stem(seq);
  std::vector<std::string> files;
  for (const std::string& st : stems) files.push_back(store_.path(st, ".csv"));
  SeriesOptions options;
  options.analysis = cfg_.analysis;
  options.analysis.suggestions = false;  // as `circdiag series`: each test's model, no tries on top
  SeriesResult r;
  std::string err;
  if (!analyze_series(files, options, r, err)) {
    so.fault = Fault::analysis_failed;
    so.message = "series of " + std::to_string(stems.size()) + " tests: " + err;
    if (!store_.write_series_fault(so.stem, so.fault, so.message, stems, err)) {
      so.fault = Fault::write_failed;
      so.message = "cannot write the results: " + err;
    }
    return so;
  }
  // The fleet history's keys (docs/fleet.md, "Series"): the machine and time as
  // a single result has them, and each test's own result by its id (the
  // SHA-256 of its file, as the history keys it).
  if (!cfg_.machine_name.empty()) r.machine = cfg_.machine_name;
  r.time_utc = utc_now();
  std::vector<std::string> test_ids;
  for (const std::string& st : stems) {
    std::string text, ignored;
    test_ids.push_back(read_file_text(store_.path(st, ".json"), text, ignored) ? history::content_hash(text) : "");
  }
  const Verdict v = series_verdict(r, cfg_.analysis.tolerances);
  const Fault verdict = verdict_fault(v.ok);
  std::vector<std::string> tests;
  for (const std::string& st : stems) tests.push_back(st + ".json");
  std::string json = series_json(r);
  std::string reasons;
  for (std::size_t i = 0; i < v.reasons.size(); ++i)
    reasons += (i ? ", \"" : "\"") + json_escape(v.reasons[i]) + "\"";
  const std::size_t brace = json.find('{');
  if (brace != std::string::npos)
    json.insert(brace + 1,
                "\n  \"circdiag\": {\"series_stem\": \"" + so.stem +
                    "\", \"test_seq\": " + std::to_string(seq) + ", \"captured_at\": \"" +
                    iso_now() + "\", \"test_results\": " + json_list(tests) +
                    ", \"test_result_ids\": " + json_list(test_ids) + ", \"plot\": \"" +
                    so.stem + ".png\", \"measured_by\": \"" + cfg_.measured_by +
                    "\"},\n  \"verdict\": {\"ok\": " + (v.ok ? "true" : "false") +
                    ", \"fault_code\": " + std::to_string(code(verdict)) + ", \"fault\": \"" +
                    fault_name(verdict) + "\", \"reasons\": [" + reasons + "]},");
  std::vector<const AnalysisResult*> own;
  std::vector<std::string> labels;
  for (const SeriesTest& t : r.tests) {
    own.push_back(&t.own);
    labels.push_back(t.label);
  }
  const std::string title = "circdiag series of " + std::to_string(r.tests.size()) + " tests  " +
                            (v.ok ? "OK" : "NOT OK");
  if (!write_series_plot(own, labels, title, store_.path(so.stem, ".png"), err) ||
      !store_.write_series_result(so.stem, json, err)) {
    so.fault = Fault::write_failed;
    so.message = "cannot write the series' results: " + err;
    return so;
  }
  // The fleet (docs/fleet.md): queued on disk like a single result, sent by its own thread.
  if (!history::publish_result(cfg_.results, cfg_.mqtt_url, cfg_.mqtt_credentials, json, err))
    std::fprintf(stderr, "circle_diag: MQTT: %s\n", err.c_str());
  so.have_result = true;
  so.fault = verdict;
  for (std::size_t i = 0; i < v.reasons.size(); ++i) so.message += (i ? "; " : "") + v.reasons[i];
  if (so.message.empty())
    so.message = "series of " + std::to_string(r.tests.size()) + " tests within tolerance";
  so.tests = static_cast<int>(r.tests.size());
  so.inconsistencies = static_cast<int>(r.inconsistencies.size());
  so.residual_rms_um = r.residual_rms_um;
  so.values.assign(2 * series_slots_.size(), 0.0);
  for (std::size_t i = 0; i < series_slots_.size(); ++i)
    for (const JointEffect& e : r.effects) {
      if (e.fitted.name != series_slots_[i].joined) continue;
      auto value = e.fitted.params.find(series_slots_[i].param);
      auto u = e.fitted.params_u.find(series_slots_[i].param);
      if (value != e.fitted.params.end() && std::isfinite(value->second))
        so.values[2 * i] = value->second;
      if (u != e.fitted.params_u.end() && std::isfinite(u->second))
        so.values[2 * i + 1] = u->second;
    }
  return so;
}

Outcome& TestPipeline::write_failed(Outcome& o, const std::string& err) {
  o.fault = Fault::write_failed;
  o.message = "cannot write the results: " + err;
  o.have_result = false;
  return o;
}

void TestPipeline::fill_pins(const AnalysisResult& r, PinValues& p) const {
  p.circularity_um = r.iso.G_bidirectional_um;
  p.hysteresis_um = r.iso.H_um;
  p.residual_rms_um = r.fit.residual_rms_um;
  p.measured_rms_um = r.measured_rms_um;
  p.noise_floor_um = r.noise_floor_um;
  p.radius_mm = r.test.radius_mm;
  p.feed_mm_min = r.test.feed_mm_min;
  p.unexplained = r.unexplained.present;
  p.effects.assign(slots_.size(), 0.0);
  for (std::size_t i = 0; i < slots_.size(); ++i)
    for (const FittedEffect& e : r.fit.effects)
      if (e.name == slots_[i].effect && e.params.count(slots_[i].param))
        p.effects[i] = e.params.at(slots_[i].param);
  const auto& classes = recognition_classes();
  p.classes.assign(classes.size(), 0.0);
  if (r.recognition.present)
    for (std::size_t k = 0; k < r.recognition.rbf.size(); ++k) {
      const auto pin = std::find(classes.begin(), classes.end(), r.recognition.classes[k]);
      if (pin != classes.end())
        p.classes[static_cast<std::size_t>(pin - classes.begin())] = r.recognition.rbf[k];
    }
}

}  // namespace circdiag
