"""Per-angle traces for the polar plot (numpy, no Qt).

Preferred source: the result JSON's "trace" object (see INTEGRATION-NOTES.md),
which holds the measured, model and residual radial deviation per 1° bin for
both directions. Fallback: the measured traces computed here from the capture
CSV with the definition of algo/circle_test.h (commanded angle about the
nominal centre; radial deviation |p_fb - centre| - R of samples on the
commanded circle; direction from the commanded motion). Never raises:
returns (traces or None, problem or None).
"""
import math
import os

import numpy as np

KEYS = ("ccw_measured_um", "ccw_model_um", "ccw_residual_um", "cw_measured_um", "cw_model_um", "cw_residual_um")
MAX_CSV_BYTES = 400 * 1024 * 1024


class Traces:
    """deg: bin centres (CCW from +X); each key of KEYS -> array (nan = empty bin) or None."""

    def __init__(self, deg):
        self.deg = np.asarray(deg, dtype=float)
        self.series = {k: None for k in KEYS}
        self.source = ""

    def has(self, key):
        a = self.series.get(key)
        return a is not None and np.isfinite(a).any()


def traces_from_json(result):
    t = result.get("trace") if isinstance(result, dict) else None
    if not isinstance(t, dict) or not isinstance(t.get("deg"), list):
        return None, "the result has no trace"
    try:
        deg = np.array([np.nan if v is None else float(v) for v in t["deg"]], dtype=float)
        tr = Traces(deg)
        for k in KEYS:
            v = t.get(k)
            if isinstance(v, list) and len(v) == len(deg):
                tr.series[k] = np.array([np.nan if x is None else float(x) for x in v], dtype=float)
        tr.source = "result trace"
        return tr, None
    except (TypeError, ValueError) as ex:
        return None, "the result's trace is not numbers (%s)" % ex


def _read_capture(csv_path, axes=("x", "y")):
    size = os.path.getsize(csv_path)
    if size > MAX_CSV_BYTES:
        raise ValueError("capture CSV too large (%d bytes)" % size)
    with open(csv_path, "r", encoding="utf-8", errors="replace") as f:
        header = None
        for line in f:
            s = line.strip()
            if not s or s.startswith("#"):
                continue
            header = s
            break
    if header is None:
        raise ValueError("the capture CSV is empty")
    names = [h.strip() for h in header.split(",")]
    skip = 1
    a, b = axes
    want = ("%s_cmd" % a, "%s_cmd" % b, "%s_fb" % a, "%s_fb" % b)   # columns by name, in the plane's order
    if not all(n in names for n in want):
        try:
            [float(x) for x in names]
            names, skip = ["t"] + list(want), 0
        except ValueError:
            raise ValueError("the capture CSV has no t,%s header" % ",".join(want))
    data = np.genfromtxt(csv_path, delimiter=",", comments="#", skip_header=skip, invalid_raise=False)
    if data.ndim != 2 or data.shape[0] < 100:
        raise ValueError("the capture CSV has too few rows")
    col = {n: i for i, n in enumerate(names)}
    need = max(col[n] for n in want)
    if data.shape[1] <= need:
        raise ValueError("the capture CSV has too few columns")
    return tuple(data[:, col[n]] for n in want)


def traces_from_csv(csv_path, center_mm, radius_mm, bin_deg=1.0, axes=("x", "y")):
    """Measured CCW/CW mean radial deviation per bin from the capture CSV, in the plane of `axes`
    (the angle from the first axis towards the second; the centre in that order)."""
    try:
        cx, cy = float(center_mm[0]), float(center_mm[1])
        r_nom = float(radius_mm)
        if not (r_nom > 0 and math.isfinite(cx) and math.isfinite(cy)):
            return None, "no nominal centre/radius in the result"
        xc, yc, xf, yf = _read_capture(csv_path, axes)
    except (OSError, ValueError, TypeError, IndexError, KeyError) as ex:
        return None, "cannot read the capture: %s" % ex
    ok = np.isfinite(xc) & np.isfinite(yc) & np.isfinite(xf) & np.isfinite(yf)
    xc, yc, xf, yf = xc[ok], yc[ok], xf[ok], yf[ok]
    r_cmd = np.hypot(xc - cx, yc - cy)
    on_circle = np.abs(r_cmd - r_nom) < max(0.002, 1e-4 * r_nom)
    theta = np.arctan2(yc - cy, xc - cx)
    dtheta = np.zeros_like(theta)
    dtheta[1:] = np.angle(np.exp(1j * np.diff(theta)))
    dtheta[0] = dtheta[1] if len(dtheta) > 1 else 0.0
    moving = np.abs(dtheta) > 1e-7
    # constant feed only (as algo/circle_test.cc): leave out the blends into the lead arcs
    step = np.zeros_like(theta)
    step[1:] = np.hypot(np.diff(xc), np.diff(yc))
    step[0] = step[1] if len(step) > 1 else 0.0
    sel_speed = on_circle & moving
    if sel_speed.any():
        typical = np.median(step[sel_speed])
        moving &= np.abs(step - typical) <= 0.01 * typical + 1e-9
    dev_um = (np.hypot(xf - cx, yf - cy) - r_nom) * 1000.0
    deg = np.degrees(theta) % 360.0
    nbins = int(round(360.0 / bin_deg))
    centres = (np.arange(nbins) + 0.5) * bin_deg
    tr = Traces(centres)
    for name, sel in (("ccw", on_circle & moving & (dtheta > 0)), ("cw", on_circle & moving & (dtheta < 0))):
        if sel.sum() < nbins:
            continue
        b = np.minimum((deg[sel] / bin_deg).astype(int), nbins - 1)
        s = np.bincount(b, weights=dev_um[sel], minlength=nbins)
        n = np.bincount(b, minlength=nbins)
        with np.errstate(invalid="ignore", divide="ignore"):
            tr.series[name + "_measured_um"] = np.where(n > 0, s / np.maximum(n, 1), np.nan)
    if not (tr.has("ccw_measured_um") or tr.has("cw_measured_um")):
        return None, "no samples on the commanded circle in the capture"
    tr.source = "capture CSV (measured only)"
    return tr, None


def traces_for(result, csv_path):
    """The best traces available for a result: JSON trace, else the capture CSV."""
    tr, problem = traces_from_json(result)
    if tr is not None:
        return tr, None
    if not csv_path:
        return None, "no capture CSV for this result"
    test = result.get("test") if isinstance(result, dict) else None
    test = test if isinstance(test, dict) else {}
    axes = test.get("axes") if isinstance(test.get("axes"), list) and len(test.get("axes")) == 2 else ["x", "y"]
    return traces_from_csv(csv_path, test.get("center_mm") or [0.0, 0.0], test.get("radius_mm") or 0.0,
                           axes=tuple(str(a) for a in axes))
