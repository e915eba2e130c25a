// The bounds circdiag compensate holds every value it reads and writes to
// (docs/compensation.md "Limits", docs/reliability.md "Write policy").
// All lengths in mm (the INI's LINEAR_UNITS are converted at the boundary).
#pragma once
#include <cstddef>

namespace circdiag::comp_limits {

// ---- written
// BACKLASH, or the forward-minus-reverse difference of a table row: a ball
// screw's lost motion is a few µm to a few tens of µm, a worn Acme screw a
// few tenths of a mm. Above 0.5 mm the correction steps the motor by more
// than half a millimetre at every reversal (a jolt at the acceleration
// limit) and hides a mechanical fault that needs repair, not a number.
constexpr double kMaxBacklashMm = 0.5;
// Any trim of a COMP_FILE row (forward or reverse): scale and screw errors
// of a machine tool are tens of µm per metre; 1 mm is 500 µm/m over a 2 m
// gantry travel.
constexpr double kMaxTrimMm = 1.0;
// What the new table adds to the old one at a row may exceed what the test
// measured there (half the backlash + the scale error at that position +
// the cyclic amplitude) by this margin only: 1 µm + 10 %.
constexpr double kAddedMarginMm = 0.001;
constexpr double kAddedMarginFraction = 0.10;
// LinuxCNC 2.9 EMCMOT_COMP_SIZE: rows per joint table. circdiag writes at
// most kWrittenCompRows.
constexpr std::size_t kMaxCompRows = 256;
constexpr std::size_t kWrittenCompRows = 250;
// A PID gain is changed by at most this factor either way, never to 0.
constexpr double kMinGainRatio = 0.5;
constexpr double kMaxGainRatio = 2.0;

// ---- read (result JSON, DESIGN.md units)
constexpr double kMaxBacklashUm = 500;  // backlash_x/_y um
constexpr double kMaxScalePpm = 1000;   // scale_mismatch ppm
constexpr double kMaxCyclicUm = 100;    // cyclic_x/_y um
constexpr double kMinPitchMm = 0.5, kMaxPitchMm = 200;
constexpr double kMaxServoMs = 1000;  // servo_mismatch ms
constexpr double kMaxAnyParam = 1e6;  // any other effect parameter (finite, |v| below)
constexpr double kMaxRadiusMm = 10000, kMaxFeedMmMin = 1e6, kMaxLagMs = 10000;
constexpr double kMaxUm = 1e6;  // G, noise floor, explains_um

// ---- read (INI)
constexpr double kMaxTravelMm = 100000;           // |MIN_LIMIT|, |MAX_LIMIT| (100 m)
constexpr double kMaxGain = 1e7;                  // P
constexpr double kMaxFF1 = 10;                    // FF1 (the lag model needs 0 <= FF1 < 1)
constexpr int kMaxJoints = 16;                    // EMCMOT_MAX_JOINTS
// [CIRCDIAG] SHIM_SPAN_XY/_ZX/_YZ: the distance between the two supports of
// the guide (or the column's feet) a squareness is shimmed across.
constexpr double kMinShimSpanMm = 10, kMaxShimSpanMm = 20000;
// ---- written as advice
// A shim thicker than this is no shim: the machine needs realigning.
constexpr double kMaxShimUm = 1000;
constexpr std::size_t kMaxFileBytes = 16u << 20;  // INI, COMP_FILE, result JSON

}  // namespace circdiag::comp_limits
