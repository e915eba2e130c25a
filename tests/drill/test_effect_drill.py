#!/usr/bin/python3
"""The drill of issue 14: a new effect is one file plus one line.

  test_effect_drill.py --source SRC --work DIR build   # the scratch tree, built; the checks without HAL
  test_effect_drill.py --source SRC --work DIR hal     # circle_diag's HAL pins (halrun, under the HAL lock)

`build` copies the parts of the source tree the analyser is built from into
DIR/src, writes algo/effects/wobble.cc (a copy of straightness.cc under the
name wobble: a cubic instead of a square bow, and, being new physics, no
simulator pins) and appends the one line `CIRCDIAG_AXIS_EFFECT(wobble, x)`
to all_effects.def; nothing else in the copy differs from the source (checked).
It builds circdiag and circle_diag there (ccache: only registry.cc and the
new file compile), then checks that wobble_x is in `circdiag effects --json`
(unit, axis, sources), that `circdiag fit --effects default,wobble_x` fits it
(about 0 on a capture without it, the injected backlash still found), that
circle_diag's result JSON names it in blind_to/sees, that the panel (the
unchanged ui-panel/) ticks a box for it, and that hal/sim/run-circle-test
refuses to inject it, naming it. `hal` loads the scratch circle_diag in a
plain HAL and reads its pin circle-diag.wobble-x-um.
"""
import argparse
import filecmp
import json
import math
import os
import pwd
import re
import shutil
import subprocess
import sys

FAILS = []
COPIED = ("CMakeLists.txt", "algo", "history", "cli", "component", "models")
NEW_FILE = os.path.join("algo", "effects", "wobble.cc")
DEF = os.path.join("algo", "effects", "all_effects.def")
LINE = "CIRCDIAG_AXIS_EFFECT(wobble, x)\n"


def check(cond, what):
    print("%s: %s" % ("PASS" if cond else "FAIL", what), flush=True)
    if not cond:
        FAILS.append(what)


def run(cmd, **kw):
    print("$ " + " ".join(cmd), flush=True)
    return subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)


def wobble_from_straightness(text):
    """The new effect, written the way a newcomer would: straightness.cc renamed, its shape a cube, no sim pins."""
    text = text.replace("Straightness", "Wobble").replace("straightness", "wobble")
    text = text.replace("cols(r, 0) = u * u * ", "cols(r, 0) = u * u * u * ")
    text = re.sub(r'std::string meaning\(\) const override \{ return "[^"]*"; \}',
                  'std::string meaning() const override { return "cubic bow of the axis\'s travel (the drill)"; }', text)
    # A new physics: the simulated machine has no pins for it.
    text = re.sub(r"  // The bow is seen across the axis.*?\n  std::vector<SimPin> sim_pins\([^)]*\) const override \{.*?\n  \}\n",
                  "", text, flags=re.S)
    return text


def differing(a, b, rel=""):
    """Files that differ between the trees a and b (or are only in one)."""
    out = []
    c = filecmp.dircmp(os.path.join(a, rel), os.path.join(b, rel), ignore=["__pycache__"])
    out += [os.path.join(rel, f) for f in c.left_only + c.right_only + c.diff_files + c.funny_files]
    for d in c.common_dirs:
        out += differing(a, b, os.path.join(rel, d))
    return out


def make_tree(src, work):
    tree = os.path.join(work, "src")
    if os.path.exists(tree):
        shutil.rmtree(os.path.join(tree, "algo"))  # the build folder stays (incremental)
    os.makedirs(tree, exist_ok=True)
    for part in COPIED:
        s, d = os.path.join(src, part), os.path.join(tree, part)
        if os.path.isdir(s):
            shutil.copytree(s, d, dirs_exist_ok=True, ignore=shutil.ignore_patterns("__pycache__"))
        else:
            shutil.copy2(s, d)
    os.makedirs(os.path.join(tree, "tests"), exist_ok=True)
    with open(os.path.join(tree, "tests", "CMakeLists.txt"), "w") as f:
        f.write("# the drill builds the analyser only\n")
    with open(os.path.join(src, "algo", "effects", "straightness.cc")) as f:
        new = wobble_from_straightness(f.read())
    with open(os.path.join(tree, NEW_FILE), "w") as f:
        f.write(new)
    with open(os.path.join(tree, DEF), "a") as f:
        f.write(LINE)
    changed = sorted(p for p in sum((differing(src, tree, part) if os.path.isdir(os.path.join(src, part)) else []
                                     for part in COPIED), []))
    check(changed == sorted([DEF, NEW_FILE]), "the copy differs from the source only by the new file and the .def "
          "line (%s)" % ", ".join(changed))
    check("sim_pins" not in new and "u * u * u" in new, "wobble.cc: a cubic bow, no simulator pins")
    return tree


def step_build(a):
    tree = make_tree(a.source, a.work)
    bld = os.path.join(tree, "build")
    launcher = ["-DCMAKE_CXX_COMPILER_LAUNCHER=ccache", "-DCMAKE_C_COMPILER_LAUNCHER=ccache"] \
        if shutil.which("ccache") else []
    r = run(["cmake", "-S", tree, "-B", bld, "-DCMAKE_BUILD_TYPE=RelWithDebInfo"] + launcher)
    if r.returncode != 0:
        print(r.stdout[-3000:] + r.stderr[-3000:])
        check(False, "cmake configures the scratch tree")
        return
    r = run(["cmake", "--build", bld, "-j2", "--target", "circdiag", "circle_diag"])
    check(r.returncode == 0, "the scratch tree builds circdiag and circle_diag")
    if r.returncode != 0:
        print(r.stdout[-4000:] + r.stderr[-3000:])
        return
    cli = os.path.join(bld, "cli", "circdiag")
    diag = os.path.join(bld, "component", "circle_diag")

    # 1. the catalogue
    cat = json.loads(run([cli, "effects", "--json"], check=True).stdout)
    eff = {e["name"]: e for e in cat["effects"]}
    w = eff.get("wobble_x")
    check(w is not None and list(eff)[-1] == "wobble_x", "circdiag effects --json lists wobble_x, last (its line)")
    if w is None:
        return
    check([(p["name"], p["unit"]) for p in w["params"]] == [("um", "µm")] and w["axis"] == "x",
          "wobble_x: parameter um in µm, axis x")
    check(w["seen_by"] == ["instrument"] and not w["default_model"] and w["sim"]["pins"] == [],
          "wobble_x: seen by an instrument only, not in the default model, no simulator pins")

    # 2. the fit and its JSON: about 0 on a machine without it, the backlash still found
    csv = os.path.join(a.work, "drill.csv")
    run([cli, "simulate", "--radius", "50", "--feed", "2000", "--inject", "backlash_x=8", "--noise", "0.2",
         "--seed", "5", "-o", csv], check=True)
    out = os.path.join(a.work, "drill-fit.json")
    r = run([cli, "fit", csv, "--effects", "default,wobble_x", "--json", out])
    check(r.returncode == 0 and "wobble_x" in r.stdout, "circdiag fit --effects default,wobble_x reports it")
    fit = {e["name"]: e["params"] for e in json.load(open(out))["model"]["effects"]}
    wob = fit.get("wobble_x", {}).get("um", float("nan"))
    bx = fit.get("backlash_x", {}).get("um", float("nan"))
    check(math.isfinite(wob) and abs(wob) < 1.0, "fitted wobble_x %.3f um on a capture without it (|.| < 1)" % wob)
    check(abs(bx - 8) < 0.5, "backlash_x %.3f um beside it (injected 8, ±0.5)" % bx)

    # 3. circle_diag's result JSON: what the source sees
    res = os.path.join(a.work, "results")
    shutil.rmtree(res, ignore_errors=True)
    os.makedirs(res)
    ini = os.path.join(a.work, "drill.ini")
    with open(ini, "w") as f:
        f.write("[CIRCDIAG]\nCIRCULARITY_UM = 20\nMEASURED_BY = linear-scale\nEFFECTS = default,wobble_x\n")
    r = run([diag, "--replay", csv, "--results", res, "--config", ini])
    check(r.returncode == 0, "circle_diag --replay with EFFECTS = default,wobble_x")
    latest = json.load(open(os.path.join(res, "latest.json")))
    meta = latest.get("circdiag", {})
    check("wobble_x" in meta.get("blind_to", []) and "wobble_x" not in meta.get("sees", []),
          "the result JSON: a linear scale is blind to wobble_x (blind_to %s)" % meta.get("blind_to"))
    check("wobble_x" in [e["name"] for e in latest["model"]["effects"]], "the result JSON's model has wobble_x")

    # 4. the panel, unchanged, offered the scratch circdiag
    env = dict(os.environ, QT_QPA_PLATFORM="offscreen", CIRCDIAG_PANEL_NO_HAL="1")
    probe = ("import sys; sys.path.insert(0, %r)\n"
             "from PyQt5.QtWidgets import QApplication; app = QApplication([])\n"
             "from circdiag_panel.panel import CircDiagPanel\nfrom circdiag_panel.config import PanelConfig\n"
             "w = CircDiagPanel(PanelConfig(circdiag_bin=%r, results=%r))\n"
             "cb = w.effect_checks.get('wobble_x')\n"
             "print('PANEL', cb is not None and cb.isEnabled(), cb.toolTip() if cb else '')\n"
             % (os.path.join(a.source, "ui-panel"), cli, res))
    r = run(["/usr/bin/python3", "-c", probe], env=env, timeout=120)
    line = next((ln for ln in r.stdout.splitlines() if ln.startswith("PANEL")), "")
    check(line.startswith("PANEL True") and "cubic bow" in line, "the panel's model tab has a box for wobble_x (%s)"
          % (line or r.stderr[-500:]))

    # 5. the sim runner names it as an effect it cannot inject (before any HAL)
    r = run(["/usr/bin/python3", os.path.join(a.source, "hal", "sim", "run-circle-test"), "--build", bld,
             "--inject", "wobble_x=3", "--results", os.path.join(a.work, "sim-results")], timeout=120)
    check(r.returncode == 2 and "'wobble_x' is not simulated" in r.stderr,
          "run-circle-test --inject wobble_x=3: exit %d, '%s'" % (r.returncode, r.stderr.strip()[-300:]))


def step_hal(a):
    bld = os.path.join(a.work, "src", "build")
    diag = os.path.join(bld, "component", "circle_diag")
    if not os.path.exists(diag):
        check(False, "the scratch circle_diag exists (run the build step first)")
        return
    user = "cnc" if os.geteuid() == 0 else None
    hal_dir = os.path.join(a.work, "hal")
    shutil.rmtree(hal_dir, ignore_errors=True)
    os.makedirs(os.path.join(hal_dir, "results"))
    cfg = os.path.join(hal_dir, "drill.ini")
    with open(cfg, "w") as f:
        f.write("[CIRCDIAG]\nCIRCULARITY_UM = 20\nMEASURED_BY = instrument\nSTREAM_WAIT_S = 1\n")
    hal = os.path.join(hal_dir, "drill.hal")
    with open(hal, "w") as f:
        f.write("loadusr -Wn circle-diag %s --results %s --config %s\nshow pin circle-diag\n"
                % (diag, os.path.join(hal_dir, "results"), cfg))
    if user:
        pw = pwd.getpwnam(user)
        for root, dirs, files in os.walk(hal_dir):
            for p in [root] + [os.path.join(root, x) for x in files]:
                os.chown(p, pw.pw_uid, pw.pw_gid)
    import fcntl
    with open("/tmp/circdiag-hal.lock", "a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        as_user = ["runuser", "-u", user, "--"] if user else []
        p = subprocess.run(as_user + ["halrun", "-f", hal], capture_output=True, text=True, timeout=120, cwd=hal_dir)
        subprocess.run(as_user + ["halrun", "-U"], capture_output=True)
    pins = {ln.split()[4]: ln.split()[3] for ln in p.stdout.splitlines()
            if len(ln.split()) >= 5 and ln.split()[4].startswith("circle-diag.")}
    check("circle-diag.wobble-x-um" in pins, "circle_diag's HAL pin circle-diag.wobble-x-um (%d pins)" % len(pins))
    check(pins.get("circle-diag.wobble-x-um") is not None and float(pins["circle-diag.wobble-x-um"]) == 0.0,
          "circle-diag.wobble-x-um is 0 before a result")
    if "circle-diag.wobble-x-um" not in pins:
        print(p.stdout[-3000:] + p.stderr[-2000:])


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--source", required=True)
    p.add_argument("--work", required=True)
    p.add_argument("step", choices=("build", "hal"))
    a = p.parse_args()
    a.source, a.work = os.path.abspath(a.source), os.path.abspath(a.work)
    os.makedirs(a.work, exist_ok=True)
    os.chmod(a.work, 0o755)
    (step_build if a.step == "build" else step_hal)(a)
    print("%d failure(s)" % len(FAILS))
    return 1 if FAILS else 0


if __name__ == "__main__":
    sys.exit(main())
