"""The History tab's trend from the history database (docs/fleet.md).

One effect of this machine over time as `circdiag history trend --json` gives
it: the values, the robust line, the tolerance line and the predicted
crossing with its uncertainty. The database is [CIRCDIAG]HISTORY_DB (a
plant's `postgresql://...`, read only), else `history.db` in the results
folder, which the panel keeps up to date with `circdiag history ingest`
(idempotent: each result is stored once).

    view, message = load_trend(config, "backlash_x")   # no Qt
    geometry = plot_geometry(view, width, height)       # no Qt: what the plot draws
    HistoryTrend(config)                                # the widget: effect chooser, plot, one line of text
"""
import calendar
import datetime
import json
import math
import subprocess

from PyQt5.QtCore import QPointF, QRectF, Qt
from PyQt5.QtGui import QColor, QPainter, QPen
from PyQt5.QtWidgets import QComboBox, QHBoxLayout, QLabel, QVBoxLayout, QWidget

from . import effects as E

DAY_S = 86400.0
TIMEOUT_S = 20


def effect_names():
    """circularity (ISO 230-4's G), then the library's effects that a limit can bound (not the
    circle's own terms), each followed by its other names in a series result (squareness_xy,
    _zx, _yz: a series' joint values, docs/fleet.md "Series"); only circularity while the
    catalogue could not be read."""
    names = ["circularity"]
    for e in E.EFFECTS:
        if e in E.CIRCLE_TERMS:
            continue
        names.append(e)
        names += [j for j in E.SERIES_NAMES.get(e, ()) if j not in names and j not in E.EFFECTS]
    return names


def iso_to_unix(text):
    """'2026-03-01T08:00:00Z' or '2026-03-01' as Unix seconds; None if neither."""
    for fmt in ("%Y-%m-%dT%H:%M:%SZ", "%Y-%m-%d"):
        try:
            return float(calendar.timegm(datetime.datetime.strptime(text, fmt).timetuple()))
        except (TypeError, ValueError):
            pass
    return None


class TrendView:
    """`history trend --json` as numbers: points [(unix_s, value)], the line, limit, crossing."""

    def __init__(self, answer):
        self.machine = answer.get("machine", "")
        self.effect = answer.get("effect", "")
        self.param = answer.get("param", "")
        self.unit = answer.get("unit", "")
        self.points = []
        for p in answer.get("values") or []:
            t, v = iso_to_unix(p.get("time")), p.get("value")
            if t is not None and isinstance(v, (int, float)) and math.isfinite(v):
                self.points.append((t, float(v)))
        self.slope_per_day = answer.get("slope_per_day")
        self.slope_u = answer.get("slope_u")
        self.level = answer.get("level")
        self.level_time_s = iso_to_unix(answer.get("level_time"))
        self.fitted = self.slope_per_day is not None and self.level is not None and self.level_time_s is not None
        self.significant = bool(answer.get("significant"))
        self.limit = answer.get("limit")
        self.crossing_s = iso_to_unix(answer.get("crossing")) if answer.get("crossing") else None
        self.crossing_u_days = answer.get("crossing_u_days")

    def line_at(self, t_s):
        return self.level + self.slope_per_day * (t_s - self.level_time_s) / DAY_S

    def summary(self):
        name = "%s.%s" % (self.effect, self.param)
        if not self.fitted:
            return "%s: %d tests, too few for a trend" % (name, len(self.points))
        text = "%s: %s %.3g ± %.2g %s/day" % (name, "trend" if self.significant else "no significant trend",
                                              self.slope_per_day, self.slope_u or 0, self.unit)
        if self.limit:
            if self.crossing_s is not None:
                text += "; limit %.3g %s crossed %s ± %.0f days" % (
                    self.limit, self.unit, datetime.datetime.utcfromtimestamp(self.crossing_s).strftime("%Y-%m-%d"),
                    self.crossing_u_days or 0)
            else:
                text += "; limit %.3g %s: no predicted crossing" % (self.limit, self.unit)
        return text


def history_db(config):
    """(database URL, True when it is the results folder's own file the panel ingests into)."""
    url = config.value("CIRCDIAG", "HISTORY_DB", "") or ""
    if url:
        return url, False
    return ("sqlite://" + config.results.rstrip("/") + "/history.db", True) if config.results else ("", False)


def machine_name(config):
    return config.value("CIRCDIAG", "MACHINE_NAME", "") or "unknown"  # the history's name for an unnamed machine


def load_trend(config, effect):
    """(TrendView or None, one line for the operator)."""
    binary = config.circdiag_bin
    url, local = history_db(config)
    if not binary:
        return None, "no circdiag program found"
    if not url:
        return None, "no results folder and no [CIRCDIAG]HISTORY_DB"
    machine = machine_name(config)

    def run(args):
        try:
            p = subprocess.run([binary, "history"] + args, capture_output=True, text=True, timeout=TIMEOUT_S)
        except (OSError, subprocess.TimeoutExpired) as e:
            return None, "circdiag history: %s" % e
        return p, (p.stderr.strip().splitlines() or [""])[-1]

    if local:
        p, err = run(["ingest", config.results, "--db", url, "--machine", machine])
        if p is None or p.returncode not in (0, 2):  # 2: some unreadable files, the rest stored
            return None, err
    args = ["trend", "--db", url, "--machine", machine, "--effect", effect, "--json"]
    if config.ini_path:
        args += ["--ini", config.ini_path]  # [CIRCDIAG]EFFECT_MAX: the tolerance line
    p, err = run(args)
    if p is None or p.returncode != 0:
        return None, err or "circdiag history trend failed"
    try:
        view = TrendView(json.loads(p.stdout))
    except (ValueError, AttributeError):
        return None, "circdiag history trend: unreadable answer"
    return view, view.summary()


def plot_geometry(view, width, height):
    """What the plot draws, in pixels: {"points": [(x, y)], "line": ((x0, y0), (x1, y1)) or None,
    "limit_y": y or None, "crossing_x": x or None, "crossing_band": (x0, x1) or None,
    "t_range": (t0, t1), "v_range": (lo, hi)}. The time axis reaches the crossing when one is predicted
    (at most 3 times the tests' span ahead); the value axis includes 0 and the limit."""
    left, right, top, bottom = 50.0, width - 10.0, 24.0, height - 24.0
    ts = [t for t, _ in view.points]
    vs = [v for _, v in view.points]
    if not ts:
        return {"points": [], "line": None, "limit_y": None, "crossing_x": None, "crossing_band": None,
                "t_range": (0, 1), "v_range": (0, 1)}
    t0, t1 = min(ts), max(ts)
    span = max(t1 - t0, DAY_S)
    if view.crossing_s is not None:
        t1 = max(t1, min(view.crossing_s + 2 * (view.crossing_u_days or 0) * DAY_S, t0 + 4 * span))
    if t1 - t0 < DAY_S:
        t1 = t0 + DAY_S
    lo, hi = min(vs + [0.0]), max(vs + [0.0])
    if view.limit:
        hi = max(hi, view.limit)
    if view.fitted:  # the line's ends, within reason (a steep line beyond the limit is cut off)
        ends = [view.line_at(t0), view.line_at(t1)]
        reach = 2 * max(abs(lo), abs(hi), 1e-9)
        lo, hi = min([lo] + [e for e in ends if e >= -reach]), max([hi] + [e for e in ends if e <= reach])
    pad = 0.05 * (hi - lo or 1.0)
    lo, hi = lo - pad, hi + pad

    def x(t):
        return left + (right - left) * (t - t0) / (t1 - t0)

    def y(v):
        return bottom - (bottom - top) * (v - lo) / (hi - lo)

    line = ((x(t0), y(view.line_at(t0))), (x(t1), y(view.line_at(t1)))) if view.fitted else None
    crossing_x = band = None
    if view.crossing_s is not None:
        crossing_x = x(view.crossing_s)
        u = (view.crossing_u_days or 0) * DAY_S
        band = (max(left, x(view.crossing_s - u)), min(right, x(view.crossing_s + u)))
    return {"points": [(x(t), y(v)) for t, v in view.points], "line": line,
            "limit_y": y(view.limit) if view.limit else None, "crossing_x": crossing_x, "crossing_band": band,
            "t_range": (t0, t1), "v_range": (lo, hi), "frame": (left, top, right, bottom)}


class HistoryTrendPlot(QWidget):
    def __init__(self, parent=None):
        super().__init__(parent)
        self.setObjectName("history_trend_plot")
        self.view = None
        self.setMinimumSize(300, 180)

    def set_view(self, view):
        self.view = view
        self.update()

    def paintEvent(self, _event):
        p = QPainter(self)
        p.setRenderHint(QPainter.Antialiasing)
        p.fillRect(self.rect(), QColor("white"))
        if self.view is None or not self.view.points:
            p.drawText(self.rect(), Qt.AlignCenter, "no values in the history database")
            return
        g = plot_geometry(self.view, self.width(), self.height())
        left, top, right, bottom = g["frame"]
        p.setPen(QColor(200, 200, 200))
        p.drawRect(QRectF(left, top, right - left, bottom - top))
        p.setPen(QColor(0, 0, 0))
        lo, hi = g["v_range"]
        p.drawText(QPointF(2, top + 8), "%.3g" % hi)
        p.drawText(QPointF(2, bottom), "%.3g" % lo)
        day = lambda t: datetime.datetime.utcfromtimestamp(t).strftime("%Y-%m-%d")  # noqa: E731
        p.drawText(QPointF(left, self.height() - 6), day(g["t_range"][0]))
        end = day(g["t_range"][1])
        p.drawText(QPointF(right - p.fontMetrics().width(end), self.height() - 6), end)
        p.drawText(QPointF(left, 14), "%s.%s (%s), %s" % (self.view.effect, self.view.param, self.view.unit,
                                                          self.view.machine))
        if g["crossing_band"]:
            x0, x1 = g["crossing_band"]
            p.fillRect(QRectF(x0, top, max(x1 - x0, 1.0), bottom - top), QColor(255, 205, 205))
        if g["limit_y"] is not None:
            p.setPen(QPen(QColor(200, 30, 30), 1.5, Qt.DashLine))
            p.drawLine(QPointF(left, g["limit_y"]), QPointF(right, g["limit_y"]))
        p.setPen(QPen(QColor(30, 90, 220), 1.2))
        for pt in g["points"]:
            p.drawEllipse(QPointF(*pt), 2.5, 2.5)
        if g["line"]:
            p.setPen(QPen(QColor(20, 150, 40) if self.view.significant else QColor(120, 120, 120), 2.0))
            p.drawLine(QPointF(*g["line"][0]), QPointF(*g["line"][1]))
        if g["crossing_x"] is not None:
            p.setPen(QPen(QColor(200, 30, 30), 2.0))
            p.drawLine(QPointF(g["crossing_x"], top), QPointF(g["crossing_x"], bottom))


class HistoryTrend(QWidget):
    """Effect chooser, the plot and one line of text; `refresh()` after every new result."""

    def __init__(self, config, parent=None):
        super().__init__(parent)
        self.setObjectName("history_trend")
        self.config = config
        self.view = None
        v = QVBoxLayout(self)
        v.setContentsMargins(0, 0, 0, 0)
        row = QHBoxLayout()
        row.addWidget(QLabel("Trend in the history database:"))
        self.effect_box = QComboBox()
        self.effect_box.setObjectName("history_effect")
        self.effect_box.addItems(effect_names())
        self.effect_box.currentTextChanged.connect(lambda _t: self.refresh())
        row.addWidget(self.effect_box, 1)
        v.addLayout(row)
        self.plot = HistoryTrendPlot()
        v.addWidget(self.plot, 1)
        self.text_label = QLabel("")
        self.text_label.setObjectName("history_trend_text")
        self.text_label.setWordWrap(True)
        v.addWidget(self.text_label)

    def refresh(self):
        self.view, message = load_trend(self.config, self.effect_box.currentText())
        self.plot.set_view(self.view)
        self.text_label.setText(message)

    def snapshot(self):
        """What the operator sees, as numbers (the panel's snapshot "history_trend")."""
        v = self.view
        return {"effect": self.effect_box.currentText(), "text": self.text_label.text(),
                "points": len(v.points) if v else 0, "slope_per_day": v.slope_per_day if v else None,
                "limit": v.limit if v else None, "crossing_s": v.crossing_s if v else None}
