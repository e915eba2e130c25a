// The new INI re-read as LinuxCNC reads it: liblinuxcncini's IniFile (the
// parser milltask and motion's INI loaders use) and boost::lexical_cast, the
// conversion IniFile::Find applies to a number. Built with it when CMake
// finds liblinuxcncini and /usr/include/linuxcnc/inifile.hh
// (CIRCDIAG_HAVE_LINUXCNCINI); else circdiag's own reader stands in.
#include <cmath>
#include <cstdio>
#include <fstream>

#include "compensation.h"
#include "effect.h"

#ifdef CIRCDIAG_HAVE_LINUXCNCINI
#include <boost/lexical_cast.hpp>
#include <inifile.hh>
#endif

namespace circdiag {

bool have_linuxcnc_ini_parser() {
#ifdef CIRCDIAG_HAVE_LINUXCNCINI
  return true;
#else
  return false;
#endif
}

bool check_ini_reads_back(const std::string& ini_text, const std::vector<IniChange>& changes,
                          const std::string& scratch_path, std::string& error) {
  {
    std::ofstream f(scratch_path, std::ios::binary | std::ios::trunc);
    f << ini_text;
    if (!f.flush()) {
      std::remove(scratch_path.c_str());
      error = "cannot write the check file '" + printable_message(scratch_path, 200) + "'";
      return false;
    }
  }
  bool ok = true;
#ifdef CIRCDIAG_HAVE_LINUXCNCINI
  IniFile ini;
  if (!ini.Open(scratch_path.c_str())) {
    error = "refused: LinuxCNC's INI parser cannot open the new INI";
    ok = false;
  }
  for (const auto& c : changes) {
    if (!ok) break;
    const char* got = ini.Find(c.key.c_str(), c.section.c_str());
    const std::string g = got ? got : "";
    if (!got || g != c.new_value) {
      error = "refused: LinuxCNC reads [" + c.section + "] " + c.key + " of the new INI as '" +
              printable_message(got ? g : std::string("(missing)"), 80) + "', not '" + c.new_value +
              "'";
      ok = false;
      break;
    }
    if (c.key == "BACKLASH" || c.key == "P" || c.key == "COMP_FILE_TYPE") {
      try {
        const double v = boost::lexical_cast<double>(g);
        if (!std::isfinite(v)) throw boost::bad_lexical_cast();
      } catch (const boost::bad_lexical_cast&) {
        error = "refused: LinuxCNC cannot read [" + c.section + "] " + c.key + " = " + c.new_value +
                " as a number";
        ok = false;
        break;
      }
    }
  }
  ini.Close();
#else
  IniText back;
  back.set_text(ini_text);
  for (const auto& c : changes)
    if (back.get(c.section, c.key).value_or("\x01") != c.new_value) {
      error = "refused: the new INI does not read back [" + c.section + "] " + c.key + " = " +
              c.new_value;
      ok = false;
      break;
    }
#endif
  std::remove(scratch_path.c_str());
  return ok;
}

}  // namespace circdiag
