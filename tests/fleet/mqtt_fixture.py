#!/usr/bin/python3
"""A real mosquitto broker for the fleet tests (CTest fixture `mosquitto`).

    mqtt_fixture.py start STATE_FILE    # a fresh broker on a free loopback port
    mqtt_fixture.py start-tls STATE_FILE  # the same, TLS only (mqtts://): certificates made here
    mqtt_fixture.py pause STATE_FILE    # stop it (its persistence stays)
    mqtt_fixture.py resume STATE_FILE   # start it again on the same port
    mqtt_fixture.py stop STATE_FILE     # stop it, the folder removed

The broker requires a username and password (allow_anonymous false; the
password hashed by mosquitto_passwd -U from a file, never a command line)
and keeps sessions and queued messages on disk (persistence), so a
collector's persistent session survives a broker restart. As root it runs
as `nobody`. STATE_FILE gets KEY=VALUE lines: URL, PORT, DIR, CREDENTIALS
(a mode-600 file of username=/password= lines, circdiag's format), PID;
with TLS also CA_FILE (the test CA that signed the broker's certificate,
made with openssl in the broker's folder; clients need no certificate).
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


def make_certificates(top):
    """A CA and the broker's certificate for 127.0.0.1 signed by it (P-256, 2 days)."""
    def run(*args):
        subprocess.run(["openssl"] + list(args), check=True, cwd=top, stdout=subprocess.DEVNULL,
                       stderr=subprocess.DEVNULL)
    key = ["-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1", "-nodes"]
    run("req", "-x509", *key, "-keyout", "ca.key", "-out", "ca.crt", "-days", "2", "-subj", "/CN=circdiag test CA")
    run("req", *key, "-keyout", "server.key", "-out", "server.csr", "-subj", "/CN=127.0.0.1")
    with open(os.path.join(top, "server.ext"), "w") as f:
        f.write("subjectAltName=IP:127.0.0.1\n")
    run("x509", "-req", "-in", "server.csr", "-CA", "ca.crt", "-CAkey", "ca.key", "-CAcreateserial",
        "-out", "server.crt", "-days", "2", "-extfile", "server.ext")
    os.chmod(os.path.join(top, "server.key"), 0o600)
    return ["cafile " + top + "/ca.crt", "certfile " + top + "/server.crt", "keyfile " + top + "/server.key",
            "require_certificate false"]


def start(state_file, tls=False):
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
    if tls:
        conf += make_certificates(top)
    if os.getuid() == 0:
        nobody = pwd.getpwnam("nobody")
        conf.append("user nobody")
        for path in [top, passwd] + ([os.path.join(top, n) for n in ("server.key", "server.crt")] if tls else []):
            os.chown(path, nobody.pw_uid, nobody.pw_gid)
    with open(os.path.join(top, "mosquitto.conf"), "w") as f:
        f.write("\n".join(conf) + "\n")
    state = {"URL": "%s://127.0.0.1:%d" % ("mqtts" if tls else "tcp", port), "PORT": str(port), "DIR": top,
             "CREDENTIALS": credentials}
    if tls:
        state["CA_FILE"] = top + "/ca.crt"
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
    if len(sys.argv) != 3 or sys.argv[1] not in ("start", "start-tls", "pause", "resume", "stop"):
        sys.exit(__doc__)
    cmd, path = sys.argv[1], sys.argv[2]
    if cmd in ("start", "start-tls"):
        start(path, tls=cmd == "start-tls")
    elif cmd == "stop":
        stop(path)
    else:
        st = read_state(path)
        halt(st) if cmd == "pause" else launch(st)
        write_state(path, st)
