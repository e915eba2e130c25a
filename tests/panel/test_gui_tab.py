#!/usr/bin/python3
"""circdiag's tab in a real LinuxCNC GUI, under Xvfb, on the simulated machine.

  test_gui_tab.py qtdragon|gmoccapy --build BUILD [--artifacts DIR] [--keep]

The GUI (QtDragon or gmoccapy of Debian's LinuxCNC 2.9) gets the tab the
way its snippet in ui-panel/<gui>/ says; hal/sim/gui_harness.py starts
it with the sim machine, the driver switches on, homes, raises the tab like
an operator (QtDragon: a click on its USER button), presses "run test" on
the tab's pin and answers Yes with the question's real button. Then, from
the values read back from the tab's widgets and the analyser's files:
 - the tab was embedded in the GUI's window and on screen when the result
   was shown (a window of the tab's process viewable);
 - the question appeared, the panel's program ran;
 - the tab shows the analyser's newest result (latest.json), NEW RESULT,
   its circularity G equal to latest.json's and to circle-diag.circularity-um
   within 0.005 µm, the verdict following circle-diag.ok, backlash_x within
   1.5 µm of the 8 µm injected;
 - a screenshot (ARTIFACTS/<gui>-tab.png; docs/panel.md shows it).
"""
import argparse
import os
import re
import shutil
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(HERE)), "hal", "sim"))
import gui_harness  # noqa: E402

FAILS = []


def check(cond, what):
    print("%s: %s" % ("PASS" if cond else "FAIL", what), flush=True)
    if not cond:
        FAILS.append(what)
    return cond


def number(text):
    """The first number in a label such as '9.06 µm'."""
    m = re.search(r"-?\d+(\.\d+)?", text or "")
    return float(m.group(0)) if m else None


def main():
    p = argparse.ArgumentParser()
    p.add_argument("gui", choices=sorted(gui_harness.GUIS))
    p.add_argument("--build", required=True)
    p.add_argument("--artifacts", default="")
    p.add_argument("--keep", action="store_true")
    a = p.parse_args()
    inject_backlash_um = 8.0
    try:
        r = gui_harness.run_gui(a.gui, a.build, inject="backlash_x=%g,squareness=20" % inject_backlash_um,
                                log=lambda m: print(m, flush=True))
    except Exception as ex:
        print("FAIL: %s" % ex)
        return 1
    d = r.driver
    check(d and "error" not in d, "driver ran without error %s" % (d.get("error", "") if d else "(no driver.json)")[-800:])
    for s in d.get("steps", []):
        print("  driver:", s)
    check(d.get("tab_shown") is True, "the tab came to the front in %s's window (%s)" % (
        a.gui, "a click on USER" if a.gui == "qtdragon" else "its notebook"))
    q = d.get("question") or {}
    check(q.get("visible") and q.get("title") == "circdiag: run the circle test?", "the run question appeared (%r)"
          % q.get("title"))
    check((d.get("running_file") or "").endswith("circdiag_panel_test.ngc"), "the panel's program ran (%s)"
          % d.get("running_file"))
    after = d.get("after") or {}
    pins = d.get("pins") or {}
    res = r.result
    if check(res is not None, "the analyser wrote latest.json"):
        g = res["iso230_4"]["G_bidirectional_um"]
        latest = os.path.realpath(os.path.join(r.results, "latest.json"))
        check(after.get("result_file") == latest, "the tab shows the newest result (%s)"
              % os.path.basename(after.get("result_file") or "-"))
        check(after.get("freshness") == "NEW RESULT", "freshness %r" % after.get("freshness"))
        shown = number(after.get("circularity"))
        check(shown is not None and abs(shown - g) <= 0.005, "circularity in the tab %s = latest.json %.3f um"
              % (shown, g))
        pg = pins.get("circularity-um")
        check(pg is not None and abs(pg - g) <= 0.005, "circle-diag.circularity-um %s = latest.json" % pg)
        want = "OK" if pins.get("ok") else "NOT OK"
        check(after.get("verdict") == want, "verdict %r follows circle-diag.ok=%s (%s)" % (
            after.get("verdict"), pins.get("ok"), after.get("verdict_reason")))
        bx = [number(row[1]) for row in after.get("effects", []) if row and row[0] == "backlash_x"]
        check(bool(bx) and bx[0] is not None and abs(bx[0] - inject_backlash_um) <= 1.5,
              "backlash_x in the tab %s um, %g um injected" % (bx[0] if bx else None, inject_backlash_um))
    check(d.get("tab_shown_at_shot") is True, "the tab was on screen for the screenshot")
    artifacts = a.artifacts or os.path.join(a.build, "tests", "panel", "artifacts")
    os.makedirs(artifacts, exist_ok=True)
    for n in ("%s-tab.png" % a.gui, "%s-tab-question.png" % a.gui):
        src = os.path.join(r.run, n)
        if os.path.exists(src):
            shutil.copy(src, os.path.join(artifacts, n))
    check(os.path.exists(os.path.join(artifacts, "%s-tab.png" % a.gui)), "screenshot %s"
          % os.path.join(artifacts, "%s-tab.png" % a.gui))
    if FAILS:
        print("---- LinuxCNC/%s log (end) ----\n%s" % (a.gui, r.log[-4000:]))
    if a.keep:
        print("kept: run %s, results %s" % (r.run, r.results))
    else:
        gui_harness.cleanup(r)
    print("%s (%.0f s)" % ("all checks passed" if not FAILS else "%d checks failed" % len(FAILS), r.elapsed_s))
    return 1 if FAILS else 0


if __name__ == "__main__":
    sys.exit(main())
