#include "linuxcnc_ini.h"

#include <sys/mman.h>
#include <unistd.h>

#include <cstdio>

#ifdef CIRCDIAG_HAVE_LINUXCNCINI
#include <inifile.hh>
#endif

namespace circdiag {
struct LinuxcncIni::Impl {
#ifdef CIRCDIAG_HAVE_LINUXCNCINI
  IniFile file;
#endif
  bool open = false;
  int memory_fd = -1;  // open_text(): the text, read by IniFile through /proc/self/fd
  ~Impl() {
#ifdef CIRCDIAG_HAVE_LINUXCNCINI
    file.Close();
#endif
    if (memory_fd >= 0) ::close(memory_fd);
  }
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

bool LinuxcncIni::open_text(const std::string& text, std::string& error) {
#ifdef CIRCDIAG_HAVE_LINUXCNCINI
  impl_ = std::make_unique<Impl>();
  impl_->memory_fd = ::memfd_create("circdiag-ini", MFD_CLOEXEC);
  bool written = impl_->memory_fd >= 0;
  for (std::size_t at = 0; written && at < text.size();) {
    const ssize_t n = ::write(impl_->memory_fd, text.data() + at, text.size() - at);
    written = n > 0;
    at += written ? static_cast<std::size_t>(n) : 0;
  }
  char path[64];
  std::snprintf(path, sizeof path, "/proc/self/fd/%d", impl_->memory_fd);
  impl_->open = written && impl_->file.Open(path);
  if (!impl_->open) error = "LinuxCNC's INI parser cannot read the INI text";
  return impl_->open;
#else
  (void)text;
  error = "cannot read an INI: circdiag was built without LinuxCNC's liblinuxcncini";
  return false;
#endif
}

std::optional<std::string> LinuxcncIni::find(const char* section, const char* key) const {
#ifdef CIRCDIAG_HAVE_LINUXCNCINI
  if (!impl_->open) return std::nullopt;
  const char* v = impl_->file.Find(key, section);
  if (!v) return std::nullopt;
  return trim_blanks(v);
#else
  (void)section;
  (void)key;
  return std::nullopt;
#endif
}

std::string LinuxcncIni::value(const char* section, const char* key) const {
  return find(section, key).value_or("");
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
