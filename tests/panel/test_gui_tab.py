#!/usr/bin/python3
"""circdiag's tab in a real LinuxCNC GUI, under Xvfb, on the simulated machine.

  test_gui_tab.py qtdragon|gmoccapy|probe_basic --build BUILD [--artifacts DIR] [--keep]

The GUI (QtDragon or gmoccapy of Debian's LinuxCNC 2.9, or the real Probe
Basic 0.6.8 from its vendored source: hal/sim/probe_basic_tree.py) gets the tab the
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
Probe Basic in addition (issue 18, what the real Probe Basic showed): a
result stored before LinuxCNC started is shown but called STORED, not NEW,
beside the pins' no-result; the tab COPIED into USER_TABS_PATH found its
package through [CIRCDIAG]PANEL_PATH; circle-diag.circularity-um is shown;
"add" on a suggestion refits; REFIT / BACK TO STORED MODEL are at least their
sizeHint under Probe Basic's stylesheet; the group-box titles' contrast,
measured in the screenshot's pixels, is at least 4.5:1; all with TWOPASS on
and circdiag.hal's loadusr of circle_diag in a HALFILE.
"""
import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(HERE)), "hal", "sim"))
import gui_harness  # noqa: E402
import probe_basic_tree  # noqa: E402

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


def stored_result(build):
    """A results folder holding one analysed test from before LinuxCNC starts (the stored result the
    tab must not call NEW while circle_diag's pins say no-result): a simulated capture replayed
    through the real analyser."""
    folder = tempfile.mkdtemp(prefix="circdiag-probe_basic-results-")
    os.chmod(folder, 0o755)
    csv = os.path.join(folder, "..", os.path.basename(folder) + "-capture.csv")
    subprocess.run([os.path.join(build, "cli", "circdiag"), "simulate", "--radius", "30", "--feed", "3000",
                    "--inject", "backlash_x=6,cyclic_y=3", "--seed", "3", "-o", csv], check=True,
                   stdout=subprocess.DEVNULL)
    subprocess.run([os.path.join(build, "component", "circle_diag"), "--replay", csv, "--results", folder],
                   check=True, stdout=subprocess.DEVNULL)
    os.unlink(csv)
    return folder


def luminance(rgb):
    def lin(c):
        c /= 255.0
        return c / 12.92 if c <= 0.03928 else ((c + 0.055) / 1.055) ** 2.4
    r, g, b = (lin(float(v)) for v in rgb)
    return 0.2126 * r + 0.7152 * g + 0.0722 * b


def title_contrast(img, t):
    """WCAG contrast ratio of a group-box title in the screenshot: the background is the commonest
    colour of its rectangle, the text the pixel farthest from it in luminance."""
    from collections import Counter
    px = [img.pixel(x, y) for x in range(t["x"], t["x"] + t["w"]) for y in range(t["y"], t["y"] + t["h"])
          if 0 <= x < img.width() and 0 <= y < img.height()]
    if not px:
        return None
    rgb = [((p >> 16) & 255, (p >> 8) & 255, p & 255) for p in px]
    bg = Counter(rgb).most_common(1)[0][0]
    lb = luminance(bg)
    lt = max((luminance(c) for c in rgb), key=lambda v: abs(v - lb))
    hi, lo = max(lb, lt), min(lb, lt)
    return (hi + 0.05) / (lo + 0.05)


def probe_basic_checks(r, d):
    """What the real Probe Basic showed wrong (issue 18), measured in the real Probe Basic."""
    first = d.get("first") or {}
    fp = first.get("pins") or {}
    check(fp.get("fault-code") == 1 and not fp.get("ok"), "before any test the pins say no-result (%s)" % fp)
    check(first.get("result_file") and not (first.get("freshness") or "").startswith("NEW"),
          "the stored result is not called NEW beside the pins' no-result (%r, verdict %r)" % (
              first.get("freshness"), first.get("verdict")))
    check(first.get("circularity") not in (None, "", "—"), "the stored result's figures are shown (G %s)"
          % first.get("circularity"))
    after = d.get("after") or {}
    check((after.get("panel_file") or "").startswith(os.path.join(gui_harness.REPO, "ui-panel") + os.sep),
          "the COPIED tab found its package through [CIRCDIAG]PANEL_PATH (%s)" % after.get("panel_file"))
    ht = after.get("host_tab") or {}
    check(ht.get("title") == "circle test" and ht.get("current"), "the tab is Probe Basic's user tab %r" % ht)
    pg = (d.get("pins") or {}).get("circularity-um")
    m = re.search(r"circularity-um (-?\d+(\.\d+)?)", after.get("pins_shown") or "")
    check(m is not None and pg is not None and abs(float(m.group(1)) - pg) <= 0.005,
          "circle-diag.circularity-um shown in the tab (%r, pin %s)" % (after.get("pins_shown"), pg))
    sugg = d.get("suggestions") or []
    ba = [number(x) for x in (after.get("before_after") or "").split("→")]
    # the residual may already be at the noise floor: the refit must not make it worse (0.02 um)
    check(bool(sugg) and sugg[0][0] in (after.get("selected_effects") or []) and len(ba) == 2
          and None not in ba and ba[1] <= ba[0] + 0.02, "add %s refitted: residual %s" % (
              sugg[0][0] if sugg else "-", after.get("before_after")))
    for name, b in (after.get("buttons") or {}).items():
        if name in ("refit_button", "reset_model_button"):
            # at least its sizeHint, and room around its text: 8 px each side, 3 px above and below
            check(b["size"][0] >= b["hint"][0] and b["size"][1] >= b["hint"][1]
                  and b["size"][0] - b["text"][0] >= 16 and b["size"][1] - b["text"][1] >= 6,
                  "%s not cramped under Probe Basic's stylesheet: %s >= sizeHint %s, text %s" % (
                      name, b["size"], b["hint"], b["text"]))
    from PyQt5.QtGui import QImage
    img = QImage(r.shot)
    titles = after.get("group_titles") or []
    check(not img.isNull() and len(titles) >= 1, "group-box titles on screen: %s" % [t["title"] for t in titles])
    w, h = probe_basic_tree.WINDOW_SIZE
    check(img.width() >= w and img.height() >= h, "screenshot %dx%d holds Probe Basic's %dx%d window"
          % (img.width(), img.height(), w, h))
    for t in titles:
        c = title_contrast(img, t)
        check(c is not None and c >= 4.5, "title %r readable: contrast %.1f:1 (>= 4.5:1) in the screenshot"
              % (t["title"], c or 0))
    for k in ("after", "first"):
        print("  %s: freshness %r verdict %r pins %r" % (k, (d.get(k) or {}).get("freshness"),
                                                         (d.get(k) or {}).get("verdict"),
                                                         (d.get(k) or {}).get("pins_shown")))


def main():
    p = argparse.ArgumentParser()
    p.add_argument("gui", choices=sorted(gui_harness.GUIS))
    p.add_argument("--build", required=True)
    p.add_argument("--artifacts", default="")
    p.add_argument("--keep", action="store_true")
    a = p.parse_args()
    inject_backlash_um = 8.0
    results = None
    if a.gui == "probe_basic":
        if probe_basic_tree.vendor_dir(gui_harness.REPO) is None and not os.path.exists(
                os.path.join(probe_basic_tree.CACHE, "ready")):
            print("SKIP: Probe Basic's source (the vendor folder, $CIRCDIAG_VENDOR) is not on this machine")
            return 77
        results = stored_result(a.build)
    try:
        r = gui_harness.run_gui(a.gui, a.build, inject="backlash_x=%g,squareness=20" % inject_backlash_um,
                                results=results, log=lambda m: print(m, flush=True))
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
    if a.gui == "probe_basic":
        probe_basic_checks(r, d)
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
