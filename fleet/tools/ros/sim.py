"""``fleet ros-sim CONFIG``: the project's simulator served over ROS 2, as stage_ros2 serves Stage.

It builds the config's world (:func:`simserver.build.build_world`, the same bodies, laser, fiducial
finder and target as a fleet run's simulator, in this process as ``fleet check`` builds it to place
the starts) and ticks it on the wall clock (``sim.dt_s`` over ``sim.realtime_factor``). Each tick it
publishes, stamped in its own sim time, ``/clock`` and per robot the topics of the config's ``ros``
section (odometry, scan, detections, :mod:`fleet.tools.ros.messages`) and the target's true pose on
``ros.target_topic``; it drives each robot with the newest ``geometry_msgs/Twist`` of its
``ros.cmd_vel_topic``, and with zero once that is older than ``sim.realtime_hold_s`` (a base's
watchdog). A twist that is not finite is counted and dropped.

It starts ticking once every robot's ``cmd_vel`` has a publisher (the gateway of a ``sim.world: ros``
fleet, or any driver), unless ``--no-wait``; it ends 0 when those publishers have all gone away again
(the fleet finished), after ``--duration-s`` of sim time if given, or on Ctrl-C.
"""

from __future__ import annotations

import logging
import math
import time

from fleet.config import FleetConfig
from fleet.maps import load_map, resolve
from fleet.proc import EXIT_OK, StopFlag
from fleet.seeds import RngPurpose, rng_for
from fleet.tools.ros import messages as rm
from fleet.tools.ros.dds import RosNode
from simserver.build import build_world
from simserver.world import warm_up

CLOCK_TOPIC = "/clock"


class RosSim:
    """The world, its ROS 2 node and the tick loop (:meth:`run`)."""

    def __init__(self, cfg: FleetConfig, ros: RosNode, log: logging.Logger, stop: StopFlag) -> None:
        self.cfg, self.ros, self.log, self.stop = cfg, ros, log, stop
        info = resolve(load_map(cfg.map_path), cfg.map.exterior, cfg.map.unknown)
        self.world = build_world(
            cfg,
            info.grid,
            rng_for(cfg.sim.seed, RngPurpose.SIM_WORLD),
            rng_for(cfg.sim.seed, RngPurpose.SIM_STARTS),
        )
        warm_up(self.world)
        r = cfg.ros
        self.topics = {
            rid: {w: r.topic(getattr(r, f"{w}_topic"), rid) for w in ("odom", "scan", "fiducials", "cmd_vel")}
            for rid in cfg.robot_ids
        }
        self.cmd_of = {t["cmd_vel"]: rid for rid, t in self.topics.items()}
        self.latest: dict[str, tuple[float, float, float]] = {}  # robot -> v, w, wall time it came
        self.dropped = 0
        ros.advertise(CLOCK_TOPIC, "rosgraph_msgs/msg/Clock", "clock")
        ros.advertise(r.target_topic, "geometry_msgs/msg/PoseStamped", "sensor")
        for t in self.topics.values():
            ros.advertise(t["odom"], "nav_msgs/msg/Odometry", "sensor")
            ros.advertise(t["scan"], "sensor_msgs/msg/LaserScan", "sensor")
            ros.advertise(t["fiducials"], rm.FIDUCIALS_TYPE, "sensor")
            ros.subscribe(t["cmd_vel"], "geometry_msgs/msg/Twist", None)

    def drivers(self) -> int:
        """How many robots' cmd_vel have a publisher."""
        return sum(1 for topic in self.cmd_of if self.ros.publishers(topic) > 0)

    def take_twists(self) -> None:
        for topic, message in self.ros.drain():
            try:
                v, w = rm.twist_of(message)
            except rm.RosInputError as exc:
                self.dropped += 1
                self.log.warning("dropped a twist on %s: %s", topic, exc)
                continue
            self.latest[self.cmd_of[topic]] = (v, w, time.monotonic())

    def publish(self) -> None:
        w = self.world
        stamp_ns = w.time_ns
        self.ros.publish(CLOCK_TOPIC, rm.msg("rosgraph_msgs/msg/Clock", clock=rm.stamp(stamp_ns)))
        velocities = w.velocities()
        for s in w.sense():
            t = self.topics[s.robot_id]
            v, om = velocities.get(s.robot_id, (0.0, 0.0))
            odom = rm.msg(
                "nav_msgs/msg/Odometry",
                header=rm.header(stamp_ns, rm.MAP_FRAME),
                child_frame_id=rm.base_frame(s.robot_id),
                pose=rm.msg(
                    "geometry_msgs/msg/PoseWithCovariance",
                    pose=rm.pose(s.odom.x_m, s.odom.y_m, s.odom.theta_rad),
                ),
                twist=rm.msg("geometry_msgs/msg/TwistWithCovariance", twist=rm.twist(v, om)),
            )
            n = len(s.ranges_m)
            scan = rm.msg(
                "sensor_msgs/msg/LaserScan",
                header=rm.header(stamp_ns, rm.base_frame(s.robot_id)),
                angle_min=float(s.angle_min_rad),
                angle_max=float(s.angle_min_rad + s.angle_increment_rad * max(0, n - 1)),
                angle_increment=float(s.angle_increment_rad),
                scan_time=float(self.cfg.sim.dt_s),
                range_max=float(self.cfg.sensors.laser.range_max_m),
                ranges=s.ranges_m.astype("float32"),
            )
            found = [(f.fiducial_id, f.range_m, f.bearing_rad, f.heading_rad) for f in s.fiducials]
            self.ros.publish(t["odom"], odom)
            self.ros.publish(t["scan"], scan)
            self.ros.publish(t["fiducials"], rm.fiducials(s.robot_id, stamp_ns, found))
        _, target = w.truth()
        if target is not None:
            self.ros.publish(
                self.cfg.ros.target_topic,
                rm.msg(
                    "geometry_msgs/msg/PoseStamped",
                    header=rm.header(stamp_ns, rm.MAP_FRAME),
                    pose=rm.pose(target.x_m, target.y_m, target.theta_rad),
                ),
            )

    def commands(self) -> dict[str, tuple[float, float]]:
        hold_s = self.cfg.sim.realtime_hold_s / self.cfg.sim.realtime_factor
        now = time.monotonic()
        return {
            rid: (v, w) if now - came <= hold_s else (0.0, 0.0) for rid, (v, w, came) in self.latest.items()
        }

    def run(self, wait: bool = True, duration_s: float | None = None) -> int:
        n = len(self.cmd_of)
        if wait:
            self.log.info("waiting for a publisher on every cmd_vel (%s)", ", ".join(self.cmd_of))
            while not self.stop and self.drivers() < n:
                time.sleep(0.05)
        self.log.info("serving the world over ROS 2")
        period_s = self.cfg.sim.dt_s / self.cfg.sim.realtime_factor
        ticks = math.inf if duration_s is None else round(duration_s / self.cfg.sim.dt_s)
        next_tick = time.monotonic()
        driven = 0
        while not self.stop and self.world.tick < ticks:
            self.publish()
            next_tick += period_s
            time.sleep(max(0.0, next_tick - time.monotonic()))
            self.take_twists()
            cmds = self.commands()
            driven += sum(1 for v, w in cmds.values() if v or w)
            self.world.step(cmds)
            if wait and self.world.tick % 10 == 0 and self.drivers() == 0:
                self.log.info("every cmd_vel publisher has gone: the fleet is done")
                break
        self.log.info(
            "served %d ticks; robots driven on %d robot-ticks; %d twists dropped",
            self.world.tick,
            driven,
            self.dropped,
        )
        return EXIT_OK
