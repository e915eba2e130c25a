#include "file_safety.h"

#include <dirent.h>
#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <climits>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>

namespace circdiag {

namespace {

std::uint64_t env_count(const char* name, std::uint64_t fallback) {
  const char* v = std::getenv(name);
  if (!v || !*v) return fallback;
  char* end = nullptr;
  errno = 0;
  unsigned long long x = std::strtoull(v, &end, 10);
  if (errno != 0 || end == v || *end != '\0' || x == 0) return fallback;
  return static_cast<std::uint64_t>(x);
}

const char* kind_of(mode_t mode) {
  if (S_ISDIR(mode)) return "a folder";
  if (S_ISCHR(mode)) return "a character device";
  if (S_ISBLK(mode)) return "a block device";
  if (S_ISFIFO(mode)) return "a FIFO (named pipe)";
  if (S_ISSOCK(mode)) return "a socket";
  if (S_ISLNK(mode)) return "a symbolic link";
  return "not a regular file";
}

std::string folder_of(const std::string& path) {
  const std::size_t slash = path.rfind('/');
  if (slash == std::string::npos) return ".";
  if (slash == 0) return "/";
  return path.substr(0, slash);
}

bool ends_with(const std::string& s, const char* suffix) {
  const std::size_t n = std::strlen(suffix);
  return s.size() >= n && s.compare(s.size() - n, n, suffix) == 0;
}

std::string too_long(const std::string& path, std::uint64_t max_bytes) {
  return "'" + path + "' is longer than " + std::to_string(max_bytes) + " bytes, the limit for " +
         std::to_string(max_samples()) + " samples of " + std::to_string(kInputBytesPerSample) +
         " bytes (set CIRCDIAG_MAX_SAMPLES=N to raise it)";
}

// A pipe: read as the writer writes, each wait bounded by pipe_timeout_s().
bool read_pipe(int fd, const std::string& path, std::uint64_t max_bytes, std::string& text,
               std::string& error) {
  const int timeout_ms = static_cast<int>(std::lround(pipe_timeout_s() * 1000));
  char buf[65536];
  while (true) {
    pollfd p{fd, POLLIN, 0};
    const int r = poll(&p, 1, timeout_ms);
    if (r < 0 && errno == EINTR) continue;
    if (r < 0) {
      error = "cannot read '" + path + "'";
      return false;
    }
    if (r == 0) {
      char secs[32];
      std::snprintf(secs, sizeof secs, "%g", timeout_ms / 1000.0);
      error = "'" + path + "' is a pipe that sent nothing for " + secs +
              " s (set CIRCDIAG_PIPE_TIMEOUT_S to wait longer, or give a regular file)";
      return false;
    }
    const ssize_t n = read(fd, buf, sizeof buf);
    if (n < 0 && (errno == EINTR || errno == EAGAIN)) {
      // POLLHUP with no writer yet on a FIFO opened without blocking: wait.
      if (!(p.revents & POLLIN)) usleep(10000);
      continue;
    }
    if (n < 0) {
      error = "cannot read '" + path + "'";
      return false;
    }
    if (n == 0) return true;  // end of stream: the writer closed it
    if (text.size() + static_cast<std::size_t>(n) > max_bytes) {
      error = too_long(path, max_bytes);
      return false;
    }
    text.append(buf, static_cast<std::size_t>(n));
  }
}

}  // namespace

std::uint64_t max_samples() { return env_count("CIRCDIAG_MAX_SAMPLES", kDefaultMaxSamples); }

std::uint64_t max_input_bytes() {
  const std::uint64_t s = max_samples();
  return s > UINT64_MAX / kInputBytesPerSample ? UINT64_MAX : s * kInputBytesPerSample;
}

std::uint64_t max_picture_pixels() { return env_count("CIRCDIAG_MAX_PIXELS", kDefaultMaxPixels); }

double pipe_timeout_s() {
  const char* v = std::getenv("CIRCDIAG_PIPE_TIMEOUT_S");
  if (v && *v) {
    char* end = nullptr;
    const double x = std::strtod(v, &end);
    if (end != v && *end == '\0' && x > 0 && x <= 86400) return x;
  }
  return 10.0;
}

std::string limit_text(std::uint64_t limit, const char* env_name, const char* unit) {
  return "the limit of " + std::to_string(limit) + (*unit ? " " : "") + unit + " (set " + env_name +
         "=N to raise it)";
}

bool read_input_file(const std::string& path, std::uint64_t max_bytes, std::string& text,
                     std::string& error) {
  text.clear();
  if (path.empty()) {
    error = "cannot open '': no file name";
    return false;
  }
  // O_NONBLOCK: opening a FIFO without a writer must not hang.
  const int fd = open(path.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC | O_NOCTTY);
  if (fd < 0) {
    const int e = errno;
    error = "cannot open '" + path + "': " +
            (e == ENOENT   ? std::string("no such file")
             : e == EACCES ? std::string("permission denied")
                           : std::string(std::strerror(e)));
    return false;
  }
  struct Closer {
    int fd;
    ~Closer() { close(fd); }
  } closer{fd};
  struct stat st {};
  if (fstat(fd, &st) != 0) {
    error = "cannot read '" + path + "'";
    return false;
  }
  if (S_ISFIFO(st.st_mode)) return read_pipe(fd, path, max_bytes, text, error);
  if (!S_ISREG(st.st_mode)) {
    error = "'" + path + "' is " + kind_of(st.st_mode) + ", not a file circdiag can read";
    return false;
  }
  if (static_cast<std::uint64_t>(st.st_size) > max_bytes) {
    error = too_long(path, max_bytes);
    return false;
  }
  const int flags = fcntl(fd, F_GETFL);
  if (flags >= 0) fcntl(fd, F_SETFL, flags & ~O_NONBLOCK);
  // One read into a string of the file's size; a file that grows while
  // read is read on to its end, within max_bytes.
  text.resize(static_cast<std::size_t>(st.st_size));
  std::size_t got = 0;
  while (true) {
    if (got == text.size()) {
      if (text.size() >= max_bytes) {
        char probe;
        const ssize_t n = read(fd, &probe, 1);
        if (n == 0) break;
        error = n < 0 ? "cannot read '" + path + "'" : too_long(path, max_bytes);
        return false;
      }
      text.resize(std::min<std::uint64_t>(max_bytes, text.size() + 65536));
    }
    const ssize_t n = read(fd, text.data() + got, text.size() - got);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) {
      error = "cannot read '" + path + "': " + std::strerror(errno);
      text.clear();
      return false;
    }
    if (n == 0) break;
    got += static_cast<std::size_t>(n);
  }
  text.resize(got);
  return true;
}

bool output_target(const std::string& path, std::string& target, std::string& error) {
  target = path;
  if (path.empty()) {
    error = "no output file name";
    return false;
  }
  if (path.back() == '/') {
    error = "'" + path + "' names a folder: give an output file name";
    return false;
  }
  struct stat lst {};
  if (lstat(path.c_str(), &lst) != 0) {
    if (errno == ENOENT) return true;  // a new file (its folder is checked when written)
    error = "cannot write '" + path + "': " + std::strerror(errno);
    return false;
  }
  if (S_ISLNK(lst.st_mode)) {
    // Policy: a link's target is written (safely, atomically); the link stays.
    char* real = realpath(path.c_str(), nullptr);
    if (!real) {
      error = "'" + path +
              "' is a symbolic link to a missing file or folder: circdiag writes a link's target "
              "only when it exists";
      return false;
    }
    target = real;
    std::free(real);
    if (lstat(target.c_str(), &lst) != 0) {
      error = "cannot write '" + path + "': " + std::strerror(errno);
      return false;
    }
  }
  if (!S_ISREG(lst.st_mode)) {
    error = "'" + path + "' is " + kind_of(lst.st_mode) + ": circdiag writes only regular files";
    return false;
  }
  return true;
}

bool check_outputs(const std::vector<std::string>& outputs, const std::vector<std::string>& inputs,
                   std::string& error) {
  struct Id {
    dev_t dev;
    ino_t ino;
  };
  std::vector<std::pair<std::string, Id>> in_ids;
  for (const std::string& in : inputs) {
    struct stat st {};
    if (!in.empty() && stat(in.c_str(), &st) == 0) in_ids.push_back({in, {st.st_dev, st.st_ino}});
  }
  std::vector<std::pair<std::string, std::string>> seen;  // output, its resolved name
  std::vector<std::pair<std::string, Id>> out_ids;
  for (const std::string& out : outputs) {
    if (out.empty()) continue;
    std::string target;
    if (!output_target(out, target, error)) return false;
    struct stat st {};
    if (stat(target.c_str(), &st) == 0) {
      for (const auto& in : in_ids)
        if (in.second.dev == st.st_dev && in.second.ino == st.st_ino) {
          error = "the output '" + out + "' is the input '" + in.first +
                  "': circdiag does not overwrite its input";
          return false;
        }
      for (const auto& o : out_ids)
        if (o.second.dev == st.st_dev && o.second.ino == st.st_ino) {
          error = "the outputs '" + o.first + "' and '" + out + "' are the same file";
          return false;
        }
      out_ids.push_back({out, {st.st_dev, st.st_ino}});
    } else {
      // A new file: the same new name twice is the same file (folder by inode).
      struct stat dst {};
      const std::string folder = folder_of(target);
      if (stat(folder.c_str(), &dst) != 0 || !S_ISDIR(dst.st_mode)) {
        error = "cannot write '" + out + "': the folder '" + folder + "' does not exist";
        return false;
      }
      const std::string name =
          target.substr(target.rfind('/') == std::string::npos ? 0 : target.rfind('/') + 1);
      const std::string key =
          std::to_string(dst.st_dev) + ":" + std::to_string(dst.st_ino) + "/" + name;
      for (const auto& s : seen)
        if (s.second == key) {
          error = "the outputs '" + s.first + "' and '" + out + "' are the same file";
          return false;
        }
      seen.push_back({out, key});
    }
  }
  return true;
}

int remove_stale_temporaries(const std::string& folder) {
  DIR* d = opendir(folder.empty() ? "." : folder.c_str());
  if (!d) return 0;
  int removed = 0;
  const uid_t me = geteuid();
  const pid_t self = getpid();
  while (dirent* e = readdir(d)) {
    const std::string name = e->d_name;
    const std::size_t at = name.rfind(".tmp.");
    if (at == std::string::npos || at == 0) continue;
    const std::string pid_text = name.substr(at + 5), stem = name.substr(0, at);
    if (pid_text.empty() || pid_text.size() > 9 ||
        pid_text.find_first_not_of("0123456789") != std::string::npos)
      continue;
    bool ours = false;
    for (const char* ext : {".json", ".png", ".csv", ".ini", ".yml", ".txt", ".tbl"})
      ours = ours || ends_with(stem, ext);
    if (!ours) continue;
    const long pid = std::strtol(pid_text.c_str(), nullptr, 10);
    if (pid <= 0 || pid == self) continue;
    if (kill(static_cast<pid_t>(pid), 0) == 0 || errno != ESRCH)
      continue;  // alive (or not ours to ask)
    const std::string full = (folder.empty() ? std::string(".") : folder) + "/" + name;
    struct stat st {};
    if (lstat(full.c_str(), &st) != 0 || !S_ISREG(st.st_mode) || st.st_uid != me) continue;
    if (unlink(full.c_str()) == 0) ++removed;
  }
  closedir(d);
  return removed;
}

std::string json_with_plot_name(const std::string& json, const std::string& plot_path) {
  const std::size_t close = json.find_last_of('}');
  if (close == std::string::npos) return json;
  std::string quoted;
  for (unsigned char c : plot_path) {
    if (c == '"' || c == '\\') {
      quoted += '\\';
      quoted += static_cast<char>(c);
    } else if (c < 32) {
      char hex[8];
      std::snprintf(hex, sizeof hex, "\\u%04x", c);
      quoted += hex;
    } else {
      quoted += static_cast<char>(c);
    }
  }
  std::size_t end = close;
  while (end > 0 && (json[end - 1] == ' ' || json[end - 1] == '\n')) --end;
  return json.substr(0, end) + ",\n  \"files\": {\"plot\": \"" + quoted + "\"}\n" +
         json.substr(close);
}

}  // namespace circdiag
