#!/usr/bin/python3
"""hal/sim/run-circle-test --machine-ini without LinuxCNC running: the joints' BACKLASH and COMP_FILE of a
compensated INI (circdiag compensate --write) reach the run's INI for every joint of the machine, Z's too
(the mill's joint 2, the lathe's joint 1), read by LinuxCNC's own INI reader; a missing COMP_FILE is refused.
An injected lag difference that would make an axis lag less than nothing is refused, named from the catalogue's
lag-ms pins (servo_mismatch: ±ms/2 on the plane's two axes).

  runner_machine_ini.py --build BUILD_DIR
"""
import argparse
import importlib.machinery
import importlib.util
import os
import shutil
import sys
import tempfile
import types

HERE = os.path.dirname(os.path.abspath(__file__))
RUNNER = os.path.join(os.path.dirname(os.path.dirname(HERE)), "hal", "sim", "run-circle-test")
FAILED = []


def check(cond, what):
    print(("ok   " if cond else "FAIL ") + what, flush=True)
    if not cond:
        FAILED.append(what)


def runner():
    loader = importlib.machinery.SourceFileLoader("run_circle_test", RUNNER)
    spec = importlib.util.spec_from_loader(loader.name, loader)
    mod = importlib.util.module_from_spec(spec)
    loader.exec_module(mod)
    return mod


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--build", required=True)
    a = p.parse_args()
    mod = runner()
    d = tempfile.mkdtemp(prefix="runner-ini-")
    with open(os.path.join(d, "z.comp"), "w") as f:
        f.write("-100 0.004 -0.004\n100 0.004 -0.004\n")
    ini = os.path.join(d, "compensated.ini")
    with open(ini, "w") as f:
        f.write("[JOINT_0]\nBACKLASH = 0.006\n[JOINT_1]\nBACKLASH = 0.005\n"
                "[JOINT_2]\nCOMP_FILE = z.comp\nCOMP_FILE_TYPE = 1\nBACKLASH = 0.009\n")
    for machine, z_joint in (("mill", 2), ("lathe", 1)):
        ns = types.SimpleNamespace(build=a.build, machine=machine, plane="ZX", lag_ms=10.0, machine_ini=ini,
                                   effects_injected={})
        sets = mod.joint_settings(ns)
        check(abs(float(sets.get((0, "BACKLASH"), "nan")) - 0.006) < 1e-12,
              "%s: X's BACKLASH 0.006 mm from --machine-ini" % machine)
        if machine == "mill":
            check(abs(float(sets.get((2, "BACKLASH"), "nan")) - 0.009) < 1e-12,
                  "mill: Z's (joint 2) BACKLASH 0.009 mm from --machine-ini (was: joints 0 and 1 only)")
            check(sets.get((2, "COMP_FILE")) == os.path.join(d, "z.comp") and sets.get((2, "COMP_FILE_TYPE")) == "1",
                  "mill: Z's COMP_FILE (absolute) and COMP_FILE_TYPE from --machine-ini: %s" % sets.get((2, "COMP_FILE")))
        else:  # the lathe's Z is joint 1: its [JOINT_1] is Z's
            check(abs(float(sets.get((z_joint, "BACKLASH"), "nan")) - 0.005) < 1e-12,
                  "lathe: Z's (joint 1) BACKLASH 0.005 mm from --machine-ini")
            check((2, "BACKLASH") not in sets, "lathe: no joint 2 taken (the lathe has joints 0 and 1)")
        check(sets.get((z_joint, "P")) is not None, "%s: Z's joint %d has the run's servo gain P" % (machine, z_joint))
    os.unlink(os.path.join(d, "z.comp"))
    ns = types.SimpleNamespace(build=a.build, machine="mill", plane="XY", lag_ms=10.0, machine_ini=ini,
                               effects_injected={})
    try:
        mod.joint_settings(ns)
        check(False, "a COMP_FILE that does not exist is refused")
    except mod.BadInput as ex:
        check("[JOINT_2] COMP_FILE" in str(ex) and "\n" not in str(ex), "a missing COMP_FILE is refused: %s" % ex)
    shutil.rmtree(d, ignore_errors=True)
    for plane in ("XY", "ZX"):
        run = types.SimpleNamespace(build=a.build, machine="mill", plane=plane, lag_ms=10.0, cx=0.0, cy=0.0,
                                    radius=50.0, noise=0.0)
        x, y, z = mod.axis_pins(mod.parse_inject("servo_mismatch=8", a.build), run)
        lags = {"XY": (x, y), "ZX": (z, x)}[plane]
        check(abs(lags[0]["lag-ms"] - 14.0) < 1e-9 and abs(lags[1]["lag-ms"] - 6.0) < 1e-9,
              "%s: servo_mismatch 8 ms: the first axis lags 14 ms, the second 6 ms: %s, %s" %
              (plane, lags[0]["lag-ms"], lags[1]["lag-ms"]))
        try:
            mod.axis_pins(mod.parse_inject("servo_mismatch=-30", a.build), run)
            check(False, "%s: servo_mismatch -30 ms with a base lag of 10 ms is refused" % plane)
        except mod.BadInput as ex:
            check(str(ex) == "--inject: servo_mismatch -30 ms is larger than twice the base lag 10 ms",
                  "%s: a lag difference beyond twice the base lag is refused: %s" % (plane, ex))
    print("all checks passed" if not FAILED else "%d checks failed" % len(FAILED))
    return 1 if FAILED else 0


if __name__ == "__main__":
    sys.exit(main())
