#!/usr/bin/python3
"""Headless "display" of the circdiag simulated machine.

LinuxCNC starts it as `headless_display.py -ini /abs/path.ini` in place of
a GUI and shuts down when it exits. It resets E-stop, switches the machine
on, homes, then performs the steps in $CIRCDIAG_STEPS (a ';'-separated
list) and writes what it saw to $CIRCDIAG_STATUS (JSON):

  run=PROG                  run a G-code file to its end
  run=PROG@abort:S          ... and abort it S s after the capture started
  run=PROG@pause:S:D        ... pause (feed hold) it S s after the capture started, for D s
  run=PROG@kill:S           ... SIGKILL the analyser S s after the capture started
                            (LinuxCNC 2.9 cannot reload a killed userspace
                            component: the next LinuxCNC start brings it back)
  run=PROG@stall:S:D        ... SIGSTOP the analyser for D s (the stream overruns)
  signal=STOP|KILL|CONT     send the signal to the analyser now (not during a program); for
                            STOP and KILL wait until circle-capture.gate-ok and
                            analyser-alive fall and record the time from the signal
                            (gate_fall_s), for CONT until analyser-alive is back
  tmax                      record the functions' time/tmax (realtime cost; tmax is
                            reset at the start of each run, so it is the test's maximum)
  sleep=S                   wait S seconds
  estop                     E-stop the machine, record the pins and the analyser's
                            status.json while it is off, then reset, switch on and
                            home again (the gate's lifetime)
  unhome                    un-home all joints, record the same, home again
  ferror                    trip a following error (X's simulated motor shakes 7 mm;
                            LinuxCNC switches the machine off), record the same, on again

After each run it waits until the analyser has handled the test (if one was
captured) and records the circle-diag.* pins, the operator messages and
whether the program reached its end. PROG is relative to [DISPLAY]PROGRAM_PREFIX.
"""
import json
import os
import signal
import subprocess
import sys
import time

import hal
import linuxcnc

TIMEOUT_S = float(os.environ.get("CIRCDIAG_STEP_TIMEOUT", "120"))


def log(*a):
    print("headless:", *a, file=sys.stderr, flush=True)


class Machine:
    def __init__(self, ini_path):
        self.ini_path = ini_path
        self.ini = linuxcnc.ini(ini_path)
        self.c = linuxcnc.command()
        self.s = linuxcnc.stat()
        self.e = linuxcnc.error_channel()
        self.messages = []
        self.h = hal.component("circdiag-headless")  # hal.get_value needs a component
        self.h.ready()

    def poll(self):
        self.s.poll()
        while True:
            m = self.e.poll()
            if not m:
                break
            kind, text = m
            kinds = {linuxcnc.NML_ERROR: "error", linuxcnc.OPERATOR_ERROR: "error",
                     linuxcnc.NML_TEXT: "text", linuxcnc.OPERATOR_TEXT: "text",
                     linuxcnc.NML_DISPLAY: "display", linuxcnc.OPERATOR_DISPLAY: "display"}
            self.messages.append({"kind": kinds.get(kind, str(kind)), "text": text.strip()})
            log("message:", text)

    def wait(self, cond, what, timeout=TIMEOUT_S):
        t0 = time.time()
        while time.time() - t0 < timeout:
            self.poll()
            if cond():
                return True
            time.sleep(0.02)
        raise RuntimeError("timeout waiting for " + what)

    def start(self):
        self.wait(lambda: True, "status")
        self.c.state(linuxcnc.STATE_ESTOP_RESET)
        self.c.wait_complete()
        self.c.state(linuxcnc.STATE_ON)
        self.c.wait_complete()
        self.wait(lambda: self.s.task_state == linuxcnc.STATE_ON, "machine on")
        self.c.mode(linuxcnc.MODE_MANUAL)
        self.c.wait_complete()
        self.poll()
        if not all(self.s.homed[i] for i in range(self.s.joints)):  # E-stop and f-errors keep the homes
            self.c.teleop_enable(0)  # joints are homed in joint mode
            self.c.wait_complete()
            self.c.home(-1)
            self.wait(lambda: all(self.s.homed[i] for i in range(self.s.joints)), "homing")
        self.c.mode(linuxcnc.MODE_AUTO)
        self.c.wait_complete()

    def pin(self, name):
        try:
            return hal.get_value(name)
        except Exception:
            return None


def diag_status(m):
    """The analyser's status.json as it is now (the results folder of [CIRCDIAG]RESULTS)."""
    res = m.ini.find("CIRCDIAG", "RESULTS") or ""
    path = os.path.join(os.path.dirname(m.ini_path), res, "status.json")
    try:
        with open(path) as f:
            return json.load(f)
    except (OSError, ValueError):
        return None


def estop(m, kind="estop"):
    first_message = len(m.messages)
    if kind == "estop":
        m.c.state(linuxcnc.STATE_ESTOP)
        m.c.wait_complete()
        m.wait(lambda: m.s.task_state == linuxcnc.STATE_ESTOP, "E-stop")
    elif kind == "ferror":
        # a following-error trip: X's motor (the sim's axis_error_sim) shakes 7 mm, beyond the INI's
        # MIN_FERROR, LinuxCNC reports the joint's following error and switches the machine off
        hal.set_p("aes-x.vibration-hz", "20")
        hal.set_p("aes-x.vibration-um", "7000")
        m.wait(lambda: m.s.task_state != linuxcnc.STATE_ON, "following-error trip (machine off)")
        hal.set_p("aes-x.vibration-um", "0")
    else:
        m.c.mode(linuxcnc.MODE_MANUAL)
        m.c.wait_complete()
        m.c.teleop_enable(0)  # joints are un-homed in joint mode
        m.c.wait_complete()
        for j in range(m.s.joints):
            m.c.unhome(j)
            m.c.wait_complete()
        m.wait(lambda: not any(m.s.homed[i] for i in range(m.s.joints)), "un-homed")
    time.sleep(0.5)
    pins = diag_pins()
    st = diag_status(m)
    m.start()
    time.sleep(0.3)
    return {"step": kind, "pins": pins, "diag_status": st, "pins_after_rehome": diag_pins(),
            "errors": [x["text"] for x in m.messages[first_message:] if x["kind"] == "error"]}


def diag_pins():
    out = {}
    try:
        for p in hal.get_info_pins():
            n = p["NAME"]
            if n.startswith("circle-diag.") or n.startswith("circle-capture."):
                out[n] = p["VALUE"]
    except Exception as ex:  # noqa: BLE001
        out["error"] = str(ex)
    return out


def analyser_pid():
    out = subprocess.run(["halcmd", "show", "comp", "circle-diag"], capture_output=True, text=True).stdout
    for line in out.splitlines():
        f = line.split()
        if len(f) >= 4 and f[1] == "User" and f[2] == "circle-diag":  # ID Type Name PID State
            try:
                return int(f[3])
            except ValueError:
                pass
    return None


def analyser_rss_kb(pid=None):
    pid = pid or analyser_pid()
    try:
        with open("/proc/%d/status" % pid) as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1])
    except (OSError, TypeError, ValueError):
        pass
    return None


def signal_analyser(m, name):
    """Signal the analyser and time the realtime watchdog's reaction (gate-ok falling)."""
    pid = analyser_pid()
    if pid is None:
        raise RuntimeError("analyser pid not found")
    before = diag_pins()
    sig = {"STOP": signal.SIGSTOP, "KILL": signal.SIGKILL, "CONT": signal.SIGCONT}[name]
    t0 = time.monotonic()
    os.kill(pid, sig)
    want_alive = name == "CONT"
    elapsed = None
    while time.monotonic() - t0 < 10.0:
        alive, gate = m.pin("circle-capture.analyser-alive"), m.pin("circle-capture.gate-ok")
        if (alive and want_alive) or (not want_alive and alive is False and gate is False):
            elapsed = time.monotonic() - t0
            break
        time.sleep(0.001)
    log("signal %s to pid %d: %s after %s s" % (name, pid, "alive" if want_alive else "gate-ok fell", elapsed))
    time.sleep(0.1)
    return {"step": "signal", "signal": name, "pid": pid, "pins_before": before,
            ("alive_again_s" if want_alive else "gate_fall_s"): elapsed, "pins": diag_pins()}


TIMED_FUNCTIONS = ("circle-capture", "aes-x", "aes-y", "motion-controller")
TIME_SAMPLES = {}  # function -> `.time` of the periods sampled during the last captures


def interp_state(m):
    """The interpreter's modal state and the machine position, as a GUI sees them (linuxcnc.stat)."""
    m.poll()
    # gcodes[0], mcodes[0] and settings[0] are the interpreter's line number, not a mode
    return {"gcodes": sorted(g for g in m.s.gcodes[1:] if g >= 0), "mcodes": sorted(c for c in m.s.mcodes[1:] if c >= 0),
            "settings": list(m.s.settings), "position": list(m.s.actual_position[:3])}


def run_program(m, prog, action):
    prefix = m.ini.find("DISPLAY", "PROGRAM_PREFIX") or ""
    path = prog if os.path.isabs(prog) else os.path.join(prefix, prog)
    seq0 = m.pin("circle-capture.test-seq") or 0
    n_msg = len(m.messages)
    m.c.mode(linuxcnc.MODE_AUTO)
    m.c.wait_complete()
    m.c.program_open(path)
    m.c.wait_complete()
    before = interp_state(m)
    for f in TIMED_FUNCTIONS:
        subprocess.run(["halcmd", "setp", f + ".tmax", "0"], capture_output=True)
    TIME_SAMPLES.clear()
    m.c.auto(linuxcnc.AUTO_RUN, 0)
    kind, args = (action.split(":")[0], [float(x) for x in action.split(":")[1:]]) if action else ("", [])
    t_capture = None
    done_action = False
    t0 = time.time()
    m.wait(lambda: m.s.interp_state != linuxcnc.INTERP_IDLE or time.time() - t0 > 1.0, "program start", 10)
    while True:
        m.poll()
        if t_capture is None and (m.pin("circle-capture.state") or 0) != 0:
            t_capture = time.time()
        if t_capture is not None and (m.pin("circle-capture.state") or 0) != 0:
            # One servo period's `.time` of each function, every poll while
            # the capture runs: a sample of periods for the mean cost.
            for f in TIMED_FUNCTIONS:
                v = m.pin(f + ".time")
                if v is not None:
                    TIME_SAMPLES.setdefault(f, []).append(int(v))
        if kind and not done_action and t_capture is not None and time.time() - t_capture >= args[0]:
            done_action = True
            log("action", action)
            if kind == "abort":
                m.c.abort()
                m.c.wait_complete()
            elif kind == "pause":
                m.c.auto(linuxcnc.AUTO_PAUSE)
                time.sleep(args[1])
                m.c.auto(linuxcnc.AUTO_RESUME)
            elif kind in ("kill", "stall"):
                pid = analyser_pid()
                if pid is None:
                    raise RuntimeError("analyser pid not found")
                if kind == "kill":
                    os.kill(pid, signal.SIGKILL)
                else:
                    os.kill(pid, signal.SIGSTOP)
                    time.sleep(args[1])
                    os.kill(pid, signal.SIGCONT)
            else:
                raise RuntimeError("unknown action " + kind)
        if m.s.interp_state == linuxcnc.INTERP_IDLE and m.s.queue == 0 and (not kind or done_action or
                                                                           t_capture is None):
            break
        if time.time() - t0 > TIMEOUT_S:
            raise RuntimeError("program did not end in %.0f s" % TIMEOUT_S)
        time.sleep(0.01)
    # let the capture's end marker through, then wait for the analyser
    # (state 3: the end marker waits for room in the stream, e.g. the analyser is dead)
    m.wait(lambda: (m.pin("circle-capture.state") or 0) in (0, 3), "capture end", 10)
    seq = m.pin("circle-capture.test-seq") or 0
    handled = None
    if seq != seq0 and kind != "kill":
        t1 = time.time()
        m.wait(lambda: (m.pin("circle-diag.last-test-seq") or 0) >= seq and not m.pin("circle-diag.testing"),
               "the analyser", 60)
        handled = time.time() - t1
    time.sleep(0.1)
    m.poll()
    msgs = m.messages[n_msg:]
    rss = analyser_rss_kb() if kind != "kill" else None
    return {"step": "run", "program": prog, "action": action, "test_seq": seq, "captured": seq != seq0,
            "analysis_wait_s": handled, "analyser_rss_kb": rss, "messages": msgs,
            "completed": any(x["text"].startswith("circdiag: program end") for x in msgs),
            "aborted": any(x["kind"] == "error" for x in msgs), "pins": diag_pins(), "diag_status": diag_status(m),
            "before": before, "after": interp_state(m)}


def tmax():
    out = subprocess.run(["halcmd", "-s", "show", "param", "*.tmax"], capture_output=True, text=True).stdout
    res = {}
    for line in out.splitlines():
        f = line.split()
        if len(f) >= 5 and f[-1].endswith(".tmax"):
            res[f[-1]] = int(f[3])
    pins = subprocess.run(["halcmd", "-s", "show", "pin", "*.time"], capture_output=True, text=True).stdout
    for line in pins.splitlines():
        f = line.split()
        if len(f) >= 5 and f[4].endswith(".time"):
            res[f[4]] = int(f[3])
    mean = {f + ".time-mean": int(round(sum(v) / len(v))) for f, v in TIME_SAMPLES.items() if v}
    samples = {f: len(v) for f, v in TIME_SAMPLES.items()}

    def quantiles(values):  # nearest rank, one sort
        ordered = sorted(values)
        at = lambda q: ordered[min(len(ordered) - 1, int(q * len(ordered)))]
        return {"median": at(0.5), "p99": at(0.99)}

    # On a non-realtime kernel tmax is the worst preemption of the test;
    # the median and the 99th percentile of the sampled periods say what
    # the code itself costs.
    spread = {f: quantiles(v) for f, v in TIME_SAMPLES.items() if v}
    return {"step": "tmax", "clocks": res, "mean_clocks": mean, "periods_sampled": samples,
            "sampled_quantiles": spread}


def main():
    ini_path = sys.argv[sys.argv.index("-ini") + 1] if "-ini" in sys.argv else os.environ["INI_FILE_NAME"]
    status_path = os.environ.get("CIRCDIAG_STATUS", "headless-status.json")
    steps = [s for s in os.environ.get("CIRCDIAG_STEPS", "run=run_circle_test.ngc").split(";") if s]
    status = {"ok": False, "steps": [], "error": None}
    m = Machine(ini_path)
    try:
        m.start()
        for st in steps:
            log("step", st)
            if st.startswith("run="):
                prog, _, action = st[4:].partition("@")
                status["steps"].append(run_program(m, prog, action))
            elif st.startswith("sleep="):
                time.sleep(float(st[6:]))
                status["steps"].append({"step": "sleep", "pins": diag_pins()})
            elif st.startswith("signal="):
                status["steps"].append(signal_analyser(m, st[7:]))
            elif st in ("estop", "unhome", "ferror"):
                status["steps"].append(estop(m, st))
            elif st == "tmax":
                status["steps"].append(tmax())
            else:
                raise RuntimeError("unknown step " + st)
        status["ok"] = True
    except Exception as ex:  # noqa: BLE001
        status["error"] = str(ex)
        log("error:", ex)
    finally:
        tmp = status_path + ".tmp"
        with open(tmp, "w") as f:
            json.dump(status, f, indent=1)
        os.replace(tmp, status_path)
        try:
            m.c.state(linuxcnc.STATE_OFF)
        except Exception:  # noqa: BLE001
            pass
    sys.exit(0 if status["ok"] else 1)


if __name__ == "__main__":
    main()
