// Fuzz entry point: a COMP_FILE as `circdiag compensate` reads an existing
// table (parse_comp_text, as LinuxCNC's loader: until the first line that
// is not three numbers), then the new table built on it with a backlash,
// scale and cyclic correction (JointCompensation::new_table) and its
// interpolation. First byte: bit 0 the COMP_FILE_TYPE (0 or 1), bit 1 the
// INI's units (mm or inch). The rest is the file.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string>

#include "compensation.h"
#include "fuzz_check.h"

using namespace circdiag;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  namespace lim = circdiag::comp_limits;
  if (size < 1) return 0;
  const int type = data[0] & 1;
  const double upm = (data[0] & 2) ? 1 / 25.4 : 1.0;
  const std::string text(reinterpret_cast<const char*>(data + 1), size - 1);
  std::vector<CompPoint> rows;
  std::string error;
  if (!parse_comp_text(text, "fuzz.comp", type, rows, error, upm)) {
    fuzz::check_error_line(error, "parse_comp_text");
    return 0;
  }
  fuzz::check(!rows.empty() && rows.size() <= lim::kMaxCompRows, "a table read has 1..256 rows");
  for (std::size_t i = 0; i < rows.size(); ++i) {
    fuzz::check(std::isfinite(rows[i].nominal_mm) && std::isfinite(rows[i].forward_mm) &&
                    std::isfinite(rows[i].reverse_mm),
                "a table read is finite");
    fuzz::check(std::fabs(rows[i].forward_mm) <= lim::kMaxTrimMm &&
                    std::fabs(rows[i].reverse_mm) <= lim::kMaxTrimMm,
                "a table read has trims within the bound");
    if (i) fuzz::check(rows[i].nominal_mm > rows[i - 1].nominal_mm, "a table read ascends");
  }
  JointCompensation j;
  j.table = rows;
  j.min_limit_mm = -300;
  j.max_limit_mm = 300;
  j.has_limits = true;
  j.add_backlash_mm = 0.008;
  j.scale_ppm = 20;
  j.cyclic_um = 3;
  j.cyclic_pitch_mm = 5;
  j.cyclic_from_mm = -40;
  j.cyclic_to_mm = 40;
  const std::vector<CompPoint> t = j.new_table();
  fuzz::check(t.size() >= 2 && t.size() <= lim::kMaxCompRows, "a new table has 2..256 rows");
  for (std::size_t i = 0; i < t.size(); ++i) {
    fuzz::check(std::isfinite(t[i].forward_mm) && std::isfinite(t[i].reverse_mm),
                "a new table is finite");
    fuzz::check(t[i].nominal_mm >= j.min_limit_mm && t[i].nominal_mm <= j.max_limit_mm,
                "a new table lies within the travel");
    if (i) fuzz::check(t[i].nominal_mm > t[i - 1].nominal_mm, "a new table ascends");
    const double added = std::fabs(t[i].forward_mm - comp_trim_at(rows, t[i].nominal_mm, true));
    fuzz::check(added <= j.added_at(t[i].nominal_mm) + 1e-9,
                "a new table adds only the proposed correction");
  }
  for (double x = -400; x <= 400; x += 37.5)
    fuzz::check(
        std::isfinite(comp_trim_at(rows, x, true)) && std::isfinite(comp_trim_at(rows, x, false)),
        "the interpolation is finite");
  return 0;
}
