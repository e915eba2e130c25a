"""CircDiagPanel: the circle test panel shared by the AXIS tab and the Probe Basic tab.

    panel = CircDiagPanel(config=PanelConfig(...), pin_reader=callable_or_None)

`pin_reader()` returns a dict of the panel's HAL inputs
({"ok": bool, "result-ready": bool, "fault-code": int, "circularity-um": float,
"run-test": bool}) or None when HAL is not there; the AXIS (qtvcp) handler
and the Probe Basic tab provide it. Without pins the verdict comes from the
results folder alone.

Everything the operator sees has an objectName (see `snapshot()`), so tests
read the values back from the widgets.
"""
import json
import os
import tempfile

from PyQt5.QtCore import QFileSystemWatcher, QPoint, QProcess, Qt, QTimer, pyqtSignal
from PyQt5.QtGui import QFont, QPixmap
from PyQt5.QtWidgets import (QApplication, QCheckBox, QComboBox, QDoubleSpinBox, QFormLayout, QGridLayout, QGroupBox,
                             QHBoxLayout, QLabel, QMessageBox, QPlainTextEdit, QPushButton, QScrollArea, QSizePolicy, QSplitter,
                             QStyle, QStyleOptionGroupBox, QTableWidgetItem, QTabWidget, QVBoxLayout,
                             QWidget)

from . import effects as E
from . import results as R
from . import trace as T
from .config import PanelConfig
from .history_trend import HistoryTrend
from . import machine as M
from .machine import CircleTestRunner
from .series_view import SeriesView, fmt_effect_u, read_series, series_identity
from .widgets import PathPreview, PolarPlot, TrendPlot, VerdictIndicator, read_only_table

FAULT_NAMES = {0: "none", 1: "no-result", 2: "out-of-tolerance", 3: "stale", 4: "testing", 10: "overrun",
               11: "partial-test", 12: "too-long", 13: "analysis-failed", 14: "write-failed", 15: "lost-test",
               16: "busy"}
FRESHNESS_TEXT = {"new": "NEW RESULT", "stale": "STALE RESULT", "superseded": "PREVIOUS RESULT",
                  "stored": "STORED RESULT",
                  "missing": "NO RESULT", "corrupt": "CORRUPT RESULT"}
DASH = "—"


def arc_text(test):
    """'' for a full circle, else ', arc 216° from -18° (partial)' from test.start_deg/arc_deg/partial."""
    if not isinstance(test, dict) or test.get("partial") is not True:
        return ""
    a, s = R.number(test.get("arc_deg")), R.number(test.get("start_deg"))
    return ", arc %s° from %s° (partial)" % ("?" if a is None else "%.0f" % a, "?" if s is None else "%.0f" % s)


class _SizedByMinimum(QVBoxLayout):
    """The panel's top layout, without height-for-width: the scroll area around it then gives the
    panel the tab's room, or the panel's minimum where the tab is smaller, not the height its wrapped
    labels would like at full length."""

    def hasHeightForWidth(self):
        return False


def arc_notes(result):
    """What a partial arc cannot say: 'partial ...' and one line per model.not_identifiable entry."""
    if not isinstance(result, dict):
        return ""
    out = []
    if R.result_arc(result.get("test")):
        iso = result.get("iso230_4") if isinstance(result.get("iso230_4"), dict) else {}
        out.append("partial arc: the ISO 230-4 figures are over the arc%s" % (
            "" if iso.get("partial") is True else " (iso230_4.partial not set)"))
    model = result.get("model") if isinstance(result.get("model"), dict) else {}
    ni = model.get("not_identifiable") if isinstance(model.get("not_identifiable"), list) else []
    for e in ni:
        if isinstance(e, dict) and isinstance(e.get("effect"), str):
            out.append("not identifiable: %s: %s" % (e["effect"], e.get("reason") or "?"))
    return "\n".join(out)


def fmt_um(v, digits=2):
    v = R.number(v)
    return DASH if v is None else "%.*f µm" % (digits, v)


class CircDiagPanel(QWidget):
    result_shown = pyqtSignal(str)   # freshness, after every refresh that changed something
    refit_done = pyqtSignal(bool)    # True when a refit gave a model
    compensate_done = pyqtSignal(bool)  # True when `circdiag compensate --write` wrote a new INI

    POLL_MS = 1000

    def __init__(self, config=None, pin_reader=None, parent=None, runner=None):
        super().__init__(parent)
        self.setObjectName("circdiag_panel")
        self.config = config or PanelConfig()
        self.pin_reader = pin_reader
        self.runner = runner or CircleTestRunner(self.config)
        self.latest = R.LatestResult()
        self.shown_identity = None
        self.model = None             # the model shown: the stored result's or a refit's JSON
        self.model_source = ""        # "stored result" / "refit"
        self.residual_before_um = None
        self.refit_process = None
        self.refit_generation = 0
        self.refit_effects = []
        self.compensate_process = None
        self.compensate_stage = None  # "dry-run" / "write" while circdiag compensate runs
        self.last_pins = None
        self.plan = None              # machine.Plan of the test set in the Run test tab
        self.run_state = {}           # the last Run test decision (for tests: values, not texts)
        self.compensate_state = {}
        self.dialogs = []             # every question asked: {title, text, answer}
        self.dialog_open = None       # the question on screen: {title, text, visible}
        self._asking = False
        # test hook: a file of "SEQ answer yes|no" / "SEQ click OBJECTNAME" lines, read every tick;
        # an answer clicks the real button of the real question box (docs/panel.md)
        self.test_control = os.environ.get("CIRCDIAG_PANEL_TEST_CONTROL") or None
        self._control_seen = 0
        self._test_answers = []
        self.snapshot_path = os.environ.get("CIRCDIAG_PANEL_SNAPSHOT") or None
        self.tmpdir = tempfile.mkdtemp(prefix="circdiag-panel-")
        self.effects_problem = E.load(self.config.circdiag_bin)  # the effect list of the model tab
        self._build()
        # GUIs that style the whole application (Probe Basic's probe_basic.qss: white group-box titles,
        # 15 pt buttons without padding) must leave the panel readable: dark titles on the panel's
        # light background, room around the buttons' text, and no button squeezed below its sizeHint
        app = QApplication.instance()
        styled = bool(app is not None and app.styleSheet())
        self.setStyleSheet("QGroupBox::title { color: #202020; }" +
                           (" QPushButton { padding: 4px 12px; }" if styled else ""))
        for b in self.findChildren(QPushButton):
            b.setSizePolicy(QSizePolicy.Minimum, QSizePolicy.Minimum)
        self.watcher = QFileSystemWatcher(self)
        self.watcher.directoryChanged.connect(lambda _p: self.refresh())
        self.watcher.fileChanged.connect(lambda _p: self.refresh())
        self._watch()
        self.timer = QTimer(self)
        self.timer.timeout.connect(self._tick)
        self.timer.start(self.POLL_MS)
        self.refresh(force=True)

    # ------------------------------------------------------------ layout
    def _label(self, name, text=DASH, bold=False):
        lab = QLabel(text)
        lab.setObjectName(name)
        lab.setTextInteractionFlags(Qt.TextSelectableByMouse)
        if bold:
            f = lab.font()
            f.setBold(True)
            lab.setFont(f)
        return lab

    def _build(self):
        # Everything sits in one scroll area: where a GUI gives the tab less room than the panel needs
        # (QtDragon's USER tab), it scrolls instead of cutting; from AXIS's tab up it needs no scrolling.
        outer = QVBoxLayout(self)
        outer.setContentsMargins(0, 0, 0, 0)
        self.content_scroll = QScrollArea()
        self.content_scroll.setObjectName("content_scroll")
        self.content_scroll.setWidgetResizable(True)
        self.content_scroll.setFrameShape(QScrollArea.NoFrame)
        self.content = QWidget()
        self.content.setObjectName("panel_content")
        self.content_scroll.setWidget(self.content)
        outer.addWidget(self.content_scroll)
        top = _SizedByMinimum(self.content)
        top.setContentsMargins(4, 4, 4, 4)
        # header: verdict and the pins | freshness + figures. Laid out to fit the room AXIS gives its tab
        # on a 1280 x 900 screen (944 x 618 px, tests/panel): long texts wrap, names keep one line.
        header = QHBoxLayout()
        left = QVBoxLayout()
        self.verdict = VerdictIndicator()
        left.addWidget(self.verdict, 1)
        self.pins_label = self._label("pins_label", "")
        self.pins_label.setWordWrap(True)
        self.pins_label.setMaximumWidth(self.verdict.minimumWidth())
        left.addWidget(self.pins_label)
        header.addLayout(left)
        figs = QGridLayout()
        figs.setVerticalSpacing(2)
        self.freshness_label = self._label("freshness_label", "NO RESULT", bold=True)
        f = QFont()
        f.setPointSize(12)
        f.setBold(True)
        self.freshness_label.setFont(f)
        self.message_label = self._label("message_label", "")
        self.message_label.setWordWrap(True)
        figs.addWidget(self.freshness_label, 0, 0, 1, 4)
        figs.addWidget(self.message_label, 1, 0, 1, 4)
        self.circularity_label = self._label("circularity_label", bold=True)
        self.hysteresis_label = self._label("hysteresis_label")
        self.g_ccw_label = self._label("g_ccw_label")
        self.g_cw_label = self._label("g_cw_label")
        self.f_ccw_label = self._label("f_ccw_label")
        self.f_cw_label = self._label("f_cw_label")
        self.test_label = self._label("test_label")
        self.test_label.setWordWrap(True)   # "ZX R 30 mm, F 3000 mm/min, arc 197° from -6° (partial), #2"
        self.measured_by_label = self._label("measured_by_label")
        self.blind_to_label = self._label("blind_to_label", "")
        self.blind_to_label.setWordWrap(True)
        f_small = self.blind_to_label.font()
        f_small.setPointSizeF(f_small.pointSizeF() * 0.85)
        self.blind_to_label.setFont(f_small)
        self.message_label.setMaximumWidth(900)
        rows = [("circularity G (bidirectional)", self.circularity_label, "hysteresis H", self.hysteresis_label),
                ("G CCW", self.g_ccw_label, "G CW", self.g_cw_label),
                ("F CCW (max/min)", self.f_ccw_label, "F CW (max/min)", self.f_cw_label),
                ("measured by", self.measured_by_label, None, self.blind_to_label)]
        for i, (a, wa, b, wb) in enumerate(rows):
            figs.addWidget(QLabel(a), 2 + i, 0)
            figs.addWidget(wa, 2 + i, 1)
            if b is None:   # what the source cannot see, beside the source
                figs.addWidget(wb, 2 + i, 2, 1, 2)
            else:
                figs.addWidget(QLabel(b), 2 + i, 2)
                figs.addWidget(wb, 2 + i, 3)
        figs.addWidget(QLabel("test"), 6, 0)
        figs.addWidget(self.test_label, 6, 1, 1, 3)
        figs.setColumnStretch(1, 1)   # the values take the room; the names keep their one line
        figs.setColumnStretch(3, 1)
        self.arc_label = self._label("arc_label", "")
        self.arc_label.setWordWrap(True)
        self.arc_label.setFont(f_small)
        self.arc_label.setStyleSheet("color: #8a4b00")
        figs.addWidget(self.arc_label, 7, 0, 1, 4)
        header.addLayout(figs, 1)
        top.addLayout(header)

        split = QSplitter(Qt.Horizontal)
        split.setObjectName("main_splitter")
        top.addWidget(split, 1)
        # left: plots
        self.plot_tabs = QTabWidget()
        self.plot_tabs.setObjectName("plot_tabs")
        polar_page = QWidget()
        pl = QVBoxLayout(polar_page)
        pl.setContentsMargins(0, 0, 0, 0)
        self.polar = PolarPlot()
        self.polar.setMinimumSize(280, 280)   # fits AXIS's tab on a 1280 x 900 screen
        pl.addWidget(self.polar, 1)
        toggles = QHBoxLayout()
        self.series_checks = {}
        for key, text in (("ccw_measured_um", "CCW"), ("cw_measured_um", "CW"), ("model", "model"),
                          ("residual", "residual")):
            cb = QCheckBox(text)
            cb.setObjectName("show_%s_check" % key.split("_")[0] if key.endswith("_um") else "show_%s_check" % key)
            cb.setChecked(True)
            cb.toggled.connect(lambda on, k=key: self._toggle_series(k, on))
            toggles.addWidget(cb)
            self.series_checks[key] = cb
        self.trace_source_label = self._label("trace_source_label", "")
        toggles.addWidget(self.trace_source_label, 1)
        pl.addLayout(toggles)
        self.plot_tabs.addTab(polar_page, "Polar plot")
        self.plot_image = QLabel("no plot")
        self.plot_image.setObjectName("plot_image")
        self.plot_image.setAlignment(Qt.AlignCenter)
        scroll = QScrollArea()
        scroll.setWidget(self.plot_image)
        scroll.setWidgetResizable(True)
        self.plot_tabs.addTab(scroll, "circdiag plot")
        self.series_view = SeriesView()   # latest-series.json: the tests of a series side by side
        self.plot_tabs.addTab(self.series_view, "Series")
        self.series_shown = None
        split.addWidget(self.plot_tabs)
        # right: result / model / run / history
        self.side_tabs = QTabWidget()
        self.side_tabs.setObjectName("side_tabs")
        split.addWidget(self.side_tabs)
        split.setStretchFactor(0, 1)
        split.setStretchFactor(1, 1)
        split.setSizes([600, 600])
        self._build_result_tab()
        self._build_model_tab()
        self._build_run_tab()
        self._build_history_tab()
        QTimer.singleShot(0, self.update_preview)

    def _add_side_tab(self, page, title):
        """Each side page scrolls, so that the plot keeps its room on small screens."""
        scroll = QScrollArea()
        scroll.setWidget(page)
        scroll.setWidgetResizable(True)
        scroll.setFrameShape(QScrollArea.NoFrame)
        self.side_tabs.addTab(scroll, title)

    def _table(self, name, headers):
        return read_only_table(name, headers)

    def _build_result_tab(self):
        page = QWidget()
        v = QVBoxLayout(page)
        self.model_source_label = self._label("model_source_label", "")
        v.addWidget(self.model_source_label)
        self.effects_table = self._table("effects_table", ["effect", "value ± u", "contribution", "explains"])
        v.addWidget(self.effects_table, 2)
        box = QGroupBox("Recognition (graphic, paper's method)")
        bl = QVBoxLayout(box)
        self.recognition_label = self._label("recognition_label", "no recognition in this result")
        self.recognition_label.setWordWrap(True)
        bl.addWidget(self.recognition_label)
        self.rbf_table = self._table("rbf_table", ["class", "RBF output", "vs 0.7"])
        bl.addWidget(self.rbf_table)
        v.addWidget(box, 1)
        self._add_side_tab(page, "Result")

    def _build_model_tab(self):
        page = QWidget()
        v = QVBoxLayout(page)
        self.effects_box = QGroupBox("Effects in the model (tick, then Refit)")
        self.effects_grid = QGridLayout(self.effects_box)
        self.effect_checks = {}
        for name in E.EFFECTS:
            cb = QCheckBox(name)
            cb.setObjectName("effect_check_%s" % name)
            cb.setToolTip(E.EFFECTS[name][1])
            if name in E.ALWAYS_IN_MODEL:
                cb.setChecked(True)
                cb.setEnabled(False)
            self.effect_checks[name] = cb
        self.check_axes = None
        self._layout_effect_checks(("x", "y"))
        if self.effects_problem:
            self.effects_grid.addWidget(self._label("effects_problem", "effect list not known: " +
                                                    self.effects_problem), 0, 0)
        v.addWidget(self.effects_box)
        row = QHBoxLayout()
        self.refit_button = QPushButton("Refit")
        self.refit_button.setObjectName("refit_button")
        self.refit_button.clicked.connect(self.refit)
        self.reset_model_button = QPushButton("Back to stored model")
        self.reset_model_button.setObjectName("reset_model_button")
        self.reset_model_button.clicked.connect(self.reset_model)
        row.addWidget(self.refit_button)
        row.addWidget(self.reset_model_button)
        self.fit_status_label = self._label("fit_status_label", "")
        self.fit_status_label.setWordWrap(True)
        row.addWidget(self.fit_status_label, 1)
        v.addLayout(row)
        form = QFormLayout()
        self.measured_rms_label = self._label("measured_rms_label")
        self.residual_rms_label = self._label("residual_rms_label", bold=True)
        self.noise_floor_label = self._label("noise_floor_label")
        self.before_after_label = self._label("before_after_label")
        self.where_label = self._label("where_label")
        self.where_label.setWordWrap(True)
        form.addRow("measured RMS", self.measured_rms_label)
        form.addRow("residual RMS", self.residual_rms_label)
        form.addRow("noise floor", self.noise_floor_label)
        form.addRow("residual before → after", self.before_after_label)
        form.addRow("model fails", self.where_label)
        v.addLayout(form)
        self.unexplained_label = self._label("unexplained_label", "")
        self.unexplained_label.setWordWrap(True)
        v.addWidget(self.unexplained_label)
        v.addWidget(QLabel("Suggestions (effects not in the model, best first):"))
        self.suggestions_table = self._table("suggestions_table",
                                             ["effect", "value", "explains", "residual with it", ""])
        v.addWidget(self.suggestions_table, 1)
        self._add_side_tab(page, "Model")

    def _layout_effect_checks(self, axes):
        """Only the effects of a test in the plane with `axes` (the catalogue's axis of each effect), laid
        out three a row; the others are hidden and unticked (a ZX test has no backlash_y)."""
        axes = tuple(axes)
        if axes == self.check_axes:
            return
        self.check_axes = axes
        for cb in self.effect_checks.values():
            self.effects_grid.removeWidget(cb)
        shown = E.effects_in_plane(axes)
        for name, cb in self.effect_checks.items():
            if name not in shown:
                cb.setVisible(False)
                if name not in E.ALWAYS_IN_MODEL:
                    cb.setChecked(False)
        for i, name in enumerate(shown):
            self.effects_grid.addWidget(self.effect_checks[name], i // 3, i % 3)
            self.effect_checks[name].setVisible(True)
        self.effects_box.setTitle("Effects in the model of a %s test (tick, then Refit)" %
                                  "".join(axes).upper())

    def _spin(self, name, lo, hi, value, suffix, decimals=3):
        s = QDoubleSpinBox()
        s.setObjectName(name)
        s.setRange(lo, hi)
        s.setDecimals(decimals)
        s.setValue(value)
        s.setSuffix(suffix)
        return s

    def _build_run_tab(self):
        page = QWidget()
        v = QVBoxLayout(page)
        form = QFormLayout()
        test, given = M.ini_test(self.config)
        self.ini_test, self.ini_test_given = test, given
        self.radius_spin = self._spin("radius_spin", 0.1, 2000, test["radius_mm"], " mm")
        self.feed_spin = self._spin("feed_spin", 1, 100000, test["feed_mm_min"], " mm/min", 0)
        self.centre_x_spin = self._spin("centre_x_spin", -10000, 10000, test["cx_mm"], " mm")
        self.centre_y_spin = self._spin("centre_y_spin", -10000, 10000, test["cy_mm"], " mm")
        self.plane_combo = QComboBox()
        self.plane_combo.setObjectName("plane_combo")
        for name, (g, _axes) in M.PLANES.items():
            self.plane_combo.addItem("%s (G%d)" % (name, g), name)
        self.arc_check = QCheckBox("partial arc (ballbar's vertical test)")
        self.arc_check.setObjectName("arc_check")
        self.arc_start_spin = self._spin("arc_start_spin", -360, 360, -20.0, " °", 1)
        self.arc_length_spin = self._spin("arc_length_spin", 180, 359.9, 220.0, " °", 1)
        arc_row = QHBoxLayout()
        arc_row.addWidget(self.arc_check)
        arc_row.addWidget(QLabel("from"))
        arc_row.addWidget(self.arc_start_spin)
        arc_row.addWidget(QLabel("over"))
        arc_row.addWidget(self.arc_length_spin)
        form.addRow("plane", self.plane_combo)
        form.addRow("arc", arc_row)
        form.addRow("radius", self.radius_spin)
        form.addRow("feed", self.feed_spin)
        self.centre_a_label, self.centre_b_label = QLabel(), QLabel()
        self.centre_a_label.setObjectName("centre_a_label")
        self.centre_b_label.setObjectName("centre_b_label")
        form.addRow(self.centre_a_label, self.centre_x_spin)
        form.addRow(self.centre_b_label, self.centre_y_spin)
        v.addLayout(form)
        # each plane keeps its own centre: XY the INI's, ZX/YZ start with the INI's X/Y and Z 0
        self.plane_centres = {"XY": (test["cx_mm"], test["cy_mm"]), "ZX": (0.0, test["cx_mm"]),
                              "YZ": (test["cy_mm"], 0.0)}
        self.centre_plane = "XY"
        self.plane_combo.currentIndexChanged.connect(lambda _i: self._plane_changed())
        self.arc_check.toggled.connect(lambda _on: self._plane_changed())
        self._plane_changed(preview=False)
        self.ini_test_label = self._label("ini_test_label", "the INI's test: %s" % ", ".join(
            "%s = %g" % (M.INI_TEST_KEYS[k], test[k]) for k in ("radius_mm", "feed_mm_min", "cx_mm", "cy_mm")
            if given[k]) if any(given.values()) else
            "the INI sets no test ([CIRCDIAG]TEST_RADIUS_MM ...): the shipped R 50, F 2000 about X0 Y0")
        self.ini_test_label.setWordWrap(True)
        v.addWidget(self.ini_test_label)
        self.preview = PathPreview()
        self.preview.setMinimumHeight(240)
        v.addWidget(self.preview, 2)
        self.preview_button = QPushButton("Preview path")
        self.preview_button.setObjectName("preview_button")
        self.preview_button.clicked.connect(self.update_preview)
        v.addWidget(self.preview_button)
        self.preview_timer = QTimer(self)
        self.preview_timer.setSingleShot(True)
        self.preview_timer.timeout.connect(self.update_preview)
        for sp in (self.radius_spin, self.feed_spin, self.centre_x_spin, self.centre_y_spin, self.arc_start_spin,
                   self.arc_length_spin):
            sp.valueChanged.connect(lambda _v: self.preview_timer.start(400))
        self.run_test_button = QPushButton("Run circle test (CCW then CW)")
        self.run_test_button.setObjectName("run_test_button")
        self.run_test_button.clicked.connect(self.start_circle_test)
        v.addWidget(self.run_test_button)
        self.run_message_label = self._label("run_message_label",
                                             "Runs nc/circle_test.ngc when the machine is on, homed and idle.")
        self.run_message_label.setWordWrap(True)
        v.addWidget(self.run_message_label)
        # test, compensate, re-test: the proposal for the shown result, written
        # as a new INI beside the machine's (LinuxCNC reads it at its next start)
        self.compensate_button = QPushButton("Compensate: propose, then ask to write a new INI")
        self.compensate_button.setObjectName("compensate_button")
        self.compensate_button.clicked.connect(self.compensate)
        v.addWidget(self.compensate_button)
        self.compensate_text = QPlainTextEdit()
        self.compensate_text.setObjectName("compensate_text")
        self.compensate_text.setReadOnly(True)
        self.compensate_text.setFont(QFont("monospace", 8))
        v.addWidget(self.compensate_text, 1)
        self._add_side_tab(page, "Run test")

    def plane(self):
        return self.plane_combo.currentData() or "XY"

    def arc(self):
        """(start_deg, length_deg) of a partial arc, or None for the full circle."""
        return (self.arc_start_spin.value(), self.arc_length_spin.value()) if self.arc_check.isChecked() else None

    def _plane_changed(self, preview=True):
        """The centre's spin boxes are on the plane's first and second axis (work coordinates)."""
        if self.plane() != self.centre_plane:   # the spin boxes' numbers never change their axis unseen
            self.plane_centres[self.centre_plane] = (self.centre_x_spin.value(), self.centre_y_spin.value())
            self.centre_plane = self.plane()
            ca, cb = self.plane_centres[self.centre_plane]
            self.centre_x_spin.setValue(ca)
            self.centre_y_spin.setValue(cb)
        a, b = (c.upper() for c in M.plane_axes(self.plane()))
        self.centre_a_label.setText("centre %s (work coordinates)" % a)
        self.centre_b_label.setText("centre %s (work coordinates)" % b)
        for w in (self.arc_start_spin, self.arc_length_spin):
            w.setEnabled(self.arc_check.isChecked())
        if preview:
            self.preview_timer.start(100)

    def _build_history_tab(self):
        page = QWidget()
        v = QVBoxLayout(page)
        self.trend = TrendPlot()
        v.addWidget(self.trend, 1)
        self.history_table = self._table("history_table", ["time", "test", "OK", "circularity", "main effects"])
        v.addWidget(self.history_table, 1)
        self.history_trend = HistoryTrend(self.config)  # one effect from the history database
        v.addWidget(self.history_trend, 1)
        self._add_side_tab(page, "History")

    # ------------------------------------------------------------ watching
    def _watch(self):
        folder = self.config.results
        try:
            old = self.watcher.directories() + self.watcher.files()
            if old:
                self.watcher.removePaths(old)
            if folder and os.path.isdir(folder):
                self.watcher.addPath(folder)
                for n in ("status.json", "latest.json"):
                    p = os.path.join(folder, n)
                    if os.path.exists(p):
                        self.watcher.addPath(p)
        except Exception:
            pass  # the poll timer still sees every change

    def _tick(self):
        pins = None
        if self.pin_reader is not None:
            try:
                pins = self.pin_reader()
            except Exception:
                pins = None
        prev = self.last_pins or {}
        self.last_pins = pins
        self._read_test_control()
        if pins and pins.get("run-test") and not prev.get("run-test") and not self._asking:
            self.start_circle_test()
        if self.runner.reload:
            reopened = self.runner.poll_reload()
            if reopened:
                self.run_state["reloaded"] = reopened
                self.run_message_label.setText("%s\nthe test ended: %s is open again (not run)" % (
                    self.run_message_label.text(), reopened))
                self._write_snapshot()
        force = bool(pins and pins.get("result-ready") != prev.get("result-ready"))
        if pins != prev:
            self._show_verdict()
        self.refresh(force=force)
        if not self.watcher.directories():
            self._watch()

    def refresh_series(self, force=False):
        """The series view follows the results folder's latest-series.json."""
        ident = series_identity(self.config.results)
        if not force and ident == self.series_shown:
            return
        self.series_shown = ident
        data, problem, _path = read_series(self.config.results)
        self.series_view.set_series(data, problem)
        QTimer.singleShot(300, self._write_snapshot)   # the plots' geometry, once painted

    def refresh(self, force=False):
        """Re-read the results folder; redraw only when something changed."""
        self.refresh_series(force)
        latest = R.read_latest(self.config.results, self.config.max_age_s)
        changed = force or latest.identity != self.shown_identity or latest.freshness != self.latest.freshness
        if not changed:
            self.latest.age_s = latest.age_s
            if latest.usable and latest.age_s is not None:
                self.message_label.setText("%s (%s ago)" % (self.latest.message, R.format_age(latest.age_s)))
            return
        self.latest = latest
        self.shown_identity = latest.identity
        self._watch()
        self._show_result()
        self.result_shown.emit(latest.freshness)

    # ------------------------------------------------------------ showing a result
    def _show_result(self):
        lr = self.latest
        self._cancel_refit()
        self._show_freshness()
        age = (" (%s ago)" % R.format_age(lr.age_s)) if lr.age_s is not None else ""
        self.message_label.setText(lr.message + (age if lr.usable else ""))
        res = lr.result
        if res is None:
            for w in (self.circularity_label, self.hysteresis_label, self.g_ccw_label, self.g_cw_label,
                      self.f_ccw_label, self.f_cw_label, self.test_label, self.measured_by_label):
                w.setText(DASH)
            self.blind_to_label.setText("")
            self.arc_label.setText("")
            self.model = None
            self.model_source = ""
            self.residual_before_um = None
            self._show_model()
            self._show_recognition(None)
            self.polar.set_traces(None, 0, "no result to draw" if lr.freshness == "missing" else
                                  "result unreadable: nothing drawn")
            self.trace_source_label.setText("")
            self.plot_image.setPixmap(QPixmap())
            self.plot_image.setText("no plot")
        else:
            iso = res["iso230_4"]
            ccw = iso.get("ccw") if isinstance(iso.get("ccw"), dict) else {}
            cw = iso.get("cw") if isinstance(iso.get("cw"), dict) else {}
            self.circularity_label.setText(fmt_um(iso.get("G_bidirectional_um")))
            self.hysteresis_label.setText(fmt_um(iso.get("H_um")))
            self.g_ccw_label.setText(fmt_um(ccw.get("G_um")))
            self.g_cw_label.setText(fmt_um(cw.get("G_um")))
            self.f_ccw_label.setText("%s / %s" % (fmt_um(ccw.get("F_max_um")), fmt_um(ccw.get("F_min_um"))))
            self.f_cw_label.setText("%s / %s" % (fmt_um(cw.get("F_max_um")), fmt_um(cw.get("F_min_um"))))
            t = res["test"]
            self.test_label.setText("%s R %s mm, F %s mm/min%s, #%s" % (
                "".join(R.result_axes(res)).upper(), self._g(t.get("radius_mm")), self._g(t.get("feed_mm_min")),
                arc_text(t), lr.test_seq if lr.test_seq is not None else "?"))
            meta = res.get("circdiag") if isinstance(res.get("circdiag"), dict) else {}
            blind = meta.get("blind_to") if isinstance(meta.get("blind_to"), list) else []
            self.measured_by_label.setText(str(meta.get("measured_by", "?")))
            self.blind_to_label.setText(("this measurement cannot see: %s" % ", ".join(map(str, blind)))
                                        if blind else "")
            self.arc_label.setText(arc_notes(res))
            self.model = res
            self.model_source = "stored result"
            self.residual_before_um = None
            self._set_checks_from_model(res)
            self._show_model()
            self._show_recognition(res.get("recognition"))
            self._show_traces(res)
            self._show_plot_image(lr.png_path)
        self._show_verdict()
        self._show_history()
        self._write_snapshot()
        QTimer.singleShot(300, self._write_snapshot)   # the polar plot's geometry, once painted

    @staticmethod
    def _g(v):
        v = R.number(v)
        return DASH if v is None else "%g" % v

    def freshness(self):
        """How far the figures shown can be trusted: the files' freshness, corrected by the live pins."""
        return R.freshness_with_pins(self.latest.freshness, self.last_pins)

    def _show_freshness(self):
        fr = self.freshness()
        text = FRESHNESS_TEXT.get(fr, fr.upper())
        if fr == "stored":
            text += " (from before the analyser started: run a test)"
        self.freshness_label.setText(text)
        colour = {"new": "#1e6e2e", "stale": "#b35900", "superseded": "#b35900", "stored": "#b35900"}.get(fr, "#c62828")
        self.freshness_label.setStyleSheet("color: %s" % colour)
        pins = self.last_pins
        if pins:
            g = R.number(pins.get("circularity-um"))
            self.pins_label.setText("circle-diag pins: ok %s, fault %s (%s), circularity-um %s" % (
                "true" if pins.get("ok") else "false", pins.get("fault-code"),
                FAULT_NAMES.get(pins.get("fault-code"), "?"), fmt_um(g) if g is not None else DASH))
        else:
            self.pins_label.setText("circle-diag pins: not read (no HAL)")

    def _show_verdict(self):
        lr = self.latest
        pins = self.last_pins
        self._show_freshness()
        reasons = lr.verdict_reasons()
        status_msg = (lr.status or {}).get("message") if isinstance((lr.status or {}).get("message"), str) else ""
        if pins is not None and "ok" in pins:
            code = pins.get("fault-code")
            fault = FAULT_NAMES.get(code, "fault %s" % code)
            if pins["ok"]:
                note = "" if self.freshness() == "new" else ("pin circle-diag.ok is true, but the panel shows: %s"
                                                         % lr.message)
                self.verdict.set_state("ok", "OK", note or "circle-diag.ok")
            elif code == 4:
                self.verdict.set_state("testing", "TESTING", "a circle test is being captured or analysed")
            else:
                why = "; ".join(reasons) if code == 2 and reasons else (status_msg or lr.message)
                self.verdict.set_state("not-ok", "NOT OK", "%s: %s" % (fault, why) if why else fault)
            return
        st_fault = (lr.status or {}).get("fault")
        if st_fault == "testing":
            self.verdict.set_state("testing", "TESTING", "a circle test is being captured or analysed")
        elif lr.freshness == "missing":
            self.verdict.set_state("unknown", "NO RESULT", lr.message)
        elif lr.freshness == "corrupt":
            self.verdict.set_state("not-ok", "NOT OK", lr.message)
        elif lr.freshness in ("stale", "superseded"):
            self.verdict.set_state("not-ok", "NOT OK", lr.message)
        elif lr.ok_from_files:
            self.verdict.set_state("ok", "OK", "within tolerance")
        else:
            self.verdict.set_state("not-ok", "NOT OK", "; ".join(reasons) or "the verdict is not OK")

    def _show_plot_image(self, png_path):
        pm = QPixmap(png_path) if png_path else QPixmap()
        if pm.isNull():
            self.plot_image.setPixmap(QPixmap())
            self.plot_image.setText("no plot image")
        else:
            self.plot_image.setPixmap(pm.scaledToWidth(min(pm.width(), 1100), Qt.SmoothTransformation))

    def _show_traces(self, model_json):
        tr, problem = T.traces_for(model_json, self.latest.csv_path)
        radius = R.number(self.latest.result["test"].get("radius_mm"), 0.0) if self.latest.result else 0.0
        test = model_json.get("test") if isinstance(model_json, dict) else None
        axes, arc = R.result_axes(model_json), R.result_arc(test)
        if tr is None:
            self.polar.set_traces(None, radius, problem, axes=axes, arc=arc)
            self.trace_source_label.setText(problem or "")
            return
        if not tr.has("ccw_model_um"):
            self.trace_source_label.setText("measured from the capture; model and residual: see 'circdiag plot'")
        else:
            self.trace_source_label.setText("")
        self.polar.set_traces(tr, radius, axes=axes, arc=arc)

    def _toggle_series(self, key, on):
        keys = {"model": ["ccw_model_um", "cw_model_um"], "residual": ["ccw_residual_um", "cw_residual_um"]}
        for k in keys.get(key, [key]):
            self.polar.set_visible_series(k, on)

    def _set_checks_from_model(self, model_json):
        self._layout_effect_checks(R.result_axes(model_json))
        names = {e.get("name") for e in model_json["model"]["effects"] if isinstance(e, dict)}
        for name, cb in self.effect_checks.items():
            if name not in E.ALWAYS_IN_MODEL:
                cb.setChecked(name in names)

    def _show_model(self):
        m = self.model
        self.effects_table.setRowCount(0)
        self.suggestions_table.setRowCount(0)
        has_csv = bool(self.latest.csv_path)
        self.refit_button.setEnabled(m is not None and has_csv and bool(self.config.circdiag_bin))
        self.reset_model_button.setEnabled(self.model_source == "refit")
        if m is None:
            for w in (self.measured_rms_label, self.residual_rms_label, self.noise_floor_label,
                      self.before_after_label, self.where_label):
                w.setText(DASH)
            self.unexplained_label.setText("")
            self.model_source_label.setText("")
            return
        if not has_csv:
            self.fit_status_label.setText("refit not possible: the capture CSV of this result is missing")
        elif not self.config.circdiag_bin:
            self.fit_status_label.setText("refit not possible: the circdiag program was not found")
        model = m["model"]
        self.model_source_label.setText("model: %s (%s)" % (
            self.model_source, ", ".join(e.get("name", "?") for e in model["effects"] if isinstance(e, dict))))
        effs = [e for e in model["effects"] if isinstance(e, dict) and isinstance(e.get("name"), str)]
        effs.sort(key=lambda e: -abs(R.number(e.get("contribution_um"), 0.0)))
        for e in effs:
            r = self.effects_table.rowCount()
            self.effects_table.insertRow(r)
            cells = [e["name"], fmt_effect_u(e["name"], e.get("params"), e.get("params_u"), R.result_axes(m)),
                     fmt_um(e.get("contribution_um")), fmt_um(e.get("explains_um"))]
            for c, text in enumerate(cells):
                it = QTableWidgetItem(text)
                it.setToolTip(E.EFFECTS.get(e["name"], ((), ""))[1])
                self.effects_table.setItem(r, c, it)
        self.measured_rms_label.setText(fmt_um(model.get("measured_rms_um")))
        self.residual_rms_label.setText(fmt_um(model.get("residual_rms_um")))
        self.noise_floor_label.setText(fmt_um(model.get("noise_floor_um")))
        after = R.number(model.get("residual_rms_um"))
        if self.residual_before_um is not None and after is not None:
            self.before_after_label.setText("%.2f µm → %.2f µm" % (self.residual_before_um, after))
        else:
            self.before_after_label.setText("%s (stored model)" % fmt_um(after))
        self.where_label.setText(str(model.get("where") or DASH))
        un = m.get("unexplained") if isinstance(m.get("unexplained"), dict) else {}
        if un.get("present") is True:
            sectors = un.get("sectors") if isinstance(un.get("sectors"), list) else []
            self.unexplained_label.setText(
                "UNEXPLAINED: no known effect explains the residual%s. %s" % (
                    (" (sectors %s)" % ", ".join(str(s) for s in sectors)) if sectors else "",
                    un.get("note") or un.get("where") or ""))
            self.unexplained_label.setStyleSheet("color: white; background: #c62828; padding: 4px")
        else:
            self.unexplained_label.setText(str(un.get("note") or ""))
            self.unexplained_label.setStyleSheet("")
        sugg = m.get("suggestions") if isinstance(m.get("suggestions"), list) else []
        for s in sugg:
            if not isinstance(s, dict) or not isinstance(s.get("effect"), str):
                continue
            r = self.suggestions_table.rowCount()
            self.suggestions_table.insertRow(r)
            name = s["effect"]
            cells = [name, E.format_params(name, s.get("params")), fmt_um(s.get("explains_um")),
                     fmt_um(s.get("residual_rms_um"))]
            for c, text in enumerate(cells):
                self.suggestions_table.setItem(r, c, QTableWidgetItem(text))
            b = QPushButton("add")
            b.setObjectName("add_%s" % name)
            b.setEnabled(name in self.effect_checks and self.refit_button.isEnabled())
            b.clicked.connect(lambda _c=False, n=name: self.add_effect(n))
            self.suggestions_table.setCellWidget(r, 4, b)

    def _show_recognition(self, rec):
        self.rbf_table.setRowCount(0)
        if not isinstance(rec, dict):
            self.recognition_label.setText("no recognition in this result")
            return
        svm = rec.get("svm") if isinstance(rec.get("svm"), dict) else {}
        detected = rec.get("detected") if isinstance(rec.get("detected"), list) else []
        cls = svm.get("class", "?")
        conf = R.number(svm.get("confidence"))
        if cls == "unknown":
            cls = "unknown — none of the five errors it knows (nearest %s%s)" % (
                svm.get("nearest", "?"), "" if conf is None else ", confidence %.3f" % conf)
        elif conf is not None:
            cls = "%s (confidence %.3f)" % (cls, conf)
        self.recognition_label.setText("SVM class: %s%s" % (
            cls, ("   RBF detects: %s" % ", ".join(map(str, detected))) if detected else ""))
        rbf = rec.get("rbf") if isinstance(rec.get("rbf"), dict) else {}
        for cls in rbf:  # the result's classes, in its order
            if cls not in rbf:
                continue
            v = R.number(rbf[cls])
            r = self.rbf_table.rowCount()
            self.rbf_table.insertRow(r)
            self.rbf_table.setItem(r, 0, QTableWidgetItem(cls))
            self.rbf_table.setItem(r, 1, QTableWidgetItem(DASH if v is None else "%.3f" % v))
            self.rbf_table.setItem(r, 2, QTableWidgetItem(
                DASH if v is None else ("present (≥ 0.7)" if v >= E.RBF_THRESHOLD else "absent (< 0.7)")))

    def _show_history(self):
        entries = R.read_history(self.config.results)
        self.history_table.setRowCount(0)
        for e in reversed(entries):
            r = self.history_table.rowCount()
            self.history_table.insertRow(r)
            if e.problem:
                cells = [e.captured_at.strftime("%Y-%m-%d %H:%M"), "?", "?", "unreadable", e.problem]
            elif e.fault:
                cells = [e.captured_at.strftime("%Y-%m-%d %H:%M"), str(e.test_seq), "no result", DASH, e.fault]
            else:
                top = sorted(e.effect_contribution_um, key=lambda k: -abs(e.effect_contribution_um[k]))
                top = [k for k in top if k not in E.CIRCLE_TERMS][:3]
                cells = [e.captured_at.strftime("%Y-%m-%d %H:%M"), str(e.test_seq), "OK" if e.ok else "NOT OK",
                         fmt_um(e.circularity_um), ", ".join("%s %.2f µm" % (k, e.effect_contribution_um[k])
                                                             for k in top)]
            for c, text in enumerate(cells):
                self.history_table.setItem(r, c, QTableWidgetItem(text))
        good = [e for e in entries if e.problem is None and e.fault is None]
        mains = R.main_effects(good, exclude=E.CIRCLE_TERMS)  # not the circle's own terms
        series = [("circularity µm", [e.circularity_um for e in good])]
        for m in mains:
            series.append(("%s µm" % m, [e.effect_contribution_um.get(m) for e in good]))
        labels = (good[0].captured_at.strftime("%m-%d %H:%M"), good[-1].captured_at.strftime("%m-%d %H:%M")) \
            if good else ("", "")
        self.trend.set_series(series if good else [], labels)
        self.history_trend.refresh()

    # ------------------------------------------------------------ model workflow
    def selected_effects(self):
        return [n for n, cb in self.effect_checks.items() if cb.isChecked() and not cb.isHidden()]

    def add_effect(self, name):
        cb = self.effect_checks.get(name)
        if cb is None:
            return
        cb.setChecked(True)
        self.refit()

    def reset_model(self):
        if self.latest.result is not None:
            self.model = self.latest.result
            self.model_source = "stored result"
            self.residual_before_um = None
            self._set_checks_from_model(self.model)
            self._show_model()
            self._show_traces(self.model)
            self._show_plot_image(self.latest.png_path)
            self.fit_status_label.setText("")
            self._write_snapshot()

    def refit(self):
        """Run `circdiag fit <capture> --effects ... --json <tmp> --plot <tmp> [--ini <INI>]` (argument list, no shell)."""
        if self.model is None or not self.latest.csv_path:
            self.fit_status_label.setText("refit not possible: no stored capture")
            return
        if not self.config.circdiag_bin:
            self.fit_status_label.setText("refit not possible: the circdiag program was not found")
            return
        self._cancel_refit()
        self.refit_generation += 1
        gen = self.refit_generation
        effects = self.selected_effects()
        self.refit_effects = effects
        json_path = os.path.join(self.tmpdir, "refit-%d.json" % gen)
        png_path = os.path.join(self.tmpdir, "refit-%d.png" % gen)
        args = ["fit", self.latest.csv_path, "--effects", ",".join(effects), "--json", json_path,
                "--plot", png_path]
        if self.config.ini_path:  # the machine's [CIRCDIAG] policy (tolerances, EFFECT_MAX) judges a refit too
            args += ["--ini", self.config.ini_path]
        proc = QProcess(self)
        proc.setProcessChannelMode(QProcess.MergedChannels)
        proc.finished.connect(lambda code, status, p=proc, g=gen, j=json_path, png=png_path:
                              self._refit_finished(p, g, code, status, j, png))
        proc.errorOccurred.connect(lambda err, p=proc, g=gen: self._refit_error(p, g, err))
        self.refit_process = proc
        self.refit_button.setEnabled(False)
        self.fit_status_label.setText("fitting %s ..." % ", ".join(effects))
        proc.start(self.config.circdiag_bin, args)

    def _cancel_refit(self):
        p = self.refit_process
        self.refit_process = None
        self.refit_generation += 1
        if p is not None and p.state() != QProcess.NotRunning:
            p.kill()
            p.waitForFinished(2000)

    def _refit_error(self, proc, gen, err):
        if gen != self.refit_generation:
            return
        if err == QProcess.FailedToStart:
            self.refit_process = None
            self.fit_status_label.setText("refit failed: cannot start %s" % self.config.circdiag_bin)
            self.refit_button.setEnabled(True)
            self.refit_done.emit(False)

    def _refit_finished(self, proc, gen, code, status, json_path, png_path):
        if gen != self.refit_generation:
            return  # a newer result or refit replaced this one
        self.refit_process = None
        out = bytes(proc.readAll()).decode("utf-8", "replace").strip()
        self.refit_button.setEnabled(True)
        if status != QProcess.NormalExit or code != 0:
            last = out.splitlines()[-1] if out else "exit code %s" % code
            self.fit_status_label.setText("refit failed: %s" % last)
            self.refit_done.emit(False)
            return
        data, problem = R.read_json_file(json_path)
        if problem is None:
            problem = R.check_result(data)
        if problem is not None:
            self.fit_status_label.setText("refit failed: %s" % problem)
            self.refit_done.emit(False)
            return
        before = R.number(self.model["model"].get("residual_rms_um")) if self.model else None
        old_names = {e.get("name") for e in self.model["model"]["effects"] if isinstance(e, dict)} \
            if self.model else set()
        change = ["+" + n for n in self.refit_effects if n not in old_names] + \
                 ["-" + n for n in sorted(old_names) if n and n not in self.refit_effects]
        self.residual_before_um = before
        self.model = data
        self.model_source = "refit"
        self._set_checks_from_model(data)
        self._show_model()
        self._show_traces(data)
        self._show_plot_image(png_path)
        self.fit_status_label.setText("refit (%s): residual %s" % (
            ", ".join(change) or "same effects", fmt_um(data["model"].get("residual_rms_um"))))
        self._write_snapshot()
        self.refit_done.emit(True)

    # ------------------------------------------------------------ questions
    def ask(self, title, text, details=""):
        """A Yes/No question in a real QMessageBox (No is the default); True for Yes.

        With $CIRCDIAG_PANEL_TEST_CONTROL a test answers it by clicking the box's real button."""
        box = QMessageBox(QMessageBox.Question, title, text, QMessageBox.Yes | QMessageBox.No, self)
        box.setObjectName("circdiag_question")
        box.setDefaultButton(QMessageBox.No)
        box.setEscapeButton(QMessageBox.No)
        if details:
            box.setInformativeText(details)
        self._asking = True
        self.dialog_open = {"title": title, "text": text, "details": details, "visible": False}
        poll = QTimer(box)

        def answer_if_told():
            if self.dialog_open is not None and not self.dialog_open["visible"] and box.isVisible():
                self.dialog_open.update(visible=True, shown_text=box.text(), shown_title=box.windowTitle(),
                                        shown_details=box.informativeText())
                self._write_snapshot()
            self._read_test_control()   # the tick that opened this box does not run again meanwhile
            if self._test_answers and box.isVisible():
                yes = self._test_answers.pop(0)
                box.button(QMessageBox.Yes if yes else QMessageBox.No).click()
        poll.timeout.connect(answer_if_told)
        poll.start(100)
        try:
            got = box.exec_()
        finally:
            poll.stop()
            self._asking = False
        yes = got == QMessageBox.Yes
        self.dialogs.append({"title": title, "text": text, "details": details, "answer": yes,
                             "was_visible": bool(self.dialog_open and self.dialog_open["visible"])})
        self.dialog_open = None
        self._write_snapshot()
        return yes

    def _read_test_control(self):
        if not self.test_control:
            return
        try:
            with open(self.test_control) as fh:
                lines = fh.read().splitlines()
        except OSError:
            return
        for ln in lines:
            parts = ln.split()
            if len(parts) < 3 or not parts[0].isdigit() or int(parts[0]) <= self._control_seen:
                continue
            self._control_seen = int(parts[0])
            if parts[1] == "answer":
                self._test_answers.append(parts[2] == "yes")
            elif parts[1] == "tab":
                for tabs in (self.side_tabs, self.plot_tabs):
                    for i in range(tabs.count()):
                        if tabs.tabText(i) == " ".join(parts[2:]):
                            tabs.setCurrentIndex(i)
            elif parts[1] == "set" and len(parts) >= 4:
                self._set_widget(parts[2], parts[3])
            elif parts[1] == "click":
                b = self.findChild(QPushButton, parts[2])
                if b is not None:
                    QTimer.singleShot(0, b.click)
            QTimer.singleShot(200, self._write_snapshot)  # what the test asked for, once drawn

    def _set_widget(self, name, value):
        """Test hook `N set OBJECTNAME VALUE`: a spin box's value, a combo box's item (by its data), a
        check box (1/0), as an operator sets them."""
        w = self.findChild(QWidget, name)
        try:
            if isinstance(w, QDoubleSpinBox):
                w.setValue(float(value))
            elif isinstance(w, QComboBox):
                i = w.findData(value)
                if i >= 0:
                    w.setCurrentIndex(i)
            elif isinstance(w, QCheckBox):
                w.setChecked(value.lower() in ("1", "true", "yes", "on"))
        except ValueError:
            pass

    # ------------------------------------------------------------ compensation
    def compensate(self):
        """`circdiag compensate <result> --ini <this INI>` (a dry run) shown, then asked; only Yes runs it
        again with `--write` (a new INI beside the machine's; argument lists, no shell)."""
        if self.compensate_process is not None:
            return
        if not self.latest.json_path:
            self.compensate_text.setPlainText("compensation not possible: no stored result")
            return
        if not self.config.ini_path or not self.config.circdiag_bin:
            self.compensate_text.setPlainText("compensation not possible: %s" % (
                "no machine INI ($INI_FILE_NAME)" if not self.config.ini_path else "the circdiag program was not found"))
            return
        self.compensate_state = {"result": self.latest.json_path, "dry_run": None, "asked": False,
                                 "answer": None, "written": []}
        self._run_compensate("dry-run")

    def _run_compensate(self, stage):
        proc = QProcess(self)
        proc.setProcessChannelMode(QProcess.MergedChannels)
        proc.finished.connect(lambda code, status, p=proc: self._compensate_finished(p, code, status))
        proc.errorOccurred.connect(lambda err, p=proc: self._compensate_finished(p, -1, None)
                                   if err == QProcess.FailedToStart else None)
        self.compensate_process = proc
        self.compensate_stage = stage
        self.compensate_button.setEnabled(False)
        result = self.compensate_state["result"]
        self.compensate_text.setPlainText("circdiag compensate %s%s ..." % (
            os.path.basename(result), " --write" if stage == "write" else " (proposal, nothing written)"))
        args = ["compensate", result, "--ini", self.config.ini_path] + (["--write"] if stage == "write" else [])
        proc.start(self.config.circdiag_bin, args)

    def _compensate_finished(self, proc, code, status):
        if proc is not self.compensate_process:
            return
        self.compensate_process = None
        stage, self.compensate_stage = self.compensate_stage, None
        out = bytes(proc.readAll()).decode("utf-8", "replace").strip()
        ok = status == QProcess.NormalExit and code == 0
        if not ok:
            self.compensate_button.setEnabled(True)
            self.compensate_text.setPlainText("compensation failed: %s" % (out or "exit code %s" % code))
            self.compensate_state["error"] = out or "exit code %s" % code
            self._write_snapshot()
            self.compensate_done.emit(False)
            return
        if stage == "dry-run":
            self.compensate_state["dry_run"] = out
            self.compensate_text.setPlainText(out)
            lines = out.splitlines()
            shown = "\n".join(lines[:40]) + ("\n… (%d more lines in the panel)" % (len(lines) - 40)
                                             if len(lines) > 40 else "")
            self.compensate_state["asked"] = True
            yes = self.ask("circdiag: write a compensated INI?",
                           "Write a new INI beside yours?\n\nYour INI %s is not changed; the new one is "
                           "written beside it and LinuxCNC uses it only when you start it with that INI."
                           % self.config.ini_path, shown)
            self.compensate_state["answer"] = yes
            if yes:
                self._run_compensate("write")
                return
            self.compensate_button.setEnabled(True)
            self.compensate_text.setPlainText(out + "\n\nNothing written (answered No).")
            self._write_snapshot()
            self.compensate_done.emit(False)
            return
        self.compensate_button.setEnabled(True)
        written = [ln[6:] for ln in out.splitlines() if ln.startswith("wrote ") and ln.endswith(".ini")]
        self.compensate_state["written"] = [ln[6:] for ln in out.splitlines() if ln.startswith("wrote ")]
        if written:
            out += "\n\nRestart LinuxCNC with %s and run the test again to see the effect." % written[0]
        self.compensate_text.setPlainText(out)
        self._write_snapshot()
        self.compensate_done.emit(bool(written))

    # ------------------------------------------------------------ running a test
    def test_values(self):
        return (self.centre_x_spin.value(), self.centre_y_spin.value(), self.radius_spin.value(),
                self.feed_spin.value())

    def update_preview(self):
        cx, cy, r, f = self.test_values()
        problem = self.runner.check_parameters(cx, cy, r, f)
        self.plan = None if problem else self.runner.plan(cx, cy, r, f, plane=self.plane(), arc=self.arc())
        self.preview.set_plan(self.plan, self._plane_limits())
        self._write_snapshot()
        return self.plan

    def _plane_limits(self):
        """The soft limits of the test plane's first and second axis ([AXIS_<a>] MIN_LIMIT/MAX_LIMIT)."""
        return tuple(self.config.axis_limits_mm(c.upper()) for c in M.plane_axes(self.plane()))

    def _refuse(self, code, msg):
        self.run_state = {"started": False, "refused": code, "message": msg}
        self.run_message_label.setText("not started: " + msg)
        self.run_message_label.setStyleSheet("color: #c62828")
        self._write_snapshot()
        return False

    def start_circle_test(self):
        """Check, preview, ask, run. Returns True when the test started."""
        cx, cy, r, f = self.test_values()
        problem = self.runner.check_parameters(cx, cy, r, f)
        if problem:
            return self._refuse("parameters", problem)
        if self.runner.find_subroutine() is None:
            return self._refuse("subroutine", "circle_test.ngc is not on [RS274NGC]SUBROUTINE_PATH (%s)" %
                                (":".join(self.config.subroutine_dirs()) or "not set"))
        _lc, stat, _no_lc = self.runner.stat()
        plane, arc = self.plane(), self.arc()
        plan = self.runner.plan(cx, cy, r, f, stat=stat, plane=plane, arc=arc)
        self.plan = plan
        self.preview.set_plan(plan, self._plane_limits())
        if plan.problem:
            return self._refuse("path", plan.problem)
        ready, why = self.runner.machine_state()
        if not ready:
            return self._refuse("feed-override" if "feed override" in why else "machine", why)
        loaded = self.runner.loaded_program()
        mismatch = M.test_mismatch(self.config, r, f)
        bb = plan.bbox_machine()
        A, B = (c.upper() for c in plan.axes)
        zr = plan.summary()["z_range_machine"]
        if plan.z_moved():
            z = ("Z moves (machine Z %.3f now; the program goes to machine Z %.3f .. %.3f)."
                 % (plan.z_machine, zr[0], zr[1]))
        elif plan.z_machine is not None:
            z = ("Z is not moved (the tool stays at machine Z %.3f): make sure the XY path is clear at that height."
                 % plan.z_machine)
        else:
            z = "Z: the present height is unknown; make sure the XY path is clear."
        text = ["Run the circle test now?", "",
                "%sR %g mm, F %g mm/min, centre %s %g %s %g in the work coordinates %s (in machine coordinates the "
                "path reaches %s %.3f .. %.3f, %s %.3f .. %.3f; %s mm from the nearest soft limit)." % (
                    "" if plane == "XY" and not arc else "%s plane (G%d)%s: " % (
                        plane, M.PLANES[plane][0], ", arc of %g° from %g°" % (arc[1], arc[0]) if arc else ""),
                    r, f, A, cx, B, cy, plan.coordinates, A, bb[0], bb[2], B, bb[1], bb[3],
                    "%.1f" % plan.margin_mm if plan.margin_mm is not None else "?"),
                "The path, as LinuxCNC's interpreter runs the program from where the machine is, is drawn in "
                "the preview (rapids dashed).", z]
        if loaded:
            text += ["", "This replaces the loaded program %s; it is opened again (not run) when the test ends."
                     % loaded]
        if mismatch:
            text += ["", "WARNING: the analyser will refuse this test (fault 20 test-mismatch): "
                     + "; ".join(mismatch) + "."]
        self.run_state = {"asked": True, "loaded": loaded, "mismatch": mismatch, "plan": plan.summary()}
        if not self.ask("circdiag: run the circle test?", "\n".join(text)):
            self.run_state.update(started=False, refused="operator")
            self.run_message_label.setText("not started: answered No (nothing was changed)")
            self.run_message_label.setStyleSheet("")
            self._write_snapshot()
            return False
        ready, why = self.runner.machine_state()   # it may have changed while the question was open
        if not ready:
            return self._refuse("feed-override" if "feed override" in why else "machine", why)
        _lc, stat, _no_lc = self.runner.stat()     # and the machine may have been jogged: plan again
        again = self.runner.plan(cx, cy, r, f, stat=stat, plane=plane, arc=arc)
        if again.problem:
            return self._refuse("path", again.problem)
        ok, msg = self.runner.run(again, reload_file=loaded)
        self.run_state.update(started=ok, message=msg)
        if not ok:
            self.run_state["refused"] = "linuxcnc"
        self.run_message_label.setText(msg)
        self.run_message_label.setStyleSheet("" if ok else "color: #c62828")
        self._write_snapshot()
        return ok

    # ------------------------------------------------------------ read-back
    def snapshot(self):
        """The texts the operator sees, read from the widgets."""
        def table(t):
            return [[(t.item(r, c).text() if t.item(r, c) else "") for c in range(t.columnCount())]
                    for r in range(t.rowCount())]
        return {
            "verdict": self.verdict.word_label.text(), "verdict_reason": self.verdict.reason_label.text(),
            "freshness": self.freshness_label.text(), "message": self.message_label.text(),
            "pins_shown": self.pins_label.text(), "pins": self.last_pins,
            "circularity": self.circularity_label.text(), "hysteresis": self.hysteresis_label.text(),
            "g_ccw": self.g_ccw_label.text(), "g_cw": self.g_cw_label.text(), "test": self.test_label.text(),
            "effects": table(self.effects_table), "suggestions": table(self.suggestions_table),
            "residual_rms": self.residual_rms_label.text(), "noise_floor": self.noise_floor_label.text(),
            "before_after": self.before_after_label.text(), "unexplained": self.unexplained_label.text(),
            "model_source": self.model_source_label.text(), "fit_status": self.fit_status_label.text(),
            "recognition": self.recognition_label.text(), "rbf": table(self.rbf_table),
            "history": table(self.history_table), "history_trend": self.history_trend.snapshot(),
            "run_message": self.run_message_label.text(),
            "polar_series": self.polar.drawn_keys(), "polar_magnification": self.polar.magnification,
            "polar_geometry": self._polar_geometry(self.polar), "arc_notes": self.arc_label.text(),
            "series": dict(self.series_view.snapshot(), plots_screen=[self._polar_geometry(p)
                                                                      for p in self.series_view.plots]),
            "plot_tab": self.plot_tabs.tabText(self.plot_tabs.currentIndex()),
            "polar_ring_um": self.polar.ring_um, "selected_effects": self.selected_effects(),
            "result_file": self.latest.json_path,
            "spins": {"radius_mm": self.radius_spin.value(), "feed_mm_min": self.feed_spin.value(),
                      "cx_mm": self.centre_x_spin.value(), "cy_mm": self.centre_y_spin.value()},
            "run_plane": self.plane(), "run_arc": self.arc(),
            "effect_checks_shown": [n for n, cb in self.effect_checks.items() if not cb.isHidden()],
            "preview": self.plan.summary() if self.plan is not None else None,
            "run_state": self.run_state, "compensate_state": self.compensate_state,
            "compensate_text": self.compensate_text.toPlainText(),
            "dialog_open": self.dialog_open, "dialogs": self.dialogs,
            "on_screen": self.isVisible(), "host_tab": self._host_tab(),
            "side_tab": self.side_tabs.tabText(self.side_tabs.currentIndex()),
            "group_titles": self._group_titles(), "panel_file": os.path.abspath(__file__),
            "buttons": {b.objectName(): {"size": [b.width(), b.height()], "hint": [b.sizeHint().width(),
                                                                                  b.sizeHint().height()],
                                         "text": [b.fontMetrics().horizontalAdvance(b.text()),
                                                  b.fontMetrics().height()],
                                         "visible": b.isVisible()}
                        for b in (self.refit_button, self.reset_model_button, self.run_test_button)},
        }

    @staticmethod
    def _polar_geometry(plot):
        """Where the polar plot drew its circle, in screen pixels (a test measures the traces there)."""
        g = plot.geometry
        if not g or not plot.isVisible():
            return g
        c = plot.mapToGlobal(QPoint(0, 0))
        win = plot.window()
        w = plot.mapTo(win, QPoint(0, 0))
        # an embedded window (AXIS's tab: XEmbed) may not know where it is on the screen: the window's
        # X id and the plot's place in it let a test find it (xwininfo -id)
        return dict(g, centre_screen=[c.x() + g["centre_px"][0], c.y() + g["centre_px"][1]],
                    centre_window=[w.x() + g["centre_px"][0], w.y() + g["centre_px"][1]], window_id=int(win.winId()))

    def _group_titles(self):
        """The visible group boxes' titles and where they are on the screen (the tests measure their
        contrast in a screenshot)."""
        out = []
        for g in self.findChildren(QGroupBox):
            if not g.isVisible() or not g.title():
                continue
            opt = QStyleOptionGroupBox()
            g.initStyleOption(opt)
            r = g.style().subControlRect(QStyle.CC_GroupBox, opt, QStyle.SC_GroupBoxLabel, g)
            p = g.mapToGlobal(r.topLeft())
            out.append({"title": g.title(), "x": p.x(), "y": p.y(), "w": r.width(), "h": r.height()})
        return out

    def showEvent(self, ev):
        super().showEvent(ev)
        QTimer.singleShot(0, self._write_snapshot)  # on_screen: a test sees the GUI show this tab

    def hideEvent(self, ev):
        super().hideEvent(ev)
        QTimer.singleShot(0, self._write_snapshot)

    def _host_tab(self):
        """Where the GUI shows this panel as a tab (Probe Basic's user tabs): the tab's title and its
        button's centre on the screen, so that a test clicks it as an operator does; None elsewhere."""
        w = self
        while w is not None and w.parentWidget() is not None:
            host = w.parentWidget()
            tabs = host.parentWidget() if host.parentWidget() is not None else None
            if isinstance(tabs, QTabWidget) and tabs.indexOf(w) >= 0:
                i = tabs.indexOf(w)
                c = tabs.tabBar().mapToGlobal(tabs.tabBar().tabRect(i).center())
                return {"title": tabs.tabText(i), "x": c.x(), "y": c.y(), "current": tabs.currentIndex() == i}
            w = host
        return None

    def _write_snapshot(self):
        if not self.snapshot_path:
            return
        try:
            tmp = self.snapshot_path + ".tmp"
            with open(tmp, "w") as f:
                json.dump(self.snapshot(), f, indent=1, ensure_ascii=False)
            os.replace(tmp, self.snapshot_path)
        except OSError:
            pass
