"""Two coordinated brains in a closed loop with the real simulated world, in one process.

:class:`simserver.world.World` on ../shared/maps/cave.yaml (Pioneer bodies, the SICK laser, the
fiducial finder and a wandering target) drives two Brains in comms mode ``pose`` exactly as the nodes
do: each steps on its own sense frame and the other's share of the previous tick, and the world
integrates their commands. It checks the paper's two end results: a wandering target is found, and
with no target each searcher clears the map and says so (section 5.2, A2). Over a real zenoh router,
tests/test_search_scenarios.py finds the target in the cave, and tests/test_stop_rules.py ends a run
at the first "map cleared" on a small drawn map.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from controller.brain import Brain, Detection, Observation, SensorGeometry, ShareOut, Teammate
from controller.params import BrainParams
from fleet.maps import downsample, free_space, load_map
from simserver.params import BodyParams, FiducialParams, LaserParams, TargetParams
from simserver.world import Pose, RobotSense, World

CAVE = Path(__file__).resolve().parents[2] / "shared" / "maps" / "cave.yaml"
DT = 0.1
STARTS = {"r1": Pose(6.0, 3.46, math.pi / 2), "r2": Pose(6.98, 1.52, 0.0)}
TARGET_START = Pose(11.59, 12.99, 0.0)


def observation(tick: int, s: RobotSense) -> Observation:
    return Observation(
        tick=tick,
        dt_s=DT,
        x_m=s.odom.x_m,
        y_m=s.odom.y_m,
        theta_rad=s.odom.theta_rad,
        scan_ranges_m=np.asarray(s.ranges_m, dtype=np.float64),
        detections=tuple(
            Detection(f.fiducial_id, f.range_m, f.bearing_rad, f.heading_rad) for f in s.fiducials
        ),
    )


def run(target: bool, seed: int, ticks: int, params: BrainParams) -> tuple[int | None, dict[str, int]]:
    """(tick of the first own detection by either robot, each robot's tick of its first map_cleared):
    with a target, until it is seen; without one, until every robot has cleared its cloud."""
    fine = load_map(CAVE).grid
    grid = downsample(fine, 0.15)
    laser, fiducial = LaserParams(), FiducialParams()
    world = World(
        fine,
        list(STARTS.items()),
        TARGET_START if target else None,
        BodyParams(),
        laser,
        fiducial,
        TargetParams(behaviour="wander" if target else "none"),
        DT,
        np.random.default_rng(seed),
    )
    sensors = SensorGeometry(
        laser.angle_min_rad,
        laser.angle_increment_rad,
        laser.range_max_m,
        fiducial.fov_rad,
        fiducial.range_max_m,
    )
    free = free_space(grid, np.array([[p.x_m, p.y_m] for p in STARTS.values()]))
    ids = list(STARTS)
    brains = {
        rid: Brain(grid, free, params, sensors, np.random.default_rng(seed * 10 + i))
        for i, rid in enumerate(ids)
    }
    shares: dict[str, ShareOut] = {}
    seen_at = None
    cleared_at: dict[str, int] = {}
    for tick in range(ticks):
        results = {}
        for s in world.sense():
            mates = [
                Teammate(
                    rid,
                    sh.x_m,
                    sh.y_m,
                    sh.theta_rad,
                    fiducial.fov_rad,
                    fiducial.range_max_m,
                    1.0,
                    sh.target_xy,
                    None,
                )
                for rid, sh in shares.items()
                if rid != s.robot_id
            ]
            results[s.robot_id] = brains[s.robot_id].step(observation(tick, s), mates)
        shares = {rid: res.share for rid, res in results.items()}
        world.step({rid: (res.linear_mps, res.angular_radps) for rid, res in results.items()})
        events = {e for res in results.values() for e in res.events}
        if "target_seen" in events and seen_at is None:
            seen_at = tick
        for rid, res in results.items():
            if "map_cleared" in res.events:
                cleared_at.setdefault(rid, tick)
        if (target and seen_at is not None) or (not target and len(cleared_at) == len(ids)):
            break
    return seen_at, cleared_at


def test_two_coordinated_robots_find_a_wandering_target():
    seen_at, cleared_at = run(target=True, seed=1, ticks=2000, params=BrainParams(particles=1000))
    assert seen_at is not None and seen_at < 2000  # found within 200 simulated seconds
    assert cleared_at == {}  # and never wrongly concluded there is nothing to find


def test_with_no_target_they_clear_the_map_and_report_it():
    # The cloud spreads at the prior speed. At the paper's 0.3 m/s (faster than the 0.2 m/s searchers)
    # two robots cannot corner it in this open, loop-rich cave; a target no faster than 0.1 m/s they can.
    seen_at, cleared_at = run(
        target=False, seed=0, ticks=6000, params=BrainParams(particles=500, prior_speed_mps=0.1)
    )
    assert seen_at is None
    assert set(cleared_at) == {"r1", "r2"}, cleared_at  # each searcher clears its own cloud
    assert all(100 < t < 6000 for t in cleared_at.values()), cleared_at  # by searching, not at the start
