"""Step 6 of the brain: the potential field, paper sections 3.2, 4 and 6.2.

Every tick a random subset of N_s particles (section 3: the update runs on all particles, the forces on
a subset, which is an unbiased sample of the cloud) pulls on the robot. Each particle's pull has a
magnitude and the direction of the field of section 3.2 (``controller.fields``).

One robot, eq. 5: a particle at map distance Delta pulls with the Gaussian
``F = exp(-Delta^2 / (2 sigma^2)) / (sigma sqrt(2 pi))``: near particles first, but a dense far cloud
can outweigh a few near ones.

Several robots, eqs. 6 to 8 (section 4). Particle n's value for robot j sums over the teammates i:
``-w_i F_nj`` where robot j is nearer (Delta_i > Delta_j), ``+w_i F_ni`` where teammate i is at least as
near. The more negative V, the more the particle is j's to visit: each robot takes the particles nearer
to it than to any teammate, in *map* distance (Figure 9), and a cloud between two robots is approached
from both sides (Figure 8b). Eq. 7 turns V into a positive magnitude, ``F_n,j = exp(-(V - V_min)^2)``,
and eq. 8 sums the vectors.

Eq. 7 as printed is not scale-free (``docs/architecture.md``, "The searcher's brain"): V is a sum of
eq. 5 values, at most 1/(sigma sqrt(2 pi)) each, so with sigma = 3 m V spans about +-0.13 and every
exp(-(V - V_min)^2) lies within 2 % of 1: each robot would feel the whole cloud, uncoordinated. Eq. 7
is therefore normalised here before the exponential, by the depth of this robot's most desirable
particle (:func:`eq7_scale`):
``F_n,j = exp(-(kappa (V_n - V_min) / |V_min|)^2)``, with kappa = ``coordination_contrast``.
The sign of V is the allocation of section 4 ("each robot selects a subset of its particle cloud to
visit, and ignores the rest"): negative for this robot's particles (nearer to it than to any teammate),
positive for a teammate's, and near 0 for particles far from everyone. So the most desirable particle
pulls with 1, this robot's own particles by how near they are, a far particle nobody is near (V ~ 0)
with e^-kappa^2, like eq. 5's fall-off, and a teammate's with less still. (Normalised by the spread
V_max - V_min instead, a far particle would sit mid-way between the two robots' particles and pull with
e^-1: the bulk of an unsearched cloud would outweigh a robot's own near particles, and every robot of
the team would head for the same bulk; ``tests/test_controller_forces.py`` holds that case.) When this
robot has no particle of its own (V_min >= 0) the spread ranks the least contested ones instead; if
all V are equal, all magnitudes are 1.

Section 6.2 (and the end of 3.2) against oscillation: "a strongly weighted vector in the direction of the
robot's current heading" is added to the force. :func:`steer` adds ``inertia_weight`` times the unit
heading to the *coherence* of the force, ``F_tot / sum_n |F_n|`` (a vector of length at most 1: 1 when
every particle pulls the same way, near 0 when two clouds balance). The sum is scale-free, and it damps
exactly Figure 16's case: between two clouds of nearly equal pull the heading wins and the robot
finishes the cloud it was heading for instead of turning back and forth.

Eqs. 6 to 8 run in one compiled pass over the force subset (:func:`coordinated_pull`, numba), where
numpy would make some twenty small array operations of it every tick, and eq. 5 in another
(:func:`single_pull`). Both take their exponentials from :mod:`fleet.portable_math` and sum in index
order, so a force has the same bits on every CPU (``docs/architecture.md``, "Same bytes on every
machine").
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np
from numpy.typing import NDArray

from fleet import portable_math as pm

SQRT_2PI = float(np.sqrt(2.0 * np.pi))


@numba.njit(cache=True)
def eq7_scale(v_min: float, v_max: float) -> float:
    """What V - V_min is measured in: |V_min| where this robot has particles of its own (V_min < 0),
    else the spread V_max - V_min (0: all V equal)."""
    return -v_min if v_min < 0.0 else v_max - v_min


@dataclass(frozen=True)
class Force:
    """The summed pull on the robot (eq. 8) and its coherence ``total / sum of magnitudes``."""

    total_xy: tuple[float, float]
    coherence_xy: tuple[float, float]


def single_robot_force(
    distance_m: NDArray[np.float64], directions: NDArray[np.float64], sigma_m: float
) -> Force:
    """Eq. 5 forces summed (eq. 8 with eq. 5 magnitudes): the one-robot case.

    The coherence is computed relative to the nearest particle, so it stays defined when every eq. 5
    magnitude underflows (a cloud hundreds of sigmas away still has a direction).
    """
    finite = np.isfinite(distance_m)
    if not finite.any():
        return Force((0.0, 0.0), (0.0, 0.0))
    d = np.ascontiguousarray(distance_m[finite], dtype=np.float64)
    u = np.ascontiguousarray(directions[finite], dtype=np.float64)
    d_min = float(d.min())
    sx, sy, total = single_pull(d, u, d_min, float(sigma_m))
    q = d_min / sigma_m
    scale = pm.exp(-0.5 * (q * q)) / (sigma_m * SQRT_2PI)
    return Force((sx * scale, sy * scale), (sx / total, sy / total))


def coordinated_force(
    own_distance_m: NDArray[np.float64],
    directions: NDArray[np.float64],
    mate_distances_m: NDArray[np.float64],
    mate_priorities: NDArray[np.float64],
    sigma_m: float,
    contrast: float,
) -> Force:
    """Eqs. 6, 7 (normalised) and 8: the pull on this robot in the presence of its teammates.

    Particles this robot cannot reach (infinite own distance) are left out. Computed in one compiled
    pass (:func:`coordinated_pull`).
    """
    sx, sy, total = coordinated_pull(
        own_distance_m=np.ascontiguousarray(own_distance_m, dtype=np.float64),
        directions=np.ascontiguousarray(directions, dtype=np.float64),
        mate_distances_m=np.ascontiguousarray(mate_distances_m, dtype=np.float64),
        mate_priorities=np.ascontiguousarray(mate_priorities, dtype=np.float64),
        sigma_m=float(sigma_m),
        contrast=float(contrast),
    )
    if not total > 0:
        return Force((0.0, 0.0), (0.0, 0.0))
    return Force((sx, sy), (sx / total, sy / total))


def steer(force: Force, heading_rad: float, inertia_weight: float) -> tuple[float, float]:
    """Section 6.2: unit steering direction = coherence + inertia_weight * heading, normalised.

    With no pull at all the robot keeps its heading.
    """
    sin_h, cos_h = pm.sincos(float(heading_rad))
    sx = force.coherence_xy[0] + inertia_weight * cos_h
    sy = force.coherence_xy[1] + inertia_weight * sin_h
    norm = float(np.hypot(sx, sy))
    if norm < 1e-12:
        return cos_h, sin_h
    return sx / norm, sy / norm


# --------------------------------------------------------------------------------------------------
# The compiled loops of single_robot_force and coordinated_force


@numba.njit(cache=True)
def single_pull(
    distance_m: NDArray[np.float64], directions: NDArray[np.float64], d_min_m: float, sigma_m: float
) -> tuple[float, float, float]:
    """Eq. 5 relative to the nearest particle, summed in index order: (sum x, sum y, sum of
    magnitudes) of ``exp(-(d^2 - d_min^2) / (2 sigma^2))`` times each direction (``directions`` is
    (n, 2)); the nearest particle's magnitude is 1, so the sums never underflow to 0 all together."""
    a = -0.5 / (sigma_m * sigma_m)
    d2_min = d_min_m * d_min_m
    sx = 0.0
    sy = 0.0
    total = 0.0
    for j in range(distance_m.size):
        d = distance_m[j]
        m = pm.exp(a * (d * d - d2_min))
        sx += m * directions[j, 0]
        sy += m * directions[j, 1]
        total += m
    return sx, sy, total


@numba.njit(cache=True)
def coordinated_pull(
    own_distance_m: NDArray[np.float64],
    directions: NDArray[np.float64],
    mate_distances_m: NDArray[np.float64],
    mate_priorities: NDArray[np.float64],
    sigma_m: float,
    contrast: float,
) -> tuple[float, float, float]:
    """Eqs. 6, 7 (normalised, :func:`eq7_scale`) and 8 in one pass: (sum x, sum y, sum of magnitudes).

    For the particles with a finite own distance: particle n's value V sums ``-w_i F_own`` over the
    teammates i farther from it than this robot and ``+w_i F_i`` over the others (eq. 5's F), and pulls
    with ``exp(-(contrast (V - V_min) / eq7_scale)^2)``. ``tests/test_controller_forces.py`` holds it
    to readable numpy definitions of eqs. 5 to 7. ``mate_distances_m`` is (k, n), ``directions`` (n, 2).
    """
    own_d = own_distance_m
    mate_d = mate_distances_m
    prio = mate_priorities
    dirs = directions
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
        f_own = peak * pm.exp(a * d * d)
        acc = 0.0
        for i in range(k):
            di = mate_d[i, j]
            if di > d:
                acc -= prio[i] * f_own
            else:
                acc += prio[i] * peak * pm.exp(a * di * di)
        v[j] = acc
        v_min = min(v_min, acc)
        v_max = max(v_max, acc)
    scale = eq7_scale(v_min, v_max)
    sx = 0.0
    sy = 0.0
    total = 0.0
    for j in range(n):
        if math.isnan(v[j]):
            continue
        z = contrast * (v[j] - v_min) / scale if scale > 0.0 else 0.0
        m = pm.exp(-z * z)
        sx += m * dirs[j, 0]
        sy += m * dirs[j, 1]
        total += m
    return sx, sy, total
