"""A trial's measures (paper section 5), computed while the run is recorded, from what the recorder takes.

:class:`TrialMetrics` is fed every believable wire message in the order the recorder writes it and
gives, at the end, one row per robot and one for the team (the experiment runner's trial rows, see
:mod:`fleet.tools.experiments.report`), so an experiment never re-reads a log:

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
- ``pinned_s``: the time the target was held up by this robot (its body stopped the target, or stood
  in the target's way so that it waited: ``Truth.target_held_by``); the team row has the total and
  ``pinned_longest_s``, the longest unbroken interval held up by any robot (:class:`PinnedRuns`);
- ``missed_commands`` from the simulator's last count;
- ``loc_error_median_m``, ``loc_error_p95_m``: the median and 95th percentile over the ticks of the
  distance between the position the robot acts on and its true position: its MCL estimate
  (``controller.localization: mcl``), else its odometry (0 under ``sim.body.odom: gps``)
  (:mod:`fleet.tools.observe.localization`; the team row pools every robot's ticks);
- what coordination is meant to change (section 4: "each robot selects a subset of its particle cloud
  to visit"), sampled every ``SAMPLE_S`` of sim time: ``dispersion_m``, the mean map distance from a
  robot to its teammates (the team row: the mean over pairs; map distance on the planning grid once the
  map is known, else straight-line); ``overlap_share``, the share of the 1 m cells a robot passed through
  that a teammate passed through too (the team row: |cells visited by two or more| / |cells visited|);
  ``live_share``, the mean share of its particles still alive (the cloud shrinking as it is searched);
  ``same_chase_share``, the share of samples in which the robot is within ``CHASE_M`` of a teammate and
  both are pulled within 45 degrees of the same way (two robots chasing the same part of the cloud).

Several intruders (paper section 6.7; ``Truth.targets``, ``Cloud.targets``), the team row also has, per
target id ``T``, ``first_seen_s@T`` (its first sighting by anyone, the limit when never seen),
``tracked_share@T`` (the share of the ticks from then on in which someone sees it) and
``map_cleared_s@T`` (the first "map cleared" of that target's filter in any searcher); and for the team
``targets_seen`` (how many were seen), ``all_seen_s`` (when the last of them was first seen: the time
until every target has been seen, the limit when one never was) and ``tracked_share_all`` (every
target's seen ticks over every target's ticks since its first sighting). A target is seen by the
simulator's own account (``TargetState.seen_by``), so a sighting beyond the id range counts for the
target it is. One-target rows have none of these columns.

A tick is ``dt_s`` long: every per-tick sum is a count of ticks times ``dt_s``.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fleet.grid import Grid, flood_fill
from fleet.proto import fleet_pb2 as pb
from fleet.tools.observe.localization import LocalizationErrors
from fleet.tools.observe.pinned import PinnedRuns

TEAM = "team"
SAMPLE_S = 1.0  # coordination measures every this much sim time
CHASE_M = 3.0  # two robots this near (map distance) and pulled the same way chase the same particles
VISIT_CELL_M = 1.0  # the cells of overlap_share
# the simulator's contact lines (simserver.world): "t=49.700s tick 497: robot r2 collided with the target
# at (18.98, 3.65)", "... robot r1 stalled against a wall at (...)"; the target's own lines are not counted
_CONTACT = re.compile(
    r"^[^:]*: robot (?P<who>\S+) (?P<verb>stalled against|collided with) (?P<what>.+?) at \("
)


@dataclass
class _Robot:
    # what the messages of ticks not yet folded in carry, by tick (kept for FOLD_LAG_TICKS at most)
    seen: set[int] = field(default_factory=set)  # ticks with a detection
    cloud_mean: dict[int, tuple[float, float]] = field(default_factory=dict)
    poses: dict[int, tuple[float, float]] = field(default_factory=dict)  # true (x, y) per tick
    force: dict[int, tuple[float, float]] = field(default_factory=dict)  # the brain's pull per tick
    live: dict[int, float] = field(default_factory=dict)  # share of particles alive per tick
    # running sums of the ticks folded in
    seen_n: int = 0
    first_seen_tick: int | None = None
    ticks_from_first: int = 0
    err_sum_m: float = 0.0
    err_n: int = 0
    distance_m: float = 0.0
    last_xy: tuple[float, float] | None = None
    live_sum: float = 0.0
    live_n: int = 0
    dispersion_sum_m: float = 0.0
    dispersion_n: int = 0
    chase_n: int = 0
    chase_samples: int = 0
    visited: set[tuple[int, int]] = field(default_factory=set)  # bounded by the map, not by time
    # counted as they come
    collisions: int = 0
    stalls: int = 0
    target_collisions: int = 0
    false_clears: int = 0
    map_cleared_tick: int | None = None
    cleared_before: bool = False
    missed: int = 0


FOLD_LAG_TICKS = 60  # a tick is folded in once the truth is this far ahead (> the recorder's window of 50)


class TrialMetrics:
    """One trial's rows, built from the recorded messages (see the module docstring).

    Messages of one tick may come in any order across channels: what each carries is kept by tick
    until the truth is ``FOLD_LAG_TICKS`` ahead, then folded into running sums, so the memory it
    takes does not grow with the length of the run.
    """

    def __init__(self, robot_ids: Sequence[str], dt_s: float) -> None:
        self.robot_ids = tuple(robot_ids)
        self.dt_s = float(dt_s)
        self.r = {rid: _Robot() for rid in self.robot_ids}
        self.truth_pending: set[int] = set()  # truth ticks not folded in yet
        self.target_xy: dict[int, tuple[float, float]] = {}  # pending ticks with a target
        self.target_ever = False
        self.grid: Grid | None = None  # the planning grid, for map distances
        self.sample_every = max(1, round(SAMPLE_S / self.dt_s))
        self.ticks = 0  # truth ticks folded in
        self.last_tick = -1
        self.team_seen_n = 0
        self.team_first_tick: int | None = None
        self.team_ticks_from_first = 0
        self.pinned = PinnedRuns(self.dt_s)
        self.localization = LocalizationErrors(self.robot_ids)
        self.targets: dict[str, list[int]] = {}  # several targets: [first tick seen (-1), ticks seen]
        self.target_cleared: dict[str, int] = {}  # several targets: first tick a filter was cleared

    def set_map(self, grid: Grid) -> None:
        """The map (as the simulator serves it), coarsened to the planning grid for map distances."""
        self.grid = grid

    def take(self, channel: str, msg: Any) -> None:
        if isinstance(msg, pb.SensorFrame):
            r = self.r.get(msg.robot_id)
            if r is not None and len(msg.fiducials):
                r.seen.add(int(msg.tick))
            self.localization.take(msg)
        elif isinstance(msg, pb.Cloud):
            self._cloud(msg)
            self.localization.take(msg)
        elif isinstance(msg, pb.Truth):
            self._truth(msg)
            self.localization.take(msg)

    def _cloud(self, c: pb.Cloud) -> None:
        r = self.r.get(c.robot_id)
        if r is None:
            return
        tick = int(c.tick)
        r.force[tick] = (c.metrics.force_x, c.metrics.force_y)
        if c.total_particles:
            r.cloud_mean[tick] = (c.metrics.mean_x_m, c.metrics.mean_y_m)  # the whole cloud's, every tick
            r.live[tick] = c.metrics.live_particles / c.total_particles
        for t in c.targets:
            if "map_cleared" in t.events and t.target_id not in self.target_cleared:
                self.target_cleared[t.target_id] = tick
        cleared = "map_cleared" in c.events
        if cleared and not r.cleared_before:
            if r.map_cleared_tick is None:
                r.map_cleared_tick = int(c.tick)
            r.false_clears += 1  # judged against the truth in rows(): only while a target exists
        r.cleared_before = cleared

    def _truth(self, t: pb.Truth) -> None:
        tick = int(t.tick)
        self.truth_pending.add(tick)
        self.last_tick = max(self.last_tick, tick)
        if t.target_present:
            self.target_ever = True
            self.target_xy[tick] = (t.target.x_m, t.target.y_m)
            self.pinned.take(t.target_held_by)
        for ts in t.targets:
            seen = self.targets.setdefault(ts.id, [-1, 0])
            if len(ts.seen_by):
                seen[0] = tick if seen[0] < 0 else seen[0]
                seen[1] += 1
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
                r.target_collisions += m["what"] == "the target"
        self._fold(tick - FOLD_LAG_TICKS)

    def _fold(self, upto: int) -> None:
        """Fold every pending tick up to ``upto`` into the running sums, in tick order."""
        for k in sorted(t for t in self.truth_pending if t <= upto):
            self.truth_pending.discard(k)
            self._fold_tick(k)
        for r in self.r.values():
            for buf in (r.cloud_mean, r.poses, r.force, r.live):
                for old in [t for t in buf if t <= upto]:
                    del buf[old]
            r.seen = {t for t in r.seen if t > upto}
        for old in [t for t in self.target_xy if t <= upto]:
            del self.target_xy[old]

    def _fold_tick(self, k: int) -> None:
        self.ticks += 1
        team_sees = False
        target = self.target_xy.get(k)
        for r in self.r.values():
            xy = r.poses.get(k)
            if xy is not None:
                if r.last_xy is not None:
                    r.distance_m += math.dist(r.last_xy, xy)
                r.last_xy = xy
                r.visited.add((math.floor(xy[0] / VISIT_CELL_M), math.floor(xy[1] / VISIT_CELL_M)))
            sees = k in r.seen
            team_sees = team_sees or sees
            if sees:
                r.seen_n += 1
                if r.first_seen_tick is None:
                    r.first_seen_tick = k
                mean = r.cloud_mean.get(k)
                if mean is not None and target is not None:
                    r.err_sum_m += math.dist(mean, target)
                    r.err_n += 1
            if r.first_seen_tick is not None:
                r.ticks_from_first += 1
            live = r.live.get(k)
            if live is not None:
                r.live_sum += live
                r.live_n += 1
        if team_sees:
            self.team_seen_n += 1
            if self.team_first_tick is None:
                self.team_first_tick = k
        if self.team_first_tick is not None:
            self.team_ticks_from_first += 1
        if k % self.sample_every == 0 and len(self.r) > 1:
            self._sample(k)

    def _distances(self, xy: list[tuple[float, float]]) -> NDArray[np.float64]:
        """(k, k) map distances between the robots at ``xy`` (straight-line where a fill is impossible)."""
        k = len(xy)
        out = np.array([[math.dist(a, b) for b in xy] for a in xy])
        g = self.grid
        if g is None:
            return out
        for i, (x, y) in enumerate(xy):
            r, c = g.cell_of(x, y)
            if not (0 <= r < g.rows and 0 <= c < g.cols) or g.blocked[r, c]:
                continue
            fill = flood_fill(g.blocked, (int(r), int(c)))
            for j in range(k):
                rj, cj = g.cell_of(*xy[j])
                if 0 <= rj < g.rows and 0 <= cj < g.cols and fill[rj, cj] >= 0:
                    out[i, j] = float(fill[rj, cj]) * g.cell_m
        return 0.5 * (out + out.T)

    def _sample(self, tick: int) -> None:
        ids = [rid for rid in self.robot_ids if tick in self.r[rid].poses]
        if len(ids) < 2:
            return
        d = self._distances([self.r[rid].poses[tick] for rid in ids])
        for i, rid in enumerate(ids):
            r = self.r[rid]
            others = [j for j in range(len(ids)) if j != i]
            r.dispersion_sum_m += float(np.mean(d[i, others]))
            r.dispersion_n += 1
            fi = r.force.get(tick)
            chased = False
            for j in others:
                fj = self.r[ids[j]].force.get(tick)
                if fi is None or fj is None or d[i, j] > CHASE_M:
                    continue
                ni, nj = math.hypot(*fi), math.hypot(*fj)
                if ni > 0 and nj > 0 and (fi[0] * fj[0] + fi[1] * fj[1]) / (ni * nj) > math.cos(math.pi / 4):
                    chased = True
            r.chase_n += chased
            r.chase_samples += 1

    def _s(self, ticks: float) -> float:
        """``ticks`` ticks as seconds, rounded to the microsecond (97.8, not 97.80000000000001)."""
        return round(ticks * self.dt_s, 6)

    def rows(self) -> list[dict[str, Any]]:
        """One row per robot and one for the team; ``limit_s`` is the run's sim time. Folds in every
        tick still pending: call it once, at the end."""
        self._fold(self.last_tick)
        sec = self._s
        n = self.ticks
        limit_s = sec(self.last_tick + 1) if self.last_tick >= 0 else 0.0
        out: list[dict[str, Any]] = []
        for rid, r in self.r.items():
            first = r.first_seen_tick
            loc_median, loc_p95 = self.localization.figures(rid)
            others = set().union(*(o.visited for o in self.r.values() if o is not r))
            out.append(
                {
                    "robot": rid,
                    "first_seen_s": sec(first) if first is not None else limit_s,
                    "censored": first is None,
                    "unobserved_s": sec(n - r.seen_n),
                    "tracked_share": r.seen_n / r.ticks_from_first if r.ticks_from_first else None,
                    "est_error_m": r.err_sum_m / r.err_n if r.err_n else None,
                    "distance_m": r.distance_m,
                    "collisions": r.collisions,
                    "stalls": r.stalls,
                    "target_collisions": r.target_collisions,
                    "false_clears": r.false_clears if self.target_ever else 0,
                    "map_cleared_s": sec(r.map_cleared_tick) if r.map_cleared_tick is not None else None,
                    "pinned_s": self.pinned.by_robot.get(rid, 0) * self.dt_s,
                    "pinned_longest_s": None,
                    "missed_commands": r.missed,
                    "loc_error_median_m": loc_median,
                    "loc_error_p95_m": loc_p95,
                    "limit_s": limit_s,
                    "dispersion_m": r.dispersion_sum_m / r.dispersion_n if r.dispersion_n else None,
                    "overlap_share": (
                        len(r.visited & others) / len(r.visited) if r.visited and len(self.r) > 1 else None
                    ),
                    "live_share": r.live_sum / r.live_n if r.live_n else None,
                    "same_chase_share": r.chase_n / r.chase_samples if r.chase_samples else None,
                }
            )
        counts: dict[tuple[int, int], int] = {}
        for r in self.r.values():
            for cell in r.visited:
                counts[cell] = counts.get(cell, 0) + 1
        first = self.team_first_tick
        errs = [row["est_error_m"] for row in out if row["est_error_m"] is not None]
        clears = [row["map_cleared_s"] for row in out if row["map_cleared_s"] is not None]
        loc_median, loc_p95 = self.localization.figures()
        out.append(
            {
                "robot": TEAM,
                "first_seen_s": sec(first) if first is not None else limit_s,
                "censored": first is None,
                "unobserved_s": sec(n - self.team_seen_n),
                "tracked_share": self.team_seen_n / self.team_ticks_from_first
                if self.team_ticks_from_first
                else None,
                "est_error_m": sum(errs) / len(errs) if errs else None,
                "distance_m": sum(row["distance_m"] for row in out),
                "collisions": sum(row["collisions"] for row in out),
                "stalls": sum(row["stalls"] for row in out),
                "target_collisions": sum(row["target_collisions"] for row in out),
                "false_clears": sum(row["false_clears"] for row in out),
                "map_cleared_s": min(clears) if clears else None,
                "pinned_s": self.pinned.total_s,
                "pinned_longest_s": self.pinned.longest_s,
                "missed_commands": sum(row["missed_commands"] for row in out),
                "loc_error_median_m": loc_median,
                "loc_error_p95_m": loc_p95,
                "limit_s": limit_s,
                "dispersion_m": _mean(
                    [row["dispersion_m"] for row in out if row["dispersion_m"] is not None]
                ),
                "overlap_share": (
                    sum(1 for c in counts.values() if c > 1) / len(counts)
                    if counts and len(self.r) > 1
                    else None
                ),
                "live_share": _mean([row["live_share"] for row in out if row["live_share"] is not None]),
                "same_chase_share": _mean(
                    [row["same_chase_share"] for row in out if row["same_chase_share"] is not None]
                ),
            }
        )
        if self.targets:
            out[-1].update(self._target_columns(limit_s))
        return out

    def _target_columns(self, limit_s: float) -> dict[str, Any]:
        """The team row's per-target and all-target columns (module docstring)."""
        cols: dict[str, Any] = {}
        seen_sum = ticks_sum = 0
        firsts = []
        for tid, (first, n) in self.targets.items():
            since = self.last_tick - first + 1 if first >= 0 else 0
            cols[f"first_seen_s@{tid}"] = self._s(first) if first >= 0 else limit_s
            cols[f"tracked_share@{tid}"] = n / since if since else None
            cleared = self.target_cleared.get(tid)
            cols[f"map_cleared_s@{tid}"] = self._s(cleared) if cleared is not None else None
            seen_sum, ticks_sum = seen_sum + n, ticks_sum + since
            firsts.append(first)
        cols["targets_seen"] = sum(f >= 0 for f in firsts)
        cols["all_seen_s"] = self._s(max(firsts)) if min(firsts) >= 0 else limit_s
        cols["tracked_share_all"] = seen_sum / ticks_sum if ticks_sum else None
        return cols


def _mean(values: list[float]) -> float | None:
    return float(np.mean(values)) if values else None
