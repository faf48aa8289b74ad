"""The config against its map: start poses in free space, room for random starts, a fair start.

:func:`check_against_map` loads the map a config names (``fleet.maps``, imported when called, so that
reading a config costs no map code) and checks every configured pose, the target's waypoints, that a
random start has ``sim.start_clearance_m`` of room (:func:`random_start_clearance_m`) and that the
target's fair start (``target.min_start_distance_m``) can be met. :func:`random_starts` names what the
simulator will place at random.
"""

from __future__ import annotations

import math
from typing import Any

from fleet.config.schema import FleetConfig, PoseConfig
from fleet.config.validate import Validator


def check_against_map(cfg: FleetConfig) -> None:
    """Load the map and check every configured pose, and that random starts fit; raises ConfigError."""
    from fleet.maps import KIND_WORDS, MapError, cell_kind_at, load_map, resolve

    v = Validator(cfg.source)
    path = cfg.map_path
    if not path.exists():
        v.fail(
            "map.path",
            f"map file {path} does not exist",
            "point map.path at a ROS map_server YAML (relative to the config file)",
        )
    try:
        info = load_map(path)
    except MapError as exc:
        v.fail("map.path", f"cannot load the map: {exc}", "fix the map file or choose another map")
    resolved = resolve(info, cfg.map.exterior, cfg.map.unknown)
    grid = resolved.grid
    if cfg.map.cell_m < grid.cell_m - 1e-9:
        v.fail(
            "map.cell_m",
            f"{cfg.map.cell_m:g} m is finer than the map's resolution {grid.cell_m:g} m",
            f"use map.cell_m >= {grid.cell_m:g}",
        )
    poses: list[tuple[str, PoseConfig]] = [
        (f"robots[{i}].start", r.start) for i, r in enumerate(cfg.roster or cfg.robots) if r.start is not None
    ]
    tname = "targets[{}]" if cfg.targets else "target"
    for i, t in enumerate(cfg.target_list):
        if t.start is not None and t.behaviour != "none":
            poses.append((f"{tname.format(i)}.start", t.start))
    for name, pose in poses:
        if not bool(grid.is_free_xy(pose.x_m, pose.y_m)):
            kind = cell_kind_at(resolved, pose.x_m, pose.y_m)
            where = f"({pose.x_m:.2f}, {pose.y_m:.2f})"
            if kind is None:
                problem = f"{where} is outside the map {cfg.map.path}"
            else:
                problem = f"{where} is {KIND_WORDS.get(kind, 'inside a wall')} of {cfg.map.path}"
                if kind == 2:
                    problem += " (map.unknown: blocked)"
                elif kind == 3:
                    problem += " (map.exterior: outside: free space connected to the image border)"
            v.fail(name, problem, "move it to free space")
    _check_random_starts(cfg, grid, v)
    _check_global_localization(cfg, grid, v)
    _check_fair_start(cfg, grid, v)
    _check_target_overlaps(cfg, v)
    for k, t in enumerate(cfg.target_list):
        for i, (x, y) in enumerate(t.waypoints):
            if not bool(grid.is_free_xy(x, y)):
                v.fail(
                    f"{tname.format(k)}.waypoints[{i}]",
                    f"({x:.2f}, {y:.2f}) is not in free space of {cfg.map.path}",
                    "move it to free space",
                )


def _check_target_overlaps(cfg: FleetConfig, v: Validator) -> None:
    """A configured target start on a searcher's or another target's (their bodies' circumscribed
    circles overlap): the simulator would refuse it, so it is one line here, before any process."""
    tname = "targets[{}]" if cfg.targets else "target"
    robot_r = cfg.sim.body.radius_m
    placed: list[tuple[str, float, float, float]] = [
        (f"robot {r.id}", r.start.x_m, r.start.y_m, robot_r)
        for r in (cfg.roster or cfg.robots)
        if r.start is not None
    ]
    for i, t in enumerate(cfg.target_list):
        if t.start is None or t.behaviour == "none":
            continue
        for who, x, y, rad in placed:
            if math.hypot(t.start.x_m - x, t.start.y_m - y) < rad + t.radius_m:
                v.fail(
                    f"{tname.format(i)}.start",
                    f"({t.start.x_m:.2f}, {t.start.y_m:.2f}) is on {who} (closer than their two radii)",
                    f"move it at least {rad + t.radius_m:.2f} m from {who}",
                )
        placed.append((f"target {t.id}", t.start.x_m, t.start.y_m, t.radius_m))


GLOBAL_M2_PER_PARTICLE = 0.5
"""A global MCL start (``controller.mcl_start: global``) needs a particle per this much free floor."""


def global_particles_needed(free_cells: int, cell_m: float) -> int:
    """The fewest localization particles a global start takes on ``free_cells`` free cells of ``cell_m``."""
    return math.ceil(free_cells * cell_m * cell_m / GLOBAL_M2_PER_PARTICLE)


def _check_global_localization(cfg: FleetConfig, grid: Any, v: Validator) -> None:
    """Fail on ``controller.mcl_particles`` when a global MCL start spreads them thinner than one per
    ``GLOBAL_M2_PER_PARTICLE`` of the map's free floor (at its native resolution)."""
    c = cfg.controller
    if c.localization != "mcl" or c.mcl_start != "global":
        return
    need = global_particles_needed(int((~grid.blocked).sum()), grid.cell_m)
    if c.mcl_particles < need:
        v.fail(
            "controller.mcl_particles",
            f"{c.mcl_particles} particles spread over the {need * GLOBAL_M2_PER_PARTICLE:.0f} m^2 of free floor of "
            f"{cfg.map.path} (mcl_start: global) is fewer than one per {GLOBAL_M2_PER_PARTICLE:g} m^2",
            f"use controller.mcl_particles >= {need}, or controller.mcl_start: known",
        )


def random_start_clearance_m(cfg: FleetConfig) -> float:
    """The clearance from walls a random start gets: ``sim.start_clearance_m``, but never less than the
    body's circumscribed radius (:attr:`BodyConfig.radius_m`), as the simulator places random starts."""
    return max(cfg.sim.start_clearance_m, cfg.sim.body.radius_m)


def random_starts(cfg: FleetConfig) -> list[str]:
    """The fields that start at random: each robot without ``start``, and a target without ``start``
    (unless its behaviour is ``none``: then there is no target). Every robot listed counts, also those
    ``sim.team_size`` leaves out: the simulator draws their starts too (the target's is judged against them)."""
    out = [f"robots[{i}]" for i, r in enumerate(cfg.roster or cfg.robots) if r.start is None]
    for i, t in enumerate(cfg.target_list):
        if t.start is None and t.behaviour != "none":
            out.append(f"targets[{i}]" if cfg.targets else "target")
    return out


def _check_random_starts(cfg: FleetConfig, grid: Any, v: Validator) -> None:
    """Fail on ``sim.start_clearance_m`` when something starts at random and no cell of the map (at its
    native resolution, the simulator's grid) has the clearance a random start needs."""
    from fleet.maps import start_cells, start_clearance

    who = random_starts(cfg)
    if not who:
        return
    clearance = random_start_clearance_m(cfg)
    if bool(start_cells(grid, clearance).any()):
        return
    room = start_clearance(grid)
    best = float(room[~grid.blocked].max()) if bool((~grid.blocked).any()) else 0.0
    best = math.floor(best * 100.0) / 100.0  # shown and suggested: a value that works
    named = who[:3] + ([f"{len(who) - 3} more"] if len(who) > 3 else [])
    starts = named[0] if len(named) == 1 else ", ".join(named[:-1]) + " and " + named[-1]
    give = f"give {starts} a 'start:' pose in free space"
    radius = cfg.sim.body.radius_m
    if clearance > cfg.sim.start_clearance_m:
        problem = (
            f"no free cell of {cfg.map.path} has {clearance:.2f} m clearance (the body's radius) "
            f"for the random start of {starts}; the most is {best:g} m"
        )
        fix = give
    else:
        problem = (
            f"no free cell of {cfg.map.path} has {clearance:g} m clearance for the random start of "
            f"{starts}; the most is {best:g} m"
        )
        fix = f"lower sim.start_clearance_m to {best:g} or less, or {give}" if best >= radius else give
    v.fail("sim.start_clearance_m", problem, fix)


def _check_fair_start(cfg: FleetConfig, grid: Any, v: Validator) -> None:
    """Fail on ``target.min_start_distance_m`` when the target starts at random, every robot listed has a
    fixed start, and no random-start cell (in the first robot's region) is that far by map distance from
    all of them: the simulator's fair start (``simserver.starts``) would find none. Whether a start is
    in a searcher's view is left to the simulator's own draw."""
    from fleet.grid import flood_fill, reachable
    from fleet.maps import start_cells

    t = cfg.target
    roster = cfg.roster or cfg.robots
    if t.min_start_distance_m <= 0 or t.start is not None or t.behaviour == "none":
        return
    if any(r.start is None for r in roster) or not roster:
        return
    ok = start_cells(grid, random_start_clearance_m(cfg))
    cells = [grid.cell_of(r.start.x_m, r.start.y_m) for r in roster if r.start is not None]
    r0, c0 = (int(cells[0][0]), int(cells[0][1]))
    if not ok[r0, c0]:
        return  # the simulator then draws in the largest region; it reports there
    ok &= reachable(~ok, [(r0, c0)])
    for r, c in cells:
        fill = flood_fill(grid.blocked, (int(r), int(c)))
        ok &= (fill < 0) | (fill * grid.cell_m >= t.min_start_distance_m - 1e-9)
    if not ok.any():
        v.fail(
            "target.min_start_distance_m",
            f"no free cell of {cfg.map.path} with room for the target's random start is "
            f"{t.min_start_distance_m:g} m of map distance from every robot's start",
            "lower target.min_start_distance_m or move the robots' starts",
        )
