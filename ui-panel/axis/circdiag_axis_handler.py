"""qtvcp handler of circdiag's AXIS tab (circdiag_axis.ui beside it).

AXIS starts it through [DISPLAY]EMBED_TAB_COMMAND
    halcmd loadusr -Wn circdiag-panel qtvcp -c circdiag-panel -x {XID} /path/to/ui-panel/axis/circdiag_axis.ui
and, once the component is ready, runs [HAL]POSTGUI_HALFILE
(ui-panel/axis/circdiag_postgui.hal), which nets the analyser's pins to ours:

    circdiag-panel.ok              bit   in   <- circle-diag.ok (the production gate's verdict)
    circdiag-panel.result-ready    bit   in   <- circle-diag.result-ready
    circdiag-panel.fault-code      s32   in   <- circle-diag.fault-code
    circdiag-panel.circularity-um  float in   <- circle-diag.circularity-um
    circdiag-panel.run-test        bit   in   a rising edge runs the circle test (like the button)

The panel itself is circdiag_panel.CircDiagPanel (the same core as the
Probe Basic tab); the INI comes from $INI_FILE_NAME (LinuxCNC sets it).
"""
import os
import sys

import hal
from PyQt5.QtCore import QTimer

HERE = os.path.dirname(os.path.realpath(__file__))
PANEL_DIR = os.environ.get("CIRCDIAG_PANEL_PATH") or os.path.dirname(HERE)
if PANEL_DIR not in sys.path:
    sys.path.insert(0, PANEL_DIR)

from circdiag_panel.config import PanelConfig  # noqa: E402
from circdiag_panel.panel import CircDiagPanel  # noqa: E402

PIN_TYPES = {"ok": hal.HAL_BIT, "result-ready": hal.HAL_BIT, "fault-code": hal.HAL_S32,
             "circularity-um": hal.HAL_FLOAT, "run-test": hal.HAL_BIT}


class HandlerClass:
    def __init__(self, halcomp, widgets, paths):
        self.hal = halcomp
        self.w = widgets
        self.paths = paths
        self.pins = {}
        self.panel = None

    def initialized__(self):
        for name, kind in PIN_TYPES.items():
            self.pins[name] = self.hal.newpin(name, kind, hal.HAL_IN)
        self.prefix = self.hal.comp.getprefix()
        self.panel = CircDiagPanel(PanelConfig(), pin_reader=self.read_pins)
        self.w.panel_layout.addWidget(self.panel)
        # qtvcp reparents the window into AXIS's tab (-x XID) but never resizes it: follow the tab
        self.parent_xid = self._parent_xid()
        self.xdisplay = None
        if self.parent_xid:
            self.size_timer = QTimer(self.w)
            self.size_timer.timeout.connect(self.follow_parent_size)
            self.size_timer.start(500)

    @staticmethod
    def _parent_xid():
        argv = sys.argv
        for i, arg in enumerate(argv[:-1]):
            if arg == "-x":
                try:
                    return int(argv[i + 1], 0)
                except ValueError:
                    return None
        return None

    def follow_parent_size(self):
        try:
            if self.xdisplay is None:
                from Xlib import display
                from Xlib.xobject import drawable
                self.xdisplay = display.Display()
                self.xparent = drawable.Window(self.xdisplay.display, self.parent_xid, 0)
            g = self.xparent.get_geometry()
            if g.width > 50 and g.height > 50 and (g.width, g.height) != (self.w.width(), self.w.height()):
                self.w.setMinimumSize(0, 0)
                self.w.resize(g.width, g.height)
        except Exception:
            self.size_timer.stop()   # no Xlib or the tab is gone: keep the .ui size

    def read_pins(self):
        """The pins; while circdiag-panel.ok is not netted, the analyser's circle-diag.* pins
        themselves; None without either (then the files decide).

        gmoccapy starts an embedded tab without waiting for it and loads its
        POSTGUI_HALFILE at once, before the tab's pins exist: there the nets of
        circdiag_postgui.hal cannot be made, and the tab reads the analyser's pins."""
        try:
            if hal.pin_has_writer("%s.ok" % self.prefix):
                return {name: pin.get() for name, pin in self.pins.items()}
            if not hal.component_exists("circle-diag"):
                return None
            vals = {name: hal.get_value("circle-diag." + name) for name in PIN_TYPES if name != "run-test"}
            vals["run-test"] = self.pins["run-test"].get()
            return vals
        except Exception:
            return None


def get_handlers(halcomp, widgets, paths):
    return [HandlerClass(halcomp, widgets, paths)]
