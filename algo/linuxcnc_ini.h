// An INI file read as LinuxCNC reads it: liblinuxcncini's IniFile
// (/usr/include/linuxcnc/inifile.hh), so that what circdiag reads is what
// the machine reads (first value of a key wins, LinuxCNC's comments and
// continuation lines). Built without liblinuxcncini, open() refuses.
#pragma once
#include <memory>
#include <optional>
#include <string>

#include "circdiag_policy.h"

namespace circdiag {

class LinuxcncIni {
 public:
  LinuxcncIni();
  ~LinuxcncIni();
  LinuxcncIni(const LinuxcncIni&) = delete;
  LinuxcncIni& operator=(const LinuxcncIni&) = delete;

  // False with one line ("cannot read INI file '...'").
  bool open(const std::string& path, std::string& error);
  // The text of an INI (held in memory, not a file), read by the same
  // parser. False with one line when it cannot be.
  bool open_text(const std::string& text, std::string& error);
  // [section]key as LinuxCNC reads it (the first value), blanks around it
  // removed; nothing when absent (LinuxCNC reads `KEY =` as absent too).
  std::optional<std::string> find(const char* section, const char* key) const;
  // [section]key, blanks around it removed; "" when absent.
  std::string value(const char* section, const char* key) const;
  // The keys of one section, for circdiag_policy.h (valid while this lives).
  IniValue section(const char* name) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// The [CIRCDIAG] policy of a verdict from an INI (circdiag_policy.h):
// CIRCULARITY_UM, RESIDUAL_RMS_UM, EFFECT_MAX into `tolerances`. False
// with one line when the file cannot be read or a value is bad (the
// line to fix); CIRCULARITY_UM must be there.
bool read_ini_tolerances(const std::string& path, Tolerances& tolerances, std::string& error);

}  // namespace circdiag
