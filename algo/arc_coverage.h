// What a circle test's arc can and cannot identify: an axis that does not
// reverse inside the arc hides its backlash, its reversal spike and the
// other axis's lateral play; a cyclic error's pitch longer than the axis's
// travel in the arc is no period on it; a bow of an axis (straightness)
// needs the axis's whole travel; a trace without the command cannot
// time the servo. A full circle with its command sees everything.
// No HAL, no GUI.
#pragma once
#include <string>
#include <vector>

#include "circle_test.h"

namespace circdiag {

// A reversal closer than this to an end of the arc is not seen: the fit
// needs the motion on both of its sides.
constexpr double kReversalMarginDeg = 10.0;

struct NotIdentifiable {
  std::string effect;         // e.g. "backlash_y"
  std::string reason;         // one line, for people
  double pitch_limit_mm = 0;  // > 0: only pitches over this are not identifiable (cyclic_*)
};

// The effects of the library this test cannot identify, in the library's
// order: none for a full circle with its command; the servo mismatch for a
// trace without the command; what the arc cannot see for a partial arc.
std::vector<NotIdentifiable> not_identifiable(const CircleTest& test);

// True when `effect` is listed in `hidden` as not identifiable at all (not
// only above a pitch).
bool hidden_effect(const std::vector<NotIdentifiable>& hidden, const std::string& effect);

// True when a cyclic error with this pitch is beyond what the arc shows.
bool pitch_hidden(const std::vector<NotIdentifiable>& hidden, const std::string& effect, double pitch_mm);

// The paper's recognition (algo/recognition) needs each of its 16 sectors
// of 22.5°, starting at the first axis: true for a full circle and for a
// circle whose ramps take less than one sector of it (the few missing
// degrees are interpolated), false for a partial arc.
bool covers_every_sector(const TestArc& arc);
// The sectors that lie whole inside the arc (16 for a full circle).
int sectors_covered(const TestArc& arc);

}  // namespace circdiag
