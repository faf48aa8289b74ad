"""Fair target starts (simserver.starts) and team sizes: the same trial in every team (paper 5.3, 5.4)."""

from __future__ import annotations

import functools
import math
from pathlib import Path

import numpy as np
import pytest
from conftest import CONFIGS

from fleet.config import ConfigError, load_config
from fleet.grid import Grid, flood_fill
from fleet.maps import load_map
from fleet.seeds import RngPurpose, rng_for
from simserver.build import build_world
from simserver.params import BodyParams, FiducialParams
from simserver.starts import fair_target_start, far_cells
from simserver.world import World

SEEDS = range(1, 21)
B2 = CONFIGS / "b2_tasc.yaml"
B1 = CONFIGS / "b1_office.yaml"


@functools.cache
def grid_of(map_path: Path) -> Grid:
    """The map's grid, read once for every world built on it (the worlds copy what they change)."""
    return load_map(map_path).grid


def world_of(path, *sets: str) -> tuple[World, object]:
    """The simulator's world for the config with ``sets``; the config is not checked against its map,
    which the shipped configs pass (``tests/test_config.py``) and which is not what is tested here."""
    cfg = load_config(path, list(sets), check_map=False)
    grid = grid_of(cfg.map_path)
    seed = cfg.sim.seed
    return build_world(
        cfg, grid, rng_for(seed, RngPurpose.SIM_WORLD), rng_for(seed, RngPurpose.SIM_STARTS)
    ), cfg


def map_distance_m(grid, a_xy, b_xy) -> float:
    ra, ca = grid.cell_of(*a_xy)
    rb, cb = grid.cell_of(*b_xy)
    d = int(flood_fill(grid.blocked, (int(ra), int(ca)))[int(rb), int(cb)])
    return math.inf if d < 0 else d * grid.cell_m


@pytest.mark.parametrize("path", [B1, B2])
def test_a_fair_start_is_out_of_view_and_far_from_every_roster_robot(path):
    """Over 20 seeds, team size 1: the first frames have no fiducials (judged against the whole roster,
    so none in any team size) and every roster robot is at least 8 m away by map distance."""
    for seed in SEEDS:
        for team in (1, 0):
            world, cfg = world_of(
                path, f"sim.seed={seed}", "target.min_start_distance_m=8", f"sim.team_size={team}"
            )
            assert all(not s.fiducials for s in world.sense()), (seed, team)
            _, target = world.truth()
            assert target is not None
            for r in cfg.roster:
                assert r.start is not None
                d = map_distance_m(world.grid, (r.start.x_m, r.start.y_m), (target.x_m, target.y_m))
                assert d >= 8.0 - 1e-9, (seed, r.id, d)


def test_the_target_start_and_goals_are_the_same_in_every_team_size():
    """Trial i: the same target start and the same wander goals with 1, 2, 3 and 4 robots (B2's map).
    The target is moved alone (the robots' bodies are not in its way over these ticks: checked)."""
    for seed in (1, 2, 3):
        runs = []
        for k in (1, 2, 3, 4):
            world, _cfg = world_of(
                B2, f"sim.seed={seed}", "target.min_start_distance_m=8", f"sim.team_size={k}"
            )
            assert len(world.robot_ids) == k
            track = []
            goals = []
            for _ in range(600):  # 60 s: two wander goals at the 30 s interval
                world.sense()
                world.step({})
                _, t = world.truth()
                assert t is not None
                track.append((t.x_m, t.y_m, t.theta_rad))
                status = world.target_status()
                assert status is not None and not status.stalled
                goals.append(status.goal_xy)
            runs.append((track, goals))
        for track, goals in runs[1:]:
            assert track == runs[0][0] and goals == runs[0][1], seed
        assert len({g for g in runs[0][1]}) >= 2


def test_a_fair_start_is_its_own_stream_and_changes_nothing_else():
    """The fair start draws from RngPurpose.SIM_TARGET_START: same seed, same start; without
    min_start_distance_m the start is the old draw from the starts stream (existing configs unchanged)."""
    a, _ = world_of(B2, "target.min_start_distance_m=8")
    b, _ = world_of(B2, "target.min_start_distance_m=8", "sim.team_size=2")
    assert a.truth()[1] == b.truth()[1]
    old, _ = world_of(B2)
    again, _ = world_of(B2, "sim.team_size=4")
    assert old.truth()[1] == again.truth()[1] != a.truth()[1]


def test_random_robot_starts_do_not_depend_on_team_size(tmp_path):
    """Robots without a start: every roster robot draws one, so robot r1 starts in the same place alone."""
    p = tmp_path / "c.yaml"
    p.write_text(
        f"map: {{path: {CONFIGS / 'maps' / 'b1_office.yaml'}}}\nrobots: [{{id: a}}, {{id: b}}, {{id: c}}]\n"
    )
    full, _ = world_of(p, "target.min_start_distance_m=5")
    one, _ = world_of(p, "target.min_start_distance_m=5", "sim.team_size=1")
    assert one.robot_ids == ("a",)
    assert one.truth()[0]["a"] == full.truth()[0]["a"]
    assert one.truth()[1] == full.truth()[1]


def test_no_fair_start_is_a_clear_error():
    """An impossible distance: a one-line config error before anything runs, and a ValueError from the
    simulator's own draw."""
    with pytest.raises(ConfigError) as info:
        load_config(B1, ["target.min_start_distance_m=500"])
    line = str(info.value)
    assert "\n" not in line and "target.min_start_distance_m" in line and "500 m of map distance" in line
    cfg = load_config(B1, ["target.min_start_distance_m=500"], check_map=False)
    grid = load_map(cfg.map_path).grid
    with pytest.raises(ValueError, match="500 m of map distance"):
        build_world(cfg, grid, rng_for(1, RngPurpose.SIM_WORLD), rng_for(1, RngPurpose.SIM_STARTS))


def test_a_start_always_in_view_gives_up_after_n_draws():
    """An open square with a searcher at its centre seeing all round: every start is in view."""
    blocked = np.zeros((60, 60), dtype=bool)
    blocked[0, :] = blocked[-1, :] = blocked[:, 0] = blocked[:, -1] = True
    grid = Grid(blocked, 0.1, 0.0, 0.0)
    fid = FiducialParams(range_max_m=20.0, fov_deg=360.0)
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match="in 50 draws"):
        fair_target_start(grid, [(3.0, 3.0, 0.0)], 0.5, 1.0, BodyParams(), 0.2, fid, rng, draws=50)
    assert far_cells(grid, [(3.0, 3.0)], 1.0).sum() < (~blocked).sum()
