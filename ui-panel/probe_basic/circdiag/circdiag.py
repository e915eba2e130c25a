"""circdiag circle test: a Probe Basic user tab.

Install: copy (or symlink) this folder into the folder named by
[DISPLAY]USER_TABS_PATH of the Probe Basic INI (e.g. `user_tabs/circdiag/`;
the trailing slash in the INI value matters). Probe Basic imports this file
and instantiates `UserTab()`; the tab title is the root widget's objectName.

The widget core is the `circdiag_panel` package (ui-panel/ in the source
tree, <prefix>/share/circdiag/ui-panel when installed); it is found through
$CIRCDIAG_PANEL_PATH, the source tree this file lives in (symlinks
followed), or the installed copy.

QtPyVCP is imported lazily and only for the HAL pins: without it (or without
HAL) the tab reads the analyser's pins with LinuxCNC's own `hal` module, and
without HAL at all the verdict comes from the results folder.
"""
import os
import sys

from PyQt5.QtWidgets import QVBoxLayout, QWidget

TAB_TITLE = "circle_test"   # Probe Basic shows objectName with '_' -> ' '


def _find_panel_package():
    here = os.path.dirname(os.path.realpath(__file__))
    cands = [os.environ.get("CIRCDIAG_PANEL_PATH", ""),
             os.path.dirname(os.path.dirname(here)),          # ui-panel/probe_basic/circdiag -> ui-panel
             os.path.join(sys.prefix, "share", "circdiag", "ui-panel"),
             "/usr/local/share/circdiag/ui-panel", "/usr/share/circdiag/ui-panel"]
    for c in cands:
        if c and os.path.isfile(os.path.join(c, "circdiag_panel", "panel.py")):
            if c not in sys.path:
                sys.path.insert(0, c)
            return c
    return None


def _make_pin_reader(prefix="circle-diag"):
    """A callable giving the analyser's pins, or None when HAL is not reachable.

    CIRCDIAG_PANEL_NO_HAL=1 turns the pins off (tests on a machine where
    another HAL instance runs must not read its pins)."""
    if os.environ.get("CIRCDIAG_PANEL_NO_HAL") == "1":
        return None
    try:
        import hal  # LinuxCNC's module (Debian python3-linuxcnc); QtPyVCP uses the same HAL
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
        if _find_panel_package() is None:
            from PyQt5.QtWidgets import QLabel
            lay.addWidget(QLabel("circdiag: the circdiag_panel package was not found "
                                 "(set CIRCDIAG_PANEL_PATH to circdiag's ui-panel folder)"))
            return
        from circdiag_panel.config import PanelConfig
        from circdiag_panel.panel import CircDiagPanel
        self.panel = CircDiagPanel(PanelConfig(), pin_reader=_make_pin_reader())
        lay.addWidget(self.panel)
