"""Realtime mode's command watchdog: a robot whose newest command has grown old stops.

In realtime the simulator ticks on the wall clock and drives each robot with the newest command that
came (``simserver.node``). A real base stops when its commands stop; so does a simulated one here: a
robot whose newest command is for a tick more than ``sim.realtime_hold_s`` of sim time old stands until
the next command comes. :class:`CommandHold` says which robots stand, and when they start and stop.
"""

from __future__ import annotations

import logging
from collections.abc import Iterable, Mapping


class CommandHold:
    """Which robots stand for want of a fresh command, with the ticks each stood (``held``)."""

    def __init__(self, robot_ids: Iterable[str], hold_s: float, dt_s: float, log: logging.Logger) -> None:
        self.hold_s = hold_s
        self.hold_ticks = hold_s / dt_s
        self.log = log
        self.held = dict.fromkeys(robot_ids, 0)
        self.standing: set[str] = set()

    def apply(
        self, cmds: dict[str, tuple[float, float]], newest_tick: Mapping[str, int], tick: int
    ) -> dict[str, tuple[float, float]]:
        """``cmds`` with every robot whose newest command is too old for ``tick`` stopped (0, 0)."""
        for rid in cmds:
            age = tick - newest_tick.get(rid, -1)
            if age > self.hold_ticks + 1e-9:
                cmds[rid] = (0.0, 0.0)  # a stale command is not driven on: the body stops
                self.held[rid] += 1
                if rid not in self.standing:
                    self.standing.add(rid)
                    self.log.warning(
                        "%s: no command for %d ticks (sim.realtime_hold_s %g); its body stops",
                        rid,
                        age,
                        self.hold_s,
                    )
            elif rid in self.standing:
                self.standing.discard(rid)
                self.log.info("%s: commands again at tick %d; its body drives on", rid, tick)
        return cmds
