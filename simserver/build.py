"""The simulated world of a config: where the config meets the simulator's parameters.

:func:`build_world` turns a :class:`fleet.config.FleetConfig` and its map into a
:class:`simserver.world.World`: the robots' and the target's start poses (configured, or drawn from
their seed streams in reachable free space, the target's fairly when ``target.min_start_distance_m``
asks), and the bodies and sensors of :class:`simserver.params.SimParams`. The simulator process builds
its world here, and so does ``fleet map``'s picture of the starts, so both place them alike.
"""

from __future__ import annotations

import numpy as np

from fleet.config import FleetConfig, PoseConfig
from fleet.grid import Grid
from fleet.maps import ResolvedMap, load_map, resolve
from fleet.seeds import RngPurpose, rng_for
from simserver.params import SimParams, TargetParams
from simserver.starts import fair_target_start
from simserver.world import Pose, World, random_poses, warm_up


def _pose(p: PoseConfig) -> Pose:
    return Pose(p.x_m, p.y_m, p.theta_rad)


def build_world(
    cfg: FleetConfig,
    grid: Grid,
    rng_world: np.random.Generator,
    rng_starts: np.random.Generator,
    rng_target_start: np.random.Generator | None = None,
) -> World:
    """The simulated world of a config (the one place the config meets the simulator's parameters).

    Robots and a target without a configured start get random poses in reachable free space, never
    overlapping each other (``sim.start_clearance_m`` from walls), drawn from their own seed stream
    (``rng_starts``). Every robot of ``cfg.roster`` draws its start; ``sim.team_size`` then keeps the
    first k (so a robot starts in the same place in every team size).

    The target's random start: with ``target.min_start_distance_m`` > 0 a fair start
    (:mod:`simserver.starts`: out of every roster robot's view and at least that far by map distance,
    the paper's sections 5.3 and 5.4) from a stream of its own (``rng_target_start``, default the
    seed's ``RngPurpose.SIM_TARGET_START``), so it depends on the seed and the roster's starts only;
    otherwise the next draw of ``rng_starts`` after the robots'. The target's wander goals come from a
    child of ``rng_world`` (:class:`simserver.world.World`), independent of the number of robots.
    """
    tgt = cfg.target
    sp = SimParams.from_config(cfg)
    body, laser, fiducial, target = sp.body, sp.laser, sp.fiducial, sp.target
    clearance = max(cfg.sim.start_clearance_m, body.radius_m)
    # every robot listed draws its start, also those sim.team_size leaves out: robot i starts in the same
    # place in every team size, and the target's start is judged against all of them (paper 5.4)
    roster = cfg.roster or cfg.robots
    fixed = [_pose(r.start) for r in roster if r.start is not None]
    missing = [r.id for r in roster if r.start is None]
    drawn = (
        iter(random_poses(grid, None, len(missing), clearance, rng_starts, avoid=fixed))
        if missing
        else iter(())
    )
    starts = [(r.id, _pose(r.start) if r.start is not None else next(drawn)) for r in roster]
    robots = starts[: len(cfg.robots)]
    target_start: Pose | None = None
    if tgt.behaviour != "none":
        if tgt.start is not None:
            target_start = _pose(tgt.start)
        elif tgt.min_start_distance_m > 0:
            if rng_target_start is None:
                rng_target_start = rng_for(cfg.sim.seed, RngPurpose.SIM_TARGET_START)
            target_start = Pose(
                *fair_target_start(
                    grid,
                    [(p.x_m, p.y_m, p.theta_rad) for _, p in starts],
                    clearance,
                    tgt.min_start_distance_m,
                    body,
                    target.radius_m,
                    fiducial,
                    rng_target_start,
                )
            )
        else:
            target_start = random_poses(grid, None, 1, clearance, rng_starts, avoid=[p for _, p in starts])[0]
    extra: list[tuple[TargetParams, Pose]] = []
    placed = [p for _, p in starts] + ([target_start] if target_start is not None else [])
    for t in cfg.target_list[1:] if cfg.multi_target else ():
        # several intruders (paper 6.7): each further target after the first, by the same rules, its
        # random start drawn after the first's from the same stream and clear of every body placed so far
        if t.start is not None:
            pose = _pose(t.start)
        elif t.min_start_distance_m > 0:
            stream = rng_target_start or rng_for(cfg.sim.seed, RngPurpose.SIM_TARGET_START)
            rng_target_start = stream
            pose = Pose(
                *fair_target_start(
                    grid,
                    [(p.x_m, p.y_m, p.theta_rad) for p in placed],
                    clearance,
                    t.min_start_distance_m,
                    body,
                    t.radius_m,
                    fiducial,
                    stream,
                )
            )
        else:
            pose = random_poses(grid, None, 1, clearance, rng_starts, avoid=placed)[0]
        placed.append(pose)
        extra.append((TargetParams.from_config(t), pose))
    return World(
        grid,
        robots,
        target_start,
        body,
        laser,
        fiducial,
        target,
        cfg.sim.dt_s,
        rng_world,
        extra_targets=extra,
    )


def world_of(cfg: FleetConfig) -> tuple[ResolvedMap, World]:
    """The run's map as the simulator resolves it, and its world (:func:`build_world`)."""
    info = resolve(load_map(cfg.map_path), cfg.map.exterior, cfg.map.unknown)
    rngs = rng_for(cfg.sim.seed, RngPurpose.SIM_WORLD), rng_for(cfg.sim.seed, RngPurpose.SIM_STARTS)
    return info, build_world(cfg, info.grid, *rngs)


def warm_for(cfg: FleetConfig) -> None:
    """Load (or compile) the kernels a simulator of ``cfg`` calls, by the warm-up it runs
    (:func:`simserver.world.warm_up`): a standing fork server (``fleet.tools.run.spawner``) runs it
    once, and every simulator it forks finds them loaded."""
    warm_up(world_of(cfg)[1])
