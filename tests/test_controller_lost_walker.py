"""A target seen walking away, then lost, keeps particles beside it (issue 14, item 2: what makes robots
lose the target; the false "map cleared" of the real-maps issue).

The situation, from a B2 tracking trial (``experiments/tracking_b2.yaml``, seed 5, shared poses): a
searcher at (15.7, 5.4) sees the target 8 m east for a second as it turns north up a corridor at
0.3 m/s; then the target is out of sight, and it walks 6 m straight on. Section 2.2.1's model expects
"the current motion of the target [to be] the same as its previously observed motion": each particle
moves along its own heading, with Gaussian noise on it. With 17 degrees of noise per 0.1 s tick the
headings forget their direction within about two seconds (the correlation after k ticks is
exp(-k sigma^2 / 2)), the cloud only diffuses, and 20 s later the walker is metres ahead of all of it:
the teammates' footprints then sweep the cloud away and every robot reports a false "map cleared".
With 8 degrees the headings hold for about ten seconds, and part of the cloud walks on with the target.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from shipped_maps import config_maps

from controller.brain import Brain, Detection, Observation, SensorGeometry
from controller.params import BrainParams
from fleet.grid import Grid, cast_scan, wrap_angle_rad

B2 = Path(__file__).resolve().parents[1] / "configs" / "b2_tasc.yaml"
FOV_RAD = math.radians(120.0)
RANGE_M = 8.0
BEAMS = 180
DT_S = 0.1
SEARCHER = (15.74, 5.38, 0.33)  # where the searcher stood, looking east along the room
START = (23.50, 6.20)  # the target, turning north into the corridor
SPEED_MPS = 0.3
SEEN_TICKS = 10  # one second of sightings
LOST_TICKS = 200  # then 20 s out of sight


def b2_maps() -> tuple[Grid, Grid, np.ndarray]:
    return config_maps(B2)


def sensors() -> SensorGeometry:
    return SensorGeometry(-0.5 * FOV_RAD, FOV_RAD / (BEAMS - 1), RANGE_M, FOV_RAD, RANGE_M)


def walker_at(tick: int) -> tuple[float, float]:
    return START[0], START[1] + SPEED_MPS * DT_S * tick


def share_near_the_walker(heading_noise_deg: float | None, seed: int) -> float:
    """The share of the cloud within 1.5 m of the walker after its 20 s out of sight."""
    fine, plan, free = b2_maps()
    params = BrainParams(comm_mode="none")
    if heading_noise_deg is not None:
        params = dataclasses.replace(params, heading_noise_deg=heading_noise_deg)
    brain = Brain(plan, free, params, sensors(), np.random.default_rng(seed), sight_grid=fine)
    x, y, th = SEARCHER
    for tick in range(SEEN_TICKS + LOST_TICKS):
        if tick == SEEN_TICKS:
            th = wrap_angle_rad(th + math.pi)  # the searcher turns away: the walker is out of sight
        dets: tuple[Detection, ...] = ()
        if tick < SEEN_TICKS:
            tx, ty = walker_at(tick)
            bearing = wrap_angle_rad(math.atan2(ty - y, tx - x) - th)
            heading = wrap_angle_rad(math.pi / 2 - th)
            dets = (Detection(1, math.hypot(tx - x, ty - y) - 0.01, bearing, heading),)
        ranges = cast_scan(fine, x, y, th, FOV_RAD, BEAMS, RANGE_M)
        brain.step(Observation(tick, DT_S, x, y, th, ranges, dets), [])
    wx, wy = walker_at(SEEN_TICKS + LOST_TICKS)
    p = brain.particles
    return float(np.mean(np.hypot(p[:, 0] - wx, p[:, 1] - wy) < 1.5))


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_the_default_motion_model_keeps_part_of_the_cloud_with_a_lost_walker(seed):
    assert share_near_the_walker(None, seed) > 0.05


def test_with_17_degrees_a_tick_the_cloud_falls_behind_the_walker():
    assert max(share_near_the_walker(17.0, seed) for seed in (1, 2, 3)) < 0.03
