"""Starting the shipped circle test through the `linuxcnc` module.

`CircleTestRunner.start(centre_x_mm, centre_y_mm, radius_mm, feed_mm_min)`
returns (started: bool, message). It refuses — with a message saying why —
unless LinuxCNC runs, is out of E-stop, on, homed, idle (no program, no
MDI, empty queue), the parameters are sane and the circle lies within the
soft limits, and `circle_test.ngc` is on the SUBROUTINE_PATH. Then it writes
a one-line caller program and runs it in AUTO mode, exactly as an operator
would with nc/run_circle_test.ngc.
"""
import os
import tempfile


def _import_linuxcnc():
    try:
        import linuxcnc  # noqa: F401  (Debian's python3-linuxcnc; only in a LinuxCNC session)
        return linuxcnc, None
    except Exception as ex:  # ImportError, or a broken installation
        return None, "the linuxcnc Python module is not available (%s)" % ex


class CircleTestRunner:
    def __init__(self, config, program_dir=None):
        self.config = config
        self.program_dir = program_dir or os.path.join(tempfile.gettempdir(), "circdiag-panel-%d" % os.getuid())
        self.last_program = None

    def check_parameters(self, cx, cy, r, f):
        if not (r > 0):
            return "the radius must be positive"
        if not (f > 0):
            return "the feed must be positive"
        for axis, lo_v, hi_v in (("X", cx - r, cx + r), ("Y", cy - r, cy + r)):
            lim = self.config.axis_limits_mm(axis)
            if lim and (lo_v < lim[0] or hi_v > lim[1]):
                return "the circle leaves the %s soft limits (%g .. %g mm)" % (axis, lim[0], lim[1])
        return None

    def find_subroutine(self):
        for d in self.config.subroutine_dirs():
            if os.path.isfile(os.path.join(d, "circle_test.ngc")):
                return os.path.join(d, "circle_test.ngc")
        return None

    def machine_state(self):
        """(ready: bool, message) from linuxcnc.stat()."""
        lc, problem = _import_linuxcnc()
        if lc is None:
            return False, problem
        try:
            s = lc.stat()
            s.poll()
        except Exception as ex:
            return False, "LinuxCNC is not running (%s)" % ex
        if s.task_state == lc.STATE_ESTOP:
            return False, "the machine is in E-stop"
        if s.task_state != lc.STATE_ON:
            return False, "the machine is not on"
        joints = int(getattr(s, "joints", 0) or 0)
        homed = list(s.homed)[:joints] if joints else list(s.homed)
        if joints and not all(homed):
            return False, "the machine is not homed (joints %s)" % ", ".join(
                str(i) for i, h in enumerate(homed) if not h)
        if s.interp_state != lc.INTERP_IDLE or s.queue > 0 or getattr(s, "state", lc.RCS_DONE) == lc.RCS_EXEC:
            return False, "the machine is busy (a program or MDI command is running)"
        if s.task_mode == lc.MODE_AUTO and s.paused:
            return False, "a program is paused"
        return True, "idle and homed"

    def start(self, cx, cy, r, f):
        problem = self.check_parameters(cx, cy, r, f)
        if problem:
            return False, "not started: " + problem
        ready, why = self.machine_state()
        if not ready:
            return False, "not started: " + why
        if self.find_subroutine() is None:
            return False, ("not started: circle_test.ngc is not on [RS274NGC]SUBROUTINE_PATH (%s)" %
                           (":".join(self.config.subroutine_dirs()) or "not set"))
        lc, _ = _import_linuxcnc()
        try:
            os.makedirs(self.program_dir, exist_ok=True)
            path = os.path.join(self.program_dir, "circdiag_panel_test.ngc")
            with open(path + ".tmp", "w") as fh:
                fh.write("(circdiag panel: circle test R%g F%g about X%g Y%g)\nG21 G90 G17\n"
                         "o<circle_test> call [%r] [%r] [%r] [%r]\n(MSG, circdiag: circle test done)\nM2\n"
                         % (r, f, cx, cy, float(cx), float(cy), float(r), float(f)))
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
        return True, "circle test started: R %g mm, F %g mm/min, centre X %g Y %g" % (r, f, cx, cy)
