"""The occupancy grid itself, apart from the kernels that work on it (:mod:`fleet.grid`).

:class:`Grid` is plain numpy, so a process that only carries maps (the viewer bridge, the wire's map
codec) does not import numba: :mod:`fleet.grid`, which every process that casts rays or fills a map
imports, re-exports it. The conventions are :mod:`fleet.grid`'s: ``blocked[row, col]``, row 0 the
lowest y (the map frame is y up), outside the array blocked.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray


@dataclass(frozen=True, eq=False)
class Grid:
    """An occupancy grid in the map frame (y up). ``blocked`` must not be mutated."""

    blocked: NDArray[np.bool_]
    cell_m: float
    origin_x_m: float = 0.0
    origin_y_m: float = 0.0

    def __post_init__(self) -> None:
        _check_blocked(self.blocked, "Grid.blocked")
        if not (isinstance(self.cell_m, int | float | np.floating | np.integer) and self.cell_m > 0):
            raise ValueError(f"Grid.cell_m must be a positive number of metres (got {self.cell_m!r})")
        if not math.isfinite(self.cell_m):
            raise ValueError(f"Grid.cell_m must be finite (got {self.cell_m!r})")
        for name in ("origin_x_m", "origin_y_m"):
            value = getattr(self, name)
            if not math.isfinite(value):
                raise ValueError(f"Grid.{name} must be a finite number of metres (got {value!r})")

    @functools.cached_property
    def _padded_flat(self) -> NDArray[np.bool_]:
        """``blocked`` with one ring of blocked cells around it, raveled: the ray kernels' input.

        Computed once per Grid (a Grid is immutable), so casting rays costs no copy of the map.
        """
        return np.ascontiguousarray(
            np.pad(self.blocked, 1, mode="constant", constant_values=True).reshape(-1)
        )

    @property
    def rows(self) -> int:
        return int(self.blocked.shape[0])

    @property
    def cols(self) -> int:
        return int(self.blocked.shape[1])

    @property
    def width_m(self) -> float:
        return self.cols * self.cell_m

    @property
    def height_m(self) -> float:
        return self.rows * self.cell_m

    def cell_of(self, x_m: ArrayLike, y_m: ArrayLike) -> tuple:
        """(row, col) integer indices of the cells holding the points; may lie outside the grid.

        The array form of :func:`cell_index`: the same division and floor, so the two agree to the bit.
        """
        col = np.floor((np.asarray(x_m) - self.origin_x_m) / self.cell_m).astype(np.int64)
        row = np.floor((np.asarray(y_m) - self.origin_y_m) / self.cell_m).astype(np.int64)
        return row, col

    def center_of(self, row: ArrayLike, col: ArrayLike) -> tuple:
        """World (x_m, y_m) of cell centres (the array form of :func:`cell_center_m`)."""
        x = self.origin_x_m + (np.asarray(col) + 0.5) * self.cell_m
        y = self.origin_y_m + (np.asarray(row) + 0.5) * self.cell_m
        return x, y

    def inside(self, row: ArrayLike, col: ArrayLike) -> NDArray[np.bool_]:
        """True where (row, col) indexes a cell of the array."""
        row = np.asarray(row)
        col = np.asarray(col)
        return (row >= 0) & (row < self.rows) & (col >= 0) & (col < self.cols)

    def is_free_xy(self, x_m: ArrayLike, y_m: ArrayLike) -> NDArray[np.bool_]:
        """True where the point lies in a free cell inside the grid."""
        row, col = self.cell_of(x_m, y_m)
        shape = np.shape(row)
        row = np.atleast_1d(row)
        col = np.atleast_1d(col)
        ok = self.inside(row, col)
        out = np.zeros(row.shape, dtype=bool)
        out[ok] = ~self.blocked[row[ok], col[ok]]
        return out.reshape(shape)


def _check_blocked(blocked: object, name: str = "blocked") -> NDArray[np.bool_]:
    if not isinstance(blocked, np.ndarray):
        raise ValueError(
            f"{name} must be a numpy bool array of shape (rows, cols) (got {type(blocked).__name__})"
        )
    if blocked.ndim != 2:
        raise ValueError(f"{name} must be 2-D (rows, cols) (got shape {blocked.shape})")
    if blocked.dtype != np.bool_:
        raise ValueError(f"{name} must have dtype bool, True = blocked (got {blocked.dtype})")
    if blocked.shape[0] == 0 or blocked.shape[1] == 0:
        raise ValueError(f"{name} must have at least one row and one column (got shape {blocked.shape})")
    return np.ascontiguousarray(blocked)
