#!/usr/bin/python3
"""The Probe Basic tab's two failure paths, offscreen (beside the real Probe Basic test,
panel_probe_basic_tab, which shows the tab working in the real GUI):

 1. a tab COPIED into a user-tabs folder with no way to its package (no
    $CIRCDIAG_PANEL_PATH, no [CIRCDIAG]PANEL_PATH, no ANALYSER, not a symlink):
    UserTab() returns, the tab says where it looked, and it does not import a
    circdiag_panel from elsewhere (e.g. an old copy in /usr/local);
 2. a symlinked tab finds the tree it points into;
 3. an exception while the panel is built (a circdiag_panel whose panel.py
    raises): UserTab() returns and shows the traceback inside the tab, instead
    of bringing Probe Basic down (Probe Basic 0.6.8 catches nothing a user
    tab raises, probe_basic.py load_user_tabs).

The tab is loaded as Probe Basic 0.6.8 loads it: importlib under the module
name "user_tab.<folder>.<path>", then UserTab().
"""
import importlib.util
import os
import shutil
import sys
import tempfile

os.environ["QT_QPA_PLATFORM"] = "offscreen"
os.environ["CIRCDIAG_PANEL_NO_HAL"] = "1"
from PyQt5.QtWidgets import QApplication, QLabel  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
TAB = os.path.join(os.path.dirname(os.path.dirname(HERE)), "ui-panel", "probe_basic", "circdiag")
FAILS = []


def check(cond, what):
    print("%s: %s" % ("PASS" if cond else "FAIL", what), flush=True)
    if not cond:
        FAILS.append(what)


def load_tab(user_tabs, n):
    path = os.path.join(user_tabs, "circdiag", "circdiag.py")
    name = "user_tab.user_tabs.%d.%s" % (n, user_tabs)
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod.UserTab()


def problem_text(tab):
    lab = tab.findChild(QLabel, "circdiag_problem")
    return lab.text() if lab is not None else ""


def main():
    app = QApplication(["probe_basic"])
    work = tempfile.mkdtemp(prefix="circdiag-pb-loader-")
    try:
        cfg = os.path.join(work, "config")
        shutil.copytree(TAB, os.path.join(cfg, "user_tabs", "circdiag"), ignore=shutil.ignore_patterns("__pycache__"))
        ini = os.path.join(cfg, "probe_basic.ini")
        with open(ini, "w") as f:
            f.write("[DISPLAY]\nDISPLAY = probe_basic\nUSER_TABS_PATH = user_tabs/\n[CIRCDIAG]\nRESULTS = r\n")
        os.environ["INI_FILE_NAME"] = ini
        os.environ.pop("CIRCDIAG_PANEL_PATH", None)
        before = set(m for m in sys.modules if m.startswith("circdiag_panel"))
        tab = load_tab(os.path.join(cfg, "user_tabs"), 1)
        text = problem_text(tab)
        check(tab.panel is None and "was not found" in text, "a copied tab without PANEL_PATH says so in the tab")
        check("PANEL_PATH" in text and cfg in text, "it names where it looked and the INI key to set")
        check(not (set(m for m in sys.modules if m.startswith("circdiag_panel")) - before),
              "no circdiag_panel imported from anywhere else")

        # a SYMLINKED tab (e.g. to the installed /usr/share/circdiag/ui-panel/probe_basic/circdiag)
        # finds the tree it points into, with no INI key
        linked = os.path.join(work, "linked", "user_tabs")
        os.makedirs(linked)
        os.symlink(TAB, os.path.join(linked, "circdiag"))
        tab = load_tab(linked, 3)
        want = os.path.join(os.path.dirname(os.path.dirname(TAB)), "circdiag_panel") + os.sep
        got = os.path.abspath(sys.modules["circdiag_panel.panel"].__file__) if tab.panel is not None else ""
        check(got.startswith(want), "a symlinked tab uses the package of the tree it points into (%s)" % got)
        for m in [m for m in sys.modules if m.startswith("circdiag_panel")]:
            del sys.modules[m]

        broken = os.path.join(work, "broken", "circdiag_panel")
        os.makedirs(broken)
        open(os.path.join(broken, "__init__.py"), "w").close()
        with open(os.path.join(broken, "config.py"), "w") as f:
            f.write("class PanelConfig:\n    pass\n")
        with open(os.path.join(broken, "panel.py"), "w") as f:
            f.write("class CircDiagPanel:\n    def __init__(self, *a, **k):\n"
                    "        raise ValueError('broken on purpose')\n")
        with open(ini, "a") as f:
            f.write("PANEL_PATH = ../broken\n")
        tab = load_tab(os.path.join(cfg, "user_tabs"), 2)
        text = problem_text(tab)
        check(tab.panel is None and "ValueError: broken on purpose" in text and "Traceback" in text,
              "an exception in UserTab() is shown inside the tab (%r)" % text[-80:])
        check(tab.objectName() == "circle_test", "the tab is still added as 'circle test'")
    finally:
        shutil.rmtree(work, ignore_errors=True)
    app.processEvents()
    print("all checks passed" if not FAILS else "%d checks failed" % len(FAILS))
    return 1 if FAILS else 0


if __name__ == "__main__":
    sys.exit(main())
