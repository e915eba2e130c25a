#!/usr/bin/python3
"""The Debian package as a LinuxCNC user gets it (issue 18, part 5).

  test_deb.py --build BUILD [--keep-deb DIR]

1. `cpack -G DEB` in BUILD makes circdiag_<version>_amd64.deb (what `make deb` runs);
2. lintian reports no error (E:) on it;
3. its control data declares LinuxCNC, the panel's Python and the shared
   libraries (dpkg-shlibdeps); its files are where each part is looked for:
   /usr/bin, the realtime modules in LinuxCNC's module folder, the man pages
   (man 1 circdiag, man 9 circle_capture), /usr/share/circdiag, the docs;
4. holding the HAL lock: `apt-get install ./circdiag_*.deb` on this system
   (refused when circdiag is installed already: the test never removes a
   user's install), then, from the installed files only (PATH=/usr/bin:/bin,
   no build folder, the working folder a scratch one):
   - `circdiag simulate` + `circdiag analyze`: backlash_x 8 µm injected is
     found within 1 µm;
   - the installed snippet names /usr/share/circdiag and is read by
     LinuxCNC's INI parser;
   - `/usr/share/circdiag/hal/sim/run-circle-test`: the simulated LinuxCNC
     machine runs the circle test with the installed circle_diag and modules;
     the result finds backlash_x 8 µm within 1.5 µm;
5. `apt-get purge circdiag`: no file of the package is left.
Exit 0 when all hold, 1 with one FAIL line per failed check.
"""
import argparse
import fcntl
import glob
import json
import os
import subprocess
import sys
import tempfile
import time

import linuxcnc

LOCK_PATH = "/tmp/circdiag-hal.lock"
PKG = "circdiag"
failures = []


def check(cond, what):
    print(("ok   " if cond else "FAIL ") + what, flush=True)
    if not cond:
        failures.append(what)
    return cond


def run(cmd, timeout=600, **kw):
    return subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, timeout=timeout, **kw)


def installed():
    r = run(["dpkg-query", "-W", "-f=${Status}", PKG])
    return r.returncode == 0 and "install ok installed" in r.stdout


def effect_value(result, name, param):
    for e in result.get("model", {}).get("effects", []):
        if e.get("name") == name:
            return e.get("params", {}).get(param)
    return None


def build_deb(build):
    for old in glob.glob(os.path.join(build, "circdiag_*.deb")):
        os.unlink(old)
    r = run(["cpack", "-G", "DEB"], cwd=build, timeout=900)
    debs = glob.glob(os.path.join(build, "circdiag_*_amd64.deb"))
    if not check(r.returncode == 0 and len(debs) == 1, "cpack -G DEB made one circdiag_<version>_amd64.deb (%s)"
                 % ", ".join(os.path.basename(d) for d in debs)):
        print(r.stdout[-3000:])
        return None
    return debs[0]


def check_contents(deb):
    r = run(["lintian", "--no-tag-display-limit", deb])
    errors = [ln for ln in r.stdout.splitlines() if ln.startswith("E:")]
    check(r.returncode in (0, 1), "lintian ran (exit %d)" % r.returncode)
    check(not errors, "lintian: no error (%d warning(s)); errors: %s" % (
        sum(ln.startswith("W:") for ln in r.stdout.splitlines()), "; ".join(errors) or "none"))
    depends = run(["dpkg-deb", "-f", deb, "Depends"]).stdout
    names = {d.strip().split()[0] for d in depends.replace("|", ",").split(",") if d.strip()}
    for need in ("linuxcnc-uspace", "python3-pyqt5", "python3-numpy", "libc6", "libstdc++6"):
        check(need in names, "Depends names %s" % need)
    check(any(n.startswith("libopencv-core") for n in names), "Depends names OpenCV's core library (dpkg-shlibdeps)")
    files = set()
    for ln in run(["dpkg-deb", "-c", deb]).stdout.splitlines():
        path = ln.split()[5] if len(ln.split()) > 5 else ""
        files.add(path.lstrip(".").rstrip("/"))
    for f in ("/usr/bin/circdiag", "/usr/bin/circle_diag", "/usr/lib/circdiag/libcircdiag_image_verb.so",
              "/usr/lib/linuxcnc/modules/circle_capture.so", "/usr/lib/linuxcnc/modules/axis_error_sim.so",
              "/usr/share/man/man1/circdiag.1.gz", "/usr/share/man/man1/circle_diag.1.gz",
              "/usr/share/man/man9/circle_capture.9.gz", "/usr/share/man/man9/axis_error_sim.9.gz",
              "/usr/share/circdiag/hal/circdiag.hal", "/usr/share/circdiag/hal/circdiag.ini-snippet",
              "/usr/share/circdiag/nc/circle_test.ngc", "/usr/share/circdiag/hal/sim/run-circle-test",
              "/usr/share/circdiag/models/recognition-svm.yml", "/usr/share/circdiag/ui-panel/axis/circdiag_axis.ui",
              "/usr/share/circdiag/ui-panel/circdiag_panel/panel.py",
              "/usr/share/circdiag/ui-panel/qtdragon/qtdragon.ini-snippet",
              "/usr/share/circdiag/ui-panel/qtdragon/circdiag_embed",
              "/usr/share/circdiag/ui-panel/gmoccapy/gmoccapy.ini-snippet",
              "/usr/share/circdiag/ui-panel/probe_basic/circdiag/circdiag.py",
              "/usr/share/circdiag/hal/sim/gui_harness.py", "/usr/share/circdiag/hal/sim/gui_driver.py",
              "/usr/share/doc/circdiag/copyright", "/usr/share/doc/circdiag/changelog.gz",
              "/usr/share/doc/circdiag/panel.md"):
        check(f in files, "the package holds %s" % f)
    check(not any("__pycache__" in f or "/build/" in f for f in files), "no __pycache__ or build folder packaged")
    return files


def check_installed(files, scratch):
    env = {"PATH": "/usr/sbin:/usr/bin:/sbin:/bin", "HOME": scratch, "LANG": "C.UTF-8"}
    for f in ("/usr/bin/circdiag", "/usr/lib/linuxcnc/modules/circle_capture.so", "/usr/share/man/man9/circle_capture.9.gz"):
        check(os.path.exists(f), "installed: %s" % f)
    r = run(["man", "-w", "9", "circle_capture"], env=env)
    check(r.returncode == 0 and r.stdout.strip() == "/usr/share/man/man9/circle_capture.9.gz",
          "man 9 circle_capture finds the installed page (%s)" % r.stdout.strip())
    csv, out = os.path.join(scratch, "run.csv"), os.path.join(scratch, "out.json")
    r = run(["circdiag", "simulate", "--radius", "50", "--feed", "1000", "--inject", "backlash_x=8",
             "--seed", "3", "-o", csv], env=env, cwd=scratch)
    check(r.returncode == 0, "installed circdiag simulate exits 0")
    r = run(["circdiag", "analyze", csv, "--json", out, "--plot", os.path.join(scratch, "out.png")], env=env, cwd=scratch)
    check(r.returncode == 0 and os.path.exists(out), "installed circdiag analyze exits 0 and writes the JSON")
    if os.path.exists(out):
        res = json.load(open(out))
        b = effect_value(res, "backlash_x", "um")
        check(b is not None and abs(b - 8.0) <= 1.0, "analyze finds backlash_x 8 um within 1 um (%s)" % b)
        check(res.get("recognition", {}).get("svm", {}).get("class") is not None,
              "the recognition ran with the installed models (svm class %s)" % res.get("recognition", {}).get("svm"))
    snippet = "/usr/share/circdiag/hal/circdiag.ini-snippet"
    text = open(snippet).read()
    check("@CIRCDIAG" not in text and "/usr/share/circdiag/nc" in text,
          "the installed snippet names /usr/share/circdiag (no placeholder left)")
    ini = linuxcnc.ini(snippet)
    check(ini.find("CIRCDIAG", "ANALYSER") == "circle_diag", "LinuxCNC's INI parser reads the installed snippet")
    for gui in ("axis", "qtdragon", "gmoccapy"):
        cmd = linuxcnc.ini("/usr/share/circdiag/ui-panel/%s/%s.ini-snippet" % (gui, gui)).find("DISPLAY", "EMBED_TAB_COMMAND")
        named = [t for t in (cmd or "").split() if t.startswith("/")]
        check(bool(named) and all(t.startswith("/usr/share/circdiag/") and os.path.exists(t) for t in named),
              "the %s snippet's EMBED_TAB_COMMAND names installed files (%s)" % (gui, ", ".join(named)))
    check(os.access("/usr/share/circdiag/ui-panel/qtdragon/circdiag_embed", os.X_OK), "circdiag_embed is executable")

    results = os.path.join(scratch, "results")
    os.makedirs(results)
    os.chmod(scratch, 0o755)
    runner_env = dict(env, CIRCDIAG_HAL_LOCK_HELD="1")
    r = run(["/usr/share/circdiag/hal/sim/run-circle-test", "--inject", "backlash_x=8", "--radius", "50",
             "--feed", "2000", "--results", results, "--timeout", "240"], env=runner_env, cwd=scratch, timeout=400)
    print(r.stdout[-3000:])
    check(r.returncode == 0, "the installed run-circle-test runs the sim circle test (exit %d)" % r.returncode)
    latest = os.path.join(results, "latest.json")
    if check(os.path.exists(latest), "the installed circle_diag wrote latest.json"):
        res = json.load(open(latest))
        b = effect_value(res, "backlash_x", "um")
        check(b is not None and abs(b - 8.0) <= 1.5, "the sim test finds backlash_x 8 um within 1.5 um (%s)" % b)
        analyser = linuxcnc.ini(os.path.join(results, "machine.ini")).find("CIRCDIAG", "ANALYSER")
        check(analyser == "/usr/bin/circle_diag", "the run used the installed analyser (%s)" % analyser)
        g = res.get("iso230_4", {}).get("G_bidirectional_um")
        check(g is not None and 5.0 < g < 40.0, "circularity G is that of an 8 um backlash machine (%s um)" % g)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--build", required=True)
    a = ap.parse_args()
    if os.geteuid() != 0:
        print("test_deb: needs root (apt-get install of the package); skipped")
        return 77
    deb = build_deb(os.path.abspath(a.build))
    if deb is None:
        return 1
    files = check_contents(deb)
    if installed():
        check(False, "circdiag is installed on this system already: not touching a user's install")
        return 1
    lockf = open(LOCK_PATH, "a")
    t0 = time.time()
    fcntl.flock(lockf, fcntl.LOCK_EX)  # CTest's RESOURCE_LOCK hal serialises the suite; this, other checkouts
    print("HAL lock after %.0f s" % (time.time() - t0))
    scratch = tempfile.mkdtemp(prefix="circdiag-deb-")
    try:
        r = run(["apt-get", "install", "-y", "-q", "--no-install-recommends", deb],
                env=dict(os.environ, DEBIAN_FRONTEND="noninteractive"))
        if check(r.returncode == 0 and installed(), "apt-get install ./%s" % os.path.basename(deb)):
            check_installed(files, scratch)
        else:
            print(r.stdout[-3000:])
    finally:
        r = run(["apt-get", "purge", "-y", "-q", PKG], env=dict(os.environ, DEBIAN_FRONTEND="noninteractive"))
        check(r.returncode == 0 and not installed(), "apt-get purge circdiag")
        left = [f for f in files if f and not os.path.isdir(f) and os.path.lexists(f)]
        check(not left, "no file of the package left after the purge (%s)" % ", ".join(sorted(left)[:5]))
        lockf.close()
        subprocess.run(["rm", "-rf", scratch])
    print("%d check(s) failed" % len(failures) if failures else "all checks passed")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
