"""Step 5 of the brain: map distance and the direction field, paper sections 3.1 and 3.2.

A particle attracts the robot by how far the robot would have to *travel* to it, not by the straight
line, which may cross a wall (Figure 6). Section 3.1 computes this traversable distance Delta(i, j)
with a 4-connected queue-based flood fill from the robot's cell (``fleet.grid.flood_fill``): the robot's
cell gets 0, obstacles never get a value, every other cell the number of top/bottom/left/right steps
from the robot. Steps times the cell size are metres.

Section 3.2 takes each particle's force *direction* from the same fill: walk downhill from the particle's
cell until within a small circle around the robot (Figure 7), and point from the robot to the cell
reached. ``fleet.grid.flood_fill_with_entry`` does this for every cell in the fill's single pass: each
cell carries the cell where its shortest path back to the robot first enters the lookahead circle (the
entry cell). Around an L-shaped wall the direction then follows the corridor.

A fill depends only on its source cell, so :class:`FieldCache` keeps one per robot and recomputes it
only when that robot enters another cell (at 0.2 m/s on a 15 cm grid, about every seventh tick).
Teammates' fills (for eq. 6) need distances only, so they skip the entry arrays.

A robot whose reported pose falls in a cell outside the reachable free space (odometry error, or a body
centred over a cell that the coarse grid marks blocked) is snapped to the nearest free cell.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.ndimage
from numpy.typing import NDArray

from fleet.grid import Grid, flood_fill, flood_fill_with_entry


@dataclass(frozen=True, eq=False)
class MapField:
    """One flood fill from ``source_rc``: steps per cell (-1 unreachable) and, optionally, entry cells."""

    source_rc: tuple[int, int]
    cell_m: float
    dist_steps: NDArray[np.int32]
    entry_row: NDArray[np.int32] | None = None
    entry_col: NDArray[np.int32] | None = None

    def distance_m(self, rows: NDArray[np.int64], cols: NDArray[np.int64]) -> NDArray[np.float64]:
        """Map distance Delta in metres at the cells; ``inf`` where unreachable."""
        steps = self.dist_steps[rows, cols]
        return np.where(steps >= 0, steps * self.cell_m, np.inf)

    def directions(
        self, grid: Grid, x_m: float, y_m: float, rows: NDArray[np.int64], cols: NDArray[np.int64]
    ) -> NDArray[np.float64]:
        """(n, 2) unit vectors from the robot at (x_m, y_m) to the cells' entry cells (section 3.2).

        Zero vectors for unreachable cells and for an entry cell centred on the robot.
        """
        if self.entry_row is None or self.entry_col is None:
            raise ValueError("this MapField was computed without the direction field (with_entry=False)")
        er = self.entry_row[rows, cols]
        ec = self.entry_col[rows, cols]
        ex, ey = grid.center_of(er, ec)
        v = np.stack([ex - x_m, ey - y_m], axis=-1)
        norm = np.hypot(v[:, 0], v[:, 1])
        ok = (er >= 0) & (norm > 1e-12)
        out = np.zeros_like(v)
        out[ok] = v[ok] / norm[ok, None]
        return out


def compute_field(blocked: NDArray[np.bool_], source_rc: tuple[int, int], cell_m: float, lookahead_m: float | None) -> MapField:
    """A :class:`MapField` from ``source_rc`` (a free cell); with the direction field if ``lookahead_m``."""
    if lookahead_m is None:
        return MapField(source_rc, cell_m, flood_fill(blocked, source_rc))
    res = flood_fill_with_entry(blocked, source_rc, lookahead_m / cell_m)
    return MapField(source_rc, cell_m, res.dist, res.entry_row, res.entry_col)


class FieldCache:
    """Flood fills per robot, reused until the robot's cell changes (section 3.1, DESIGN step 5).

    ``blocked`` is what the fill may not enter: the complement of the reachable free space.
    """

    def __init__(self, grid: Grid, free: NDArray[np.bool_], lookahead_m: float) -> None:
        self.grid = grid
        self.blocked = np.ascontiguousarray(~free)
        self.lookahead_m = lookahead_m
        # nearest free cell of every cell (itself when free), for snapping a robot's pose
        _, idx = scipy.ndimage.distance_transform_edt(self.blocked, return_indices=True)
        self._near_r = idx[0].astype(np.int64)
        self._near_c = idx[1].astype(np.int64)
        self._fields: dict[str, MapField] = {}
        self.fills = 0

    def source_cell(self, x_m: float, y_m: float) -> tuple[int, int]:
        """The free cell a robot at (x_m, y_m) fills from: its own, or the nearest free one."""
        g = self.grid
        r = min(max(math.floor((y_m - g.origin_y_m) / g.cell_m), 0), g.rows - 1)
        c = min(max(math.floor((x_m - g.origin_x_m) / g.cell_m), 0), g.cols - 1)
        return int(self._near_r[r, c]), int(self._near_c[r, c])

    def get(self, key: str, x_m: float, y_m: float, with_entry: bool) -> MapField:
        """The fill for robot ``key`` at (x_m, y_m), recomputed only if its source cell changed."""
        rc = self.source_cell(x_m, y_m)
        cached = self._fields.get(key)
        if cached is not None and cached.source_rc == rc and (cached.entry_row is not None or not with_entry):
            return cached
        field = compute_field(self.blocked, rc, self.grid.cell_m, self.lookahead_m if with_entry else None)
        self.fills += 1
        self._fields[key] = field
        return field

    def forget_except(self, keys: set[str]) -> None:
        """Drop the fills of robots no longer present (a teammate that went away)."""
        for k in [k for k in self._fields if k not in keys]:
            del self._fields[k]
