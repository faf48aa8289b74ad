"""The brain as the node calls it: one Brain.step per tick.

See ``docs/architecture.md``, "The searcher's brain".
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from controller.brain import Brain, Detection, Observation, SensorGeometry, StepResult, Teammate
from controller.params import BrainParams
from fleet.grid import Grid, cast_scan

CELL = 0.15


def room_grid(pillar: bool = False) -> Grid:
    """A 6 m x 4.5 m room; optionally a pillar that hides a corner from the middle."""
    b = np.zeros((30, 40), dtype=bool)
    b[0, :] = b[-1, :] = True
    b[:, 0] = b[:, -1] = True
    if pillar:
        b[18:28, 30:32] = True  # a wall piece in the upper right, hiding the corner behind it
    return Grid(b, CELL)


def observe(grid: Grid, tick: int, x: float, y: float, th: float, *, dets=()) -> Observation:
    ranges = cast_scan(grid, x, y, th, math.pi, 181, 8.0)
    return Observation(
        tick=tick, dt_s=0.1, x_m=x, y_m=y, theta_rad=th, scan_ranges_m=ranges, detections=tuple(dets)
    )


def sensors(fov: float = math.pi) -> SensorGeometry:
    """A 181-beam laser over the front half-plane, 8 m; a target sensor of ``fov``, 8 m."""
    return SensorGeometry(
        scan_angle_min_rad=-math.pi / 2,
        scan_angle_increment_rad=math.pi / 180,
        scan_range_max_m=8.0,
        fiducial_fov_rad=fov,
        fiducial_range_m=8.0,
    )


def make(grid: Grid, seed: int = 0, *, fov: float = math.pi, **kw) -> Brain:
    params = BrainParams(**{"particles": 1000, "force_subset": 100, **kw})
    return Brain(grid, ~grid.blocked, params, sensors(fov), np.random.default_rng(seed))


def test_step_returns_the_api():
    g = room_grid()
    brain = make(g)
    res = brain.step(observe(g, 0, 1.0, 2.2, 0.0), [])
    assert isinstance(res, StepResult)
    assert res.cloud_xy.shape == (1000, 2) and res.cloud_xy.dtype == np.float32
    assert 0.0 <= res.linear_mps <= 0.2 and abs(res.angular_radps) <= math.radians(40) + 1e-12
    m = res.metrics
    assert 0 < m.live_particles < 1000  # the robot saw part of the room
    assert m.ess == pytest.approx(m.live_particles)  # 0/1 weights: ESS = survivors
    assert 0 < m.entropy_nats <= math.log(1000) + 1e-9
    assert 0 < m.seen_fraction < 1
    assert res.share.x_m == 1.0 and res.share.target_xy is None and res.share.particles_xy is None
    # every particle the robot could see is gone, and all stay in free space
    assert np.all(g.is_free_xy(res.cloud_xy[:, 0].astype(float), res.cloud_xy[:, 1].astype(float)))


def test_open_room_is_cleared_and_respawned_where_unseen():
    g = room_grid(pillar=True)
    brain = make(g, fov=2 * math.pi)
    # a 360 degree target sensor in the middle of the room sees all of it but the corner behind the pillar
    res = brain.step(observe(g, 0, 3.0, 1.5, 0.0), [])
    assert res.metrics.live_particles > 0  # the hidden corner still holds some
    res = brain.step(observe(g, 1, 3.0, 1.5, 0.0), [])
    cleared = [brain.step(observe(g, 2 + k, 3.0, 1.5, 0.0), []) for k in range(300)]
    events = [r for r in cleared if "map_cleared" in r.events]
    # the hidden corner (x > 4.8, y > 2.7) is where the particles hide; they are not cleared there
    xy = cleared[-1].cloud_xy
    assert np.mean((xy[:, 0] > 4.5) & (xy[:, 1] > 2.5)) > 0.95
    assert not events  # the corner was never seen, so the map was never cleared
    # with nothing hidden the whole cloud goes at once: map cleared, respawned
    g2 = room_grid(pillar=False)
    brain2 = make(g2, fov=2 * math.pi)
    r0 = brain2.step(observe(g2, 0, 3.0, 2.2, 0.0), [])
    assert r0.metrics.live_particles == 0 and "map_cleared" in r0.events
    assert r0.cloud_xy.shape == (1000, 2)


def test_detection_events_and_positive_information():
    g = room_grid()
    brain = make(g, obs_noise_m=0.2)
    det = Detection(target_id=1, range_m=2.0, bearing_rad=0.0, heading_rad=0.0)  # target at (3.0, 2.2)
    r1 = brain.step(observe(g, 0, 1.0, 2.2, 0.0, dets=[det]), [])
    assert r1.events == ("target_seen",)
    xy = r1.cloud_xy.astype(float)
    d = np.hypot(xy[:, 0] - 3.0, xy[:, 1] - 2.2)
    assert np.median(d) < 0.3  # the cloud collapsed onto the detection (factored sampling or reseed)
    assert r1.share.target_xy == pytest.approx((3.0, 2.2))
    r2 = brain.step(observe(g, 1, 1.0, 2.2, 0.0, dets=[det]), [])
    assert r2.events == ()
    # the target vanished in plain view of an open room (this scan has no body in it): the cloud,
    # all of it on the target, is seen empty, so the filter concludes it is nowhere it could be
    r3 = brain.step(observe(g, 2, 1.0, 2.2, 0.0), [])
    assert r3.events == ("target_lost", "map_cleared")
    # fiducials other than the target are ignored when an id is configured
    other = make(g, target_fiducial_id=7)
    assert other.step(observe(g, 0, 1.0, 2.2, 0.0, dets=[det]), []).events == ()


def test_teammates_observation_and_footprint():
    g = room_grid()
    brain = make(g)
    mate = Teammate(
        robot_id="r2",
        x_m=5.0,
        y_m=2.2,
        theta_rad=math.pi,
        fov_rad=math.pi,
        range_m=8.0,
        priority=1.0,
        target_xy=(4.0, 1.0),
        particles_xy=None,
    )
    res = brain.step(observe(g, 0, 1.0, 2.2, math.pi), [mate])  # own robot faces the wall: sees little
    xy = res.cloud_xy.astype(float)
    assert np.median(np.hypot(xy[:, 0] - 4.0, xy[:, 1] - 1.0)) < 0.5  # the shared observation counts
    assert res.events == ()  # the event is about this robot's own sensor
    # in comm mode "none" the teammate does not exist
    alone = make(g, comm_mode="none")
    res = alone.step(observe(g, 0, 1.0, 2.2, math.pi), [mate])
    assert np.median(np.hypot(res.cloud_xy[:, 0] - 4.0, res.cloud_xy[:, 1] - 1.0)) > 0.5
    # a teammate's footprint clears what it sees: facing -x from x = 5 m, the room's middle, all but the
    # shadow this robot's body casts (at x = 0.5 m, on the teammate's line of sight)
    mate2 = Teammate("r2", 5.0, 2.2, math.pi, math.pi, 8.0, 1.0, None, None)
    res = make(g).step(observe(g, 0, 0.5, 2.2, math.pi), [mate2])
    xy = res.cloud_xy.astype(float)
    shadow = (xy[:, 0] < 0.9) & (np.abs(xy[:, 1] - 2.2) < 0.5)
    assert np.mean((xy[:, 0] < 4.9) & ~shadow) < 0.01


def test_share_carries_what_the_mode_needs():
    g = room_grid()
    det = Detection(1, 2.0, 0.0, 0.0)
    for mode in ("none", "pose", "particles"):
        res = make(g, comm_mode=mode).step(observe(g, 0, 1.0, 2.2, 0.0, dets=[det]), [])
        assert (res.share.target_xy is not None) == (mode != "none")
        if mode == "particles":
            assert res.share.particles_xy is not None
            assert res.share.particles_xy.shape == (100, 2) and res.share.particles_xy.dtype == np.float32
        else:
            assert res.share.particles_xy is None


def test_shared_particles_enter_the_cloud():
    g = room_grid()
    brain = make(g, comm_mode="particles", particles=400)
    pts = np.tile([[5.5, 3.8]], (100, 1))  # a corner this robot cannot see from where it is
    pts = np.vstack([pts, [[50.0, 50.0]]])  # one outside the map: dropped
    mate = Teammate("r2", 5.6, 0.4, math.pi / 2, math.pi, 0.5, 1.0, None, pts)  # short sensor: sees nothing
    res = brain.step(observe(g, 0, 0.5, 0.5, math.pi), [mate])
    near = np.hypot(res.cloud_xy[:, 0] - 5.5, res.cloud_xy[:, 1] - 3.8) < 0.3
    # 100 of 400 replaced by the corner points, then moved a few cm by the motion model
    assert near.sum() >= 100


def test_same_seed_same_result():
    g = room_grid(pillar=True)

    def run(seed: int) -> list[StepResult]:
        brain = make(g, seed=seed)
        return [brain.step(observe(g, k, 1.0 + 0.02 * k, 2.2, 0.0), []) for k in range(20)]

    a, b = run(3), run(3)
    for ra, rb in zip(a, b, strict=True):
        assert np.array_equal(ra.cloud_xy, rb.cloud_xy)
        assert (ra.linear_mps, ra.angular_radps, ra.metrics) == (rb.linear_mps, rb.angular_radps, rb.metrics)
    c = run(4)
    assert not np.array_equal(a[-1].cloud_xy, c[-1].cloud_xy)


def cloud_at(brain: Brain, x: float, y: float, spread_m: float = 0.2) -> None:
    """Put the whole cloud in a blob around (x, y)."""
    rng = np.random.default_rng(9)
    n = brain.particles.shape[0]
    brain.particles = np.stack(
        [x + rng.uniform(-spread_m, spread_m, n), y + rng.uniform(-spread_m, spread_m, n), np.zeros(n)],
        axis=1,
    )


@pytest.mark.parametrize(("cloud_x", "sign"), [(5.0, 1.0), (0.6, -1.0)])
def test_the_force_points_at_the_cloud_and_the_robot_turns_to_it(cloud_x, sign):
    # robot in the middle facing +y: a cloud to its right (+x) or left (-x), out of its field of view
    g = room_grid()
    brain = make(g)
    cloud_at(brain, cloud_x, 1.0)
    res = brain.step(observe(g, 0, 2.8, 2.2, math.pi / 2), [])
    m = res.metrics
    assert m.live_particles == 1000  # nothing was seen: all of it pulls
    assert sign * m.force_x > 0 and abs(m.force_y) < abs(m.force_x)  # towards the cloud, mostly sideways
    assert -sign * res.angular_radps > 0  # turning right (clockwise) towards +x, left towards -x


def test_pose_in_a_blocked_cell_does_not_break_the_step():
    g = room_grid()
    brain = make(g)
    cloud_at(brain, 5.0, 3.5)  # the opposite corner of the room
    res = brain.step(observe(g, 0, 0.05, 0.05, 0.5), [])  # inside the outer wall (odometry error)
    assert np.isfinite(res.linear_mps) and np.isfinite(res.angular_radps)
    # snapped to the nearest free cell, the robot is still pulled towards the cloud, up and right
    assert res.metrics.force_x > 0 and res.metrics.force_y > 0


def test_params_validation():
    with pytest.raises(ValueError, match="comm_mode"):
        BrainParams(comm_mode="radio")
    with pytest.raises(ValueError, match="particles"):
        BrainParams(particles=0)
    with pytest.raises(ValueError, match="sigma_m"):
        BrainParams(sigma_m=-1.0)
    with pytest.raises(ValueError, match="free"):
        Brain(room_grid(), np.zeros((30, 40), dtype=bool), BrainParams(), sensors(), np.random.default_rng(0))
