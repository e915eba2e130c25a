#include "measurement_source.h"

namespace circdiag {

// ------------------------------------------------------------ what a source sees
// (DESIGN.md, "What is measured"; docs/linuxcnc.md explains.)
void visibility(const std::string& source, std::vector<std::string>& sees, std::vector<std::string>& blind) {
  const std::vector<std::string> servo = {"radius", "servo_mismatch", "reversal_spike_x", "reversal_spike_y",
                                          "vibration"};
  const std::vector<std::string> axis = {"backlash_x", "backlash_y", "cyclic_x", "cyclic_y", "scale_mismatch",
                                         "drift"};
  const std::vector<std::string> geometry = {"squareness", "straightness_x", "straightness_y", "lateral_play_x",
                                             "lateral_play_y"};
  sees = servo;
  blind.clear();
  auto add = [](std::vector<std::string>& d, const std::vector<std::string>& s) { d.insert(d.end(), s.begin(), s.end()); };
  if (source == "joint-feedback") {
    add(blind, axis);
    add(blind, geometry);
  } else if (source == "linear-scale") {
    add(sees, axis);
    add(blind, geometry);
  } else {
    add(sees, axis);
    add(sees, geometry);
  }
}

}  // namespace circdiag
