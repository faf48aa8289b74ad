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
``view/robot/<id>/scan``  foxglove.LaserScan      ``robot/<id>/sense``, in the robot's frame
``view/robot/<id>/cloud`` foxglove.PointCloud     ``robot/<id>/cloud``: its points, in the robot's colour
``view/robot/<id>/density`` foxglove.Grid         ``robot/<id>/cloud``: every particle per view cell
``view/target/pose``      foxglove.PoseInFrame    ``truth``: the target's true pose
``view/scene``            foxglove.SceneUpdate    ``truth``: bodies (Pioneer boxes, the target);
                                                  ``cloud``: a robot's own pose estimate (mcl), an arrow
``view/log``              foxglove.Log            run events (see :class:`EventTracker`)
========================  ======================  ==============================================

Everything is in the ``map`` frame (x right, y up, metres) but the scans, which are in the robot's
frame ``<id>/base_link`` that its ``tf`` places (the true pose, where the laser is), and everything is
stamped with sim time, never the wall clock, so a lockstep run's view channels are as deterministic
as its wire channels.

The two Grids carry ``red``, ``green``, ``blue`` and ``alpha`` fields, which Foxglove's 3D panel draws
as they are (its "RGBA fields" colour mode, chosen by itself when a grid has all four): the map in the
greys the rerun viewer uses (:data:`MAP_GREYS`: unknown cells mid grey and the outside pale, apart from
the dark walls, where a colour map of the occupancy value alone would paint unknown (255) as more
occupied than a wall), beside its ``occupancy`` value; a density in the robot's colour, transparent
where no particle is and more opaque where more are (:func:`density_alpha`), beside its ``count``.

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
from typing import Any

import numpy as np
from foxglove_schemas_protobuf import Color_pb2 as fg_color
from foxglove_schemas_protobuf import CubePrimitive_pb2 as fg_cube
from foxglove_schemas_protobuf import FrameTransform_pb2 as fg_tf
from foxglove_schemas_protobuf import Grid_pb2 as fg_grid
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

from fleet import wire
from fleet.config import FleetConfig, view_every_ticks
from fleet.density import DensityGrid
from fleet.occupancy import Grid
from fleet.proto import fleet_pb2 as pb
from fleet.tools.observe import target_views as tv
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

# The map's cells as every view draws them (greys): free light, walls dark, unknown cells mid grey and
# the outside (map.exterior: outside) pale grey, apart from walls.
MAP_GREYS: dict[int, int] = {
    wire.OCC_FREE: 242,
    wire.OCC_WALL: 70,
    wire.OCC_UNKNOWN: 150,
    wire.OCC_OUTSIDE: 205,
}
DENSITY_ALPHA = (20, 200)  # a density cell's opacity: the emptiest drawn, and the cloud's fullest cell
DENSITY_FLOOR = 0.2  # a cell whose smoothed count is below this is not drawn (no particle near it)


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


def topic_density(robot_id: str) -> str:
    return f"view/robot/{robot_id}/density"


def robot_frame(robot_id: str) -> str:
    return f"{robot_id}/base_link"


def robot_color(robot_ids: Sequence[str], robot_id: str) -> tuple[int, int, int]:
    """The colour of ``robot_id``: its index in the config's robot list picks from :data:`ROBOT_COLORS`."""
    try:
        i = list(robot_ids).index(robot_id)
    except ValueError:
        i = len(robot_ids)
    return ROBOT_COLORS[i % len(ROBOT_COLORS)]


def view_schemas(robot_ids: Sequence[str], target_ids: Sequence[str] = ()) -> dict[str, type[Message]]:
    """Every view channel of a run with these robots (and, several intruders, these targets) and its
    Foxglove message class (the table above, and ``fleet.tools.observe.target_views``'s)."""
    out: dict[str, type[Message]] = {TOPIC_MAP: fg_grid.Grid}
    for tid in target_ids:
        out[tv.topic_target_pose(tid)] = fg_pif.PoseInFrame
        for rid in robot_ids:
            out[tv.topic_target_cloud(rid, tid)] = fg_cloud.PointCloud
            out[tv.topic_target_density(rid, tid)] = fg_grid.Grid
    for rid in robot_ids:
        out |= {
            topic_pose(rid): fg_pif.PoseInFrame,
            topic_tf(rid): fg_tf.FrameTransform,
            topic_scan(rid): fg_scan.LaserScan,
            topic_cloud(rid): fg_cloud.PointCloud,
            topic_density(rid): fg_grid.Grid,
        }
    return out | {TOPIC_TARGET: fg_pif.PoseInFrame, TOPIC_SCENE: fg_scene.SceneUpdate, TOPIC_LOG: fg_log.Log}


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
    cloud_view: str = (
        "density"  # logging.cloud_view: how the rerun viewer draws a cloud (density, points, both)
    )
    target_ids: tuple[str, ...] = ()  # several intruders: every target in config order (one: empty)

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
            cloud_view=cfg.logging.cloud_view,
            target_ids=tuple(t.id for t in cfg.target_list) if cfg.multi_target else (),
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
    """The scan in the robot's frame (``<id>/base_link``, which its ``tf`` places in the map): beam i
    at ``angle_min + i * increment`` from the robot's heading."""
    n = len(s.scan.ranges_m)
    msg = fg_scan.LaserScan(
        frame_id=robot_frame(s.robot_id),
        start_angle=float(s.scan.angle_min_rad),
        end_angle=float(s.scan.angle_min_rad + (n - 1) * s.scan.angle_increment_rad)
        if n
        else float(s.scan.angle_min_rad),
        ranges=[float(r) for r in s.scan.ranges_m],
    )
    _stamp(msg, s.stamp_ns)
    msg.pose.orientation.w = 1.0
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


def _u8(name: str, offset: int) -> fg_field.PackedElementField:
    return fg_field.PackedElementField(name=name, offset=offset, type=fg_field.PackedElementField.UINT8)


def _rgba_grid(
    stamp_ns: int, origin_xy: tuple[float, float], cell_m: float, value: fg_field.PackedElementField,
    cells: NDArray[np.void],
) -> fg_grid.Grid:  # fmt: skip
    """A foxglove.Grid of ``cells`` (rows, cols; a structured array of ``value`` then red, green, blue
    and alpha uint8), row 0 at the origin and rows along +y, in the map frame."""
    cols = cells.shape[1]
    off = cells.dtype.itemsize - 4
    msg = fg_grid.Grid(
        frame_id=MAP_FRAME,
        column_count=cols,
        row_stride=cols * cells.dtype.itemsize,
        cell_stride=cells.dtype.itemsize,
        fields=[value, *(_u8(c, off + i) for i, c in enumerate(("red", "green", "blue", "alpha")))],
        data=np.ascontiguousarray(cells).tobytes(),
    )
    _stamp(msg, stamp_ns)
    msg.cell_size.x = msg.cell_size.y = float(cell_m)
    msg.pose.position.x, msg.pose.position.y = float(origin_xy[0]), float(origin_xy[1])
    msg.pose.orientation.w = 1.0
    return msg


def map_grid(grid_payload: bytes, stamp_ns: int = 0) -> fg_grid.Grid:
    """The simulator's map (``fleet.wire.encode_map``) as the view draws it: its ``occupancy`` value and
    the grey of :data:`MAP_GREYS` in red, green, blue and alpha (unknown apart from walls)."""
    grid, occ = wire.decode_map_occupancy(grid_payload)
    cells = np.zeros(occ.shape, dtype=[("occupancy", "u1"), ("rgba", "u1", 4)])
    cells["occupancy"] = occ
    grey = np.where(occ >= 50, MAP_GREYS[wire.OCC_WALL], MAP_GREYS[wire.OCC_FREE]).astype(np.uint8)
    for value, g in MAP_GREYS.items():
        grey[occ == value] = g
    cells["rgba"][..., 0] = cells["rgba"][..., 1] = cells["rgba"][..., 2] = grey
    cells["rgba"][..., 3] = 255
    return _rgba_grid(stamp_ns, (grid.origin_x_m, grid.origin_y_m), grid.cell_m, _u8("occupancy", 0), cells)


def wire_map(view_payload: bytes) -> bytes:
    """The simulator's map back from a ``view/map`` payload (:func:`map_grid`'s, or an older log's,
    which held the simulator's map itself): what a replay serves on the run's ``map`` key."""
    msg = wire.decode(fg_grid.Grid, view_payload)
    if msg.cell_stride == 1:
        return view_payload
    cols = msg.column_count
    raw = np.frombuffer(msg.data, dtype=np.uint8).reshape(-1, msg.cell_stride)[:, 0]
    occ = raw.reshape(-1, cols) if cols > 0 else raw.reshape(0, 0)
    out = fg_grid.Grid()
    out.CopyFrom(msg)
    out.cell_stride, out.row_stride, out.data = 1, cols, occ.tobytes()
    del out.fields[:]
    out.fields.append(_u8("occupancy", 0))
    return out.SerializeToString()


def smoothed(counts: NDArray[np.integer]) -> NDArray[np.float64]:
    """The counts under a 3 x 3 binomial kernel (1 2 1 by 1 2 1, over 16): a cell's and its neighbours'
    particles, so that a cloud spread thin over the map reads as a wash rather than as the speckle of
    where each of its particles happened to fall. The cells beyond the edge count as empty."""
    c = np.pad(np.asarray(counts, dtype=np.float64), 1)
    rows = c[:-2] + 2.0 * c[1:-1] + c[2:]
    return (rows[:, :-2] + 2.0 * rows[:, 1:-1] + rows[:, 2:]) / 16.0


def free_cells(grid: Grid, g: DensityGrid) -> NDArray[np.float64]:
    """(rows, cols) of the view grid ``g``: the share of each cell that is free space of the map
    ``grid`` (a cell all wall or off the map draws no density, whatever the smoothing spreads into it,
    and one half off the map half of it)."""
    ys, xs = np.nonzero(~np.asarray(grid.blocked))
    x = grid.origin_x_m + (xs + 0.5) * grid.cell_m
    y = grid.origin_y_m + (ys + 0.5) * grid.cell_m
    inside = (x >= g.origin_x_m) & (x < g.origin_x_m + g.cols * g.cell_m)
    inside &= (y >= g.origin_y_m) & (y < g.origin_y_m + g.rows * g.cell_m)
    per_cell = (g.cell_m / grid.cell_m) ** 2
    return np.minimum(g.count(np.column_stack([x[inside], y[inside]])) / per_cell, 1.0)


def density_alpha(counts: NDArray[np.integer], free: NDArray[np.floating] | None = None) -> NDArray[np.uint8]:
    """Each cell's opacity from its :func:`smoothed` count: 0 where (nearly) no particle is, from
    :data:`DENSITY_ALPHA`'s first value to its second at the fullest cell, by the square root of the
    count (a cloud spread over the map and one gathered on a sighting both read), times ``free``, the
    share of the cell that is free space (:func:`free_cells`)."""
    s = smoothed(counts)
    top = float(s.max()) if s.size else 0.0
    lo, hi = DENSITY_ALPHA
    if top <= 0:
        return np.zeros(s.shape, dtype=np.uint8)
    alpha = np.where(s >= DENSITY_FLOOR, lo + (hi - lo) * np.sqrt(s / top), 0.0)
    if free is not None:
        alpha *= free
    return alpha.round().astype(np.uint8)


def density_grid_view(
    stamp_ns: int,
    grid: DensityGrid,
    counts: NDArray[np.integer],
    rgb: tuple[int, int, int],
    free: NDArray[np.floating] | None = None,
) -> fg_grid.Grid:
    """A cloud's density as a foxglove.Grid: each cell's ``count`` (uint32) and the robot's colour at
    :func:`density_alpha`'s opacity."""
    c = np.asarray(counts, dtype=np.uint32).reshape(grid.rows, grid.cols)
    cells = np.zeros(c.shape, dtype=[("count", "<u4"), ("rgba", "u1", 4)])
    cells["count"] = c
    cells["rgba"][..., :3] = rgb
    cells["rgba"][..., 3] = density_alpha(c, free)
    value = fg_field.PackedElementField(name="count", offset=0, type=fg_field.PackedElementField.UINT32)
    return _rgba_grid(stamp_ns, (grid.origin_x_m, grid.origin_y_m), grid.cell_m, value, cells)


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
        self.map: Grid | None = None  # the simulator's map, once map_view has had it
        self._free: dict[DensityGrid, NDArray[np.float64]] = {}

    def color(self, robot_id: str) -> tuple[int, int, int]:
        return robot_color(self.params.robot_ids, robot_id)

    def map_view(self, grid_payload: bytes, stamp_ns: int = 0) -> ViewRecord:
        """The map from the simulator's ``map`` reply (a foxglove.Grid, :func:`fleet.wire.encode_map`),
        with the colours of :func:`map_grid`."""
        self.map = wire.decode_map(grid_payload)
        return ViewRecord(TOPIC_MAP, map_grid(grid_payload, stamp_ns), stamp_ns)

    def free(self, g: DensityGrid) -> NDArray[np.float64] | None:
        """:func:`free_cells` of the map for view grid ``g`` (None before the map), worked out once a grid."""
        if self.map is None:
            return None
        if g not in self._free:
            self._free[g] = free_cells(self.map, g)
        return self._free[g]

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
            rid, stamp, rgb = msg.robot_id, int(msg.stamp_ns), self.color(msg.robot_id)
            xy = np.asarray(msg.xy_m, dtype=np.float32).reshape(-1, 2)
            out.append(ViewRecord(topic_cloud(rid), point_cloud(stamp, xy, rgb), stamp))
            out.extend(self._density(topic_density(rid), stamp, msg, rgb))
            if msg.HasField("pose_estimate"):
                out.append(ViewRecord(TOPIC_SCENE, self._estimate(stamp, rid, msg.pose_estimate), stamp))
            out.extend(self._target_clouds(msg))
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

    def _estimate(self, stamp: int, rid: str, pose: pb.Pose2D) -> fg_scene.SceneUpdate:
        """The robot's own pose estimate (``controller.localization: mcl``) beside its true body: an arrow
        in its colour at the estimated pose, the entity ``estimate/<id>``."""
        scene = fg_scene.SceneUpdate()
        ent = fg_entity.SceneEntity(frame_id=MAP_FRAME, id=f"estimate/{rid}")
        _stamp(ent, stamp)
        arrow = ent.arrows.add()
        _set_pose(arrow.pose, pose.x_m, pose.y_m, pose.theta_rad, z_m=1.5 * self.params.body_height_m)
        arrow.shaft_length, arrow.shaft_diameter = 0.6 * self.params.body_length_m, 0.05
        arrow.head_length, arrow.head_diameter = 0.15, 0.15
        arrow.color.CopyFrom(_color(self.color(rid), 0.8))
        scene.entities.append(ent)
        return scene

    def _density(self, topic: str, stamp: int, c: pb.Cloud, rgb: tuple[int, int, int]) -> list[ViewRecord]:
        """The cloud's density grid in ``rgb`` on ``topic``; none if it has none, or a broken layout."""
        try:
            density = wire.decode_density(c)
        except wire.WireError:
            return []
        if density is None:
            return []
        g, counts = density
        return [ViewRecord(topic, density_grid_view(stamp, g, counts, rgb, self.free(g)), stamp)]

    def _target_clouds(self, c: pb.Cloud) -> list[ViewRecord]:
        """Several intruders: each filter's points and density in its target's colour."""
        out: list[ViewRecord] = []
        rid, stamp = c.robot_id, int(c.stamp_ns)
        ids = self.params.target_ids or tuple(t.target_id for t in c.targets)
        for t in c.targets:
            rgb = tv.target_color(ids, t.target_id)
            xy = np.asarray(t.xy_m, dtype=np.float32).reshape(-1, 2)
            topic = tv.topic_target_cloud(rid, t.target_id)
            out.append(ViewRecord(topic, point_cloud(stamp, xy, rgb), stamp))
            holder = pb.Cloud(density=t.density) if t.HasField("density") else pb.Cloud()
            out.extend(self._density(tv.topic_target_density(rid, t.target_id), stamp, holder, rgb))
        return out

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
            text = b.id + (" (stalled)" if b.stalled else "")
            label = ent.texts.add(text=text, billboard=True, font_size=14.0)
            label.pose.position.x, label.pose.position.y, label.pose.position.z = x, y, 0.6
            label.pose.orientation.w = 1.0
            label.color.CopyFrom(_color(self.color(b.id)))
            scene.entities.append(ent)
        ids = self.params.target_ids or tuple(ts.id for ts in t.targets)
        for ts in t.targets:  # several intruders: each in its own colour, as its filters' clouds
            x, y, th = ts.pose.x_m, ts.pose.y_m, ts.pose.theta_rad
            out.append(ViewRecord(tv.topic_target_pose(ts.id), pose_in_frame(stamp, x, y, th), stamp))
            rgb = tv.target_color(ids, ts.id)
            scene.entities.append(self._target_entity(stamp, f"target/{ts.id}", ts.pose, rgb))
        if t.target_present and not t.targets:
            x, y, th = t.target.x_m, t.target.y_m, t.target.theta_rad
            out.append(ViewRecord(TOPIC_TARGET, pose_in_frame(stamp, x, y, th), stamp))
            scene.entities.append(self._target_entity(stamp, "target", t.target, TARGET_COLOR))
        elif not t.targets:
            gone = scene.deletions.add(id="target", type=fg_del.SceneEntityDeletion.MATCHING_ID)
            gone.timestamp.FromNanoseconds(stamp)
        out.append(ViewRecord(TOPIC_SCENE, scene, stamp))
        return out

    def _target_entity(self, stamp: int, ent_id: str, pose: Any, rgb: tuple[int, int, int]) -> Any:
        """A target in the scene (the one, or one of several): a cylinder and a label in its colour."""
        p = self.params
        ent = fg_entity.SceneEntity(frame_id=MAP_FRAME, id=ent_id)
        _stamp(ent, stamp)
        cyl = ent.cylinders.add(bottom_scale=1.0, top_scale=1.0, color=_color(rgb, 0.9))
        _set_pose(cyl.pose, pose.x_m, pose.y_m, pose.theta_rad, z_m=p.body_height_m / 2)
        cyl.size.x = cyl.size.y = 2 * p.target_radius_m
        cyl.size.z = p.body_height_m
        label = ent.texts.add(text=f"{ent_id.split('/')[-1]} (truth)", billboard=True, font_size=14.0)
        label.pose.position.x, label.pose.position.y, label.pose.position.z = pose.x_m, pose.y_m, 0.6
        label.pose.orientation.w = 1.0
        label.color.CopyFrom(_color(rgb))
        return ent
