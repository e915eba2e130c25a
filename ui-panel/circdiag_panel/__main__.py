"""Standalone panel: /usr/bin/python3 -m circdiag_panel [--results DIR] [--ini FILE] [--screenshot PNG]

With --screenshot it renders once (after the result is shown) into PNG and exits:
useful under QT_QPA_PLATFORM=offscreen.
"""
import argparse
import sys

from PyQt5.QtCore import QTimer
from PyQt5.QtWidgets import QApplication


def main():
    p = argparse.ArgumentParser(description="circdiag circle test panel")
    p.add_argument("--results", help="results folder (default: [CIRCDIAG]RESULTS of the INI)")
    p.add_argument("--ini", help="LinuxCNC INI file (default: $INI_FILE_NAME)")
    p.add_argument("--circdiag", help="the circdiag program (default: found)")
    p.add_argument("--max-age-s", type=float)
    p.add_argument("--screenshot", help="render into this PNG and exit")
    p.add_argument("--tab", default="Result", help="side tab to show (Result, Model, Run test, History)")
    p.add_argument("--plot-tab", default="Polar plot", help="plot tab to show (Polar plot, circdiag plot, Series)")
    p.add_argument("--size", default="1280x820")
    a = p.parse_args()
    app = QApplication(sys.argv[:1])
    from .config import PanelConfig
    from .panel import CircDiagPanel
    w = CircDiagPanel(PanelConfig(ini_path=a.ini, results=a.results, circdiag_bin=a.circdiag,
                                  max_age_s=a.max_age_s))
    w.setWindowTitle("circdiag circle test")
    try:
        width, height = [int(v) for v in a.size.split("x")]
    except ValueError:
        width, height = 1280, 820
    w.resize(width, height)
    for i in range(w.side_tabs.count()):
        if w.side_tabs.tabText(i) == a.tab:
            w.side_tabs.setCurrentIndex(i)
    for i in range(w.plot_tabs.count()):
        if w.plot_tabs.tabText(i) == a.plot_tab:
            w.plot_tabs.setCurrentIndex(i)
    w.show()
    if a.screenshot:
        def shoot():
            ok = w.grab().save(a.screenshot)
            app.exit(0 if ok else 1)
        QTimer.singleShot(500, shoot)
    return app.exec_()


if __name__ == "__main__":
    sys.exit(main())
