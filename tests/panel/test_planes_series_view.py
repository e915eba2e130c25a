#!/usr/bin/python3
"""The panel on a ZX arc and a test series, offscreen, on circdiag's own results (no HAL):

  - the Model tab's effect check boxes are the catalogue's (`circdiag effects --json`) effects of a
    ZX test: plane effects and those whose axis is z or x, no backlash_y;
  - the polar plot draws the 220 deg arc as an arc: trace pixels on the rays over the arc, none over
    the 140 deg it leaves out (measured in the widget's pixels); test.partial and every
    model.not_identifiable effect shown;
  - the series view (latest-series.json from `circdiag simulate` x3 + `circdiag series --json`, the
    X axis's backlash 8 um in XY and 12 um in ZX): one plot per test in its plane, the joint
    values and uncertainties shown = the JSON's within the shown digits, the inconsistency named with
    the per-test values;
  - the recognition table of a full ZX circle: the result's classes (cyclic_z, cyclic_x) and outputs.

  test_planes_series_view.py --circdiag BIN
"""
import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(HERE)), "ui-panel"))
sys.path.insert(0, HERE)
from panel_checks import NUM, arc_coverage, clipped_widgets, joint_table_mismatches, value_u  # noqa: E402

# The room AXIS gives its tab on a 1280 x 900 screen (measured in panel_axis_tab's screenshot): the
# panel is an embedded window there, forced to this size whatever its layout's minimum.
AXIS_TAB_PX = (944, 618)
# QtDragon's USER tab at its 1280 x 768 window (docs/images/panel-qtdragon.png)
QTDRAGON_TAB_PX = (690, 370)

FAILS = []


def check(cond, what):
    print("%s: %s" % ("PASS" if cond else "FAIL", what), flush=True)
    if not cond:
        FAILS.append(what)
    return cond


def make_results(cli, work):
    """A results folder: a ZX 220 deg arc as the latest result, and a 3-plane series beside it."""
    res = os.path.join(work, "res")
    os.makedirs(res)
    stem = os.path.join(res, "circdiag-20261215-120000-1")
    run = lambda *a: subprocess.run([cli] + list(a), check=True, stdout=subprocess.DEVNULL)  # noqa: E731
    run("simulate", "--plane", "ZX", "--arc", "-20:220", "--radius", "50", "--feed", "1000", "--inject",
        "backlash_z=8,backlash_x=6,squareness=20", "--seed", "3", "-o", stem + ".csv")
    run("analyze", stem + ".csv", "--json", stem + ".json")
    os.symlink(os.path.basename(stem) + ".json", os.path.join(res, "latest.json"))
    csvs = []
    for i, (plane, arc, inj) in enumerate((("XY", None, "backlash_x=8,backlash_y=5,squareness=20"),
                                           ("ZX", "-20:220", "backlash_x=12,backlash_z=6,squareness=-15"),
                                           ("YZ", None, "backlash_y=5,backlash_z=6,squareness=10"))):
        c = os.path.join(work, "s%d_%s.csv" % (i, plane))
        run("simulate", "--plane", plane, "--radius", "30", "--feed", "1500", "--inject", inj, "--seed",
            str(11 + i), "-o", c, *(["--arc", arc] if arc else []))
        csvs.append(c)
    run("series", *csvs, "--json", os.path.join(res, "latest-series.json"))
    return res, stem + ".json"


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--circdiag", required=True)
    p.add_argument("--screenshots", default="", help="also save the panel's ZX arc and series views here")
    a = p.parse_args()
    os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
    work = tempfile.mkdtemp(prefix="circdiag-planes-view-")
    try:
        res, result_json = make_results(a.circdiag, work)
        with open(result_json) as f:
            result = json.load(f)
        with open(os.path.join(res, "latest-series.json")) as f:
            series = json.load(f)
        cat = json.loads(subprocess.run([a.circdiag, "effects", "--json"], check=True,
                                        stdout=subprocess.PIPE).stdout)
        from PyQt5.QtWidgets import QApplication
        app = QApplication(sys.argv[:1])
        from circdiag_panel.config import PanelConfig
        from circdiag_panel.panel import CircDiagPanel
        w = CircDiagPanel(PanelConfig(results=res, circdiag_bin=a.circdiag))
        w.resize(1600, 900)
        w.show()
        for _ in range(20):
            app.processEvents()
        snap = w.snapshot()

        # --- the effect check boxes follow the result's plane, from the catalogue
        want = [e["name"] for e in cat["effects"] if e.get("axis") in (None, "z", "x")]
        check(snap["effect_checks_shown"] == want and "backlash_y" not in snap["effect_checks_shown"],
              "ZX result: the effect check boxes are the catalogue's ZX effects (%d, no backlash_y)" % len(want))
        check(set(snap["selected_effects"]) == {e["name"] for e in result["model"]["effects"]},
              "the ticked effects are the result's model (%s)" % ", ".join(snap["selected_effects"]))

        # --- the arc drawn as an arc, in the widget's pixels
        g = snap["polar_geometry"]
        t = result["test"]
        check(g and g["axes"] == ["z", "x"] and abs(g["arc"][0] - t["start_deg"]) < 1e-6
              and abs(g["arc"][1] - t["arc_deg"]) < 1e-6, "polar plot in (Z, X) over the result's arc %s" %
              (g and g["arc"]))
        img = w.polar.grab().toImage()
        share, off = arc_coverage(img, g, g["centre_px"], (t["start_deg"], t["arc_deg"]))
        check(share > 0.95 and not off, "the traces cover %.0f %% of the rays over the %.0f deg arc and none of "
              "the %.0f deg it leaves out (%s)" % (100 * share, t["arc_deg"], 360 - t["arc_deg"], off[:5]))
        ni = [e["effect"] for e in result["model"]["not_identifiable"]]
        check(ni and all("not identifiable: %s:" % n in snap["arc_notes"] for n in ni) and
              result["test"]["partial"] and snap["arc_notes"].startswith("partial arc"),
              "test.partial and the not-identifiable effects (%s) shown" % ", ".join(ni))
        bz = [r for r in snap["effects"] if r[0] == "backlash_z"]
        v, u, dec = value_u(bz[0][1]) if bz else (None, None, 0)
        want_bz = next(e for e in result["model"]["effects"] if e["name"] == "backlash_z")
        check(v is not None and abs(v - want_bz["params"]["um"]) <= 0.5 * 10 ** -dec + 1e-12
              and abs(u - want_bz["params_u"]["um"]) <= 0.5 * 10 ** -dec + 1e-12,
              "Result tab: backlash_z %s = the JSON's %.4f ± %.4f" % (bz and bz[0][1], want_bz["params"]["um"],
                                                                       want_bz["params_u"]["um"]))

        # --- the series view
        w.plot_tabs.setCurrentIndex([w.plot_tabs.tabText(i) for i in range(w.plot_tabs.count())].index("Series"))
        for _ in range(20):
            app.processEvents()
        ss = w.series_view.snapshot()
        check(len(ss["plots"]) == 3 and [p_["axes"] for p_ in ss["plots"]] == [["x", "y"], ["z", "x"], ["y", "z"]],
              "one polar plot per test, each in its plane: %s" % [p_["axes"] for p_ in ss["plots"]])
        zt = series["tests"][1]["test"]
        check(ss["plots"][1]["arc"] and abs(ss["plots"][1]["arc"][1] - zt["arc_deg"]) < 1e-6
              and ss["plots"][0]["arc"] is None, "the ZX test's plot is its arc, the full circles are full")
        pz = w.series_view.plots[1]
        share, off = arc_coverage(pz.grab().toImage(), pz.geometry, pz.geometry["centre_px"],
                                  (zt["start_deg"], zt["arc_deg"]))
        check(share > 0.9 and not off, "the series' ZX plot: %.0f %% of the arc's rays drawn, none off it %s"
              % (100 * share, off[:5]))
        shown = {r[0]: r for r in ss["joint"]}
        bad = joint_table_mismatches(ss["joint"], series)
        check(not bad, "the joint table: every effect's value ± u and its tests = the JSON's (%d effects; wrong %s)"
              % (len(shown), bad))
        check(any(n in shown for n in ("squareness_xy", "squareness_zx", "squareness_yz")),
              "the joint names per plane (squareness_xy, _zx, _yz)")
        inc = series["inconsistencies"]
        check(any(x["effect"] == "backlash_x" for x in inc), "the series found backlash_x inconsistent "
              "(8 um in XY, 12 um in ZX): %s" % [x["effect"] for x in inc])
        text = ss["inconsistencies"]
        for x in inc:
            line = next((ln for ln in text.splitlines() if ln.startswith(x["effect"] + ":")), "")
            values_part = line.split(" — ")[0]   # the per-test values; the note after the dash
            got = [float(m) for m in re.findall(r"(%s) ± %s" % (NUM, NUM), values_part)]
            want_v = [vv["value"] for vv in x["values"]]
            check(len(got) == len(want_v) and all(abs(g_ - w_) < 0.05 + 0.01 * abs(w_) for g_, w_ in zip(got, want_v)),
                  "inconsistency %s: the per-test values shown %s = the JSON's %s" % (x["effect"], got,
                                                                                      [round(v_, 3) for v_ in want_v]))
        # --- nothing cut at the size AXIS gives the tab (an embedded window: a child forced to the size),
        # no scrolling needed there; at QtDragon's smaller USER tab it scrolls and still cuts nothing
        from PyQt5.QtWidgets import QWidget
        frame = QWidget()
        for host, size in (("AXIS", AXIS_TAB_PX), ("QtDragon", QTDRAGON_TAB_PX)):
            frame.resize(*size)
            w.setParent(frame)
            w.setGeometry(0, 0, *size)
            frame.show()
            w.show()
            for page in ("Polar plot", "Series"):
                w.plot_tabs.setCurrentIndex([w.plot_tabs.tabText(i) for i in range(w.plot_tabs.count())].index(page))
                for _ in range(20):
                    app.processEvents()
                need, got = w.content.minimumSizeHint(), w.content.size()
                cut = clipped_widgets(w.content)
                scrolls = [b.isVisible() for b in (w.content_scroll.horizontalScrollBar(),
                                                   w.content_scroll.verticalScrollBar())]
                fits = need.width() <= size[0] and need.height() <= size[1]
                check(got.width() >= need.width() and got.height() >= need.height() and not cut
                      and (any(scrolls) != fits),
                      "at %s's %d x %d px, %s page: the panel needs %d x %d px, is given %d x %d, scrolls %s, "
                      "nothing cut %s" % ((host,) + size + (page, need.width(), need.height(), got.width(),
                                                           got.height(), scrolls, cut)))
            if host == "AXIS":
                check(fits, "the panel fits AXIS's tab without scrolling (%d x %d in %d x %d)"
                      % ((need.width(), need.height()) + size))
        w.setParent(None)
        frame.close()
        w.resize(1600, 900)
        w.show()
        app.processEvents()
        if a.screenshots:
            os.makedirs(a.screenshots, exist_ok=True)
            w.grab().save(os.path.join(a.screenshots, "panel-series.png"))
            w.plot_tabs.setCurrentIndex(0)
            app.processEvents()
            w.grab().save(os.path.join(a.screenshots, "panel-arc-zx.png"))
        # --- the recognition table of a full ZX circle: the result's classes, named for ZX
        check(not snap["rbf"], "the ZX arc: no recognition table (a partial arc has none: %s)"
              % result.get("recognition_skipped"))
        full = os.path.join(res, "circdiag-20261215-130000-2")
        subprocess.run([a.circdiag, "simulate", "--plane", "ZX", "--radius", "50", "--feed", "1000", "--inject",
                        "cyclic_z=4,cyclic_z.pitch_mm=8", "--seed", "3", "-o", full + ".csv"], check=True,
                       stdout=subprocess.DEVNULL)
        subprocess.run([a.circdiag, "analyze", full + ".csv", "--json", full + ".json"], check=True,
                       stdout=subprocess.DEVNULL)
        with open(full + ".json") as f:
            rbf = json.load(f)["recognition"]["rbf"]
        os.remove(os.path.join(res, "latest.json"))
        os.symlink(os.path.basename(full) + ".json", os.path.join(res, "latest.json"))
        w.refresh(force=True)
        for _ in range(20):
            app.processEvents()
        rows = w.snapshot()["rbf"]
        check([r[0] for r in rows] == list(rbf) and "cyclic_z" in rbf and "cyclic_y" not in rbf
              and all(abs(float(r[1]) - rbf[r[0]]) <= 0.0005 + 1e-9 for r in rows),
              "a full ZX circle: the recognition table's classes and outputs are the JSON's (%s)" % rows)
        w.close()
    finally:
        shutil.rmtree(work, ignore_errors=True)
    print("all checks passed" if not FAILS else "%d checks failed" % len(FAILS))
    return 1 if FAILS else 0


if __name__ == "__main__":
    sys.exit(main())
