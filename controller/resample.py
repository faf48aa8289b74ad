"""Step 4 of the brain: resampling, and respawning when the cloud is wiped out.

After reweighting (section 2.2.2) the cloud is a weighted sample; resampling turns it back into an
equally weighted one, so that every particle that survives keeps pulling on the robot in section 3 and
every eliminated one is gone. :func:`systematic_resample` is the low-variance scheme: one uniform draw
u ~ U[0, 1/N), pointers u + k/N, each particle taken as often as pointers fall in its share of the
cumulative weight; particle i is copied floor(N w_i) or ceil(N w_i) times, so the expected count is
exactly N w_i and a zero-weight particle is never taken. Vectorised as one ``searchsorted``.

The brain resamples every tick whose weights are not all equal (negative information always leaves 0/1
weights, so this is cheap, and a cleared particle must not survive to attract the robot); the metrics
report the effective sample size before resampling. With 0/1 weights :func:`resample_survivors` does
the same in one compiled pass (numba), gathering the particles too, with no weights, cumulative sum or
search.

If every particle has been eliminated, the target is not anywhere the cloud thought it could be: the
searchers have cleared the map (the paper's A2 run with no target). :func:`uniform_particles` respawns
the cloud over free space, excluding what is seen right now, and the brain reports ``map_cleared``.
"""

from __future__ import annotations

from collections.abc import Callable

import numba
import numpy as np
from numpy.typing import NDArray

from fleet import portable_math as pm


def normalise_log_weights(log_w: NDArray[np.float64]) -> NDArray[np.float64]:
    """Weights summing to 1 from log-weights (``-inf`` = eliminated); all zeros if all are ``-inf``."""
    top = np.max(log_w) if log_w.size else -np.inf
    if not np.isfinite(top):
        return np.zeros_like(log_w)
    w = pm.exp_array(log_w - top)  # numpy's exp would differ by CPU in the last bit
    return w / w.sum()


def effective_sample_size(weights: NDArray[np.float64]) -> float:
    """ESS = 1 / sum(w_i^2) for normalised weights; 0 for all-zero weights."""
    s = pm.dot(weights, weights)  # in index order: BLAS splits the sum by its CPU's vector width
    return 1.0 / s if s > 0 else 0.0


def systematic_resample(weights: NDArray[np.float64], rng: np.random.Generator) -> NDArray[np.int64]:
    """N indices by systematic resampling of N weights (need not be normalised; not all zero)."""
    n = weights.size
    c = np.cumsum(weights, dtype=np.float64)
    c /= c[-1]
    u = (rng.random() + np.arange(n)) / n
    idx = np.searchsorted(c, u, side="right")
    return np.minimum(idx, n - 1)


def resample_survivors(
    particles: NDArray[np.float64], alive: NDArray[np.bool_], rng: np.random.Generator
) -> NDArray[np.float64]:
    """``particles[systematic_resample(alive, rng)]`` for 0/1 weights (negative information), in one pass.

    With k equal survivors s_0 < ... < s_{k-1} the cumulative weight steps by 1/k at each, so pointer
    ``(u + i) / N`` lands on survivor ``floor((u + i) k / N)``: each survivor is copied floor(N/k) or
    ceil(N/k) times, in order. Same single uniform draw as :func:`systematic_resample`; at least one
    particle must be alive. Returns the new (N, 3) particles.
    """
    return gather_survivors(particles, alive, rng.random())


def uniform_particles(
    free_rows: NDArray[np.int64],
    free_cols: NDArray[np.int64],
    cell_m: float,
    origin_x_m: float,
    origin_y_m: float,
    n: int,
    rng: np.random.Generator,
    exclude: Callable[[NDArray[np.float64], NDArray[np.float64]], NDArray[np.bool_]] | None = None,
    rounds: int = 8,
) -> NDArray[np.float64]:
    """n particles uniform over the given free cells (uniform within a cell), uniform heading.

    ``exclude(x, y) -> bool`` marks positions to avoid (the current sensor footprints); rejected draws are
    redrawn up to ``rounds`` times, then kept (a footprint covering everything must not hang the brain).
    """
    out = np.empty((n, 3), dtype=np.float64)
    todo = np.arange(n)
    for _ in range(rounds):
        k = rng.integers(0, free_rows.size, size=todo.size)
        # offsets kept 1e-6 cell inside the cell, so rounding never lands a particle in a neighbour
        out[todo, 0] = origin_x_m + (free_cols[k] + 1e-6 + (1 - 2e-6) * rng.random(todo.size)) * cell_m
        out[todo, 1] = origin_y_m + (free_rows[k] + 1e-6 + (1 - 2e-6) * rng.random(todo.size)) * cell_m
        if exclude is None:
            todo = todo[:0]
            break
        todo = todo[exclude(out[todo, 0], out[todo, 1])]
        if todo.size == 0:
            break
    out[:, 2] = rng.uniform(-np.pi, np.pi, size=n)
    return out


# --------------------------------------------------------------------------------------------------
# The compiled loop of resample_survivors


@numba.njit(cache=True)
def gather_survivors(
    particles: NDArray[np.float64], alive: NDArray[np.bool_], u: float
) -> NDArray[np.float64]:
    """:func:`resample_survivors` with its uniform draw ``u`` in [0, 1): pointer i takes survivor
    ``floor((u + i) k / N)``; returns the gathered particles."""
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
