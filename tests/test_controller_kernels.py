"""The compiled helpers agree with the reference implementations they replace; the benchmark's shape."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from controller.bench import bench_controller, default_cases, format_table
from controller.kernels import grid_entropy, half_gaussian, mark_beams
from controller.metrics import cloud_entropy_nats
from fleet.grid import Grid, cast_rays, cast_rays_unchecked


def test_trusted_cast_equals_the_public_cast():
    rng = np.random.default_rng(0)
    b = rng.random((60, 80)) < 0.2
    g = Grid(b, 0.15, origin_x_m=-1.0, origin_y_m=2.0)
    ox = rng.uniform(-1.0, 11.0, 500)
    oy = rng.uniform(2.0, 11.0, 500)
    ang = rng.uniform(-4.0, 4.0, 500)
    assert np.array_equal(cast_rays_unchecked(g, ox, oy, ang, 6.0), cast_rays(g, ox, oy, ang, 6.0))
    # one origin, many angles (broadcast), as the footprints use it
    fan = np.linspace(-math.pi / 2, math.pi / 2, 181)
    assert np.array_equal(cast_rays_unchecked(g, 5.0, 6.0, fan, 8.0), cast_rays(g, 5.0, 6.0, fan, 8.0))


def test_entropy_by_hand():
    # 4 particles: 2 in one cell, 1 each in two others: H = -(1/2 ln 1/2 + 2 * 1/4 ln 1/4) = 1.5 ln 2
    rows = np.array([0, 0, 1, 2])
    cols = np.array([3, 3, 0, 1])
    assert cloud_entropy_nats(rows, cols, 10) == pytest.approx(1.5 * math.log(2))
    scratch = np.zeros(100, dtype=np.int32)
    assert grid_entropy(rows * 10 + cols, scratch) == pytest.approx(1.5 * math.log(2))
    assert not scratch.any()  # left zeroed for the next call
    assert cloud_entropy_nats(np.zeros(5, np.int64), np.zeros(5, np.int64), 10) == pytest.approx(0.0)


def test_half_gaussian_formula():
    assert half_gaussian(1.0, 0.5, 2.0, 1.5) == pytest.approx(4.0)  # above: mu + sigma2 z
    assert half_gaussian(1.0, 0.5, 2.0, -1.5) == pytest.approx(0.25)  # below: mu + sigma1 z


def test_mark_beams_counts_new_cells_once():
    free = np.ones((5, 10), dtype=bool)
    free[2, 6] = False
    seen = np.zeros_like(free)
    # one beam along row 2 from x = 0.05 to 0.95 m (cells 0.1 m): cols 0..9 less the blocked col 6
    new = mark_beams(seen, free, 0.1, 0.0, 0.0, 0.05, 0.25, np.array([0.0]), np.array([0.95]), 0.5)
    assert new == 9 and seen[2].tolist() == [True] * 6 + [False] + [True] * 3
    assert mark_beams(seen, free, 0.1, 0.0, 0.0, 0.05, 0.25, np.array([0.0]), np.array([0.95]), 0.5) == 0


def test_bench_json_shape():
    b = np.zeros((40, 60), dtype=bool)
    b[0, :] = b[-1, :] = True
    b[:, 0] = b[:, -1] = True
    g = Grid(b, 0.15)
    out = bench_controller(g, (1, 2), (200,), reps=5, rng=np.random.default_rng(1), map_name="box", warmup=2)
    assert list(out) == ["controller"]
    c = out["controller"]
    assert c["map"] == "box" and c["cells"] == 2400
    assert [(k["robots"], k["particles"]) for k in c["cases"]] == [(1, 200), (2, 200)]
    for k in c["cases"]:
        assert set(k) == {"robots", "particles", "median_ms", "p95_ms"}
        assert 0 < k["median_ms"] <= k["p95_ms"]
    json.dumps(out)
    assert "| 2 | 200 |" in format_table(out)
    # the default subset leaves out the largest products
    cases = default_cases((1, 2, 4, 8, 16), (1000, 4000, 16000, 64000))
    assert (4, 64000) in cases and (8, 64000) not in cases and (16, 16000) in cases and len(cases) == 18
