"""The maps a run builds from a shipped config, for tests that rebuild a situation from a real run."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from fleet.config import load_config
from fleet.grid import Grid
from fleet.maps import free_space, load_map, planning_grid, resolve


def config_maps(config: Path) -> tuple[Grid, Grid, np.ndarray]:
    """(the simulator's map, the planning grid, the free space from the searchers' starts) of ``config``."""
    cfg = load_config(config)
    fine = resolve(load_map(cfg.map_path), cfg.map.exterior, cfg.map.unknown).grid
    plan = planning_grid(fine, cfg.map.cell_m, cfg.map.min_obstacle_px)
    free = free_space(plan, [(r.start.x_m, r.start.y_m) for r in cfg.robots if r.start is not None])
    return fine, plan, free
