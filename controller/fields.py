"""Step 5 of the brain: map distance and the direction field, paper sections 3.1 and 3.2.

A particle attracts the robot by how far the robot would have to *travel* to it, not by the straight
line, which may cross a wall (Figure 6). Section 3.1 computes this traversable distance Delta(i, j)
with a 4-connected queue-based flood fill from the robot's cell (``fleet.grid.flood_fill``): the robot's
cell gets 0, obstacles never get a value, every other cell the number of top/bottom/left/right steps
from the robot. Steps times the cell size are metres.

Section 3.2 takes each particle's force *direction* from the same fill: "we start from the cell where
the particle is located and we check its surrounding cells, the cell with the minimum value will be
selected. We continue ... until we reach a certain distance from the robot cell" (the lookahead circle
of Figure 7); the direction is from the robot to the cell reached. "The reason that we do not use
directly the vector from the robot to the particle, is that the vector may intersect the obstacles."
:meth:`MapField.entries` walks exactly that, and also stops as soon as the walk reaches a cell in plain
sight of the robot's cell (within ``sight_range_m``; a fan of rays cast once per fill decides): where
the straight vector does not intersect an obstacle it is used, so in a room the pull is the particle's
bearing and round a corner it aims at the corner, as a taut string would. One more rule the paper leaves
open: 4-connected shortest paths are many (every monotone
staircase between two cells has the same length), so among the neighbours one step nearer the walk
takes the one nearest to the robot in straight line. The staircase then hugs the straight line where
the space is open and follows the corridor where it is not. A second rule keeps the circle from
reaching through a wall: a cell counts as inside only if its map distance is also at most the
circle's radius times sqrt(2) (the longest 4-connected path to a point of the circle in the open), so
a cell just beyond a thin wall is not mistaken for a near one. Walks are memoised per fill (each cell's
entry is stored the first time a walk passes it), so once the paths from the cloud have merged a tick
costs a few table look-ups per particle.

(An entry for every cell could also be computed in the fill's own pass, by inheriting its BFS
parent's; that is also a shortest path, but the BFS tree makes its vertical moves first, so in an open
room every particle above the robot would pull straight up, whatever its bearing. Hence the walk here,
a loop over cells by nature, compiled with numba: :func:`descend_entries`.)

A fill depends only on its source cell, so :class:`FieldCache` keeps one per robot and recomputes it
only when that robot enters another cell (at 0.2 m/s on a 15 cm grid, about every seventh tick).
Teammates' fills (for eq. 6) are only read for distances, and may be kept a little longer: until the
teammate is more than ``BrainParams.teammate_fill_slack_steps`` steps from the fill's source, which
bounds the error of every distance read from it by that many steps (the triangle inequality). With
four robots, refilling on every cell change would put a fill in about every other tick.

A robot whose reported pose falls in a cell outside the reachable free space (odometry error, or a body
centred over a cell that the coarse grid marks blocked) is snapped to the nearest free cell.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numba
import numpy as np
from numpy.typing import NDArray

from fleet import portable_math as pm
from fleet.grid import Grid, cast_rays_unchecked, cell_center_m, cell_index, flood_fill


@dataclass(eq=False)
class MapField:
    """One flood fill from ``source_rc`` (steps per cell, -1 unreachable) and its direction walks.

    ``sight_grid`` (the fill's own blocked cells as a Grid) is ray cast, on the first walk, with
    ``sight_rays`` rays of ``sight_range_m`` from the source cell's centre: the cells in plain sight.
    """

    source_rc: tuple[int, int]
    cell_m: float
    lookahead_m: float
    dist_steps: NDArray[np.int32]
    sight_grid: Grid | None = None
    sight_range_m: float = 5.0
    sight_rays: int = 360
    _entry: NDArray[np.int32] | None = field(default=None, init=False, repr=False)
    _path: NDArray[np.int32] | None = field(default=None, init=False, repr=False)
    _rays: NDArray[np.float64] | None = field(default=None, init=False, repr=False)

    def distance_m(self, rows: NDArray[np.int64], cols: NDArray[np.int64]) -> NDArray[np.float64]:
        """Map distance Delta in metres at the cells; ``inf`` where unreachable or outside the grid
        (:func:`distances_at`)."""
        r = np.ascontiguousarray(rows, dtype=np.int64)
        c = np.ascontiguousarray(cols, dtype=np.int64)
        out = np.empty(r.shape, dtype=np.float64)
        distances_at(self.dist_steps, r.reshape(-1), c.reshape(-1), float(self.cell_m), out.reshape(-1))
        return out

    def entries(
        self, rows: NDArray[np.int64], cols: NDArray[np.int64]
    ) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        """The cells where the walks from (rows, cols) enter the lookahead circle; -1 where unreachable."""
        r = np.ascontiguousarray(rows, dtype=np.int64).reshape(-1)
        c = np.ascontiguousarray(cols, dtype=np.int64).reshape(-1)
        out_r = np.empty(r.size, dtype=np.int64)
        out_c = np.empty(r.size, dtype=np.int64)
        if self._entry is None or self._path is None or self._rays is None:
            # on first use only: teammates' fills are never walked
            self._entry = np.full(self.dist_steps.size, -1, dtype=np.int32)
            self._path = np.empty(self.dist_steps.size, dtype=np.int32)
            self._rays = self._cast_sight()
        radius = self.lookahead_m / self.cell_m
        max_steps = math.floor(radius * math.sqrt(2.0) + 1e-9)
        descend_entries(
            dist=self.dist_steps,
            entry=self._entry,
            cells_r=r,
            cells_c=c,
            source_r=self.source_rc[0],
            source_c=self.source_rc[1],
            lookahead2_cells=radius * radius,
            lookahead_steps=max_steps,
            sight_rays_cells=self._rays,
            ray0_rad=0.0,
            ray_step_rad=2.0 * math.pi / self._rays.size,
            sight_range_cells=self.sight_range_m / self.cell_m,
            path=self._path,
            out_r=out_r,
            out_c=out_c,
        )
        return out_r, out_c

    def _cast_sight(self) -> NDArray[np.float64]:
        """Ray ranges in grid units from the source cell's centre, a full circle; none without a grid."""
        if self.sight_grid is None or self.sight_range_m <= 0 or self.sight_rays < 2:
            return np.zeros(2)
        g = self.sight_grid
        x, y = g.center_of(*self.source_rc)
        angles = np.arange(self.sight_rays) * (2.0 * math.pi / self.sight_rays)
        return cast_rays_unchecked(g, float(x), float(y), angles, self.sight_range_m) / g.cell_m

    def directions(
        self, grid: Grid, x_m: float, y_m: float, rows: NDArray[np.int64], cols: NDArray[np.int64]
    ) -> NDArray[np.float64]:
        """(n, 2) unit vectors from the robot at (x_m, y_m) to the cells' entry cells (section 3.2).

        Zero vectors for unreachable cells and for an entry cell centred on the robot.
        """
        er, ec = self.entries(rows, cols)
        return unit_vectors_to_cells(
            rows=er,
            cols=ec,
            x_m=float(x_m),
            y_m=float(y_m),
            cell_m=grid.cell_m,
            origin_x_m=grid.origin_x_m,
            origin_y_m=grid.origin_y_m,
        )


class FieldCache:
    """Flood fills per robot, reused until the robot's cell changes (section 3.1; the brain's step 5).

    ``free`` is where the fill may go: the reachable free space.
    """

    def __init__(
        self,
        grid: Grid,
        free: NDArray[np.bool_],
        lookahead_m: float,
        sight_range_m: float = 5.0,
        sight_rays: int = 360,
    ) -> None:
        self.grid = grid
        self.blocked = np.ascontiguousarray(~free)
        self.sight_grid = Grid(self.blocked, grid.cell_m, grid.origin_x_m, grid.origin_y_m)
        self.lookahead_m = lookahead_m
        self.sight_range_m = sight_range_m
        self.sight_rays = sight_rays
        # nearest free cell of every cell, for snapping a robot's pose: built the first time a robot
        # stands in a cell outside the free space (rare), so scipy is imported only then
        self._near: tuple[NDArray[np.int64], NDArray[np.int64]] | None = None
        self._fields: dict[str, MapField] = {}
        self.fills = 0

    def source_cell(self, x_m: float, y_m: float) -> tuple[int, int]:
        """The free cell a robot at (x_m, y_m) fills from: its own, or the nearest free one."""
        g = self.grid
        r = min(max(cell_index(y_m, g.origin_y_m, g.cell_m), 0), g.rows - 1)
        c = min(max(cell_index(x_m, g.origin_x_m, g.cell_m), 0), g.cols - 1)
        if not self.blocked[r, c]:
            return r, c
        if self._near is None:
            import scipy.ndimage  # here, not at the top: its import costs every process 0.2 s of CPU

            _, idx = scipy.ndimage.distance_transform_edt(self.blocked, return_indices=True)
            self._near = (idx[0].astype(np.int64), idx[1].astype(np.int64))
        return int(self._near[0][r, c]), int(self._near[1][r, c])

    def get(self, key: str, x_m: float, y_m: float, slack_steps: int = 0) -> MapField:
        """The fill for robot ``key`` at (x_m, y_m), recomputed only if its source cell changed.

        With ``slack_steps > 0`` the fill is kept while the robot's cell is at most that many steps (map
        distance) from the fill's source: by the triangle inequality every distance read from it is then
        off by at most ``slack_steps`` steps. The brain allows this for teammates' fills only (their
        distances enter eq. 6; the robot's own fill also steers it and is always exact).
        """
        rc = self.source_cell(x_m, y_m)
        cached = self._fields.get(key)
        if cached is not None and (cached.source_rc == rc or 0 <= int(cached.dist_steps[rc]) <= slack_steps):
            return cached
        fld = MapField(
            rc,
            self.grid.cell_m,
            self.lookahead_m,
            flood_fill(self.blocked, rc),
            self.sight_grid if self.sight_range_m > 0 else None,
            self.sight_range_m,
            self.sight_rays,
        )
        self.fills += 1
        self._fields[key] = fld
        return fld

    def forget_except(self, keys: set[str]) -> None:
        """Drop the fills of robots no longer present (a teammate that went away)."""
        for k in [k for k in self._fields if k not in keys]:
            del self._fields[k]


# --------------------------------------------------------------------------------------------------
# The compiled loops of MapField


@numba.njit(cache=True)
def distances_at(
    dist: NDArray[np.int32],
    rows: NDArray[np.int64],
    cols: NDArray[np.int64],
    cell_m: float,
    out: NDArray[np.float64],
) -> None:
    """``out[k]``: the fill's steps at (rows[k], cols[k]) times ``cell_m``; ``inf`` where the fill has
    -1 (unreachable) or the cell is outside the grid."""
    n_rows, n_cols = dist.shape
    for k in range(rows.size):
        r = rows[k]
        c = cols[k]
        steps = dist[r, c] if 0 <= r < n_rows and 0 <= c < n_cols else -1
        out[k] = steps * cell_m if steps >= 0 else math.inf


@numba.njit(cache=True)
def _visible(
    r: int,
    c: int,
    x0_cells: float,
    y0_cells: float,
    ray0_rad: float,
    ray_step_rad: float,
    rays_cells: NDArray[np.float64],
    range_cells: float,
) -> bool:
    """Is cell (r, c)'s centre visible from (x0_cells, y0_cells) (grid units): nearer than both rays
    either side of its bearing, ray k at ``ray0_rad + k * ray_step_rad`` with range ``rays_cells[k]``."""
    dx = c + 0.5 - x0_cells
    dy = r + 0.5 - y0_cells
    d = math.sqrt(dx * dx + dy * dy)
    if d > range_cells:
        return False
    n = rays_cells.size
    f = (pm.atan2(dy, dx) - ray0_rad) / ray_step_rad
    f -= n * math.floor(f / n)
    i0 = int(f) % n
    i1 = (i0 + 1) % n
    return d < min(rays_cells[i0], rays_cells[i1])


@numba.njit(cache=True)
def descend_entries(
    dist: NDArray[np.int32],
    entry: NDArray[np.int32],
    cells_r: NDArray[np.int64],
    cells_c: NDArray[np.int64],
    source_r: int,
    source_c: int,
    lookahead2_cells: float,
    lookahead_steps: int,
    sight_rays_cells: NDArray[np.float64],
    ray0_rad: float,
    ray_step_rad: float,
    sight_range_cells: float,
    path: NDArray[np.int32],
    out_r: NDArray[np.int64],
    out_c: NDArray[np.int64],
) -> int:
    """Section 3.2's walk, per cell: step to the lowest-valued 4-neighbour until the walk may stop.

    It stops at a cell inside the lookahead circle (centre within ``sqrt(lookahead2_cells)`` cells of
    the source cell *and* map distance at most ``lookahead_steps``: a cell behind a thin wall is near
    only in straight line) or at a cell in plain sight of the source cell: ``sight_rays_cells`` is a full
    circle of ray ranges (grid units) from the source cell's centre, ray k at ``ray0_rad + k *
    ray_step_rad``, and a cell within ``sight_range_cells`` and nearer than both rays either side of its
    bearing is in sight. ``dist`` is a flood fill from (source_r, source_c) (-1 unreachable); ``entry``
    (flat, -1 = unknown) memoises each visited cell's stopping cell as a flat index, so paths that merge
    are walked once per fill. Among the neighbours one step nearer (there is always one) the walk takes
    the one nearest, in straight line, to the source cell. ``path`` is scratch of the grid's size.
    Writes the stopping cells of the cells into ``out_r``/``out_c`` (-1 when unreachable) and returns
    the number of cells newly walked.
    """
    rows, cols = dist.shape
    r0 = source_r
    c0 = source_c
    x0 = c0 + 0.5
    y0 = r0 + 0.5
    walked = 0
    for k in range(cells_r.size):
        r = cells_r[k]
        c = cells_c[k]
        if r < 0 or r >= rows or c < 0 or c >= cols or dist[r, c] < 0:
            out_r[k] = -1
            out_c[k] = -1
            continue
        n = 0
        while True:
            i = r * cols + c
            e = entry[i]
            if e >= 0:
                break
            dr0 = r - r0
            dc0 = c - c0
            inside = dr0 * dr0 + dc0 * dc0 <= lookahead2_cells and dist[r, c] <= lookahead_steps
            if inside or _visible(r, c, x0, y0, ray0_rad, ray_step_rad, sight_rays_cells, sight_range_cells):
                e = i
                entry[i] = i
                break
            path[n] = i
            n += 1
            d = dist[r, c] - 1
            best_r = -1
            best_c = -1
            best_d2 = 1 << 62
            for q in range(4):
                if q == 0:
                    rr, cc = r + 1, c
                elif q == 1:
                    rr, cc = r - 1, c
                elif q == 2:
                    rr, cc = r, c - 1
                else:
                    rr, cc = r, c + 1
                if rr < 0 or rr >= rows or cc < 0 or cc >= cols or dist[rr, cc] != d:
                    continue
                d2 = (rr - r0) * (rr - r0) + (cc - c0) * (cc - c0)
                if d2 < best_d2:
                    best_d2 = d2
                    best_r = rr
                    best_c = cc
            r = best_r
            c = best_c
        for j in range(n):
            entry[path[j]] = e
        walked += n
        out_r[k] = e // cols
        out_c[k] = e - (e // cols) * cols
    return walked


@numba.njit(cache=True)
def unit_vectors_to_cells(
    rows: NDArray[np.int64],
    cols: NDArray[np.int64],
    x_m: float,
    y_m: float,
    cell_m: float,
    origin_x_m: float,
    origin_y_m: float,
) -> NDArray[np.float64]:
    """(n, 2) unit vectors from (x_m, y_m) to the centres of cells (rows, cols); zero for a row of -1
    or a zero vector."""
    n = rows.size
    out = np.zeros((n, 2))
    for k in range(n):
        if rows[k] < 0:
            continue
        dx = cell_center_m(cols[k], origin_x_m, cell_m) - x_m
        dy = cell_center_m(rows[k], origin_y_m, cell_m) - y_m
        norm = math.sqrt(dx * dx + dy * dy)
        if norm > 1e-12:
            out[k, 0] = dx / norm
            out[k, 1] = dy / norm
    return out
