"""Grid geometry shared by the simulator and the searchers.

One implementation of everything that reasons about cells: the occupancy grid itself
(:class:`Grid`, which lives in :mod:`fleet.occupancy` without numba and is imported here), world/cell
conversion, the 4-connected flood fill of the paper's section 3.1 (map distance), ray casting for the
laser and for a teammate's sensor footprint, and line of sight. The simulator's SICK scans, bodies and
fiducial occlusion, the target's path planning and the searchers' fields and footprints all call these
functions, so they agree cell for cell. The scalar arithmetic every compiled loop of the project shares
lives here too, as numba functions that other numba functions call: world to grid units and cells
(:func:`grid_units`, :func:`cell_index`, :func:`cell_center_m`) and the angle wrap
(:func:`wrap_angle_rad`, and :func:`fold_angle_rad` for the searcher's motion and footprint loops).

Conventions (used everywhere in the project):

- ``Grid.blocked[row, col]`` is a bool array; ``True`` means a robot or the target cannot be there
  (occupied or unknown). Row 0 is the *lowest* y: the map frame is y up, as in ROS.
- Cell ``(row, col)`` spans ``x in [origin_x_m + col*cell_m, origin_x_m + (col+1)*cell_m)`` and likewise
  in y; its centre is at ``+0.5`` cell.
- Outside the array counts as blocked.

Public API::

    grid_units(coord_m, origin_m, cell_m) -> float        (numba; also callable from Python)
    cell_index(coord_m, origin_m, cell_m) -> int          (numba; Grid.cell_of is its array form)
    cell_center_m(index, origin_m, cell_m) -> float       (numba; Grid.center_of is its array form)
    wrap_angle_rad(angle_rad) -> float or float64[N]      (numba; scalars and arrays)
    fold_angle_rad(angle_rad) -> float                    (numba)
    cast_ray_m(flat, rows, cols, cell_m, origin_x_m, origin_y_m, x_m, y_m, angle_rad,
               range_max_m) -> float                      (numba: one ray, for other compiled loops)
    ray_grid(grid) -> (flat, rows, cols, cell_m, origin_x_m, origin_y_m)   (cast_ray_m's grid arguments)
    flood_fill(blocked, start_rc) -> int32[R, C]
    reachable(blocked, seeds_rc) -> bool[R, C]
    distance_transform_m(blocked, cell_m) -> float64[R, C]
    cast_rays(grid, origin_x_m, origin_y_m, angle_rad, range_max_m) -> float64[N]
    cast_scan(grid, x_m, y_m, theta_rad, fov_rad, samples, range_max_m) -> float64[samples]
    scan_angles_rad(theta_rad, fov_rad, samples) -> float64[samples]
    line_of_sight(grid, x0_m, y0_m, x1_m, y1_m) -> bool[N]
    line_of_sight_unchecked(grid, x0_m, y0_m, x1_m, y1_m) -> bool[N]   (one origin, no checks)
    cast_rays_unchecked(grid, origin_x_m, origin_y_m, angle_rad, range_max_m) -> float64[N]

The breadth-first search and the grid traversal are numba kernels (``cache=True``, so a process after
the first loads them from ``__pycache__`` instead of compiling); the public functions are plain Python
wrappers that validate their inputs and raise ``ValueError`` with a message naming the argument. Each
process compiles (or loads) them before its first tick by running one real step of its own work
(``controller.warmup``, ``simserver.world.warm_up``), so exactly the signatures a run uses are ready.

Measured on the 2-core development machine (numpy 2.4, numba 0.68, compiled; best of 7 ``timeit`` runs,
other work running; the benchmark is a throwaway script, never a unit test):

- ``flood_fill`` of a 467 x 127 grid (70 m x 19 m at 0.15 m, 59,309 cells; walls with doors, all
  55,722 free cells reached, up to 678 steps): 0.28-0.30 ms (0.26 ms with no walls), measured with
  the search that tested bounds at every neighbour. The search on a bordered copy of the grid, one
  load and compare a neighbour, against that one on ``configs/b2_tasc.yaml``'s planning grid (467 x
  127, 50,330 free cells), one after the other on a busier machine: 0.30 ms against 0.43 ms.
- ``reachable`` on the same grid: 0.27 ms (the b2_tasc grid on the busier machine: 0.31 ms against
  0.44 ms). ``distance_transform_m``: 2.1 ms with scipy's transform (since replaced by the kernel here).
- ``cast_rays``, 720 rays of 8 m on a 0.05 m grid (all misses, so every ray walks its full ~200 cells):
  0.24 ms; ``cast_scan`` of 180 beams: 0.07 ms.
- ``line_of_sight``, 4000 segments of up to 8 m on the 0.15 m grid: 0.41 ms.
- Process start: ``import fleet.grid`` 0.35-0.45 s (measured when it still imported scipy.ndimage); loading a
  controller's kernels from numba's cache 0.1 s of CPU (0.2 s before :func:`_lean_cache_loads`; about
  2-3 s the first time, when they are compiled and cached).
"""

from __future__ import annotations

import importlib.abc
import math
import sys
from collections.abc import Sequence
from typing import Any

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

# the occupancy grid lives in fleet.occupancy (no numba there); imported from here too, as ever
from fleet.occupancy import Grid as Grid
from fleet.occupancy import _check_blocked


class _RefuseScipyLinalg(importlib.abc.MetaPathFinder):
    """An import hook that fails ``scipy.linalg`` (and below), for :func:`_load_numba_arrays` alone."""

    def find_spec(self, fullname: str, path: object = None, target: object = None) -> None:
        if fullname == "scipy.linalg" or fullname.startswith("scipy.linalg."):
            raise ImportError(f"{fullname}: not while numba probes for BLAS (fleet.grid)")
        return None


def _load_numba_arrays() -> None:
    """Load numba's array library without its BLAS probe, once per process.

    The first time numba compiles or loads a kernel it imports ``numba.np.arraymath``, whose import
    probes for BLAS by importing ``scipy.linalg.cython_blas``: all of scipy.linalg, about 0.23 s of CPU,
    in every process of a fleet before tick 0. No kernel of the project calls BLAS (``np.dot`` or
    ``np.linalg`` inside a kernel), so here the probe fails and numba notes that there is no BLAS; a
    kernel that did call it would fail to compile with numba's message naming scipy. scipy.linalg still
    imports as usual afterwards, and a process that imported it earlier keeps numba's BLAS.
    """
    if "numba.np.arraymath" in sys.modules or "scipy.linalg" in sys.modules:
        return
    refuse = _RefuseScipyLinalg()
    sys.meta_path.insert(0, refuse)
    try:
        import numba.np.arraymath  # noqa: F401  (its import is the probe)
    finally:
        sys.meta_path.remove(refuse)


def _lean_cache_loads() -> None:
    """Load a cached kernel without rebuilding numba's compiler first, once per process.

    Before it loads a kernel from its cache, numba refreshes its whole compiler context: it imports
    and installs every typing and lowering registry it has (about 0.1 s of CPU, in every process of a
    fleet before tick 0). Loading needs none of it, only numba's runtime (``rtsys``), which allocates
    the kernels' arrays; a kernel that is not in the cache is compiled by numba's compiler, which
    refreshes the context itself. So here a cache load starts the runtime and loads. The replacement
    is made only where ``Cache.load_overload`` is the method it replaces (it calls the same three names
    as numba 0.68's); a numba whose method differs is left as it is.
    """
    from numba.core import caching
    from numba.core.runtime import nrt

    cache = caching.Cache
    if cache.load_overload.__code__.co_names != (
        "refresh",
        "_guard_against_spurious_io_errors",
        "_load_overload",
    ):
        return

    def load_overload(self: Any, sig: Any, target_context: Any) -> Any:
        nrt.rtsys.initialize(target_context)
        with self._guard_against_spurious_io_errors():
            return self._load_overload(sig, target_context)
        return None  # the guard swallowed an I/O error: numba compiles instead

    cache.load_overload = load_overload  # type: ignore[method-assign]


_load_numba_arrays()
_lean_cache_loads()


# --------------------------------------------------------------------------------------------------
# Arithmetic shared by every compiled loop (numba functions call these; they inline)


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


# --------------------------------------------------------------------------------------------------
# Input validation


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
    """Multi-source 4-connected BFS. Returns int32 steps, -1 for blocked or unreachable cells.

    The search runs on a copy of the grid with a border of one blocked cell all round, in which every
    cell holds its state: -2 blocked (or border), -1 free and not reached, else its steps. So a
    neighbour costs one load and one compare, with no bounds test. A BFS gives every cell its unique
    shortest step count whatever order it visits them in, so the result is the plain search's.
    """
    rows, cols = blocked.shape
    stride = cols + 2
    state = np.full((rows + 2) * stride, -2, np.int32)
    for r in range(rows):
        base = (r + 1) * stride + 1
        for c in range(cols):
            if not blocked[r, c]:
                state[base + c] = -1
    queue = np.empty(rows * cols, np.int32)
    head = 0
    tail = 0
    for k in range(seeds_r.size):
        i = (seeds_r[k] + 1) * stride + seeds_c[k] + 1
        if state[i] < 0:
            state[i] = 0
            queue[tail] = i
            tail += 1
    while head < tail:
        i = queue[head]
        head += 1
        d = state[i] + 1
        j = i + stride
        if state[j] == -1:
            state[j] = d
            queue[tail] = j
            tail += 1
        j = i - stride
        if state[j] == -1:
            state[j] = d
            queue[tail] = j
            tail += 1
        j = i - 1
        if state[j] == -1:
            state[j] = d
            queue[tail] = j
            tail += 1
        j = i + 1
        if state[j] == -1:
            state[j] = d
            queue[tail] = j
            tail += 1
    dist = np.empty((rows, cols), np.int32)
    for r in range(rows):
        base = (r + 1) * stride + 1
        for c in range(cols):
            v = state[base + c]
            dist[r, c] = v if v >= 0 else -1
    return dist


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

    The exact Euclidean distance transform (:func:`_squared_edt_kernel`, the same values as scipy's). The array is padded with one ring of blocked cells first,
    because outside the grid counts as blocked: a free cell on the border is ``cell_m`` from the outside.
    """
    blocked = _check_blocked(blocked)
    cell = _check_finite_scalar(cell_m, "cell_m", positive=True)
    padded = np.pad(blocked, 1, mode="constant", constant_values=True)
    edt = np.sqrt(_squared_edt_kernel(padded))
    return np.ascontiguousarray(edt[1:-1, 1:-1] * cell, dtype=np.float64)


@numba.njit(cache=True)
def _squared_edt_kernel(blocked: NDArray[np.bool_]) -> NDArray[np.float64]:
    """Exact squared Euclidean distance, in cells, from each cell to the nearest ``blocked`` cell
    (Felzenszwalb and Huttenlocher 2012: a 1-D lower envelope of parabolas along the rows, then along the
    columns). Every value is an integer held exactly in a float64, so its square root is the same
    number scipy's ``distance_transform_edt`` gives; a grid with nothing blocked reads inf."""
    rows, cols = blocked.shape
    inf = np.inf
    g = np.empty((rows, cols), np.float64)
    for r in range(rows):
        for c in range(cols):
            g[r, c] = 0.0 if blocked[r, c] else inf
    n = max(rows, cols)
    f = np.empty(n, np.float64)
    d = np.empty(n, np.float64)
    v = np.empty(n, np.int64)
    z = np.empty(n + 1, np.float64)
    for c in range(cols):  # along each column first (any order gives the same exact values)
        for r in range(rows):
            f[r] = g[r, c]
        _envelope(f, rows, d, v, z)
        for r in range(rows):
            g[r, c] = d[r]
    for r in range(rows):
        for c in range(cols):
            f[c] = g[r, c]
        _envelope(f, cols, d, v, z)
        for c in range(cols):
            g[r, c] = d[c]
    return g


@numba.njit(cache=True)
def _envelope(f, n, d, v, z):
    """d[q] = min over p of (q - p)^2 + f[p], for q < n; f may hold inf (no site)."""
    k = -1
    for q in range(n):
        if f[q] == np.inf:
            continue
        if k < 0:
            k = 0
            v[0] = q
            z[0] = -np.inf
            z[1] = np.inf
            continue
        while True:  # z[0] is -inf, so k never drops below 0
            p = v[k]
            s = ((f[q] + q * q) - (f[p] + p * p)) / (2.0 * (q - p))
            if s > z[k]:
                break
            k -= 1
        k += 1
        v[k] = q
        z[k] = s
        z[k + 1] = np.inf
    if k < 0:
        for q in range(n):
            d[q] = np.inf
        return
    j = 0
    for q in range(n):
        while z[j + 1] < q:
            j += 1
        p = v[j]
        d[q] = (q - p) * (q - p) + f[p]


def label_regions(mask: NDArray[np.bool_], eight: bool = False) -> tuple[NDArray[np.int32], int]:
    """Connected regions of ``mask``: (labels, count), 0 outside ``mask`` and 1..count inside, numbered in
    row-major order of each region's first cell, as ``scipy.ndimage.label`` numbers them. 4-connected,
    or 8-connected with ``eight``. A numba flood fill: it spares every process scipy's import."""
    m = np.ascontiguousarray(mask, dtype=np.bool_)
    if m.ndim != 2:
        raise ValueError(f"label_regions: mask must be 2-D (got shape {m.shape})")
    labels = np.zeros(m.shape, np.int32)
    count = _label_kernel(m, labels, eight)
    return labels, int(count)


@numba.njit(cache=True)
def _label_kernel(mask: NDArray[np.bool_], labels: NDArray[np.int32], eight: bool) -> int:
    rows, cols = mask.shape
    queue = np.empty(rows * cols, np.int64)
    count = 0
    for start in range(rows * cols):
        r0 = start // cols
        c0 = start - r0 * cols
        if not mask[r0, c0] or labels[r0, c0] != 0:
            continue
        count += 1
        labels[r0, c0] = count
        head = 0
        tail = 1
        queue[0] = start
        while head < tail:
            i = queue[head]
            head += 1
            r = i // cols
            c = i - r * cols
            for dr in range(-1, 2):
                for dc in range(-1, 2):
                    if dr == 0 and dc == 0:
                        continue
                    if not eight and dr != 0 and dc != 0:
                        continue
                    rr = r + dr
                    cc = c + dc
                    if 0 <= rr < rows and 0 <= cc < cols and mask[rr, cc] and labels[rr, cc] == 0:
                        labels[rr, cc] = count
                        queue[tail] = rr * cols + cc
                        tail += 1
    return count


# --------------------------------------------------------------------------------------------------
# Grid traversal (Amanatides & Woo 1987): the laser, fiducial occlusion and teammates' footprints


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
    t = _traverse(flat, rows, cols, x_cells, y_cells, math.cos(angle_rad), math.sin(angle_rad), t_end)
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
