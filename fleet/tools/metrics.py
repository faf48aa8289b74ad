"""A trial's measures (paper section 5), computed while the run is recorded, from what the recorder takes.

:class:`TrialMetrics` is fed every believable wire message in the order the recorder writes it and
gives, at the end, one row per robot and one for the team (the experiment runner's trial rows, see
:mod:`fleet.tools.report`), so an experiment never re-reads a log:

- ``first_seen_s``: sim time of the first sensor frame with a fiducial detection of the target (for
  the team, the earliest robot's); censored at the run's end when never seen (``censored`` true, the
  value then the limit, as the paper counts a trial that ran out);
- ``unobserved_s``: the total time without an observation (for the team: no robot sees it), the
  paper's Table 2; ``tracked_share``: the share of the ticks after the first sighting with an
  observation;
- ``est_error_m``: mean distance between the cloud's mean and the target's true position over the
  ticks the robot sees the target (tracking), the robot's estimate against the truth;
- ``distance_m`` driven (true poses), ``collisions`` (with another body) and ``stalls`` (against a
  wall), both once per episode as the simulator reports them; ``target_collisions`` (a robot and the
  target touching);
- ``false_clears``: "map cleared" (every particle eliminated, section 2.2.2) while a target exists;
  ``map_cleared_s``: when the first "map cleared" came (the A2 measure, no target), for the team the
  earliest;
- ``missed_commands`` from the simulator's last count.

A tick is ``dt_s`` long: every per-tick sum is a count of ticks times ``dt_s``.
"""

from __future__ import annotations

import itertools
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from fleet import wire
from fleet.proto import fleet_pb2 as pb

TEAM = "team"
_CONTACT = re.compile(r"^[^:]*: (?P<who>\S+) (?P<verb>stalled against|collided with) (?P<what>.+?) at \(")


@dataclass
class _Robot:
    seen: set[int] = field(default_factory=set)  # ticks with a detection
    cloud_mean: dict[int, tuple[float, float]] = field(default_factory=dict)
    poses: dict[int, tuple[float, float]] = field(default_factory=dict)  # true (x, y) per tick
    collisions: int = 0
    stalls: int = 0
    target_collisions: int = 0
    false_clears: int = 0
    map_cleared_tick: int | None = None
    cleared_before: bool = False
    missed: int = 0


class TrialMetrics:
    """One trial's rows, built from the recorded messages (see the module docstring).

    Messages of one tick may come in any order across channels: what each carries is kept per tick
    and put together in :meth:`rows`.
    """

    def __init__(self, robot_ids: Sequence[str], dt_s: float) -> None:
        self.robot_ids = tuple(robot_ids)
        self.dt_s = float(dt_s)
        self.r = {rid: _Robot() for rid in self.robot_ids}
        self.truth_ticks: set[int] = set()
        self.target_xy: dict[int, tuple[float, float]] = {}  # ticks with a target
        self.target_ever = False

    def take(self, channel: str, msg: Any) -> None:
        if isinstance(msg, pb.SensorFrame):
            r = self.r.get(msg.robot_id)
            if r is not None and len(msg.fiducials):
                r.seen.add(int(msg.tick))
        elif isinstance(msg, pb.Cloud):
            self._cloud(msg)
        elif isinstance(msg, pb.Truth):
            self._truth(msg)

    def _cloud(self, c: pb.Cloud) -> None:
        r = self.r.get(c.robot_id)
        if r is None:
            return
        if len(c.xy_m):
            xy = wire.unpack_xy(c.xy_m)
            r.cloud_mean[int(c.tick)] = (float(xy[:, 0].mean()), float(xy[:, 1].mean()))
        cleared = "map_cleared" in c.events
        if cleared and not r.cleared_before:
            if r.map_cleared_tick is None:
                r.map_cleared_tick = int(c.tick)
            r.false_clears += 1  # judged against the truth in rows(): only while a target exists
        r.cleared_before = cleared

    def _truth(self, t: pb.Truth) -> None:
        tick = int(t.tick)
        self.truth_ticks.add(tick)
        if t.target_present:
            self.target_ever = True
            self.target_xy[tick] = (t.target.x_m, t.target.y_m)
        for b in t.robots:
            r = self.r.get(b.id)
            if r is None:
                continue
            r.missed = int(b.missed_commands)
            r.poses[tick] = (b.pose.x_m, b.pose.y_m)
        for line in t.events:
            m = _CONTACT.match(line)
            if m is None or m["who"] not in self.r:
                continue
            r = self.r[m["who"]]
            if m["verb"] == "stalled against":
                r.stalls += 1
            else:
                r.collisions += 1
                r.target_collisions += m["what"] == "target"

    def _s(self, ticks: float) -> float:
        """``ticks`` ticks as seconds, rounded to the microsecond (97.8, not 97.80000000000001)."""
        return round(ticks * self.dt_s, 6)

    def rows(self) -> list[dict[str, Any]]:
        """One row per robot and one for the team; ``limit_s`` is the run's sim time."""
        sec = self._s
        ticks = sorted(self.truth_ticks)
        n = len(ticks)
        limit_s = sec(ticks[-1] + 1) if ticks else 0.0
        out: list[dict[str, Any]] = []
        for rid, r in self.r.items():
            seen = sorted(k for k in r.seen if k in self.truth_ticks)
            first = seen[0] if seen else None
            after = sum(1 for k in ticks if first is not None and k >= first)
            errs = [
                math.hypot(
                    r.cloud_mean[k][0] - self.target_xy[k][0], r.cloud_mean[k][1] - self.target_xy[k][1]
                )
                for k in seen
                if k in r.cloud_mean and k in self.target_xy
            ]
            path = [r.poses[k] for k in ticks if k in r.poses]
            out.append(
                {
                    "robot": rid,
                    "first_seen_s": sec(first) if first is not None else limit_s,
                    "censored": first is None,
                    "unobserved_s": sec(n - len(seen)),
                    "tracked_share": len(seen) / after if after else None,
                    "est_error_m": sum(errs) / len(errs) if errs else None,
                    "distance_m": sum(math.dist(a, b) for a, b in itertools.pairwise(path)),
                    "collisions": r.collisions,
                    "stalls": r.stalls,
                    "target_collisions": r.target_collisions,
                    "false_clears": r.false_clears if self.target_ever else 0,
                    "map_cleared_s": sec(r.map_cleared_tick) if r.map_cleared_tick is not None else None,
                    "missed_commands": r.missed,
                    "limit_s": limit_s,
                }
            )
        team_seen = (
            sorted(set().union(*(r.seen for r in self.r.values())) & self.truth_ticks) if self.r else []
        )
        first = team_seen[0] if team_seen else None
        after = sum(1 for k in ticks if first is not None and k >= first)
        errs = [row["est_error_m"] for row in out if row["est_error_m"] is not None]
        clears = [row["map_cleared_s"] for row in out if row["map_cleared_s"] is not None]
        out.append(
            {
                "robot": TEAM,
                "first_seen_s": sec(first) if first is not None else limit_s,
                "censored": first is None,
                "unobserved_s": sec(n - len(team_seen)),
                "tracked_share": len(team_seen) / after if after else None,
                "est_error_m": sum(errs) / len(errs) if errs else None,
                "distance_m": sum(row["distance_m"] for row in out),
                "collisions": sum(row["collisions"] for row in out),
                "stalls": sum(row["stalls"] for row in out),
                "target_collisions": sum(row["target_collisions"] for row in out),
                "false_clears": sum(row["false_clears"] for row in out),
                "map_cleared_s": min(clears) if clears else None,
                "missed_commands": sum(row["missed_commands"] for row in out),
                "limit_s": limit_s,
            }
        )
        return out
