"""How long the target was held up by searchers (pinned against a wall or a body), tick by tick.

Its own module so that summarising a log (:class:`fleet.tools.formats.mcaplog.SummaryBuilder`, which
the recorder feeds every message) does not import the grid kernels that the trial metrics need.
"""

from __future__ import annotations


class PinnedRuns:
    """The intervals in which the target was held up by a searcher, fed one truth a tick in order.

    >>> runs = PinnedRuns(0.1)
    >>> for who in ["", "r1", "r1", "r2", "", "r1"]:
    ...     runs.take(who)
    >>> runs.longest_s, runs.total_s, runs.by_robot_s
    (0.3, 0.4, {'r1': 0.30000000000000004, 'r2': 0.1})
    """

    def __init__(self, dt_s: float) -> None:
        self.dt_s = float(dt_s)
        self.run_ticks = 0  # the unbroken interval going on now
        self.longest_ticks = 0
        self.ticks = 0
        self.by_robot: dict[str, int] = {}

    def take(self, held_by: str) -> None:
        if held_by:
            self.run_ticks += 1
            self.ticks += 1
            self.by_robot[held_by] = self.by_robot.get(held_by, 0) + 1
            self.longest_ticks = max(self.longest_ticks, self.run_ticks)
        else:
            self.run_ticks = 0

    @property
    def longest_s(self) -> float:
        return round(self.longest_ticks * self.dt_s, 9)

    @property
    def total_s(self) -> float:
        return round(self.ticks * self.dt_s, 9)

    @property
    def by_robot_s(self) -> dict[str, float]:
        return {rid: n * self.dt_s for rid, n in self.by_robot.items()}
