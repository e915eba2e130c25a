#!/usr/bin/python3
"""The real AXIS with circdiag's tab, under Xvfb, on the simulated machine.

Prepares the simulated machine of hal/sim (through hal/sim/run-circle-test's
own functions: modules, HAL user, run folder with the injected errors),
adds the tab to its AXIS INI exactly as ui-panel/axis/axis.ini-snippet says
(EMBED_TAB_NAME/COMMAND with qtvcp, POSTGUI_HALFILE), starts LinuxCNC with
AXIS on a private Xvfb, and a driver (as the HAL user) that:

  - resets E-stop, switches on, homes (like an operator),
  - waits for the tab's HAL component, raises the tab,
  - presses "run test" through the tab's pin circdiag-panel.run-test (the
    panel then runs nc/circle_test.ngc through the linuxcnc module),
  - waits until the tab's widgets show the new result, takes a screenshot
    (ImageMagick `import -window root`) and quits AXIS.

Then it checks, from the values read back from the tab's widgets (the panel
writes them to $CIRCDIAG_PANEL_SNAPSHOT): the result shown is the one the
analyser wrote (latest.json), the circularity matches it and the
circle-diag.circularity-um pin, the verdict matches circle-diag.ok, the
effects include the injected backlash, the polar plot has the traces.

  test_axis_tab.py --build BUILD [--artifacts DIR] [--inject ...]

Uses /tmp/circdiag-hal.lock and refuses to start while another HAL runs.
"""
import argparse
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
sys.path.insert(0, os.path.join(REPO, "hal", "sim"))
from gui_harness import free_display, kill_leftovers, load_runner, take_lock  # noqa: E402  (the GUI tests' shared harness)
sys.path.insert(0, HERE)
from panel_checks import arc_coverage, joint_table_mismatches  # noqa: E402
FAILS = []
TEST_CX, TEST_CY = 10.0, -5.0   # the INI's test centre ([CIRCDIAG]TEST_CENTRE_X_MM/Y_MM), work coordinates
ZX_CENTRE, ZX_ARC = [20.0, 10.0], [-20.0, 220.0]   # the ZX arc set in the tab: centre Z, X; start, length (deg)

DRIVER = r'''
import json, os, subprocess, sys, time
import hal, linuxcnc
out = {"steps": []}
snap_path = os.environ["CIRCDIAG_PANEL_SNAPSHOT"]
def note(*a):
    out["steps"].append(" ".join(str(x) for x in a)); print("driver:", *a, file=sys.stderr, flush=True)
def snap():
    try:
        with open(snap_path) as f: return json.load(f)
    except Exception: return None
def wait(cond, what, timeout):
    t0 = time.time()
    while time.time() - t0 < timeout:
        try:
            if cond(): return True
        except Exception: pass
        time.sleep(0.2)
    note("timeout:", what); return False
try:
    # Touch neither NML nor HAL before LinuxCNC is up (an early client can create the shared
    # memory itself and spoil the start): the tab's first snapshot says AXIS and HAL are up.
    t0 = time.time()
    ok = wait(lambda: snap() is not None, "the tab's first snapshot (AXIS up)", 150)
    note("AXIS and the tab up", ok, "after %.1f s" % (time.time() - t0))
    s = None
    for _ in range(50):
        try:
            s = linuxcnc.stat(); s.poll(); break
        except Exception as ex:
            s = None; err = ex; time.sleep(0.2)
    if s is None:
        raise RuntimeError("linuxcnc.stat(): %s" % err)
    c = linuxcnc.command()
    h = hal.component("circdiag-axis-test"); h.ready()
    c.state(linuxcnc.STATE_ESTOP_RESET); c.state(linuxcnc.STATE_ON); c.wait_complete(5)
    c.mode(linuxcnc.MODE_MANUAL); c.wait_complete(5); c.home(-1)
    ok = wait(lambda: (s.poll(), all(s.homed[:s.joints]))[1], "homed", 60)
    note("homed", ok)
    ok = wait(lambda: hal.component_exists("circdiag-panel") and hal.component_is_ready("circdiag-panel"),
              "tab's HAL component ready", 30)
    note("tab ready", ok)
    time.sleep(2.0)
    ctl_path = os.environ["CIRCDIAG_PANEL_TEST_CONTROL"]
    ctl_n = [0]
    def ctl(cmd):
        ctl_n[0] += 1
        with open(ctl_path, "a") as f: f.write("%d %s\n" % (ctl_n[0], cmd))
    def pulse():
        subprocess.run(["halcmd", "setp", "circdiag-panel.run-test", "1"]); time.sleep(1.5)
        subprocess.run(["halcmd", "setp", "circdiag-panel.run-test", "0"]); time.sleep(1.2)
    def machine():
        s.poll()
        return {"file": s.file, "pos": list(s.actual_position[:3]), "interp_idle": s.interp_state == linuxcnc.INTERP_IDLE,
                "queue": s.queue, "feedrate": s.feedrate}
    def ndialogs():
        return len((snap() or {}).get("dialogs") or [])
    def dialog_visible():
        d = (snap() or {}).get("dialog_open")
        return d if d and d.get("visible") else None
    def shoot(name):
        subprocess.run(["import", "-window", "root", os.path.join(os.path.dirname(os.environ["CIRCDIAG_SHOT"]), name)],
                       capture_output=True)
    before = snap() or {}
    out["before"] = before
    out["m0"] = machine()
    note("loaded program", out["m0"]["file"], "spins", before.get("spins"))
    # 1. feed override 50 %: refused, nothing asked, nothing moves
    # the feed override set through AXIS's own slider (Tk send, like axis-remote): AXIS's slider
    # sends its value back to LinuxCNC, so a c.feedrate() from here would be overwritten
    import tkinter
    tk = tkinter.Tk(); tk.withdraw()
    def axis_feed(pct):
        try:
            tk.tk.call("send", "axis", "set feedrate %d; set_feedrate %d" % (pct, pct))
        except Exception as ex:
            note("send axis set_feedrate failed:", ex); c.feedrate(pct / 100.0)
    axis_feed(50); wait(lambda: abs(machine()["feedrate"] - 0.5) < 1e-6, "feed override 50 %", 5)
    pulse()
    wait(lambda: ((snap() or {}).get("run_state") or {}).get("refused") == "feed-override", "refused at 50 %", 10)
    time.sleep(1.0)
    out["fo"] = {"run_state": (snap() or {}).get("run_state"), "dialogs": ndialogs(), "m": machine()}
    note("feed override 50 %:", out["fo"]["run_state"])
    # back to 100 % (and staying there)
    def fo_100():
        if abs(machine()["feedrate"] - 1.0) > 1e-6:
            axis_feed(100); time.sleep(1.5); return False
        time.sleep(1.5)
        return abs(machine()["feedrate"] - 1.0) < 1e-6
    ok = wait(fo_100, "feed override 100 %", 20)
    note("feed override back to", machine()["feedrate"], ok)
    ctl("tab Run test"); time.sleep(1.5)
    # 2. the question, answered No with a real key press (xdotool, Escape = No), else by the test hook
    n0 = ndialogs()
    pulse()
    ok = wait(dialog_visible, "run question shown", 20)
    out["run_question"] = dialog_visible()
    shoot("axis-run-question.png")
    r = subprocess.run(["xdotool", "search", "--name", "circdiag: run the circle test"], capture_output=True, text=True)
    wids = r.stdout.split()
    how = "none"
    if wids:
        subprocess.run(["xdotool", "windowfocus", "--sync", wids[-1]], capture_output=True, timeout=5)
        subprocess.run(["xdotool", "key", "--clearmodifiers", "Escape"], capture_output=True, timeout=5)
        if wait(lambda: ndialogs() > n0, "question closed by the Escape key", 5):
            how = "xdotool Escape"
    if how == "none":
        ctl("answer no")
        if wait(lambda: ndialogs() > n0, "question answered No by the hook", 10):
            how = "test hook"
    note("run question answered No by", how, "windows", wids)
    time.sleep(2.0)
    out["no"] = {"how": how, "run_state": (snap() or {}).get("run_state"), "m": machine(),
                 "dialog": ((snap() or {}).get("dialogs") or [None])[-1]}
    ctl("tab Result")
    # 3. asked again, Yes: the test runs
    n0 = ndialogs()
    pulse()
    wait(dialog_visible, "run question shown again", 20)
    ctl("answer yes")
    ok = wait(lambda: "started" in (snap() or {}).get("run_message", ""), "panel started the test", 20)
    note("run message:", (snap() or {}).get("run_message"))
    ok = wait(lambda: (s.poll(), s.interp_state != linuxcnc.INTERP_IDLE)[1], "program running", 10)
    out["running_file"] = s.file
    ok = wait(lambda: (s.poll(), s.interp_state == linuxcnc.INTERP_IDLE and s.queue == 0)[1], "program end", 180)
    note("program ended", ok)
    def shown():
        sn = snap() or {}
        return sn.get("result_file") and sn.get("result_file") != before.get("result_file") \
            and sn.get("freshness") == "NEW RESULT"
    ok = wait(shown, "new result in the tab", 60)
    note("result shown", ok)
    time.sleep(2.5)   # let the verdict follow the pins (polled every second)
    out["pins"] = {n: hal.get_value("circle-diag." + n) for n in ("ok", "fault-code", "circularity-um", "tests")}
    out["after"] = snap()
    out["latest_xy"] = os.path.realpath(os.path.join(os.environ["CIRCDIAG_TEST_RESULTS"], "latest.json"))
    r = subprocess.run(["import", "-window", "root", os.environ["CIRCDIAG_SHOT"]], capture_output=True, text=True)
    note("screenshot rc", r.returncode, r.stderr.strip()[:200])
    wait(lambda: machine()["file"] == out["m0"]["file"], "the operator's program reopened", 15)
    out["m_after"] = machine()
    # 4. compensate: the dry run asked about; No writes nothing, Yes a new INI beside
    ini_dir = os.path.dirname(os.environ["CIRCDIAG_INI"])
    def inis():
        return sorted(n for n in os.listdir(ini_dir) if n.endswith(".ini"))
    out["inis0"] = inis()
    for answer in ("no", "yes"):
        n0 = ndialogs()
        ctl("click compensate_button")
        wait(dialog_visible, "compensate question shown", 30)
        out["comp_question_" + answer] = dialog_visible()
        if answer == "no":
            shoot("axis-compensate-question.png")
        ctl("answer " + answer)
        wait(lambda: ndialogs() > n0, "compensate question answered", 10)
        if answer == "yes":
            wait(lambda: ((snap() or {}).get("compensate_state") or {}).get("written"), "compensation written", 30)
        else:
            time.sleep(3.0)
        out["comp_" + answer] = {"state": (snap() or {}).get("compensate_state"), "inis": inis()}
        note("compensate", answer, out["comp_" + answer]["inis"])
    # 5. a ZX arc chosen in the tab (plane selector, arc), run from it: the ballbar's vertical test
    ctl("tab Run test")
    zx = json.loads(os.environ["CIRCDIAG_ZX"])
    for cmd in ("set plane_combo ZX", "set arc_check 1", "set arc_start_spin %r" % zx["arc"][0],
                "set arc_length_spin %r" % zx["arc"][1], "set centre_x_spin %r" % zx["centre"][0],
                "set centre_y_spin %r" % zx["centre"][1]):
        ctl(cmd)
    wait(lambda: (snap() or {}).get("run_plane") == "ZX" and (snap() or {}).get("run_arc"), "ZX arc set", 10)
    prev = (snap() or {}).get("result_file")
    n0 = ndialogs()
    pulse()
    wait(dialog_visible, "ZX run question shown", 20)
    out["zx_question"] = dialog_visible()
    ctl("answer yes")
    wait(lambda: ndialogs() > n0, "ZX question answered", 10)
    ok = wait(lambda: (s.poll(), s.interp_state != linuxcnc.INTERP_IDLE)[1], "ZX program running", 10)
    ok = wait(lambda: (s.poll(), s.interp_state == linuxcnc.INTERP_IDLE and s.queue == 0)[1], "ZX program end", 120)
    note("ZX arc ended", ok, (snap() or {}).get("run_message"))
    ctl("tab Result")
    ok = wait(lambda: (snap() or {}).get("result_file") not in (None, prev) and
              (snap() or {}).get("freshness") == "NEW RESULT", "the ZX result in the tab", 60)
    time.sleep(2.0)   # painted, and the verdict follows the pins
    out["zx_after"] = snap()
    shoot("axis-arc-zx.png")
    def window_at(wid):   # the tab's window on the screen (the embedded window may not know it itself)
        r = subprocess.run(["xwininfo", "-id", str(wid)], capture_output=True, text=True)
        xy = [int(ln.split(":")[1]) for ln in r.stdout.splitlines() if ln.strip().startswith("Absolute upper-left")]
        return xy if len(xy) == 2 else None
    out["zx_window_at"] = window_at(((out["zx_after"] or {}).get("polar_geometry") or {}).get("window_id", 0))
    note("ZX result shown", ok)
    # 6. the series view of the results folder's latest-series.json
    ctl("tab Series")
    wait(lambda: (snap() or {}).get("plot_tab") == "Series", "series view raised", 10)
    time.sleep(1.5)
    out["series_after"] = snap()
    shoot("axis-series.png")
except Exception as ex:
    import traceback; out["error"] = traceback.format_exc(); note("error", ex)
finally:
    with open(os.environ["CIRCDIAG_DRIVER_OUT"], "w") as f: json.dump(out, f, indent=1)
    subprocess.run(["axis-remote", "--quit"])
'''

AXISRC = r'''
# test only: raise the circdiag tab and fill the screen (AXIS exec()s this file)
def _circdiag_raise(tries=[0]):
    tries[0] += 1
    try:
        widgets.right.raise_page("user_0")
    except Exception:
        if tries[0] < 100:
            root_window.after(300, _circdiag_raise)
root_window.geometry("1280x900+0+0")
root_window.after(1500, _circdiag_raise)
'''




def check(cond, what):
    print("%s: %s" % ("PASS" if cond else "FAIL", what), flush=True)
    if not cond:
        FAILS.append(what)
    return cond






def patch_ini(path, run):
    with open(path) as f:
        lines = f.read().splitlines()
    cmd = ("halcmd loadusr -Wn circdiag-panel qtvcp -c circdiag-panel -x {XID} %s"
           % os.path.join(REPO, "ui-panel", "axis", "circdiag_axis.ui"))
    out = []
    for ln in lines:
        out.append(ln)
        if ln.strip() == "[DISPLAY]":
            out += ["EMBED_TAB_NAME = Circle test", "EMBED_TAB_COMMAND = " + cmd,
                    "USER_COMMAND_FILE = %s" % os.path.join(run, "test.axisrc")]
        if ln.strip() == "[HAL]":
            out += ["POSTGUI_HALFILE = %s" % os.path.join(run, "circdiag_postgui.hal")]
    with open(path, "w") as f:
        f.write("\n".join(out) + "\n")


def moved(m0, m):
    return max(abs(a - b) for a, b in zip(m0["pos"], m["pos"])) if m0 and m else None


def check_safety(d, run, ini, ini_text_before, pins, artifacts):
    """Issue 21: the panel cannot surprise the operator or the machine (values from the driver)."""
    before = d.get("before") or {}
    m0 = d.get("m0") or {}
    sp = before.get("spins") or {}
    check(sp == {"radius_mm": 30.0, "feed_mm_min": 3000.0, "cx_mm": TEST_CX, "cy_mm": TEST_CY},
          "the spin boxes show the INI's test (TEST_RADIUS_MM 30, TEST_FEED_MM_MIN 3000, centre %g %g): %s"
          % (TEST_CX, TEST_CY, sp))
    loaded = m0.get("file") or ""
    check(loaded.endswith("circdiag_run.ngc"), "a program is loaded before the test (%s)" % loaded)
    fo = d.get("fo") or {}
    rs = fo.get("run_state") or {}
    mv = moved(m0, fo.get("m"))
    check(rs.get("refused") == "feed-override" and fo.get("dialogs") == 0, "feed override 50 %%: refused "
          "before any question (%s)" % rs.get("message"))
    check(mv is not None and mv < 1e-3 and (fo.get("m") or {}).get("interp_idle") and (fo.get("m") or {}).get("file") == loaded,
          "feed override 50 %%: nothing moved (%.4f mm), program still %s" % (mv if mv is not None else -1,
                                                                              (fo.get("m") or {}).get("file")))
    q = d.get("run_question") or {}
    text = q.get("shown_text") or ""
    check(q.get("visible") and q.get("shown_title") == "circdiag: run the circle test?",
          "the run question appeared in the real GUI (title %r)" % q.get("shown_title"))
    check(os.path.basename(loaded) in text and "R 30 mm" in text and "F 3000 mm/min" in text
          and "centre X %g Y %g" % (TEST_CX, TEST_CY) in text and "G54" in text,
          "the question names the loaded program, R, F, the centre and the coordinates: %r" % text[:400])
    plan = ((d.get("no") or {}).get("run_state") or {}).get("plan") or {}
    bb = plan.get("bbox_machine") or [None] * 4
    start = (m0.get("pos") or [0.0, 0.0])[:2]
    want = [min(TEST_CX - 30, start[0]), min(TEST_CY - 30, start[1]), max(TEST_CX + 30, start[0]),
            max(TEST_CY + 30, start[1])]
    check(plan.get("source") == "rs274" and plan.get("feed_segments", 0) >= 2 and None not in bb
          and max(abs(a_ - b_) for a_, b_ in zip(bb, want)) < 0.01 and plan.get("margin_mm", -1) > 0,
          "the previewed path (LinuxCNC's interpreter, from the present position) spans machine %s = the circle "
          "and the start %s; margin to the soft limits %s mm" % (bb, want, plan.get("margin_mm")))
    no = d.get("no") or {}
    mv = moved(m0, no.get("m"))
    check((no.get("run_state") or {}).get("refused") == "operator" and (no.get("dialog") or {}).get("answer") is False,
          "answered No (%s): not started" % no.get("how"))
    check(mv is not None and mv < 1e-3 and (no.get("m") or {}).get("file") == loaded
          and (no.get("m") or {}).get("interp_idle"),
          "after No: the program %s still loaded, nothing moved (%.4f mm)" % (
              (no.get("m") or {}).get("file"), mv if mv is not None else -1))
    check((d.get("running_file") or "").endswith("circdiag_panel_test.ngc"),
          "after Yes: the panel's program ran (%s)" % d.get("running_file"))
    check((d.get("m_after") or {}).get("file") == loaded, "after the test the operator's program is open again (%s)"
          % (d.get("m_after") or {}).get("file"))
    check(pins.get("fault-code") != 20, "the panel's test is the INI's: no fault 20 (fault-code %s)" % pins.get("fault-code"))
    inis0 = d.get("inis0") or []
    cq = d.get("comp_question_no") or {}
    check(cq.get("visible") and "Write a new INI beside yours?" in (cq.get("shown_text") or "")
          and "backlash_x" in (cq.get("shown_details") or ""),
          "compensate: the question shows the dry run's proposal (%r)" % (cq.get("shown_details") or "")[:200])
    cn = d.get("comp_no") or {}
    check((cn.get("state") or {}).get("answer") is False and (cn.get("state") or {}).get("written") == []
          and cn.get("inis") == inis0, "compensate, No: nothing written beside the INI (%s)" % cn.get("inis"))
    cy = d.get("comp_yes") or {}
    new = sorted(set(cy.get("inis") or []) - set(inis0))
    written = (cy.get("state") or {}).get("written") or []
    check(len(new) == 1 and any(w.endswith(new[0]) for w in written),
          "compensate, Yes: one new INI beside the machine's (%s)" % new)
    try:
        with open(ini) as f:
            same = f.read() == ini_text_before
    except OSError:
        same = False
    check(same, "the machine's INI is unchanged")
    for n in ("axis-run-question.png", "axis-compensate-question.png"):
        if os.path.exists(os.path.join(run, n)):
            shutil.copy(os.path.join(run, n), os.path.join(artifacts, n))


def make_series(cli, results):
    """The results folder's latest-series.json, as `circdiag series --json` writes it, of three simulated
    tests (XY, a ZX arc, YZ) with the X axis's backlash 8 um in XY and 12 um in ZX (an inconsistency)."""
    work = tempfile.mkdtemp(prefix="circdiag-axis-series-")
    csvs = []
    for i, (plane, arc, inj) in enumerate((("XY", None, "backlash_x=8,backlash_y=5,squareness=20"),
                                           ("ZX", "-20:220", "backlash_x=12,backlash_z=6,squareness=-15"),
                                           ("YZ", None, "backlash_y=5,backlash_z=6,squareness=10"))):
        c = os.path.join(work, "%s.csv" % plane.lower())
        subprocess.run([cli, "simulate", "--plane", plane, "--radius", "30", "--feed", "1500", "--inject", inj,
                        "--seed", str(21 + i), "-o", c] + (["--arc", arc] if arc else []), check=True,
                       stdout=subprocess.DEVNULL)
        csvs.append(c)
    path = os.path.join(results, "latest-series.json")
    subprocess.run([cli, "series"] + csvs + ["--json", path], check=True, stdout=subprocess.DEVNULL)
    shutil.rmtree(work, ignore_errors=True)
    with open(path) as f:
        return json.load(f)


def check_zx_and_series(d, run, results, build, series, artifacts):
    """Issues 15 and 16 in the real AXIS: the plane selector's ZX arc reached the O-sub (read back from
    what ran: the capture and the analysed test), the arc is drawn as an arc (the screenshot's pixels),
    the check boxes are the catalogue's ZX effects, the series view shows the series' joint values."""
    from PyQt5.QtGui import QImage
    za = d.get("zx_after") or {}
    q = (d.get("zx_question") or {}).get("shown_text") or ""
    check("ZX plane (G18)" in q and "arc of 220° from -20°" in q and "centre Z 20 X 10" in q,
          "the ZX run question names the plane, the arc and the centre in Z, X: %r" % q[:200])
    latest = os.path.join(results, "latest.json")
    try:
        with open(latest) as f:
            res = json.load(f)
        with open(os.path.realpath(os.path.join(results, "latest.csv"))) as f:
            head = [next(f) for _ in range(30)]
    except (OSError, ValueError, StopIteration) as ex:
        check(False, "the ZX test's result and capture (%s)" % ex)
        return
    t = res.get("test") or {}
    plane_lines = [ln.split(":", 1)[1].strip() for ln in head if ln.startswith("# plane:")]
    header = next((ln.strip() for ln in head if not ln.startswith("#")), "")
    check(za.get("result_file") == os.path.realpath(latest) and (plane_lines == ["ZX"] or
                                                                  header.startswith("t,z_cmd,x_cmd")),
          "the capture that ran is a ZX test (# plane: %s, header %s)" % (plane_lines, header[:40]))
    # the analyser keeps the arc's constant-feed, settled part: at F 3000 on R 30 the ramps and five lags
    # take about 25 deg of the 220
    s0, n = t.get("start_deg"), t.get("arc_deg")
    check(t.get("plane") == "ZX" and t.get("partial") is True and s0 is not None and n is not None
          and ZX_ARC[0] - 0.5 <= s0 and s0 + n <= ZX_ARC[0] + ZX_ARC[1] + 0.5 and n >= ZX_ARC[1] - 30,
          "the analyser saw the tab's arc: plane %s, %s deg from %s deg, inside the %g deg from %g asked" % (
              t.get("plane"), n, s0, ZX_ARC[1], ZX_ARC[0]))
    cat = json.loads(subprocess.run([os.path.join(build, "cli", "circdiag"), "effects", "--json"],
                                    stdout=subprocess.PIPE, check=True).stdout)
    want = [e["name"] for e in cat["effects"] if e.get("axis") in (None, "z", "x")]
    check(za.get("effect_checks_shown") == want, "ZX result: the check boxes are the catalogue's ZX effects (%s)"
          % ", ".join(za.get("effect_checks_shown") or []))
    g = za.get("polar_geometry") or {}
    shot = os.path.join(run, "axis-arc-zx.png")
    img = QImage(shot)
    at = d.get("zx_window_at")
    if check(not img.isNull() and at and g.get("centre_window") and g.get("arc"),
             "ZX screenshot and plot geometry (tab window at %s)" % at):
        centre = [at[0] + g["centre_window"][0], at[1] + g["centre_window"][1]]
        share, off = arc_coverage(img, g, centre, (t["start_deg"], t["arc_deg"]))
        check(share > 0.9 and not off, "in AXIS's screenshot the ZX traces cover %.0f %% of the rays over the "
              "%.0f deg arc and none of the rest (%s)" % (100 * share, t["arc_deg"], off[:5]))
        shutil.copy(shot, os.path.join(artifacts, "axis-arc-zx.png"))
    ni = [e.get("effect") for e in (res.get("model") or {}).get("not_identifiable") or []]
    check(all("not identifiable: %s:" % n in (za.get("arc_notes") or "") for n in ni) and
          (za.get("arc_notes") or "").startswith("partial arc"), "partial and not identifiable shown: %r"
          % (za.get("arc_notes") or "")[:200])
    sa = (d.get("series_after") or {}).get("series") or {}
    bad = joint_table_mismatches(sa.get("joint") or [], series)
    check(sa.get("joint") and not bad, "the series view in AXIS: the %d joint values ± u = latest-series.json's "
          "(wrong %s)" % (len(sa.get("joint") or []), bad))
    check([p.get("axes") for p in sa.get("plots") or []] == [["x", "y"], ["z", "x"], ["y", "z"]]
          and "backlash_x:" in (sa.get("inconsistencies") or ""),
          "one plot per test in its plane, the backlash_x inconsistency shown")
    shot = os.path.join(run, "axis-series.png")
    if os.path.exists(shot):
        shutil.copy(shot, os.path.join(artifacts, "axis-series.png"))


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--build", required=True)
    p.add_argument("--artifacts", default="")
    p.add_argument("--inject", default="backlash_x=8,squareness=20")
    p.add_argument("--radius", type=float, default=30.0)
    p.add_argument("--feed", type=float, default=3000.0)
    p.add_argument("--timeout", type=float, default=240.0, help="for the whole LinuxCNC run (CTest allows 600 s in all)")
    p.add_argument("--lock-wait", type=float, default=200.0, help="longest wait for the HAL lock (s)")
    p.add_argument("--keep", action="store_true")
    a = p.parse_args()
    t0 = time.time()
    artifacts = a.artifacts or tempfile.mkdtemp(prefix="circdiag-axis-artifacts-")
    os.makedirs(artifacts, exist_ok=True)
    mod = load_runner()
    build = os.path.abspath(a.build)
    try:
        mod.ensure_modules(build, check_only=True)  # can it be done? Installed below, under the lock
    except mod.BadInput as ex:
        print("FAIL: %s" % ex)
        return 1
    user = mod.hal_user()

    print("waiting for %s ..." % mod.LOCK_PATH, flush=True)
    t_lock = time.time()
    # a blocking wait bounded by an alarm: CTest's TIMEOUT (600 s) kills with no clean-up
    lockf = take_lock(mod, a.lock_wait)
    if lockf is None:
        print("FAIL: another HAL test held %s for %.0f s" % (mod.LOCK_PATH, a.lock_wait))
        return 1
    print("got the lock after %.0f s" % (time.time() - t_lock), flush=True)
    # this build's realtime modules, installed while the lock is held: another
    # checkout's runner waiting for the lock cannot put its own build in between
    try:
        mod.ensure_modules(build)
    except mod.BadInput as ex:
        print("FAIL: %s" % ex)
        lockf.close()
        return 1
    for _ in range(60):
        busy = subprocess.run(["pgrep", "-x", "rtapi_app"], stdout=subprocess.DEVNULL).returncode == 0
        if not busy and not mod.hal_running():
            break
        time.sleep(1)
    else:
        print("FAIL: another HAL/LinuxCNC instance keeps running (rtapi_app or /tmp/linuxcnc.lock)")
        return 1

    results = tempfile.mkdtemp(prefix="circdiag-axis-results-")
    ns = argparse.Namespace(
        inject=a.inject, radius=a.radius, feed=a.feed, cx=0.0, cy=0.0, ui="axis", circularity_um=None,
        max_age_s=None, effects=None, effect_max=None, depth=None, measured_by=None, source="load",
        lag_ms=10.0, noise=0.2, seed=1, build=build,
        ini_set=["TEST_RADIUS_MM=%g" % a.radius, "TEST_FEED_MM_MIN=%g" % a.feed,
                 "TEST_CENTRE_X_MM=%g" % TEST_CX, "TEST_CENTRE_Y_MM=%g" % TEST_CY])
    ns.effects_injected = mod.parse_inject(a.inject, build)
    if user is not None:
        os.chown(results, user.pw_uid, user.pw_gid)
    run = mod.prepare_run_dir(ns, build, user, results)
    # a mill that tests in every plane samples Z too: circdiag_z.hal after circdiag.hal, as a user adds it
    with open(os.path.join(REPO, "hal", "circdiag_z.hal")) as f, open(os.path.join(run, "circdiag.hal"), "a") as g:
        g.write("\n" + f.read())
    series = make_series(os.path.join(build, "cli", "circdiag"), results)
    ini = os.path.join(run, "circdiag_sim.ini")
    patch_ini(ini, run)
    shutil.copy(os.path.join(REPO, "ui-panel", "axis", "circdiag_postgui.hal"), run)
    for name, text in (("driver.py", DRIVER), ("test.axisrc", AXISRC)):
        with open(os.path.join(run, name), "w") as f:
            f.write(text)
    with open(ini) as f:
        ini_text_before = f.read()
    home = os.path.join(run, "home")
    os.makedirs(home, exist_ok=True)
    snapshot = os.path.join(run, "snapshot.json")
    shot = os.path.join(run, "axis-tab.png")
    driver_out = os.path.join(run, "driver.json")
    if user is not None:
        for root, dirs, files in os.walk(run):
            for n in dirs + files:
                os.chown(os.path.join(root, n), user.pw_uid, user.pw_gid)
    disp = free_display()
    env = {"DISPLAY": ":%d" % disp, "HOME": home, "PATH": os.environ.get("PATH", "/usr/bin:/bin"),
           "CIRCDIAG_PANEL_SNAPSHOT": snapshot, "CIRCDIAG_SHOT": shot, "CIRCDIAG_DRIVER_OUT": driver_out,
           "QT_QPA_PLATFORM": "xcb", "XDG_RUNTIME_DIR": home,
           "CIRCDIAG_PANEL_TEST_CONTROL": os.path.join(run, "control.txt"), "CIRCDIAG_INI": ini,
           "CIRCDIAG_ZX": json.dumps({"centre": ZX_CENTRE, "arc": ZX_ARC}), "CIRCDIAG_TEST_RESULTS": results}
    log_path = os.path.join(run, "linuxcnc.log")
    logf = open(log_path, "w")
    xvfb = lc = drv = None

    def on_term(signum, _frame):
        raise SystemExit("terminated by signal %d" % signum)
    signal.signal(signal.SIGTERM, on_term)
    try:
        xvfb = subprocess.Popen(["Xvfb", ":%d" % disp, "-screen", "0", "1280x900x24", "-nolisten", "tcp"],
                                stdout=logf, stderr=logf, start_new_session=True)
        time.sleep(1.5)
        full_env = dict(os.environ, **env)
        lc = subprocess.Popen(mod.as_user(["linuxcnc", ini], user, env), cwd=run, stdout=logf,
                              stderr=subprocess.STDOUT, env=full_env, start_new_session=True)
        drv = subprocess.Popen(mod.as_user(["/usr/bin/python3", os.path.join(run, "driver.py")], user, env),
                               cwd=run, stdout=logf, stderr=logf, env=full_env, start_new_session=True)
        try:
            lc.wait(timeout=a.timeout)
        except subprocess.TimeoutExpired:
            print("FAIL: LinuxCNC did not end in %.0f s" % a.timeout)
            FAILS.append("timeout")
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
        left = kill_leftovers([run, results])
        if left:
            print("killed leftovers of this run: %s" % "; ".join(left))
        if mod.hal_running() or subprocess.run(["pgrep", "-x", "rtapi_app"],
                                               stdout=subprocess.DEVNULL).returncode == 0:
            mod.cleanup_hal(user, logf)
        if xvfb is not None:
            os.killpg(xvfb.pid, signal.SIGTERM)
        logf.close()
        lockf.close()

    try:
        with open(driver_out) as f:
            d = json.load(f)
    except (OSError, ValueError):
        d = {}
    check("error" not in d, "driver ran without error %s" % (d.get("error", "")[-500:]))
    for s in d.get("steps", []):
        print("  driver:", s)
    after = d.get("after") or {}
    pins = d.get("pins") or {}
    # the XY test's result: latest.json when the XY test had ended (the ZX arc's came after it)
    latest = d.get("latest_xy") or os.path.join(results, "latest.json")
    try:
        with open(latest) as f:
            res = json.load(f)
    except (OSError, ValueError) as ex:
        res = None
        check(False, "the analyser wrote latest.json (%s)" % ex)
    if os.path.exists(shot):
        shutil.copy(shot, os.path.join(artifacts, "axis-tab.png"))
    check(os.path.exists(os.path.join(artifacts, "axis-tab.png")), "screenshot saved to %s" %
          os.path.join(artifacts, "axis-tab.png"))
    with open(os.path.join(artifacts, "axis-tab-snapshot.json"), "w") as f:
        json.dump(d, f, indent=1, ensure_ascii=False)
    if res is not None:
        g = res["iso230_4"]["G_bidirectional_um"]
        check(after.get("result_file") == os.path.realpath(latest),
              "the tab shows the analyser's newest result (%s)" % os.path.basename(after.get("result_file") or "-"))
        check(after.get("freshness") == "NEW RESULT", "freshness %r" % after.get("freshness"))
        check(after.get("circularity") == "%.2f µm" % g, "circularity in the tab %r = latest.json %.2f um"
              % (after.get("circularity"), g))
        pg = pins.get("circularity-um")
        check(pg is not None and abs(pg - g) < 0.01, "circle-diag.circularity-um pin %s" % pg)
        want = "OK" if pins.get("ok") else "NOT OK"
        check(after.get("verdict") == want, "verdict in the tab %r follows circle-diag.ok=%s (%s)" % (
            after.get("verdict"), pins.get("ok"), after.get("verdict_reason")))
        names = [r[0] for r in after.get("effects", [])]
        bx = [r for r in after.get("effects", []) if r[0] == "backlash_x"]
        check(bool(bx), "effects shown: %s; backlash_x %s" % (", ".join(names), bx[0][1] if bx else "-"))
        check({"ccw_measured_um", "cw_measured_um", "ccw_model_um"} <= set(after.get("polar_series") or []),
              "polar plot series %s" % after.get("polar_series"))
        check(len(after.get("history", [])) >= 1, "history lists the test")
        check((after.get("history_trend") or {}).get("points", 0) >= 1,
              "history tab's database trend: %s" % (after.get("history_trend") or {}).get("text"))
    check_safety(d, run, ini, ini_text_before, pins, artifacts)
    check_zx_and_series(d, run, results, build, series, artifacts)
    if FAILS:
        try:
            with open(log_path, errors="replace") as f:
                print("---- LinuxCNC/AXIS log (end) ----\n" + f.read()[-4000:])
        except OSError:
            pass
    if not a.keep:
        shutil.rmtree(run, ignore_errors=True)
        shutil.rmtree(results, ignore_errors=True)
    else:
        print("kept: run %s, results %s, log %s" % (run, results, log_path))
    print("%s (%.0f s)" % ("all checks passed" if not FAILS else "%d checks failed" % len(FAILS), time.time() - t0))
    return 1 if FAILS else 0


if __name__ == "__main__":
    sys.exit(main())
