"""No false "map cleared": situations from real runs where every particle was eliminated while the target
was a metre or so from a robot (issue 11, item 2).

In each, nobody detects the target and the cloud sits where it truly is; a correct filter keeps it.
"""

from __future__ import annotations

import math

import numpy as np
from test_controller_brain import cloud_at, make, observe, room_grid

from controller.brain import Teammate

TARGET = (4.0, 3.0)  # hidden; the cloud is a blob around it


def mate(robot_id: str, x: float, y: float, theta: float) -> Teammate:
    return Teammate(robot_id, x, y, theta, math.pi, 8.0, 1.0, None, None)


def test_a_teammate_body_hides_the_target_from_another_teammate():
    # autolab, tick 834: r1 looks down a corridor at r2's back; the target is just beyond r2, behind it.
    # r1's real fiducial finder meets r2's body and sees nothing, but r1's footprint, ray cast on the map
    # alone, runs through r2 and "sees" the target's spot empty.
    g = room_grid()
    brain = make(g)
    cloud_at(brain, *TARGET, spread_m=0.1)
    viewer = mate("r1", 1.0, 3.0, 0.0)  # facing +x, along y = 3
    blocker = mate("r2", 3.3, 3.0, math.pi)  # on r1's line of sight, facing back towards r1: target behind
    res = brain.step(observe(g, 0, 1.0, 0.6, -math.pi / 2), [viewer, blocker])  # self faces the wall
    assert "map_cleared" not in res.events
    assert res.metrics.live_particles > 0.3 * 1000
    near = np.hypot(res.cloud_xy[:, 0] - TARGET[0], res.cloud_xy[:, 1] - TARGET[1]) < 0.5
    assert near.mean() > 0.9


def test_this_robots_own_body_hides_the_target_from_a_teammate():
    # autolab, tick 2374: the target is 0.4 m behind r1; r2 looks at r1's front and cannot see past it.
    # r1 itself sees nothing (the target is behind it); r2's map-cast footprint ran through r1's body.
    g = room_grid()
    brain = make(g)
    cloud_at(brain, *TARGET, spread_m=0.1)
    viewer = mate("r2", 1.0, 3.0, 0.0)
    res = brain.step(observe(g, 0, 3.3, 3.0, math.pi), [viewer])  # self between them, facing r2
    assert "map_cleared" not in res.events
    assert res.metrics.live_particles > 0.3 * 1000


def test_a_teammate_still_clears_what_it_can_see_past_a_body():
    # the occlusion is a robot-sized shadow, not a wall: beside the blocker the footprint still clears
    g = room_grid()
    brain = make(g)
    cloud_at(brain, 4.0, 1.5, spread_m=0.1)  # off r2's shadow, in plain view of r1
    viewer = mate("r1", 1.0, 3.0, 0.0)
    blocker = mate("r2", 3.3, 3.0, math.pi)
    res = brain.step(observe(g, 0, 1.0, 0.6, -math.pi / 2), [viewer, blocker])
    assert "map_cleared" in res.events


def test_a_tight_cloud_off_a_teammates_sighting_is_redrawn_at_the_sighting():
    # A1, seed 4, pose, tick 882: r1's first sighting put r2's cloud in a tight clump 0.9 m short of
    # the target (the nearest of the old cloud's particles); every particle then lay about as far from
    # each new sighting, the weights were even (ESS 1800 of 2000), and the clump stayed put until the
    # target turned a corner and r1's next footprint covered all of it: "map cleared" with the target
    # 1 m away. Mean position likelihood here: exp(-0.5 * (0.9 / 0.3)^2) = exp(-4.5) = 0.011, under
    # exp(-2) = 0.135 (reseed_support_sigmas 2): the cloud is redrawn around the sighting.
    g = room_grid()
    brain = make(g)
    cloud_at(brain, 4.0, 3.0, spread_m=0.05)
    seen = Teammate("r1", 1.0, 3.0, 0.0, math.pi, 8.0, 1.0, (3.1, 3.0), None)
    res = brain.step(observe(g, 0, 1.0, 0.6, -math.pi / 2), [seen])  # self faces the wall
    mean = res.cloud_xy.mean(axis=0)
    assert math.hypot(mean[0] - 3.1, mean[1] - 3.0) < 0.1
    # a cloud already about the sighting (0.3 m off: exp(-0.5) = 0.61) is reweighted, not redrawn
    cloud_at(brain, 3.4, 3.0, spread_m=0.05)
    res = brain.step(observe(g, 1, 1.0, 0.6, -math.pi / 2), [seen])
    assert res.cloud_xy[:, 0].min() > 3.3 - 0.1
