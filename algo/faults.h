// circdiag's one fault vocabulary: the codes of circle-diag.fault-code
// (docs/hal-reference.md, "Fault codes"), their names in status.json, the
// .fault.json and a result's verdict, and what kind of state each is. The
// codes are kept as they are documented; the names are what the panel reads.
#pragma once
#include <string>
#include <vector>

namespace circdiag {

enum class Fault : int {
  none = 0,              // fresh, complete result within tolerance: ok
  no_result = 1,         // no test analysed since the analyser started
  out_of_tolerance = 2,  // complete test, the machine is out of tolerance
  stale = 3,             // the last result is older than MAX_AGE_S
  testing = 4,           // a test is being captured or analysed
  overrun = 10,          // samples were lost (stream full: analyser too slow or stopped)
  partial_test = 11,     // no full CCW+CW run at constant feed: aborted, feed hold, override
  too_long = 12,         // the test had more samples than MAX_SAMPLES
  analysis_failed = 13,  // the analysis failed for another reason
  write_failed = 14,     // the results could not be written
  lost_test = 15,        // the analyser was restarted during a test / joined one mid-way
  busy = 16,             // a test ended while the previous one was still analysed
  bad_tolerance = 17,    // tolerances missing or invalid (CIRCULARITY_UM, EFFECT_MAX, ...)
  bad_model = 18,        // EFFECTS invalid, or recognition models refused
  wrong_wiring = 19,     // the captured positions are not an X-Y circle and its measurement
  test_mismatch = 20,    // the captured radius/feed differ from TEST_RADIUS_MM/TEST_FEED_MM_MIN
  no_writer = 21,        // a measured-position pin is linked to no signal, or to one nothing writes
  cannot_judge = 22,     // the measured position is the command (stepgen feedback)
  machine_lost = 23,     // E-stop, un-homed or following error since the last result
  no_stream = 24,        // circle_capture's stream did not appear within STREAM_WAIT_S
  series_incomplete = 25,  // a series' program ended before all SERIES_TESTS tests ran
  series_test_fault = 26,  // a test of the series gave no result (its own fault in the message)
};

// What a fault says about the last result (the panel's question):
//  verdict - a complete result exists and this is its verdict (none, out-of-tolerance);
//  state   - the analyser's state, no statement on a test (no-result, testing, stale,
//            machine-lost, no-stream);
//  test    - the last test (or series) gave no result (overrun, partial-test, ...,
//            series-test-fault);
//  config  - the configuration or wiring is wrong; stays until it is fixed.
enum class FaultKind { verdict, state, test, config };

struct FaultInfo {
  Fault fault;
  const char* name;  // "partial-test": status.json, .fault.json, verdict.fault
  FaultKind kind;
  const char* meaning;
};

// Every fault, in code order.
const std::vector<FaultInfo>& all_faults();
int code(Fault f);
const char* fault_name(Fault f);
const char* fault_kind_name(FaultKind k);  // "verdict", "state", "test", "config"
FaultKind fault_kind(Fault f);
// The fault of a code or a name; false when there is none.
bool fault_from_code(int code, Fault& out);
bool fault_from_name(const std::string& name, Fault& out);

// The fault of a complete result's verdict: none or out-of-tolerance.
inline Fault verdict_fault(bool ok) { return ok ? Fault::none : Fault::out_of_tolerance; }

// The one place staleness is decided: a complete result (none or
// out-of-tolerance) older than max_age_s is stale; any other fault stays.
Fault with_staleness(Fault result_fault, bool have_result, double age_s, double max_age_s);

}  // namespace circdiag
