"""Maps as users bring them (issue 11, item 1): the map report, map.exterior, map.unknown,
map.min_obstacle_px, walls versus unknown cells in errors, and ``fleet map --png``."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from controller.resample import uniform_particles
from fleet.config import ConfigError, load_config
from fleet.maps import (
    CELL_OUTSIDE,
    CELL_UNKNOWN,
    CELL_WALL,
    MapError,
    despeckle,
    free_space,
    load_map,
    map_report,
    planning_grid,
    planning_kinds,
    resolve,
)
from fleet.tools.cli import main
from fleet.tools.mapreport import draw_png, report, resolved_map, starts


def write_config(tmp_path: Path, map_path: Path, map_extra: str = "", robots: str = "") -> Path:
    robots = robots or "  - id: r1\n  - id: r2\n  - id: r3\n"
    cfg = tmp_path / "fleet.yaml"
    cfg.write_text(
        f"map:\n  path: {map_path}\n  cell_m: 0.15\n{map_extra}"
        f"sim:\n  seed: 3\n  duration_s: 10\nrobots:\n{robots}target:\n  behaviour: wander\n",
        encoding="utf-8",
    )
    return cfg


def test_hospital_warns_that_its_exterior_counts_as_free(shared_maps):
    rep = map_report(resolve(load_map(shared_maps / "hospital_section.yaml")), [], 0.5)
    assert rep.border_free > 0
    assert any("exterior" in w and "map.exterior: outside" in w for w in rep.warnings)
    text = "\n".join(rep.lines())
    assert "40.15 x 16.38 m" in text and "1086 x 443 cells" in text and "unknown 0.0 %" in text
    # with the exterior taken as outside the warning goes and the outside is reported apart from walls
    out = map_report(resolve(load_map(shared_maps / "hospital_section.yaml"), "outside"), [], 0.5)
    assert not out.warnings
    assert out.shares["outside"] > 0.1 and out.shares["wall"] == pytest.approx(rep.shares["wall"])
    assert out.reachable_m2 == pytest.approx(rep.reachable_m2)  # the building itself is untouched


def test_exterior_outside_keeps_starts_and_particles_inside(shared_maps, tmp_path):
    path = shared_maps / "hospital_section.yaml"
    resolved = resolve(load_map(path), "outside")
    outside = resolved.kind == CELL_OUTSIDE
    for seed in range(6):
        cfg = load_config(write_config(tmp_path, path, "  exterior: outside\n"), [f"sim.seed={seed}"])
        robots, target = starts(cfg, resolved_map(cfg))
        assert target is not None
        for _, x, y, _ in [*robots, ("target", *target)]:
            row, col = resolved.grid.cell_of(x, y)
            assert not outside[int(row), int(col)] and not resolved.grid.blocked[int(row), int(col)]
        # the searcher's particles: uniform over the free space connected to its start, on the planning grid
        grid = planning_grid(resolved.grid, 0.15)
        free = free_space(grid, [(robots[0][1], robots[0][2])])
        rows, cols = np.nonzero(free)
        xy = uniform_particles(rows, cols, 0.15, 0.0, 0.0, 4000, np.random.default_rng(seed), None)
        r, c = resolved.grid.cell_of(xy[:, 0], xy[:, 1])
        assert not outside[r, c].any()
    # as drawn, the exterior is free space: a start or a particle could be out there
    plain = load_map(path).grid
    assert not plain.blocked[outside].any() and resolved.grid.blocked[outside].all()
    x, y = plain.center_of(*np.argwhere(outside)[0])
    assert free_space(plain, [(float(x), float(y))]).sum() > 1000


def speckled_map(tmp_path: Path) -> Path:
    """Two 4 x 3 m rooms joined by a door, 0.05 m pixels, white around them, single-pixel speckle."""
    px = 0.05
    img = np.full((100, 200), 255, dtype=np.uint8)  # 10 x 5 m, image row 0 = top
    img[10:12, 10:190] = img[88:90, 10:190] = 0  # top and bottom walls
    img[10:90, 10:12] = img[10:90, 188:190] = 0  # left and right
    img[10:90, 99:101] = 0  # the wall between the rooms
    img[45:55, 99:101] = 255  # its door, 0.5 m
    rng = np.random.default_rng(0)
    ys, xs = rng.integers(13, 87, 30), rng.integers(13, 186, 30)
    img[ys, xs] = 0  # speckle: single dark pixels in the rooms
    img[60:64, 30:34] = 0  # a real obstacle, 16 pixels
    Image.fromarray(img, "L").save(tmp_path / "rooms.png")
    (tmp_path / "rooms.yaml").write_text(
        f"image: rooms.png\nresolution: {px}\norigin: [0.0, 0.0, 0.0]\n", encoding="utf-8"
    )
    return tmp_path / "rooms.yaml"


def test_a_speckled_map_still_has_starts_in_its_rooms(tmp_path):
    path = speckled_map(tmp_path)
    cfg = load_config(write_config(tmp_path, path, "  exterior: outside\n  min_obstacle_px: 4\n"))
    rep = report(cfg)
    assert rep.start_m2 > 0.5
    robots, target = starts(cfg, resolved_map(cfg))
    assert target is not None
    for _, x, y, _ in [*robots, ("target", *target)]:
        assert 0.6 < x < 9.4 and 0.6 < y < 4.4  # inside the rooms, not in the white around them
    # the planning grid drops the speckle (each would block a 15 cm cell) but keeps the real obstacle
    info = load_map(path)
    raw = planning_grid(resolve(info, "outside").grid, 0.15)
    clean = planning_grid(resolve(info, "outside").grid, 0.15, 4)
    inside = (slice(5, 28), slice(5, 62))  # the rooms' inner cells
    assert raw.blocked[inside].sum() > clean.blocked[inside].sum() + 20
    assert not clean.is_free_xy(1.6, 1.9)  # the 20 cm obstacle
    kept = despeckle(info.occupied, 4)
    assert kept.sum() < info.occupied.sum() and kept[36:40, 30:34].all()


def test_unknown_cells_and_walls_are_told_apart(tmp_path):
    img = np.full((60, 60), 255, dtype=np.uint8)
    img[0:2, :] = img[-2:, :] = img[:, 0:2] = img[:, -2:] = 0
    img[20:40, 20:40] = 128  # an unknown patch (occupancy 0.5)
    Image.fromarray(img, "L").save(tmp_path / "u.png")
    (tmp_path / "u.yaml").write_text("image: u.png\nresolution: 0.05\norigin: [0, 0, 0]\n", encoding="utf-8")
    one = "  - id: r1\n    start: {x_m: 1.5, y_m: 1.5}\n"
    ok = load_config(write_config(tmp_path, tmp_path / "u.yaml", "", one), ["map.unknown=free"])
    assert resolved_map(ok).kind[30, 30] == CELL_UNKNOWN and not resolved_map(ok).grid.blocked[30, 30]
    with pytest.raises(ConfigError, match="in an unknown cell"):
        load_config(write_config(tmp_path, tmp_path / "u.yaml", "", one))
    wall = "  - id: r1\n    start: {x_m: 0.02, y_m: 1.5}\n"
    with pytest.raises(ConfigError, match="inside a wall"):
        load_config(write_config(tmp_path, tmp_path / "u.yaml", "", wall))
    rep = report(ok)
    assert rep.shares["unknown"] == 0.0  # free when map.unknown is free
    assert resolve(load_map(tmp_path / "u.yaml")).kind[30, 30] == CELL_UNKNOWN


def test_pointing_at_the_image_asks_for_the_yaml(shared_maps, tmp_path):
    with pytest.raises(MapError, match="point at the map's YAML"):
        load_map(shared_maps / "cave.png")
    with pytest.raises(ConfigError, match="point at the map's YAML"):
        load_config(write_config(tmp_path, shared_maps / "cave.png"))


def test_fleet_map_draws_the_planning_grid_with_the_starts(shared_maps, tmp_path, capsys):
    cfg_path = write_config(tmp_path, shared_maps / "autolab.yaml", "  exterior: outside\n")
    out = tmp_path / "map.png"
    assert main(["map", str(cfg_path), "--png", str(out)]) == 0
    assert "outside" in capsys.readouterr().out
    rgb = np.asarray(Image.open(out).convert("RGB")).reshape(-1, 3)
    colours = {tuple(c) for c in np.unique(rgb, axis=0).tolist()}
    assert {(255, 255, 255), (0, 0, 0), (190, 215, 240), (31, 119, 180), (214, 39, 40)} <= colours
    grid, kinds = planning_kinds(resolved_map(load_config(cfg_path)), 0.15)
    assert (kinds[grid.blocked] != 0).all() and (kinds == CELL_WALL).any()
    assert draw_png(load_config(cfg_path), tmp_path / "b.png").is_file()


def test_fleet_map_has_a_legend_a_scale_bar_and_each_robots_colour(tmp_path):
    """B2's four searchers in their viewer colours with their ids, the target red, and a strip under the
    map with a scale bar and a legend that names every robot."""
    from fleet.tools.observe import views

    cfg = load_config(Path(__file__).resolve().parents[1] / "configs" / "b2_tasc.yaml")
    img = np.asarray(Image.open(draw_png(cfg, tmp_path / "b2.png")).convert("RGB"))
    grid, _kinds = planning_kinds(resolved_map(cfg), cfg.map.cell_m)
    map_h = 4 * grid.rows  # 4 pixels a cell
    assert img.shape[0] > map_h + 20 and img.shape[1] == 4 * grid.cols
    strip, on_map = img[map_h:].reshape(-1, 3), img[:map_h].reshape(-1, 3)
    for colour in (*views.ROBOT_COLORS[:4], views.TARGET_COLOR):
        assert (strip == colour).all(axis=1).any(), colour  # in the legend
        assert (on_map == colour).all(axis=1).any(), colour  # and at its start
    # the scale bar: a run of dark pixels under the map's left part, 10 m (a fifth of 70 m) long
    dark = (img[map_h:, :, :].max(axis=2) < 60).sum(axis=1)
    assert dark.max() >= 10 / cfg.map.cell_m * 4 * 0.95


def test_fleet_check_prints_the_map_report(shared_maps, tmp_path, capsys):
    cfg_path = write_config(tmp_path, shared_maps / "hospital_section.yaml")
    assert main(["check", str(cfg_path)]) == 0
    text = capsys.readouterr().out
    assert "free space" in text and "reachable" in text and "warning:" in text and "map.exterior" in text
    assert math.isfinite(report(load_config(cfg_path)).reachable_m2)


def test_the_wire_map_carries_unknown_and_outside_and_the_viewer_draws_them(tmp_path):
    from fleet import wire
    from fleet.tools.observe import view2d, views

    img = np.full((40, 60), 255, dtype=np.uint8)
    img[5:35, 5:7] = img[5:35, 53:55] = img[5:7, 5:55] = img[33:35, 5:55] = 0  # a closed room
    img[15:20, 20:30] = 128  # unknown inside it
    Image.fromarray(img, "L").save(tmp_path / "k.png")
    (tmp_path / "k.yaml").write_text("image: k.png\nresolution: 0.05\norigin: [0, 0, 0]\n", encoding="utf-8")
    info = load_map(tmp_path / "k.yaml")
    plain = resolve(info)
    assert wire.encode_map(plain.grid) == wire.encode_map(plain.grid, kinds=None)
    resolved = resolve(info, "outside")
    payload = wire.encode_map(resolved.grid, kinds=resolved.kind)
    grid, occ = wire.decode_map_occupancy(payload)
    assert np.array_equal(grid.blocked, resolved.grid.blocked)  # every code >= 50 is blocked
    assert set(np.unique(occ).tolist()) == {wire.OCC_FREE, wire.OCC_WALL, wire.OCC_OUTSIDE, wire.OCC_UNKNOWN}
    assert occ[22, 25] == wire.OCC_UNKNOWN and occ[0, 0] == wire.OCC_OUTSIDE and occ[10, 5] == wire.OCC_WALL
    view = view2d.map_image(grid, occ)[::-1]
    greys = views.MAP_GREYS
    assert view[22, 25] == greys[wire.OCC_UNKNOWN] and view[0, 0] == greys[wire.OCC_OUTSIDE]
    assert view[10, 5] == greys[wire.OCC_WALL] and view[10, 10] == greys[wire.OCC_FREE]
    # a map without unknown or outside cells goes over the wire byte for byte as before
    clean = Image.fromarray(np.where(img == 128, 255, img).astype(np.uint8), "L")
    clean.save(tmp_path / "k.png")
    r2 = resolve(load_map(tmp_path / "k.yaml"))
    assert wire.encode_map(r2.grid, kinds=r2.kind) == wire.encode_map(r2.grid)
