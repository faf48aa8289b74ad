"""Stage's fiducial finder (simserver.sensors.observe via World.sense): sees the target in the open, not
behind a wall or another body, not beyond range, not outside the FOV, and reads its id only within the id
range."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fleet.grid import Grid
from simserver.params import BodyParams, FiducialParams, LaserParams, TargetParams
from simserver.world import Pose, World

STILL = TargetParams(behaviour="waypoints", waypoints=((0.0, 0.0),), fiducial_id=7)


def open_room(wall_col: int | None = None) -> Grid:
    """20 m x 20 m at 0.1 m, a wall ring; optionally a full-height wall one cell thick at ``wall_col``."""
    blocked = np.zeros((200, 200), dtype=bool)
    blocked[0, :] = blocked[-1, :] = True
    blocked[:, 0] = blocked[:, -1] = True
    if wall_col is not None:
        blocked[:, wall_col] = True
    return Grid(blocked, 0.1)


def detections(grid, robot, target, fiducial=None, others=()):
    world = World(
        grid,
        [("r1", robot), *others],
        target,
        BodyParams(),
        LaserParams(),
        fiducial or FiducialParams(),
        STILL,
        0.1,
        np.random.default_rng(0),
    )
    return world.sense()[0].fiducials


def test_sees_the_target_in_the_open_with_range_bearing_heading_and_id():
    grid = open_room()
    (f,) = detections(grid, Pose(5.0, 10.0, 0.0), Pose(8.0, 10.0, 1.0))
    assert f.fiducial_id == 7
    assert f.range_m == pytest.approx(3.0)
    assert f.bearing_rad == pytest.approx(0.0)
    assert f.heading_rad == pytest.approx(1.0)
    # 30 degrees to the left of a robot facing north-east
    a = math.radians(45 + 30)
    (f,) = detections(
        grid, Pose(5.0, 10.0, math.radians(45)), Pose(5.0 + 3 * math.cos(a), 10.0 + 3 * math.sin(a), 0.0)
    )
    assert f.range_m == pytest.approx(3.0)
    assert f.bearing_rad == pytest.approx(math.radians(30))
    assert f.heading_rad == pytest.approx(math.radians(-45))


def test_not_behind_a_wall():
    grid = open_room(wall_col=65)  # cells x in [6.5, 6.6): between the robot and the target
    assert detections(grid, Pose(5.0, 10.0, 0.0), Pose(8.0, 10.0, 0.0)) == ()
    # same geometry, wall moved behind the target: seen again
    grid = open_room(wall_col=95)
    assert len(detections(grid, Pose(5.0, 10.0, 0.0), Pose(8.0, 10.0, 0.0))) == 1


def test_not_behind_another_robot():
    grid = open_room()
    blocker = ("r2", Pose(6.5, 10.0, math.pi / 2))
    assert detections(grid, Pose(5.0, 10.0, 0.0), Pose(8.0, 10.0, 0.0), others=[blocker]) == ()
    # r2 moved 1 m aside: the ray to the target's centre passes
    aside = ("r2", Pose(6.5, 11.0, math.pi / 2))
    assert len(detections(grid, Pose(5.0, 10.0, 0.0), Pose(8.0, 10.0, 0.0), others=[aside])) == 1


def test_not_beyond_range_and_id_only_within_id_range():
    grid = open_room()
    robot = Pose(2.0, 10.0, 0.0)
    assert detections(grid, robot, Pose(2.0 + 8.5, 10.0, 0.0)) == ()  # beyond range_max 8 m
    (f,) = detections(grid, robot, Pose(2.0 + 7.9, 10.0, 0.0))
    assert f.fiducial_id == -1  # seen, but beyond range_max_id 5 m: anonymous
    assert f.range_m == pytest.approx(7.9)
    (f,) = detections(grid, robot, Pose(2.0 + 4.9, 10.0, 0.0))
    assert f.fiducial_id == 7
    narrow = FiducialParams(range_max_m=4.0, range_max_id_m=2.0)
    assert detections(grid, robot, Pose(2.0 + 4.9, 10.0, 0.0), fiducial=narrow) == ()
    (f,) = detections(grid, robot, Pose(2.0 + 3.0, 10.0, 0.0), fiducial=narrow)
    assert f.fiducial_id == -1


def test_not_outside_the_field_of_view():
    grid = open_room()
    robot = Pose(10.0, 10.0, 0.0)
    behind = Pose(7.0, 10.0, 0.0)
    assert detections(grid, robot, behind) == ()  # bearing 180 deg, FOV 180 deg
    assert len(detections(grid, robot, behind, fiducial=FiducialParams(fov_deg=360.0))) == 1
    # paper B1: a 120 degree sensor; a target at bearing 70 deg is out, at 50 deg in
    fov120 = FiducialParams(fov_deg=120.0)
    at70 = Pose(10.0 + 3 * math.cos(math.radians(70)), 10.0 + 3 * math.sin(math.radians(70)), 0.0)
    at50 = Pose(10.0 + 3 * math.cos(math.radians(50)), 10.0 + 3 * math.sin(math.radians(50)), 0.0)
    assert detections(grid, robot, at70, fiducial=fov120) == ()
    (f,) = detections(grid, robot, at50, fiducial=fov120)
    assert f.bearing_rad == pytest.approx(math.radians(50))


def test_noise_perturbs_range_and_bearing():
    grid = open_room()
    noisy = FiducialParams(noise_range_m=0.1, noise_bearing_deg=math.degrees(0.05))
    ranges, bearings = [], []
    for seed in range(40):
        world = World(
            grid,
            [("r1", Pose(5.0, 10.0, 0.0))],
            Pose(8.0, 10.0, 0.0),
            BodyParams(),
            LaserParams(),
            noisy,
            STILL,
            0.1,
            np.random.default_rng(seed),
        )
        (f,) = world.sense()[0].fiducials
        ranges.append(f.range_m)
        bearings.append(f.bearing_rad)
    assert 0.05 < np.std(ranges) < 0.2
    assert abs(np.mean(ranges) - 3.0) < 0.06
    assert 0.025 < np.std(bearings) < 0.1
