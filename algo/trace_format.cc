#include "trace_format.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>

#include "effect.h"
#include "trajectory.h"

namespace circdiag {

namespace {

constexpr double kPi = 3.14159265358979323846;

std::string_view trimmed(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r')) s.remove_suffix(1);
  return s;
}

// Numbers separated by blanks or a comma, all finite, exactly `count` of
// them, optionally followed by their unit (`# feed: 2000 mm/min`).
bool numbers(std::string_view text, double* out, int count, std::string_view unit) {
  if (text.size() > unit.size() && text.substr(text.size() - unit.size()) == unit)
    text = trimmed(text.substr(0, text.size() - unit.size()));
  std::string s(text);
  std::replace(s.begin(), s.end(), ',', ' ');
  const char* p = s.c_str();
  for (int i = 0; i < count; ++i) {
    char* end = nullptr;
    out[i] = std::strtod(p, &end);
    if (end == p || !std::isfinite(out[i])) return false;
    p = end;
  }
  while (*p == ' ' || *p == '\t') ++p;
  return *p == '\0';
}

bool is_axis_column(const std::string& name, char& axis, bool& command) {
  if (name.size() == 5 && name.compare(1, 4, "_cmd") == 0) command = true;
  else if (name.size() == 4 && name.compare(1, 3, "_fb") == 0) command = false;
  else return false;
  axis = name[0];
  return std::isalpha(static_cast<unsigned char>(axis)) != 0;
}

}  // namespace

bool plane_axes(const std::string& plane, std::array<char, 2>& axes) {
  if (plane == "XY") axes = {{'x', 'y'}};
  else if (plane == "ZX") axes = {{'z', 'x'}};
  else if (plane == "YZ") axes = {{'y', 'z'}};
  else return false;
  return true;
}

bool parse_header_line(std::string_view line, TraceHeader& header, std::string& error) {
  line = trimmed(line);
  if (line.empty() || line.front() != '#') return true;
  line = trimmed(line.substr(1));
  const std::size_t colon = line.find(':');
  if (colon == std::string_view::npos) return true;  // a plain comment
  const std::string key(trimmed(line.substr(0, colon)));
  const std::string_view value = trimmed(line.substr(colon + 1));
  auto bad = [&](const char* want) {
    error = "header line '# " + key + ": " + printable_message(std::string(value), 60) + "': " + want;
    return false;
  };
  double v[2];
  if (key == "plane") {
    std::array<char, 2> axes;
    std::string plane(value);
    std::transform(plane.begin(), plane.end(), plane.begin(), [](unsigned char c) { return std::toupper(c); });
    if (!plane_axes(plane, axes)) return bad("the plane is XY (G17), ZX (G18) or YZ (G19)");
    header.plane = plane;
  } else if (key == "centre" || key == "center") {
    if (!numbers(value, v, 2, "mm") || std::fabs(v[0]) > 1e6 || std::fabs(v[1]) > 1e6)
      return bad("want two numbers (mm, in the plane's order)");
    header.has_centre = true;
    header.centre_mm[0] = v[0];
    header.centre_mm[1] = v[1];
  } else if (key == "radius") {
    if (!numbers(value, v, 1, "mm") || !(v[0] > 0) || v[0] > 1e5) return bad("want a positive number of mm");
    header.radius_mm = v[0];
  } else if (key == "feed") {
    if (!numbers(value, v, 1, "mm/min") || !(v[0] > 0) || v[0] > 1e6) return bad("want a positive number of mm/min");
    header.feed_mm_min = v[0];
  } else if (key == "source") {
    if (value != "joint" && value != "scale" && value != "instrument")
      return bad("the source is joint, scale or instrument");
    header.source = std::string(value);
  } else if (key == "diameter_mode") {
    if (value != "true" && value != "false") return bad("want true or false");
    header.diameter_mode = value == "true";
  } else if (key == "machine") {
    header.machine = std::string(value);
  } else if (key == "time") {
    header.time = std::string(value);
  }
  return true;
}

bool find_trace_columns(const std::vector<std::string>& names, const TraceHeader& header, const char* kind,
                        TraceColumns& out, std::string& error) {
  out = TraceColumns{};
  const std::string what(kind);
  auto column = [&](const std::string& name) {
    for (std::size_t j = 0; j < names.size(); ++j)
      if (names[j] == name) return static_cast<int>(j);
    return -1;
  };
  // Every name once; an axis column names an axis of the machine.
  std::vector<char> fb_axes;
  for (std::size_t j = 0; j < names.size(); ++j) {
    for (std::size_t i = 0; i < j; ++i)
      if (names[i] == names[j] && !names[j].empty()) {
        error = what + " names column '" + printable_message(names[j], 40) + "' twice";
        return false;
      }
    char axis = 0;
    bool command = false;
    if (!is_axis_column(names[j], axis, command)) continue;
    if (axis != 'x' && axis != 'y' && axis != 'z') {
      error = what + ": column '" + printable_message(names[j], 40) + "' names an unknown axis '" +
              std::string(1, axis) + "' (the axes are x, y and z)";
      return false;
    }
    if (!command) fb_axes.push_back(axis);
  }
  if (column("t") < 0) {
    error = what + " lacks column 't' (want t,x_cmd,y_cmd,x_fb,y_fb)";
    return false;
  }
  out.column_of[0] = column("t");
  out.names[0] = "t";
  if (!header.plane.empty()) out.plane = header.plane;
  // Radial only: angle and radial deviation.
  if (column("angle_deg") >= 0 || column("dr_um") >= 0) {
    out.kind = TraceKind::radial_only;
    for (const char* name : {"angle_deg", "dr_um"})
      if (column(name) < 0) {
        error = what + " lacks column '" + name + "' (a radial-only trace is t,angle_deg,dr_um)";
        return false;
      }
    if (!(header.radius_mm > 0)) {
      error = "a radial-only trace (t,angle_deg,dr_um) needs its radius in a '# radius: R' header line (mm)";
      return false;
    }
    out.column_of[1] = column("angle_deg");
    out.column_of[2] = column("dr_um");
    out.names[1] = "angle_deg";
    out.names[2] = "dr_um";
    plane_axes(out.plane, out.axes);
    return true;
  }
  // The plane: as the header says, else from the two axes the columns measure.
  if (header.plane.empty()) {
    std::sort(fb_axes.begin(), fb_axes.end());
    if (fb_axes.size() > 2) {
      error = what + " has the feedback of x, y and z: say the test's plane in a '# plane: XY' (ZX, YZ) line";
      return false;
    }
    if (fb_axes.size() == 2) out.plane = fb_axes[0] == 'x' ? (fb_axes[1] == 'y' ? "XY" : "ZX") : "YZ";
  }
  plane_axes(out.plane, out.axes);
  const std::string a(1, out.axes[0]), b(1, out.axes[1]);
  const std::string want = "t," + a + "_cmd," + b + "_cmd," + a + "_fb," + b + "_fb";
  for (const std::string& name : {a + "_fb", b + "_fb"})
    if (column(name) < 0) {
      error = what + " lacks column '" + name + "' (want " + want + " for a test in " + out.plane + ")";
      return false;
    }
  out.column_of[3] = column(a + "_fb");
  out.column_of[4] = column(b + "_fb");
  out.names[3] = a + "_fb";
  out.names[4] = b + "_fb";
  const int a_cmd = column(a + "_cmd"), b_cmd = column(b + "_cmd");
  if (a_cmd >= 0 && b_cmd >= 0) {
    out.column_of[1] = a_cmd;
    out.column_of[2] = b_cmd;
    out.names[1] = a + "_cmd";
    out.names[2] = b + "_cmd";
    return true;
  }
  if (a_cmd >= 0 || b_cmd >= 0) {
    error = what + " has column '" + (a_cmd >= 0 ? a : b) + "_cmd' but lacks '" + (a_cmd >= 0 ? b : a) +
            "_cmd' (want " + want + ", or no _cmd columns for a measured-only trace)";
    return false;
  }
  out.kind = TraceKind::measured_only;
  if (!header.has_centre || !(header.radius_mm > 0)) {
    error = "a measured-only trace (t," + a + "_fb," + b +
            "_fb) needs the nominal circle in '# centre: A B' and '# radius: R' header lines (mm)";
    return false;
  }
  return true;
}

bool complete_trace(Trajectory& t, std::string& error) {
  (void)error;
  const TraceHeader& h = t.header;
  const double cx = h.centre_mm[0], cy = h.centre_mm[1], r = h.radius_mm;
  if (t.kind == TraceKind::measured_only) {
    // The command at the measured angle: the radial deviation is taken
    // there, as an instrument sees it.
    for (std::size_t k = 0; k < t.size(); ++k) {
      const double phi = std::atan2(t.y_fb_mm[k] - cy, t.x_fb_mm[k] - cx);
      t.x_cmd_mm[k] = cx + r * std::cos(phi);
      t.y_cmd_mm[k] = cy + r * std::sin(phi);
    }
  } else if (t.kind == TraceKind::radial_only) {
    // Angle and deviation (in the cmd slots) to positions on and off the nominal circle.
    for (std::size_t k = 0; k < t.size(); ++k) {
      const double theta = t.x_cmd_mm[k] * kPi / 180, dr_mm = t.y_cmd_mm[k] * 1e-3;
      const double c = std::cos(theta), s = std::sin(theta);
      t.x_cmd_mm[k] = cx + r * c;
      t.y_cmd_mm[k] = cy + r * s;
      t.x_fb_mm[k] = cx + (r + dr_mm) * c;
      t.y_fb_mm[k] = cy + (r + dr_mm) * s;
    }
  }
  return true;
}

}  // namespace circdiag
