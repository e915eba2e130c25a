"""Where things are: the INI's [CIRCDIAG] section, the results folder, the circdiag binary."""
import os
import shutil

HERE = os.path.dirname(os.path.realpath(__file__))
REPO = os.path.dirname(os.path.dirname(HERE))


def read_ini(path):
    """{section: {key: value}} as LinuxCNC reads it (first value wins); {} on any problem."""
    out = {}
    try:
        with open(path, "r", encoding="utf-8", errors="replace") as f:
            section = None
            for line in f:
                s = line.strip()
                if not s or s[0] in "#;":
                    continue
                if s.startswith("["):
                    section = s[1:s.find("]")].strip() if "]" in s else None
                    out.setdefault(section, {})
                    continue
                if section is None or "=" not in s:
                    continue
                k, v = s.split("=", 1)
                out[section].setdefault(k.strip(), v.strip())
    except OSError:
        return {}
    return out


def ini_path_from_env():
    p = os.environ.get("INI_FILE_NAME") or os.environ.get("EMC2_INI_FILE") or ""
    return p if p and os.path.isfile(p) else None


class PanelConfig:
    def __init__(self, ini_path=None, results=None, circdiag_bin=None, max_age_s=None):
        self.ini_path = ini_path or ini_path_from_env()
        self.ini = read_ini(self.ini_path) if self.ini_path else {}
        self.ini_dir = os.path.dirname(os.path.abspath(self.ini_path)) if self.ini_path else os.getcwd()
        cd = self.ini.get("CIRCDIAG", {})
        self.results = self._path(results or os.environ.get("CIRCDIAG_RESULTS") or cd.get("RESULTS") or "")
        try:
            self.max_age_s = float(max_age_s if max_age_s is not None else cd.get("MAX_AGE_S", 86400))
        except ValueError:
            self.max_age_s = 86400.0
        self._circdiag_given = circdiag_bin
        self._cd = cd
        self._circdiag_bin = circdiag_bin or self._find_circdiag(cd)

    @property
    def circdiag_bin(self):
        """The circdiag program, looked for again if it vanished (e.g. during a rebuild)."""
        b = self._circdiag_bin
        if not (b and os.path.isfile(b) and os.access(b, os.X_OK)):
            b = self._circdiag_given if self._circdiag_given and os.path.isfile(self._circdiag_given) \
                else self._find_circdiag(self._cd)
            self._circdiag_bin = b or self._circdiag_bin
        return b

    def _path(self, p):
        if not p:
            return ""
        p = os.path.expanduser(p)
        return p if os.path.isabs(p) else os.path.normpath(os.path.join(self.ini_dir, p))

    def _find_circdiag(self, cd):
        cands = [os.environ.get("CIRCDIAG_BIN", ""), self._path(cd.get("CLI", ""))]
        analyser = self._path(cd.get("ANALYSER", ""))
        if analyser:
            cands.append(os.path.join(os.path.dirname(os.path.dirname(analyser)), "cli", "circdiag"))
            cands.append(os.path.join(os.path.dirname(analyser), "circdiag"))
        cands.append(shutil.which("circdiag") or "")
        cands.append(os.path.join(REPO, "build", "cli", "circdiag"))
        for c in cands:
            if c and os.path.isfile(c) and os.access(c, os.X_OK):
                return c
        return ""

    def value(self, section, key, default=None):
        return self.ini.get(section, {}).get(key, default)

    def subroutine_dirs(self):
        raw = self.value("RS274NGC", "SUBROUTINE_PATH", "") or ""
        dirs = [self._path(d.strip()) for d in raw.split(":") if d.strip()]
        prefix = self.value("DISPLAY", "PROGRAM_PREFIX", "")
        if prefix:
            dirs.append(self._path(prefix))
        return dirs

    def axis_limits_mm(self, axis):
        try:
            return (float(self.value("AXIS_" + axis, "MIN_LIMIT")), float(self.value("AXIS_" + axis, "MAX_LIMIT")))
        except (TypeError, ValueError):
            return None
