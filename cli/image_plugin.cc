// cmd_image(): opens the `circdiag image` plug-in (cli/image_plugin.h) and runs it.
#include "image_plugin.h"

#include <dlfcn.h>
#include <unistd.h>

#include <climits>
#include <filesystem>
#include <iostream>

#include "commands.h"

namespace circdiag::cli {

int cmd_image(const std::vector<std::string>& args) {
  char buf[PATH_MAX];
  ssize_t n = readlink("/proc/self/exe", buf, sizeof buf - 1);
  std::filesystem::path dir =
      n > 0 ? std::filesystem::path(std::string(buf, static_cast<std::size_t>(n))).parent_path()
            : std::filesystem::path(".");
  std::string tried;
  for (const std::filesystem::path& p :
       {dir / CIRCDIAG_IMAGE_PLUGIN, dir / ".." / "lib" / "circdiag" / CIRCDIAG_IMAGE_PLUGIN}) {
    std::error_code ec;
    if (!std::filesystem::is_regular_file(p, ec)) {
      tried += (tried.empty() ? "" : ", ") + p.string();
      continue;
    }
    void* handle = dlopen(p.c_str(), RTLD_NOW | RTLD_LOCAL);
    if (!handle) {
      std::cerr << "circdiag image: internal error: cannot load " << p.string() << ": " << dlerror()
                << "\n";
      return 1;
    }
    auto verb = reinterpret_cast<int (*)(const std::vector<std::string>*)>(
        dlsym(handle, CIRCDIAG_IMAGE_SYMBOL));
    if (!verb) {
      std::cerr << "circdiag image: internal error: " << p.string() << " has no "
                << CIRCDIAG_IMAGE_SYMBOL << "\n";
      return 1;
    }
    return verb(&args);  // the plug-in stays loaded until the process ends
  }
  std::cerr << "circdiag image: internal error: the image plug-in " CIRCDIAG_IMAGE_PLUGIN
               " is not installed (looked at "
            << tried << ")\n";
  return 1;
}

}  // namespace circdiag::cli
