#!/usr/bin/python3
"""End-to-end tests on the real LinuxCNC (simulated machine of hal/sim).

  e2e.py CASE --build BUILD_DIR [--work DIR]

Each case starts LinuxCNC through hal/sim/run-circle-test (one HAL at a
time: CTest's RESOURCE_LOCK hal plus the runner's /tmp/circdiag-hal.lock),
then checks what a user would check: the circle-diag.* pins, the JSON in
the results folder, the production gate's outcome, the fault codes, that
nothing half-written is left. Prints one line per check and exits 1 on
the first failure.
"""
import argparse
import calendar
import glob
import json
import math
import os
import random
import shutil
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(os.path.dirname(HERE))
RUNNER = os.path.join(REPO, "hal", "sim", "run-circle-test")

# The core's simulator tests: 10 % of the injected size or 0.3 µm, whichever is larger.
REL_TOL, ABS_TOL = 0.10, 0.3

FAILED = []


def check(cond, what):
    print(("ok   " if cond else "FAIL ") + what, flush=True)
    if not cond:
        FAILED.append(what)
    return cond


def near(got, want, what, rel=REL_TOL, abs_tol=ABS_TOL):
    tol = max(abs_tol, rel * abs(want))
    return check(got is not None and abs(got - want) <= tol,
                 "%s = %s, injected %g (tolerance %.2g)" % (what, "%.3f" % got if got is not None else None, want, tol))


class Run:
    def __init__(self, args, results, extra):
        self.status_path = os.path.join(args.work, "status-%d.json" % len(os.listdir(args.work)))
        cmd = [RUNNER, "--build", args.build, "--results", results, "--status", self.status_path,
               "--timeout", "240"] + extra
        print("$ " + " ".join(cmd), flush=True)
        t0 = time.time()
        p = subprocess.run(cmd, capture_output=True, text=True)
        self.seconds = time.time() - t0
        self.rc, self.out, self.err = p.returncode, p.stdout, p.stderr
        sys.stdout.write(p.stdout)
        sys.stdout.write(p.stderr)
        self.status = None
        if os.path.exists(self.status_path):
            with open(self.status_path) as f:
                self.status = json.load(f)
        if not check(self.status is not None and self.status.get("error") is None,
                     "the runner finished its steps (rc %d, %.1f s)" % (self.rc, self.seconds)):
            raise SystemExit(finish())

    def runs(self):
        return [s for s in self.status["steps"] if s["step"] == "run"]

    def tests(self):
        return [s for s in self.runs() if "production_gate" not in s["program"] and "park" not in s["program"]]

    def gates(self):
        return [s for s in self.runs() if "production_gate" in s["program"]]


def pin(step, name):
    return step["pins"].get("circle-diag." + name)


def effect_from_json(doc, name, param=None):
    for e in doc["model"]["effects"]:
        if e["name"] == name:
            return e["params"][param] if param else list(e["params"].values())[0]
    return None


def simulated_capture(args, inject):
    """A simulated R50 F2000 capture (circdiag simulate) in the work folder: its path, or None after a failed check."""
    csv = os.path.join(args.work, "sim.csv")
    p = subprocess.run([os.path.join(args.build, "cli", "circdiag"), "simulate", "--radius", "50", "--feed", "2000",
                        "--inject", inject, "-o", csv], capture_output=True, text=True)
    return csv if check(p.returncode == 0, "circdiag simulate (%s)" % p.stderr.strip()) else None


def load_latest(results):
    with open(os.path.join(results, "latest.json")) as f:
        return json.load(f)


def nothing_half_written(results):
    names = os.listdir(results)
    check(not [n for n in names if ".tmp." in n], "no temporary files left in the results folder")
    bad = []
    for n in names:
        if n.endswith(".json"):
            try:
                with open(os.path.join(results, n)) as f:
                    json.load(f)
            except (OSError, ValueError):
                bad.append(n)
    check(not bad, "every JSON file in the results folder is complete (%s)" % (", ".join(bad) or "all parse"))
    for n in ("latest.json", "latest.png", "latest.csv"):
        p = os.path.join(results, n)
        if os.path.lexists(p):
            check(os.path.exists(p), "%s points to an existing file" % n)


def gate_blocked(step):
    return not step["completed"] and any("production blocked" in m["text"] for m in step["messages"])


def check_effects(args, inject, expect, extra=None, model=None):
    """Inject effects, run the test, compare pins and JSON with the injection."""
    results = os.path.join(args.work, "results")
    extra = list(extra or [])
    if model:
        extra += ["--effects", model]
    r = Run(args, results, ["--inject", inject] + extra)
    t = r.tests()[0]
    check(t["captured"] and pin(t, "result-ready"), "a result is ready after the test")
    doc = load_latest(results)
    check(doc["test"]["runs"] == ["ccw", "cw"], "the JSON has a CCW and a CW run")
    for (effect, param), want in expect.items():
        pin_name = effect.replace("_", "-") + "-" + param.replace("_", "-")
        got_pin = pin(t, pin_name)
        near(got_pin, want, "pin circle-diag.%s" % pin_name)
        got_json = effect_from_json(doc, effect, param)
        check(got_json is not None and got_pin is not None and abs(got_json - got_pin) <= 1e-4 * max(1, abs(got_pin)),
              "JSON %s.%s = %s agrees with the pin" % (effect, param, got_json))
    check(pin(t, "samples") > 1000, "circle-diag.samples = %s" % pin(t, "samples"))
    nothing_half_written(results)
    return r, t, doc


# ---------------------------------------------------------------- cases

def case_good_machine(args):
    """A good machine: ok true, small effects, and the gate lets production run."""
    results = os.path.join(args.work, "results")
    r = Run(args, results, ["--radius", "50", "--feed", "2000", "--gate"])
    t = r.tests()[0]
    check(pin(t, "ok") is True and pin(t, "fault-code") == 0, "ok true, fault-code 0 on a good machine")
    check(t["pins"].get("circle-capture.gate-ok") is True, "circle-capture.gate-ok true (analyser alive)")
    check(pin(t, "circularity-um") < 5, "circularity %.2f um < 5 um" % pin(t, "circularity-um"))
    for e in ("backlash-x-um", "backlash-y-um", "squareness-urad", "scale-mismatch-ppm"):
        v = pin(t, e)
        check(v is not None and abs(v) < (1.0 if "um" in e else 3.0), "%s = %.3f near 0" % (e, v))
    near(pin(t, "radius-mm"), 50, "radius-mm", rel=1e-3)
    near(pin(t, "feed-mm-min"), 2000, "feed-mm-min", rel=1e-2)
    g = r.gates()[-1]
    check(g["completed"] and not gate_blocked(g), "the production gate program runs to its end")
    check(r.rc == 0, "runner exit code 0 (gate passed)")
    st = t["diag_status"]  # as it was while the machine was on (switching it off drops the result)
    check(st["ok"] is True and st["result"] and os.path.exists(os.path.join(results, st["result"])),
          "status.json says ok and names an existing result")
    check(os.path.getsize(os.path.join(results, "latest.png")) > 1000, "latest.png is a plot")
    # test.time is the result's time in UTC (DESIGN.md), whatever the controller's time zone
    with open(os.path.join(results, st["result"])) as f:
        stamp = json.load(f)["test"].get("time", "")
    try:
        age_s = time.time() - calendar.timegm(time.strptime(stamp, "%Y-%m-%dT%H:%M:%SZ"))
    except ValueError:
        age_s = None
    check(age_s is not None and -5 <= age_s < 900, "test.time %r is UTC and of this run (%s s old)" % (stamp, age_s))
    nothing_half_written(results)


def case_backlash_squareness(args):
    check_effects(args, "backlash_x=8,squareness=20",
                  {("backlash_x", "um"): 8, ("squareness", "urad"): 20, ("backlash_y", "um"): 0},
                  ["--radius", "50", "--feed", "2000"])


def case_servo_scale_backlash_y(args):
    check_effects(args, "servo_mismatch=1,scale_mismatch=30,backlash_y=5",
                  {("servo_mismatch", "ms"): 1, ("scale_mismatch", "ppm"): 30, ("backlash_y", "um"): 5,
                   ("backlash_x", "um"): 0},
                  ["--radius", "40", "--feed", "3000"])


def case_spike_cyclic(args):
    check_effects(args, "reversal_spike_x=8,cyclic_y=3,cyclic_y.pitch_mm=10",
                  {("reversal_spike_x", "um"): 8, ("cyclic_y", "um"): 3, ("cyclic_y", "pitch_mm"): 10,
                   ("backlash_x", "um"): 0},
                  ["--radius", "40", "--feed", "3000"],
                  model="default,reversal_spike_x,cyclic_y")


def case_spike_backlash(args):
    """A spike and a gap on the same axis: friction on the motor, the gap in front of the load; the
    drive train's signature (effect_util.h walk_drive_train) tells them apart (before session 9 they
    traded off: backlash_x=4 with a 6 um spike gave 3.8 and 5.6 on the core's simulator; now 4.02, 5.97)."""
    check_effects(args, "backlash_x=4,reversal_spike_x=6",
                  {("backlash_x", "um"): 4, ("reversal_spike_x", "um"): 6, ("backlash_y", "um"): 0},
                  ["--radius", "40", "--feed", "3000"],
                  model="default,reversal_spike_x")


def case_motor_feedback(args):
    """Measured by the motor encoder: backlash and squareness are invisible, the servo is not."""
    results = os.path.join(args.work, "results")
    r = Run(args, results, ["--source", "motor", "--inject", "backlash_x=8,squareness=20,servo_mismatch=1",
                            "--radius", "40", "--feed", "3000"])
    t = r.tests()[0]
    near(pin(t, "servo-mismatch-ms"), 1, "servo-mismatch-ms through the motor encoder")
    check(abs(pin(t, "backlash-x-um")) < 0.3, "backlash-x-um %.3f: invisible to the motor encoder" % pin(t, "backlash-x-um"))
    check(abs(pin(t, "squareness-urad")) < 1, "squareness-urad %.3f: invisible to the motor encoder" % pin(t, "squareness-urad"))
    doc = load_latest(results)
    check(doc["circdiag"]["measured_by"] == "joint-feedback" and "backlash_x" in doc["circdiag"]["blind_to"],
          "the JSON says the source is joint feedback and blind to backlash")


def case_bad_machine_gate(args):
    """Out of tolerance: ok false (fault 2), the gate aborts production with its message."""
    results = os.path.join(args.work, "results")
    r = Run(args, results, ["--inject", "backlash_x=12", "--circularity-um", "6", "--radius", "40",
                            "--feed", "3000", "--gate"])
    t = r.tests()[0]
    check(pin(t, "ok") is False and pin(t, "fault-code") == 2, "ok false, fault-code 2 (out of tolerance)")
    check(pin(t, "result-ready") is True, "the result is still published (result-ready)")
    g = r.gates()[-1]
    check(gate_blocked(g), "the gate program aborted with 'production blocked'")
    check(not g["completed"], "production did not reach its end")
    check(r.rc == 3 and "BLOCKED" in r.out, "runner exit code 3 and 'BLOCKED' printed")
    st = t["diag_status"]
    check(st["fault"] == "out-of-tolerance" and "circularity" in st["message"], "status.json gives the reason")


def case_fault_interrupted(args):
    """Abort mid-way and a long feed hold: partial test (11), ok false, gate blocked; a good test clears it."""
    results = os.path.join(args.work, "results")
    prog = "circdiag_run.ngc"
    steps = ";".join(["run=%s" % prog, "run=%s@abort:3" % prog, "run=production_gate.ngc",
                      "run=%s@pause:3:2" % prog, "run=%s" % prog, "run=production_gate.ngc"])
    r = Run(args, results, ["--steps", steps, "--radius", "40", "--feed", "3000"])
    good1, aborted, paused, good2 = r.tests()
    gate_bad, gate_good = r.gates()
    check(pin(good1, "ok") is True, "first test ok")
    check(pin(aborted, "ok") is False and pin(aborted, "fault-code") == 11,
          "aborted test: ok false, fault-code 11 (partial), was %s" % pin(aborted, "fault-code"))
    check(pin(aborted, "result-ready") is False, "aborted test: result-ready false")
    check(gate_blocked(gate_bad), "the gate blocks production after the aborted test")
    check(pin(paused, "ok") is False and pin(paused, "fault-code") == 11,
          "feed hold: ok false, fault-code 11, was %s" % pin(paused, "fault-code"))
    check(pin(good2, "ok") is True and pin(good2, "fault-code") == 0, "the next good test clears it")
    check(gate_good["completed"], "production runs again")
    faults = glob.glob(os.path.join(results, "*.fault.json"))
    check(len(faults) == 2, "two fault records written (%d)" % len(faults))
    doc = load_latest(results)
    check(doc["circdiag"]["test_seq"] == good2["test_seq"], "latest.json is the last good test")
    nothing_half_written(results)


def case_fault_overrun(args):
    """The analyser stalls (SIGSTOP) longer than the stream holds: overrun (10); a good test clears it;
    the result goes stale after MAX_AGE_S (3) and the gate closes again."""
    results = os.path.join(args.work, "results")
    prog = "circdiag_run.ngc"
    steps = ";".join(["run=%s@stall:2:3" % prog, "run=production_gate.ngc", "run=%s" % prog,
                      "run=production_gate.ngc", "sleep=6", "run=production_gate.ngc"])
    r = Run(args, results, ["--steps", steps, "--depth", "1000", "--radius", "40", "--feed", "3000",
                            "--max-age-s", "5"])
    stalled, good = r.tests()
    gate_overrun, gate_fresh, gate_stale = r.gates()
    check(stalled["pins"].get("circle-capture.overruns", 0) > 0,
          "circle-capture.overruns = %s > 0" % stalled["pins"].get("circle-capture.overruns"))
    check(pin(stalled, "ok") is False and pin(stalled, "fault-code") == 10,
          "stalled analyser: ok false, fault-code 10 (overrun), was %s" % pin(stalled, "fault-code"))
    check(gate_blocked(gate_overrun), "the gate blocks production after the overrun")
    check(pin(good, "ok") is True, "the next good test clears it")
    check(gate_fresh["completed"], "production runs on the fresh result")
    check(pin(gate_stale, "fault-code") == 3 and pin(gate_stale, "ok") is False,
          "%.0f s later (MAX_AGE_S 5): fault-code 3 (stale), was %s" % (pin(gate_stale, "age-s") or 0,
                                                                     pin(gate_stale, "fault-code")))
    check(gate_blocked(gate_stale), "the gate blocks production on the stale result")
    nothing_half_written(results)


def case_fault_killed(args):
    """The analyser is killed during a test: ok stays false, the realtime watchdog drops gate-ok, nothing
    half-written; after a restart the lost test is reported (15) until a good test clears it."""
    results = os.path.join(args.work, "results")
    # a good result first; then SIGKILL the idle analyser while its pins say ok: the watchdog must close the gate
    prog = "circdiag_run.ngc"
    r0 = Run(args, results, ["--steps", "run=%s;signal=KILL;run=production_gate.ngc" % prog,
                             "--radius", "40", "--feed", "3000"])
    check(pin(r0.tests()[0], "ok") is True, "a good result before the kill")
    check_gate_falls(r0, "KILL")
    check(gate_blocked(r0.gates()[-1]), "the production program is refused after the analyser was killed")
    before = set(os.listdir(results))
    r = Run(args, results, ["--fault", "kill", "--fault-at", "3", "--gate", "--radius", "40", "--feed", "3000"])
    t = r.tests()[0]
    check(pin(t, "ok") is False, "ok false after the analyser was killed mid-test")
    check(t["pins"].get("circle-capture.analyser-alive") is False and t["pins"].get("circle-capture.gate-ok") is False,
          "circle-capture.analyser-alive and gate-ok false (watchdog)")
    check(gate_blocked(r.gates()[-1]), "the gate blocks production")
    new = set(os.listdir(results)) - before - {"run-status.json"}
    check(not [n for n in new if n.endswith((".csv", ".png")) or (n.endswith(".json") and n != "status.json")],
          "the killed analyser wrote no result files (%s)" % sorted(new))
    nothing_half_written(results)
    r2 = Run(args, results, ["--gate-before", "--gate", "--radius", "40", "--feed", "3000"])
    g0 = r2.gates()[0]
    check(pin(g0, "fault-code") == 15 and pin(g0, "ok") is False,
          "after restart: fault-code 15 (lost test), was %s" % pin(g0, "fault-code"))
    check(gate_blocked(g0), "the gate blocks production until a new test")
    check(pin(r2.tests()[0], "ok") is True, "the next good test clears it")
    check(r2.gates()[-1]["completed"] and r2.rc == 0, "production runs again")


def signal_steps(r, name):
    return [s for s in r.status["steps"] if s["step"] == "signal" and s["signal"] == name]


def check_gate_falls(r, name):
    """The signal step: gate-ok was true before, fell without the analyser's help; print the time."""
    s = signal_steps(r, name)[0]
    check(s["pins_before"].get("circle-capture.gate-ok") is True, "gate-ok true before SIG%s" % name)
    fell = s.get("gate_fall_s")
    check(fell is not None, "circle-capture.gate-ok and analyser-alive fell after SIG%s" % name)
    if fell is not None:
        print("FIGURE gate-fall SIG%s: %.3f s from the signal to gate-ok false (heartbeat-timeout-ms %s)"
              % (name, fell, 1000), flush=True)
    check(s["pins"].get("circle-capture.gate-ok") is False, "gate-ok false after SIG%s" % name)
    return s


def case_fault_hung(args):
    """The analyser hangs (SIGSTOP) while its pins still say ok: the realtime watchdog closes the gate within
    heartbeat-timeout-ms, production is refused; when it runs again (SIGCONT) the gate opens again."""
    results = os.path.join(args.work, "results")
    prog = "circdiag_run.ngc"
    steps = ";".join(["run=%s" % prog, "signal=STOP", "run=production_gate.ngc", "signal=CONT",
                      "run=production_gate.ngc"])
    r = Run(args, results, ["--steps", steps, "--radius", "40", "--feed", "3000"])
    t = r.tests()[0]
    check(pin(t, "ok") is True, "a good result before the hang")
    s = check_gate_falls(r, "STOP")
    check(s["pins"].get("circle-diag.ok") is True,
          "circle-diag.ok still true on the stopped analyser's pin (only the watchdog can close the gate)")
    hung_gate, resumed_gate = r.gates()
    check(gate_blocked(hung_gate) and not hung_gate["completed"],
          "the production program is refused while the analyser hangs")
    cont = signal_steps(r, "CONT")[0]
    check(cont.get("alive_again_s") is not None, "analyser-alive back after SIGCONT (%.3f s)" % (cont.get("alive_again_s") or -1))
    check(resumed_gate["completed"] and r.rc == 0, "production runs again once the analyser runs")


def case_soak(args):
    """N circle tests in a row in ONE LinuxCNC session: every result present and right, the analyser's
    memory flat (RSS per test), no stream overrun."""
    n = int(os.environ.get("CIRCDIAG_SOAK_TESTS", "50"))
    results = os.path.join(args.work, "results")
    inject = {("backlash_x", "um"): 8, ("backlash_y", "um"): 5}
    steps = ";".join(["run=circdiag_run.ngc"] * n)
    t0 = time.monotonic()
    r = Run(args, results, ["--steps", steps, "--inject", "backlash_x=8,backlash_y=5", "--radius", "10",
                            "--feed", "3000", "--timeout", "900", "--quiet"])
    wall_s = time.monotonic() - t0
    tests = r.tests()
    check(len(tests) == n, "%d tests run in one session" % len(tests))
    wrong, rss = [], []
    for i, t in enumerate(tests):
        got = {k: pin(t, k[0].replace("_", "-") + "-" + k[1]) for k in inject}
        good = t["captured"] and pin(t, "result-ready") and pin(t, "last-test-seq") == t["test_seq"] and all(
            got[k] is not None and abs(got[k] - v) <= max(ABS_TOL, REL_TOL * v) for k, v in inject.items())
        if not good:
            wrong.append("test %d: %s" % (i + 1, got))
        rss.append(t.get("analyser_rss_kb"))
        print("FIGURE soak test %2d: seq %s backlash_x %.2f backlash_y %.2f um, circularity %.2f um, "
              "analyser RSS %s kB, overruns %s" % (i + 1, t["test_seq"], got[("backlash_x", "um")] or 0,
                                                 got[("backlash_y", "um")] or 0, pin(t, "circularity-um") or 0,
                                                 rss[-1], t["pins"].get("circle-capture.overruns")), flush=True)
    check(not wrong, "every result present and the injected backlash recovered (%s)" % ("; ".join(wrong[:3]) or
                                                                                     "all %d" % n))
    jsons = [f for f in glob.glob(os.path.join(results, "circdiag-*.json")) if not f.endswith(".fault.json")]
    seqs = set()
    for f in jsons:
        with open(f) as fh:
            seqs.add(json.load(fh)["circdiag"]["test_seq"])
    check(len(seqs) == n, "%d result files with distinct test numbers in the results folder" % len(seqs))
    overruns = tests[-1]["pins"].get("circle-capture.total-overruns") if tests else None
    check(overruns == 0, "circle-capture.total-overruns = %s after %d tests" % (overruns, n))
    if rss and None not in rss:
        k = min(4, len(rss) - 1)
        settled = rss[k]
        growth = max(rss[k:]) - settled
        print("FIGURE soak RSS: first %d kB, after test 5 %d kB, last %d kB, max growth after test 5 %d kB; "
              "%d tests in %.0f s" % (rss[0], settled, rss[-1], growth, n, wall_s), flush=True)
        check(growth < 4096, "analyser memory flat: RSS grows %d kB from test 5 to %d (< 4096 kB)" % (growth, n))
    else:
        check(False, "analyser RSS recorded for every test (%s)" % rss[:5])
    nothing_half_written(results)


CONFIG_OK = """[CIRCDIAG]
CIRCULARITY_UM = 20
EFFECT_MAX = backlash_x=10
MAX_AGE_S = 86400
EFFECTS = default
X_JOINT = 0
Y_JOINT = 1
X_MEAS_SIGNAL = x-scale
Y_MEAS_SIGNAL = y-scale
MEASURED_BY = linear-scale
"""


def config_with(changes):
    """CONFIG_OK with KEY=VALUE lines replaced, added, or (VALUE None) removed."""
    lines = [l for l in CONFIG_OK.splitlines() if l.split(" = ")[0] not in changes]
    return "\n".join(lines + ["%s = %s" % (k, v) for k, v in changes.items() if v is not None]) + "\n"


def replay_fault(args, name, csv, changes, want_code, want_rc, words):
    """circle_diag --replay with a configuration: one error line, status.json ok false with the fault code."""
    exe = os.path.join(args.build, "component", "circle_diag")
    res = os.path.join(args.work, "bad-config-" + name)
    cfg = os.path.join(args.work, name + ".ini")
    with open(cfg, "w") as f:
        f.write(config_with(changes))
    p = subprocess.run([exe, "--replay", csv, "--results", res, "--config", cfg], capture_output=True, text=True)
    with open(os.path.join(res, "status.json")) as f:
        st = json.load(f)
    lines = [l for l in p.stderr.splitlines() if l.strip()]
    said = lines[0] if lines else st["message"]
    check(p.returncode == want_rc and st["ok"] is False and st["fault_code"] == want_code and
          all(w in st["message"] for w in words) and (want_rc != 2 or len(lines) == 1),
          "%s: exit %d, ok %s, fault %s (%s): %s" % (name, p.returncode, st["ok"], st["fault_code"], st["fault"], said))
    return st


def write_csv_variant(src, dst, change):
    with open(src) as f:
        rows = f.read().splitlines()
    head = rows[0].split(",")
    out = [rows[0]]
    for r in rows[1:]:
        if not r or r.startswith("#"):
            continue
        d = dict(zip(head, r.split(",")))
        change(d)
        out.append(",".join(d[h] for h in head))
    with open(dst, "w") as f:
        f.write("\n".join(out) + "\n")


def case_bad_config(args):
    """Bad configuration, without HAL: each one a clear message, ok false and its own fault code."""
    csv = simulated_capture(args, "backlash_x=4")
    if csv is None:
        return
    # the good configuration passes (no false alarm), also with the expected test stated
    exe = os.path.join(args.build, "component", "circle_diag")
    cfg = os.path.join(args.work, "good.ini")
    with open(cfg, "w") as f:
        f.write(config_with({"TEST_RADIUS_MM": 50, "TEST_FEED_MM_MIN": 2000}))
    p = subprocess.run([exe, "--replay", csv, "--results", os.path.join(args.work, "good"), "--config", cfg],
                       capture_output=True, text=True)
    check(p.returncode == 0 and '"fault_code": 0' in p.stdout, "the good configuration: ok (%s)" % p.stderr.strip())
    # tolerances: 17
    replay_fault(args, "circularity-missing", csv, {"CIRCULARITY_UM": None}, 17, 2, ["CIRCULARITY_UM is missing"])
    replay_fault(args, "circularity-negative", csv, {"CIRCULARITY_UM": "-5"}, 17, 2, ["CIRCULARITY_UM", "positive"])
    replay_fault(args, "circularity-text", csv, {"CIRCULARITY_UM": "twenty"}, 17, 2, ["CIRCULARITY_UM", "'twenty'"])
    replay_fault(args, "effect-max-unknown", csv, {"EFFECT_MAX": "backlash_w=3"}, 17, 2, ["EFFECT_MAX", "backlash_w"])
    # a gate limit on what the source cannot see (joint feedback is blind to backlash and squareness): 17
    replay_fault(args, "effect-max-blind", csv, {"MEASURED_BY": "joint-feedback", "EFFECT_MAX": "backlash_x=10,squareness=50"},
                 17, 2, ["EFFECT_MAX", "backlash_x, squareness", "cannot see"])
    # models: 18
    replay_fault(args, "effects-unknown", csv, {"EFFECTS": "default,backlash_q"}, 18, 2, ["EFFECTS", "backlash_q"])
    models = os.path.join(args.work, "other-models")
    os.makedirs(models, exist_ok=True)
    for n in ("recognition-svm.yml", "recognition-rbf.yml"):
        with open(os.path.join(REPO, "models", n)) as f:
            text = f.read()
        text = text.replace("16 sectors of 22.5deg", "8 sectors of 45deg")  # trained on other features
        with open(os.path.join(models, n), "w") as f:
            f.write(text)
    replay_fault(args, "models-other-features", csv, {"MODELS": models}, 18, 2, ["recognition models", "MODELS"])
    replay_fault(args, "models-missing", csv, {"MODELS": os.path.join(args.work, "no-such-models")}, 18, 2,
                 ["recognition models"])
    # wiring: 19 (the capture as a wrongly wired HAL file would record it)
    swapped = os.path.join(args.work, "x-meas-is-y.csv")
    write_csv_variant(csv, swapped, lambda d: d.__setitem__("x_fb", d["y_fb"]))
    replay_fault(args, "x-meas-wired-to-y", swapped, {}, 19, 1, ["measured X does not follow", "x-scale"])
    still = os.path.join(args.work, "x-cmd-is-z.csv")
    write_csv_variant(csv, still, lambda d: d.__setitem__("x_cmd", "10.0000000"))
    replay_fault(args, "x-joint-wired-to-z", still, {}, 19, 1, ["commanded X", "X_JOINT"])
    same = os.path.join(args.work, "y-joint-is-x.csv")
    write_csv_variant(csv, same, lambda d: (d.__setitem__("y_cmd", d["x_cmd"]), d.__setitem__("y_fb", d["x_fb"])))
    replay_fault(args, "y-joint-same-as-x", same, {}, 19, 1, ["same joint"])
    # the G-code's test is not the configured one: 20
    replay_fault(args, "radius-mismatch", csv, {"TEST_RADIUS_MM": "40"}, 20, 1, ["radius 50.000", "TEST_RADIUS_MM"])
    replay_fault(args, "feed-mismatch", csv, {"TEST_FEED_MM_MIN": "3000"}, 20, 1, ["feed is 2000", "TEST_FEED_MM_MIN"])


def case_bad_config_hal(args):
    """Bad configuration on the real LinuxCNC: LinuxCNC starts, ok stays false with the fault code, the gate
    refuses production."""
    for name, extra, code, words in (
            ("X_MEAS_SIGNAL wired to Y's scale", ["--ini-set", "X_MEAS_SIGNAL=circdiag-y-load"], 19,
             ["measured X does not follow", "circdiag-y-load"]),
            ("X_JOINT wired to Z", ["--ini-set", "X_JOINT=2"], 19, ["commanded X", "joint.2.pos-cmd"]),
            ("CIRCULARITY_UM negative", ["--ini-set", "CIRCULARITY_UM=-5"], 17, ["CIRCULARITY_UM"]),
            ("G-code R40, TEST_RADIUS_MM 50", ["--ini-set", "TEST_RADIUS_MM=50"], 20, ["TEST_RADIUS_MM"]),
            ("X_MEAS_SIGNAL misspelt", ["--ini-set", "X_MEAS_SIGNAL=circdiag-x-laod"], 21,
             ["circdiag-x-laod", "no writer"])):
        results = os.path.join(args.work, "results-%d" % code + name.split()[0])
        r = Run(args, results, extra + ["--gate", "--radius", "40", "--feed", "3000"])
        t = r.tests()[0]
        with open(os.path.join(results, "status.json")) as f:
            st = json.load(f)
        check(pin(t, "ok") is False and pin(t, "fault-code") == code and all(w in st["message"] for w in words),
              "%s: ok %s, fault-code %s, status.json: %s" % (name, pin(t, "ok"), pin(t, "fault-code"), st["message"]))
        check(gate_blocked(r.gates()[-1]) and r.rc == 3, "%s: the production program is refused" % name)


def case_bad_input(args):
    """One clear error line and exit code 2 on bad input; no HAL started."""
    for extra, word in ((["--inject", "backlash_w=3"], "unknown effect"),
                        (["--inject", "backlash_x=abc"], "not a number"),
                        (["--radius", "-5"], "positive")):
        p = subprocess.run([RUNNER, "--build", args.build, "--results", os.path.join(args.work, "r")] + extra,
                           capture_output=True, text=True)
        lines = [l for l in p.stderr.splitlines() if l.strip()]
        check(p.returncode == 2 and len(lines) == 1 and word in lines[0],
              "%s -> exit %d, %r" % (" ".join(extra), p.returncode, lines))
    exe = os.path.join(args.build, "component", "circle_diag")
    p = subprocess.run([exe, "--results", os.path.join(args.work, "r"), "--key", "zz"], capture_output=True, text=True)
    check(p.returncode == 2 and "--key" in p.stderr, "circle_diag --key zz -> exit 2 with a message")


def case_replay(args):
    """circle_diag --replay: the analysis and result writing without HAL (a simulated capture)."""
    res = os.path.join(args.work, "replay")
    csv = simulated_capture(args, "backlash_x=8")
    if csv is None:
        return
    p = subprocess.run([os.path.join(args.build, "component", "circle_diag"), "--replay", csv, "--results", res],
                       capture_output=True, text=True)
    check(p.returncode == 0, "circle_diag --replay exit 0 (%s)" % p.stderr.strip())
    doc = load_latest(res)
    near(effect_from_json(doc, "backlash_x"), 8, "replayed backlash_x")
    nothing_half_written(res)


# ---------------------------------------------------------------- compensation
# Test, `circdiag compensate --write`, re-test with the new INI (runner
# --compensate-retest). axis_error_sim keeps the injected fault; LinuxCNC's
# own compensation (BACKLASH, COMP_FILE) acts on joint.N.motor-pos-cmd, so it
# moves the simulated load that the capture measures.

def effect_row(doc, name):
    for e in doc["model"]["effects"]:
        if e["name"] == name:
            return e
    return None


def compensate_retest(args, inject, effect, extra, model=None, fall=0.80):
    results = os.path.join(args.work, "results")
    cmd = ["--inject", inject, "--compensate-retest"] + list(extra)
    if model:
        cmd += ["--effects", model]
    r = Run(args, results, cmd)
    check(r.rc == 0, "runner --compensate-retest exit 0")
    before = load_latest(os.path.join(results, "before"))
    after = load_latest(os.path.join(results, "after"))
    b, a = effect_from_json(before, effect), effect_from_json(after, effect)
    if not check(b is not None and a is not None, "%s is in both models" % effect):
        return None
    drop = 1 - abs(a) / abs(b) if b else 0
    check(drop >= fall, "%s falls by %.1f %% (%.3f -> %.3f), at least %.0f %%" % (effect, 100 * drop, b, a, 100 * fall))
    g0, g1 = before["iso230_4"]["G_bidirectional_um"], after["iso230_4"]["G_bidirectional_um"]
    check(g1 < g0, "circularity G improves: %.2f -> %.2f um (%.0f %%)" % (g0, g1, 100 * (g1 - g0) / g0))
    # the others: not changed by more than 0.3 um (or 10 %) of their part of the deviation
    for e in before["model"]["effects"]:
        if e["name"] in (effect, "center"):
            continue
        e1 = effect_row(after, e["name"])
        if e1 is None:
            continue
        c0, c1 = e["contribution_um"], e1["contribution_um"]
        check(abs(c1 - c0) <= max(0.3, 0.1 * c0), "%s unchanged: contribution %.2f -> %.2f um" % (e["name"], c0, c1))
    ini = os.path.join(results, "before", "machine.ini")
    new_ini = os.path.join(results, "before", "machine.compensated.ini")
    check(os.path.exists(ini) and os.path.exists(new_ini), "the new INI is beside the original one")
    with open(new_ini) as f:
        text = f.read()
    check("circdiag compensate: from test" in text, "the new INI names the test it came from")
    check(os.path.getsize(os.path.join(results, "compare.png")) > 1000, "compare.png: both tests in one polar plot")
    with open(os.path.join(results, "compare.txt")) as f:
        print(f.read())
    return before, after, text


def ini_value(text, section, key):
    """The first `key = value` of the first [section], as LinuxCNC's IniFile reads it (None when absent)."""
    cur, seen = None, False
    for line in text.splitlines():
        t = line.strip()
        if t.startswith("[") and t.endswith("]"):
            if seen and cur == section:
                return None
            cur = t[1:-1].strip()
            seen = seen or cur == section
        elif cur == section and "=" in t and not t.startswith(("#", ";")):
            k, v = [u.strip() for u in t.split("=", 1)]
            if k == key:
                return v
    return None


def ini_number(text, section, key):
    v = ini_value(text, section, key)
    try:
        return float(v)
    except (TypeError, ValueError):
        return None


def backlash_written(out, section, want_mm, what, tol_mm=0.0005):
    """[section] BACKLASH of the new INI, read as a number, within tol_mm (0.5 um) of want_mm."""
    got = ini_number(out[2], section, "BACKLASH")
    check(got is not None and abs(got - want_mm) <= tol_mm,
          "%s: [%s] BACKLASH %s mm, want %.6f +- %.6f" % (what, section, got, want_mm, tol_mm))
    return got


def case_comp_backlash_x(args):
    out = compensate_retest(args, "backlash_x=8", "backlash_x", ["--radius", "30", "--feed", "3000"])
    if out:
        # what was written is what the first test fitted (a fit of 7.994 um writes 0.00799), and about the 8 injected
        fitted = effect_from_json(out[0], "backlash_x")
        got = backlash_written(out, "JOINT_0", fitted * 1e-3, "the fitted backlash", tol_mm=0.00001)
        check(got is not None and abs(got - 0.008) <= 0.0005, "[JOINT_0] BACKLASH about 0.008 mm (%s)" % got)


def case_comp_backlash_partial(args):
    """A machine already compensating 5 of its 8 um: the test sees the 3 left, the proposal adds them."""
    ini = os.path.join(args.work, "partly.ini")
    with open(ini, "w") as f:
        f.write("[JOINT_0]\nBACKLASH = 0.005\n[JOINT_1]\nBACKLASH = 0.000\n")
    out = compensate_retest(args, "backlash_x=8", "backlash_x", ["--radius", "30", "--feed", "3000",
                                                                   "--machine-ini", ini])
    if out:
        before = effect_from_json(out[0], "backlash_x")
        check(abs(before - 3) < 0.5, "the first test sees the 3 um not yet compensated (%.3f)" % before)
        backlash_written(out, "JOINT_0", 0.005 + before * 1e-3,
                         "the new [JOINT_0] BACKLASH is the old 0.005 plus what the test saw", tol_mm=0.00001)


def case_comp_backlash_y(args):
    out = compensate_retest(args, "backlash_y=6", "backlash_y", ["--radius", "30", "--feed", "3000"])
    if out:
        backlash_written(out, "JOINT_1", effect_from_json(out[0], "backlash_y") * 1e-3, "the fitted backlash",
                         tol_mm=0.00001)


def case_comp_scale(args):
    out = compensate_retest(args, "scale_mismatch=60", "scale_mismatch", ["--radius", "40", "--feed", "3000"])
    if out:
        check(ini_value(out[2], "JOINT_0", "COMP_FILE") == "machine.compensated.joint0.comp" and
              ini_value(out[2], "JOINT_1", "COMP_FILE") == "machine.compensated.joint1.comp" and
              ini_number(out[2], "JOINT_0", "COMP_FILE_TYPE") == 1 and
              ini_number(out[2], "JOINT_1", "COMP_FILE_TYPE") == 1, "both joints get a type-1 COMP_FILE table")


def case_comp_cyclic(args):
    compensate_retest(args, "cyclic_x=3,cyclic_x.pitch_mm=8", "cyclic_x", ["--radius", "30", "--feed", "3000"],
                      model="default,cyclic_x")


def case_comp_servo(args):
    """Servo mismatch: the simulated loop follows [JOINT_n]P (P in 1/s, stated by [CIRCDIAG] PID_MODEL);
    the suggested P lowers the mismatch and stays within 0.5..2x the old one."""
    out = compensate_retest(args, "servo_mismatch=0.8", "servo_mismatch", ["--radius", "30", "--feed", "3000",
                                                                           "--ini-set", "PID_MODEL=position-1/s"],
                            fall=0.5)
    if out:
        old = 100.0 / 1.04
        p = ini_number(out[2], "JOINT_0", "P")
        check(p is not None and old + 0.5 < p <= 2 * old,
              "the slower X joint's P is raised within 2x (%s, was %.2f)" % (p, old))


def valid_result_file(path):
    """A whole file: JSON parses, PNG has its signature and its IEND chunk, CSV has whole rows."""
    try:
        with open(path, "rb") as f:
            data = f.read()
    except OSError:
        return False
    if path.endswith(".json"):
        try:
            json.loads(data.decode())
            return True
        except ValueError:
            return False
    if path.endswith(".png"):
        return data.startswith(b"\x89PNG\r\n\x1a\n") and data.endswith(b"IEND\xaeB`\x82")
    if path.endswith(".csv"):
        lines = data.decode(errors="replace").split("\n")
        return (data.endswith(b"\n") and lines[0].startswith("t,") and len(lines) > 2
                and all(len(l.split(",")) == 5 for l in lines[1:-1]))
    return True


def case_kill_loop(args):
    """SIGKILL circle_diag --replay at random moments while it writes its results, many times: only whole,
    valid result files are left, latest.* always point to one, and the next run works."""
    exe = os.path.join(args.build, "component", "circle_diag")
    res = os.path.join(args.work, "kill-loop")
    csv = simulated_capture(args, "backlash_x=8")
    if csv is None:
        return
    # uninterrupted runs, watched: when does it start writing its files (after the analysis)?
    # (three, the fastest counts: the first one loads the program and its libraries from disk)
    profiles = []
    for _ in range(3):
        shutil.rmtree(res, ignore_errors=True)
        os.makedirs(res)
        t0 = time.monotonic()
        proc = subprocess.Popen([exe, "--replay", csv, "--results", res], stdout=subprocess.DEVNULL)
        first_seen = {}
        while proc.poll() is None:
            now = time.monotonic() - t0
            for n in os.listdir(res):
                first_seen.setdefault(n, now)
            time.sleep(0.0005)
        profiles.append((time.monotonic() - t0, proc.returncode, first_seen))
    whole_s, rc, first_seen = min(profiles, key=lambda p: p[0])
    proc.returncode = max(p[1] for p in profiles)
    check(proc.returncode == 0, "one uninterrupted replay (%.2f s)" % whole_s)
    after_csv = [v for n, v in first_seen.items() if not n.endswith(".csv") and ".csv." not in n]
    write_from_s = min(after_csv) if after_csv else 0.0
    print("FIGURE kill-loop replay: %.3f s in all, its files after the analysis from %.3f s (%s)" % (
        whole_s, write_from_s, ", ".join("%s %.3f" % (n, v) for n, v in sorted(first_seen.items(), key=lambda x: x[1]))),
        flush=True)
    rng = random.Random(int(os.environ.get("CIRCDIAG_KILL_SEED", "7")))
    want = int(os.environ.get("CIRCDIAG_KILLS", "60"))  # kills that hit the running analyser
    killed_running = 0
    leftovers = 0
    stages = {}
    bad = []
    kills = 0
    for i in range(4 * want):
        if killed_running >= want:
            break
        kills += 1
        before = {n: os.stat(os.path.join(res, n), follow_symlinks=False).st_mtime_ns for n in os.listdir(res)}
        proc = subprocess.Popen([exe, "--replay", csv, "--results", res], stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL)
        # half the kills anywhere in the run, half while it writes the plot, the JSON and the links
        time.sleep(rng.uniform(0.0, whole_s) if i % 2 else rng.uniform(max(0.0, write_from_s - 0.05), whole_s + 0.02))
        running = proc.poll() is None
        proc.kill()
        proc.wait()
        killed_running += running
        names = os.listdir(res)
        changed = set()
        for n in names:
            mtime = os.stat(os.path.join(res, n), follow_symlinks=False).st_mtime_ns
            if n != "status.json" and before.get(n) != mtime:
                changed.add("tmp" if ".tmp." in n else ("latest" if n.startswith("latest") else n.rsplit(".", 1)[-1]))
        changed = sorted(changed)
        stage = ("killed: " if running else "finished: ") + ("+".join(changed) or "nothing new")
        stages[stage] = stages.get(stage, 0) + 1
        leftovers += sum(".tmp." in n for n in names)
        for n in names:
            if ".tmp." in n:
                continue
            path = os.path.join(res, n)
            if os.path.islink(path) and not os.path.exists(path):
                bad.append("%d: %s dangles" % (i, n))
            elif not valid_result_file(path):
                bad.append("%d: %s is not whole" % (i, n))
        if not os.path.exists(os.path.join(res, "latest.json")):
            bad.append("%d: no latest.json" % i)
    check(killed_running >= min(50, want), "%d of %d kills hit the analyser while it ran (>= %d)"
          % (killed_running, kills, min(50, want)))
    check(not bad, "after every kill only whole result files, latest.* valid (%s)" % ("; ".join(bad[:5]) or "yes"))
    print("FIGURE kill-loop: %d kills, %d while running (replay %.2f s), %d temp leftovers seen, %d torn files"
          % (kills, killed_running, whole_s, leftovers, len(bad)), flush=True)
    for k in sorted(stages):
        print("FIGURE kill-loop stage %-40s %d" % (k, stages[k]), flush=True)
    p = subprocess.run([exe, "--replay", csv, "--results", res], capture_output=True, text=True)
    check(p.returncode == 0, "the next run works (exit %d)" % p.returncode)
    near(effect_from_json(load_latest(res), "backlash_x"), 8, "backlash_x after the kill loop")
    nothing_half_written(res)


# ---------------------------------------------------------------- machine kinds (issue 21)

def case_machine_inch(args):
    """An inch machine ([TRAJ]LINEAR_UNITS = inch): the same test as on the metric mill gives the same mm/um
    results within 1 %, and TEST_RADIUS_MM / TEST_FEED_MM_MIN compare in mm."""
    inject = "backlash_x=8,squareness=20"
    common = ["--inject", inject, "--radius", "50", "--feed", "2000", "--circularity-um", "100",
              "--ini-set", "TEST_RADIUS_MM=50", "--ini-set", "TEST_FEED_MM_MIN=2000"]
    got = {}
    for machine in ("mill", "mill-inch"):
        results = os.path.join(args.work, "results-" + machine)
        r = Run(args, results, common + ["--machine", machine])
        t = r.tests()[0]
        check(pin(t, "ok") is True and pin(t, "fault-code") == 0,
              "%s: ok true, fault-code %s (the test matches TEST_RADIUS_MM 50, TEST_FEED_MM_MIN 2000)" % (
                  machine, pin(t, "fault-code")))
        got[machine] = {"backlash-x-um": pin(t, "backlash-x-um"), "squareness-urad": pin(t, "squareness-urad"),
                        "circularity-um": pin(t, "circularity-um"), "radius-mm": pin(t, "radius-mm"),
                        "feed-mm-min": pin(t, "feed-mm-min")}
        doc = load_latest(results)
        check(abs(doc["test"]["radius_mm"] - 50) < 0.05, "%s: JSON radius %.4f mm" % (machine, doc["test"]["radius_mm"]))
        with open(os.path.join(results, "latest.csv")) as f:
            rows = [ln for ln in f if ln[:1].isdigit()]
        xs = [float(ln.split(",")[1]) for ln in rows[:: max(1, len(rows) // 2000)]]
        check(45 < max(xs) - min(xs) < 105, "%s: the capture CSV spans %.2f mm in X (mm, not inches)" % (
            machine, max(xs) - min(xs)))
    near(got["mill-inch"]["backlash-x-um"], 8, "inch machine: pin circle-diag.backlash-x-um")
    near(got["mill-inch"]["squareness-urad"], 20, "inch machine: pin circle-diag.squareness-urad")
    # compensation in the INI's units: the inch machine's result into its own INI gives BACKLASH in inches,
    # read back with LinuxCNC's own INI parser (the metric mill's in mm, for comparison)
    import linuxcnc
    for machine, ini_name, mm_per_unit in (("mill-inch", "circdiag_sim_inch.ini", 25.4),
                                           ("mill", "circdiag_sim.ini", 1.0)):
        results = os.path.join(args.work, "results-" + machine)
        fitted_um = {e["name"]: e["params"] for e in load_latest(results)["model"]["effects"]}["backlash_x"]["um"]
        out = os.path.join(args.work, "compensated-" + machine + ".ini")
        p = subprocess.run([os.path.join(args.build, "cli", "circdiag"), "compensate",
                            os.path.join(results, "latest.json"), "--ini", os.path.join(REPO, "hal", "sim", ini_name),
                            "--write", "--out", out], capture_output=True, text=True)
        check(p.returncode == 0 and os.path.isfile(out), "%s: compensate --write exit %d %s" % (
            machine, p.returncode, p.stderr.strip()[-200:]))
        if p.returncode != 0:
            continue
        old = float(linuxcnc.ini(os.path.join(REPO, "hal", "sim", ini_name)).find("JOINT_0", "BACKLASH") or 0)
        new = float(linuxcnc.ini(out).find("JOINT_0", "BACKLASH"))
        want = old + fitted_um * 1e-3 / mm_per_unit
        check(abs(new - want) <= 0.01 * abs(want) + 1e-7,
              "%s: [JOINT_0] BACKLASH %.7f in the INI's units, want %.7f (%.3f um / %.1f mm per unit)" % (
                  machine, new, want, fitted_um, mm_per_unit))
    # circularity is the spread of the extremes of the radial deviation: with the sim's 0.2 um of noise
    # its extremes move by about 0.1 um from one run to the next (the capture starts at another point of
    # the noise), on either machine; 0.4 um is 4 of those and still 1/20 of what a unit slip (25.4x) does
    for k, v in got["mill"].items():
        w = got["mill-inch"][k]
        tol = max(0.01 * abs(v), 0.4 if k == "circularity-um" else 0.05)
        check(v is not None and w is not None and abs(w - v) <= tol,
              "%s: inch %.4f, metric %.4f (within %.3g)" % (k, w, v, tol))


def case_machine_twopass(args):
    """[HAL] TWOPASS = on with the configuration's own and2/flipflop/edge loaded with count=: LinuxCNC starts,
    circle_diag waits for the stream, the test is analysed and the gate passes a good machine."""
    results = os.path.join(args.work, "results")
    r = Run(args, results, ["--machine", "mill-twopass", "--inject", "backlash_x=6", "--effect-max", "backlash_x=10",
                            "--radius", "40", "--feed", "3000", "--gate"])
    t = r.tests()[0]
    check(t["captured"] and pin(t, "samples") > 1000, "the test was captured (%s samples)" % pin(t, "samples"))
    check(pin(t, "ok") is True and pin(t, "fault-code") == 0, "ok true, fault-code %s" % pin(t, "fault-code"))
    near(pin(t, "backlash-x-um"), 6, "pin circle-diag.backlash-x-um under TWOPASS")
    g = r.gates()[-1]
    check(g["completed"] and not gate_blocked(g) and r.rc == 0, "the production gate passes")


def case_machine_stepper(args):
    """A stepper (LinuxCNC's software stepgen, its position-fb measured: the steps it was told to make, delayed by
    its own loop, not the machine): "cannot judge" (fault 22), never ok, and the gate blocks production, although
    the machine has 10 um of backlash."""
    results = os.path.join(args.work, "results")
    r = Run(args, results, ["--machine", "stepper", "--inject", "backlash_x=10", "--radius", "40", "--feed", "3000",
                            "--gate"])
    t = r.tests()[0]
    st = t["diag_status"]
    check(t["captured"] and pin(t, "ok") is False and pin(t, "fault-code") == 22,
          "ok %s, fault-code %s (22 cannot-judge)" % (pin(t, "ok"), pin(t, "fault-code")))
    check(st and st["fault"] == "cannot-judge" and "stepgen.0.position-fb" in st["message"],
          "status.json says why: %s" % (st or {}).get("message"))
    check(pin(t, "result-ready") is False, "no result is published")
    check(gate_blocked(r.gates()[-1]) and r.rc == 3, "the production gate blocks the stepper machine")


def case_joint_backlash_ini(args):
    """A joint with BACKLASH already in the INI: the scale sees the true remaining backlash (10 injected,
    0.006 compensated: 4), the joint feedback no false one (LinuxCNC's compensation removed, as pos-fb does)."""
    ini = os.path.join(args.work, "backlash.ini")
    with open(ini, "w") as f:
        f.write("[JOINT_0]\nBACKLASH = 0.006\n[JOINT_1]\nBACKLASH = 0.000\n")
    for source, want in (("load", 4.0), ("motor", 0.0)):
        results = os.path.join(args.work, "results-" + source)
        r = Run(args, results, ["--source", source, "--machine-ini", ini, "--inject", "backlash_x=10",
                                "--radius", "30", "--feed", "3000"])
        t = r.tests()[0]
        b = pin(t, "backlash-x-um")
        what = "scale" if source == "load" else "joint feedback"
        check(b is not None and abs(b - want) <= 0.6, "%s: backlash-x-um %.3f, expected %.1f (+-0.6)" % (what, b, want))


def case_machine_gantry(args):
    """A gantry (LinuxCNC's gantry sim layout: trivkins xyyz, two Y joints homed together): the test on the X
    joint and one Y joint finds the injected backlash of Y, and the gate passes within tolerance; measured on the
    other Y joint (the second side, its own backlash), the test finds that side's backlash."""
    results = os.path.join(args.work, "results")
    r = Run(args, results, ["--machine", "gantry", "--inject", "backlash_y=6,squareness=15", "--radius", "40",
                            "--feed", "3000", "--circularity-um", "40", "--gate"])
    t = r.tests()[0]
    check(t["captured"] and pin(t, "ok") is True and pin(t, "fault-code") == 0,
          "ok %s, fault-code %s" % (pin(t, "ok"), pin(t, "fault-code")))
    near(pin(t, "backlash-y-um"), 6, "gantry: pin circle-diag.backlash-y-um")
    near(pin(t, "squareness-urad"), 15, "gantry: pin circle-diag.squareness-urad")
    check(r.gates() and r.gates()[-1]["completed"] and r.rc == 0, "the production gate passes")
    # each side: the second Y side (joint 2) has its own backlash; the test measures it with Y_JOINT = 2
    # and that side's scale, and finds it, not the first side's
    r2 = Run(args, os.path.join(args.work, "results-side2"),
             ["--machine", "gantry", "--inject", "backlash_y=6,squareness=15", "--inject-y2", "backlash_y=11",
              "--radius", "40", "--feed", "3000", "--circularity-um", "40",
              "--ini-set", "Y_JOINT=2", "--ini-set", "Y_MEAS_SIGNAL=circdiag-y2-load"])
    t2 = r2.tests()[0]
    check(t2["captured"] and pin(t2, "ok") is True and pin(t2, "fault-code") == 0,
          "side 2: ok %s, fault-code %s" % (pin(t2, "ok"), pin(t2, "fault-code")))
    near(pin(t2, "backlash-y-um"), 11, "gantry side 2 (joint 2): pin circle-diag.backlash-y-um")
    near(pin(t2, "squareness-urad"), 15, "gantry side 2: pin circle-diag.squareness-urad")


def case_stream_wait(args):
    """circle_diag loaded before circle_capture (what TWOPASS does): it is ready at once, reports no-stream
    (fault 24) after STREAM_WAIT_S, and attaches when circle_capture is loaded later (fault back to 1). Plain HAL
    (halrun), no LinuxCNC: a few seconds."""
    import fcntl
    import pwd
    user = "cnc" if os.geteuid() == 0 else None
    res = os.path.join(args.work, "results")
    os.makedirs(res, exist_ok=True)
    cfg = os.path.join(args.work, "wait.ini")
    with open(cfg, "w") as f:
        f.write(config_with({"STREAM_WAIT_S": 1, "STREAM_KEY": 1667524401}))
    hal = os.path.join(args.work, "late.hal")
    with open(hal, "w") as f:
        f.write("loadusr -Wn circle-diag %s --results %s --config %s\n" % (
            os.path.join(args.build, "component", "circle_diag"), res, cfg) +
            "loadusr -w sleep 3\nshow pin circle-diag.fault-code\n"
            "loadrt circle_capture key=1667524401 depth=1024\nloadusr -w sleep 2\n"
            "show pin circle-diag.fault-code\n")
    if user:
        pw = pwd.getpwnam(user)
        for p in (res, cfg, hal):
            os.chown(p, pw.pw_uid, pw.pw_gid)
    with open("/tmp/circdiag-hal.lock", "a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        built = os.path.join(args.build, "component", "rt", "circle_capture.so")
        inst = "/usr/lib/linuxcnc/modules/circle_capture.so"
        if os.geteuid() == 0 and os.path.exists(built):
            shutil.copy(built, inst + ".tmp.%d" % os.getpid())
            os.replace(inst + ".tmp.%d" % os.getpid(), inst)
        cmd = ["halrun", "-f", hal]
        if user:
            cmd = ["runuser", "-u", user, "--"] + cmd
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=120, cwd=args.work)
        subprocess.run((["runuser", "-u", user, "--"] if user else []) + ["halrun", "-U"], capture_output=True)
    print(p.stdout[-3000:] + p.stderr[-2000:])
    codes = [int(ln.split()[3]) for ln in p.stdout.splitlines() if ln.strip().endswith("circle-diag.fault-code")]
    check(len(codes) == 2, "two readings of circle-diag.fault-code (%s)" % codes)
    if len(codes) == 2:
        check(codes[0] == 24, "before circle_capture is loaded: fault-code %d (24 no-stream)" % codes[0])
        check(codes[1] == 1, "after the late loadrt circle_capture: fault-code %d (1 no result: attached)" % codes[1])
    check("no-stream" in p.stderr + p.stdout, "circle_diag said no-stream on its standard error")


def case_gate_lifetime(args):
    """A passing test, then E-stop: gate-ok falls at once, ok false with fault 23 (machine-lost), still after the
    machine is switched on and homed again, and the production gate blocks; a new passing test, then un-homing:
    the same; a third, then a following-error trip (LinuxCNC switches the machine off): the same."""
    results = os.path.join(args.work, "results")
    prog = "circdiag_run.ngc"
    # The test ends on its circle (X +20 here) with Z at its clearance near the top of travel; LinuxCNC's
    # simulated_home.hal shares one home switch between X and Z (HOME_IS_SHARED) that is closed for X above
    # 1 mm or Z above its home switch, and LinuxCNC refuses to home while it is closed ("Cannot home while
    # shared home switch is closed"): park at machine X0 Y0 Z0 first (the sim has no ballbar to mind), where
    # the old test ended.
    park = write_program(args, "circdiag_park.ngc", ["G53 G0 X0 Y0", "G53 G0 Z0", "M2"])
    kinds = ("estop", "unhome", "ferror")
    steps = ";".join("run=%s;run=circdiag_park.ngc;%s;run=production_gate.ngc" % (prog, k) for k in kinds)
    r = Run(args, results, ["--program", park, "--steps", steps, "--radius", "40", "--feed", "3000"])
    for i, kind in enumerate(kinds):
        t = r.tests()[i]
        check(pin(t, "ok") is True and t["pins"].get("circle-capture.gate-ok") is True,
              "test %d passes: ok, gate-ok" % (i + 1))
        e = [s for s in r.status["steps"] if s["step"] == kind][0]
        if kind == "ferror":
            check(any("following error" in x for x in e.get("errors", [])),
                  "ferror: LinuxCNC reported a following error (%s)" % e.get("errors"))
        check(e["pins"].get("circle-capture.gate-ok") is False, "%s: circle-capture.gate-ok false" % kind)
        check(e["pins"].get("circle-diag.ok") is False and e["pins"].get("circle-diag.fault-code") == 23,
              "%s: circle-diag.ok %s, fault-code %s (23 machine-lost)" % (
                  kind, e["pins"].get("circle-diag.ok"), e["pins"].get("circle-diag.fault-code")))
        check(e["diag_status"] and e["diag_status"]["fault"] == "machine-lost", "%s: status.json says machine-lost" % kind)
        a = e["pins_after_rehome"]
        check(a.get("circle-diag.ok") is False and a.get("circle-capture.gate-ok") is False,
              "%s: on and homed again: still not ok until a new test" % kind)
        check(gate_blocked(r.gates()[i]), "%s: the production gate blocks" % kind)
    check(r.rc == 3, "runner exit code 3")


# ---------------------------------------------------------------- safe motion (nc/circle_test.ngc)

def write_program(args, name, lines):
    """A G-code file in the work folder (readable by the HAL user): its absolute path."""
    path = os.path.join(args.work, name)
    with open(path, "w") as f:
        f.write("\n".join(lines) + "\n")
    os.chmod(path, 0o644)
    return path


def moved_mm(step):
    return max(abs(a - b) for a, b in zip(step["before"]["position"], step["after"]["position"]))


def errors(step):
    return " | ".join(m["text"] for m in step["messages"] if m["kind"] == "error")


def case_motion_refused(args):
    """A circle that leaves the soft limits after the work offset, and a running spindle: each refused
    before any motion (machine position unchanged, no capture) with a clear operator error."""
    results = os.path.join(args.work, "results")
    # G55 puts the centre at machine X230: X230 + R50 = 280 > [AXIS_X]MAX_LIMIT 254. Without the
    # offset the same call fits (the third program), so it is the offset that is checked.
    limit = write_program(args, "refuse_limit.ngc", [
        "G21 G90 G17", "G10 L2 P2 X230 Y0 Z0", "G55",
        "o<circle_test> call [0] [0] [50] [2000]", "(MSG, circdiag: program end)", "M2"])
    spindle = write_program(args, "refuse_spindle.ngc", [
        "G21 G90 G17 G54", "M3 S1000",
        "o<circle_test> call [0] [0] [20] [2000]", "(MSG, circdiag: program end)", "M2"])
    r = Run(args, results, ["--steps", "run=%s;run=%s" % (limit, spindle)])
    lim, spi = r.runs()
    for step, what, words in ((lim, "soft limits", ("soft limits", "X")), (spi, "spindle", ("spindle is on",))):
        msg = errors(step)
        check(all(w in msg for w in words), "%s: refused with the operator error '%s'" % (what, msg))
        check(not step["completed"], "%s: the program did not reach its end" % what)
        check(not step["captured"] and pin(step, "samples") in (0, None),
              "%s: nothing captured (test-seq %s, samples %s)" % (what, step["test_seq"], pin(step, "samples")))
        check(moved_mm(step) < 1e-6, "%s: the machine did not move (%.6f mm)" % (what, moved_mm(step)))
    check("230" in errors(lim) and "254" in errors(lim),
          "the limit message names the machine position and the limit (%s)" % errors(lim))


def case_motion_safe_path(args):
    """The shipped run_circle_test.ngc with the test from the INI, called from a CAM-like program in
    G20 G91 G18 G61: the modal state afterwards equals the one before, Z went to the clearance in
    machine coordinates, the whole captured path is on the test circle (a ballbar is never pushed
    in, nothing goes through the centre), the machine stops on the circle, and the analyser still
    finds both full revolutions (good machine: ok, the INI's radius and feed)."""
    results = os.path.join(args.work, "results")
    cx, cy, radius, feed, clearance = 10.0, -5.0, 40.0, 3000.0, 20.0
    # the caller's modes: set by one program, kept by the next; both end at a '%' line, not M2 (which
    # resets plane and distance mode and would hide what the subroutine leaves behind)
    modes = write_program(args, "modes.ngc", ["%", "G54 M5", "G20 G91 G18 G61 G94 F7", "(MSG, circdiag: program end)", "%"])
    with open(os.path.join(REPO, "nc", "run_circle_test.ngc")) as f:
        shipped = [l.rstrip("\n") for l in f if l.strip() != "M2"]
    test = write_program(args, "run_circle_test_no_m2.ngc", ["%"] + shipped + ["%"])
    r = Run(args, results, [
        "--steps", "run=%s;run=%s" % (modes, test), "--ini-set", "TEST_RADIUS_MM=%g" % radius,
        "--ini-set", "TEST_FEED_MM_MIN=%g" % feed, "--ini-set", "TEST_CENTRE_X_MM=%g" % cx,
        "--ini-set", "TEST_CENTRE_Y_MM=%g" % cy, "--ini-set", "CLEARANCE_Z_MACHINE=%g" % clearance])
    set_step, t = r.runs()
    before, after = t["before"], t["after"]
    for g, what in ((200, "G20"), (910, "G91"), (180, "G18"), (610, "G61")):
        check(g in before["gcodes"], "the caller's %s is active before the test" % what)
    check(after["gcodes"] == before["gcodes"],
          "active G-codes after the test equal those before (%s / %s)" % (before["gcodes"], after["gcodes"]))
    check(after["mcodes"] == before["mcodes"], "active M-codes unchanged (%s / %s)" % (before["mcodes"], after["mcodes"]))
    check(abs(after["settings"][1] - before["settings"][1]) < 1e-9,
          "feed rate F after the test %g = before %g" % (after["settings"][1], before["settings"][1]))
    check(all(abs(a - b) < 1e-9 for a, b in zip(after["settings"][3:5], before["settings"][3:5])),
          "G64 P/Q tolerances unchanged (%s / %s)" % (before["settings"][3:5], after["settings"][3:5]))
    check(t["completed"] and not t["aborted"], "the test program ran to its end (%s)" % (errors(t) or "no error"))
    check(pin(t, "ok") is True and pin(t, "fault-code") == 0, "ok true, fault-code %s" % pin(t, "fault-code"))
    near(pin(t, "radius-mm"), radius, "radius-mm (TEST_RADIUS_MM)", rel=1e-3)
    near(pin(t, "feed-mm-min"), feed, "feed-mm-min (TEST_FEED_MM_MIN)", rel=1e-2)
    check(pin(t, "circularity-um") < 5, "circularity %.2f um < 5 um" % pin(t, "circularity-um"))
    x, y, z = after["position"]
    check(abs(z - clearance) < 0.01, "Z ends at CLEARANCE_Z_MACHINE %g (machine Z %.3f)" % (clearance, z))
    end_r = ((x - cx) ** 2 + (y - cy) ** 2) ** 0.5
    check(abs(end_r - radius) < 0.05, "the machine stops on the circle (%.3f mm from the centre)" % end_r)
    rows = []
    with open(os.path.join(results, "latest.csv")) as f:
        head = f.readline().strip().split(",")
        ix, iy = head.index("x_cmd"), head.index("y_cmd")
        for line in f:
            if line.strip() and not line.startswith("#"):
                v = line.split(",")
                rows.append((float(v[ix]), float(v[iy])))
    rad = [((px - cx) ** 2 + (py - cy) ** 2) ** 0.5 for px, py in rows]
    check(len(rows) > 1000, "the capture has %d commanded samples" % len(rows))
    tol = 0.005
    check(min(rad) >= radius - tol, "no commanded point inside the circle: min radius %.4f mm >= R - %g" % (min(rad), tol))
    check(max(rad) <= radius + tol, "no commanded point outside the circle: max radius %.4f mm <= R + %g" % (max(rad), tol))


def case_machine_series(args):
    """Issue 16 on the LinuxCNC sim: nc/circle_series.ngc runs XY (full circle), ZX and YZ (220 deg arcs from
    -20 deg) in one program with [CIRCDIAG]SERIES_TESTS = 3; circle_diag analyses the three as one series:
    the injected squareness in XY and ZX and the backlash of X and Z recovered jointly within 15 % on the
    circle-diag.series.* pins (with their u), latest-series.json in `circdiag series --json`'s shape, ok the
    series' verdict and the gate passing; then a program that runs only two tests: fault 25
    (series-incomplete), no series result, the gate blocking."""
    work = os.path.join(args.work, "two_tests.ngc")
    with open(work, "w") as f:  # two short XY arcs and the program ends: a series with a test missing
        f.write("G21 G90 G17\n" + "o<circle_test> call [0] [0] [15] [2000] [0] [17] [0] [220] [0] [0]\n" * 2 +
                "(MSG, circdiag: program end)\nM2\n")
    results = os.path.join(args.work, "results")
    r = Run(args, results, ["--series", "0,0,20", "--radius", "30", "--feed", "2000", "--source", "instrument",
                            "--inject", "backlash_x=8,backlash_z=10,squareness=20,squareness_zx=-30",
                            "--program", work, "--steps", "run=circdiag_run.ngc;run=production_gate.ngc;"
                            "run=two_tests.ngc;run=production_gate.ngc"])
    runs = r.runs()
    if not check(len(runs) == 4, "four programs ran (%d)" % len(runs)):
        return
    series, gate_good, two, gate_bad = runs
    check(series["completed"] and series["test_seq"] == 3, "the series program ran its three tests to its end "
          "(test-seq %s)" % series["test_seq"])
    check(pin(series, "series.active") is True and pin(series, "series.ok") is True and pin(series, "ok") is True
          and pin(series, "fault-code") == 0, "the series is the result: series.active, series.ok, ok, fault-code 0 "
          "(%s)" % pin(series, "fault-code"))
    check(pin(series, "series.tests") == 3 and pin(series, "tests") == 3, "series.tests 3, tests 3")
    for name, want in (("squareness-xy-urad", 20), ("squareness-zx-urad", -30), ("backlash-x-um", 8),
                       ("backlash-z-um", 10)):
        v, u = pin(series, "series." + name), pin(series, "series.%s-u" % name)
        near(v, want, "series.%s (u %s)" % (name, u), rel=0.15)
        check(u is not None and 0 < u < 0.1 * abs(want), "series.%s-u %s: a standard uncertainty" % (name, u))
    doc = None
    try:
        with open(os.path.join(results, "latest-series.json")) as f:
            doc = json.load(f)
    except (OSError, ValueError) as ex:
        check(False, "latest-series.json: %s" % ex)
    if doc:
        names = [e["name"] for e in doc["model"]["effects"]]
        check(["XY", "ZX", "YZ"] == [t["plane"] for t in doc["joint_tests"]] and len(doc["tests"]) == 3,
              "latest-series.json: joint_tests XY, ZX, YZ and each test's own result (%s)" % names)
        check({"squareness_xy", "squareness_zx", "backlash_x", "backlash_z"} <= set(names),
              "latest-series.json: model.effects by joined name")
        js, ps = effect_from_json(doc, "squareness_zx"), pin(series, "series.squareness-zx-urad")
        check(js is not None and ps is not None and abs(js - ps) <= 1e-5 * abs(ps),
              "the JSON's squareness_zx %s is the pin's %s (the JSON's 6 digits)" % (js, ps))
        check(doc["verdict"]["ok"] is True and doc["inconsistencies"] == [], "the series' verdict ok, no inconsistency")
    check(os.path.exists(os.path.join(results, "latest-series.png")), "latest-series.png")
    check(not gate_blocked(gate_good) and gate_good["completed"], "the gate passes the good series")
    check(two["test_seq"] == 5 and pin(two, "fault-code") == 25 and pin(two, "ok") is False
          and pin(two, "series.active") is False and two["diag_status"]["fault"] == "series-incomplete",
          "a program with two tests of three: fault 25 series-incomplete, ok false, no series result (%s: %s)" %
          (pin(two, "fault-code"), (two["diag_status"] or {}).get("message")))
    check(gate_blocked(gate_bad), "the gate blocks after the incomplete series")
    nothing_half_written(results)


def case_machine_planes(args):
    """Issue 15 on the LinuxCNC sim, every plane's effects on that plane's axes: the ballbar's vertical test,
    a ZX 220 deg arc from -20 deg (G18), on the sim mill (measured by the instrument: squareness visible) and
    on the sim lathe (X and Z only) in G8 and in G7 (diameter mode); a YZ 220 deg arc (G19) with Y's and Z's
    backlash and the Y-Z squareness; a full ZX circle with Z's reversal spike and screw (cyclic_z) and the
    servo mismatch Z vs X. Each: the capture in its plane's columns, JSON test.plane, partial (the arcs) or
    not (the circle); the injected effects within 15 %; the lathe's radius and scale the programmed ones (a
    factor of two slipped into X would be a huge scale_mismatch); G7 equal to G8; the recognition: none on the
    arcs (recognition_skipped), on the full ZX circle its classes named for ZX and the pins
    recognition-cyclic-z/-x the JSON's outputs, recognition-cyclic-y 0."""
    arc = ["--arc=-20:220", "--feed", "2000", "--effects", "all", "--circularity-um", "200"]
    mill = ["--machine", "mill", "--source", "instrument", "--radius", "40", "--centre", "0,0"]
    lathe = ["--machine", "lathe", "--radius", "30", "--centre", "0,40", "--inject", "backlash_z=10,backlash_x=6"]
    # name, plane, runner arguments, injected {effect: value} checked within 15 %
    runs = (("mill", "ZX", arc + mill + ["--inject", "backlash_z=10,backlash_x=6,squareness=20"],
             {"backlash_z": 10, "backlash_x": 6, "squareness": 20}),
            ("lathe-G8", "ZX", arc + lathe, {"backlash_z": 10, "backlash_x": 6}),
            ("lathe-G7", "ZX", arc + lathe + ["--diameter-mode"], {"backlash_z": 10, "backlash_x": 6}),
            ("mill-YZ", "YZ", arc + mill + ["--radius", "30", "--feed", "3000", "--inject",
                                             "backlash_z=9,backlash_y=5,squareness=-15"],
             {"backlash_z": 9, "backlash_y": 5, "squareness": -15}),
            ("mill-ZX-circle", "ZX", mill + ["--radius", "30", "--feed", "3000", "--circularity-um", "200",
                                             "--effects", "default,reversal_spike_z,cyclic_z", "--inject",
                                             "reversal_spike_z=8,servo_mismatch=0.8,cyclic_z=3,cyclic_z.pitch_mm=10"],
             {"reversal_spike_z": 8, "servo_mismatch": 0.8, "cyclic_z": 3}))
    got = {}
    for name, plane, extra, want in runs:
        results = os.path.join(args.work, "results-" + name)
        r = Run(args, results, ["--plane", plane] + extra)
        t = r.tests()[0] if r.status else None
        if not check(t is not None and t["captured"] and pin(t, "result-ready") is True,
                     "%s: the test was captured and analysed (fault-code %s)" % (name, t and pin(t, "fault-code"))):
            continue
        doc = load_latest(results)
        test = doc["test"]
        partial = "--arc=-20:220" in extra
        axes = {"ZX": ["z", "x"], "YZ": ["y", "z"]}[plane]
        check(test.get("plane") == plane and test.get("axes") == axes and test.get("partial") is partial,
              "%s: JSON test.plane %s, axes %s, partial %s" % (name, test.get("plane"), test.get("axes"),
                                                               test.get("partial")))
        arc_deg, start_deg = test.get("arc_deg") or 0, test.get("start_deg")
        if partial:  # the analysed arc: the commanded 220 deg less the ramps and settling (more at a higher feed)
            check(190 <= arc_deg and start_deg is not None and -20.5 <= start_deg <= 0 and start_deg + arc_deg <= 200.5,
                  "%s: the analysed arc %.1f deg from %s deg lies in the commanded 220 deg from -20" %
                  (name, arc_deg, start_deg))
        else:
            check(arc_deg == 360, "%s: the full circle analysed over 360 deg (%.1f)" % (name, arc_deg))
        with open(os.path.join(results, "latest.csv")) as f:
            lines = f.read().splitlines()
        head = [ln for ln in lines if ln and not ln.startswith("#")][0].split(",")
        cols = ["t"] + [c + "_cmd" for c in axes] + [c + "_fb" for c in axes]
        check("# plane: %s" % plane in lines[:5] and head[:5] == cols,
              "%s: the capture CSV is %s (%s)" % (name, plane, head))
        if name.startswith("lathe"):  # what the program used, said by circle_diag through DIAMETER_DOUT
            g7 = "--diameter-mode" in extra
            check(("# diameter_mode: true" in lines[:5]) == g7,
                  "%s: the capture's header %s '# diameter_mode: true' (the columns in radius either way)" %
                  (name, "has" if g7 else "has no"))
        got[name] = {n: effect_from_json(doc, n) for n in ("backlash_z", "backlash_x", "squareness", "scale_mismatch")}
        got[name]["radius_mm"] = test.get("radius_mm")
        for effect, value in sorted(want.items()):
            near(effect_from_json(doc, effect), value, "%s %s: %s" % (name, plane, effect), rel=0.15, abs_tol=0.05)
        # The paper's recognition by axis role (its 16 sectors from the first axis): a partial arc has none and
        # says why; a full circle's classes are named for its plane, and circle_diag's pins carry them by name
        # (recognition-cyclic-z and -x in ZX), the class of the axis the plane lacks 0.
        rec = doc.get("recognition")
        if partial:
            check(rec is None and bool(doc.get("recognition_skipped")),
                  "%s: no recognition on a partial arc, and why (%s)" % (name, doc.get("recognition_skipped")))
        elif check(isinstance(rec, dict) and isinstance(rec.get("rbf"), dict),
                   "%s: the recognition of a full %s circle is in the result" % (name, plane)):
            rbf = rec["rbf"]
            names = {"ZX": ["cyclic_z", "cyclic_x"], "YZ": ["cyclic_y", "cyclic_z"]}[plane]
            lacking = ({"x", "y", "z"} - set(axes)).pop()
            check(sorted(rbf) == sorted(["backlash", "reversal_spike", "scale_mismatch"] + names),
                  "%s: the RBF classes are named for %s (%s)" % (name, plane, sorted(rbf)))
            for k in names:
                near(pin(t, "recognition-" + k.replace("_", "-")), rbf.get(k, float("nan")), "%s: pin recognition-%s" % (name, k),
                     rel=1e-3, abs_tol=1e-4)
            check(pin(t, "recognition-cyclic-" + lacking) == 0,
                  "%s: pin recognition-cyclic-%s is 0 (no %s in %s)" % (name, lacking, lacking.upper(), plane))
    for name in ("lathe-G8", "lathe-G7"):
        if name in got:
            near(got[name]["radius_mm"], 30, "%s: radius (radius coordinates)" % name, rel=1e-3)
            sm = got[name]["scale_mismatch"] or 0.0
            check(abs(sm) < 50, "%s: scale_mismatch %.1f ppm (a factor of two in X would be ~1e6)" % (name, sm))
    if "lathe-G8" in got and "lathe-G7" in got:
        for k in ("backlash_z", "backlash_x", "radius_mm"):
            a, b = got["lathe-G7"][k], got["lathe-G8"][k]
            check(a is not None and b is not None and abs(a - b) <= max(0.3, 0.02 * abs(b)),
                  "lathe G7 %s %s = G8 %s" % (k, a, b))


def rs274(args, ini_text, program_lines):
    """Run a program through LinuxCNC's own interpreter (rs274, no HAL) with nc/ on the subroutine path:
    (canonical commands, operator messages)."""
    d = tempfile.mkdtemp(prefix="rs274-", dir=args.work)
    ini = os.path.join(d, "m.ini")
    with open(ini, "w") as f:
        f.write("[RS274NGC]\nPARAMETER_FILE = m.var\nSUBROUTINE_PATH = %s\n%s" % (os.path.join(REPO, "nc"), ini_text))
    open(os.path.join(d, "m.var"), "w").close()
    prog = os.path.join(d, "p.ngc")
    with open(prog, "w") as f:
        f.write("\n".join(program_lines) + "\nM2\n")
    env = dict(os.environ, INI_FILE_NAME=ini)  # #<_metric_machine> reads [TRAJ]LINEAR_UNITS from it
    p = subprocess.run(["rs274", "-i", ini, "-g", prog], capture_output=True, text=True, cwd=d, env=env, timeout=60)
    canon, text = [], p.stdout + p.stderr
    for line in p.stdout.splitlines():
        f = line.split(None, 2)
        if len(f) == 3 and f[1] == "N.....":
            canon.append(f[2])
    return canon, text


def canon_moves(canon):
    """(kind, x, y, z) of every traverse, feed and arc (arc: end point; positions in mm here)."""
    out = []
    for c in canon:
        for kind in ("STRAIGHT_TRAVERSE", "STRAIGHT_FEED", "ARC_FEED"):
            if c.startswith(kind + "("):
                v = [float(x) for x in c[len(kind) + 1:-1].split(",")]
                out.append((kind, v[0], v[1], v[5] if kind == "ARC_FEED" else v[2]))
    return out


def case_gcode_interp(args):
    """nc/circle_test.ngc through LinuxCNC's interpreter for the cases a sim run would take minutes for:
    soft limits after G55/G92 in G20 and G21 on a metric and an inch machine (its limits in inches),
    the clearance in machine units, every feed move on the circle, the caller's modes restored."""
    if not check(shutil.which("rs274") is not None, "LinuxCNC's rs274 interpreter is installed"):
        return
    limits = ("[AXIS_X]\nMIN_LIMIT = %s\nMAX_LIMIT = %s\n[AXIS_Y]\nMIN_LIMIT = %s\nMAX_LIMIT = %s\n"
              "[AXIS_Z]\nMIN_LIMIT = %s\nMAX_LIMIT = %s\n")
    mm = "[TRAJ]\nLINEAR_UNITS = mm\n[CIRCDIAG]\nCAPTURE_DOUT = 2\n" + limits % (-254, 254, -254, 254, -50.8, 101.6)
    inch = "[TRAJ]\nLINEAR_UNITS = inch\n" + limits % (-10, 2.0, -10, 10, -2, 4)
    call = "o<circle_test> call [0] [0] [50] [2000]"

    def moves_of(ini, lines):
        canon, text = rs274(args, ini, lines)
        return canon_moves(canon), text, canon

    # metric machine: G55 at X230 puts the circle at 180..280 > 254
    mv, text, _ = moves_of(mm, ["G10 L2 P2 X230", "G55", call])
    check("leaves the X soft limits" in text and "230" in text and not mv,
          "G55 X230 R50 on a +/-254 mm machine: refused, no move (%s)" % text.strip().splitlines()[-1:])
    # the same circle without the offset runs; G92 in inches shifts it back out (8.5 in = 215.9 mm)
    mv, text, canon = moves_of(mm, [call])
    check(len(mv) > 5 and "circle_test:" not in text, "R50 about the origin runs (%d moves)" % len(mv))
    check("SET_MOTION_OUTPUT_BIT(2)" in canon and "CLEAR_MOTION_OUTPUT_BIT(2)" in canon,
          "the capture is switched on [CIRCDIAG]CAPTURE_DOUT 2")
    mv, text, _ = moves_of(mm, ["G20 G92 X-8.5", call])
    check("leaves the X soft limits" in text and "215.9" in text and not mv,
          "G20 G92 X-8.5 (machine X 215.9 mm): refused, no move")
    # inch machine: X MAX_LIMIT 2 in = 50.8 mm, so R50 about X0 fits, about X1 mm does not
    mv, text, _ = moves_of(inch, [call])
    check(len(mv) > 5 and "circle_test:" not in text, "inch machine, X limit 2 in: R50 about X0 fits")
    zc = 4 * 25.4 - 0.5
    check(mv and mv[0][0] == "STRAIGHT_TRAVERSE" and abs(mv[0][3] - zc) < 1e-3,
          "inch machine: first move Z to 0.5 mm below MAX_LIMIT 4 in = %.2f mm (got %s)" % (zc, mv[:1]))
    mv, text, _ = moves_of(inch, ["o<circle_test> call [1] [0] [50] [2000]"])
    check("leaves the X soft limits" in text and not mv, "inch machine: R50 about X1 mm (51 > 50.8 mm) refused")
    # every move after the approach (traverse to S) is on the circle; none through the centre
    mv, text, _ = moves_of(mm, ["G21", "G10 L2 P1 X20 Y-10", "G54", "o<circle_test> call [5] [5] [30] [1500]"])
    after_s = mv[2:]
    rad = [((x - 5) ** 2 + (y - 5) ** 2) ** 0.5 for _, x, y, _ in mv[1:]]
    check(all(k == "ARC_FEED" for k, _, _, _ in after_s) and len(after_s) >= 6,
          "after Z and the rapid to S only arcs (%s)" % [k for k, _, _, _ in after_s])
    check(rad and max(abs(r - 30) for r in rad) < 1e-3,
          "S and every arc end point lie on the circle (radii %.4f..%.4f)" % (min(rad), max(rad)))
    # the caller's modes come back
    # (under G93 LinuxCNC's M73 gives the mode back but not F, which G93 wants on every move anyway)
    def debug_values(text, tag):
        """The numbers a `(debug, TAG #<..> ...)` line printed, as floats (None when absent)."""
        for line in text.splitlines():
            if tag in line and "debug" not in line:
                words = line.split(tag)[-1].replace('"', " ").replace(")", " ").split()
                try:
                    return [float(w) for w in words]
                except ValueError:
                    return None
        return None

    # (#<_imperial>, #<_incremental>, #<_plane>, #<_inverse_time>, #<_motion_mode>, #<_feed>)
    for modes, want in (("G20 G91 G18 G61 G94 F7 G1", (1, 1, 180, 0, 10, 7)),
                        ("G20 G94 F0.275591 G1", (1, 0, 170, 0, 10, 0.275591)),
                        ("G21 G90 G19 G64 G93 G0", (0, 0, 190, 1, 0))):
        _, text, _ = moves_of(mm, [modes, call, "(debug, modes #<_imperial> #<_incremental> #<_plane> "
                                   "#<_inverse_time> #<_motion_mode> #<_feed>)"])
        got = debug_values(text, "modes")
        check(got is not None and len(got) >= len(want) and
              all(abs(g - w) < 1e-6 for g, w in zip(got, want)),
              "%s restored after the call (got %s, want %s)" % (modes, got, list(want)))
    # a caller in G1 with F 0 (what M2 leaves after a program without F): a bare G1 would be refused
    # ("Cannot do g1 with zero feed rate"), so the sub gives back G80 and a second call runs as well
    mv, text, _ = moves_of(mm, ["G1 F100 X0", "F0", call, call, "(debug, state_after_two_calls #<_motion_mode> #<_feed>)"])
    arcs = [k for k, _, _, _ in mv if k == "ARC_FEED"]
    vals = debug_values(text, "state_after_two_calls") or []
    check("zero feed" not in text and len(arcs) >= 12 and len(vals) >= 2 and abs(vals[0] - 800) < 1e-6 and abs(vals[1]) < 1e-9,
          "G1 with F0 before two calls: both run (%d arcs), G80 and F0 after (%s)" % (len(arcs), vals))
    # the spindle: refused before any move
    mv, text, _ = moves_of(mm, ["M3 S1000", call])
    check("spindle is on" in text and not mv, "M3 before the call: refused, no move")
    # a ballbar: down to TEST_Z_MACHINE at S, M0 to mount it, then arcs at that height; a second call
    # from S at the test height makes no approach (Z is not lifted with the bar mounted)
    bar = mm.replace("[CIRCDIAG]\n", "[CIRCDIAG]\nTEST_Z_MACHINE = -30\nPAUSE_AT_START = 1\nCLEARANCE_Z_MACHINE = 50\n")
    canon, text = rs274(args, bar, [call, call])
    kinds = [c.split("(")[0] for c in canon if c.split("(")[0] in
             ("STRAIGHT_TRAVERSE", "STRAIGHT_FEED", "ARC_FEED", "PROGRAM_STOP")]
    mv = canon_moves(canon)
    check(kinds[:5] == ["STRAIGHT_TRAVERSE", "STRAIGHT_TRAVERSE", "STRAIGHT_FEED", "PROGRAM_STOP", "ARC_FEED"]
          and abs(mv[0][3] - 50) < 1e-6 and abs(mv[2][3] + 30) < 1e-6,
          "ballbar: Z 50, rapid to S, feed down to Z-30, M0, then the arcs (%s)" % kinds[:5])
    check(kinds[5:] == ["ARC_FEED"] * 6 + ["ARC_FEED"] * 7 and all(abs(m[3] + 30) < 1e-6 for m in mv[3:]),
          "ballbar: the second call starts at S without any approach, all at Z-30 (%d moves after the first)" %
          (len(kinds) - 5))
    gcode_planes(args)  # G18, G19 and partial arcs
    gcode_series(args)  # nc/circle_series.ngc


def canon_path(canon):
    """Every move of a canonical command list as (kind, (x, y, z) end point, arc centre in the plane's
    (first, second) axes or None, rotation +1 CCW / -1 CW / 0, plane "XY"|"ZX"|"YZ"). The interpreter's
    ARC_FEED gives (first end, second end, first centre, second centre, rotation, axis end, ...) with
    first/second Z, X in G18 and Y, Z in G19."""
    plane, out = "XY", []
    planes = {"CANON_PLANE_XY": "XY", "CANON_PLANE_XZ": "ZX", "CANON_PLANE_YZ": "YZ"}
    for c in canon:
        if c.startswith("SELECT_PLANE("):
            plane = planes.get(c[len("SELECT_PLANE("):-1], plane)
            continue
        for kind in ("STRAIGHT_TRAVERSE", "STRAIGHT_FEED", "ARC_FEED"):
            if not c.startswith(kind + "("):
                continue
            v = [float(x) for x in c[len(kind) + 1:-1].split(",")]
            if kind != "ARC_FEED":
                out.append((kind, tuple(v[:3]), None, 0, plane))
                continue
            a, b, third = v[0], v[1], v[5]
            xyz = {"XY": (a, b, third), "ZX": (b, third, a), "YZ": (third, a, b)}[plane]
            out.append((kind, xyz, (v[2], v[3]), int(v[4]), plane))
    return out


def gcode_series(args):
    """nc/circle_series.ngc through LinuxCNC's interpreter: with [CIRCDIAG]SERIES_TESTS = 3 three tests, one
    capture each, XY (full circle) then ZX and YZ (220 deg arcs from -20 deg) about the series' centre, the
    vertical tests with the plane's third axis placed at the centre; with a second feed six tests at the two
    feeds; a SERIES_TESTS that is not the number of tests, or none, refused before anything moves."""
    lim = ("[TRAJ]\nLINEAR_UNITS = mm\n[AXIS_X]\nMIN_LIMIT = -254\nMAX_LIMIT = 254\n[AXIS_Y]\nMIN_LIMIT = -254\n"
           "MAX_LIMIT = 254\n[AXIS_Z]\nMIN_LIMIT = -50.8\nMAX_LIMIT = 101.6\n[CIRCDIAG]\n")
    x, y, z, r = 5.0, -7.0, 20.0, 30.0
    call = "o<circle_series> call [%g] [%g] [%g] [%g] [2000] [%g] [0]"
    canon, text = rs274(args, lim + "SERIES_TESTS = 3\n", ["G21 G90 G17", "G0 X0 Y0 Z60", call % (x, y, z, r, 0)])
    path = canon_path(canon)
    arcs = [m for m in path if m[0] == "ARC_FEED"]
    planes = []
    for m in arcs:
        if not planes or planes[-1] != m[4]:
            planes.append(m[4])
    check("circle_series:" not in text and "circle_test:" not in text and planes == ["XY", "ZX", "YZ"],
          "a series: arcs in XY, then ZX, then YZ (%s; %s)" % (planes, text.strip().splitlines()[-1:]))
    check(sum(c.startswith("SET_MOTION_OUTPUT_BIT") for c in canon) == 3 and
          sum(c.startswith("CLEAR_MOTION_OUTPUT_BIT") for c in canon) == 3, "one capture per test, three")
    centre = {"XY": (x, y), "ZX": (z, x), "YZ": (y, z)}
    third = {"ZX": (1, y), "YZ": (0, x)}  # (index in x, y, z; where): Y in ZX, X in YZ at the series' centre
    ok = bool(arcs)
    for m in arcs:
        ok = ok and abs(m[2][0] - centre[m[4]][0]) < 1e-3 and abs(m[2][1] - centre[m[4]][1]) < 1e-3
        ok = ok and (m[4] == "XY" or abs(m[1][third[m[4]][0]] - third[m[4]][1]) < 1e-3)
        a, b, _ = plane_coords(m[1], m[4])
        ok = ok and abs(math.hypot(a - centre[m[4]][0], b - centre[m[4]][1]) - r) < 1e-3
    check(ok, "every arc about its plane's centre of the series (%g, %g, %g) at R %g, ZX at Y %g, YZ at X %g" %
          (x, y, z, r, y, x))
    vert = [plane_coords(m[1], m[4]) for m in arcs if m[4] != "XY"]
    angles = sorted({round(math.degrees(math.atan2(b - centre[pl][1], a - centre[pl][0])), 1)
                     for (a, b, _), pl in zip(vert, [m[4] for m in arcs if m[4] != "XY"])})
    check(-160.0 in angles and -20.0 in angles and -19.5 in angles,
          "the vertical arcs: out to -20 + 220 = 200 deg (-160), back to -19.5, lead-out to -20 (%s)" % angles)
    canon, text = rs274(args, lim + "SERIES_TESTS = 6\n", ["G21 G90 G17", "G0 X0 Y0 Z60", call % (x, y, z, r, 1000)])
    feeds = sorted({c for c in canon if c.startswith("SET_FEED_RATE(")})
    check("circle_series:" not in text and sum(c.startswith("SET_MOTION_OUTPUT_BIT") for c in canon) == 6
          and len(feeds) >= 2, "a second feed: six tests (%d captures, feeds %s)" %
          (sum(c.startswith("SET_MOTION_OUTPUT_BIT") for c in canon), feeds[:4]))
    for ini, what in ((lim + "SERIES_TESTS = 6\n", "SERIES_TESTS 6 for a series of 3"), (lim, "no SERIES_TESTS")):
        canon, text = rs274(args, ini, ["G21 G90 G17", "G0 X0 Y0 Z60", call % (x, y, z, r, 0)])
        check("circle_series:" in text and "SERIES_TESTS" in text and len(canon_path(canon)) == 1,
              "%s: refused, nothing moved (%s)" % (what, text.strip().splitlines()[-1:]))


def plane_coords(xyz, plane):
    """(first, second, third) axis of a point in the plane's order."""
    x, y, z = xyz
    return {"XY": (x, y, z), "ZX": (z, x, y), "YZ": (y, z, x)}[plane]


def gcode_planes(args):
    """nc/circle_test.ngc in G18 and G19 and as a partial arc, through LinuxCNC's interpreter: the arcs
    in the asked plane on the asked circle, CCW (G3) turning from the first axis to the second, the
    third axis standing still, the arc from its start angle over its length, CCW then CW back over it,
    the capture around the arcs, the soft limits of the plane's two axes checked over the path's real
    extent, an arc under 180 deg refused; numbers compared with tolerances."""
    ini = ("[TRAJ]\nLINEAR_UNITS = mm\n[AXIS_X]\nMIN_LIMIT = -254\nMAX_LIMIT = 254\n[AXIS_Y]\nMIN_LIMIT = -254\n"
           "MAX_LIMIT = 254\n[AXIS_Z]\nMIN_LIMIT = -50.8\nMAX_LIMIT = 101.6\n")

    def arcs_on_circle(path, plane, ca, cb, r, what):
        arcs = [m for m in path if m[0] == "ARC_FEED"]
        ok = arcs and all(m[4] == plane for m in arcs)
        ends = [plane_coords(m[1], plane) for m in arcs]
        centres_ok = all(abs(m[2][0] - ca) < 1e-3 and abs(m[2][1] - cb) < 1e-3 for m in arcs)
        radii = [math.hypot(a - ca, b - cb) for a, b, _ in ends]
        check(ok and centres_ok and max(abs(q - r) for q in radii) < 1e-3,
              "%s: %d arcs in %s about (%g, %g), end points at radius %g: %s" %
              (what, len(arcs), plane, ca, cb, r, ["%.4f" % q for q in radii[:3]]))
        return arcs, ends

    # G18, the ballbar's vertical test: 220 deg from -20 deg about Z-20 X10, R25
    ca, cb, r = -20.0, 10.0, 25.0
    canon, text = rs274(args, ini, ["G21 G90 G17", "G0 X3 Y7 Z60",
                                    "o<circle_test> call [%g] [%g] [%g] [2000] [0] [18] [-20] [220]" % (ca, cb, r)])
    path = canon_path(canon)
    check("circle_test:" not in text, "G18 220 deg arc runs (%s)" % text.strip().splitlines()[-1:])
    arcs, ends = arcs_on_circle(path, "ZX", ca, cb, r, "G18 arc")
    angles = [math.degrees(math.atan2(b - cb, a - ca)) for a, b, _ in ends]
    check(len(arcs) == 3 and [m[3] for m in arcs] == [1, -1, -1],
          "G18 arc: CCW out, CW back, CW lead-out (rotations %s)" % [m[3] for m in arcs])
    check(len(angles) == 3 and abs((angles[0] - 200 + 180) % 360 - 180) < 1e-3 and abs(angles[1] + 19.5) < 1e-3
          and abs(angles[2] + 20) < 1e-3,
          "G18 arc: out to -20 + 220 = 200 deg, back to -19.5 deg (capture end), lead-out to -20 deg (%s)" % angles)
    check(all(abs(m[1][1] - 7) < 1e-6 for m in path[1:]), "G18: Y, the third axis, stays at 7 on every move")
    moves = [m for m in path if m[0] != "ARC_FEED"]
    s_z, s_x = ca + r * math.cos(math.radians(-20)), cb + r * math.sin(math.radians(-20))
    check(len(moves) >= 4 and moves[1][0] == "STRAIGHT_TRAVERSE" and abs(moves[1][1][2] - 101.1) < 1e-3 and
          moves[2][0] == "STRAIGHT_TRAVERSE" and abs(moves[2][1][0] - s_x) < 1e-3 and abs(moves[2][1][2] - 101.1) < 1e-3
          and moves[3][0] == "STRAIGHT_FEED" and abs(moves[3][1][2] - s_z) < 1e-3,
          "G18 approach: Z up to the clearance, X to S at the clearance, Z at feed down to S on the circle (%s)" %
          [(m[0][:10], ["%.3f" % v for v in m[1]]) for m in moves[1:4]])
    on, off = canon.index("SET_MOTION_OUTPUT_BIT(0)"), canon.index("CLEAR_MOTION_OUTPUT_BIT(0)")
    arc_at = [i for i, c in enumerate(canon) if c.startswith("ARC_FEED")]
    check(on < arc_at[0] and arc_at[1] < off < arc_at[2], "G18 arc: the capture is on over the out and back arcs")
    # G19 full circle about Y5 Z-20: the seven arcs of the full test, X still
    canon, text = rs274(args, ini, ["G21 G90", "G0 X-4 Y0 Z0", "o<circle_test> call [5] [-20] [25] [2000] [0] [19]"])
    path = canon_path(canon)
    arcs, ends = arcs_on_circle(path, "YZ", 5.0, -20.0, 25.0, "G19 full circle")
    check(len(arcs) == 7 and [m[3] for m in arcs] == [1, 1, 1, -1, -1, -1, -1],
          "G19: lead-in, circle, lead-out CCW, then four CW (%s)" % [m[3] for m in arcs])
    check(all(abs(m[1][0] + 4) < 1e-6 for m in path[1:]), "G19: X, the third axis, stays at -4")
    # the soft limits of the plane's axes over the path: the full ZX circle about Z90 reaches Z110 > 101.6;
    # an arc from 90 to 270 deg (through 180) stays at or below Z 90 + 20 cos 90 = 90
    canon, text = rs274(args, ini, ["G21 G90", "o<circle_test> call [90] [0] [20] [2000] [0] [18]"])
    check("leaves the Z soft limits" in text and not canon_path(canon)[1:],
          "G18 full circle about Z90 R20 (Z 110 > 101.6): refused, no move")
    canon, text = rs274(args, ini, ["G21 G90", "o<circle_test> call [90] [0] [20] [2000] [0] [18] [90] [180]"])
    path = canon_path(canon)
    zs = [m[1][2] for m in path if m[0] == "ARC_FEED"]
    check("circle_test:" not in text and zs and max(zs) < 90.001,
          "G18 arc 90..270 deg about Z90: runs, highest arc end Z %.3f <= 90" % max(zs or [0]))
    # G17 with a start angle: P at 30 deg, S at 30 - 60 = -30 deg
    canon, text = rs274(args, ini, ["G21 G90", "o<circle_test> call [0] [0] [20] [2000] [0] [17] [30]"])
    path = canon_path(canon)
    arcs, ends = arcs_on_circle(path, "XY", 0.0, 0.0, 20.0, "G17 start 30 deg")
    ang = [math.degrees(math.atan2(b, a)) for a, b, _ in ends]
    check(len(ang) == 7 and abs(ang[0] - 30) < 1e-3 and abs(ang[-1] + 30) < 1e-3,
          "G17 start 30 deg: P at 30 deg, back at S -30 deg (%s)" % ["%.2f" % q for q in ang])
    # a lathe in G7 (diameter mode): the centre's X and the X words are diameters, the machine path is the
    # one of G8 with the centre's X a radius (a factor of two in X would move it)
    lathe = ini.replace("MIN_LIMIT = -50.8\nMAX_LIMIT = 101.6", "MIN_LIMIT = -100\nMAX_LIMIT = 100")
    paths = {}
    for mode, centre_x in (("G8", 40), ("G7", 80)):
        canon, text = rs274(args, lathe, ["G21 G90 G18 " + mode,
                                          "o<circle_test> call [-30] [%g] [20] [1000] [0] [18] [-20] [220]" % centre_x])
        paths[mode] = [m[1] for m in canon_path(canon)]
        check("circle_test:" not in text and len(paths[mode]) >= 6, "lathe %s arc runs (%d moves)" % (mode, len(paths[mode])))
    same = len(paths["G7"]) == len(paths["G8"]) and all(
        abs(p - q) < 1e-6 for a, b in zip(paths["G7"], paths["G8"]) for p, q in zip(a, b))
    arcs_on_circle([m for m in canon_path(canon)], "ZX", -30.0, 40.0, 20.0, "lathe G7 arc (radius coordinates)")
    check(same, "lathe: G7 with the centre at X diameter 80 moves exactly as G8 at X radius 40")
    for call, words in (("[0] [0] [20] [2000] [0] [18] [0] [170]", "180 deg or longer"),
                        ("[0] [0] [20] [2000] [0] [20]", "plane must be")):
        canon, text = rs274(args, ini, ["G21 G90", "o<circle_test> call " + call])
        check(words in text and not canon_path(canon), "call %s: refused ('%s'), no move" % (call, words))


CASES = {n[5:]: f for n, f in globals().items() if n.startswith("case_")}


def finish():
    if FAILED:
        print("%d check(s) failed:" % len(FAILED))
        for f in FAILED:
            print("  " + f)
        return 1
    print("all checks passed")
    return 0


def main():
    p = argparse.ArgumentParser()
    p.add_argument("case", choices=sorted(CASES))
    p.add_argument("--build", required=True)
    p.add_argument("--work")
    a = p.parse_args()
    a.build = os.path.abspath(a.build)
    keep = bool(a.work)
    a.work = a.work or tempfile.mkdtemp(prefix="circdiag-e2e-%s-" % a.case)
    if os.path.exists(a.work) and keep:
        shutil.rmtree(a.work)
    os.makedirs(a.work, exist_ok=True)
    os.chmod(a.work, 0o755)
    CASES[a.case](a)
    rc = finish()
    if rc == 0 and not keep:
        shutil.rmtree(a.work, ignore_errors=True)
    else:
        print("work folder: %s" % a.work)
    return rc


if __name__ == "__main__":
    sys.exit(main())
