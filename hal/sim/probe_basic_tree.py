"""The real Probe Basic 0.6.8 (with QtPyVCP 5.1.0 and HiYaPyCo 0.7.0) made runnable here.

Probe Basic is not a Debian package; its unmodified source is in the
shared vendor folder (/work/shared/vendor, $CIRCDIAG_VENDOR; its README
says what it is). This module does what Debian's build of it does, once:
copies the three source trees into a folder every user (the HAL user `cnc`)
can read, compiles the Qt files with QtPyVCP's own `qcompile` (pyuic5 on
every .ui, pyrcc5 on probe_basic.qrc), and writes the `probe_basic`
launcher that `[DISPLAY] DISPLAY = probe_basic` runs. Used by
gui_harness.py (the GUI test panel_probe_basic_tab, run-circle-test --ui
probe_basic).
"""
import os
import shutil
import subprocess
import tempfile

VERSIONS = ("probe_basic-0.6.8", "qtpyvcp-5.1.0", "hiyapyco-0.7.0")
CACHE = "/var/tmp/circdiag-probe-basic-0.6.8"
WINDOW_SIZE = (1939, 1137)   # Probe Basic's main window, fixed
SCREEN = "1960x1160x24"      # the smallest Xvfb screen it fits on


def vendor_dir(repo):
    cands = [os.environ.get("CIRCDIAG_VENDOR", ""), "/work/shared/vendor",
             os.path.join(repo, "..", "shared", "vendor"), os.path.join(repo, "..", "..", "shared", "vendor")]
    for c in cands:
        if c and all(os.path.isdir(os.path.join(c, v)) for v in VERSIONS):
            return os.path.abspath(c)
    return None


def python_path(tree):
    return [os.path.join(tree, "qtpyvcp-5.1.0", "src"), os.path.join(tree, "probe_basic-0.6.8", "src"),
            os.path.join(tree, "hiyapyco-0.7.0")]


def config_dir(tree):
    """Probe Basic's own sim config (custom_config.yml, hallib/probe_basic_postgui.hal)."""
    return os.path.join(tree, "probe_basic-0.6.8", "configs", "probe_basic")


def launcher(tree):
    return os.path.join(tree, "bin", "probe_basic")


def prepare(repo, log=print):
    """The ready tree (cached in CACHE), or raise RuntimeError saying what is missing."""
    if os.path.exists(os.path.join(CACHE, "ready")):
        return CACHE
    src = vendor_dir(repo)
    if src is None:
        raise RuntimeError("Probe Basic's source is not here: set CIRCDIAG_VENDOR to the folder holding %s"
                           % ", ".join(VERSIONS))
    parent = os.path.dirname(CACHE)
    tmp = tempfile.mkdtemp(prefix=".circdiag-probe-basic-", dir=parent)
    try:
        for v in VERSIONS:
            shutil.copytree(os.path.join(src, v), os.path.join(tmp, v))
        env = dict(os.environ, PYTHONPATH=":".join(python_path(tmp)))
        r = subprocess.run(["/usr/bin/python3", "-m", "qtpyvcp.tools.qcompile",
                            os.path.join(tmp, "probe_basic-0.6.8", "src"),
                            os.path.join(tmp, "qtpyvcp-5.1.0", "src", "qtpyvcp")],
                           cwd=tmp, env=env, capture_output=True, text=True, timeout=300)
        # without about_ui.py Probe Basic hangs with no window (vendor/README.md)
        if r.returncode != 0 or not os.path.exists(os.path.join(tmp, "probe_basic-0.6.8", "src", "probe_basic",
                                                                "about_ui.py")):
            raise RuntimeError("qcompile failed (pyuic5/pyrcc5: Debian's pyqt5-dev-tools): %s"
                               % (r.stdout + r.stderr)[-1500:])
        os.makedirs(os.path.join(tmp, "bin"))
        with open(launcher(tmp), "w") as f:
            # Debian's python (linuxcnc, hal, PyQt5), not another python3 on PATH
            f.write("#!/usr/bin/python3\nimport sys\nsys.path[:0] = %r\n"
                    "from probe_basic import main\nsys.exit(main())\n" % python_path(CACHE))
        for root, dirs, files in os.walk(tmp):
            for n in dirs:
                os.chmod(os.path.join(root, n), 0o755)
            for n in files:
                os.chmod(os.path.join(root, n), 0o644)
        os.chmod(launcher(tmp), 0o755)
        os.chmod(tmp, 0o755)
        open(os.path.join(tmp, "ready"), "w").close()
        if os.path.exists(CACHE):
            shutil.rmtree(CACHE)
        os.rename(tmp, CACHE)
        log("Probe Basic prepared in %s (from %s)" % (CACHE, src))
    finally:
        if os.path.exists(tmp):
            shutil.rmtree(tmp, ignore_errors=True)
    return CACHE
