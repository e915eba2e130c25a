"""Reading circdiag's results folder, defensively (no Qt here).

The folder is written by circle_diag (component/circle_diag.cc):

    circdiag-<stamp>-<seq>.json / .csv / .png   one analysed test
    circdiag-<stamp>-<seq>.fault.json           a test that gave no result (partial, overrun, ...)
    latest.json, latest.csv, latest.png         symlinks to the newest good analysis
    status.json                                 the analyser's current state (ok, fault, message, result)

`read_latest()` never raises: whatever is on disk becomes a `LatestResult`
whose `freshness` says how far the panel may trust it:

    "new"        a complete result, the newest test, younger than max_age_s
    "stale"      complete, but older than max_age_s: shown, never OK
    "superseded" complete, but a newer test failed (partial, overrun, ...): shown
                 as the previous result, never OK
    "missing"    no result in the folder (or no folder)
    "corrupt"    latest.json unreadable or not a circdiag result: nothing shown
"""
import datetime
import glob
import json
import math
import os
import re

REQUIRED_KEYS = ("test", "iso230_4", "model", "verdict")
MAX_JSON_BYTES = 5 * 1024 * 1024
# status.json says what kind its fault is (algo/faults.h, the one fault
# vocabulary): "test" means the last test gave no result.
FAULT_KIND_NO_RESULT = "test"


# a test's plane and its (first, second) axes (DESIGN.md "Planes, arcs and traces")
PLANE_AXES = {"XY": ("x", "y"), "ZX": ("z", "x"), "YZ": ("y", "z")}


def result_axes(result):
    """The (first, second) axis letters of a result's plane (test.axes, else test.plane; XY before the
    planes)."""
    t = result.get("test") if isinstance(result, dict) and isinstance(result.get("test"), dict) else {}
    axes = t.get("axes")
    if isinstance(axes, list) and len(axes) == 2 and all(a in ("x", "y", "z") for a in axes) and axes[0] != axes[1]:
        return tuple(axes)
    return PLANE_AXES.get(t.get("plane") if isinstance(t.get("plane"), str) else "XY", PLANE_AXES["XY"])


def result_arc(test):
    """(start_deg, arc_deg) of a partial test, None for a full circle."""
    if not isinstance(test, dict) or test.get("partial") is not True:
        return None
    a, s = number(test.get("arc_deg")), number(test.get("start_deg"))
    return (s, a) if a is not None and s is not None and 0 < a < 360 else None


def parse_iso_time(text):
    """'2026-12-12T18:02:55+0000' -> aware datetime, or None."""
    if not isinstance(text, str):
        return None
    t = text.strip()
    m = re.match(r"^(.*[T ]\d\d:\d\d:\d\d(?:\.\d+)?)([+-]\d\d):?(\d\d)$", t)
    if m:
        t = "%s%s:%s" % m.groups()
    if t.endswith("Z"):
        t = t[:-1] + "+00:00"
    try:
        d = datetime.datetime.fromisoformat(t)
    except ValueError:
        return None
    if d.tzinfo is None:
        d = d.astimezone()
    return d


def number(value, default=None):
    """A finite float from JSON, or default."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return default
    v = float(value)
    return v if math.isfinite(v) else default


def read_json_file(path):
    """(dict, None) or (None, 'one line saying what is wrong')."""
    try:
        size = os.path.getsize(path)
        if size > MAX_JSON_BYTES:
            return None, "%s is too large (%d bytes)" % (os.path.basename(path), size)
        with open(path, "r", encoding="utf-8", errors="strict") as f:
            text = f.read()
    except FileNotFoundError:
        return None, "%s does not exist" % os.path.basename(path)
    except (OSError, UnicodeDecodeError) as ex:
        return None, "cannot read %s: %s" % (os.path.basename(path), ex)
    if not text.strip():
        return None, "%s is empty" % os.path.basename(path)
    try:
        data = json.loads(text)
    except ValueError as ex:
        return None, "%s is not valid JSON (%s)" % (os.path.basename(path), ex)
    if not isinstance(data, dict):
        return None, "%s does not hold a JSON object" % os.path.basename(path)
    return data, None


def check_result(data):
    """None when `data` looks like a circdiag result, else what is wrong."""
    missing = [k for k in REQUIRED_KEYS if not isinstance(data.get(k), dict)]
    if missing:
        return "not a circdiag result (missing %s)" % ", ".join(missing)
    if not isinstance(data["model"].get("effects"), list):
        return "not a circdiag result (model.effects is not a list)"
    if not isinstance(data["verdict"].get("ok"), bool):
        return "not a circdiag result (verdict.ok is not true/false)"
    if number(data["iso230_4"].get("G_bidirectional_um")) is None:
        return "not a circdiag result (iso230_4.G_bidirectional_um is not a number)"
    return None


class LatestResult:
    """What the results folder says about the latest test (see module doc)."""

    def __init__(self):
        self.folder = ""
        self.freshness = "missing"
        self.result = None          # the parsed JSON (None when missing/corrupt)
        self.json_path = None       # the real file behind latest.json
        self.csv_path = None        # the capture CSV of that result (None if absent)
        self.png_path = None        # circdiag's own plot of that result
        self.captured_at = None     # aware datetime
        self.age_s = None
        self.test_seq = None
        self.status = None          # status.json (dict) or None
        self.status_problem = None  # why status.json could not be read
        self.message = ""           # one line for the operator
        self.identity = None        # changes whenever anything shown would change

    @property
    def usable(self):
        return self.result is not None

    @property
    def ok_from_files(self):
        """OK only for a new, complete result whose verdict is ok."""
        return bool(self.result is not None and self.freshness == "new" and self.result["verdict"]["ok"])

    def verdict_reasons(self):
        if self.result is None:
            return []
        r = self.result["verdict"].get("reasons")
        return [str(x) for x in r] if isinstance(r, list) else []


def _file_stamp(path):
    try:
        st = os.stat(path)
        return (st.st_mtime_ns, st.st_size)
    except OSError:
        return None


def read_latest(folder, max_age_s=86400.0, now=None):
    """The latest result of `folder` as a LatestResult; never raises.

    `identity` changes only when what the panel shows would change (another
    result file, its content, its freshness, the analyser's fault or
    message), not when status.json is merely rewritten or time passes."""
    out = _read_latest(folder, max_age_s, now)
    st = out.status or {}
    out.identity = (out.json_path, _file_stamp(out.json_path) if out.json_path else None, out.freshness,
                    st.get("fault"), st.get("message"), st.get("result"), out.message if out.freshness in
                    ("missing", "corrupt", "superseded") else None)
    return out


def _read_latest(folder, max_age_s, now):
    out = LatestResult()
    out.folder = folder or ""
    now = now or datetime.datetime.now().astimezone()
    status_path = os.path.join(out.folder, "status.json")
    latest_path = os.path.join(out.folder, "latest.json")
    if not folder or not os.path.isdir(folder):
        out.message = "no results folder %s" % (folder or "(none configured)")
        return out
    if os.path.exists(status_path):
        out.status, out.status_problem = read_json_file(status_path)
    if not os.path.lexists(latest_path):
        out.freshness = "missing"
        out.message = "no result yet in %s" % folder
        if out.status and out.status.get("message"):
            out.message += " (analyser: %s)" % out.status.get("message")
        return out
    out.json_path = os.path.realpath(latest_path)
    data, problem = read_json_file(latest_path)
    if problem is None:
        problem = check_result(data)
    if problem is not None:
        out.freshness = "corrupt"
        out.message = "latest result is corrupt: %s" % problem
        return out
    out.result = data
    meta = data.get("circdiag") if isinstance(data.get("circdiag"), dict) else {}
    out.test_seq = meta.get("test_seq") if isinstance(meta.get("test_seq"), int) else None
    out.captured_at = parse_iso_time(meta.get("captured_at"))
    if out.captured_at is None:
        try:
            out.captured_at = datetime.datetime.fromtimestamp(os.path.getmtime(out.json_path)).astimezone()
        except OSError:
            out.captured_at = None
    out.age_s = (now - out.captured_at).total_seconds() if out.captured_at else None
    base = os.path.dirname(out.json_path)
    stem = os.path.splitext(os.path.basename(out.json_path))[0]
    csv_name = meta.get("capture_csv") if isinstance(meta.get("capture_csv"), str) else stem + ".csv"
    for name in (csv_name, stem + ".csv"):
        p = os.path.join(base, os.path.basename(name))
        if os.path.isfile(p):
            out.csv_path = p
            break
    png_name = meta.get("plot") if isinstance(meta.get("plot"), str) else stem + ".png"
    p = os.path.join(base, os.path.basename(png_name))
    out.png_path = p if os.path.isfile(p) else None

    out.freshness = "new"
    out.message = "result of %s" % (out.captured_at.strftime("%Y-%m-%d %H:%M:%S") if out.captured_at else "?")
    st = out.status or {}
    st_fault = st.get("fault") if isinstance(st.get("fault"), str) else None
    st_result = st.get("result") if isinstance(st.get("result"), str) else None
    st_no_result = st.get("fault_kind") == FAULT_KIND_NO_RESULT
    newer_fault = _newer_fault_file(folder, out.json_path)
    if st_no_result or newer_fault is not None:
        out.freshness = "superseded"
        why = st.get("message") if st_no_result else None
        if not why and newer_fault is not None:
            fd, _ = read_json_file(newer_fault)
            why = (fd or {}).get("message") or (fd or {}).get("fault") or os.path.basename(newer_fault)
        out.message = "the last test gave no result (%s): showing the previous result of %s" % (
            why or st_fault, out.captured_at.strftime("%Y-%m-%d %H:%M:%S") if out.captured_at else "?")
    elif st_result and os.path.basename(out.json_path) != st_result and st_fault != "testing":
        # status.json names another result than latest.json: one of them is old
        other = os.path.join(folder, st_result)
        if os.path.isfile(other) and os.path.getmtime(other) > os.path.getmtime(out.json_path):
            out.freshness = "superseded"
            out.message = "latest.json is older than the analyser's last result %s" % st_result
    if out.freshness == "new" and (st_fault == "stale" or (out.age_s is not None and out.age_s > max_age_s)):
        out.freshness = "stale"
        out.message = "STALE: the result is %s old (limit %s): run the circle test again" % (
            format_age(out.age_s), format_age(max_age_s))
    return out


def _newer_fault_file(folder, json_path):
    """A *.fault.json written after the result `json_path`, or None."""
    try:
        t_result = os.path.getmtime(json_path)
    except OSError:
        return None
    newest = None
    for p in glob.glob(os.path.join(folder, "*.fault.json")):
        try:
            t = os.path.getmtime(p)
        except OSError:
            continue
        if t > t_result and (newest is None or t > newest[0]):
            newest = (t, p)
    return newest[1] if newest else None


def format_age(seconds):
    if seconds is None:
        return "?"
    s = abs(seconds)
    if s < 120:
        return "%.0f s" % s
    if s < 7200:
        return "%.0f min" % (s / 60)
    if s < 172800:
        return "%.1f h" % (s / 3600)
    return "%.1f days" % (s / 86400)


# ------------------------------------------------------------------ history

class HistoryEntry:
    def __init__(self, path):
        self.path = path
        self.captured_at = None
        self.test_seq = None
        self.ok = None               # verdict.ok, None for a fault entry
        self.circularity_um = None   # G bidirectional
        self.residual_rms_um = None
        self.effect_values = {}      # "backlash_x.um" -> value
        self.effect_contribution_um = {}  # "backlash_x" -> contribution
        self.fault = None            # fault name of a test that gave no result
        self.problem = None          # why the file could not be read


def read_history(folder, limit=500):
    """All tests in `folder`, oldest first (results and faults); never raises."""
    entries = []
    if not folder or not os.path.isdir(folder):
        return entries
    paths = [p for p in glob.glob(os.path.join(folder, "circdiag-*.json"))]
    paths.sort(key=lambda p: (_mtime(p), p))
    for p in paths[-limit:]:
        e = HistoryEntry(p)
        data, problem = read_json_file(p)
        is_fault = p.endswith(".fault.json")
        if problem is None and not is_fault:
            problem = check_result(data)
        if problem is not None:
            e.problem = problem
        elif is_fault:
            e.fault = str(data.get("fault") or "fault")
            e.test_seq = data.get("test_seq") if isinstance(data.get("test_seq"), int) else None
        else:
            meta = data.get("circdiag") if isinstance(data.get("circdiag"), dict) else {}
            e.test_seq = meta.get("test_seq") if isinstance(meta.get("test_seq"), int) else None
            e.captured_at = parse_iso_time(meta.get("captured_at"))
            e.ok = data["verdict"]["ok"]
            e.circularity_um = number(data["iso230_4"].get("G_bidirectional_um"))
            e.residual_rms_um = number(data["model"].get("residual_rms_um"))
            for eff in data["model"]["effects"]:
                if not isinstance(eff, dict) or not isinstance(eff.get("name"), str):
                    continue
                c = number(eff.get("contribution_um"))
                if c is not None:
                    e.effect_contribution_um[eff["name"]] = c
                params = eff.get("params") if isinstance(eff.get("params"), dict) else {}
                for k, v in params.items():
                    if number(v) is not None:
                        e.effect_values["%s.%s" % (eff["name"], k)] = number(v)
        if e.captured_at is None:
            e.captured_at = datetime.datetime.fromtimestamp(_mtime(p)).astimezone()
        entries.append(e)
    return entries


def _mtime(p):
    try:
        return os.path.getmtime(p)
    except OSError:
        return 0.0


def main_effects(entries, count=3, exclude=()):
    """The effects with the largest mean contribution over the history, but those in `exclude`."""
    total, n = {}, {}
    for e in entries:
        for name, c in e.effect_contribution_um.items():
            if name in exclude:
                continue
            total[name] = total.get(name, 0.0) + abs(c)
            n[name] = n.get(name, 0) + 1
    ranked = sorted(total, key=lambda k: -total[k] / max(1, len(entries)))
    return ranked[:count]


FAULT_NO_RESULT = 1  # circle-diag.fault-code: no test since the analyser started (docs/hal-reference.md)


def freshness_with_pins(freshness, pins):
    """The one staleness decision when the analyser's pins are live: a result the files call "new"
    is only "stored" (from before this analyser started) while circle-diag.fault-code says
    no-result; the header then never says NEW RESULT beside the pins' NOT OK — no-result."""
    if freshness == "new" and pins and "ok" in pins and not pins["ok"] \
            and pins.get("fault-code") == FAULT_NO_RESULT:
        return "stored"
    return freshness
