"""Random starts: ``fleet check`` rejects a map with no room for one, by the simulator's own criterion."""

from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from fleet.config import (
    PIONEER_OFFSET_X_M,
    BodyConfig,
    ConfigError,
    load_config,
    random_start_clearance_m,
    random_starts,
)
from fleet.maps import load_map, start_cells
from simserver.build import build_world
from simserver.params import BodyParams

A1 = Path(__file__).resolve().parents[1] / "configs" / "maps" / "a1_figure8.yaml"


def corridor_map(tmp_path: Path, width_px: int, length_px: int = 60) -> Path:
    """A closed corridor of ``width_px`` free pixels of 5 cm inside a one-pixel wall; returns its YAML."""
    pixels = np.zeros((width_px + 2, length_px + 2), dtype=np.uint8)
    pixels[1:-1, 1:-1] = 254
    Image.fromarray(pixels).save(tmp_path / "corridor.pgm")
    path = tmp_path / "corridor.yaml"
    path.write_text("image: corridor.pgm\nresolution: 0.05\norigin: [0.0, 0.0, 0.0]\n")
    return path


def write(tmp_path: Path, map_path: Path, body: str) -> Path:
    p = tmp_path / "fleet.yaml"
    p.write_text(f"map: {{path: {map_path}, cell_m: 0.15}}\n{body}")
    return p


def test_narrow_map_with_a_random_robot_fails_on_start_clearance(tmp_path):
    narrow = corridor_map(tmp_path, width_px=14)  # 0.7 m wide: about 0.28 m of room at best
    path = write(tmp_path, narrow, "robots: [{id: r1}]\ntarget: {behaviour: none}\n")
    with pytest.raises(ConfigError) as info:
        load_config(path)
    err = info.value
    line = str(err)
    assert "\n" not in line and line.startswith(f"{path}: sim.start_clearance_m: ")
    assert f"no free cell of {narrow}" in line and "random start of robots[0]" in line
    assert "has 0.5 m clearance" in line and "the most is 0.27 m" in line
    # not even the body's 0.36 m radius fits: lowering the clearance would not help
    assert err.fix == "give robots[0] a 'start:' pose in free space"


def test_the_body_radius_is_the_least_clearance(tmp_path):
    narrow = corridor_map(tmp_path, width_px=14)
    path = write(
        tmp_path, narrow, "sim: {start_clearance_m: 0}\nrobots: [{id: r1}]\ntarget: {behaviour: none}\n"
    )
    with pytest.raises(ConfigError) as info:
        load_config(path)
    assert "has 0.36 m clearance (the body's radius)" in str(info.value)
    assert info.value.fix == "give robots[0] a 'start:' pose in free space"


def test_the_fix_names_a_clearance_that_works(tmp_path):
    wide = corridor_map(tmp_path, width_px=30)  # 1.5 m wide
    body = "sim: {start_clearance_m: 1.0}\nrobots: [{id: r1, start: {x_m: 1, y_m: 0.8}}]\n"
    with pytest.raises(ConfigError) as info:
        load_config(write(tmp_path, wide, body))  # the target starts at random
    err = info.value
    assert err.field_path == "sim.start_clearance_m" and "random start of target" in str(err)
    assert err.fix.startswith("lower sim.start_clearance_m to ")
    room = float(err.fix.split(" to ")[1].split()[0])
    ok = load_config(write(tmp_path, wide, body.replace("1.0", f"{room:g}")))
    assert ok.sim.start_clearance_m == room


def test_every_random_start_is_named(tmp_path):
    path = write(tmp_path, corridor_map(tmp_path, 14), "robots: [{id: a}, {id: b}, {id: c}, {id: d}]\n")
    with pytest.raises(
        ConfigError, match=r"random start of robots\[0\], robots\[1\], robots\[2\] and 2 more"
    ):
        load_config(path)


def test_given_starts_need_no_room(tmp_path):
    narrow = corridor_map(tmp_path, width_px=14)
    body = (
        "robots: [{id: r1, start: {x_m: 0.5, y_m: 0.4}}]\n"
        "target: {behaviour: wander, start: {x_m: 2.5, y_m: 0.4}}\n"
    )
    load_config(write(tmp_path, narrow, body))
    load_config(
        write(
            tmp_path, narrow, "robots: [{id: r1, start: {x_m: 0.5, y_m: 0.4}}]\ntarget: {behaviour: none}\n"
        )
    )


def test_random_starts_lists_what_starts_at_random(root):
    cfg = load_config(root / "configs" / "demo.yaml")
    assert random_starts(cfg) == []
    cfg = load_config(root / "configs" / "demo.yaml", check_map=False)
    assert random_start_clearance_m(cfg) == 0.5


@pytest.mark.parametrize(("length_m", "width_m"), [(0.511, 0.4), (0.3, 0.3), (1.2, 0.5)])
def test_body_radius_is_the_simulators(length_m, width_m):
    assert BodyParams().offset_x_m == PIONEER_OFFSET_X_M
    ours = BodyConfig(length_m=length_m, width_m=width_m).radius_m
    assert ours == BodyParams(length_m=length_m, width_m=width_m).radius_m


@pytest.mark.parametrize("width_px", [14, 16, 18, 24, 30])
@pytest.mark.parametrize("clearance_m", [0.0, 0.3, 0.4, 0.45, 0.5, 0.6])
def test_check_and_simulator_agree(tmp_path, width_px, clearance_m):
    """One random start (no spacing to keep): the check passes exactly when the simulator can place it."""
    body = f"sim: {{start_clearance_m: {clearance_m}}}\nrobots: [{{id: r1}}]\ntarget: {{behaviour: none}}\n"
    path = write(tmp_path, corridor_map(tmp_path, width_px), body)
    try:
        load_config(path)
        checked = True
    except ConfigError as exc:
        assert exc.field_path == "sim.start_clearance_m"
        checked = False
    cfg = load_config(path, check_map=False)
    grid = load_map(cfg.map_path).grid
    try:
        build_world(cfg, grid, np.random.default_rng(1), np.random.default_rng(2))
        placed = True
    except ValueError as exc:
        assert "clearance" in str(exc)
        placed = False
    assert checked == placed
    assert checked == bool(start_cells(grid, random_start_clearance_m(cfg)).any())


def test_a1_has_room_for_the_default_clearance(tmp_path):
    cfg = load_config(write(tmp_path, A1, "robots: [{id: r1}, {id: r2}]\n"))
    assert random_starts(cfg) == ["robots[0]", "robots[1]", "target"]
