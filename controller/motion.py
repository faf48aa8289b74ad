"""Step 1 of the brain: the target's motion model, paper section 2.2.1.

Each particle is a hypothesis ``(x_m, y_m, theta_rad)`` of the target's pose. Once a tick it moves along
its (noisy) heading by a distance drawn from two half-Gaussians that peak at the last observed
displacement r_t:

- pick G1 or G2 with probability 1/2;
- G1 (mu = r_t, sigma1) gives distances below r_t, G2 (mu = r_t, sigma2) distances above: a draw on the
  wrong side of r_t is mirrored to "a value that has the same probability" on the right side, so a
  sample is ``mu - sigma1 |z|`` or ``mu + sigma2 |z|`` with z standard normal (:func:`sample_distances`);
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
"""

from __future__ import annotations

from collections import deque

import numpy as np
from numpy.typing import NDArray

from controller.kernels import advance_particles, half_gaussians, settle_particles
from fleet.grid import Grid, cast_rays_unchecked


def sample_distances(
    mu_m: float, sigma1_m: float, sigma2_m: float, n: int, rng: np.random.Generator
) -> NDArray[np.float64]:
    """n draws from the paper's two half-Gaussians around ``mu_m`` (section 2.2.1, Figure 3).

    Half of the draws (in expectation) come from G1 and lie at or below mu with scale sigma1, the rest
    from G2 at or above mu with scale sigma2; each half is a mirrored, i.e. folded, Gaussian, so
    ``E|draw - mu| = sigma * sqrt(2 / pi)`` on each side. One standard normal z per particle does both
    jobs: the sign of z is the fair choice between G1 and G2 and is independent of |z|, so
    ``mu + sigma2 z`` for z > 0 and ``mu + sigma1 z`` for z < 0 is exactly "pick G1 or G2 with
    probability 1/2, then draw, mirroring a draw on the wrong side". :func:`predict` uses the same
    formula (``controller.kernels.half_gaussian``).
    """
    return half_gaussians(float(mu_m), float(sigma1_m), float(sigma2_m), rng.standard_normal(n))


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
    from :func:`sample_distances`' half-Gaussians, its heading gets N(0, heading_noise_rad^2) (wrapped
    to [-pi, pi)), and it travels that distance (negative: backwards) along the new heading.

    Walls: a segment that stays inside its start cell, or a free convex block of cells, cannot cross
    one; a segment into a blocked side neighbour meets it at their shared edge. Every other segment goes
    through the exact grid traversal of :func:`fleet.grid.cast_rays`, which finds where it first enters
    a blocked cell. A stopped particle stops a hair (1e-6 cell) short of the blocked cell, in the last
    free cell. A final check puts back any particle that rounding would leave in a blocked
    cell, so the invariant "every particle in a free cell, no segment through a wall" holds exactly.
    The arithmetic runs in ``controller.kernels``.
    """
    n = particles.shape[0]
    p = np.ascontiguousarray(particles, dtype=np.float64)
    z = rng.standard_normal((2, n), dtype=np.float32)  # noise: single precision is plenty, and faster
    out = np.empty((n, 3), dtype=np.float64)
    move_dir = np.empty(n, dtype=np.float64)
    travel = np.empty(n, dtype=np.float64)
    g = target_grid
    cell, ox, oy = float(g.cell_m), float(g.origin_x_m), float(g.origin_y_m)
    risky = advance_particles(
        p,
        z,
        float(mu_m),
        float(sigma1_m),
        float(sigma2_m),
        float(heading_noise_rad),
        g.blocked,
        cell,
        ox,
        oy,
        out,
        move_dir,
        travel,
    )
    idx = np.flatnonzero(risky)
    if idx.size:
        x = p[:, 0]
        y = p[:, 1]
        hit_m = cast_rays_unchecked(g, x[idx], y[idx], move_dir[idx], float(travel[idx].max()) + 1e-9)
        settle_particles(
            np.ascontiguousarray(x),
            np.ascontiguousarray(y),
            out,
            idx,
            hit_m,
            move_dir,
            travel,
            g.blocked,
            cell,
            ox,
            oy,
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
