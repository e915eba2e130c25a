#!/usr/bin/python3
"""make install as a controller gets it (issue 21, "Installing on a controller").

Installs the build into a DESTDIR with a prefix that is neither /usr nor
/usr/local, then checks what an integrator copies into a machine's INI:
 - every installed *.ini-snippet is read with LinuxCNC's own INI parser
   (linuxcnc.ini), and no value carries an inline '#' comment (LinuxCNC keeps
   it as part of the value);
 - every absolute path the snippets name (the panel's .ui, the post-GUI HAL
   file, the G-code folder, the models) exists in the installed tree, under
   the prefix the install really used; no @placeholder@ is left;
 - the results folder is relative (created by circle_diag, as the user who
   runs LinuxCNC, in the config folder);
 - `make install` does not run the dependency installer (apt-get): that is
   `make deps`.
Exit 0 when all hold, 1 with one line per failed check.
"""
import argparse
import os
import re
import subprocess
import sys
import tempfile

import linuxcnc

PREFIX = "/opt/circdiag-install-test"
failures = []


def check(cond, what):
    print(("ok   " if cond else "FAIL ") + what)
    if not cond:
        failures.append(what)


def sections_and_keys(path):
    """(section, key) of every value line, in file order."""
    out, section = [], None
    for line in open(path, encoding="utf-8"):
        t = line.strip()
        if t.startswith("[") and t.endswith("]"):
            section = t[1:-1]
        elif t and not t.startswith(("#", ";")) and "=" in t and section:
            out.append((section, t.split("=", 1)[0].strip()))
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--build", required=True)
    ap.add_argument("--source", required=True)
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as dest:
        env = dict(os.environ, DESTDIR=dest)
        r = subprocess.run(["cmake", "--install", a.build, "--prefix", PREFIX], env=env,
                           stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        check(r.returncode == 0, "cmake --install into DESTDIR exits 0")
        if r.returncode != 0:
            print(r.stdout[-2000:])
            return 1
        root = dest + PREFIX
        snippets = []
        for d, _, files in os.walk(root):
            snippets += [os.path.join(d, f) for f in files if f.endswith(".ini-snippet")]
        names = sorted(os.path.relpath(s, root) for s in snippets)
        check("share/circdiag/hal/circdiag.ini-snippet" in names and
              "share/circdiag/ui-panel/axis/axis.ini-snippet" in names,
              "both INI snippets installed (found: %s)" % ", ".join(names))
        for s in snippets:
            rel = os.path.relpath(s, root)
            text = open(s, encoding="utf-8").read()
            check("@" not in re.sub(r"#.*", "", text) and not re.search(r"@[A-Z_]+@", text),
                  "%s: no @placeholder@ left" % rel)
            ini = linuxcnc.ini(s)
            for section, key in sections_and_keys(s):
                value = ini.find(section, key)
                check(value is not None and "#" not in value,
                      "%s: [%s] %s read by LinuxCNC has no inline comment (%r)" % (rel, section, key, value))
                for token in (value or "").replace(":", " ").split():
                    if token.startswith("/"):
                        check(token.startswith(PREFIX + "/") and os.path.exists(dest + token),
                              "%s: [%s] %s names %s, installed under the prefix" % (rel, section, key, token))
            results = ini.find("CIRCDIAG", "RESULTS")
            if results is not None:
                check(not os.path.isabs(results), "%s: RESULTS %r is relative to the config folder" % (rel, results))
            commented = re.findall(r"^#\s*\w+ = (/\S+)", text, re.M)
            for token in commented:
                path = token.split(":")[-1]
                if path.startswith("/etc/"):  # the integrator's own file (MQTT credentials), not installed
                    continue
                check(path.startswith(PREFIX + "/") and os.path.exists(dest + path),
                      "%s: commented example path %s installed under the prefix" % (rel, path))
    r = subprocess.run(["make", "-n", "-C", a.source, "install", "BUILD=" + a.build],
                       stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    check(r.returncode == 0, "make -n install runs")
    check("install-deps" not in r.stdout and "apt-get" not in r.stdout,
          "make install does not run the dependency installer (apt-get)")
    print("%d check(s) failed" % len(failures) if failures else "all checks passed")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
