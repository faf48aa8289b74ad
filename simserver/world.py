"""The simulated world: Pioneer-3DX searchers, the target, their sensors, one tick at a time.

This is the pure core of the simulator server (``docs/architecture.md``, "The simulator"; paper
section 5): no clock, no network. ``simserver/node.py`` owns the loop and calls, for tick k::

    frames = world.sense()           # what every robot perceives at tick k
    ...                              # publish, collect each robot's (v, w) for tick k
    events = world.step(commands)    # integrate dt_s; log the returned lines
    robots, target = world.truth()   # ground truth at tick k + 1

Bodies (order of motion: the robots as given, then the target; each moves against the others' current
poses, see simserver.geometry):

- commanded ``(v, w)`` clamped to ``+-v_max_mps`` / ``+-w_max_radps`` (a non-finite command holds still
  and is reported), then reached at most at ``accel_mps2`` / ``alpha_radps2``: the velocity used over a
  tick moves from the previous one by at most ``accel * dt`` (``world.velocities()`` is the last tick's,
  per robot). A missing command means ``(0, 0)``: the robot brakes at the acceleration limit and stays
  (the node counts and logs the missed command).
- the body follows the arc of that velocity; a wall or another body stops it at contact, the tick's
  velocity then drops to zero (Stage: "if the model hits an obstacle, its velocity will be set to zero")
  and the robot reports ``stalled`` until a tick in which it moves freely. :meth:`World.step` returns a
  log line when a body starts being blocked by something (``... stalled against a wall at (x, y)``,
  ``... collided with robot r2 at (x, y)``): once per episode, not once per tick of pushing.
- odometry ``gps`` reports the true pose (pioneer.inc: ``localization "gps"``, ``localization_origin [0 0
  0 0]``); ``odom`` integrates the achieved motion with Stage's error model: per robot and axis one
  fraction drawn at start in ``[-E/2, E/2]`` scales every increment, in the map frame from the true start.

Several intruders (paper section 6.7, ``extra_targets``): their bodies follow the first target's in the
body arrays, each moved by its own ``TargetMover`` (its goals from a child of the target stream, so the
first target's path is the same with or without them); the fiducial finder reports each with its own
``fiducial_id`` (-1 beyond the id range, as for one), by the same rule (:func:`simserver.sensors.sees`).
With none the world is exactly the one-target world: the same draws, the same readings.

Randomness: the passed ``rng`` is split (``Generator.spawn``) into independent streams for the target, the
laser, the fiducials and the odometry, so switching one noise source on does not change the others.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from fleet import portable_math as pm
from fleet.grid import Grid, distance_transform_m, label_regions, reachable, wrap_angle_rad
from simserver.geometry import (
    DISC,
    HIT_NONE,
    HIT_WALL,
    RECT,
    bound_velocities,
    clearance_lower_bound,
    footprint_hits_grid,
    footprints_overlap,
    move_bodies,
)
from simserver.params import BodyParams, FiducialParams, LaserParams, TargetParams
from simserver.sensors import BodyArrays, _reading, observe, sees
from simserver.target import TargetMover, nearest_ahead


class StartError(ValueError):
    """A start the simulator refuses: a body that overlaps a wall (or leaves the map) or another body.

    ``body`` is the index of the body at fault: the robots in config order, then the target."""

    def __init__(self, text: str, body: int) -> None:
        super().__init__(text)
        self.body = body


@dataclass(frozen=True)
class Pose:
    """A pose in the map frame: metres, radians counter-clockwise from +x."""

    x_m: float
    y_m: float
    theta_rad: float


@dataclass(frozen=True)
class FiducialReading:
    """One fiducial detection. ``fiducial_id`` is -1 when the target is beyond ``range_max_id_m``.
    ``bearing_rad`` is relative to the robot's heading; ``heading_rad`` is the target's heading relative
    to the robot's."""

    fiducial_id: int
    range_m: float
    bearing_rad: float
    heading_rad: float


@dataclass(frozen=True)
class RobotSense:
    """What one robot perceives at a tick. Beam i of ``ranges_m`` points at
    ``angle_min_rad + i * angle_increment_rad`` relative to the robot's heading."""

    robot_id: str
    odom: Pose
    ranges_m: NDArray[np.float64]
    angle_min_rad: float
    angle_increment_rad: float
    fiducials: tuple[FiducialReading, ...]
    stalled: bool


@dataclass(frozen=True)
class TargetStatus:
    """The target's plan, for the truth stream and for tests."""

    goal_xy: tuple[float, float] | None
    goals_set: int
    goals_reached: int
    stalled: bool
    held_by: str = ""  # the searcher that held it up in the last tick (its body, or in its way), or ""


class World:
    """Searchers, target and map; :meth:`sense` and :meth:`step` advance it one tick at a time."""

    def __init__(
        self,
        grid: Grid,
        robots: Sequence[tuple[str, Pose]],
        target_start: Pose | None,
        body: BodyParams,
        laser: LaserParams,
        fiducial: FiducialParams,
        target: TargetParams,
        dt_s: float,
        rng: np.random.Generator,
        extra_targets: Sequence[tuple[TargetParams, Pose]] = (),
    ) -> None:
        if not (isinstance(dt_s, int | float) and math.isfinite(dt_s) and dt_s > 0):
            raise ValueError(f"dt_s must be a positive number of seconds (got {dt_s!r})")
        ids = [rid for rid, _ in robots]
        if len(set(ids)) != len(ids):
            raise ValueError(f"robot ids must be unique (got {ids})")
        if target.behaviour != "none" and target_start is None:
            raise ValueError(f"target behaviour {target.behaviour!r} needs a target_start pose")
        self.grid = grid
        self.body = body
        self.laser = laser
        self.fiducial = fiducial
        self.target_params = target
        self.dt_s = float(dt_s)
        self.dt_ns = round(self.dt_s * 1e9)
        self.tick = 0
        self.time_ns = 0
        self.robot_ids: tuple[str, ...] = tuple(ids)
        self._index = {rid: i for i, rid in enumerate(ids)}
        rng_target, rng_laser, rng_fid, rng_odom = rng.spawn(4)
        self._rng_laser = rng_laser
        self._rng_fid = rng_fid

        self._blocked = np.ascontiguousarray(grid.blocked, dtype=bool)
        self._clear_lb = clearance_lower_bound(distance_transform_m(self._blocked, grid.cell_m), grid.cell_m)
        # the map as move_bodies takes it
        self._walls = (
            self._blocked,
            self._clear_lb,
            float(grid.cell_m),
            float(grid.origin_x_m),
            float(grid.origin_y_m),
        )

        n_rob = len(ids)
        self._has_target = target.behaviour != "none" and target_start is not None
        extra = list(extra_targets) if self._has_target else []
        n = n_rob + (1 if self._has_target else 0) + len(extra)
        self._target_index = n_rob if self._has_target else -1
        self._extra_params = [tp for tp, _ in extra]
        self._extra_index = [n_rob + 1 + k for k in range(len(extra))]
        pose = np.zeros((n, 3), np.float64)
        for i, (_, p) in enumerate(robots):
            pose[i] = (p.x_m, p.y_m, p.theta_rad)
        kind = np.full(n, RECT, np.int64)
        off = np.full(n, body.offset_x_m)
        hx = np.full(n, body.half_length_m)
        hy = np.full(n, body.half_width_m)
        rad = np.full(n, body.radius_m)
        if self._has_target:
            assert target_start is not None
            t = self._target_index
            pose[t] = (target_start.x_m, target_start.y_m, target_start.theta_rad)
            kind[t] = DISC
            off[t] = 0.0
            hx[t] = hy[t] = rad[t] = target.radius_m
        for t, (tp, start) in zip(self._extra_index, extra, strict=True):
            pose[t] = (start.x_m, start.y_m, start.theta_rad)
            kind[t] = DISC
            off[t] = 0.0
            hx[t] = hy[t] = rad[t] = tp.radius_m
        if not np.all(np.isfinite(pose)):
            raise ValueError("start poses must be finite")
        pose[:, 2] = wrap_angle_rad(pose[:, 2])
        self._bodies = BodyArrays(pose, kind, off, hx, hy, rad, np.ones(n, dtype=bool))
        self._names = [f"robot {rid}" for rid in ids] + (["the target"] if self._has_target else [])
        self._names += [f"target {tp.id}" for tp in self._extra_params]
        if extra:
            self._names[self._target_index] = f"target {target.id}"
        self._check_start()

        self._sensors = np.arange(n_rob, dtype=np.int64)
        self._vel = np.zeros((n_rob, 2), np.float64)
        self._vw_max = np.array([body.v_max_mps, body.w_max_radps])
        self._dvw_max = np.array([body.accel_mps2, body.alpha_radps2]) * self.dt_s
        self._stalled = np.zeros(n, dtype=bool)
        self._last_hit = np.full(n, HIT_NONE, np.int64)
        self._target_held_by = ""  # the searcher that held the target up in the last tick, if any
        self._odom = pose[:n_rob].copy()
        self._odom_err = np.zeros((n_rob, 3), np.float64)
        if body.odom == "odom":
            e = np.asarray(body.odom_error, np.float64)
            self._odom_err = rng_odom.uniform(-0.5, 0.5, (n_rob, 3)) * e[None, :]
        self._mover = (
            TargetMover(grid, self._clear_lb, target, self.dt_s, rng_target) if self._has_target else None
        )
        rngs = rng_target.spawn(len(extra)) if extra else []
        self._extra_movers = [
            TargetMover(grid, self._clear_lb, tp, self.dt_s, r)
            for tp, r in zip(self._extra_params, rngs, strict=True)
        ]
        self._extra_held_by = [""] * len(extra)
        self._seen_by: list[list[str]] = [[] for _ in range(1 + len(extra))]  # per target, at the last sense

    def _check_start(self) -> None:
        b = self._bodies
        g = self.grid
        for i in range(b.pose.shape[0]):
            x, y, th = b.pose[i]
            if footprint_hits_grid(
                blocked=self._blocked,
                cell_m=g.cell_m,
                origin_x_m=g.origin_x_m,
                origin_y_m=g.origin_y_m,
                kind=b.kind[i],
                offset_m=b.offset_m[i],
                half_length_m=b.half_length_m[i],
                half_width_m=b.half_width_m[i],
                x_m=x,
                y_m=y,
                theta_rad=th,
            ):
                raise StartError(
                    f"{self._names[i]} starts at ({x:.3f}, {y:.3f}) with its body overlapping a wall or off the map",
                    i,
                )
            for j in range(i):
                if footprints_overlap(
                    kind_a=b.kind[i],
                    offset_a_m=b.offset_m[i],
                    half_length_a_m=b.half_length_m[i],
                    half_width_a_m=b.half_width_m[i],
                    x_a_m=x,
                    y_a_m=y,
                    theta_a_rad=th,
                    kind_b=b.kind[j],
                    offset_b_m=b.offset_m[j],
                    half_length_b_m=b.half_length_m[j],
                    half_width_b_m=b.half_width_m[j],
                    x_b_m=b.pose[j, 0],
                    y_b_m=b.pose[j, 1],
                    theta_b_rad=b.pose[j, 2],
                ):
                    raise StartError(
                        f"{self._names[i]} and {self._names[j]} start with their bodies overlapping", i
                    )

    # -- sensing ----------------------------------------------------------------------------------

    def sense(self) -> list[RobotSense]:
        """Every robot's odometry, laser scan and fiducial detections at the current tick."""
        ranges, fids = observe(
            self.grid,
            self._sensors,
            self._target_index,
            self.target_params.fiducial_id,
            self._bodies,
            self.laser,
            self.fiducial,
            self._rng_laser,
            self._rng_fid,
        )
        odom = self._bodies.pose if self.body.odom == "gps" else self._odom
        extra = self._extra_readings()
        self._seen_by = [
            [rid for rid, r in zip(self.robot_ids, row, strict=True) if r is not None]
            for row in [fids, *extra]
        ]
        out = []
        for i, rid in enumerate(self.robot_ids):
            f = fids[i]
            more = tuple(FiducialReading(*x) for x in (r[i] for r in extra) if x is not None)
            out.append(
                RobotSense(
                    robot_id=rid,
                    odom=Pose(float(odom[i, 0]), float(odom[i, 1]), float(odom[i, 2])),
                    ranges_m=ranges[i],
                    angle_min_rad=self.laser.angle_min_rad,
                    angle_increment_rad=self.laser.angle_increment_rad,
                    fiducials=(() if f is None else (FiducialReading(*f),)) + more,
                    stalled=bool(self._stalled[i]),
                )
            )
        return out

    def _extra_readings(self) -> list[list[tuple[int, float, float, float] | None]]:
        """Per extra target, per robot, its fiducial reading (id, range, bearing, heading) or None: the
        finder's rule of :func:`simserver.sensors.observe`, one ray per robot and target."""
        out: list[list[tuple[int, float, float, float] | None]] = []
        fid = self.fiducial
        pose = self._bodies.pose
        for t, tp in zip(self._extra_index, self._extra_params, strict=True):
            seen = sees(
                self.grid,
                self._sensors,
                np.full(self._sensors.size, t, np.int64),
                self._bodies,
                fid.range_max_m,
                fid.fov_rad,
            )
            row: list[tuple[int, float, float, float] | None] = []
            for i in range(self._sensors.size):
                if not seen[i]:
                    row.append(None)
                    continue
                dx, dy = pose[t, 0] - pose[i, 0], pose[t, 1] - pose[i, 1]
                r = math.hypot(dx, dy)
                b = float(wrap_angle_rad(pm.atan2(dy, dx) - pose[i, 2]))
                h = float(wrap_angle_rad(pose[t, 2] - pose[i, 2]))
                row.append(
                    _reading(tp.fiducial_id if r < fid.range_max_id_m else -1, r, b, h, fid, self._rng_fid)
                )
            out.append(row)
        return out

    # -- dynamics ---------------------------------------------------------------------------------

    def hold_still(self, robot_id: str) -> None:
        """Stop ``robot_id``'s body at once (zero velocity); with no more commands it stays where it is,
        an obstacle to the others (a robot lost to a dead controller, paper section 6.3)."""
        self._vel[self._index[robot_id]] = 0.0

    def step(self, commands: Mapping[str, tuple[float, float]]) -> list[str]:
        """Apply each robot's (v_mps, w_radps), move the target, advance one ``dt_s``; return log lines."""
        events: list[str] = []

        def stamp() -> str:  # formatted only for a tick that has something to say
            return f"t={self.time_ns / 1e9:.3f}s tick {self.tick}"

        body = self.body
        n_rob = len(self.robot_ids)
        cmd = np.zeros((n_rob, 2), np.float64)
        for rid, vw in commands.items():
            k = self._index.get(rid)
            if k is None:
                events.append(f"{stamp()}: command for unknown robot {rid!r} ignored")
                continue
            try:
                v_cmd, w_cmd = float(vw[0]), float(vw[1])
            except (TypeError, ValueError, IndexError):
                events.append(f"{stamp()}: robot {rid}: command {vw!r} is not a (v, w) pair; holding still")
                continue
            if not (math.isfinite(v_cmd) and math.isfinite(w_cmd)):
                events.append(
                    f"{stamp()}: robot {rid}: command ({v_cmd}, {w_cmd}) is not finite; holding still"
                )
                continue
            cmd[k] = (v_cmd, w_cmd)
        # velocity bounds, then acceleration bounds (Stage's velocity_bounds / acceleration_bounds)
        vel = self._vel
        bound_velocities(cmd, vel, self._vw_max, self._dvw_max)

        b = self._bodies
        n = b.pose.shape[0]
        v_all = np.zeros(n, np.float64)
        w_all = np.zeros(n, np.float64)
        v_all[:n_rob] = vel[:, 0]
        w_all[:n_rob] = vel[:, 1]
        t = self._target_index
        if self._mover is not None:
            seen_xy = self._seen_by_target() if self.target_params.behaviour == "evade" else np.zeros((0, 2))
            tp = b.pose[t]
            v_all[t], w_all[t] = self._mover.command(
                (float(tp[0]), float(tp[1]), float(tp[2])), self.time_ns / 1e9, seen_xy, b.pose[:n_rob, :2]
            )
        for k, mover in zip(self._extra_index, self._extra_movers, strict=True):
            evade = mover.params.behaviour == "evade"
            seen_xy = self._seen_by_target(k) if evade else np.zeros((0, 2))
            tp = b.pose[k]
            v_all[k], w_all[k] = mover.command(
                (float(tp[0]), float(tp[1]), float(tp[2])), self.time_ns / 1e9, seen_xy, b.pose[:n_rob, :2]
            )

        hit, frac = move_bodies(walls=self._walls, bodies=b.as_tuple(), v=v_all, w=w_all, dt_s=self.dt_s)
        b.pose[:, 2] = wrap_angle_rad(b.pose[:, 2])

        stalled = self._stalled
        for j, h in enumerate(hit.tolist()):
            if h == HIT_NONE and not stalled[j]:
                continue
            if h != HIT_NONE and h != self._last_hit[j]:
                what = "a wall" if h == HIT_WALL else self._names[h]
                verb = "stalled against" if h == HIT_WALL else "collided with"
                events.append(
                    f"{stamp()}: {self._names[j]} {verb} {what} at ({b.pose[j, 0]:.2f}, {b.pose[j, 1]:.2f})"
                )
            stalled[j] = h != HIT_NONE
            if h != HIT_NONE and j < n_rob:
                vel[j] = 0.0  # a stalled robot stops
        self._last_hit = hit
        if self._mover is not None:
            self._mover.after_move(bool(self._stalled[t]))
            h = int(hit[t])
            held = h if 0 <= h < n_rob else self._mover.held_by
            self._target_held_by = self.robot_ids[held] if held >= 0 else ""
        for j, (k, mover) in enumerate(zip(self._extra_index, self._extra_movers, strict=True)):
            mover.after_move(bool(self._stalled[k]))
            h = int(hit[k])
            held = h if 0 <= h < n_rob else mover.held_by
            self._extra_held_by[j] = self.robot_ids[held] if held >= 0 else ""
        if body.odom == "odom" and n_rob:
            self._integrate_odom(frac[:n_rob], v_all[:n_rob], w_all[:n_rob])

        self.tick += 1
        self.time_ns = self.tick * self.dt_ns
        return events

    def _integrate_odom(
        self, frac: NDArray[np.float64], v: NDArray[np.float64], w: NDArray[np.float64]
    ) -> None:
        # Stage's ModelPosition::Update (LOCALIZATION_ODOM): heading first, then x along the new heading
        err = self._odom_err
        ds = v * frac * self.dt_s * (1.0 + err[:, 0])
        dth = w * frac * self.dt_s * (1.0 + err[:, 2])
        o = self._odom
        o[:, 2] = wrap_angle_rad(o[:, 2] + dth)
        sin_th, cos_th = pm.sincos_array(o[:, 2])
        o[:, 0] += ds * cos_th
        o[:, 1] += ds * sin_th

    def _seen_by_target(self, index: int | None = None) -> NDArray[np.float64]:
        """Centres of the searchers the target (body ``index``, default the first) sees (all round, within
        sight range, unoccluded)."""
        n_rob = len(self.robot_ids)
        if n_rob == 0:
            return np.zeros((0, 2))
        t = self._target_index if index is None else index
        reach = self.target_params.sight_range_m
        if index is not None and index != self._target_index:
            reach = self._extra_params[self._extra_index.index(index)].sight_range_m
        observer = np.full(n_rob, t, np.int64)
        seen = sees(self.grid, observer, self._sensors, self._bodies, reach, 2 * math.pi)
        return self._bodies.pose[:n_rob][seen, :2].copy()

    # -- ground truth -----------------------------------------------------------------------------

    def truth(self) -> tuple[dict[str, Pose], Pose | None]:
        """True poses of every robot and of the target (None when there is none)."""
        p = self._bodies.pose
        robots = {
            rid: Pose(float(p[i, 0]), float(p[i, 1]), float(p[i, 2])) for i, rid in enumerate(self.robot_ids)
        }
        target = None
        if self._has_target:
            t = self._target_index
            target = Pose(float(p[t, 0]), float(p[t, 1]), float(p[t, 2]))
        return robots, target

    def targets(self) -> list[tuple[str, int, Pose, str, list[str]]]:
        """Several intruders: every target as (id, fiducial id, true pose, who held it up last tick, the
        robots whose finder detected it at the last :meth:`sense`), the first one first; empty in a
        one-target world (its target is :meth:`truth`'s)."""
        if not self._extra_index:
            return []
        p = self._bodies.pose
        params = [self.target_params, *self._extra_params]
        held = [self._target_held_by, *self._extra_held_by]
        out = []
        for j, k in enumerate([self._target_index, *self._extra_index]):
            pose = Pose(float(p[k, 0]), float(p[k, 1]), float(p[k, 2]))
            out.append((params[j].id, params[j].fiducial_id, pose, held[j], list(self._seen_by[j])))
        return out

    def target_status(self) -> TargetStatus | None:
        """The target's current goal and counters (None when there is no target)."""
        if self._mover is None:
            return None
        m = self._mover
        return TargetStatus(
            m.goal_xy,
            m.goals_set,
            m.goals_reached,
            bool(self._stalled[self._target_index]),
            self._target_held_by,
        )

    def velocities(self) -> dict[str, tuple[float, float]]:
        """The (v, w) each robot moved with over the last tick (zero after a stall)."""
        return {rid: (float(self._vel[i, 0]), float(self._vel[i, 1])) for i, rid in enumerate(self.robot_ids)}


def random_poses(
    grid: Grid,
    free_mask: NDArray[np.bool_] | None,
    n: int,
    clearance_m: float,
    rng: np.random.Generator,
    avoid: Sequence[Pose] = (),
) -> list[Pose]:
    """``n`` random poses in reachable free space, each at least ``clearance_m`` from every wall and at
    least ``2 * clearance_m`` from each other and from the ``avoid`` poses.

    With ``clearance_m`` at least the largest body's circumscribed radius (a Pioneer:
    ``BodyParams().radius_m``, 0.361 m) bodies placed there neither touch a wall nor each other. The
    poses lie in one 4-connected region of the cells with that clearance (so a body of that radius can
    drive between them): the one holding the first ``avoid`` pose that lies in it, else the largest.
    ``free_mask`` (bool[rows, cols], e.g. the free space connected to the searchers) restricts the cells
    further; None allows every free cell. Headings are uniform. ``ValueError`` if they do not fit.
    """
    if isinstance(n, bool) or not isinstance(n, int) or n < 0:
        raise ValueError(f"n must be an int >= 0 (got {n!r})")
    if not (math.isfinite(clearance_m) and clearance_m >= 0):
        raise ValueError(f"clearance_m must be >= 0 (got {clearance_m!r})")
    blocked = np.ascontiguousarray(grid.blocked, dtype=bool)
    ok = clearance_lower_bound(distance_transform_m(blocked, grid.cell_m), grid.cell_m) >= clearance_m
    ok &= ~blocked
    if free_mask is not None:
        free_mask = np.asarray(free_mask, dtype=bool)
        if free_mask.shape != blocked.shape:
            raise ValueError(f"free_mask must have the grid's shape {blocked.shape} (got {free_mask.shape})")
        ok &= free_mask
    if n == 0:
        return []
    if not ok.any():
        raise ValueError(f"no free cell has {clearance_m} m clearance; lower clearance_m")
    region = None
    for p in avoid:
        r, c = grid.cell_of(p.x_m, p.y_m)
        r, c = int(r), int(c)
        if 0 <= r < grid.rows and 0 <= c < grid.cols and ok[r, c]:
            region = reachable(~ok, [(r, c)])
            break
    if region is None:
        region = _largest_region(ok)
    cells = np.argwhere(region)
    placed = [(p.x_m, p.y_m) for p in avoid]
    out: list[Pose] = []
    min_d2 = (2.0 * clearance_m) * (2.0 * clearance_m)
    for _ in range(200 * n + 1000):
        if len(out) == n:
            break
        r, c = cells[rng.integers(cells.shape[0])]
        x = grid.origin_x_m + (c + rng.uniform()) * grid.cell_m
        y = grid.origin_y_m + (r + rng.uniform()) * grid.cell_m
        if any((x - px) * (x - px) + (y - py) * (y - py) < min_d2 for px, py in placed):
            continue
        th = rng.uniform(-math.pi, math.pi)
        placed.append((x, y))
        out.append(Pose(float(x), float(y), float(th)))
    if len(out) < n:
        raise ValueError(
            f"could not place {n} poses {2 * clearance_m} m apart in the free space; fewer or smaller"
        )
    return out


def _largest_region(ok: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """The largest 4-connected region of ``ok`` (ties: the lowest label, i.e. first in row-major order)."""
    labels, count = label_regions(ok)
    sizes = np.bincount(labels.ravel(), minlength=count + 1)
    sizes[0] = 0
    return labels == int(np.argmax(sizes))


def warm_up(world: World, ticks: int = 3) -> None:
    """Compile (or load from numba's cache) every kernel a run of ``world`` calls, before its tick 0.

    numba compiles a kernel for the exact types of its arguments on the first call that uses them, so
    the surest warm-up is the real thing: a copy of ``world`` (its map, bodies, sensors, target
    behaviour, noise and odometry settings; its random generators copied too, so ``world`` itself is
    left exactly as it was) senses and steps ``ticks`` times, every robot driving forward and turning.
    """
    twin = copy.deepcopy(world)
    for _ in range(ticks):
        twin.sense()
        twin.step(dict.fromkeys(twin.robot_ids, (0.3, 0.3)))
    if twin.robot_ids and twin._has_target:
        # the target's sight (``sees``: a ray cast and a bodies pass called from Python) runs only once
        # a searcher is in its range, and no other call compiles those two for it: look once all round
        g = twin.grid
        reach_m = float(g.rows + g.cols) * float(g.cell_m)
        sees(g, np.array([twin._target_index]), np.array([0]), twin._bodies, reach_m, 2 * math.pi)
        # and its test for a searcher in its way, which runs only while it drives
        nearest_ahead(np.ascontiguousarray(twin._bodies.pose[:1, :2]), 0.0, 0.0, 1.0, 0.0, 1.0, 1.0, 1.0)
