"""Compiled loops of the brain (numba), used only where a measurement showed numpy too slow.

Measured with numpy on the 467 x 127 grid (b2_tasc at 0.15 m), 4000 particles, one robot with three
teammates, before these kernels existed (2-core machine, under load from a parallel job, so read the
figures as relative): the whole step took 2.7 ms against the 1 ms budget, of which

- footprint tests, four footprints over 4000 particles (arctan2, hypot, beam lookup): 170 us
  (:func:`footprint_hits`);
- coverage rasterisation for ``seen_fraction``: 175 us *per footprint* (:func:`mark_beams`);
- the entropy histogram (``np.bincount`` over 59,000 cells, then a scan of them): 130 us
  (:func:`grid_entropy`, :func:`points_entropy`);
- the motion model (two normal draws, then about twenty array passes: noise, wrap, cos, sin, cell
  tests before and after, the ray casts' gathers and scatters): 350 to 570 us
  (:func:`advance_particles`, :func:`settle_particles`);
- the VFH+ primary histogram as a dense (cells x sectors) product, and the turning-circle masks:
  150 us (:func:`vfh_histogram`);
- eqs. 6 to 8 over the force subset as some twenty small array operations: 35 to 65 us
  (:func:`coordinated_pull`); resampling with 0/1 weights, cumulative sum, search and gather: 60 us
  (:func:`resample_survivors`).

The direction walk of section 3.2 (:func:`descend_entries`) is a loop over cells by nature and was
written compiled from the start. Each kernel does the same arithmetic as the numpy it replaced (the
tests hold the compiled versions to the readable ones where both exist), in one pass and without
temporaries. The grid traversal itself stays in ``fleet.grid`` (one implementation for the whole
fleet): :func:`cast_rays_trusted` calls its kernel without the public wrapper's argument checks.
``cache=True``: a process after the first loads the machine code from ``__pycache__``;
:func:`warm_up` compiles or loads all of them.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numpy.typing import NDArray

import fleet.grid as fleet_grid


@numba.njit(cache=True)
def _floor_int(v: float) -> int:
    """floor as an int (numba's ``math.floor`` returns a float)."""
    return int(math.floor(v))  # noqa: RUF046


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
    margin_m: float,
) -> NDArray[np.bool_]:
    """True for each point inside any footprint k (see ``controller.weighting.Footprint``).

    Footprint k: origin (fx, fy), heading fth, half field of view fhalf, range frange, and a beam fan
    starting at fang0 (relative to the heading) every finc, with ranges ``franges[k, :fnb[k]]``. A point
    is inside when within the range and the field of view and nearer than the beam range at its bearing
    (linearly interpolated between the two beams either side) plus ``margin_m``.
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
            while rel >= math.pi:
                rel -= two_pi
            while rel < -math.pi:
                rel += two_pi
            if abs(rel) > fhalf[k]:
                continue
            nb = fnb[k]
            f = (rel - fang0[k]) / finc[k] if finc[k] > 0.0 else 0.0
            if f <= 0.0:
                beam = franges[k, 0]
            elif f >= nb - 1:
                beam = franges[k, nb - 1]
            else:
                i0 = int(f)
                t = f - i0
                beam = (1.0 - t) * franges[k, i0] + t * franges[k, i0 + 1]
            if math.sqrt(d2) < beam + margin_m:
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
    step_cells: float,
) -> int:
    """Mark free cells along each beam (steps of ``step_cells`` cells up to its reach) as seen; return how
    many are new."""
    rows, cols = seen.shape
    step = step_cells * cell_m
    new = 0
    for b in range(angles_rad.size):
        c = math.cos(angles_rad[b])
        s = math.sin(angles_rad[b])
        t = 0.0
        while t < reach_m[b]:
            col = _floor_int((x_m + t * c - origin_x_m) / cell_m)
            row = _floor_int((y_m + t * s - origin_y_m) / cell_m)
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
def half_gaussian(mu_m: float, sigma1_m: float, sigma2_m: float, z: float) -> float:
    """The paper's two-half-Gaussian draw from one standard normal z (``controller.motion``)."""
    return mu_m + (sigma2_m if z > 0.0 else sigma1_m) * z


@numba.njit(cache=True)
def half_gaussians(
    mu_m: float, sigma1_m: float, sigma2_m: float, z: NDArray[np.float64]
) -> NDArray[np.float64]:
    """:func:`half_gaussian` over an array of standard normals."""
    out = np.empty(z.size)
    for i in range(z.size):
        out[i] = half_gaussian(mu_m, sigma1_m, sigma2_m, z[i])
    return out


@numba.njit(cache=True)
def _blocked_at(blocked: NDArray[np.bool_], r: int, c: int) -> bool:
    rows, cols = blocked.shape
    return r < 0 or r >= rows or c < 0 or c >= cols or blocked[r, c]


@numba.njit(cache=True)
def advance_particles(
    particles: NDArray[np.float64],
    z: NDArray[np.floating],
    mu_m: float,
    sigma1_m: float,
    sigma2_m: float,
    heading_noise_rad: float,
    blocked: NDArray[np.bool_],
    cell_m: float,
    origin_x_m: float,
    origin_y_m: float,
    out: NDArray[np.float64],
    move_dir: NDArray[np.float64],
    travel: NDArray[np.float64],
) -> NDArray[np.bool_]:
    """The motion model's arithmetic (``controller.motion.predict``) before walls.

    ``z`` is (2, N) standard normals (float32 or float64): row 0 the distance draw, row 1 the heading noise. Fills ``out``
    (N, 3) with the unobstructed new poses, ``move_dir`` and ``travel`` with each segment's direction
    and length, and returns True where the segment needs the exact grid traversal. It does not when it
    ends in its start cell, or in a free 4-neighbour (the two cells form a convex rectangle), or in a
    free diagonal neighbour whose two shared neighbours are free too (a free convex 2 x 2 block). One
    that ends in a *blocked* 4-neighbour crosses exactly one edge, the one the two cells share, so the
    stop is computed here (a third of a cloud can be pressing on walls, section 2.2.1's rule keeps their
    headings). Every other segment is flagged.
    """
    n = particles.shape[0]
    risky = np.zeros(n, np.bool_)
    two_pi = 2.0 * math.pi
    for i in range(n):
        x = particles[i, 0]
        y = particles[i, 1]
        d = half_gaussian(mu_m, sigma1_m, sigma2_m, z[0, i])
        t = particles[i, 2] + heading_noise_rad * z[1, i]
        while t >= math.pi:
            t -= two_pi
        while t < -math.pi:
            t += two_pi
        a = t + math.pi if d < 0.0 else t
        length = abs(d)
        ca = math.cos(a)
        sa = math.sin(a)
        nx = x + length * ca
        ny = y + length * sa
        out[i, 0] = nx
        out[i, 1] = ny
        out[i, 2] = t
        move_dir[i] = a
        travel[i] = length
        # divisions, exactly as Grid.cell_of, so that "same cell" agrees with the grid to the last bit
        c0 = _floor_int((x - origin_x_m) / cell_m)
        r0 = _floor_int((y - origin_y_m) / cell_m)
        c1 = _floor_int((nx - origin_x_m) / cell_m)
        r1 = _floor_int((ny - origin_y_m) / cell_m)
        dr = r1 - r0
        dc = c1 - c0
        if dr == 0 and dc == 0:
            continue
        if abs(dr) > 1 or abs(dc) > 1:
            risky[i] = True
        elif dr != 0 and dc != 0:
            # a diagonal step: free only if the 2 x 2 block is; else the exact traversal decides
            risky[i] = (
                _blocked_at(blocked, r1, c1) or _blocked_at(blocked, r0, c1) or _blocked_at(blocked, r1, c0)
            )
        elif _blocked_at(blocked, r1, c1):
            # into a blocked 4-neighbour: the segment leaves the start cell through the shared edge and
            # that edge is where it meets the obstacle; stop a hair (1e-6 cell) short, as settle_particles
            if dc != 0:
                edge = origin_x_m + (c0 + (1 if dc > 0 else 0)) * cell_m
                t_hit = (edge - x) / ca
            else:
                edge = origin_y_m + (r0 + (1 if dr > 0 else 0)) * cell_m
                t_hit = (edge - y) / sa
            t_stop = max(t_hit - 1e-6 * cell_m, 0.0)
            sx = x + t_stop * ca
            sy = y + t_stop * sa
            if _floor_int((sx - origin_x_m) / cell_m) == c0 and _floor_int((sy - origin_y_m) / cell_m) == r0:
                out[i, 0] = sx
                out[i, 1] = sy
            else:
                out[i, 0] = x
                out[i, 1] = y
    return risky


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
        c = _floor_int((nx - origin_x_m) / cell_m)
        r = _floor_int((ny - origin_y_m) / cell_m)
        if 0 <= r < rows and 0 <= c < cols and not blocked[r, c]:
            out[i, 0] = nx
            out[i, 1] = ny
        else:
            out[i, 0] = x[i]
            out[i, 1] = y[i]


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
        c = _floor_int((points[i, 0] - origin_x_m) / cell_m)
        r = _floor_int((points[i, 1] - origin_y_m) / cell_m)
        f = r * cols + c
        flat[i] = min(max(f, 0), size - 1)
    return grid_entropy(flat, counts)


@numba.njit(cache=True)
def _visible(
    r: int,
    c: int,
    x0: float,
    y0: float,
    ray0: float,
    ray_inc: float,
    rays: NDArray[np.float64],
    range_cells: float,
) -> bool:
    """Is cell (r, c)'s centre visible from (x0, y0) (grid units): nearer than both rays either side."""
    dx = c + 0.5 - x0
    dy = r + 0.5 - y0
    d = math.sqrt(dx * dx + dy * dy)
    if d > range_cells:
        return False
    n = rays.size
    f = (math.atan2(dy, dx) - ray0) / ray_inc
    f -= n * math.floor(f / n)
    i0 = int(f) % n
    i1 = (i0 + 1) % n
    return d < min(rays[i0], rays[i1])


@numba.njit(cache=True)
def descend_entries(
    dist: NDArray[np.int32],
    entry: NDArray[np.int32],
    cells_r: NDArray[np.int64],
    cells_c: NDArray[np.int64],
    r0: int,
    c0: int,
    radius2: float,
    max_steps: int,
    rays: NDArray[np.float64],
    ray0: float,
    ray_inc: float,
    sight_cells: float,
    path: NDArray[np.int32],
    out_r: NDArray[np.int64],
    out_c: NDArray[np.int64],
) -> int:
    """Section 3.2's walk, per cell: step to the lowest-valued 4-neighbour until the walk may stop.

    It stops at a cell inside the lookahead circle (centre within ``sqrt(radius2)`` cells of the robot's
    cell *and* map distance at most ``max_steps``: a cell behind a thin wall is near only in straight
    line) or at a cell in plain sight of the robot's cell: ``rays`` is a full circle of ray ranges (grid
    units) from the robot's cell centre, ray k at ``ray0 + k * ray_inc``, and a cell within
    ``sight_cells`` and nearer than both rays either side of its bearing is in sight. ``dist`` is a
    flood fill from (r0, c0) (-1 unreachable); ``entry`` (flat, -1 = unknown) memoises each visited
    cell's stopping cell as a flat index, so paths that merge are walked once per fill. Among the
    neighbours one step nearer (there is always one) the walk takes the one nearest, in straight line, to
    the robot's cell. ``path`` is scratch of the grid's size. Writes the stopping cells of the cells into
    ``out_r``/``out_c`` (-1 when unreachable) and returns the number of cells newly walked.
    """
    rows, cols = dist.shape
    x0 = c0 + 0.5
    y0 = r0 + 0.5
    walked = 0
    for k in range(cells_r.size):
        r = cells_r[k]
        c = cells_c[k]
        if r < 0 or r >= rows or c < 0 or c >= cols or dist[r, c] < 0:
            out_r[k] = -1
            out_c[k] = -1
            continue
        n = 0
        while True:
            i = r * cols + c
            e = entry[i]
            if e >= 0:
                break
            dr0 = r - r0
            dc0 = c - c0
            inside = dr0 * dr0 + dc0 * dc0 <= radius2 and dist[r, c] <= max_steps
            if inside or _visible(r, c, x0, y0, ray0, ray_inc, rays, sight_cells):
                e = i
                entry[i] = i
                break
            path[n] = i
            n += 1
            d = dist[r, c] - 1
            best_r = -1
            best_c = -1
            best_d2 = 1 << 62
            for q in range(4):
                if q == 0:
                    rr, cc = r + 1, c
                elif q == 1:
                    rr, cc = r - 1, c
                elif q == 2:
                    rr, cc = r, c - 1
                else:
                    rr, cc = r, c + 1
                if rr < 0 or rr >= rows or cc < 0 or cc >= cols or dist[rr, cc] != d:
                    continue
                d2 = (rr - r0) * (rr - r0) + (cc - c0) * (cc - c0)
                if d2 < best_d2:
                    best_d2 = d2
                    best_r = rr
                    best_c = cc
            r = best_r
            c = best_c
        for j in range(n):
            entry[path[j]] = e
        walked += n
        out_r[k] = e // cols
        out_c[k] = e - (e // cols) * cols
    return walked


@numba.njit(cache=True)
def resample_survivors(
    particles: NDArray[np.float64], alive: NDArray[np.bool_], u: float
) -> NDArray[np.float64]:
    """Systematic resampling with 0/1 weights, gathered: ``controller.resample.systematic_resample_survivors``
    in one pass (pointer i takes survivor floor((u + i) k / N)), returning the new (N, 3) particles."""
    n = alive.size
    survivors = np.empty(n, np.int64)
    k = 0
    for i in range(n):
        if alive[i]:
            survivors[k] = i
            k += 1
    out = np.empty((n, particles.shape[1]))
    scale = k / n
    for i in range(n):
        j = int((u + i) * scale)
        if j > k - 1:
            j = k - 1
        src = survivors[j]
        for c in range(particles.shape[1]):
            out[i, c] = particles[src, c]
    return out


@numba.njit(cache=True)
def coordinated_pull(
    own_d: NDArray[np.float64],
    dirs: NDArray[np.float64],
    mate_d: NDArray[np.float64],
    prio: NDArray[np.float64],
    sigma_m: float,
    contrast: float,
) -> tuple[float, float, float]:
    """Eqs. 6, 7 (normalised by the spread of V) and 8 in one pass: (sum x, sum y, sum of magnitudes).

    The same arithmetic as ``controller.forces.eq6_values`` and ``eq7_magnitudes`` (the readable
    definitions, which the tests hold this to), for the particles with a finite own distance.
    """
    n = own_d.size
    k = mate_d.shape[0]
    peak = 1.0 / (sigma_m * math.sqrt(2.0 * math.pi))
    a = -0.5 / (sigma_m * sigma_m)
    v = np.empty(n)
    v_min = math.inf
    v_max = -math.inf
    for j in range(n):
        d = own_d[j]
        if not math.isfinite(d):
            v[j] = math.nan
            continue
        f_own = peak * math.exp(a * d * d)
        acc = 0.0
        for i in range(k):
            di = mate_d[i, j]
            if di > d:
                acc -= prio[i] * f_own
            else:
                acc += prio[i] * peak * math.exp(a * di * di)
        v[j] = acc
        v_min = min(v_min, acc)
        v_max = max(v_max, acc)
    spread = v_max - v_min
    sx = 0.0
    sy = 0.0
    total = 0.0
    for j in range(n):
        if math.isnan(v[j]):
            continue
        z = contrast * (v[j] - v_min) / spread if spread > 0.0 else 0.0
        m = math.exp(-z * z)
        sx += m * dirs[j, 0]
        sy += m * dirs[j, 1]
        total += m
    return sx, sy, total


@numba.njit(cache=True)
def unit_vectors_to_cells(
    er: NDArray[np.int64],
    ec: NDArray[np.int64],
    x_m: float,
    y_m: float,
    cell_m: float,
    origin_x_m: float,
    origin_y_m: float,
) -> NDArray[np.float64]:
    """(n, 2) unit vectors from (x_m, y_m) to the centres of cells (er, ec); zero for -1 or a zero vector."""
    n = er.size
    out = np.zeros((n, 2))
    for k in range(n):
        if er[k] < 0:
            continue
        dx = origin_x_m + (ec[k] + 0.5) * cell_m - x_m
        dy = origin_y_m + (er[k] + 0.5) * cell_m - y_m
        norm = math.sqrt(dx * dx + dy * dy)
        if norm > 1e-12:
            out[k, 0] = dx / norm
            out[k, 1] = dy / norm
    return out


@numba.njit(cache=True)
def vfh_histogram(
    dist_m: NDArray[np.float64],
    bin_idx: NDArray[np.int64],
    base_mag: NDArray[np.float64],
    sector_lo: NDArray[np.int64],
    sector_hi: NDArray[np.int64],
    right_m: NDArray[np.float64],
    fwd_m: NDArray[np.float64],
    dir_deg: NDArray[np.float64],
    bins_m: NDArray[np.float64],
    half_cell_m: float,
    safety_m: float,
    r_min_m: float,
    blocked_radius_m: float,
    hist_size: int,
    hist: NDArray[np.float64],
    phi: NDArray[np.float64],
) -> bool:
    """VFH+ steps 1, 2 and the limits of step 4 (``controller.vfh``), in one pass over the window's cells.

    A cell at or beyond the laser range in its direction is an obstacle; its magnitude goes to the
    sectors ``sector_lo .. sector_hi`` (inclusive, modulo ``hist_size``; none when lo > hi) of ``hist``.
    ``phi`` receives (phi_right, phi_left): the largest direction below 90 degrees of an obstacle cell
    inside the right turning circle (centre ``r_min_m`` to the right, radius ``blocked_radius_m``) and the
    smallest at or above 90 inside the left one (defaults 0 and 180). Returns True, unfinished, as soon as
    an obstacle cell lies within ``safety_m``: Player's "something's inside our safety distance".
    """
    for s in range(hist_size):
        hist[s] = 0.0
    phi_right = 0.0
    phi_left = 180.0
    rr2 = blocked_radius_m * blocked_radius_m
    for i in range(dist_m.size):
        if dist_m[i] + half_cell_m <= bins_m[bin_idx[i]]:
            continue
        if dist_m[i] < safety_m:
            return True
        m = base_mag[i]
        for s in range(sector_lo[i], sector_hi[i] + 1):
            hist[s % hist_size] += m
        a = dir_deg[i]
        if a < 90.0:
            dx = right_m[i] - r_min_m
            if dx * dx + fwd_m[i] * fwd_m[i] < rr2 and a > phi_right:
                phi_right = a
        else:
            dx = right_m[i] + r_min_m
            if dx * dx + fwd_m[i] * fwd_m[i] < rr2 and a < phi_left:
                phi_left = a
    phi[0] = phi_right
    phi[1] = phi_left
    return False


def warm_up() -> None:
    """Compile (or load from the cache) every kernel on tiny inputs, ``fleet.grid``'s included."""
    fleet_grid.warm_up()
    one = np.zeros(1)
    footprint_hits(
        one,
        one,
        one,
        one,
        one,
        one + 1.0,
        one + 1.0,
        one - 1.0,
        one + 1.0,
        np.ones((1, 2)),
        np.array([2]),
        0.05,
    )
    seen = np.zeros((2, 2), dtype=np.bool_)
    mark_beams(seen, ~seen, 1.0, 0.0, 0.0, 0.5, 0.5, one, one + 1.0, 0.5)
    grid_entropy(np.zeros(2, dtype=np.int64), np.zeros(4, dtype=np.int32))
    points_entropy(np.zeros((1, 3)), 1.0, 0.0, 0.0, 2, np.zeros(4, dtype=np.int32))
    out = np.zeros((1, 3))
    half_gaussians(0.1, 0.1, 0.1, one)
    crossing = advance_particles(
        np.zeros((1, 3)),
        np.zeros((2, 1)),
        0.1,
        0.1,
        0.1,
        0.1,
        seen,
        1.0,
        0.0,
        0.0,
        out,
        one.copy(),
        one.copy(),
    )
    settle_particles(
        one, one, out, np.flatnonzero(crossing), one.copy(), one.copy(), one.copy(), seen, 1.0, 0.0, 0.0
    )
    descend_entries(
        np.zeros((1, 1), np.int32),
        np.full(1, -1, np.int32),
        np.zeros(1, np.int64),
        np.zeros(1, np.int64),
        0,
        0,
        1.0,
        1,
        np.ones(4),
        0.0,
        1.5707963,
        1.0,
        np.zeros(1, np.int32),
        np.zeros(1, np.int64),
        np.zeros(1, np.int64),
    )
    resample_survivors(np.zeros((1, 3)), np.ones(1, np.bool_), 0.5)
    coordinated_pull(one, np.zeros((1, 2)), np.ones((1, 1)), one + 1.0, 3.0, 2.0)
    unit_vectors_to_cells(np.zeros(1, np.int64), np.zeros(1, np.int64), 0.0, 0.0, 1.0, 0.0, 0.0)
    vfh_histogram(
        one + 1.0,
        np.zeros(1, np.int64),
        one,
        np.zeros(1, np.int64),
        np.zeros(1, np.int64),
        one,
        one,
        one,
        one,
        0.05,
        0.4,
        0.1,
        0.5,
        2,
        np.zeros(2),
        np.zeros(2),
    )
