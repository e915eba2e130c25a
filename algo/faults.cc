#include "faults.h"

namespace circdiag {

const std::vector<FaultInfo>& all_faults() {
  using K = FaultKind;
  static const std::vector<FaultInfo> v = {
      {Fault::none, "none", K::verdict, "fresh, complete result within tolerance"},
      {Fault::no_result, "no-result", K::state, "no test since the analyser started"},
      {Fault::out_of_tolerance, "out-of-tolerance", K::verdict,
       "complete test, the machine is outside the tolerances"},
      {Fault::stale, "stale", K::state, "the last result is older than MAX_AGE_S"},
      {Fault::testing, "testing", K::state, "a test is being captured or analysed"},
      {Fault::overrun, "overrun", K::test, "samples were lost during the capture (stream full)"},
      {Fault::partial_test, "partial-test", K::test,
       "no full CCW and CW revolution at constant feed"},
      {Fault::too_long, "too-long", K::test, "the test had more than MAX_SAMPLES samples"},
      {Fault::analysis_failed, "analysis-failed", K::test,
       "the analysis rejected the data for another reason"},
      {Fault::write_failed, "write-failed", K::test, "the results could not be written"},
      {Fault::lost_test, "lost-test", K::test,
       "the analyser was restarted during a test or joined a test mid-way"},
      {Fault::busy, "busy", K::test,
       "a test ended while the previous one was still being analysed"},
      {Fault::bad_tolerance, "bad-tolerance", K::config,
       "a [CIRCDIAG] tolerance is missing or invalid"},
      {Fault::bad_model, "bad-model", K::config, "EFFECTS or the recognition models are invalid"},
      {Fault::wrong_wiring, "wrong-wiring", K::test,
       "the capture is not an X-Y circle and its measurement"},
      {Fault::test_mismatch, "test-mismatch", K::test,
       "the captured radius or feed differs from TEST_RADIUS_MM / TEST_FEED_MM_MIN"},
      {Fault::no_writer, "no-writer", K::config,
       "a measured-position pin has no signal or no writer"},
      {Fault::cannot_judge, "cannot-judge", K::test, "the measured positions are the command"},
      {Fault::machine_lost, "machine-lost", K::state,
       "E-stop, un-homed or following error since the result"},
      {Fault::no_stream, "no-stream", K::state,
       "circle_capture's stream did not appear within STREAM_WAIT_S"},
      {Fault::series_incomplete, "series-incomplete", K::test,
       "the series' program ended before all SERIES_TESTS tests ran"},
      {Fault::series_test_fault, "series-test-fault", K::test,
       "a test of the series gave no result: no series result"},
  };
  return v;
}

int code(Fault f) { return static_cast<int>(f); }

namespace {
const FaultInfo* info(Fault f) {
  for (const FaultInfo& i : all_faults())
    if (i.fault == f) return &i;
  return nullptr;
}
}  // namespace

const char* fault_name(Fault f) {
  const FaultInfo* i = info(f);
  return i ? i->name : "unknown";
}

FaultKind fault_kind(Fault f) {
  const FaultInfo* i = info(f);
  return i ? i->kind : FaultKind::test;
}

const char* fault_kind_name(FaultKind k) {
  switch (k) {
    case FaultKind::verdict:
      return "verdict";
    case FaultKind::state:
      return "state";
    case FaultKind::test:
      return "test";
    case FaultKind::config:
      return "config";
  }
  return "test";
}

bool fault_from_code(int c, Fault& out) {
  for (const FaultInfo& i : all_faults())
    if (code(i.fault) == c) {
      out = i.fault;
      return true;
    }
  return false;
}

bool fault_from_name(const std::string& name, Fault& out) {
  for (const FaultInfo& i : all_faults())
    if (name == i.name) {
      out = i.fault;
      return true;
    }
  return false;
}

Fault with_staleness(Fault result_fault, bool have_result, double age_s, double max_age_s) {
  const bool complete = result_fault == Fault::none || result_fault == Fault::out_of_tolerance;
  return have_result && complete && age_s > max_age_s ? Fault::stale : result_fault;
}

}  // namespace circdiag
