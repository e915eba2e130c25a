#!/usr/bin/python3
"""The panel's results reader on broken folders: never raises, never shows old data as new.

  test_results_reader.py --circdiag BIN
"""
import argparse
import datetime
import warnings
import json
import os
import shutil
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(HERE)), "ui-panel"))
from circdiag_panel import results as R  # noqa: E402
from circdiag_panel import trace as T  # noqa: E402

FAILS = []


def check(cond, what):
    print("%s: %s" % ("PASS" if cond else "FAIL", what), flush=True)
    if not cond:
        FAILS.append(what)
    return cond


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--circdiag", required=True)
    a = p.parse_args()
    work = tempfile.mkdtemp(prefix="circdiag-readertest-")
    d = os.path.join(work, "res")
    os.makedirs(d)
    csv = os.path.join(d, "circdiag-20260101-000000-1.csv")
    js = os.path.join(d, "circdiag-20260101-000000-1.json")
    subprocess.run([a.circdiag, "simulate", "--radius", "40", "--feed", "1500", "--inject", "backlash_y=5",
                    "-o", csv], check=True, stdout=subprocess.DEVNULL)
    subprocess.run([a.circdiag, "analyze", csv, "--json", js], check=True, stdout=subprocess.DEVNULL)
    good = open(js, "rb").read()

    lr = R.read_latest(os.path.join(work, "nope"))
    check(lr.freshness == "missing" and lr.result is None, "no folder: missing")
    lr = R.read_latest(d)
    check(lr.freshness == "missing", "no latest.json: missing")
    os.symlink(os.path.basename(js), os.path.join(d, "latest.json"))
    lr = R.read_latest(d)
    check(lr.freshness == "new" and lr.csv_path == csv, "good result: new, capture found (%s)" % lr.message)
    # traces: from the JSON trace when there is one, else from the CSV
    tr, problem = T.traces_for(lr.result, lr.csv_path)
    check(tr is not None and tr.has("ccw_measured_um") and tr.has("cw_measured_um"), "traces (%s)" %
          (problem or tr.source))
    noj = dict(lr.result)
    noj.pop("trace", None)
    tr2, problem = T.traces_for(noj, lr.csv_path)
    check(tr2 is not None and tr2.source.startswith("capture CSV"), "traces from the CSV without a JSON trace")
    if tr is not None and tr2 is not None and tr.source == "result trace":
        import numpy as np
        # the fallback keeps a few degrees of overlap near the start that the analyser trims to 360°
        diff = np.abs(tr.series["ccw_measured_um"] - tr2.series["ccw_measured_um"])
        share = float(np.mean(diff < 0.05))
        check(share > 0.9 and np.nanmax(diff) < 2.0, "CSV traces agree with the JSON trace: %.0f%% of the bins "
              "within 0.05 um, max diff %.2f um" % (100 * share, np.nanmax(diff)))

    # a ZX arc (t,z_cmd,x_cmd,z_fb,x_fb): the CSV fallback reads the plane's columns by name, the angle from +Z
    # (the fallback bins by the commanded angle and keeps the settling the analyser leaves out: within the
    # 0.2 um noise of the JSON trace; the axes swapped are 1.1 um off)
    zcsv, zjs = os.path.join(work, "zx.csv"), os.path.join(work, "zx.json")
    subprocess.run([a.circdiag, "simulate", "--plane", "ZX", "--arc", "-20:220", "--radius", "40", "--feed", "1500",
                    "--inject", "backlash_z=6", "--seed", "2", "-o", zcsv], check=True, stdout=subprocess.DEVNULL)
    subprocess.run([a.circdiag, "analyze", zcsv, "--json", zjs], check=True, stdout=subprocess.DEVNULL)
    with open(zjs) as f:
        zres = json.load(f)
    import numpy as np
    tj, _ = T.traces_from_json(zres)
    nj = dict(zres)
    nj.pop("trace")
    tc, problem = T.traces_for(nj, zcsv)
    if check(tc is not None and tj is not None, "ZX arc: traces from its CSV (%s)" % problem):
        both = np.isfinite(tj.series["ccw_measured_um"]) & np.isfinite(tc.series["ccw_measured_um"])
        diff = np.abs(tj.series["ccw_measured_um"] - tc.series["ccw_measured_um"])[both]
        outside = [d_ for d_, v in zip(tc.deg, tc.series["ccw_measured_um"])
                   if np.isfinite(v) and 2.0 < (d_ + 20.0) % 360.0 - 220.0 < 138.0]
        check(both.sum() > 200 and float(np.median(diff)) < 0.3 and not outside,
              "ZX arc: the CSV's (z, x) traces agree with the JSON trace (%d bins, median diff %.3f um) and "
              "have no bin in the 140 deg the arc leaves out (%d)" % (both.sum(), float(np.median(diff)), len(outside)))

    cases = {
        "empty file": b"",
        "half a file": good[: len(good) // 2],
        "binary garbage": bytes(range(256)) * 10,
        "a JSON list": b"[1, 2, 3]",
        "missing keys": json.dumps({"test": {}, "model": {"effects": []}}).encode(),
        "verdict not a bool": good.replace(b'"ok": true', b'"ok": "yes"').replace(b'"ok": false', b'"ok": "no"'),
        "NaN circularity": good.replace(b'"G_bidirectional_um": ', b'"G_bidirectional_um": NaN, "x": '),
    }
    for name, data in cases.items():
        with open(js, "wb") as f:
            f.write(data)
        lr = R.read_latest(d)
        check(lr.freshness == "corrupt" and lr.result is None, "%s: corrupt (%s)" % (name, lr.message))
    os.unlink(js)
    lr = R.read_latest(d)
    check(lr.freshness == "corrupt" and lr.result is None, "dangling latest.json: corrupt (%s)" % lr.message)
    with open(js, "wb") as f:
        f.write(good)
    old = datetime.datetime.now().astimezone() + datetime.timedelta(days=3)
    lr = R.read_latest(d, max_age_s=3600, now=old)
    check(lr.freshness == "stale" and not lr.ok_from_files, "3 days later: stale, not OK")
    with open(os.path.join(d, "status.json"), "w") as f:
        f.write('{"ok": false, "fault_code": 10, "fault": "overrun", "fault_kind": "test", '
                '"message": "samples were lost", "result": null}')
    lr = R.read_latest(d)
    check(lr.freshness == "superseded" and "samples were lost" in lr.message, "overrun after it: superseded")
    with open(os.path.join(d, "status.json"), "w") as f:
        f.write("{not json")
    lr = R.read_latest(d)
    check(lr.freshness == "new" and lr.status is None and lr.status_problem, "corrupt status.json is ignored")
    with open(csv, "w") as f:
        f.write("t,x_cmd,y_cmd,x_fb,y_fb\n1,2\nfoo\n")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        check(T.traces_from_csv(csv, [0, 0], 40)[0] is None, "broken CSV: no traces, no exception")
    h = R.read_history(d)
    check(len(h) == 1 and h[0].problem is None, "history of one test")
    # the one staleness decision with the pins live (issue 18): a young stored result beside the
    # analyser's no-result is STORED, never NEW; the pins of a finished test leave it NEW
    no_result = {"ok": False, "fault-code": 1, "result-ready": False, "circularity-um": 0.0}
    check(R.freshness_with_pins("new", no_result) == "stored", "new + pins no-result -> stored")
    check(R.freshness_with_pins("new", {"ok": True, "fault-code": 0}) == "new", "new + pins ok -> new")
    check(R.freshness_with_pins("new", {"ok": False, "fault-code": 2}) == "new",
          "new + out-of-tolerance -> new (the result is this analyser's)")
    check(R.freshness_with_pins("new", None) == "new", "no pins: the files decide")
    check(R.freshness_with_pins("stale", no_result) == "stale", "stale stays stale")
    shutil.rmtree(work, ignore_errors=True)
    print("all checks passed" if not FAILS else "%d checks failed" % len(FAILS))
    return 1 if FAILS else 0


if __name__ == "__main__":
    sys.exit(main())
