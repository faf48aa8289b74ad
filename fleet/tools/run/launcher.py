"""``fleet run``: one command starts a whole fleet and reports on it.

The launcher validates the config (a bad one exits 2 before any process starts), has a child of the
run's fork server check it against its map and place the starts as the simulator will (a body in a wall
exits 2 before the router and the run's processes start;
:func:`~fleet.tools.run.children.check_starts`), starts a zenoh router inside itself on 127.0.0.1 and a
free port (or uses ``--connect ENDPOINT``), then the simulator, one controller per robot and the
recorder, each its own OS process started with ``subprocess`` and each a zenoh client of the router. It
shows a progress bar over sim time (from the ``clock`` key) and, at the end, the summary the recorder
stored in its MCAP (read without the log's messages, :mod:`fleet.tools.formats.runmeta`).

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

With ``--viewer`` the rerun bridge (:mod:`fleet.tools.taps.bridge`) is one more child, started first and waited
for (its liveliness token follows its subscription) so it misses no tick: it spawns a viewer when there
is a display ($DISPLAY or $WAYLAND_DISPLAY), else streams to ``--viewer-url`` if given, else saves
``logs/<run_id>.rrd``. ``--foxglove [PORT]`` adds the Foxglove tap (:mod:`fleet.tools.taps.foxglove_tap`)
the same way, its WebSocket server listening before its token is up, and ``--ros`` the ROS 2 mirror
(:mod:`fleet.tools.ros.mirror`), its publishers up before its token.

Several machines (``--listen tls/ADDR:PORT --certs DIR --remote-robots r3,r4``): the router listens on
that endpoint alone, with mutual TLS (every process, this machine's children too, presents the
certificate of its identity from DIR, :mod:`fleet.tools.access.certs`; the access control names subjects by
certificate common name, see :mod:`fleet.tools.access.security`). Off loopback a listen endpoint must be
``tls/``. The controllers of ``--remote-robots`` are not started here: ``fleet join`` starts them on
another machine (:mod:`fleet.tools.run.join`), and the launcher waits for their liveliness tokens (up to
``--join-timeout-s``, default :data:`JOIN_TIMEOUT_S`, naming who is missing) before the run is under way. The summary says where each
process ran.
"""

from __future__ import annotations

import os
import resource
import signal
import socket
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

from fleet.bus import FROM_ENV, AliveEvent, BusError, Inbox, Message, ZenohBus
from fleet.keys import Keys, controller_name
from fleet.presence import ClockSequence
from fleet.proc import (
    EXIT_CONFIG,
    EXIT_DEGRADED,
    EXIT_FAILED,
    EXIT_INCOMPLETE,
    EXIT_NO_SPACE,
    EXIT_OK,
    INCOMPLETE_SAID,
    run_env,
)
from fleet.proto import fleet_pb2 as pb
from fleet.tools.access.names import LAUNCHER, common_name
from fleet.tools.formats.runmeta import stored_summary
from fleet.tools.run.children import (
    POLL_S,
    STARTS_CHECK,
    STOP_GRACE_S,
    Child,
    StartsError,
    check_starts,
    describe_status,
    describe_viewer,
    make_children,
    person,
)
from fleet.tools.run.faults import FaultPlan
from fleet.tools.run.options import RunOptions
from fleet.tools.run.router import RunRouter, connected, start_router
from fleet.tools.run.spawner import FORK_SERVER, ForkServer, wanted
from fleet.tools.run.summary import RunResult, describe_stall, format_summary
from fleet.tools.run.warmup import WarmupWatch

if TYPE_CHECKING:
    from fleet.tools.run.pool import ProcessPool

END_GRACE_S = 30.0
END_CHECK_S = 10.0  # a process that exits 0 before the final clock: how long to wait for the run's end
BRIDGE_UP_S = 60.0
RUN_ID_PROBE_S = 1.0  # how long the launcher asks the router for processes of its run id before starting


class RunIdTakenError(Exception):
    """Another fleet with the same run id is live on the router: two would cross-talk."""


class Launcher:
    """Starts, supervises and stops one run's processes; :meth:`run` returns its :class:`RunResult`."""

    def __init__(self, options: RunOptions, *, err=sys.stderr, pool: ProcessPool | None = None) -> None:
        self.options = options
        self.cfg = options.cfg
        self.run_id = options.run_id
        self.keys = Keys(self.run_id)
        self.err = err
        self.mcap_path = Path(self.cfg.logging.dir) / f"{self.run_id}.mcap"
        self.joined: set[str] = set()  # remote controllers (process names) seen alive
        self.joined_from: dict[str, str] = {}  # remote controller -> the address it joined from
        self.router: RunRouter | None = None
        self.forks: ForkServer | None = None
        self.rrd_path: Path | None = None
        self.children: list[Child] = []
        self.interrupted = False
        self.started_at = time.monotonic()
        self.first_clock_at: float | None = None  # monotonic time of tick 0's clock
        self.final_clock_at: float | None = None
        self.own_cpu_at_tick0_s: float | None = None  # this process's CPU (with the router) at tick 0
        self.continue_on_failure = self.cfg.sim.on_controller_failure == "continue"
        self.faults = FaultPlan(
            self.cfg.faults.processes, continue_on_failure=self.continue_on_failure, say=self.say
        )
        self.lost_at: dict[str, float] = {}  # robot -> sim time of the first clock that lists it as lost
        self.died_at: dict[str, float] = {}  # robot -> sim time the launcher saw its controller die
        self.sim_s = 0.0  # the newest sim time seen on the clock
        self.missed_final = False  # the simulator finished but its final clock never reached us
        self.bus: ZenohBus | None = None
        self.parent_pid = os.getppid()  # a launcher whose parent is gone (fleet experiment killed) stops
        self.pool = pool  # a reusable fleet's processes (fleet.tools.run.pool): this run is one of its trials
        if pool is not None and (
            options.viewer or options.remote_robots or options.connect is not None or options.ros
        ):
            raise ValueError(
                "a pooled trial runs on its own router, with no viewer, no ROS 2 and no remote robots"
            )

    @property
    def security(self) -> str:
        """How the run was secured, for the summary."""
        return self.router.security if self.router is not None else ""

    def say(self, text: str) -> None:
        print(text, file=self.err, flush=True)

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
        remote = self.options.remote_robots
        wanted = {controller_name(r) for r in remote}
        if not wanted:
            return []
        self.say(
            f"launcher: waiting for {', '.join(person(w) for w in sorted(wanted))} to join: "
            f"fleet join CONFIG --connect {self.options.listen or endpoint} --robots {','.join(remote)} "
            f"--run-id {self.run_id} --certs DIR"
        )
        inbox = Inbox()
        bus.watch_alive(self.keys.alive_all(), inbox)
        deadline = time.monotonic() + self.options.join_timeout_s
        while not wanted <= self.joined:
            if time.monotonic() >= deadline:
                missing = sorted(wanted - self.joined)
                self.say(
                    f"launcher: {', '.join(person(m) for m in missing)} did not join within "
                    f"{self.options.join_timeout_s:g} s (run fleet join on its machine); stopping the fleet"
                )
                return missing
            if self.interrupted or any(c.poll() is not None for c in self.children):
                return []
            item = inbox.get(POLL_S)
            if isinstance(item, AliveEvent):
                for name in wanted:
                    if item.key == self.keys.alive_of(name):
                        if item.alive and name not in self.joined:
                            self.say(f"launcher: {person(name)} joined")
                        (self.joined.add if item.alive else self.joined.discard)(name)
        if self.router is not None:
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
            if c.wait_stopped(deadline):
                self.say(f"launcher: {c.name} did not stop within {STOP_GRACE_S:g} s of SIGTERM; killed it")

    def _start_fork_server(self, env: dict[str, str]) -> ForkServer | None:
        """The run's fork server (:mod:`fleet.tools.run.spawner`), importing what the run's simulator,
        controllers and recorder import; None (every child from subprocess) if it cannot start."""
        modules = ["fleet.tools.taps.recorder"]
        if not self.options.starts_checked:
            modules.append(STARTS_CHECK)
        if self.options.local_robots:
            modules.append("controller")
        if self.options.cfg.sim.world != "ros":
            modules.append("simserver")
        forks = ForkServer(modules, env, self.run_id, self.options.config_path.resolve())
        try:
            forks.start()
        except OSError as exc:
            self.say(f"launcher: no fork server ({exc}); starting every process afresh")
            forks.close()
            return None
        if forks.note is not None:
            self.say(f"launcher: {forks.note}")
        return forks

    def _on_sigint(self, _signum: int, _frame: object) -> None:
        self.interrupted = True

    def run(self) -> RunResult:
        t0 = self.started_at = time.monotonic()
        old_int = signal.signal(signal.SIGINT, self._on_sigint)
        old_term = signal.signal(signal.SIGTERM, self._on_sigint)
        try:
            env = run_env(os.environ)
            if self.pool is None and wanted(os.environ):  # first: the check and the processes fork from it
                self.forks = self._start_fork_server(env)
            if not self.options.starts_checked:  # before the router and the run's processes (StartsError)
                check_starts(self.options, env, self.forks)
            connect = self.options.connect
            self.router = start_router(self.options) if connect is None else connected(connect)
            endpoint = self.router.endpoint
            credentials = self.router.credentials
            mine = credentials.of(LAUNCHER) if credentials else FROM_ENV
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
                self.children, self.rrd_path = make_children(self.options, endpoint, self.pool)
                forks = self.forks
                for c in self.children:
                    c.start(env, credentials.secret(c.process) if credentials else None, forks)
                    if forks is not None and forks.failure is not None:  # it keeps the children it has
                        self.say(f"launcher: {forks.failure}; starting the other processes afresh")
                        forks = None
                    if c.role == "bridge":
                        self.say(f"launcher: viewer: {describe_viewer(c.argv)}")
                        if not self.wait_alive(bus, self.keys.alive_of(c.process), c):
                            self.say(
                                "launcher: the rerun bridge did not come up; the run goes on without waiting"
                            )
                    elif c.role == "foxglove":  # up once its server listens and its subscriptions are in
                        self.say(
                            f"launcher: foxglove: serving the run on ws://127.0.0.1:{self.options.foxglove}"
                        )
                        if not self.wait_alive(bus, self.keys.alive_of(c.process), c):
                            self.say("launcher: the Foxglove tap did not come up; the run goes on without it")
                    elif c.role == "ros":  # up once its ROS 2 publishers and its subscriptions are in
                        self.say("launcher: ros: mirroring the run into ROS 2 (docs/ros2.md)")
                        if not self.wait_alive(bus, self.keys.alive_of(c.process), c):
                            self.say("launcher: the ROS 2 mirror did not come up; the run goes on without it")
                missing = self.wait_joiners(bus, endpoint)
                if missing:
                    code, failures = EXIT_FAILED, [f"{person(m)}: did not join" for m in missing]
                else:
                    code, failures = self.supervise(clock_inbox)
            wall_s = time.monotonic() - t0
            startup_s = None if self.first_clock_at is None else self.first_clock_at - t0
            cpu = {c.process: c.cpu_s for c in self.children if c.cpu_s is not None}
            if self.forks is not None and self.forks.idle():
                self.forks.close()  # its children are gone: reaped, it reports its own CPU time
                if self.forks.cpu_s is not None:
                    cpu[FORK_SERVER] = self.forks.cpu_s
            cpu_run = {
                c.process: c.cpu_s - c.cpu_at_tick0_s
                for c in self.children
                if c.cpu_s is not None and c.cpu_at_tick0_s is not None
            }
            lost = {**{r: t for r, t in self.died_at.items() if r not in self.lost_at}, **self.lost_at}
            result = RunResult(code, self.run_id, self.mcap_path, wall_s, failures, startup_s, cpu, cpu_run)
            result.lost = dict(sorted(lost.items()))
            here = [LAUNCHER, *(c.process for c in self.children)]
            result.where[f"here ({socket.gethostname()})"] = [person(p) for p in here]
            for r in self.options.remote_robots:
                name = controller_name(r)
                if name in self.joined:
                    place = f"joined from {self.joined_from.get(name, 'another machine')}"
                    result.where.setdefault(place, []).append(person(name))
            return result
        finally:
            self.stop_all()
            for c in self.children:
                c.close()
            if self.forks is not None:
                self.forks.close()
            if self.router is not None:
                self.router.close()
            signal.signal(signal.SIGINT, old_int)
            signal.signal(signal.SIGTERM, old_term)

    def supervise(self, clock_inbox: Inbox) -> tuple[int, list[str]]:
        bar = self._bar()
        self.clock = ClockSequence()
        self.last_t = 0.0
        sim_done_at: float | None = None
        failures: list[str] = []
        config_failure = False
        warmup = WarmupWatch(self.children)  # a cold numba cache: who compiles, until tick 0

        def say(text: str) -> None:
            if bar is not None:
                bar.write(f"launcher: {text}", file=self.err)
            else:
                self.say(f"launcher: {text}")

        try:
            while True:
                bar = self._read_clock(clock_inbox, bar, 0.0)
                warmup.show(bar, say, self.first_clock_at is not None)
                self.faults.resume_due()
                stalled = self._read_watchdog(bar)
                if stalled:
                    if bar is not None:
                        bar.close()
                        bar = None
                    self.stop_all()
                    return EXIT_FAILED, stalled
                if not self.interrupted and os.getppid() != self.parent_pid:
                    self.interrupted = True
                    self.say("\nlauncher: the process that started it went away")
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
                        if c.role == "recorder" and status == EXIT_NO_SPACE:
                            why = f"{self.mcap_path}: no space left on device (exit status {status})"
                        incomplete = c.role == "recorder" and status == EXIT_INCOMPLETE
                        if incomplete:
                            what = c.last_line_after(INCOMPLETE_SAID) or f"see {c.log_path}"
                            why = f"{self.mcap_path} is incomplete: {what}"
                        if status == EXIT_CONFIG and self.first_clock_at is None:
                            # a process that found its input unusable before tick 0 (the ROS 2 gateway's
                            # topics): its one line, and the run's exit 2
                            config_failure = True
                            failures.append(c.tail(1).strip() or f"{c.name}: {why}")
                        else:
                            failures.append(f"{c.name}: {why}")
                        if bar is not None:
                            bar.close()
                            bar = None
                        if incomplete:
                            self.say(f"launcher: {why}")
                        else:
                            self.say(f"launcher: {c.name} died ({why}); stopping the fleet")
                        tail = c.tail()
                        if tail:
                            self.say(f"  last lines of {c.log_path}:\n{tail}")
                    elif c.role == "simserver":
                        sim_done_at = time.monotonic()
                if failures:
                    self.stop_all()
                    return (EXIT_CONFIG if config_failure else EXIT_FAILED), failures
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
            self.faults.lost(rid, t, clock.tick, self.children)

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
                who = ", ".join(person(p) for p in report.processes) or "the fleet"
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
                self.faults.due(clock.stamp_ns / 1e9, now, self.children)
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
                    # set from sim time, never a sum of increments (whose rounding drifts past the total)
                    bar.n = min(round(t, 3), bar.total)
                    bar.update(0)  # tqdm's own pacing of redraws
                    self.last_t = t
            if self.clock.final or time.monotonic() >= deadline:
                return bar
            item = inbox.get(max(0.0, deadline - time.monotonic()))
            if item is not None:
                inbox.put(item)

    def _bar(self) -> Any:
        if not self.options.progress:
            return None
        from tqdm import tqdm

        return tqdm(
            total=round(self.cfg.ticks * self.cfg.sim.dt_s, 3),
            unit="sim s",
            desc=f"run {self.run_id}",
            file=self.err,
            dynamic_ncols=True,
            bar_format="{l_bar}{bar}| {n:.1f}/{total:.1f} sim s [{elapsed}<{remaining}{postfix}]",
        )


def run_command(options: RunOptions) -> int:
    """The body of ``fleet run``: runs the fleet, prints the summary and returns the exit code."""
    launcher = Launcher(options)
    try:
        result = launcher.run()
    except (BusError, RunIdTakenError) as exc:
        print(exc, file=sys.stderr)
        return EXIT_CONFIG
    except StartsError as exc:
        print(exc, file=sys.stderr)
        return exc.code
    if result.mcap_path.exists():
        try:
            summary = stored_summary(result.mcap_path)
            if summary is None:  # a log cut short, without the recorder's summary: read it whole
                from fleet.tools.formats.mcaplog import summarize  # numpy and the wire: only here

                summary = summarize(result.mcap_path, options.cfg.robot_ids)
            print(format_summary(options.cfg, result, summary), flush=True)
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
