"""controller.localize: the MCL kernels against numbers worked out by hand, and the filter on real scans.

The hand-worked numbers: Thrun et al.'s Table 5.6 for a straight metre and for a metre with one noise
draw, Table 6.3's log likelihood for a beam ending one cell short of a wall, the weights and the
estimate's means. The filter: tracking a robot driven through the B1 office on biased odometry (the
estimate stays within centimetres while the odometry drifts away), and a global start in a room
whose shape tells its corners apart.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from controller.localize import (
    OFF_MAP_LOG,
    Localizer,
    MclParams,
    estimate_kernel,
    log_likelihood_field,
    motion_kernel,
    sensor_kernel,
    surface_distance_m,
    weights_kernel,
)
from fleet.examples import MAPS
from fleet.grid import Grid, cast_scan
from fleet.maps import downsample, free_space, load_map


def _move(particle, prev, now, alpha=(0.0, 0.0, 0.0, 0.0), z=(0.0, 0.0, 0.0)):
    p = np.array([particle], dtype=np.float64)
    motion_kernel(
        p,
        np.array(prev, np.float64),
        np.array(now, np.float64),
        np.array(alpha, np.float64),
        np.array(z, np.float64).reshape(3, 1),
    )
    return p[0]


def test_motion_model_moves_a_particle_by_the_odometrys_change_in_its_own_frame() -> None:
    # odometry: a metre along +x. A particle at (1, 2) heading +y goes a metre along +y.
    np.testing.assert_allclose(_move((1.0, 2.0, math.pi / 2), (0, 0, 0), (1, 0, 0)), (1.0, 3.0, math.pi / 2))
    # odometry: a quarter turn to +y, then a metre (rot1 = pi/2, trans = 1, rot2 = 0)
    np.testing.assert_allclose(
        _move((0.0, 0.0, 0.0), (0, 0, 0), (0, 1, math.pi / 2)), (0, 1, math.pi / 2), atol=1e-12
    )
    # a turn on the spot: no translation, the heading turns by the odometry's turn
    np.testing.assert_allclose(_move((3.0, 4.0, 0.5), (1, 1, 0), (1, 1, 0.3)), (3.0, 4.0, 0.8), atol=1e-12)


def test_motion_model_noise_is_table_5_6s() -> None:
    # a straight metre, alpha2 = 0.04: the first rotation's sd is sqrt(alpha2 trans^2) = 0.2, so with
    # z = 1 the particle turns by -0.2 first: (cos 0.2, -sin 0.2) = (0.980067, -0.198669), heading -0.2
    out = _move((0.0, 0.0, 0.0), (0, 0, 0), (1, 0, 0), alpha=(0.0, 0.04, 0.0, 0.0), z=(1.0, 0.0, 0.0))
    np.testing.assert_allclose(out, (0.9800665778, -0.1986693308, -0.2), atol=1e-9)
    # alpha3 = 0.01: the translation's sd is 0.1 m; z = -2 makes it 1.2 m
    out = _move((0.0, 0.0, 0.0), (0, 0, 0), (1, 0, 0), alpha=(0.0, 0.0, 0.01, 0.0), z=(0.0, -2.0, 0.0))
    np.testing.assert_allclose(out, (1.2, 0.0, 0.0), atol=1e-12)


def test_backing_up_is_not_two_half_turns() -> None:
    # odometry: 1 m backwards. rot1 = pi, rot2 = -pi, but their noise is scaled by their angle to the
    # line of travel (0): with alpha1 = 1 and z = 1 nothing turns
    out = _move((0.0, 0.0, 0.0), (0, 0, 0), (-1, 0, 0), alpha=(1.0, 0.0, 0.0, 0.0), z=(1.0, 0.0, 1.0))
    np.testing.assert_allclose(out[:2], (-1.0, 0.0), atol=1e-9)
    assert abs(math.remainder(out[2], 2 * math.pi)) < 1e-9


def _wall_room() -> Grid:
    """10 x 10 cells of 0.1 m; column 9 (x in [0.9, 1.0)) is a wall."""
    blocked = np.zeros((10, 10), dtype=bool)
    blocked[:, 9] = True
    return Grid(blocked, 0.1)


def test_surface_distance_peaks_on_the_walls_face() -> None:
    d = surface_distance_m(_wall_room())
    # column 8's centre is 0.05 m from the wall's face, column 7's 0.15 m; inside the wall: 0.05 m
    # (half a cell) from its centre to the free side; the far border is outside = blocked
    np.testing.assert_allclose(d[5, [7, 8, 9]], [0.15, 0.05, 0.05])


def test_likelihood_field_and_a_beam_by_hand() -> None:
    grid = _wall_room()
    sigma, z_hit, z_rand, z_max = 0.2, 0.9, 0.1, 8.0
    field = log_likelihood_field(grid, sigma, z_hit, z_rand, z_max)
    # d = 0.05 m: 0.9 exp(-0.05^2 / 0.08) / (sqrt(2 pi) 0.2) + 0.1 / 8
    #   = 0.9 * 0.969233 / 0.501326 + 0.0125 = 1.740007 + 0.0125 = 1.752507; log = 0.561047
    assert field[5, 8] == pytest.approx(0.5610471, abs=1e-6)
    # a particle at (0.45, 0.55) heading 0, one beam straight ahead reading 0.4 m: it ends at x = 0.85,
    # in column 8; a second beam that read the maximum range is skipped (Table 6.3)
    particles = np.array([[0.45, 0.55, 0.0], [0.95, 0.55, 0.0], [-1.0, 0.5, 0.0]])
    log_l = sensor_kernel(
        particles, np.array([0.0, 0.0]), np.array([0.4, z_max]), z_max, field,
        grid.blocked, grid.cell_m, 0.0, 0.0, math.log(z_rand / z_max),
    )  # fmt: skip
    assert log_l[0] == pytest.approx(0.5610471, abs=1e-6)
    assert log_l[1] == OFF_MAP_LOG  # standing in the wall
    assert log_l[2] == OFF_MAP_LOG  # off the map


def test_weights_and_estimate_by_hand() -> None:
    w = np.array([0.5, 0.25, 0.25])
    weights_kernel(w, np.array([0.0, math.log(2.0), -1.0e6]))
    # 0.5 * 1/2, 0.25 * 1, 0.25 * 0 (relative to the largest), normalised: 0.5, 0.5, 0
    np.testing.assert_allclose(w, [0.5, 0.5, 0.0], atol=1e-12)
    particles = np.array([[0.0, 0.0, 0.1], [2.0, 4.0, -0.3], [100.0, 100.0, 3.0]])
    x, y, th = estimate_kernel(particles, w)
    assert (x, y) == pytest.approx((1.0, 2.0))
    assert th == pytest.approx(-0.1)  # the circular mean of 0.1 and -0.3 at equal weights


@pytest.fixture(scope="module")
def office() -> tuple[Grid, Grid, np.ndarray]:
    fine = load_map(MAPS / "b1_office.yaml").grid
    plan = downsample(fine, 0.15)
    return fine, plan, free_space(plan, np.array([[11.0, 5.75]]))


def _drive(plan: Grid, free: np.ndarray, ticks: int, seed: int) -> np.ndarray:
    from controller.bench import drive_team

    return drive_team(plan, free, 1, ticks, np.random.default_rng(seed))[:, 0]


def test_mcl_tracks_a_robot_on_biased_odometry_where_dead_reckoning_drifts(office) -> None:
    fine, plan, free = office
    poses = _drive(plan, free, 900, seed=4)
    fov, beams = 2 * math.pi / 3, 180
    angles = -fov / 2 + np.arange(beams) * fov / (beams - 1)
    odom = poses[0].copy()
    loc = Localizer(MclParams(), fine, plan, free, tuple(odom), angles, 8.0, np.random.default_rng(1))
    errors, drift = [], []
    for t in range(1, len(poses)):  # Stage's error model at its worst: 1.5 % of distance, 2.5 % of turn
        d = poses[t] - poses[t - 1]
        odom[2] += math.remainder(d[2], 2 * math.pi) * 1.025
        step = math.hypot(d[0], d[1]) * 1.015
        odom[0] += step * math.cos(odom[2])
        odom[1] += step * math.sin(odom[2])
        x, y, th = poses[t]
        est = loc.step(
            (float(odom[0]), float(odom[1]), float(odom[2])),
            cast_scan(fine, float(x), float(y), float(th), fov, beams, 8.0),
        )
        errors.append(math.hypot(est[0] - x, est[1] - y))
        drift.append(math.hypot(odom[0] - x, odom[1] - y))
    assert max(drift) > 0.3  # the odometry alone is off by decimetres after 90 s
    assert float(np.median(errors)) < 0.05
    assert max(errors) < 0.25
    assert loc.updates > 50 and loc.resamples > 0


def test_mcl_from_a_global_spread_finds_the_robot_in_a_room_that_tells_its_corners_apart() -> None:
    # a 6 m x 4 m room at 5 cm with a pillar off-centre and a bay on one side: no symmetry
    blocked = np.zeros((80, 120), dtype=bool)
    blocked[[0, -1], :] = True
    blocked[:, [0, -1]] = True
    blocked[20:36, 30:44] = True  # the pillar
    blocked[60:80, 90:100] = True  # a wall stub
    fine = Grid(blocked, 0.05)
    plan = downsample(fine, 0.15)
    free = free_space(plan, np.array([[4.0, 1.0]]))
    fov, beams = math.pi, 180
    angles = -fov / 2 + np.arange(beams) * fov / (beams - 1)
    params = MclParams(particles=2000, start="global")
    true = np.array([4.5, 1.0, 2.0])
    loc = Localizer(params, fine, plan, free, (0.0, 0.0, 0.0), angles, 8.0, np.random.default_rng(3))
    odom = np.zeros(3)
    for _ in range(120):  # turn on the spot for 12 s, a scan every tick (the filter updates on turns)
        true[2] = math.remainder(true[2] + 0.05, 2 * math.pi)
        odom[2] += 0.05
        est = loc.step(
            (0.0, 0.0, float(odom[2])), cast_scan(fine, true[0], true[1], true[2], fov, beams, 8.0)
        )
    assert math.hypot(est[0] - true[0], est[1] - true[1]) < 0.2
    assert abs(math.remainder(est[2] - true[2], 2 * math.pi)) < 0.1
