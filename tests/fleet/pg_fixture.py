#!/usr/bin/python3
"""A real PostgreSQL cluster for the fleet tests (CTest fixture `postgresql`).

    pg_fixture.py start STATE_FILE   # initdb + pg_ctl start on a free loopback port
    pg_fixture.py pause STATE_FILE   # pg_ctl stop (the data stays)
    pg_fixture.py resume STATE_FILE  # pg_ctl start again on the same port
    pg_fixture.py stop STATE_FILE    # pg_ctl stop, the folder removed

The cluster lives in a fresh folder under /tmp, owned by an unprivileged
user when run as root (PostgreSQL refuses to run as root): `nobody`.
Password authentication (scram-sha-256) for user `circdiag`; the password is
in a pgpass file (mode 600) that the tests hand to libpq as PGPASSFILE, never
on a command line. STATE_FILE gets KEY=VALUE lines: URL, PGPASSFILE, DIR, PORT.
"""
import glob
import os
import pwd
import secrets
import shutil
import socket
import subprocess
import sys
import tempfile


def pg_bin(name):
    found = sorted(glob.glob("/usr/lib/postgresql/*/bin/" + name))
    if not found:
        sys.exit("pg_fixture: %s not found (scripts/install-deps installs postgresql)" % name)
    return found[-1]


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def as_owner(owner, argv, **kw):
    """Runs argv as `owner` (a pwd entry) when we are root, else as ourselves."""
    if os.getuid() == 0:
        def drop():
            os.setgid(owner.pw_gid)
            os.setgroups([])
            os.setuid(owner.pw_uid)
        kw["preexec_fn"] = drop
    return subprocess.run(argv, check=True, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, **kw)


def read_state(path):
    state = {}
    with open(path) as f:
        for line in f:
            k, _, v = line.rstrip("\n").partition("=")
            state[k] = v
    return state


def start(state_file):
    if os.path.exists(state_file):  # a cluster left by an interrupted run
        stop(state_file)
    owner = pwd.getpwnam("nobody") if os.getuid() == 0 else pwd.getpwuid(os.getuid())
    top = tempfile.mkdtemp(prefix="circdiag-pg-")
    os.chmod(top, 0o755)
    data = os.path.join(top, "data")
    os.mkdir(data, 0o700)
    password = secrets.token_hex(16)
    pwfile = os.path.join(top, "initdb-pw")
    with open(pwfile, "w") as f:
        f.write(password + "\n")
    os.chmod(pwfile, 0o600)
    if os.getuid() == 0:
        for p in (top, data, pwfile):
            os.chown(p, owner.pw_uid, owner.pw_gid)
    env = dict(os.environ, LC_ALL="C.UTF-8", LANG="C.UTF-8")
    as_owner(owner, [pg_bin("initdb"), "-D", data, "-U", "circdiag", "--auth=scram-sha-256",
                     "--pwfile=" + pwfile, "-E", "UTF8", "--no-sync"], env=env, cwd=top)
    os.unlink(pwfile)
    port = free_port()
    opts = "-p %d -k %s -c listen_addresses=127.0.0.1 -c fsync=off" % (port, top)
    as_owner(owner, [pg_bin("pg_ctl"), "-D", data, "-l", os.path.join(top, "log"), "-o", opts, "-w", "-t", "60",
                     "start"], env=env, cwd=top)
    pgpass = os.path.join(top, "pgpass")
    with open(pgpass, "w") as f:
        f.write("127.0.0.1:%d:*:circdiag:%s\n" % (port, password))
    os.chmod(pgpass, 0o600)  # libpq ignores a pgpass others can read
    subprocess.run([pg_bin("createdb"), "-h", "127.0.0.1", "-p", str(port), "-U", "circdiag", "circdiag"],
                   check=True, env=dict(env, PGPASSFILE=pgpass))
    with open(state_file, "w") as f:
        f.write("URL=postgresql://circdiag@127.0.0.1:%d/circdiag\n" % port)
        f.write("PGPASSFILE=%s\nDIR=%s\nPORT=%d\nOWNER=%s\nOPTS=%s\n" % (pgpass, top, port, owner.pw_name, opts))
    print("PostgreSQL on 127.0.0.1:%d in %s (as %s)" % (port, top, owner.pw_name))


def stop(state_file):
    state = read_state(state_file)
    top = state.get("DIR", "")
    if top.startswith(tempfile.gettempdir() + "/circdiag-pg-") and os.path.isdir(top):
        owner = pwd.getpwnam(state.get("OWNER", "nobody"))
        try:
            as_owner(owner, [pg_bin("pg_ctl"), "-D", os.path.join(top, "data"), "-m", "fast", "-w", "stop"], cwd=top)
        except subprocess.CalledProcessError as e:
            print("pg_ctl stop: %s" % e.stdout.decode(errors="replace").strip())
        shutil.rmtree(top, ignore_errors=True)
    os.unlink(state_file)
    print("PostgreSQL stopped")


def pause_or_resume(state_file, resume):
    state = read_state(state_file)
    top = state["DIR"]
    owner = pwd.getpwnam(state["OWNER"])
    data = os.path.join(top, "data")
    argv = [pg_bin("pg_ctl"), "-D", data, "-l", os.path.join(top, "log"), "-o", state["OPTS"], "-w", "-t", "60",
            "start"] if resume else [pg_bin("pg_ctl"), "-D", data, "-m", "fast", "-w", "stop"]
    as_owner(owner, argv, cwd=top)


if __name__ == "__main__":
    if len(sys.argv) != 3 or sys.argv[1] not in ("start", "pause", "resume", "stop"):
        sys.exit(__doc__)
    cmd, path = sys.argv[1], sys.argv[2]
    if cmd in ("pause", "resume"):
        pause_or_resume(path, cmd == "resume")
    else:
        (start if cmd == "start" else stop)(path)
