#!/usr/bin/python3
"""Screenshot of the Probe Basic tab on a results folder (for docs/images), offscreen.

  QT_QPA_PLATFORM=offscreen pb_screenshot.py --results DIR --out PNG [--add EFFECT|first] [--tab Model]

Loads ui-panel/probe_basic/circdiag/circdiag.py as Probe Basic does
(importlib, UserTab()), optionally presses "add" on a suggestion and waits
for the refit, then saves the tab as PNG.
"""
import argparse
import importlib.util
import os
import sys
import time

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
os.environ.setdefault("CIRCDIAG_PANEL_NO_HAL", "1")
from PyQt5.QtTest import QTest  # noqa: E402
from PyQt5.QtWidgets import QApplication  # noqa: E402

HERE = os.path.dirname(os.path.realpath(__file__))
TAB = os.path.join(os.path.dirname(HERE), "probe_basic", "circdiag", "circdiag.py")


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--results", required=True)
    p.add_argument("--out", required=True)
    p.add_argument("--add", default="", help="press add on this suggestion ('first': the best one)")
    p.add_argument("--tab", default="Model")
    p.add_argument("--size", default="1280x800")
    a = p.parse_args()
    os.environ["CIRCDIAG_RESULTS"] = os.path.abspath(a.results)
    app = QApplication(["probe_basic"])
    spec = importlib.util.spec_from_file_location("user_tab.user_tabs.circdiag", TAB)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    tab = mod.UserTab()
    w, h = [int(v) for v in a.size.split("x")]
    tab.resize(w, h)
    tab.show()
    QTest.qWait(300)
    panel = tab.panel
    for i in range(panel.side_tabs.count()):
        if panel.side_tabs.tabText(i) == a.tab:
            panel.side_tabs.setCurrentIndex(i)
    if a.add:
        rows = panel.snapshot()["suggestions"]
        name = rows[0][0] if a.add == "first" and rows else a.add
        done = []
        panel.refit_done.connect(done.append)
        b = panel.findChild(object, "add_%s" % name)
        if b is None:
            print("no suggestion %s" % name, file=sys.stderr)
            return 2
        b.click()
        t0 = time.time()
        while not done and time.time() - t0 < 60:
            QTest.qWait(100)
        print("refit: %s" % panel.fit_status_label.text())
    QTest.qWait(300)
    ok = tab.grab().save(a.out)
    print("saved %s" % a.out if ok else "cannot save %s" % a.out)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
