"""The effect library as the circdiag program describes it (`circdiag effects
--json`, from algo/effects/): parameters, units, meaning, the default model.
load() reads it once per program; until then the lists are empty."""
import json
import subprocess

# name -> (((param, unit), ...), short meaning), in report order
EFFECTS = {}
# name -> the axis letter of an axis effect ("x", "y", "z"), None for a plane effect (catalogue's "axis")
AXIS_OF = {}
# name -> its names in a series result ("squareness" -> squareness_xy, _zx, _yz; catalogue's "series_names")
SERIES_NAMES = {}
ALWAYS_IN_MODEL = ()
DEFAULT_MODEL = ()
# the circle's own terms (centre, radius: the set-up, not the machine; catalogue's "circle_term")
CIRCLE_TERMS = ()
_loaded_from = None


def load(circdiag_bin):
    """Fill EFFECTS, ALWAYS_IN_MODEL, DEFAULT_MODEL and CIRCLE_TERMS from `circdiag_bin effects --json`.
    Returns "" or a one-line reason the catalogue could not be read (the lists then stay as they were)."""
    global ALWAYS_IN_MODEL, DEFAULT_MODEL, CIRCLE_TERMS, _loaded_from
    if not circdiag_bin:
        return "the circdiag program was not found"
    if _loaded_from == circdiag_bin:
        return ""
    try:
        out = subprocess.run([circdiag_bin, "effects", "--json"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             timeout=30, check=True).stdout
        cat = json.loads(out.decode("utf-8"))
        effects = {e["name"]: (tuple((p["name"], p["unit"]) for p in e["params"]), e["meaning"]) for e in cat["effects"]}
        axis_of = {e["name"]: (e.get("axis") or None) for e in cat["effects"]}
        series_names = {e["name"]: tuple(e.get("series_names") or ()) for e in cat["effects"]}
        always = tuple(e["name"] for e in cat["effects"] if e.get("always_in_model"))
        default = tuple(cat["default_model"])
        circle = tuple(e["name"] for e in cat["effects"] if e.get("circle_term"))
    except (OSError, subprocess.SubprocessError, ValueError, KeyError, TypeError) as ex:
        return "%s effects --json: %s" % (circdiag_bin, str(ex).splitlines()[0] if str(ex) else type(ex).__name__)
    EFFECTS.clear()
    EFFECTS.update(effects)
    AXIS_OF.clear()
    AXIS_OF.update(axis_of)
    SERIES_NAMES.clear()
    SERIES_NAMES.update(series_names)
    ALWAYS_IN_MODEL, DEFAULT_MODEL, CIRCLE_TERMS, _loaded_from = always, default, circle, circdiag_bin
    return ""


def in_plane(name, axes):
    """True when the catalogue's effect `name` is one of a test whose plane has the axes `axes`
    (("z", "x") for ZX): a plane effect always, an axis effect when its axis is one of the plane's."""
    axis = AXIS_OF.get(name)
    return axis is None or axis in axes


def effects_in_plane(axes):
    """The catalogue's effects of a test in the plane with `axes`, in report order."""
    return [n for n in EFFECTS if in_plane(n, axes)]


RBF_THRESHOLD = 0.7


def unit_of(effect, param):
    for p, u in EFFECTS.get(effect, ((),))[0]:
        if p == param:
            return u
    return ""


def format_params(effect, params):
    """'8.01 µm' or '0.52 µm, ms 12.3 ms'; the first parameter unlabelled, the others with their key."""
    if not isinstance(params, dict):
        return "?"
    known = [p for p, _ in EFFECTS.get(effect, ((),))[0]]
    keys = [k for k in known if k in params] + [k for k in params if k not in known]
    parts = []
    for k in keys:
        v = params[k]
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            parts.append("%s=?" % k)
            continue
        u = unit_of(effect, k)
        first_unlabelled = k in known and known.index(k) == 0 and k != "x"
        label = "" if first_unlabelled else "%s " % k.replace("_mm", "")
        parts.append("%s%.3g %s" % (label, v, u) if u else "%s%.3g" % (label, v))
    return ", ".join(parts)
