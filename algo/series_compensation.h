// Compensation from a series (circdiag series --json, docs/series.md
// "Compensation from a series"): the series read as one of its tests with
// the joint values, and the squareness of every plane as mechanical advice.
#pragma once
#include <string>

#include "compensation.h"
#include "json_read.h"

namespace circdiag {

// True when `result` is a series' JSON (it has "series" and "tests").
bool is_series_json(const JsonValue& result);

// Replaces `series` by its first test of `want_plane`'s own result (else its
// first test's), each effect of it that the joint model shares replaced by the
// joint value and its u (backlash_x, squareness_xy for its squareness, ...).
// False with one line: no tests or model, an inconsistency (a shared value
// the tests disagree on is no value to compensate with).
bool series_as_result(JsonValue& series, std::string& error, const std::string& want_plane = "XY");

// The axes the planned test does not move (Z of an XY test): each planned
// from the series' first test of a plane that moves it (ZX, else YZ), with
// the joint values, as a single test of that plane is ([CIRCDIAG] Z_JOINT,
// BACKLASH, COMP_FILE); that axis's joints and its effects' proposals
// (backlash_z, cyclic_z, ...) join `plan`. False with one line when that
// test cannot be planned (its message, with the plane).
bool add_series_axes(const JsonValue& series, const std::string& result_path, const IniText& ini,
                     const std::string& ini_path, CompensationPlan& plan, std::string& error);

// Adds to `plan` (planned from the test series_as_result picked) one
// proposal per other plane's joint squareness (squareness_zx, ...): not
// compensated, mechanical advice with the shim across the plane's
// [CIRCDIAG] SHIM_SPAN_<plane> (remedy::squareness_advice). False with one
// line on a value that is not a finite number within comp_limits.
bool add_series_squareness(const JsonValue& series, CompensationPlan& plan, std::string& error);

}  // namespace circdiag
