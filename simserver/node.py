"""The simulator process: the world's clock and every robot's sensors, on the bus.

A thin loop around :class:`simserver.world.World` (``docs/architecture.md``, "Time: lockstep and real
time"):

lockstep (default)
    wait until every controller and the recorder have declared their liveliness tokens and every
    ``sense`` publisher has a matching subscriber; then for tick k = 0, 1, ...: wait until the recorder
    holds tick ``k - RECORDER_WINDOW`` (its ``recorded`` progress), publish ``truth(k)``, ``sense(k)``
    to each robot and ``clock(k)``; wait for ``cmd(k)`` from every controller of the run for as long as
    it takes; integrate one ``dt``. Nothing decided waits on the wall clock, so the run is deterministic.

    The wait set is every controller of the config, whether its liveliness token is up or not: a
    controller whose zenoh link dropped (its token goes away) but whose process lives comes back, and a
    process that dies is the launcher's to report: by ``sim.on_controller_failure`` it stops the run
    (``stop``, the default) or the robot is **lost** (``continue``, see below). The wall clock only drives
    the **watchdog** and **catch-up** (:mod:`simserver.stall`): a tick that waits ``RESEND_S`` re-sends
    ``truth(k)``, the waiting robots' ``sense(k)`` and ``clock(k)`` (and does so at once when a
    waited-for controller's token comes back), since a process whose link dropped lost what was sent
    meanwhile; receivers take duplicates idempotently. After ``sim.cmd_timeout_s`` the simulator publishes a ``Watchdog`` report on
    ``fleet/<run>/watchdog`` (who, which tick, waiting for what; again every ``cmd_timeout_s``), and after
    ``sim.stall_abort_s`` a last report with ``abort`` set, and exits 1.
realtime
    the same messages on a wall-clock timer (``sim.realtime_factor`` sim seconds per wall second);
    each robot drives with the latest command that arrived, and a controller that has not answered the
    previous tick is counted as behind, never waited for; a robot whose newest command is older than
    ``sim.realtime_hold_s`` stops until the next one comes (a base's command watchdog). The
    recorder's progress and the launcher's losses are read as in lockstep, never as commands.

Losing a robot (``sim.on_controller_failure: continue``, the paper's section 6.3: the team goes on when
a searcher fails): a robot is lost when the launcher says on ``fleet/<run>/lost`` that its controller
died (an unplanned death: the wait for the current tick stops waiting for it at once, so the tick it
takes effect depends on timing), or at the first tick at or after ``at_s`` of a seeded
``faults.processes`` kill of its controller (the simulator reads the same config and decides the tick
itself, so a seeded loss is deterministic; the launcher kills the process when it sees that tick's
clock). From that tick on every ``clock`` lists it in ``lost``, the robot gets no more ``sense``, is
waited for by nobody, and its body holds still (zero velocity) as an obstacle; one Truth event line says
so. A clock announcing a loss in the middle of a tick (an unplanned death) is published again for that
tick, with ``lost``, so that teammates waiting for the dead robot's share learn of it.

After the last tick a final ``clock`` tells everyone the run is over. The ``map`` queryable serves the
native occupancy grid as a foxglove.Grid so a remote controller needs no copy of the map file.

Before it declares anything on the bus (its liveliness token, the map queryable) the node compiles its
kernels by stepping a copy of its world (:func:`simserver.world.warm_up`): a controller waits for that
token before it asks for the map, so nothing of the run waits on a compile.
"""

from __future__ import annotations

import functools
import logging
import sys
import time

from fleet import wire
from fleet.bus import AliveEvent, Bus, Inbox, Message, ZenohBus
from fleet.compiling import watch_compiles
from fleet.config import ConfigError, FleetConfig, load_config
from fleet.keys import RECORDER, SIMSERVER, Keys, controller_name
from fleet.presence import Presence, wait_for_fleet, wait_for_taps_to_leave
from fleet.proc import (
    EXIT_CONFIG,
    EXIT_FAILED,
    EXIT_OK,
    DropLog,
    StopFlag,
    base_parser,
    run_main,
    serve_trials,
    setup_logging,
)
from fleet.proto import fleet_pb2 as pb
from fleet.wire import MessageT
from simserver.build import world_of
from simserver.realtime import CommandHold
from simserver.stall import Stall
from simserver.world import warm_up

TAPS_TIMEOUT_S = 15.0  # after the run, how long to wait for the recorder to leave before closing

RECORDER_WINDOW = 50
"""Lockstep: the most ticks the simulator runs ahead of the recorder.

Before it publishes ``sense(k)`` the simulator waits until the recorder's ``recorded`` progress (the
newest tick it holds on every wire channel) is at least ``k - RECORDER_WINDOW``. A recorder that falls
behind (a slow disk, a loaded machine) then holds the fleet back instead of queueing an unbounded
backlog in zenoh and in its own inbox; 50 ticks is far more than the recorder's progress period
(``fleet.tools.taps.recorder.PROGRESS_EVERY``), so a recorder that keeps up never makes the fleet wait.
"""

ABORT_GRACE_S = 5.0  # after the abort report, how long to wait for the launcher to stop the process


class SimNode:
    """The simulator process of one run: its world, its bus and the tick loop (:meth:`run`).

    Built from the run's config (the map, the world of :func:`simserver.build.build_world`); filing what
    arrives (commands, the recorder's progress, the launcher's word of a lost robot, liveliness) and
    publishing each tick are the loop's two halves.
    """

    def __init__(self, cfg: FleetConfig, keys: Keys, bus: Bus, log: logging.Logger, stop: StopFlag) -> None:
        self.cfg = cfg
        self.keys = keys
        self.bus = bus
        self.log = log
        self.stop = stop
        info, self.world = world_of(cfg)
        self.map_payload = wire.encode_map(info.grid, kinds=info.kind)
        self.robot_ids = cfg.robot_ids
        self.inbox = Inbox()
        self.alive = Presence(keys)
        self.missed = dict.fromkeys(self.robot_ids, 0)
        self.malformed = 0
        self.drops = DropLog(log)
        self.duplicates = 0  # commands for a tick already done (a controller re-sending after a gap)
        self.recorded = -1  # the recorder's progress: the newest tick it holds on every wire channel
        self.bound_by_recorder = False  # lockstep with a recorder in the run: keep within RECORDER_WINDOW
        self.last_sent: dict[str, bytes] = {}  # the newest tick's messages, by key, for re-sending
        self.away: set[str] = set()  # processes whose token went away (link drop or death)
        self.warm = False  # the kernels compiled or loaded (warm_up)
        self.stalled_on: str | None = None  # the abort report's one line, once the run is stopped
        self.pending_events: list[str] = []
        self.last_tick = cfg.ticks - 1
        self.latest_cmd: dict[str, tuple[float, float]] = {}
        self.latest_cmd_tick: dict[str, int] = {}
        self.hold = CommandHold(self.robot_ids, cfg.sim.realtime_hold_s, cfg.sim.dt_s, log)  # realtime only
        self.wall_s = {"publish": 0.0, "wait": 0.0, "step": 0.0}  # where the wall time of ticks goes
        self.detected_by: list[str] = []  # robots whose frame of the tick just published has a detection
        self.unseen = {t.id for t in cfg.target_list} if cfg.multi_target else set()  # stop_when: all_seen
        self.cleared: dict[str, int] = {}  # robot -> first tick its brain reported "map cleared"
        self.continue_on_failure = cfg.sim.on_controller_failure == "continue"
        self.lost: dict[
            str, int
        ] = {}  # robot -> the tick it was lost at (sim.on_controller_failure: continue)
        self.lost_pending: dict[
            str, str
        ] = {}  # robot -> why, told by the launcher, to apply at the next tick
        # seeded kills of a controller: the simulator itself marks the robot lost at the tick of at_s
        self.seeded_losses: list[tuple[float, str]] = (
            [
                (f.at_s, f.process.partition("/")[2])
                for f in cfg.faults.processes
                if f.action == "kill" and f.process.startswith("controller/")
            ]
            if self.continue_on_failure
            else []
        )

    # -- bus ----------------------------------------------------------------------------------------------
    def declare(self) -> None:
        for rid in self.robot_ids:
            self.bus.subscribe(self.keys.cmd(rid), self.inbox)
        self.bus.subscribe(self.keys.recorded, self.inbox)
        if self.continue_on_failure:
            self.bus.subscribe(self.keys.lost, self.inbox)
        self.bus.watch_alive(self.keys.alive_all(), self.inbox)
        self.bus.serve(self.keys.map, lambda: self.map_payload)
        self.bus.declare_alive(self.keys.alive_of(SIMSERVER))

    def _note_alive(self, ev: AliveEvent) -> str | None:
        """Apply a liveliness event; the name of a process that came back after going away, else None."""
        change = self.alive.update(ev)
        if change is None:
            return None
        name, joined = change
        if not joined:
            self.away.add(name)
            self.log.warning("%s went away (it stays in the wait set)", name)
            return None
        if name in self.away:
            self.away.discard(name)
            self.log.info("%s is back", name)
            return name
        return None

    def _decode(self, cls: type[MessageT], msg: Message) -> MessageT | None:
        """``msg`` as a ``cls``, or None: a payload that does not decode is counted and dropped."""
        try:
            return wire.decode(cls, msg.payload)
        except wire.WireError as exc:
            self.malformed += 1
            self.drops.dropped(self.keys.relative(msg.key), f"malformed: {exc}")
            return None

    def _take_progress(self, msg: Message) -> None:
        progress = self._decode(pb.Progress, msg)
        if progress is not None:
            self.recorded = max(self.recorded, int(progress.tick))

    def wait_for_fleet(self) -> bool:
        """Block until every controller and the recorder are up and subscribed."""
        take = functools.partial(self._file, tick=-1)
        return wait_for_fleet(
            self.bus, self.keys, self.robot_ids, self.alive, self.inbox, self.stop, self.log, take
        )

    def _file(self, item: AliveEvent | Message | None, tick: int) -> None:
        """File what the inbox handed over: a liveliness event, or a message while waiting on ``tick``."""
        if isinstance(item, AliveEvent):
            self._note_alive(item)
        elif isinstance(item, Message):
            self._take(item, tick)

    def _take(self, msg: Message, tick: int) -> str | None:
        """File one message: the recorder's progress, or a command (its robot id if it is for ``tick``)."""
        if msg.key == self.keys.recorded:
            self._take_progress(msg)
            return None
        if msg.key == self.keys.lost:
            self._take_lost(msg)
            return None
        return self._take_cmd(msg, tick)

    def _take_late(self, msg: Message) -> None:
        """After the final clock only the recorder's progress still counts: it says what the log holds."""
        if msg.key == self.keys.recorded:
            self._take_progress(msg)

    def _take_lost(self, msg: Message) -> None:
        """The launcher's word that a controller died: its robot is lost as soon as the loop can say so."""
        lost = self._decode(pb.Lost, msg)
        if lost is None:
            return
        if lost.robot_id not in self.missed:
            self.drops.dropped(self.keys.relative(msg.key), f"no robot {lost.robot_id!r} in this run")
            return
        if lost.robot_id not in self.lost:
            self.lost_pending.setdefault(lost.robot_id, lost.why or "its controller died")

    def mark_lost(self, rid: str, tick: int, why: str) -> None:
        """Take ``rid`` out of the run as of ``tick``: no sense, no wait, a body that holds still."""
        if rid in self.lost or rid not in self.missed:
            return
        self.lost[rid] = tick
        self.lost_pending.pop(rid, None)
        self.world.hold_still(rid)
        line = f"{rid} lost at tick {tick} ({why}); its body holds still"
        self.pending_events.append(line)
        self.log.warning("%s (sim.on_controller_failure: continue)", line)

    def apply_losses(self, tick: int) -> None:
        """At a tick boundary, before ``tick`` is published: the launcher's reports and the seeded kills due."""
        t_s = tick * self.cfg.sim.dt_s
        for at_s, rid in self.seeded_losses:
            if t_s >= at_s - 1e-9:
                self.mark_lost(rid, tick, "its controller is killed: faults.processes")
        for rid, why in list(self.lost_pending.items()):
            self.mark_lost(rid, tick, f"its controller died: {why}")

    def clock_payload(self, final: bool = False) -> bytes:
        w = self.world
        lost = [r for r in self.robot_ids if r in self.lost]
        return wire.encode_clock(
            tick=w.tick, stamp_ns=w.time_ns, last_tick=self.last_tick, final=final, lost=lost
        )

    def _take_cmd(self, msg: Message, tick: int) -> str | None:
        """Decode a command; returns its robot id if it is the one for ``tick``."""
        try:
            cmd = wire.decode(pb.Command, msg.payload)
        except wire.WireError as exc:
            self.malformed += 1
            self.drops.dropped(msg.key, f"malformed command: {exc}")
            return None
        rid = self.keys.robot_of(msg.key)
        if rid not in self.missed or cmd.robot_id != rid:
            self.malformed += 1
            self.drops.dropped(msg.key, f"command with robot id {cmd.robot_id!r}")
            return None
        if cmd.map_cleared:
            self.cleared.setdefault(rid, int(cmd.tick))
        if self.cfg.sim.mode == "realtime":
            if cmd.tick > tick:
                self.malformed += 1  # no controller answers a tick the simulator has not published
                self.drops.dropped(msg.key, f"command for tick {cmd.tick} during tick {tick}")
                return None
            if cmd.tick >= self.latest_cmd_tick.get(rid, -1):
                self.latest_cmd[rid] = (cmd.linear_mps, cmd.angular_radps)
                self.latest_cmd_tick[rid] = int(cmd.tick)
            return rid if cmd.tick == tick else None
        if cmd.tick < tick:
            self.duplicates += 1  # a controller re-sending an old tick after a gap: already done
            return None
        if cmd.tick != tick:
            self.malformed += 1
            self.drops.dropped(msg.key, f"command for tick {cmd.tick} during tick {tick}")
            return None
        self.latest_cmd[rid] = (cmd.linear_mps, cmd.angular_radps)
        return rid

    # -- ticks --------------------------------------------------------------------------------------------
    def _send(self, key: str, payload: bytes) -> None:
        self.last_sent[key] = payload
        self.bus.publish(key, payload)

    def resend(self, robots: list[str]) -> None:
        """Re-publish the newest tick's truth, the sense frames of ``robots`` and clock, byte for byte."""
        keys = [self.keys.truth, *(self.keys.sense(r) for r in robots), self.keys.clock]
        for key in keys:
            payload = self.last_sent.get(key)
            if payload is not None:
                self.bus.publish(key, payload)

    def publish_tick(self) -> None:
        self.last_sent = {}
        w = self.world
        tick, stamp = w.tick, w.time_ns
        robots, target = w.truth()
        every = w.sense()  # every body's (the noise streams go on alike), sent to the robots not lost
        senses = [s for s in every if s.robot_id not in self.lost]
        self.detected_by = [s.robot_id for s in senses if s.fiducials]
        self.unseen -= {t[0] for t in w.targets() if t[4]} if self.detected_by else set()
        stalled = {s.robot_id: s.stalled for s in every}
        status = w.target_status()
        self._send(
            self.keys.truth,
            wire.encode_truth(
                tick=tick,
                stamp_ns=stamp,
                robots=[
                    (rid, (p.x_m, p.y_m, p.theta_rad), stalled[rid], self.missed[rid])
                    for rid, p in robots.items()
                ],
                target_xyt=None if target is None else (target.x_m, target.y_m, target.theta_rad),
                events=self.pending_events,
                target_held_by=status.held_by if status is not None else "",
                targets=[
                    (tid, fid, (p.x_m, p.y_m, p.theta_rad), held, seen)
                    for tid, fid, p, held, seen in w.targets()
                ],
            ),
        )
        self.pending_events = []
        for s in senses:
            self._send(
                self.keys.sense(s.robot_id),
                wire.encode_sense(
                    tick=tick,
                    stamp_ns=stamp,
                    robot_id=s.robot_id,
                    dt_s=self.cfg.sim.dt_s,
                    odom_xyt=(s.odom.x_m, s.odom.y_m, s.odom.theta_rad),
                    angle_min_rad=s.angle_min_rad,
                    angle_increment_rad=s.angle_increment_rad,
                    range_max_m=self.cfg.sensors.laser.range_max_m,
                    ranges_m=s.ranges_m,
                    fiducials=[(f.fiducial_id, f.range_m, f.bearing_rad, f.heading_rad) for f in s.fiducials],
                    stalled=s.stalled,
                ),
            )
        self._send(self.keys.clock, self.clock_payload())

    def _stall_step(self, stall: Stall, tick: int, what: str, missing: list[str], resend: list[str]) -> bool:
        """The wall-clock duties of a wait that still misses ``missing`` (process names): re-send, report,
        abort. False once the stall has lasted ``sim.stall_abort_s`` (the abort report is out)."""
        now = time.monotonic()
        if stall.resend_due(now):
            self.resend(resend)
        report = stall.report_due(now)
        abort = stall.abort_due(now)
        if report or abort:
            waited = stall.waited(now)
            self.bus.publish(
                self.keys.watchdog,
                pb.Watchdog(
                    tick=tick, waiting_for=what, processes=sorted(missing), waited_s=waited, abort=abort
                ).SerializeToString(),
            )
            line = f"stalled at tick {tick}: waiting for {what} from {', '.join(sorted(missing))} for {waited:.0f} s"
            if abort:
                self.stalled_on = line
                self.log.error("%s; stopping the run (sim.stall_abort_s)", line)
                return False
            self.log.warning(line)
        return True

    def wait_for_recorder(self, tick: int) -> bool:
        """Lockstep: block until the recorder holds tick ``tick - RECORDER_WINDOW``; False on stop or abort."""
        need = tick - RECORDER_WINDOW
        if not self.bound_by_recorder or self.recorded >= need:
            return True
        stall = Stall(self.cfg.sim.cmd_timeout_s, self.cfg.sim.stall_abort_s)
        while self.recorded < need and not self.stop:
            self._file(self.inbox.get(stall.wake_in(time.monotonic())), tick - 1)
            if self.recorded < need and not self._stall_step(stall, tick - 1, "recorded", [RECORDER], []):
                return False
        return not self.stop

    def collect_lockstep(self, tick: int) -> dict[str, tuple[float, float]] | None:
        """Every controller's ``cmd(tick)``, however long it takes; None on stop or after a stall abort."""
        waiting = {r for r in self.robot_ids if r not in self.lost}
        got: dict[str, tuple[float, float]] = {}
        stall = Stall(self.cfg.sim.cmd_timeout_s, self.cfg.sim.stall_abort_s)
        while waiting and not self.stop:
            item = self.inbox.get(stall.wake_in(time.monotonic()))
            if isinstance(item, AliveEvent):
                back = self._note_alive(item)
                rid = back.partition("/")[2] if back and back.startswith("controller/") else None
                if rid in waiting:
                    self.resend([rid])  # its link came back: what it missed meanwhile is lost
            elif isinstance(item, Message):
                rid = self._take(item, tick)
                if rid is not None and rid in waiting:
                    waiting.discard(rid)
                    got[rid] = self.latest_cmd[rid]
                if self.lost_pending:
                    # a controller died during this tick: stop waiting for it now and say so in this
                    # tick's clock again, for teammates that wait for its share
                    for dead in list(self.lost_pending):
                        self.mark_lost(dead, tick, f"its controller died: {self.lost_pending[dead]}")
                        waiting.discard(dead)
                        got.pop(dead, None)
                    self._send(self.keys.clock, self.clock_payload())
            if waiting:
                order = [r for r in self.robot_ids if r in waiting]
                names = [controller_name(r) for r in order]
                if not self._stall_step(stall, tick, "cmd", names, order):
                    return None
        return None if self.stop else got

    def collect_realtime(self, tick: int, until: float) -> dict[str, tuple[float, float]]:
        while not self.stop:
            left = until - time.monotonic()
            if left <= 0:
                break
            self._file(self.inbox.get(left), tick)  # commands, the recorder's progress, the launcher's losses
        for rid in self.robot_ids:
            if rid not in self.lost and self.latest_cmd_tick.get(rid, -1) < tick - 1:
                self.missed[rid] += 1
        cmds = {r: vw for r, vw in self.latest_cmd.items() if r not in self.lost}
        self.hold.apply(cmds, self.latest_cmd_tick, tick)
        return cmds

    def stop_rule_met(self, tick: int) -> str:
        """Why the run ends after ``tick`` by ``sim.stop_when`` ('' to go on; ``duration``: never early).

        ``first_observation`` (paper 5.4, the time to locate the target): a searcher's sensor frame of
        ``tick`` has a fiducial detection (the target is the only fiducial). ``map_cleared`` (paper 5.2,
        A2): a searcher's brain reported every particle eliminated in its command for ``tick`` or
        earlier. ``all_seen`` (several intruders): every target has been seen by some searcher at
        ``tick`` or before. The run then ends as at its time limit: the final clock follows the last tick.
        """
        rule = self.cfg.sim.stop_when
        if rule == "first_observation" and self.detected_by:
            return f"{', '.join(self.detected_by)} saw the target"
        if rule == "all_seen" and self.detected_by and not self.unseen:  # one target: first_observation
            return "every target has been seen"
        if rule == "map_cleared":
            done = sorted(rid for rid, k in self.cleared.items() if k <= tick)
            if done:
                return f"{', '.join(done)} cleared the map"
        return ""

    def warm_up(self) -> None:
        """Compile (or load) the kernels by stepping a copy of the world (``simserver.world.warm_up``)."""
        t0 = time.perf_counter()
        warm_up(self.world)
        self.warm = True
        self.log.info("kernels ready in %.2f s", time.perf_counter() - t0)

    def _stopped(self, tick: int) -> int:
        """The run ends inside tick ``tick``: a stop signal (exit 0) or a stall abort (exit 1)."""
        if self.stalled_on is None:
            self.log.info("stopping at tick %d: %s", tick, self.stop.reason)
            return EXIT_OK
        deadline = time.monotonic() + ABORT_GRACE_S  # let the launcher read the report and stop the fleet
        while not self.stop and time.monotonic() < deadline:
            self.inbox.get(0.1)
        return EXIT_FAILED

    def run(self) -> int:
        if not self.warm:
            self.warm_up()  # before the liveliness token: tick 0 must not be the tick that compiles
        self.declare()
        if not self.wait_for_fleet():
            return EXIT_FAILED if not self.stop else EXIT_OK
        self.bound_by_recorder = self.cfg.sim.mode == "lockstep" and RECORDER in self.alive
        period_s = self.cfg.sim.dt_s / self.cfg.sim.realtime_factor
        next_tick = started = time.monotonic()
        for tick in range(self.cfg.ticks):
            if self.stop:
                self.log.info("stopping at tick %d: %s", tick, self.stop.reason)
                return EXIT_OK
            t0 = time.perf_counter()
            if self.cfg.sim.mode == "lockstep" and not self.wait_for_recorder(tick):
                return self._stopped(tick)
            self.apply_losses(tick)
            self.publish_tick()
            t1 = time.perf_counter()
            if self.cfg.sim.mode == "lockstep":
                got = self.collect_lockstep(tick)
                if got is None:
                    return self._stopped(tick)
                cmds = got
            else:
                next_tick += period_s
                cmds = self.collect_realtime(tick, next_tick)
            t2 = time.perf_counter()
            for rid in self.lost:
                cmds.pop(rid, None)  # a lost robot's body holds still
            for line in self.world.step(cmds):
                self.pending_events.append(line)
                self.log.info(line)
            t3 = time.perf_counter()
            self.wall_s["publish"] += t1 - t0
            self.wall_s["wait"] += t2 - t1
            self.wall_s["step"] += t3 - t2
            why = self.stop_rule_met(tick)
            if why:
                self.log.info(
                    "stopping after tick %d (sim.stop_when %s): %s", tick, self.cfg.sim.stop_when, why
                )
                break
        w = self.world
        # the last tick in the log before the final clock lets the controllers go: a recorder that lost
        # its link gets their histories back only while they are up (fleet.bus, publish)
        if self.cfg.sim.mode == "lockstep" and not self.wait_for_recorder(w.tick - 1 + RECORDER_WINDOW):
            return self._stopped(w.tick)
        self.bus.publish(self.keys.stats(SIMSERVER), self.drops.stats(self.malformed))
        self.bus.publish(self.keys.clock, self.clock_payload(final=True))
        self.log.info(
            "run over after %d ticks; missed commands %s; malformed %d; repeated commands %d; lost %s",
            w.tick,
            self.missed,
            self.malformed,
            self.duplicates,
            self.lost or "none",
        )
        if self.cfg.sim.mode == "realtime":
            wall = time.monotonic() - started
            self.log.info(
                "realtime: %d ticks in %.2f s wall: %.3f Hz against %.3f Hz asked; commands late %s; "
                "stopped for want of a command %s",
                w.tick,
                wall,
                w.tick / wall,
                1.0 / period_s,
                self.missed,
                self.hold.held,
            )
        per_tick = {k: f"{1e3 * v / max(1, w.tick):.2f} ms" for k, v in self.wall_s.items()}
        self.log.info(
            "wall time per tick: sense+publish %(publish)s, waiting for commands %(wait)s, step %(step)s",
            per_tick,
        )
        final_tick = w.tick  # the final clock's; the recorder says it holds it with this progress

        def held() -> bool:
            return not self.bound_by_recorder or self.recorded >= final_tick

        if not wait_for_taps_to_leave(self.alive, self.inbox, TAPS_TIMEOUT_S, self._take_late, held):
            self.log.warning("the recorder was still up %.0f s after the run", TAPS_TIMEOUT_S)
        return EXIT_OK


def run_one(config: str, run_id: str, connect: str, log: logging.Logger, stop: StopFlag) -> int:
    """One run of the simulator: its config, a fresh world and zenoh session, to the last tick."""
    try:
        cfg = load_config(config)
    except ConfigError as exc:
        print(exc, flush=True, file=sys.stderr)
        return EXIT_CONFIG
    with ZenohBus(connect) as bus:
        # building the world compiles too: a cold cache is said on the log until warm (fleet.compiling)
        with watch_compiles(log.info):
            try:
                node = SimNode(cfg, Keys(run_id), bus, log, stop)
            except ValueError as exc:  # no room for the random starts, no fair target start: one line
                print(f"{config}: {exc}", flush=True, file=sys.stderr)
                return EXIT_CONFIG
            node.warm_up()
        return node.run()


def main() -> int:
    args = base_parser("simserver", "Searchfleet simulator server").parse_args()
    log = setup_logging("simserver", args.log_level)
    stop = StopFlag().install()
    if args.pool:
        return serve_trials(lambda req: run_one(req.config, req.run_id, req.connect, log, stop), stop, log)
    return run_one(args.config, args.run_id, args.connect, log, stop)


if __name__ == "__main__":
    run_main(main)
