#include "measurement_source.h"

#include "effect.h"

namespace circdiag {

void visibility(const std::string& source, std::vector<std::string>& sees,
                std::vector<std::string>& blind, const std::array<char, 2>& axes) {
  effects_seen_by(source, sees, blind, axes);
}

}  // namespace circdiag
