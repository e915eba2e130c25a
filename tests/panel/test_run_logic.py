#!/usr/bin/python3
"""The panel's Run test logic without a GUI and without LinuxCNC running.

  - the INI's test (TEST_RADIUS_MM, TEST_FEED_MM_MIN, TEST_CENTRE_X_MM, TEST_CENTRE_Y_MM) and its defaults;
  - the fault-20 mismatch warning with the analyser's tolerances (0.5 % / 0.01 mm, 2 %);
  - the machine-state refusals from a stand-in stat (feed override 50 %, spindle on, not homed,
    busy) and that rapid/spindle overrides do not matter;
  - the path preview: LinuxCNC's own interpreter (rs274) runs the panel's program with the
    shipped nc/circle_test.ngc; the path's feed moves lie on the test circle or inside it, it
    reaches exactly cx +- r, cy +- r, the soft-limit check uses the work offset (G5x, G92,
    rotation), an O-sub abort is a refusal; rs274 does not touch the machine's parameter file;
  - the loaded program: the panel's own program does not count as the operator's.

  test_run_logic.py
"""
import math
import os
import shutil
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(os.path.dirname(HERE))
sys.path.insert(0, os.path.join(REPO, "ui-panel"))

from circdiag_panel import machine as M  # noqa: E402
from circdiag_panel.config import PanelConfig  # noqa: E402

FAILS = []


def check(cond, what):
    print("%s: %s" % ("PASS" if cond else "FAIL", what), flush=True)
    if not cond:
        FAILS.append(what)
    return cond


class FakeLC:
    STATE_ESTOP, STATE_ESTOP_RESET, STATE_ON = 1, 2, 4
    INTERP_IDLE, INTERP_READING = 1, 2
    RCS_DONE, RCS_EXEC = 1, 2
    MODE_MANUAL, MODE_AUTO, MODE_MDI = 1, 2, 3


class FakeStat:
    def __init__(self, **kw):
        self.task_state = FakeLC.STATE_ON
        self.joints = 3
        self.homed = (1, 1, 1, 0, 0, 0, 0, 0, 0)
        self.interp_state = FakeLC.INTERP_IDLE
        self.queue = 0
        self.state = FakeLC.RCS_DONE
        self.task_mode = FakeLC.MODE_MANUAL
        self.paused = False
        self.feedrate = 1.0
        self.rapidrate = 1.0
        self.feed_override_enabled = True
        self.adaptive_feed_enabled = False
        self.spindles = 1
        self.spindle = ({"enabled": 0, "speed": 0.0, "override": 1.0},)
        self.g5x_index = 1
        self.g5x_offset = (0.0,) * 9
        self.g92_offset = (0.0,) * 9
        self.rotation_xy = 0.0
        self.tool_offset = (0.0,) * 9
        self.actual_position = (0.0, 0.0, 0.0) + (0.0,) * 6
        self.file = ""
        self.__dict__.update(kw)


def write_ini(folder, circdiag, xlim=(-254, 254), ylim=(-254, 254)):
    nc = os.path.join(folder, "nc")
    os.makedirs(nc, exist_ok=True)
    for name in os.listdir(os.path.join(REPO, "nc")):  # the shipped O-subs (circle_test calls circle_test_arc)
        if name.endswith(".ngc"):
            shutil.copy(os.path.join(REPO, "nc", name), nc)
    var = os.path.join(folder, "machine.var")
    with open(var, "w") as f:
        f.write("5220\t1.000000\n")
    path = os.path.join(folder, "machine.ini")
    with open(path, "w") as f:
        f.write("[RS274NGC]\nPARAMETER_FILE = machine.var\nSUBROUTINE_PATH = nc\n\n[CIRCDIAG]\n")
        for k, v in circdiag.items():
            f.write("%s = %s\n" % (k, v))
        # Z's travel too: the O-sub lifts Z to a clearance below [AXIS_Z]MAX_LIMIT before any XY move
        f.write("\n[AXIS_X]\nMIN_LIMIT = %g\nMAX_LIMIT = %g\n\n[AXIS_Y]\nMIN_LIMIT = %g\nMAX_LIMIT = %g\n"
                "\n[AXIS_Z]\nMIN_LIMIT = -100\nMAX_LIMIT = 100\n" % (xlim + ylim))
    return path, var


def main():
    work = tempfile.mkdtemp(prefix="circdiag-runlogic-")
    try:
        # --- the INI's test
        ini, var = write_ini(work, {"TEST_RADIUS_MM": 30, "TEST_FEED_MM_MIN": 3000, "TEST_CENTRE_X_MM": 10,
                                    "TEST_CENTRE_Y_MM": -5})
        cfg = PanelConfig(ini_path=ini, results=work)
        test, given = M.ini_test(cfg)
        check(test == {"radius_mm": 30.0, "feed_mm_min": 3000.0, "cx_mm": 10.0, "cy_mm": -5.0} and all(given.values()),
              "the INI's test %s" % test)
        d = tempfile.mkdtemp(dir=work)
        ini0, _ = write_ini(d, {"TEST_RADIUS_MM": 0, "TEST_FEED_MM_MIN": "x"})
        test0, given0 = M.ini_test(PanelConfig(ini_path=ini0, results=work))
        check(test0 == M.DEFAULT_TEST and not any(given0.values()),
              "TEST_RADIUS_MM = 0 / a non-number / missing: the shipped R 50 F 2000 about X0 Y0 (%s)" % test0)

        # --- fault-20 warning with the analyser's tolerances
        check(M.test_mismatch(cfg, 30.0, 3000.0) == [], "the INI's own test: no warning")
        check(M.test_mismatch(cfg, 30.14, 3059.0) == [], "within 0.5 % radius and 2 % feed: no warning")
        check(len(M.test_mismatch(cfg, 30.2, 3000.0)) == 1 and len(M.test_mismatch(cfg, 30.0, 3070.0)) == 1,
              "R 30.2 (0.67 %) or F 3070 (2.3 %): warned")
        check(len(M.test_mismatch(cfg, 50.0, 2000.0)) == 2, "R 50 F 2000 against R 30 F 3000: two warnings")
        check(M.test_mismatch(PanelConfig(ini_path=ini0, results=work), 12.0, 999.0) == [],
              "no configured test: no warning")

        # --- machine state
        sp = M.CircleTestRunner.state_problem
        check(sp(FakeLC, FakeStat()) is None, "on, homed, idle, 100 %: may start")
        check("feed override is 50 %" in (sp(FakeLC, FakeStat(feedrate=0.5)) or ""), "feed override 50 %: refused")
        check("feed override" in (sp(FakeLC, FakeStat(feedrate=1.2)) or ""), "feed override 120 %: refused")
        check(sp(FakeLC, FakeStat(feedrate=0.5, feed_override_enabled=False)) is None,
              "feed override disabled (M50 P0, the feed is the programmed one): may start")
        check(sp(FakeLC, FakeStat(rapidrate=0.25)) is None, "rapid override 25 %: irrelevant, may start")
        check("spindle" in (sp(FakeLC, FakeStat(spindle=({"enabled": 1, "speed": 1000.0},))) or ""),
              "spindle on: refused")
        check("adaptive" in (sp(FakeLC, FakeStat(adaptive_feed_enabled=True)) or ""), "adaptive feed: refused")
        check("not homed" in (sp(FakeLC, FakeStat(homed=(1, 0, 1))) or ""), "not homed: refused")
        check("busy" in (sp(FakeLC, FakeStat(interp_state=FakeLC.INTERP_READING)) or ""), "busy: refused")
        check("E-stop" in (sp(FakeLC, FakeStat(task_state=FakeLC.STATE_ESTOP)) or ""), "E-stop: refused")

        # --- the path, by LinuxCNC's interpreter
        runner = M.CircleTestRunner(cfg, program_dir=os.path.join(work, "prog"))
        with open(var) as f:
            var_before = f.read()
        # milltask shares the tool table through $HOME/.tool.mmap: the preview must not touch it
        home = os.path.join(work, "home")
        os.makedirs(home)
        mmap = os.path.join(home, ".tool.mmap")
        with open(mmap, "wb") as f:
            f.write(b"milltask's tool table" * 100)
        old_home = os.environ.get("HOME")
        os.environ["HOME"] = home
        plan = runner.plan(10.0, -5.0, 30.0, 3000.0, stat=FakeStat(actual_position=(100.0, 50.0, 20.0)))
        if old_home is not None:
            os.environ["HOME"] = old_home
        with open(mmap, "rb") as f:
            check(f.read() == b"milltask's tool table" * 100, "$HOME/.tool.mmap (milltask's tool table) untouched")
        check(plan.source == "rs274" and plan.problem is None, "rs274 planned the path (problem %s)" % plan.problem)
        feeds = [p for k, pts in plan.segments if k == "feed" for p in pts]
        dist = [math.hypot(x - 10.0, y + 5.0) for x, y in feeds]
        check(feeds and max(dist) < 30.0 + 1e-3, "every feed point at most R from the centre (max %.4f)"
              % (max(dist) if dist else -1))
        on = sum(1 for r_ in dist if abs(r_ - 30.0) < 1e-3)
        check(on > 0.6 * len(dist), "most feed points on the test circle (%d of %d)" % (on, len(dist)))
        bb = plan.bbox_machine()
        check(bb and abs(bb[0] + 20.0) < 1e-3 and abs(bb[2] - 100.0) < 1e-3 and abs(bb[1] + 35.0) < 1e-3
              and abs(bb[3] - 50.0) < 1e-3,
              "the path's extent includes the circle X -20..40 Y -35..25 and the rapid from X100 Y50 (%s)" % (bb,))
        kinds = [k for k, _ in plan.segments]
        check(kinds[0] == "rapid" and plan.segments[0][1][0] == (100.0, 50.0) and kinds[-1] == "rapid",
              "starts with the rapid from the present position, ends with a rapid (%s)" % kinds)
        fb = [p for k, pts in plan.segments if k == "feed" for p in pts]
        check(abs(min(x for x, _ in fb) + 20) < 1e-3 and abs(max(x for x, _ in fb) - 40) < 1e-3,
              "feed moves reach cx - r and cx + r")
        zr = plan.summary()["z_range_machine"]
        check(plan.z_moved() and zr and abs(max(zr) - 99.5) < 1e-3,
              "the shipped O-sub lifts Z from machine Z 20 to the clearance 0.5 mm below [AXIS_Z]MAX_LIMIT 100: %s"
              % zr)
        check(abs(plan.margin_mm - (254 - 100.0)) < 1e-3, "margin to the soft limits %.3f mm" % plan.margin_mm)
        with open(var) as f:
            check(f.read() == var_before, "the machine's parameter file is untouched by the preview")

        # --- the plane and the arc reach the O-sub: a 220 deg ZX arc from -20 deg about Z20 X10
        plan = runner.plan(20.0, 10.0, 30.0, 3000.0, stat=FakeStat(actual_position=(100.0, 50.0, 20.0)),
                           plane="ZX", arc=(-20.0, 220.0))
        check(plan.problem is None and "G18" in plan.program and "[18] [-20.0] [220.0]" in plan.program,
              "ZX arc: the program calls o<circle_test> with plane 18, start -20, length 220 (problem %s)"
              % plan.problem)
        feeds = [p for k, pts in plan.segments if k == "feed" for p in pts]   # (z, x) in ZX
        on = [p for p in feeds if abs(math.hypot(p[0] - 20.0, p[1] - 10.0) - 30.0) < 1e-3]
        # the angle from +Z towards +X, counted from the arc's start: 0 .. 220 on the arc
        angs = sorted((math.degrees(math.atan2(x - 10.0, z - 20.0)) + 20.0) % 360.0 for z, x in on)
        check(len(on) > 20 and (angs[0] < 0.5 or angs[-1] > 359.5) and any(abs(a - 220.0) < 0.5 for a in angs),
              "ZX arc: the feed moves on the circle in (Z, X) reach the start (-20 deg) and the end (200 deg)")
        gap = [a for a in angs if 220.5 < a < 359.5]
        check(not gap, "ZX arc: no feed point in the 140 deg the arc leaves out (%d points)" % len(gap))
        zs_ = [z for z, _x in on]
        check(abs(min(zs_) - (20.0 - 30.0)) < 1e-3 and abs(max(zs_) - 50.0) < 1e-3 and
              plan.bbox_machine()[0] == min(z for z, _x in plan.machine_points()),
              "ZX arc: the arcs span Z cz - r .. cz + r; the preview is in (Z, X) (%.3f .. %.3f)"
              % (min(zs_), max(zs_)))

        # work offset: G55 at X230 moves the circle to X 210..270 in machine coordinates: refused
        st = FakeStat(g5x_index=2, g5x_offset=(230.0, 0.0, 0.0) + (0.0,) * 6, actual_position=(230.0, 0.0, 0.0))
        plan = runner.plan(10.0, -5.0, 30.0, 3000.0, stat=st)
        check(M.var_file_text(M.offsets_from_stat(st)).count("\n") > 5 and plan.problem
              and "did not take the work offset" not in plan.problem,
              "the interpreter ran with G55's origin (read back from its SET_G5X_OFFSET)")
        check(plan.coordinates == "G55" and plan.problem and "X soft limits" in plan.problem,
              "G55 X+230: the circle reaches X 270 > 254 in machine coordinates: refused (%s)" % plan.problem)
        check(runner.check_parameters(10.0, -5.0, 30.0, 3000.0) is None,
              "the same circle without offsets passes the parameter check (offsets matter)")
        st = FakeStat(g92_offset=(0.0, -240.0, 0.0) + (0.0,) * 6)
        plan = runner.plan(0.0, 0.0, 30.0, 3000.0, stat=st)
        check(plan.problem and "Y soft limits" in plan.problem, "G92 Y-240: refused (%s)" % plan.problem)
        st = FakeStat(rotation_xy=90.0, g5x_offset=(0.0, 230.0, 0.0) + (0.0,) * 6, actual_position=(0.0, 230.0, 0.0))
        plan = runner.plan(0.0, 0.0, 30.0, 3000.0, stat=st)
        check(plan.problem and "rotated" in plan.problem,
              "rotated 90 deg at Y230: refused by the O-sub, which does not support a rotated system (%s)"
              % plan.problem)
        f_m = M.work_to_machine({"g5x": (1.0, 2.0), "g92": (0.0, 0.0), "rot_deg": 90.0, "tool": (0.0, 0.0)})
        x, y = f_m(10.0, 0.0)
        check(abs(x - 1.0) < 1e-9 and abs(y - 12.0) < 1e-9, "rotation 90 deg: work X10 -> machine X1 Y12")

        plan = runner.plan(0.0, 0.0, 260.0, 3000.0, stat=FakeStat())
        check(plan.problem and "soft limits" in plan.problem, "R 260 about 0: refused (%s)" % plan.problem)
        # an O-sub abort is a refusal (a negative radius reaches the O-sub only through the preview)
        plan = runner.plan(0.0, 0.0, -5.0, 3000.0, stat=FakeStat())
        check(plan.problem and "radius must be positive" in plan.problem, "O-sub abort shown (%s)" % plan.problem)
        # no interpreter: no preview, refused
        r2 = M.CircleTestRunner(cfg, rs274="/nonexistent/rs274")
        plan = r2.plan(0.0, 0.0, 30.0, 3000.0, stat=FakeStat())
        check(plan.problem and "rs274" in plan.problem, "no rs274: refused (%s)" % plan.problem)

        # --- canon parsing: a CW half turn, a double CCW turn
        segs = M.parse_canon("   1 N..... ARC_FEED(-1.0000, 0.0000, 0.0000, 0.0000, -1, 0.0, 0, 0, 0)\n"
                             "   2 N..... ARC_FEED(-1.0000, 0.0000, 0.0000, 0.0000, 2, 0.0, 0, 0, 0)\n",
                             start=(1.0, 0.0))
        ys = [y for _x, y in segs[0][1]]
        check(min(ys) < -0.99 and max(ys) < 1e-9, "CW half turn from X1 to X-1 goes through Y-1")
        check(len(segs[1][1]) > 300, "turn 2: one and a half turns (%d points)" % len(segs[1][1]))

        # --- loaded program: the panel's own is not the operator's
        class R(M.CircleTestRunner):
            def __init__(self, f):
                super().__init__(cfg, program_dir=os.path.join(work, "prog"))
                self.f = f

            def stat(self):
                return FakeLC, FakeStat(file=self.f), None
        check(R("/home/op/part.ngc").loaded_program() == "/home/op/part.ngc", "an operator's program is loaded")
        check(R(os.path.join(work, "prog", M.PROGRAM_NAME)).loaded_program() is None,
              "the panel's own program does not count")
        check(R("").loaded_program() is None, "nothing loaded")
        check(R(os.path.join(work, "other", M.PROGRAM_NAME)).loaded_program() is not None,
              "a file of the same name elsewhere counts as the operator's")
    finally:
        shutil.rmtree(work, ignore_errors=True)
    print("all checks passed" if not FAILS else "%d checks failed" % len(FAILS))
    return 1 if FAILS else 0


if __name__ == "__main__":
    sys.exit(main())
