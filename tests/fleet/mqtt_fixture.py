#!/usr/bin/python3
"""A real mosquitto broker for the fleet tests (CTest fixture `mosquitto`).

    mqtt_fixture.py start STATE_FILE    # a fresh broker on a free loopback port
    mqtt_fixture.py pause STATE_FILE    # stop it (its persistence stays)
    mqtt_fixture.py resume STATE_FILE   # start it again on the same port
    mqtt_fixture.py stop STATE_FILE     # stop it, the folder removed

The broker requires a username and password (allow_anonymous false; the
password hashed by mosquitto_passwd -U from a file, never a command line)
and keeps sessions and queued messages on disk (persistence), so a
collector's persistent session survives a broker restart. As root it runs
as `nobody`. STATE_FILE gets KEY=VALUE lines: URL, PORT, DIR, CREDENTIALS
(a mode-600 file of username=/password= lines, circdiag's format), PID.
"""
import os
import pwd
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def read_state(path):
    state = {}
    with open(path) as f:
        for line in f:
            k, _, v = line.rstrip("\n").partition("=")
            state[k] = v
    return state


def write_state(path, state):
    with open(path + ".tmp", "w") as f:
        for k, v in state.items():
            f.write("%s=%s\n" % (k, v))
    os.replace(path + ".tmp", path)


def wait_port(port, up, timeout_s=20):
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        with socket.socket() as s:
            reachable = s.connect_ex(("127.0.0.1", port)) == 0
        if reachable == up:
            return
        time.sleep(0.05)
    sys.exit("mqtt_fixture: port %d did not become %s" % (port, "reachable" if up else "free"))


def launch(state):
    log = open(os.path.join(state["DIR"], "log"), "a")
    p = subprocess.Popen(["mosquitto", "-c", os.path.join(state["DIR"], "mosquitto.conf")], stdout=log, stderr=log,
                         start_new_session=True)
    state["PID"] = str(p.pid)
    wait_port(int(state["PORT"]), True)


def halt(state):
    pid = int(state.get("PID", "0") or 0)
    if pid > 0:
        try:
            os.kill(pid, signal.SIGTERM)
            for _ in range(400):
                os.kill(pid, 0)
                time.sleep(0.05)
        except ProcessLookupError:
            pass
        try:
            os.waitpid(pid, os.WNOHANG)
        except ChildProcessError:
            pass
    state["PID"] = "0"
    wait_port(int(state["PORT"]), False)


def start(state_file):
    if os.path.exists(state_file):
        stop(state_file)
    top = tempfile.mkdtemp(prefix="circdiag-mqtt-")
    os.chmod(top, 0o755)
    port = free_port()
    password = secrets.token_hex(12)
    passwd = os.path.join(top, "passwd")
    with open(passwd, "w") as f:
        f.write("circdiag:%s\n" % password)
    os.chmod(passwd, 0o600)
    subprocess.run(["mosquitto_passwd", "-U", passwd], check=True)
    credentials = os.path.join(top, "credentials")
    with open(credentials, "w") as f:
        f.write("username=circdiag\npassword=%s\n" % password)
    os.chmod(credentials, 0o600)
    conf = ["listener %d 127.0.0.1" % port, "allow_anonymous false", "password_file " + passwd,
            "persistence true", "persistence_location " + top + "/", "autosave_interval 1",
            "max_queued_messages 100000"]
    if os.getuid() == 0:
        nobody = pwd.getpwnam("nobody")
        conf.append("user nobody")
        os.chown(top, nobody.pw_uid, nobody.pw_gid)
        os.chown(passwd, nobody.pw_uid, nobody.pw_gid)
    with open(os.path.join(top, "mosquitto.conf"), "w") as f:
        f.write("\n".join(conf) + "\n")
    state = {"URL": "tcp://127.0.0.1:%d" % port, "PORT": str(port), "DIR": top, "CREDENTIALS": credentials}
    launch(state)
    write_state(state_file, state)
    print("mosquitto on 127.0.0.1:%d in %s" % (port, top))


def stop(state_file):
    state = read_state(state_file)
    halt(state)
    top = state.get("DIR", "")
    if top.startswith(tempfile.gettempdir() + "/circdiag-mqtt-"):
        shutil.rmtree(top, ignore_errors=True)
    os.unlink(state_file)
    print("mosquitto stopped")


if __name__ == "__main__":
    if len(sys.argv) != 3 or sys.argv[1] not in ("start", "pause", "resume", "stop"):
        sys.exit(__doc__)
    cmd, path = sys.argv[1], sys.argv[2]
    if cmd == "start":
        start(path)
    elif cmd == "stop":
        stop(path)
    else:
        st = read_state(path)
        halt(st) if cmd == "pause" else launch(st)
        write_state(path, st)
