// What a measurement source can see (DESIGN.md, "What is measured";
// docs/linuxcnc.md explains): joint feedback of a semi-closed loop, a
// linear scale, an external instrument.
#pragma once
#include <string>
#include <vector>

namespace circdiag {

// The effects `source` ("joint-feedback", "linear-scale", "instrument")
// sees, and those it is blind to.
void visibility(const std::string& source, std::vector<std::string>& sees, std::vector<std::string>& blind);

}  // namespace circdiag
