#!/usr/bin/python3
"""The History tab's trend from the history database (history_trend.py), no GUI loop.

A machine's results folder (60 results over 120 days, backlash_x growing 0.05 µm/day
from 5 µm with 0.2 µm noise, fixed seed) and its INI ([CIRCDIAG]MACHINE_NAME,
EFFECT_MAX backlash_x=12): the real circdiag ingests the folder and answers
`history trend --json`; the view, the plot's geometry and the widget (offscreen Qt,
never shown) carry the values, the line, the limit and the crossing.

  test_history_trend.py --circdiag BIN
"""
import argparse
import json
import os
import random
import shutil
import subprocess
import sys
import tempfile

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(HERE)), "ui-panel"))
from PyQt5.QtWidgets import QApplication  # noqa: E402
from circdiag_panel import effects as E  # noqa: E402
from circdiag_panel import history_trend as H  # noqa: E402
from circdiag_panel.config import PanelConfig  # noqa: E402

FAILS = []
START_S = 1767225600  # 2026-01-01
SLOPE, START_UM, LIMIT = 0.05, 5.0, 12.0


def check(cond, what):
    print("%s: %s" % ("PASS" if cond else "FAIL", what), flush=True)
    if not cond:
        FAILS.append(what)


def result(day, backlash_um):
    import datetime
    t = datetime.datetime.utcfromtimestamp(START_S + day * 86400).strftime("%Y-%m-%dT%H:%M:%SZ")
    return {"test": {"radius_mm": 50, "machine": "mill-7", "time": t},
            "iso230_4": {"G_bidirectional_um": 2 * backlash_um},
            "model": {"effects": [{"name": "backlash_x", "params": {"um": backlash_um}}]},
            "verdict": {"ok": backlash_um < LIMIT, "reasons": []}}


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--circdiag", required=True)
    a = p.parse_args()
    app = QApplication.instance() or QApplication([])
    work = tempfile.mkdtemp(prefix="circdiag-historytrend-")
    try:
        res = os.path.join(work, "results")
        os.makedirs(res)
        rng = random.Random(17)
        for k in range(60):
            day = 2.0 * k
            with open(os.path.join(res, "circdiag-%03d.json" % k), "w") as f:
                json.dump(result(day, START_UM + SLOPE * day + rng.gauss(0, 0.2)), f)
        ini = os.path.join(work, "machine.ini")
        with open(ini, "w") as f:
            f.write("[CIRCDIAG]\nRESULTS = results\nMACHINE_NAME = mill-7\nEFFECT_MAX = backlash_x=%g\n" % LIMIT)
        config = PanelConfig(ini_path=ini, circdiag_bin=a.circdiag)
        check(H.history_db(config) == ("sqlite://" + res + "/history.db", True), "the results folder's history.db")
        E.load(a.circdiag)

        view, text = H.load_trend(config, "backlash_x")
        check(view is not None, "trend loaded: %s" % text)
        if view is None:
            return 1
        check(len(view.points) == 60, "60 values from the database (%d)" % len(view.points))
        check(abs(view.slope_per_day - SLOPE) < 0.2 * SLOPE, "slope %.4f µm/day ≈ %.2f" % (view.slope_per_day, SLOPE))
        check(view.significant, "a significant trend")
        check(view.limit == LIMIT, "the tolerance line at [CIRCDIAG]EFFECT_MAX %s" % view.limit)
        truth_s = START_S + (LIMIT - START_UM) / SLOPE * 86400
        check(view.crossing_s is not None and abs(view.crossing_s - truth_s) < 10 * 86400,
              "crossing %s within 10 days of the truth" % view.crossing_s)
        # The plot: points left to right, the limit's line inside the frame above the
        # latest values, the crossing right of the last test, the line rising to it.
        g = H.plot_geometry(view, 600, 300)
        left, top, right, bottom = g["frame"]
        xs = [x for x, _ in g["points"]]
        check(xs == sorted(xs) and left <= xs[0] and xs[-1] <= right, "points in time order inside the frame")
        check(g["limit_y"] is not None and top <= g["limit_y"] < min(y for _, y in g["points"]),
              "tolerance line above every point (y %s)" % g["limit_y"])
        check(g["crossing_x"] is not None and xs[-1] < g["crossing_x"] <= right,
              "crossing marker right of the last test (x %s, last %s)" % (g["crossing_x"], xs[-1]))
        (x0, y0), (x1, y1) = g["line"]
        y_at_crossing = y0 + (y1 - y0) * (g["crossing_x"] - x0) / (x1 - x0)
        check(abs(y_at_crossing - g["limit_y"]) < 3, "the line meets the tolerance at the crossing (%.1f px off)"
              % abs(y_at_crossing - g["limit_y"]))

        # The widget, never shown: its refresh ingests once more (nothing new) and reads the same.
        w = H.HistoryTrend(config)
        w.effect_box.setCurrentText("backlash_x")
        w.refresh()
        snap = w.snapshot()
        check(snap["points"] == 60 and abs(snap["slope_per_day"] - view.slope_per_day) < 1e-9,
              "widget snapshot %s" % snap)
        w.effect_box.setCurrentText("circularity")  # G: no limit in the INI, no crossing
        snap = w.snapshot()
        check(snap["points"] == 60 and snap["limit"] is None and snap["crossing_s"] is None,
              "circularity: 60 points, no limit, no crossing (%s)" % snap)
        # A series result in the folder (3 planes by `circdiag simulate`, fixed seeds, then
        # `circdiag series --json`): its joint values are choices and points, nothing breaks.
        names = H.effect_names()
        check(all(n in names for n in ("squareness_xy", "squareness_zx", "squareness_yz")),
              "the series' joined names are choices")
        csvs = []
        for k, (plane, inject) in enumerate([("XY", "backlash_x=8,backlash_y=5,squareness=20"),
                                             ("ZX", "backlash_z=10,backlash_x=8,squareness=-30"),
                                             ("YZ", "backlash_y=5,backlash_z=10,squareness=40")]):
            csv = os.path.join(work, "%s.csv" % plane)
            args = [a.circdiag, "simulate", "--radius", "30", "--feed", "1500", "--inject", inject,
                    "--seed", str(61 + k), "--plane", plane, "-o", csv] + (["--arc=-20:220"] if k else [])
            subprocess.run(args, check=True, stdout=subprocess.DEVNULL)
            with open(csv) as f:
                text = f.read()
            with open(csv, "w") as f:
                f.write("# machine: mill-7\n# time: 2026-05-11T08:0%d:00Z\n" % k + text)
            csvs.append(csv)
        subprocess.run([a.circdiag, "series"] + csvs + ["--json", os.path.join(res, "series-20260511-0800-3.json")],
                       check=True, stdout=subprocess.DEVNULL)
        w.effect_box.setCurrentText("squareness_zx")
        snap = w.snapshot()
        check(snap["points"] == 1 and w.view is not None and abs(w.view.points[0][1] + 30) < 4.5,
              "squareness_zx: the series' joint value (%s)" % snap)
        g = H.plot_geometry(w.view, 600, 300) if w.view else {"points": []}
        check(len(g["points"]) == 1, "one point drawn")
        w.effect_box.setCurrentText("backlash_x")
        check(w.snapshot()["points"] == 61, "backlash_x: the 60 tests and the series' joint value (%s)" % w.snapshot())
        # Bad set-ups: one line, no view, no exception.
        other = PanelConfig(ini_path=ini, circdiag_bin=a.circdiag)
        other.ini["CIRCDIAG"]["MACHINE_NAME"] = "no-such-machine"
        view, text = H.load_trend(other, "backlash_x")
        check(view is None and "no values" in text and "\n" not in text, "unknown machine: %r" % text)
        other.ini["CIRCDIAG"]["HISTORY_DB"] = "postgresql://nobody@127.0.0.1:1/none"
        view, text = H.load_trend(other, "backlash_x")
        check(view is None and text and "\n" not in text, "unreachable database: %r" % text)
        del app
    finally:
        shutil.rmtree(work, ignore_errors=True)
    print("%d failures" % len(FAILS))
    return 1 if FAILS else 0


if __name__ == "__main__":
    sys.exit(main())
