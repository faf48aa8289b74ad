"""The particle cloud as a density: every particle counted on a coarse view grid.

A controller puts the whole cloud on the wire only as a sample (``controller.cloud_max_points`` evenly
spaced points), which on a big map is a few specks. The density is the whole cloud, every particle
counted per cell of a view grid, small enough for every view tick (the ``Density`` of a ``Cloud``,
``fleet/proto/fleet.proto``): the controller counts (:meth:`DensityGrid.count`), the viewers draw it
(a rerun image, a Foxglove Grid). Pure numpy and deterministic: the same particles give the same counts.

The view grid is aligned with the planning grid (cells a whole number of planning cells, centred on
the map by a whole number of planning cells);
:func:`density_grid` picks the cell: ``controller.cloud_density_cell_m``, or with 0 the planning cell
times the smallest whole number that puts the map's longer side in at most :data:`AUTO_CELLS` cells
(0.75 m on the 70 m B2 building, 0.3 m on the 20 m A1 world).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

AUTO_CELLS = 100  # with cloud_density_cell_m 0: the map's longer side in at most this many cells
MAX_CELLS = 1_000_000  # a view grid larger than this is refused (a config cell far too small for the map)


@dataclass(frozen=True)
class DensityGrid:
    """A view grid: ``cols`` x ``rows`` square cells of ``cell_m``, the lower left corner at the origin."""

    origin_x_m: float
    origin_y_m: float
    cell_m: float
    cols: int
    rows: int

    def count(self, xy_m: ArrayLike) -> NDArray[np.uint32]:
        """(rows, cols) particles per cell; a particle off the grid counts in the nearest edge cell."""
        xy = np.asarray(xy_m, dtype=np.float64).reshape(-1, 2)
        c = np.clip(np.floor((xy[:, 0] - self.origin_x_m) / self.cell_m), 0, self.cols - 1).astype(np.int64)
        r = np.clip(np.floor((xy[:, 1] - self.origin_y_m) / self.cell_m), 0, self.rows - 1).astype(np.int64)
        counts = np.bincount(r * self.cols + c, minlength=self.cols * self.rows)
        return counts.astype(np.uint32).reshape(self.rows, self.cols)


def density_grid(
    origin_x_m: float,
    origin_y_m: float,
    width_m: float,
    height_m: float,
    planning_cell_m: float,
    cell_m: float,
) -> DensityGrid:
    """The view grid over a map of ``width_m`` x ``height_m`` from its origin: cells of ``cell_m``
    rounded to a whole number of planning cells (at least one), or with ``cell_m`` 0 the auto cell
    (module docstring)."""
    if cell_m > 0:
        k = max(1, round(cell_m / planning_cell_m))
    else:
        k = max(1, math.ceil(max(width_m, height_m) / (AUTO_CELLS * planning_cell_m) - 1e-9))
    cell = k * planning_cell_m
    cols, rows = max(1, math.ceil(width_m / cell - 1e-9)), max(1, math.ceil(height_m / cell - 1e-9))
    if cols * rows > MAX_CELLS:
        raise ValueError(f"a density grid of {cols} x {rows} cells of {cell:g} m is too large")
    # centred on the map, a whole number of planning cells from its origin: what the last cells hold
    # beyond the map is shared between its two sides
    dx = math.floor((cols * cell - width_m) / 2.0 / planning_cell_m + 1e-9) * planning_cell_m
    dy = math.floor((rows * cell - height_m) / 2.0 / planning_cell_m + 1e-9) * planning_cell_m
    return DensityGrid(float(origin_x_m - dx), float(origin_y_m - dy), float(cell), cols, rows)
