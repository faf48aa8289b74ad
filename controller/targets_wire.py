"""The controller's side of several intruders on the wire (paper section 6.7, ``controller.multi``).

What ``controller.node`` needs for a run with ``targets:``, kept out of the node's loop: which brain a
robot runs (:func:`make_brain`: :class:`controller.brain.Brain` for one target, exactly as ever, else
:class:`controller.multi.MultiBrain`), the per-target parts of its share and cloud messages, and the
teammates' per-target shares read back and checked. With one target every function here returns what
leaves the messages as they always were (empty repeated fields are not on the wire).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from controller.brain import Brain, SensorGeometry, StepResult
from controller.multi import MultiBrain, MultiStepResult
from controller.params import BrainParams
from fleet import wire
from fleet.config import FleetConfig
from fleet.density import DensityGrid
from fleet.grid import Grid
from fleet.proto import fleet_pb2 as pb
from fleet.seeds import RngPurpose, rng_for

__all__ = ["MultiBrain", "make_brain"]


def make_brain(
    cfg: FleetConfig,
    robot_id: str,
    grid: Grid,
    free: NDArray[np.bool_],
    params: BrainParams,
    sensors: SensorGeometry,
    sight_grid: Grid | None,
) -> Brain | MultiBrain:
    """The brain of ``robot_id``: one filter for one target (today's ``Brain``), one per target else;
    its draws from the robot's controller stream of the run's seed, as ever."""
    rng = rng_for(cfg.sim.seed, RngPurpose.CONTROLLER, cfg.robot_ids.index(robot_id))
    if not cfg.multi_target:
        return Brain(grid, free, params, sensors, rng, sight_grid=sight_grid)
    targets = [(t.id, t.fiducial_id) for t in cfg.target_list]
    team = [r.id for r in cfg.robots]
    return MultiBrain(grid, free, params, sensors, rng, sight_grid, targets, team, robot_id)


def share_targets(
    result: StepResult,
) -> list[tuple[str, tuple[float, float] | None, NDArray[np.float32] | None]]:
    """The per-target entries of this robot's share (``Share.targets``): none for one target."""
    if not isinstance(result, MultiStepResult):
        return []
    return [(t.target_id, t.own_xy, t.subset_xy) for t in result.targets]


def cloud_targets(
    result: StepResult, view_tick: bool, density: DensityGrid | None, cap: int
) -> list[wire.TargetCloudOut]:
    """Each filter's part of the cloud message (``Cloud.targets``): at most ``cap`` evenly spaced points
    and its density on view ticks, its live count, mean and events every tick; none for one target."""
    if not isinstance(result, MultiStepResult):
        return []
    out = []
    for t in result.targets:
        pts = t.cloud_xy
        everything = pts.astype(np.float64)
        mean = (float(everything[:, 0].mean()), float(everything[:, 1].mean())) if len(pts) else (0.0, 0.0)
        dens = (density, density.count(everything)) if view_tick and density else None
        keep = cap if view_tick else 0
        if len(pts) > keep:
            pts = pts[np.linspace(0, len(pts) - 1, keep).astype(np.int64)] if keep else pts[:0]
        out.append(wire.TargetCloudOut(t.target_id, pts, dens, t.live, mean, t.events))
    return out


def mate_targets(
    share: pb.Share, target_ids: Sequence[str]
) -> tuple[tuple[tuple[float, float] | None, NDArray[np.float64] | None], ...]:
    """A teammate's per-target shares in the config's target order (a target it sent nothing for: no
    observation, no subset); empty for one target."""
    if len(target_ids) < 2:
        return ()
    by_id = {t.target_id: t for t in share.targets}
    out: list[tuple[tuple[float, float] | None, NDArray[np.float64] | None]] = []
    for tid in target_ids:
        t = by_id.get(tid)
        if t is None:
            out.append((None, None))
            continue
        pts = wire.unpack_xy(t.particles_xy_m).astype(np.float64) if t.particles_xy_m else None
        out.append(((t.x_m, t.y_m) if t.seen else None, pts))
    return tuple(out)


def check_share_targets(share: pb.Share, target_ids: Sequence[str]) -> None:
    """Raise ``wire.WireError`` for a share whose per-target part does not hold together: a target id of
    no target of the run, one given twice, an observation that is not finite, an odd subset."""
    seen: set[str] = set()
    for t in share.targets:
        if t.target_id not in target_ids or t.target_id in seen:
            raise wire.WireError(f"share names target {t.target_id!r} (unknown or twice)")
        seen.add(t.target_id)
        if t.seen and not (math.isfinite(t.x_m) and math.isfinite(t.y_m)):
            raise wire.WireError(f"target {t.target_id} position is not finite")
        if len(t.particles_xy_m) % 2:
            raise wire.WireError(f"target {t.target_id} particles have an odd number of coordinates")
