"""Drawing widgets of the panel: verdict indicator, polar plot, trend plot (PyQt5)."""
import math

import numpy as np
from PyQt5.QtCore import QPointF, QRectF, Qt
from PyQt5.QtGui import QColor, QFont, QPainter, QPainterPath, QPen
from PyQt5.QtWidgets import (QAbstractItemView, QFrame, QHeaderView, QLabel, QSizePolicy, QTableWidget, QVBoxLayout,
                             QWidget)

COLOURS = {
    "ccw_measured_um": QColor(30, 90, 220), "cw_measured_um": QColor(210, 40, 40),
    "ccw_model_um": QColor(20, 150, 40), "cw_model_um": QColor(20, 150, 40),
    "ccw_residual_um": QColor(120, 120, 255), "cw_residual_um": QColor(255, 130, 60),
}


def nice_step(value):
    """1, 2, 5 x 10^n at or above value."""
    if not (value > 0) or not math.isfinite(value):
        return 1.0
    e = 10 ** math.floor(math.log10(value))
    for m in (1, 2, 5, 10):
        if m * e >= value * 0.999:
            return m * e
    return 10 * e


class VerdictIndicator(QFrame):
    """Big OK / NOT OK / NO RESULT box with the reason underneath."""

    STYLES = {
        "ok": ("#1e8c2e", "white"), "not-ok": ("#c62828", "white"),
        "unknown": ("#777777", "white"), "testing": ("#d08a00", "black"),
    }

    def __init__(self, parent=None):
        super().__init__(parent)
        self.setObjectName("verdict_frame")
        self.state = "unknown"
        lay = QVBoxLayout(self)
        lay.setContentsMargins(6, 4, 6, 4)
        self.word_label = QLabel("NO RESULT")
        self.word_label.setObjectName("verdict_label")
        f = QFont()
        f.setPointSize(20)
        f.setBold(True)
        self.word_label.setFont(f)
        self.word_label.setAlignment(Qt.AlignCenter)
        self.reason_label = QLabel("")
        self.reason_label.setObjectName("verdict_reason_label")
        self.reason_label.setWordWrap(True)
        self.reason_label.setAlignment(Qt.AlignCenter)
        lay.addWidget(self.word_label)
        lay.addWidget(self.reason_label)
        self.setMinimumWidth(180)
        self.set_state("unknown", "NO RESULT", "")

    def set_state(self, state, word, reason):
        self.state = state
        bg, fg = self.STYLES.get(state, self.STYLES["unknown"])
        self.setStyleSheet("QFrame#verdict_frame { background: %s; border-radius: 6px; }"
                           " QLabel { color: %s; background: transparent; }" % (bg, fg))
        self.word_label.setText(word)
        self.reason_label.setText(reason)


class PolarPlot(QWidget):
    """Radial deviation about the nominal circle, magnified, with a µm scale.

    set_traces(traces, radius_mm): traces is trace.Traces (or None). Which
    series are drawn is `visible` (set of keys). The magnification and the
    ring spacing are chosen from the data and kept in `magnification` and
    `ring_um` (shown in the plot, read by tests).
    """

    def __init__(self, parent=None):
        super().__init__(parent)
        self.setObjectName("polar_plot")
        self.traces = None
        self.radius_mm = 0.0
        self.visible = {"ccw_measured_um", "cw_measured_um", "ccw_model_um", "cw_model_um",
                        "ccw_residual_um", "cw_residual_um"}
        self.magnification = None
        self.ring_um = None
        self.note = "no result"
        self.axes = ("x", "y")     # the plane's first (to the right) and second (up) axis
        self.arc = None            # (start_deg, length_deg) of a partial arc; None: the full circle
        self.geometry = None       # where the last paint put things (read by tests, in widget pixels)
        self.title = ""
        self.setMinimumSize(320, 320)
        self.setSizePolicy(QSizePolicy.Expanding, QSizePolicy.Expanding)

    def set_traces(self, traces, radius_mm, note="", axes=("x", "y"), arc=None, title=""):
        """arc: (start_deg, length_deg) of a partial test (test.start_deg, test.arc_deg); the traces,
        the nominal circle and the rings are drawn over it only, the rest of the circle is left open."""
        self.traces = traces
        self.radius_mm = float(radius_mm or 0.0)
        self.note = note
        self.axes = tuple(axes)
        self.arc = tuple(arc) if arc and 0 < arc[1] < 360 else None
        self.title = title
        self.update()

    def on_arc(self, deg):
        """True when the angle deg (from the first axis towards the second) lies on the test's arc."""
        if self.arc is None:
            return True
        return (deg - self.arc[0]) % 360.0 <= self.arc[1] + 1e-9

    def _ring(self, p, c, radius_px):
        """A ring of the plot: the whole circle, or the test's arc only (Qt's angles: 1/16 deg, CCW)."""
        if self.arc is None:
            p.drawEllipse(c, radius_px, radius_px)
        else:
            p.drawArc(QRectF(c.x() - radius_px, c.y() - radius_px, 2 * radius_px, 2 * radius_px),
                      int(round(self.arc[0] * 16)), int(round(self.arc[1] * 16)))

    def set_visible_series(self, key, on):
        (self.visible.add if on else self.visible.discard)(key)
        self.update()

    def drawn_keys(self):
        if self.traces is None:
            return []
        return [k for k in self.traces.series if k in self.visible and self.traces.has(k)]

    def paintEvent(self, _event):
        p = QPainter(self)
        p.setRenderHint(QPainter.Antialiasing)
        p.fillRect(self.rect(), QColor("white"))
        w, h = self.width(), self.height()
        half = min(w, h) / 2.0 - 18
        c = QPointF(w / 2.0, h / 2.0 + 6)
        keys = self.drawn_keys()
        p.setPen(QColor(60, 60, 60))
        compact = w < 330   # a series' small plots: shorter texts, the title first
        if self.title:
            p.drawText(QPointF(8, 14), self.title)
        if not keys or not (self.radius_mm > 0):
            self.magnification = self.ring_um = self.geometry = None
            p.drawText(self.rect(), Qt.AlignCenter, self.note or "no trace to draw")
            return
        peak_um = max(float(np.nanmax(np.abs(self.traces.series[k]))) for k in keys)
        self.ring_um = nice_step(max(peak_um, 0.05))
        r0_px = 0.62 * half                       # the nominal circle
        k_px_per_um = 0.33 * half / self.ring_um  # deviation scale
        true_px_per_um = r0_px / (self.radius_mm * 1000.0)
        self.magnification = k_px_per_um / true_px_per_um
        # rings and axes
        grid = QPen(QColor(200, 200, 200), 1)
        p.setPen(grid)
        for ring_px in (r0_px - self.ring_um * k_px_per_um, r0_px, r0_px + self.ring_um * k_px_per_um):
            self._ring(p, c, ring_px)
        # the residual is drawn about an inner reference circle, on the same µm scale
        r_inner_px = 0.2 * half
        if any("residual" in k for k in keys):
            p.setPen(QPen(QColor(200, 200, 200), 1, Qt.DashLine))
            self._ring(p, c, r_inner_px)
        p.drawLine(QPointF(c.x() - half, c.y()), QPointF(c.x() + half, c.y()))
        p.drawLine(QPointF(c.x(), c.y() - half), QPointF(c.x(), c.y() + half))
        if self.arc is not None:   # the arc's two ends, radial ticks across the rings
            p.setPen(QPen(QColor(120, 120, 120), 1, Qt.DashLine))
            for end in (self.arc[0], self.arc[0] + self.arc[1]):
                a = math.radians(end)
                for r1, r2 in ((r_inner_px * 0.5, r0_px + 1.4 * self.ring_um * k_px_per_um),):
                    p.drawLine(QPointF(c.x() + r1 * math.cos(a), c.y() - r1 * math.sin(a)),
                               QPointF(c.x() + r2 * math.cos(a), c.y() - r2 * math.sin(a)))
        p.setPen(QColor(90, 90, 90))
        first, second = (a.upper() for a in self.axes)
        p.drawText(QPointF(c.x() + half - 16, c.y() - 4), "+" + first)
        p.drawText(QPointF(c.x() + 4, c.y() - half + 10), "+" + second)
        self.geometry = {"centre_px": [c.x(), c.y()], "r0_px": r0_px, "r_inner_px": r_inner_px,
                         "px_per_um": k_px_per_um, "ring_um": self.ring_um, "arc": list(self.arc) if self.arc else None,
                         "axes": list(self.axes),
                         # the legend's row at the bottom (its coloured lines are not traces)
                         "legend_top_px": None if compact else h - 36}
        deg = self.traces.deg
        for key in keys:
            vals = self.traces.series[key]
            pen = QPen(COLOURS.get(key, QColor("black")), 1.6 if "measured" in key else 1.3)
            if "model" in key:
                pen.setStyle(Qt.DashLine)
            if "residual" in key:
                pen.setStyle(Qt.DotLine)
            p.setPen(pen)
            path = QPainterPath()
            started = False
            order = np.argsort(deg)
            if self.arc is not None:   # from the arc's start to its end, never closed over the rest
                order = sorted(order, key=lambda i: (deg[i] - self.arc[0]) % 360.0)
                ring = list(order)
            else:
                ring = list(order) + [order[0]]
            for i in ring:
                v = vals[i]
                if not math.isfinite(v) or not self.on_arc(deg[i]):
                    started = False
                    continue
                rr = max(0.0, (r_inner_px if "residual" in key else r0_px) + v * k_px_per_um)
                a = math.radians(deg[i])
                pt = QPointF(c.x() + rr * math.cos(a), c.y() - rr * math.sin(a))
                if started:
                    path.lineTo(pt)
                else:
                    path.moveTo(pt)
                    started = True
            p.drawPath(path)
        # scale bar and legend
        p.setPen(QPen(QColor(0, 0, 0), 2))
        bar_px = self.ring_um * k_px_per_um
        y = h - 10
        p.drawLine(QPointF(8, y), QPointF(8 + bar_px, y))
        p.setPen(QColor(0, 0, 0))
        if compact:
            p.drawText(QPointF(12 + bar_px, y + 4), "%g µm" % self.ring_um)
            p.drawText(QPointF(8, 28), "×%.0f  %s" % (self.magnification, first + second))
        else:
            p.drawText(QPointF(12 + bar_px, y + 4), "%g µm  (rings at nominal ± %g µm)" % (self.ring_um,
                                                                                          self.ring_um))
            p.drawText(QPointF(8, 28 if self.title else 14), "magnification ×%.0f   R %g mm   %s%s" % (
                self.magnification, self.radius_mm, first + second,
                "   arc %.0f° from %.0f° (partial)" % (self.arc[1], self.arc[0]) if self.arc else ""))
        x = 8
        names = {"ccw_measured_um": "CCW", "cw_measured_um": "CW", "ccw_model_um": "model",
                 "ccw_residual_um": "residual (inner circle)"}
        for key in ("ccw_measured_um", "cw_measured_um", "ccw_model_um", "ccw_residual_um"):
            if key not in keys or compact:
                continue
            p.setPen(QPen(COLOURS[key], 3))
            p.drawLine(QPointF(x, h - 30), QPointF(x + 14, h - 30))
            p.setPen(QColor(0, 0, 0))
            p.drawText(QPointF(x + 17, h - 26), names[key])
            x += 24 + p.fontMetrics().width(names[key])


class TrendPlot(QWidget):
    """Line plot of a few series over the tests (x = test index, oldest left)."""

    PALETTE = [QColor(0, 0, 0), QColor(30, 90, 220), QColor(210, 40, 40), QColor(20, 150, 40), QColor(150, 60, 170)]

    def __init__(self, parent=None):
        super().__init__(parent)
        self.setObjectName("trend_plot")
        self.series = []  # [(label, [value or None, ...])]
        self.x_labels = ("", "")
        self.setMinimumSize(300, 160)

    def set_series(self, series, x_labels=("", "")):
        self.series = series
        self.x_labels = x_labels
        self.update()

    def paintEvent(self, _event):
        p = QPainter(self)
        p.setRenderHint(QPainter.Antialiasing)
        p.fillRect(self.rect(), QColor("white"))
        n = max((len(v) for _, v in self.series), default=0)
        if n == 0:
            p.drawText(self.rect(), Qt.AlignCenter, "no tests in the results folder")
            return
        vals = [x for _, v in self.series for x in v if x is not None and math.isfinite(x)]
        lo, hi = (min(vals), max(vals)) if vals else (0.0, 1.0)
        lo = min(lo, 0.0)
        if hi - lo < 1e-9:
            hi = lo + 1.0
        left, right, top, bottom = 46, self.width() - 8, 22, self.height() - 22
        p.setPen(QColor(200, 200, 200))
        p.drawRect(QRectF(left, top, right - left, bottom - top))
        p.setPen(QColor(0, 0, 0))
        p.drawText(QPointF(2, top + 8), "%.3g" % hi)
        p.drawText(QPointF(2, bottom), "%.3g" % lo)
        p.drawText(QPointF(left, self.height() - 6), self.x_labels[0])
        fm = p.fontMetrics()
        p.drawText(QPointF(right - fm.width(self.x_labels[1]), self.height() - 6), self.x_labels[1])

        def xy(i, v):
            x = left + (right - left) * (i / max(1, n - 1) if n > 1 else 0.5)
            y = bottom - (bottom - top) * (v - lo) / (hi - lo)
            return QPointF(x, y)
        lx = left
        for si, (label, v) in enumerate(self.series):
            col = self.PALETTE[si % len(self.PALETTE)]
            p.setPen(QPen(col, 1.8))
            prev = None
            for i, val in enumerate(v):
                if val is None or not math.isfinite(val):
                    prev = None
                    continue
                pt = xy(i, val)
                if prev is not None:
                    p.drawLine(prev, pt)
                p.drawEllipse(pt, 2.5, 2.5)
                prev = pt
            p.drawText(QPointF(lx, 14), label)
            lx += fm.width(label) + 14


class PathPreview(QWidget):
    """The planned circle test in machine coordinates (machine.Plan), in the test plane's first (right)
    and second (up) axis: feeds solid, rapids dashed, the present position, and the soft limits of those
    axes ([AXIS_<a>]/[AXIS_<b>]) that lie in view, in red."""

    def __init__(self, parent=None):
        super().__init__(parent)
        self.setObjectName("path_preview")
        self.plan = None
        self.limits = (None, None)   # ((xmin, xmax) or None, (ymin, ymax) or None)
        self.setMinimumSize(220, 220)
        self.setSizePolicy(QSizePolicy.Expanding, QSizePolicy.Expanding)

    def set_plan(self, plan, limits):
        self.plan = plan
        self.limits = limits
        self.update()

    def paintEvent(self, _event):
        p = QPainter(self)
        p.setRenderHint(QPainter.Antialiasing)
        p.fillRect(self.rect(), QColor("white"))
        plan = self.plan
        bb = plan.bbox_machine() if plan is not None else None
        if bb is None:
            p.setPen(QColor("#666"))
            p.drawText(self.rect(), Qt.AlignCenter | Qt.TextWordWrap,
                       (plan.problem if plan is not None and plan.problem else "no path to preview"))
            return
        span = max(bb[2] - bb[0], bb[3] - bb[1], 1e-3)
        mx, my = (bb[0] + bb[2]) / 2.0, (bb[1] + bb[3]) / 2.0
        view = span * 0.65   # half of the shown square, in mm
        w, h = self.width(), self.height()
        scale = (min(w, h) - 30) / (2.0 * view)
        c = QPointF(w / 2.0, h / 2.0 + 6)

        def to_px(x, y):
            return QPointF(c.x() + (x - mx) * scale, c.y() - (y - my) * scale)
        # soft limits in view
        p.setPen(QPen(QColor("#c62828"), 2))
        lx, ly = self.limits
        for i, lim in enumerate((lx, ly)):
            if not lim:
                continue
            for v in lim:
                centre = mx if i == 0 else my
                if abs(v - centre) <= view:
                    if i == 0:
                        p.drawLine(to_px(v, my - view), to_px(v, my + view))
                    else:
                        p.drawLine(to_px(mx - view, v), to_px(mx + view, v))
        for kind, pts in plan.machine_segments:
            pen = QPen(QColor("#1565c0") if kind == "feed" else QColor("#888"), 1.5)
            if kind == "rapid":
                pen.setStyle(Qt.DashLine)
            p.setPen(pen)
            path = QPainterPath(to_px(*pts[0]))
            for q in pts[1:]:
                path.lineTo(to_px(*q))
            p.drawPath(path)
        if plan.machine_segments:
            p.setPen(QPen(QColor("black"), 1))
            p.setBrush(QColor("black"))
            p.drawEllipse(to_px(*plan.machine_segments[0][1][0]), 3, 3)
        p.setPen(QColor("#333"))
        ok = plan.problem is None
        a, b = (c.upper() for c in getattr(plan, "axes", ("x", "y")))
        p.drawText(6, 14, "%s R %g F %g about %s %s%g %s%g — machine %s %.1f..%.1f %s %.1f..%.1f" % (
            getattr(plan, "plane", "XY"), plan.r, plan.f, plan.coordinates, a, plan.cx, b, plan.cy,
            a, bb[0], bb[2], b, bb[1], bb[3]))
        p.setPen(QColor("#1e6e2e") if ok else QColor("#c62828"))
        p.drawText(6, h - 6, ("inside the soft limits (margin %.1f mm)" % plan.margin_mm
                              if ok and plan.margin_mm is not None else
                              "inside the soft limits" if ok else plan.problem))


def read_only_table(name, headers):
    """A table of results the user reads (not edits): columns sized to their contents, the last one
    stretched, no row numbers."""
    t = QTableWidget(0, len(headers))
    t.setObjectName(name)
    t.setHorizontalHeaderLabels(headers)
    t.setEditTriggers(QAbstractItemView.NoEditTriggers)
    t.verticalHeader().setVisible(False)
    t.horizontalHeader().setSectionResizeMode(QHeaderView.ResizeToContents)
    t.horizontalHeader().setStretchLastSection(True)
    return t
