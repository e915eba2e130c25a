// circle_diag's results folder (docs/hal-reference.md, "Results folder"):
// per test `circdiag-<stamp>-<seq>.csv` always, `.png` + `.json` for a
// complete analysis or `.fault.json`; `latest.*` links to the newest
// complete analysis; per series `series-<stamp>.json` + `.png` (or
// `.fault.json`), `latest-series.*` links to the newest complete series; `status.json`, the
// analyser's state; `.in-progress` while a test runs. Every file is written to a temporary name and
// renamed.
#pragma once
#include <functional>
#include <string>
#include <vector>

#include "faults.h"

namespace circdiag {

// What status.json says.
struct StatusReport {
  bool ok = false;
  Fault fault = Fault::no_result;
  std::string message;
  unsigned test_seq = 0;
  int tests = 0;
  std::string result_stem;  // "" when there is no result (null)
  std::string series_stem;  // the series that is the result (SERIES_TESTS), else "" (null)
  double result_latency_ms = -1;
};

std::string json_escape(const std::string& s);
std::string json_list(const std::vector<std::string>& v);
// Local time now, ISO 8601 with the offset ("2026-12-12T18:02:55+0000").
std::string iso_now();
// UTC now, ISO 8601 with Z ("2026-12-12T18:02:55Z"): the result's test.time (DESIGN.md).
std::string utc_now();

class ResultsStore {
 public:
  ResultsStore(std::string folder, std::string measured_by);

  // Creates the folder (and its parents) if needed and deletes temporary
  // leftovers of a killed analyser. False with one line when it is not a
  // writable folder.
  static bool prepare(const std::string& folder, std::string& error);

  const std::string& folder() const { return folder_; }
  // circdiag-YYYYmmdd-HHMMSS-<seq>
  std::string new_stem(unsigned seq) const;
  // folder/stem + suffix
  std::string path(const std::string& stem, const char* suffix) const;

  // A complete analysis whose .csv and .png are written: its .json, then
  // latest.png, latest.csv, latest.json. Then on_written.
  bool write_result(const std::string& stem, const std::string& json, std::string& error);
  // A test that gave no result: its .fault.json. Then on_written.
  bool write_fault(const std::string& stem, unsigned seq, Fault fault, const std::string& message,
                   std::size_t samples, std::string& error);

  // A series (SERIES_TESTS): series-YYYYmmdd-HHMMSS-<seq of its last test>.
  std::string new_series_stem(unsigned seq) const;
  // A series' analysis whose .png is written: its .json, then
  // latest-series.png and latest-series.json.
  bool write_series_result(const std::string& stem, const std::string& json, std::string& error);
  // A series that gave no result: its .fault.json (the tests' stems in it).
  bool write_series_fault(const std::string& stem, Fault fault, const std::string& message,
                          const std::vector<std::string>& test_stems, std::string& error);

  std::string status_json(const StatusReport& s) const;
  void write_status(const StatusReport& s) const;  // a failure is printed, never fatal

  // `.in-progress`: a test is being captured (found at start: it was lost).
  bool marker_found() const;
  void set_marker(unsigned seq) const;
  void clear_marker() const;

  // The one place a test's files are complete: called with the path of the
  // .json (complete analysis) or .fault.json, after every file of that test
  // is on disk. For publishing hooks (MQTT, ...); runs on the writer's thread.
  std::function<void(const std::string& json_path, bool complete)> on_written;

 private:
  bool link_atomic(const std::string& link, const std::string& target, std::string& error) const;

  std::string folder_, measured_by_;
};

}  // namespace circdiag
