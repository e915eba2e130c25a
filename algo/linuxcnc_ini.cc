#include "linuxcnc_ini.h"

#ifdef CIRCDIAG_HAVE_LINUXCNCINI
#include <inifile.hh>
#endif

namespace circdiag {
struct LinuxcncIni::Impl {
#ifdef CIRCDIAG_HAVE_LINUXCNCINI
  IniFile file;
#endif
  bool open = false;
};

LinuxcncIni::LinuxcncIni() : impl_(std::make_unique<Impl>()) {}
LinuxcncIni::~LinuxcncIni() = default;

bool LinuxcncIni::open(const std::string& path, std::string& error) {
#ifdef CIRCDIAG_HAVE_LINUXCNCINI
  impl_->open = impl_->file.Open(path.c_str());
  if (!impl_->open) error = "cannot read INI file '" + path + "'";
  return impl_->open;
#else
  error =
      "cannot read INI file '" + path + "': circdiag was built without LinuxCNC's liblinuxcncini";
  return false;
#endif
}

std::string LinuxcncIni::value(const char* section, const char* key) const {
#ifdef CIRCDIAG_HAVE_LINUXCNCINI
  if (!impl_->open) return "";
  const char* v = impl_->file.Find(key, section);
  return v ? trim_blanks(v) : std::string();
#else
  (void)section;
  (void)key;
  return "";
#endif
}

IniValue LinuxcncIni::section(const char* name) const {
  return [this, name](const char* key) { return value(name, key); };
}

bool read_ini_tolerances(const std::string& path, Tolerances& tolerances, std::string& error) {
  LinuxcncIni ini;
  if (!ini.open(path, error)) return false;
  const IniValue kv = ini.section("CIRCDIAG");
  std::string fault;
  const bool circularity = read_tolerances(kv, tolerances, fault);
  read_effect_max(kv, tolerances, fault);
  std::string measured_by = kv("MEASURED_BY");
  if (fault.empty())
    fault = blind_limits(tolerances, measured_by.empty() ? "joint-feedback" : measured_by);
  if (fault.empty() && !circularity)
    fault = "[CIRCDIAG]CIRCULARITY_UM is missing: set the circularity tolerance (um)";
  if (!fault.empty()) error = path + ": " + fault;
  return fault.empty();
}

}  // namespace circdiag
