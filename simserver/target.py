"""The target's behaviours: the paper's intruder, an evader, scripted and absent targets.

Paper section 5.3: "From a random start position, the intruder chooses a random location on the map
as a goal point and heads toward that location while avoiding obstacles ... After a fixed interval of
time, a new goal location is selected." (5.4: it moves at 0.3 m/s.) Here:

- Planning grid: the native map eroded by the target's radius plus a clearance (a native cell is free
  only if every point in it is at least ``radius_m + clearance_m`` from every wall square), reduced to
  cells of about ``plan_cell_m`` with fleet.maps.downsample (a coarse cell is blocked if any native cell
  in it is). Any point of a free planning cell is therefore at least that far from the walls, and so
  is every point of a segment that :func:`fleet.grid.line_of_sight` passes on the planning grid.
- Goal and path: the goal is a uniformly random planning cell of the region the target stands in
  (fleet.grid.reachable); a flood fill from the goal (fleet.grid.flood_fill, the paper's section 3.1
  BFS) is descended from the target's cell. Following it, the target heads for the farthest path point
  (up to ``_LOOKAHEAD_M`` ahead) in line of sight on the planning grid, so it cuts the BFS staircase
  into straight runs that keep the clearance; pushed off its path (by a robot), it descends the same
  fill again from where it stands.
- A new goal on arrival (within ``goal_tolerance_m``), after ``goal_interval_s``, or after being held
  up by a body for ``stuck_s``.
- Searchers are obstacles to it, as Stage's robots were to the paper's intruder driving with VFH: it
  does not drive into a searcher whose centre is within ``avoid_m`` and in the lane its body would
  sweep on this leg: ahead of it, and less than ``radius_m`` + ``searcher_reach_m`` (the Pioneer's
  half-diagonal) + ``clearance_m`` (0.62 m) from the segment to its aim point (it stops and may
  turn). A searcher it passes abeam does not hold it, which a cone ahead would not ensure: the path
  round a searcher's disc can keep that searcher just inside a cone's edge for many seconds. Once held
  up for ``stuck_s`` (pushed against a body or waiting for one ahead) it plans a new random goal with
  every searcher's own side of a disc of ``avoid_m``, and the whole of a disc of the lane width,
  blocked (:meth:`TargetMover._blocked_around`), so it turns away and goes round or back instead of
  pressing on (when the discs leave it nowhere to go, it plans without them). ``held_by`` names the
  searcher that held it up this tick.
- Evade: while it sees searchers, every ``replan_interval_s`` its goal becomes the cell within
  ``evade_horizon_m`` of its own map distance that maximises the map distance from the nearest seen
  searcher (ties: the nearest such cell), i.e. it runs away along free space, around corners.
- Waypoints: turn on the spot to face the next waypoint, then straight to it, landing on it exactly
  (the speed is capped at the remaining distance per tick); with ``waypoints_loop`` it starts over,
  else it stops at the last. Scripted motion is exact, for demos and hand-computed tests.

Motion is a unicycle: turn towards the aim point at up to ``w_max_radps``, drive at
``speed_mps * cos(heading error)`` when the error is under 45 degrees (waypoints: once aligned), else
turn on the spot. The world
moves the disc with the same exact, non-tunnelling collision test as the robots (simserver.geometry),
so the planner's clearance is a preference and the collision test the guarantee.
"""

from __future__ import annotations

import dataclasses
import math

import numba
import numpy as np
from numpy.typing import NDArray

from fleet import portable_math as pm
from fleet.grid import Grid, flood_fill, line_of_sight_unchecked, reachable, wrap_angle_rad
from fleet.maps import downsample
from simserver.params import TargetParams

_LOOKAHEAD_M = 3.0
_MAX_AIM_ERROR_RAD = math.radians(45.0)
_WAYPOINT_TOL_M = 1e-3
_WAYPOINT_ALIGN_RAD = 1e-6


@numba.njit(cache=True)
def _descend(dist: NDArray[np.int32], r: int, c: int) -> NDArray[np.int64]:
    """Cells from (r, c) down the BFS field to its source (value 0), 4-connected, as int64[K, 2]."""
    rows, _cols = dist.shape
    d = dist[r, c]
    out = np.empty((d + 1, 2), np.int64)
    out[0, 0] = r
    out[0, 1] = c
    for k in range(1, d + 1):
        want = d - k
        if r + 1 < rows and dist[r + 1, c] == want:
            r += 1
        elif r > 0 and dist[r - 1, c] == want:
            r -= 1
        elif c > 0 and dist[r, c - 1] == want:
            c -= 1
        else:
            c += 1
        out[k, 0] = r
        out[k, 1] = c
    return out


def planning_grid(grid: Grid, clear_lb_m: NDArray[np.float64], need_m: float, plan_cell_m: float) -> Grid:
    """The target's planning grid: native cells closer than ``need_m`` to a wall blocked, then reduced to
    an integer multiple of the native cell near ``plan_cell_m`` (any blocked native cell blocks)."""
    eroded = Grid(~(clear_lb_m >= need_m), grid.cell_m, grid.origin_x_m, grid.origin_y_m)
    factor = max(1, round(plan_cell_m / grid.cell_m))
    if factor == 1:
        return eroded
    return downsample(eroded, factor * grid.cell_m)


class TargetMover:
    """Decides the target's (v, w) each tick. Pure: the world owns the pose and moves the body."""

    def __init__(
        self,
        grid: Grid,
        clear_lb_m: NDArray[np.float64],
        params: TargetParams,
        dt_s: float,
        rng: np.random.Generator,
    ) -> None:
        self.params = params
        self.dt_s = float(dt_s)
        self._rng = rng
        self.goals_set = 0
        self.goals_reached = 0
        self.goal_xy: tuple[float, float] | None = None
        self._path = np.zeros((0, 2), np.float64)
        self._aim = 0
        self._goal_time_s = 0.0
        self._stuck_s = 0.0
        self._blocked = False
        self._held = False  # waiting for a searcher ahead this tick
        self.held_by = -1  # index (into the bodies passed to command) of the searcher ahead, else -1
        self._last_replan_s = -math.inf
        self._wp_index = 0
        self._fill: NDArray[np.int32] | None = None
        self._region: NDArray[np.bool_] | None = None
        self._region_cells = np.zeros(0, np.int64)
        # a searcher's centre nearer the target's path than this is in its way (``command``)
        self._lane_m = params.radius_m + params.searcher_reach_m + params.clearance_m
        self.plan: Grid | None = None
        self._route: Grid | None = None  # what the current path was planned over (plan, or plan + discs)
        if params.behaviour in ("wander", "evade"):
            self.plan = planning_grid(
                grid, clear_lb_m, params.radius_m + params.clearance_m, params.plan_cell_m
            )
            self._free_rc = np.argwhere(~self.plan.blocked)
            if self._free_rc.size == 0:
                raise ValueError(
                    f"the map has no room for the target: no point is {params.radius_m + params.clearance_m} m "
                    "from every wall (TargetParams.radius_m + clearance_m)"
                )

    # -- planning ---------------------------------------------------------------------------------

    def _plan_cell(self, x_m: float, y_m: float) -> tuple[int, int]:
        """The target's planning cell, or the nearest free one if the target stands in a blocked one."""
        assert self.plan is not None
        r, c = self.plan.cell_of(x_m, y_m)
        r, c = int(r), int(c)
        if bool(self.plan.inside(np.array(r), np.array(c))) and not self.plan.blocked[r, c]:
            return r, c
        d2 = (self._free_rc[:, 0] - r) ** 2 + (self._free_rc[:, 1] - c) ** 2
        k = int(np.argmin(d2))
        return int(self._free_rc[k, 0]), int(self._free_rc[k, 1])

    def _set_path(self, cells: NDArray[np.int64]) -> None:
        assert self.plan is not None
        x, y = self.plan.center_of(cells[:, 0], cells[:, 1])
        self._path = np.stack([x, y], axis=1)
        self._aim = 0

    def _go_to(
        self,
        goal_rc: tuple[int, int],
        start_rc: tuple[int, int],
        t_s: float,
        blocked: NDArray[np.bool_] | None = None,
    ) -> None:
        """Flood fill from the goal (section 3.1) over ``blocked`` (the planning grid's own by default)
        and descend it from the target's cell."""
        assert self.plan is not None
        self._route = self.plan if blocked is None else dataclasses.replace(self.plan, blocked=blocked)
        self._fill = flood_fill(self._route.blocked, goal_rc)
        self._set_path(_descend(self._fill, start_rc[0], start_rc[1]))
        self.goal_xy = (float(self._path[-1, 0]), float(self._path[-1, 1]))
        self.goals_set += 1
        self._goal_time_s = t_s
        self._stuck_s = 0.0

    def _new_random_goal(
        self, x_m: float, y_m: float, t_s: float, around: NDArray[np.float64] | None = None
    ) -> None:
        """A goal uniformly among the planning cells the target can reach; with ``around`` (searchers'
        centres), a disc of ``avoid_m`` around each (its side of it: :meth:`_blocked_around`) is blocked
        for this plan, unless that leaves the target no cell to go to."""
        assert self.plan is not None
        start = self._plan_cell(x_m, y_m)
        if around is not None and len(around):
            blocked = self._blocked_around(around, x_m, y_m)
            blocked[start] = False
            region = reachable(blocked, [start])
            region[start] = False
            cells = np.flatnonzero(region.ravel())
            if cells.size:
                goal = int(cells[self._rng.integers(cells.size)])
                self._go_to(divmod(goal, self.plan.cols), start, t_s, blocked)
                return
        if self._region is None or not self._region[start]:
            self._region = reachable(self.plan.blocked, [start])
            self._region_cells = np.flatnonzero(self._region.ravel())
        goal = int(self._region_cells[self._rng.integers(self._region_cells.size)])
        self._go_to(divmod(goal, self.plan.cols), start, t_s)

    def _blocked_around(self, centres: NDArray[np.float64], x_m: float, y_m: float) -> NDArray[np.bool_]:
        """The planning grid's blocked cells, and every cell within ``avoid_m`` of one of ``centres`` that
        is nearer that searcher than the target at (x_m, y_m): a searcher closer than ``avoid_m`` blocks
        its own side, never the cells round the target, so the target always has a way to back off.
        Every cell within the lane width (0.62 m) of a searcher is blocked too, whichever side: a path
        that squeezes past nearer than that is one the target would be held on (in a 1 m door, say,
        with a searcher beside the door's far side)."""
        assert self.plan is not None
        plan = self.plan
        blocked = plan.blocked.copy()
        reach = math.ceil(self.params.avoid_m / plan.cell_m)
        for cx, cy in centres:
            r0, c0 = (int(v) for v in plan.cell_of(float(cx), float(cy)))
            rows = np.arange(max(0, r0 - reach), min(plan.rows, r0 + reach + 1))
            cols = np.arange(max(0, c0 - reach), min(plan.cols, c0 + reach + 1))
            if rows.size == 0 or cols.size == 0:
                continue
            rr, cc = np.meshgrid(rows, cols, indexing="ij")
            x, y = plan.center_of(rr, cc)
            d_searcher = np.hypot(x - cx, y - cy)
            near = (d_searcher <= self.params.avoid_m) & (d_searcher < np.hypot(x - x_m, y - y_m))
            # nor past it within the lane: any point of a free cell is then at least lane_m from it
            near |= d_searcher < self._lane_m + plan.cell_m * math.sqrt(0.5)
            blocked[rr[near], cc[near]] = True
        return blocked

    def _evade_goal(self, x_m: float, y_m: float, seen_xy: NDArray[np.float64], t_s: float) -> None:
        """The cell within the horizon (map distance from the target) farthest, by map distance, from the
        nearest seen searcher; ties go to the nearest such cell."""
        assert self.plan is not None
        start = self._plan_cell(x_m, y_m)
        dist = flood_fill(self.plan.blocked, start)
        unreachable = np.iinfo(np.int32).max
        away = np.full(dist.shape, unreachable, np.int64)
        for sx, sy in seen_xy:
            fill = flood_fill(self.plan.blocked, self._plan_cell(float(sx), float(sy)))
            away = np.minimum(away, np.where(fill >= 0, fill, unreachable))
        horizon = self.params.evade_horizon_m / self.plan.cell_m
        cand = np.flatnonzero(((dist >= 0) & (dist <= horizon)).ravel())
        score = away.ravel()[cand]
        best = cand[score == score.max()]
        goal = int(best[np.argmin(dist.ravel()[best])])
        self._go_to(divmod(goal, self.plan.cols), start, t_s)
        self._last_replan_s = t_s

    def _update_aim(self, x_m: float, y_m: float) -> None:
        """Aim at the farthest path point ahead in line of sight on the grid the path was planned over
        (with the searchers' discs when it plans round them: on the bare planning grid the line of sight
        cuts back through the searcher the path goes round, and the target is held again at once). If
        none is (the target was pushed off its path), descend the goal's fill again from where it stands."""
        assert self.plan is not None
        n = self._path.shape[0]
        ahead = int(_LOOKAHEAD_M / self.plan.cell_m)
        idx = np.arange(self._aim, min(n, self._aim + ahead + 1))
        ok = line_of_sight_unchecked(
            self._route or self.plan, x_m, y_m, self._path[idx, 0], self._path[idx, 1]
        )
        if ok.any():
            self._aim = int(idx[np.flatnonzero(ok)[-1]])
            return
        start = self._plan_cell(x_m, y_m)
        if self._fill is not None and self._fill[start] >= 0:
            self._set_path(_descend(self._fill, start[0], start[1]))

    # -- control ----------------------------------------------------------------------------------

    def command(
        self,
        pose: tuple[float, float, float],
        t_s: float,
        seen_xy: NDArray[np.float64],
        bodies_xy: NDArray[np.float64] | None = None,
    ) -> tuple[float, float]:
        """(v, w) for this tick from the target's true pose, the sim time, the searchers it sees (evade)
        and the centres of every searcher's body (``bodies_xy``: the obstacles it keeps out of)."""
        p = self.params
        x, y, th = pose
        self.held_by, self._held = -1, False
        if p.behaviour == "none":
            return 0.0, 0.0
        if p.behaviour == "waypoints":
            return self._waypoint_command(x, y, th)
        bodies = np.zeros((0, 2)) if bodies_xy is None else np.asarray(bodies_xy, np.float64)
        if p.behaviour == "evade" and len(seen_xy):
            # in sight of searchers: flee, re-planned every replan_interval_s, and nothing else
            if self.goal_xy is None or t_s - self._last_replan_s >= p.replan_interval_s - 1e-9:
                self._evade_goal(x, y, seen_xy, t_s)
        elif self.goal_xy is None:
            self._new_random_goal(x, y, t_s)
        else:
            gx, gy = self.goal_xy
            arrived = math.hypot(gx - x, gy - y) <= p.goal_tolerance_m
            if arrived:
                self.goals_reached += 1
            if self._stuck_s >= p.stuck_s:
                self._new_random_goal(x, y, t_s, bodies)  # held up: round the searchers, or back
            elif arrived or t_s - self._goal_time_s >= p.goal_interval_s - 1e-9:
                self._new_random_goal(x, y, t_s)
        ax, ay = self._path[self._aim]
        if self._blocked or math.hypot(ax - x, ay - y) < 0.5 * _LOOKAHEAD_M:
            self._update_aim(x, y)
            ax, ay = self._path[self._aim]
        v, w = self._steer(x, y, th, float(ax), float(ay))
        if len(bodies) and v > 0.0:
            # a searcher in the way of this leg (towards the aim point, after this tick's turn): no
            # driving into it; turning is free
            heading = th + w * self.dt_s
            leg_m = min(math.hypot(ax - x, ay - y), p.avoid_m)
            ahead = nearest_ahead(
                np.ascontiguousarray(bodies, dtype=np.float64),
                x,
                y,
                pm.cos(heading),
                pm.sin(heading),
                leg_m,
                p.avoid_m,
                self._lane_m,
            )
            if ahead >= 0:
                self.held_by = ahead
                self._held = True
                return 0.0, w
        return v, w

    def _steer(
        self, x: float, y: float, th: float, ax: float, ay: float, max_err_rad: float = _MAX_AIM_ERROR_RAD
    ) -> tuple[float, float]:
        p = self.params
        dist = math.hypot(ax - x, ay - y)
        if dist < 1e-9:
            return 0.0, 0.0
        err = wrap_angle_rad(pm.atan2(ay - y, ax - x) - th)
        w = max(-p.w_max_radps, min(p.w_max_radps, err / self.dt_s))
        if abs(err) >= max_err_rad:
            return 0.0, w
        v = min(p.speed_mps * pm.cos(err), dist / self.dt_s)
        return v, w

    def _waypoint_command(self, x: float, y: float, th: float) -> tuple[float, float]:
        wps = self.params.waypoints
        for _ in range(len(wps)):
            if self._wp_index >= len(wps):
                break
            wx, wy = wps[self._wp_index]
            if math.hypot(wx - x, wy - y) > _WAYPOINT_TOL_M:
                break
            self._wp_index += 1
            self.goals_reached += 1
            if self._wp_index == len(wps) and self.params.waypoints_loop:
                self._wp_index = 0
        if self._wp_index >= len(wps):
            self.goal_xy = None
            return 0.0, 0.0
        gx, gy = wps[self._wp_index]
        self.goal_xy = (float(gx), float(gy))
        return self._steer(x, y, th, float(gx), float(gy), _WAYPOINT_ALIGN_RAD)

    def after_move(self, blocked: bool) -> None:
        """Tell the mover whether its last move was cut short by an obstacle (waiting for a searcher
        ahead counts the same towards ``stuck_s``)."""
        self._stuck_s = self._stuck_s + self.dt_s if blocked or self._held else 0.0
        self._blocked = blocked


@numba.njit(cache=True)
def nearest_ahead(
    bodies_xy: NDArray[np.float64],
    x_m: float,
    y_m: float,
    cos_h: float,
    sin_h: float,
    leg_m: float,
    avoid_m: float,
    lane_m: float,
) -> int:
    """The nearest body (index; -1 for none) within ``avoid_m`` of (x_m, y_m), ahead along the heading
    (cos_h, sin_h), whose centre is within ``lane_m`` of the leg's segment (``leg_m`` long)."""
    best = -1
    best_m = math.inf
    for j in range(bodies_xy.shape[0]):
        dx = bodies_xy[j, 0] - x_m
        dy = bodies_xy[j, 1] - y_m
        along = dx * cos_h + dy * sin_h
        across = dy * cos_h - dx * sin_h
        beyond = along - leg_m
        off_leg = math.hypot(beyond if beyond > 0.0 else 0.0, across)  # centre to the leg's segment
        dist = math.hypot(dx, dy)
        if dist < avoid_m and along > 0.0 and off_leg < lane_m and dist < best_m:
            best = j
            best_m = dist
    return best
