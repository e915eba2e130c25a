// What a measurement source ([CIRCDIAG]MEASURED_BY: joint-feedback,
// linear-scale, instrument) sees of the effect library (DESIGN.md, "What
// is measured"; docs/linuxcnc.md explains). Read from the effects' own
// catalogue entries (Effect::seen_by()).
#pragma once
#include <array>
#include <string>
#include <vector>

namespace circdiag {

// The effects `source` sees and those it is blind to (the JSON's
// circdiag.sees / blind_to): servo effects first, then the drive train's,
// then the geometry's. Of a test in the plane with `axes` (default XY):
// an axis effect of another axis is in neither list.
void visibility(const std::string& source, std::vector<std::string>& sees,
                std::vector<std::string>& blind, const std::array<char, 2>& axes = {{'x', 'y'}});

}  // namespace circdiag
