"""Several intruders (paper section 6.7): one particle filter per target in every searcher, one motion.

The paper ends: "the method can be trivially extended to track multiple targets by maintaining a
separate particle filter for each target". :class:`MultiBrain` keeps one :class:`controller.brain.Brain`
per target (N_p particles each, ``controller.particles``) and runs, per tick, the filter steps 1 to 4 of
each (``docs/architecture.md``, "The searcher's brain") on the tick's shared inputs, then one field,
one force and one local planner (steps 5 to 7) for the robot:

- **negative information** removes from every filter the particles that a footprint (own or a
  teammate's, computed once a tick for all filters) covers without that filter's target in it: a
  filter whose target is seen this tick takes positive information instead, the others negative;
- **positive information**: a detection reweights only its own target's filter. The fiducial finder
  reads a target's id up to ``sensors.fiducial.range_max_id_m`` only (Stage: -1 beyond); an
  unidentified detection is associated with the filter that explains it best, the one whose cloud has
  the largest mean position likelihood at the measured point (with one target it is the target's);
- **shares** carry one entry per target (``Share.targets``): this robot's observation of that target
  and, in ``particles`` mode, that filter's own force subset, merged into that filter only.

Allocation (``controller.allocation``; which particles pull this robot, and against whom eqs. 6 to 8
divide them), each filter contributing its own random subset of N_s particles to the field:

- ``none``: every filter's subset pooled, eq. 5 alone (no division among teammates: a baseline in
  which the searchers share footprints and observations but not the work);
- ``pooled`` (the paper's "divided purely spatially"): every filter's subset pooled, eqs. 6 to 8 with
  every teammate, exactly as one target's cloud is divided;
- ``assigned`` (the paper's other): D[r, k], the total map distance from searcher r to filter k's
  subset, over this robot and its teammates; the (searcher, target) pair of the least D is assigned,
  both leave, and so on until every target has a searcher or no searcher is left. An assigned searcher
  follows its target's cloud alone (eq. 5); the searchers left over work on the pooled field, divided
  among themselves by eqs. 6 to 8;
- ``optimal`` (this project's, not in the paper): every searcher is assigned a target, each target
  first one searcher, the searchers beyond the number of targets given to the targets in proportion to
  their clouds' spread (exp of the entropy, the number of cells the cloud effectively fills; largest
  remainder), so that a big unsearched cloud takes two searchers and a tracked one keeps one; the
  assignment of least total D over the whole matrix (``scipy.optimize.linear_sum_assignment``, target
  columns repeated by their slots). Searchers sharing a target divide its cloud by eqs. 6 to 8 among
  themselves; with fewer searchers than targets, the targets left without one pull every searcher as
  a pooled remainder.

Every searcher computes the allocation from its own filters, with the same rule and the team's config
order, so the searchers agree as far as their clouds agree (the paper's "approximately identical
models"); nothing about it is on the wire. Unreachable particles count ``UNREACHABLE_M`` each in D.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from controller.brain import (
    OWN_KEY,
    Brain,
    Detection,
    Metrics,
    Observation,
    SensorGeometry,
    ShareOut,
    StepResult,
    Teammate,
)
from controller.forces import Force, coordinated_force, single_robot_force
from controller.metrics import cloud_entropy_nats
from controller.params import BrainParams
from controller.weighting import detection_xy, observation_log_likelihood
from fleet.grid import Grid

ALLOCATIONS = ("none", "pooled", "assigned", "optimal")
UNREACHABLE_M = 1000.0  # what an unreachable particle adds to a searcher's total map distance D


@dataclass(frozen=True)
class TargetStep:
    """One target filter's outcome of a tick: its id, its particles, its own detection (map frame) to
    share, its force subset (``particles`` mode), its live particles and its events."""

    target_id: str
    cloud_xy: NDArray[np.float32]
    own_xy: tuple[float, float] | None
    subset_xy: NDArray[np.float32] | None
    live: int
    events: tuple[str, ...]


@dataclass(frozen=True)
class MultiStepResult(StepResult):
    """A :class:`StepResult` whose ``cloud_xy`` pools every filter's particles, with each filter's own
    part in ``targets`` (config order) and the searcher this robot follows (``assigned_to``: a target id,
    or "" for the pooled field)."""

    targets: tuple[TargetStep, ...] = ()
    assigned_to: str = ""


def greedy_assignment(cost: NDArray[np.float64]) -> dict[int, int]:
    """The paper's ``assigned`` rule on ``cost[searcher, target]``: the pair of the least cost first,
    both leave, until every target or every searcher is taken; ties by (searcher, target) order.
    Returns searcher -> target.

    >>> greedy_assignment(np.array([[1.0, 2.0], [0.5, 9.0], [3.0, 3.0]]))
    {1: 0, 0: 1}
    """
    out: dict[int, int] = {}
    rows, cols = cost.shape
    free_r, free_c = set(range(rows)), set(range(cols))
    order = sorted((float(cost[r, c]), r, c) for r in range(rows) for c in range(cols))
    for _, r, c in order:
        if r in free_r and c in free_c:
            out[r] = c
            free_r.discard(r)
            free_c.discard(c)
            if not free_r or not free_c:
                break
    return out


def slots(spread: Sequence[float], searchers: int) -> list[int]:
    """How many searchers each target gets under ``optimal``: one each (while searchers last), the rest
    in proportion to ``spread`` by largest remainder (ties: the earlier target).

    >>> slots([100.0, 1.0], 4), slots([1.0, 1.0], 3), slots([5.0, 1.0, 1.0], 2)
    ([3, 1], [2, 1], [1, 1, 0])
    """
    k = len(spread)
    if searchers <= k:
        return [1 if i < searchers else 0 for i in range(k)]
    extra = searchers - k
    w = np.maximum(np.asarray(spread, dtype=np.float64), 1e-12)
    quota = extra * w / w.sum()
    base = np.floor(quota).astype(int)
    left = extra - int(base.sum())
    order = sorted(range(k), key=lambda i: (-(quota[i] - base[i]), i))
    for i in order[:left]:
        base[i] += 1
    return [1 + int(b) for b in base]


def optimal_assignment(cost: NDArray[np.float64], spread: Sequence[float]) -> dict[int, int]:
    """The ``optimal`` rule: searcher -> target of least total cost, target columns repeated by
    :func:`slots` (every searcher assigned while there are targets).

    >>> optimal_assignment(np.array([[1.0, 5.0], [2.0, 6.0], [3.0, 1.0]]), [50.0, 1.0])
    {0: 0, 1: 0, 2: 1}
    """
    # here, not at the top: scipy.optimize's import costs every controller 0.4 s of CPU at its start,
    # and only this allocation needs it
    from scipy.optimize import linear_sum_assignment

    n_r, _ = cost.shape
    per = slots(spread, n_r)
    cols = [k for k, s in enumerate(per) for _ in range(s)]
    rows_i, cols_i = linear_sum_assignment(cost[:, cols])
    return {int(r): cols[int(c)] for r, c in zip(rows_i, cols_i, strict=True)}


class MultiBrain:
    """One searcher's filters, one per target, and its one motion (module docstring).

    ``targets`` are (target id, fiducial id) in the config's order; ``team`` every robot id of the run in
    the config's order (the allocation's searcher order); ``robot_id`` this robot's. The filters share
    ``rng`` (their draws in target order), so a run stays a function of its seed.
    """

    def __init__(
        self,
        grid: Grid,
        free: NDArray[np.bool_],
        params: BrainParams,
        sensors: SensorGeometry,
        rng: np.random.Generator,
        sight_grid: Grid | None,
        targets: Sequence[tuple[str, int]],
        team: Sequence[str],
        robot_id: str,
    ) -> None:
        if params.allocation not in ALLOCATIONS:
            raise ValueError(f"allocation must be one of {ALLOCATIONS} (got {params.allocation!r})")
        self.params = params
        self.rng = rng
        self.target_ids = tuple(t for t, _ in targets)
        self.fiducial_ids = tuple(f for _, f in targets)
        self.team = tuple(team)
        self.robot_id = robot_id
        self.filters = [
            Brain(grid, free, dataclasses.replace(params, target_fiducial_id=fid), sensors, rng, sight_grid)
            for fid in self.fiducial_ids
        ]
        self.assigned_to = ""

    @property
    def grid(self) -> Grid:
        return self.filters[0].grid

    # ------------------------------------------------------------------------------------------------
    def _labelled(self, obs: Observation) -> Observation:
        """``obs`` with every unidentified detection (id -1, or an id of no target) given the fiducial id
        of the filter whose cloud explains it best (module docstring)."""
        known = set(self.fiducial_ids)
        if all(d.target_id in known for d in obs.detections):
            return obs
        out = []
        for d in obs.detections:
            if d.target_id not in known:
                xy = detection_xy(obs.x_m, obs.y_m, obs.theta_rad, d.range_m, d.bearing_rad)
                support = [
                    _log_mean_exp(observation_log_likelihood(f.particles, xy, self.params.obs_noise_m))
                    for f in self.filters
                ]
                d = dataclasses.replace(d, target_id=self.fiducial_ids[int(np.argmax(support))])
            out.append(d)
        return dataclasses.replace(obs, detections=tuple(out))

    def step(self, obs: Observation, teammates: Sequence[Teammate]) -> MultiStepResult:
        """One tick: every filter's steps 1 to 4, then the allocation, the field, the force, the planner."""
        params = self.params
        mates = list(teammates) if params.comm_mode != "none" else []
        obs = self._labelled(obs)
        first = self.filters[0]
        footprints = first._footprints(obs, mates)
        steps: list[tuple[Brain, list[str], int, float, tuple[float, float] | None]] = []
        for k, f in enumerate(self.filters):
            f_mates = [_for_target(m, k) for m in mates]
            sightings = f._sightings(obs, f_mates)
            events = f._sighting_events(sightings)
            if params.comm_mode == "particles":
                f._merge_shared(f_mates)
            f._predict(float(obs.dt_s))
            weights = (
                f._positive_information(sightings) if sightings.any else f._negative_information(footprints)
            )
            events += f._resample(weights, sightings, footprints)
            if k == 0:
                f._after_update(obs, sightings, footprints)  # and the coverage, once for all filters
            else:
                f.speed.update(obs.tick * float(obs.dt_s), sightings.fused_xy)
                f._seen_prev = sightings.any
                f._own_seen_prev = bool(sightings.own)
            own = sightings.own[0][0] if sightings.own else None
            steps.append((f, events, weights.live, float(weights.ess), own))
        subsets = [self._subset(f) for f in self.filters]
        force = self._force(obs, mates, subsets)
        # the planner sees every target this robot detects as the target (its beams no obstacle)
        plan_obs = dataclasses.replace(
            obs, detections=tuple(_relabel(d, self.fiducial_ids[0]) for d in obs.detections)
        )
        linear_mps, angular_radps = first._plan(plan_obs, force)
        return self._result(obs, steps, subsets, force, linear_mps, angular_radps)

    def _subset(self, f: Brain) -> NDArray[np.float64]:
        n = f.particles.shape[0]
        n_s = min(self.params.force_subset, n)
        idx = self.rng.choice(n, size=n_s, replace=False) if n_s < n else np.arange(n)
        return f.particles[idx, :2]

    def _force(self, obs: Observation, mates: list[Teammate], subsets: list[NDArray[np.float64]]) -> Force:
        """Steps 5 and 6 by ``controller.allocation`` (module docstring)."""
        params = self.params
        first = self.filters[0]
        fields = first.fields
        slack = params.teammate_fill_slack_steps
        own_field = fields.get(OWN_KEY, obs.x_m, obs.y_m)
        mate_fields = {m.robot_id: fields.get(m.robot_id, m.x_m, m.y_m, slack) for m in mates}
        fields.forget_except({OWN_KEY, *mate_fields})
        pick: list[int] = list(range(len(subsets)))  # the filters whose subsets pull this robot
        against: list[Teammate] = mates if params.allocation != "none" else []
        self.assigned_to = ""
        if params.allocation in ("assigned", "optimal") and mates:
            order = sorted([self.robot_id, *(m.robot_id for m in mates)], key=self._rank)
            cost = np.zeros((len(order), len(subsets)))
            for k, sub in enumerate(subsets):
                rows, cols = self.grid.cell_of(sub[:, 0], sub[:, 1])
                for r, rid in enumerate(order):
                    fld = own_field if rid == self.robot_id else mate_fields[rid]
                    d = fld.distance_m(rows, cols)
                    cost[r, k] = float(np.where(np.isfinite(d), d, UNREACHABLE_M).sum())
            if params.allocation == "assigned":
                got = greedy_assignment(cost)
            else:
                spread = [
                    math.exp(cloud_entropy_nats(f.particles, f.grid, f._entropy_scratch))
                    for f in self.filters
                ]
                got = optimal_assignment(cost, spread)
            me = order.index(self.robot_id)
            taken = set(got.values())
            left = [k for k in range(len(subsets)) if k not in taken]
            if me in got:
                k = got[me]
                self.assigned_to = self.target_ids[k]
                pick = [k, *left] if params.allocation == "optimal" else [k]
                same = {order[r] for r, t in got.items() if t == k and r != me}
                against = [m for m in mates if m.robot_id in same] if params.allocation == "optimal" else []
            else:
                free = {order[r] for r in range(len(order)) if r not in got}
                against = [m for m in mates if m.robot_id in free]
        sub_xy = np.concatenate([subsets[k] for k in pick])
        rows, cols = self.grid.cell_of(sub_xy[:, 0], sub_xy[:, 1])
        own_d = own_field.distance_m(rows, cols)
        dirs = own_field.directions(self.grid, obs.x_m, obs.y_m, rows, cols)
        if against:
            mate_d = np.stack([mate_fields[m.robot_id].distance_m(rows, cols) for m in against])
            prio = np.array([m.priority for m in against], dtype=np.float64)
            return coordinated_force(own_d, dirs, mate_d, prio, params.sigma_m, params.coordination_contrast)
        return single_robot_force(own_d, dirs, params.sigma_m)

    def _rank(self, robot_id: str) -> int:
        return self.team.index(robot_id) if robot_id in self.team else len(self.team)

    def _result(
        self,
        obs: Observation,
        steps: list[tuple[Brain, list[str], int, float, tuple[float, float] | None]],
        subsets: list[NDArray[np.float64]],
        force: Force,
        linear_mps: float,
        angular_radps: float,
    ) -> MultiStepResult:
        mode = self.params.comm_mode
        targets = []
        events: list[str] = []
        for tid, (f, evs, live, _, own), sub in zip(self.target_ids, steps, subsets, strict=True):
            targets.append(
                TargetStep(
                    target_id=tid,
                    cloud_xy=f.particles[:, :2].astype(np.float32),
                    own_xy=(float(own[0]), float(own[1])) if own is not None and mode != "none" else None,
                    subset_xy=sub.astype(np.float32) if mode == "particles" else None,
                    live=live,
                    events=tuple(evs),
                )
            )
            events += [f"{e} {tid}" for e in evs]
        pooled = np.concatenate([t.cloud_xy for t in targets])
        first = self.filters[0]
        metrics = Metrics(
            live_particles=sum(t.live for t in targets),
            ess=float(sum(s[3] for s in steps)),
            entropy_nats=cloud_entropy_nats(pooled.astype(np.float64), first.grid, first._entropy_scratch),
            seen_fraction=first.coverage.fraction,
            force_x=force.total_xy[0],
            force_y=force.total_xy[1],
        )
        share = ShareOut(float(obs.x_m), float(obs.y_m), float(obs.theta_rad), None, None)
        return MultiStepResult(
            linear_mps=float(linear_mps),
            angular_radps=float(angular_radps),
            share=share,
            cloud_xy=pooled,
            metrics=metrics,
            events=tuple(events),
            targets=tuple(targets),
            assigned_to=self.assigned_to,
        )


def _log_mean_exp(log_w: NDArray[np.float64]) -> float:
    m = float(np.max(log_w)) if log_w.size else -math.inf
    if not math.isfinite(m):
        return m
    return m + math.log(float(np.mean(np.exp(log_w - m))))


def _relabel(d: Detection, fiducial_id: int) -> Detection:
    return d if d.target_id == fiducial_id else dataclasses.replace(d, target_id=fiducial_id)


def _for_target(m: Teammate, k: int) -> Teammate:
    """Teammate ``m`` as filter ``k`` sees it: its observation of that target and that filter's subset."""
    obs, pts = m.targets[k] if k < len(m.targets) else (None, None)
    return dataclasses.replace(m, target_xy=obs, particles_xy=pts)
