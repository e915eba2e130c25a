// Trajectory samples and their loading from the CSV of DESIGN.md or from
// halsampler output. No HAL, no GUI.
#pragma once
#include <cstddef>
#include <string>
#include <vector>

namespace circdiag {

// One row per servo sample: time in seconds, positions in millimetres in
// machine axis coordinates (commanded and measured).
struct Trajectory {
  std::vector<double> t_s;
  std::vector<double> x_cmd_mm, y_cmd_mm;
  std::vector<double> x_fb_mm, y_fb_mm;
  // The capture's `# machine:` and `# time:` header lines (DESIGN.md), "" when absent.
  std::string machine, time_utc;

  std::size_t size() const { return t_s.size(); }
  void reserve(std::size_t n);
  void push_back(double t, double xc, double yc, double xf, double yf);
  void clear();
};

// Reads a trajectory from a file. Accepts the CSV of DESIGN.md (header
// `t,x_cmd,y_cmd,x_fb,y_fb`, columns in any order, `#` comments) and
// halsampler output (whitespace separated, 5 values per line
// t x_cmd y_cmd x_fb y_fb, or 6 with halsampler's leading sample number).
// Returns false with a one-line message in `error` on any bad input:
// missing file, empty file, missing column, non-numeric or non-finite value,
// time not increasing, over-long line, binary content.
bool load_trajectory(const std::string& path, Trajectory& out, std::string& error);

// A UTF-8 byte order mark is skipped; columns may be separated by ',', ';'
// or blanks (tabs, spaces), with a header of the column names (always for
// ',') or without (5 or 6 numbers, halsampler's order). At most
// max_samples() rows (algo/file_safety.h); the file at most
// max_input_bytes(), refused before it is read. load_trajectory also
// refuses a time column that is not in seconds (time_in_seconds).
//
// Same, from text already in memory (used by tests and the HAL adapter).
bool parse_trajectory(const std::string& text, Trajectory& out, std::string& error);

// Refuses (false, one line) a time column whose median step over the first
// 2000 samples is kMaxSampleStepS or more: a capture in ms or us.
constexpr double kMaxSampleStepS = 0.5;
bool time_in_seconds(const Trajectory& traj, std::string& error);

// Writes the CSV of DESIGN.md atomically (temp file, then rename).
bool write_trajectory_csv(const std::string& path, const Trajectory& traj, std::string& error);

// Reads a whole file into `text`: read_input_file (algo/file_safety.h)
// with max_input_bytes(). False with one line in `error` ("cannot open
// 'path': ...", a folder, a device, too long, a silent pipe).
bool read_file_text(const std::string& path, std::string& text, std::string& error);

// Writes `content` to `path` atomically: `path.tmp.<pid>` then rename().
// Only a regular file (or a new one) is written; for a symbolic link its
// target is replaced and the link stays (output_target in
// algo/file_safety.h); a folder, device, FIFO or socket is refused. Stale
// `*.tmp.PID` files of dead runs in the same folder are removed first.
bool write_file_atomic(const std::string& path, const std::string& content, std::string& error);

}  // namespace circdiag
