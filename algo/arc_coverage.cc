#include "arc_coverage.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "effect.h"
#include "recognition/features.h"

namespace circdiag {

namespace {

// True when one of the axis's reversal angles (first axis 0° and 180°,
// second axis 90° and 270°: where its commanded velocity changes sign) lies
// inside [lo + margin, hi - margin].
bool reverses_inside(int axis, double lo_deg, double hi_deg) {
  for (double phi = axis == 0 ? 0.0 : 90.0; phi < 360.0; phi += 180.0) {
    const double first = phi + 360.0 * std::ceil((lo_deg + kReversalMarginDeg - phi) / 360.0);
    if (first <= hi_deg - kReversalMarginDeg) return true;
  }
  return false;
}

}  // namespace

std::vector<NotIdentifiable> not_identifiable(const CircleTest& test) {
  std::vector<NotIdentifiable> out;
  // A trace without the command (positions measured by an instrument, or
  // only the radial deviation) cannot show what is timed against it: the
  // catalogue's needs_command().
  if (test.kind != TraceKind::commanded)
    for (const auto& e : effect_library())
      if (!e->needs_command().empty() && effect_in_plane(*e, {{test.axes[0], test.axes[1]}}))
        out.push_back({e->name(),
                       std::string(test.kind == TraceKind::measured_only ? "the trace has the measured positions only: "
                                                                         : "the trace has the radial deviation only: ") +
                           e->needs_command(),
                       0});
  if (!test.arc.partial) return out;
  const double lo = test.arc.start_deg, hi = lo + test.arc.arc_deg;
  char reason[240];
  for (int axis = 0; axis < 2; ++axis) {
    const char a = test.axes[axis], other = test.axes[1 - axis];
    if (!reverses_inside(axis, lo, hi)) {
      std::snprintf(reason, sizeof reason,
                    "the %c axis does not reverse inside the arc (%.0f to %.0f deg; its reversals at %s "
                    "deg are outside it or within %.0f deg of its ends)",
                    a, lo, hi, axis == 0 ? "0 and 180" : "90 and 270", kReversalMarginDeg);
      for (const std::string& name : {std::string("backlash_") + a, std::string("reversal_spike_") + a,
                                       std::string("lateral_play_") + other})
        if (find_effect(name)) out.push_back({name, reason, 0});
    }
    // The axis's travel in the arc: the range of its projection.
    double pmin = 1e300, pmax = -1e300;
    const std::vector<double>& projection = axis == 0 ? test.cos_theta : test.sin_theta;
    for (double p : projection) {
      pmin = std::min(pmin, p);
      pmax = std::max(pmax, p);
    }
    const double travel_mm = test.radius_mm * (pmax - pmin);
    const std::string cyclic = std::string("cyclic_") + a, straightness = std::string("straightness_") + a;
    const bool whole_travel = travel_mm >= 0.999 * 2 * test.radius_mm;
    if (find_effect(cyclic) && !whole_travel) {
      std::snprintf(reason, sizeof reason,
                    "a pitch longer than the %c axis's travel in the arc (%.1f mm) is no period on it", a,
                    travel_mm);
      out.push_back({cyclic, reason, travel_mm});
    }
    // The bow is a parabola over the axis's whole travel (-R to +R about
    // the centre): over part of it, it cannot be told from the centre, the
    // radius and the squareness.
    if (find_effect(straightness) && !whole_travel) {
      std::snprintf(reason, sizeof reason,
                    "the bow of the %c axis needs its whole travel (%.1f mm) and the arc covers %.1f mm of it", a,
                    2 * test.radius_mm, travel_mm);
      out.push_back({straightness, reason, 0});
    }
  }
  // In the library's order.
  std::vector<NotIdentifiable> ordered;
  for (const std::string& name : effect_names())
    for (const NotIdentifiable& n : out)
      if (n.effect == name) ordered.push_back(n);
  return ordered;
}

bool hidden_effect(const std::vector<NotIdentifiable>& hidden, const std::string& effect) {
  return std::any_of(hidden.begin(), hidden.end(),
                     [&](const NotIdentifiable& n) { return n.effect == effect && !(n.pitch_limit_mm > 0); });
}

bool pitch_hidden(const std::vector<NotIdentifiable>& hidden, const std::string& effect, double pitch_mm) {
  return std::any_of(hidden.begin(), hidden.end(), [&](const NotIdentifiable& n) {
    return n.effect == effect && n.pitch_limit_mm > 0 && pitch_mm > n.pitch_limit_mm;
  });
}

bool covers_every_sector(const TestArc& arc) {
  return arc.arc_deg >= 360.0 - 360.0 / recognition::kSectorCount;
}

int sectors_covered(const TestArc& arc) {
  if (arc.arc_deg >= 360.0) return recognition::kSectorCount;
  const double width_deg = 360.0 / recognition::kSectorCount;
  int whole = 0;
  for (int k = 0; k < recognition::kSectorCount; ++k) {
    const double from_start_deg =
        std::fmod(std::fmod(k * width_deg - arc.start_deg, 360.0) + 360.0, 360.0);
    whole += from_start_deg + width_deg <= arc.arc_deg + 1e-9;
  }
  return whole;
}

}  // namespace circdiag
