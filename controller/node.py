"""One searcher's process: decode, call the brain, encode.

The loop of DESIGN's lockstep: on ``sense(k)`` the controller also waits for ``share(k-1)`` from each
live teammate (none in comms mode ``none``: a robot then knows no teammate), runs one
:meth:`controller.brain.Brain.step`, and publishes ``share(k)``, ``cloud(k)`` and ``cmd(k)``, in that
order. Its inputs at tick k are exactly ``sense(k)`` and the teammates' ``share(k-1)`` whatever the
timing, which is what makes a lockstep run deterministic. A final ``clock`` ends the process.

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

import numpy as np

from controller.brain import Brain, Detection, Observation, SensorGeometry, Teammate
from controller.params import BrainParams
from controller.warmup import warm_up
from fleet import wire
from fleet.bus import AliveEvent, Bus, Inbox, Message, ZenohBus
from fleet.config import ConfigError, FleetConfig, load_config
from fleet.grid import Grid
from fleet.keys import SIMSERVER, Keys, controller_name
from fleet.maps import downsample, free_space
from fleet.presence import Presence, wait_for_taps_to_leave
from fleet.proc import EXIT_CONFIG, EXIT_FAILED, EXIT_OK, StopFlag, base_parser, run_main, setup_logging
from fleet.proto import fleet_pb2 as pb
from fleet.seeds import Stream, rng_for

MAP_TIMEOUT_S = 60.0
TAPS_TIMEOUT_S = 15.0  # after the run, how long to wait for the recorder to leave before closing


def brain_params(cfg: FleetConfig, robot_id: str) -> BrainParams:
    """The brain's parameters from the fleet config (the one place the two schemas meet)."""
    c = cfg.controller
    robot = next(r for r in cfg.robots if r.id == robot_id)
    return BrainParams(
        particles=c.particles,
        force_subset=c.force_subset,
        sigma_m=c.sigma_m,
        lookahead_m=c.lookahead_m,
        prior_speed_mps=c.prior_speed_mps,
        sigma1_ratio=c.sigma1_ratio,
        sigma2_ratio=c.sigma2_ratio,
        heading_noise_rad=math.radians(c.heading_noise_deg),
        obs_noise_m=c.obs_noise_m,
        inertia_weight=c.inertia_weight,
        priority=robot.priority,
        comm_mode=cfg.comms.mode,
        max_speed_mps=c.max_speed_mps,
        robot_radius_m=c.robot_radius_m,
    )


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
        self.params = brain_params(cfg, robot_id)
        self.teammate_ids = [r for r in cfg.robot_ids if r != robot_id] if cfg.comms.mode != "none" else []
        self.priority = {r.id: r.priority for r in cfg.robots}
        self.inbox = Inbox()
        # Teammates count as live from the start (the simulator starts tick 0 only once every controller is
        # up); one leaves the wait set only when its liveliness token is seen to go away.
        self.alive = Presence(keys, (controller_name(r) for r in self.teammate_ids))
        self.senses: dict[int, pb.SensorFrame] = {}
        self.shares: dict[tuple[int, str], pb.Share] = {}
        self.malformed = 0
        self.brain: Brain | None = None
        self.grid: Grid | None = None
        self.laser = cfg.sensors.laser
        self.fid = cfg.sensors.fiducial
        self.step_wall_s = 0.0  # wall time spent in step(): decode, brain, encode, publish
        self.realtime = cfg.sim.mode == "realtime"
        self.latest_share: dict[str, pb.Share] = {}  # realtime: act on the newest share of each teammate
        self.skipped = 0  # realtime: sense frames superseded before this controller got to them

    def config_sensor_geometry(self) -> SensorGeometry:
        """The sensors as the config gives them (the simulator's laser: beam 0 at -fov/2)."""
        fov = math.radians(self.laser.fov_deg)
        return SensorGeometry(
            scan_angle_min_rad=-0.5 * fov,
            scan_angle_increment_rad=fov / (self.laser.samples - 1),
            scan_range_max_m=self.laser.range_max_m,
            fiducial_fov_rad=math.radians(self.fid.fov_deg),
            fiducial_range_m=self.fid.range_max_m,
        )

    def warm_up(self) -> None:
        """Compile (or load) every kernel the brain will call (``controller.warmup``)."""
        t0 = time.perf_counter()
        warm_up(self.params, self.config_sensor_geometry(), len(self.teammate_ids))
        self.log.info("kernels ready in %.2f s", time.perf_counter() - t0)

    def declare(self) -> None:
        self.bus.subscribe(self.keys.sense(self.robot_id), self.inbox)
        self.bus.subscribe(self.keys.clock, self.inbox)
        for rid in self.teammate_ids:
            self.bus.subscribe(self.keys.share(rid), self.inbox)
        self.bus.watch_alive(self.keys.alive_all(), self.inbox)

    def fetch_map(self) -> Grid | None:
        """Wait for the simulator's liveliness token, then query its map."""
        deadline = time.monotonic() + MAP_TIMEOUT_S
        while not self.stop and time.monotonic() < deadline:
            if SIMSERVER not in self.alive:
                item = self.inbox.get(0.25)
                if isinstance(item, AliveEvent):
                    self._note_alive(item)
                continue
            payload = self.bus.query(self.keys.map, timeout_s=5.0)
            if payload is None:
                self.log.error("the simulator is up but did not answer the map query")
                return None
            try:
                return downsample(wire.decode_map(payload), self.cfg.map.cell_m)
            except wire.WireError as exc:
                self.log.error("the simulator's map does not decode: %s", exc)
                return None
        if not self.stop:
            self.log.error("no simulator within %.0f s", MAP_TIMEOUT_S)
        return None

    def _note_alive(self, ev: AliveEvent) -> None:
        change = self.alive.update(ev)
        if change is not None and not change[1]:
            self.log.warning("%s went away", change[0])

    def _take(self, msg: Message) -> bool:
        """File one message; True when the run is over."""
        rel = self.keys.relative(msg.key)
        try:
            if rel == "clock":
                clock = wire.decode(pb.Clock, msg.payload)
                return bool(clock.final)
            if rel.endswith("/sense"):
                sense = wire.decode(pb.SensorFrame, msg.payload)
                if len(sense.scan.ranges_m) < 2:
                    raise wire.WireError("scan has fewer than 2 beams")
                self.senses[int(sense.tick)] = sense
            elif rel.endswith("/share"):
                share = wire.decode(pb.Share, msg.payload)
                sender = self.keys.robot_of(msg.key)
                if sender != share.robot_id or sender not in self.teammate_ids:
                    raise wire.WireError(f"share on {rel} claims robot {share.robot_id!r}")
                if len(share.particles_xy_m) % 2:
                    raise wire.WireError("odd particle list")
                self.shares[(int(share.tick), sender)] = share
                if sender not in self.latest_share or share.tick > self.latest_share[sender].tick:
                    self.latest_share[sender] = share
        except wire.WireError as exc:
            self.malformed += 1
            self.log.warning("dropped malformed message on %s: %s", rel, exc)
        return False

    def ready(self, tick: int) -> bool:
        if tick not in self.senses:
            return False
        if tick == 0:
            return True
        live = [r for r in self.teammate_ids if controller_name(r) in self.alive]
        return all((tick - 1, r) in self.shares for r in live)

    def observation(self, s: pb.SensorFrame) -> Observation:
        return Observation(
            tick=int(s.tick),
            dt_s=float(s.dt_s),
            x_m=s.odom.x_m,
            y_m=s.odom.y_m,
            theta_rad=s.odom.theta_rad,
            scan_ranges_m=np.asarray(s.scan.ranges_m, dtype=np.float64),
            detections=tuple(
                Detection(
                    target_id=f.fiducial_id,
                    range_m=f.range_m,
                    bearing_rad=f.bearing_rad,
                    heading_rad=f.heading_rad,
                )
                for f in s.fiducials
            ),
        )

    def sensor_geometry(self, s: pb.SensorFrame) -> SensorGeometry:
        """The laser's geometry as the simulator reports it (fixed for a run), the fiducial finder's
        from the config."""
        return SensorGeometry(
            scan_angle_min_rad=s.scan.angle_min_rad,
            scan_angle_increment_rad=s.scan.angle_increment_rad,
            scan_range_max_m=s.scan.range_max_m,
            fiducial_fov_rad=math.radians(self.fid.fov_deg),
            fiducial_range_m=self.fid.range_max_m,
        )

    def teammates(self, tick: int) -> list[Teammate]:
        out = []
        for rid in self.teammate_ids:
            share = self.latest_share.get(rid) if self.realtime else self.shares.get((tick - 1, rid))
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
                    fov_rad=math.radians(self.fid.fov_deg),
                    range_m=self.fid.range_max_m,
                    priority=self.priority[rid],
                    target_xy=(share.target_x_m, share.target_y_m) if share.target_seen else None,
                    particles_xy=particles,
                )
            )
        return out

    def step(self, tick: int) -> None:
        s = self.senses.pop(tick)
        assert self.grid is not None
        if self.brain is None:
            free = free_space(self.grid, np.array([[s.odom.x_m, s.odom.y_m]]))
            self.brain = Brain(
                self.grid,
                free,
                self.params,
                self.sensor_geometry(s),
                rng_for(self.cfg.sim.seed, Stream.CONTROLLER, self.index),
            )
        result = self.brain.step(self.observation(s), self.teammates(tick))
        for key in [k for k in self.shares if k[0] < tick - 1]:
            del self.shares[key]
        stamp = int(s.stamp_ns)
        if self.cfg.comms.mode != "none":
            sh = result.share
            self.bus.publish(
                self.keys.share(self.robot_id),
                wire.encode_share(
                    tick=tick,
                    stamp_ns=stamp,
                    robot_id=self.robot_id,
                    pose_xyt=(sh.x_m, sh.y_m, sh.theta_rad),
                    target_xy=sh.target_xy,
                    particles_xy=sh.particles_xy if self.cfg.comms.mode == "particles" else None,
                ),
            )
        cloud = result.cloud_xy
        cap = self.cfg.controller.cloud_max_points
        if len(cloud) > cap:
            cloud = cloud[np.linspace(0, len(cloud) - 1, cap).astype(np.int64)] if cap else cloud[:0]
        m = result.metrics
        self.bus.publish(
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
            ),
        )
        self.bus.publish(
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
        self.bus.declare_alive(self.keys.alive("controller", self.robot_id))
        self.log.info("up: planning grid %dx%d at %.2f m", self.grid.cols, self.grid.rows, self.grid.cell_m)
        tick = 0
        steps = 0
        while not self.stop:
            item = self.inbox.get(0.25)
            if item is None:
                continue
            # lockstep takes messages one at a time; realtime takes all that queued up and acts on the newest
            for it in [item, *self.inbox.drain()] if self.realtime else [item]:
                if isinstance(it, AliveEvent):
                    self._note_alive(it)
                elif self._take(it):
                    self.log.info(
                        "run over at tick %d; malformed messages dropped: %d; %.2f ms a step; %d frames skipped",
                        tick,
                        self.malformed,
                        1e3 * self.step_wall_s / max(1, steps),
                        self.skipped,
                    )
                    if not wait_for_taps_to_leave(self.alive, self.inbox, TAPS_TIMEOUT_S):
                        self.log.warning("the recorder was still up %.0f s after the run", TAPS_TIMEOUT_S)
                    return EXIT_OK
            if self.realtime and self.senses:
                newest = max(self.senses)
                self.skipped += len(self.senses) - 1
                self.senses = {newest: self.senses[newest]}
                tick = newest
            while self.ready(tick) or (self.realtime and tick in self.senses):
                t0 = time.perf_counter()
                self.step(tick)
                self.step_wall_s += time.perf_counter() - t0
                steps += 1
                tick += 1
        self.log.info("stopped at tick %d: %s", tick, self.stop.reason)
        return EXIT_OK


def main() -> int:
    parser = base_parser("controller", "Searchfleet searcher: one robot's particle filter, field and planner")
    parser.add_argument("--robot", required=True, help="robot id from the config")
    args = parser.parse_args()
    log = setup_logging(f"controller[{args.robot}]", args.log_level)
    try:
        cfg = load_config(args.config, check_map=False)
    except ConfigError as exc:
        print(exc, file=sys.stderr, flush=True)
        return EXIT_CONFIG
    if args.robot not in cfg.robot_ids:
        print(
            f"{args.config}: robots: no robot {args.robot!r}; use one of {', '.join(cfg.robot_ids)}",
            file=sys.stderr,
        )
        return EXIT_CONFIG
    stop = StopFlag().install()
    with ZenohBus(args.connect) as bus:
        return ControllerNode(cfg, args.robot, Keys(args.run_id), bus, log, stop).run()


if __name__ == "__main__":
    run_main(main)
