"""Why sharing particles (section 4, ``comms.mode: particles``) gains nothing over sharing poses here.

In mode ``pose`` a robot already takes its teammate's negative information: it ray casts the
teammate's footprint from the shared pose on the simulator's map and eliminates the particles in it
(section 2.2.2, step 2 of the brain). So the teammate's force subset, a sample of a posterior that had
the same footprints applied, lies where this robot's own cloud already is: merging it adds no
hypothesis this robot had ruled out and rules out none it holds. Measured in B1 before the first
sighting (``scripts/particle_sharing.py``, 1,596 merges of ~196 points): 1.8 % of the merged points
fell in a 1 m cell the receiver's cloud held none in, 0.04 % in the receiver's own view of the tick
before, 0.9 % were exact copies of its own particles, and the clouds kept 99.8 % distinct positions.
The paper's mode 3 gains over its mode 2 only if its mode 2 did not turn teammates' poses into
negative information; here it does, and the particles are redundant.

The test: two robots in a room with a pillar, each seeing its own half. With poses shared, the
receiver's cloud is empty where the teammate looks; the teammate's shared subset holds no point
there, and all but a few of its points fall where the receiver's cloud already is.
"""

from __future__ import annotations

import math

import numpy as np

from controller.brain import Brain, Observation, SensorGeometry, ShareOut, Teammate
from controller.params import BrainParams
from controller.weighting import seen_by_any, teammate_footprints
from fleet.grid import Grid, cast_scan
from fleet.maps import free_space

FOV = math.radians(120.0)
BEAMS = 120
RANGE_M = 8.0


def room() -> Grid:
    blocked = np.zeros((40, 120), dtype=bool)  # 12 m x 4 m at 10 cm
    blocked[[0, -1], :] = True
    blocked[:, [0, -1]] = True
    blocked[15:25, 58:62] = True
    return Grid(blocked, 0.1)


def test_a_shared_subset_is_a_sample_of_what_the_receiver_already_believes() -> None:
    g = room()
    sensors = SensorGeometry(-FOV / 2, FOV / (BEAMS - 1), RANGE_M, FOV, RANGE_M)
    poses = {"a": (4.0, 2.0, math.pi), "b": (8.0, 2.0, 0.0)}  # back to back, each sees its own end
    free = free_space(g, np.array([[4.0, 2.0]]))
    params = BrainParams(particles=2000, force_subset=200, comm_mode="particles", max_speed_mps=0.01)
    brains = {rid: Brain(g, free, params, sensors, np.random.default_rng(i)) for i, rid in enumerate(poses)}
    shares: dict[str, ShareOut] = {}
    for tick in range(30):
        out = {}
        for rid, brain in brains.items():
            x, y, th = poses[rid]
            obs = Observation(tick, 0.1, x, y, th, cast_scan(g, x, y, th, FOV, BEAMS, RANGE_M), ())
            mates = [
                Teammate(m, *poses[m], FOV, RANGE_M, 1.0, None, np.asarray(sh.particles_xy, np.float64))
                for m, sh in shares.items()
                if m != rid
            ]
            out[rid] = brain.step(obs, mates)
        shares = {rid: r.share for rid, r in out.items()}
    a = brains["a"].particles[:, :2]
    bodies = np.array([poses["a"][:2], poses["b"][:2]])
    (b_view,) = teammate_footprints(g, [(*poses["b"], FOV, RANGE_M)], 181, bodies, 0.36)
    assert seen_by_any([b_view], a[:, 0], a[:, 1]).mean() < 0.01  # a's cloud took b's negative information
    sent = np.asarray(shares["b"].particles_xy, np.float64)
    assert not seen_by_any([b_view], sent[:, 0], sent[:, 1]).any()  # b sends nothing from where it looks
    held = {(int(i), int(j)) for i, j in np.floor(a)}
    new = np.mean([(int(i), int(j)) not in held for i, j in np.floor(sent)])
    assert new < 0.05  # and what it sends lies where a's cloud already is
