// circle_diag's configure phase: arguments and the INI ([CIRCDIAG], [TRAJ]
// read with LinuxCNC's own IniFile), validated before any work. May
// allocate and fail: bad input is an error (exit 2); a wrong tolerance or
// model is a configuration fault the analyser runs with (ok stays false).
#pragma once
#include <cstddef>
#include <string>
#include <vector>

#include "analysis.h"
#include "capture_checks.h"
#include "faults.h"

namespace circdiag {

struct Config {
  std::string name = "circle-diag";
  std::string results;
  std::string ini;
  std::string replay;
  // Every --replay in order: more than one are the tests of one series,
  // as one program run of SERIES_TESTS tests (docs/hal-reference.md).
  std::vector<std::string> replays;
  int key = 0x63646731;
  bool key_given = false;
  double max_age_s = 86400;
  std::size_t max_samples = 1200000;  // 20 min at 1 kHz
  std::string measured_by = "joint-feedback";
  // [TRAJ]LINEAR_UNITS: the capture's positions are in machine units; the
  // analysis, the CSV, the JSON and the pins are in mm (DESIGN.md).
  double mm_per_unit = 1.0;
  std::string linear_units = "mm";
  // SERIES_TESTS: the tests of one program run (nc/circle_series.ngc) form
  // a series of this many tests, analysed jointly (docs/series.md, "On the
  // machine"). 0 (absent): every test alone, as before.
  int series_tests = 0;
  // How long to wait for circle_capture's stream (TWOPASS loads circle_diag first).
  double stream_wait_s = 30;
  AnalysisOptions analysis;
  // The wiring names (for messages) and the test the configuration expects.
  CaptureExpectations expect;
  std::string models;  // MODELS: folder of the recognition models ("" = the default place)
  std::string machine_name;  // MACHINE_NAME: JSON test.machine (the fleet history's key)
  std::string mqtt_url, mqtt_credentials;  // MQTT_URL, MQTT_CREDENTIALS (docs/fleet.md)
  // A configuration fault (bad-tolerance, bad-model): the analyser runs, ok stays false.
  Fault config_fault = Fault::none;
  std::string config_message;
  bool circularity_given = false;
  bool config_read = false;

  void fault(Fault f, const std::string& message) {
    if (config_fault != Fault::none) return;  // the first one is reported
    config_fault = f;
    config_message = message;
  }
};

extern const char* const kUsage;

// Parses the arguments, reads the INI (--ini, else $INI_FILE_NAME; then
// --config), checks the model, the recognition models and the EFFECT_MAX
// limits against MEASURED_BY. False with one line in `error` on bad input;
// `help` set for -h/--help (print kUsage, exit 0).
bool configure(int argc, char** argv, Config& c, bool& help, std::string& error);

}  // namespace circdiag
