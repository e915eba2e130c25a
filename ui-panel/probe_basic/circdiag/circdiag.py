"""circdiag circle test: a Probe Basic user tab.

Install: copy (or symlink) this folder into the folder named by
[DISPLAY]USER_TABS_PATH of the Probe Basic INI (e.g. `user_tabs/circdiag/`;
the trailing slash in the INI value matters). Probe Basic imports this file
and instantiates `UserTab()`; the tab title is the root widget's objectName.

The widget core is the `circdiag_panel` package (ui-panel/ in the source
tree, <prefix>/share/circdiag/ui-panel when installed). It is looked for,
in this order, in $CIRCDIAG_PANEL_PATH, the INI's [CIRCDIAG]PANEL_PATH
($INI_FILE_NAME, relative to the INI's folder), the source tree this file
lives in (a symlinked tab), and beside the analyser of [CIRCDIAG]ANALYSER
(<prefix>/bin/circle_diag -> <prefix>/share/circdiag/ui-panel). A copied tab
does not fall back to whatever happens to be installed elsewhere: without
one of these it says in the tab where it looked.

Probe Basic catches nothing a user tab raises (an exception in UserTab()
brings its whole window down): everything that can fail here is caught and
shown inside the tab instead.
"""
import os
import sys
import traceback

from PyQt5.QtWidgets import QLabel, QVBoxLayout, QWidget

TAB_TITLE = "circle_test"   # Probe Basic shows objectName with '_' -> ' '


def _ini_value(section, key):
    """[section]key of $INI_FILE_NAME (LinuxCNC's IniFile; a plain read when it is missing)."""
    ini = os.environ.get("INI_FILE_NAME", "")
    if not ini or not os.path.isfile(ini):
        return None, ini
    try:
        import linuxcnc
        return linuxcnc.ini(ini).find(section, key), ini
    except Exception:
        pass
    cur = None
    with open(ini, errors="replace") as f:
        for ln in f:
            t = ln.strip()
            if t.startswith("[") and t.endswith("]"):
                cur = t[1:-1]
            elif cur == section and "=" in t and t.split("=", 1)[0].strip() == key:
                return t.split("=", 1)[1].strip(), ini
    return None, ini


def panel_candidates():
    """[(folder, where it came from)] in the order they are tried."""
    here = os.path.dirname(os.path.realpath(__file__))
    out = []
    env = os.environ.get("CIRCDIAG_PANEL_PATH", "")
    if env:
        out.append((env, "$CIRCDIAG_PANEL_PATH"))
    v, ini = _ini_value("CIRCDIAG", "PANEL_PATH")
    if v:
        out.append((os.path.join(os.path.dirname(ini), os.path.expanduser(v)), "[CIRCDIAG]PANEL_PATH of %s" % ini))
    out.append((os.path.dirname(os.path.dirname(here)), "the source tree of %s" % here))
    v, ini = _ini_value("CIRCDIAG", "ANALYSER")
    if v:
        prefix = os.path.dirname(os.path.dirname(os.path.realpath(os.path.join(os.path.dirname(ini), v))))
        out.append((os.path.join(prefix, "share", "circdiag", "ui-panel"), "beside [CIRCDIAG]ANALYSER %s" % v))
    return out


def _find_panel_package():
    """(folder, how it was found, [places looked at])."""
    tried = []
    for c, why in panel_candidates():
        c = os.path.abspath(c)
        if os.path.isfile(os.path.join(c, "circdiag_panel", "panel.py")):
            if c in sys.path:  # first, so that no other circdiag_panel on sys.path is imported instead
                sys.path.remove(c)
            sys.path.insert(0, c)
            return c, why, tried
        tried.append("%s (%s)" % (c, why))
    return None, None, tried


def _make_pin_reader(prefix="circle-diag"):
    """A callable giving the analyser's pins, or None when HAL is not reachable.

    CIRCDIAG_PANEL_NO_HAL=1 turns the pins off (tests on a machine where
    another HAL instance runs must not read its pins)."""
    if os.environ.get("CIRCDIAG_PANEL_NO_HAL") == "1":
        return None
    try:
        import hal  # LinuxCNC's module (Debian python3-linuxcnc); QtPyVCP has a HAL component in this process
    except Exception:
        return None

    names = {"ok": prefix + ".ok", "result-ready": prefix + ".result-ready",
             "fault-code": prefix + ".fault-code", "circularity-um": prefix + ".circularity-um"}

    def read():
        try:
            return {k: hal.get_value(n) for k, n in names.items()}
        except Exception:
            return None
    return read if read() is not None else None


class UserTab(QWidget):
    def __init__(self, parent=None):
        super().__init__(parent)
        self.setObjectName(TAB_TITLE)
        lay = QVBoxLayout(self)
        lay.setContentsMargins(0, 0, 0, 0)
        self.panel = None
        self.panel_path = None
        self.problem = None
        try:
            self.panel_path, how, tried = _find_panel_package()
            if self.panel_path is None:
                self.problem = ("circdiag: the panel's code (the circdiag_panel package) was not found. Looked in:\n  "
                                + "\n  ".join(tried) + "\nSet [CIRCDIAG]PANEL_PATH in the INI to circdiag's "
                                "ui-panel folder (or $CIRCDIAG_PANEL_PATH).")
            else:
                from circdiag_panel.config import PanelConfig
                from circdiag_panel.panel import CircDiagPanel
                self.panel = CircDiagPanel(PanelConfig(), pin_reader=_make_pin_reader())
                self.panel.setToolTip("circdiag panel from %s (%s)" % (self.panel_path, how))
                lay.addWidget(self.panel)
        except Exception:
            self.panel = None
            self.problem = "circdiag: the circle test tab failed to start; Probe Basic goes on without it.\n\n" \
                + traceback.format_exc()
        if self.problem:
            print(self.problem, file=sys.stderr)
            msg = QLabel(self.problem)
            msg.setObjectName("circdiag_problem")
            msg.setWordWrap(True)
            msg.setStyleSheet("color: #c62828; background: white; font-size: 14px; padding: 12px")
            lay.addWidget(msg)
