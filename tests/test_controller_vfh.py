"""VFH+ local planner as Player's vfh driver (paper section 3.2), with Player's defaults."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controller.params import BrainParams
from controller.vfh import VFHPlanner, delta_angle, scan_to_bins
from fleet.grid import Grid, cast_scan, distance_transform_m

P = BrainParams()  # robot radius 0.3 m, safety 0.1 m, 0.2 m/s, 0.2 m/s^2, 40 deg/s
FOV = math.pi
SAMPLES = 181
INC = FOV / (SAMPLES - 1)


def open_bins(range_m: float = 8.0) -> np.ndarray:
    return scan_to_bins(-FOV / 2, INC, np.full(SAMPLES, range_m), 8.0)


def test_scan_to_bins_nearest_beam_and_misses():
    ranges = np.linspace(1.0, 7.0, SAMPLES)
    ranges[-1] = 8.0  # the leftmost beam is a miss
    bins = scan_to_bins(-FOV / 2, INC, ranges, 8.0)
    assert bins.shape == (361,)
    assert bins[0] == pytest.approx(1.0)  # bin 0: 90 degrees right = beam 0
    assert bins[180] == pytest.approx(ranges[90])  # straight ahead
    assert bins[2] == pytest.approx(ranges[1]) and bins[4] == pytest.approx(ranges[2])  # 1 and 2 degrees
    assert np.isinf(bins[360])  # a reading at range max is no return
    # a 120 degree scan: bins beyond its span take its edge beams
    narrow = scan_to_bins(-math.radians(60), math.radians(1), 1.0 + 0.05 * np.arange(121), 8.0)
    assert narrow[0] == 1.0 and narrow[60] == 1.0 and narrow[62] == pytest.approx(1.05)
    assert narrow[360] == pytest.approx(7.0)


def test_free_space_accelerates_towards_the_goal():
    vfh = VFHPlanner(P)
    speeds = []
    for _ in range(12):
        v, w = vfh.step(open_bins(), 90.0, 0.8, 0.5, vfh.last_speed_mps, 0.1)
        speeds.append(v)
        assert w == 0.0
    # max_acceleration * dt = 0.02 m/s a tick, up to max_speed
    assert speeds == pytest.approx([0.02, 0.04, 0.06, 0.08, 0.10, 0.12, 0.14, 0.16, 0.18, 0.20, 0.20, 0.20])
    # goal 45 degrees to the right (Player angle 45): turn rate (45 - 90) / 75 of 40 deg/s
    v, w = vfh.step(open_bins(), 45.0, 5.0, 0.5, 0.2, 0.1)
    assert math.degrees(w) == pytest.approx(-24.0)
    # goal behind on the right (Player 300): full right turn; behind on the left (200): full left
    assert math.degrees(vfh.step(open_bins(), 300.0, 5.0, 0.5, 0.2, 0.1)[1]) == pytest.approx(-40.0)
    assert math.degrees(vfh.step(open_bins(), 200.0, 5.0, 0.5, 0.2, 0.1)[1]) == pytest.approx(40.0)


def test_obstacle_inside_the_safety_distance_stops_and_turns():
    vfh = VFHPlanner(P)
    ranges = np.full(SAMPLES, 8.0)
    ranges[80:101] = 0.35  # straight ahead, 0.35 m < radius 0.3 + safety 0.1
    bins = scan_to_bins(-FOV / 2, INC, ranges, 8.0)
    v, w = vfh.step(bins, 100.0, 0.8, 0.5, 0.2, 0.1)  # goal slightly left
    assert v == 0.0
    assert math.degrees(w) == pytest.approx(40.0)  # on the spot, towards the goal side
    v, w = vfh.step(bins, 60.0, 0.8, 0.5, 0.0, 0.1)  # goal to the right
    assert v == 0.0 and math.degrees(w) == pytest.approx(-40.0)
    # the same obstacle at 0.45 m is outside the safety distance: the robot may move (round it)
    ranges[80:101] = 0.45
    v, _ = VFHPlanner(P).step(scan_to_bins(-FOV / 2, INC, ranges, 8.0), 100.0, 0.8, 0.5, 0.0, 0.1)
    assert v > 0.0


def test_sector_table_matches_players_interval_test():
    vfh = VFHPlanner(P)
    lo, hi = vfh._tables[0]
    r = P.robot_radius_m + P.vfh_safety_dist_0ms_m
    checked = 0
    for i in range(0, vfh._dist_m.size, 7):
        d = vfh._dist_m[i]
        if d <= r:
            assert lo[i] > hi[i]
            continue
        enl = math.degrees(math.asin(r / d))
        neg, plus = vfh._dir_deg[i] - enl, vfh._dir_deg[i] + enl
        want = set()
        for s in range(72):
            a0, a1 = 5.0 * s, 5.0 * s + 5.0
            # closed intervals [neg, plus] and [a0, a1] meet, on the circle
            for shift in (-360.0, 0.0, 360.0):
                if a0 + shift <= plus + 1e-9 and a1 + shift >= neg - 1e-9:
                    want.add(s)
        got = {k % 72 for k in range(lo[i], hi[i] + 1)}
        assert got == want
        checked += 1
    assert checked > 200


def wall_world() -> Grid:
    """A 10 m x 10 m room (0.05 m cells) with a wall 0.2 m thick across x in [1, 9), y in [4.0, 4.2)."""
    b = np.zeros((200, 200), dtype=bool)
    b[0, :] = b[-1, :] = True
    b[:, 0] = b[:, -1] = True
    b[80:84, 20:180] = True
    return Grid(b, 0.05)


def test_goal_straight_behind_a_wall_turns_and_never_closes_on_it():
    world = wall_world()
    clearance = distance_transform_m(world.blocked, world.cell_m)
    vfh = VFHPlanner(P)
    x, y, th = 5.0, 3.0, math.pi / 2  # facing the wall, 1 m from its face; the goal is straight beyond
    goal_dir = math.pi / 2
    dt = 0.1
    min_clear = math.inf
    max_turn = 0.0
    v = 0.0
    track = []
    for _ in range(600):
        ranges = cast_scan(world, x, y, th, FOV, SAMPLES, 8.0)
        bins = scan_to_bins(-FOV / 2, INC, ranges, 8.0)
        desired = 90.0 + math.degrees(math.atan2(math.sin(goal_dir - th), math.cos(goal_dir - th)))
        v, w = vfh.step(bins, desired, 0.8, 0.5, v, dt)
        if v > 0:
            # never commands motion with an obstacle inside radius + safety in front (Player's check,
            # on its 0.1 m cells: up to half a cell of slack)
            assert ranges.min() >= P.robot_radius_m + P.vfh_safety_dist_0ms_m - 0.05 - 1e-9
        x += v * math.cos(th) * dt
        y += v * math.sin(th) * dt
        th += w * dt
        r, c = world.cell_of(x, y)
        min_clear = min(min_clear, clearance[r, c])
        max_turn = max(max_turn, abs(math.degrees(th - math.pi / 2)))
        track.append((x, y))
    xs, ys = np.array(track).T
    assert max_turn > 60.0  # it turned away from the wall
    assert min_clear >= P.robot_radius_m + 0.05  # never closer than its radius plus a margin to anything
    # it went round the wall's end (x < 1 or x > 9) and on to the goal side, never over the wall
    beyond = ys > 4.2 + P.robot_radius_m
    assert beyond.any()
    first = int(np.argmax(beyond))
    assert np.any((xs[:first] < 1.0) | (xs[:first] > 9.0))


def test_delta_angle_wraps_like_player():
    assert delta_angle(350.0, 10.0) == 20.0
    assert delta_angle(10.0, 350.0) == -20.0
    assert delta_angle(90.0, 270.0) == 180.0


def side_wall_ranges(lateral_m: float, length_m: float) -> np.ndarray:
    """A wall parallel to the robot's heading, ``lateral_m`` to its right, from beside it to ``length_m`` ahead."""
    rel = -FOV / 2 + INC * np.arange(SAMPLES)  # left positive
    out = np.full(SAMPLES, 8.0)
    right = rel < 0
    with np.errstate(divide="ignore"):
        r = lateral_m / np.sin(-rel)
        fwd = lateral_m / np.tan(-rel)
    hit = right & (fwd >= 0) & (fwd <= length_m)
    out[hit] = r[hit]
    return out


def test_turning_circle_masks_directions_the_robot_cannot_turn_into():
    bins = scan_to_bins(-FOV / 2, INC, side_wall_ranges(0.55, 1.0), 8.0)
    fast = VFHPlanner(P)
    fast.last_speed_mps = 0.2
    fast.step(bins, 0.0, 5.0, 0.5, 0.2, 0.1)
    # at 0.2 m/s the minimum turning radius is 0.2 / (40 deg/s) = 0.2865 m; the blocked circle on the right
    # (centre 0.2865 m right, radius 0.2865 + 0.3 + 0.1) holds the wall up to ~0.63 m ahead, i.e. up to
    # atan2(0.63, 0.55) = 49 degrees: no heading right of that is allowed
    assert fast.min_turning_radius_m(0.2) == pytest.approx(0.2 / math.radians(40))
    assert fast.blocked_circle_radius_m == pytest.approx(0.2 / math.radians(40) + 0.4)
    assert 40.0 < fast._phi[0] < 55.0 and fast._phi[1] == 180.0
    assert fast.last_picked_deg >= fast._phi[0]
    # stopped, the circles shrink to the robot's safety radius and the wall at 0.55 m masks nothing
    slow = VFHPlanner(P)
    slow.step(bins, 0.0, 5.0, 0.5, 0.0, 0.1)
    assert slow._phi.tolist() == [0.0, 180.0]
