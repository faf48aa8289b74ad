"""Fair random starts of the target: a trial begins with a search, not with a sighting.

The paper places the intruder at a random start (sections 5.3 and 5.4) and times how long the searchers
take to find it. A start drawn next to a searcher, or in its view, makes that time zero by luck. With
``target.min_start_distance_m`` > 0 the target's random start is drawn again until

- no searcher could see it at t = 0 by the simulator's own fiducial finder model, whichever way it
  turns (:func:`simserver.sensors.sees` with a full circle of view: centre within ``range_max_m``, the
  ray from the sensor reaching the target before any wall; a start a searcher sees by turning on the
  spot is found in the first second), each searcher judged alone, so that whether
  another robot's body is in the way (a robot that a smaller team does not run) cannot matter; and
- its map distance (4-connected flood fill, section 3.1, :func:`fleet.grid.flood_fill` on the
  simulator's native grid, steps times the cell size) from every searcher's start is at least
  ``min_start_distance_m``; a searcher that cannot reach it at all counts as far enough.

The searchers it is judged against are the config's whole roster (``FleetConfig.roster``: every robot
listed, also when ``sim.team_size`` runs only the first k), so trial i (one seed) has the same target
start in every team size, as section 5.4's comparison of one to four robots needs.

The distance condition holds for a whole native cell at once, so the draw is uniform over the cells that
meet it (the random start's clearance region, as :func:`simserver.world.random_poses`), a point uniform
in the cell and a uniform heading: the same distribution as drawing anywhere and redrawing until the
condition holds, without thousands of futile draws. Only the view condition (and the spacing from the
robots' bodies) is redrawn, at most ``FAIR_START_DRAWS`` times, then ``ValueError``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from fleet.grid import Grid, flood_fill, reachable
from fleet.maps import start_cells
from simserver.geometry import DISC, RECT
from simserver.params import BodyParams, FiducialParams
from simserver.sensors import BodyArrays, sees

FAIR_START_DRAWS = 1000  # redraws of a start in some searcher's view before giving up
TURN_ON_THE_SPOT_FOV_RAD = 2.0 * math.pi  # the view judged: every bearing, the finder's range and walls


def far_cells(
    grid: Grid, sources_xy: Sequence[tuple[float, float]], min_distance_m: float
) -> NDArray[np.bool_]:
    """bool[rows, cols]: free cells whose map distance from every source is at least ``min_distance_m``
    (or which a source cannot reach). A source must lie in a free cell (``ValueError`` otherwise)."""
    blocked = np.ascontiguousarray(grid.blocked, dtype=bool)
    ok = ~blocked
    for x, y in sources_xy:
        r, c = grid.cell_of(x, y)
        fill = flood_fill(blocked, (int(r), int(c)))
        ok &= (fill < 0) | (fill.astype(np.float64) * grid.cell_m >= min_distance_m - 1e-9)
    return ok


def fair_start_cells(
    grid: Grid, clearance_m: float, robots_xy: Sequence[tuple[float, float]], min_distance_m: float
) -> NDArray[np.bool_]:
    """The cells a fair target start is drawn in: the random start's cells with ``clearance_m`` of room
    (:func:`fleet.maps.start_cells`), in the connected region of the first robot that stands in one (as
    :func:`simserver.world.random_poses`), at least ``min_distance_m`` of map distance from every robot."""
    ok = start_cells(grid, clearance_m)
    region = None
    for x, y in robots_xy:
        r, c = grid.cell_of(x, y)
        r, c = int(r), int(c)
        if 0 <= r < grid.rows and 0 <= c < grid.cols and ok[r, c]:
            region = reachable(~ok, [(r, c)])
            break
    if region is None:
        from simserver.world import _largest_region  # the same tie rule as random_poses

        region = _largest_region(ok)
    return np.asarray(region & far_cells(grid, robots_xy, min_distance_m), dtype=bool)


def seen_by_any(
    grid: Grid,
    robots_xyt: Sequence[tuple[float, float, float]],
    target_xy: tuple[float, float],
    body: BodyParams,
    target_radius_m: float,
    fiducial: FiducialParams,
) -> bool:
    """Whether any of the robots (Pioneer bodies at ``robots_xyt``) would detect a target disc at
    ``target_xy`` with its fiducial finder, each robot alone with the target (walls occlude)."""
    for x, y, th in robots_xyt:
        pose = np.array([[x, y, th], [target_xy[0], target_xy[1], 0.0]], np.float64)
        bodies = BodyArrays(
            pose,
            np.array([RECT, DISC], np.int64),
            np.array([body.offset_x_m, 0.0]),
            np.array([body.half_length_m, target_radius_m]),
            np.array([body.half_width_m, target_radius_m]),
            np.array([body.radius_m, target_radius_m]),
            np.ones(2, dtype=bool),
        )
        obs = np.array([0], np.int64)
        tgt = np.array([1], np.int64)
        # in view whichever way the searcher turns: a start it sees by turning on the spot is found in
        # the first second (a 120-degree finder turned to a target 8 m off in B1's seed 2, at 1.2 s)
        if bool(sees(grid, obs, tgt, bodies, fiducial.range_max_m, TURN_ON_THE_SPOT_FOV_RAD)[0]):
            return True
    return False


def fair_target_start(
    grid: Grid,
    robots_xyt: Sequence[tuple[float, float, float]],
    clearance_m: float,
    min_distance_m: float,
    body: BodyParams,
    target_radius_m: float,
    fiducial: FiducialParams,
    rng: np.random.Generator,
    draws: int = FAIR_START_DRAWS,
) -> tuple[float, float, float]:
    """A fair target start ``(x_m, y_m, theta_rad)`` (see the module docstring), at least
    ``2 * clearance_m`` from every robot's centre; ``ValueError`` with the reason if there is none."""
    xy = [(x, y) for x, y, _ in robots_xyt]
    cells = np.argwhere(fair_start_cells(grid, clearance_m, xy, min_distance_m))
    if cells.shape[0] == 0:
        raise ValueError(
            f"no free cell with {clearance_m:g} m clearance is {min_distance_m:g} m of map distance from "
            f"every robot's start; lower target.min_start_distance_m or move the robots' starts"
        )
    min_d2 = (2.0 * clearance_m) * (2.0 * clearance_m)
    for _ in range(draws):
        r, c = cells[rng.integers(cells.shape[0])]
        x = grid.origin_x_m + (c + rng.uniform()) * grid.cell_m
        y = grid.origin_y_m + (r + rng.uniform()) * grid.cell_m
        th = rng.uniform(-math.pi, math.pi)
        if any((x - px) * (x - px) + (y - py) * (y - py) < min_d2 for px, py in xy):
            continue
        if seen_by_any(grid, robots_xyt, (float(x), float(y)), body, target_radius_m, fiducial):
            continue
        return float(x), float(y), float(th)
    raise ValueError(
        f"no fair target start in {draws} draws: every start {min_distance_m:g} m of map distance from the "
        "robots was in a searcher's view; lower target.min_start_distance_m or move the robots' starts"
    )
