"""A standing fork server: one process that imports the fleet's heavy modules and loads their kernels
once, then forks a run's fork server (:mod:`fleet.tools.run.spawner`) for every launcher that asks.

``python -m fleet.tools.run.standing --listen PATH [--warm CONFIG] [MODULE...]`` imports the
modules (by default those of :data:`~fleet.tools.run.spawner.SERVED`), loads the kernels the simulator and a searcher of ``CONFIG`` call (:data:`WARM_UPS`),
listens on the Unix socket ``PATH`` and serves until its stdin reads EOF
(:func:`start_standing` starts one; one started by hand starts itself again as that does, with the
environment a launcher gives its run's processes, :func:`fleet.proc.run_env`, so that it serves them).

A launcher whose ``FLEET_FORK_SERVER`` is that path asks it for its run's server instead of starting
one. The standing server forks a copy of itself that serves the run exactly as a run's own server
does: its own session, the run's environment and umask, and EOF from the launcher ends it. It reaps
that copy and reports its exit code and CPU time on the connection the launcher asked on. A run's
server then costs a fork instead of an interpreter's imports, and its children load no kernel; the
test suite runs one standing server per worker.

A fork inherits the server's state, not the launcher's, so it serves only a launcher whose processes
would be the same (:func:`unlike`): the same Python, the same :data:`STARTUP_ENV` variables (what
numpy, numba, OpenBLAS and the loader read as a process starts), user, namespaces, CPUs, niceness
and resource limits. Any other is told why in one line and starts its own server.

The wire, on a ``SOCK_SEQPACKET`` connection to the socket, one JSON document per datagram:

- launcher to server: ``{"python", "run_id", "config", "env", "umask", "limits"}`` with the run's
  server socket and the descriptor of that server's output attached (``SCM_RIGHTS``);
- server to launcher: ``{"pid"}`` once forked (or ``{"error"}``, refused), then
  ``{"pid", "code", "cpu_s"}`` when the run's server has exited.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import json
import os
import select
import socket
import struct
import subprocess
import sys
import traceback
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, NoReturn

from fleet.proc import python_module, run_env
from fleet.tools.run.spawner import (
    ENV_ROOM,
    MAX_MESSAGE,
    REPLY_TIMEOUT_S,
    ROOM,
    SERVED,
    SpawnError,
    leave,
    reaped,
    resource_limits,
    retitle,
    reveal_environ,
    serve,
    threads,
    unwake,
    wake_on_children,
    woken,
)

STARTUP_ENV = ("PYTHON", "NPY_", "NUMPY_", "NUMBA_", "OPENBLAS_", "OMP_", "MKL_", "GLIBC_", "LD_", "MALLOC_")
"""The prefixes of the variables a process reads as it starts or imports numpy and numba (SIMD levels,
numba's target CPU and cache, BLAS kernels and threads, libm's variants, the code's path): a standing
server's children have its values of them, so it serves only a launcher with the same."""


WARM_UPS = {"controller.node": "controller.warmup", "simserver.node": "simserver.build"}
"""For a preloaded node module, the module whose ``warm_for(cfg)`` loads (or compiles) the kernels that
node's warm-up does, as each process runs it before its tick 0."""


def startup_env(env: Mapping[str, str]) -> dict[str, str]:
    return {k: v for k, v in env.items() if k.startswith(STARTUP_ENV)}


def stand(path: str, preload: Sequence[str], warm: str | None) -> int:
    """The standing server (the module docstring): import ``preload``, load the kernels of ``warm``'s
    simulator and searchers, then fork a run's server for each launcher that asks on socket ``path``,
    until stdin reads EOF."""
    for name in preload:
        importlib.import_module(name)
    if warm is not None:
        from fleet.config import load_config

        cfg = load_config(warm)
        for name in preload:
            if name in WARM_UPS:
                importlib.import_module(WARM_UPS[name]).warm_for(cfg)
    own = startup_env(os.environ)
    with contextlib.suppress(FileNotFoundError):
        os.unlink(path)
    listener = socket.socket(socket.AF_UNIX, socket.SOCK_SEQPACKET)
    listener.bind(path)
    listener.listen(64)
    wake_r, wake_w = wake_on_children()
    runs: dict[int, socket.socket] = {}  # a run's server: the connection its launcher asked on
    print(f"listening on {path}", flush=True)
    try:
        while True:
            ready, _, _ = select.select([0, listener.fileno(), wake_r], [], [])
            if 0 in ready and not os.read(0, 512):
                return 0  # whoever started it is gone or done
            if wake_r in ready:
                woken(wake_r)
            if listener.fileno() in ready:
                conn, _ = listener.accept()
                close = [
                    listener.fileno(),
                    wake_r,
                    wake_w,
                    conn.fileno(),
                    *(c.fileno() for c in runs.values()),
                ]
                pid = serve_run(conn, own, close)
                if pid is None:
                    conn.close()
                else:
                    runs[pid] = conn
            reap_runs(runs)
    finally:
        with contextlib.suppress(OSError):
            os.unlink(path)


def start_standing(
    path: Path, warm: Path | None = None, environ: Mapping[str, str] = os.environ
) -> subprocess.Popen[bytes]:
    """Start a standing server on socket ``path`` with the environment a launcher in ``environ`` gives
    its run (:func:`fleet.proc.run_env`), loading ``warm``'s kernels; returns once it listens. Closing
    its stdin stops it."""
    proc = subprocess.Popen(
        [
            *python_module("fleet.tools.run.standing"),
            *("--listen", str(path), *(("--warm", str(warm)) if warm is not None else ())),
            *("--room", " " * ROOM, *SERVED),
        ],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        env={**run_env(environ), ENV_ROOM: " " * 256},
        start_new_session=True,
    )
    assert proc.stdout is not None
    line = proc.stdout.readline()  # the one line it writes there: its runs' servers write to their logs
    proc.stdout.close()
    if not line.startswith(b"listening"):
        proc.kill()
        proc.wait()
        raise SpawnError(f"the standing fork server did not start (exit {proc.returncode})")
    return proc


def serve_run(conn: socket.socket, own: Mapping[str, str], close: list[int]) -> int | None:
    """Fork the server of the run whose launcher asks on ``conn``; its pid, or None (refused)."""
    fds: list[int] = []
    try:
        conn.settimeout(REPLY_TIMEOUT_S)
        data, fds, _flags, _addr = socket.recv_fds(conn, MAX_MESSAGE, 2)
        request = json.loads(data)
        env = {str(k): str(v) for k, v in dict(request["env"]).items()}
        run_id, config = str(request["run_id"]), str(request["config"])
        why = "a request without its socket and log" if len(fds) != 2 else unlike(conn, request, env, own)
        if why is not None:
            conn.send(json.dumps({"error": why}).encode())
            return None
        sys.stdout.flush()
        sys.stderr.flush()
        pid = os.fork()
        if pid == 0:
            become_server(fds, env, run_id, config, close, int(request.get("umask", 0o022)))
        conn.send(json.dumps({"pid": pid}).encode())
        return pid
    except (OSError, ValueError, KeyError, TypeError) as exc:  # a bad request: refused, the server goes on
        with contextlib.suppress(OSError):
            conn.send(json.dumps({"error": f"a bad request ({exc})"}).encode())
        return None
    finally:
        for f in fds:
            os.close(f)


NAMESPACES = ("net", "mnt", "pid", "ipc", "uts", "user", "cgroup")


def unlike(
    conn: socket.socket, request: Mapping[str, Any], env: Mapping[str, str], own: Mapping[str, str]
) -> str | None:
    """Why the run's processes would not be what the launcher asking on ``conn`` would start itself,
    or None: its Python, its start-up environment (:data:`STARTUP_ENV`), its user, namespaces (a
    launcher in another network namespace, as ``ip netns exec`` starts one), CPUs, niceness and
    resource limits must be the server's own (what a fork inherits from the server, not from it)."""
    if request.get("python") != sys.executable:
        return f"it runs {sys.executable}, not {request.get('python')}"
    theirs = startup_env(env)
    differs = sorted(k for k in own.keys() | theirs.keys() if own.get(k) != theirs.get(k))
    if differs:
        return f"its environment differs in {', '.join(differs)}"
    pid, uid, gid = struct.unpack("3i", conn.getsockopt(socket.SOL_SOCKET, socket.SO_PEERCRED, 12))
    if (uid, gid) != (os.getuid(), os.getgid()):
        return f"it runs as {uid}:{gid}, not {os.getuid()}:{os.getgid()}"
    for kind in NAMESPACES:
        with contextlib.suppress(FileNotFoundError):
            if os.stat(f"/proc/{pid}/ns/{kind}").st_ino != os.stat(f"/proc/self/ns/{kind}").st_ino:
                return f"the launcher runs in another {kind} namespace"
    if os.sched_getaffinity(pid) != os.sched_getaffinity(0):
        return "the launcher runs on other CPUs"
    if os.getpriority(os.PRIO_PROCESS, pid) != os.getpriority(os.PRIO_PROCESS, 0):
        return "the launcher runs at another niceness"
    if request.get("limits") != resource_limits():
        return "the launcher runs with other resource limits"
    running = threads()
    return f"{running} threads in the server" if running != 1 else None


def become_server(
    fds: list[int], env: dict[str, str], run_id: str, config: str, close: list[int], umask: int
) -> NoReturn:
    """In the forked copy of the standing server: the run's server, as if started for it."""
    code = 1
    try:
        unwake()
        os.setsid()
        os.umask(umask)
        for f in close:
            os.close(f)
        sock_fd, log_fd = fds
        null = os.open(os.devnull, os.O_RDONLY)
        os.dup2(null, 0)
        os.dup2(log_fd, 1)
        os.dup2(log_fd, 2)
        for f in (null, log_fd):
            os.close(f)
        os.environ.clear()
        os.environ.update(env)
        reveal_environ(env)
        retitle(
            [sys.executable, "-P", "-m", "fleet.tools.run.spawner", "--run-id", run_id, "--config", config]
        )
        code = serve(sock_fd, [])
    except BaseException:
        traceback.print_exc()
    leave(code)


def reap_runs(runs: dict[int, socket.socket]) -> None:
    """Reap the runs' servers that have ended, each reported to its launcher: code and CPU time."""
    for report in reaped():
        conn = runs.pop(report["pid"], None)
        if conn is not None:
            with contextlib.suppress(OSError):
                conn.send(json.dumps(report).encode())
            conn.close()


def main() -> int:
    parser = argparse.ArgumentParser(
        prog="python -m fleet.tools.run.standing",
        description=(
            "A standing fork server (see fleet/tools/run/standing.py): launchers whose FLEET_FORK_SERVER "
            "is PATH ask it for their runs' servers. It serves until stdin reads EOF."
        ),
    )
    parser.add_argument("--listen", metavar="PATH", required=True, help="the Unix socket launchers ask on")
    parser.add_argument("--warm", metavar="CONFIG", help="load the kernels of this config's processes")
    parser.add_argument("--room", default="", help="blank room for the children's command lines")
    parser.add_argument("preload", nargs="*", help=f"modules to import (default: {' '.join(SERVED)})")
    args = parser.parse_args()
    if ENV_ROOM not in os.environ:  # started by hand: again, as start_standing starts it
        argv = [*python_module("fleet.tools.run.standing"), *sys.argv[1:], "--room", " " * ROOM]
        os.execve(argv[0], argv, {**run_env(os.environ), ENV_ROOM: " " * 256})
    return stand(args.listen, [SERVED.get(m, m) for m in args.preload or SERVED], args.warm)


if __name__ == "__main__":
    code = main()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)  # no interpreter teardown of numba and the rest: nothing is left to close
