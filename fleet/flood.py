"""Flood fills over the occupancy grid: map distance, reachable space, connected regions, clearance.

The paper measures the distance a robot would travel to a cell by a 4-connected queue-based flood
fill (section 3.1): :func:`flood_fill` from one cell, and :func:`reachable` from several, the free space
a target can occupy (``docs/architecture.md``, "Maps and configs"). :func:`label_regions` numbers the
connected regions of a mask (4- or 8-connected), as ``scipy.ndimage.label`` does, and
:func:`distance_transform_m` is the exact Euclidean distance from each cell to the nearest blocked one,
the clearance the simulator's bodies and the random starts are judged by. All four are numba kernels
(``cache=True``), so no process imports scipy for them; the public functions validate their inputs and
raise ``ValueError`` naming the argument. The grid's conventions are :mod:`fleet.grid`'s.
"""

from __future__ import annotations

from collections.abc import Sequence

import numba
import numpy as np
from numpy.typing import NDArray

from fleet.cells import _check_finite_scalar
from fleet.occupancy import _check_blocked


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
    """Free cells 4-connected to any seed: the space a target can occupy.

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
