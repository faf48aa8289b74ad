"""Grid geometry shared by the simulator and the searchers.

One implementation of everything that reasons about cells: the occupancy grid itself, world/cell
conversion, the 4-connected flood fill of the paper's section 3.1 (map distance) with its direction
field (section 3.2, Figure 7), ray casting for the laser and for a teammate's sensor footprint, and
line of sight. The simulator's SICK scans and fiducial occlusion, the target's path planning and the
searchers' fields and footprints all call these functions, so they agree cell for cell.

Conventions (used everywhere in the project):

- ``Grid.blocked[row, col]`` is a bool array; ``True`` means a robot or the target cannot be there
  (occupied or unknown). Row 0 is the *lowest* y: the map frame is y up, as in ROS.
- Cell ``(row, col)`` spans ``x in [origin_x_m + col*cell_m, origin_x_m + (col+1)*cell_m)`` and likewise
  in y; its centre is at ``+0.5`` cell.
- Outside the array counts as blocked.

Public API::

    flood_fill(blocked, start_rc) -> int32[R, C]
    flood_fill_with_entry(blocked, start_rc, lookahead_cells) -> FloodFillEntry(dist, entry_row, entry_col)
        (a named tuple of three int32[R, C]; its .entry property stacks the entries as int32[R, C, 2])
    reachable(blocked, seeds_rc) -> bool[R, C]
    distance_transform_m(blocked, cell_m) -> float64[R, C]
    cast_rays(grid, origin_x_m, origin_y_m, angle_rad, range_max_m) -> float64[N]
    cast_scan(grid, x_m, y_m, theta_rad, fov_rad, samples, range_max_m) -> float64[samples]
    scan_angles_rad(theta_rad, fov_rad, samples) -> float64[samples]
    line_of_sight(grid, x0_m, y0_m, x1_m, y1_m) -> bool[N]
    warm_up() -> None

The breadth-first search and the grid traversal are numba kernels (``cache=True``, so a process after
the first loads them from ``__pycache__`` instead of compiling); the public functions are plain Python
wrappers that validate their inputs and raise ``ValueError`` with a message naming the argument.
Call :func:`warm_up` once at process start so that the first real call is not the one that compiles.

Measured on the 2-core development machine (numpy 2.4, numba 0.68, compiled; best of 7 ``timeit`` runs,
other work running; the benchmark is a throwaway script, never a unit test):

- ``flood_fill`` of a 467 x 127 grid (70 m x 19 m at 0.15 m, 59,309 cells; walls with doors, all
  55,722 free cells reached, up to 678 steps): 0.28-0.30 ms (0.26 ms with no walls).
- ``flood_fill_with_entry`` on the same grid: 0.66 ms. ``reachable``: 0.27 ms.
  ``distance_transform_m`` (scipy): 2.1 ms.
- ``cast_rays``, 720 rays of 8 m on a 0.05 m grid (all misses, so every ray walks its full ~200 cells):
  0.24 ms; ``cast_scan`` of 180 beams: 0.07 ms.
- ``line_of_sight``, 4000 segments of up to 8 m on the 0.15 m grid: 0.41 ms.
- Process start: ``import fleet.grid`` 0.35-0.45 s, then ``warm_up()`` 0.2 s from numba's cache
  (about 2-3 s the first time, when the kernels are compiled and cached).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numba
import numpy as np
import scipy.ndimage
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
        """(row, col) integer indices of the cells holding the points; may lie outside the grid."""
        col = np.floor((np.asarray(x_m) - self.origin_x_m) / self.cell_m).astype(np.int64)
        row = np.floor((np.asarray(y_m) - self.origin_y_m) / self.cell_m).astype(np.int64)
        return row, col

    def center_of(self, row: ArrayLike, col: ArrayLike) -> tuple:
        """World (x_m, y_m) of cell centres."""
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


class FloodFillEntry(NamedTuple):
    """Result of :func:`flood_fill_with_entry`: unpack as ``dist, entry_row, entry_col``."""

    dist: NDArray[np.int32]
    entry_row: NDArray[np.int32]
    entry_col: NDArray[np.int32]

    @property
    def entry(self) -> NDArray[np.int32]:
        """The entry cells stacked as ``int32[R, C, 2]`` (row, col); (-1, -1) where unreachable."""
        return np.stack([self.entry_row, self.entry_col], axis=-1)


# --------------------------------------------------------------------------------------------------
# Input validation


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


def _check_cell(blocked: NDArray[np.bool_], rc: object, name: str) -> tuple[int, int]:
    pair = tuple(rc) if isinstance(rc, tuple | list) or (isinstance(rc, np.ndarray) and rc.ndim == 1) else ()
    if len(pair) != 2 or not all(
        isinstance(v, int | np.integer) and not isinstance(v, bool | np.bool_) for v in pair
    ):
        raise ValueError(f"{name} must be a (row, col) pair of ints (got {rc!r})")
    r_raw, c_raw = pair
    r, c = int(r_raw), int(c_raw)
    rows, cols = blocked.shape
    if not (0 <= r < rows and 0 <= c < cols):
        raise ValueError(f"{name} {(r, c)} is outside the grid of {rows} rows x {cols} cols")
    if blocked[r, c]:
        raise ValueError(f"{name} {(r, c)} is a blocked cell; it must be free")
    return r, c


def _check_finite_scalar(
    value: object, name: str, *, positive: bool = False, allow_zero: bool = False
) -> float:
    if isinstance(value, bool | np.bool_) or not isinstance(value, int | float | np.integer | np.floating):
        raise ValueError(f"{name} must be a number (got {value!r})")
    out = float(value)
    if not math.isfinite(out):
        raise ValueError(f"{name} must be finite (got {value!r})")
    if positive and not (out > 0 or (allow_zero and out == 0)):
        bound = ">= 0" if allow_zero else "> 0"
        raise ValueError(f"{name} must be {bound} (got {value!r})")
    return out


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


# --------------------------------------------------------------------------------------------------
# Breadth-first search (paper section 3.1)


@numba.njit(cache=True)
def _bfs_kernel(blocked: NDArray[np.bool_], seeds_r: NDArray[np.int64], seeds_c: NDArray[np.int64]):
    """Multi-source 4-connected BFS; seeds must be free. Neighbour order: top (row+1, y up), bottom,
    left, right. Returns int32 steps, -1 for blocked or unreachable cells."""
    rows, cols = blocked.shape
    n = rows * cols
    flat = blocked.ravel()
    dist = np.full(n, -1, np.int32)
    queue = np.empty(n, np.int32)
    head = 0
    tail = 0
    for k in range(seeds_r.size):
        i = seeds_r[k] * cols + seeds_c[k]
        if dist[i] < 0:
            dist[i] = 0
            queue[tail] = i
            tail += 1
    while head < tail:
        i = queue[head]
        head += 1
        r = i // cols
        c = i - r * cols
        d = dist[i] + 1
        if r + 1 < rows:
            j = i + cols
            if dist[j] < 0 and not flat[j]:
                dist[j] = d
                queue[tail] = j
                tail += 1
        if r > 0:
            j = i - cols
            if dist[j] < 0 and not flat[j]:
                dist[j] = d
                queue[tail] = j
                tail += 1
        if c > 0:
            j = i - 1
            if dist[j] < 0 and not flat[j]:
                dist[j] = d
                queue[tail] = j
                tail += 1
        if c + 1 < cols:
            j = i + 1
            if dist[j] < 0 and not flat[j]:
                dist[j] = d
                queue[tail] = j
                tail += 1
    return dist.reshape((rows, cols))


@numba.njit(cache=True)
def _bfs_entry_kernel(blocked: NDArray[np.bool_], r0: int, c0: int, radius2: float):
    """Single-source BFS (same order as ``_bfs_kernel``) that also carries, per cell, the entry cell
    into the lookahead circle of squared radius ``radius2`` (cells) around the start."""
    rows, cols = blocked.shape
    n = rows * cols
    flat = blocked.ravel()
    dist = np.full(n, -1, np.int32)
    er = np.full(n, -1, np.int32)
    ec = np.full(n, -1, np.int32)
    queue = np.empty(n, np.int32)
    qr = np.empty(n, np.int32)
    qc = np.empty(n, np.int32)
    i0 = r0 * cols + c0
    dist[i0] = 0
    er[i0] = r0
    ec[i0] = c0
    queue[0] = i0
    qr[0] = r0
    qc[0] = c0
    head = 0
    tail = 1
    while head < tail:
        i = queue[head]
        r = qr[head]
        c = qc[head]
        head += 1
        d = dist[i] + 1
        er_i = er[i]
        ec_i = ec[i]
        for q in range(4):  # top (row+1, y up), bottom, left, right
            if q == 0:
                if r + 1 >= rows:
                    continue
                j = i + cols
                rj = r + 1
                cj = c
            elif q == 1:
                if r == 0:
                    continue
                j = i - cols
                rj = r - 1
                cj = c
            elif q == 2:
                if c == 0:
                    continue
                j = i - 1
                rj = r
                cj = c - 1
            else:
                if c + 1 >= cols:
                    continue
                j = i + 1
                rj = r
                cj = c + 1
            if dist[j] < 0 and not flat[j]:
                dist[j] = d
                dr = rj - r0
                dc = cj - c0
                if dr * dr + dc * dc <= radius2:
                    er[j] = rj
                    ec[j] = cj
                else:
                    er[j] = er_i
                    ec[j] = ec_i
                queue[tail] = j
                qr[tail] = rj
                qc[tail] = cj
                tail += 1
    return dist.reshape((rows, cols)), er.reshape((rows, cols)), ec.reshape((rows, cols))


def flood_fill(blocked: NDArray[np.bool_], start_rc: tuple[int, int]) -> NDArray[np.int32]:
    """Map distance in 4-connected steps from ``start_rc`` to every cell (paper section 3.1).

    The paper's queue-based flood fill: the start cell gets 0, each free top/bottom/left/right
    neighbour of a popped cell that has no value yet gets the popped value + 1 and joins the queue.
    O(number of cells). Blocked and unreachable cells are -1. Multiply by ``cell_m`` for metres.
    ``start_rc`` must be a free cell inside the grid, else ``ValueError``.
    """
    blocked = _check_blocked(blocked)
    r0, c0 = _check_cell(blocked, start_rc, "start_rc")
    return _bfs_kernel(blocked, np.array([r0], np.int64), np.array([c0], np.int64))


def flood_fill_with_entry(
    blocked: NDArray[np.bool_], start_rc: tuple[int, int], lookahead_cells: float
) -> FloodFillEntry:
    """:func:`flood_fill` plus the paper's force direction field (section 3.2, Figure 7), in one pass.

    For every reachable cell, ``(entry_row, entry_col)`` is the first cell on its shortest path back to
    the start that lies inside the lookahead circle (Euclidean distance, in cells, between cell centres
    ``<= lookahead_cells``). A cell inside the circle is its own entry; any other cell inherits the
    entry of its BFS parent, so the path is the BFS tree's shortest path and the entry is where it
    enters the circle. The direction from the robot to a particle in cell (r, c) is then the vector from
    the start cell to ``(entry_row[r, c], entry_col[r, c])``: around an obstacle it points along the
    traversable path, not through the wall (Figure 6). Unreachable and blocked cells have -1 in all three
    arrays. Returns ``FloodFillEntry(dist, entry_row, entry_col)`` (a named tuple; ``.entry`` stacks the
    entries as ``int32[R, C, 2]``).
    """
    blocked = _check_blocked(blocked)
    r0, c0 = _check_cell(blocked, start_rc, "start_rc")
    radius = _check_finite_scalar(lookahead_cells, "lookahead_cells", positive=True, allow_zero=True)
    dist, er, ec = _bfs_entry_kernel(blocked, r0, c0, radius * radius)
    return FloodFillEntry(dist, er, ec)


def reachable(blocked: NDArray[np.bool_], seeds_rc: Sequence[tuple[int, int]]) -> NDArray[np.bool_]:
    """Free cells 4-connected to any seed: the space a target can occupy (DESIGN, maps).

    Every seed must be a free cell inside the grid (``ValueError`` otherwise); no seeds gives all False.
    """
    blocked = _check_blocked(blocked)
    cells = [_check_cell(blocked, rc, f"seeds_rc[{k}]") for k, rc in enumerate(seeds_rc)]
    if not cells:
        return np.zeros(blocked.shape, dtype=bool)
    seeds_r = np.array([rc[0] for rc in cells], np.int64)
    seeds_c = np.array([rc[1] for rc in cells], np.int64)
    return _bfs_kernel(blocked, seeds_r, seeds_c) >= 0


def distance_transform_m(blocked: NDArray[np.bool_], cell_m: float) -> NDArray[np.float64]:
    """Metres from each cell centre to the nearest blocked cell centre (0 on blocked cells).

    scipy's exact Euclidean distance transform. The array is padded with one ring of blocked cells first,
    because outside the grid counts as blocked: a free cell on the border is ``cell_m`` from the outside.
    """
    blocked = _check_blocked(blocked)
    cell = _check_finite_scalar(cell_m, "cell_m", positive=True)
    padded = np.pad(~blocked, 1, mode="constant", constant_values=False)
    edt = scipy.ndimage.distance_transform_edt(padded)
    return np.ascontiguousarray(edt[1:-1, 1:-1] * cell, dtype=np.float64)


# --------------------------------------------------------------------------------------------------
# Grid traversal (Amanatides & Woo 1987): the laser, fiducial occlusion and teammates' footprints


@numba.njit(cache=True)
def _traverse(flat, rows, cols, gx, gy, dx, dy, t_end):
    """Walk the cells along ``(gx, gy) + t (dx, dy)`` (grid units, unit direction) for ``t < t_end``.

    ``flat`` is the grid padded with one ring of blocked cells, raveled (see ``Grid._padded_flat``), so
    leaving the grid is entering a blocked cell and the loop needs no bounds checks. Returns the ``t``
    at which the ray enters the first blocked cell, 0 if it starts in one or outside the grid, and
    ``t_end`` if none is entered before ``t_end``. The boundary crossings are ``t0 + k * dt`` per axis
    (no accumulated error). When the ray passes exactly through a cell corner both side cells count: a
    ray never slips between two diagonally touching blocked cells, just as the 4-connected flood fill
    cannot.
    """
    fx = math.floor(gx)
    fy = math.floor(gy)
    if fx < 0 or fx >= cols or fy < 0 or fy >= rows:
        return 0.0
    stride = cols + 2
    idx = (int(fy) + 1) * stride + int(fx) + 1
    if flat[idx]:
        return 0.0
    if dx > 0.0:
        sx = 1
        tdx = 1.0 / dx
        tx0 = (fx + 1.0 - gx) * tdx
    elif dx < 0.0:
        sx = -1
        tdx = -1.0 / dx
        tx0 = (gx - fx) * tdx
    else:
        sx = 0
        tdx = 0.0
        tx0 = math.inf
    if dy > 0.0:
        sy = stride
        tdy = 1.0 / dy
        ty0 = (fy + 1.0 - gy) * tdy
    elif dy < 0.0:
        sy = -stride
        tdy = -1.0 / dy
        ty0 = (gy - fy) * tdy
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


@numba.njit(cache=True)
def _cast_kernel(flat, rows, cols, cell_m, origin_x_m, origin_y_m, ox, oy, angle, range_max_m):
    n = ox.size
    out = np.empty(n, np.float64)
    t_end = range_max_m / cell_m
    for k in range(n):
        gx = (ox[k] - origin_x_m) / cell_m
        gy = (oy[k] - origin_y_m) / cell_m
        t = _traverse(flat, rows, cols, gx, gy, math.cos(angle[k]), math.sin(angle[k]), t_end)
        out[k] = range_max_m if t >= t_end else t * cell_m
    return out


@numba.njit(cache=True)
def _los_kernel(flat, rows, cols, cell_m, origin_x_m, origin_y_m, x0, y0, x1, y1):
    n = x0.size
    out = np.empty(n, np.bool_)
    stride = cols + 2
    for k in range(n):
        gx0 = (x0[k] - origin_x_m) / cell_m
        gy0 = (y0[k] - origin_y_m) / cell_m
        gx1 = (x1[k] - origin_x_m) / cell_m
        gy1 = (y1[k] - origin_y_m) / cell_m
        # the end point's own cell (half-open convention), then every cell strictly before it
        fx = math.floor(gx1)
        fy = math.floor(gy1)
        if fx < 0 or fx >= cols or fy < 0 or fy >= rows or flat[(int(fy) + 1) * stride + int(fx) + 1]:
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
        grid._padded_flat,
        grid.rows,
        grid.cols,
        float(grid.cell_m),
        float(grid.origin_x_m),
        float(grid.origin_y_m),
        ox,
        oy,
        angle,
        range_max,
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
        grid._padded_flat,
        grid.rows,
        grid.cols,
        float(grid.cell_m),
        float(grid.origin_x_m),
        float(grid.origin_y_m),
        np.ascontiguousarray(ox).reshape(-1),
        np.ascontiguousarray(oy).reshape(-1),
        np.ascontiguousarray(ang).reshape(-1),
        float(range_max_m),
    ).reshape(shape)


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
        grid._padded_flat,
        grid.rows,
        grid.cols,
        float(grid.cell_m),
        float(grid.origin_x_m),
        float(grid.origin_y_m),
        x0,
        y0,
        x1,
        y1,
    )
    return out.reshape(shape or (1,))


def warm_up() -> None:
    """Compile (or load from numba's cache) every kernel on a 3 x 3 grid; cheap, call at process start."""
    blocked = np.zeros((3, 3), dtype=bool)
    blocked[1, 1] = True
    grid = Grid(blocked, 1.0)
    flood_fill(blocked, (0, 0))
    flood_fill_with_entry(blocked, (0, 0), 1.5)
    reachable(blocked, [(0, 0)])
    cast_rays(grid, np.array([0.5]), np.array([0.5]), np.array([0.3]), 2.0)
    line_of_sight(grid, 0.5, 0.5, np.array([2.5]), np.array([2.5]))
