"""``fleet run``: one command starts a whole fleet and reports on it.

The launcher validates the config (a bad one exits 2 before any process starts), starts a zenoh
router inside itself on 127.0.0.1 and a free port (or uses ``--connect ENDPOINT``), then the
simulator, one controller per robot and the recorder, each its own OS process started with
``subprocess`` and each a zenoh client of the router. It shows a progress bar over sim time (from
the ``clock`` key) and, at the end, a summary read back from the MCAP the recorder wrote.

Supervision: children run in their own sessions (process groups) so a Ctrl-C reaches the launcher
alone, which then stops every child (SIGTERM, then SIGKILL) and leaves no process behind. A child
that dies is reported by role, id and exit status within the poll period (0.1 s), the rest of the
fleet is stopped (the recorder finishes its file) and the run exits 1. Each child's stderr goes to
``logs/<run_id>/<role>-<id>.log``; the tail is printed when a child fails.

Losing a robot (``sim.on_controller_failure: continue``; the paper's section 6.3, a team that goes on
when a searcher fails): a controller that dies once the run is going does not stop the fleet. The
launcher prints who died and when (``launcher: controller r2 died (exit status -9 (SIGKILL)) at t=30.1
s; the team goes on (sim.on_controller_failure: continue)``) and tells the simulator on
``fleet/<run>/lost`` (a ``Lost``), which takes the robot out at once and lists it in its clocks from
then on. A seeded kill of a controller (``faults.processes``, ``action: kill``) is the simulator's to
time under this policy: it marks the robot lost at the tick of ``at_s`` and the launcher kills the
process when it sees that tick's clock, so the same seed gives the same digest. The run then goes to
its last tick, the summary names the lost robots (``lost robots      r2 at 30.1 s``) and the launcher
exits :data:`fleet.proc.EXIT_DEGRADED` (3). Any other child that dies still stops the run (exit 1), as
does a controller that dies before tick 0.

Stalls: the simulator's lockstep watchdog reports a tick that waits longer than ``sim.cmd_timeout_s``
on ``fleet/<run>/watchdog``; the launcher prints each report as one line (``launcher: stalled at tick
272: waiting for cmd from controller r2 for 10 s``). A report with ``abort`` set (the stall lasted
``sim.stall_abort_s``) stops the fleet and the run exits 1, naming the process it waited for.

With ``--viewer`` the rerun bridge (:mod:`fleet.tools.bridge`) is one more child, started first and waited
for (its liveliness token follows its subscription) so it misses no tick: it spawns a viewer when there
is a display ($DISPLAY or $WAYLAND_DISPLAY), else streams to ``--viewer-url`` if given, else saves
``logs/<run_id>.rrd``.

Several machines (``--listen tls/ADDR:PORT --certs DIR --remote-robots r3,r4``): the router listens on
that endpoint alone, with mutual TLS (every process, this machine's children too, presents the
certificate of its identity from DIR, :mod:`fleet.tools.certs`; the access control names subjects by
certificate common name, see :mod:`fleet.tools.security`). Off loopback a listen endpoint must be
``tls/``. The controllers of ``--remote-robots`` are not started here: ``fleet join`` starts them on
another machine (:mod:`fleet.tools.join`), and the launcher waits for their liveliness tokens (up to
``--join-timeout-s``, default :data:`JOIN_TIMEOUT_S`, naming who is missing) before the run is under way. The summary says where each
process ran.
"""

from __future__ import annotations

import contextlib
import datetime as dt
import os
import resource
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any

from fleet.bus import FROM_ENV, AliveEvent, BusError, EmbeddedRouter, Inbox, Message, ZenohBus
from fleet.config import ConfigError, FleetConfig, load_config
from fleet.keys import BRIDGE, RECORDER, SIMSERVER, Keys, controller_name, describe_process, valid_chunk
from fleet.presence import ClockSequence
from fleet.proc import EXIT_CONFIG, EXIT_DEGRADED, EXIT_FAILED, EXIT_OK, child_env, python_module
from fleet.proto import fleet_pb2 as pb
from fleet.tools.security import LAUNCHER

if TYPE_CHECKING:
    from fleet.tools.pool import ProcessPool

POLL_S = 0.1
STOP_GRACE_S = 5.0
END_GRACE_S = 30.0
END_CHECK_S = 10.0  # a process that exits 0 before the final clock: how long to wait for the run's end
BRIDGE_UP_S = 60.0
JOIN_TIMEOUT_S = 110.0  # joiners must be up before the simulator's own start-up wait (120 s) ends
RUN_ID_PROBE_S = 1.0  # how long the launcher asks the router for processes of its run id before starting


class RunIdTakenError(Exception):
    """Another fleet with the same run id is live on the router: two would cross-talk."""


@dataclass
class Child:
    process: str  # its name in the run: ``role/id`` (fleet.keys.process_name)
    argv: list[str]
    log_path: Path
    proc: subprocess.Popen[bytes] | None = None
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

    def start(self, env: dict[str, str]) -> None:
        self.log_file = open(self.log_path, "wb")  # noqa: SIM115 - closed in close()
        self.proc = subprocess.Popen(
            self.argv,
            stdin=subprocess.DEVNULL,
            stdout=self.log_file,
            stderr=subprocess.STDOUT,
            env=env,
            start_new_session=True,
        )

    def poll(self) -> int | None:
        """The exit code once the process has ended, else None; reaps it with its CPU time (``cpu_s``)."""
        if self.proc is None:
            return None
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

    def wait_stopped(self, deadline: float) -> None:
        """Wait until it has exited (SIGKILL at ``deadline``)."""
        if self.proc is None:
            return
        try:
            self.proc.wait(max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            self.signal(signal.SIGKILL)
            self.proc.wait()

    def close(self) -> None:
        if self.log_file is not None:
            self.log_file.close()
            self.log_file = None

    def tail(self, lines: int = 12) -> str:
        try:
            text = self.log_path.read_text(errors="replace").splitlines()
        except OSError:
            return ""
        return "\n".join("    " + line for line in text[-lines:])


def describe_status(code: int) -> str:
    if code < 0:
        try:
            return f"exit status {code} ({signal.Signals(-code).name})"
        except ValueError:
            return f"exit status {code}"
    return f"exit status {code}"


@dataclass
class RunResult:
    code: int
    run_id: str
    mcap_path: Path
    wall_s: float
    failures: list[str] = field(default_factory=list)
    startup_s: float | None = None  # from the launcher's start to tick 0's clock
    cpu_s: dict[str, float] = field(default_factory=dict)  # per process (role/id): user + system CPU
    cpu_run_s: dict[str, float] = field(default_factory=dict)  # the same from tick 0 on (start-up apart)
    lost: dict[str, float] = field(default_factory=dict)  # robot -> sim time it was lost (exit 3)
    where: dict[str, list[str]] = field(default_factory=dict)  # where -> the processes that ran there


def default_run_id(cfg: FleetConfig) -> str:
    stem = "".join(ch if valid_chunk(ch) else "-" for ch in Path(cfg.source).stem) or "run"
    return f"{stem}-s{cfg.sim.seed}-{dt.datetime.now().strftime('%Y%m%d-%H%M%S')}-{os.getpid()}"


class Launcher:
    def __init__(
        self,
        cfg: FleetConfig,
        config_path: Path,
        *,
        run_id: str | None,
        connect: str | None,
        progress: bool,
        viewer: bool = False,
        viewer_url: str | None = None,
        zenoh_config: str | None = None,
        listen: str | None = None,
        certs: Path | None = None,
        remote_robots: tuple[str, ...] = (),
        join_timeout_s: float = JOIN_TIMEOUT_S,
        out=sys.stdout,
        err=sys.stderr,
        pool: ProcessPool | None = None,
    ) -> None:
        self.cfg = cfg
        self.config_path = config_path.resolve()
        self.run_id = run_id or default_run_id(cfg)
        self.keys = Keys(self.run_id)
        self.connect = connect
        self.progress = progress
        self.out = out
        self.err = err
        self.log_dir = Path(cfg.logging.dir)
        self.mcap_path = self.log_dir / f"{self.run_id}.mcap"
        self.viewer = viewer or viewer_url is not None
        self.viewer_url = viewer_url
        self.zenoh_config = zenoh_config
        self.listen = listen
        self.certs = certs
        self.remote_robots = tuple(remote_robots)
        self.join_timeout_s = join_timeout_s
        self.joined: set[str] = set()  # remote controllers (process names) seen alive
        self.joined_from: dict[str, str] = {}  # remote controller -> the address it joined from
        self.router: EmbeddedRouter | None = None
        self.security = ""  # how the run was secured, for the summary
        self.credentials: Any = None  # fleet.tools.security.RunCredentials while the run is on
        self.rrd_path: Path | None = None
        self.children: list[Child] = []
        self.interrupted = False
        self.started_at = time.monotonic()
        self.first_clock_at: float | None = None  # monotonic time of tick 0's clock
        self.final_clock_at: float | None = None
        self.own_cpu_at_tick0_s: float | None = None  # this process's CPU (with the router) at tick 0
        self.faults_done: set[int] = set()
        self.resume_at: list[tuple[float, Child]] = []  # stopped children and when to let them go on
        self.continue_on_failure = cfg.sim.on_controller_failure == "continue"
        self.lost_at: dict[str, float] = {}  # robot -> sim time of the first clock that lists it as lost
        self.died_at: dict[str, float] = {}  # robot -> sim time the launcher saw its controller die
        self.sim_s = 0.0  # the newest sim time seen on the clock
        self.missed_final = False  # the simulator finished but its final clock never reached us
        self.bus: ZenohBus | None = None
        self.pool = pool  # a reusable fleet's processes (fleet.tools.pool): this run is one of its trials
        if pool is not None and (self.viewer or self.remote_robots or connect is not None):
            raise ValueError("a pooled trial runs on its own router, with no viewer and no remote robots")

    def say(self, text: str) -> None:
        print(text, file=self.err, flush=True)

    def make_children(self, endpoint: str) -> list[Child]:
        proc_dir = self.log_dir / self.run_id
        proc_dir.mkdir(parents=True, exist_ok=True)
        py = sys.executable
        # (process, its command and fixed flags, its log, the MCAP it writes)
        specs: list[tuple[str, list[str], Path, str | None]] = [
            (
                RECORDER,
                python_module("fleet.tools.recorder", py),
                proc_dir / "recorder.log",
                str(self.mcap_path),
            )
        ]
        for rid in self.cfg.robot_ids:
            if rid in self.remote_robots:
                continue  # started by fleet join elsewhere
            specs.append(
                (
                    controller_name(rid),
                    [*python_module("controller", py), "--robot", rid],
                    proc_dir / f"controller-{rid}.log",
                    None,
                )
            )
        specs.append((SIMSERVER, python_module("simserver", py), proc_dir / "simserver.log", None))
        if self.pool is not None:
            from fleet.proc import TrialRequest

            return [
                self.pool.child(
                    name,
                    [*argv, "--pool"],
                    log,
                    TrialRequest(str(self.config_path), self.run_id, endpoint, {}, str(log), out),
                )
                for name, argv, log, out in specs
            ]
        common = ["--config", str(self.config_path), "--run-id", self.run_id, "--connect", endpoint]
        kids = [
            Child(name, [*argv, *common, *(["--out", out] if out else [])], log)
            for name, argv, log, out in specs
        ]
        if self.viewer:
            where = viewer_args(os.environ, self.viewer_url, self.log_dir / f"{self.run_id}.rrd")
            self.rrd_path = Path(where[1]) if where[0] == "--rrd" else None
            bridge = [*python_module("fleet.tools.bridge", py), *common, *where]
            kids.insert(0, Child(BRIDGE, bridge, proc_dir / "bridge.log"))
        return kids

    def wait_alive(self, bus: ZenohBus, key: str, child: Child, timeout_s: float = BRIDGE_UP_S) -> bool:
        """Wait for ``child`` to declare ``key`` (it does so after subscribing); False if it died or timed out."""
        inbox = Inbox()
        bus.watch_alive(key, inbox)
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline and child.poll() is None and not self.interrupted:
            item = inbox.get(POLL_S)
            if isinstance(item, AliveEvent) and item.alive:
                return True
        return False

    def wait_joiners(self, bus: ZenohBus, endpoint: str) -> list[str]:
        """Wait for the controllers of ``--remote-robots`` to declare their tokens (``fleet join`` on
        another machine); the process names still missing after ``join_timeout_s`` (said in one
        line), or [] once all are up. A local child that dies meanwhile ends the wait (supervise reports it)."""
        wanted = {controller_name(r) for r in self.remote_robots}
        if not wanted:
            return []
        self.say(
            f"launcher: waiting for {', '.join(_person(w) for w in sorted(wanted))} to join: "
            f"fleet join CONFIG --connect {self.listen or endpoint} --robots {','.join(self.remote_robots)} "
            f"--run-id {self.run_id} --certs DIR"
        )
        inbox = Inbox()
        bus.watch_alive(self.keys.alive_all(), inbox)
        deadline = time.monotonic() + self.join_timeout_s
        while not wanted <= self.joined:
            if time.monotonic() >= deadline:
                missing = sorted(wanted - self.joined)
                self.say(
                    f"launcher: {', '.join(_person(m) for m in missing)} did not join within "
                    f"{self.join_timeout_s:g} s (run fleet join on its machine); stopping the fleet"
                )
                return missing
            if self.interrupted or any(c.poll() is not None for c in self.children):
                return []
            item = inbox.get(POLL_S)
            if isinstance(item, AliveEvent):
                for name in wanted:
                    if item.key == self.keys.alive_of(name):
                        if item.alive and name not in self.joined:
                            self.say(f"launcher: {_person(name)} joined")
                        (self.joined.add if item.alive else self.joined.discard)(name)
        if self.router is not None:
            from fleet.tools.certs import common_name

            links = self.router.clients()
            for name in wanted:
                if common_name(name) in links:
                    self.joined_from[name] = links[common_name(name)]
        return []

    def stop_all(self) -> None:
        for c in self.children:
            c.signal(signal.SIGTERM)
            c.signal(signal.SIGCONT)  # a stopped child (a fault) must run to take its SIGTERM
        deadline = time.monotonic() + STOP_GRACE_S
        for c in self.children:
            c.wait_stopped(deadline)

    def _on_sigint(self, _signum: int, _frame: object) -> None:
        self.interrupted = True

    def run(self) -> RunResult:
        t0 = self.started_at = time.monotonic()
        old_int = signal.signal(signal.SIGINT, self._on_sigint)
        old_term = signal.signal(signal.SIGTERM, self._on_sigint)
        router: EmbeddedRouter | None = None
        try:
            if self.connect is None:
                router = self.router = self.start_router()
                endpoint = router.endpoint
            else:
                endpoint = self.connect
                self.security = f"as the router at {endpoint} has it (the launcher sets no rules there)"
            env = child_env(os.environ)
            env.setdefault("PYTHONUNBUFFERED", "1")
            mine = self.credentials.of(LAUNCHER) if self.credentials else FROM_ENV
            with ZenohBus(endpoint, credentials=mine) as bus:
                live = bus.alive_now(self.keys.alive_all(), timeout_s=RUN_ID_PROBE_S)
                if live:
                    raise RunIdTakenError(
                        f"--run-id {self.run_id}: a fleet with this run id is already live on the router at "
                        f"{endpoint} ({', '.join(sorted(live))}); choose another --run-id"
                    )
                bus.declare_alive(self.keys.alive("launcher", "main"))
                self.bus = bus
                clock_inbox = Inbox()
                bus.subscribe(self.keys.clock, clock_inbox)
                self.watchdog_inbox = Inbox()
                bus.subscribe(self.keys.watchdog, self.watchdog_inbox)
                self.children = self.make_children(endpoint)
                for c in self.children:
                    c.start({**env, **self.credentials.env(c.process)} if self.credentials else env)
                    if c.role == "bridge":
                        self.say(f"launcher: viewer: {describe_viewer(c.argv)}")
                        if not self.wait_alive(bus, self.keys.alive_of(c.process), c):
                            self.say(
                                "launcher: the rerun bridge did not come up; the run goes on without waiting"
                            )
                missing = self.wait_joiners(bus, endpoint)
                if missing:
                    code, failures = EXIT_FAILED, [f"{_person(m)}: did not join" for m in missing]
                else:
                    code, failures = self.supervise(clock_inbox)
            wall_s = time.monotonic() - t0
            startup_s = None if self.first_clock_at is None else self.first_clock_at - t0
            cpu = {c.process: c.cpu_s for c in self.children if c.cpu_s is not None}
            cpu_run = {
                c.process: c.cpu_s - c.cpu_at_tick0_s
                for c in self.children
                if c.cpu_s is not None and c.cpu_at_tick0_s is not None
            }
            lost = {**{r: t for r, t in self.died_at.items() if r not in self.lost_at}, **self.lost_at}
            result = RunResult(code, self.run_id, self.mcap_path, wall_s, failures, startup_s, cpu, cpu_run)
            result.lost = dict(sorted(lost.items()))
            here = [LAUNCHER, *(c.process for c in self.children)]
            result.where[f"here ({socket.gethostname()})"] = [_person(p) for p in here]
            for r in self.remote_robots:
                name = controller_name(r)
                if name in self.joined:
                    place = f"joined from {self.joined_from.get(name, 'another machine')}"
                    result.where.setdefault(place, []).append(_person(name))
            return result
        finally:
            self.stop_all()
            for c in self.children:
                c.close()
            if router is not None:
                router.close()
            if self.credentials is not None:
                self.credentials.close()
            signal.signal(signal.SIGINT, old_int)
            signal.signal(signal.SIGTERM, old_term)

    def start_router(self) -> EmbeddedRouter:
        """The run's own router; with ``security.mode: usrpwd``, fresh credentials for each process of the
        run and access control generated from the key space (:mod:`fleet.tools.security`)."""
        from fleet.tools.security import RunCredentials, access_control, identities

        if self.certs is not None:  # mutual TLS: the certificate is the identity
            names = [n for n in identities(self.cfg.robot_ids, bridge=self.viewer)]
            local = [n for n in names if n not in {controller_name(r) for r in self.remote_robots}]
            self.credentials = RunCredentials(self.run_id, local, certs=self.certs)
            acl = None
            rules = "no access control (security.mode: none)"
            if self.cfg.security.mode != "none":
                acl = access_control(self.keys, self.cfg.robot_ids, bridge=self.viewer, by_certificate=True)
                rules = f"router access control by certificate name ({len(acl['rules'])} rules, default deny)"
            self.security = f"mutual TLS on {self.listen}: {len(names)} identities, certificates from {self.certs}; {rules}"
            return EmbeddedRouter(
                listen=self.listen, security=self.credentials.router(acl), site_config=self.zenoh_config
            )
        if self.cfg.security.mode == "none":
            self.security = "none (security.mode: none): any client of the router may read and write the run"
            return EmbeddedRouter(site_config=self.zenoh_config, listen=self.listen)

        names = identities(self.cfg.robot_ids, bridge=self.viewer)
        self.credentials = RunCredentials(self.run_id, names)
        acl = access_control(self.keys, self.cfg.robot_ids, bridge=self.viewer)
        self.security = (
            f"usrpwd: {len(names)} identities, fresh this run; router access control "
            f"({len(acl['rules'])} rules, default deny)"
        )
        return EmbeddedRouter(
            security=self.credentials.router(acl), site_config=self.zenoh_config, listen=self.listen
        )

    def supervise(self, clock_inbox: Inbox) -> tuple[int, list[str]]:
        bar = self._bar()
        self.clock = ClockSequence()
        self.last_t = 0.0
        sim_done_at: float | None = None
        failures: list[str] = []
        try:
            while True:
                bar = self._read_clock(clock_inbox, bar, 0.0)
                self._resume_due()
                stalled = self._read_watchdog(bar)
                if stalled:
                    if bar is not None:
                        bar.close()
                        bar = None
                    self.stop_all()
                    return EXIT_FAILED, stalled
                if self.interrupted:
                    self.say("\nlauncher: interrupted; stopping the fleet")
                    self.stop_all()
                    return 130, ["interrupted"]
                for c in self.children:
                    status = c.poll()
                    if status is None or c.reported:
                        continue
                    c.reported = True
                    if self._lost_controller(c, status):
                        continue
                    if status == 0 and not self.clock.final and not failures:
                        # it may have read the final clock a moment before this process did, or this
                        # process missed it: then the simulator's own clean exit says the run is over
                        bar = self._await_end(clock_inbox, bar, END_CHECK_S)
                        if not self.clock.final and self._sim_finished() and not self.missed_final:
                            self.missed_final = True
                            self.say(
                                f"launcher: the final clock never reached the launcher (last tick seen "
                                f"{self.clock.last_seen}, {self.clock.gaps} gaps); the simulator finished the run"
                            )
                    if status != 0 or not (self.clock.final or self._sim_finished()):
                        why = describe_status(status) if status != 0 else "exit status 0 before the run ended"
                        failures.append(f"{c.name}: {why}")
                        if bar is not None:
                            bar.close()
                            bar = None
                        self.say(f"launcher: {c.name} died ({why}); stopping the fleet")
                        tail = c.tail()
                        if tail:
                            self.say(f"  last lines of {c.log_path}:\n{tail}")
                    elif c.role == "simserver":
                        sim_done_at = time.monotonic()
                if failures:
                    self.stop_all()
                    return EXIT_FAILED, failures
                if all(c.poll() is not None for c in self.children):
                    return (EXIT_DEGRADED if self.died_at or self.lost_at else EXIT_OK), []
                if sim_done_at is not None and time.monotonic() - sim_done_at > END_GRACE_S:
                    late = [c.name for c in self.children if c.poll() is None]
                    self.say(
                        f"launcher: {', '.join(late)} still running {END_GRACE_S:.0f} s after the run ended; stopping"
                    )
                    self.stop_all()
                    return EXIT_FAILED, [f"{n}: did not exit" for n in late]
                # once the final clock is out the processes end within moments: look more often
                time.sleep(POLL_S if not self.clock.final else POLL_S / 10)
        finally:
            if bar is not None:
                bar.close()

    def _sim_finished(self) -> bool:
        """Whether the simulator has exited 0: it does so only once its final clock is out."""
        return any(c.role == "simserver" and c.poll() == 0 for c in self.children)

    def _await_end(self, inbox: Inbox, bar: Any, wait_s: float) -> Any:
        """Wait up to ``wait_s`` for the final clock, or for the simulator to finish."""
        deadline = time.monotonic() + wait_s
        while not self.clock.final and not self._sim_finished() and time.monotonic() < deadline:
            bar = self._read_clock(inbox, bar, POLL_S / 2)
        return bar

    def _lost_controller(self, c: Child, status: int) -> bool:
        """``sim.on_controller_failure: continue``: a controller that died once the run was going is a
        lost robot, not the end of the run; say so, tell the simulator, and return True."""
        if not (self.continue_on_failure and c.role == "controller" and self.first_clock_at is not None):
            return False
        if status == 0 and self.clock.final:
            return False  # a normal end
        rid = c.process.partition("/")[2]
        why = describe_status(status) if status != 0 else "exit status 0 before the run ended"
        # a seeded kill: when the simulator took it out; else the newest sim time seen (timing decides)
        when = self.lost_at.get(rid, self.sim_s)
        self.died_at.setdefault(rid, when)
        self.say(
            f"launcher: {c.name} died ({why}) at t={when:.1f} s; the team goes on "
            "(sim.on_controller_failure: continue)"
        )
        if self.bus is not None:
            self.bus.publish(self.keys.lost, pb.Lost(robot_id=rid, why=why).SerializeToString())
        return True

    def _note_lost(self, clock: Any) -> None:
        """Robots a clock lists as lost: note when, and kill a controller whose seeded kill this is."""
        for rid in clock.lost:
            if rid in self.lost_at:
                continue
            t = clock.stamp_ns / 1e9
            self.lost_at[rid] = t
            for i, fault in enumerate(self.cfg.faults.processes):
                if i in self.faults_done or fault.action != "kill" or fault.process != controller_name(rid):
                    continue
                self.faults_done.add(i)
                child = next((c for c in self.children if c.process == fault.process), None)
                if child is not None:
                    self.say(
                        f"launcher: fault: killing {child.name} at t={t:.1f} s "
                        f"(the simulator took {rid} out at tick {clock.tick})"
                    )
                    child.signal(signal.SIGKILL)

    def _read_watchdog(self, bar: Any) -> list[str]:
        """Print the simulator's stall reports; the failures to stop the run with once one aborts it."""
        inbox: Inbox | None = getattr(self, "watchdog_inbox", None)
        if inbox is None:
            return []
        for item in inbox.drain():
            if not isinstance(item, Message):
                continue
            try:
                report = pb.Watchdog.FromString(item.payload)
            except Exception:
                continue
            line = describe_stall(report)
            if report.abort:
                self.say(
                    f"{chr(10) if bar is not None else ''}launcher: {line}; stopping the fleet (sim.stall_abort_s)"
                )
                who = ", ".join(_person(p) for p in report.processes) or "the fleet"
                return [
                    f"{who}: stalled at tick {report.tick} ({report.waiting_for}) for {report.waited_s:.0f} s"
                ]
            if bar is not None:
                bar.write(f"launcher: {line}", file=self.err)
            else:
                self.say(f"launcher: {line}")
        return []

    def _read_clock(self, inbox: Inbox, bar: Any, wait_s: float) -> Any:
        """Advance the progress bar from queued clock messages; wait up to ``wait_s`` for the final one."""
        deadline = time.monotonic() + wait_s
        while True:
            for item in inbox.drain():
                if not isinstance(item, Message):
                    continue
                clock = pb.Clock()
                try:
                    clock.ParseFromString(item.payload)
                except Exception:
                    continue
                if self.continue_on_failure and clock.lost and not clock.final:
                    self._note_lost(clock)  # also from a clock repeated to announce a loss in mid-tick
                if not self.clock.accept(clock):
                    continue  # not the simulator's next tick: it ends nothing
                now = time.monotonic()
                if not clock.final:
                    self.sim_s = max(self.sim_s, clock.stamp_ns / 1e9)
                self._faults_due(clock.stamp_ns / 1e9, now)
                if self.first_clock_at is None:
                    self.first_clock_at = now
                    for c in self.children:
                        c.cpu_at_tick0_s = c.cpu_now_s()
                    own = resource.getrusage(resource.RUSAGE_SELF)
                    self.own_cpu_at_tick0_s = own.ru_utime + own.ru_stime
                if clock.final:
                    self.final_clock_at = now
                t = clock.stamp_ns / 1e9
                if bar is not None and t > self.last_t:
                    bar.update(round(t - self.last_t, 3))
                    self.last_t = t
            if self.clock.final or time.monotonic() >= deadline:
                return bar
            item = inbox.get(max(0.0, deadline - time.monotonic()))
            if item is not None:
                inbox.put(item)

    def _faults_due(self, sim_s: float, now: float) -> None:
        """Seeded process faults (``faults.processes``): stop or kill a child once the run reaches its time.

        With ``sim.on_controller_failure: continue`` a controller's kill waits for the clock that lists
        its robot as lost (:meth:`_note_lost`): the simulator picks the tick, so the run is deterministic."""
        for i, fault in enumerate(self.cfg.faults.processes):
            if i in self.faults_done or sim_s < fault.at_s:
                continue
            if (
                self.continue_on_failure
                and fault.action == "kill"
                and fault.process.startswith("controller/")
            ):
                continue
            self.faults_done.add(i)
            child = next((c for c in self.children if c.process == fault.process), None)
            if child is None:
                continue
            if fault.action == "kill":
                self.say(f"launcher: fault: killing {child.name} at t={sim_s:.1f} s")
                child.signal(signal.SIGKILL)
            else:
                self.say(f"launcher: fault: stopping {child.name} at t={sim_s:.1f} s for {fault.for_s:g} s")
                child.signal(signal.SIGSTOP)
                self.resume_at.append((now + fault.for_s, child))

    def _resume_due(self) -> None:
        now = time.monotonic()
        for when, child in [r for r in self.resume_at if r[0] <= now]:
            self.resume_at.remove((when, child))
            child.signal(signal.SIGCONT)
            self.say(f"launcher: fault: {child.name} goes on")

    def _bar(self) -> Any:
        if not self.progress:
            return None
        from tqdm import tqdm

        return tqdm(
            total=round(self.cfg.ticks * self.cfg.sim.dt_s, 3),
            unit="sim s",
            desc=f"run {self.run_id}",
            file=self.err,
            dynamic_ncols=True,
            bar_format="{l_bar}{bar}| {n:.1f}/{total:.1f} sim s [{elapsed}<{remaining}]",
        )


def _person(process: str) -> str:
    """``controller/r2`` -> ``controller r2`` (anything else as it is)."""
    role, sep, ident = process.partition("/")
    return describe_process(role, ident) if sep and ident else process


def describe_stall(report: Any) -> str:
    """One line for a ``Watchdog`` report.

    >>> describe_stall(pb.Watchdog(tick=272, waiting_for="cmd", processes=["controller/r2"], waited_s=10.2))
    'stalled at tick 272: waiting for cmd from controller r2 for 10 s'
    >>> describe_stall(pb.Watchdog(tick=80, waiting_for="recorded", processes=["recorder/rec"], waited_s=3))
    'stalled at tick 80: waiting for the recorder to catch up for 3 s'
    """
    who = ", ".join(_person(p) for p in report.processes)
    if report.waiting_for == "recorded":
        what = "the recorder to catch up"
    else:
        what = f"{report.waiting_for} from {who}"
    return f"stalled at tick {report.tick}: waiting for {what} for {report.waited_s:.0f} s"


def format_summary(cfg: FleetConfig, result: RunResult, summary: Any) -> str:
    sim_s = summary.sim_s
    rtf = sim_s / result.wall_s if result.wall_s > 0 else 0.0

    malformed = getattr(summary, "malformed", {})

    def count(name: str, n: int) -> str:
        bad = malformed.get(name, 0)
        return f"{name} {n}" + (f" ({bad} malformed)" if bad else "")

    dropped = ", ".join(count(name, n) for name, n in sorted(summary.dropped.items())) or "none"

    def t(v: float | None) -> str:
        return "never" if v is None else f"{v:.1f} s"

    lines = [
        f"run {result.run_id}",
        f"  ticks            {summary.ticks}",
        f"  sim time         {sim_s:.1f} s",
        f"  wall time        {result.wall_s:.1f} s",
        f"  real-time factor {rtf:.1f}x",
        "  first target observation (sim time):",
        *[f"    {rid:<14} {t(v)}" for rid, v in summary.first_seen_s.items()],
        f"    {'team':<14} {t(summary.team_first_seen_s)}",
        f"  missed commands  {summary.missed_commands}",
        f"  dropped input    {dropped}",
        f"  target pinned    longest {summary.pinned_longest_s:.1f} s, {summary.pinned_s:.1f} s in all; "
        f"{summary.contacts} body contacts",
        f"  messages         {summary.messages} on {len(summary.channels)} channels",
        f"  log              {result.mcap_path}",
        f"  wire digest      {summary.digest}",
    ]
    if result.lost:
        lines.append(f"  lost robots      {', '.join(f'{r} at {t:.1f} s' for r, t in result.lost.items())}")
    for i, (place, procs) in enumerate(result.where.items()):
        lines.append(f"  {'processes' if i == 0 else '':<16} {place}: {', '.join(procs) or 'none'}")
    if summary.truncated:
        lines.append("  (the log ends early: it was read up to its last complete chunk)")
    return "\n".join(lines)


def viewer_args(env: Mapping[str, str], viewer_url: str | None, rrd_path: Path) -> list[str]:
    """Where the bridge sends the run: a spawned viewer on a display, else ``viewer_url``, else an .rrd."""
    if env.get("DISPLAY") or env.get("WAYLAND_DISPLAY"):
        return ["--spawn"]
    if viewer_url:
        return ["--viewer-url", viewer_url]
    return ["--rrd", str(rrd_path)]


def describe_viewer(argv: list[str]) -> str:
    if "--spawn" in argv:
        return "spawning a rerun viewer"
    if "--viewer-url" in argv:
        return f"streaming to the rerun viewer at {argv[argv.index('--viewer-url') + 1]}"
    return f"no display: saving the recording to {argv[argv.index('--rrd') + 1]} (open it with `rerun FILE`)"


def run_command(
    config: str,
    *,
    run_id: str | None,
    connect: str | None,
    progress: bool,
    viewer: bool = False,
    viewer_url: str | None = None,
    zenoh_config: str | None = None,
    listen: str | None = None,
    certs: str | None = None,
    remote_robots: str | None = None,
    join_timeout_s: float = JOIN_TIMEOUT_S,
) -> int:
    """The body of ``fleet run``: returns the exit code."""
    from fleet.tools.mcaplog import read_summary

    try:
        cfg = load_config(config)
    except ConfigError as exc:
        print(exc, file=sys.stderr)
        return EXIT_CONFIG
    if run_id is not None and not valid_chunk(run_id):
        print(f"--run-id {run_id!r}: use letters, digits, '_', '-' or '.'", file=sys.stderr)
        return EXIT_CONFIG
    try:
        remote, certs_dir = check_network(
            cfg, connect, listen, certs, remote_robots, viewer or viewer_url is not None
        )
    except ValueError as exc:
        print(exc, file=sys.stderr)
        return EXIT_CONFIG
    if not 0 < join_timeout_s <= JOIN_TIMEOUT_S:
        print(
            f"--join-timeout-s {join_timeout_s:g}: give 0 < S <= {JOIN_TIMEOUT_S:g} (the simulator waits "
            "120 s for the whole fleet)",
            file=sys.stderr,
        )
        return EXIT_CONFIG
    launcher = Launcher(
        cfg,
        Path(config),
        run_id=run_id,
        connect=connect,
        progress=progress,
        viewer=viewer,
        viewer_url=viewer_url,
        zenoh_config=zenoh_config,
        listen=listen,
        certs=certs_dir,
        remote_robots=remote,
        join_timeout_s=join_timeout_s,
    )
    try:
        result = launcher.run()
    except (BusError, RunIdTakenError) as exc:
        print(exc, file=sys.stderr)
        return EXIT_CONFIG
    if result.mcap_path.exists():
        try:
            summary = read_summary(result.mcap_path, cfg.robot_ids)
            print(format_summary(cfg, result, summary), flush=True)
            print(f"  security         {launcher.security}", flush=True)
            if launcher.rrd_path is not None and launcher.rrd_path.exists():
                print(f"  viewer recording {launcher.rrd_path}", flush=True)
        except Exception as exc:
            print(f"launcher: cannot summarise {result.mcap_path}: {exc}", file=sys.stderr)
    if result.code == EXIT_DEGRADED:
        print(
            f"run {result.run_id} finished without {', '.join(result.lost)} (exit {EXIT_DEGRADED}: "
            "sim.on_controller_failure: continue)",
            file=sys.stderr,
        )
    elif result.code != EXIT_OK:
        print(f"run {result.run_id} failed: {'; '.join(result.failures)}", file=sys.stderr)
    return result.code


def _is_loopback(endpoint: str) -> bool:
    import ipaddress

    host = endpoint.partition("/")[2].rpartition(":")[0].strip("[]")
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def check_network(
    cfg: FleetConfig,
    connect: str | None,
    listen: str | None,
    certs: str | None,
    remote_robots: str | None,
    viewer: bool,
) -> tuple[tuple[str, ...], Path | None]:
    """Check ``--listen``, ``--certs`` and ``--remote-robots`` together: the remote robots and the
    certificates folder (resolved), or ValueError with one line naming the flag and the fix.

    """
    from fleet.tools.certs import ROUTER, CertsError, check_folder
    from fleet.tools.security import identities

    remote = tuple(r for r in (remote_robots or "").split(",") if r)
    if listen is not None:
        if connect is not None:
            raise ValueError(
                "--listen sets where the launcher's own router listens; with --connect there is none, leave one out"
            )
        proto, _, addr = listen.partition("/")
        host, _, port = addr.rpartition(":")
        if proto not in ("tcp", "tls") or not host or not port.isdigit() or not 0 < int(port) < 65536:
            raise ValueError(f"--listen {listen}: write tls/<address>:<port>, e.g. tls/0.0.0.0:7447")
        if proto != "tls" and not _is_loopback(listen):
            raise ValueError(
                f"--listen {listen}: off loopback the router takes TLS only; write tls/{addr} and give "
                "--certs DIR (fleet certs DIR --config CONFIG)"
            )
        if proto == "tls" and certs is None:
            raise ValueError(
                f"--listen {listen}: TLS needs --certs DIR (make one with fleet certs DIR --config CONFIG)"
            )
    if certs is not None and (listen is None or not listen.startswith("tls/")):
        raise ValueError("--certs is for the router's TLS: give --listen tls/<address>:<port> with it")
    unknown = [r for r in remote if r not in cfg.robot_ids]
    if unknown:
        raise ValueError(
            f"--remote-robots {remote_robots}: {', '.join(unknown)} not in the config's robots ({', '.join(cfg.robot_ids)})"
        )
    if remote and certs is None:
        raise ValueError(
            f"--remote-robots {remote_robots}: joiners reach the router over TLS; give --listen tls/<address>:<port> --certs DIR"
        )
    if certs is None:
        return remote, None
    local = [
        n for n in identities(cfg.robot_ids, bridge=viewer) if n not in {controller_name(r) for r in remote}
    ]
    try:
        return remote, check_folder(certs, [ROUTER, *local])
    except CertsError as exc:
        raise ValueError(str(exc)) from None
