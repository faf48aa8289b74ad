"""Codecs between the wire contract (``fleet/proto/fleet.proto``) and numpy.

Free functions, each with a round-trip test: ``encode_*`` build a message and return its bytes,
``decode`` parses bytes into a message of a known type and raises :class:`WireError` (never anything
else) on a malformed payload, so a node can count, log and drop bad input. ``message_type_for`` tells
which message a key carries, for the recorder and replay.

Serialisation is deterministic: the same values give the same bytes (proto3 has no maps here, and
floats are written as given), which is what makes a lockstep run byte-identical across runs.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TypeVar

import numpy as np
from foxglove_schemas_protobuf import Grid_pb2 as fg_grid
from foxglove_schemas_protobuf import PackedElementField_pb2 as fg_field
from google.protobuf.message import DecodeError, Message
from numpy.typing import NDArray

from fleet.density import MAX_CELLS, DensityGrid
from fleet.occupancy import Grid
from fleet.proto import fleet_pb2 as pb

MessageT = TypeVar("MessageT", bound=Message)  # the message class a decode returns an instance of

# The leaf of each key (see fleet/keys.py) and the message it carries.
MESSAGE_BY_LEAF: dict[str, type[Message]] = {
    "sense": pb.SensorFrame,
    "cmd": pb.Command,
    "share": pb.Share,
    "cloud": pb.Cloud,
    "truth": pb.Truth,
    "clock": pb.Clock,
}


class WireError(ValueError):
    """A payload that does not decode as the message its key promises."""


def message_type_for(relative_key: str) -> type[Message] | None:
    """The message class for a key relative to the run (``robot/r1/sense`` -> SensorFrame)."""
    return MESSAGE_BY_LEAF.get(relative_key.rsplit("/", 1)[-1])


def decode(cls: type[MessageT], payload: bytes) -> MessageT:
    """Parse ``payload`` as ``cls``; WireError if it is not one."""
    msg = cls()
    try:
        msg.ParseFromString(payload)
    except (DecodeError, RuntimeError, ValueError) as exc:
        raise WireError(f"not a {cls.DESCRIPTOR.full_name}: {exc}") from None
    return msg


def pack_xy(xy: NDArray[np.floating] | None) -> list[float]:
    """(N, 2) array -> flat [x0, y0, x1, y1, ...] as float32 values."""
    if xy is None or len(xy) == 0:
        return []
    arr = np.asarray(xy, dtype=np.float32)
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise ValueError(f"expected an (N, 2) array, got shape {arr.shape}")
    return arr.reshape(-1).tolist()


def unpack_xy(flat: Sequence[float]) -> NDArray[np.float32]:
    """Flat [x0, y0, ...] -> (N, 2) float32; WireError on an odd length."""
    arr = np.asarray(flat, dtype=np.float32)
    if arr.size % 2:
        raise WireError(f"xy list has odd length {arr.size}")
    return arr.reshape(-1, 2)


def pose(x_m: float, y_m: float, theta_rad: float) -> pb.Pose2D:
    return pb.Pose2D(x_m=float(x_m), y_m=float(y_m), theta_rad=float(theta_rad))


def encode_sense(
    *,
    tick: int,
    stamp_ns: int,
    robot_id: str,
    dt_s: float,
    odom_xyt: tuple[float, float, float],
    angle_min_rad: float,
    angle_increment_rad: float,
    range_max_m: float,
    ranges_m: NDArray[np.floating],
    fiducials: Sequence[tuple[int, float, float, float]] = (),
    stalled: bool = False,
) -> bytes:
    msg = pb.SensorFrame(
        tick=tick,
        stamp_ns=stamp_ns,
        robot_id=robot_id,
        dt_s=dt_s,
        odom=pose(*odom_xyt),
        scan=pb.Scan(
            angle_min_rad=angle_min_rad,
            angle_increment_rad=angle_increment_rad,
            range_max_m=range_max_m,
            ranges_m=np.asarray(ranges_m, dtype=np.float32).tolist(),
        ),
        fiducials=[
            pb.Fiducial(fiducial_id=int(i), range_m=float(r), bearing_rad=float(b), heading_rad=float(h))
            for i, r, b, h in fiducials
        ],
        stalled=stalled,
    )
    return msg.SerializeToString()


def encode_command(
    *,
    tick: int,
    stamp_ns: int,
    robot_id: str,
    linear_mps: float,
    angular_radps: float,
    map_cleared: bool = False,
) -> bytes:
    """A Command; ``map_cleared`` (off the wire when false) tells the simulator the brain's cloud was
    wiped out this tick, for ``sim.stop_when: map_cleared``."""
    return pb.Command(
        tick=tick,
        stamp_ns=stamp_ns,
        robot_id=robot_id,
        linear_mps=float(linear_mps),
        angular_radps=float(angular_radps),
        map_cleared=bool(map_cleared),
    ).SerializeToString()


def encode_share(
    *,
    tick: int,
    stamp_ns: int,
    robot_id: str,
    pose_xyt: tuple[float, float, float],
    target_xy: tuple[float, float] | None,
    particles_xy: NDArray[np.floating] | None,
    targets: Sequence[tuple[str, tuple[float, float] | None, NDArray[np.floating] | None]] = (),
) -> bytes:
    """A ``Share``; ``targets`` (several intruders: per target filter its id, the observation of it and
    its force subset) is left off the wire when empty, as in every one-target run."""
    msg = pb.Share(tick=tick, stamp_ns=stamp_ns, robot_id=robot_id, pose=pose(*pose_xyt))
    if target_xy is not None:
        msg.target_seen = True
        msg.target_x_m, msg.target_y_m = float(target_xy[0]), float(target_xy[1])
    msg.particles_xy_m.extend(pack_xy(particles_xy))
    for tid, xy, pts in targets:
        ts = pb.TargetShare(target_id=tid)
        if xy is not None:
            ts.seen = True
            ts.x_m, ts.y_m = float(xy[0]), float(xy[1])
        ts.particles_xy_m.extend(pack_xy(pts))
        msg.targets.append(ts)
    return msg.SerializeToString()


@dataclass(frozen=True)
class TargetCloudOut:
    """One target filter's part of a ``Cloud`` (several intruders): its points (view ticks), its density
    (view ticks, else None), its live particles, its whole cloud's mean and its events."""

    target_id: str
    xy: NDArray[np.floating]
    density: tuple[DensityGrid, NDArray[np.integer]] | None
    live_particles: int
    mean_xy: tuple[float, float]
    events: tuple[str, ...]


def _fill_density(d: pb.Density, density: tuple[DensityGrid, NDArray[np.integer]]) -> None:
    g, counts = density
    d.origin_x_m, d.origin_y_m = g.origin_x_m, g.origin_y_m
    d.cell_m, d.cols = g.cell_m, g.cols
    d.counts.extend(np.asarray(counts, dtype=np.uint32).reshape(-1).tolist())


def encode_cloud(
    *,
    tick: int,
    stamp_ns: int,
    robot_id: str,
    xy: NDArray[np.floating],
    total_particles: int,
    live_particles: int,
    ess: float,
    entropy_nats: float,
    seen_fraction: float,
    force_xy: tuple[float, float],
    events: Sequence[str] = (),
    linear_mps: float = 0.0,
    angular_radps: float = 0.0,
    mean_xy: tuple[float, float] | None = None,
    density: tuple[DensityGrid, NDArray[np.integer]] | None = None,
    pose_estimate: tuple[float, float, float] | None = None,
    targets: Sequence[TargetCloudOut] = (),
) -> bytes:
    """A Cloud; ``mean_xy`` is the whole cloud's mean (default: the mean of ``xy``, or 0 when empty);
    ``density`` the whole cloud counted on a view grid (:mod:`fleet.density`), absent when None;
    ``pose_estimate`` the robot's own localized pose (x, y, theta), absent when None; ``targets`` each
    target filter's cloud (several intruders), absent when empty."""
    if mean_xy is None:
        pts = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        mean_xy = (float(pts[:, 0].mean()), float(pts[:, 1].mean())) if len(pts) else (0.0, 0.0)
    msg = pb.Cloud(
        tick=tick,
        stamp_ns=stamp_ns,
        robot_id=robot_id,
        total_particles=int(total_particles),
        metrics=pb.Metrics(
            live_particles=int(live_particles),
            ess=float(ess),
            entropy_nats=float(entropy_nats),
            seen_fraction=float(seen_fraction),
            force_x=float(force_xy[0]),
            force_y=float(force_xy[1]),
            mean_x_m=float(mean_xy[0]),
            mean_y_m=float(mean_xy[1]),
        ),
        events=list(events),
        linear_mps=float(linear_mps),
        angular_radps=float(angular_radps),
    )
    msg.xy_m.extend(pack_xy(xy))
    if pose_estimate is not None:
        p = msg.pose_estimate
        p.x_m, p.y_m, p.theta_rad = (float(v) for v in pose_estimate)
    if density is not None:
        _fill_density(msg.density, density)
    for t in targets:
        tc = pb.TargetCloud(
            target_id=t.target_id,
            live_particles=int(t.live_particles),
            mean_x_m=float(t.mean_xy[0]),
            mean_y_m=float(t.mean_xy[1]),
            events=list(t.events),
        )
        tc.xy_m.extend(pack_xy(t.xy))
        if t.density is not None:
            _fill_density(tc.density, t.density)
        msg.targets.append(tc)
    return msg.SerializeToString()


def decode_density(cloud: pb.Cloud) -> tuple[DensityGrid, NDArray[np.uint32]] | None:
    """A Cloud's density as (view grid, counts uint32[rows, cols]), None when it carries none;
    WireError if its layout does not hold together."""
    if not cloud.HasField("density"):
        return None
    d = cloud.density
    n = len(d.counts)
    if d.cols <= 0 or n == 0 or n % d.cols or n > MAX_CELLS:
        raise WireError(f"density grid has an unexpected layout (columns {d.cols}, {n} counts)")
    if not (d.cell_m > 0 and np.isfinite([d.cell_m, d.origin_x_m, d.origin_y_m]).all()):
        raise WireError("density grid cells must be of positive, finite size at a finite origin")
    g = DensityGrid(float(d.origin_x_m), float(d.origin_y_m), float(d.cell_m), int(d.cols), n // d.cols)
    return g, np.asarray(d.counts, dtype=np.uint32).reshape(g.rows, g.cols)


def encode_truth(
    *,
    tick: int,
    stamp_ns: int,
    robots: Sequence[tuple[str, tuple[float, float, float], bool, int]],
    target_xyt: tuple[float, float, float] | None,
    events: Sequence[str] = (),
    target_held_by: str = "",
    targets: Sequence[tuple[str, int, tuple[float, float, float], str, Sequence[str]]] = (),
) -> bytes:
    """A ``Truth``; ``targets`` (several intruders: id, fiducial id, pose, held by, seen by) is left off
    the wire when empty, as in every one-target run."""
    msg = pb.Truth(
        tick=tick,
        stamp_ns=stamp_ns,
        robots=[
            pb.BodyState(id=rid, pose=pose(*xyt), stalled=stalled, missed_commands=missed)
            for rid, xyt, stalled, missed in robots
        ],
        events=list(events),
    )
    if target_xyt is not None:
        msg.target_present = True
        msg.target.CopyFrom(pose(*target_xyt))
        msg.target_held_by = target_held_by
    for tid, fid, xyt, held, seen_by in targets:
        msg.targets.append(
            pb.TargetState(id=tid, fiducial_id=fid, pose=pose(*xyt), held_by=held, seen_by=list(seen_by))
        )
    return msg.SerializeToString()


def encode_clock(
    *, tick: int, stamp_ns: int, last_tick: int, final: bool = False, lost: Sequence[str] = ()
) -> bytes:
    """A ``Clock``; ``lost`` (robots out of the run as of this tick) is left off the wire when empty."""
    return pb.Clock(
        tick=tick, stamp_ns=stamp_ns, last_tick=last_tick, final=final, lost=list(lost)
    ).SerializeToString()


#: The map's ``occupancy`` values: free, a wall, the outside (``map.exterior: outside``) and an unknown cell
#: taken as blocked (ROS's -1, as uint8). Every value of 50 or more is blocked (:func:`decode_map`).
OCC_FREE, OCC_WALL, OCC_OUTSIDE, OCC_UNKNOWN = 0, 100, 200, 255


def encode_map(
    grid: Grid, *, stamp_ns: int = 0, frame_id: str = "map", kinds: NDArray[np.uint8] | None = None
) -> bytes:
    """The occupancy grid as a foxglove.Grid (one uint8 field ``occupancy``: 0 free, 100 blocked).

    With ``kinds`` (``fleet.maps.ResolvedMap.kind``: 0 free, 1 wall, 2 unknown, 3 outside) a blocked
    unknown cell is 255 (ROS's -1) and an outside cell 200, so a viewer can draw them apart from walls;
    a map without unknown or outside cells encodes exactly as without ``kinds``.
    foxglove.Grid's row 0 sits at its pose origin and rows grow along +y: the project's own convention,
    so no flip is needed. Also used as the MCAP view channel of the map.
    """
    occ = np.where(grid.blocked, OCC_WALL, OCC_FREE).astype(np.uint8)
    if kinds is not None:
        k = np.asarray(kinds)
        blocked = np.asarray(grid.blocked, dtype=bool)
        occ[(k == 2) & blocked] = OCC_UNKNOWN
        occ[(k == 3) & blocked] = OCC_OUTSIDE
    msg = fg_grid.Grid(
        frame_id=frame_id,
        column_count=grid.cols,
        row_stride=grid.cols,
        cell_stride=1,
        data=occ.tobytes(),
    )
    msg.timestamp.FromNanoseconds(stamp_ns)
    msg.cell_size.x = grid.cell_m
    msg.cell_size.y = grid.cell_m
    msg.pose.position.x = grid.origin_x_m
    msg.pose.position.y = grid.origin_y_m
    msg.pose.orientation.w = 1.0
    msg.fields.append(
        fg_field.PackedElementField(name="occupancy", offset=0, type=fg_field.PackedElementField.UINT8)
    )
    return msg.SerializeToString()


def decode_map(payload: bytes) -> Grid:
    """foxglove.Grid bytes (as :func:`encode_map` writes) -> Grid; WireError if malformed."""
    return decode_map_occupancy(payload)[0]


def decode_map_occupancy(payload: bytes) -> tuple[Grid, NDArray[np.uint8]]:
    """foxglove.Grid bytes -> (Grid, occupancy uint8[rows, cols]: ``OCC_*``); WireError if malformed."""
    msg = decode(fg_grid.Grid, payload)
    cols = msg.column_count
    if cols <= 0 or msg.cell_stride != 1 or msg.row_stride != cols or len(msg.data) % cols:
        raise WireError(f"map grid has an unexpected layout (columns {cols}, data {len(msg.data)} bytes)")
    if msg.cell_size.x <= 0 or abs(msg.cell_size.x - msg.cell_size.y) > 1e-12:
        raise WireError("map grid cells must be square and of positive size")
    occ = np.frombuffer(msg.data, dtype=np.uint8).reshape(-1, cols)
    grid = Grid(occ >= 50, float(msg.cell_size.x), float(msg.pose.position.x), float(msg.pose.position.y))
    return grid, occ
