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
//     loop gain up (P of its PID: lag = (1 - FF1)/P), or FF1 up
#pragma once
#include <algorithm>
#include <optional>
#include <string>
#include <vector>

#include "json_read.h"

namespace circdiag {

// A LinuxCNC INI file as lines: reading keys and changing them keeps every
// other line (comments, repeated keys, order) as it was.
class IniText {
 public:
  bool load(const std::string& path, std::string& error);
  void set_text(const std::string& text);
  bool has_section(const std::string& section) const;
  std::optional<std::string> get(const std::string& section, const std::string& key) const;
  std::optional<double> get_number(const std::string& section, const std::string& key) const;
  // Replaces the first `key = ...` of the section, or adds it after the
  // section's last key. `comment` (without '#') goes on the line before.
  void set(const std::string& section, const std::string& key, const std::string& value, const std::string& comment);
  void prepend_comment(const std::string& comment);
  std::string text() const;

 private:
  std::vector<std::string> lines_;
};

// One row of a compensation table as type-1 trims (mm, added to the command).
struct CompPoint {
  double nominal_mm = 0, forward_mm = 0, reverse_mm = 0;
};
// Reads a COMP_FILE of type 0 or 1 as LinuxCNC does (until the first line
// that is not three numbers), into type-1 trims sorted by nominal.
bool read_comp_file(const std::string& path, int type, std::vector<CompPoint>& out, std::string& error);
// The trim LinuxCNC applies at `x_mm` (linear between rows, held beyond the ends).
double comp_trim_at(const std::vector<CompPoint>& table, double x_mm, bool forward);

// What a joint compensates now (from the INI) and what is proposed.
struct JointCompensation {
  int joint = -1;
  char axis = 'x';
  std::string section;                      // JOINT_n
  double backlash_mm = 0;                   // BACKLASH now (ignored by LinuxCNC when a table exists)
  std::string comp_file;                    // COMP_FILE now, as written in the INI ("" none)
  int comp_file_type = -1;
  std::vector<CompPoint> table;             // the existing table as type-1 trims
  std::optional<double> p_gain, ff1;        // [JOINT_n] P and FF1 when the INI has them
  double min_limit_mm = -1000, max_limit_mm = 1000;
  // Proposed additions:
  double add_backlash_mm = 0;
  double scale_ppm = 0;                     // the axis's own scale error to remove (µm/m)
  double cyclic_um = 0, cyclic_pitch_mm = 0, cyclic_phase_rad = 0;
  double cyclic_from_mm = 0, cyclic_to_mm = 0;  // tested span
  std::optional<double> new_p_gain, new_ff1;
  // Result:
  bool needs_table() const { return !table.empty() || scale_ppm != 0 || cyclic_um != 0; }
  std::vector<CompPoint> new_table() const;  // existing + proposed, <= 256 rows
  double new_backlash_mm() const { return std::max(0.0, backlash_mm + add_backlash_mm); }
};

struct Proposal {
  std::string effect;
  double value = 0;            // first parameter as diagnosed (DESIGN units)
  std::string unit;
  bool compensated = false;    // part of the written INI / tables
  std::string change;          // the change, in machine terms
  std::string reason;          // when not compensated: why
  double model_gain_um = 0;    // fall of the model's circularity G if only this were removed
};

struct CompensationPlan {
  std::string test_name;        // the result file's stem (test-0003)
  std::string result_path;
  double radius_mm = 0, feed_mm_min = 0, center_x_mm = 0, center_y_mm = 0;
  std::string measured_by;
  double circularity_um = 0;    // measured G (bidirectional)
  double model_circularity_um = 0, model_after_um = 0;  // the model's G on an ideal machine, before/after
  double expected_after_um = 0; // measured G minus the model's fall
  std::vector<Proposal> proposals;
  // Effects the analysis suggested but did not fit (name, RMS it would explain):
  // to compensate one, analyse again with it in the model.
  std::vector<std::pair<std::string, double>> suggested;
  JointCompensation joints[2];  // X, Y
};

// Reads the result JSON and the INI and works out the plan. Returns false
// with a one-line message on a result that is not circdiag's, a missing
// joint section, or an unreadable existing COMP_FILE.
bool plan_compensation(const JsonValue& result, const std::string& result_path, const IniText& ini,
                       const std::string& ini_path, CompensationPlan& plan, std::string& error);

// The proposal as a person reads it.
std::string plan_text(const CompensationPlan& plan);

// Writes the new INI at `new_ini_path` and the joints' new tables beside it
// (`<new stem>.joint<N>.comp`), each temp file then rename; the original INI
// and tables are not touched. `written` lists the files.
bool write_compensation(const CompensationPlan& plan, const IniText& ini, const std::string& new_ini_path,
                        std::vector<std::string>& written, std::string& error);

// Default name of the new INI: beside the old one, `<ini stem>.<test>.ini`.
std::string default_compensated_ini_path(const std::string& ini_path, const std::string& test_name);

}  // namespace circdiag
