"""The cell arithmetic every compiled loop of the project shares, as numba functions.

World to grid units and cells along one axis (:func:`grid_units`, :func:`cell_index`,
:func:`cell_center_m`) and the angle wraps (:func:`wrap_angle_rad`, and :func:`fold_angle_rad` for the
searcher's motion and footprint loops). Other numba functions call these (they inline), so the
simulator's and the searchers' loops agree on which cell a point is in; they are also callable from
Python. The grid's conventions are :mod:`fleet.grid`'s. :func:`_check_finite_scalar` is the argument
check the flood fills and ray casts share.

Importing this module sets numba up for the process first (:mod:`fleet.numba_setup`); the grid's
kernel modules import it, and every process imports those (through :mod:`fleet.grid`) before its first
kernel loads.
"""

from __future__ import annotations

import math

import numba
import numpy as np

import fleet.numba_setup  # noqa: F401  (its import sets numba up before any kernel loads)


@numba.njit(cache=True)
def grid_units(coord_m: float, origin_m: float, cell_m: float) -> float:
    """A world coordinate in grid units along one axis: cell k spans [k, k + 1)."""
    return (coord_m - origin_m) / cell_m


@numba.njit(cache=True)
def cell_index(coord_m: float, origin_m: float, cell_m: float) -> int:
    """The index along one axis of the cell holding a world coordinate (column from x, row from y)."""
    return math.floor(grid_units(coord_m, origin_m, cell_m))


@numba.njit(cache=True)
def cell_center_m(index: int, origin_m: float, cell_m: float) -> float:
    """The world coordinate of the centre of cell ``index`` along one axis."""
    return origin_m + (index + 0.5) * cell_m


@numba.njit(cache=True)
def wrap_angle_rad(angle_rad):
    """An angle (or an array of them) wrapped to [-pi, pi): ``(a + pi) mod 2 pi - pi``, floor modulo."""
    return (angle_rad + math.pi) % (2.0 * math.pi) - math.pi


@numba.njit(cache=True)
def fold_angle_rad(angle_rad: float) -> float:
    """An angle brought into [-pi, pi) by whole turns: exact for an angle already inside (returned as
    is) and a single rounding for one a turn or so out, where :func:`wrap_angle_rad` rounds ``a + pi``
    first. The searcher's motion model and footprint test use this one; the two differ in the last bit,
    so each caller keeps the one its recorded runs were made with."""
    two_pi = 2.0 * math.pi
    while angle_rad >= math.pi:
        angle_rad -= two_pi
    while angle_rad < -math.pi:
        angle_rad += two_pi
    return angle_rad


def _check_finite_scalar(
    value: object, name: str, *, positive: bool = False, allow_zero: bool = False
) -> float:
    """``value`` as a float, or ``ValueError`` naming ``name``: a finite number, positive if asked."""
    if isinstance(value, bool | np.bool_) or not isinstance(value, int | float | np.integer | np.floating):
        raise ValueError(f"{name} must be a number (got {value!r})")
    out = float(value)
    if not math.isfinite(out):
        raise ValueError(f"{name} must be finite (got {value!r})")
    if positive and not (out > 0 or (allow_zero and out == 0)):
        bound = ">= 0" if allow_zero else "> 0"
        raise ValueError(f"{name} must be {bound} (got {value!r})")
    return out
