"""Random generators derived from the run seed, one per process and purpose.

See ``docs/architecture.md``, "Time: lockstep and real time".

Every stochastic function in the project takes a ``numpy.random.Generator``; the generators come from
here, so a run is a pure function of its config and seed. Streams never overlap: each is a child of
the run's ``SeedSequence`` with its own spawn key.

>>> a = rng_for(7, RngPurpose.SIM_WORLD)
>>> b = rng_for(7, RngPurpose.SIM_WORLD)
>>> bool(a.random() == b.random())
True
"""

from __future__ import annotations

from enum import IntEnum

import numpy as np


class RngPurpose(IntEnum):
    """What a generator of the run is for: the first number of its spawn key, so that two purposes never
    draw from the same stream. The numbers are part of every recorded run: never renumber one."""

    SIM_WORLD = 0  # sensor noise, target behaviour
    SIM_STARTS = 1  # random start poses
    CONTROLLER = 2  # one per robot, indexed by the robot's position in the config
    SIM_TARGET_START = 3  # the target's fair random start (target.min_start_distance_m > 0)
    LOCALIZATION = 4  # one per robot: its MCL (controller.localization: mcl), by its index in the config
    COMMS = 9  # the comms model's draws: one per (tick, sender, receiver), see comms_rng


def comms_rng(seed: int, tick: int, sender_index: int, receiver_index: int) -> np.random.Generator:
    """The generator of one share's fate: run ``seed``, ``tick``, the sender and the receiver (their
    positions in the config's robot list). The same draw on every run, whatever else happened."""
    key = (int(RngPurpose.COMMS), int(tick), int(sender_index), int(receiver_index))
    return np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=key))


def rng_for(seed: int, purpose: RngPurpose, index: int = 0) -> np.random.Generator:
    """The generator for ``purpose`` (and robot ``index``) of run ``seed``."""
    return np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=(int(purpose), int(index))))
