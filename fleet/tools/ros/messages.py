"""Wire messages as ROS 2 messages, and ROS 2 messages back into sense frames: pure, no ROS import.

A ROS 2 message is built here as a **tree**: a dict whose ``_type`` names the message
(``nav_msgs/msg/Odometry``) and whose other keys are its fields, nested messages as trees, numeric
sequences as numpy arrays; a field left out keeps the message's default. The live side
(:mod:`fleet.tools.ros.dds`) fills rclpy's classes from a tree, the rosbag2 export
(:mod:`fleet.tools.formats.rosbag2`) the ``rosbags`` classes, so both carry the same messages of a run.

Names follow REP-103 (SI units, x forward, y left, yaw counter-clockwise: the wire's own conventions)
and REP-105: the fixed frame is ``map``; each robot's body is ``<id>/base_link``. The simulator's
odometry is a pose in the map frame (Stage's ``gps`` odometry by default), so ``/<id>/odom`` is stamped
in ``map`` with ``child_frame_id`` ``<id>/base_link``: every message says its frame, and a viewer
without TF still places poses, clouds and markers (all in ``map``); the scan is in ``<id>/base_link``,
placed through TF where tf2_msgs is importable, and drawn in ``map`` among the markers in any case.

The fiducial finder's detections (paper section 5: the target is the one fiducial) travel as
``visualization_msgs/MarkerArray`` on ``/<id>/fiducials``, one marker a detection, documented in
docs/ros2.md: ``id`` is the fiducial id (-1 beyond the id-readable range), the pose is the target's in
``<id>/base_link`` (position at range and bearing, yaw its heading relative to the robot's).

Reading back (:func:`sense_of`) takes any object with the messages' attribute names (rclpy's or
rosbags' classes alike) and turns a robot's odometry, scan and detections into the controller's
:class:`fleet.proto.fleet_pb2.SensorFrame` fields; a message that does not fit (a scan whose ranges
are not finite numbers, a pose that is not finite) raises :class:`RosInputError`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fleet import wire
from fleet.proto import fleet_pb2 as pb

Tree = dict[str, Any]

MAP_FRAME = "map"
MARKER_NS = "searchfleet"
#: the fiducials' message: one marker a detection (module docstring)
FIDUCIALS_TYPE = "visualization_msgs/msg/MarkerArray"
# OccupancyGrid's values: free 0, occupied 100, unknown -1 (outside cells are unknown to ROS)
_ROS_OCC = {wire.OCC_FREE: 0, wire.OCC_WALL: 100, wire.OCC_OUTSIDE: -1, wire.OCC_UNKNOWN: -1}
ROBOT_RGBA = ((0.12, 0.47, 0.71), (1.0, 0.5, 0.05), (0.17, 0.63, 0.17), (0.58, 0.4, 0.74))


class RosInputError(ValueError):
    """A ROS 2 message that cannot become part of a sense frame."""


def msg(type_name: str, **fields: Any) -> Tree:
    """A message tree: ``msg("geometry_msgs/msg/Point", x=1.0)``."""
    return {"_type": type_name, **fields}


def base_frame(robot_id: str) -> str:
    """The body frame of a robot (REP-105's base_link, namespaced): ``r1/base_link``."""
    return f"{robot_id}/base_link"


def stamp(stamp_ns: int) -> Tree:
    """builtin_interfaces/Time of a sim time in nanoseconds.

    >>> stamp(1_500_000_000)["sec"], stamp(1_500_000_000)["nanosec"]
    (1, 500000000)
    """
    sec, nanosec = divmod(int(stamp_ns), 1_000_000_000)
    return msg("builtin_interfaces/msg/Time", sec=sec, nanosec=nanosec)


def stamp_ns_of(time_msg: Any) -> int:
    """Nanoseconds of a builtin_interfaces/Time (rclpy's or rosbags')."""
    return int(time_msg.sec) * 1_000_000_000 + int(time_msg.nanosec)


def header(stamp_ns: int, frame_id: str) -> Tree:
    return msg("std_msgs/msg/Header", stamp=stamp(stamp_ns), frame_id=frame_id)


def quaternion(yaw_rad: float) -> Tree:
    """A rotation about +z (REP-103: counter-clockwise seen from above)."""
    h = 0.5 * float(yaw_rad)
    return msg("geometry_msgs/msg/Quaternion", x=0.0, y=0.0, z=math.sin(h), w=math.cos(h))


def yaw_of(q: Any) -> float:
    """The yaw of a quaternion (its rotation about +z), in (-pi, pi]."""
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def point(x: float, y: float, z: float = 0.0) -> Tree:
    return msg("geometry_msgs/msg/Point", x=float(x), y=float(y), z=float(z))


def pose(x: float, y: float, yaw: float) -> Tree:
    return msg("geometry_msgs/msg/Pose", position=point(x, y), orientation=quaternion(yaw))


def vector3(x: float = 0.0, y: float = 0.0, z: float = 0.0) -> Tree:
    return msg("geometry_msgs/msg/Vector3", x=float(x), y=float(y), z=float(z))


def color(r: float, g: float, b: float, a: float = 1.0) -> Tree:
    return msg("std_msgs/msg/ColorRGBA", r=float(r), g=float(g), b=float(b), a=float(a))


# --- the run as ROS 2 messages -----------------------------------------------------------------------


def clock(c: pb.Clock) -> Tree:
    """rosgraph_msgs/Clock: the run's sim time, so ``use_sim_time`` nodes follow it."""
    return msg("rosgraph_msgs/msg/Clock", clock=stamp(c.stamp_ns))


def occupancy_grid(map_payload: bytes, stamp_ns: int = 0) -> Tree:
    """nav_msgs/OccupancyGrid of the simulator's map (a foxglove.Grid payload): row 0 at the origin,
    rows along +y (both conventions agree); free 0, wall 100, unknown and outside -1."""
    grid, occ = wire.decode_map_occupancy(payload=map_payload)
    rows, cols = occ.shape
    table = np.full(256, 100, dtype=np.int8)
    for k, v in _ROS_OCC.items():
        table[k] = v
    return msg(
        "nav_msgs/msg/OccupancyGrid",
        header=header(stamp_ns, MAP_FRAME),
        info=msg(
            "nav_msgs/msg/MapMetaData",
            map_load_time=stamp(stamp_ns),
            resolution=float(grid.cell_m),
            width=int(cols),
            height=int(rows),
            origin=pose(grid.origin_x_m, grid.origin_y_m, 0.0),
        ),
        data=table[occ.reshape(-1)],
    )


def odometry(s: pb.SensorFrame, linear_mps: float = 0.0, angular_radps: float = 0.0) -> Tree:
    """nav_msgs/Odometry of a sense frame's odometry pose (in ``map``: module docstring); the twist is
    the robot's newest command (in its body frame), the pose covariance left zero (unknown)."""
    return msg(
        "nav_msgs/msg/Odometry",
        header=header(s.stamp_ns, MAP_FRAME),
        child_frame_id=base_frame(s.robot_id),
        pose=msg("geometry_msgs/msg/PoseWithCovariance", pose=pose(s.odom.x_m, s.odom.y_m, s.odom.theta_rad)),
        twist=msg(
            "geometry_msgs/msg/TwistWithCovariance",
            twist=msg(
                "geometry_msgs/msg/Twist",
                linear=vector3(linear_mps),
                angular=vector3(0.0, 0.0, angular_radps),
            ),
        ),
    )


def laser_scan(s: pb.SensorFrame, range_min_m: float = 0.0) -> Tree:
    """sensor_msgs/LaserScan of a sense frame's scan, in ``<id>/base_link`` (misses read range_max,
    as Stage's do); ``scan_time`` is the tick."""
    sc = s.scan
    n = len(sc.ranges_m)
    return msg(
        "sensor_msgs/msg/LaserScan",
        header=header(s.stamp_ns, base_frame(s.robot_id)),
        angle_min=float(sc.angle_min_rad),
        angle_max=float(sc.angle_min_rad + sc.angle_increment_rad * max(0, n - 1)),
        angle_increment=float(sc.angle_increment_rad),
        time_increment=0.0,
        scan_time=float(s.dt_s),
        range_min=float(range_min_m),
        range_max=float(sc.range_max_m),
        ranges=np.asarray(sc.ranges_m, dtype=np.float32),
        intensities=np.zeros(0, dtype=np.float32),
    )


def fiducials(robot_id: str, stamp_ns: int, found: Sequence[tuple[int, float, float, float]]) -> Tree:
    """visualization_msgs/MarkerArray of fiducial detections ``(id, range, bearing, heading)`` relative
    to the robot: one ARROW a detection in ``<id>/base_link`` (module docstring). An empty array says
    "nothing seen this tick"."""
    markers = [
        msg(
            "visualization_msgs/msg/Marker",
            header=header(stamp_ns, base_frame(robot_id)),
            ns="fiducial",
            id=int(fid),
            type=0,  # ARROW
            action=0,
            pose=pose(r * math.cos(b), r * math.sin(b), h),
            scale=vector3(0.4, 0.1, 0.1),
            color=color(0.84, 0.15, 0.16),
        )
        for fid, r, b, h in found
    ]
    return msg(FIDUCIALS_TYPE, markers=markers)


def particles(c: pb.Cloud) -> Tree:
    """geometry_msgs/PoseArray of a cloud's points (in ``map``; a particle's heading is not on the wire,
    so each pose faces +x)."""
    xy = wire.unpack_xy(c.xy_m)
    ident = quaternion(0.0)
    return msg(
        "geometry_msgs/msg/PoseArray",
        header=header(c.stamp_ns, MAP_FRAME),
        poses=[
            msg("geometry_msgs/msg/Pose", position=point(float(x), float(y)), orientation=ident)
            for x, y in xy
        ],
    )


def target_pose(t: pb.Truth) -> Tree:
    """geometry_msgs/PoseStamped of the target's true pose (in ``map``)."""
    return msg(
        "geometry_msgs/msg/PoseStamped",
        header=header(t.stamp_ns, MAP_FRAME),
        pose=pose(t.target.x_m, t.target.y_m, t.target.theta_rad),
    )


def transforms(t: pb.Truth, robot_ids: Sequence[str], odom: dict[str, pb.Pose2D]) -> Tree:
    """tf2_msgs/TFMessage: ``map`` -> ``<id>/base_link`` for every robot whose odometry is known."""
    out = []
    for rid in robot_ids:
        p = odom.get(rid)
        if p is None:
            continue
        q = quaternion(p.theta_rad)
        out.append(
            msg(
                "geometry_msgs/msg/TransformStamped",
                header=header(t.stamp_ns, MAP_FRAME),
                child_frame_id=base_frame(rid),
                transform=msg(
                    "geometry_msgs/msg/Transform",
                    translation=vector3(p.x_m, p.y_m),
                    rotation=q,
                ),
            )
        )
    return msg("tf2_msgs/msg/TFMessage", transforms=out)


def scan_points_map(s: pb.SensorFrame) -> NDArray[np.float64]:
    """The scan's hits (misses left out) in the map frame, (n, 2): the markers draw the scan without TF."""
    r = np.asarray(s.scan.ranges_m, dtype=np.float64)
    a = s.scan.angle_min_rad + s.scan.angle_increment_rad * np.arange(r.size) + s.odom.theta_rad
    hit = r < s.scan.range_max_m
    return np.stack([s.odom.x_m + r[hit] * np.cos(a[hit]), s.odom.y_m + r[hit] * np.sin(a[hit])], axis=1)


def markers(t: pb.Truth, robot_ids: Sequence[str], senses: dict[str, pb.SensorFrame]) -> Tree:
    """visualization_msgs/MarkerArray an RViz user wants, all in ``map``: each robot's body (a CUBE of
    the Pioneer's footprint) and heading (ARROW) at its true pose with its id as text, its newest scan's
    hits (POINTS), and the target (a SPHERE, absent when the run has none)."""
    out: list[Tree] = []
    hdr = header(t.stamp_ns, MAP_FRAME)
    bodies = {b.id: b for b in t.robots}
    for i, rid in enumerate(robot_ids):
        rgb = ROBOT_RGBA[i % len(ROBOT_RGBA)]
        b = bodies.get(rid)
        if b is not None:
            p = pose(b.pose.x_m, b.pose.y_m, b.pose.theta_rad)
            base = {"header": hdr, "ns": f"{MARKER_NS}/{rid}", "action": 0, "pose": p}
            out.append(
                msg(
                    "visualization_msgs/msg/Marker",
                    **base,
                    id=0,
                    type=1,
                    scale=vector3(0.511, 0.4, 0.25),
                    color=color(*rgb, 0.8),
                )
            )
            out.append(
                msg(
                    "visualization_msgs/msg/Marker",
                    **base,
                    id=1,
                    type=0,
                    scale=vector3(0.6, 0.08, 0.08),
                    color=color(*rgb),
                )
            )
            out.append(
                msg(
                    "visualization_msgs/msg/Marker",
                    **{**base, "pose": pose(b.pose.x_m, b.pose.y_m + 0.5, 0.0)},
                    id=2,
                    type=9,  # TEXT_VIEW_FACING
                    scale=vector3(0.0, 0.0, 0.4),
                    color=color(1.0, 1.0, 1.0),
                    text=rid,
                )
            )
        s = senses.get(rid)
        if s is not None:
            pts = scan_points_map(s)
            out.append(
                msg(
                    "visualization_msgs/msg/Marker",
                    header=hdr,
                    ns=f"{MARKER_NS}/{rid}",
                    id=3,
                    type=8,  # POINTS
                    action=0,
                    pose=pose(0.0, 0.0, 0.0),
                    scale=vector3(0.05, 0.05),
                    color=color(*rgb),
                    points=[point(x, y) for x, y in pts],
                )
            )
    if t.target_present:
        out.append(
            msg(
                "visualization_msgs/msg/Marker",
                header=hdr,
                ns=f"{MARKER_NS}/target",
                id=0,
                type=2,  # SPHERE
                action=0,
                pose=pose(t.target.x_m, t.target.y_m, t.target.theta_rad),
                scale=vector3(0.4, 0.4, 0.4),
                color=color(0.84, 0.15, 0.16),
            )
        )
    return msg("visualization_msgs/msg/MarkerArray", markers=out)


# --- ROS 2 messages back into a sense frame ------------------------------------------------------------


@dataclass(frozen=True)
class RosSense:
    """One robot's newest ROS 2 inputs, ready for the wire's SensorFrame."""

    odom_xyt: tuple[float, float, float]
    angle_min_rad: float
    angle_increment_rad: float
    range_max_m: float
    ranges_m: NDArray[np.float32]
    fiducials: tuple[tuple[int, float, float, float], ...]


def pose_of_odometry(odom: Any) -> tuple[float, float, float]:
    """(x, y, yaw) of a nav_msgs/Odometry's pose; RosInputError if not finite."""
    p = odom.pose.pose
    xyt = (float(p.position.x), float(p.position.y), yaw_of(p.orientation))
    if not all(math.isfinite(v) for v in xyt):
        raise RosInputError(f"odometry pose {xyt} is not finite")
    return xyt


def scan_of(scan: Any) -> tuple[float, float, float, NDArray[np.float32]]:
    """(angle_min, angle_increment, range_max, ranges) of a sensor_msgs/LaserScan. A reading beyond
    range_max, infinite or NaN (REP-117's "no return") is a miss, read as range_max as the simulator's
    are; a scan with no beams, a non-finite angle or range_max is RosInputError."""
    ranges = np.asarray(scan.ranges, dtype=np.float32)
    head = (float(scan.angle_min), float(scan.angle_increment), float(scan.range_max))
    if ranges.size == 0 or not all(math.isfinite(v) for v in head) or head[2] <= 0:
        raise RosInputError(f"laser scan with {ranges.size} beams, angles/range_max {head}")
    miss = ~np.isfinite(ranges) | (ranges > head[2])
    return (*head, np.where(miss, np.float32(head[2]), ranges).astype(np.float32))


def fiducials_of(array: Any) -> tuple[tuple[int, float, float, float], ...]:
    """(id, range, bearing, heading) of each detection of a fiducials MarkerArray (module docstring);
    DELETE/DELETEALL markers are skipped, a non-finite detection is RosInputError."""
    out = []
    for m in array.markers:
        if int(m.action) in (2, 3):
            continue
        x, y = float(m.pose.position.x), float(m.pose.position.y)
        h = yaw_of(m.pose.orientation)
        if not all(math.isfinite(v) for v in (x, y, h)):
            raise RosInputError(f"fiducial detection at ({x}, {y}) heading {h} is not finite")
        out.append((int(m.id), math.hypot(x, y), math.atan2(y, x), h))
    return tuple(out)


def sense_of(odom: Any, scan: Any, fiducials_msg: Any | None) -> RosSense:
    """A robot's sense frame contents from its newest odometry, scan and (if any came) detections."""
    a0, da, rmax, ranges = scan_of(scan)
    found = fiducials_of(fiducials_msg) if fiducials_msg is not None else ()
    return RosSense(pose_of_odometry(odom), a0, da, rmax, ranges, found)


def twist(linear_mps: float, angular_radps: float) -> Tree:
    """geometry_msgs/Twist of a command: forward speed along +x of the body, turn rate about +z."""
    return msg(
        "geometry_msgs/msg/Twist", linear=vector3(linear_mps), angular=vector3(0.0, 0.0, angular_radps)
    )


def twist_of(t: Any) -> tuple[float, float]:
    """(v, w) of a geometry_msgs/Twist; RosInputError if not finite."""
    v, w = float(t.linear.x), float(t.angular.z)
    if not (math.isfinite(v) and math.isfinite(w)):
        raise RosInputError(f"cmd_vel ({v}, {w}) is not finite")
    return v, w
