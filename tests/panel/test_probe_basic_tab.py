#!/usr/bin/python3
"""The Probe Basic user tab, loaded the way Probe Basic loads it, offscreen.

Probe Basic (probe_basic.py, load_user_tabs) reads [DISPLAY]USER_TABS_PATH,
and for every folder <name> in it imports os.path.dirname(path)/<name>/<name>.py
with importlib under the module name "user_tab.<...>", instantiates
UserTab() and adds it as a tab titled objectName().replace('_', ' '). This
test does exactly that in a fake Probe Basic config folder whose user_tabs/
holds a symlink to ui-panel/probe_basic/circdiag, with the INI in
$INI_FILE_NAME (as LinuxCNC sets it for its GUI), and then checks, reading
the values back from the tab's widgets:

  1. a stored result (circle_diag --replay of a simulated capture with
     backlash_x=8, cyclic_y=3) is shown: verdict, circularity = the JSON's,
     effects ranked, the polar plot has both measured traces;
  2. the suggestion cyclic_y is there; its "add" button refits through
     `circdiag fit` and the residual falls from ~1.5 um to the noise floor;
  3. a new result arriving is shown without restarting (history grows);
  4. a corrupt latest.json: CORRUPT, no old figures left, no crash;
  5. a test that failed after the last result: PREVIOUS RESULT, NOT OK;
  6. a stale result (MAX_AGE_S exceeded): STALE, NOT OK;
  7. an empty results folder: NO RESULT.

  test_probe_basic_tab.py --circdiag BIN [--circle-diag BIN] [--artifacts DIR]
"""
import argparse
import configparser
import importlib.util
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(os.path.dirname(HERE))
os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")

from PyQt5.QtCore import Qt  # noqa: E402
from PyQt5.QtTest import QTest  # noqa: E402
from PyQt5.QtWidgets import QApplication, QTabWidget  # noqa: E402

FAILS = []


def check(cond, what):
    print("%s: %s" % ("PASS" if cond else "FAIL", what), flush=True)
    if not cond:
        FAILS.append(what)
    return cond


def wait_for(pred, timeout_s=15.0):
    t0 = time.time()
    while time.time() - t0 < timeout_s:
        QApplication.processEvents()
        try:
            if pred():
                return True
        except Exception:
            pass
        QTest.qWait(50)
    return False


def make_result(a, folder, inject, seed, work):
    """One analysed test in `folder`, laid out as circle_diag writes it."""
    csv = os.path.join(work, "capture-%d.csv" % seed)
    subprocess.run([a.circdiag, "simulate", "--radius", "50", "--feed", "2000", "--inject", inject,
                    "--seed", str(seed), "-o", csv], check=True, stdout=subprocess.DEVNULL)
    os.makedirs(folder, exist_ok=True)
    if a.circle_diag:
        subprocess.run([a.circle_diag, "--replay", csv, "--results", folder], check=True, stdout=subprocess.DEVNULL)
        return
    # without the analyser: the same layout by hand (see component/circle_diag.cc)
    stem = "circdiag-%s-%d" % (time.strftime("%Y%m%d-%H%M%S"), seed)
    shutil.copy(csv, os.path.join(folder, stem + ".csv"))
    subprocess.run([a.circdiag, "analyze", os.path.join(folder, stem + ".csv"), "--json",
                    os.path.join(folder, stem + ".json"), "--plot", os.path.join(folder, stem + ".png")],
                   check=True, stdout=subprocess.DEVNULL)
    for ext in ("json", "csv", "png"):
        link = os.path.join(folder, "latest." + ext)
        if os.path.lexists(link):
            os.unlink(link)
        os.symlink(stem + "." + ext, link)


def load_user_tabs_like_probe_basic(ini_path):
    """probe_basic.py load_user_tabs(), minus the QtPyVCP window."""
    ini = configparser.ConfigParser(strict=False, interpolation=None)
    ini.read(ini_path)
    tabs = QTabWidget()
    user_tabs = {}
    for user_tabs_path in [ini.get("DISPLAY", "USER_TABS_PATH")]:
        user_tabs_path = os.path.expanduser(user_tabs_path)
        for user_tab in os.listdir(user_tabs_path):
            if not os.path.isdir(os.path.join(user_tabs_path, user_tab)):
                continue
            module_name = "user_tab." + os.path.basename(user_tabs_path) + "." + user_tabs_path
            spec = importlib.util.spec_from_file_location(
                module_name, os.path.join(os.path.dirname(user_tabs_path), user_tab, user_tab + ".py"))
            module = importlib.util.module_from_spec(spec)
            sys.modules[module_name] = module
            spec.loader.exec_module(module)
            user_tabs[user_tab] = module.UserTab()
            tabs.addTab(user_tabs[user_tab], user_tabs[user_tab].objectName().replace("_", " "))
    return tabs, user_tabs


# The machine's [CIRCDIAG] circularity tolerance, below the first test's G
# (~14 um; the stored results are analysed without the INI, against
# circdiag's default 20 um): a refit judged by the machine's policy is out
# of tolerance.
INI_CIRCULARITY_UM = 5.0


def write_ini(path, results, max_age_s):
    with open(path, "w") as f:
        f.write("[EMC]\nMACHINE = probe-basic-test\n[DISPLAY]\nDISPLAY = probe_basic\nUSER_TABS_PATH = user_tabs/\n"
                "[RS274NGC]\nSUBROUTINE_PATH = %s\n"
                "[CIRCDIAG]\nRESULTS = %s\nMAX_AGE_S = %s\nCIRCULARITY_UM = %g\n"
                "[AXIS_X]\nMIN_LIMIT = -200\nMAX_LIMIT = 200\n"
                "[AXIS_Y]\nMIN_LIMIT = -200\nMAX_LIMIT = 200\n"
                "[AXIS_Z]\nMIN_LIMIT = -100\nMAX_LIMIT = 100\n"
                "[JOINT_0]\nBACKLASH = 0.000\nMIN_LIMIT = -200\nMAX_LIMIT = 200\n"
                "[JOINT_1]\nBACKLASH = 0.000\nMIN_LIMIT = -200\nMAX_LIMIT = 200\n"
                % (os.path.join(REPO, "nc"), results, max_age_s, INI_CIRCULARITY_UM))


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--circdiag", required=True)
    p.add_argument("--circle-diag", default="")
    p.add_argument("--artifacts", default="")
    a = p.parse_args()
    if a.circle_diag and not os.path.isfile(a.circle_diag):
        a.circle_diag = ""
    work = tempfile.mkdtemp(prefix="circdiag-pbtest-")
    config_dir = os.path.join(work, "config")
    results = os.path.join(work, "results")
    os.makedirs(os.path.join(config_dir, "user_tabs"))
    os.symlink(os.path.join(REPO, "ui-panel", "probe_basic", "circdiag"),
               os.path.join(config_dir, "user_tabs", "circdiag"))
    ini_path = os.path.join(config_dir, "probe_basic.ini")
    write_ini(ini_path, results, 86400)
    os.environ["INI_FILE_NAME"] = ini_path
    os.environ["CIRCDIAG_BIN"] = a.circdiag
    os.environ["CIRCDIAG_PANEL_NO_HAL"] = "1"   # never read the pins of another HAL running on this host
    os.environ.pop("CIRCDIAG_PANEL_PATH", None)
    os.chdir(config_dir)   # Probe Basic runs in its config folder; USER_TABS_PATH is relative
    make_result(a, results, "backlash_x=8,cyclic_y=3", 3, work)

    app = QApplication(["probe_basic"])
    t0 = time.time()
    tabs, user_tabs = load_user_tabs_like_probe_basic(ini_path)
    tabs.resize(1280, 800)
    tabs.show()
    check("circdiag" in user_tabs and user_tabs["circdiag"].panel is not None, "UserTab() built the panel")
    tab = user_tabs["circdiag"]
    panel = tab.panel
    check(tabs.tabText(0) == "circle test", "tab title from objectName: %r" % tabs.tabText(0))
    QTest.qWait(300)

    def shot(name):
        if a.artifacts:
            os.makedirs(a.artifacts, exist_ok=True)
            tabs.grab().save(os.path.join(a.artifacts, "pb-tab-%s.png" % name))

    # 1. the stored result
    with open(os.path.join(results, "latest.json")) as f:
        stored = json.load(f)
    g = stored["iso230_4"]["G_bidirectional_um"]
    snap = panel.snapshot()
    check(snap["freshness"] == "NEW RESULT", "freshness %r" % snap["freshness"])
    check(snap["verdict"] == ("OK" if stored["verdict"]["ok"] else "NOT OK"), "verdict %r" % snap["verdict"])
    check(snap["circularity"] == "%.2f µm" % g, "circularity %r = JSON %.2f" % (snap["circularity"], g))
    names = [r[0] for r in snap["effects"]]
    contrib = [float(r[2].split()[0]) for r in snap["effects"]]
    check(names and contrib == sorted(contrib, reverse=True) and "backlash_x" in names[:2],
          "effects ranked by contribution: %s" % ", ".join("%s %.2f" % nc for nc in zip(names, contrib)))
    bx = [r for r in snap["effects"] if r[0] == "backlash_x"]
    check(bx and bx[0][1].endswith("µm") and abs(float(bx[0][1].split()[0]) - 8.0) < 0.5,
          "backlash_x value with unit %r" % (bx[0][1] if bx else None))
    panel.grab()  # paint the polar plot once
    snap = panel.snapshot()
    check({"ccw_measured_um", "cw_measured_um"} <= set(snap["polar_series"]), "polar: %s" % snap["polar_series"])
    check(snap["polar_magnification"] and snap["polar_magnification"] > 100,
          "magnification shown x%s, ring %s um" % (snap["polar_magnification"], snap["polar_ring_um"]))
    check(snap["recognition"].startswith("no recognition") or snap["recognition"].startswith("SVM class"),
          "recognition %r" % snap["recognition"])
    shot("stored")

    # 1a. an error outside the recognition's five classes (lateral play, issue 19): the real
    # analyser says "unknown" and the panel shows it with the nearest class and the confidence
    lp_csv, lp_json = os.path.join(work, "lateral-play.csv"), os.path.join(work, "lateral-play.json")
    subprocess.run([a.circdiag, "simulate", "--radius", "150", "--feed", "3000", "--inject",
                    "lateral_play_x=8,lateral_play_y=8", "-o", lp_csv], check=True, stdout=subprocess.DEVNULL)
    subprocess.run([a.circdiag, "analyze", lp_csv, "--json", lp_json], check=True, stdout=subprocess.DEVNULL)
    with open(lp_json) as f:
        lp_rec = json.load(f)["recognition"]
    check(lp_rec["svm"]["class"] == "unknown" and lp_rec["detected"] == []
          and 0 < lp_rec["svm"]["confidence"] < lp_rec["reject_below"],
          "analyze: lateral play is unknown (confidence %s)" % lp_rec["svm"].get("confidence"))
    panel._show_recognition(lp_rec)
    text = panel.snapshot()["recognition"]
    check(text.startswith("SVM class: unknown") and lp_rec["svm"]["nearest"] in text and "RBF detects" not in text,
          "panel shows unknown: %r" % text)
    panel._show_recognition(stored.get("recognition"))

    # 1b. compensate: the dry run's proposal is shown and asked about (panel.ask, answered here);
    # "No" writes nothing, "Yes" a new INI beside this one, BACKLASH from the result, the original untouched
    with open(ini_path) as f:
        ini_before = f.read()
    # the real question box: modal, No the default; Escape answers No, the Yes button Yes
    from PyQt5.QtCore import QTimer
    from PyQt5.QtWidgets import QMessageBox
    seen = []

    def answer(how):
        box = QApplication.activeModalWidget()
        seen.append((box.windowTitle(), box.text(), box.defaultButton() is box.button(QMessageBox.No))
                    if isinstance(box, QMessageBox) else None)
        if isinstance(box, QMessageBox):
            if how == "escape":
                QTest.keyClick(box, Qt.Key_Escape)
            else:
                box.button(QMessageBox.Yes).click()
    QTimer.singleShot(300, lambda: answer("escape"))
    r_no = panel.ask("circdiag: a question", "Really?")
    QTimer.singleShot(300, lambda: answer("yes"))
    r_yes = panel.ask("circdiag: a question", "Really?")
    check(r_no is False and r_yes is True and seen == [("circdiag: a question", "Really?", True)] * 2,
          "ask(): a real modal box with the text, No by default; Escape -> %s, Yes -> %s" % (r_no, r_yes))
    check([dg["answer"] for dg in panel.snapshot()["dialogs"]] == [False, True], "the answers are in the snapshot")
    asked, answers = [], [False, True]
    panel.ask = lambda title, text, details="": (asked.append((title, text, details)), answers.pop(0))[1]

    def inis_beside():
        return sorted(n for n in os.listdir(config_dir) if n.endswith(".ini") and n != "probe_basic.ini")
    comp = []
    panel.compensate_done.connect(comp.append)
    panel.findChild(object, "compensate_button").click()
    wait_for(lambda: comp, 60)
    check(comp == [False] and len(asked) == 1 and inis_beside() == [],
          "compensate, answered No: asked once, nothing written beside the INI (%s)" % inis_beside())
    check(asked and "BACKLASH" in asked[0][2] and "Write a new INI beside yours?" in asked[0][1],
          "the question shows the dry run's proposal")
    st = panel.compensate_state
    check(st.get("dry_run") and "nothing written" in st["dry_run"] and st.get("written") == [],
          "the first run was the dry run (circdiag printed 'nothing written')")
    comp.clear()
    panel.findChild(object, "compensate_button").click()
    wait_for(lambda: comp, 60)
    text = panel.compensate_text.toPlainText()
    check(comp == [True] and len(asked) == 2 and "backlash_x" in text and "BACKLASH" in text,
          "compensate, answered Yes: written (%s)" % text.splitlines()[:1])
    check(any(w.endswith(".ini") and os.path.isfile(w) for w in panel.compensate_state.get("written", [])),
          "the file circdiag names as written exists: %s" % panel.compensate_state.get("written"))
    new_inis = [n for n in os.listdir(config_dir) if n.startswith("probe_basic.") and n.endswith(".ini") and n != "probe_basic.ini"]
    with open(ini_path) as f:
        same = f.read() == ini_before
    check(len(new_inis) == 1 and same, "a new INI %s beside the original, which is unchanged" % new_inis)
    if new_inis:
        new_ini = configparser.ConfigParser(strict=False, interpolation=None, inline_comment_prefixes=None)
        new_ini.optionxform = str
        new_ini.read(os.path.join(config_dir, new_inis[0]))
        with open(panel.latest.json_path) as f:
            fitted_um = {e["name"]: e["params"] for e in json.load(f)["model"]["effects"]}.get("backlash_x", {}).get("um")
        try:
            written_mm = float(new_ini.get("JOINT_0", "BACKLASH"))
        except (configparser.Error, ValueError):
            written_mm = None
        check(fitted_um is not None and written_mm is not None and abs(written_mm - fitted_um * 1e-3) < 2e-5,
              "the new INI's [JOINT_0] BACKLASH %s mm is the test's backlash_x %s um (the old one was 0)"
              % (written_mm, fitted_um))

    # 2. the suggestion and its add button -> refit
    sugg = [r[0] for r in snap["suggestions"]]
    check(sugg and sugg[0] == "cyclic_y", "first suggestion %r" % sugg[:2])
    before = float(snap["residual_rms"].split()[0])
    panel.side_tabs.setCurrentIndex(1)
    button = panel.findChild(object, "add_cyclic_y")
    check(button is not None and button.isEnabled(), "add button for cyclic_y")
    done = []
    panel.refit_done.connect(done.append)
    t_fit = time.time()
    button.click()
    wait_for(lambda: done, 60)
    check(done == [True], "refit finished in %.1f s (%s)" % (time.time() - t_fit, panel.fit_status_label.text()))
    snap = panel.snapshot()
    after = float(snap["residual_rms"].split()[0])
    noise = float(snap["noise_floor"].split()[0])
    check("cyclic_y" in snap["selected_effects"] and "cyclic_y" in [r[0] for r in snap["effects"]],
          "cyclic_y is in the model after add")
    check(before > 1.0 and after < 0.5 * before and after < 2 * noise,
          "residual %.2f -> %.2f um (noise %.2f); before/after label %r" % (before, after, noise,
                                                                          snap["before_after"]))
    check(snap["before_after"] == "%.2f µm → %.2f µm" % (before, after), "before/after shown")
    # the refit is judged by the machine's [CIRCDIAG] policy (the panel passes --ini)
    refit_g = panel.model["iso230_4"]["G_bidirectional_um"]
    check(INI_CIRCULARITY_UM < refit_g < 20 and panel.model["verdict"]["ok"] is False,
          "refit G %.2f um against the INI's CIRCULARITY_UM %g: verdict ok %r (reasons %r)"
          % (refit_g, INI_CIRCULARITY_UM, panel.model["verdict"]["ok"], panel.model["verdict"]["reasons"]))
    cy = [r for r in snap["effects"] if r[0] == "cyclic_y"]
    check(cy and "3" in cy[0][1][:4], "cyclic_y fitted value %r" % (cy[0][1] if cy else None))
    shot("refit")

    # 3. a new result arrives (without restart)
    panel.side_tabs.setCurrentIndex(0)
    old_file = panel.latest.json_path
    time.sleep(1.1)   # circle_diag's file names have a 1 s stamp
    make_result(a, results, "backlash_x=4,squareness=30", 4, work)
    check(wait_for(lambda: panel.latest.json_path != old_file and panel.snapshot()["freshness"] == "NEW RESULT",
                   10), "new result picked up: %s" % os.path.basename(panel.latest.json_path or ""))
    with open(os.path.join(results, "latest.json")) as f:
        g2 = json.load(f)["iso230_4"]["G_bidirectional_um"]
    snap = panel.snapshot()
    check(snap["circularity"] == "%.2f µm" % g2, "new circularity %r = %.2f" % (snap["circularity"], g2))
    check(len(snap["history"]) == 2, "history has 2 tests (%d)" % len(snap["history"]))
    check(snap["model_source"].startswith("model: stored result"), "refit model replaced by the new result")

    # 4. corrupt latest.json
    real = os.path.realpath(os.path.join(results, "latest.json"))
    good_text = open(real).read()
    with open(real, "w") as f:
        f.write(good_text[: len(good_text) // 2])
    check(wait_for(lambda: panel.snapshot()["freshness"] == "CORRUPT RESULT", 10), "corrupt shown as CORRUPT")
    snap = panel.snapshot()
    check(snap["circularity"] == "—" and snap["effects"] == [] and snap["verdict"] == "NOT OK",
          "no old figures on a corrupt result (circularity %r, verdict %r)" % (snap["circularity"], snap["verdict"]))
    check("not valid JSON" in snap["message"], "reason: %r" % snap["message"])
    shot("corrupt")
    with open(real, "w") as f:
        f.write(good_text)
    check(wait_for(lambda: panel.snapshot()["freshness"] == "NEW RESULT", 10), "repaired result shown again")

    # 5. a later test that failed (partial): the shown result is the previous one
    time.sleep(1.1)
    fault = os.path.join(results, "circdiag-%s-9.fault.json" % time.strftime("%Y%m%d-%H%M%S"))
    with open(fault, "w") as f:
        json.dump({"test_seq": 9, "fault_code": 11, "fault": "partial-test",
                   "message": "no full CCW+CW run (aborted?)", "capture_csv": "x.csv", "samples": 10}, f)
    check(wait_for(lambda: panel.snapshot()["freshness"] == "PREVIOUS RESULT", 10), "superseded -> PREVIOUS RESULT")
    snap = panel.snapshot()
    check(snap["verdict"] == "NOT OK" and "no full CCW+CW run" in snap["verdict_reason"],
          "NOT OK with reason %r" % snap["verdict_reason"])
    shot("previous")
    os.unlink(fault)

    # 6. stale: the INI's MAX_AGE_S is exceeded
    tabs.close()
    write_ini(ini_path, results, 1)
    time.sleep(1.5)
    tabs, user_tabs = load_user_tabs_like_probe_basic(ini_path)
    tabs.show()
    panel = user_tabs["circdiag"].panel
    QTest.qWait(200)
    snap = panel.snapshot()
    check(snap["freshness"] == "STALE RESULT" and snap["verdict"] == "NOT OK",
          "stale: %r / %r / %r" % (snap["freshness"], snap["verdict"], snap["verdict_reason"]))
    shot("stale")

    # 7. an empty folder
    for n in os.listdir(results):
        os.unlink(os.path.join(results, n))
    check(wait_for(lambda: panel.snapshot()["freshness"] == "NO RESULT", 10), "empty folder -> NO RESULT")
    snap = panel.snapshot()
    check(snap["verdict"] == "NO RESULT" and snap["circularity"] == "—" and snap["history"] == [],
          "nothing shown for a missing result")
    # a circle test outside the soft limits is refused before LinuxCNC is asked
    # (the machine itself is never touched here: another HAL may run on this host)
    panel.radius_spin.setValue(500)
    panel.start_circle_test()
    check(panel.run_state.get("refused") == "path" and "X soft limits" in panel.run_state.get("message", ""),
          "run refused: %r" % panel.run_message_label.text())
    check(panel.snapshot()["dialogs"] == [], "refused before any question")
    tabs.close()
    shutil.rmtree(work, ignore_errors=True)
    print("%d passed, %d failed (%.1f s)" % (0, len(FAILS), time.time() - t0) if FAILS else
          "all checks passed (%.1f s)" % (time.time() - t0))
    return 1 if FAILS else 0


if __name__ == "__main__":
    sys.exit(main())
