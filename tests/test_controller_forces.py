"""Potential field and coordination (paper sections 3.2, 4, 6.2): eq. 5 to 8 and Figures 8 and 9.

The grids are drawn by hand in cells of 0.25 m; map distances are 4-connected steps, so every distance
below is a count of cells times 0.25.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.typing import NDArray
from test_controller_fields import compute_field

from controller.forces import (
    Force,
    coordinated_force,
    eq7_scale,
    single_robot_force,
    steer,
)
from fleet.grid import Grid

CELL = 0.25
SIGMA = 3.0
PEAK = 1.0 / (SIGMA * math.sqrt(2.0 * math.pi))  # 0.132981


# The readable definitions of eqs. 5 to 7, which the compiled pass (controller.forces.coordinated_pull)
# is held to.


def eq5_force(distance_m: NDArray[np.float64], sigma_m: float) -> NDArray[np.float64]:
    """Eq. 5: the Gaussian force magnitude at map distance ``distance_m`` (0 where infinite)."""
    d = np.asarray(distance_m, dtype=np.float64)
    return np.exp((-0.5 / (sigma_m * sigma_m)) * (d * d)) / (sigma_m * math.sqrt(2.0 * math.pi))


def eq6_values(
    own_distance_m: NDArray[np.float64],
    mate_distances_m: NDArray[np.float64],
    mate_priorities: NDArray[np.float64],
    sigma_m: float,
) -> NDArray[np.float64]:
    """Eq. 6: V_n,j for the n particles, robot j (own) against the k teammates.

    ``mate_distances_m`` is (k, n): Delta_i of each particle from teammate i; ``mate_priorities`` the w_i.
    """
    f_own = eq5_force(own_distance_m, sigma_m)
    w = np.asarray(mate_priorities, dtype=np.float64)[:, None]
    mine = mate_distances_m > own_distance_m[None, :]
    terms = np.where(mine, -w * f_own[None, :], w * eq5_force(mate_distances_m, sigma_m))
    return terms.sum(axis=0)


def eq7_magnitudes(values: NDArray[np.float64], contrast: float) -> NDArray[np.float64]:
    """Eq. 7 normalised (controller.forces' docstring): ``exp(-(contrast (V - V_min) / eq7_scale)^2)``."""
    if values.size == 0:
        return values.copy()
    v_min = float(values.min())
    scale = eq7_scale(v_min, float(values.max()))
    if not scale > 0:
        return np.ones_like(values)
    z = contrast * (values - v_min) / scale
    return np.exp(-z * z)


def field_and_dirs(blocked, robot_rc, rows, cols):
    grid = Grid(blocked, CELL)
    f = compute_field(blocked, robot_rc, CELL, 0.8)
    x, y = grid.center_of(*robot_rc)
    return f, f.distance_m(rows, cols), f.directions(grid, float(x), float(y), rows, cols)


# --- eq. 5 ------------------------------------------------------------------------------------------


def test_eq5_at_known_distances():
    f = eq5_force(np.array([0.0, 3.0, 6.0, np.inf]), SIGMA)
    assert f[0] == pytest.approx(0.1329807601)  # 1 / (3 sqrt(2 pi))
    assert f[1] == pytest.approx(0.1329807601 * math.exp(-0.5))  # one sigma: 0.0806569
    assert f[2] == pytest.approx(0.1329807601 * math.exp(-2.0))  # two sigmas: 0.0179970
    assert f[3] == 0.0  # unreachable pulls nothing


def test_eq6_values_by_hand():
    # particle 0: own 1 m, teammate 2 m -> ours: -w F(1); particle 1: own 2 m, teammate 1 m -> +w F_i(1)
    # particle 2: a tie counts for the teammate (Delta_i <= Delta_j): +w F_i(1.5)
    own = np.array([1.0, 2.0, 1.5])
    mate = np.array([[2.0, 1.0, 1.5]])
    v = eq6_values(own, mate, np.array([2.0]), SIGMA)
    f1 = PEAK * math.exp(-1.0 / 18.0)
    f15 = PEAK * math.exp(-2.25 / 18.0)
    assert v == pytest.approx([-2.0 * f1, 2.0 * f1, 2.0 * f15])


def test_eq7_normalised_by_the_depth_of_the_most_desirable_particle():
    v = np.array([-0.1, -0.05, 0.0, 0.1])
    m = eq7_magnitudes(v, 2.0)
    # (V - V_min) / |V_min| = 0, 0.5, 1, 2 -> exp(-(2 z)^2) = 1, e^-1, e^-4, e^-16, whatever the scale of V
    assert m == pytest.approx([1.0, math.exp(-1.0), math.exp(-4.0), math.exp(-16.0)])
    assert eq7_magnitudes(v * 1e-6, 2.0) == pytest.approx(m)
    assert eq7_magnitudes(np.array([0.3, 0.3]), 2.0) == pytest.approx([1.0, 1.0])
    # no particle of its own (every V >= 0): the spread ranks the least contested
    assert eq7_magnitudes(np.array([0.1, 0.2, 0.3]), 2.0) == pytest.approx(
        [1.0, math.exp(-1.0), math.exp(-4.0)]
    )


# --- Figure 8a: two clouds, two robots ---------------------------------------------------------------


def corridor():
    """A straight corridor 20 m x 1.5 m: rows 1..6 free, cols 1..80 free."""
    b = np.ones((8, 82), dtype=bool)
    b[1:7, 1:81] = False
    return b


def test_figure8a_each_robot_pulled_to_its_own_cloud():
    b = corridor()
    row = 3
    a_rc, b_rc = (row, 38), (row, 41)  # robots 0.75 m apart
    # 300 particles at col 20 (4.5 m from A, 5.25 m from B), 150 at col 60 (5.5 m from A, 4.75 m from B)
    cols = np.array([20] * 300 + [60] * 150)
    rows = np.full(cols.size, row)
    _, da, ua = field_and_dirs(b, a_rc, rows, cols)
    _, db, ub = field_and_dirs(b, b_rc, rows, cols)
    assert da[0] == 4.5 and da[-1] == 5.5 and db[0] == 5.25 and db[-1] == 4.75
    assert ua[0] == pytest.approx([-1.0, 0.0]) and ub[-1] == pytest.approx([1.0, 0.0])

    # alone (eq. 5), both are pulled left by the bigger cloud: B feels 300 e^-1.53125 vs 150 e^-1.25347
    alone_b = single_robot_force(db, ub, SIGMA)
    assert alone_b.total_xy[0] == pytest.approx(
        PEAK * (-300 * math.exp(-(5.25**2) / 18) + 150 * math.exp(-(4.75**2) / 18))
    )
    assert alone_b.total_xy[0] < 0
    assert single_robot_force(da, ua, SIGMA).total_xy[0] < 0

    # coordinated (eqs. 6 to 8): for B the right cloud is its own (V = -F_B(4.75) = V_min) and the left
    # one A's (V = +F_A(4.5)); normalised by |V_min|, its own pulls with 1 per particle, A's with
    # exp(-(2 (F_A(4.5) + F_B(4.75)) / F_B(4.75))^2) = exp(-(2 (1 + e^((4.75^2 - 4.5^2) / 18)))^2)
    f = {d: math.exp(-(d**2) / 18) for d in (4.5, 4.75, 5.25, 5.5)}
    co_b = coordinated_force(db, ub, da[None, :], np.array([1.0]), SIGMA, 2.0)
    co_a = coordinated_force(da, ua, db[None, :], np.array([1.0]), SIGMA, 2.0)
    theirs_b = math.exp(-((2 * (f[4.5] + f[4.75]) / f[4.75]) ** 2))  # about 1e-8
    theirs_a = math.exp(-((2 * (f[4.75] + f[4.5]) / f[4.5]) ** 2))
    assert co_b.total_xy[0] == pytest.approx(150.0 - 300.0 * theirs_b)
    assert co_a.total_xy[0] == pytest.approx(-300.0 + 150.0 * theirs_a)
    assert co_b.total_xy[1] == pytest.approx(0.0) and co_a.total_xy[1] == pytest.approx(0.0)


# --- Figure 8b: one cloud, two robots approach it from opposite sides ---------------------------------


def ring():
    """A loop corridor 1.5 m wide around a 8.5 m x 4.5 m block: the top is reached either way round."""
    b = np.zeros((32, 48), dtype=bool)
    b[0, :] = b[-1, :] = True
    b[:, 0] = b[:, -1] = True
    b[7:25, 7:41] = True
    return b


def test_figure8b_one_cloud_approached_from_both_sides():
    b = ring()
    a_rc, b_rc = (3, 22), (3, 26)  # side by side in the bottom corridor, 1 m apart
    cc, rr = np.meshgrid(np.arange(19, 23), np.arange(26, 30))  # a cloud in the top corridor, left of centre
    rows, cols = rr.ravel(), cc.ravel()
    _, da, ua = field_and_dirs(b, a_rc, rows, cols)
    _, db, ub = field_and_dirs(b, b_rc, rows, cols)
    # alone, both go round the left, the shorter way for both: e.g. to the cloud's near corner (26, 22)
    # A: 16 left + 23 up + 16 right = 55 steps; B: 20 + 23 + 16 = 59 steps, against 15 + 23 + 19 = 57 round
    # the right for B at (26, 22) only: most of the cloud is nearer round the left for B too
    corner = int(np.flatnonzero((rows == 26) & (cols == 22))[0])
    assert da[corner] == pytest.approx(55 * CELL)
    assert db[corner] == pytest.approx(57 * CELL)  # round the right, 2 steps shorter than round the left
    alone_a = single_robot_force(da, ua, SIGMA)
    alone_b = single_robot_force(db, ub, SIGMA)
    assert alone_a.coherence_xy[0] < -0.5
    assert alone_b.coherence_xy[0] < -0.1
    # coordinated: every particle is nearer A, so B goes for those least attractive to A, the far end,
    # and that is round the right: the two robots split and take the cloud from both sides
    co_a = coordinated_force(da, ua, db[None, :], np.array([1.0]), SIGMA, 2.0)
    co_b = coordinated_force(db, ub, da[None, :], np.array([1.0]), SIGMA, 2.0)
    assert co_a.coherence_xy[0] < -0.5
    assert co_b.coherence_xy[0] > 0.1


def test_figure8b_open_room_robots_flank_a_wide_cloud():
    b = np.zeros((40, 48), dtype=bool)
    b[0, :] = b[-1, :] = True
    b[:, 0] = b[:, -1] = True
    a_rc, b_rc = (8, 22), (8, 25)
    cc, rr = np.meshgrid(
        np.arange(12, 36), np.arange(20, 24)
    )  # 6 m wide cloud 3 m north, centred between them
    rows, cols = rr.ravel(), cc.ravel()
    _, da, ua = field_and_dirs(b, a_rc, rows, cols)
    _, db, ub = field_and_dirs(b, b_rc, rows, cols)
    alone_a = single_robot_force(da, ua, SIGMA).coherence_xy
    alone_b = single_robot_force(db, ub, SIGMA).coherence_xy
    assert alone_a[0] > 0 > alone_b[0]  # alone they converge on the cloud's middle
    co_a = coordinated_force(da, ua, db[None, :], np.array([1.0]), SIGMA, 2.0).coherence_xy
    co_b = coordinated_force(db, ub, da[None, :], np.array([1.0]), SIGMA, 2.0).coherence_xy
    assert co_a[0] < -0.1 and co_b[0] > 0.1  # coordinated they fan out to its two halves
    assert co_a[1] > 0.5 and co_b[1] > 0.5  # and still head for it


# --- Figure 9: the split follows map distance -------------------------------------------------------


def test_figure9_wall_split_follows_map_distance():
    # a room 10 m x 6 m split by a wall along y = 3 m from x = 0 to x = 8 m; the gap is at the right end
    b = np.zeros((26, 42), dtype=bool)
    b[0, :] = b[-1, :] = True
    b[:, 0] = b[:, -1] = True
    b[13, 1:33] = True  # the wall: row 13, cols 1..32
    a_rc, b_rc = (11, 8), (22, 8)  # A 0.5 m below the wall, B 2.25 m above it
    p_rc = (15, 8)  # a particle 0.5 m above the wall: 1 m from A in straight line, 1.75 m from B
    rows, cols = np.array([p_rc[0]]), np.array([p_rc[1]])
    _, da, ua = field_and_dirs(b, a_rc, rows, cols)
    _, db, _ = field_and_dirs(b, b_rc, rows, cols)
    # A walks round the wall's end: 25 cols right, 4 rows up, 25 cols back = 54 steps; B: 7 steps down
    assert da[0] == pytest.approx(54 * CELL)
    assert db[0] == pytest.approx(7 * CELL)
    euclid_a, euclid_b = 4 * CELL, 7 * CELL
    assert euclid_a < euclid_b
    # eq. 6 for A: with map distances the particle is B's (V > 0), with straight lines it would be A's
    v_map = eq6_values(da, db[None, :], np.array([1.0]), SIGMA)
    v_euclid = eq6_values(np.array([euclid_a]), np.array([[euclid_b]]), np.array([1.0]), SIGMA)
    assert v_map[0] == pytest.approx(PEAK * math.exp(-0.5 * (7 * CELL / SIGMA) ** 2))
    assert v_euclid[0] == pytest.approx(-PEAK * math.exp(-0.5 * (euclid_a / SIGMA) ** 2))
    # and A's pull towards it points to the gap (+x), not through the wall (+y)
    assert ua[0][0] > 0.9


def test_figure9_shaded_regions_count():
    """The boundary between the two shaded regions of Figure 9, counted in cells of one row above the wall."""
    b = np.zeros((26, 42), dtype=bool)
    b[0, :] = b[-1, :] = True
    b[:, 0] = b[:, -1] = True
    b[13, 1:33] = True
    cols = np.arange(1, 41)
    rows = np.full(cols.size, 14)  # the row just above the wall
    _, da, _ = field_and_dirs(b, (11, 8), rows, cols)
    _, db, _ = field_and_dirs(b, (22, 8), rows, cols)
    nearer_a = da < db
    # A's distance to (14, c): 24 + 3 + |33 - c| for c <= 33 (round the end at col 33), B's: 8 + |c - 8|.
    # A wins where 27 + 33 - c < 8 + c - 8, i.e. c > 30: cols 31..40 are A's, 1..30 B's
    assert np.flatnonzero(nearer_a).tolist() == list(range(30, 40))


# --- section 6.2: inertia ---------------------------------------------------------------------------


def test_steer_inertia_keeps_heading_between_balanced_clouds():
    heading = 0.0
    # two clouds pull equally ahead and behind: coherence 0, the heading wins
    balanced = Force((0.0, 0.0), (0.0, 0.0))
    assert steer(balanced, heading, 0.5) == pytest.approx((1.0, 0.0))
    # behind pulls 2x harder than ahead: coherence (-1/3, 0); -1/3 + 0.5 > 0, still ahead
    assert steer(Force((0.0, 0.0), (-1.0 / 3.0, 0.0)), heading, 0.5) == pytest.approx((1.0, 0.0))
    # a coherent pull behind (all particles there): -1 + 0.5 < 0, the robot turns round
    assert steer(Force((0.0, 0.0), (-1.0, 0.0)), heading, 0.5) == pytest.approx((-1.0, 0.0))
    # sideways: (0, 1) + 0.5 (1, 0), normalised
    sx, sy = steer(Force((0.0, 0.0), (0.0, 1.0)), heading, 0.5)
    assert (sx, sy) == pytest.approx((0.5 / math.hypot(0.5, 1.0), 1.0 / math.hypot(0.5, 1.0)))


def test_single_robot_force_survives_underflow():
    # a cloud 200 sigmas away: every eq. 5 magnitude underflows, the direction must not
    d = np.array([600.0, 601.0])
    u = np.array([[0.0, 1.0], [0.0, 1.0]])
    f = single_robot_force(d, u, SIGMA)
    assert f.total_xy == (0.0, 0.0)
    assert f.coherence_xy == pytest.approx((0.0, 1.0))


def test_compiled_coordinated_force_equals_eqs_6_to_8():
    rng = np.random.default_rng(4)
    own = rng.uniform(0.0, 20.0, 200)
    own[[3, 50]] = np.inf  # unreachable for this robot: left out
    mates = rng.uniform(0.0, 20.0, (3, 200))
    mates[1, 7] = np.inf
    prio = np.array([1.0, 2.0, 0.5])
    ang = rng.uniform(-math.pi, math.pi, 200)
    dirs = np.stack([np.cos(ang), np.sin(ang)], axis=1)
    f = coordinated_force(own, dirs, mates, prio, SIGMA, 2.0)
    ok = np.isfinite(own)
    mag = eq7_magnitudes(eq6_values(own[ok], mates[:, ok], prio, SIGMA), 2.0)
    want = mag @ dirs[ok]
    assert f.total_xy == pytest.approx(tuple(want), rel=1e-9)
    assert f.coherence_xy == pytest.approx(tuple(want / mag.sum()), rel=1e-9)


# --- The far bulk: coordination must not erase eq. 5's locality --------------------------------------


def test_a_far_cloud_nobody_is_near_does_not_pull_a_robot_off_its_own_particles():
    """Section 4: "each robot selects a subset of its particle cloud to visit, and ignores the rest".

    A corridor along x. r1 at x = 5, r2 at x = 15; 100 particles at x = 3 (r1's: 2 m from it, 12 m from
    r2), 100 at x = 17 (r2's), and 1000 at x = 40, 35 m from r1 and 25 m from r2: the bulk of a cloud
    that nobody has searched yet. Alone, by eq. 5, r1 clears the particles next to it (F(2 m) x 100
    against F(35 m) x 1000 ~ 0). Coordinated, it must do the same: the far particles are r2's by eq. 6
    (nearer to r2) and nobody's in practice, V ~ 0 for both robots. With V normalised by its spread,
    V = 0 sat mid-way between r1's particles (V_min) and r2's (V_max) and pulled with e^-1 each:
    1000 x 0.37 against 100 x 1, and r1 left its own particles for the far bulk, as every robot would.
    """
    own = np.concatenate([np.full(100, 2.0), np.full(100, 12.0), np.full(1000, 35.0)])
    mate = np.concatenate([np.full(100, 12.0), np.full(100, 2.0), np.full(1000, 25.0)])[None, :]
    dirs = np.concatenate([np.tile([-1.0, 0.0], (100, 1)), np.tile([1.0, 0.0], (1100, 1))])
    alone = single_robot_force(own, dirs, SIGMA)
    assert alone.coherence_xy[0] < -0.9  # eq. 5: the near particles
    coordinated = coordinated_force(own, dirs, mate, np.array([1.0]), SIGMA, 2.0)
    assert coordinated.coherence_xy[0] < -0.5, coordinated
