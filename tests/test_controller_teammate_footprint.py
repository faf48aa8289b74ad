"""A teammate's footprint, modelled from its shared pose, clears what that teammate's sensor saw (issue 14,
item 2: "are the teammates' footprints right, and the same on every robot?").

The situation, from the B1 office (``configs/b1_office.yaml``, a metre from the searchers' starts): a
searcher stands beside the end of a wall and looks past it. Its laser, on the simulator's 5 cm map,
sees 8 m down the room beyond; the same rays cast on the 15 cm planning grid, whose downsampling
grows the wall by up to a cell to keep it closed, stop 0.2-0.3 m away at the grown end. A teammate
that models the footprint on the planning grid keeps the particles the searcher has just cleared.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from shipped_maps import config_maps

from controller.brain import Brain, Observation, SensorGeometry, Teammate
from controller.params import BrainParams
from controller.weighting import own_footprint, seen_by_any
from fleet.grid import Grid, cast_rays, cast_scan

B1 = Path(__file__).resolve().parents[1] / "configs" / "b1_office.yaml"
FOV_RAD = math.radians(120.0)  # B1's laser and fiducial finder
RANGE_M = 8.0
BEAMS = 180
LOOKER = (12.225, 6.675, math.radians(160.2))  # beside a wall's end, looking past it
SELF = (5.025, 12.825, math.radians(-108.3))  # this robot: another room, facing away


def b1_maps() -> tuple[Grid, Grid, np.ndarray]:
    return config_maps(B1)


def sensors() -> SensorGeometry:
    return SensorGeometry(-0.5 * FOV_RAD, FOV_RAD / (BEAMS - 1), RANGE_M, FOV_RAD, RANGE_M)


def scan_footprint(fine: Grid, plan: Grid, pose: tuple[float, float, float]):
    """What a robot's own laser (on the simulator's map) clears from ``pose``."""
    x, y, th = pose
    ranges = cast_scan(fine, x, y, th, FOV_RAD, BEAMS, RANGE_M)
    g = sensors()
    return ranges, own_footprint(
        plan,
        x,
        y,
        th,
        angle_min_rad=g.scan_angle_min_rad,
        angle_increment_rad=g.scan_angle_increment_rad,
        ranges_m=ranges,
        range_max_m=RANGE_M,
        fov_rad=FOV_RAD,
        sensor_range_m=RANGE_M,
    )


def cloud_in_the_lookers_view(fine: Grid, plan: Grid, free: np.ndarray, n: int, seed: int) -> np.ndarray:
    """n particles (x, y, theta) spread over what the looker's laser sees, 0.15 m or more inside its beams
    (a motion step of a few centimetres keeps them in), none in this robot's own view."""
    rows, cols = np.nonzero(free)
    rng = np.random.default_rng(seed)
    x = plan.origin_x_m + (cols + rng.uniform(0, 1, cols.size)) * plan.cell_m
    y = plan.origin_y_m + (rows + rng.uniform(0, 1, rows.size)) * plan.cell_m
    _, looker = scan_footprint(fine, plan, LOOKER)
    _, mine = scan_footprint(fine, plan, SELF)
    inside = seen_by_any([looker], x, y, -0.15) & ~seen_by_any([mine], x, y, 0.3)
    lx, ly = LOOKER[0], LOOKER[1]
    inside &= np.hypot(x - lx, y - ly) < RANGE_M - 0.3
    pick = rng.choice(np.flatnonzero(inside), size=n, replace=True)
    return np.column_stack([x[pick], y[pick], rng.uniform(-math.pi, math.pi, n)])


def step_with_the_looker_as_teammate(sight_grid: Grid | None) -> int:
    """This robot's live particles after one step whose whole cloud lay in the looker's view."""
    fine, plan, free = b1_maps()
    params = BrainParams(particles=1000, force_subset=100, comm_mode="pose")
    brain = Brain(plan, free, params, sensors(), np.random.default_rng(3), sight_grid=sight_grid)
    brain.particles = cloud_in_the_lookers_view(fine, plan, free, 1000, seed=4)
    ranges, _ = scan_footprint(fine, plan, SELF)
    obs = Observation(0, 0.1, SELF[0], SELF[1], SELF[2], ranges, ())
    looker = Teammate("r2", LOOKER[0], LOOKER[1], LOOKER[2], FOV_RAD, RANGE_M, 1.0, None, None)
    return brain.step(obs, [looker]).metrics.live_particles


def test_the_looker_sees_far_past_the_wall_end_on_the_map_but_not_on_the_planning_grid():
    fine, plan, _ = b1_maps()
    x, y, th = LOOKER
    past_the_end = th + np.radians([26.0, 30.0, 34.0])  # left of the heading: the wall ends 0.33 m away
    assert cast_rays(fine, x, y, past_the_end, RANGE_M).min() > 7.0
    assert cast_rays(plan, x, y, past_the_end, RANGE_M).max() < 0.3


def test_a_teammates_footprint_cast_on_the_map_clears_what_its_laser_saw():
    fine, _, _ = b1_maps()
    # of 1000: the few left are those the motion step carried out of the view, or past a beam's end by
    # less than the two fans' spacing differs (5 seeds: 11 to 25)
    assert step_with_the_looker_as_teammate(sight_grid=fine) <= 40


def test_on_the_planning_grid_the_model_kept_most_of_them():
    # the fault the map fixes: a footprint modelled on the planning grid stops at the grown wall end
    # (5 seeds: 490 to 518 of 1000 kept)
    assert step_with_the_looker_as_teammate(sight_grid=None) > 300
