"""The effect library as DESIGN.md names it: parameters, units, meaning."""

# name -> (((param, unit), ...), short meaning)
EFFECTS = {
    "center": ((("x", "µm"), ("y", "µm")), "set-up offset of the circle centre"),
    "radius": ((("dr", "µm"),), "mean radius error (servo lag, length calibration)"),
    "scale_mismatch": ((("ppm", "µm/m"),), "X scale error minus Y scale error"),
    "squareness": ((("urad", "µrad"),), "X-Y out-of-squareness"),
    "servo_mismatch": ((("ms", "ms"),), "X lag minus Y lag (1/Kv difference)"),
    "backlash_x": ((("um", "µm"),), "lost motion at X reversal"),
    "backlash_y": ((("um", "µm"),), "lost motion at Y reversal"),
    "reversal_spike_x": ((("um", "µm"), ("ms", "ms")), "friction spike after X reverses"),
    "reversal_spike_y": ((("um", "µm"), ("ms", "ms")), "friction spike after Y reverses"),
    "lateral_play_x": ((("um", "µm"),), "sideways shift of X when Y reverses"),
    "lateral_play_y": ((("um", "µm"),), "sideways shift of Y when X reverses"),
    "cyclic_x": ((("um", "µm"), ("pitch_mm", "mm")), "periodic error along X"),
    "cyclic_y": ((("um", "µm"), ("pitch_mm", "mm")), "periodic error along Y"),
    "straightness_x": ((("um", "µm"),), "bow of X travel"),
    "straightness_y": ((("um", "µm"),), "bow of Y travel"),
    "vibration": ((("um", "µm"), ("hz", "Hz")), "vibration in time"),
    "drift": ((("x", "µm/min"), ("y", "µm/min")), "thermal drift of the centre"),
}
ALWAYS_IN_MODEL = ("center",)
DEFAULT_MODEL = ("center", "radius", "scale_mismatch", "squareness", "servo_mismatch", "backlash_x", "backlash_y")
RECOGNITION_CLASSES = ("backlash", "reversal_spike", "cyclic_x", "cyclic_y", "scale_mismatch")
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
