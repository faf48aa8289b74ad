"""Ray casting and line of sight on the occupancy grid, by exact grid traversal (Amanatides & Woo 1987).

The simulator's laser and fiducial occlusion, the searchers' own and teammates' footprints, the
motion model's walls and the target's path planning all walk the grid with the one traversal here
(:func:`_traverse`), so they agree cell for cell: a ray enters a blocked cell (outside the grid counts
as blocked) at one exact range, and a ray through a cell corner counts both side cells, so it never
slips between two diagonally touching blocked cells. :func:`cast_rays` and :func:`line_of_sight` check
their arguments and raise ``ValueError`` naming the argument; their ``_unchecked`` forms are for
callers that build their arrays themselves, and :func:`cast_ray_m` (one ray, with :func:`ray_grid`'s
arguments) is for other compiled loops. The grid's conventions are :mod:`fleet.grid`'s.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

from fleet import portable_math as pm
from fleet.cells import _check_finite_scalar, grid_units
from fleet.occupancy import Grid


def _float_arrays(
    names: Sequence[str], *values: ArrayLike
) -> tuple[tuple[int, ...], list[NDArray[np.float64]]]:
    """Broadcast the arguments together; return the common shape and flat contiguous float64 copies."""
    arrays = []
    for name, value in zip(names, values, strict=True):
        a = np.asarray(value, dtype=np.float64)
        if not np.all(np.isfinite(a)):
            raise ValueError(f"{name} must be finite (got non-finite values)")
        arrays.append(a)
    try:
        broadcast = np.broadcast_arrays(*arrays)
    except ValueError:
        shapes = ", ".join(f"{n}{a.shape}" for n, a in zip(names, arrays, strict=True))
        raise ValueError(f"arguments must broadcast to one shape (got {shapes})") from None
    shape = broadcast[0].shape
    # copy: a broadcast view must not reach numba (it would need a writeable buffer)
    return shape, [np.array(b, dtype=np.float64, order="C", copy=True).reshape(-1) for b in broadcast]


@numba.njit(cache=True)
def _traverse(flat, rows, cols, x_cells, y_cells, dir_x, dir_y, t_end):
    """Walk the cells along ``(x_cells, y_cells) + t (dir_x, dir_y)`` (grid units, unit direction) for
    ``t < t_end`` (grid units).

    ``flat`` is the grid padded with one ring of blocked cells, raveled (see ``Grid._padded_flat``), so
    leaving the grid is entering a blocked cell and the loop needs no bounds checks. Returns the ``t``
    at which the ray enters the first blocked cell, 0 if it starts in one or outside the grid, and
    ``t_end`` if none is entered before ``t_end``. The boundary crossings are ``t0 + k * dt`` per axis
    (no accumulated error). When the ray passes exactly through a cell corner both side cells count: a
    ray never slips between two diagonally touching blocked cells, just as the 4-connected flood fill
    cannot.
    """
    col0 = math.floor(x_cells)
    row0 = math.floor(y_cells)
    if col0 < 0 or col0 >= cols or row0 < 0 or row0 >= rows:
        return 0.0
    stride = cols + 2
    idx = (int(row0) + 1) * stride + int(col0) + 1
    if flat[idx]:
        return 0.0
    if dir_x > 0.0:
        sx = 1
        tdx = 1.0 / dir_x
        tx0 = (col0 + 1.0 - x_cells) * tdx
    elif dir_x < 0.0:
        sx = -1
        tdx = -1.0 / dir_x
        tx0 = (x_cells - col0) * tdx
    else:
        sx = 0
        tdx = 0.0
        tx0 = math.inf
    if dir_y > 0.0:
        sy = stride
        tdy = 1.0 / dir_y
        ty0 = (row0 + 1.0 - y_cells) * tdy
    elif dir_y < 0.0:
        sy = -stride
        tdy = -1.0 / dir_y
        ty0 = (y_cells - row0) * tdy
    else:
        sy = 0
        tdy = 0.0
        ty0 = math.inf
    tx = tx0
    ty = ty0
    kx = 0
    ky = 0
    while True:
        if tx < ty:
            t = tx
            idx += sx
            kx += 1
            tx = tx0 + kx * tdx
        elif ty < tx:
            t = ty
            idx += sy
            ky += 1
            ty = ty0 + ky * tdy
        else:
            # exactly through a corner (both finite: the direction is a unit vector)
            t = tx
            if t >= t_end:
                return t_end
            if flat[idx + sx] or flat[idx + sy]:
                return t
            idx += sx + sy
            kx += 1
            ky += 1
            tx = tx0 + kx * tdx
            ty = ty0 + ky * tdy
        if t >= t_end:
            return t_end
        if flat[idx]:
            return t


def ray_grid(grid: Grid) -> tuple[NDArray[np.bool_], int, int, float, float, float]:
    """``grid`` as :func:`cast_ray_m` and the compiled loops that call it take it: the padded flat
    cells, rows, cols, cell size and origin."""
    return (
        grid._padded_flat,
        grid.rows,
        grid.cols,
        float(grid.cell_m),
        float(grid.origin_x_m),
        float(grid.origin_y_m),
    )


@numba.njit(cache=True)
def cast_ray_m(flat, rows, cols, cell_m, origin_x_m, origin_y_m, x_m, y_m, angle_rad, range_max_m):
    """Range (m) of one ray from (x_m, y_m) at angle_rad to the first blocked cell, at most range_max_m.

    The step of every cast here, for compiled loops elsewhere that cast rays of their own making;
    ``flat`` is ``Grid._padded_flat`` and the other grid arguments are the grid's.
    """
    t_end = range_max_m / cell_m
    x_cells = grid_units(x_m, origin_x_m, cell_m)
    y_cells = grid_units(y_m, origin_y_m, cell_m)
    s, c = pm.sincos(angle_rad)
    t = _traverse(flat, rows, cols, x_cells, y_cells, c, s, t_end)
    return range_max_m if t >= t_end else t * cell_m


@numba.njit(cache=True)
def _cast_kernel(
    flat, rows, cols, cell_m, origin_x_m, origin_y_m, ray_x_m, ray_y_m, ray_angle_rad, range_max_m
):
    """Range (m) of each ray from (ray_x_m, ray_y_m) at ray_angle_rad to the first blocked cell."""
    n = ray_x_m.size
    out = np.empty(n, np.float64)
    for k in range(n):
        out[k] = cast_ray_m(
            flat,
            rows,
            cols,
            cell_m,
            origin_x_m,
            origin_y_m,
            ray_x_m[k],
            ray_y_m[k],
            ray_angle_rad[k],
            range_max_m,
        )
    return out


@numba.njit(cache=True)
def _los_kernel(flat, rows, cols, cell_m, origin_x_m, origin_y_m, x0_m, y0_m, x1_m, y1_m):
    """Whether each segment (x0_m, y0_m) to (x1_m, y1_m) touches only free cells (see line_of_sight)."""
    n = x0_m.size
    out = np.empty(n, np.bool_)
    stride = cols + 2
    for k in range(n):
        gx0 = grid_units(x0_m[k], origin_x_m, cell_m)
        gy0 = grid_units(y0_m[k], origin_y_m, cell_m)
        gx1 = grid_units(x1_m[k], origin_x_m, cell_m)
        gy1 = grid_units(y1_m[k], origin_y_m, cell_m)
        # the end point's own cell (half-open convention), then every cell strictly before it
        col1 = math.floor(gx1)
        row1 = math.floor(gy1)
        if (
            col1 < 0
            or col1 >= cols
            or row1 < 0
            or row1 >= rows
            or flat[(int(row1) + 1) * stride + int(col1) + 1]
        ):
            out[k] = False
            continue
        length = math.hypot(gx1 - gx0, gy1 - gy0)
        if length == 0.0:
            out[k] = True
            continue
        dx = (gx1 - gx0) / length
        dy = (gy1 - gy0) / length
        out[k] = _traverse(flat, rows, cols, gx0, gy0, dx, dy, length) >= length
    return out


def cast_rays(
    grid: Grid,
    origin_x_m: ArrayLike,
    origin_y_m: ArrayLike,
    angle_rad: ArrayLike,
    range_max_m: float,
) -> NDArray[np.float64]:
    """Range of each ray to the first blocked cell, by exact grid traversal (Amanatides & Woo DDA).

    The range is the exact distance from the origin to where the ray enters the first blocked cell or
    leaves the grid (outside counts as blocked), clipped at ``range_max_m``: a miss returns
    ``range_max_m``, as a SICK LMS-200 reports. A ray whose origin lies in a blocked cell or outside the
    grid returns 0. The arguments broadcast together (e.g. one origin, many angles; the result has their
    common shape, at least 1-D); all rays run in one compiled call. Angles are in the map frame
    (counter-clockwise from +x, y up).
    """
    if not isinstance(grid, Grid):
        raise ValueError(f"grid must be a fleet.grid.Grid (got {type(grid).__name__})")
    range_max = _check_finite_scalar(range_max_m, "range_max_m", positive=True)
    shape, (ox, oy, angle) = _float_arrays(
        ("origin_x_m", "origin_y_m", "angle_rad"), origin_x_m, origin_y_m, angle_rad
    )
    out = _cast_kernel(
        *ray_grid(grid),
        ray_x_m=ox,
        ray_y_m=oy,
        ray_angle_rad=angle,
        range_max_m=range_max,
    )
    return out.reshape(shape or (1,))


def scan_angles_rad(theta_rad: float, fov_rad: float, samples: int) -> NDArray[np.float64]:
    """Map-frame beam angles of a scan: beam i at ``theta - fov/2 + i*fov/(samples-1)`` (Stage, SICK)."""
    theta = _check_finite_scalar(theta_rad, "theta_rad")
    fov = _check_finite_scalar(fov_rad, "fov_rad", positive=True)
    if isinstance(samples, bool) or not isinstance(samples, int | np.integer) or samples < 2:
        raise ValueError(f"samples must be an int >= 2 (got {samples!r})")
    return theta - 0.5 * fov + np.arange(int(samples), dtype=np.float64) * (fov / (int(samples) - 1))


def cast_rays_unchecked(
    grid: Grid, origin_x_m: ArrayLike, origin_y_m: ArrayLike, angle_rad: ArrayLike, range_max_m: float
) -> NDArray[np.float64]:
    """:func:`cast_rays` without its argument checks, for callers that build their arrays themselves.

    The checks of :func:`cast_rays` (finite, broadcastable, contiguous copies) cost about 20 us a call,
    twice the traversal of 181 rays of 8 m; the searcher casts several fans a tick from arrays it made.
    Same compiled traversal, same result bit for bit; garbage in (NaN origins, a non-positive range) is
    the caller's to avoid.
    """
    ox, oy, ang = np.broadcast_arrays(
        np.asarray(origin_x_m, dtype=np.float64),
        np.asarray(origin_y_m, dtype=np.float64),
        np.asarray(angle_rad, dtype=np.float64),
    )
    shape = ang.shape
    return _cast_kernel(
        *ray_grid(grid),
        ray_x_m=np.ascontiguousarray(ox).reshape(-1),
        ray_y_m=np.ascontiguousarray(oy).reshape(-1),
        ray_angle_rad=np.ascontiguousarray(ang).reshape(-1),
        range_max_m=float(range_max_m),
    ).reshape(shape)


def line_of_sight_unchecked(
    grid: Grid, x0_m: float, y0_m: float, x1_m: NDArray[np.float64], y1_m: NDArray[np.float64]
) -> NDArray[np.bool_]:
    """:func:`line_of_sight` from one point to many, without its argument checks (finite, broadcastable,
    contiguous copies): for callers that build their arrays themselves. Same traversal, same result."""
    x1 = np.ascontiguousarray(x1_m, dtype=np.float64).reshape(-1)
    y1 = np.ascontiguousarray(y1_m, dtype=np.float64).reshape(-1)
    return _los_kernel(*ray_grid(grid), np.full(x1.size, float(x0_m)), np.full(x1.size, float(y0_m)), x1, y1)


def cast_scan(
    grid: Grid,
    x_m: float,
    y_m: float,
    theta_rad: float,
    fov_rad: float,
    samples: int,
    range_max_m: float,
) -> NDArray[np.float64]:
    """One laser scan from pose ``(x_m, y_m, theta_rad)``: :func:`cast_rays` over :func:`scan_angles_rad`.

    Beam 0 is the rightmost (``theta - fov/2``), beam ``samples-1`` the leftmost, spaced
    ``fov/(samples-1)`` apart, as Stage's ranger and the SICK LMS-200 (180 samples over 180 degrees).
    """
    angles = scan_angles_rad(theta_rad, fov_rad, samples)
    x = _check_finite_scalar(x_m, "x_m")
    y = _check_finite_scalar(y_m, "y_m")
    return cast_rays(grid, x, y, angles, range_max_m)


def line_of_sight(
    grid: Grid,
    x0_m: ArrayLike,
    y0_m: ArrayLike,
    x1_m: ArrayLike,
    y1_m: ArrayLike,
) -> NDArray[np.bool_]:
    """True where the segment from (x0, y0) to (x1, y1) touches only free cells inside the grid.

    The segment's cells, start and end cells included, are those the same grid traversal as
    :func:`cast_rays` visits; a segment through a cell corner counts both side cells. An end point
    in a blocked cell or outside the grid gives False; a zero-length segment in a free cell gives True.
    The arguments broadcast together (typically one origin and N end points); the result has their
    common shape, at least 1-D.
    """
    if not isinstance(grid, Grid):
        raise ValueError(f"grid must be a fleet.grid.Grid (got {type(grid).__name__})")
    shape, (x0, y0, x1, y1) = _float_arrays(("x0_m", "y0_m", "x1_m", "y1_m"), x0_m, y0_m, x1_m, y1_m)
    out = _los_kernel(
        *ray_grid(grid),
        x0_m=x0,
        y0_m=y0,
        x1_m=x1,
        y1_m=y1,
    )
    return out.reshape(shape or (1,))
