"""Compiled loops of the brain (numba), used only where a measurement showed numpy too slow.

Measured with numpy on the 467 x 127 grid (b2_tasc at 0.15 m), 4000 particles, one robot with three
teammates, before these kernels existed (2-core machine, under load from a parallel job, so read the
figures as relative): the whole step took 2.7 ms against the 1 ms budget, of which

- footprint tests, four footprints over 4000 particles (arctan2, hypot, beam lookup): 170 us;
- coverage rasterisation for ``seen_fraction``: 175 us *per footprint* (19,000 beam samples each);
- the entropy histogram (``np.bincount`` over 59,000 cells, then a scan of them): 130 us;
- the motion model (two normal draws, then about twenty array passes: noise, wrap, cos, sin, cell
  tests before and after, the ray casts' gathers and scatters): 350 to 570 us;
- the VFH+ primary histogram as a dense (cells x sectors) product: 150 us.

Each kernel below does the same arithmetic as the numpy it replaced, in one pass and without
temporaries. The grid traversal itself stays in ``fleet.grid`` (one implementation for the whole fleet);
nothing here walks rays through walls. ``cache=True``: a process after the first loads the machine code
from ``__pycache__``; :func:`warm_up` compiles or loads all of them.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numpy.typing import NDArray


@numba.njit(cache=True)
def footprint_hits(
    px: NDArray[np.float64],
    py: NDArray[np.float64],
    fx: NDArray[np.float64],
    fy: NDArray[np.float64],
    fth: NDArray[np.float64],
    fhalf: NDArray[np.float64],
    frange: NDArray[np.float64],
    fang0: NDArray[np.float64],
    finc: NDArray[np.float64],
    franges: NDArray[np.float64],
    fnb: NDArray[np.int64],
) -> NDArray[np.bool_]:
    """True for each point inside any footprint k (see ``controller.weighting.Footprint``).

    Footprint k: origin (fx, fy), heading fth, half field of view fhalf, range frange, and a beam fan
    starting at fang0 (relative to the heading) every finc, with ranges ``franges[k, :fnb[k]]``. A point
    is inside when within the range, within the field of view and nearer than both beams either side of
    its bearing.
    """
    n = px.size
    nf = fx.size
    out = np.zeros(n, np.bool_)
    two_pi = 2.0 * math.pi
    for i in range(n):
        for k in range(nf):
            dx = px[i] - fx[k]
            dy = py[i] - fy[k]
            d2 = dx * dx + dy * dy
            if d2 > frange[k] * frange[k]:
                continue
            rel = math.atan2(dy, dx) - fth[k]
            rel = (rel + math.pi) % two_pi - math.pi
            if abs(rel) > fhalf[k]:
                continue
            nb = fnb[k]
            f = (rel - fang0[k]) / finc[k] if finc[k] > 0.0 else 0.0
            i0 = int(math.floor(f))
            if i0 < 0:
                i0 = 0
            elif i0 > nb - 1:
                i0 = nb - 1
            i1 = i0 + 1 if i0 + 1 < nb else nb - 1
            beam = min(franges[k, i0], franges[k, i1])
            if math.sqrt(d2) < beam:
                out[i] = True
                break
    return out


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
) -> int:
    """Mark free cells along each beam (half-cell steps up to its reach) as seen; return how many are new."""
    rows, cols = seen.shape
    step = 0.5 * cell_m
    new = 0
    for b in range(angles_rad.size):
        c = math.cos(angles_rad[b])
        s = math.sin(angles_rad[b])
        t = 0.0
        while t < reach_m[b]:
            col = int(math.floor((x_m + t * c - origin_x_m) / cell_m))
            row = int(math.floor((y_m + t * s - origin_y_m) / cell_m))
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
            h -= p * math.log(p)
            counts[flat_cells[i]] = 0  # each cell counted once, and the scratch is zeroed again
    return h


@numba.njit(cache=True)
def advance_particles(
    x: NDArray[np.float64],
    y: NDArray[np.float64],
    th: NDArray[np.float64],
    distance_m: NDArray[np.float64],
    z_heading: NDArray[np.float64],
    heading_noise_rad: float,
    cell_m: float,
    origin_x_m: float,
    origin_y_m: float,
    out: NDArray[np.float64],
    move_dir: NDArray[np.float64],
    travel: NDArray[np.float64],
) -> NDArray[np.bool_]:
    """The motion model's arithmetic (``controller.motion``), before walls: fills ``out`` (N, 3) with the
    unobstructed new poses, ``move_dir`` and ``travel`` with each segment's direction and length, and
    returns True where the segment leaves its start cell (only those can meet a wall)."""
    n = x.size
    crossing = np.zeros(n, np.bool_)
    two_pi = 2.0 * math.pi
    for i in range(n):
        d = distance_m[i]
        t = th[i] + heading_noise_rad * z_heading[i]
        t -= two_pi * math.floor((t + math.pi) / two_pi)
        a = t + math.pi if d < 0.0 else t
        length = abs(d)
        nx = x[i] + length * math.cos(a)
        ny = y[i] + length * math.sin(a)
        out[i, 0] = nx
        out[i, 1] = ny
        out[i, 2] = t
        move_dir[i] = a
        travel[i] = length
        c0 = math.floor((x[i] - origin_x_m) / cell_m)
        r0 = math.floor((y[i] - origin_y_m) / cell_m)
        c1 = math.floor((nx - origin_x_m) / cell_m)
        r1 = math.floor((ny - origin_y_m) / cell_m)
        crossing[i] = c0 != c1 or r0 != r1
    return crossing


@numba.njit(cache=True)
def settle_particles(
    x: NDArray[np.float64],
    y: NDArray[np.float64],
    out: NDArray[np.float64],
    idx: NDArray[np.int64],
    hit_m: NDArray[np.float64],
    move_dir: NDArray[np.float64],
    travel: NDArray[np.float64],
    blocked: NDArray[np.bool_],
    cell_m: float,
    origin_x_m: float,
    origin_y_m: float,
) -> None:
    """Stop the particles ``idx`` a hair (1e-6 cell) short of where their segment meets a blocked cell
    (``hit_m``, from ``fleet.grid.cast_rays``); any that rounding would leave in a blocked cell stays put."""
    rows, cols = blocked.shape
    eps = 1e-6 * cell_m
    for k in range(idx.size):
        i = idx[k]
        t = travel[i]
        if hit_m[k] < t:
            t = max(hit_m[k] - eps, 0.0)
            nx = x[i] + t * math.cos(move_dir[i])
            ny = y[i] + t * math.sin(move_dir[i])
        else:
            nx = out[i, 0]
            ny = out[i, 1]
        c = int(math.floor((nx - origin_x_m) / cell_m))
        r = int(math.floor((ny - origin_y_m) / cell_m))
        if 0 <= r < rows and 0 <= c < cols and not blocked[r, c]:
            out[i, 0] = nx
            out[i, 1] = ny
        else:
            out[i, 0] = x[i]
            out[i, 1] = y[i]


@numba.njit(cache=True)
def points_entropy(
    x: NDArray[np.float64], y: NDArray[np.float64], cell_m: float, origin_x_m: float, origin_y_m: float,
    cols: int, counts: NDArray[np.int32],
) -> float:
    """:func:`grid_entropy` of points binned straight from their coordinates (no cell arrays)."""
    n = x.size
    flat = np.empty(n, np.int64)
    size = counts.size
    for i in range(n):
        c = int(math.floor((x[i] - origin_x_m) / cell_m))
        r = int(math.floor((y[i] - origin_y_m) / cell_m))
        f = r * cols + c
        flat[i] = min(max(f, 0), size - 1)
    return grid_entropy(flat, counts)


@numba.njit(cache=True)
def vfh_histogram(
    dist_m: NDArray[np.float64],
    bin_idx: NDArray[np.int64],
    base_mag: NDArray[np.float64],
    sector_lo: NDArray[np.int64],
    sector_hi: NDArray[np.int64],
    bins_m: NDArray[np.float64],
    half_cell_m: float,
    safety_m: float,
    hist_size: int,
    hist: NDArray[np.float64],
    behind: NDArray[np.bool_],
) -> bool:
    """VFH+ steps 1 and 2 (``controller.vfh``): mark cells at or beyond the laser range (``behind``) and
    add their magnitude to the sectors ``sector_lo .. sector_hi`` (inclusive, modulo ``hist_size``; empty
    when lo > hi + hist_size). Returns True, with the histogram unfinished, as soon as an obstacle cell lies
    within ``safety_m``: Player's "something's inside our safety distance"."""
    for s in range(hist_size):
        hist[s] = 0.0
    for i in range(dist_m.size):
        b = dist_m[i] + half_cell_m > bins_m[bin_idx[i]]
        behind[i] = b
        if not b:
            continue
        if dist_m[i] < safety_m:
            return True
        m = base_mag[i]
        for s in range(sector_lo[i], sector_hi[i] + 1):
            hist[s % hist_size] += m
    return False


def warm_up() -> None:
    """Compile (or load from the cache) every kernel on tiny inputs."""
    one = np.zeros(1)
    footprint_hits(one, one, one, one, one, one + 1.0, one + 1.0, one - 1.0, one + 1.0, np.ones((1, 2)), np.array([2]))
    seen = np.zeros((2, 2), dtype=np.bool_)
    mark_beams(seen, ~seen, 1.0, 0.0, 0.0, 0.5, 0.5, one, one + 1.0)
    grid_entropy(np.zeros(2, dtype=np.int64), np.zeros(4, dtype=np.int32))
    points_entropy(one, one, 1.0, 0.0, 0.0, 2, np.zeros(4, dtype=np.int32))
    out = np.zeros((1, 3))
    crossing = advance_particles(one, one, one, one, one, 0.1, 1.0, 0.0, 0.0, out, one.copy(), one.copy())
    settle_particles(one, one, out, np.flatnonzero(crossing), one.copy(), one.copy(), one.copy(), seen, 1.0, 0.0, 0.0)
    vfh_histogram(
        one + 1.0, np.zeros(1, np.int64), one, np.zeros(1, np.int64), np.zeros(1, np.int64), one, 0.05, 0.4, 2,
        np.zeros(2), np.zeros(1, np.bool_),
    )
