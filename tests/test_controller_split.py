"""Coordination splits the work (paper section 4, eqs. 6-8): two robots side by side at a T junction,
most of the cloud in the left branch and the rest in the right. Alone (``comm_mode: none``) each is
pulled to the bigger part, both to the left; knowing each other (``pose``) the one on the right takes
the right branch, because those particles are nearer to it than to its teammate."""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_controller_brain import make, observe

from controller.brain import Brain, Teammate
from fleet.grid import Grid

CELL = 0.15
FOV = math.radians(120)  # facing down the stem, neither robot sees either branch
LEFT, RIGHT = (4.65, 6.6), (4.95, 6.6)  # side by side in the junction, 0.3 m apart
DOWN = -math.pi / 2


def t_junction() -> Grid:
    """A crossbar y in [6, 7.2] over x in [0.3, 9.3] and a stem x in [4.2, 5.4] down to y = 1."""
    blocked = np.ones((int(8.0 / CELL), int(9.6 / CELL)), dtype=bool)
    for x0, x1, y0, y1 in ((0.3, 9.3, 6.0, 7.2), (4.2, 5.4, 1.0, 7.2)):
        blocked[int(y0 / CELL) : int(y1 / CELL), int(x0 / CELL) : int(x1 / CELL)] = False
    return Grid(blocked, CELL)


def cloud_in_both_branches(brain: Brain, left_share: float) -> None:
    rng = np.random.default_rng(3)
    n = brain.particles.shape[0]
    k = round(left_share * n)
    xs = np.concatenate([rng.uniform(0.6, 1.6, k), rng.uniform(8.0, 9.0, n - k)])
    brain.particles = np.stack([xs, rng.uniform(6.2, 7.0, n), np.zeros(n)], axis=1)


def pull_x(mode: str, me: tuple[float, float], mate: tuple[float, float], seed: int) -> float:
    g = t_junction()
    brain = make(g, seed, fov=FOV, comm_mode=mode)
    cloud_in_both_branches(brain, left_share=0.8)
    teammate = Teammate("mate", mate[0], mate[1], DOWN, FOV, 8.0, 1.0, None, None)
    res = brain.step(observe(g, 0, me[0], me[1], DOWN), [teammate])
    assert res.metrics.live_particles == brain.particles.shape[0]  # nothing was seen: all of it pulls
    return res.metrics.force_x


@pytest.mark.parametrize("seed", range(4))
def test_alone_both_go_to_the_bigger_part_coordinated_they_split(seed):
    assert pull_x("none", LEFT, RIGHT, seed) < 0 and pull_x("none", RIGHT, LEFT, seed) < 0
    assert pull_x("pose", LEFT, RIGHT, seed) < 0 < pull_x("pose", RIGHT, LEFT, seed)
