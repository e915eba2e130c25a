"""What the panel tests check on the panel's widgets, shared by the offscreen and the real-GUI tests.

Where a polar plot really drew its traces, measured in an image's pixels:

`angular_coverage(image, centre, r0_px, half_width_px)` walks rays from the plot's centre every
`step_deg` (the angle from the plane's first axis, to the right, towards its second, up) and says for
each whether a trace pixel (a saturated colour: the CCW blue, the CW red, the model green; the rings,
axes and arc-end marks are grey) lies within r0 ± half_width of the centre."""
import math
import re

NUM = r"-?\d+(?:\.\d+)?"


def is_trace_colour(rgb):
    r, g, b = rgb
    return max(r, g, b) - min(r, g, b) > 80


def angular_coverage(image, centre, r0_px, half_width_px, step_deg=2.0, below_dy=None):
    """{angle_deg: True if a trace pixel is on that ray's stretch}; image is a QImage. Pixels more than
    below_dy under the centre (the plot's legend row) are not looked at."""
    cx, cy = centre
    out = {}
    n = int(round(360.0 / step_deg))
    for i in range(n):
        a = math.radians(i * step_deg)
        hit = False
        r = r0_px - half_width_px
        while r <= r0_px + half_width_px and not hit:
            x, y = int(round(cx + r * math.cos(a))), int(round(cy - r * math.sin(a)))
            if 0 <= x < image.width() and 0 <= y < image.height() and (below_dy is None or y - cy < below_dy):
                c = image.pixelColor(x, y)
                hit = is_trace_colour((c.red(), c.green(), c.blue()))
            r += 0.5
        out[i * step_deg] = hit
    return out


def arc_coverage(image, geometry, centre, arc, margin_deg=4.0):
    """(share of the rays on the arc with a trace, rays off the arc with a trace) for a plot whose
    geometry (the panel's polar_geometry) and screen/widget centre are given; arc (start, length) or None."""
    half = 1.3 * geometry["ring_um"] * geometry["px_per_um"] if geometry.get("ring_um") else 0.3 * geometry["r0_px"]
    legend = geometry.get("legend_top_px")
    cov = angular_coverage(image, centre, geometry["r0_px"], half,
                           below_dy=None if legend is None else legend - geometry["centre_px"][1])
    start, length = arc if arc else (0.0, 360.0)
    on = [hit for a, hit in cov.items() if margin_deg <= (a - start) % 360.0 <= length - margin_deg]
    off = [a for a, hit in cov.items() if length + margin_deg <= (a - start) % 360.0 <= 360.0 - margin_deg and hit]
    return (sum(on) / len(on) if on else 0.0), off


def value_u(text):
    """'8.00 ± 0.01 µm' -> (8.0, 0.01, decimals shown): the first parameter of a table cell."""
    m = re.search(r"(%s) ± (%s)" % (NUM, NUM), text or "")
    if not m:
        return None, None, 0
    dec = len(m.group(1).split(".")[1]) if "." in m.group(1) else 0
    return float(m.group(1)), float(m.group(2)), dec


def joint_table_mismatches(rows, series):
    """The series JSON's joint effects whose shown value ± u (within the digits shown) or tests differ
    from the series view's table rows ([effect, value ± u, tests, contribution])."""
    shown = {r[0]: r for r in rows}
    bad = []
    for e in series["model"]["effects"]:
        row = shown.get(e["name"])
        first = next(iter(e["params"]))
        v, u, dec = value_u(row[1]) if row else (None, None, 0)
        tol = 0.5 * 10 ** -dec + 1e-12
        if v is None or abs(v - e["params"][first]) > tol or abs(u - e["params_u"][first]) > tol \
                or row[2] != ", ".join(str(x) for x in e["tests"]):
            bad.append((e["name"], row and row[1], e["params"][first], e["params_u"][first]))
    if len(shown) != len(series["model"]["effects"]):
        bad.append(("rows", len(shown), len(series["model"]["effects"])))
    return bad


def clipped_widgets(top, slack_px=2):
    """The widgets on screen in `top` that are cut: [(objectName or text, needed_px, shown_px)].

    A label is cut when the part of it that its parents leave visible is narrower than its text
    (one line) or, for a word-wrapped label, lower than its text needs at the visible width. A scroll
    area (a table, a scrolled page) is cut when its parents hide part of it: scrolling cannot show
    that part. Labels inside a scroll area's viewport are left out: scrolling shows them."""
    from PyQt5.QtCore import QPoint, QRect
    from PyQt5.QtWidgets import QAbstractScrollArea, QLabel

    def shown_rect(w):
        """The part of w that its parents' rectangles leave on screen, in w's own coordinates."""
        at = w.mapTo(top, QPoint(0, 0))
        r = QRect(at, w.size()) & top.rect()
        p = w.parentWidget()
        while p is not None and p is not top:
            r &= QRect(p.mapTo(top, QPoint(0, 0)), p.size())
            p = p.parentWidget()
        return r.translated(-at.x(), -at.y())

    def inside_scroll_area(w):
        p = w.parentWidget()
        while p is not None and p is not top:
            if isinstance(p, QAbstractScrollArea):
                return True
            p = p.parentWidget()
        return False

    out = []
    for w in top.findChildren(QAbstractScrollArea):
        if w.isVisible() and not inside_scroll_area(w):
            shown = shown_rect(w)
            if shown.width() < w.width() - slack_px or shown.height() < w.height() - slack_px:
                out.append((w.objectName() or type(w).__name__, "%dx%d" % (w.width(), w.height()),
                            "%dx%d" % (shown.width(), shown.height())))
    for lab in top.findChildren(QLabel):
        if not lab.isVisible() or not lab.text() or inside_scroll_area(lab):
            continue
        shown = shown_rect(lab)
        name = lab.objectName() or lab.text()[:40]
        if lab.wordWrap():
            need_h = lab.heightForWidth(max(shown.width(), 1))
            if shown.width() < lab.width() - slack_px or need_h > shown.height() + slack_px:
                out.append((name, need_h, shown.height()))
        else:
            need_w = lab.sizeHint().width()
            if need_w > shown.width() + slack_px:
                out.append((name, need_w, shown.width()))
    return out
