"""The series view: a test series fitted jointly (`circdiag series --json`, the results folder's
latest-series.json): one polar plot per test side by side, the joint model with its standard
uncertainties (params_u), and the inconsistencies between the tests (PyQt5)."""
import math
import os

from PyQt5.QtCore import Qt
from PyQt5.QtWidgets import (QHBoxLayout, QLabel, QScrollArea, QSplitter,
                             QTableWidgetItem, QVBoxLayout, QWidget)

from . import effects as E
from . import results as R
from . import trace as T
from .widgets import PolarPlot, read_only_table

SERIES_FILE = "latest-series.json"
DASH = "—"


def check_series(data):
    """None when `data` looks like `circdiag series --json`, else what is wrong."""
    model = data.get("model")
    if not isinstance(model, dict) or not isinstance(model.get("effects"), list):
        return "not a circdiag series (model.effects is not a list)"
    if not isinstance(data.get("tests"), list) or not data["tests"]:
        return "not a circdiag series (no tests)"
    if not all(isinstance(t, dict) for t in data["tests"]):
        return "not a circdiag series (a test is not an object)"
    return None


def read_series(folder):
    """(data, problem, path): the folder's latest-series.json; (None, None, None) when there is none."""
    path = os.path.join(folder or "", SERIES_FILE)
    if not folder or not os.path.lexists(path):
        return None, None, None
    data, problem = R.read_json_file(path)
    if problem is None:
        problem = check_series(data)
    return (None if problem else data), problem, os.path.realpath(path)


def series_identity(folder):
    """Changes whenever latest-series.json (or what it links to) changes."""
    path = os.path.join(folder or "", SERIES_FILE)
    try:
        st = os.stat(path)
        return (os.path.realpath(path), st.st_mtime_ns, st.st_size)
    except OSError:
        return None


def fmt_value_u(v, u, unit):
    """'8.00 ± 0.01 µm': the value to the decimal place of the uncertainty's second significant digit
    (as circdiag's report); without u the value with 3 significant digits."""
    v, u = R.number(v), R.number(u)
    if v is None:
        return DASH
    if u is None or not u > 0:
        return ("%.3g %s" % (v, unit)).strip()
    decimals = max(0, min(6, 1 - int(math.floor(math.log10(u)))))
    return ("%.*f ± %.*f %s" % (decimals, v, decimals, u, unit)).strip()


def fmt_effect_u(effect, params, params_u, axes=("x", "y")):
    """All parameters of one effect with their uncertainties, units from the catalogue. A plane
    effect's parameters `x` and `y` (the centre's) are the plane's first and second axes: they
    are labelled with `axes`, the result's letters (z and x in ZX)."""
    if not isinstance(params, dict):
        return DASH
    pu = params_u if isinstance(params_u, dict) else {}
    parts = []
    known = [p for p, _ in E.EFFECTS.get(effect, ((),))[0]]
    plane_letters = {"x": axes[0], "y": axes[1]} if set(params) == {"x", "y"} else {}
    for i, k in enumerate([k for k in known if k in params] + [k for k in params if k not in known]):
        label = "" if i == 0 and k != "x" else "%s " % plane_letters.get(k, k).replace("_mm", "")
        parts.append(label + fmt_value_u(params.get(k), pu.get(k), E.unit_of(effect, k)))
    return ", ".join(parts)


class SeriesView(QWidget):
    """set_series(data, problem): shows a series or says why there is none."""

    def __init__(self, parent=None):
        super().__init__(parent)
        self.setObjectName("series_view")
        self.data = None
        v = QVBoxLayout(self)
        v.setContentsMargins(2, 2, 2, 2)
        self.summary_label = QLabel("no test series in the results folder (%s)" % SERIES_FILE)
        self.summary_label.setObjectName("series_summary_label")
        self.summary_label.setWordWrap(True)
        v.addWidget(self.summary_label)
        # the plots above, the joint table and the inconsistencies below: a splitter the operator moves
        split = QSplitter(Qt.Vertical)
        split.setObjectName("series_splitter")
        v.addWidget(split, 1)
        plots = QWidget()
        self.plots_row = QHBoxLayout(plots)
        self.plots_row.setContentsMargins(0, 0, 0, 0)
        split.addWidget(plots)
        self.plots = []
        below = QWidget()
        bl = QHBoxLayout(below)
        bl.setContentsMargins(0, 0, 0, 0)
        self.joint_table = read_only_table("series_joint_table", ["effect", "value ± u", "seen by tests", "contribution"])
        bl.addWidget(self.joint_table, 3)
        self.incons_label = QLabel("")
        self.incons_label.setObjectName("series_inconsistencies_label")
        self.incons_label.setWordWrap(True)
        self.incons_label.setAlignment(Qt.AlignTop | Qt.AlignLeft)
        self.incons_label.setTextInteractionFlags(Qt.TextSelectableByMouse)
        scroll = QScrollArea()
        scroll.setWidget(self.incons_label)
        scroll.setWidgetResizable(True)
        bl.addWidget(scroll, 2)
        split.addWidget(below)
        split.setStretchFactor(0, 1)
        split.setStretchFactor(1, 1)

    def _labels(self, data):
        joint = data.get("joint_tests") if isinstance(data.get("joint_tests"), list) else []
        out = []
        for i, t in enumerate(data["tests"]):
            j = joint[i] if i < len(joint) and isinstance(joint[i], dict) else {}
            out.append("[%d] %s" % (i, j.get("label") or os.path.basename(str(j.get("file") or "?"))))
        return out

    def set_series(self, data, problem=None):
        self.data = data
        for p in self.plots:
            self.plots_row.removeWidget(p)
            p.deleteLater()
        self.plots = []
        self.joint_table.setRowCount(0)
        if data is None:
            self.summary_label.setText("series: %s" % problem if problem else
                                       "no test series in the results folder (%s)" % SERIES_FILE)
            self.incons_label.setText("")
            return
        labels = self._labels(data)
        ser = data.get("series") if isinstance(data.get("series"), dict) else {}
        self.summary_label.setText("series of %d tests fitted jointly: %s; joint residual %s" % (
            len(data["tests"]), "; ".join(labels), "%.2f µm" % R.number(ser.get("residual_rms_um"))
            if R.number(ser.get("residual_rms_um")) is not None else DASH))
        joint = data.get("joint_tests") if isinstance(data.get("joint_tests"), list) else []
        for i, res in enumerate(data["tests"]):
            plot = PolarPlot()
            plot.setObjectName("series_polar_%d" % i)
            plot.setMinimumSize(160, 160)
            test = res.get("test") if isinstance(res.get("test"), dict) else {}
            tr, why = T.traces_from_json(res)
            j = joint[i] if i < len(joint) and isinstance(joint[i], dict) else {}
            res_um = R.number(j.get("residual_rms_um"))
            title = labels[i] + ("  %.2f µm" % res_um if res_um is not None else "")   # its joint residual
            plot.set_traces(tr, R.number(test.get("radius_mm"), 0.0), why or "", axes=R.result_axes(res),
                            arc=R.result_arc(test), title=title)
            plot.visible -= {"ccw_residual_um", "cw_residual_um"}   # small plots: measured and model
            self.plots_row.addWidget(plot, 1)
            self.plots.append(plot)
        for e in data["model"]["effects"]:
            if not isinstance(e, dict) or not isinstance(e.get("name"), str):
                continue
            base = e.get("effect") if isinstance(e.get("effect"), str) else e["name"]
            tests = e.get("tests") if isinstance(e.get("tests"), list) else []
            r = self.joint_table.rowCount()
            self.joint_table.insertRow(r)
            cells = [e["name"], fmt_effect_u(base, e.get("params"), e.get("params_u")),
                     ", ".join(str(t) for t in tests), "%.2f µm" % R.number(e.get("contribution_um"))
                     if R.number(e.get("contribution_um")) is not None else DASH]
            for c, text in enumerate(cells):
                it = QTableWidgetItem(text)
                it.setToolTip(E.EFFECTS.get(base, ((), ""))[1])
                self.joint_table.setItem(r, c, it)
        self.incons_label.setText(self._inconsistencies(data, labels))
        self.incons_label.setStyleSheet("color: white; background: #c62828; padding: 4px"
                                        if data.get("inconsistencies") else "")

    @staticmethod
    def _inconsistencies(data, labels):
        inc = data.get("inconsistencies") if isinstance(data.get("inconsistencies"), list) else []
        if not inc:
            return "inconsistencies: none (every shared value agrees across the tests within the uncertainties)"
        lines = ["INCONSISTENT across the tests:"]
        for x in inc:
            if not isinstance(x, dict):
                continue
            name = str(x.get("effect", "?"))
            base = next((e.get("effect") for e in data["model"]["effects"] if isinstance(e, dict)
                         and e.get("name") == name and isinstance(e.get("effect"), str)), name)
            unit = E.unit_of(base, (E.EFFECTS.get(base, (((None, ""),), ""))[0] or ((None, ""),))[0][0])
            vals = []
            for v in x.get("values") if isinstance(x.get("values"), list) else []:
                if isinstance(v, dict):
                    t = v.get("test")
                    where = labels[t] if isinstance(t, int) and 0 <= t < len(labels) else "test %s" % t
                    vals.append("%s in %s" % (fmt_value_u(v.get("value"), v.get("u"), unit), where))
            lines.append("%s: %s — %s" % (name, "; ".join(vals), x.get("note") or ""))
        return "\n".join(lines)

    def snapshot(self):
        t = self.joint_table
        return {"summary": self.summary_label.text(),
                "joint": [[(t.item(r, c).text() if t.item(r, c) else "") for c in range(t.columnCount())]
                          for r in range(t.rowCount())],
                "inconsistencies": self.incons_label.text(),
                "plots": [{"name": p.objectName(), "series": p.drawn_keys(), "geometry": p.geometry,
                           "axes": list(p.axes), "arc": list(p.arc) if p.arc else None} for p in self.plots]}
