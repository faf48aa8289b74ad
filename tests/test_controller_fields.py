"""Map distance and direction field (paper sections 3.1, 3.2; Figures 6 and 7)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.typing import NDArray

from controller.fields import FieldCache, MapField
from fleet.grid import Grid, flood_fill


def compute_field(
    blocked: NDArray[np.bool_],
    source_rc: tuple[int, int],
    cell_m: float,
    lookahead_m: float,
    sight_range_m: float = 5.0,
    sight_rays: int = 360,
) -> MapField:
    """A :class:`MapField` from ``source_rc`` (a free cell of ``~blocked``), as :class:`FieldCache` builds
    one, on a grid with its origin at (0, 0); ``sight_range_m = 0``: no sight."""
    sight = Grid(blocked, cell_m) if sight_range_m > 0 else None
    return MapField(
        source_rc, cell_m, lookahead_m, flood_fill(blocked, source_rc), sight, sight_range_m, sight_rays
    )


def ascii_grid(art: str) -> np.ndarray:
    """'#' blocked, '.' free; the first line of the art is the top row (highest y)."""
    lines = [ln.strip() for ln in art.strip().splitlines()]
    return np.array([[ch == "#" for ch in ln] for ln in reversed(lines)], dtype=bool)


def test_flood_fill_equals_the_hand_count():
    b = ascii_grid(
        """
        #######
        #.....#
        #.###.#
        #.#...#
        #R#.###
        #######
        """
    )
    robot = (1, 1)  # 'R': row 1 from the bottom, col 1
    f = compute_field(b, robot, 0.15, 0.3)
    # counted by hand, top/bottom/left/right steps from R (rows listed top to bottom, '-' blocked)
    expected_top_down = [
        "- - - - - - -",
        "- 3 4 5 6 7 -",
        "- 2 - - - 8 -",
        "- 1 - 11 10 9 -",
        "- 0 - 12 - - -",
        "- - - - - - -",
    ]
    for k, line in enumerate(expected_top_down):
        row = b.shape[0] - 1 - k
        want = [-1 if tok == "-" else int(tok) for tok in line.split()]
        assert f.dist_steps[row].tolist() == want
    assert f.distance_m(np.array([1]), np.array([3])) == pytest.approx([12 * 0.15])
    assert np.isinf(f.distance_m(np.array([0]), np.array([0]))[0])
    # outside the grid is unreachable, not a wrapped index
    rows, cols = b.shape
    out = f.distance_m(np.array([-1, 1, rows, 1]), np.array([3, -1, 3, cols]))
    assert np.isinf(out).all()


def l_corridor():
    """An L-shaped corridor: east along the bottom, then north up the right; the inside of the L is a wall."""
    b = np.ones((24, 24), dtype=bool)
    b[1:5, 1:23] = False  # bottom leg: rows 1..4
    b[1:23, 19:23] = False  # right leg: cols 19..22
    return b


def test_l_wall_direction_follows_the_corridor():
    b = l_corridor()
    grid = Grid(b, 0.25)
    robot = (2, 10)  # in the bottom leg, 2.25 m left of the corner
    f = compute_field(b, robot, 0.25, 0.8)
    particle = (np.array([20]), np.array([20]))  # at the top of the right leg: up and to the right
    x, y = grid.center_of(*robot)
    u = f.directions(grid, float(x), float(y), *particle)[0]
    straight = np.array([20 - 10, 20 - 2], dtype=float)
    straight /= np.hypot(*straight)
    # the straight line points up through the wall (Figure 6); the field points along the corridor (7),
    # at the inner corner of the L (col 19, row 5 is the first wall corner): (19 - 10, 5 - 2.5) cells
    assert straight[1] > 0.8
    assert u[0] > 0.95 and 0.0 <= u[1] < 0.3
    # with sight off, the paper's walk into the 0.8 m circle still goes along the corridor, not up
    f0 = compute_field(b, robot, 0.25, 0.8, sight_range_m=0.0)
    u0 = f0.directions(grid, float(x), float(y), *particle)[0]
    assert u0[0] > 0.7 and u0[1] < 0.75
    # 4-connected map distance: 10 cols right and 18 rows up
    assert f.distance_m(*particle)[0] == pytest.approx(28 * 0.25)


def test_open_room_direction_is_the_bearing():
    b = np.zeros((41, 41), dtype=bool)
    b[0, :] = b[-1, :] = True
    b[:, 0] = b[:, -1] = True
    grid = Grid(b, 0.25)
    robot = (20, 20)
    f = compute_field(b, robot, 0.25, 1.0)
    x, y = grid.center_of(*robot)
    rows = np.array([35, 35, 20, 5])
    cols = np.array([35, 20, 5, 35])
    u = f.directions(grid, float(x), float(y), rows, cols)
    s = 1 / math.sqrt(2)
    # the staircase that hugs the straight line: 45 degrees within a cell's worth, not straight up
    assert u[0] == pytest.approx([s, s], abs=0.1)
    assert u[1] == pytest.approx([0.0, 1.0], abs=1e-9)
    assert u[2] == pytest.approx([-1.0, 0.0], abs=1e-9)
    assert u[3] == pytest.approx([s, -s], abs=0.1)
    # a cell inside the circle is its own entry
    er, ec = f.entries(np.array([22]), np.array([21]))
    assert (er[0], ec[0]) == (22, 21)


def test_circle_does_not_reach_through_a_thin_wall():
    b = np.zeros((20, 30), dtype=bool)
    b[0, :] = b[-1, :] = True
    b[:, 0] = b[:, -1] = True
    b[10, 1:25] = True  # a wall with a gap at the right end
    robot = (9, 5)  # just below the wall
    f = compute_field(b, robot, 0.25, 0.8)
    er, ec = f.entries(np.array([11]), np.array([5]))  # just above: 2 rows away in straight line
    assert f.dist_steps[11, 5] > 30
    assert er[0] <= 9  # the entry is on the robot's side of the wall
    assert ec[0] > 5  # towards the gap


def test_memoised_walks_match_fresh_ones():
    rng = np.random.default_rng(5)
    b = rng.random((40, 50)) < 0.25
    b[20, 25] = False
    fresh_rows = rng.integers(0, 40, 300)
    fresh_cols = rng.integers(0, 50, 300)
    f1 = compute_field(b, (20, 25), 0.15, 0.6)
    first = f1.entries(fresh_rows, fresh_cols)
    again = f1.entries(fresh_rows, fresh_cols)  # now read from the memo
    f2 = compute_field(b, (20, 25), 0.15, 0.6)
    reversed_order = f2.entries(fresh_rows[::-1], fresh_cols[::-1])
    assert np.array_equal(first[0], again[0]) and np.array_equal(first[1], again[1])
    assert np.array_equal(first[0], reversed_order[0][::-1]) and np.array_equal(
        first[1], reversed_order[1][::-1]
    )
    reach = f1.dist_steps[fresh_rows, fresh_cols] >= 0
    assert np.all((first[0] >= 0) == reach)
    # every walk stops inside the circle (0.6 m = 4 cells, map distance <= 4 sqrt 2) or in sight (5 m)
    er, ec = first[0][reach], first[1][reach]
    in_circle = ((er - 20) ** 2 + (ec - 25) ** 2 <= 16) & (f1.dist_steps[er, ec] <= 5)
    in_range = np.hypot(er - 20, ec - 25) * 0.15 <= 5.0
    assert np.all(in_circle | in_range)
    # without sight the walk stops in the circle only
    f3 = compute_field(b, (20, 25), 0.15, 0.6, sight_range_m=0.0)
    er3, ec3 = f3.entries(fresh_rows[reach], fresh_cols[reach])
    assert np.all(((er3 - 20) ** 2 + (ec3 - 25) ** 2 <= 16) & (f3.dist_steps[er3, ec3] <= 5))


def test_field_cache_reuses_fill_until_the_cell_changes():
    b = np.zeros((10, 10), dtype=bool)
    b[0, :] = True
    grid = Grid(b, 0.5)
    free = ~b
    cache = FieldCache(grid, free, 0.8)
    f1 = cache.get("r1", 2.1, 2.1)
    f2 = cache.get("r1", 2.4, 2.4)  # same cell (4, 4)
    assert f1 is f2 and cache.fills == 1
    f3 = cache.get("r1", 2.6, 2.4)  # next cell
    assert f3 is not f1 and cache.fills == 2 and f3.source_rc == (4, 5)
    cache.get("r2", 2.6, 2.4)  # another robot: its own fill
    assert cache.fills == 3
    # a pose in a blocked cell (row 0) fills from the nearest free cell
    assert cache.source_cell(1.2, 0.2) == (1, 2)
    # a teammate's fill with slack: kept while within 2 steps of its source, then refilled
    g1 = cache.get("r3", 2.1, 2.1, slack_steps=2)  # source (4, 4)
    assert cache.get("r3", 2.6, 2.6, slack_steps=2) is g1  # (5, 5): 2 steps away
    assert cache.fills == 4
    g2 = cache.get("r3", 3.1, 2.6, slack_steps=2)  # (5, 6): 3 steps away
    assert g2 is not g1 and g2.source_rc == (5, 6) and cache.fills == 5
    cache.forget_except({"r1"})
    cache.get("r2", 2.6, 2.4)
    assert cache.fills == 6
