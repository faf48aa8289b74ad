"""A run's wire messages as the ROS 2 topics of ``fleet run --ros``, one message at a time (pure).

:class:`RunTranslator` is the one place that says which wire message becomes which topic's message:
the live mirror (:mod:`fleet.tools.ros.mirror`) publishes what it returns, the rosbag2 export
(:mod:`fleet.tools.ros.export`) writes it, so a bag holds exactly the messages a ROS 2 subscriber of
the live run receives. The topics (docs/ros2.md):

- ``/clock`` (rosgraph_msgs/Clock) every tick; ``/map`` (nav_msgs/OccupancyGrid) once;
- per robot ``/<id>/odom`` (nav_msgs/Odometry; its twist the robot's newest command, from its cloud),
  ``/<id>/scan`` (sensor_msgs/LaserScan) and ``/<id>/fiducials`` (the detections) every tick,
  ``/<id>/particles`` (geometry_msgs/PoseArray) on the view ticks (``logging.view_hz``), as the cloud's
  points are on the wire;
- ``/target/pose`` (geometry_msgs/PoseStamped, the true pose) every tick the run has a target;
  ``/markers`` (visualization_msgs/MarkerArray) on the view ticks; ``/tf`` (tf2_msgs/TFMessage,
  ``map`` -> ``<id>/base_link``) every tick, when asked for (where tf2_msgs imports).
"""

from __future__ import annotations

from collections.abc import Sequence

from google.protobuf.message import Message as ProtoMessage

from fleet.proto import fleet_pb2 as pb
from fleet.tools.ros import messages as rm

MAP_TOPIC, CLOCK_TOPIC, TARGET_TOPIC, MARKERS_TOPIC, TF_TOPIC = (
    "/map",
    "/clock",
    "/target/pose",
    "/markers",
    "/tf",
)

#: QoS kind of each run-wide topic (fleet.tools.ros.dds.qos); a robot's topics are "sensor", its
#: particles "cloud"
RUN_TOPICS = {
    CLOCK_TOPIC: ("rosgraph_msgs/msg/Clock", "clock"),
    MAP_TOPIC: ("nav_msgs/msg/OccupancyGrid", "latched"),
    TARGET_TOPIC: ("geometry_msgs/msg/PoseStamped", "sensor"),
    MARKERS_TOPIC: ("visualization_msgs/msg/MarkerArray", "cloud"),
}
TF_TYPE = "tf2_msgs/msg/TFMessage"


def robot_topics(rid: str) -> dict[str, tuple[str, str]]:
    """A robot's mirrored topics: what -> (topic, message type)."""
    return {
        "odom": (f"/{rid}/odom", "nav_msgs/msg/Odometry"),
        "scan": (f"/{rid}/scan", "sensor_msgs/msg/LaserScan"),
        "fiducials": (f"/{rid}/fiducials", rm.FIDUCIALS_TYPE),
        "particles": (f"/{rid}/particles", "geometry_msgs/msg/PoseArray"),
    }


def topics(robot_ids: Sequence[str], tf: bool) -> dict[str, tuple[str, str]]:
    """Every topic of a run: topic -> (message type, QoS kind)."""
    out = dict(RUN_TOPICS)
    if tf:
        out[TF_TOPIC] = (TF_TYPE, "tf")
    for rid in robot_ids:
        for what, (topic, type_name) in robot_topics(rid).items():
            out[topic] = (type_name, "cloud" if what == "particles" else "sensor")
    return out


class RunTranslator:
    """Decoded wire messages in, ``(topic, message tree)`` out."""

    def __init__(self, robot_ids: Sequence[str], view_every: int, tf: bool) -> None:
        self.robot_ids = tuple(robot_ids)
        self.view_every = max(1, view_every)
        self.tf = tf
        self.senses: dict[str, pb.SensorFrame] = {}
        self.velocity: dict[str, tuple[float, float]] = {}  # robot -> its newest command (v, w)

    def map(self, payload: bytes) -> tuple[str, rm.Tree]:
        return MAP_TOPIC, rm.occupancy_grid(payload)

    def take(self, decoded: ProtoMessage) -> list[tuple[str, rm.Tree]]:
        if isinstance(decoded, pb.Clock):
            return [] if decoded.final else [(CLOCK_TOPIC, rm.clock(decoded))]
        if isinstance(decoded, pb.SensorFrame):
            rid = decoded.robot_id
            t = robot_topics(rid)
            self.senses[rid] = decoded
            v, w = self.velocity.get(rid, (0.0, 0.0))
            found = [(f.fiducial_id, f.range_m, f.bearing_rad, f.heading_rad) for f in decoded.fiducials]
            return [
                (t["odom"][0], rm.odometry(decoded, v, w)),
                (t["scan"][0], rm.laser_scan(decoded)),
                (t["fiducials"][0], rm.fiducials(rid, decoded.stamp_ns, found)),
            ]
        if isinstance(decoded, pb.Cloud):
            # the command of this tick: the velocity the next odometry was driven with
            self.velocity[decoded.robot_id] = (decoded.linear_mps, decoded.angular_radps)
            if decoded.xy_m:
                return [(robot_topics(decoded.robot_id)["particles"][0], rm.particles(decoded))]
            return []
        if isinstance(decoded, pb.Truth):
            out = []
            if decoded.target_present:
                out.append((TARGET_TOPIC, rm.target_pose(decoded)))
            if self.tf:
                odom = {rid: s.odom for rid, s in self.senses.items()}
                out.append((TF_TOPIC, rm.transforms(decoded, self.robot_ids, odom)))
            if decoded.tick % self.view_every == 0:
                out.append((MARKERS_TOPIC, rm.markers(decoded, self.robot_ids, self.senses)))
            return out
        return []
