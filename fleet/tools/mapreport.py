"""``fleet check``'s map report and ``fleet map CONFIG --png OUT``: the map as the fleet sees it.

The picture is the planning grid (``map.cell_m``, with ``map.exterior``, ``map.unknown`` and
``map.min_obstacle_px`` applied) as the searchers plan on it: free cells white, walls black, unknown
cells grey, the outside (``map.exterior: outside``) light blue, and the starts the simulator gives
(configured or drawn at random from the run seed, as ``fleet run`` draws them): each searcher a disc
in its viewer colour (:data:`fleet.tools.observe.views.ROBOT_COLORS`) with a heading tick and its id,
the target red. A strip under the map holds a scale bar (a fifth of the width, rounded) and a legend
of the cell kinds the map has, the robots and the target.

``python -m fleet.tools.mapreport CONFIG [--set PATH=VALUE ...]`` loads a config as ``fleet run``
does, checking it against its map, and places its starts (:func:`check_starts`), as a process: exit
0, or exit 2 with the one line of what cannot run. ``fleet run`` has it forked from the run's fork server
(:mod:`fleet.tools.run.spawner`), which has the simulator's modules and numba loaded already, so that
the launcher itself never imports numba.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw, ImageFont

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
from fleet.tools.observe.view2d import scale_bar_m
from fleet.tools.observe.views import TARGET_COLOR, robot_color

COLOURS = {
    CELL_FREE: (255, 255, 255),
    CELL_WALL: (0, 0, 0),
    CELL_UNKNOWN: (150, 150, 150),
    CELL_OUTSIDE: (190, 215, 240),
}
NAMES = {CELL_FREE: "free", CELL_WALL: "wall", CELL_UNKNOWN: "unknown", CELL_OUTSIDE: "outside"}
INK = (20, 20, 20)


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
    """Write the planning grid with the starts, a scale bar and a legend to ``out`` (PNG); returns the path."""
    resolved = resolved_map(cfg)
    grid, kinds = planning_kinds(resolved, cfg.map.cell_m, cfg.map.min_obstacle_px)
    rgb = np.zeros((*kinds.shape, 3), dtype=np.uint8)
    for kind, colour in COLOURS.items():
        rgb[kinds == kind] = colour
    rgb = np.flipud(rgb).repeat(px_per_cell, axis=0).repeat(px_per_cell, axis=1)  # image row 0 = top
    width_m = grid.cols * grid.cell_m
    scale = px_per_cell / grid.cell_m
    size = max(12, 4 * px_per_cell)
    font = ImageFont.load_default(size=size)
    line = int(size * 1.6)
    swatch, gap = line // 2, 6
    robots, target = starts(cfg, resolved)
    present = set(np.unique(kinds).tolist()) | {CELL_FREE, CELL_WALL}
    order = (CELL_FREE, CELL_WALL, CELL_UNKNOWN, CELL_OUTSIDE)
    entries = [("square", COLOURS[k], NAMES[k]) for k in order if k in present]
    entries += [("disc", robot_color(cfg.robot_ids, rid), f"{rid} start") for rid, *_ in robots]
    if target is not None:
        entries.append(("disc", TARGET_COLOR, "target start"))
    # the strip under the map: a scale bar, then the legend in as many rows as the width takes
    bar_m = scale_bar_m(width_m)
    map_h, width = rgb.shape[0], max(rgb.shape[1], 12 * line)
    left = int(max(bar_m * scale, 3 * line) + 1.5 * line)
    measure = ImageDraw.Draw(Image.new("RGB", (1, 1)))
    spots, x, row = [], left, 0
    for entry in entries:
        w = swatch + gap + int(measure.textlength(entry[2], font=font)) + line
        if x + w > width and x > left:
            x, row = left, row + 1
        spots.append((entry, x, row))
        x += w
    img = Image.new("RGB", (width, map_h + (row + 2) * line), (255, 255, 255))
    img.paste(Image.fromarray(np.ascontiguousarray(rgb), "RGB"), (0, 0))
    draw = ImageDraw.Draw(img)

    def to_px(x_m: float, y_m: float) -> tuple[float, float]:
        return (x_m - grid.origin_x_m) * scale, map_h - (y_m - grid.origin_y_m) * scale

    r_px = max(4.0, 0.3 * scale)
    poses = [(x, y, th, robot_color(cfg.robot_ids, rid), rid) for rid, x, y, th in robots]
    if target is not None:
        poses.append((*target, TARGET_COLOR, ""))
    for x_m, y_m, th, colour, label in poses:
        cx, cy = to_px(x_m, y_m)
        draw.ellipse([cx - r_px, cy - r_px, cx + r_px, cy + r_px], fill=colour, outline=INK)
        tip = (cx + 2.2 * r_px * math.cos(th), cy - 2.2 * r_px * math.sin(th))
        draw.line([cx, cy, *tip], fill=colour, width=max(2, int(r_px / 3)))
        if label:  # the id beside the disc, outlined in white so that it reads on walls and free space
            draw.text(
                (cx + 1.3 * r_px, cy - 1.3 * r_px), label, fill=INK, font=font, anchor="ld",
                stroke_width=2, stroke_fill=(255, 255, 255),
            )  # fmt: skip
    y0 = map_h + line // 2
    draw.rectangle([line // 2, y0, line // 2 + bar_m * scale, y0 + line // 4], fill=INK)
    draw.text((line // 2, y0 + line // 3), f"{bar_m:g} m", fill=INK, font=font, anchor="la")
    for (shape, colour, text), x, row in spots:
        top = y0 + row * line
        box = [x, top, x + swatch, top + swatch]
        (draw.rectangle if shape == "square" else draw.ellipse)(box, fill=colour, outline=INK)
        draw.text((x + swatch + gap, top + swatch // 2), text, fill=INK, font=font, anchor="lm")
    path = Path(out)
    img.save(path)
    return path


def main(argv: Sequence[str] | None = None) -> int:
    """The check as a process (the module docstring); its exit code."""
    from fleet.config import load_config
    from fleet.proc import EXIT_CONFIG, EXIT_OK

    parser = argparse.ArgumentParser(
        prog="python -m fleet.tools.mapreport",
        description="Check a config against its map and its starts as the simulator places them "
        "(fleet run does, before its processes start)",
    )
    parser.add_argument("config", help="the config file")
    parser.add_argument("--set", action="append", default=[], metavar="PATH=VALUE", help="an override")
    args = parser.parse_args(argv)
    try:
        check_starts(load_config(args.config, args.set))
    except ConfigError as exc:
        print(exc, file=sys.stderr)
        return EXIT_CONFIG
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
