// One result (a circdiag JSON, DESIGN.md "JSON result") as the history
// stores it: its content hash, machine, time, plane, source, verdict, the
// full JSON, and every fitted parameter as a number for the trend queries.
#pragma once
#include <string>
#include <vector>

namespace circdiag::history {

struct EffectValue {
  std::string effect, param;  // "backlash_x", "um"; "circularity", "G_um" for ISO 230-4's G
  int rank = 0;               // 0 for the effect's first parameter (the one EFFECT_MAX limits)
  double value = 0;
};

// One test of a series result (docs/fleet.md, "Series"): how the history
// finds the test's own result, and the library effects the series fitted
// jointly with it (their joint values supersede the test's own).
struct SeriesMember {
  int index = 0;          // in the series' `tests`
  std::string label, plane, machine;
  bool has_time = false;  // the test names its time (the capture's `# time:`)
  double time_s = 0;
  std::string result_id;  // its own result's id as the series names it (circle_diag), else ""
  std::vector<std::string> joint_effects;  // library names: "squareness", "backlash_z"
};

struct ResultRecord {
  std::string id;        // SHA-256 of the JSON text, hex: the key that makes ingest idempotent
  std::string kind = "test";  // "test" (one circle test) or "series" (circdiag series, docs/series.md)
  std::string machine;   // test.machine, else the ingest's --machine, else "unknown"
  std::string time_utc;  // ISO 8601 UTC, "YYYY-MM-DDTHH:MM:SSZ"
  double time_s = 0;     // the same as Unix time
  std::string plane = "XY", source = "joint";
  bool verdict_ok = false;
  std::string reasons;   // verdict.reasons joined by "; "
  std::string json;      // the whole file as it was
  std::vector<EffectValue> values;   // a series: its joint values (squareness_zx, backlash_z, ...)
  std::vector<SeriesMember> members;  // a series: its tests
  // Store::list only: a series' number of tests; the series a test belongs to ("": none).
  long long series_tests = 0;
  std::string member_of;
};

// Hex SHA-256 of `text`.
std::string content_hash(const std::string& text);

// Parses ISO 8601 ("2026-03-01", "2026-03-01T08:15:00Z", "...+01:00",
// "...+0100", fractions of seconds) into Unix seconds; false if it is none.
bool parse_iso_time(const std::string& text, double& unix_s);
// Unix seconds as "YYYY-MM-DDTHH:MM:SSZ"; date_only: "YYYY-MM-DD".
std::string format_iso_time(double unix_s, bool date_only = false);

// Reads a result JSON: a single test's or a series' (`series`, `tests` and
// model.effects with joined names; docs/fleet.md, "Series"). `fallback_machine` and `fallback_time_s` serve when
// the JSON has no test.machine / test.time (nor circle_diag's
// circdiag.captured_at). False with one line for text that is no result
// (a fault or status file, malformed JSON); `not_a_result` tells a
// well-formed JSON that is no result (skipped quietly by ingest).
bool parse_result(const std::string& json, const std::string& fallback_machine, double fallback_time_s,
                  ResultRecord& out, bool& not_a_result, std::string& error);

}  // namespace circdiag::history
