"""The processes of one run: each a :class:`Child` with its command, its log and its CPU time.

:func:`make_children` lists a run's processes from its :class:`~fleet.tools.run.options.RunOptions`:
the recorder first (so it misses no message), one controller per local robot, then the simulator, and
with a viewer the rerun bridge before them all (and with ``--foxglove`` the Foxglove tap before that, with
``--ros`` the ROS 2 mirror before that; with ``sim.world: ros`` the ROS 2 gateway in the simulator's place). Each child runs in its own session (process group), so a
Ctrl-C reaches the launcher alone, and its stdout and stderr go to ``logs/<run_id>/<role>-<id>.log``.
A pooled run (:mod:`fleet.tools.run.pool`) takes its children from the pool instead, the same commands
with ``--pool``.

:func:`check_starts` runs the check of a run's config against its map and of its starts
(:mod:`fleet.tools.mapreport`) as one more child of the run's fork server, before the run's own
processes start.
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import IO, TYPE_CHECKING, Protocol

from fleet.keys import BRIDGE, FOXGLOVE, RECORDER, ROS_MIRROR, SIMSERVER, controller_name, describe_process
from fleet.proc import (
    EXIT_CONFIG,
    EXIT_FAILED,
    EXIT_INCOMPLETE,
    EXIT_NO_SPACE,
    EXIT_OK,
    TrialRequest,
    python_module,
)
from fleet.security import ENV_VAR, FD_PREFIX, pipe_with
from fleet.tools.run.spawner import ForkServer, SpawnedProcess, SpawnError

if TYPE_CHECKING:
    from fleet.tools.run.options import RunOptions

POLL_S = 0.1
STOP_GRACE_S = 5.0


@dataclass
class Child:
    """One process of the run: started with :meth:`start`, reaped with its CPU time by :meth:`poll`."""

    process: str  # its name in the run: ``role/id`` (fleet.keys.process_name)
    argv: list[str]
    log_path: Path
    proc: subprocess.Popen[bytes] | SpawnedProcess | None = None
    log_file: IO[bytes] | None = None
    reported: bool = False
    cpu_s: float | None = None  # user + system CPU of the whole run, once it has exited
    cpu_at_tick0_s: float | None = None  # user + system CPU when tick 0 came (start-up and warm-up)

    def cpu_now_s(self) -> float | None:
        """User + system CPU so far, from /proc (None once it has exited or where there is no /proc)."""
        if self.proc is None:
            return None
        try:
            fields = Path(f"/proc/{self.proc.pid}/stat").read_text().rsplit(")", 1)[1].split()
        except (OSError, IndexError):
            return None
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")

    @property
    def role(self) -> str:
        return self.process.split("/")[0]

    @property
    def name(self) -> str:
        """How the launcher names it to a person: ``controller r1``, ``simserver``."""
        return describe_process(*self.process.split("/"))

    def start(self, env: dict[str, str], secret: str | None = None, forks: ForkServer | None = None) -> None:
        """Start it; ``secret`` (its identity's JSON) goes over a pipe only this child inherits
        (:mod:`fleet.security`), named by ``FLEET_ZENOH_CREDENTIALS=fd:<n>``. With ``forks`` (the run's
        fork server, :mod:`fleet.tools.run.spawner`) a child it serves is forked from it; any other, or
        one it fails to fork, is started with :mod:`subprocess`."""
        self.log_file = open(self.log_path, "wb")  # noqa: SIM115 - closed in close()
        fds: tuple[int, ...] = ()
        if secret is not None:
            fd = pipe_with(secret)
            env, fds = {**env, ENV_VAR: f"{FD_PREFIX}{fd}"}, (fd,)
        try:
            if forks is not None:  # SpawnError for a command it does not serve, or a failed fork
                with contextlib.suppress(SpawnError), open(os.devnull, "rb") as null:
                    log = self.log_file.fileno()
                    self.proc = forks.spawn(self.argv, env, (null.fileno(), log, log), fds)
                    return
            self.proc = subprocess.Popen(
                self.argv,
                stdin=subprocess.DEVNULL,
                stdout=self.log_file,
                stderr=subprocess.STDOUT,
                env=env,
                start_new_session=True,
                pass_fds=fds,
            )
        finally:
            for fd in fds:
                os.close(fd)  # the child has its own copy; the launcher keeps none

    def poll(self) -> int | None:
        """The exit code once the process has ended, else None; reaps it with its CPU time (``cpu_s``)."""
        if self.proc is None:
            return None
        if isinstance(self.proc, SpawnedProcess):
            code = self.proc.poll()
            self.cpu_s = self.proc.cpu_s
            return code
        if self.proc.returncode is None:
            try:
                pid, status, usage = os.wait4(self.proc.pid, os.WNOHANG)
            except ChildProcessError:
                return self.proc.poll()
            if pid:
                self.proc.returncode = os.waitstatus_to_exitcode(status)
                self.cpu_s = usage.ru_utime + usage.ru_stime
        return self.proc.returncode

    def signal(self, sig: int) -> None:
        if self.proc is not None and self.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(self.proc.pid, sig)

    def wait_stopped(self, deadline: float) -> bool:
        """Wait until it has exited (SIGKILL at ``deadline``); True if it had to be killed."""
        if self.proc is None:
            return False
        killed = False
        try:
            self.proc.wait(max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            self.signal(signal.SIGKILL)
            self.proc.wait()
            killed = True
        if isinstance(self.proc, SpawnedProcess):
            self.cpu_s = self.proc.cpu_s
        return killed

    def close(self) -> None:
        if self.log_file is not None:
            self.log_file.close()
            self.log_file = None

    def last_line_after(self, marker: str) -> str:
        """What follows ``marker`` on the last line of this child's log that has it ('' if none)."""
        try:
            text = self.log_path.read_text(errors="replace").splitlines()
        except OSError:
            return ""
        said = [line.split(marker, 1)[1] for line in text if marker in line]
        return said[-1].strip() if said else ""

    def tail(self, lines: int = 12) -> str:
        try:
            text = self.log_path.read_text(errors="replace").splitlines()
        except OSError:
            return ""
        return "\n".join("    " + line for line in text[-lines:])


STARTS_CHECK = "fleet.tools.mapreport"  # python -m it CONFIG --set ...: map and starts, exit 0 or 2


class StartsError(Exception):
    """The run's map or starts cannot run (``code`` 2, the check's one line), or the check failed (1)."""

    def __init__(self, line: str, code: int) -> None:
        super().__init__(line)
        self.code = code


def check_starts(options: RunOptions, env: dict[str, str], forks: ForkServer | None) -> None:
    """Check the run's config against its map and place its starts as its simulator will
    (:mod:`fleet.tools.mapreport` as a process) in a child: forked from ``forks``, which has numba and
    the simulator's modules loaded, so that the launcher imports neither, else started with
    :mod:`subprocess`. :class:`StartsError` if the map refuses the config, or a body overlaps a wall,
    the map's edge or another body."""
    cfg = options.cfg  # the user's file and overrides, so that the line names what the user gave
    argv = [*python_module(STARTS_CHECK), cfg.source, *(a for o in cfg.overrides for a in ("--set", o))]
    with tempfile.TemporaryFile() as out, open(os.devnull, "rb") as null:
        proc: subprocess.Popen[bytes] | SpawnedProcess | None = None
        if forks is not None:
            with contextlib.suppress(SpawnError):
                proc = forks.spawn(argv, env, (null.fileno(), out.fileno(), out.fileno()))
        if proc is None:
            proc = subprocess.Popen(argv, stdin=null, stdout=out, stderr=subprocess.STDOUT, env=env)
        code = proc.wait()
        out.seek(0)
        said = out.read().decode(errors="replace").strip()
    if code == EXIT_OK:
        return
    if code == EXIT_CONFIG and said:
        raise StartsError(said.splitlines()[-1], EXIT_CONFIG)
    tail = "\n".join(said.splitlines()[-20:])
    raise StartsError(
        f"launcher: the check of the starts failed ({describe_status(code)})\n{tail}", EXIT_FAILED
    )


def describe_status(code: int) -> str:
    """``exit status -9 (SIGKILL)`` for a process killed by a signal, ``exit status 1`` otherwise
    (``exit status 4 (no space left on device)`` for :data:`fleet.proc.EXIT_NO_SPACE`)."""
    if code == EXIT_NO_SPACE:
        return f"exit status {code} (no space left on device)"
    if code == EXIT_INCOMPLETE:
        return f"exit status {code} (the log is incomplete)"
    if code < 0:
        try:
            return f"exit status {code} ({signal.Signals(-code).name})"
        except ValueError:
            return f"exit status {code}"
    return f"exit status {code}"


def person(process: str) -> str:
    """``controller/r2`` -> ``controller r2`` (anything else as it is)."""
    role, sep, ident = process.partition("/")
    return describe_process(role, ident) if sep and ident else process


class ChildSource(Protocol):
    """Where a pooled run takes its children from (:class:`fleet.tools.run.pool.ProcessPool`)."""

    def child(self, process: str, argv: list[str], log_path: Path, request: TrialRequest) -> Child: ...


def make_children(
    options: RunOptions, endpoint: str, pool: ChildSource | None = None
) -> tuple[list[Child], Path | None]:
    """The run's processes, not yet started, and the ``.rrd`` the bridge saves (None: no recording)."""
    log_dir = Path(options.cfg.logging.dir)
    proc_dir = log_dir / options.run_id
    proc_dir.mkdir(parents=True, exist_ok=True)
    mcap_path = log_dir / f"{options.run_id}.mcap"
    config_path = options.config_path.resolve()
    py = sys.executable
    # (process, its command and fixed flags, its log, the MCAP it writes)
    specs: list[tuple[str, list[str], Path, str | None]] = [
        (RECORDER, python_module("fleet.tools.taps.recorder", py), proc_dir / "recorder.log", str(mcap_path))
    ]
    for rid in options.local_robots:  # the others are started by fleet join elsewhere
        specs.append(
            (
                controller_name(rid),
                [*python_module("controller", py), "--robot", rid],
                proc_dir / f"controller-{rid}.log",
                None,
            )
        )
    # sim.world: ros: the ROS 2 gateway takes the simulator's place on the bus, under its name and identity
    world = "fleet.tools.ros.gateway" if options.cfg.sim.world == "ros" else "simserver"
    specs.append((SIMSERVER, python_module(world, py), proc_dir / "simserver.log", None))
    if pool is not None:
        return [
            pool.child(
                name,
                [*argv, "--pool"],
                log,
                TrialRequest(str(config_path), options.run_id, endpoint, {}, str(log), out),
            )
            for name, argv, log, out in specs
        ], None
    common = ["--config", str(config_path), "--run-id", options.run_id, "--connect", endpoint]
    kids = [
        Child(name, [*argv, *common, *(["--out", out] if out else [])], log) for name, argv, log, out in specs
    ]
    rrd_path = None
    if options.viewer:
        where = viewer_args(os.environ, options.viewer_url, log_dir / f"{options.run_id}.rrd")
        rrd_path = Path(where[1]) if where[0] == "--rrd" else None
        bridge = [*python_module("fleet.tools.taps.bridge", py), *common, *where]
        kids.insert(0, Child(BRIDGE, bridge, proc_dir / "bridge.log"))
    if options.foxglove is not None:
        tap = [*python_module("fleet.tools.taps.foxglove_tap", py), *common, "--port", str(options.foxglove)]
        kids.insert(0, Child(FOXGLOVE, tap, proc_dir / "foxglove.log"))
    if options.ros:
        mirror = [*python_module("fleet.tools.ros.mirror", py), *common]
        kids.insert(0, Child(ROS_MIRROR, mirror, proc_dir / "ros-mirror.log"))
    return kids, rrd_path


def viewer_args(env: Mapping[str, str], viewer_url: str | None, rrd_path: Path) -> list[str]:
    """Where the bridge sends the run: a spawned viewer on a display, else ``viewer_url``, else an .rrd."""
    if env.get("DISPLAY") or env.get("WAYLAND_DISPLAY"):
        return ["--spawn"]
    if viewer_url:
        return ["--viewer-url", viewer_url]
    return ["--rrd", str(rrd_path)]


def describe_viewer(argv: list[str]) -> str:
    """What the bridge of ``argv`` does with the run, in the launcher's words."""
    if "--spawn" in argv:
        return "spawning a rerun viewer"
    if "--viewer-url" in argv:
        return f"streaming to the rerun viewer at {argv[argv.index('--viewer-url') + 1]}"
    return f"no display: saving the recording to {argv[argv.index('--rrd') + 1]} (open it with `rerun FILE`)"
