"""What a person looks at: decoded wire messages -> Foxglove view messages and run events.

The MCAP log holds every wire message verbatim (so it can be re-published) and, beside them, **view
channels** in Foxglove's well-known schemas (``foxglove-schemas-protobuf``) so that Foxglove, and
``rerun run.mcap``, show a run without any of this project's code (docs/architecture.md, "Key space and messages").
This module builds those view messages. It is pure: no zenoh, no MCAP, no rerun; the recorder feeds it
decoded messages and writes what it returns, and :mod:`fleet.tools.formats.rerun_log` shares its event tracking and
colours so the live viewer, a replay and the MCAP tell the same story.

View channels (every name starts with ``view/``, so none can be mistaken for a wire channel, and
:func:`is_view_topic` tells them apart):

========================  ======================  ==============================================
channel                   schema                  from
========================  ======================  ==============================================
``view/map``              foxglove.Grid           the simulator's ``map`` queryable, once
``view/robot/<id>/pose``  foxglove.PoseInFrame    ``truth``: the robot's true pose
``view/robot/<id>/tf``    foxglove.FrameTransform ``truth``: ``map`` -> ``<id>/base_link``
``view/robot/<id>/scan``  foxglove.LaserScan      ``robot/<id>/sense``, placed at its odometry pose
``view/robot/<id>/cloud`` foxglove.PointCloud     ``robot/<id>/cloud``, in the robot's colour
``view/target/pose``      foxglove.PoseInFrame    ``truth``: the target's true pose
``view/scene``            foxglove.SceneUpdate    ``truth``: bodies (Pioneer boxes, the target)
``view/log``              foxglove.Log            run events (see :class:`EventTracker`)
========================  ======================  ==============================================

Everything is in the ``map`` frame (x right, y up, metres) and stamped with sim time, never the wall
clock, so a lockstep run's view channels are as deterministic as its wire channels.

Events (paper section 5: what an experimenter watches for): a robot's first observation of the target,
losing and regaining sight of it (from the fiducial detections in ``sense``), a brain's "map cleared"
(every particle eliminated, section 2.2.2 / the A2 result), the simulator's stall, collision and
missed-command lines (``truth.events``), missed commands the simulator only counted, and a process
whose liveliness token went away before the run was over.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from foxglove_schemas_protobuf import Color_pb2 as fg_color
from foxglove_schemas_protobuf import CubePrimitive_pb2 as fg_cube
from foxglove_schemas_protobuf import FrameTransform_pb2 as fg_tf
from foxglove_schemas_protobuf import LaserScan_pb2 as fg_scan
from foxglove_schemas_protobuf import Log_pb2 as fg_log
from foxglove_schemas_protobuf import PackedElementField_pb2 as fg_field
from foxglove_schemas_protobuf import PointCloud_pb2 as fg_cloud
from foxglove_schemas_protobuf import Pose_pb2 as fg_pose
from foxglove_schemas_protobuf import PoseInFrame_pb2 as fg_pif
from foxglove_schemas_protobuf import SceneEntity_pb2 as fg_entity
from foxglove_schemas_protobuf import SceneEntityDeletion_pb2 as fg_del
from foxglove_schemas_protobuf import SceneUpdate_pb2 as fg_scene
from google.protobuf.message import Message
from numpy.typing import NDArray

from fleet.config import FleetConfig, view_every_ticks
from fleet.proto import fleet_pb2 as pb
from fleet.tools.observe.events import ERROR, INFO, WARNING, Event, EventTracker

VIEW_PREFIX = "view/"
MAP_FRAME = "map"
TOPIC_MAP = "view/map"
TOPIC_TARGET = "view/target/pose"
TOPIC_SCENE = "view/scene"
TOPIC_LOG = "view/log"

# Distinct colours (RGB) for robots in config order; red is kept for the target's true pose.
ROBOT_COLORS: tuple[tuple[int, int, int], ...] = (
    (31, 119, 180),  # blue
    (255, 127, 14),  # orange
    (44, 160, 44),  # green
    (148, 103, 189),  # purple
    (140, 86, 75),  # brown
    (227, 119, 194),  # pink
    (23, 190, 207),  # cyan
    (188, 189, 34),  # olive
    (127, 127, 127),  # grey
)
TARGET_COLOR: tuple[int, int, int] = (214, 39, 40)


_FG_LEVEL = {INFO: fg_log.Log.INFO, WARNING: fg_log.Log.WARNING, ERROR: fg_log.Log.ERROR}


def is_view_topic(topic: str) -> bool:
    """True for a view channel (``view/...``), False for a wire channel (``robot/r1/sense``, ``truth``)."""
    return topic.startswith(VIEW_PREFIX)


def topic_pose(robot_id: str) -> str:
    return f"view/robot/{robot_id}/pose"


def topic_tf(robot_id: str) -> str:
    return f"view/robot/{robot_id}/tf"


def topic_scan(robot_id: str) -> str:
    return f"view/robot/{robot_id}/scan"


def topic_cloud(robot_id: str) -> str:
    return f"view/robot/{robot_id}/cloud"


def robot_frame(robot_id: str) -> str:
    return f"{robot_id}/base_link"


def robot_color(robot_ids: Sequence[str], robot_id: str) -> tuple[int, int, int]:
    """The colour of ``robot_id``: its index in the config's robot list picks from :data:`ROBOT_COLORS`."""
    try:
        i = list(robot_ids).index(robot_id)
    except ValueError:
        i = len(robot_ids)
    return ROBOT_COLORS[i % len(ROBOT_COLORS)]


def yaw_quaternion(theta_rad: float) -> tuple[float, float, float, float]:
    """(x, y, z, w) of a rotation by ``theta_rad`` about +z (counter-clockwise seen from above)."""
    half = 0.5 * float(theta_rad)
    return 0.0, 0.0, math.sin(half), math.cos(half)


@dataclass(frozen=True)
class ViewRecord:
    """One view message for channel ``topic``, logged at sim time ``stamp_ns``."""

    topic: str
    message: Message
    stamp_ns: int


@dataclass(frozen=True)
class ViewParams:
    """What the views need to know about the fleet beyond the messages themselves."""

    robot_ids: tuple[str, ...]
    body_length_m: float = 0.511
    body_width_m: float = 0.4
    body_height_m: float = 0.25
    target_radius_m: float = 0.2
    fiducial_range_m: float = 8.0
    fiducial_fov_rad: float = math.pi
    view_every_ticks: int = 1  # poses, scans, clouds and the scene every this many ticks (events always)

    @classmethod
    def from_config(cls, cfg: FleetConfig) -> ViewParams:
        return cls(
            robot_ids=tuple(cfg.robot_ids),
            body_length_m=float(cfg.sim.body.length_m),
            body_width_m=float(cfg.sim.body.width_m),
            target_radius_m=float(cfg.target.radius_m),
            fiducial_range_m=float(cfg.sensors.fiducial.range_max_m),
            fiducial_fov_rad=math.radians(float(cfg.sensors.fiducial.fov_deg)),
            view_every_ticks=view_every_ticks(cfg.logging.view_hz, cfg.sim.dt_s),
        )

    def on_view_tick(self, msg: Message) -> bool:
        """Whether ``msg`` is of a tick the views draw (every ``view_every_ticks``-th)."""
        return int(getattr(msg, "tick", 0)) % self.view_every_ticks == 0


# ---------------------------------------------------------------------------------------------------
# foxglove messages


def _stamp(msg: Message, stamp_ns: int) -> None:
    msg.timestamp.FromNanoseconds(int(stamp_ns))  # type: ignore[attr-defined]


def _set_pose(p: fg_pose.Pose, x_m: float, y_m: float, theta_rad: float, z_m: float = 0.0) -> None:
    p.position.x, p.position.y, p.position.z = float(x_m), float(y_m), float(z_m)
    qx, qy, qz, qw = yaw_quaternion(theta_rad)
    p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w = qx, qy, qz, qw


def _color(rgb: tuple[int, int, int], alpha: float = 1.0) -> fg_color.Color:
    return fg_color.Color(r=rgb[0] / 255.0, g=rgb[1] / 255.0, b=rgb[2] / 255.0, a=float(alpha))


def pose_in_frame(stamp_ns: int, x_m: float, y_m: float, theta_rad: float) -> fg_pif.PoseInFrame:
    msg = fg_pif.PoseInFrame(frame_id=MAP_FRAME)
    _stamp(msg, stamp_ns)
    _set_pose(msg.pose, x_m, y_m, theta_rad)
    return msg


def frame_transform(
    stamp_ns: int, child_frame: str, x_m: float, y_m: float, theta_rad: float
) -> fg_tf.FrameTransform:
    msg = fg_tf.FrameTransform(parent_frame_id=MAP_FRAME, child_frame_id=child_frame)
    _stamp(msg, stamp_ns)
    msg.translation.x, msg.translation.y, msg.translation.z = float(x_m), float(y_m), 0.0
    qx, qy, qz, qw = yaw_quaternion(theta_rad)
    msg.rotation.x, msg.rotation.y, msg.rotation.z, msg.rotation.w = qx, qy, qz, qw
    return msg


def laser_scan(s: pb.SensorFrame) -> fg_scan.LaserScan:
    """The scan in the map frame, its origin at the robot's odometry pose of the same frame."""
    n = len(s.scan.ranges_m)
    msg = fg_scan.LaserScan(
        frame_id=MAP_FRAME,
        start_angle=float(s.scan.angle_min_rad),
        end_angle=float(s.scan.angle_min_rad + (n - 1) * s.scan.angle_increment_rad)
        if n
        else float(s.scan.angle_min_rad),
        ranges=[float(r) for r in s.scan.ranges_m],
    )
    _stamp(msg, s.stamp_ns)
    _set_pose(msg.pose, s.odom.x_m, s.odom.y_m, s.odom.theta_rad)
    return msg


_CLOUD_DTYPE = np.dtype(
    [
        ("x", "<f4"),
        ("y", "<f4"),
        ("z", "<f4"),
        ("red", "u1"),
        ("green", "u1"),
        ("blue", "u1"),
        ("alpha", "u1"),
    ]
)


def point_cloud(stamp_ns: int, xy_m: NDArray[np.floating], rgb: tuple[int, int, int]) -> fg_cloud.PointCloud:
    """Particles as a foxglove.PointCloud: float32 x, y, z (0) and uint8 red, green, blue, alpha; 16-byte stride."""
    xy = np.asarray(xy_m, dtype=np.float32).reshape(-1, 2)
    pts = np.zeros(len(xy), dtype=_CLOUD_DTYPE)
    pts["x"], pts["y"] = xy[:, 0], xy[:, 1]
    pts["red"], pts["green"], pts["blue"], pts["alpha"] = rgb[0], rgb[1], rgb[2], 255
    f = fg_field.PackedElementField
    msg = fg_cloud.PointCloud(
        frame_id=MAP_FRAME,
        point_stride=_CLOUD_DTYPE.itemsize,
        fields=[
            f(name="x", offset=0, type=f.FLOAT32),
            f(name="y", offset=4, type=f.FLOAT32),
            f(name="z", offset=8, type=f.FLOAT32),
            f(name="red", offset=12, type=f.UINT8),
            f(name="green", offset=13, type=f.UINT8),
            f(name="blue", offset=14, type=f.UINT8),
            f(name="alpha", offset=15, type=f.UINT8),
        ],
        data=pts.tobytes(),
    )
    _stamp(msg, stamp_ns)
    msg.pose.orientation.w = 1.0
    return msg


def log_message(ev: Event) -> fg_log.Log:
    msg = fg_log.Log(level=_FG_LEVEL.get(ev.level, fg_log.Log.INFO), message=ev.text, name=ev.source)
    _stamp(msg, ev.stamp_ns)
    return msg


def event_from_log(msg: fg_log.Log) -> Event:
    """The inverse of :func:`log_message` (a replay reads process events back from ``view/log``)."""
    level = {v: k for k, v in _FG_LEVEL.items()}.get(msg.level, INFO)
    return Event(int(msg.timestamp.ToNanoseconds()), level, msg.name, msg.message)


class ViewBuilder:
    """Decoded wire messages in, :class:`ViewRecord` s out. One per recorder (it tracks events)."""

    def __init__(self, params: ViewParams) -> None:
        self.params = params
        self.events = EventTracker(params.robot_ids)

    def color(self, robot_id: str) -> tuple[int, int, int]:
        return robot_color(self.params.robot_ids, robot_id)

    def map_view(self, grid_payload: bytes, stamp_ns: int = 0) -> ViewRecord:
        """The map: the simulator's ``map`` reply is already a foxglove.Grid (see :func:`fleet.wire.encode_map`)."""
        from foxglove_schemas_protobuf import Grid_pb2 as fg_grid

        msg = fg_grid.Grid()
        msg.ParseFromString(grid_payload)
        return ViewRecord(TOPIC_MAP, msg, stamp_ns)

    def take(self, channel: str, msg: Message) -> list[ViewRecord]:
        """The view records one decoded wire message on ``channel`` (relative key) gives.

        Poses, transforms, the scene, scans and clouds come every ``view_every_ticks`` ticks; events are
        tracked on every message.
        """
        out: list[ViewRecord] = []
        if not self.params.on_view_tick(msg):
            pass
        elif isinstance(msg, pb.Truth):
            out.extend(self._truth(msg))
        elif isinstance(msg, pb.SensorFrame):
            out.append(ViewRecord(topic_scan(msg.robot_id), laser_scan(msg), int(msg.stamp_ns)))
        elif isinstance(msg, pb.Cloud):
            xy = np.asarray(msg.xy_m, dtype=np.float32).reshape(-1, 2)
            out.append(
                ViewRecord(
                    topic_cloud(msg.robot_id),
                    point_cloud(msg.stamp_ns, xy, self.color(msg.robot_id)),
                    int(msg.stamp_ns),
                )
            )
        out.extend(self.event_records(self.events.take(channel, msg)))
        return out

    def process_left(self, role: str, ident: str) -> list[ViewRecord]:
        return self.event_records(self.events.process_left(role, ident))

    def process_joined(self, role: str, ident: str) -> list[ViewRecord]:
        return self.event_records(self.events.process_joined(role, ident))

    def finish(self) -> list[ViewRecord]:
        """Events still pending when the log closes (a process that left and no final clock came)."""
        return self.event_records(self.events.finish())

    @staticmethod
    def event_records(events: Sequence[Event]) -> list[ViewRecord]:
        return [ViewRecord(TOPIC_LOG, log_message(ev), ev.stamp_ns) for ev in events]

    def _truth(self, t: pb.Truth) -> list[ViewRecord]:
        stamp = int(t.stamp_ns)
        p = self.params
        out = []
        scene = fg_scene.SceneUpdate()
        for b in t.robots:
            x, y, th = b.pose.x_m, b.pose.y_m, b.pose.theta_rad
            out.append(ViewRecord(topic_pose(b.id), pose_in_frame(stamp, x, y, th), stamp))
            out.append(ViewRecord(topic_tf(b.id), frame_transform(stamp, robot_frame(b.id), x, y, th), stamp))
            ent = fg_entity.SceneEntity(frame_id=MAP_FRAME, id=f"robot/{b.id}")
            _stamp(ent, stamp)
            cube = fg_cube.CubePrimitive(color=_color(self.color(b.id), 0.9))
            _set_pose(cube.pose, x, y, th, z_m=p.body_height_m / 2)
            cube.size.x, cube.size.y, cube.size.z = p.body_length_m, p.body_width_m, p.body_height_m
            ent.cubes.append(cube)
            arrow = ent.arrows.add()
            _set_pose(arrow.pose, x, y, th, z_m=p.body_height_m)
            arrow.shaft_length, arrow.shaft_diameter = 0.6 * p.body_length_m, 0.04
            arrow.head_length, arrow.head_diameter = 0.15, 0.12
            arrow.color.CopyFrom(_color((20, 20, 20)))
            label = ent.texts.add(
                text=b.id + (" (stalled)" if b.stalled else ""), billboard=True, font_size=14.0
            )
            label.pose.position.x, label.pose.position.y, label.pose.position.z = x, y, 0.6
            label.pose.orientation.w = 1.0
            label.color.CopyFrom(_color(self.color(b.id)))
            scene.entities.append(ent)
        if t.target_present:
            x, y, th = t.target.x_m, t.target.y_m, t.target.theta_rad
            out.append(ViewRecord(TOPIC_TARGET, pose_in_frame(stamp, x, y, th), stamp))
            ent = fg_entity.SceneEntity(frame_id=MAP_FRAME, id="target")
            _stamp(ent, stamp)
            cyl = ent.cylinders.add(bottom_scale=1.0, top_scale=1.0, color=_color(TARGET_COLOR, 0.9))
            _set_pose(cyl.pose, x, y, th, z_m=p.body_height_m / 2)
            cyl.size.x = cyl.size.y = 2 * p.target_radius_m
            cyl.size.z = p.body_height_m
            label = ent.texts.add(text="target (truth)", billboard=True, font_size=14.0)
            label.pose.position.x, label.pose.position.y, label.pose.position.z = x, y, 0.6
            label.pose.orientation.w = 1.0
            label.color.CopyFrom(_color(TARGET_COLOR))
            scene.entities.append(ent)
        else:
            gone = scene.deletions.add(id="target", type=fg_del.SceneEntityDeletion.MATCHING_ID)
            gone.timestamp.FromNanoseconds(stamp)
        out.append(ViewRecord(TOPIC_SCENE, scene, stamp))
        return out
