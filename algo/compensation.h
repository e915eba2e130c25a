// From diagnosis to correction: what LinuxCNC can compensate of a circle
// test's result, in the machine's INI terms, and the new INI and
// compensation files. No HAL.
//
// LinuxCNC 2.9 (motion's control.c) adds to each joint's motor command a
// correction `backlash_corr`: with no COMP_FILE, +BACKLASH/2 while the joint
// moves up and -BACKLASH/2 while it moves down; with a COMP_FILE (BACKLASH is
// then not used) the table's forward or reverse trim, interpolated at the
// joint's commanded position, held beyond the table's ends. COMP_FILE_TYPE 1
// holds `nominal forward-trim reverse-trim` (trims added to the command),
// type 0 `nominal forward-actual reverse-actual` (trim = nominal - actual).
// The file is read line by line until the first line that is not three
// numbers, so the comments written here come after the table.
//
// Sign conventions (DESIGN.md, algo/effects/*.cc): each effect's size is what
// the load does wrong, so the correction is its negative:
//   backlash_x = B µm (load lags the motor by B at a reversal): BACKLASH += B
//   scale_mismatch = P µm/m (X error minus Y error; a circle test sees only
//     the difference): X trim -P/2·x, Y trim +P/2·y (about joint zero)
//   cyclic_x = A µm, pitch p, phase φ (load error A sin(2πx/p + φ)):
//     X trim -A sin(2πx/p + φ) over the tested span
//   servo_mismatch = M ms (X lag minus Y lag): the slower axis's position
//     loop gain up (P of its PID: lag = (1 - FF1)/P), or FF1 up; written
//     only with [CIRCDIAG] PID_MODEL = position-1/s and within [0.5, 2] x
//     the old gain, else printed as advice
// Units: the INI's [TRAJ] LINEAR_UNITS (mm or inch); internally mm. Gantry:
// joints sharing an axis letter ([KINS] coordinates=, [TRAJ] COORDINATES)
// get the same correction.
#pragma once
#include <algorithm>
#include <array>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "compensation_limits.h"
#include "json_read.h"

namespace circdiag {

class LinuxcncIni;  // linuxcnc_ini.h

// A LinuxCNC INI file as lines: changing keys keeps every other line
// (comments, repeated keys, order) as it was. Keys are read by LinuxCNC's
// own parser (IniFile, linuxcnc_ini.h) over the text as it is, so that
// what compensate reads is what the machine reads (circdiag's own scan of
// the lines only when built without liblinuxcncini).
class IniText {
 public:
  bool load(const std::string& path, std::string& error);
  void set_text(const std::string& text);
  bool has_section(const std::string& section) const;
  int section_count(const std::string& section) const;  // LinuxCNC reads only the first
  // The first value of `key` in the first block of the section, as
  // LinuxCNC reads it; nothing when absent; "" for `KEY =` written without
  // a value (which LinuxCNC reads as absent: its default).
  std::optional<std::string> get(const std::string& section, const std::string& key) const;
  std::optional<double> get_number(const std::string& section, const std::string& key) const;
  // Replaces the first `key = ...` of the section, or adds it after the
  // section's last key. `comment` (without '#') goes on the line before.
  void set(const std::string& section, const std::string& key, const std::string& value,
           const std::string& comment);
  void prepend_comment(const std::string& comment);
  std::string text() const;

 private:
  // The section's first `key = value` line as written (the value trimmed):
  // the reading without liblinuxcncini, and what tells `KEY =` from no key.
  std::optional<std::string> written_value(const std::string& section, const std::string& key) const;
  std::vector<std::string> lines_;
  mutable std::shared_ptr<LinuxcncIni> reader_;  // of the text as it is; reset by every change
};

// One row of a compensation table as type-1 trims (mm, added to the command).
struct CompPoint {
  double nominal_mm = 0, forward_mm = 0, reverse_mm = 0;
};
// Reads a COMP_FILE of type 0 or 1 as LinuxCNC does (until the first line
// that is not three numbers), into type-1 trims in mm (`units_per_mm`: the
// INI's LINEAR_UNITS, 1 for mm, 1/25.4 for inch). Refused, with a one-line
// message naming the file, line and value: not a regular file, a value that
// is not finite (`10 nan 0`), nominals not ascending, no row, more rows than
// LinuxCNC's 256, a trim above comp_limits::kMaxTrimMm.
bool read_comp_file(const std::string& path, int type, std::vector<CompPoint>& out,
                    std::string& error, double units_per_mm = 1.0);
bool parse_comp_text(const std::string& text, const std::string& path, int type,
                     std::vector<CompPoint>& out, std::string& error, double units_per_mm = 1.0);
// The trim LinuxCNC applies at `x_mm` (linear between rows, held beyond the ends).
double comp_trim_at(const std::vector<CompPoint>& table, double x_mm, bool forward);

// What a joint compensates now (from the INI) and what is proposed. All in mm.
struct JointCompensation {
  int joint = -1;
  char axis = 'x';
  int axis_index = 0;          // 0 the test's first axis, 1 its second (X, Y in XY)
  bool follower = false;       // the second joint of a gantry axis
  std::string section;         // JOINT_n
  double backlash_mm = 0;      // BACKLASH now (ignored by LinuxCNC when a table exists)
  std::string comp_file;       // COMP_FILE now, as written in the INI ("" none)
  std::string comp_file_path;  // ... as opened (relative to the INI's folder)
  int comp_file_type = -1;
  std::vector<CompPoint> table;       // the existing table as type-1 trims
  std::optional<double> p_gain, ff1;  // [JOINT_n] P and FF1 when the INI has them
  double min_limit_mm = -1000, max_limit_mm = 1000;
  bool has_limits = false;  // MIN_LIMIT and MAX_LIMIT both in the INI
  // Proposed additions:
  double add_backlash_mm = 0;
  double scale_ppm = 0;  // the axis's own scale error to remove (µm/m)
  double cyclic_um = 0, cyclic_pitch_mm = 0, cyclic_phase_rad = 0;
  double cyclic_from_mm = 0, cyclic_to_mm = 0;  // tested span
  std::optional<double> new_p_gain, new_ff1;
  // Result:
  bool needs_table() const { return !table.empty() || scale_ppm != 0 || cyclic_um != 0; }
  std::vector<CompPoint> new_table()
      const;  // existing + proposed, <= 250 rows, nominals within the travel
  double new_backlash_mm() const { return std::max(0.0, backlash_mm + add_backlash_mm); }
  // The largest correction the proposal adds at `x_mm` (|forward| or |reverse|).
  double added_at(double x_mm) const;
};

struct Proposal {
  std::string effect;
  double value = 0;  // first parameter as diagnosed (DESIGN units)
  std::string unit;
  bool compensated = false;  // part of the written INI / tables
  std::string change;        // the change, in machine terms
  std::string reason;        // when not compensated: why
  double model_gain_um = 0;  // fall of the model's circularity G if only this were removed
  int backlash_axis = -1;    // a lost motion compensated on this axis (remedy::backlash)
  // Squareness (mechanical advice): the shim under one support of the guide,
  // µm, across the plane's [CIRCDIAG] SHIM_SPAN_<plane> (absent: not given).
  std::optional<double> shim_um;
};

// [TRAJ] LINEAR_UNITS: the INI's length unit.
struct LinearUnits {
  std::string name = "mm";  // "mm" or "inch" (or the number as written)
  double per_mm = 1.0;      // INI units per mm: 1, 1/25.4
};

struct CompensationPlan {
  std::string test_name;  // the result file's stem (test-0003)
  std::string result_path;
  double radius_mm = 0, feed_mm_min = 0, center_x_mm = 0, center_y_mm = 0;
  std::string measured_by;
  double circularity_um = 0;  // measured G (bidirectional)
  double model_circularity_um = 0,
         model_after_um = 0;     // the model's G on an ideal machine, before/after
  double expected_after_um = 0;  // measured G minus the model's fall
  std::vector<Proposal> proposals;
  // Effects the analysis suggested but did not fit (name, RMS it would explain):
  // to compensate one, analyse again with it in the model.
  std::vector<std::pair<std::string, double>> suggested;
  LinearUnits units;
  std::string pid_model;  // [CIRCDIAG] PID_MODEL ("" not stated: gains are advice)
  // [CIRCDIAG] SHIM_SPAN_XY, SHIM_SPAN_ZX, SHIM_SPAN_YZ (mm; by plane) when given.
  std::map<std::string, double> shim_span_mm;
  std::string ini_path;
  // The test's plane (JSON test.plane, XY when absent) and its axes, first
  // and second: joints[0] and joints[1] are theirs.
  std::string plane = "XY";
  std::array<char, 2> axes{{'x', 'y'}};
  // The name of the plane's first (slot 0) or second (slot 1) axis: 'X', 'Z', ...
  char axis_name(int slot) const { return static_cast<char>(axes[static_cast<std::size_t>(slot)] - 'a' + 'A'); }
  // joints[0] is the test's first axis's joint ([CIRCDIAG] X_JOINT in XY, Z_JOINT in ZX), joints[1] its second's; a gantry's
  // second joint of an axis follows (axis_index, follower), with the same
  // correction as its axis's first joint.
  std::vector<JointCompensation> joints;
};

// Reads the result JSON and the INI and works out the plan. Returns false
// with a one-line message (the file, the key and the value) on a result
// that is not circdiag's, a value of the wrong type or out of range
// (compensation_limits.h), a missing joint section, an unreadable or
// invalid existing COMP_FILE.
bool plan_compensation(const JsonValue& result, const std::string& result_path, const IniText& ini,
                       const std::string& ini_path, CompensationPlan& plan, std::string& error);

// The proposal as a person reads it.
std::string plan_text(const CompensationPlan& plan);

// One changed INI key (values as written, in the INI's units).
struct IniChange {
  std::string section, key;
  std::optional<std::string> old_value;  // nullopt: the key is new
  std::string new_value;
};
struct TableOutput {
  int joint = -1;
  std::string name, path;  // as written in COMP_FILE; where it goes
  std::vector<CompPoint> rows_mm;
  std::string text;  // the file, in the INI's units
};
// Everything --write would write, checked against the limits.
struct CompensationOutput {
  std::string ini_path, ini_text;
  std::vector<IniChange> changes;
  std::vector<TableOutput> tables;
};

// Builds the new INI and tables in memory and checks every value written:
// finite, BACKLASH and trims within comp_limits, table nominals ascending
// inside the joint's travel, at most 256 rows, what a table adds within
// what the test measured (plus margin), a new P within [0.5, 2] x the old,
// never 0. False with the reason (one line).
bool build_compensation(const CompensationPlan& plan, const IniText& ini,
                        const std::string& new_ini_path, CompensationOutput& out,
                        std::string& error);

// The exact lines that change, as a diff of the INI (and a line per table).
std::string output_diff_text(const CompensationOutput& out, const std::string& old_ini_path);

// Re-reads `ini_text` with LinuxCNC's own INI parser (liblinuxcncini's
// IniFile, when circdiag was built with it; else circdiag's reader) and
// checks that every changed key reads back as written. `scratch_path` is a
// temporary file it writes and removes.
bool check_ini_reads_back(const std::string& ini_text, const std::vector<IniChange>& changes,
                          const std::string& scratch_path, std::string& error);
// True when the check above uses LinuxCNC's IniFile.
bool have_linuxcnc_ini_parser();

// Outputs are checked against the inputs by check_outputs (file_safety.h).

// Builds and checks (build_compensation, check_ini_reads_back,
// check_outputs against the result, the INI and the existing tables), then
// writes the tables and the new INI at `new_ini_path`, each temp file then
// rename; the original INI and tables are not touched. `written` lists the
// files. On failure nothing is left written.
bool write_compensation(const CompensationPlan& plan, const IniText& ini,
                        const std::string& new_ini_path, std::vector<std::string>& written,
                        std::string& error);

// Default name of the new INI: beside the old one, `<ini stem>.<test>.ini`.
std::string default_compensated_ini_path(const std::string& ini_path, const std::string& test_name);

}  // namespace circdiag
