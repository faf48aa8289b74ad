"""The ROS 2 gateway: with ``sim.world: ros`` it takes the simulator's place on the bus.

    python -m fleet.tools.ros.gateway --config C --run-id ID --connect EP

``fleet run`` starts it instead of ``python -m simserver``, under the simulator's name and identity
(``simserver/sim``: the same keys, the same access control), so the controllers, the recorder and the
launcher do not change. The world is whatever serves the robots' topics over ROS 2: ``fleet ros-sim``
(:mod:`fleet.tools.ros.sim`), a Stage or Gazebo bridge, or real robots (docs/ros2.md). It ticks on the
wall clock (``sim.mode: realtime``, ``sim.realtime_factor``):

1. Before anything else it waits up to ``ros.wait_s`` for every robot's odometry and scan
   (``ros.odom_topic``, ``ros.scan_topic``): a topic advertised with another message type, or a robot
   whose topics never came, is one line naming them and exit 2 (the launcher passes the line and the
   code on) before its liveliness token, so no controller sees tick 0.
2. It then serves the config's map on ``map`` (the world's map must be the config's: docs/ros2.md),
   declares its token and waits for the controllers and the recorder, as the simulator does.
3. Each tick k: the newest odometry, scan and any detections of each robot become its
   ``SensorFrame(k)``, published after ``truth(k)`` (the robots' odometry poses and the target's
   ``ros.target_topic`` pose where the world publishes one) and before ``clock(k)``; then, until the
   next tick, the controllers' commands are taken, and each robot's newest command goes out on its
   ``ros.cmd_vel_topic`` (geometry_msgs/Twist). A robot whose inputs are late
   (:mod:`fleet.tools.ros.inputs`) gets no frame, is counted, said on its log and in the truth's
   events, and is driven with zero velocity until its topics are back; so is a robot whose newest
   command is older than ``sim.realtime_hold_s`` (a base's command watchdog).
4. After the last tick (or ``sim.stop_when``) every robot is sent zero velocity, the run's lateness is
   said (in the process's ``stats``, one count a late topic, and on its log) and the final clock goes out.

A ROS 2 message that does not fit a frame (a non-finite pose, a scan without beams) is counted and
dropped; so is a wire command that is malformed or names another robot.
"""

from __future__ import annotations

import logging
import math
import sys
import time
from typing import Any

from fleet import wire
from fleet.bus import AliveEvent, Bus, Inbox, Message, ZenohBus
from fleet.config import ConfigError, FleetConfig, load_config
from fleet.keys import SIMSERVER, Keys
from fleet.maps import load_map, resolve
from fleet.presence import Presence, wait_for_fleet, wait_for_taps_to_leave
from fleet.proc import (
    EXIT_CONFIG,
    EXIT_FAILED,
    EXIT_OK,
    DropLog,
    StopFlag,
    base_parser,
    run_main,
    setup_logging,
)
from fleet.proto import fleet_pb2 as pb
from fleet.tools.ros import messages as rm
from fleet.tools.ros.dds import RosMissingError, RosNode
from fleet.tools.ros.inputs import RobotInputs

TAPS_TIMEOUT_S = 15.0
TYPES = {"odom": "nav_msgs/msg/Odometry", "scan": "sensor_msgs/msg/LaserScan", "fiducials": rm.FIDUCIALS_TYPE}
TARGET_TYPE = "geometry_msgs/msg/PoseStamped"


class TopicsError(Exception):
    """The world's topics cannot serve this run (a wrong type, a robot whose topics never came): one line."""


class Gateway:
    """The simulator's stand-in: ROS 2 topics in, the wire out, commands back to ROS 2."""

    def __init__(
        self, cfg: FleetConfig, keys: Keys, bus: Bus, ros: RosNode, log: logging.Logger, stop: StopFlag
    ) -> None:
        self.cfg, self.keys, self.bus, self.ros, self.log, self.stop = cfg, keys, bus, ros, log, stop
        info = resolve(load_map(cfg.map_path), cfg.map.exterior, cfg.map.unknown)
        self.map_payload = wire.encode_map(info.grid, kinds=info.kind)
        self.robot_ids = cfg.robot_ids
        self.inputs = {rid: RobotInputs(rid) for rid in self.robot_ids}
        self.topic_of: dict[str, tuple[str, str]] = {}  # ROS topic -> (robot, what)
        for rid in self.robot_ids:
            for what in TYPES:
                self.topic_of[cfg.ros.topic(getattr(cfg.ros, f"{what}_topic"), rid)] = (rid, what)
        self.cmd_topic = {rid: cfg.ros.topic(cfg.ros.cmd_vel_topic, rid) for rid in self.robot_ids}
        self.target: tuple[Any, float] | None = None  # the newest target pose and when it came
        self.inbox = Inbox()
        self.alive = Presence(keys)
        self.drops = DropLog(log)
        self.malformed = 0
        self.missed = dict.fromkeys(self.robot_ids, 0)
        self.latest_cmd: dict[str, tuple[float, float, int, float]] = {}  # robot -> v, w, tick, wall time
        self.cleared: set[str] = set()
        self.events: list[str] = []

    # -- ROS 2 side -------------------------------------------------------------------------------------
    def open_ros(self) -> None:
        for topic, (_, what) in self.topic_of.items():
            self.ros.subscribe(topic, TYPES[what])
        self.ros.subscribe(self.cfg.ros.target_topic, TARGET_TYPE)
        for topic in self.cmd_topic.values():
            self.ros.advertise(topic, "geometry_msgs/msg/Twist", "command")

    def check_types(self) -> None:
        """A topic of this run that the graph has with another message type: TopicsError."""
        want = {t: TYPES[w] for t, (_, w) in self.topic_of.items()}
        want[self.cfg.ros.target_topic] = TARGET_TYPE
        want.update({t: "geometry_msgs/msg/Twist" for t in self.cmd_topic.values()})
        for topic, types in self.ros.topic_types().items():
            other = [t for t in types if t != want.get(topic, t)]
            if topic in want and other:
                raise TopicsError(
                    f"{self.cfg.source}: ROS 2 topic {topic} is {', '.join(other)}, not {want[topic]}; "
                    "point the ros section's topics at the right ones (docs/ros2.md)"
                )

    def take_ros(self, now_s: float) -> None:
        for topic, message in self.ros.drain():
            if topic == self.cfg.ros.target_topic:
                self.target = (message, now_s)
                continue
            rid, what = self.topic_of[topic]
            try:
                self.inputs[rid].take(what, message, now_s)
            except rm.RosInputError as exc:
                self.malformed += 1
                self.drops.dropped(f"ros{topic}", str(exc))

    def wait_for_topics(self) -> None:
        """Block until every robot's odometry and scan came (TopicsError after ``ros.wait_s``)."""
        deadline = time.monotonic() + self.cfg.ros.wait_s
        next_check = 0.0
        while not self.stop:
            now = time.monotonic()
            self.take_ros(now)
            if now >= next_check:
                self.check_types()
                next_check = now + 0.5
            if all(i.seen_all() for i in self.inputs.values()):
                self.log.info("every robot's odometry and scan came over ROS 2")
                return
            if now > deadline:
                missing = [
                    f"{rid} ({', '.join(self.cfg.ros.topic(getattr(self.cfg.ros, f'{w}_topic'), rid) for w in ('odom', 'scan') if w not in i.newest)})"
                    for rid, i in self.inputs.items()
                    if not i.seen_all()
                ]
                raise TopicsError(
                    f"{self.cfg.source}: ros.wait_s: no odometry or scan within {self.cfg.ros.wait_s:g} s from "
                    f"{'; '.join(missing)}; start the world (fleet ros-sim CONFIG) or fix the ros section's topics"
                )
            time.sleep(0.05)

    def drive(self, rid: str, v: float, w: float) -> None:
        self.ros.publish(self.cmd_topic[rid], rm.twist(v, w))

    # -- bus side ---------------------------------------------------------------------------------------
    def declare(self) -> None:
        for rid in self.robot_ids:
            self.bus.subscribe(self.keys.cmd(rid), self.inbox)
        self.bus.watch_alive(self.keys.alive_all(), self.inbox)
        self.bus.serve(self.keys.map, lambda: self.map_payload)
        self.bus.declare_alive(self.keys.alive_of(SIMSERVER))

    def wait_for_fleet(self) -> bool:
        """Block until every controller and the recorder are up and subscribed; ROS 2 keeps flowing."""

        def take(item: AliveEvent | Message | None) -> None:
            if isinstance(item, AliveEvent):
                self.alive.update(item)
            self.take_ros(time.monotonic())

        return wait_for_fleet(
            self.bus, self.keys, self.robot_ids, self.alive, self.inbox, self.stop, self.log, take
        )

    def take_cmd(self, msg: Message, tick: int) -> None:
        rid = self.keys.robot_of(msg.key)
        try:
            cmd = wire.decode(pb.Command, msg.payload)
        except wire.WireError as exc:
            self.malformed += 1
            self.drops.dropped(self.keys.relative(msg.key), f"malformed command: {exc}")
            return
        if rid not in self.missed or cmd.robot_id != rid or cmd.tick > tick:
            self.malformed += 1
            self.drops.dropped(
                self.keys.relative(msg.key), f"command of {cmd.robot_id!r} for tick {cmd.tick}"
            )
            return
        if not (math.isfinite(cmd.linear_mps) and math.isfinite(cmd.angular_radps)):
            self.drops.dropped(self.keys.relative(msg.key), "a command that is not finite")
            return
        if cmd.map_cleared:
            self.cleared.add(rid)
        if cmd.tick >= self.latest_cmd.get(rid, (0.0, 0.0, -1, 0.0))[2]:
            self.latest_cmd[rid] = (cmd.linear_mps, cmd.angular_radps, int(cmd.tick), time.monotonic())

    # -- ticks ------------------------------------------------------------------------------------------
    def publish_tick(self, tick: int) -> list[str]:
        """truth(k), the frames of the robots not late, clock(k); the robots that saw the target."""
        now = time.monotonic()
        self.take_ros(now)
        stamp = tick * round(self.cfg.sim.dt_s * 1e9)
        frames: dict[str, rm.RosSense] = {}
        for rid, inp in self.inputs.items():
            sense, stale, line = inp.frame(now, self.cfg.ros.stale_s)
            if line:
                self.events.append(f"t={stamp / 1e9:.1f} s: {line}")
                (self.log.warning if sense is None else self.log.info)(line)
            if sense is None:
                for what in stale:  # counted with the dropped input: the run's summary shows them
                    key = f"ros/{rid}/{what} late"
                    self.drops.counts[key] = self.drops.counts.get(key, 0) + 1
                continue
            frames[rid] = sense
        target = None
        if self.target is not None and now - self.target[1] <= self.cfg.ros.stale_s:
            p = self.target[0].pose
            target = (float(p.position.x), float(p.position.y), rm.yaw_of(p.orientation))
        robots = [(rid, f.odom_xyt, False, self.missed[rid]) for rid, f in frames.items()]
        self.bus.publish(
            self.keys.truth,
            wire.encode_truth(
                tick=tick, stamp_ns=stamp, robots=robots, target_xyt=target, events=self.events
            ),
        )
        self.events = []
        for rid, f in frames.items():
            self.bus.publish(
                self.keys.sense(rid),
                wire.encode_sense(
                    tick=tick,
                    stamp_ns=stamp,
                    robot_id=rid,
                    dt_s=self.cfg.sim.dt_s,
                    odom_xyt=f.odom_xyt,
                    angle_min_rad=f.angle_min_rad,
                    angle_increment_rad=f.angle_increment_rad,
                    range_max_m=f.range_max_m,
                    ranges_m=f.ranges_m,
                    fiducials=f.fiducials,
                ),
            )
        self.bus.publish(
            self.keys.clock, wire.encode_clock(tick=tick, stamp_ns=stamp, last_tick=self.cfg.ticks - 1)
        )
        return [rid for rid, f in frames.items() if f.fiducials]

    def command(self, tick: int) -> None:
        """Each robot's newest command out on its cmd_vel; zero for a late robot or a stale command."""
        hold_s = self.cfg.sim.realtime_hold_s / self.cfg.sim.realtime_factor
        now = time.monotonic()
        for rid in self.robot_ids:
            v, w, k, came = self.latest_cmd.get(rid, (0.0, 0.0, -1, 0.0))
            if k < tick - 1:
                self.missed[rid] += 1
            if self.inputs[rid].late or k < 0 or now - came > hold_s:
                v, w = 0.0, 0.0
            self.drive(rid, v, w)

    def run(self) -> int:
        self.declare()
        if not self.wait_for_fleet():
            return EXIT_FAILED if not self.stop else EXIT_OK
        period_s = self.cfg.sim.dt_s / self.cfg.sim.realtime_factor
        next_tick = started = time.monotonic()
        tick = 0
        for tick in range(self.cfg.ticks):
            if self.stop:
                break
            seen = self.publish_tick(tick)
            next_tick += period_s
            while not self.stop and (left := next_tick - time.monotonic()) > 0:
                item = self.inbox.get(left)
                if isinstance(item, Message):
                    self.take_cmd(item, tick)
                elif isinstance(item, AliveEvent):
                    self.alive.update(item)
            self.command(tick)
            rule = self.cfg.sim.stop_when
            if (rule == "first_observation" and seen) or (rule == "map_cleared" and self.cleared):
                self.log.info("stopping after tick %d (sim.stop_when %s)", tick, rule)
                break
        for rid in self.robot_ids:
            self.drive(rid, 0.0, 0.0)
        late = {k: v for k, v in self.drops.counts.items() if k.endswith(" late")}
        self.bus.publish(self.keys.stats(SIMSERVER), self.drops.stats(self.malformed))
        last = tick + 1
        self.bus.publish(
            self.keys.clock,
            wire.encode_clock(
                tick=last,
                stamp_ns=last * round(self.cfg.sim.dt_s * 1e9),
                last_tick=self.cfg.ticks - 1,
                final=True,
            ),
        )
        self.log.info(
            "run over after %d ticks in %.1f s wall; late ticks %s; missed commands %s; malformed %d",
            last,
            time.monotonic() - started,
            late or "none",
            self.missed,
            self.malformed,
        )
        wait_for_taps_to_leave(self.alive, self.inbox, TAPS_TIMEOUT_S)
        return EXIT_OK


def main() -> int:
    args = base_parser(
        "fleet.tools.ros.gateway",
        "Searchfleet ROS 2 gateway: a world served over ROS 2 in the simulator's place",
    ).parse_args()
    log = setup_logging("gateway", args.log_level)
    try:
        cfg = load_config(args.config)
        keys = Keys(args.run_id)
    except (ConfigError, ValueError) as exc:
        print(exc, file=sys.stderr, flush=True)
        return EXIT_CONFIG
    stop = StopFlag().install()
    try:
        ros = RosNode("searchfleet_gateway")  # before zenoh.open
    except RosMissingError as exc:
        print(exc, file=sys.stderr, flush=True)
        return EXIT_CONFIG
    try:
        with ZenohBus(args.connect) as bus:
            gw = Gateway(cfg, keys, bus, ros, log, stop)
            gw.open_ros()
            try:
                gw.wait_for_topics()
            except TopicsError as exc:
                print(exc, file=sys.stderr, flush=True)
                return EXIT_CONFIG
            if stop:
                return EXIT_OK
            return gw.run()
    finally:
        ros.close()


if __name__ == "__main__":
    run_main(main)
