"""A reusable fleet: one set of processes that runs trial after trial without restarting.

Starting a fleet costs more than a short trial: its processes import numpy, numba and zenoh (once, in
the fork server, :mod:`fleet.tools.run.spawner`) and each loads its compiled kernels; on a reused fleet
a trial starts in 0.2 s. The pool's processes are forked from a fork server of its own.
The experiment runner (:mod:`fleet.tools.experiments.runner`) therefore keeps a pool per worker: ``python -m fleet.tools.run.pool_server`` (:mod:`fleet.tools.run.pool_server`) reads one trial per JSON line on stdin, runs it as
``fleet run`` would, and answers with one JSON line on stdout.

What a trial shares with the one before it is the processes and nothing else:

- each trial has its own router (started in this process, on a new port), its own access-control rules
  and fresh credentials for its run id, exactly as ``fleet run`` makes them;
- each pooled process (``--pool``, :func:`fleet.proc.serve_trials`) opens a new zenoh session for the
  trial and builds its node afresh from the trial's config and seed: a new world, new brains, a new MCAP;
- the launcher's supervision is per trial (:class:`fleet.tools.run.launcher.Launcher` with this pool): a
  process that reports its trial's exit code counts as exited; one that dies is reported by role as in a
  fresh fleet, the trial fails, and the next trial starts that process again.

So a trial's wire digest is the same whether it ran first or tenth (``tests/test_pool.py`` checks it
against a fresh fleet's). Each trial's process logs are in ``logs/<run_id>/`` as a fresh fleet's; a
pooled process's own lines (and anything it prints outside a trial) go to ``--log-dir``.

The protocol, one line each way per trial::

    -> {"config": "configs/b2_tasc.yaml", "sets": ["sim.seed=3", ...], "run_id": "b2-4-pose-t2"}
    <- {"run_id": "b2-4-pose-t2", "code": 0, "why": ""}

``code`` is ``fleet run``'s exit code for that trial; ``why`` the reason of a failed one. EOF on stdin
closes the pool (its processes are told by EOF too, and stopped if they linger); SIGINT stops the
running trial's fleet, answers for it and closes the pool.
"""

from __future__ import annotations

import contextlib
import json
import os
import queue
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import IO, Protocol

from fleet.proc import TrialRequest
from fleet.security import ENV_VAR
from fleet.tools.run.children import STOP_GRACE_S, Child
from fleet.tools.run.spawner import SERVED, ForkServer, SpawnedProcess, SpawnError, wanted

CLOSE_GRACE_S = 5.0  # how long a pooled process has to exit after EOF before it is killed


class Process(Protocol):
    """A :class:`subprocess.Popen` or a fork server's :class:`~fleet.tools.run.spawner.SpawnedProcess`."""

    pid: int

    def poll(self) -> int | None: ...

    def wait(self, timeout: float | None = None) -> int: ...


def end_process(proc: Process, *steps: tuple[float, int]) -> None:
    """Wait for ``proc`` to exit: after each ``(seconds, signal)`` step whose wait runs out, send the
    signal to its process group; then wait for good."""
    end_processes({f"pid {proc.pid}": proc}, *steps)


def end_processes(
    procs: Mapping[str, Process],
    *steps: tuple[float, int],
    say: Callable[[str], None] | None = None,
) -> None:
    """Wait for every one of ``procs`` (by name) to exit, side by side: each ``(seconds, signal)`` step
    waits that long for all of them at once, then sends the signal to the process group of each still
    running (and says so); then wait for good. However many processes, a step takes its seconds once."""
    for wait_s, sig in steps:
        deadline = time.monotonic() + wait_s
        for proc in procs.values():
            with contextlib.suppress(subprocess.TimeoutExpired):
                proc.wait(max(0.0, deadline - time.monotonic()))
        late = {name: proc for name, proc in procs.items() if proc.poll() is None}
        for name, proc in late.items():
            if say is not None:
                say(f"pool: {name} still running {wait_s:g} s on; sending {signal.Signals(sig).name}")
            with contextlib.suppress(ProcessLookupError):
                os.killpg(proc.pid, sig)
        if not late:
            return
    for proc in procs.values():
        proc.wait()


@dataclass
class PooledChild(Child):
    """A fleet process that outlives its trial: :meth:`start` hands it the next trial on stdin, and
    :meth:`poll` returns that trial's exit code once the process reports it (or the process's own exit
    status if it died). CPU figures are the trial's (from :meth:`start`), not the process's life."""

    pool_log: Path | None = None  # the process's own stderr, across trials
    pool: ProcessPool | None = None
    request: TrialRequest | None = None
    code: int | None = None  # this trial's, once reported
    done: queue.SimpleQueue[tuple[str | None, int]] = field(default_factory=queue.SimpleQueue)
    cpu_base_s: float = 0.0
    reader: threading.Thread | None = None
    doomed: bool = False  # signalled to stop during a trial: it exits once it has answered

    def assign(self, request: TrialRequest, log_path: Path) -> None:
        self.request = request
        self.log_path = log_path
        self.code = None
        self.reported = False
        self.cpu_s = self.cpu_at_tick0_s = None

    def running(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def start(self, env: dict[str, str], secret: str | None = None, forks: object = None) -> None:
        """Run the assigned trial (starting the process first if it is not running); ``secret``, the
        trial's identity, rides on the trial line over the stdin pipe."""
        assert self.request is not None, "assign a trial first"
        if self.doomed:  # told to stop in the last trial: it ends after answering; never hand it another
            self.retire()
        if not self.running():
            self._spawn({k: v for k, v in env.items() if k != ENV_VAR})
        self.cpu_base_s = 0.0  # so that cpu_now_s() reads the process's whole CPU, the new trial's base
        self.cpu_base_s = self.cpu_now_s() or 0.0
        assert self.proc is not None and self.proc.stdin is not None
        try:
            self.proc.stdin.write(replace(self.request, env={}, credentials=secret).to_line().encode())
            self.proc.stdin.flush()
        except (BrokenPipeError, ValueError):
            pass  # it died: poll() reports its exit status

    def _spawn(self, env: dict[str, str]) -> None:
        self._release_pipe()  # of a process that died in a trial, before the new one's
        if self.log_file is None and self.pool_log is not None:
            self.log_file = open(self.pool_log, "ab")  # noqa: SIM115 - closed in shut()
        forks = self.pool.fork_server(env) if self.pool is not None else None
        self.proc = self._forked(forks, env) if forks is not None else None
        if self.proc is None:
            self.proc = subprocess.Popen(
                self.argv,
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
                stderr=self.log_file if self.log_file is not None else subprocess.DEVNULL,
                env=env,
                start_new_session=True,
            )
        self.done = queue.SimpleQueue()
        assert self.proc.stdout is not None
        self.reader = threading.Thread(target=self._read, args=(self.proc.stdout, self.done), daemon=True)
        self.reader.start()

    def _forked(self, forks: ForkServer, env: dict[str, str]) -> SpawnedProcess | None:
        """The process forked from the pool's fork server, with pipes to its stdin and stdout as
        :class:`subprocess.Popen` makes them (None if the server cannot fork it)."""
        in_r, in_w = os.pipe()
        out_r, out_w = os.pipe()
        try:
            with open(os.devnull, "wb") as null:
                err = self.log_file.fileno() if self.log_file is not None else null.fileno()
                proc = forks.spawn(self.argv, env, (in_r, out_w, err))
        except SpawnError:
            os.close(in_w)
            os.close(out_r)
            return None
        finally:
            os.close(in_r)  # the child's ends: it has its own copies
            os.close(out_w)
        proc.stdin = os.fdopen(in_w, "wb")
        proc.stdout = os.fdopen(out_r, "rb")
        return proc

    def _release_pipe(self) -> None:
        """Close the stdout pipe of a process that has exited, once its reader has seen the EOF."""
        if self.proc is None:
            return
        if self.reader is not None:
            self.reader.join(CLOSE_GRACE_S)
        if self.proc.stdout is not None:
            self.proc.stdout.close()

    @staticmethod
    def _read(stream: IO[bytes], done: queue.SimpleQueue[tuple[str | None, int]]) -> None:
        for line in stream:
            try:
                d = json.loads(line)
                done.put((d.get("run_id"), int(d["code"])))
            except (ValueError, KeyError, TypeError):
                continue  # a pooled process writes nothing else on stdout; ignore what is not a result

    def cpu_now_s(self) -> float | None:
        now = super().cpu_now_s()
        return None if now is None else now - self.cpu_base_s

    def poll(self) -> int | None:
        if self.proc is None:
            return None
        while self.code is None:
            try:
                run_id, code = self.done.get_nowait()
            except queue.Empty:
                break
            if self.request is not None and run_id == self.request.run_id:
                self.code = code
                self.cpu_s = self.cpu_now_s()
        if self.code is not None:
            return self.code
        return self.proc.poll()

    def signal(self, sig: int) -> None:
        if self.code is None and self.running():
            assert self.proc is not None
            self.doomed = self.doomed or sig in (signal.SIGTERM, signal.SIGKILL, signal.SIGINT)
            with contextlib.suppress(ProcessLookupError):
                os.killpg(self.proc.pid, sig)

    def retire(self) -> None:
        """Wait for a stopped process to exit (SIGKILL after :data:`CLOSE_GRACE_S`); the next
        :meth:`start` starts a new one."""
        self.doomed = False
        if self.proc is not None:
            end_process(self.proc, (CLOSE_GRACE_S, signal.SIGKILL))

    def wait_stopped(self, deadline: float) -> bool:
        while self.poll() is None and time.monotonic() < deadline:
            time.sleep(0.02)
        if self.poll() is None:
            self.signal(signal.SIGKILL)
            if self.proc is not None:
                self.proc.wait()
            return True
        return False

    def close(self) -> None:
        """The trial's end: the process and its log stay for the next one (:meth:`shut` ends them)."""

    def shut(self) -> None:
        """End the process: EOF on its stdin, then SIGTERM and SIGKILL if it lingers."""
        self.eof()
        if self.proc is not None:
            end_process(self.proc, (CLOSE_GRACE_S, signal.SIGTERM), (STOP_GRACE_S, signal.SIGKILL))
        self.shut_done()

    def eof(self) -> None:
        """EOF on its stdin: a pooled process waiting for its next trial exits."""
        if self.proc is not None:
            with contextlib.suppress(OSError, ValueError):
                if self.proc.stdin is not None:
                    self.proc.stdin.close()

    def shut_done(self) -> None:
        """After the process has exited: its pipe and its log closed."""
        if self.proc is not None:
            self._release_pipe()
        if self.log_file is not None:
            self.log_file.close()
            self.log_file = None


class ProcessPool:
    """The pooled processes by name (``simserver/sim``, ``controller/r1``, ...), started on first use.

    A trial takes the processes its config names; the others wait idle on stdin (a 2-robot trial after a
    4-robot one leaves ``controller/r3`` and ``r4`` waiting), so one pool serves every team size."""

    def __init__(self, log_dir: Path) -> None:
        self.log_dir = log_dir
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.children: dict[str, PooledChild] = {}
        self.forks: ForkServer | None = None
        self.forks_failed = False
        self.servers: list[ForkServer] = []  # every one started, to close with the pool

    def fork_server(self, env: dict[str, str]) -> ForkServer | None:
        """The pool's fork server (:mod:`fleet.tools.run.spawner`), started on first use with the
        environment of the pool's processes; None with ``FLEET_FORK_SERVER=off`` or once it failed."""
        if self.forks is not None and self.forks.failure is not None:
            print(f"pool: {self.forks.failure}; starting its processes afresh", file=sys.stderr, flush=True)
            self.forks_failed = True
            self.forks = None  # it is closed with the pool, once the processes it forked are gone
        if self.forks is None and not self.forks_failed and wanted(os.environ):
            forks = ForkServer(list(SERVED), env, "pool", self.log_dir)
            try:
                forks.start()
            except OSError:
                self.forks_failed = True
                return None
            if forks.note is not None:
                print(f"pool: {forks.note}", file=sys.stderr, flush=True)
            self.forks = forks
            self.servers.append(forks)
        return self.forks

    def child(self, process: str, argv: list[str], log_path: Path, request: TrialRequest) -> PooledChild:
        c = self.children.get(process)
        if c is not None and c.argv != argv:
            c.shut()
            c = None
        if c is None:
            pool_log = self.log_dir / (process.replace("/", "-") + ".log")
            c = self.children[process] = PooledChild(process, argv, log_path, pool_log=pool_log, pool=self)
        c.assign(request, log_path)
        return c

    def close(self) -> None:
        """End every pooled process side by side (EOF, then SIGTERM and SIGKILL for those that linger,
        each step's wait taken once for all of them), saying on stderr which needed a signal."""
        children = list(self.children.values())
        for c in children:
            c.eof()
        procs = {c.process: c.proc for c in children if c.proc is not None}

        def say(text: str) -> None:
            print(text, file=sys.stderr, flush=True)

        end_processes(procs, (CLOSE_GRACE_S, signal.SIGTERM), (STOP_GRACE_S, signal.SIGKILL), say=say)
        for c in children:
            c.shut_done()
        self.children.clear()
        for forks in self.servers:
            forks.close()
        self.servers.clear()
        self.forks = None
