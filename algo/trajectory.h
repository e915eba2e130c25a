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

// Same, from text already in memory (used by tests and the HAL adapter).
bool parse_trajectory(const std::string& text, Trajectory& out, std::string& error);

// Writes the CSV of DESIGN.md atomically (temp file, then rename).
bool write_trajectory_csv(const std::string& path, const Trajectory& traj, std::string& error);

// Reads a whole file into `text`. False with "cannot open 'path'" or
// "cannot read 'path'" in `error`.
bool read_file_text(const std::string& path, std::string& text, std::string& error);

// Writes `content` to `path` atomically: `path.tmp.<pid>` then rename().
bool write_file_atomic(const std::string& path, const std::string& content, std::string& error);

}  // namespace circdiag
