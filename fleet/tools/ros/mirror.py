"""The ROS 2 mirror: one process that watches a run on the bus and republishes it as ROS 2 messages.

    python -m fleet.tools.ros.mirror --config C --run-id ID --connect EP

``fleet run CONFIG --ros`` starts it like the viewer taps (docs/architecture.md, "Recording, viewing
and replay"): a zenoh client of the run's router with an identity of its own (``ros/mirror``, which
reads the run and queries its map, :mod:`fleet.tools.access.security`). Its ROS 2 publishers are up
before it declares its liveliness token, and the launcher starts the simulator only after that token,
so a ROS 2 subscriber that is already there misses no tick. Every message carries the run's **sim
time** (the wire's ``stamp_ns``), so ``use_sim_time`` nodes follow ``/clock`` through a lockstep run
however fast it goes. The topics (docs/ros2.md has their QoS):

- ``/clock`` (rosgraph_msgs/Clock) every tick; ``/map`` (nav_msgs/OccupancyGrid, transient local) once;
- per robot ``/<id>/odom`` (nav_msgs/Odometry), ``/<id>/scan`` (sensor_msgs/LaserScan) and
  ``/<id>/fiducials`` (the detections, :mod:`fleet.tools.ros.messages`) every tick, ``/<id>/particles``
  (geometry_msgs/PoseArray) on the view ticks (``logging.view_hz``), as the cloud is on the wire;
- ``/target/pose`` (geometry_msgs/PoseStamped, the true pose) every tick the run has a target;
  ``/markers`` (visualization_msgs/MarkerArray: bodies, ids, scans and the target in ``map``) on the
  view ticks; ``/tf`` (map -> ``<id>/base_link``) every tick where tf2_msgs is importable.

The run ends for the mirror as for the viewer taps (:class:`fleet.tools.taps.tap.ViewerTap`). A wire
message that does not decode or cannot be the run's is counted and dropped by the tap's reader.
"""

from __future__ import annotations

import logging
import sys

from google.protobuf.message import Message as ProtoMessage

from fleet.bus import Bus, ZenohBus
from fleet.config import ConfigError, FleetConfig, load_config
from fleet.config.schema import view_every_ticks
from fleet.keys import ROS_MIRROR, Keys
from fleet.proc import EXIT_CONFIG, StopFlag, base_parser, run_main, setup_logging
from fleet.proto import fleet_pb2 as pb
from fleet.tools.ros import messages as rm
from fleet.tools.ros.dds import RosMissingError, RosNode, tf_available
from fleet.tools.taps.tap import ViewerTap

MAP_TOPIC, CLOCK_TOPIC, TARGET_TOPIC, MARKERS_TOPIC, TF_TOPIC = (
    "/map",
    "/clock",
    "/target/pose",
    "/markers",
    "/tf",
)


def robot_topics(rid: str) -> dict[str, tuple[str, str]]:
    """A robot's mirrored topics: what -> (topic, message type)."""
    return {
        "odom": (f"/{rid}/odom", "nav_msgs/msg/Odometry"),
        "scan": (f"/{rid}/scan", "sensor_msgs/msg/LaserScan"),
        "fiducials": (f"/{rid}/fiducials", rm.FIDUCIALS_TYPE),
        "particles": (f"/{rid}/particles", "geometry_msgs/msg/PoseArray"),
    }


def advertise(ros: RosNode, robot_ids: tuple[str, ...], tf: bool) -> None:
    """Every publisher of the mirror, with its QoS kind (:data:`fleet.tools.ros.dds.QOS_DEPTH`)."""
    ros.advertise(CLOCK_TOPIC, "rosgraph_msgs/msg/Clock", "clock")
    ros.advertise(MAP_TOPIC, "nav_msgs/msg/OccupancyGrid", "latched")
    ros.advertise(TARGET_TOPIC, "geometry_msgs/msg/PoseStamped", "sensor")
    ros.advertise(MARKERS_TOPIC, "visualization_msgs/msg/MarkerArray", "cloud")
    if tf:
        ros.advertise(TF_TOPIC, "tf2_msgs/msg/TFMessage", "tf")
    for rid in robot_ids:
        for what, (topic, type_name) in robot_topics(rid).items():
            ros.advertise(topic, type_name, "cloud" if what == "particles" else "sensor")


class Mirror(ViewerTap):
    """Every believable wire message of a run published as its ROS 2 counterpart."""

    def __init__(
        self, cfg: FleetConfig, keys: Keys, bus: Bus, ros: RosNode, log: logging.Logger, stop: StopFlag
    ) -> None:
        super().__init__(keys, bus, log, stop, ROS_MIRROR)
        self.cfg = cfg
        self.ros = ros
        self.tf = tf_available()
        self.view_every = view_every_ticks(cfg.logging.view_hz, cfg.sim.dt_s)
        self.senses: dict[str, pb.SensorFrame] = {}
        self.velocity: dict[
            str, tuple[float, float]
        ] = {}  # robot -> its newest command (v, w), from its cloud
        self.published = 0
        advertise(ros, cfg.robot_ids, self.tf)

    def subscriptions(self) -> list[str]:
        k = self.keys
        return [k.clock, k.truth, k.all_robots("sense"), k.all_robots("cloud")]

    def put(self, topic: str, tree: rm.Tree) -> None:
        self.ros.publish(topic, tree)
        self.published += 1

    def on_message(self, rel: str, decoded: ProtoMessage, payload: bytes) -> None:
        if isinstance(decoded, pb.Clock):
            if not decoded.final:
                self.put(CLOCK_TOPIC, rm.clock(decoded))
        elif isinstance(decoded, pb.SensorFrame):
            rid = decoded.robot_id
            topics = robot_topics(rid)
            self.senses[rid] = decoded
            v, w = self.velocity.get(rid, (0.0, 0.0))
            self.put(topics["odom"][0], rm.odometry(decoded, v, w))
            self.put(topics["scan"][0], rm.laser_scan(decoded))
            found = [(f.fiducial_id, f.range_m, f.bearing_rad, f.heading_rad) for f in decoded.fiducials]
            self.put(topics["fiducials"][0], rm.fiducials(rid, decoded.stamp_ns, found))
        elif isinstance(decoded, pb.Cloud):
            # the command of this tick: the velocity the next odometry was driven with
            self.velocity[decoded.robot_id] = (decoded.linear_mps, decoded.angular_radps)
            if decoded.xy_m:
                self.put(robot_topics(decoded.robot_id)["particles"][0], rm.particles(decoded))
        elif isinstance(decoded, pb.Truth):
            if decoded.target_present:
                self.put(TARGET_TOPIC, rm.target_pose(decoded))
            if self.tf:
                odom = {rid: s.odom for rid, s in self.senses.items()}
                self.put(TF_TOPIC, rm.transforms(decoded, self.cfg.robot_ids, odom))
            if decoded.tick % self.view_every == 0:
                self.put(MARKERS_TOPIC, rm.markers(decoded, self.cfg.robot_ids, self.senses))

    def on_map(self, payload: bytes) -> None:
        self.put(MAP_TOPIC, rm.occupancy_grid(payload))

    def report(self) -> None:
        self.log.info(
            "published %d ROS 2 messages (TF %s; dropped %d malformed, %d unbelievable)",
            self.published,
            "on /tf" if self.tf else "off: tf2_msgs does not import",
            self.tap.malformed,
            self.tap.rejected,
        )


def main() -> int:
    parser = base_parser(
        "fleet.tools.ros.mirror", "Searchfleet ROS 2 mirror: republish a run as ROS 2 messages"
    )
    args = parser.parse_args()
    log = setup_logging("ros", args.log_level)
    try:
        cfg = load_config(args.config, check_map=False)
        keys = Keys(args.run_id)
    except (ConfigError, ValueError) as exc:
        print(exc, file=sys.stderr, flush=True)
        return EXIT_CONFIG
    stop = StopFlag().install()
    try:
        ros = RosNode("searchfleet_mirror")  # before zenoh.open: DDS starts its threads here
    except RosMissingError as exc:
        print(exc, file=sys.stderr, flush=True)
        return EXIT_CONFIG
    try:
        with ZenohBus(args.connect) as bus:
            return Mirror(cfg, keys, bus, ros, log, stop).run()
    finally:
        ros.close()


if __name__ == "__main__":
    run_main(main)
