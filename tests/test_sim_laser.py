"""The simulated SICK LMS-200 (simserver.sensors.observe via World.sense): exact ranges in a known room,
misses at range max, beams that hit other bodies, Stage's beam spacing and noise model."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fleet.grid import Grid
from simserver.params import BodyParams, FiducialParams, LaserParams, TargetParams
from simserver.world import Pose, World

NO_TARGET = TargetParams(behaviour="none")


def box_room(rows: int, cols: int, cell_m: float) -> Grid:
    """A rows x cols grid whose outermost ring of cells is wall."""
    blocked = np.zeros((rows, cols), dtype=bool)
    blocked[0, :] = blocked[-1, :] = True
    blocked[:, 0] = blocked[:, -1] = True
    return Grid(blocked, cell_m)


def make_world(grid, robots, target=None, laser=None, target_params=None):
    return World(
        grid,
        robots,
        target,
        BodyParams(),
        laser or LaserParams(),
        FiducialParams(),
        target_params
        or (NO_TARGET if target is None else TargetParams(behaviour="waypoints", waypoints=((0, 0),))),
        0.1,
        np.random.default_rng(0),
    )


def test_scan_in_a_known_room_gives_the_exact_wall_ranges():
    # 5 m x 5 m room of 0.05 m cells; the inner faces of the walls are at x, y = 0.05 and 4.95.
    grid = box_room(100, 100, 0.05)
    laser = LaserParams(samples=181)  # 1 degree apart, so 0, 45 and 90 degrees are beams
    world = make_world(grid, [("r1", Pose(2.52, 2.47, 0.0))], laser=laser)
    (frame,) = world.sense()
    r = frame.ranges_m
    assert frame.angle_min_rad == pytest.approx(-math.pi / 2)
    assert frame.angle_increment_rad == pytest.approx(math.pi / 180)
    assert r.shape == (181,)
    assert r[90] == pytest.approx(4.95 - 2.52, abs=1e-9)  # straight ahead: east wall
    assert r[0] == pytest.approx(2.47 - 0.05, abs=1e-9)  # -90 deg: south wall
    assert r[180] == pytest.approx(4.95 - 2.47, abs=1e-9)  # +90 deg: north wall
    # +45 deg: reaches x = 4.95 (after 2.43 m in x) while y = 4.90 < 4.95, so the east wall
    assert r[135] == pytest.approx((4.95 - 2.52) * math.sqrt(2.0), abs=1e-9)
    # -45 deg: y falls to 0.05 after 2.42 m, x = 4.94 < 4.95, so the south wall
    assert r[45] == pytest.approx((2.47 - 0.05) * math.sqrt(2.0), abs=1e-9)


def test_scan_turns_with_the_robot():
    grid = box_room(100, 100, 0.05)
    laser = LaserParams(samples=181)
    world = make_world(grid, [("r1", Pose(2.52, 2.47, math.pi / 2))], laser=laser)
    (frame,) = world.sense()
    assert frame.ranges_m[90] == pytest.approx(4.95 - 2.47, abs=1e-9)  # ahead is now north
    assert frame.ranges_m[0] == pytest.approx(4.95 - 2.52, abs=1e-9)  # the right-most beam points east


def test_default_sick_beams_are_spaced_fov_over_samples_minus_one():
    grid = box_room(100, 100, 0.05)
    world = make_world(grid, [("r1", Pose(2.5, 2.5, 0.0))])
    (frame,) = world.sense()
    assert frame.ranges_m.shape == (180,)
    assert frame.angle_increment_rad == pytest.approx(math.pi / 179)
    # the first and last beams lie exactly on the edges of the 180 degree fan
    assert frame.angle_min_rad + 179 * frame.angle_increment_rad == pytest.approx(math.pi / 2)


def test_a_beam_with_nothing_in_range_reads_range_max():
    # 30 m x 30 m room, robot in the middle: every wall is more than 14 m away
    grid = box_room(300, 300, 0.1)
    world = make_world(grid, [("r1", Pose(15.03, 14.96, 0.3))])
    (frame,) = world.sense()
    assert np.all(frame.ranges_m == 8.0)


def test_a_beam_hits_another_robot_and_the_target():
    grid = box_room(100, 100, 0.05)
    laser = LaserParams(samples=181)
    # r2 faces +x: its box spans x in [3.5 - 0.04465 - 0.2555, ...]; its back face is at 3.19985
    world = make_world(grid, [("r1", Pose(2.0, 2.5, 0.0)), ("r2", Pose(3.5, 2.5, 0.0))], laser=laser)
    r1, r2 = world.sense()
    assert r1.ranges_m[90] == pytest.approx(3.5 - 0.04465 - 0.2555 - 2.0, abs=1e-9)
    # r2 looks ahead at the east wall, not at itself
    assert r2.ranges_m[90] == pytest.approx(4.95 - 3.5, abs=1e-9)
    # r2 turned by 90 degrees: its side (half width 0.2) faces r1
    world = make_world(grid, [("r1", Pose(2.0, 2.5, 0.0)), ("r2", Pose(3.5, 2.5, math.pi / 2))], laser=laser)
    assert world.sense()[0].ranges_m[90] == pytest.approx(3.5 - 0.2 - 2.0, abs=1e-9)
    # the target: a disc of 0.2 m at (3.5, 2.5)
    world = make_world(grid, [("r1", Pose(2.0, 2.5, 0.0))], target=Pose(3.5, 2.5, 0.0), laser=laser)
    assert world.sense()[0].ranges_m[90] == pytest.approx(3.5 - 0.2 - 2.0, abs=1e-9)


def test_a_beam_off_centre_meets_the_disc_where_the_circle_is():
    grid = box_room(100, 100, 0.05)
    laser = LaserParams(samples=181)
    world = make_world(grid, [("r1", Pose(2.0, 2.5, 0.0))], target=Pose(3.5, 2.6, 0.0), laser=laser)
    # beam 95 points at +5 degrees: solve |o + t d - c|^2 = r^2, o = (2, 2.5), c = (3.5, 2.6), r = 0.2
    a = math.radians(5.0)
    fx, fy = 2.0 - 3.5, 2.5 - 2.6
    b = fx * math.cos(a) + fy * math.sin(a)
    q = fx * fx + fy * fy - 0.2**2
    t = -b - math.sqrt(b * b - q)
    assert 1.29 < t < 1.31
    assert world.sense()[0].ranges_m[95] == pytest.approx(t, abs=1e-9)


def test_noise_is_only_on_hits_and_clipped():
    # robot facing west, 1.4 m from the west wall's face (x = 0.1) in a 30 m room: the beams ahead hit
    # the wall at 1.4 / cos(bearing), those along the room (bearings near +-90 deg) reach 8 m and miss
    grid = box_room(300, 300, 0.1)
    pose = Pose(1.5, 15.0, math.pi)
    bearing = -math.pi / 2 + np.arange(180) * (math.pi / 179)
    ahead = np.abs(bearing) < math.radians(60)
    expected = 1.4 / np.cos(bearing[ahead])
    clean = make_world(grid, [("r1", pose)]).sense()[0].ranges_m
    np.testing.assert_allclose(clean[ahead], expected, atol=1e-9)
    misses = clean == 8.0
    assert misses.sum() > 10
    noisy = make_world(grid, [("r1", pose)], laser=LaserParams(noise_std_m=0.05)).sense()[0].ranges_m
    err = noisy[ahead] - expected
    assert 0.03 < np.std(err) < 0.07
    assert np.all(noisy[misses] == 8.0)  # Stage adds noise to hits only
    assert np.all(noisy <= 8.0)


def _numpy_observe(grid, sensors, target, bodies, laser, fiducial, rng_laser):
    """The beams of one sense pass as the simulator computed them in numpy array steps before the
    pass became one compiled call: the reference for the compiled one's bits."""
    from fleet.grid import cast_rays_unchecked
    from simserver.sensors import _hit_bodies, _rays

    samples = laser.samples
    rel = laser.angle_min_rad + laser.angle_increment_rad * np.arange(samples, dtype=np.float64)
    ox, oy, angle, owner, dist, bearing, _heading = _rays(bodies.pose, sensors, rel, target)
    n_beams = sensors.size * samples
    if laser.noise_angle > 0.0:
        jitter = laser.angle_increment_rad * laser.noise_angle * 0.5
        angle[:n_beams] += jitter * rng_laser.uniform(-1.0, 1.0, n_beams)
    cast_max = max(laser.range_max_m, fiducial.range_max_m) if target >= 0 else laser.range_max_m
    ranges = cast_rays_unchecked(grid, ox, oy, angle, cast_max)
    np.minimum(ranges[:n_beams], laser.range_max_m, out=ranges[:n_beams])
    hit = _hit_bodies(bodies, ox, oy, angle, owner, ranges)
    beams = ranges[:n_beams]
    if laser.noise_std_m > 0.0 or laser.noise_prop > 0.0:
        hits = beams < laser.range_max_m
        noisy = beams.copy()
        if laser.noise_prop > 0.0:
            noisy += beams * laser.noise_prop * rng_laser.uniform(-1.0, 1.0, n_beams)
        if laser.noise_std_m > 0.0:
            noisy += rng_laser.normal(0.0, laser.noise_std_m, n_beams)
        beams = np.where(hits, np.clip(noisy, 0.0, laser.range_max_m), beams)
    return beams.reshape(sensors.size, samples), hit[n_beams:], dist, bearing


@pytest.mark.parametrize(
    "laser",
    [
        LaserParams(),
        LaserParams(noise_std_m=0.02),
        LaserParams(noise_prop=0.05),
        LaserParams(
            noise_std_m=0.3, noise_prop=0.2, noise_angle_deg=math.degrees(0.5)
        ),  # big enough to clip at 0 and 8 m
    ],
)
def test_the_compiled_sense_pass_equals_the_array_steps_to_the_bit(laser):
    from simserver.sensors import observe

    grid = box_room(120, 160, 0.05)
    grid.blocked[40:80, 70:74] = True  # a pillar, so that beams end on walls, bodies and the pillar
    robots = [("r1", Pose(1.0, 3.0, 0.3)), ("r2", Pose(1.8, 4.4, 2.0)), ("r3", Pose(6.5, 1.2, -2.5))]
    world = make_world(grid, robots, target=Pose(2.4, 3.1, 1.0), laser=laser)
    fid = FiducialParams()
    sightings = 0
    for k in range(5):
        a, b = np.random.default_rng(k), np.random.default_rng(k)
        got, readings = observe(
            world.grid,
            world._sensors,
            world._target_index,
            1,
            world._bodies,
            laser,
            fid,
            a,
            np.random.default_rng(0),
        )
        want, target_hit, dist, bearing = _numpy_observe(
            world.grid, world._sensors, world._target_index, world._bodies, laser, fid, b
        )
        assert got.tobytes() == want.tobytes()
        assert a.bit_generator.state == b.bit_generator.state  # the same draws, no more
        seen = (
            (dist <= fid.range_max_m)
            & (np.abs(bearing) <= 0.5 * fid.fov_rad + 1e-12)
            & (target_hit == world._target_index)
        )
        assert [r is not None for r in readings] == seen.tolist()
        sightings += int(seen.sum())
        world.step({"r1": (0.3, 0.4), "r2": (0.2, -0.3), "r3": (0.4, 0.1)})
    assert sightings > 0
