// Fuzz entry point: the result JSON as `circdiag compensate RESULT.json
// --ini machine.ini` reads it, through to what --write would write
// (parse_json -> plan_compensation -> build_compensation), nothing written.
// The first byte picks the machine: 0 the simulated machine's INI (mm),
// 1 the same in inches, 2 LinuxCNC's gantry layout (XYYZ), 3 the sim INI
// with PID_MODEL = position-1/s (gains written). The rest is the JSON.
#include <cstddef>
#include <cstdint>
#include <string>

#include "comp_check.h"
#include "compensation.h"
#include "fuzz_check.h"
#include "json_read.h"

using namespace circdiag;

namespace {

std::string replace_all(std::string s, const std::string& from, const std::string& to) {
  for (std::size_t at = s.find(from); at != std::string::npos; at = s.find(from, at + to.size()))
    s.replace(at, from.size(), to);
  return s;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const std::string sim_ini = fuzz::read_source_file("hal/sim/circdiag_sim.ini");
  static const std::string inis[4] = {
      sim_ini,
      replace_all(replace_all(replace_all(sim_ini, "LINEAR_UNITS = mm", "LINEAR_UNITS = inch"),
                              "MIN_LIMIT = -254", "MIN_LIMIT = -10"),
                  "MAX_LIMIT = 254", "MAX_LIMIT = 10"),
      "[KINS]\nKINEMATICS = trivkins coordinates=xyyz kinstype=BOTH\n[TRAJ]\nCOORDINATES = X Y Y "
      "Z\nLINEAR_UNITS = mm\n"
      "[CIRCDIAG]\nPID_MODEL = position-1/s\n[JOINT_0]\nTYPE = LINEAR\nMIN_LIMIT = -400\nMAX_LIMIT "
      "= 400\nP = 90\n"
      "[JOINT_1]\nTYPE = LINEAR\nMIN_LIMIT = -1000\nMAX_LIMIT = 1000\nP = 100\nBACKLASH = "
      "0.002\n[JOINT_2]\nTYPE = "
      "LINEAR\nMIN_LIMIT = -1000\nMAX_LIMIT = 1000\nP = 110\n[JOINT_3]\nTYPE = LINEAR\nMIN_LIMIT = "
      "0\nMAX_LIMIT = 100\n",
      replace_all(sim_ini, "[CIRCDIAG]\n", "[CIRCDIAG]\nPID_MODEL = position-1/s\n") +
          "\n[JOINT_0]\nP = 96.15\nFF1 = 0\n[JOINT_1]\nP = 104.17\n",
  };
  fuzz::check(!sim_ini.empty(), "the sim INI is readable");
  if (size < 1) return 0;
  const std::string& ini_text = inis[data[0] % 4];
  const std::string text(reinterpret_cast<const char*>(data + 1), size - 1);
  JsonValue result;
  std::string error;
  if (!parse_json(text, result, error)) {
    fuzz::check_error_line(error, "parse_json");
    return 0;
  }
  IniText ini;
  ini.set_text(ini_text);
  CompensationPlan plan;
  CompensationOutput out;
  fuzz::plan_and_check(result, ini, plan, out);
  return 0;
}
