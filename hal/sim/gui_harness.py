"""One way to run a real LinuxCNC GUI with circdiag's tab on the simulated machine.

Used by the GUI tests (tests/panel/test_gui_tab.py: panel_qtdragon_tab,
panel_gmoccapy_tab, panel_probe_basic_tab) and by hal/sim/run-circle-test
--ui qtdragon|gmoccapy|probe_basic (Probe Basic from its vendored source,
probe_basic_tree.py), installed with it: /usr/share/circdiag/hal/sim/:

  start   prepares the simulated machine of hal/sim through
          run-circle-test's own functions (realtime modules, HAL user, run
          folder with the injected errors), puts the GUI and the tab into
          its INI the way the GUI's snippet in ui-panel/<gui>/ says, takes
          /tmp/circdiag-hal.lock, starts a private Xvfb, LinuxCNC and the
          driver (gui_driver.py, as the HAL user, on that display);
  wait    for the driver: it switches the machine on and homes it like an
          operator, waits for the tab, raises it, presses "run test" through
          the tab's pin, answers the question with the tab's real button,
          waits for the new result in the tab, reads the tab's widgets
          ($CIRCDIAG_PANEL_SNAPSHOT), takes a screenshot (ImageMagick
          `import -window root`) and writes driver.json;
  stop    ends the GUI by its process id (SIGTERM, which qtvcp handles as a
          quit; gmoccapy and Probe Basic ignore it: the driver ends them with
          their exit button / ctrl+q, or LinuxCNC's process group is ended after
          30 s), then LinuxCNC shuts down by itself; anything
          left of this run is killed by pid; halrun -U if HAL is still up.

The values a test checks come back in a Run: the driver's JSON, the
analyser's latest.json, the screenshot's path, the log.
"""
import argparse
import fcntl
import importlib.machinery
import importlib.util
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(os.path.dirname(HERE))
RUNNER = os.path.join(HERE, "run-circle-test")
sys.path.insert(0, HERE)
import probe_basic_tree  # noqa: E402
POSTGUI = os.path.join(REPO, "ui-panel", "axis", "circdiag_postgui.hal")

# What each GUI puts into [DISPLAY]: the [DISPLAY] lines of its snippet,
# ui-panel/<gui>/<gui>.ini-snippet, with the source tree for @CIRCDIAG_SHARE@
# (the tree an install copies to share/circdiag). The rest of the INI is
# hal/sim's AXIS machine, its DISPLAY line replaced.
GUIS = {
    # QtDragon (qtvcp): the panel's qtvcp window embedded by the window id it
    # pushes (ui-panel/qtdragon/circdiag_embed), on the USER button
    "qtdragon": {"display": "qtvcp qtdragon", "gui_comm": "qtvcp", "screen": "1600x1000x24"},
    # gmoccapy: a Gtk.Socket; {XID} like AXIS, in its user tabs notebook
    "gmoccapy": {"display": "gmoccapy", "gui_comm": "gmoccapy", "screen": "1600x1000x24"},
    # Probe Basic 0.6.8 (QtPyVCP), from the vendored source (probe_basic_tree.py): a user tab in
    # USER_TABS_PATH, copied there as a user copies it; its window is 1939x1137
    "probe_basic": {"display": "probe_basic", "gui_comm": "probe_basic", "screen": probe_basic_tree.SCREEN},
}

# Probe Basic's own [DISPLAY] keys (its configs/probe_basic/pb_required_ini_settings.ini, for XYZ in mm)
PROBE_BASIC_DISPLAY = ["CONFIG_FILE = custom_config.yml", "CONFIRM_EXIT = False", "DRO_DISPLAY = XYZ",
                       "GEOMETRY = XYZ", "OFFSET_COLUMNS = XYZR", "TOOL_TABLE_COLUMNS = TZDR",
                       "KEYBOARD_JOG = true", "KEYBOARD_JOG_SAFETY_OFF = true", "ATC_TAB_DISPLAY = 0",
                       "LOG_FILE = probe_basic.log", "PREFERENCE_FILE = probe_basic.pref"]


def snippet_path(gui):
    return os.path.join(REPO, "ui-panel", gui, "%s.ini-snippet" % gui)


def snippet_lines(gui, want="DISPLAY"):
    path = snippet_path(gui)
    out, section = [], None
    with open(path) as f:
        for ln in f:
            t = ln.strip()
            if t.startswith("[") and t.endswith("]"):
                section = t[1:-1]
            elif section == want and t and not t.startswith("#"):
                out.append(t.replace("@CIRCDIAG_SHARE@", REPO))
    return out


def snippet_display_lines(gui):
    return snippet_lines(gui, "DISPLAY")


class Run:
    def __init__(self):
        self.driver = {}
        self.result = None
        self.shot = None
        self.log = ""
        self.results = None
        self.run = None
        self.elapsed_s = 0.0


def load_runner():
    loader = importlib.machinery.SourceFileLoader("run_circle_test", RUNNER)
    spec = importlib.util.spec_from_loader("run_circle_test", loader)
    mod = importlib.util.module_from_spec(spec)
    loader.exec_module(mod)
    return mod


def free_display():
    for n in range(117, 160):
        if not os.path.exists("/tmp/.X11-unix/X%d" % n) and not os.path.exists("/tmp/.X%d-lock" % n):
            return n
    raise RuntimeError("no free X display number")


def kill_leftovers(markers):
    """SIGKILL, by pid, every process whose command line names one of our unique run folders."""
    killed = []
    for pid in os.listdir("/proc"):
        if not pid.isdigit() or int(pid) == os.getpid():
            continue
        try:
            with open("/proc/%s/cmdline" % pid, "rb") as f:
                cmd = f.read().replace(b"\0", b" ").decode("utf-8", "replace")
        except OSError:
            continue
        try:
            cwd = os.readlink("/proc/%s/cwd" % pid)
        except OSError:
            cwd = ""
        # the command line names the run, or it runs in it (rtapi_app, setuid, started by halcmd there)
        if any(m in cmd or cwd == m or cwd.startswith(m + "/") for m in markers):
            try:
                os.kill(int(pid), signal.SIGKILL)
                killed.append("%s %s" % (pid, cmd[:80]))
            except OSError:
                pass
    return killed


def descendants(root_pid):
    """{pid: comm} of every process below root_pid."""
    children = {}
    for pid in os.listdir("/proc"):
        if not pid.isdigit():
            continue
        try:
            with open("/proc/%s/stat" % pid) as f:
                st = f.read()
        except OSError:
            continue
        comm = st[st.index("(") + 1:st.rindex(")")]
        ppid = int(st[st.rindex(")") + 2:].split()[1])
        children.setdefault(ppid, []).append((int(pid), comm))
    out, todo = {}, [root_pid]
    while todo:
        p = todo.pop()
        for c, comm in children.get(p, []):
            out[c] = comm
            todo.append(c)
    return out


def cmdline(pid):
    try:
        with open("/proc/%d/cmdline" % pid, "rb") as f:
            return f.read().replace(b"\0", b" ").decode("utf-8", "replace")
    except OSError:
        return ""


def stop_gui(lc_pid, gui):
    procs = descendants(lc_pid)
    tab = [p for p in procs if "circdiag-panel" in cmdline(p) and procs[p] in ("qtvcp", "python3", "circdiag_embed")]
    main = [p for p, comm in procs.items() if p not in tab and comm == GUIS[gui]["gui_comm"]]
    said = "tab %s, GUI %s (%s)" % (tab, main, ", ".join("%d %s" % (p, c) for p, c in sorted(procs.items())))
    for group in (tab, main):
        for pid in group:
            try:
                os.kill(pid, signal.SIGTERM)
            except OSError:
                pass
        t0 = time.time()
        while time.time() - t0 < 10 and any(os.path.exists("/proc/%d" % p) and
                                            not open("/proc/%d/stat" % p).read().split(") ")[1].startswith("Z")
                                            for p in group if os.path.exists("/proc/%d/stat" % p)):
            time.sleep(0.2)
    return said


def patch_ini(path, gui, run):
    spec = GUIS[gui]
    with open(path) as f:
        lines = f.read().splitlines()
    out = []
    # Probe Basic: the snippet's [CIRCDIAG] keys that concern the GUI replace the sim machine's
    circdiag_keys = [x for x in snippet_lines(gui, "CIRCDIAG") if x.split()[0] in ("PANEL_PATH", "PROGRAM_IDLE_SIGNAL")] \
        if gui == "probe_basic" else []
    replaced = {x.split()[0] for x in circdiag_keys}
    lines = [x for x in lines if not (x.split() and x.split()[0] in replaced)]
    for ln in lines:
        if ln.strip().startswith("DISPLAY = "):
            out.append("DISPLAY = " + spec["display"])
            out += snippet_display_lines(gui)
            if gui == "probe_basic":
                out += PROBE_BASIC_DISPLAY
            continue
        out.append(ln)
        if ln.strip() == "[HAL]":
            if "POSTGUI_HALFILE" in open(snippet_path(gui)).read().split("[HAL]", 1)[-1].split("[", 1)[0]:
                out.append("POSTGUI_HALFILE = %s" % os.path.join(run, "circdiag_postgui.hal"))
            if gui == "probe_basic":  # TWOPASS as the snippet says; Probe Basic's post-GUI file
                out += snippet_lines(gui, "HAL")
                out.append("POSTGUI_HALFILE = probe_basic_postgui.hal")
        if ln.strip() == "[CIRCDIAG]":
            out += circdiag_keys
    with open(path, "w") as f:
        f.write("\n".join(out) + "\n")


def prepare_probe_basic(run, log):
    """Probe Basic's files in the run folder: its config's custom_config.yml and post-GUI HAL file,
    and circdiag's tab COPIED into user_tabs/ (a copy, as users install it: it must find its package
    through [CIRCDIAG]PANEL_PATH). Returns the folders to put first on PATH (the launcher's)."""
    tree = probe_basic_tree.prepare(REPO, log)
    cfg = probe_basic_tree.config_dir(tree)
    shutil.copy(os.path.join(cfg, "custom_config.yml"), run)
    with open(os.path.join(cfg, "hallib", "probe_basic_postgui.hal")) as f:
        postgui = f.read()
    # the file's own instruction ("Set line below for actual spindle readout from your hal file"):
    # LinuxCNC's sim_spindle_encoder.hal writes spindle-rpm-filtered itself (no scale_to_rpm here)
    postgui = postgui.replace("net spindle-rpm-filtered scale_to_rpm.out  =>", "net spindle-rpm-filtered =>")
    with open(os.path.join(run, "probe_basic_postgui.hal"), "w") as f:
        f.write(postgui)
    shutil.copytree(os.path.join(REPO, "ui-panel", "probe_basic", "circdiag"), os.path.join(run, "user_tabs", "circdiag"),
                    ignore=shutil.ignore_patterns("__pycache__"))
    return [os.path.dirname(probe_basic_tree.launcher(tree))]


def take_lock(mod, wait_s):
    lockf = open(mod.LOCK_PATH, "a")
    try:
        os.chmod(mod.LOCK_PATH, 0o666)
    except OSError:
        pass

    def lock_timeout(_signum, _frame):
        raise TimeoutError()
    old = signal.signal(signal.SIGALRM, lock_timeout)
    signal.alarm(int(wait_s))
    try:
        fcntl.flock(lockf, fcntl.LOCK_EX)
    except TimeoutError:
        lockf.close()
        return None
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)
    return lockf


def run_gui(gui, build, inject="backlash_x=8,squareness=20", radius=30.0, feed=3000.0, timeout=240.0,
            lock_wait=200.0, results=None, log=print):
    """Start GUI on the sim machine, let the driver run the test from the tab, stop. Returns a Run."""
    t0 = time.time()
    r = Run()
    mod = load_runner()
    build = os.path.abspath(build) if build else None
    mod.ensure_modules(build, check_only=True)  # can it be done (root, a build)? Installed under the lock
    user = mod.hal_user()
    held = os.environ.get("CIRCDIAG_HAL_LOCK_HELD")
    lockf = None
    if not held:
        log("waiting for %s ..." % mod.LOCK_PATH)
        lockf = take_lock(mod, lock_wait)
        if lockf is None:
            raise RuntimeError("another HAL test held %s for %.0f s" % (mod.LOCK_PATH, lock_wait))
        log("got the lock after %.0f s" % (time.time() - t0))
    # this build's realtime modules, installed while the lock is held (as
    # run-circle-test's run_once does): another checkout's runner waiting for
    # the lock cannot put its own build in between
    t_locked = time.time()
    xvfb = lc = drv = None
    logf = None
    try:
        mod.ensure_modules(build)
        for _ in range(60):
            if not mod.hal_running():
                break
            time.sleep(1)
        else:
            raise RuntimeError("another HAL/LinuxCNC instance keeps running (rtapi_app or /tmp/linuxcnc.lock)")
        r.results = results or tempfile.mkdtemp(prefix="circdiag-%s-results-" % gui)
        if not results:
            os.chmod(r.results, 0o755)
        ns = argparse.Namespace(
            inject=inject, radius=radius, feed=feed, cx=0.0, cy=0.0, ui="axis", circularity_um=None,
            max_age_s=None, effects=None, effect_max=None, depth=None, measured_by=None, source="load",
            lag_ms=10.0, noise=0.2, seed=1, build=build,
            ini_set=["TEST_RADIUS_MM=%g" % radius, "TEST_FEED_MM_MIN=%g" % feed])
        ns.effects_injected = mod.parse_inject(inject)
        if user is not None:
            os.chown(r.results, user.pw_uid, user.pw_gid)
        run = r.run = mod.prepare_run_dir(ns, build, user, r.results)
        ini = os.path.join(run, "circdiag_sim.ini")
        patch_ini(ini, gui, run)
        shutil.copy(POSTGUI, run)
        shutil.copy(os.path.join(HERE, "gui_driver.py"), run)
        extra_path = []
        if gui == "probe_basic":
            extra_path = prepare_probe_basic(run, log)
        home = os.path.join(run, "home")
        os.makedirs(home, exist_ok=True)
        snapshot = os.path.join(run, "snapshot.json")
        r.shot = os.path.join(run, "%s-tab.png" % gui)
        driver_out = os.path.join(run, "driver.json")
        if user is not None:
            for root, dirs, files in os.walk(run):
                for n in dirs + files:
                    os.chown(os.path.join(root, n), user.pw_uid, user.pw_gid)
        disp = free_display()
        env = {"DISPLAY": ":%d" % disp, "HOME": home,
               "PATH": ":".join(extra_path + [os.environ.get("PATH", "/usr/bin:/bin")]),
               "CIRCDIAG_PANEL_SNAPSHOT": snapshot, "CIRCDIAG_SHOT": r.shot, "CIRCDIAG_DRIVER_OUT": driver_out,
               "QT_QPA_PLATFORM": "xcb", "XDG_RUNTIME_DIR": home, "CIRCDIAG_GUI": gui,
               "CIRCDIAG_PANEL_TEST_CONTROL": os.path.join(run, "control.txt"), "CIRCDIAG_INI": ini}
        log_path = os.path.join(run, "linuxcnc.log")
        logf = open(log_path, "w")
        xvfb = subprocess.Popen(["Xvfb", ":%d" % disp, "-screen", "0", GUIS[gui]["screen"], "-nolisten", "tcp"],
                                stdout=logf, stderr=logf, start_new_session=True)
        for _ in range(50):  # the X socket appears when Xvfb is ready
            if os.path.exists("/tmp/.X11-unix/X%d" % disp):
                break
            time.sleep(0.1)
        full_env = dict(os.environ, **env)
        launch = ["linuxcnc", ini]
        if shutil.which("script"):  # a terminal keeps LinuxCNC's log (docs: linuxcnc-here)
            launch = ["script", "-qec", " ".join(launch), "/dev/null"]
        lc = subprocess.Popen(mod.as_user(launch, user, env), cwd=run, stdout=logf,
                              stderr=subprocess.STDOUT, env=full_env, start_new_session=True)
        drv = subprocess.Popen(mod.as_user(["/usr/bin/python3", os.path.join(run, "gui_driver.py")], user, env),
                               cwd=run, stdout=logf, stderr=logf, env=full_env, start_new_session=True)
        deadline = t_locked + timeout
        while time.time() < deadline and drv.poll() is None and lc.poll() is None:
            time.sleep(0.5)
        if drv.poll() is None:
            log("the driver did not finish (LinuxCNC %s)" % ("ended" if lc.poll() is not None else "still up"))
        # stop the tab, then the GUI, by their pids; LinuxCNC then shuts down by itself
        # (a GUI that dies leaves its embedded tab running, and HAL cannot unload)
        t_stop = time.time()
        log("stopping %s: %s" % (gui, stop_gui(lc.pid, gui)))
        try:
            lc.wait(timeout=30.0)
            log("LinuxCNC ended %.1f s after the GUI was asked to quit" % (time.time() - t_stop))
        except subprocess.TimeoutExpired:
            log("LinuxCNC did not end after the GUI was asked to quit")
            os.killpg(lc.pid, signal.SIGTERM)
            try:
                lc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                os.killpg(lc.pid, signal.SIGKILL)
                lc.wait()
    finally:
        for proc in (drv, lc):
            if proc is not None and proc.poll() is None:
                try:
                    os.killpg(proc.pid, signal.SIGTERM)
                    proc.wait(timeout=15)
                except (OSError, subprocess.TimeoutExpired):
                    pass
        if r.run:
            left = kill_leftovers([r.run, r.results])
            if left:
                log("killed leftovers of this run: %s" % "; ".join(left))
        if mod.hal_running():
            mod.cleanup_hal(user, logf or subprocess.DEVNULL)
            if r.run:
                left = kill_leftovers([r.run])
                if left:
                    log("killed what halrun -U left of this run: %s" % "; ".join(left))
        if xvfb is not None:
            os.killpg(xvfb.pid, signal.SIGTERM)
            xvfb.wait()
        if logf:
            logf.close()
        if lockf:
            lockf.close()
    try:
        with open(os.path.join(r.run, "driver.json")) as f:
            r.driver = json.load(f)
    except (OSError, ValueError):
        r.driver = {}
    try:
        with open(os.path.join(r.results, "latest.json")) as f:
            r.result = json.load(f)
    except (OSError, ValueError):
        r.result = None
    with open(os.path.join(r.run, "linuxcnc.log"), errors="replace") as f:
        r.log = f.read()
    r.elapsed_s = time.time() - t_locked  # the GUI run itself, without the wait for the lock
    return r


def cleanup(r):
    for d in (r.run, r.results):
        if d:
            shutil.rmtree(d, ignore_errors=True)


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("gui", choices=sorted(GUIS))
    ap.add_argument("--build", default=os.path.join(REPO, "build"))
    a = ap.parse_args()
    res = run_gui(a.gui, a.build)
    print(json.dumps(res.driver, indent=1)[:3000])
    print("run:", res.run, "results:", res.results, "shot:", res.shot, "%.0f s" % res.elapsed_s)
    sys.exit(0)
