// Fuzz entry point: the machine's INI as `circdiag compensate` reads it
// (IniText, then plan_compensation with a simulated machine's result that
// has backlash, scale, cyclic and servo errors), through to what --write
// would write (build_compensation), and the new INI re-read by LinuxCNC's
// IniFile (check_ini_reads_back, a scratch file in /tmp). The input is the
// INI text. A COMP_FILE it names is opened relative to a folder that does
// not exist (or as an absolute path: only regular files are read).
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <string>

#include "comp_check.h"
#include "compensation.h"
#include "fuzz_check.h"
#include "json_read.h"

using namespace circdiag;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const std::string result_text = fuzz::read_source_file("tests/fuzz/comp-result-all.json");
  static JsonValue result;
  static const bool parsed = [] {
    std::string e;
    return parse_json(result_text, result, e);
  }();
  fuzz::check(parsed, "tests/fuzz/comp-result-all.json parses");
  static const std::string scratch =
      "/tmp/circdiag-fuzz-comp-ini." + std::to_string(static_cast<long>(::getpid()));
  IniText ini;
  ini.set_text(std::string(reinterpret_cast<const char*>(data), size));
  CompensationPlan plan;
  CompensationOutput out;
  if (!fuzz::plan_and_check(result, ini, plan, out)) return 0;
  std::string error;
  if (!check_ini_reads_back(out.ini_text, out.changes, scratch, error))
    fuzz::check_error_line(error, "check_ini_reads_back");
  return 0;
}
