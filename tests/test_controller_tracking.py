"""Tracking a target in view (controller.brain, BrainParams.standoff_m): the target is no obstacle to
steer round, and the robot keeps its distance from it."""

from __future__ import annotations

import numpy as np
import pytest
from test_controller_brain import make, observe, room_grid

from controller.brain import Detection, Observation


def test_the_beams_on_the_seen_target_are_no_obstacle():
    g = room_grid()
    brain = make(g)
    obs = observe(g, 0, 1.0, 2.2, 0.0)
    ranges = obs.scan_ranges_m.copy()
    ranges[70:111] = 2.0  # the target's body, 2 m ahead, and beyond it (bearings -20..20 degrees)
    det = Detection(target_id=1, range_m=2.0, bearing_rad=0.0, heading_rad=0.0)
    seen = Observation(0, 0.1, 1.0, 2.2, 0.0, ranges, (det,))
    out, near_m = brain._without_target(seen)
    # asin((0.2 + 0.15) / 2.0) = 10.08 degrees either side: beams 80..100 (1 degree apart, 90 ahead)
    assert near_m == 2.0
    assert np.isinf(out[80:101]).all()
    assert (out[70:80] == 2.0).all() and (out[101:111] == 2.0).all()
    assert (out[:70] == obs.scan_ranges_m[:70]).all()
    # a wall well beyond the target on those bearings stays a wall
    ranges[85] = 4.0
    out, _ = brain._without_target(Observation(0, 0.1, 1.0, 2.2, 0.0, ranges, (det,)))
    assert out[85] == 4.0


@pytest.mark.parametrize(("range_m", "cap_mps"), [(1.2, 0.0), (1.7, 0.1), (3.0, 0.2)])
def test_the_robot_slows_to_a_standoff_from_the_target_it_sees(range_m, cap_mps):
    # cap = 0.2 m/s * clip((range - 1.2 m) / 1.0 m, 0, 1): 0 at 1.2 m, 0.1 at 1.7 m, full speed at 2.2 m
    g = room_grid()
    brain = make(g)
    det = Detection(target_id=1, range_m=range_m, bearing_rad=0.0, heading_rad=0.0)
    speeds = [brain.step(observe(g, k, 1.0, 2.2, 0.0, dets=[det]), []).linear_mps for k in range(40)]
    assert max(speeds) == pytest.approx(cap_mps, abs=1e-9)
