"""Tests for fleet.grid: flood fill (paper 3.1, Figures 6-7), ray casting, line of sight, and the scalar
arithmetic the compiled loops share (world to cell, angle wraps).

Expected values are counted or computed by hand in the comments; the property tests compare the kernels
with brute-force references (scipy's graph search, fine sampling of the ray).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import scipy.ndimage
import scipy.sparse
import scipy.sparse.csgraph
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from PIL import Image

from fleet.grid import (
    Grid,
    cast_rays,
    cast_rays_unchecked,
    cast_scan,
    cell_center_m,
    cell_index,
    distance_transform_m,
    flood_fill,
    fold_angle_rad,
    grid_units,
    line_of_sight,
    line_of_sight_unchecked,
    reachable,
    scan_angles_rad,
    wrap_angle_rad,
)

MAPS = Path(__file__).resolve().parents[2] / "shared" / "maps"

SQRT2 = math.sqrt(2.0)


def _grid_from_rows(rows_top_first: list[str]) -> np.ndarray:
    """'#' = blocked; the strings are drawn as seen on screen (first string = highest y = last row)."""
    return np.array([[ch == "#" for ch in line] for line in reversed(rows_top_first)], dtype=bool)


# A 5 x 5 room whose centre cell is an enclosed pocket (row index 0 printed first):
RING = np.array(
    [
        [0, 0, 0, 0, 0],
        [0, 1, 1, 1, 0],
        [0, 1, 0, 1, 0],
        [0, 1, 1, 1, 0],
        [0, 0, 0, 0, 0],
    ],
    dtype=bool,
)


# --------------------------------------------------------------------------------------------------
# flood_fill


def test_flood_fill_ring_hand_count() -> None:
    dist = flood_fill(RING, (0, 0))
    # counted by hand: steps along the bottom row and up the left column, around to the far corner (8);
    # the enclosed centre (2, 2) is unreachable, walls are -1
    expected = np.array(
        [
            [0, 1, 2, 3, 4],
            [1, -1, -1, -1, 5],
            [2, -1, -1, -1, 6],
            [3, -1, -1, -1, 7],
            [4, 5, 6, 7, 8],
        ],
        dtype=np.int32,
    )
    assert dist.dtype == np.int32
    np.testing.assert_array_equal(dist, expected)


def test_flood_fill_goes_around_a_wall() -> None:
    # 4 rows x 6 cols, a wall in column 2 from row 0 to row 2, open at row 3 (the top)
    blocked = np.zeros((4, 6), dtype=bool)
    blocked[0:3, 2] = True
    dist = flood_fill(blocked, (0, 0))
    # (0, 3) is Euclidean 3 cells away but 9 steps: up 3, right 3, down 3
    expected = np.array(
        [
            [0, 1, -1, 9, 10, 11],
            [1, 2, -1, 8, 9, 10],
            [2, 3, -1, 7, 8, 9],
            [3, 4, 5, 6, 7, 8],
        ],
        dtype=np.int32,
    )
    np.testing.assert_array_equal(dist, expected)


def test_flood_fill_start_in_the_middle_is_manhattan_in_open_space() -> None:
    blocked = np.zeros((3, 4), dtype=bool)
    dist = flood_fill(blocked, (1, 2))
    expected = np.array([[3, 2, 1, 2], [2, 1, 0, 1], [3, 2, 1, 2]], dtype=np.int32)
    np.testing.assert_array_equal(dist, expected)


def test_flood_fill_rejects_bad_input() -> None:
    with pytest.raises(ValueError, match="blocked cell"):
        flood_fill(RING, (1, 1))
    with pytest.raises(ValueError, match="outside the grid"):
        flood_fill(RING, (5, 0))
    with pytest.raises(ValueError, match="outside the grid"):
        flood_fill(RING, (0, -1))
    with pytest.raises(ValueError, match="dtype bool"):
        flood_fill(RING.astype(np.uint8), (0, 0))
    with pytest.raises(ValueError, match="2-D"):
        flood_fill(np.zeros(5, dtype=bool), (0, 0))
    with pytest.raises(ValueError, match="pair of ints"):
        flood_fill(RING, (0.0, 0))  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="pair of ints"):
        flood_fill(RING, 3)  # type: ignore[arg-type]


def _csgraph_steps(blocked: np.ndarray, start: tuple[int, int]) -> np.ndarray:
    """Reference map distance: unweighted shortest paths on the 4-connected graph of free cells."""
    rows, cols = blocked.shape
    index = np.arange(rows * cols).reshape(rows, cols)
    free = ~blocked
    right = free[:, :-1] & free[:, 1:]
    up = free[:-1, :] & free[1:, :]
    src = np.concatenate([index[:, :-1][right], index[:-1, :][up]])
    dst = np.concatenate([index[:, 1:][right], index[1:, :][up]])
    graph = scipy.sparse.coo_matrix((np.ones(src.size), (src, dst)), shape=(rows * cols, rows * cols))
    d = scipy.sparse.csgraph.shortest_path(graph, directed=False, unweighted=True, indices=index[start])
    return np.where(np.isfinite(d), d, -1).reshape(rows, cols).astype(np.int32)


@st.composite
def _random_map(draw: st.DrawFn) -> tuple[np.ndarray, tuple[int, int]]:
    rows = draw(st.integers(1, 14))
    cols = draw(st.integers(1, 14))
    density = draw(st.sampled_from([0.0, 0.2, 0.35, 0.5]))
    seed = draw(st.integers(0, 2**32 - 1))
    blocked = np.random.default_rng(seed).random((rows, cols)) < density
    start = (draw(st.integers(0, rows - 1)), draw(st.integers(0, cols - 1)))
    blocked[start] = False
    return blocked, start


@settings(max_examples=150, deadline=None)
@given(_random_map())
def test_flood_fill_equals_graph_shortest_paths(case: tuple[np.ndarray, tuple[int, int]]) -> None:
    blocked, start = case
    np.testing.assert_array_equal(flood_fill(blocked, start), _csgraph_steps(blocked, start))


# The L-shaped wall of Figures 6 and 7. Row 0 is the bottom line of the drawing. The robot R at (1, 2) and
# the particle P at (1, 6) are 4 cells apart in a straight line through the wall; the only way round is up
# the left corridor, along the top and down the right-hand corridor (column 8).
L_WALL = _grid_from_rows(
    [
        ".........",  # row 8
        ".........",  # row 7
        ".........",  # row 6
        "....####.",  # row 5  the foot of the L
        "....#....",  # row 4
        "....#....",  # row 3
        "....#....",  # row 2
        "..R.#.P..",  # row 1
        "....#....",  # row 0
    ]
)
ROBOT_RC = (1, 2)
PARTICLE_RC = (1, 6)  # 4 cells from R in a straight line through the wall


def test_l_wall_map_distance_counts_the_way_round() -> None:
    dist = flood_fill(L_WALL, ROBOT_RC)
    # hand count: up 5 to row 6, right 6 to column 8, down 5 to row 1, left 2 to column 6 = 18
    assert dist[PARTICLE_RC] == 18
    assert dist[1, 8] == 16
    assert dist[6, 8] == 11


# --------------------------------------------------------------------------------------------------
# reachable and distance_transform_m


def test_reachable_excludes_enclosed_pocket() -> None:
    free = reachable(RING, [(0, 0)])
    expected = ~RING
    expected[2, 2] = False
    np.testing.assert_array_equal(free, expected)
    assert free.sum() == 16
    # seeding the pocket too adds exactly that cell
    both = reachable(RING, [(0, 0), (2, 2)])
    assert both.sum() == 17 and both[2, 2]
    assert not reachable(RING, []).any()
    with pytest.raises(ValueError, match=r"seeds_rc\[1\].*blocked"):
        reachable(RING, [(0, 0), (1, 2)])


def _load_png_blocked(name: str) -> np.ndarray:
    """ROS trinary thresholds (occupied 0.65, free 0.196; unknown counts as blocked), grid row 0 = bottom."""
    with Image.open(MAPS / f"{name}.png") as img:
        value = np.asarray(img.convert("L"), dtype=np.float64)
    p = (255.0 - value) / 255.0
    return np.ascontiguousarray(np.flipud(~(p < 0.196)))


@pytest.mark.parametrize("name", ["cave", "hospital_section"])
def test_reachable_and_flood_fill_agree_with_scipy_label_on_real_maps(name: str) -> None:
    blocked = _load_png_blocked(name)
    labels, count = scipy.ndimage.label(~blocked)  # default structure: 4-connectivity
    assert count >= 1
    sizes = np.bincount(labels.ravel())
    sizes[0] = 0
    biggest = int(np.argmax(sizes))
    first = np.argwhere(labels == biggest)[0]
    seed_rc = (int(first[0]), int(first[1]))
    np.testing.assert_array_equal(reachable(blocked, [seed_rc]), labels == biggest)
    np.testing.assert_array_equal(flood_fill(blocked, seed_rc) >= 0, labels == biggest)


def test_distance_transform_m_counts_outside_as_blocked() -> None:
    blocked = np.zeros((5, 7), dtype=bool)
    blocked[2, 5] = True
    d = distance_transform_m(blocked, 0.5)
    # centre cell (2, 3): 2 cells from (2, 5), 3 from the outside ring -> 1.0 m
    assert d[2, 3] == pytest.approx(1.0)
    # (1, 4): diagonal neighbour of (2, 5) -> sqrt(2) cells; 2 cells from the outside below -> 0.707 m
    assert d[1, 4] == pytest.approx(0.5 * SQRT2)
    # (2, 1): 2 cells from the outside on the left, 4 from (2, 5) -> 1.0 m
    assert d[2, 1] == pytest.approx(1.0)
    # border cells are one cell from the outside; the blocked cell is 0
    assert d[0, 0] == pytest.approx(0.5) and d[4, 3] == pytest.approx(0.5)
    assert d[2, 5] == 0.0
    # an all-free grid still has finite distances
    assert distance_transform_m(np.zeros((3, 3), dtype=bool), 2.0)[1, 1] == pytest.approx(4.0)
    with pytest.raises(ValueError, match="cell_m"):
        distance_transform_m(blocked, 0.0)


# --------------------------------------------------------------------------------------------------
# cast_rays / cast_scan


def _box_room() -> Grid:
    """10 rows x 20 cols of 0.5 m, origin (-1, 2): a one-cell wall ring around free space
    x in [-0.5, 8.5), y in [2.5, 6.5); one pillar cell (5, 10) spanning x [4.0, 4.5), y [4.5, 5.0)."""
    blocked = np.zeros((10, 20), dtype=bool)
    blocked[0, :] = blocked[-1, :] = blocked[:, 0] = blocked[:, -1] = True
    blocked[5, 10] = True
    return Grid(blocked, 0.5, origin_x_m=-1.0, origin_y_m=2.0)


def test_rays_in_a_box_room_hit_the_walls_exactly() -> None:
    grid = _box_room()
    angles = np.array([0.0, math.pi, math.pi / 2, -math.pi / 2])
    ranges = cast_rays(grid, 2.0, 4.0, angles, 10.0)
    # east wall at x = 8.5, west at -0.5, north at 6.5, south at 2.5; the pose (2.0, 4.0) lies on cell
    # boundaries in both x and y
    np.testing.assert_allclose(ranges, [6.5, 2.5, 2.5, 1.5], rtol=0, atol=1e-12)


def test_diagonal_rays() -> None:
    grid = _box_room()
    angles = np.array([math.pi / 4, -3 * math.pi / 4, math.atan2(2.0, 1.0)])
    ox = np.array([2.0, 2.0, 3.75])
    oy = np.array([4.0, 4.0, 3.5])
    ranges = cast_rays(grid, ox, oy, angles, 10.0)
    # 45 deg: the north wall (2.5 m up) comes before the east wall (6.5 m across): 2.5 * sqrt(2)
    # -135 deg: the south wall (1.5 m down) before the west wall (2.5 m): 1.5 * sqrt(2)
    # slope 2 from (3.75, 3.5): crosses y = 4.5 (the pillar's bottom face) at x = 4.25, inside [4.0, 4.5),
    # after 1 m up and 0.5 m across: sqrt(1.25) = sqrt(5)/2
    np.testing.assert_allclose(ranges, [2.5 * SQRT2, 1.5 * SQRT2, math.sqrt(5.0) / 2], rtol=0, atol=1e-12)


def test_ray_into_the_pillar_face() -> None:
    grid = _box_room()
    # from (2.0, 4.75) eastwards: the pillar's west face at x = 4.0
    assert cast_rays(grid, 2.0, 4.75, 0.0, 10.0).tolist() == pytest.approx([2.0], abs=1e-12)
    # along y = 4.5 exactly (the pillar's bottom edge belongs to the pillar's row): also 2.0
    assert cast_rays(grid, 2.0, 4.5, 0.0, 10.0).tolist() == pytest.approx([2.0], abs=1e-12)
    # along y = 4.4999 (just below): passes under the pillar to the east wall at 8.5
    assert cast_rays(grid, 2.0, 4.4999, 0.0, 10.0).tolist() == pytest.approx([6.5], abs=1e-12)


def test_miss_returns_range_max() -> None:
    grid = _box_room()
    ranges = cast_rays(grid, 2.0, 4.0, np.array([0.0, math.pi]), 3.0)
    # east wall 6.5 m away -> a miss at 3.0; west wall 2.5 m away -> a hit
    assert ranges[0] == 3.0
    assert ranges[1] == pytest.approx(2.5, abs=1e-12)


def test_ray_starting_in_a_wall_or_outside_returns_zero() -> None:
    grid = _box_room()
    ox = np.array([4.25, -0.75, 100.0, -1.5])
    oy = np.array([4.75, 4.0, 4.0, 4.0])
    np.testing.assert_array_equal(cast_rays(grid, ox, oy, 0.0, 5.0), [0.0, 0.0, 0.0, 0.0])


def test_leaving_the_grid_counts_as_blocked() -> None:
    grid = Grid(np.zeros((4, 4), dtype=bool), 1.0)
    ranges = cast_rays(grid, 1.5, 1.5, np.array([0.0, math.pi / 2, math.pi]), 10.0)
    np.testing.assert_allclose(ranges, [2.5, 2.5, 1.5], rtol=0, atol=1e-12)


def test_rays_do_not_slip_between_diagonal_cells() -> None:
    # (1, 2) and (2, 1) touch at the corner (2, 2) on the diagonal y = x
    blocked = np.zeros((4, 4), dtype=bool)
    blocked[1, 2] = blocked[2, 1] = True
    grid = Grid(blocked, 1.0)
    # from (0.5, 0.5) at 45 deg the ray reaches the corner after 1.5 * sqrt(2)
    assert cast_rays(grid, 0.5, 0.5, math.pi / 4, 10.0)[0] == pytest.approx(1.5 * SQRT2, abs=1e-12)
    # exactly through the corner (end points on the diagonal): no line of sight
    assert line_of_sight(grid, 0.5, 0.5, 3.5, 3.5).tolist() == [False]
    # without the two cells, the diagonal is open to the far wall (corner (4, 4)): 3.5 * sqrt(2)
    open_grid = Grid(np.zeros((4, 4), dtype=bool), 1.0)
    assert cast_rays(open_grid, 0.5, 0.5, math.pi / 4, 10.0)[0] == pytest.approx(3.5 * SQRT2, abs=1e-12)
    assert line_of_sight(open_grid, 0.5, 0.5, 3.5, 3.5).tolist() == [True]


def test_cast_scan_follows_stage_beam_order() -> None:
    grid = _box_room()
    np.testing.assert_allclose(scan_angles_rad(0.0, math.pi, 3), [-math.pi / 2, 0.0, math.pi / 2])
    np.testing.assert_allclose(
        scan_angles_rad(1.0, math.radians(120), 5), 1.0 + np.radians([-60.0, -30.0, 0.0, 30.0, 60.0])
    )
    # beam 0 is the rightmost: facing east, right is south (1.5 m), ahead east (6.5 m), left north (2.5 m)
    np.testing.assert_allclose(cast_scan(grid, 2.0, 4.0, 0.0, math.pi, 3, 10.0), [1.5, 6.5, 2.5], atol=1e-12)
    # facing north: right is east (6.5), ahead north (2.5), left west (2.5); range max 4 clips the first
    np.testing.assert_allclose(
        cast_scan(grid, 2.0, 4.0, math.pi / 2, math.pi, 3, 4.0), [4.0, 2.5, 2.5], atol=1e-12
    )
    assert cast_scan(grid, 2.0, 4.0, 0.0, math.pi, 180, 8.0).shape == (180,)
    with pytest.raises(ValueError, match="samples"):
        cast_scan(grid, 2.0, 4.0, 0.0, math.pi, 1, 8.0)


def test_cast_rays_rejects_bad_input() -> None:
    grid = _box_room()
    with pytest.raises(ValueError, match="range_max_m"):
        cast_rays(grid, 2.0, 4.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="origin_x_m must be finite"):
        cast_rays(grid, np.nan, 4.0, 0.0, 5.0)
    with pytest.raises(ValueError, match="broadcast"):
        cast_rays(grid, np.zeros(2), np.zeros(3), 0.0, 5.0)
    with pytest.raises(ValueError, match="Grid"):
        cast_rays(grid.blocked, 2.0, 4.0, 0.0, 5.0)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="dtype bool"):
        Grid(np.zeros((3, 3), dtype=np.uint8), 1.0)
    with pytest.raises(ValueError, match="cell_m"):
        Grid(np.zeros((3, 3), dtype=bool), -1.0)


def _deeply_blocked(grid: Grid, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Blocked even when nudged by 1e-9 cell in any diagonal direction: the point is inside a blocked
    cell, not on a face whose side a float rounding of the sample could flip (a ray along a cell edge
    with a 1e-16 sideways component is, exactly, on the side that component points to)."""
    d = 1e-9 * grid.cell_m
    out = ~grid.is_free_xy(x, y)
    for ux in (-1, 1):
        for uy in (-1, 1):
            out &= ~grid.is_free_xy(x + ux * d, y + uy * d)
    return out


def _first_blocked_by_sampling(grid: Grid, x: float, y: float, angle: float, range_max: float) -> float:
    """Reference: walk the ray in steps of 1/1000 cell; the first sample inside a blocked cell (or range_max)."""
    step = grid.cell_m / 1000.0
    t = np.arange(0.0, range_max, step)
    hit = np.flatnonzero(_deeply_blocked(grid, x + t * math.cos(angle), y + t * math.sin(angle)))
    return float(t[hit[0]]) if hit.size else range_max


@st.composite
def _ray_case(draw: st.DrawFn) -> tuple[Grid, float, float, float, float]:
    rows = draw(st.integers(1, 12))
    cols = draw(st.integers(1, 12))
    seed = draw(st.integers(0, 2**32 - 1))
    density = draw(st.sampled_from([0.0, 0.1, 0.3]))
    blocked = np.random.default_rng(seed).random((rows, cols)) < density
    cell_m = draw(st.sampled_from([0.05, 0.15, 0.5, 1.0]))
    ox = draw(st.floats(-5.0, 5.0))
    oy = draw(st.floats(-5.0, 5.0))
    grid = Grid(blocked, cell_m, origin_x_m=ox, origin_y_m=oy)
    fx = draw(st.floats(0.0, 1.0, exclude_max=True))
    fy = draw(st.floats(0.0, 1.0, exclude_max=True))
    x = ox + fx * grid.width_m
    y = oy + fy * grid.height_m
    angle = draw(st.floats(-2 * math.pi, 2 * math.pi))
    range_max = draw(st.floats(0.01, 1.5)) * max(grid.width_m, grid.height_m)
    return grid, x, y, angle, range_max


@settings(max_examples=300, deadline=None)
@given(_ray_case())
def test_cast_rays_never_passes_a_blocked_cell(case: tuple[Grid, float, float, float, float]) -> None:
    grid, x, y, angle, range_max = case
    r = float(cast_rays(grid, x, y, angle, range_max)[0])
    assert 0.0 <= r <= range_max
    # never beyond a blocked point found by a fine brute-force walk
    step = grid.cell_m / 1000.0
    assert r <= _first_blocked_by_sampling(grid, x, y, angle, range_max) + step
    if not grid.is_free_xy(x, y):
        assert r == 0.0
        return
    eps = 1e-6 * grid.cell_m
    c, s = math.cos(angle), math.sin(angle)
    if r > 2 * eps:
        # every point up to range - eps is free
        t = np.linspace(0.0, r - eps, 200)
        assert not _deeply_blocked(grid, x + t * c, y + t * s).any()
    if r < range_max:
        # the hit lies on a face of a blocked cell (or the grid's edge), on the far side of the crossing
        gx = (x + r * c - grid.origin_x_m) / grid.cell_m
        gy = (y + r * s - grid.origin_y_m) / grid.cell_m
        on_x_face = abs(gx - round(gx)) < 1e-9
        on_y_face = abs(gy - round(gy)) < 1e-9
        assert on_x_face or on_y_face
        # skip the measure-zero case of a hit exactly at a cell corner (the diagonal cell may be free)
        assume(not (on_x_face and on_y_face))
        if on_x_face:
            row, col = math.floor(gy), round(gx) if c > 0 else round(gx) - 1
            crossing_component = abs(c)
        else:
            row, col = (round(gy) if s > 0 else round(gy) - 1), math.floor(gx)
            crossing_component = abs(s)
        assert not grid.inside(row, col) or grid.blocked[row, col]
        # and the point just past the range is blocked, where a float can tell it from the hit point
        if crossing_component > 1e-3:
            assert not grid.is_free_xy(x + (r + eps) * c, y + (r + eps) * s)


# --------------------------------------------------------------------------------------------------
# line_of_sight


def test_line_of_sight_through_a_wall_and_in_the_open() -> None:
    grid = _box_room()
    x1 = np.array([6.0, 6.0, 4.25, 2.0, 20.0, 1.0])
    y1 = np.array([4.75, 3.0, 4.75, 4.75, 4.75, 4.75])
    # from (2.0, 4.75): to (6.0, 4.75) through the pillar -> False; to (6.0, 3.0) under it -> True;
    # into the pillar -> False; zero length -> True; beyond the grid -> False; short and open -> True
    expected = [False, True, False, True, False, True]
    assert line_of_sight(grid, 2.0, 4.75, x1, y1).tolist() == expected


def test_line_of_sight_end_point_on_a_cell_boundary() -> None:
    grid = _box_room()
    # the pillar spans x in [4.0, 4.5): an end point at x = 4.0 lies in the pillar, at x = 4.5 just past it
    # (coming from the east), so only the first segment is blocked
    assert line_of_sight(grid, 2.0, 4.75, 4.0, 4.75).tolist() == [False]
    assert line_of_sight(grid, 7.0, 4.75, 4.5, 4.75).tolist() == [True]
    assert line_of_sight(grid, 7.0, 4.75, 4.4999, 4.75).tolist() == [False]


@settings(max_examples=200, deadline=None)
@given(_ray_case(), st.floats(0.0, 1.0), st.floats(0.0, 1.0))
def test_line_of_sight_agrees_with_sampling_the_segment(
    case: tuple[Grid, float, float, float, float], fx: float, fy: float
) -> None:
    grid, x0, y0, _, _ = case
    x1 = grid.origin_x_m + fx * grid.width_m
    y1 = grid.origin_y_m + fy * grid.height_m
    visible = bool(line_of_sight(grid, x0, y0, x1, y1)[0])
    length_cells = math.hypot(x1 - x0, y1 - y0) / grid.cell_m
    t = np.linspace(0.0, 1.0, math.ceil(length_cells / 0.005) + 2)  # samples at most 0.005 cell apart
    sx, sy = x0 + t * (x1 - x0), y0 + t * (y1 - y0)
    sx[-1], sy[-1] = x1, y1  # exactly the end point, not a rounded one
    if visible:
        assert not _deeply_blocked(grid, sx, sy).any()
    else:
        # some blocked cell comes within 0.01 cell of a sample: the samples are 0.005 cell apart, so a
        # segment that clips a blocked cell (even just its corner) has a sample whose diagonal nudge by
        # 0.01 cell lands inside it
        d = 0.01 * grid.cell_m
        nudged_blocked = [
            ~grid.is_free_xy(sx + ux * d, sy + uy * d) for ux in (-1, 0, 1) for uy in (-1, 0, 1)
        ]
        assert np.any(nudged_blocked)


# --------------------------------------------------------------------------------------------------
# the shared scalar arithmetic: world to cell, and the angle wraps


def test_cell_index_is_grid_cell_of_to_the_bit() -> None:
    rng = np.random.default_rng(5)
    g = Grid(np.zeros((40, 50), dtype=bool), 0.15, origin_x_m=-1.3, origin_y_m=2.7)
    x = rng.uniform(-3.0, 9.0, 2000)
    y = rng.uniform(0.0, 11.0, 2000)
    # points exactly on cell edges too: the half-open convention [k, k + 1)
    x[:50] = g.origin_x_m + np.arange(50) * g.cell_m
    rows, cols = g.cell_of(x, y)
    assert [cell_index(v, g.origin_x_m, g.cell_m) for v in x] == cols.tolist()
    assert [cell_index(v, g.origin_y_m, g.cell_m) for v in y] == rows.tolist()
    assert grid_units(-1.3 + 0.15 * 2.5, -1.3, 0.15) == pytest.approx(2.5)
    cx, cy = g.center_of(rows, cols)
    assert [cell_center_m(int(c), g.origin_x_m, g.cell_m) for c in cols] == cx.tolist()
    assert [cell_center_m(int(r), g.origin_y_m, g.cell_m) for r in rows] == cy.tolist()


def test_angle_wraps() -> None:
    rng = np.random.default_rng(6)
    a = np.concatenate([rng.uniform(-20.0, 20.0, 2000), [math.pi, -math.pi, 0.0, 3 * math.pi]])
    wrapped = wrap_angle_rad(a)  # arrays as numpy's floor modulo, to the bit
    assert np.array_equal(wrapped, np.mod(a + math.pi, 2 * math.pi) - math.pi)
    assert [wrap_angle_rad(float(v)) for v in a[:100]] == wrapped[:100].tolist()  # and scalars
    assert np.all((wrapped >= -math.pi) & (wrapped < math.pi))
    folded = np.array([fold_angle_rad(float(v)) for v in a])
    assert np.all((folded >= -math.pi) & (folded < math.pi))
    assert folded == pytest.approx(wrapped, abs=1e-12)
    inside = a[np.abs(a) < math.pi]
    assert [fold_angle_rad(float(v)) for v in inside] == inside.tolist()  # exact inside [-pi, pi)
    assert fold_angle_rad(math.pi) == -math.pi and wrap_angle_rad(math.pi) == -math.pi


def test_unchecked_cast_equals_the_public_cast() -> None:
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


def test_unchecked_line_of_sight_equals_the_public_one() -> None:
    rng = np.random.default_rng(1)
    g = Grid(rng.random((60, 80)) < 0.2, 0.15, origin_x_m=-1.0, origin_y_m=2.0)
    x1 = rng.uniform(-1.5, 11.5, 800)
    y1 = rng.uniform(1.5, 11.5, 800)
    for x0, y0 in [(5.0, 6.0), (0.1, 2.2), (-3.0, 0.0)]:  # the last one outside the grid
        got = line_of_sight_unchecked(g, x0, y0, x1, y1)
        assert np.array_equal(got, line_of_sight(g, x0, y0, x1, y1))
    assert got.dtype == bool and got.shape == (800,)
