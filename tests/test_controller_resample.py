"""Systematic resampling and respawning (paper section 2.2.2; the brain's step 4, ``docs/architecture.md``,
"The searcher's brain")."""

from __future__ import annotations

import numpy as np
import pytest

from controller.resample import (
    effective_sample_size,
    normalise_log_weights,
    resample_survivors,
    systematic_resample,
    uniform_particles,
)


def test_systematic_counts_are_floor_or_ceil_of_n_w():
    w = np.array([0.05, 0.15, 0.3, 0.0, 0.5])
    rng = np.random.default_rng(0)
    n = w.size * 2  # resample 10 from the 5 weights repeated twice, each half weighted w / 2
    weights = np.concatenate([w, w]) / 2
    totals = np.zeros(n)
    draws = 4000
    for _ in range(draws):
        counts = np.bincount(systematic_resample(weights, rng), minlength=n)
        nw = n * weights  # 0.25, 0.75, 1.5, 0, 2.5, repeated
        assert np.all((counts == np.floor(nw)) | (counts == np.ceil(nw)))
        assert counts.sum() == n
        totals += counts
    # expected counts proportional to the weights: N w_i
    assert totals / draws == pytest.approx(n * weights, abs=0.03)
    assert totals[3] == 0 and totals[8] == 0  # a zero weight is never taken


def test_systematic_is_exact_for_equal_survivors():
    # 0/1 weights (negative information): 4 survivors of 8 each copied exactly twice, in order
    w = np.array([1, 0, 0, 1, 1, 0, 1, 0], dtype=float)
    idx = systematic_resample(w, np.random.default_rng(7))
    assert idx.tolist() == [0, 0, 3, 3, 4, 4, 6, 6]
    # the 0/1 shortcut the brain uses takes the same particles from the same draw
    for seed in range(20):
        alive = np.random.default_rng(100 + seed).random(50) < 0.3
        alive[0] = True
        parts = np.random.default_rng(seed).random((50, 3))
        a = systematic_resample(alive.astype(float), np.random.default_rng(seed))
        rng = np.random.default_rng(seed)
        assert np.array_equal(resample_survivors(parts, alive, rng), parts[a])
        assert rng.random() == np.random.default_rng(seed).random(2)[1]  # one draw, as the general one


def test_log_weights_and_ess():
    w = normalise_log_weights(np.array([0.0, np.log(3.0), -np.inf, -1000.0]))
    assert w == pytest.approx([0.25, 0.75, 0.0, 0.0])
    assert effective_sample_size(w) == pytest.approx(1 / (0.25**2 + 0.75**2))  # 1.6
    assert effective_sample_size(np.full(10, 0.1)) == pytest.approx(10.0)
    assert normalise_log_weights(np.full(3, -np.inf)).tolist() == [0.0, 0.0, 0.0]
    assert effective_sample_size(np.zeros(3)) == 0.0


def test_uniform_respawn_avoids_the_excluded_area():
    rows = np.array([0, 0, 1, 1])
    cols = np.array([0, 1, 0, 1])  # a 2 x 2 block of 1 m cells at the origin
    rng = np.random.default_rng(2)
    p = uniform_particles(rows, cols, 1.0, 10.0, 20.0, 4000, rng)
    assert np.all((p[:, 0] > 10.0) & (p[:, 0] < 12.0) & (p[:, 1] > 20.0) & (p[:, 1] < 22.0))
    # uniform over the 4 cells: each holds about a quarter
    cell = (np.floor(p[:, 1] - 20.0) * 2 + np.floor(p[:, 0] - 10.0)).astype(int)
    assert np.bincount(cell) / 4000 == pytest.approx([0.25] * 4, abs=0.03)
    assert np.all(np.abs(p[:, 2]) <= np.pi)

    def left_half(x, y):
        return x < 11.0

    p = uniform_particles(rows, cols, 1.0, 10.0, 20.0, 1000, rng, exclude=left_half, rounds=40)
    assert np.all(p[:, 0] >= 11.0)
    # when everything is excluded the draws are kept after the last round rather than looping for ever
    p = uniform_particles(rows, cols, 1.0, 10.0, 20.0, 50, rng, exclude=lambda x, y: np.ones(x.shape, bool))
    assert p.shape == (50, 3)
