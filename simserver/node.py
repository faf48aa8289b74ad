"""The simulator process: the world's clock and every robot's sensors, on the bus.

A thin loop around :class:`simserver.world.World` (DESIGN, "Time: lockstep and real time"):

lockstep (default)
    wait until every controller and the recorder have declared their liveliness tokens and every
    ``sense`` publisher has a matching subscriber; then for tick k = 0, 1, ...: publish ``truth(k)``,
    ``sense(k)`` to each robot and ``clock(k)``; wait for ``cmd(k)`` from every live controller (a
    generous timeout, counted and logged as a miss: the robot then holds still); integrate one ``dt``.
    Nothing waits on the wall clock, so the run is deterministic.
realtime
    the same messages on a wall-clock timer (``sim.realtime_factor`` sim seconds per wall second);
    each robot drives with the latest command that arrived, and a controller that has not answered the
    previous tick is counted as behind, never waited for.

After the last tick a final ``clock`` tells everyone the run is over. The ``map`` queryable serves the
native occupancy grid as a foxglove.Grid so a remote controller needs no copy of the map file.

Before it declares anything on the bus (its liveliness token, the map queryable) the node compiles its
kernels by stepping a copy of its world (:func:`simserver.world.warm_up`): a controller waits for that
token before it asks for the map, so nothing of the run waits on a compile.
"""

from __future__ import annotations

import logging
import math
import sys
import time

import numpy as np

from fleet import wire
from fleet.bus import AliveEvent, Bus, Inbox, Message, ZenohBus
from fleet.config import ConfigError, FleetConfig, PoseConfig, load_config
from fleet.grid import Grid
from fleet.keys import RECORDER, SIMSERVER, Keys, controller_name
from fleet.maps import load_map
from fleet.presence import Presence, wait_for_taps_to_leave
from fleet.proc import EXIT_CONFIG, EXIT_FAILED, EXIT_OK, StopFlag, base_parser, run_main, setup_logging
from fleet.proto import fleet_pb2 as pb
from fleet.seeds import Stream, rng_for
from simserver.params import BodyParams, FiducialParams, LaserParams, TargetParams
from simserver.starts import fair_target_start
from simserver.world import Pose, World, random_poses, warm_up

STARTUP_TIMEOUT_S = 120.0
TAPS_TIMEOUT_S = 15.0  # after the run, how long to wait for the recorder to leave before closing


def _pose(p: PoseConfig) -> Pose:
    return Pose(p.x_m, p.y_m, p.theta_rad)


def build_world(
    cfg: FleetConfig,
    grid: Grid,
    rng_world: np.random.Generator,
    rng_starts: np.random.Generator,
    rng_target_start: np.random.Generator | None = None,
) -> World:
    """The simulated world of a config (the one place the config meets the simulator's parameters).

    Robots and a target without a configured start get random poses in reachable free space, never
    overlapping each other (``sim.start_clearance_m`` from walls), drawn from their own seed stream
    (``rng_starts``). Every robot of ``cfg.roster`` draws its start; ``sim.team_size`` then keeps the
    first k (so a robot starts in the same place in every team size).

    The target's random start: with ``target.min_start_distance_m`` > 0 a fair start
    (:mod:`simserver.starts`: out of every roster robot's view and at least that far by map distance,
    the paper's sections 5.3 and 5.4) from a stream of its own (``rng_target_start``, default the seed's
    ``Stream.SIM_TARGET_START``), so it depends on the seed and the roster's starts only; otherwise, as
    before, the next draw of ``rng_starts`` after the robots'. The target's wander goals come from a
    child of ``rng_world`` (:class:`simserver.world.World`), independent of the number of robots.
    """
    b, las, fid, tgt = cfg.sim.body, cfg.sensors.laser, cfg.sensors.fiducial, cfg.target
    body = BodyParams(
        length_m=b.length_m,
        width_m=b.width_m,
        v_max_mps=b.v_max_mps,
        w_max_radps=math.radians(b.w_max_dps),
        accel_mps2=b.accel_mps2,
        alpha_radps2=math.radians(b.alpha_dps2),
        odom=b.odom,
        odom_error=b.odom_error,
    )
    laser = LaserParams(
        range_max_m=las.range_max_m,
        fov_rad=math.radians(las.fov_deg),
        samples=las.samples,
        noise_std_m=las.noise_std_m,
        noise_prop=las.noise_prop,
        noise_angle=math.radians(las.noise_angle_deg),
    )
    fiducial = FiducialParams(
        range_max_m=fid.range_max_m,
        range_max_id_m=fid.range_max_id_m,
        fov_rad=math.radians(fid.fov_deg),
        noise_range_m=fid.noise_range_m,
        noise_bearing_rad=math.radians(fid.noise_bearing_deg),
        noise_heading_rad=math.radians(fid.noise_heading_deg),
    )
    target = TargetParams(
        behaviour=tgt.behaviour,
        speed_mps=tgt.speed_mps,
        goal_interval_s=tgt.goal_interval_s,
        radius_m=tgt.radius_m,
        fiducial_id=tgt.fiducial_id,
        waypoints=tgt.waypoints,
        sight_range_m=tgt.sight_range_m,
        evade_horizon_m=tgt.evade_horizon_m,
    )
    clearance = max(cfg.sim.start_clearance_m, body.radius_m)
    # every robot listed draws its start, also those sim.team_size leaves out: robot i starts in the same
    # place in every team size, and the target's start is judged against all of them (paper 5.4)
    roster = cfg.roster or cfg.robots
    fixed = [_pose(r.start) for r in roster if r.start is not None]
    missing = [r.id for r in roster if r.start is None]
    drawn = (
        iter(random_poses(grid, None, len(missing), clearance, rng_starts, avoid=fixed))
        if missing
        else iter(())
    )
    starts = [(r.id, _pose(r.start) if r.start is not None else next(drawn)) for r in roster]
    robots = starts[: len(cfg.robots)]
    target_start: Pose | None = None
    if tgt.behaviour != "none":
        if tgt.start is not None:
            target_start = _pose(tgt.start)
        elif tgt.min_start_distance_m > 0:
            if rng_target_start is None:
                rng_target_start = rng_for(cfg.sim.seed, Stream.SIM_TARGET_START)
            target_start = Pose(
                *fair_target_start(
                    grid,
                    [(p.x_m, p.y_m, p.theta_rad) for _, p in starts],
                    clearance,
                    tgt.min_start_distance_m,
                    body,
                    target.radius_m,
                    fiducial,
                    rng_target_start,
                )
            )
        else:
            target_start = random_poses(grid, None, 1, clearance, rng_starts, avoid=[p for _, p in starts])[0]
    return World(grid, robots, target_start, body, laser, fiducial, target, cfg.sim.dt_s, rng_world)


class SimNode:
    def __init__(self, cfg: FleetConfig, keys: Keys, bus: Bus, log: logging.Logger, stop: StopFlag) -> None:
        self.cfg = cfg
        self.keys = keys
        self.bus = bus
        self.log = log
        self.stop = stop
        info = load_map(cfg.map_path)
        self.map_payload = wire.encode_map(info.grid)
        self.world = build_world(
            cfg, info.grid, rng_for(cfg.sim.seed, Stream.SIM_WORLD), rng_for(cfg.sim.seed, Stream.SIM_STARTS)
        )
        self.robot_ids = cfg.robot_ids
        self.inbox = Inbox()
        self.alive = Presence(keys)
        self.missed = dict.fromkeys(self.robot_ids, 0)
        self.malformed = 0
        self.pending_events: list[str] = []
        self.last_tick = cfg.ticks - 1
        self.latest_cmd: dict[str, tuple[float, float]] = {}
        self.latest_cmd_tick: dict[str, int] = {}
        self.wall_s = {"publish": 0.0, "wait": 0.0, "step": 0.0}  # where the wall time of ticks goes
        self.detected_by: list[str] = []  # robots whose frame of the tick just published has a detection
        self.cleared: dict[str, int] = {}  # robot -> first tick its brain reported "map cleared"

    # -- bus ----------------------------------------------------------------------------------------------
    def declare(self) -> None:
        for rid in self.robot_ids:
            self.bus.subscribe(self.keys.cmd(rid), self.inbox)
        self.bus.watch_alive(self.keys.alive_all(), self.inbox)
        self.bus.serve(self.keys.map, lambda: self.map_payload)
        self.bus.declare_alive(self.keys.alive_of(SIMSERVER))

    def _note_alive(self, ev: AliveEvent) -> None:
        change = self.alive.update(ev)
        if change is not None and not change[1]:
            self.log.warning("%s went away", change[0])

    def live_controllers(self) -> list[str]:
        return [rid for rid in self.robot_ids if controller_name(rid) in self.alive]

    def wait_for_fleet(self) -> bool:
        """Block until every controller and the recorder are up and subscribed."""
        needed = {controller_name(rid) for rid in self.robot_ids} | {RECORDER}
        deadline = time.monotonic() + STARTUP_TIMEOUT_S
        while not self.stop:
            subscribed = all(self.bus.matched(self.keys.sense(r)) for r in self.robot_ids)
            if needed <= self.alive.names and subscribed and self.bus.matched(self.keys.clock):
                self.log.info("fleet up: %s", ", ".join(sorted(self.alive.names)))
                return True
            if time.monotonic() > deadline:
                self.log.error("timed out waiting for %s", ", ".join(sorted(needed - self.alive.names)))
                return False
            item = self.inbox.get(0.05)
            if isinstance(item, AliveEvent):
                self._note_alive(item)
            elif isinstance(item, Message):
                self._take_cmd(item, -1)
        return False

    def _take_cmd(self, msg: Message, tick: int) -> str | None:
        """Decode a command; returns its robot id if it is the one for ``tick``."""
        try:
            cmd = wire.decode(pb.Command, msg.payload)
        except wire.WireError as exc:
            self.malformed += 1
            self.log.warning("dropped malformed command on %s: %s", msg.key, exc)
            return None
        rid = self.keys.robot_of(msg.key)
        if rid not in self.missed or cmd.robot_id != rid:
            self.malformed += 1
            self.log.warning("dropped command with robot id %r on %s", cmd.robot_id, msg.key)
            return None
        if cmd.map_cleared:
            self.cleared.setdefault(rid, int(cmd.tick))
        if self.cfg.sim.mode == "realtime":
            if cmd.tick >= self.latest_cmd_tick.get(rid, -1):
                self.latest_cmd[rid] = (cmd.linear_mps, cmd.angular_radps)
                self.latest_cmd_tick[rid] = int(cmd.tick)
            return rid if cmd.tick == tick else None
        if cmd.tick != tick:
            self.log.warning("dropped command for tick %d from %s during tick %d", cmd.tick, rid, tick)
            return None
        self.latest_cmd[rid] = (cmd.linear_mps, cmd.angular_radps)
        return rid

    # -- ticks --------------------------------------------------------------------------------------------
    def publish_tick(self) -> None:
        w = self.world
        tick, stamp = w.tick, w.time_ns
        robots, target = w.truth()
        senses = w.sense()
        self.detected_by = [s.robot_id for s in senses if s.fiducials]
        stalled = {s.robot_id: s.stalled for s in senses}
        self.bus.publish(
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
            ),
        )
        self.pending_events = []
        for s in senses:
            self.bus.publish(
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
        self.bus.publish(
            self.keys.clock, wire.encode_clock(tick=tick, stamp_ns=stamp, last_tick=self.last_tick)
        )

    def collect_lockstep(self, tick: int) -> dict[str, tuple[float, float]]:
        waiting = set(self.live_controllers())
        got: dict[str, tuple[float, float]] = {}
        deadline = time.monotonic() + self.cfg.sim.cmd_timeout_s
        while waiting and not self.stop:
            left = deadline - time.monotonic()
            if left <= 0:
                break
            item = self.inbox.get(min(left, 0.25))
            if isinstance(item, AliveEvent):
                self._note_alive(item)
                waiting &= set(self.live_controllers())
            elif isinstance(item, Message):
                rid = self._take_cmd(item, tick)
                if rid is not None and rid in waiting:
                    waiting.discard(rid)
                    got[rid] = self.latest_cmd[rid]
        for rid in self.robot_ids:
            if rid not in got:
                self.missed[rid] += 1
                line = f"missed command: {rid} sent no cmd for tick {tick}; it holds still"
                self.pending_events.append(line)
                self.log.warning(line)
        return got

    def collect_realtime(self, tick: int, until: float) -> dict[str, tuple[float, float]]:
        while not self.stop:
            left = until - time.monotonic()
            if left <= 0:
                break
            item = self.inbox.get(left)
            if isinstance(item, AliveEvent):
                self._note_alive(item)
            elif isinstance(item, Message):
                self._take_cmd(item, tick)
        for rid in self.robot_ids:
            if self.latest_cmd_tick.get(rid, -1) < tick - 1:
                self.missed[rid] += 1
        return dict(self.latest_cmd)

    def stop_rule_met(self, tick: int) -> str:
        """Why the run ends after ``tick`` by ``sim.stop_when`` ('' to go on; ``duration``: never early).

        ``first_observation`` (paper 5.4, the time to locate the target): a searcher's sensor frame of
        ``tick`` has a fiducial detection (the target is the only fiducial). ``map_cleared`` (paper 5.2,
        A2): a searcher's brain reported every particle eliminated in its command for ``tick`` or
        earlier. The run then ends as at its time limit: the final clock follows the last tick.
        """
        rule = self.cfg.sim.stop_when
        if rule == "first_observation" and self.detected_by:
            return f"{', '.join(self.detected_by)} saw the target"
        if rule == "map_cleared":
            done = sorted(rid for rid, k in self.cleared.items() if k <= tick)
            if done:
                return f"{', '.join(done)} cleared the map"
        return ""

    def warm_up(self) -> None:
        """Compile (or load) the kernels by stepping a copy of the world (``simserver.world.warm_up``)."""
        t0 = time.perf_counter()
        warm_up(self.world)
        self.log.info("kernels ready in %.2f s", time.perf_counter() - t0)

    def run(self) -> int:
        self.warm_up()  # before the liveliness token: tick 0 must not be the tick that compiles
        self.declare()
        if not self.wait_for_fleet():
            return EXIT_FAILED if not self.stop else EXIT_OK
        period_s = self.cfg.sim.dt_s / self.cfg.sim.realtime_factor
        next_tick = started = time.monotonic()
        for tick in range(self.cfg.ticks):
            if self.stop:
                self.log.info("stopping at tick %d: %s", tick, self.stop.reason)
                return EXIT_OK
            t0 = time.perf_counter()
            self.publish_tick()
            t1 = time.perf_counter()
            if self.cfg.sim.mode == "lockstep":
                cmds = self.collect_lockstep(tick)
            else:
                next_tick += period_s
                cmds = self.collect_realtime(tick, next_tick)
            t2 = time.perf_counter()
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
        self.bus.publish(
            self.keys.clock,
            wire.encode_clock(tick=w.tick, stamp_ns=w.time_ns, last_tick=self.last_tick, final=True),
        )
        self.log.info(
            "run over after %d ticks; missed commands %s; malformed %d", w.tick, self.missed, self.malformed
        )
        if self.cfg.sim.mode == "realtime":
            wall = time.monotonic() - started
            self.log.info(
                "realtime: %d ticks in %.2f s wall: %.3f Hz against %.3f Hz asked; commands late %s",
                w.tick,
                wall,
                w.tick / wall,
                1.0 / period_s,
                self.missed,
            )
        per_tick = {k: f"{1e3 * v / max(1, w.tick):.2f} ms" for k, v in self.wall_s.items()}
        self.log.info(
            "wall time per tick: sense+publish %(publish)s, waiting for commands %(wait)s, step %(step)s",
            per_tick,
        )
        if not wait_for_taps_to_leave(self.alive, self.inbox, TAPS_TIMEOUT_S):
            self.log.warning("the recorder was still up %.0f s after the run", TAPS_TIMEOUT_S)
        return EXIT_OK


def main() -> int:
    args = base_parser("simserver", "Searchfleet simulator server").parse_args()
    log = setup_logging("simserver", args.log_level)
    try:
        cfg = load_config(args.config)
    except ConfigError as exc:
        print(exc, flush=True, file=sys.stderr)
        return EXIT_CONFIG
    stop = StopFlag().install()
    with ZenohBus(args.connect) as bus:
        try:
            node = SimNode(cfg, Keys(args.run_id), bus, log, stop)
        except ValueError as exc:  # no room for the random starts, no fair target start: one line
            print(f"{args.config}: {exc}", flush=True, file=sys.stderr)
            return EXIT_CONFIG
        return node.run()


if __name__ == "__main__":
    run_main(main)
