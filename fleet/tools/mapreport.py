"""``fleet check``'s map report and ``fleet map CONFIG --png OUT``: the map as the fleet sees it.

The picture is the planning grid (``map.cell_m``, with ``map.exterior``, ``map.unknown`` and
``map.min_obstacle_px`` applied) as the searchers plan on it: free cells white, walls black, unknown
cells grey, the outside (``map.exterior: outside``) light blue, and the starts the simulator gives
(configured or drawn at random from the run seed, as ``fleet run`` draws them): searchers as green
discs with a heading tick, the target red.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from fleet.config import ConfigError, FleetConfig, random_start_clearance_m
from fleet.maps import (
    CELL_FREE,
    CELL_OUTSIDE,
    CELL_UNKNOWN,
    CELL_WALL,
    MapReport,
    ResolvedMap,
    load_map,
    map_report,
    planning_kinds,
    resolve,
)

COLOURS = {
    CELL_FREE: (255, 255, 255),
    CELL_WALL: (0, 0, 0),
    CELL_UNKNOWN: (150, 150, 150),
    CELL_OUTSIDE: (190, 215, 240),
}
ROBOT_COLOUR = (0, 150, 60)
TARGET_COLOUR = (210, 30, 30)


def resolved_map(cfg: FleetConfig) -> ResolvedMap:
    """The config's map with ``map.exterior`` and ``map.unknown`` applied (the simulator's grid)."""
    return resolve(load_map(cfg.map_path), cfg.map.exterior, cfg.map.unknown)


def report(cfg: FleetConfig) -> MapReport:
    """The map report of a validated config: reachable from its configured starts (else the largest
    free component, where random starts go), random starts with the clearance they get."""
    seeds = [(r.start.x_m, r.start.y_m) for r in cfg.robots if r.start is not None]
    return map_report(resolved_map(cfg), seeds, random_start_clearance_m(cfg))


def starts(
    cfg: FleetConfig, resolved: ResolvedMap
) -> tuple[list[tuple[str, float, float, float]], tuple[float, float, float] | None]:
    """The start poses a run of this config gets: the robots' (id, x, y, theta) and the target's."""
    from fleet.seeds import RngPurpose, rng_for
    from simserver.build import build_world

    world = build_world(
        cfg,
        resolved.grid,
        rng_for(cfg.sim.seed, RngPurpose.SIM_WORLD),
        rng_for(cfg.sim.seed, RngPurpose.SIM_STARTS),
    )
    robots, target = world.truth()
    out = [(rid, p.x_m, p.y_m, p.theta_rad) for rid, p in robots.items()]
    return out, (target.x_m, target.y_m, target.theta_rad) if target is not None else None


def check_starts(cfg: FleetConfig) -> None:
    """The starts as the simulator places them, with the simulator's own footprint test: a body that
    overlaps a wall, leaves the map or overlaps another body is a :class:`ConfigError` naming the
    config file and the start's field, before any process of a run starts."""
    from simserver.world import StartError

    try:
        starts(cfg, resolved_map(cfg))
    except StartError as exc:
        field = f"robots[{exc.body}].start" if exc.body < len(cfg.robots) else "target.start"
        raise ConfigError(
            cfg.source, field, str(exc), "move it until the whole body is in free space, clear of the others"
        ) from None


def draw_png(cfg: FleetConfig, out: str | Path, px_per_cell: int = 4) -> Path:
    """Write the planning grid with the starts to ``out`` (PNG); returns the path."""
    resolved = resolved_map(cfg)
    grid, kinds = planning_kinds(resolved, cfg.map.cell_m, cfg.map.min_obstacle_px)
    rgb = np.zeros((*kinds.shape, 3), dtype=np.uint8)
    for kind, colour in COLOURS.items():
        rgb[kinds == kind] = colour
    rgb = np.flipud(rgb).repeat(px_per_cell, axis=0).repeat(px_per_cell, axis=1)  # image row 0 = top
    img = Image.fromarray(np.ascontiguousarray(rgb), "RGB")
    draw = ImageDraw.Draw(img)
    height = img.height
    scale = px_per_cell / grid.cell_m

    def to_px(x_m: float, y_m: float) -> tuple[float, float]:
        return (x_m - grid.origin_x_m) * scale, height - (y_m - grid.origin_y_m) * scale

    robots, target = starts(cfg, resolved)
    poses = [(x, y, th, ROBOT_COLOUR) for _, x, y, th in robots]
    if target is not None:
        poses.append((*target, TARGET_COLOUR))
    r_px = max(3.0, 0.25 * scale)
    for x, y, th, colour in poses:
        cx, cy = to_px(x, y)
        draw.ellipse([cx - r_px, cy - r_px, cx + r_px, cy + r_px], fill=colour)
        draw.line([cx, cy, cx + 2 * r_px * math.cos(th), cy - 2 * r_px * math.sin(th)], fill=colour, width=2)
    path = Path(out)
    img.save(path)
    return path
