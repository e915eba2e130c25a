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

struct ResultRecord {
  std::string id;        // SHA-256 of the JSON text, hex: the key that makes ingest idempotent
  std::string machine;   // test.machine, else the ingest's --machine, else "unknown"
  std::string time_utc;  // ISO 8601 UTC, "YYYY-MM-DDTHH:MM:SSZ"
  double time_s = 0;     // the same as Unix time
  std::string plane = "XY", source = "joint";
  bool verdict_ok = false;
  std::string reasons;   // verdict.reasons joined by "; "
  std::string json;      // the whole file as it was
  std::vector<EffectValue> values;
};

// Hex SHA-256 of `text`.
std::string content_hash(const std::string& text);

// Parses ISO 8601 ("2026-03-01", "2026-03-01T08:15:00Z", "...+01:00",
// "...+0100", fractions of seconds) into Unix seconds; false if it is none.
bool parse_iso_time(const std::string& text, double& unix_s);
// Unix seconds as "YYYY-MM-DDTHH:MM:SSZ"; date_only: "YYYY-MM-DD".
std::string format_iso_time(double unix_s, bool date_only = false);

// Reads a result JSON. `fallback_machine` and `fallback_time_s` serve when
// the JSON has no test.machine / test.time (nor circle_diag's
// circdiag.captured_at). False with one line for text that is no result
// (a fault or status file, malformed JSON); `not_a_result` tells a
// well-formed JSON that is no result (skipped quietly by ingest).
bool parse_result(const std::string& json, const std::string& fallback_machine, double fallback_time_s,
                  ResultRecord& out, bool& not_a_result, std::string& error);

}  // namespace circdiag::history
