#include "results_store.h"

#include <dirent.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cstdio>
#include <ctime>
#include <sstream>

#include "trajectory.h"

namespace circdiag {
namespace {

// Now in a strftime format: local time, or UTC.
std::string time_now(const char* format, bool utc) {
  std::time_t t = std::time(nullptr);
  std::tm tm{};
  if (utc)
    gmtime_r(&t, &tm);
  else
    localtime_r(&t, &tm);
  char b[40];
  std::strftime(b, sizeof b, format, &tm);
  return b;
}
std::string local_time(const char* format) { return time_now(format, false); }

bool ensure_dir(const std::string& dir, std::string& error) {
  struct stat st {};
  if (::stat(dir.c_str(), &st) == 0) {
    if (S_ISDIR(st.st_mode) && ::access(dir.c_str(), W_OK) == 0) return true;
    error = "results folder '" + dir + "' is not a writable folder";
    return false;
  }
  std::string partial;
  std::stringstream ss(dir);
  std::string part;
  if (!dir.empty() && dir[0] == '/') partial = "/";
  while (std::getline(ss, part, '/')) {
    if (part.empty()) continue;
    partial += part + "/";
    ::mkdir(partial.c_str(), 0755);
  }
  if (::stat(dir.c_str(), &st) != 0 || !S_ISDIR(st.st_mode)) {
    error = "cannot create results folder '" + dir + "'";
    return false;
  }
  return true;
}

// Leftovers of a process killed while writing: temp files are never results.
void remove_temp_files(const std::string& dir) {
  DIR* d = ::opendir(dir.c_str());
  if (!d) return;
  std::vector<std::string> gone;
  while (dirent* e = ::readdir(d)) {
    std::string n = e->d_name;
    if (n.find(".tmp.") != std::string::npos) gone.push_back(dir + "/" + n);
  }
  ::closedir(d);
  for (const auto& p : gone) ::unlink(p.c_str());
}

}  // namespace

std::string iso_now() { return local_time("%Y-%m-%dT%H:%M:%S%z"); }
std::string utc_now() { return time_now("%Y-%m-%dT%H:%M:%SZ", true); }

std::string json_list(const std::vector<std::string>& v) {
  std::string s = "[";
  for (std::size_t i = 0; i < v.size(); ++i) s += (i ? ", \"" : "\"") + v[i] + "\"";
  return s + "]";
}

std::string json_escape(const std::string& s) {
  std::string o;
  for (char ch : s) {
    if (ch == '"' || ch == '\\') {
      o += '\\';
      o += ch;
    } else if (static_cast<unsigned char>(ch) < 0x20) {
      o += ' ';
    } else {
      o += ch;
    }
  }
  return o;
}

ResultsStore::ResultsStore(std::string folder, std::string measured_by)
    : folder_(std::move(folder)), measured_by_(std::move(measured_by)) {}

bool ResultsStore::prepare(const std::string& folder, std::string& error) {
  if (!ensure_dir(folder, error)) return false;
  remove_temp_files(folder);
  return true;
}

std::string ResultsStore::new_stem(unsigned seq) const {
  return "circdiag-" + local_time("%Y%m%d-%H%M%S") + "-" + std::to_string(seq);
}

std::string ResultsStore::path(const std::string& stem, const char* suffix) const {
  return folder_ + "/" + stem + suffix;
}

// latest.* -> target, atomically (a new symlink renamed over the old one).
bool ResultsStore::link_atomic(const std::string& link, const std::string& target,
                               std::string& error) const {
  std::string tmp = folder_ + "/" + link + ".tmp." + std::to_string(static_cast<long>(getpid()));
  ::unlink(tmp.c_str());
  if (::symlink(target.c_str(), tmp.c_str()) != 0 ||
      ::rename(tmp.c_str(), (folder_ + "/" + link).c_str()) != 0) {
    ::unlink(tmp.c_str());
    error = "cannot update " + folder_ + "/" + link;
    return false;
  }
  return true;
}

bool ResultsStore::write_result(const std::string& stem, const std::string& json,
                                std::string& error) {
  const std::string json_path = path(stem, ".json");
  if (!write_file_atomic(json_path, json, error)) return false;
  if (!link_atomic("latest.png", stem + ".png", error) ||
      !link_atomic("latest.csv", stem + ".csv", error) ||
      !link_atomic("latest.json", stem + ".json", error))
    return false;
  if (on_written) on_written(json_path, true);
  return true;
}

bool ResultsStore::write_fault(const std::string& stem, unsigned seq, Fault fault,
                               const std::string& message, std::size_t samples,
                               std::string& error) {
  const std::string fault_path = path(stem, ".fault.json");
  std::string fj =
      "{\"test_seq\": " + std::to_string(seq) + ", \"fault_code\": " + std::to_string(code(fault)) +
      ", \"fault\": \"" + fault_name(fault) + "\", \"fault_kind\": \"" +
      fault_kind_name(fault_kind(fault)) + "\", \"message\": \"" + json_escape(message) +
      "\", \"capture_csv\": \"" + stem + ".csv\", \"samples\": " + std::to_string(samples) + "}\n";
  if (!write_file_atomic(fault_path, fj, error)) return false;
  if (on_written) on_written(fault_path, false);
  return true;
}

std::string ResultsStore::new_series_stem(unsigned seq) const {
  return "series-" + local_time("%Y%m%d-%H%M%S") + "-" + std::to_string(seq);
}

bool ResultsStore::write_series_result(const std::string& stem, const std::string& json,
                                       std::string& error) {
  if (!write_file_atomic(path(stem, ".json"), json, error)) return false;
  return link_atomic("latest-series.png", stem + ".png", error) &&
         link_atomic("latest-series.json", stem + ".json", error);
}

bool ResultsStore::write_series_fault(const std::string& stem, Fault fault,
                                      const std::string& message,
                                      const std::vector<std::string>& test_stems,
                                      std::string& error) {
  std::vector<std::string> tests;
  for (const std::string& t : test_stems) tests.push_back(t + ".csv");
  const std::string fj = "{\"series_stem\": \"" + stem +
                         "\", \"fault_code\": " + std::to_string(code(fault)) + ", \"fault\": \"" +
                         fault_name(fault) + "\", \"fault_kind\": \"" +
                         fault_kind_name(fault_kind(fault)) + "\", \"message\": \"" +
                         json_escape(message) + "\", \"captures\": " + json_list(tests) + "}\n";
  return write_file_atomic(path(stem, ".fault.json"), fj, error);
}

std::string ResultsStore::status_json(const StatusReport& s) const {
  std::ostringstream o;
  o << "{\"ok\": " << (s.ok ? "true" : "false") << ", \"fault_code\": " << code(s.fault)
    << ", \"fault\": \"" << fault_name(s.fault) << "\", \"fault_kind\": \""
    << fault_kind_name(fault_kind(s.fault)) << "\", \"message\": \"" << json_escape(s.message)
    << "\", \"test_seq\": " << s.test_seq << ", \"tests\": " << s.tests << ", \"result\": "
    << (!s.result_stem.empty() ? "\"" + s.result_stem + ".json\"" : std::string("null"))
    << ", \"series_result\": "
    << (!s.series_stem.empty() ? "\"" + s.series_stem + ".json\"" : std::string("null"))
    << ", \"measured_by\": \"" << measured_by_
    << "\", \"result_latency_ms\": " << s.result_latency_ms << ", \"updated_at\": \"" << iso_now()
    << "\"}\n";
  return o.str();
}

void ResultsStore::write_status(const StatusReport& s) const {
  std::string err;
  if (!write_file_atomic(folder_ + "/status.json", status_json(s), err))
    std::fprintf(stderr, "circle_diag: %s\n", err.c_str());
}

bool ResultsStore::marker_found() const {
  return ::access((folder_ + "/.in-progress").c_str(), F_OK) == 0;
}

void ResultsStore::set_marker(unsigned seq) const {
  std::string e;
  write_file_atomic(folder_ + "/.in-progress", std::to_string(seq) + "\n", e);
}

void ResultsStore::clear_marker() const { ::unlink((folder_ + "/.in-progress").c_str()); }

}  // namespace circdiag
