#include "trajectory.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <sstream>
#include <string_view>
#include <thread>

#include "file_safety.h"

namespace circdiag {

void Trajectory::reserve(std::size_t n) {
  t_s.reserve(n);
  x_cmd_mm.reserve(n);
  y_cmd_mm.reserve(n);
  x_fb_mm.reserve(n);
  y_fb_mm.reserve(n);
}

void Trajectory::push_back(double t, double xc, double yc, double xf, double yf) {
  t_s.push_back(t);
  x_cmd_mm.push_back(xc);
  y_cmd_mm.push_back(yc);
  x_fb_mm.push_back(xf);
  y_fb_mm.push_back(yf);
}

void Trajectory::clear() {
  plane = "XY";
  axes = {{'x', 'y'}};
  kind = TraceKind::commanded;
  header = TraceHeader{};
  t_s.clear();
  x_cmd_mm.clear();
  y_cmd_mm.clear();
  x_fb_mm.clear();
  y_fb_mm.clear();
}

namespace {

constexpr std::size_t kMaxLineChars = 4096;

std::string trim(const std::string& s) {
  std::size_t b = 0, e = s.size();
  while (b < e && (s[b] == ' ' || s[b] == '\t' || s[b] == '\r')) ++b;
  while (e > b && (s[e - 1] == ' ' || s[e - 1] == '\t' || s[e - 1] == '\r')) --e;
  return s.substr(b, e - b);
}

// Parses one number that must fill the whole field (blanks around it
// allowed). Rejects NaN and inf.
bool parse_number(std::string_view field, double& value) {
  while (!field.empty() && (field.front() == ' ' || field.front() == '\t')) field.remove_prefix(1);
  while (!field.empty() && (field.back() == ' ' || field.back() == '\t' || field.back() == '\r')) field.remove_suffix(1);
  if (field.empty()) return false;
  if (field.front() == '+') field.remove_prefix(1);
  // Fast path for what circdiag and halsampler write: [-]digits[.digits] with
  // at most 15 digits. The digits make an exact integer (< 2^53) and 10^k
  // (k <= 15) is exact, so one IEEE division gives the correctly rounded
  // value: the same double as from_chars (Clinger's fast path).
  {
    const char* c = field.data();
    const char* end = c + field.size();
    const bool negative = *c == '-';
    if (negative) ++c;
    std::uint64_t mantissa = 0;
    int digits = 0, fraction_digits = 0;
    bool point = false, ok = c < end;
    for (; c < end && ok; ++c) {
      if (*c >= '0' && *c <= '9') {
        mantissa = mantissa * 10 + static_cast<std::uint64_t>(*c - '0');
        ++digits;
        fraction_digits += point;
      } else if (*c == '.' && !point) {
        point = true;
      } else {
        ok = false;
      }
    }
    if (ok && digits > 0 && digits <= 15) {
      static constexpr double kPow10[] = {1e0, 1e1, 1e2,  1e3,  1e4,  1e5,  1e6, 1e7,
                                          1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15};
      value = static_cast<double>(mantissa) / kPow10[fraction_digits];
      if (negative) value = -value;
      return true;
    }
  }
  auto res = std::from_chars(field.data(), field.data() + field.size(), value);
  return res.ec == std::errc() && res.ptr == field.data() + field.size() && std::isfinite(value);
}

// Splits a line into at most `max_fields` views, at `separator` (',' or
// ';') or, for separator 0, at runs of blanks.
std::size_t split(std::string_view line, char separator, std::string_view* fields,
                  std::size_t max_fields) {
  std::size_t n = 0;
  if (separator == 0) {
    std::size_t i = 0;
    while (i < line.size()) {
      while (i < line.size() && (line[i] == ' ' || line[i] == '\t' || line[i] == '\r')) ++i;
      if (i >= line.size()) break;
      std::size_t j = i;
      while (j < line.size() && line[j] != ' ' && line[j] != '\t' && line[j] != '\r') ++j;
      if (n < max_fields) fields[n] = line.substr(i, j - i);
      ++n;
      i = j;
    }
  } else {
    std::size_t start = 0;
    while (true) {
      std::size_t comma = line.find(separator, start);
      if (n < max_fields) fields[n] = line.substr(start, comma == std::string_view::npos ? std::string_view::npos : comma - start);
      ++n;
      if (comma == std::string_view::npos) break;
      start = comma + 1;
    }
  }
  return n;
}

}  // namespace

namespace {

// How the rows of a file are laid out: found from its first line.
struct RowFormat {
  char separator = ',';  // ',', ';' or 0 (blanks: tabs, spaces)
  std::size_t max_rows = 0;
  std::size_t fields_per_row = 0;
  std::array<int, 5> column_of{};  // index of t, x_cmd, ... in a row; -1: not in the file (0 is read)
  std::array<std::string, 5> names{{"t", "x_cmd", "y_cmd", "x_fb", "y_fb"}};  // for messages
};
constexpr std::size_t kMaxFields = 64;

// True when the text holds a byte that is not printable ASCII, tab, CR or
// LF. No early exit, so the compiler vectorises it (16 bytes per step).
// Control bytes other than line ends and tabs (a picture, a zip, a NUL)
// make a file binary; bytes from 0x80 up are text (UTF-8 in a comment, a
// machine's name), and a row that holds them is refused as no number.
bool binary_bytes(std::string_view text) {
  unsigned bad = 0;
  for (char ch : text) {
    const unsigned char c = static_cast<unsigned char>(ch);
    bad |= static_cast<unsigned>((c < 32 || c == 127)) & (c != '\n') & (c != '\r') & (c != '\t');
  }
  return bad != 0;
}

// The next line of `all` from `pos` (without its newline), blanks trimmed;
// false at the end. `line_no` counts every line.
bool next_line(std::string_view all, std::size_t& pos, std::size_t& line_no, std::string_view& line,
               std::string& error) {
  if (pos >= all.size()) return false;
  std::size_t nl = all.find('\n', pos);
  std::size_t len = (nl == std::string_view::npos ? all.size() : nl) - pos;
  ++line_no;
  if (len > kMaxLineChars) {
    error = "line " + std::to_string(line_no) + " is longer than " + std::to_string(kMaxLineChars) + " characters";
    return false;
  }
  line = all.substr(pos, len);
  pos = (nl == std::string_view::npos) ? all.size() : nl + 1;
  while (!line.empty() && (line.front() == ' ' || line.front() == '\t')) line.remove_prefix(1);
  while (!line.empty() && (line.back() == ' ' || line.back() == '\t' || line.back() == '\r')) line.remove_suffix(1);
  return true;
}

// The sample rows of `body` (its first line is line first_line_no + 1).
// On success `lines` is the number of lines read (where the next part's
// line numbers continue).
bool parse_rows(std::string_view body, std::size_t first_line_no, const RowFormat& format, Trajectory& out,
                std::size_t& lines, std::string& error) {
  std::string_view fields[kMaxFields];
  std::size_t pos = 0, line_no = first_line_no;
  std::string_view line;
  while (next_line(body, pos, line_no, line, error)) {
    if (line.empty() || line[0] == '#') continue;
    std::size_t n = split(line, format.separator, fields, kMaxFields);
    if (n != format.fields_per_row) {
      error = "line " + std::to_string(line_no) + ": " + std::to_string(n) + " fields, want " +
              std::to_string(format.fields_per_row);
      return false;
    }
    double v[5] = {0, 0, 0, 0, 0};
    for (std::size_t k = 0; k < 5; ++k) {
      if (format.column_of[k] < 0) continue;
      if (!parse_number(fields[format.column_of[k]], v[k])) {
        error = "line " + std::to_string(line_no) + ": column '" + format.names[k] + "' is not a finite number ('" +
                trim(std::string(fields[format.column_of[k]].substr(0, 40))) + "')";
        if (format.separator == ';' &&
            fields[format.column_of[k]].find(',') != std::string_view::npos)
          error += ": decimal commas are not read, write decimal points";
        return false;
      }
    }
    if (!out.t_s.empty() && !(v[0] > out.t_s.back())) {
      error = "line " + std::to_string(line_no) + ": time " + trim(std::string(fields[format.column_of[0]])) +
              " does not increase";
      return false;
    }
    if (out.size() >= format.max_rows) {
      error = "more samples than " + limit_text(format.max_rows, "CIRCDIAG_MAX_SAMPLES", "samples");
      return false;
    }
    out.push_back(v[0], v[1], v[2], v[3], v[4]);
  }
  lines = line_no - first_line_no;
  return error.empty();
}

// `# machine: NAME` and `# time: ISO` before the column header (DESIGN.md
// "Planes, arcs and traces"): kept as written (UTF-8), at most 200 bytes,
// none a control byte.

}  // namespace

bool parse_trajectory(const std::string& text, Trajectory& out, std::string& error) {
  out.clear();
  error.clear();
  std::string_view all(text);
  // A UTF-8 byte order mark (spreadsheets write one) is skipped.
  if (all.substr(0, 3) == "\xEF\xBB\xBF") all.remove_prefix(3);
  const char* const kBinary = "not a trajectory file: it holds binary (non-text) bytes";
  // Binary bytes anywhere in the file are reported before any other fault.
  auto header_fault = [&](const std::string& message) {
    error = binary_bytes(all) ? kBinary : message;
    return false;
  };
  // Find the format from the first line that is not blank or a comment.
  std::size_t pos = 0, line_no = 0;
  std::string_view line;
  bool have_format = false;
  RowFormat format;
  format.max_rows = static_cast<std::size_t>(std::min<std::uint64_t>(max_samples(), SIZE_MAX / 2));
  std::string_view fields[kMaxFields];
  std::size_t body_begin = 0, body_line_no = 0;
  TraceHeader trace_header;
  TraceColumns layout;
  while (!have_format) {
    const std::size_t line_begin = pos, line_begin_no = line_no;
    if (!next_line(all, pos, line_no, line, error)) {
      if (!error.empty()) return header_fault(error);
      break;
    }
    if (!line.empty() && line[0] == '#' && !parse_header_line(line, trace_header, error))
      return header_fault("line " + std::to_string(line_no) + ": " + error);
    if (line.empty() || line[0] == '#') continue;
    have_format = true;
    if (binary_bytes(line)) return header_fault(kBinary);
    // The separator: ';' where the line has one (a spreadsheet's CSV, maybe
    // with decimal commas), else ',', else blanks (tabs or spaces).
    format.separator = line.find(';') != std::string_view::npos   ? ';'
                       : line.find(',') != std::string_view::npos ? ','
                                                                  : 0;
    format.fields_per_row = split(line, format.separator, fields, kMaxFields);
    if (format.fields_per_row > kMaxFields)
      return header_fault("the header has more than " + std::to_string(kMaxFields) + " columns");
    double first_value = 0;
    const bool header = format.separator == ',' || !parse_number(fields[0], first_value);
    if (header) {
      const char* kind = format.separator == ','   ? "CSV header"
                         : format.separator == ';' ? "header (';'-separated)"
                                                   : "header (tab/space-separated)";
      std::vector<std::string> names;
      for (std::size_t j = 0; j < format.fields_per_row; ++j) names.push_back(trim(std::string(fields[j])));
      if (!find_trace_columns(names, trace_header, kind, layout, error)) return header_fault(error);
      format.column_of = layout.column_of;
      format.names = layout.names;
      body_begin = pos;  // the rows follow the header
      body_line_no = line_no;
    } else {
      if (format.fields_per_row != 5 && format.fields_per_row != 6)
        return header_fault("line " + std::to_string(line_no) +
                            ": not a CSV header and not halsampler output (want 5 or 6 numbers, got " +
                            std::to_string(format.fields_per_row) + " fields)");
      if (!trace_header.plane.empty()) {  // halsampler's columns in the plane's order
        layout.plane = trace_header.plane;
        plane_axes(layout.plane, layout.axes);
      }
      std::size_t skip_leading = format.fields_per_row == 6 ? 1 : 0;
      for (std::size_t k = 0; k < 5; ++k) format.column_of[k] = static_cast<int>(k + skip_leading);
      body_begin = line_begin;  // halsampler output has no header: this line is a row
      body_line_no = line_begin_no;
    }
  }
  if (!have_format) return header_fault("empty trajectory file (no header, no samples)");
  // Large files: the rows in two halves, the second on its own thread; then
  // joined. Where the second half fails or does not continue the first
  // half's time, it is read once more after the first half, on this thread,
  // so the fault and its line are the ones a row-by-row read names.
  const std::string_view body = all.substr(body_begin);
  std::size_t cut = body.size();
  if (body.size() >= (1u << 20) && std::thread::hardware_concurrency() > 1) {
    cut = body.find('\n', body.size() / 2);
    cut = cut == std::string_view::npos ? body.size() : cut + 1;
  }
  const std::string_view first = body.substr(0, cut), second = body.substr(cut);
  Trajectory tail;
  std::string tail_error;
  bool tail_ok = true, tail_binary = false;
  std::thread helper;
  if (!second.empty())
    helper = std::thread([&] {
      tail_binary = binary_bytes(second);
      if (tail_binary) return;
      tail.reserve(second.size() / 40);
      std::size_t tail_lines = 0;
      tail_ok = parse_rows(second, 0, format, tail, tail_lines, tail_error);
    });
  std::size_t first_lines = 0;
  const bool head_binary = binary_bytes(all.substr(0, body_begin)) || binary_bytes(first);
  bool ok = false;
  if (!head_binary) {
    out.reserve(body.size() / 40);
    ok = parse_rows(first, body_line_no, format, out, first_lines, error);
  }
  if (helper.joinable()) helper.join();
  if (head_binary || tail_binary) {
    out.clear();
    error = kBinary;
    return false;
  }
  if (!ok) return false;
  if (!tail_ok || (tail.size() > 0 && out.size() > 0 && !(tail.t_s.front() > out.t_s.back()))) {
    std::size_t lines = 0;
    parse_rows(second, body_line_no + first_lines, format, out, lines, error);
    out.clear();
    return false;
  }
  out.t_s.insert(out.t_s.end(), tail.t_s.begin(), tail.t_s.end());
  out.x_cmd_mm.insert(out.x_cmd_mm.end(), tail.x_cmd_mm.begin(), tail.x_cmd_mm.end());
  out.y_cmd_mm.insert(out.y_cmd_mm.end(), tail.y_cmd_mm.begin(), tail.y_cmd_mm.end());
  out.x_fb_mm.insert(out.x_fb_mm.end(), tail.x_fb_mm.begin(), tail.x_fb_mm.end());
  out.y_fb_mm.insert(out.y_fb_mm.end(), tail.y_fb_mm.begin(), tail.y_fb_mm.end());
  if (out.size() > format.max_rows) {
    error = "more samples than " + limit_text(format.max_rows, "CIRCDIAG_MAX_SAMPLES", "samples");
    out.clear();
    return false;
  }
  if (out.size() == 0) {
    error = "trajectory file has a header but no samples";
    return false;
  }
  out.header = trace_header;
  out.kind = layout.kind;
  out.plane = layout.plane;
  out.axes = layout.axes;
  if (!complete_trace(out, error)) {
    out.clear();
    return false;
  }
  return true;
}

bool read_file_text(const std::string& path, std::string& text, std::string& error) {
  return read_input_file(path, max_input_bytes(), text, error);
}

bool time_in_seconds(const Trajectory& traj, std::string& error) {
  // The median step of the first 2000 samples: a servo thread samples every
  // 0.1 to 10 ms; a step of 0.5 or more is a time column in ms or us (a
  // 1 kHz capture in ms steps by 1).
  const std::size_t n = std::min<std::size_t>(traj.size(), 2001);
  if (n < 3) return true;
  std::vector<double> steps(n - 1);
  for (std::size_t i = 1; i < n; ++i) steps[i - 1] = traj.t_s[i] - traj.t_s[i - 1];
  std::nth_element(steps.begin(), steps.begin() + steps.size() / 2, steps.end());
  const double step = steps[steps.size() / 2];
  if (step < kMaxSampleStepS) return true;
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.6g", step);
  error = std::string("the time column 't' steps by ") + buf +
          " per sample, so it is not in seconds (a 1 kHz "
          "capture steps by 0.001 s): if it is in milliseconds, divide it by 1000";
  return false;
}

bool load_trajectory(const std::string& path, Trajectory& out, std::string& error) {
  std::string text;
  if (!read_file_text(path, text, error)) return false;
  if (!parse_trajectory(text, out, error) || !time_in_seconds(out, error)) {
    out.clear();
    error = path + ": " + error;
    return false;
  }
  return true;
}

bool write_file_atomic(const std::string& path, const std::string& content, std::string& error) {
  // Only regular files are written; a symbolic link's target is replaced
  // (the link stays). The temporary file sits beside the file it becomes,
  // so rename() is atomic; leftovers of dead runs there are removed first.
  std::string target;
  if (!output_target(path, target, error)) return false;
  const std::size_t slash = target.rfind('/');
  remove_stale_temporaries(
      slash == std::string::npos ? "." : (slash == 0 ? "/" : target.substr(0, slash)));
  const std::string tmp = target + ".tmp." + std::to_string(static_cast<long>(getpid()));
  // A new file of our own (O_EXCL): a leftover of this PID is removed first,
  // and whatever else sits there (a FIFO would block an open) is refused.
  unlink(tmp.c_str());
  const int fd = open(tmp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_NOFOLLOW | O_CLOEXEC, 0666);
  if (fd < 0) {
    error = "cannot write '" + path + "': " + std::strerror(errno);
    return false;
  }
  bool ok = true;
  struct stat st {};
  if (fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) ok = false;
  for (std::size_t done = 0; ok && done < content.size();) {
    const ssize_t n = write(fd, content.data() + done, content.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0)
      ok = false;
    else
      done += static_cast<std::size_t>(n);
  }
  const int write_errno = errno;
  ok = ok && fsync(fd) == 0;
  ok = (close(fd) == 0) && ok;
  if (!ok) {
    unlink(tmp.c_str());
    error = "cannot write '" + path + "': " + std::strerror(write_errno ? write_errno : EIO);
    return false;
  }
  // The target may have become something else meanwhile: check again.
  std::string again;
  if (!output_target(path, again, error) || again != target) {
    unlink(tmp.c_str());
    if (error.empty()) error = "'" + path + "' changed while circdiag wrote it";
    return false;
  }
  if (std::rename(tmp.c_str(), target.c_str()) != 0) {
    const int e = errno;
    unlink(tmp.c_str());
    error = "cannot rename '" + tmp + "' to '" + target + "': " + std::strerror(e);
    return false;
  }
  return true;
}

bool write_trajectory_csv(const std::string& path, const Trajectory& traj, std::string& error) {
  std::string s;
  s.reserve(traj.size() * 64 + 32);
  if (!traj.header.machine.empty()) s += "# machine: " + traj.header.machine + "\n";
  if (!traj.header.time.empty()) s += "# time: " + traj.header.time + "\n";
  // The plane's axes name the columns (DESIGN.md "Planes, arcs and traces");
  // an XY capture is written as it always was.
  if (traj.plane != "XY") s += "# plane: " + traj.plane + "\n";
  // A lathe's test in G7: what the program used (the columns stay as they are).
  if (traj.header.diameter_mode) s += "# diameter_mode: true\n";
  const char a = traj.axes[0], b = traj.axes[1];
  s += std::string("t,") + a + "_cmd," + b + "_cmd," + a + "_fb," + b + "_fb\n";
  // std::to_chars prints exactly what printf's %.6f / %.7f would, several
  // times faster (no locale, no format parsing): 43 000 rows in a few ms.
  // The largest double in fixed notation is ~320 characters: five always fit.
  char line[1800];
  for (std::size_t i = 0; i < traj.size(); ++i) {
    char* p = line;
    const double fields[5] = {traj.t_s[i], traj.x_cmd_mm[i], traj.y_cmd_mm[i], traj.x_fb_mm[i], traj.y_fb_mm[i]};
    for (int f = 0; f < 5; ++f) {
      p = std::to_chars(p, line + sizeof line - 1, fields[f], std::chars_format::fixed, f == 0 ? 6 : 7).ptr;
      *p++ = f == 4 ? '\n' : ',';
    }
    s.append(line, static_cast<std::size_t>(p - line));
  }
  return write_file_atomic(path, s, error);
}

}  // namespace circdiag
