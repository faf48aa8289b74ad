"""The per-tick measures (controller.metrics): the cloud's entropy and the coverage, by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controller.metrics import Coverage, cloud_entropy_nats, mark_beams
from controller.weighting import Footprint
from fleet.grid import Grid


def test_entropy_by_hand():
    # 4 particles: 2 in one cell, 1 each in two others: H = -(1/2 ln 1/2 + 2 * 1/4 ln 1/4) = 1.5 ln 2
    g = Grid(np.zeros((10, 10), dtype=bool), 0.1, origin_x_m=-1.0, origin_y_m=2.0)
    rows = np.array([0, 0, 1, 2])
    cols = np.array([3, 3, 0, 1])
    x, y = g.center_of(rows, cols)
    particles = np.stack([x, y, np.zeros(4)], axis=1)
    scratch = np.zeros(100, dtype=np.int32)
    assert cloud_entropy_nats(particles, g, scratch) == pytest.approx(1.5 * math.log(2))
    assert not scratch.any()  # left zeroed for the next call
    assert cloud_entropy_nats(particles, g) == pytest.approx(1.5 * math.log(2))
    one_cell = np.tile(particles[:1], (5, 1))
    assert cloud_entropy_nats(one_cell, g, scratch) == pytest.approx(0.0)
    # N particles in N different cells: ln N
    spread = np.stack([*g.center_of(np.arange(10), np.arange(10)), np.zeros(10)], axis=1)
    assert cloud_entropy_nats(spread, g, scratch) == pytest.approx(math.log(10))


def test_mark_beams_counts_new_cells_once():
    free = np.ones((5, 10), dtype=bool)
    free[2, 6] = False
    seen = np.zeros_like(free)
    # one beam along row 2 from x = 0.05 to 0.95 m (cells 0.1 m): cols 0..9 less the blocked col 6
    beam = {"angles_rad": np.array([0.0]), "reach_m": np.array([0.95]), "step_cells": 0.5}
    args = {"cell_m": 0.1, "origin_x_m": 0.0, "origin_y_m": 0.0, "x_m": 0.05, "y_m": 0.25, **beam}
    new = mark_beams(seen=seen, free=free, **args)
    assert new == 9 and seen[2].tolist() == [True] * 6 + [False] + [True] * 3
    assert mark_beams(seen=seen, free=free, **args) == 0


def test_coverage_counts_the_footprint_within_its_field_of_view():
    g = Grid(np.zeros((10, 20), dtype=bool), 0.1)
    cov = Coverage(g, ~g.blocked)
    # three beams, the outer two outside a 10 degree field of view: only the middle one counts
    fp = Footprint(
        x_m=0.05,
        y_m=0.55,
        theta_rad=0.0,
        half_fov_rad=math.radians(5),
        range_m=1.0,
        angle_min_rad=-math.radians(45),
        angle_increment_rad=math.radians(45),
        ranges_m=np.array([2.0, 2.0, 2.0]),
    )
    cov.mark(fp)
    # along row 5 in steps of 0.07 m from x = 0.05 while under the 1 m range: the last at 1.03 m, so
    # cells 0..10; nothing else
    assert cov.seen[5].tolist() == [True] * 11 + [False] * 9
    assert cov.seen_cells == 11 and cov.seen.sum() == 11 and cov.fraction == pytest.approx(11 / 200)
