// Traces from elsewhere (DESIGN.md "Planes, arcs and traces"): the `# key:
// value` header lines, the columns found by name (`t,<a>_cmd,<b>_cmd,
// <a>_fb,<b>_fb` with a, b the plane's axes), a measured-only trace
// (`t,<a>_fb,<b>_fb`, the nominal circle in the header) and a radial-only
// trace (`t,angle_deg,dr_um`, the radius in the header). No HAL, no GUI.
#pragma once
#include <array>
#include <string>
#include <string_view>
#include <vector>

namespace circdiag {

// What a trace's `# key: value` lines say; all optional, unknown keys ignored.
struct TraceHeader {
  std::string plane;                 // "XY", "ZX", "YZ"; "" when not given
  bool has_centre = false;           // `centre` (or `center`): two numbers, mm, in the plane's order
  double centre_mm[2] = {0, 0};
  double radius_mm = 0;              // `radius`, mm; 0 when not given
  double feed_mm_min = 0;            // `feed`, mm/min; 0 when not given
  std::string source;                // `source`: joint, scale, instrument; "" when not given
  std::string machine, time;         // `machine` (a name), `time` (ISO 8601, UTC), as written
  bool diameter_mode = false;        // `diameter_mode`: true, false
};

// Reads one comment line (starting with '#') into `header`. A line that is
// no `# key: value` (a plain comment) or names an unknown key is ignored;
// false with one line in `error` on a bad value of a known key. The one
// reader of header lines: new keys go here.
bool parse_header_line(std::string_view line, TraceHeader& header, std::string& error);

enum class TraceKind { commanded, measured_only, radial_only };

// Where the five values of a row are, found from the column names.
struct TraceColumns {
  TraceKind kind = TraceKind::commanded;
  std::string plane = "XY";
  std::array<char, 2> axes{{'x', 'y'}};
  // Indices into a row of: t, a_cmd, b_cmd, a_fb, b_fb (commanded);
  // t, -, -, a_fb, b_fb (measured only); t, angle_deg, dr_um, -, -
  // (radial only). -1 where absent.
  std::array<int, 5> column_of{{-1, -1, -1, -1, -1}};
  std::array<std::string, 5> names;  // the columns' names, for messages
};

// Finds the columns in a header row (`kind` names the header in messages:
// "CSV header", ...). False with one line on a column named twice, an axis
// column of an unknown axis, a plane the columns do not have, a missing
// column, or a measured-only or radial-only trace whose header lacks the
// nominal circle.
bool find_trace_columns(const std::vector<std::string>& names, const TraceHeader& header, const char* kind,
                        TraceColumns& out, std::string& error);

// The plane's axes: "XY" -> x, y; "ZX" -> z, x; "YZ" -> y, z. False for another name.
bool plane_axes(const std::string& plane, std::array<char, 2>& axes);

}  // namespace circdiag
