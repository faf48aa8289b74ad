"""Pioneer-3DX bodies (simserver.world.World.step, simserver.geometry): velocity bounds, acceleration
ramps, arcs, stopping at walls without tunnelling, and bodies that never overlap."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fleet.grid import Grid
from simserver.params import BodyParams, FiducialParams, LaserParams, TargetParams
from simserver.world import Pose, World

NO_TARGET = TargetParams(behaviour="none")
FRONT_M = 0.2555 - 0.04465  # Pioneer-3DX: the box's front face ahead of the centre of rotation
BACK_M = 0.2555 + 0.04465


def room(rows: int, cols: int, cell_m: float) -> np.ndarray:
    blocked = np.zeros((rows, cols), dtype=bool)
    blocked[0, :] = blocked[-1, :] = True
    blocked[:, 0] = blocked[:, -1] = True
    return blocked


def world_of(blocked, cell_m, robots, body=None, dt_s=0.1, target=None, target_params=None):
    return World(
        Grid(blocked, cell_m),
        robots,
        target,
        body or BodyParams(),
        LaserParams(),
        FiducialParams(),
        target_params or NO_TARGET,
        dt_s,
        np.random.default_rng(0),
    )


def footprint_points(pose: Pose, body: BodyParams, step_m: float = 0.005) -> np.ndarray:
    """Points filling the body's rectangle (boundary included), in the map frame."""
    xs = np.linspace(
        body.offset_x_m - body.half_length_m,
        body.offset_x_m + body.half_length_m,
        int(body.length_m / step_m) + 1,
    )
    ys = np.linspace(-body.half_width_m, body.half_width_m, int(body.width_m / step_m) + 1)
    lx, ly = np.meshgrid(xs, ys)
    c, s = math.cos(pose.theta_rad), math.sin(pose.theta_rad)
    return np.stack([pose.x_m + c * lx - s * ly, pose.y_m + s * lx + c * ly], axis=-1).reshape(-1, 2)


def inside_body(points: np.ndarray, pose: Pose, body: BodyParams, shrink_m: float = 1e-6) -> np.ndarray:
    c, s = math.cos(pose.theta_rad), math.sin(pose.theta_rad)
    dx = points[:, 0] - pose.x_m
    dy = points[:, 1] - pose.y_m
    lx = c * dx + s * dy - body.offset_x_m
    ly = -s * dx + c * dy
    return (np.abs(lx) < body.half_length_m - shrink_m) & (np.abs(ly) < body.half_width_m - shrink_m)


def in_wall(points: np.ndarray, blocked: np.ndarray, cell_m: float) -> np.ndarray:
    """Points strictly inside a blocked cell (a point on a cell's edge touches, it is not inside)."""
    gx = points[:, 0] / cell_m
    gy = points[:, 1] / cell_m
    col = np.floor(gx).astype(int)
    row = np.floor(gy).astype(int)
    on_edge = (np.abs(gx - np.round(gx)) < 1e-6) | (np.abs(gy - np.round(gy)) < 1e-6)
    outside = (row < 0) | (row >= blocked.shape[0]) | (col < 0) | (col >= blocked.shape[1])
    hit = np.ones(points.shape[0], dtype=bool)
    ok = ~outside
    hit[ok] = blocked[row[ok], col[ok]]
    return hit & ~on_edge


def test_a_command_beyond_the_bounds_is_clamped():
    # no acceleration limit to speak of: the bounds alone decide
    body = BodyParams(accel_mps2=100.0, alpha_dps2=math.degrees(100.0))
    world = world_of(room(100, 100, 0.05), 0.05, [("r1", Pose(2.5, 2.5, 0.0))], body=body)
    world.step({"r1": (3.0, 10.0)})
    assert world.velocities()["r1"] == pytest.approx((0.5, math.pi / 2))
    # one tick of the arc v = 0.5, w = pi/2 for 0.1 s: radius v/w = 1/pi, turned pi/20
    robots, _ = world.truth()
    r = 0.5 / (math.pi / 2)
    assert robots["r1"].x_m == pytest.approx(2.5 + r * math.sin(math.pi / 20), abs=1e-12)
    assert robots["r1"].y_m == pytest.approx(2.5 + r * (1 - math.cos(math.pi / 20)), abs=1e-12)
    assert robots["r1"].theta_rad == pytest.approx(math.pi / 20, abs=1e-12)
    world.step({"r1": (-3.0, -10.0)})
    assert world.velocities()["r1"] == pytest.approx((-0.5, -math.pi / 2))


def test_speed_ramps_at_the_acceleration_limit():
    # Stage pioneer.inc: 0.5 m/s^2 and 90 deg/s^2; dt 0.1 s: 0.05 m/s and 9 deg/s per tick
    world = world_of(room(100, 400, 0.05), 0.05, [("r1", Pose(2.0, 2.5, 0.0))])
    speeds = []
    for _ in range(12):
        world.step({"r1": (0.5, 0.0)})
        speeds.append(world.velocities()["r1"][0])
    assert speeds == pytest.approx([0.05 * k for k in range(1, 11)] + [0.5, 0.5])
    # distance: sum of 0.005 k for k = 1..10, then 0.05 per tick at full speed
    assert world.truth()[0]["r1"].x_m == pytest.approx(2.0 + 0.005 * 55 + 0.1, abs=1e-12)
    world.step({})  # no command: hold still, decelerating at the limit
    assert world.velocities()["r1"][0] == pytest.approx(0.45)
    turn = world_of(room(100, 100, 0.05), 0.05, [("r1", Pose(2.5, 2.5, 0.0))])
    for k in range(1, 12):
        turn.step({"r1": (0.0, math.pi / 2)})
        assert turn.velocities()["r1"][1] == pytest.approx(min(k * math.radians(9), math.pi / 2))


@pytest.mark.parametrize("dt_s", [0.1, 1.0, 3.0])
def test_full_speed_into_a_thin_wall_stops_outside_it(dt_s):
    # a wall one cell (0.05 m) thick at x in [5.0, 5.05); at dt 1 s and 3 s a tick covers 0.5 m and 1.5 m,
    # ten and thirty times the wall's thickness: a swept test or nothing would catch it
    blocked = room(100, 200, 0.05)
    blocked[:, 100] = True
    body = BodyParams(accel_mps2=100.0)
    world = world_of(blocked, 0.05, [("r1", Pose(3.0, 2.5, 0.0))], body=body, dt_s=dt_s)
    events = []
    for _ in range(round(10 / dt_s)):
        events += world.step({"r1": (0.5, 0.0)})
    x = world.truth()[0]["r1"].x_m
    assert 5.0 - FRONT_M - 1e-6 <= x <= 5.0 - FRONT_M  # at contact: front face on the wall, not in it
    assert world.sense()[0].stalled
    assert world.velocities()["r1"] == (0.0, 0.0)
    stalls = [e for e in events if "stalled against a wall" in e]
    assert len(stalls) == 1 and "robot r1" in stalls[0]  # logged once, at the onset
    # backing off frees it
    world.step({"r1": (-0.5, 0.0)})
    assert not world.sense()[0].stalled
    assert world.truth()[0]["r1"].x_m < x


def test_a_body_driven_into_a_corner_at_an_angle_never_enters_it():
    blocked = room(80, 80, 0.05)
    body = BodyParams(accel_mps2=100.0, alpha_dps2=math.degrees(100.0))
    world = world_of(blocked, 0.05, [("r1", Pose(2.0, 2.0, math.radians(40)))], body=body, dt_s=0.5)
    events = []
    for k in range(60):
        events += world.step({"r1": (0.5, 0.3 if k % 20 < 10 else -0.3)})
        pose = world.truth()[0]["r1"]
        assert not in_wall(footprint_points(pose, body), blocked, 0.05).any()
    assert any("stalled against a wall" in e for e in events)


def test_rotation_in_place_near_a_wall_is_stopped_at_contact():
    # r1 stands with its side 1 cm from a wall: turning sweeps a corner into it
    blocked = room(100, 100, 0.05)
    body = BodyParams()
    y = 0.05 + 0.2 + 0.01
    world = world_of(blocked, 0.05, [("r1", Pose(2.5, y, 0.0))], body=body)
    for _ in range(20):
        world.step({"r1": (0.0, math.pi / 2)})
        pose = world.truth()[0]["r1"]
        assert not in_wall(footprint_points(pose, body), blocked, 0.05).any()
    assert world.sense()[0].stalled
    assert 0.0 < pose.theta_rad < math.radians(20)


def test_two_robots_driving_head_on_stop_at_contact_and_report_it():
    blocked = room(100, 200, 0.05)
    body = BodyParams(accel_mps2=100.0)
    world = world_of(blocked, 0.05, [("r1", Pose(3.0, 2.5, 0.0)), ("r2", Pose(7.0, 2.5, math.pi))], body=body)
    events = []
    for _ in range(60):
        events += world.step({"r1": (0.5, 0.0), "r2": (0.5, 0.0)})
    r = world.truth()[0]
    gap = (r["r2"].x_m - FRONT_M) - (r["r1"].x_m + FRONT_M)
    assert 0.0 <= gap < 1e-6
    assert any("robot r1 collided with robot r2" in e for e in events) or any(
        "robot r2 collided with robot r1" in e for e in events
    )
    # 4 m apart, fronts 4 - 2 * 0.21085 apart, closing at 1 m/s: contact after 3.58 s
    assert r["r1"].x_m + r["r2"].x_m == pytest.approx(10.0, abs=0.06)


def test_robot_and_target_collide_as_rectangle_and_disc():
    blocked = room(100, 200, 0.05)
    body = BodyParams(accel_mps2=100.0)
    target = TargetParams(behaviour="waypoints", waypoints=((6.0, 2.5),))
    world = world_of(
        blocked,
        0.05,
        [("r1", Pose(3.0, 2.5, 0.0))],
        body=body,
        target=Pose(6.0, 2.5, 0.0),
        target_params=target,
    )
    events = []
    for _ in range(100):
        events += world.step({"r1": (0.5, 0.0)})
    r, _t = world.truth()
    assert r["r1"].x_m + FRONT_M == pytest.approx(6.0 - 0.2, abs=1e-6)
    assert r["r1"].x_m + FRONT_M <= 6.0 - 0.2
    assert any("robot r1 collided with the target" in e for e in events)


def test_odometry_with_stage_error_model():
    blocked = room(100, 400, 0.05)
    body = BodyParams(odom="odom", odom_error=(0.1, 0.1, 0.1), accel_mps2=100.0)
    world = world_of(blocked, 0.05, [("r1", Pose(2.0, 2.5, 0.0))], body=body)
    for _ in range(20):
        world.step({"r1": (0.5, 0.0)})
    (frame,) = world.sense()
    true = world.truth()[0]["r1"]
    assert true.x_m == pytest.approx(3.0)
    # the error fraction is drawn once in [-0.05, 0.05]: odometry's 1 m is 0.95 .. 1.05 m
    travelled = frame.odom.x_m - 2.0
    assert 0.95 <= travelled <= 1.05 and travelled != pytest.approx(1.0, abs=1e-9)
    assert frame.odom.y_m == pytest.approx(2.5) and frame.odom.theta_rad == pytest.approx(0.0)
    gps = world_of(blocked, 0.05, [("r1", Pose(2.0, 2.5, 0.0))], body=BodyParams(accel_mps2=100.0))
    for _ in range(20):
        gps.step({"r1": (0.5, 0.0)})
    assert gps.sense()[0].odom == gps.truth()[0]["r1"]


def test_bad_commands_hold_still_and_are_reported():
    world = world_of(room(100, 100, 0.05), 0.05, [("r1", Pose(2.5, 2.5, 0.0))])
    events = world.step({"r1": (float("nan"), 0.0), "ghost": (0.1, 0.0)})
    assert world.velocities()["r1"] == (0.0, 0.0)
    assert any("not finite" in e for e in events)
    assert any("unknown robot 'ghost'" in e for e in events)


def test_overlapping_starts_are_refused():
    blocked = room(100, 100, 0.05)
    with pytest.raises(ValueError, match="overlapping"):
        world_of(blocked, 0.05, [("r1", Pose(2.5, 2.5, 0.0)), ("r2", Pose(2.8, 2.5, 0.0))])
    with pytest.raises(ValueError, match="wall"):
        world_of(blocked, 0.05, [("r1", Pose(0.2, 2.5, 0.0))])


# ---------------------------------------------------------------------------------------------------
# property: whatever they are told, bodies never overlap each other or a wall

_BLOCKED = room(60, 60, 0.05)  # 3 m x 3 m, with a pillar in the middle
_BLOCKED[28:32, 28:32] = True
_STARTS = [
    Pose(0.7, 0.7, 0.0),
    Pose(2.3, 0.7, math.pi / 2),
    Pose(2.3, 2.3, math.pi),
    Pose(0.7, 2.3, -math.pi / 2),
]
_CMD = st.tuples(st.floats(-1.0, 1.0), st.floats(-3.0, 3.0))


@settings(max_examples=25, deadline=None)
@given(
    commands=st.lists(st.lists(_CMD, min_size=4, max_size=4), min_size=5, max_size=30),
    dt_s=st.sampled_from([0.1, 0.5, 2.0]),
    hold=st.integers(1, 5),
)
def test_bodies_never_overlap_under_random_commands(commands, dt_s, hold):
    body = BodyParams(accel_mps2=5.0, alpha_dps2=math.degrees(20.0))
    world = world_of(_BLOCKED, 0.05, [(f"r{i}", p) for i, p in enumerate(_STARTS)], body=body, dt_s=dt_s)
    for cmd in commands:
        for _ in range(hold):
            world.step({f"r{i}": vw for i, vw in enumerate(cmd)})
            poses = list(world.truth()[0].values())
            pts = [footprint_points(p, body, 0.01) for p in poses]
            for i, _p in enumerate(poses):
                assert not in_wall(pts[i], _BLOCKED, 0.05).any()
                for j, q in enumerate(poses):
                    if i != j:
                        assert not inside_body(pts[i], q, body).any()
