"""Starting the shipped circle test through the `linuxcnc` module, safely.

The panel asks the runner, in this order (each step refuses with a message):

1. `check_parameters(cx, cy, r, f)`: radius and feed positive.
2. `machine_state()`: LinuxCNC runs, out of E-stop, on, homed, idle (no
   program, no MDI, empty queue, not paused), the feed override at 100 %
   (the analyser measures the feed and refuses a test at another feed with
   fault 20 only afterwards), no adaptive feed, the spindle stopped. The
   rapid and spindle overrides are irrelevant: the rapids are not measured
   (a lower rapid override only moves more slowly to the start), the
   spindle must be off anyway.
3. `plan(cx, cy, r, f)`: the path the program will really run, computed by
   LinuxCNC's own interpreter (`rs274`, standalone) from the very program
   the panel runs and the shipped `o<circle_test>` (lead arcs, overtravel,
   rapids included, whatever that O-sub does), moved into machine
   coordinates with the active work offset (G5x, G92, XY rotation, tool
   offset) and checked against the soft limits ([AXIS_X]/[AXIS_Y]
   MIN_LIMIT/MAX_LIMIT). An abort inside the O-sub is a refusal too.
4. the panel asks the operator (it names the loaded program, R, F, the
   centre, the coordinate system, and any difference from the INI's test).
5. `run(plan)`: opens the program and runs it in AUTO mode; after it ends,
   `poll_reload()` opens the operator's program again (not run).
"""
import math
import os
import re
import shutil
import subprocess
import tempfile
import time

from .results import PLANE_AXES

PROGRAM_NAME = "circdiag_panel_test.ngc"
# the analyser's tolerances for fault 20 test-mismatch (component/circle_diag.cc)
RADIUS_TOL_REL, RADIUS_TOL_MIN_MM, FEED_TOL_REL = 0.005, 0.01, 0.02
G5X_NAMES = {1: "G54", 2: "G55", 3: "G56", 4: "G57", 5: "G58", 6: "G59", 7: "G59.1", 8: "G59.2", 9: "G59.3"}
DEFAULT_TEST = {"radius_mm": 50.0, "feed_mm_min": 2000.0, "cx_mm": 0.0, "cy_mm": 0.0}
INI_TEST_KEYS = {"radius_mm": "TEST_RADIUS_MM", "feed_mm_min": "TEST_FEED_MM_MIN",
                 "cx_mm": "TEST_CENTRE_X_MM", "cy_mm": "TEST_CENTRE_Y_MM"}


def _import_linuxcnc():
    try:
        import linuxcnc  # noqa: F401  (Debian's python3-linuxcnc; only in a LinuxCNC session)
        return linuxcnc, None
    except Exception as ex:  # ImportError, or a broken installation
        return None, "the linuxcnc Python module is not available (%s)" % ex


def _num(v):
    try:
        x = float(v)
    except (TypeError, ValueError):
        return None
    return x if math.isfinite(x) else None


def ini_test(config):
    """The configured test: {radius_mm, feed_mm_min, cx_mm, cy_mm} and {key: True if the INI set it}.

    TEST_RADIUS_MM / TEST_FEED_MM_MIN = 0 (or missing) mean "not checked" for the analyser; the
    panel then starts from the shipped program's R 50 / F 2000 about X0 Y0."""
    out, given = dict(DEFAULT_TEST), {}
    for k, key in INI_TEST_KEYS.items():
        v = _num(config.value("CIRCDIAG", key))
        usable = v is not None and (v > 0 if k in ("radius_mm", "feed_mm_min") else True)
        given[k] = usable
        if usable:
            out[k] = v
    return out, given


def test_mismatch(config, r, f):
    """Why the analyser would refuse this R/F with fault 20 (a list of sentences; [] when it matches)."""
    test, given = ini_test(config)
    out = []
    if given["radius_mm"]:
        want = test["radius_mm"]
        if abs(r - want) > max(RADIUS_TOL_REL * want, RADIUS_TOL_MIN_MM):
            out.append("the radius %g mm differs from [CIRCDIAG]TEST_RADIUS_MM = %g" % (r, want))
    if given["feed_mm_min"]:
        want = test["feed_mm_min"]
        if abs(f - want) > FEED_TOL_REL * want:
            out.append("the feed %g mm/min differs from [CIRCDIAG]TEST_FEED_MM_MIN = %g" % (f, want))
    return out


# the test's plane (DESIGN.md "Planes, arcs and traces"): its G-code and its (first, second) axes
PLANES = {name: (g, PLANE_AXES[name]) for name, g in (("XY", 17), ("ZX", 18), ("YZ", 19))}
XYZ = "xyz"


def plane_axes(plane):
    """('x', 'y') for XY, ('z', 'x') for ZX, ('y', 'z') for YZ."""
    return PLANES.get(plane, PLANES["XY"])[1]


def caller_program(cx, cy, r, f, plane="XY", arc=None):
    """The program the panel runs (and previews): units, absolute, the plane, then the shipped O-sub with
    the centre on the plane's (first, second) axes, the plane, and the arc (start, length; None or a length
    of 0 or 360: the full circle with lead arcs)."""
    g, (a, b) = PLANES[plane]
    start, length = arc if arc else (0.0, 0.0)
    what = "arc %g deg from %g deg" % (length, start) if 0 < length < 360 else "circle"
    return ("(circdiag panel: %s test in %s, R%g F%g about %s%g %s%g)\nG21 G90 G%d\n"
            "o<circle_test> call [%r] [%r] [%r] [%r] [0] [%d] [%r] [%r]\n(MSG, circdiag: circle test done)\nM2\n"
            % (what, plane, r, f, a.upper(), cx, b.upper(), cy, g, float(cx), float(cy), float(r), float(f), g,
               float(start), float(length)))


_CANON = re.compile(r"^\s*\d+\s+N\S*\s+(STRAIGHT_TRAVERSE|STRAIGHT_FEED|ARC_FEED|SELECT_PLANE)\((.*)\)\s*$")
# canon's ARC_FEED(first_end, second_end, first_centre, second_centre, turn, third_end, ...) per plane:
# indices into (x, y, z) of the first, second and third axis (G18's first axis is Z, G19's is Y)
_CANON_PLANES = {"CANON_PLANE_XY": (0, 1, 2), "CANON_PLANE_XZ": (2, 0, 1), "CANON_PLANE_YZ": (1, 2, 0)}


def parse_canon3(text, start=(0.0, 0.0, 0.0), arc_step_deg=2.0, skip=0):
    """rs274's canonical commands -> segments [(kind, [(x, y, z), ...])], kind rapid/feed, in any plane
    (SELECT_PLANE is followed).

    ARC_FEED(end1, end2, centre1, centre2, turn, end3, ...) in the plane's first and second axis: turn > 0
    CCW, < 0 CW, |turn| - 1 extra full turns; start == end with |turn| = 1 is a full circle. The first
    `skip` moves are left out (the preview's seed move)."""
    segs = []
    pos = list(start)
    ia, ib, ic = _CANON_PLANES["CANON_PLANE_XY"]
    for line in text.splitlines():
        m = _CANON.match(line)
        if not m:
            continue
        if m.group(1) == "SELECT_PLANE":
            ia, ib, ic = _CANON_PLANES.get(m.group(2).strip(), (ia, ib, ic))
            continue
        vals = [float(v) for v in m.group(2).split(",")]
        if skip > 0:
            skip -= 1
            if m.group(1) != "ARC_FEED":
                pos = vals[:3]
            continue
        if m.group(1) != "ARC_FEED":
            new = vals[:3]
            segs.append(("rapid" if m.group(1) == "STRAIGHT_TRAVERSE" else "feed", [tuple(pos), tuple(new)]))
            pos = new
            continue
        x, y = pos[ia], pos[ib]
        ex, ey, ccx, ccy, turn = vals[0], vals[1], vals[2], vals[3], int(vals[4])
        z0, ez = pos[ic], vals[5]
        a0 = math.atan2(y - ccy, x - ccx)
        a1 = math.atan2(ey - ccy, ex - ccx)
        rad = math.hypot(x - ccx, y - ccy)
        if turn > 0:
            sweep = (a1 - a0) % (2 * math.pi)
            if sweep < 1e-9:
                sweep = 2 * math.pi
            sweep += 2 * math.pi * (turn - 1)
        else:
            sweep = -((a0 - a1) % (2 * math.pi))
            if sweep > -1e-9:
                sweep = -2 * math.pi
            sweep -= 2 * math.pi * (-turn - 1)
        n = max(2, int(abs(math.degrees(sweep)) / arc_step_deg) + 1)
        ts = {sweep * i / n for i in range(n)}
        # the arc's extremes along its two axes (multiples of 90 deg) exactly, for the soft-limit check
        k0 = math.ceil(min(a0, a0 + sweep) / (math.pi / 2))
        k1 = math.floor(max(a0, a0 + sweep) / (math.pi / 2))
        ts |= {k * math.pi / 2 - a0 for k in range(k0, k1 + 1)}
        ts = sorted(ts, key=lambda t: t / sweep)
        pts = []
        for t in ts:
            q = [0.0, 0.0, 0.0]
            q[ia], q[ib], q[ic] = ccx + rad * math.cos(a0 + t), ccy + rad * math.sin(a0 + t), z0 + (ez - z0) * t / sweep
            pts.append(tuple(q))
        new = [0.0, 0.0, 0.0]
        new[ia], new[ib], new[ic] = ex, ey, ez
        segs.append(("feed", pts + [tuple(new)]))
        pos = new
    return segs


def project(segs3, plane="XY"):
    """3D segments -> the plane's (first, second) coordinates."""
    ia, ib = (XYZ.index(c) for c in plane_axes(plane))
    return [(k, [(q[ia], q[ib]) for q in pts]) for k, pts in segs3]


def parse_canon(text, start=(0.0, 0.0), arc_step_deg=2.0, zs=None, skip=0, plane="XY"):
    """rs274's canonical commands -> segments [(kind, [(a, b), ...])] in the plane's (first, second)
    coordinates (XY: (x, y)); `start` is (x, y) or (x, y, z). `zs` (a list) gets the Z each move ends at."""
    segs3 = parse_canon3(text, start=tuple(start) + (0.0,) * (3 - len(start)), arc_step_deg=arc_step_deg, skip=skip)
    if zs is not None:
        zs.extend(pts[-1][2] for _k, pts in segs3)
    return project(segs3, plane)


def work_to_machine(offsets):
    """A function (x, y) work -> machine for offsets {g5x: (x, y), g92: (x, y), rot_deg, tool: (x, y)}.

    LinuxCNC: machine = G5x origin + rotation(program + G92) + tool offset."""
    gx, gy = offsets.get("g5x", (0.0, 0.0))
    nx, ny = offsets.get("g92", (0.0, 0.0))
    tx, ty = offsets.get("tool", (0.0, 0.0))
    a = math.radians(offsets.get("rot_deg", 0.0) or 0.0)
    c, s = math.cos(a), math.sin(a)

    def f(x, y):
        px, py = x + nx, y + ny
        return gx + c * px - s * py + tx, gy + s * px + c * py + ty
    return f


def work_to_machine3(offsets):
    """(x, y, z) work -> machine: X and Y as work_to_machine, Z + the offsets' Z (G5x, G92, tool)."""
    xy = work_to_machine(offsets)
    dz = offsets.get("z", 0.0) or 0.0

    def f(x, y, z):
        mx, my = xy(x, y)
        return mx, my, z + dz
    return f


def limits_check(points, config, axes="XY"):
    """(problem or None, smallest margin to a soft limit in mm or None) for machine-coordinate points
    in the coordinates of `axes` (the plane's first and second axis: "XY", "ZX", "YZ")."""
    margin, problem = None, None
    for i, axis in enumerate(axes.upper()):
        lim = config.axis_limits_mm(axis)
        if not lim or not points:
            continue
        lo_v = min(p[i] for p in points)
        hi_v = max(p[i] for p in points)
        m = min(lo_v - lim[0], lim[1] - hi_v)
        margin = m if margin is None else min(margin, m)
        if problem is None and m < 0:
            problem = ("the path leaves the %s soft limits (%g .. %g mm): it reaches %s %.3f .. %.3f in machine "
                       "coordinates" % (axis, lim[0], lim[1], axis, lo_v, hi_v))
    return problem, margin


class Plan:
    """What the test will do: the program text, the path (work and machine coordinates), why not."""

    def __init__(self, cx, cy, r, f, plane="XY", arc=None):
        self.cx, self.cy, self.r, self.f = cx, cy, r, f   # the centre on the plane's first, second axis
        self.plane = plane if plane in PLANES else "XY"
        self.axes = plane_axes(self.plane)
        self.arc = tuple(arc) if arc and 0 < arc[1] < 360 else None   # (start_deg, length_deg) or full
        self.program = caller_program(cx, cy, r, f, self.plane, self.arc)
        self.segments = []          # [(kind, [(a, b) work])], in the plane's (first, second) axes
        self.machine_segments = []  # the same in machine coordinates
        self.problem = None         # a refusal: an O-sub abort, the soft limits, no interpreter
        self.margin_mm = None
        self.coordinates = "G54"
        self.offsets = {}
        self.z_machine = None       # the present Z, machine coordinates
        self.z_moves = []           # the Z each move of the program ends at, machine coordinates
        self.start_work = None
        self.source = ""            # "rs274" when LinuxCNC's interpreter computed the path

    def machine_points(self):
        return [p for _k, pts in self.machine_segments for p in pts]

    def bbox_machine(self):
        pts = self.machine_points()
        if not pts:
            return None
        return (min(p[0] for p in pts), min(p[1] for p in pts), max(p[0] for p in pts), max(p[1] for p in pts))

    def summary(self):
        return {"cx": self.cx, "cy": self.cy, "r": self.r, "f": self.f, "plane": self.plane,
                "axes": list(self.axes), "arc": list(self.arc) if self.arc else None, "problem": self.problem,
                "margin_mm": self.margin_mm, "coordinates": self.coordinates, "source": self.source,
                "bbox_machine": self.bbox_machine(), "segments": len(self.segments),
                "feed_segments": sum(1 for k, _ in self.segments if k == "feed"),
                "offsets": self.offsets, "z_machine": self.z_machine,
                "z_range_machine": [min(self.z_moves), max(self.z_moves)] if self.z_moves else None}

    def z_moved(self):
        return bool(self.z_moves) and self.z_machine is not None and \
            max(abs(z - self.z_machine) for z in self.z_moves) > 1e-4


def offsets_from_stat(s):
    def xyz(t):
        try:
            return float(t[0]), float(t[1]), float(t[2])
        except (TypeError, IndexError, ValueError):
            return 0.0, 0.0, 0.0
    g5x, g92, tool = (xyz(getattr(s, n, None)) for n in ("g5x_offset", "g92_offset", "tool_offset"))
    return {"g5x": g5x[:2], "g92": g92[:2], "tool": tool[:2], "z": g5x[2] + g92[2] + tool[2],
            "g5x_z": g5x[2], "g92_z": g92[2],
            "rot_deg": float(getattr(s, "rotation_xy", 0.0) or 0.0), "g5x_index": int(getattr(s, "g5x_index", 1) or 1)}


def var_file_text(offsets, per_mm=1.0 / 25.4):
    """The interpreter's parameters for the active offsets: 5211.. G92, 5220 the system,
    5221 + 20 (n - 1) its origin, + 9 its rotation; lengths times per_mm (standalone rs274 keeps
    its parameters in inches whatever the INI says: plan() checks what it read back)."""
    n = offsets.get("g5x_index", 1)
    base = 5221 + 20 * (n - 1)
    g5x = list(offsets.get("g5x", (0.0, 0.0))) + [offsets.get("g5x_z", 0.0)]
    g92 = list(offsets.get("g92", (0.0, 0.0))) + [offsets.get("g92_z", 0.0)]
    rows = [(5210, 1.0 if any(abs(v) > 0 for v in g92) else 0.0)]
    rows += [(5211 + i, v) for i, v in enumerate(g92)]
    rows += [(5220, float(n))]
    rows += [(base + i, v) for i, v in enumerate(g5x)]
    rows += [(base + 9, offsets.get("rot_deg", 0.0))]
    lengths = {k for k, _ in rows if k not in (5210, 5220, base + 9)}
    return "".join("%d\t%.9f\n" % (k, v * per_mm if k in lengths else v) for k, v in sorted(rows))


_G5X_LINE = re.compile(r"SET_G5X_OFFSET\((\d+),\s*([-\d.]+),\s*([-\d.]+)")


class CircleTestRunner:
    def __init__(self, config, program_dir=None, rs274=None):
        self.config = config
        self.program_dir = program_dir or os.path.join(tempfile.gettempdir(), "circdiag-panel-%d" % os.getuid())
        self.rs274 = rs274 or shutil.which("rs274") or "/usr/bin/rs274"
        self.last_program = None
        self.reload = None          # {"file": operator's program, "t0": start, "seen_running": bool}

    @property
    def program_path(self):
        return os.path.join(self.program_dir, PROGRAM_NAME)

    def check_parameters(self, cx, cy, r, f):
        if not (r > 0):
            return "the radius must be positive"
        if not (f > 0):
            return "the feed must be positive"
        return None

    def find_subroutine(self):
        for d in self.config.subroutine_dirs():
            if os.path.isfile(os.path.join(d, "circle_test.ngc")):
                return os.path.join(d, "circle_test.ngc")
        return None

    def stat(self):
        lc, problem = _import_linuxcnc()
        if lc is None:
            return None, None, problem
        try:
            s = lc.stat()
            s.poll()
        except Exception as ex:
            return lc, None, "LinuxCNC is not running (%s)" % ex
        return lc, s, None

    @staticmethod
    def state_problem(lc, s):
        """Why this stat forbids a test (None: it may start). Pure: lc is the module (or a stand-in)."""
        if s.task_state == lc.STATE_ESTOP:
            return "the machine is in E-stop"
        if s.task_state != lc.STATE_ON:
            return "the machine is not on"
        joints = int(getattr(s, "joints", 0) or 0)
        homed = list(s.homed)[:joints] if joints else list(s.homed)
        if joints and not all(homed):
            return "the machine is not homed (joints %s)" % ", ".join(str(i) for i, h in enumerate(homed) if not h)
        if s.interp_state != lc.INTERP_IDLE or s.queue > 0 or getattr(s, "state", lc.RCS_DONE) == lc.RCS_EXEC:
            return "the machine is busy (a program or MDI command is running)"
        if s.task_mode == lc.MODE_AUTO and s.paused:
            return "a program is paused"
        fo = float(getattr(s, "feedrate", 1.0))
        if getattr(s, "feed_override_enabled", True) and abs(fo - 1.0) > 1e-6:
            return ("the feed override is %.0f %%: set it to 100 %% (the analyser measures the feed and "
                    "refuses a test at another feed, fault 20)" % (fo * 100))
        if getattr(s, "adaptive_feed_enabled", False):
            return "adaptive feed is on (M52): switch it off (M52 P0), the test must run at its feed"
        for sp in list(getattr(s, "spindle", ()) or ())[:max(1, int(getattr(s, "spindles", 1) or 1))]:
            if isinstance(sp, dict) and (sp.get("enabled") or abs(float(sp.get("speed", 0) or 0)) > 0):
                return "the spindle is on: stop it (M5) before the circle test"
        return None

    def machine_state(self):
        """(ready: bool, message) from linuxcnc.stat()."""
        lc, s, problem = self.stat()
        if problem:
            return False, problem
        why = self.state_problem(lc, s)
        return (False, why) if why else (True, "idle and homed")

    def loaded_program(self):
        """The operator's loaded program (None: nothing loaded, or the panel's own test program)."""
        _lc, s, problem = self.stat()
        if problem or not s.file:
            return None
        if os.path.basename(s.file) == PROGRAM_NAME and os.path.dirname(os.path.abspath(s.file)) == \
                os.path.abspath(self.program_dir):
            return None
        return s.file

    def _preview_ini(self, work):
        """The machine's INI for rs274: its own PARAMETER_FILE replaced by a scratch one (rs274 saves
        the parameters at its end), SUBROUTINE_PATH made absolute (rs274 runs in `work`)."""
        src = self.config.ini_path
        text = ""
        if src:
            try:
                with open(src, encoding="utf-8", errors="replace") as fh:
                    text = fh.read()
            except OSError:
                text = ""
        dirs = ":".join(self.config.subroutine_dirs())
        out, section = [], None
        for line in text.splitlines():
            s = line.strip()
            if s.startswith("["):
                section = s[1:s.find("]")].strip() if "]" in s else None
                out.append(line)
                if section == "RS274NGC":
                    out += ["PARAMETER_FILE = %s" % os.path.join(work, "preview.var"), "SUBROUTINE_PATH = %s" % dirs]
                continue
            if section == "RS274NGC" and re.match(r"\s*(PARAMETER_FILE|SUBROUTINE_PATH)\s*=", line):
                continue
            out.append(line)
        if "[RS274NGC]" not in text:
            out += ["[RS274NGC]", "PARAMETER_FILE = %s" % os.path.join(work, "preview.var"),
                    "SUBROUTINE_PATH = %s" % dirs]
        path = os.path.join(work, "preview.ini")
        with open(path, "w") as fh:
            fh.write("\n".join(out) + "\n")
        return path

    def plan(self, cx, cy, r, f, stat=None, plane="XY", arc=None):
        """The path of this test as LinuxCNC's interpreter runs it, in work and machine coordinates, drawn
        in the plane's (first, second) axes; (cx, cy) is the centre on those axes."""
        p = Plan(cx, cy, r, f, plane, arc)
        if stat is None:
            _lc, stat, _problem = self.stat()
        if stat is not None:
            p.offsets = offsets_from_stat(stat)
            try:
                p.z_machine = float(stat.actual_position[2])
            except (AttributeError, IndexError, TypeError, ValueError):
                p.z_machine = None
        p.coordinates = G5X_NAMES.get(p.offsets.get("g5x_index", 1), "G54")
        to_m = work_to_machine3(p.offsets)
        start = (0.0, 0.0)
        start_z = None
        if stat is not None:
            try:   # the present position in work coordinates (the inverse of work_to_machine)
                mx, my = float(stat.actual_position[0]), float(stat.actual_position[1])
                o = p.offsets
                a = math.radians(o.get("rot_deg", 0.0))
                dx, dy = mx - o["g5x"][0] - o["tool"][0], my - o["g5x"][1] - o["tool"][1]
                start = (math.cos(a) * dx + math.sin(a) * dy - o["g92"][0],
                         -math.sin(a) * dx + math.cos(a) * dy - o["g92"][1])
                p.start_work = start
                if p.z_machine is not None:
                    start_z = p.z_machine - o.get("z", 0.0)
            except (AttributeError, IndexError, TypeError, ValueError, KeyError):
                pass
        if not (os.path.isfile(self.rs274) and os.access(self.rs274, os.X_OK)):
            p.problem = "no preview: LinuxCNC's interpreter rs274 was not found (%s)" % self.rs274
            return p
        work = tempfile.mkdtemp(prefix="circdiag-preview-")
        try:
            ini = self._preview_ini(work)
            # the interpreter starts where the machine is, with its offsets: a seed move first
            # (left out of the path), the offsets in the scratch parameter file
            mm = 1.0 / float(getattr(stat, "linear_units", 1.0) or 1.0) if stat is not None else 1.0
            mm_offsets = dict(p.offsets)
            for k in ("g5x", "g92"):
                mm_offsets[k] = tuple(v * mm for v in p.offsets.get(k, (0.0, 0.0)))
            for k in ("g5x_z", "g92_z"):
                mm_offsets[k] = p.offsets.get(k, 0.0) * mm
            with open(os.path.join(work, "preview.var"), "w") as fh:
                fh.write(var_file_text(mm_offsets))
            seed = ("G21 G90 G0 X%.6f Y%.6f%s\n" % (start[0] * mm, start[1] * mm,
                                                    " Z%.6f" % (start_z * mm) if start_z is not None else "")
                    if p.start_work is not None else "")
            prog = os.path.join(work, "preview.ngc")
            with open(prog, "w") as fh:
                fh.write(seed + p.program)
            try:
                # HOME=work: rs274 creates and truncates $HOME/.tool.mmap, the tool table that
                # milltask shares through that very file; in the operator's HOME it kills milltask
                r_ = subprocess.run([self.rs274, "-i", ini, "-v", os.path.join(work, "preview.var"), "-g", prog],
                                    cwd=work, capture_output=True,
                                    text=True, timeout=10, stdin=subprocess.DEVNULL,
                                    env=dict(os.environ, HOME=work))
            except (OSError, subprocess.TimeoutExpired) as ex:
                p.problem = "no preview: rs274 failed (%s)" % ex
                return p
        finally:
            shutil.rmtree(work, ignore_errors=True)
        p.source = "rs274"
        m = _G5X_LINE.search(r_.stdout)
        want = p.offsets.get("g5x", (0.0, 0.0))
        if m is None or int(m.group(1)) != p.offsets.get("g5x_index", 1) or \
                abs(float(m.group(2)) - want[0] * mm) > 1e-3 or abs(float(m.group(3)) - want[1] * mm) > 1e-3:
            p.problem = ("no preview: the interpreter did not take the work offset (%s, wanted %s X%.4f Y%.4f)"
                         % (m.group(0) if m else "none", p.coordinates, want[0], want[1]))
            return p
        start3 = (start[0], start[1], start_z if start_z is not None else 0.0)
        segs3 = parse_canon3(r_.stdout, start=start3, skip=1 if seed else 0)
        if segs3 and segs3[0][1]:
            segs3[0][1][0] = start3
        p.z_moves = [pts[-1][2] + p.offsets.get("z", 0.0) for _k, pts in segs3]
        p.segments = project(segs3, p.plane)
        p.machine_segments = project([(k, [to_m(*q) for q in pts]) for k, pts in segs3], p.plane)
        if r_.returncode != 0:
            msg = " ".join(ln.strip() for ln in r_.stderr.splitlines()
                           if ln.strip() and ln.strip() != "executing" and not ln.strip().startswith("("))
            p.problem = "the circle test program refuses: %s" % (msg or "rs274 exit code %d" % r_.returncode)
            return p
        if not any(k == "feed" for k, _ in p.segments):
            p.problem = "the circle test program has no motion (rs274 printed no feed move)"
            return p
        p.problem, p.margin_mm = limits_check(p.machine_points(), self.config, "".join(p.axes))
        return p

    def run(self, plan, reload_file=None):
        """Write plan.program and run it in AUTO mode; reload_file is opened again after the test."""
        if self.find_subroutine() is None:
            return False, ("not started: circle_test.ngc is not on [RS274NGC]SUBROUTINE_PATH (%s)" %
                           (":".join(self.config.subroutine_dirs()) or "not set"))
        lc, _ = _import_linuxcnc()
        if lc is None:
            return False, "not started: the linuxcnc Python module is not available"
        try:
            os.makedirs(self.program_dir, exist_ok=True)
            path = self.program_path
            with open(path + ".tmp", "w") as fh:
                fh.write(plan.program)
            os.replace(path + ".tmp", path)
        except OSError as ex:
            return False, "not started: cannot write the test program (%s)" % ex
        try:
            c = lc.command()
            c.mode(lc.MODE_AUTO)
            c.wait_complete(5.0)
            c.program_open(path)
            c.wait_complete(5.0)
            c.auto(lc.AUTO_RUN, 0)
        except Exception as ex:
            return False, "not started: LinuxCNC refused the program (%s)" % ex
        self.last_program = path
        self.reload = {"file": reload_file, "t0": time.time(), "seen_running": False} if reload_file else None
        a, b = (c.upper() for c in plan.axes)
        return True, "circle test started: %s%s, R %g mm, F %g mm/min, centre %s %g %s %g (%s)" % (
            plan.plane, " arc %g deg from %g deg" % (plan.arc[1], plan.arc[0]) if plan.arc else "",
            plan.r, plan.f, a, plan.cx, b, plan.cy, plan.coordinates)

    def poll_reload(self):
        """After the test: open the operator's program again. Returns the file reopened, or None."""
        if not self.reload:
            return None
        lc, s, problem = self.stat()
        if problem:
            return None
        if s.interp_state != lc.INTERP_IDLE or s.queue > 0:
            self.reload["seen_running"] = True
            return None
        if not self.reload["seen_running"] and time.time() - self.reload["t0"] < 3.0:
            return None
        want = self.reload["file"]
        self.reload = None
        if os.path.abspath(s.file or "") != os.path.abspath(self.program_path):
            return None   # the operator opened something else meanwhile: leave it
        try:
            c = lc.command()
            c.program_open(want)
            c.wait_complete(5.0)
        except Exception:
            return None
        return want
