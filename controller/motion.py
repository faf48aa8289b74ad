"""Step 1 of the brain: the target's motion model, paper section 2.2.1.

Each particle is a hypothesis ``(x_m, y_m, theta_rad)`` of the target's pose. Once a tick it moves along
its (noisy) heading by a distance drawn from two half-Gaussians that peak at the last observed
displacement r_t:

- pick G1 or G2 with probability 1/2;
- G1 (mu = r_t, sigma1) gives distances below r_t, G2 (mu = r_t, sigma2) distances above: a draw on the
  wrong side of r_t is mirrored to "a value that has the same probability" on the right side, so a
  sample is ``mu - sigma1 |z|`` or ``mu + sigma2 |z|`` with z standard normal (:func:`half_gaussian`);
- sigma1 = sigma2 while the target is seen (paper: "when the target is observed sigma1 would be equal
  to sigma2"); the experiments use sigma2 = mu, sigma1 = mu / 3;
- Gaussian noise is added to the heading (:func:`predict`).

A draw below zero moves the particle backwards ("the intruder can stop or move backward"). Particles
only move through free space: when the segment from the old to the new position meets an obstacle
(``s_t s_{t-1} ∩ C_obs != ∅``) the particle stops at the last free point on the segment, "the nearest
point in the free space in its direction of movement", and keeps its noisy heading (Figure 4). The free
space here is the *reachable* free space (``Grid`` built from ``~free``), so no particle ever leaves the
region the target can occupy.

r_t comes from successive observations of the target (:class:`SpeedEstimator`); before the first, the
prior is the target's top speed (``BrainParams.prior_speed_mps``).

The arithmetic runs in one compiled loop (numba, ``cache=True``), :func:`advance_particles`, which
also walks the grid for the segments that may meet a wall (:func:`fleet.grid.cast_ray_m`, the ray
casts' own traversal): one pass over the particles, from the noise to the wall stops, instead of some
twenty array passes in numpy.
"""

from __future__ import annotations

import math
from collections import deque

import numba
import numpy as np
from numpy.typing import NDArray

from fleet import portable_math as pm
from fleet.grid import Grid, cast_ray_m, cell_index, fold_angle_rad


def predict(
    particles: NDArray[np.float64],
    mu_m: float,
    sigma1_m: float,
    sigma2_m: float,
    heading_noise_rad: float,
    target_grid: Grid,
    rng: np.random.Generator,
) -> NDArray[np.float64]:
    """One step of the motion model for every particle; returns a new (N, 3) array.

    ``particles`` is ``(N, 3)``: x_m, y_m, theta_rad, every one in a free cell of ``target_grid`` (the
    space the target can be in: blocked = not reachable free space). Each particle draws its distance
    from the two half-Gaussians (:func:`half_gaussian`), its heading gets N(0, heading_noise_rad^2) (wrapped
    to [-pi, pi)), and it travels that distance (negative: backwards) along the new heading.

    Walls: a segment that stays inside its start cell, or a free convex block of cells, cannot cross
    one; a segment into a blocked side neighbour meets it at their shared edge. Every other segment goes
    through the exact grid traversal of :func:`fleet.grid.cast_rays` (its per-ray step,
    :func:`fleet.grid.cast_ray_m`), which finds where it first enters a blocked cell. A stopped
    particle stops a hair (1e-6 cell) short of the blocked cell, in the last free cell. A final check
    puts back any particle that rounding would leave in a blocked cell, so the invariant "every
    particle in a free cell, no segment through a wall" holds exactly.
    The arithmetic runs in :func:`advance_particles`.
    """
    n = particles.shape[0]
    p = np.ascontiguousarray(particles, dtype=np.float64)
    z = rng.standard_normal((2, n), dtype=np.float32)  # noise: single precision is plenty, and faster
    out = np.empty((n, 3), dtype=np.float64)
    g = target_grid
    advance_particles(
        particles=p,
        z=z,
        mu_m=float(mu_m),
        sigma1_m=float(sigma1_m),
        sigma2_m=float(sigma2_m),
        heading_noise_rad=float(heading_noise_rad),
        blocked=g.blocked,
        flat=g._padded_flat,
        cell_m=float(g.cell_m),
        origin_x_m=float(g.origin_x_m),
        origin_y_m=float(g.origin_y_m),
        out=out,
    )
    return out


class SpeedEstimator:
    """r_t, the target's displacement per tick, from successive observations (section 2.2.1).

    Keeps the unbroken run of sightings (time, x, y) of the last ``window_s`` seconds. The speed is the
    straight-line displacement between the run's first and last sighting over the time between them;
    r_t = speed * dt. A tick without a sighting ends the run but keeps the last speed: after the target
    is lost the particles keep moving at its last observed speed, which is the paper's model. Before
    any observation the speed is ``prior_speed_mps``. The speed never drops below ``min_speed_mps``.
    """

    def __init__(self, prior_speed_mps: float, min_speed_mps: float, window_s: float) -> None:
        self.speed_mps = max(prior_speed_mps, min_speed_mps)
        self.min_speed_mps = min_speed_mps
        self.window_s = window_s
        self._run: deque[tuple[float, float, float]] = deque()

    def update(self, t_s: float, xy: tuple[float, float] | None) -> float:
        """Record this tick's target position (or None when unseen); return the speed estimate, m/s."""
        if xy is None:
            self._run.clear()
            return self.speed_mps
        self._run.append((t_s, float(xy[0]), float(xy[1])))
        while len(self._run) > 2 and t_s - self._run[1][0] >= self.window_s:
            self._run.popleft()
        t0, x0, y0 = self._run[0]
        if t_s > t0:
            speed = float(np.hypot(xy[0] - x0, xy[1] - y0)) / (t_s - t0)
            self.speed_mps = max(speed, self.min_speed_mps)
        return self.speed_mps


# --------------------------------------------------------------------------------------------------
# The compiled loops of predict


@numba.njit(cache=True)
def half_gaussian(mu_m: float, sigma1_m: float, sigma2_m: float, z: float) -> float:
    """The paper's two-half-Gaussian draw around ``mu_m`` from one standard normal z (section 2.2.1,
    Figure 3).

    Half of the draws (in expectation) come from G1 and lie at or below mu with scale sigma1, the rest
    from G2 at or above mu with scale sigma2; each half is a mirrored, i.e. folded, Gaussian, so
    ``E|draw - mu| = sigma * sqrt(2 / pi)`` on each side. One standard normal z per particle does both
    jobs: the sign of z is the fair choice between G1 and G2 and is independent of |z|, so
    ``mu + sigma2 z`` for z > 0 and ``mu + sigma1 z`` for z < 0 is exactly "pick G1 or G2 with
    probability 1/2, then draw, mirroring a draw on the wrong side".
    """
    return mu_m + (sigma2_m if z > 0.0 else sigma1_m) * z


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
    flat: NDArray[np.bool_],
    cell_m: float,
    origin_x_m: float,
    origin_y_m: float,
    out: NDArray[np.float64],
) -> None:
    """The motion model's arithmetic (:func:`predict`): fills ``out`` (N, 3) with the new poses.

    ``z`` is (2, N) standard normals (float32 or float64): row 0 the distance draw, row 1 the heading
    noise. ``blocked`` is the target grid's cells, ``flat`` the same grid's ``_padded_flat`` for the ray
    traversal. A segment needs no traversal when it ends in its start cell, or in a free 4-neighbour
    (the two cells form a convex rectangle), or in a free diagonal neighbour whose two shared neighbours
    are free too (a free convex 2 x 2 block). One that ends in a *blocked* 4-neighbour crosses exactly
    one edge, the one the two cells share, so the stop is computed here (a third of a cloud can be
    pressing on walls, section 2.2.1's rule keeps their headings). Every other segment goes through
    the exact traversal (:func:`fleet.grid.cast_ray_m`, cast a hair past its length) and stops
    1e-6 cell short of the blocked cell it meets; one that rounding would leave in a blocked cell
    stays put.
    """
    n = particles.shape[0]
    eps = 1e-6 * cell_m
    for i in range(n):
        x = particles[i, 0]
        y = particles[i, 1]
        d = half_gaussian(mu_m, sigma1_m, sigma2_m, z[0, i])
        t = fold_angle_rad(particles[i, 2] + heading_noise_rad * z[1, i])
        a = t + math.pi if d < 0.0 else t
        length = abs(d)
        sa, ca = pm.sincos(a)
        nx = x + length * ca
        ny = y + length * sa
        out[i, 0] = nx
        out[i, 1] = ny
        out[i, 2] = t
        # divisions, exactly as Grid.cell_of, so that "same cell" agrees with the grid to the last bit
        c0 = cell_index(x, origin_x_m, cell_m)
        r0 = cell_index(y, origin_y_m, cell_m)
        c1 = cell_index(nx, origin_x_m, cell_m)
        r1 = cell_index(ny, origin_y_m, cell_m)
        dr = r1 - r0
        dc = c1 - c0
        if dr == 0 and dc == 0:
            continue
        if abs(dr) > 1 or abs(dc) > 1:
            pass  # more than a neighbour away: the exact traversal decides
        elif dr != 0 and dc != 0:
            # a diagonal step: free only if the 2 x 2 block is; else the exact traversal decides
            if not (
                _blocked_at(blocked, r1, c1) or _blocked_at(blocked, r0, c1) or _blocked_at(blocked, r1, c0)
            ):
                continue
        elif _blocked_at(blocked, r1, c1):
            # into a blocked 4-neighbour: the segment leaves the start cell through the shared edge and
            # that edge is where it meets the obstacle; stop a hair (1e-6 cell) short
            if dc != 0:
                edge = origin_x_m + (c0 + (1 if dc > 0 else 0)) * cell_m
                t_hit = (edge - x) / ca
            else:
                edge = origin_y_m + (r0 + (1 if dr > 0 else 0)) * cell_m
                t_hit = (edge - y) / sa
            t_stop = max(t_hit - eps, 0.0)
            sx = x + t_stop * ca
            sy = y + t_stop * sa
            if cell_index(sx, origin_x_m, cell_m) == c0 and cell_index(sy, origin_y_m, cell_m) == r0:
                out[i, 0] = sx
                out[i, 1] = sy
            else:
                out[i, 0] = x
                out[i, 1] = y
            continue
        else:
            continue  # into a free 4-neighbour: the two cells form a convex rectangle
        # the exact traversal; a blocked cell beyond the segment's end reads as "no hit"
        hit_m = cast_ray_m(
            flat, blocked.shape[0], blocked.shape[1], cell_m, origin_x_m, origin_y_m, x, y, a, length + 1e-9
        )
        if hit_m < length:
            stop = max(hit_m - eps, 0.0)
            nx = x + stop * ca
            ny = y + stop * sa
        if _blocked_at(blocked, cell_index(ny, origin_y_m, cell_m), cell_index(nx, origin_x_m, cell_m)):
            out[i, 0] = x
            out[i, 1] = y
        else:
            out[i, 0] = nx
            out[i, 1] = ny
