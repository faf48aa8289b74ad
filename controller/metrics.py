"""Per-tick measures of the search, for the recorder.

- Entropy of the cloud on the grid (section 3: the searchers "should try to decrease the entropy of the
  probability distribution over target locations"): the particles binned into planning-grid cells,
  ``H = -sum_c p_c ln p_c`` with p_c the fraction of particles in cell c. ln(N) for N particles in N
  different cells, 0 when the whole cloud sits in one cell.
- Seen fraction: the share of the reachable free cells that have ever been inside a footprint this
  brain knows of (its own and, when poses are shared, its teammates'): coverage since the start. Each
  footprint is rasterised by walking its beams in steps of 0.7 cell up to the beam's range, marking the
  cells passed (a step under a cell's width cannot jump a cell along the beam; a cell the beam only clips
  at a corner may be missed, and the next tick's beams, a few centimetres on, catch it).

Both are compiled loops (numba): the entropy counts the particles into a scratch array and reads back
only the cells they are in, never the whole grid (:func:`grid_entropy`), and the coverage walks each
beam in one pass (:func:`mark_beams`).
"""

from __future__ import annotations

import numba
import numpy as np
from numpy.typing import NDArray

from controller.weighting import Footprint
from fleet import portable_math as pm
from fleet.grid import Grid, cell_index


def cloud_entropy_nats(
    particles: NDArray[np.float64], grid: Grid, scratch: NDArray[np.int32] | None = None
) -> float:
    """Entropy, in nats, of the particles' (rows x, y, ...) distribution over the grid's cells.

    ``scratch`` is a zeroed int32 array of rows x cols entries, reused across calls (it is left zeroed);
    without one a temporary is allocated. A point outside the grid counts in the nearest flat cell.
    """
    if scratch is None:
        scratch = np.zeros(grid.rows * grid.cols, dtype=np.int32)
    return float(
        points_entropy(
            points=particles,
            cell_m=grid.cell_m,
            origin_x_m=grid.origin_x_m,
            origin_y_m=grid.origin_y_m,
            cols=grid.cols,
            counts=scratch,
        )
    )


class Coverage:
    """Cells of the reachable free space ever seen by a footprint (the ``seen_fraction`` metric)."""

    def __init__(self, grid: Grid, free: NDArray[np.bool_]) -> None:
        self.grid = grid
        self.free = np.ascontiguousarray(free, dtype=bool)
        self.seen = np.zeros(free.shape, dtype=bool)
        self.free_cells = int(free.sum())
        self.seen_cells = 0

    def mark(self, footprint: Footprint) -> None:
        """Mark the free cells along the footprint's beams (within its field of view and range)."""
        g = self.grid
        rel = footprint.angle_min_rad + footprint.angle_increment_rad * np.arange(footprint.ranges_m.size)
        keep = np.abs(rel) <= footprint.half_fov_rad + 1e-9
        reach = np.ascontiguousarray(np.minimum(footprint.ranges_m[keep], footprint.range_m))
        angles = np.ascontiguousarray(footprint.theta_rad + rel[keep])
        self.seen_cells += int(
            mark_beams(
                seen=self.seen,
                free=self.free,
                cell_m=g.cell_m,
                origin_x_m=g.origin_x_m,
                origin_y_m=g.origin_y_m,
                x_m=footprint.x_m,
                y_m=footprint.y_m,
                angles_rad=angles,
                reach_m=reach,
                step_cells=0.7,
            )
        )

    @property
    def fraction(self) -> float:
        return self.seen_cells / self.free_cells if self.free_cells else 0.0


# --------------------------------------------------------------------------------------------------
# The compiled loops of cloud_entropy_nats and Coverage.mark


@numba.njit(cache=True)
def mark_beams(
    seen: NDArray[np.bool_],
    free: NDArray[np.bool_],
    cell_m: float,
    origin_x_m: float,
    origin_y_m: float,
    x_m: float,
    y_m: float,
    angles_rad: NDArray[np.float64],
    reach_m: NDArray[np.float64],
    step_cells: float,
) -> int:
    """Mark free cells along each beam (steps of ``step_cells`` cells up to its reach) as seen; return how
    many are new."""
    rows, cols = seen.shape
    step = step_cells * cell_m
    new = 0
    for b in range(angles_rad.size):
        s, c = pm.sincos(angles_rad[b])
        t = 0.0
        while t < reach_m[b]:
            col = cell_index(x_m + t * c, origin_x_m, cell_m)
            row = cell_index(y_m + t * s, origin_y_m, cell_m)
            if 0 <= row < rows and 0 <= col < cols and free[row, col] and not seen[row, col]:
                seen[row, col] = True
                new += 1
            t += step
    return new


@numba.njit(cache=True)
def grid_entropy(flat_cells: NDArray[np.int64], counts: NDArray[np.int32]) -> float:
    """Entropy (nats) of points binned by flat cell index; ``counts`` is a zeroed scratch, left zeroed."""
    n = flat_cells.size
    if n == 0:
        return 0.0
    for i in range(n):
        counts[flat_cells[i]] += 1
    h = 0.0
    inv = 1.0 / n
    for i in range(n):
        c = counts[flat_cells[i]]
        if c > 0:
            p = c * inv
            h -= p * pm.log(p)
            counts[flat_cells[i]] = 0  # each cell counted once, and the scratch is zeroed again
    return h


@numba.njit(cache=True)
def points_entropy(
    points: NDArray[np.float64],
    cell_m: float,
    origin_x_m: float,
    origin_y_m: float,
    cols: int,
    counts: NDArray[np.int32],
) -> float:
    """:func:`grid_entropy` of points (rows x, y, ...) binned straight from their coordinates."""
    n = points.shape[0]
    flat = np.empty(n, np.int64)
    size = counts.size
    for i in range(n):
        c = cell_index(points[i, 0], origin_x_m, cell_m)
        r = cell_index(points[i, 1], origin_y_m, cell_m)
        f = r * cols + c
        flat[i] = min(max(f, 0), size - 1)
    return grid_entropy(flat, counts)
