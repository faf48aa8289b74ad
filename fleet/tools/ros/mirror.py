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
from fleet.tools.ros import messages as rm
from fleet.tools.ros.dds import RosMissingError, RosNode, tf_available
from fleet.tools.ros.translate import RunTranslator, topics
from fleet.tools.taps.tap import ViewerTap


class Mirror(ViewerTap):
    """Every believable wire message of a run published as its ROS 2 counterpart."""

    def __init__(
        self, cfg: FleetConfig, keys: Keys, bus: Bus, ros: RosNode, log: logging.Logger, stop: StopFlag
    ) -> None:
        super().__init__(keys, bus, log, stop, ROS_MIRROR)
        self.cfg = cfg
        self.ros = ros
        self.tf = tf_available()
        view_every = view_every_ticks(cfg.logging.view_hz, cfg.sim.dt_s)
        self.translate = RunTranslator(cfg.robot_ids, view_every, self.tf)
        self.published = 0
        for topic, (type_name, kind) in topics(cfg.robot_ids, self.tf).items():
            ros.advertise(topic, type_name, kind)

    def subscriptions(self) -> list[str]:
        k = self.keys
        return [k.clock, k.truth, k.all_robots("sense"), k.all_robots("cloud")]

    def put(self, topic: str, tree: rm.Tree) -> None:
        self.ros.publish(topic, tree)
        self.published += 1

    def on_message(self, rel: str, decoded: ProtoMessage, payload: bytes) -> None:
        for topic, tree in self.translate.take(decoded):
            self.put(topic, tree)

    def on_map(self, payload: bytes) -> None:
        self.put(*self.translate.map(payload))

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
