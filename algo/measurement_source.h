// What a measurement source ([CIRCDIAG]MEASURED_BY: joint-feedback,
// linear-scale, instrument) sees of the effect library (DESIGN.md, "What
// is measured"; docs/linuxcnc.md explains). Read from the effects' own
// catalogue entries (Effect::seen_by()).
#pragma once
#include <string>
#include <vector>

namespace circdiag {

// The effects `source` sees and those it is blind to (the JSON's
// circdiag.sees / blind_to): servo effects first, then the drive train's,
// then the geometry's.
void visibility(const std::string& source, std::vector<std::string>& sees,
                std::vector<std::string>& blind);

}  // namespace circdiag
