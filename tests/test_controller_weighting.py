"""Reweighting (paper section 2.2.2): negative information from footprints, positive from detections."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.typing import NDArray

from controller.weighting import (
    Footprint,
    detection_xy,
    observation_log_likelihood,
    own_footprint,
    seen_by_any,
    teammate_footprints,
)
from fleet import portable_math as pm
from fleet.grid import Grid, cast_rays, cast_rays_unchecked, cast_scan

CELL = 0.1


def teammate_footprint(
    grid: Grid, x_m: float, y_m: float, theta_rad: float, fov_rad: float, range_m: float, rays: int
) -> Footprint:
    """A teammate's footprint from its shared pose, ``rays`` rays cast on the map across its field of
    view one by one: the reference :func:`controller.weighting.teammate_footprints` is held to."""
    inc = float(fov_rad) / (rays - 1)
    rel = -0.5 * float(fov_rad) + inc * np.arange(rays)
    ranges = cast_rays_unchecked(grid, float(x_m), float(y_m), theta_rad + rel, float(range_m))
    return Footprint(
        x_m=float(x_m),
        y_m=float(y_m),
        theta_rad=float(theta_rad),
        half_fov_rad=0.5 * float(fov_rad),
        range_m=float(range_m),
        angle_min_rad=float(rel[0]),
        angle_increment_rad=inc,
        ranges_m=ranges,
    )


def seen_by(
    footprint: Footprint, x_m: NDArray[np.float64], y_m: NDArray[np.float64], margin_m: float = 0.05
) -> NDArray[np.bool_]:
    """True where a point lies inside the footprint (:func:`controller.weighting.seen_by_any` of one)."""
    return seen_by_any([footprint], x_m, y_m, margin_m)


def room(wall: bool) -> Grid:
    """A 12 m x 8 m room (0.1 m cells); optionally a wall 0.2 m thick across x in [4.0, 4.2), y in [2, 6)."""
    b = np.zeros((80, 120), dtype=bool)
    b[0, :] = b[-1, :] = True
    b[:, 0] = b[:, -1] = True
    if wall:
        b[20:60, 40:42] = True
    return Grid(b, CELL)


ROBOT = (2.0, 4.05, 0.0)  # facing +x, 2 m in front of where the wall may be
# particles straight ahead at 3.0 m and 5.0 m (beyond the wall's place), one 30 degrees left at 2 m,
# one behind the robot, one beyond the sensor's 8 m
PX = np.array([3.05, 7.05, 2.0 + 2.0 * math.cos(math.radians(30)), 1.0, 11.5])
PY = np.array([4.05, 4.05, 4.05 + 2.0 * math.sin(math.radians(30)), 4.05, 4.05])


def scan_footprint(grid: Grid, laser_fov_rad: float = math.pi, samples: int = 181):
    x, y, th = ROBOT
    ranges = cast_scan(grid, x, y, th, laser_fov_rad, samples, 8.0)
    return own_footprint(
        grid, x, y, th, -laser_fov_rad / 2, laser_fov_rad / (samples - 1), ranges, 8.0, math.pi, 8.0
    )


def test_own_footprint_in_the_open_zeroes_in_view_particles():
    seen = seen_by(scan_footprint(room(wall=False)), PX, PY)
    # ahead at 1 m and 5 m, and 30 degrees left: seen; behind the robot and beyond 8 m: not
    assert seen.tolist() == [True, True, True, False, False]


def test_own_footprint_behind_a_wall_keeps_particles():
    seen = seen_by(scan_footprint(room(wall=True)), PX, PY)
    # the wall face is at x = 4.0 (2.0 m ahead): the particle at 3.05 is before it, the one at 7.05
    # behind it; the one 30 degrees left at 2 m is at x = 3.73 in front of the wall's end: seen
    assert seen.tolist() == [True, False, True, False, False]


def test_teammate_footprint_by_ray_casting_the_map():
    for wall, expected in (
        (False, [True, True, True, False, False]),
        (True, [True, False, True, False, False]),
    ):
        grid = room(wall)
        fp = teammate_footprint(grid, ROBOT[0], ROBOT[1], ROBOT[2], math.pi, 8.0, 181)
        assert seen_by(fp, PX, PY).tolist() == expected
    # a teammate facing away sees none of them
    fp = teammate_footprint(room(False), ROBOT[0], ROBOT[1], math.pi, math.pi, 8.0, 181)
    assert seen_by(fp, PX, PY).tolist() == [False, False, False, True, False]


def test_narrow_laser_is_extended_by_map_rays():
    # the paper's B1 narrows the laser to 120 degrees; the fiducial finder still sees 180
    bearing = math.radians(80)
    px = np.array([ROBOT[0] + 2.0 * math.cos(bearing)])
    py = np.array([ROBOT[1] + 2.0 * math.sin(bearing)])
    fp = scan_footprint(room(False), laser_fov_rad=math.radians(120), samples=121)
    assert fp.angle_min_rad == pytest.approx(-math.pi / 2)  # fan extended to the full 180 degrees
    assert fp.ranges_m.size == 181
    assert seen_by(fp, px, py).tolist() == [True]
    # a wall between the robot and that particle, outside the laser's span: the map ray stops at it
    b = room(False).blocked.copy()
    b[48:50, 15:30] = True  # y in [4.8, 5.0), above the robot
    fp = scan_footprint(Grid(b, CELL), laser_fov_rad=math.radians(120), samples=121)
    assert seen_by(fp, px, py).tolist() == [False]


def test_scan_shorter_than_the_map_says_counts():
    # the laser sees what the map does not (another robot, the target): a short beam hides what is behind
    x, y, th = ROBOT
    ranges = np.full(181, 8.0)
    ranges[90] = 1.5  # straight ahead, something at 1.5 m
    fp = own_footprint(room(False), x, y, th, -math.pi / 2, math.pi / 180, ranges, 8.0, math.pi, 8.0)
    assert seen_by(fp, PX[:2], PY[:2]).tolist() == [True, False]


def test_seen_by_any_is_the_union():
    g = room(True)
    ahead = teammate_footprint(g, ROBOT[0], ROBOT[1], 0.0, math.pi, 8.0, 181)
    behind = teammate_footprint(g, 9.0, 4.05, math.pi, math.pi, 8.0, 181)  # beyond the wall, facing -x
    both = seen_by_any([ahead, behind], PX, PY)
    assert both.tolist() == [True, True, True, False, False]  # the second sees only the one behind the wall
    assert seen_by_any([], PX, PY).tolist() == [False] * 5


def test_detection_position_and_likelihood_by_hand():
    # robot at (1, 2) facing 90 degrees; target 2 m away at bearing -90 degrees (to its right): (3, 2)
    tx, ty = detection_xy(1.0, 2.0, math.pi / 2, 2.0, -math.pi / 2)
    assert (tx, ty) == pytest.approx((3.0, 2.0))
    particles = np.array([[3.0, 2.0, 0.0], [3.3, 2.0, 0.0], [3.0, 2.6, 0.5]])
    ll = observation_log_likelihood(particles, (3.0, 2.0), 0.3)
    assert ll == pytest.approx([0.0, -0.5, -2.0])  # -(d / 0.3)^2 / 2 with d = 0, 0.3, 0.6
    ll = observation_log_likelihood(particles, (3.0, 2.0), 0.3, target_heading_rad=0.0, heading_noise_rad=0.5)
    assert ll == pytest.approx([0.0, -0.5, -2.0 - 0.5])  # heading off by 0.5 rad = one sigma
    # headings wrap: 3.1 and -3.1 rad are 0.083 rad apart
    wrap = observation_log_likelihood(np.array([[0.0, 0.0, -3.1]]), (0.0, 0.0), 1.0, 3.1, 1.0)
    assert wrap[0] == pytest.approx(-0.5 * (2 * math.pi - 6.2) ** 2)


def test_batched_teammate_footprints_match_one_by_one():
    g = room(True)
    poses = [(2.0, 4.05, 0.0, math.pi, 8.0), (9.0, 4.05, math.pi, math.pi, 8.0), (6.0, 1.0, 1.5, 2.0, 3.0)]
    batch = teammate_footprints(g, poses, 181)
    for fp, (x, y, th, fov, r) in zip(batch, poses, strict=True):
        one = teammate_footprint(g, x, y, th, fov, r, 181)
        assert np.array_equal(fp.ranges_m, one.ranges_m)  # to the bit: the same rays, cast alike
        assert (fp.angle_min_rad, fp.angle_increment_rad, fp.range_m) == pytest.approx(
            (one.angle_min_rad, one.angle_increment_rad, one.range_m)
        )
    assert teammate_footprints(g, [], 181) == []


def shade_by_discs(
    x_m: NDArray[np.float64],
    y_m: NDArray[np.float64],
    angle_rad: NDArray[np.float64],
    ranges_m: NDArray[np.float64],
    discs_xy: NDArray[np.float64],
    radius_m: float,
) -> NDArray[np.float64]:
    """``ranges_m`` shortened where ray i (from ``(x_m[i], y_m[i])`` at ``angle_rad[i]``) meets a disc of
    ``radius_m`` around a row of ``discs_xy`` first. A disc holding a ray's origin (the caster's own
    body) does not shade that ray. The array form of what ``controller.weighting.teammate_fans`` does
    ray by ray (``_shaded_m``), for rays of any origin: the reference the compiled fans are held to."""
    out = np.asarray(ranges_m, dtype=np.float64).copy()
    d = np.asarray(discs_xy, dtype=np.float64).reshape(-1, 2)
    if d.shape[0] == 0 or out.size == 0:
        return out
    r2 = float(radius_m) * float(radius_m)
    wx = d[None, :, 0] - np.asarray(x_m, dtype=np.float64)[:, None]  # (rays, discs)
    wy = d[None, :, 1] - np.asarray(y_m, dtype=np.float64)[:, None]
    sin_a, cos_a = pm.sincos_array(angle_rad)
    c = cos_a[:, None]
    s = sin_a[:, None]
    along = wx * c + wy * s
    across2 = wx * wx + wy * wy - along * along
    own = wx * wx + wy * wy <= r2
    meets = (~own) & (along > 0.0) & (across2 < r2)
    entry = np.where(meets, along - np.sqrt(np.maximum(r2 - across2, 0.0)), np.inf)
    return np.minimum(out, np.maximum(entry.min(axis=1), 0.0))


def test_shaded_teammate_footprints_equal_cast_then_shade_to_the_bit():
    """The compiled fans (cast, clip, shade in one loop) against the array functions one after another."""
    g = room(True)
    rng = np.random.default_rng(7)
    for _ in range(50):
        m = int(rng.integers(1, 5))
        poses = [
            (
                float(rng.uniform(0.3, 11.7)),
                float(rng.uniform(0.3, 7.7)),
                float(rng.uniform(-4, 4)),
                float(rng.choice([math.pi, 2.0, 2 * math.pi])),
                float(rng.choice([8.0, 3.0, 0.5])),
            )
            for _ in range(m)
        ]
        bodies = np.array([(x, y) for x, y, *_ in poses] + [(6.0, 4.0)])
        got = teammate_footprints(g, poses, 61, bodies, 0.25)
        for fp, (x, y, th, fov, r) in zip(got, poses, strict=True):
            rel = -0.5 * fov + (fov / 60) * np.arange(61)
            cast = np.minimum(cast_rays(g, x, y, th + rel, max(p[4] for p in poses)), r)
            want = shade_by_discs(np.full(61, x), np.full(61, y), th + rel, cast, bodies, 0.25)
            assert np.array_equal(fp.ranges_m, want)


def test_a_body_shades_a_teammate_footprint():
    g = room(False)
    poses = [(2.0, 4.05, 0.0, math.pi, 8.0)]
    bare = teammate_footprints(g, poses, 181)[0]
    # a robot 2 m ahead and the caster's own body (holding the origin: ignored)
    shaded = teammate_footprints(g, poses, 181, np.array([[4.0, 4.05], [2.0, 4.05]]), 0.3)[0]
    mid = 90  # the beam straight ahead
    assert shaded.ranges_m[mid] == pytest.approx(1.7)
    assert bare.ranges_m[mid] > 1.7
    assert np.array_equal(shaded.ranges_m[:60], bare.ranges_m[:60])  # far from the body: unchanged
    behind = np.array([4.6]), np.array([4.05])
    assert seen_by_any([bare], *behind)[0] and not seen_by_any([shaded], *behind)[0]
    # by hand: a ray along +x from the origin meets a disc of 1 at (3, 0) at 2; one along +y misses
    out = shade_by_discs(
        np.zeros(2),
        np.zeros(2),
        np.array([0.0, math.pi / 2]),
        np.array([8.0, 8.0]),
        np.array([[3.0, 0.0]]),
        1.0,
    )
    assert out == pytest.approx([2.0, 8.0])
