"""A one-robot run's wire messages, put on an in-memory bus by hand: what the simulator and the
controller of ``r1`` send each tick, for the tests that feed a recorder without a fleet."""

from __future__ import annotations

import numpy as np

from fleet import wire
from fleet.bus import Bus
from fleet.keys import Keys


def sense(bus: Bus, keys: Keys, tick: int, stamp_ns: int) -> None:
    """The simulator's sense frame of ``r1`` for ``tick``: five beams, nothing in view."""
    bus.publish(
        keys.sense("r1"),
        wire.encode_sense(
            tick=tick,
            stamp_ns=stamp_ns,
            robot_id="r1",
            dt_s=0.1,
            odom_xyt=(8.5, 1.1, 0.0),
            angle_min_rad=-1.0,
            angle_increment_rad=0.5,
            range_max_m=8.0,
            ranges_m=np.full(5, 8.0),
        ),
    )


def controller_tick(bus: Bus, keys: Keys, tick: int, stamp_ns: int) -> None:
    """What the controller of ``r1`` sends for ``tick`` (comms ``none``): its command and its cloud."""
    bus.publish(
        keys.cmd("r1"),
        wire.encode_command(tick=tick, stamp_ns=stamp_ns, robot_id="r1", linear_mps=0.1, angular_radps=0.0),
    )
    bus.publish(
        keys.cloud("r1"),
        wire.encode_cloud(
            tick=tick,
            stamp_ns=stamp_ns,
            robot_id="r1",
            xy=np.zeros((1, 2)),
            total_particles=1,
            live_particles=1,
            ess=1.0,
            entropy_nats=0.0,
            seen_fraction=0.0,
            force_xy=(0.0, 0.0),
        ),
    )
