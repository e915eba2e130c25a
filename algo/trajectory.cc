#include "trajectory.h"

#include <unistd.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <charconv>
#include <sstream>
#include <string_view>
#include <thread>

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
  t_s.clear();
  x_cmd_mm.clear();
  y_cmd_mm.clear();
  x_fb_mm.clear();
  y_fb_mm.clear();
}

namespace {

constexpr std::size_t kMaxLineChars = 4096;
const std::array<const char*, 5> kColumns = {"t", "x_cmd", "y_cmd", "x_fb", "y_fb"};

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

// Splits a line into at most `max_fields` views (comma or whitespace separated).
std::size_t split(std::string_view line, bool whitespace, std::string_view* fields, std::size_t max_fields) {
  std::size_t n = 0;
  if (whitespace) {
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
      std::size_t comma = line.find(',', start);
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
  bool whitespace = false;
  std::size_t fields_per_row = 0;
  std::array<int, 5> column_of{};  // index of t, x_cmd, ... in a row
};
constexpr std::size_t kMaxFields = 64;

// True when the text holds a byte that is not printable ASCII, tab, CR or
// LF. No early exit, so the compiler vectorises it (16 bytes per step).
bool binary_bytes(std::string_view text) {
  unsigned bad = 0;
  for (char ch : text) {
    const unsigned char c = static_cast<unsigned char>(ch);
    bad |= static_cast<unsigned>(static_cast<unsigned char>(c - 32) >= 95) & (c != '\n') & (c != '\r') & (c != '\t');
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
    std::size_t n = split(line, format.whitespace, fields, kMaxFields);
    if (n != format.fields_per_row) {
      error = "line " + std::to_string(line_no) + ": " + std::to_string(n) + " fields, want " +
              std::to_string(format.fields_per_row);
      return false;
    }
    double v[5];
    for (std::size_t k = 0; k < 5; ++k) {
      if (!parse_number(fields[format.column_of[k]], v[k])) {
        error = "line " + std::to_string(line_no) + ": column '" + kColumns[k] + "' is not a finite number ('" +
                trim(std::string(fields[format.column_of[k]].substr(0, 40))) + "')";
        return false;
      }
    }
    if (!out.t_s.empty() && !(v[0] > out.t_s.back())) {
      error = "line " + std::to_string(line_no) + ": time " + trim(std::string(fields[format.column_of[0]])) +
              " does not increase";
      return false;
    }
    out.push_back(v[0], v[1], v[2], v[3], v[4]);
  }
  lines = line_no - first_line_no;
  return error.empty();
}

}  // namespace

bool parse_trajectory(const std::string& text, Trajectory& out, std::string& error) {
  out.clear();
  error.clear();
  const std::string_view all(text);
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
  std::string_view fields[kMaxFields];
  std::size_t body_begin = 0, body_line_no = 0;
  while (!have_format) {
    const std::size_t line_begin = pos, line_begin_no = line_no;
    if (!next_line(all, pos, line_no, line, error)) {
      if (!error.empty()) return header_fault(error);
      break;
    }
    if (line.empty() || line[0] == '#') continue;
    have_format = true;
    if (binary_bytes(line)) return header_fault(kBinary);
    if (line.find(',') != std::string_view::npos) {
      format.fields_per_row = split(line, false, fields, kMaxFields);
      if (format.fields_per_row > kMaxFields)
        return header_fault("CSV header has more than " + std::to_string(kMaxFields) + " columns");
      for (std::size_t k = 0; k < kColumns.size(); ++k) {
        format.column_of[k] = -1;
        for (std::size_t j = 0; j < format.fields_per_row; ++j)
          if (trim(std::string(fields[j])) == kColumns[k]) format.column_of[k] = static_cast<int>(j);
        if (format.column_of[k] < 0)
          return header_fault(std::string("CSV header lacks column '") + kColumns[k] +
                              "' (want t,x_cmd,y_cmd,x_fb,y_fb)");
      }
      body_begin = pos;  // the rows follow the header
      body_line_no = line_no;
    } else {
      format.whitespace = true;
      format.fields_per_row = split(line, true, fields, kMaxFields);
      if (format.fields_per_row != 5 && format.fields_per_row != 6)
        return header_fault("line " + std::to_string(line_no) +
                            ": not a CSV header and not halsampler output (want 5 or 6 numbers, got " +
                            std::to_string(format.fields_per_row) + " fields)");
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
  if (out.size() == 0) {
    error = "trajectory file has a header but no samples";
    return false;
  }
  return true;
}

bool read_file_text(const std::string& path, std::string& text, std::string& error) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    error = "cannot open '" + path + "'";
    return false;
  }
  // One read into a string of the file's size (no stream copy); a file
  // that is not seekable (a pipe) is read through the stream buffer.
  in.seekg(0, std::ios::end);
  const std::streamoff size = in.tellg();
  in.seekg(0, std::ios::beg);
  if (size >= 0 && in) {
    text.resize(static_cast<std::size_t>(size));
    in.read(text.data(), size);
    if (in.gcount() == size && !in.bad()) return true;
    error = "cannot read '" + path + "'";
    return false;
  }
  in.clear();
  std::ostringstream buf;
  buf << in.rdbuf();
  if (in.bad()) {
    error = "cannot read '" + path + "'";
    return false;
  }
  text = buf.str();
  return true;
}

bool load_trajectory(const std::string& path, Trajectory& out, std::string& error) {
  std::string text;
  if (!read_file_text(path, text, error)) return false;
  if (!parse_trajectory(text, out, error)) {
    error = path + ": " + error;
    return false;
  }
  return true;
}

bool write_file_atomic(const std::string& path, const std::string& content, std::string& error) {
  std::string tmp = path + ".tmp." + std::to_string(static_cast<long>(getpid()));
  {
    std::FILE* f = std::fopen(tmp.c_str(), "wb");
    if (!f) {
      error = "cannot write '" + tmp + "'";
      return false;
    }
    bool ok = std::fwrite(content.data(), 1, content.size(), f) == content.size();
    ok = (std::fflush(f) == 0) && ok;
    ok = (fsync(fileno(f)) == 0) && ok;
    ok = (std::fclose(f) == 0) && ok;
    if (!ok) {
      std::remove(tmp.c_str());
      error = "cannot write '" + tmp + "'";
      return false;
    }
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    std::remove(tmp.c_str());
    error = "cannot rename '" + tmp + "' to '" + path + "'";
    return false;
  }
  return true;
}

bool write_trajectory_csv(const std::string& path, const Trajectory& traj, std::string& error) {
  std::string s;
  s.reserve(traj.size() * 64 + 32);
  s += "t,x_cmd,y_cmd,x_fb,y_fb\n";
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
