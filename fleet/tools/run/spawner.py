"""A run's fork server: one process that imports the fleet's heavy modules once, then forks each of the
simulator, the controllers and the recorder from that state, instead of each starting a fresh Python
that imports numpy, numba and the project again.

Every such process used to spend about 0.7 s of CPU before its first line of its own work: numba
alone is 0.5 s of it (``docs/performance.md``). A run of two searchers paid that four times; a fork
of a process that has already imported them pays it once. What a child runs is unchanged: the same
``python -P -m <package>`` module as ``__main__`` (:func:`runpy.run_module`), with the same arguments,
environment, working directory, stdin from ``/dev/null``, stdout and stderr into its log, its own
session (process group), and the credentials pipe at the descriptor number its environment names.

The server is started with :mod:`subprocess` (``python -P -m fleet.tools.run.spawner``), before the
launcher opens any zenoh session, and never opens one itself; its own output (nothing, unless it fails)
is kept in an unnamed temporary file, so a run that fails before its processes start leaves no log: nothing forks after ``zenoh.open()``
(``docs/architecture.md``, "Processes"). It checks that it runs one thread before every fork (with
numpy's OpenBLAS on one thread, as :func:`fleet.proc.child_env` sets it, importing numpy starts
none). It is its children's parent: it reaps each one and reports the exit code and CPU time
(``wait4``) to the launcher. When the launcher goes away its socket reads EOF and the server exits,
and each child, seeing its parent gone (:class:`fleet.proc.StopFlag`), stops, as a child of a
vanished launcher always has.

The wire, one JSON document per datagram on a ``SOCK_SEQPACKET`` socket pair:

- launcher to server: ``{"id", "module", "args", "env", "cwd", "fds"}`` with the child's stdin, stdout
  and stderr and its extra descriptors attached (``SCM_RIGHTS``); ``fds`` are the numbers the child
  must see the extra ones at;
- server to launcher: ``{"id", "pid"}`` once forked (or ``{"id", "error"}``), then
  ``{"pid", "code", "cpu_s"}`` when that child has exited.

``FLEET_FORK_SERVER=off`` in the launcher's environment starts every child with :mod:`subprocess`
instead.

A standing server (:mod:`fleet.tools.run.standing`) can fork a run's server instead: a launcher whose
``FLEET_FORK_SERVER`` is the path of its socket asks it for one (:meth:`ForkServer.start`).
"""

from __future__ import annotations

import argparse
import contextlib
import ctypes
import fcntl
import importlib
import json
import os
import resource
import runpy
import select
import signal
import socket
import subprocess
import sys
import tempfile
import time
import traceback
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import IO, Any, NoReturn

from fleet.proc import python_module

FORK_SERVER = "spawner/fork"  # its name in a run's CPU times (role/id, as fleet.keys names processes)
SWITCH = "FLEET_FORK_SERVER"  # "off": no fork server, every child from subprocess
SERVED = {
    "controller": "controller.node",
    "simserver": "simserver.node",
    "fleet.tools.taps.recorder": "fleet.tools.taps.recorder",
    "fleet.tools.mapreport": "fleet.tools.mapreport",
}
"""The modules a run's children are started as (``python -P -m KEY``) that the server forks, each with
the module it imports beforehand: the processes that import numba (the simulator, the searchers, the
recorder, for its metrics' distance fields, and the check of the run's starts, which builds the
simulator's world)."""
MAX_MESSAGE = 1 << 20  # one datagram: a child's whole environment fits with room to spare
MAX_FDS = 16
REPLY_TIMEOUT_S = 120.0  # a server importing on a cold, loaded machine: seconds, never minutes
STOP_S = 5.0


LIMITS = tuple(f"RLIMIT_{name}" for name in ("AS", "CORE", "CPU", "DATA", "FSIZE", "NOFILE", "STACK"))
"""The resource limits a run's processes inherit: a standing server serves a launcher with its own."""


def current_umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def resource_limits() -> dict[str, list[int]]:
    """This process's :data:`LIMITS`, soft and hard, as they go on the wire."""
    return {name: list(resource.getrlimit(getattr(resource, name))) for name in LIMITS}


def threads() -> int:
    """How many threads this process runs (a fork copies only the one that forks)."""
    return len(os.listdir("/proc/self/task")) if os.path.isdir("/proc/self/task") else 1


def wake_on_children() -> tuple[int, int]:
    """A pipe that a child's exit (SIGCHLD) writes a byte to, for a ``select`` loop to wake on."""
    wake_r, wake_w = os.pipe()
    os.set_blocking(wake_w, False)
    signal.set_wakeup_fd(wake_w)
    signal.signal(signal.SIGCHLD, lambda _s, _f: None)
    return wake_r, wake_w


def woken(wake_r: int) -> None:
    """Empty the pipe of :func:`wake_on_children` (its bytes say only that some child ended)."""
    with contextlib.suppress(BlockingIOError, InterruptedError):
        os.read(wake_r, 512)


def unwake() -> None:
    """In a forked child: SIGCHLD and the wake-up descriptor back to their defaults."""
    signal.set_wakeup_fd(-1)
    signal.signal(signal.SIGCHLD, signal.SIG_DFL)


class SpawnError(RuntimeError):
    """The fork server could not start a child (it is gone, or its fork failed)."""


def served_module(argv: Sequence[str]) -> str | None:
    """The module of ``argv`` if it is a ``python -P -m MODULE ...`` command the server forks."""
    head = python_module("")[1:3]
    if len(argv) >= 4 and list(argv[1:3]) == head and argv[3] in SERVED:
        return argv[3]
    return None


def wanted(env: Mapping[str, str]) -> bool:
    return env.get(SWITCH, "").strip().lower() not in ("off", "0", "no", "false")


def standing_path(env: Mapping[str, str]) -> str | None:
    """The socket of the standing server ``env`` names (a ``FLEET_FORK_SERVER`` that is a path)."""
    value = env.get(SWITCH, "").strip()
    return value if os.sep in value else None


class SpawnedProcess:
    """A child of the fork server, as the launcher sees it: the part of :class:`subprocess.Popen` a
    :class:`~fleet.tools.run.children.Child` uses (``pid``, ``returncode``, ``poll``, ``wait``), and
    the CPU time its exit report gave."""

    def __init__(self, server: ForkServer, pid: int) -> None:
        self.server = server
        self.pid = pid
        self.returncode: int | None = None
        self.cpu_s: float | None = None
        self.stdin: IO[bytes] | None = None  # the launcher's ends of the child's pipes, if it has any
        self.stdout: IO[bytes] | None = None

    def poll(self) -> int | None:
        if self.returncode is None:
            self.server.take_reports(0.0)
        return self.returncode

    def wait(self, timeout: float | None = None) -> int:
        deadline = None if timeout is None else time.monotonic() + timeout
        while self.poll() is None:
            left = 1.0 if deadline is None else deadline - time.monotonic()
            if left <= 0:
                raise subprocess.TimeoutExpired(str(self.pid), timeout or 0.0)
            self.server.take_reports(min(left, 1.0))
        assert self.returncode is not None
        return self.returncode


class ForkServer:
    """The launcher's end: :meth:`start` the server, :meth:`spawn` children, :meth:`close` at the end."""

    def __init__(self, preload: Sequence[str], env: Mapping[str, str], run_id: str, config: Path) -> None:
        self.preload = list(preload)
        self.run_id = run_id
        self.config = config
        self.env = dict(env)
        self.failure: str | None = None  # why a child could not be forked (the first time), for the launcher
        self.sock: socket.socket | None = None
        self.proc: subprocess.Popen[bytes] | None = None
        self.log: IO[bytes] | None = None
        self.children: dict[int, SpawnedProcess] = {}
        self.replies: dict[int, SpawnedProcess | str] = {}  # request id: its child, or why it failed
        self.exits: dict[int, tuple[int, float]] = {}  # pid: (code, cpu_s) of a child not yet known
        self.cpu_s: float | None = None  # the server's own CPU time (its imports), once reaped
        self.next_id = 0
        self.gone = False
        self.standing: socket.socket | None = None  # the connection to a standing server that forked it
        self.pid: int | None = None
        self.note: str | None = None  # why a standing server did not serve this run, for the launcher

    def start(self) -> None:
        """Start the run's server: forked by the standing server ``FLEET_FORK_SERVER`` names, if it
        serves this run (else :attr:`note` says why), or started with :mod:`subprocess`."""
        path = standing_path(self.env)
        if path is not None:
            try:
                self._start_from(path)
                return
            except (OSError, SpawnError, ValueError, KeyError, TypeError) as exc:  # a refusal or a bad reply
                self.note = f"the standing fork server at {path} did not serve this run ({exc}); starting one"
        ours, theirs = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
        self.log = tempfile.TemporaryFile()  # noqa: SIM115 - closed in close(); read by said()
        try:
            self.proc = subprocess.Popen(
                [
                    *python_module("fleet.tools.run.spawner"),
                    *("--fd", str(theirs.fileno()), "--run-id", self.run_id, "--config", str(self.config)),
                    *("--room", " " * ROOM, *self.preload),
                ],
                stdin=subprocess.DEVNULL,
                stdout=self.log,
                stderr=subprocess.STDOUT,
                env={**self.env, ENV_ROOM: " " * 256},
                start_new_session=True,
                pass_fds=(theirs.fileno(),),
            )
        finally:
            theirs.close()
        self.sock = ours
        self.pid = self.proc.pid

    def _start_from(self, path: str) -> None:
        assert self.log is None
        self.log = tempfile.TemporaryFile()  # noqa: SIM115 - closed in close(); read by said()
        request = {
            "python": sys.executable,
            "run_id": self.run_id,
            "config": str(self.config),
            "env": self.env,
            "umask": current_umask(),
            "limits": resource_limits(),
        }
        control = socket.socket(socket.AF_UNIX, socket.SOCK_SEQPACKET)
        ours, theirs = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
        try:
            control.settimeout(REPLY_TIMEOUT_S)
            control.connect(path)
            socket.send_fds(control, [json.dumps(request).encode()], [theirs.fileno(), self.log.fileno()])
            reply = json.loads(control.recv(MAX_MESSAGE) or b'{"error": "it closed the connection"}')
            if "error" in reply:
                raise SpawnError(str(reply["error"]))
            self.pid = int(reply["pid"])
        except BaseException:
            control.close()
            ours.close()
            self.log.close()
            self.log = None
            raise
        finally:
            theirs.close()
        self.standing, self.sock = control, ours

    def spawn(
        self,
        argv: Sequence[str],
        env: Mapping[str, str],
        stdio: tuple[int, int, int],
        pass_fds: Sequence[int] = (),
    ) -> SpawnedProcess:
        """Start ``argv`` (a ``python -P -m MODULE ...`` of :data:`SERVED`) as a child of the server,
        with ``stdio`` (descriptors here) as its stdin, stdout and stderr, and ``pass_fds`` at the same
        numbers as here (as :class:`subprocess.Popen` has them)."""
        if served_module(argv) is None:
            raise SpawnError(f"the fork server does not start {' '.join(argv[:4])}")
        try:
            return self._spawn(argv, env, stdio, pass_fds)
        except SpawnError as exc:
            if self.failure is None:
                self.failure = f"{exc}{self.said()}"
            raise

    def _spawn(
        self,
        argv: Sequence[str],
        env: Mapping[str, str],
        stdio: tuple[int, int, int],
        pass_fds: Sequence[int],
    ) -> SpawnedProcess:
        module = served_module(argv)
        assert module is not None  # spawn() refused any other
        if self.sock is None or self.gone:
            raise SpawnError("the fork server is gone")
        request = {
            "id": self.next_id,
            "module": module,
            "args": list(argv[4:]),
            "env": dict(env),
            "cwd": os.getcwd(),
            "fds": list(pass_fds),
        }
        self.next_id += 1
        try:
            socket.send_fds(self.sock, [json.dumps(request).encode()], [*stdio, *pass_fds])
        except OSError as exc:
            self.gone = True
            raise SpawnError(f"the fork server is gone ({exc})") from None
        deadline = time.monotonic() + REPLY_TIMEOUT_S
        while request["id"] not in self.replies:
            left = deadline - time.monotonic()
            if self.gone or left <= 0:
                raise SpawnError("the fork server did not answer" + (" (it exited)" if self.gone else ""))
            self.take_reports(left)
        reply = self.replies.pop(request["id"])
        if isinstance(reply, str):
            raise SpawnError(f"the fork server could not start {module}: {reply}")
        return reply

    def take_reports(self, timeout_s: float) -> None:
        """Read what the server has said, waiting up to ``timeout_s`` for the first datagram."""
        if self.sock is None or self.gone:
            self._orphaned()
            return
        wait = timeout_s
        while True:
            ready, _, _ = select.select([self.sock], [], [], wait)
            if not ready:
                return
            data = self.sock.recv(MAX_MESSAGE)
            if not data:
                self.gone = True
                self._orphaned()
                return
            msg = json.loads(data)
            if "id" in msg and "pid" in msg:
                pid = int(msg["pid"])
                child = self.children[pid] = SpawnedProcess(self, pid)
                self.replies[int(msg["id"])] = child
                if pid in self.exits:  # it ended before its start was read
                    child.returncode, child.cpu_s = self.exits.pop(pid)
            elif "id" in msg:
                self.replies[int(msg["id"])] = str(msg.get("error"))
            else:
                pid, ended = int(msg["pid"]), (int(msg["code"]), float(msg["cpu_s"]))
                if pid in self.children:
                    self.children[pid].returncode, self.children[pid].cpu_s = ended
                else:
                    self.exits[pid] = ended
            wait = 0.0

    def _orphaned(self) -> None:
        """The server is gone: its children, seeing their parent go, stop; none can be reaped here, so
        each that has left ``/proc`` counts as failed (exit status 1), with no CPU time."""
        for child in self.children.values():
            if child.returncode is None and not Path(f"/proc/{child.pid}").exists():
                child.returncode = 1
        if any(c.returncode is None for c in self.children.values()):
            time.sleep(0.05)  # a wait loop polls this: not a busy one

    def said(self) -> str:
        """The last line the server wrote (its output is kept only to say why it failed), as ': LINE'."""
        if self.log is None:
            return ""
        self.log.seek(0)
        lines = self.log.read()[-4096:].decode(errors="replace").strip().splitlines()
        return f": {lines[-1]}" if lines else ""

    def idle(self) -> bool:
        """Every child it started has ended (and been reported)."""
        self.take_reports(0.0)
        return all(c.returncode is not None for c in self.children.values())

    def close(self) -> None:
        """Close the socket (the server exits at EOF) and reap the server."""
        if self.sock is not None:
            self.sock.close()
            self.sock = None
        if self.standing is not None:
            self._end_standing(self.standing)
            self.standing = None
        if self.proc is not None:
            deadline = time.monotonic() + STOP_S
            while self.proc.returncode is None:
                pid, status, usage = os.wait4(self.proc.pid, os.WNOHANG)
                if pid:
                    self.proc.returncode = os.waitstatus_to_exitcode(status)
                    # wait4 counts the children it reaped too: its own is what is left of them
                    reaped = sum(c.cpu_s for c in self.children.values() if c.cpu_s is not None)
                    self.cpu_s = max(0.0, usage.ru_utime + usage.ru_stime - reaped)
                elif time.monotonic() > deadline:
                    self.proc.kill()
                    deadline = float("inf")
                else:
                    time.sleep(0.01)
        if self.log is not None:
            self.log.close()
            self.log = None

    def _end_standing(self, control: socket.socket) -> None:
        """The exit report of a server the standing one forked (it reaps it), killed if it lingers."""
        data = b""
        for _ in range(2):
            control.settimeout(STOP_S)
            try:
                data = control.recv(MAX_MESSAGE)
                break
            except OSError:
                if self.pid is not None:
                    with contextlib.suppress(OSError):
                        os.kill(self.pid, signal.SIGKILL)
        control.close()
        with contextlib.suppress(ValueError, KeyError, TypeError):
            cpu_s = float(json.loads(data)["cpu_s"])
            reaped = sum(c.cpu_s for c in self.children.values() if c.cpu_s is not None)
            self.cpu_s = max(0.0, cpu_s - reaped)  # wait4 counts the children it reaped too


# --- the server -----------------------------------------------------------------------------------


def serve(fd: int, preload: Sequence[str]) -> int:
    """Import ``preload``, then fork a child per request on socket ``fd`` and report its exit."""
    sock = socket.socket(fileno=fd)
    for name in preload:
        importlib.import_module(name)
    wake_r, wake_w = wake_on_children()
    while True:
        ready, _, _ = select.select([sock.fileno(), wake_r], [], [])
        if wake_r in ready:
            woken(wake_r)
            reap(sock)
        if sock.fileno() in ready:
            try:
                data, fds, _flags, _addr = socket.recv_fds(sock, MAX_MESSAGE, MAX_FDS)
            except InterruptedError:
                continue
            if not data:
                return 0  # the launcher is gone or done: leave (children see their parent go and stop)
            try:
                fork_one(sock, json.loads(data), fds, (wake_r, wake_w))
            finally:
                for f in fds:
                    os.close(f)
        reap(sock)


def reaped() -> Iterator[dict[str, Any]]:
    """The exit report (``{"pid", "code", "cpu_s"}``, ``wait4``'s) of each child that has ended."""
    while True:
        try:
            pid, status, usage = os.wait4(-1, os.WNOHANG)
        except ChildProcessError:
            return
        if pid == 0:
            return
        yield {
            "pid": pid,
            "code": os.waitstatus_to_exitcode(status),
            "cpu_s": usage.ru_utime + usage.ru_stime,
        }


def reap(sock: socket.socket) -> None:
    for report in reaped():
        with contextlib.suppress(OSError):
            sock.send(json.dumps(report).encode())


def fork_one(sock: socket.socket, request: dict[str, Any], fds: list[int], own: tuple[int, int]) -> None:
    running = threads()
    if running != 1:
        sock.send(json.dumps({"id": request["id"], "error": f"{running} threads in the server"}).encode())
        return
    sys.stdout.flush()
    sys.stderr.flush()
    try:
        pid = os.fork()
    except OSError as exc:
        sock.send(json.dumps({"id": request["id"], "error": str(exc)}).encode())
        return
    if pid == 0:
        become(request, fds, [sock.fileno(), *own])
    sock.send(json.dumps({"id": request["id"], "pid": pid}).encode())


def become(request: dict[str, Any], fds: list[int], close: list[int]) -> NoReturn:
    """In the forked child: turn into ``python -P -m MODULE ARGS`` as ``subprocess`` would start it."""
    code = 1
    try:
        unwake()
        os.setsid()
        retitle([sys.executable, "-P", "-m", request["module"], *request["args"]])
        for f in close:
            os.close(f)
        wanted_at = [int(n) for n in request["fds"]]
        # move every received descriptor above the numbers it must land on, then put each in place
        floor = max([2, *wanted_at]) + 1
        moved = [fcntl.fcntl(f, fcntl.F_DUPFD, floor) for f in fds]
        for f in fds:
            os.close(f)
        stdio, extra = moved[:3], moved[3:]
        for at, f in enumerate(stdio):
            os.dup2(f, at)
        for f in set(stdio):
            os.close(f)
        for f, at in zip(extra, wanted_at, strict=True):
            os.dup2(f, at)
            os.close(f)
        os.chdir(request["cwd"])
        os.environ.clear()
        os.environ.update(request["env"])
        reveal_environ(request["env"])
        from fleet.security import claim_handed

        claim_handed()  # as the entry module's first act in a fresh process (fleet.security)
        sys.argv = [request["module"], *request["args"]]
        runpy.run_module(request["module"], run_name="__main__", alter_sys=True)
        code = 0
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
        if exc.code is not None and not isinstance(exc.code, int):
            print(exc.code, file=sys.stderr)
    except BaseException:  # a child reports its own crash on its log, as python would
        traceback.print_exc()
    leave(code)


def leave(code: int) -> NoReturn:
    """End a forked process: its output flushed, and no interpreter teardown (nothing of the server's
    state it inherited is its own to close)."""
    with contextlib.suppress(Exception):
        sys.stdout.flush()
        sys.stderr.flush()
    os._exit(code)


def _exec_area(first: int) -> tuple[int, int] | None:
    """The start and end address of a string area laid out at exec, from ``/proc/self/stat``'s fields
    ``first`` and ``first + 1`` (proc(5), counted from 1): 48 for argv, 50 for the environment."""
    try:
        fields = Path("/proc/self/stat").read_text().rsplit(")", 1)[1].split()
        return int(fields[first - 3]), int(fields[first - 2])  # the fields after "pid (comm)"
    except (OSError, IndexError, ValueError):
        return None


def _overwrite(area: tuple[int, int] | None, strings: Sequence[bytes], cut: bool) -> None:
    if area is None or area[1] <= area[0]:
        return
    room = area[1] - area[0]
    text = b"\0".join(strings)
    if len(text) >= room and not cut:
        return
    text = text[: room - 1]
    ctypes.memmove(area[0], text.ljust(room, b"\0"), room)


def retitle(argv: Sequence[str]) -> None:
    """Make ``/proc/self/cmdline`` (what ``ps`` and ``pgrep -f`` read) the child's own command line.

    The kernel serves it from the memory where the process's argv strings were laid out at exec; the
    interpreter copied them at start-up and never reads them again, so the child writes its own there,
    NUL-separated and NUL-padded (as ``setproctitle`` does). The server is started with
    :data:`ROOM` blank characters of room for this; a command line longer than the room is cut.
    """
    _overwrite(_exec_area(48), [os.fsencode(a) for a in argv], cut=True)


def reveal_environ(env: Mapping[str, str]) -> None:
    """Make ``/proc/self/environ`` the child's own environment, as it is for a process started with it.

    The kernel serves it from the exec-time area, the server's; once ``os.environ`` is the child's, no
    variable points into that area any more (glibc's ``setenv`` copies), so the child writes its own
    there. The server's environment has :data:`ENV_ROOM` with room for what a child adds (its
    credentials' descriptor); an environment that does not fit leaves the area as it was.
    """
    _overwrite(_exec_area(50), [os.fsencode(f"{k}={v}") for k, v in env.items()], cut=False)


ROOM = 4096
"""Characters of blank room on the server's command line for each child's own (:func:`retitle`)."""
ENV_ROOM = "FLEET_FORK_SERVER_ROOM"
"""A variable of blank room in the server's environment for each child's own (:func:`reveal_environ`)."""


def main() -> int:
    parser = argparse.ArgumentParser(
        prog="python -m fleet.tools.run.spawner",
        description="A run's fork server (started by fleet run; see fleet/tools/run/spawner.py)",
    )
    parser.add_argument("--fd", type=int, required=True, help="the socket to the launcher")
    parser.add_argument("--run-id", required=True, help="the run it serves (for ps and the log)")
    parser.add_argument("--config", required=True, help="the run's config (for ps and the log)")
    parser.add_argument("--room", default="", help="blank room for the children's command lines")
    parser.add_argument("preload", nargs="*", help="modules to import before the first fork")
    args = parser.parse_args()
    return serve(args.fd, [SERVED.get(m, m) for m in args.preload])


if __name__ == "__main__":
    code = main()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)  # no interpreter teardown of numba and the rest: nothing is left to close
