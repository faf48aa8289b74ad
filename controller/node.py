"""One searcher's process: decode, call the brain, encode.

The controller's side of the lockstep (``docs/architecture.md``, "Time: lockstep and real time"): on
``sense(k)`` the controller also waits for ``share(k-1)`` from every teammate of the config (none in
comms mode ``none``: a robot then knows no teammate) that is not lost, for as long as it takes, runs
one :meth:`controller.brain.Brain.step`, and publishes ``share(k)``, ``cloud(k)`` and ``cmd(k)``, in
that order. Its inputs at tick k are exactly ``sense(k)`` and the teammates' ``share(k-1)`` whatever
the timing, which is what makes a lockstep run deterministic. A teammate whose liveliness token goes
away stays in the wait set (a link that dropped comes back; a process that died is the launcher's to
report). With ``controller.localization: mcl`` the pose of ``sense(k)`` goes through the robot's MCL
(``controller.localize``) first; the brain and the share get its estimate, and ``cloud(k)`` carries it.

Lost teammates (``sim.on_controller_failure: continue``, the paper's section 6.3): the simulator's
``clock`` lists the robots whose controllers died (``Clock.lost``). With that policy a controller steps
tick k only once it also holds ``clock(k)``, and from the tick a clock first lists a teammate it neither
waits for that teammate's shares nor uses them (eqs. 6-8 then sum over the teammates left), so the tick
a seeded loss takes effect is the simulator's decision alone and the run stays deterministic. A clock
that repeats the current tick with a longer ``lost`` (an unplanned death in the middle of a tick) is
taken for its ``lost`` alone.

Catch-up after a dropped link: the controller keeps what it published for its last two ticks. A
``sense`` for a tick it already answered (the simulator re-sends it when a command is late) makes it
re-publish that tick's share, cloud and cmd; a wait for a tick's inputs that lasts ``RESEND_S``, or a
teammate's or the simulator's token coming back, makes it re-publish its kept shares and its newest
outputs, since whoever was away lost them. Duplicates it receives are dropped (a sense or share it
already holds or no longer needs).

Only the simulator's clock ends the process: a final ``clock`` counts when
:class:`fleet.presence.ClockSequence` takes it as the simulator's next and it follows the last tick this
controller answered, so a forged ``Clock{final: true}`` from another client ends nothing; a clock ahead
of the tick this controller is at is not the simulator's either and is dropped, so that it cannot hide
the real sequence from ClockSequence.

The map comes from the simulator's ``map`` queryable, not from a file, so a controller can run on
another machine with only the config. Malformed messages are counted, logged and dropped.

Before anything else the process compiles its kernels by running real brain steps on a tiny world
(:func:`controller.warmup.warm_up`), and it declares its liveliness token only once that is done and
the map has arrived: the simulator starts tick 0 when every controller's token is up, so tick 0 is
never the tick that compiles.
"""

from __future__ import annotations

import logging
import math
import sys
import time
from collections.abc import Iterable

import numpy as np

from controller import targets_wire as tw
from controller.brain import Brain, Detection, Observation, SensorGeometry, Teammate
from controller.comms import CommsModel, delayed_tick, indices
from controller.localize import Localizer, localized, new_localizer
from controller.params import BrainParams
from controller.warmup import sensor_geometry, warm_up
from fleet import wire
from fleet.bus import AliveEvent, Bus, Inbox, Message, ZenohBus, query_patiently
from fleet.compiling import watch_compiles
from fleet.config import ConfigError, FleetConfig, load_config, view_every_ticks
from fleet.density import DensityGrid, density_grid
from fleet.grid import Grid
from fleet.keys import SIMSERVER, Keys, controller_name
from fleet.maps import free_space, planning_grid
from fleet.presence import ClockSequence, Presence, wait_for_taps_to_leave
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
from fleet.seeds import RngPurpose, rng_for

MAP_TIMEOUT_S = 120.0  # how long to wait for the simulator's token: as long as it waits for the fleet
TAPS_TIMEOUT_S = 15.0  # after the run, how long to wait for the recorder to leave before closing
RESEND_S = 1.0
"""Lockstep catch-up: a wait for a tick's inputs that lasts this long (wall seconds) re-publishes this
controller's kept outputs, and again every RESEND_S; it decides nothing (receivers drop duplicates)."""
KEEP_TICKS = 2  # a teammate one tick behind still needs this controller's share of the tick before last


def _finite(*values: float) -> bool:
    """Every value a real number (no NaN, no infinity)."""
    return all(math.isfinite(v) for v in values)


class ControllerNode:
    def __init__(
        self, cfg: FleetConfig, robot_id: str, keys: Keys, bus: Bus, log: logging.Logger, stop: StopFlag
    ) -> None:
        self.cfg = cfg
        self.robot_id = robot_id
        self.index = cfg.robot_ids.index(robot_id)
        self.keys = keys
        self.bus = bus
        self.log = log
        self.stop = stop
        self.params = BrainParams.from_config(cfg, robot_id)
        self.teammate_ids = [r for r in cfg.robot_ids if r != robot_id] if cfg.comms.mode != "none" else []
        self.priority = {r.id: r.priority for r in cfg.robots}
        self.inbox = Inbox()
        # Presence is for catch-up only (re-send when a process comes back): the wait set is every teammate.
        self.alive = Presence(keys, (controller_name(r) for r in self.teammate_ids))
        self.away: set[str] = set()  # processes whose token went away and has not come back yet
        self.clock = ClockSequence()
        self.tick = 0  # the next tick to step: every tick before it is answered
        self.sent: dict[int, list[tuple[str, bytes]]] = {}  # what each of the last KEEP_TICKS ticks published
        self.drops = DropLog(log)
        self.duplicates = 0  # sense or share frames received again (a sender catching up after a gap)
        self.repeats = 0  # times this controller re-published kept outputs
        self.senses: dict[int, pb.SensorFrame] = {}
        self.shares: dict[tuple[int, str], pb.Share] = {}
        self.malformed = 0
        self.view_every = view_every_ticks(cfg.logging.view_hz, cfg.sim.dt_s)  # cloud points on these ticks
        self.brain: Brain | tw.MultiBrain | None = None
        self.localizer: Localizer | None = None  # controller.localization: mcl (controller.localize)
        self.target_ids = [t.id for t in cfg.target_list] if cfg.multi_target else []
        self.grid: Grid | None = None
        self.density: DensityGrid | None = None  # the view grid every particle is counted on (view ticks)
        self.sight_grid: Grid | None = None  # the simulator's map as it sent it (Brain's sight_grid)
        self.laser = cfg.sensors.laser
        self.fiducial = cfg.sensors.fiducial
        self.step_wall_s = 0.0  # wall time spent in step(): decode, brain, encode, publish
        self.step_cpu_s = 0.0  # the same on this thread's CPU clock (what a step costs on a shared machine)
        self.realtime = cfg.sim.mode == "realtime"
        self.latest_share: dict[str, pb.Share] = {}  # realtime: act on the newest share of each teammate
        self.skipped = 0  # realtime: sense frames superseded before this controller got to them
        f = cfg.faults
        self.comms = CommsModel(
            seed=cfg.sim.seed,
            drop_prob=f.share_drop_prob,
            delay_ticks=f.share_delay_ticks,
            range_m=f.share_range_m,
            relay=f.share_relay,
        )
        self.robot_index = indices(cfg.robot_ids)
        self.continue_on_failure = cfg.sim.on_controller_failure == "continue" and not self.realtime
        self.lost: set[str] = set()  # teammates out of the run (Clock.lost), from this controller's tick
        self.clock_tick = -1  # the newest tick whose clock this controller holds

    def config_sensor_geometry(self) -> SensorGeometry:
        return sensor_geometry(self.cfg)

    def warm_up(self) -> None:
        """Compile (or load) every kernel the brain will call (``controller.warmup``)."""
        t0 = time.perf_counter()
        with watch_compiles(self.log.info):  # a cold cache compiles: say so on the log (fleet.compiling)
            warm_up(self.params, self.config_sensor_geometry(), len(self.teammate_ids))
        self.log.info("kernels ready in %.2f s", time.perf_counter() - t0)

    def declare(self) -> None:
        self.bus.subscribe(self.keys.sense(self.robot_id), self.inbox)
        self.bus.subscribe(self.keys.clock, self.inbox)
        for rid in self.teammate_ids:
            self.bus.subscribe(self.keys.share(rid), self.inbox)
        self.bus.watch_alive(self.keys.alive_all(), self.inbox)

    def fetch_map(self) -> Grid | None:
        """Wait for the simulator's liveliness token, then query its map: the planning grid made from
        it is returned, the map itself kept as ``sight_grid`` (what the sensors see, :class:`Brain`)."""
        deadline = time.monotonic() + MAP_TIMEOUT_S
        while not self.stop and time.monotonic() < deadline:
            if SIMSERVER not in self.alive:
                item = self.inbox.get(0.25)
                if isinstance(item, AliveEvent):
                    self._note_alive(item)
                continue
            give_up_s = self.cfg.sim.stall_abort_s
            payload = query_patiently(
                self.bus,
                self.keys.map,
                give_up_s=give_up_s,
                warn=self.log.warning,
                stopped=lambda: bool(self.stop),
            )
            if payload is None:
                if not self.stop:
                    self.log.error(
                        "the simulator is up but did not answer the map query within %g s (sim.stall_abort_s)",
                        give_up_s,
                    )
                return None
            try:
                self.sight_grid = wire.decode_map(payload)
                return planning_grid(self.sight_grid, self.cfg.map.cell_m, self.cfg.map.min_obstacle_px)
            except wire.WireError as exc:
                self.log.error("the simulator's map does not decode: %s", exc)
                return None
        if not self.stop:
            self.log.error("no simulator within %.0f s", MAP_TIMEOUT_S)
        return None

    def _note_alive(self, ev: AliveEvent) -> None:
        change = self.alive.update(ev)
        if change is None:
            return
        name, joined = change
        if not joined:
            self.away.add(name)
            self.log.warning("%s went away (it stays in the wait set)", name)
        elif name in self.away:
            self.away.discard(name)
            self.log.info("%s is back", name)
            if not self.realtime:
                self.republish()  # it (or this process, if it was this link that dropped) lost them

    def republish(self, tick: int | None = None) -> None:
        """Publish kept outputs again: all of ``tick``'s, or (None) every kept share and the newest tick's
        cloud and cmd. Receivers take what they lack and drop the rest."""
        if not self.sent:
            return
        self.repeats += 1
        if tick is not None:
            for key, payload in self.sent.get(tick, []):
                self.bus.publish(key, payload)
            return
        newest = max(self.sent)
        share_key = self.keys.share(self.robot_id)
        for t in sorted(self.sent):
            for key, payload in self.sent[t]:
                if t == newest or key == share_key:
                    self.bus.publish(key, payload)

    def _publish(self, tick: int, key: str, payload: bytes) -> None:
        self.sent.setdefault(tick, []).append((key, payload))
        self.bus.publish(key, payload)

    def _take(self, msg: Message) -> bool:
        """File one message; True when the run is over."""
        rel = self.keys.relative(msg.key)
        try:
            if rel == "clock":
                clock = wire.decode(pb.Clock, msg.payload)
                tick = int(clock.tick)
                if self.continue_on_failure and not clock.final and tick <= self.tick:
                    self._note_lost(clock.lost, tick)
                if not self.realtime and (tick > self.tick or (clock.final and tick != self.tick)):
                    # the simulator's clock(k) needs this controller's cmd(k-1) and its final clock the
                    # last cmd: any other is not the simulator's (a far-ahead one would hide the real ones)
                    kind = "final clock" if clock.final else "clock"
                    self.drops.dropped(rel, f"{kind} at tick {tick} after tick {self.tick - 1} answered")
                    return False
                if not self.clock.accept(clock):
                    if not clock.final and tick == self.clock.last_seen:
                        self.duplicates += 1  # the simulator's re-send of a tick that waited: not garbage
                    elif not (
                        self.continue_on_failure and clock.lost
                    ):  # a loss in mid-tick repeats its clock
                        self.drops.dropped(rel, f"clock tick {clock.tick} out of sequence")
                    return False
                if not clock.final:
                    self.clock_tick = max(self.clock_tick, tick)
                return self.clock.final
            if rel.endswith("/sense"):
                sense = wire.decode(pb.SensorFrame, msg.payload)
                if len(sense.scan.ranges_m) < 2:
                    raise wire.WireError("scan has fewer than 2 beams")
                if not _finite(sense.odom.x_m, sense.odom.y_m, sense.odom.theta_rad):
                    raise wire.WireError("odometry is not finite")
                tick = int(sense.tick)
                if not self.realtime and tick < self.tick:
                    # answered already: the simulator did not get the answer (a dropped link); say it again
                    self.duplicates += 1
                    self.republish(tick)
                    return False
                self.senses[tick] = sense
            elif rel.endswith("/share"):
                share = wire.decode(pb.Share, msg.payload)
                sender = self.keys.robot_of(msg.key)
                if sender != share.robot_id or sender not in self.teammate_ids:
                    raise wire.WireError(f"share on {rel} claims robot {share.robot_id!r}")
                if len(share.particles_xy_m) % 2:
                    raise wire.WireError("odd particle list")
                if not _finite(share.pose.x_m, share.pose.y_m, share.pose.theta_rad):
                    raise wire.WireError("pose is not finite")  # the brain's grid walks need real numbers
                if share.target_seen and not _finite(share.target_x_m, share.target_y_m):
                    raise wire.WireError("target position is not finite")
                tw.check_share_targets(share, self.target_ids)
                if not self.realtime and int(share.tick) < self.tick - 1:
                    self.duplicates += 1  # needed by a tick already stepped: a teammate catching up
                    return False
                self.shares[(int(share.tick), sender)] = share
                if sender not in self.latest_share or share.tick > self.latest_share[sender].tick:
                    self.latest_share[sender] = share
        except wire.WireError as exc:
            self.malformed += 1
            self.drops.dropped(rel, f"malformed: {exc}")
        return False

    def _note_lost(self, lost: Iterable[str], tick: int) -> None:
        for rid in lost:
            if rid in self.teammate_ids and rid not in self.lost:
                self.lost.add(rid)
                self.log.warning(
                    "teammate %s lost (clock of tick %d); going on without it from tick %d",
                    rid,
                    tick,
                    self.tick,
                )

    @property
    def waited_for(self) -> list[str]:
        """The teammates whose shares this controller waits for and uses: every one not lost."""
        return [r for r in self.teammate_ids if r not in self.lost]

    def ready(self, tick: int) -> bool:
        if tick not in self.senses:
            return False
        if self.continue_on_failure and self.clock_tick < tick:
            return False  # clock(k) says who is lost as of tick k
        if tick == 0:
            return True
        return all((tick - 1, r) in self.shares for r in self.waited_for)

    def missing(self, tick: int) -> list[str]:
        """What tick ``tick`` still waits for, for the log: ``sense(k)``, ``share(k-1) from r2``."""
        out = [] if tick in self.senses else [f"sense({tick})"]
        if self.continue_on_failure and self.clock_tick < tick:
            out.append(f"clock({tick})")
        if tick > 0:
            out += [
                f"share({tick - 1}) from {r}" for r in self.waited_for if (tick - 1, r) not in self.shares
            ]
        return out

    def observation(self, frame: pb.SensorFrame) -> Observation:
        return Observation(
            tick=int(frame.tick),
            dt_s=float(frame.dt_s),
            x_m=frame.odom.x_m,
            y_m=frame.odom.y_m,
            theta_rad=frame.odom.theta_rad,
            scan_ranges_m=np.asarray(frame.scan.ranges_m, dtype=np.float64),
            detections=tuple(
                Detection(
                    target_id=f.fiducial_id,
                    range_m=f.range_m,
                    bearing_rad=f.bearing_rad,
                    heading_rad=f.heading_rad,
                )
                for f in frame.fiducials
            ),
        )

    def sensor_geometry(self, frame: pb.SensorFrame) -> SensorGeometry:
        """The laser's geometry as the simulator reports it (fixed for a run), the fiducial finder's
        from the config."""
        return SensorGeometry(
            scan_angle_min_rad=frame.scan.angle_min_rad,
            scan_angle_increment_rad=frame.scan.angle_increment_rad,
            scan_range_max_m=frame.scan.range_max_m,
            fiducial_fov_rad=math.radians(self.fiducial.fov_deg),
            fiducial_range_m=self.fiducial.range_max_m,
        )

    def teammates(self, tick: int, own_xy: tuple[float, float]) -> list[Teammate]:
        """The teammates' shares this robot uses at ``tick``, after the comms model (faults): in lockstep
        those of tick ``tick - 1 - share_delay_ticks`` that the model delivers."""
        use = delayed_tick(tick, self.comms)
        held: dict[str, pb.Share] = {}
        for rid in self.waited_for:
            sh = self.latest_share.get(rid) if self.realtime else self.shares.get((use, rid))
            if sh is not None:
                held[rid] = sh
        if not self.comms.perfect:
            sent = {self.robot_index[rid]: (sh.pose.x_m, sh.pose.y_m) for rid, sh in held.items()}
            delivered = set(self.comms.deliver(use, self.index, own_xy, sent))
            held = {rid: sh for rid, sh in held.items() if self.robot_index[rid] in delivered}
        out = []
        for rid in self.teammate_ids:
            share = held.get(rid)
            if share is None:
                continue
            particles = (
                wire.unpack_xy(share.particles_xy_m).astype(np.float64) if share.particles_xy_m else None
            )
            out.append(
                Teammate(
                    robot_id=rid,
                    x_m=share.pose.x_m,
                    y_m=share.pose.y_m,
                    theta_rad=share.pose.theta_rad,
                    fov_rad=math.radians(self.fiducial.fov_deg),
                    range_m=self.fiducial.range_max_m,
                    priority=self.priority[rid],
                    target_xy=(share.target_x_m, share.target_y_m) if share.target_seen else None,
                    particles_xy=particles,
                    targets=tw.mate_targets(share, self.target_ids),
                )
            )
        return out

    def step(self, tick: int) -> None:
        frame = self.senses.pop(tick)
        assert self.grid is not None
        if self.brain is None:
            free = free_space(self.grid, np.array([[frame.odom.x_m, frame.odom.y_m]]))
            geometry, sight = self.sensor_geometry(frame), self.sight_grid
            self.brain = tw.make_brain(self.cfg, self.robot_id, self.grid, free, self.params, geometry, sight)
            rng = rng_for(self.cfg.sim.seed, RngPurpose.LOCALIZATION, self.index)  # mcl only: its own stream
            one = self.brain if isinstance(self.brain, Brain) else self.brain.filters[0]
            self.localizer = new_localizer(self.params, one, self.observation(frame), rng)
        obs = self.observation(frame)
        obs = localized(obs, self.localizer) if self.localizer is not None else obs
        result = self.brain.step(obs, self.teammates(tick, (obs.x_m, obs.y_m)))
        for key in [k for k in self.shares if k[0] < delayed_tick(tick, self.comms)]:
            del self.shares[key]
        stamp = int(frame.stamp_ns)
        for old in [t for t in self.sent if t <= tick - KEEP_TICKS]:
            del self.sent[old]
        if self.cfg.comms.mode != "none":
            sh = result.share
            self._publish(
                tick,
                self.keys.share(self.robot_id),
                wire.encode_share(
                    tick=tick,
                    stamp_ns=stamp,
                    robot_id=self.robot_id,
                    pose_xyt=(sh.x_m, sh.y_m, sh.theta_rad),
                    target_xy=sh.target_xy,
                    particles_xy=sh.particles_xy if self.cfg.comms.mode == "particles" else None,
                    targets=tw.share_targets(result),
                ),
            )
        cloud = result.cloud_xy
        everything = cloud.astype(np.float64)
        mean_xy = (
            (float(everything[:, 0].mean()), float(everything[:, 1].mean())) if len(cloud) else (0.0, 0.0)
        )
        view_tick = tick % self.view_every == 0
        density = (self.density, self.density.count(everything)) if view_tick and self.density else None
        cap = self.cfg.controller.cloud_max_points if view_tick else 0
        if len(cloud) > cap:
            cloud = cloud[np.linspace(0, len(cloud) - 1, cap).astype(np.int64)] if cap else cloud[:0]
        m = result.metrics
        self._publish(
            tick,
            self.keys.cloud(self.robot_id),
            wire.encode_cloud(
                tick=tick,
                stamp_ns=stamp,
                robot_id=self.robot_id,
                xy=cloud,
                total_particles=len(result.cloud_xy),
                live_particles=m.live_particles,
                ess=m.ess,
                entropy_nats=m.entropy_nats,
                seen_fraction=m.seen_fraction,
                force_xy=(m.force_x, m.force_y),
                events=result.events,
                linear_mps=result.linear_mps,
                angular_radps=result.angular_radps,
                mean_xy=mean_xy,
                density=density,
                pose_estimate=(obs.x_m, obs.y_m, obs.theta_rad) if self.localizer is not None else None,
                targets=tw.cloud_targets(result, view_tick, self.density, cap),
            ),
        )
        self._publish(
            tick,
            self.keys.cmd(self.robot_id),
            wire.encode_command(
                tick=tick,
                stamp_ns=stamp,
                robot_id=self.robot_id,
                linear_mps=result.linear_mps,
                angular_radps=result.angular_radps,
                map_cleared="map_cleared" in result.events,
            ),
        )

    def run(self) -> int:
        self.warm_up()
        self.declare()
        self.grid = self.fetch_map()
        if self.grid is None:
            return EXIT_FAILED if not self.stop else EXIT_OK
        g = self.grid
        self.density = density_grid(
            g.origin_x_m, g.origin_y_m, g.cols * g.cell_m, g.rows * g.cell_m, g.cell_m,
            self.cfg.controller.cloud_density_cell_m,
        )  # fmt: skip
        self.bus.declare_alive(self.keys.alive("controller", self.robot_id))
        self.log.info("up: planning grid %dx%d at %.2f m", self.grid.cols, self.grid.rows, self.grid.cell_m)
        steps = 0
        waiting_since = time.monotonic()  # when the current tick started to wait for its inputs
        next_resend = waiting_since + RESEND_S
        next_report = waiting_since + self.cfg.sim.cmd_timeout_s
        while not self.stop:
            item = self.inbox.get(0.25)
            # lockstep takes messages one at a time; realtime takes all that queued up and acts on the newest
            items = [] if item is None else [item, *self.inbox.drain()] if self.realtime else [item]
            for it in items:
                if isinstance(it, AliveEvent):
                    self._note_alive(it)
                elif self._take(it):
                    self.bus.publish(
                        self.keys.stats(controller_name(self.robot_id)),
                        self.drops.stats(self.malformed),
                    )
                    self.log.info(
                        "run over at tick %d; malformed messages dropped: %d; %.2f ms a step (%.2f ms of CPU); "
                        "%d frames skipped; "
                        "%d duplicates received; re-published %d times",
                        self.tick,
                        self.malformed,
                        1e3 * self.step_wall_s / max(1, steps),
                        1e3 * self.step_cpu_s / max(1, steps),
                        self.skipped,
                        self.duplicates,
                        self.repeats,
                    )
                    if not wait_for_taps_to_leave(self.alive, self.inbox, TAPS_TIMEOUT_S):
                        self.log.warning("the recorder was still up %.0f s after the run", TAPS_TIMEOUT_S)
                    return EXIT_OK
            if self.realtime and self.senses:
                newest = max(self.senses)
                self.skipped += len(self.senses) - 1
                self.senses = {newest: self.senses[newest]}
                self.tick = newest
            stepped = False
            while self.ready(self.tick) or (self.realtime and self.tick in self.senses):
                t0, c0 = time.perf_counter(), time.thread_time()
                self.step(self.tick)
                self.step_wall_s += time.perf_counter() - t0
                self.step_cpu_s += time.thread_time() - c0
                steps += 1
                self.tick += 1
                stepped = True
            now = time.monotonic()
            if stepped:
                waiting_since, next_resend = now, now + RESEND_S
                next_report = now + self.cfg.sim.cmd_timeout_s
            elif not self.realtime:
                if now >= next_resend:
                    next_resend = now + RESEND_S
                    self.republish()  # whoever waits on this controller may have lost its outputs
                if now >= next_report:
                    next_report = now + self.cfg.sim.cmd_timeout_s
                    self.log.warning(
                        "tick %d has waited %.0f s for %s",
                        self.tick,
                        now - waiting_since,
                        ", ".join(self.missing(self.tick)),
                    )
        self.log.info("stopped at tick %d: %s", self.tick, self.stop.reason)
        return EXIT_OK


def run_one(
    config: str, robot_id: str, run_id: str, connect: str, log: logging.Logger, stop: StopFlag
) -> int:
    """One run of this robot's controller: its config, a fresh brain and zenoh session, to the end."""
    try:
        cfg = load_config(config, check_map=False)
    except ConfigError as exc:
        print(exc, file=sys.stderr, flush=True)
        return EXIT_CONFIG
    if robot_id not in cfg.robot_ids:
        print(
            f"{config}: robots: no robot {robot_id!r}; use one of {', '.join(cfg.robot_ids)}",
            file=sys.stderr,
        )
        return EXIT_CONFIG
    with ZenohBus(connect) as bus:
        return ControllerNode(cfg, robot_id, Keys(run_id), bus, log, stop).run()


def main() -> int:
    parser = base_parser("controller", "Searchfleet searcher: one robot's particle filter, field and planner")
    parser.add_argument("--robot", required=True, help="robot id from the config")
    args = parser.parse_args()
    log = setup_logging(f"controller[{args.robot}]", args.log_level)
    stop = StopFlag().install()
    if args.pool:
        return serve_trials(
            lambda req: run_one(req.config, args.robot, req.run_id, req.connect, log, stop), stop, log
        )
    return run_one(args.config, args.robot, args.run_id, args.connect, log, stop)


if __name__ == "__main__":
    run_main(main)
