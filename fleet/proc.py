"""What every fleet process does the same way: command-line plumbing, logging, and exit codes.

A process is started by the launcher as ``python -m <package> --config FILE --run-id ID --connect EP``,
with its zenoh identity on a pipe named by ``FLEET_ZENOH_CREDENTIALS=fd:<n>`` in its environment, never
on the command line or in a file (:mod:`fleet.security`).
With ``--pool`` it is one of a reusable fleet's processes instead (:func:`serve_trials`): it keeps its
imports and compiled kernels and runs one trial after another, each read as a JSON line on stdin.
It exits 0 when the run is over, 2 on a bad config (one line on stderr, before touching the network),
and 1 on any other failure. The launcher (``fleet run``) has one more code of its own,
:data:`EXIT_DEGRADED` (3): the run finished, but without a robot whose controller died
(``sim.on_controller_failure: continue``, paper section 6.3). It also exits when its parent (the launcher) goes away, so no process is
ever left behind.
"""

from __future__ import annotations

import argparse
import atexit
import contextlib
import dataclasses
import errno
import json
import logging
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import NoReturn

from fleet.proto import fleet_pb2 as pb
from fleet.security import ENV_VAR, CredentialsError, hand_over, parse_credentials

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_CONFIG = 2
EXIT_DEGRADED = 3
"""``fleet run`` only: the run reached its last tick, but a controller died on the way and its robot was
lost (``sim.on_controller_failure: continue``); the summary names it. Neither success nor failure."""
EXIT_NO_SPACE = 4
"""A process could not write its output for want of space (ENOSPC, EDQUOT, EFBIG). Its own log is on
the same full disk, so the code is the reason: the launcher says "no space left on device" and names
the file."""
EXIT_INCOMPLETE = 5
"""The recorder only: the run ended, but some of its wire messages never reached the log (a publisher's
history no longer held them when the recorder asked again); the file says which (``fleet.incomplete``
metadata, shown by ``fleet info``) and the launcher names them."""
INCOMPLETE_SAID = "the log is incomplete: "  # the recorder's log line the launcher quotes on EXIT_INCOMPLETE
NO_SPACE_ERRNOS = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EFBIG})


CREDENTIALS_HELP = (
    f"Credentials are never arguments (a command line is public): {ENV_VAR}=FILE in the environment names "
    'a file only its user can read, {"user": ..., "password": ...}, that the zenoh session presents to '
    "the router; the launcher makes one per process and run. Unset: no credentials."
)


CODE_ROOT = str(Path(__file__).resolve().parents[1])
"""The folder this process's ``fleet``, ``controller`` and ``simserver`` packages are in."""


def python_module(module: str, python: str = sys.executable) -> list[str]:
    """The command that runs ``python -m module`` from this process's own code (with :func:`child_env`).

    ``python -m`` puts the working directory first on ``sys.path``, so a child started in a folder
    that holds another copy of the project (a second checkout, a worktree) would run that copy's
    controller or simulator beside this process's launcher. ``-P`` leaves the working directory out and
    :func:`child_env` puts :data:`CODE_ROOT` first, so every process of a run runs the same code.
    """
    return [python, "-P", "-m", module]


def run_env(env: Mapping[str, str]) -> dict[str, str]:
    """``env`` for a run's processes: :func:`child_env`, their output unbuffered (each line in its log
    as it is written) unless ``env`` says otherwise."""
    return {"PYTHONUNBUFFERED": "1", **child_env(env)}


BLAS_THREADS = "OPENBLAS_NUM_THREADS"


def child_env(env: Mapping[str, str]) -> dict[str, str]:
    """``env`` for a child started with :func:`python_module`: :data:`CODE_ROOT` first on PYTHONPATH,
    and numpy's BLAS on one thread unless ``env`` says otherwise (:data:`BLAS_THREADS`).

    numpy's OpenBLAS starts a thread per core when numpy is imported; a fleet's R + 2 processes share
    the cores already, and no process makes a matrix product big enough to split; with one thread a
    process also imports numpy and numba with less CPU.
    """
    rest = [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p and p != CODE_ROOT]
    return {BLAS_THREADS: "1", **env, "PYTHONPATH": os.pathsep.join([CODE_ROOT, *rest])}


class _Parser(argparse.ArgumentParser):
    """A process's parser: ``--config``, ``--run-id`` and ``--connect`` are required unless ``--pool``."""

    def parse_args(self, args=None, namespace=None):  # type: ignore[no-untyped-def, override]
        ns = super().parse_args(args, namespace)
        if not ns.pool:
            missing = [f"--{name.replace('_', '-')}" for name in TRIAL_ARGS if getattr(ns, name) is None]
            if missing:
                self.error(f"the following arguments are required: {', '.join(missing)} (or --pool)")
        return ns


TRIAL_ARGS = ("config", "run_id", "connect")


def base_parser(prog: str, description: str) -> argparse.ArgumentParser:
    p = _Parser(prog=prog, description=description, epilog=CREDENTIALS_HELP)
    p.add_argument("--config", help="fleet config YAML")
    p.add_argument("--run-id", help="run id: keys live under fleet/<run-id>/")
    p.add_argument("--connect", help="zenoh router endpoint, e.g. tcp/127.0.0.1:7447")
    p.add_argument(
        "--pool",
        action="store_true",
        help="a reusable fleet's process: run the trials given on stdin, one JSON line each "
        "(config, run id, endpoint), one after another without restarting; each trial's result is a "
        "JSON line on stdout (fleet.tools.run.pool starts processes this way)",
    )
    p.add_argument("--log-level", default=os.environ.get("FLEET_LOG_LEVEL", "INFO"), help="logging level")
    return p


@dataclass(frozen=True)
class TrialRequest:
    """One trial for a pooled process: what its command line says for a process of one run."""

    config: str
    run_id: str
    connect: str
    env: dict[str, str]  # environment entries for this trial
    log: str | None = None  # this trial's log file; None: the process's stderr
    out: str | None = None  # the recorder's MCAP
    credentials: str | None = None  # this trial's identity (JSON), on the stdin pipe only the launcher writes

    @classmethod
    def from_line(cls, line: str) -> TrialRequest:
        d = json.loads(line)
        return cls(
            config=str(d["config"]),
            run_id=str(d["run_id"]),
            connect=str(d["connect"]),
            env={str(k): str(v) for k, v in d.get("env", {}).items()},
            log=None if d.get("log") is None else str(d["log"]),
            out=None if d.get("out") is None else str(d["out"]),
            credentials=None if d.get("credentials") is None else str(d["credentials"]),
        )

    def to_line(self) -> str:
        return json.dumps(dataclasses.asdict(self), sort_keys=True) + "\n"


def serve_trials(run_one: Callable[[TrialRequest], int], stop: StopFlag, log: logging.Logger) -> int:
    """A pooled process's life: read a :class:`TrialRequest` per line on stdin, run it with ``run_one``
    (which builds the trial's node afresh: its own zenoh session, config, seed and world), write
    ``{"run_id": ..., "code": ...}`` on stdout, and wait for the next; end at EOF (the pool closed) or
    once stopped (SIGTERM, or the parent gone).

    Only the process outlives a trial: its imports, compiled kernels and caches of pure functions.
    Everything a trial computes is made from its request, so a trial's wire bytes are the same whether it
    ran first or tenth (tests/test_pool.py). Each trial's log lines go to the request's ``log`` file, as a
    fresh process's would; the pool's own lines and anything unexpected go to stderr.
    """
    out = sys.stdout
    streams = [h for h in logging.getLogger().handlers if isinstance(h, logging.StreamHandler)]
    for line in sys.stdin:
        if not line.strip():
            continue
        try:
            req = TrialRequest.from_line(line)
        except (ValueError, KeyError, TypeError, AttributeError) as exc:
            log.error("a malformed trial request (%s): %r; dropped", exc, line[:200])
            out.write(json.dumps({"run_id": None, "code": EXIT_CONFIG}) + "\n")
            out.flush()
            continue
        try:
            hand_over(
                parse_credentials(req.credentials, "the trial's credentials") if req.credentials else None
            )
        except CredentialsError as exc:
            log.error("trial %s: %s; not run", req.run_id, exc)
            out.write(json.dumps({"run_id": req.run_id, "code": EXIT_CONFIG}) + "\n")
            out.flush()
            continue
        os.environ.update(req.env)
        trial_log = open(req.log, "a", encoding="utf-8") if req.log else None  # noqa: SIM115
        before = [h.setStream(trial_log) for h in streams] if trial_log is not None else []
        try:
            with contextlib.redirect_stderr(trial_log) if trial_log is not None else contextlib.nullcontext():
                code = run_one(req)
        except Exception:
            log.exception("trial %s failed", req.run_id)
            code = EXIT_FAILED
        finally:
            if trial_log is not None:
                for h, stream in zip(streams, before, strict=True):
                    h.setStream(stream)
                trial_log.close()
            for k in req.env:
                os.environ.pop(k, None)
            hand_over(None)
        out.write(json.dumps({"run_id": req.run_id, "code": code}) + "\n")
        out.flush()
        if stop:
            log.info("pool process stopping: %s", stop.reason)
            break
    return EXIT_OK


def setup_logging(name: str, level: str) -> logging.Logger:
    logging.basicConfig(
        level=getattr(logging, level.upper(), logging.INFO),
        format=f"%(asctime)s {name} %(levelname)s %(message)s",
        stream=sys.stderr,
    )
    return logging.getLogger(name)


class StopFlag:
    """Set by SIGTERM/SIGINT, or when the parent process goes away."""

    def __init__(self) -> None:
        self._event = threading.Event()
        self.reason = ""
        self._ppid = os.getppid()

    def install(self) -> StopFlag:
        for sig in (signal.SIGTERM, signal.SIGINT):
            signal.signal(sig, self._on_signal)
        return self

    def _on_signal(self, signum: int, _frame: object) -> None:
        self.set(signal.Signals(signum).name)

    def set(self, reason: str) -> None:
        if not self._event.is_set():
            self.reason = reason
            self._event.set()

    def __bool__(self) -> bool:
        if not self._event.is_set() and os.getppid() != self._ppid:
            self.set("parent exited")
        return self._event.is_set()


class DropLog:
    """Dropped input, counted per key and logged at most once per key per ``every_s`` seconds.

    A process that drops a malformed or unbelievable message logs it, but a flood of them (a fuzzer, a
    misbehaving client) must not turn into a line per message: the first drop on a key is logged at
    once, later ones within ``every_s`` are counted and folded into the next line for that key.
    ``counts`` holds every drop per key, for the process's final report.

    >>> import logging
    >>> d = DropLog(logging.getLogger("doctest"), every_s=60.0)
    >>> for _ in range(3):
    ...     d.dropped("robot/r1/cmd", "malformed")
    >>> d.counts, d.total
    ({'robot/r1/cmd': 3}, 3)
    """

    def __init__(self, log: logging.Logger, every_s: float = 1.0) -> None:
        self.log = log
        self.every_s = every_s
        self.counts: dict[str, int] = {}
        self._last_line_s: dict[str, float] = {}
        self._unlogged: dict[str, int] = {}

    @property
    def total(self) -> int:
        return sum(self.counts.values())

    def stats(self, malformed: int) -> bytes:
        """What this process dropped, as the ``ProcessStats`` it says at the end of the run
        (``malformed``: how many of the drops did not decode)."""
        return pb.ProcessStats(
            dropped=self.total, malformed=malformed, dropped_by_key=self.counts
        ).SerializeToString()

    def dropped(self, key: str, why: str) -> None:
        self.counts[key] = self.counts.get(key, 0) + 1
        now = time.monotonic()
        last = self._last_line_s.get(key)
        if last is not None and now - last < self.every_s:
            self._unlogged[key] = self._unlogged.get(key, 0) + 1
            return
        more = self._unlogged.pop(key, 0)
        also = f" (and {more} more since the last line)" if more else ""
        self.log.warning("dropped a message on %s: %s%s", key, why, also)
        self._last_line_s[key] = now


def run_main(fn: Callable[[], int]) -> None:
    """Run ``fn`` and exit with its code; a KeyboardInterrupt is a clean stop.

    With ``FLEET_PROFILE=DIR`` in the environment the process runs under cProfile and writes
    ``DIR/<prog>-<pid>.prof`` (read it with ``python -m pstats``), for finding where a tick goes.
    The clock is the process's CPU time (every thread's, zenoh's own included), not the wall: on a
    shared machine, and in lockstep where most of a process's wall time is waiting, only CPU time says
    what a tick costs. CPU the zenoh threads spend while Python waits is charged to the wait.
    """
    profile_dir = os.environ.get("FLEET_PROFILE")
    profiler = None
    if profile_dir:
        import cProfile

        profiler = cProfile.Profile(time.process_time)
        profiler.enable()
    try:
        code = fn()
    except KeyboardInterrupt:
        code = EXIT_OK
    finally:
        if profiler is not None and profile_dir:
            profiler.disable()
            os.makedirs(profile_dir, exist_ok=True)
            name = os.path.basename(sys.argv[0]).replace(".py", "") or "fleet"
            profiler.dump_stats(os.path.join(profile_dir, f"{name}-{os.getpid()}.prof"))
    exit_process(code)


def exit_process(code: int) -> NoReturn:
    """Exit with ``code`` once the process's own ending is done, without the interpreter's teardown.

    By the time ``main`` returns, a fleet process has closed what it opened (its zenoh session, its
    MCAP, its files; each in a ``with``). What the interpreter would do next is the ending Python
    promises, done here in its order: wait for the threads that are not daemons, run the ``atexit``
    functions (``logging.shutdown`` among them, which flushes and closes every log handler) and flush
    the standard streams. Then ``os._exit``: the rest of a normal exit is freeing every module,
    numba's dispatchers and LLVM's state among them, which nothing outside the process can see and
    which costs 0.1 to 0.4 s of CPU in a process that imported the kernels (measured on
    ``python -c "import controller.node"``), in each of a fleet's processes at every run's end.
    """
    main = threading.main_thread()
    for thread in threading.enumerate():
        if thread is not main and not thread.daemon:
            thread.join()
    atexit._run_exitfuncs()
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    os._exit(code if isinstance(code, int) else EXIT_FAILED)
