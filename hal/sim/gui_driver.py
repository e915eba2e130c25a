#!/usr/bin/python3
"""The operator, for the GUI tests (hal/sim/gui_harness.py starts it as the HAL user).

On $DISPLAY, inside the LinuxCNC session of $CIRCDIAG_INI: waits for the
tab's first snapshot ($CIRCDIAG_PANEL_SNAPSHOT: the GUI and the tab are up),
resets E-stop, switches on, homes, waits for the tab's HAL component, raises
the tab ($CIRCDIAG_GUI says how), presses "run test" through the pin
circdiag-panel.run-test, answers the question with the tab's real Yes
button ($CIRCDIAG_PANEL_TEST_CONTROL), waits for the program's end and the
new result in the tab, reads the pins and the tab's widgets, takes a
screenshot ($CIRCDIAG_SHOT) and writes everything to $CIRCDIAG_DRIVER_OUT.

Probe Basic (the tab lives in Probe Basic's own process, no HAL component of
its own): the tab's first reading of the pins is kept ("first"), the tab is
raised by a real click on its title in Probe Basic's tab bar (where the panel
says it is), "run test" is the tab's own button, and after the result the
Model tab's "add" on the best suggestion refits before the screenshot;
Probe Basic is ended with File > Exit (ctrl+q), as it ignores SIGTERM.
"""
import json
import os
import subprocess
import sys
import time

import hal
import linuxcnc

out = {"steps": []}
SNAP = os.environ["CIRCDIAG_PANEL_SNAPSHOT"]
GUI = os.environ.get("CIRCDIAG_GUI", "")


def note(*a):
    out["steps"].append(" ".join(str(x) for x in a))
    print("driver:", *a, file=sys.stderr, flush=True)


def snap():
    try:
        with open(SNAP) as f:
            return json.load(f)
    except (OSError, ValueError):
        return None


def wait(cond, what, timeout):
    t0 = time.time()
    while time.time() - t0 < timeout:
        try:
            if cond():
                return True
        except Exception:
            pass
        time.sleep(0.2)
    note("timeout:", what)
    return False


_ctl_n = [0]


def ctl(cmd):
    _ctl_n[0] += 1
    with open(os.environ["CIRCDIAG_PANEL_TEST_CONTROL"], "a") as f:
        f.write("%d %s\n" % (_ctl_n[0], cmd))


def xdo(*args):
    return subprocess.run(["xdotool"] + list(args), capture_output=True, text=True, timeout=10)


def panel_pid():
    """The pid of the tab's process, from HAL's component list."""
    r = subprocess.run(["halcmd", "show", "comp", "circdiag-panel"], capture_output=True, text=True, timeout=10)
    for ln in r.stdout.splitlines():
        f = ln.split()
        if len(f) >= 4 and f[2] == "circdiag-panel" and f[3].isdigit():
            return int(f[3])
    return None


def panel_viewable():
    """A window of the tab's process is viewable on the screen (its page is the one shown).
    Probe Basic's tab lives in Probe Basic's own window: the panel says whether it is shown."""
    if GUI == "probe_basic":
        return bool((snap() or {}).get("on_screen"))
    pid = panel_pid()
    if pid is None:
        return False
    return bool(xdo("search", "--onlyvisible", "--pid", str(pid)).stdout.split())


def windows():
    """name -> (x, y, width, height) of the viewable windows."""
    out = {}
    for wid in xdo("search", "--onlyvisible", "--name", ".").stdout.split():
        name = xdo("getwindowname", wid).stdout.strip()
        g = dict(ln.split("=", 1) for ln in xdo("getwindowgeometry", "--shell", wid).stdout.split())
        out[name] = tuple(int(g.get(k, 0)) for k in ("X", "Y", "WIDTH", "HEIGHT"))
    return out


# QtDragon 2.9's USER button (main button bar, right of UTILS) in its 1280x768 window
QTDRAGON_USER_BUTTON = (821, 24)
# gmoccapy 3.4.1's user tabs button (right column, the last above the exit button) and its exit
# button (bottom right) in its 980x750 window
GMOCCAPY_USER_TABS_BUTTON = (930, 568)
GMOCCAPY_EXIT_BUTTON = (930, 719)


def quit_gui():
    """gmoccapy ends on its exit button, which it enables in E-stop (SIGTERM does not end it);
    Probe Basic on File > Exit (ctrl+q; SIGTERM does not end it either)."""
    if GUI == "probe_basic":
        for _ in range(5):
            wid = xdo("search", "--onlyvisible", "--name", "Probe Basic").stdout.split()
            if not wid:
                return
            xdo("windowactivate", "--sync", wid[0])
            xdo("windowfocus", "--sync", wid[0])
            xdo("key", "ctrl+q")
            if wait(lambda: not xdo("search", "--onlyvisible", "--name", "Probe Basic").stdout.split(),
                    "Probe Basic closed", 8):
                return
        return
    if GUI != "gmoccapy":
        return  # qtvcp ends on SIGTERM (the harness sends it)
    c = linuxcnc.command()
    c.state(linuxcnc.STATE_ESTOP)
    c.wait_complete(5)
    s = linuxcnc.stat()
    wait(lambda: (s.poll(), s.task_state == linuxcnc.STATE_ESTOP)[1], "E-stop", 5)
    for _ in range(5):
        wins = {n: g for n, g in windows().items() if "gmoccapy" in n.lower()}
        if not wins:
            return
        click(next(iter(wins.values())), GMOCCAPY_EXIT_BUTTON)
        if wait(lambda: not any("gmoccapy" in n.lower() for n in windows()), "gmoccapy closed", 3):
            return


def click(window, at):
    xdo("mousemove", str(window[0] + at[0]), str(window[1] + at[1]),
        "sleep", "0.3", "mousedown", "1", "sleep", "0.1", "mouseup", "1")


def raise_tab():
    """Bring the circle test tab to the front, as an operator would."""
    wins = windows()
    out["windows"] = wins
    if GUI == "qtdragon":
        # the USER button of QtDragon's main button bar shows the embedded tab: a real click
        main = next((g for n, g in wins.items() if "qtdragon" in n.lower()), (0, 0, 1280, 768))
        for _ in range(3):
            click(main, QTDRAGON_USER_BUTTON)
            if wait(panel_viewable, "tab shown after USER", 5):
                return True
        return False
    if GUI == "gmoccapy":
        # the user tabs button shows gmoccapy's ntb_user_tabs page: a real click
        main = next((g for n, g in wins.items() if "gmoccapy" in n.lower()), (0, 0, 980, 750))
        for _ in range(3):
            click(main, GMOCCAPY_USER_TABS_BUTTON)
            if wait(panel_viewable, "tab shown after user tabs", 5):
                return True
        return False
    if GUI == "probe_basic":
        # the "circle test" tab of Probe Basic's main tab bar (after STATUS): a real click on it
        for _ in range(3):
            at = (snap() or {}).get("host_tab") or {}
            out["host_tab"] = at
            if "x" not in at:
                wait(lambda: "x" in ((snap() or {}).get("host_tab") or {}), "tab position", 3)
                continue
            click((0, 0), (at["x"], at["y"]))
            if wait(panel_viewable, "tab shown after a click on its title", 5):
                return True
        return False
    return wait(panel_viewable, "tab viewable", 5)


def refit_in_model_tab():
    """The Model tab, "add" on the best suggestion: the panel refits the new result (circdiag fit)."""
    ctl("tab Model")
    wait(lambda: (snap() or {}).get("side_tab") == "Model", "Model tab shown", 5)
    sugg = (snap() or {}).get("suggestions") or []
    out["suggestions"] = sugg
    if not sugg:
        note("no suggestion to add")
        return
    ctl("click add_%s" % sugg[0][0])
    ok = wait(lambda: "→" in ((snap() or {}).get("before_after") or "") and
              sugg[0][0] in ((snap() or {}).get("selected_effects") or []), "refit done", 60)
    note("refit with", sugg[0][0], ok)
    # the panel's event loop has drawn the refit once it answers one more control line
    t = os.path.getmtime(SNAP)
    ctl("tab Model")
    wait(lambda: os.path.getmtime(SNAP) > t, "panel answered after the refit", 5)


def main():
    t0 = time.time()
    ok = wait(lambda: snap() is not None, "the tab's first snapshot (GUI up)", 150)
    note("GUI and tab up", ok, "after %.1f s" % (time.time() - t0))
    s, err = None, None
    for _ in range(50):
        try:
            s = linuxcnc.stat()
            s.poll()
            break
        except Exception as ex:
            s, err = None, ex
            time.sleep(0.2)
    if s is None:
        raise RuntimeError("linuxcnc.stat(): %s" % err)
    if GUI == "probe_basic":  # the tab with the pins read once: what it says about the stored result
        wait(lambda: (snap() or {}).get("pins") is not None, "the tab read the pins", 10)
        out["first"] = snap()
    c = linuxcnc.command()
    h = hal.component("circdiag-gui-test")
    h.ready()
    # the GUI's own HAL component ready = the GUI has finished its start (gmoccapy sets E-stop while it starts)
    gui_comp = {"gmoccapy": "gmoccapy", "qtdragon": "qtdragon", "probe_basic": "qtpyvcp"}.get(GUI)
    if gui_comp:
        ok = wait(lambda: hal.component_exists(gui_comp) and hal.component_is_ready(gui_comp), "GUI's HAL component", 60)
        note("GUI's HAL component ready", ok)
    for _ in range(5):
        c.state(linuxcnc.STATE_ESTOP_RESET)
        c.state(linuxcnc.STATE_ON)
        c.wait_complete(5)
        if wait(lambda: (s.poll(), s.task_state == linuxcnc.STATE_ON)[1], "machine on", 3):
            break
    note("machine on", s.task_state == linuxcnc.STATE_ON)
    c.mode(linuxcnc.MODE_MANUAL)
    c.wait_complete(5)
    c.home(-1)
    ok = wait(lambda: (s.poll(), all(s.homed[:s.joints]))[1], "homed", 60)
    note("homed", ok)
    if GUI != "probe_basic":  # Probe Basic's tab has no HAL component of its own (it reads circle-diag.*)
        ok = wait(lambda: hal.component_exists("circdiag-panel") and hal.component_is_ready("circdiag-panel"),
                  "tab's HAL component ready", 30)
        note("tab ready", ok)
    out["tab_shown"] = raise_tab()
    note("tab raised", out["tab_shown"])
    before = snap() or {}
    out["before"] = before
    n0 = len(before.get("dialogs") or [])
    if GUI == "probe_basic":  # no pin: the tab's real "Run circle test" button
        ctl("tab Run test")
        ctl("click run_test_button")
        ok = wait(lambda: ((snap() or {}).get("dialog_open") or {}).get("visible"), "run question shown", 20)
    else:
        subprocess.run(["halcmd", "setp", "circdiag-panel.run-test", "1"])
        ok = wait(lambda: ((snap() or {}).get("dialog_open") or {}).get("visible"), "run question shown", 20)
        subprocess.run(["halcmd", "setp", "circdiag-panel.run-test", "0"])
    out["question"] = (snap() or {}).get("dialog_open")
    subprocess.run(["import", "-window", "root", os.environ["CIRCDIAG_SHOT"].replace(".png", "-question.png")],
                   capture_output=True)
    ctl("answer yes")
    wait(lambda: len((snap() or {}).get("dialogs") or []) > n0, "question answered", 10)
    ok = wait(lambda: (s.poll(), s.interp_state != linuxcnc.INTERP_IDLE)[1], "program running", 20)
    out["running_file"] = s.file
    note("program running", ok, s.file)
    ok = wait(lambda: (s.poll(), s.interp_state == linuxcnc.INTERP_IDLE and s.queue == 0)[1], "program end", 120)
    note("program ended", ok)

    def shown():
        sn = snap() or {}
        return sn.get("result_file") and sn.get("result_file") != before.get("result_file") \
            and sn.get("freshness") == "NEW RESULT"
    ok = wait(shown, "new result in the tab", 60)
    note("result shown", ok)
    # the verdict follows the pins, polled every second: wait until it agrees with them
    wait(lambda: ((snap() or {}).get("verdict") == ("OK" if hal.get_value("circle-diag.ok") else "NOT OK")),
         "verdict follows circle-diag.ok", 10)
    # QtDragon shows its MAIN page while a program runs: back to the tab, as the operator would
    if not panel_viewable():
        out["tab_raised_again"] = raise_tab()
        time.sleep(1.0)
    if GUI == "probe_basic":
        refit_in_model_tab()
    out["pins"] = {n: hal.get_value("circle-diag." + n) for n in ("ok", "fault-code", "circularity-um", "tests")}
    out["after"] = snap()
    out["tab_shown_at_shot"] = panel_viewable()
    r = subprocess.run(["import", "-window", "root", os.environ["CIRCDIAG_SHOT"]], capture_output=True, text=True)
    note("screenshot rc", r.returncode, r.stderr.strip()[:200])


if __name__ == "__main__":
    try:
        main()
    except Exception as ex:
        import traceback
        out["error"] = traceback.format_exc()
        note("error", ex)
    finally:
        with open(os.environ["CIRCDIAG_DRIVER_OUT"], "w") as f:
            json.dump(out, f, indent=1)
        try:
            quit_gui()
        except Exception as ex:
            print("driver: quit:", ex, file=sys.stderr)
