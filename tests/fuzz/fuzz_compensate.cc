// Fuzz entry point: `circdiag compensate RESULT.json --ini machine.ini`: the
// result JSON (parse_json) and the machine's INI (IniText) as the plan reads
// them (plan_compensation, plan_text); nothing is written. The first byte
// picks what the rest is: even = the result JSON (with the simulated
// machine's INI), odd = the INI text (with a result of the simulated
// machine, tests/fuzz/compensate-result.json).
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string>

#include "compensation.h"
#include "fuzz_check.h"
#include "json_read.h"

using namespace circdiag;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const std::string sim_ini = fuzz::read_source_file("hal/sim/circdiag_sim.ini");
  static const std::string sim_result = fuzz::read_source_file("tests/fuzz/compensate-result.json");
  fuzz::check(!sim_ini.empty() && !sim_result.empty(), "the sim INI and result are readable");
  if (size < 1) return 0;
  const bool fuzz_json = (data[0] & 1) == 0;
  const std::string text(reinterpret_cast<const char*>(data + 1), size - 1);
  JsonValue result;
  std::string error;
  if (!parse_json(fuzz_json ? text : sim_result, result, error)) {
    fuzz::check_error_line(error, "parse_json");
    return 0;
  }
  if (!result.is_object()) return 0;  // the CLI refuses it before planning
  IniText ini;
  ini.set_text(fuzz_json ? sim_ini : text);
  CompensationPlan plan;
  error.clear();
  if (!plan_compensation(result, "test-0001.json", ini, "machine.ini", plan, error)) {
    fuzz::check_error_line(error, "plan_compensation");
    return 0;
  }
  for (const JointCompensation& j : plan.joints) {
    fuzz::check(std::isfinite(j.new_backlash_mm()) && j.new_backlash_mm() >= 0, "the proposed backlash is finite, >= 0");
    for (const CompPoint& p : j.new_table())
      fuzz::check(std::isfinite(p.nominal_mm) && std::isfinite(p.forward_mm) && std::isfinite(p.reverse_mm),
                  "the proposed table is finite");
  }
  fuzz::check(!plan_text(plan).empty(), "a plan has a text");
  return 0;
}
