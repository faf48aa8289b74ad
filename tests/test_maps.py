"""Tests for fleet/mapfile.py (ROS map loading), fleet/maps.py (downsampling, reachable free space)
and the drawn maps."""

from __future__ import annotations

import hashlib
import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from scipy import ndimage

from fleet.grid import Grid
from fleet.maps import MapError, downsample, free_space, load_map

REPO = Path(__file__).resolve().parents[1]
SHARED_MAPS = Path(__file__).resolve().parents[2] / "shared" / "maps"
DRAWN_MAPS = REPO / "configs" / "maps"
FOUR = np.array([[0, 1, 0], [1, 1, 1], [0, 1, 0]], dtype=bool)


def write_map(tmp_path: Path, pixels: np.ndarray, yaml_body: str, name: str = "m.pgm") -> Path:
    """Write an image (row 0 = top) and a YAML naming it; returns the YAML path."""
    image_path = tmp_path / name
    image_path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(pixels).save(image_path)
    yaml_path = tmp_path / "m.yaml"
    yaml_path.write_text(f"image: {name}\n{yaml_body}", encoding="utf-8")
    return yaml_path


BASIC = "resolution: 0.1\norigin: [0.0, 0.0, 0.0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n"

# Image (row 0 = top). p = (255 - v) / 255: 0 -> 1.0 occupied, 254 -> 0.004 free, 205 -> 0.19608 (just above
# 0.196: unknown, as ROS means it), 100 -> 0.608 unknown, 255 -> 0 free, 128 -> 0.498 unknown,
# 60 -> 0.765 occupied, 200 -> 0.216 unknown.
VALUES = np.array([[0, 254, 205, 100], [255, 128, 60, 200]], dtype=np.uint8)


# ---------------------------------------------------------------- the shared real maps


@pytest.mark.parametrize(
    ("name", "shape", "resolution"),
    [
        ("cave", (500, 500), 0.032),
        ("autolab", (689, 809), 0.024845),
        ("hospital_section", (443, 1086), 0.036969),
    ],
)
def test_shared_maps_load_with_shape_resolution_and_flip(name, shape, resolution):
    info = load_map(SHARED_MAPS / f"{name}.yaml")
    assert info.grid.blocked.shape == shape
    assert info.grid.cell_m == resolution
    assert (info.grid.origin_x_m, info.grid.origin_y_m) == (0.0, 0.0)
    assert info.image_path == SHARED_MAPS / f"{name}.png"
    # These images are pure black and white: blocked is exactly the dark pixels, upside down.
    dark = np.asarray(Image.open(SHARED_MAPS / f"{name}.png").convert("L")) < 128
    assert dark.any() and (~dark).any()
    np.testing.assert_array_equal(info.grid.blocked, dark[::-1])
    assert not info.unknown.any()


def test_hospital_exterior_is_not_free_space_at_15cm():
    # Picked from the image (1086 x 443 px at 0.036969 m/px): pixel (300, 140) lies in the long
    # corridor inside the building; pixels (50, 420) and (1000, 420) lie in the white exterior below the
    # wings, bottom left and bottom right. Map y = (442 - image_row + 0.5) * resolution.
    grid = downsample(load_map(SHARED_MAPS / "hospital_section.yaml").grid, 0.15)
    assert grid.blocked.shape == (110, 268)  # ceil(443 * 0.036969 / 0.15), ceil(1086 * 0.036969 / 0.15)
    inside_xy = (11.09, 11.18)
    exterior_xy = [(1.85, 0.83), (37.0, 0.83)]
    space = free_space(grid, [inside_xy])
    assert space[grid.cell_of(*inside_xy)]
    for x_m, y_m in exterior_xy:
        assert grid.is_free_xy(x_m, y_m)  # white, so only connectivity can exclude it
        assert not space[grid.cell_of(x_m, y_m)]
        assert not free_space(grid, [(x_m, y_m)])[grid.cell_of(*inside_xy)]
    assert 0 < space.sum() < (~grid.blocked).sum()


# ---------------------------------------------------------------- ROS semantics on synthetic maps


def test_trinary_thresholds_and_flip(tmp_path):
    info = load_map(write_map(tmp_path, VALUES, BASIC))
    # Grid row 0 is the image's bottom row.
    np.testing.assert_array_equal(info.occupied, [[False, False, True, False], [True, False, False, False]])
    np.testing.assert_array_equal(info.unknown, [[False, True, False, True], [False, False, True, True]])
    np.testing.assert_array_equal(info.grid.blocked, info.occupied | info.unknown)
    assert info.grid.cell_m == 0.1
    assert info.grid.is_free_xy(0.05, 0.05) and info.grid.is_free_xy(0.15, 0.15)
    assert not info.grid.is_free_xy(0.05, 0.15)


def test_negate_inverts_the_scale(tmp_path):
    info = load_map(write_map(tmp_path, VALUES, BASIC.replace("negate: 0", "negate: 1")))
    # p = v / 255: 0 free, 254 occ, 205 -> 0.804 occ, 100 -> 0.392 unknown; 255 occ, 128 -> 0.502 unknown,
    # 60 -> 0.235 unknown, 200 -> 0.784 occ.
    np.testing.assert_array_equal(info.occupied, [[True, False, False, True], [False, True, True, False]])
    np.testing.assert_array_equal(info.unknown, [[False, True, True, False], [False, False, False, True]])


def test_custom_thresholds(tmp_path):
    body = BASIC.replace("occupied_thresh: 0.65", "occupied_thresh: 0.5").replace("0.196", "0.25")
    info = load_map(write_map(tmp_path, VALUES, body))
    # occupied if p > 0.5 (0, 100, 60), free if p < 0.25 (254, 205, 255, 200), else unknown (128: 0.498).
    np.testing.assert_array_equal(info.occupied, [[False, False, True, False], [True, False, False, True]])
    np.testing.assert_array_equal(info.unknown, [[False, True, False, False], [False, False, False, False]])


def test_defaults_png_rgb_channel_mean_origin_and_relative_image_path(tmp_path, monkeypatch):
    rgb = np.zeros((1, 3, 3), dtype=np.uint8)
    rgb[0, 0] = (255, 0, 0)  # mean 85: p = 0.667 > 0.65, occupied
    rgb[0, 1] = (255, 255, 0)  # mean 170: p = 0.333, unknown
    rgb[0, 2] = (255, 255, 250)  # mean 253.3: free
    yaml_path = write_map(tmp_path, rgb, "resolution: 0.5\norigin: [1.5, -2.0, 0]\n", name="img/m.png")
    monkeypatch.chdir(tmp_path / "img")  # the image is found relative to the YAML, not the cwd
    info = load_map(yaml_path)
    np.testing.assert_array_equal(info.occupied, [[True, False, False]])
    np.testing.assert_array_equal(info.unknown, [[False, True, False]])
    assert (info.grid.origin_x_m, info.grid.origin_y_m) == (1.5, -2.0)
    assert info.grid.is_free_xy(2.9, -1.9) and not info.grid.is_free_xy(1.6, -1.9)


def test_scale_mode_counts_transparent_as_unknown_trinary_ignores_alpha(tmp_path):
    rgba = np.full((1, 2, 4), 255, dtype=np.uint8)
    rgba[0, 1, 3] = 0  # white but fully transparent
    yaml_path = write_map(tmp_path, rgba, BASIC + "mode: scale\n", name="m.png")
    np.testing.assert_array_equal(load_map(yaml_path).unknown, [[False, True]])
    yaml_path.write_text(yaml_path.read_text().replace("mode: scale", "mode: trinary"))
    np.testing.assert_array_equal(load_map(yaml_path).grid.blocked, [[False, False]])


def test_raw_mode_reads_percent_occupancy(tmp_path):
    raw = np.array([[0, 19, 30, 66, 100, 255]], dtype=np.uint8)
    info = load_map(write_map(tmp_path, raw, BASIC + "mode: raw\n"))
    # free below 19.6 %, occupied above 65 % up to 100, 255 is ROS's unknown.
    np.testing.assert_array_equal(info.occupied, [[False, False, False, True, True, False]])
    np.testing.assert_array_equal(info.unknown, [[False, False, True, False, False, True]])


# ---------------------------------------------------------------- MapError: one line, file and field


@pytest.mark.parametrize(
    ("field", "body"),
    [
        ("resolution", "image: m.pgm\norigin: [0, 0, 0]\n"),
        ("resolution", "image: m.pgm\nresolution: fine\norigin: [0, 0, 0]\n"),
        ("resolution", "image: m.pgm\nresolution: -1\norigin: [0, 0, 0]\n"),
        ("resolution", "image: m.pgm\nresolution: 0\norigin: [0, 0, 0]\n"),
        ("image", "resolution: 0.1\norigin: [0, 0, 0]\n"),
        ("image", "image: [m.pgm]\nresolution: 0.1\norigin: [0, 0, 0]\n"),
        ("image", "image: nothere.pgm\nresolution: 0.1\norigin: [0, 0, 0]\n"),
        ("image", "image: garbage.pgm\nresolution: 0.1\norigin: [0, 0, 0]\n"),
        ("origin", "image: m.pgm\nresolution: 0.1\n"),
        ("origin", "image: m.pgm\nresolution: 0.1\norigin: [0, 0]\n"),
        ("origin", "image: m.pgm\nresolution: 0.1\norigin: [0, 0, 0.5]\n"),
        ("negate", "image: m.pgm\nresolution: 0.1\norigin: [0, 0, 0]\nnegate: 2\n"),
        ("occupied_thresh", "image: m.pgm\nresolution: 0.1\norigin: [0, 0, 0]\noccupied_thresh: 1.5\n"),
        ("free_thresh", "image: m.pgm\nresolution: 0.1\norigin: [0, 0, 0]\nfree_thresh: -0.1\n"),
        ("free_thresh", "image: m.pgm\nresolution: 0.1\norigin: [0, 0, 0]\nfree_thresh: 'low'\n"),
        ("free_thresh", "image: m.pgm\nresolution: 0.1\norigin: [0, 0, 0]\nfree_thresh: 0.7\n"),
        ("mode", "image: m.pgm\nresolution: 0.1\norigin: [0, 0, 0]\nmode: fuzzy\n"),
        ("occupied_tresh", "image: m.pgm\nresolution: 0.1\norigin: [0, 0, 0]\noccupied_tresh: 0.6\n"),
    ],
)
def test_map_errors_name_file_and_field_in_one_line(tmp_path, field, body):
    Image.fromarray(VALUES).save(tmp_path / "m.pgm")
    (tmp_path / "garbage.pgm").write_bytes(b"this is not an image")
    yaml_path = tmp_path / "bad.yaml"
    yaml_path.write_text(body, encoding="utf-8")
    with pytest.raises(MapError) as excinfo:
        load_map(yaml_path)
    message = str(excinfo.value)
    assert "\n" not in message
    assert message.startswith(f"{yaml_path}: field '{field}': ")
    assert "; " in message  # ... then the fix


def test_map_error_typo_suggests_the_field(tmp_path):
    yaml_path = tmp_path / "bad.yaml"
    yaml_path.write_text("image: m.pgm\nresolution: 0.1\norigin: [0, 0, 0]\noccupied_tresh: 0.6\n")
    with pytest.raises(MapError, match="did you mean 'occupied_thresh'"):
        load_map(yaml_path)


@pytest.mark.parametrize("text", [None, "- image: m.pgm\n- resolution: 0.1\n", "just a string\n", "a: [1\n"])
def test_map_error_missing_or_not_a_mapping(tmp_path, text):
    yaml_path = tmp_path / "bad.yaml"
    if text is not None:
        yaml_path.write_text(text, encoding="utf-8")
    with pytest.raises(MapError) as excinfo:
        load_map(yaml_path)
    message = str(excinfo.value)
    assert "\n" not in message
    assert message.startswith(f"{yaml_path}: ")
    assert isinstance(excinfo.value, ValueError)


# ---------------------------------------------------------------- downsample


def wall_grid() -> Grid:
    """30 x 30 free pixels at 0.05 m with a wall one pixel thin at column 7 (x 0.35 to 0.40 m)."""
    blocked = np.zeros((30, 30), dtype=bool)
    blocked[:, 7] = True
    return Grid(blocked=blocked, cell_m=0.05, origin_x_m=-1.0, origin_y_m=2.0)


def test_downsample_integer_factor_keeps_thin_wall_exactly():
    coarse = downsample(wall_grid(), 0.15)
    expected = np.zeros((10, 10), dtype=bool)
    expected[:, 2] = True  # fine column 7 lies in coarse column 7 // 3 = 2
    np.testing.assert_array_equal(coarse.blocked, expected)
    assert (coarse.cell_m, coarse.origin_x_m, coarse.origin_y_m) == (0.15, -1.0, 2.0)


def test_downsample_non_integer_factor_keeps_thin_wall_and_pads_border():
    coarse = downsample(wall_grid(), 0.12)
    # 1.5 m / 0.12 m = 12.5 -> 13 cells, the 13th partly outside the map: padded blocked. Fine column 7's
    # centre x = 7.5 * 0.05 = 0.375 m from the origin lies in coarse column floor(0.375 / 0.12) = 3.
    expected = np.zeros((13, 13), dtype=bool)
    expected[:, 3] = True
    expected[-1, :] = True
    expected[:, -1] = True
    np.testing.assert_array_equal(coarse.blocked, expected)


@pytest.mark.parametrize("cell_m", [0.07, 0.12, 0.15, 0.2, 0.35])
def test_downsample_thin_walls_do_not_leak(cell_m):
    # A vertical wall and a one-pixel staircase diagonal (8-connected only): neither may let 4-connected
    # free space through after downsampling.
    blocked = np.zeros((60, 60), dtype=bool)
    blocked[:, 29] = True
    blocked[np.arange(60), np.arange(60)] = True
    coarse = downsample(Grid(blocked=blocked, cell_m=0.05), cell_m)
    # The walls cut the 3 m square into four regions: left of x = 1.45 m above and below the diagonal
    # y = x, and right of x = 1.5 m above and below it.
    regions = [(0.3, 2.5), (1.2, 0.3), (1.9, 2.6), (2.5, 0.3)]
    for i, seed in enumerate(regions):
        space = free_space(coarse, [seed])
        assert space[coarse.cell_of(*seed)]
        for j, (x_m, y_m) in enumerate(regions):
            assert coarse.is_free_xy(x_m, y_m)
            assert space[coarse.cell_of(x_m, y_m)] == (i == j)


def test_downsample_partial_border_blocked():
    coarse = downsample(Grid(blocked=np.zeros((10, 10), dtype=bool), cell_m=0.05), 0.15)
    # 10 px / 3 = 3.33 -> 4 cells; the 4th row and column reach past the map.
    expected = np.zeros((4, 4), dtype=bool)
    expected[3, :] = True
    expected[:, 3] = True
    np.testing.assert_array_equal(coarse.blocked, expected)


def test_downsample_near_integer_multiple_uses_blocks():
    rng = np.random.default_rng(7)
    grid = Grid(blocked=rng.random((9, 8)) < 0.1, cell_m=0.036969)
    coarse = downsample(grid, 0.036969 * 4 * (1 + 1e-9))
    padded = np.ones((12, 8), dtype=bool)
    padded[:9, :] = grid.blocked
    assert coarse.blocked.shape == (3, 2)  # ceil(9 / 4), 8 / 4 exactly (no padding column)
    np.testing.assert_array_equal(coarse.blocked, padded.reshape(3, 4, 2, 4).any(axis=(1, 3)))


def test_downsample_same_and_finer():
    grid = wall_grid()
    np.testing.assert_array_equal(downsample(grid, 0.05).blocked, grid.blocked)
    with pytest.raises(ValueError, match="finer than the map's native"):
        downsample(grid, 0.04)


# ---------------------------------------------------------------- free_space


def test_free_space_union_of_seeded_components_and_bad_seeds():
    grid = wall_grid()
    left = free_space(grid, [(-0.9, 2.1)])
    assert left.sum() == 30 * 7 and left[:, :7].all()
    both = free_space(grid, [(-0.9, 2.1), (0.4, 3.4)])
    assert both.sum() == 30 * 29
    with pytest.raises(ValueError, match=r"\(-0\.62 m, 2\.5 m\) lies in a blocked cell"):
        free_space(grid, [(-0.9, 2.1), (-0.62, 2.5)])
    with pytest.raises(ValueError, match=r"\(5\.0 m, 2\.5 m\) lies outside the map"):
        free_space(grid, [(5.0, 2.5)])


# ---------------------------------------------------------------- the maps drawn by scripts/draw_maps.py


@pytest.fixture(scope="module")
def draw_maps():
    spec = importlib.util.spec_from_file_location("draw_maps", REPO / "scripts" / "draw_maps.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["draw_maps"] = module  # dataclasses look their module up here
    try:
        spec.loader.exec_module(module)
        yield module
    finally:
        sys.modules.pop("draw_maps", None)


# name, extent (m), loops: the number of wall islands (blocked 8-connected components not touching the
# border), i.e. independent loops through free space.
# a1: the two blocks of the figure 8.
# b1: the corridor ring, the meeting room's 2nd door, the lower lab's 2nd door, the meeting table.
# b2: 3 corridor loops (west end, two cross corridors, the lobby), the lab's and the seminar room's 2nd
#     doors, 2 lab benches, 2 lobby pillars, the reception counter.
DRAWN = [("a1_figure8", (20.0, 12.0), 2), ("b1_office", (24.0, 20.5), 4), ("b2_tasc", (70.0, 19.0), 10)]


@pytest.mark.parametrize(("name", "extent_m", "loops"), DRAWN)
def test_drawn_maps(draw_maps, name, extent_m, loops):
    info = load_map(DRAWN_MAPS / f"{name}.yaml")
    grid = info.grid
    assert grid.cell_m == 0.05
    assert abs(grid.width_m - extent_m[0]) < 0.05 and abs(grid.height_m - extent_m[1]) < 0.05
    pixels = np.asarray(Image.open(info.image_path))
    assert pixels.dtype == np.uint8 and set(np.unique(pixels)) <= {0, 205, 254}
    assert (DRAWN_MAPS / f"{name}.png").stat().st_size < 40_000
    assert "drawn by scripts/draw_maps.py" in (DRAWN_MAPS / f"{name}.yaml").read_text().lower()
    # Outer walls closed.
    assert grid.blocked[[0, -1], :].all() and grid.blocked[:, [0, -1]].all()

    plan = getattr(draw_maps, name)()
    starts = [(x, y) for x, y, _ in plan.starts]
    coarse = downsample(grid, 0.15)
    space = free_space(coarse, starts)
    # No unreachable room: the searchers' free space is every free cell, one component.
    np.testing.assert_array_equal(space, ~coarse.blocked)
    assert ndimage.label(~coarse.blocked, structure=FOUR)[1] == 1

    # A disc of 0.9 m diameter (to the pixel) reaches every room: 0.45 m clearance space is one piece
    # and holds a point of every drawn room or corridor.
    clearance_m = ndimage.distance_transform_edt(~grid.blocked) * grid.cell_m
    for x_m, y_m in starts:  # a Pioneer (circumscribed radius 0.33 m) fits at each suggested start
        assert clearance_m[grid.cell_of(x_m, y_m)] >= 0.8
    clear = clearance_m >= 0.45
    assert ndimage.label(clear, structure=FOUR)[1] == 1
    for rect in plan.spaces:
        r0, r1 = round(rect.y0 / 0.05), round(rect.y1 / 0.05)
        c0, c1 = round(rect.x0 / 0.05), round(rect.x1 / 0.05)
        assert clear[r0:r1, c0:c1].any(), rect

    walls, count = ndimage.label(coarse.blocked, structure=np.ones((3, 3), dtype=bool))
    touching = np.unique(np.concatenate([walls[0], walls[-1], walls[:, 0], walls[:, -1]]))
    assert count - np.count_nonzero(touching) == loops


def test_drawn_maps_regenerate_byte_identical(draw_maps, tmp_path):
    assert draw_maps.main(["--out", str(tmp_path)]) == 0
    written = sorted(p.name for p in tmp_path.iterdir())
    assert written == sorted(f"{name}.{ext}" for name, _, _ in DRAWN for ext in ("png", "yaml"))
    for file_name in written:
        fresh = hashlib.sha256((tmp_path / file_name).read_bytes()).hexdigest()
        checked_in = hashlib.sha256((DRAWN_MAPS / file_name).read_bytes()).hexdigest()
        assert fresh == checked_in, file_name


# ---------------------------------------------------------------- room for random starts


def test_start_clearance_is_the_simulators_bound():
    from fleet.grid import distance_transform_m
    from fleet.maps import start_clearance
    from simserver.geometry import clearance_lower_bound

    for name in ("a1_figure8", "b1_office", "b2_tasc"):
        grid = load_map(DRAWN_MAPS / f"{name}.yaml").grid
        expected = clearance_lower_bound(distance_transform_m(grid.blocked, grid.cell_m), grid.cell_m)
        assert np.array_equal(start_clearance(grid), expected)


def test_start_cells_are_free_cells_with_that_much_room():
    from fleet.maps import start_cells, start_clearance

    blocked = np.ones((12, 20), dtype=bool)
    blocked[1:-1, 1:-1] = False  # a 10 x 18 room of 0.1 m cells, 1 m wide inside
    grid = Grid(blocked, 0.1)
    room = start_clearance(grid)
    assert room[blocked].max() == 0.0
    assert np.array_equal(start_cells(grid, 0.0), ~blocked)
    best = float(room.max())
    assert 0.3 < best < 0.5
    assert start_cells(grid, best).any() and not start_cells(grid, best + 1e-9).any()
    assert not (start_cells(grid, 0.2) & blocked).any()
    with pytest.raises(ValueError, match="clearance_m"):
        start_cells(grid, -0.1)
