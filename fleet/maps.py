"""Occupancy maps: the ROS map_server loader, the planning-grid downsampler, and the reachable free space.

The paper's searchers plan on an occupancy grid of 15 cm cells (section 5.4, experiment B2) and measure
map distance by a 4-connected flood fill over it (section 3.1); its particles live in the "traversible free
space" (section 5.1). This module turns a map file into that grid:

- :func:`load_map` reads a ROS ``map_server`` pair (a YAML file naming a PGM/PNG image, its resolution,
  origin, ``negate``, ``occupied_thresh``, ``free_thresh`` and optional ``mode``) into a :class:`MapInfo`
  holding a :class:`fleet.grid.Grid` at the image's native resolution. Unknown pixels count as blocked.
  Image row 0 is the top of the picture; grid row 0 is the bottom (the map frame is y up).
- :func:`downsample` coarsens a grid to the planning cell size. A coarse cell is blocked if *any* fine
  pixel in it is blocked, so a wall one pixel thin stays closed and particles and robots never leak
  through it; a partial cell at the far border is padded as blocked.
- :func:`free_space` is the space a target can occupy: the free cells 4-connected to the searchers'
  start points (a white exterior around a building, or a closed-off room, is not part of it).
- :func:`start_clearance` and :func:`start_cells` are where a random start pose may be drawn: the cells
  every point of which is at least a given clearance from every wall. The config check
  (``fleet check``) and the simulator's random starts use them, so the two never disagree.

Typical use::

    info = load_map("configs/maps/b2_tasc.yaml")
    grid = downsample(info.grid, 0.15)
    space = free_space(grid, [(3.0, 5.3), (5.0, 5.3)])

Every malformed map raises :class:`MapError` (a ``ValueError``) with one line naming the file, the field and
the fix.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from numpy.typing import NDArray
from PIL import Image, UnidentifiedImageError
from scipy import ndimage

from fleet.grid import Grid, distance_transform_m

__all__ = [
    "MapError",
    "MapInfo",
    "downsample",
    "free_space",
    "load_map",
    "start_cells",
    "start_clearance",
]

#: ROS map_server's documented default thresholds, used when the YAML leaves them out.
DEFAULT_OCCUPIED_THRESH = 0.65
DEFAULT_FREE_THRESH = 0.196
MODES = ("trinary", "scale", "raw")
_KNOWN_FIELDS = ("image", "resolution", "origin", "negate", "occupied_thresh", "free_thresh", "mode")
_INTEGER_MULTIPLE_TOL = 1e-6
_FOUR_CONNECTED = np.array([[0, 1, 0], [1, 1, 1], [0, 1, 0]], dtype=bool)


class MapError(ValueError):
    """A map file that cannot be loaded; the message is one line: file, field, what is wrong, the fix."""


@dataclass(frozen=True, eq=False)
class MapInfo:
    """A loaded map at the image's native resolution.

    ``occupied`` and ``unknown`` are in grid orientation (row 0 = lowest y), as ``grid.blocked`` is;
    ``grid.blocked == occupied | unknown``.
    """

    grid: Grid
    path: Path
    image_path: Path
    occupied: NDArray[np.bool_]
    unknown: NDArray[np.bool_]


def _one_line(text: object) -> str:
    return " ".join(str(text).split())


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def _field_error(path: Path, field: str, problem: str, fix: str) -> MapError:
    return MapError(f"{path}: field '{field}': {problem}; {fix}")


def _read_yaml(path: Path) -> dict[str, Any]:
    if not path.is_file():
        raise MapError(
            f"{path}: map file not found; pass the path of a ROS map_server YAML "
            "(with image, resolution and origin)"
        )
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        raise MapError(f"{path}: not valid YAML ({_one_line(exc)}); fix the syntax") from exc
    if not isinstance(data, dict):
        raise MapError(
            f"{path}: the file must be a YAML mapping of map_server fields (got {type(data).__name__}); "
            "write 'image: NAME.png', 'resolution: 0.05', 'origin: [0, 0, 0]' on separate lines"
        )
    for key in data:
        if key not in _KNOWN_FIELDS:
            close = difflib.get_close_matches(str(key), _KNOWN_FIELDS, n=1)
            hint = f"did you mean '{close[0]}'?" if close else f"the fields are {', '.join(_KNOWN_FIELDS)}"
            raise _field_error(path, str(key), "unknown field", f"remove it ({hint})")
    return data


def _number_field(path: Path, data: dict[str, Any], field: str, default: float | None, fix: str) -> float:
    if field not in data:
        if default is None:
            raise _field_error(path, field, "missing", fix)
        return default
    value = data[field]
    if not _is_number(value):
        raise _field_error(path, field, f"must be a number (got {value!r})", fix)
    return float(value)


def _parse_fields(path: Path, data: dict[str, Any]) -> dict[str, Any]:
    """Validate the YAML fields; returns image (str), resolution, origin, negate, thresholds, mode."""
    image = data.get("image")
    if "image" not in data:
        raise _field_error(path, "image", "missing", "set it to the PGM/PNG file name, relative to the YAML")
    if not isinstance(image, str) or not image.strip():
        raise _field_error(
            path,
            "image",
            f"must be a file name (got {image!r})",
            "set it to the PGM/PNG file name, relative to the YAML",
        )

    resolution_fix = "set it to the metres per pixel of the image"
    resolution = _number_field(path, data, "resolution", None, resolution_fix)
    if resolution <= 0:
        raise _field_error(
            path, "resolution", f"must be a positive number (got {data['resolution']!r})", resolution_fix
        )

    origin_fix = "set it to [x_m, y_m, 0], the map-frame pose of the image's lower-left pixel"
    if "origin" not in data:
        raise _field_error(path, "origin", "missing", origin_fix)
    origin = data["origin"]
    if not isinstance(origin, list) or len(origin) != 3 or not all(_is_number(v) for v in origin):
        raise _field_error(path, "origin", f"must be a list of 3 numbers (got {origin!r})", origin_fix)
    if float(origin[2]) != 0.0:
        raise _field_error(
            path,
            "origin",
            f"yaw must be 0 (got {origin[2]!r}); rotated maps are not supported",
            "rotate the image instead and set the yaw to 0",
        )

    negate = data.get("negate", 0)
    if isinstance(negate, bool):
        negate = int(negate)
    if negate not in (0, 1) or isinstance(negate, float):
        raise _field_error(
            path,
            "negate",
            f"must be 0 or 1 (got {data['negate']!r})",
            "use 0 when black means occupied, 1 when white means occupied",
        )

    thresh_fix = "use values in [0, 1] with free_thresh < occupied_thresh (ROS: 0.196 and 0.65)"
    occupied_thresh = _number_field(path, data, "occupied_thresh", DEFAULT_OCCUPIED_THRESH, thresh_fix)
    free_thresh = _number_field(path, data, "free_thresh", DEFAULT_FREE_THRESH, thresh_fix)
    for field, value in (("occupied_thresh", occupied_thresh), ("free_thresh", free_thresh)):
        if not 0.0 <= value <= 1.0:
            raise _field_error(path, field, f"must lie in [0, 1] (got {value!r})", thresh_fix)
    if free_thresh >= occupied_thresh:
        raise _field_error(
            path,
            "free_thresh",
            f"must be below occupied_thresh (got free_thresh {free_thresh!r} >= {occupied_thresh!r})",
            thresh_fix,
        )

    mode = data.get("mode", "trinary")
    if mode not in MODES:
        raise _field_error(path, "mode", f"must be one of {', '.join(MODES)} (got {mode!r})", "use trinary")

    return {
        "image": image,
        "resolution": resolution,
        "origin_x_m": float(origin[0]),
        "origin_y_m": float(origin[1]),
        "negate": bool(negate),
        "occupied_thresh": occupied_thresh,
        "free_thresh": free_thresh,
        "mode": mode,
    }


def _read_pixels(path: Path, image_path: Path) -> tuple[NDArray[np.float64], NDArray[np.float64] | None]:
    """Channel-mean brightness (0..255, float) and alpha (or None), image orientation (row 0 = top)."""
    image_fix = "point 'image' at a readable 8-bit PGM or PNG, relative to the YAML"
    if not image_path.is_file():
        raise _field_error(path, "image", f"image file {str(image_path)!r} not found", image_fix)
    try:
        with Image.open(image_path) as opened:
            opened.load()
            img: Image.Image = opened
            mode = img.mode
            if mode == "P":
                img = img.convert("RGBA" if "transparency" in img.info else "RGB")
                mode = img.mode
            elif mode == "1":
                img = img.convert("L")
                mode = "L"
            if mode not in ("L", "LA", "RGB", "RGBA"):
                raise _field_error(
                    path,
                    "image",
                    f"image {str(image_path)!r} has unsupported pixel mode {mode!r}",
                    "save it as 8-bit grayscale (or RGB) PGM/PNG",
                )
            pixels = np.asarray(img, dtype=np.float64)
    except (UnidentifiedImageError, OSError, SyntaxError) as exc:
        raise _field_error(
            path, "image", f"cannot read image {str(image_path)!r} ({_one_line(exc)})", image_fix
        ) from exc
    if pixels.ndim == 2:
        return pixels, None
    if mode in ("LA", "RGBA"):
        return pixels[..., :-1].mean(axis=2), pixels[..., -1]
    return pixels.mean(axis=2), None


def load_map(yaml_path: str | Path) -> MapInfo:
    """Load a ROS map_server map (YAML + PGM/PNG) into a grid at the image's native resolution.

    Per pixel, with ``v`` the mean of the colour channels (0..255): ``p = (255 - v) / 255`` (or ``v / 255``
    when ``negate`` is 1); occupied if ``p > occupied_thresh``, free if ``p < free_thresh``, else unknown.
    Modes, as map_server: ``trinary`` (default) ignores alpha; ``scale`` also counts fully transparent
    pixels (alpha 0) as unknown, and its in-between occupancies (ROS's 1..98) are not free, so they are
    reported as unknown here (the planning grid is binary); ``raw`` takes ``v`` (after ``negate``) as the
    occupancy in percent: occupied above ``100 * occupied_thresh``, free below ``100 * free_thresh``, unknown
    otherwise (255 is ROS's unknown). Unknown counts as blocked. The image's top row becomes the grid's
    last row (the map frame is y up), and ``origin`` is the map-frame position of the lower-left pixel.
    """
    path = Path(yaml_path)
    fields = _parse_fields(path, _read_yaml(path))
    image_path = Path(fields["image"])
    if not image_path.is_absolute():
        image_path = path.parent / image_path
    value, alpha = _read_pixels(path, image_path)
    if fields["negate"]:
        value = 255.0 - value
    occupied_thresh = fields["occupied_thresh"]
    free_thresh = fields["free_thresh"]
    if fields["mode"] == "raw":
        occupied = value > 100.0 * occupied_thresh
        free = value < 100.0 * free_thresh
        occupied &= value <= 100.0
    else:
        p = (255.0 - value) / 255.0
        occupied = p > occupied_thresh
        free = p < free_thresh
        if fields["mode"] == "scale" and alpha is not None:
            transparent = alpha < 1.0
            occupied &= ~transparent
            free &= ~transparent
    unknown = ~occupied & ~free
    occupied = np.ascontiguousarray(np.flipud(occupied))
    unknown = np.ascontiguousarray(np.flipud(unknown))
    grid = Grid(
        blocked=occupied | unknown,
        cell_m=fields["resolution"],
        origin_x_m=fields["origin_x_m"],
        origin_y_m=fields["origin_y_m"],
    )
    return MapInfo(grid=grid, path=path, image_path=image_path, occupied=occupied, unknown=unknown)


def _coarse_count(fine_count: int, factor: float) -> int:
    """Coarse cells needed to cover ``fine_count`` fine cells when a coarse cell is ``factor`` fine ones."""
    exact = fine_count / factor
    nearest = round(exact)
    if abs(exact - nearest) < _INTEGER_MULTIPLE_TOL * max(1.0, exact):
        return int(nearest)
    return math.ceil(exact)


def downsample(grid: Grid, cell_m: float) -> Grid:
    """The grid at a coarser cell size, a coarse cell blocked if ANY fine cell in it is blocked.

    This is how a map is turned into the paper's 15 cm planning grid (section 5.4) without opening thin
    walls. When ``cell_m`` is an integer multiple ``k`` of ``grid.cell_m`` (within 1e-6 relative), blocks of
    ``k x k`` fine cells are reduced exactly; otherwise each fine cell goes to the coarse cell holding its
    centre. The coarse grid covers the fine one; a partial last row or column sticks out past the map
    and is padded as blocked (outside the map is blocked). The origin is kept. ``cell_m`` equal to the
    native size returns an equal grid; a smaller one raises ``ValueError`` (this never upsamples).
    """
    if not (_is_number(cell_m) and cell_m > 0):
        raise ValueError(f"downsample: cell_m must be a positive number of metres (got {cell_m!r})")
    factor = float(cell_m) / grid.cell_m
    if factor < 1.0 - _INTEGER_MULTIPLE_TOL:
        raise ValueError(
            f"downsample: cell_m {cell_m} m is finer than the map's native {grid.cell_m} m per cell; "
            f"use a cell size of at least {grid.cell_m} m"
        )
    fine = np.asarray(grid.blocked, dtype=bool)
    rows = _coarse_count(grid.rows, factor)
    cols = _coarse_count(grid.cols, factor)
    k = round(factor)
    if abs(factor - k) < _INTEGER_MULTIPLE_TOL * factor:
        padded = np.ones((rows * k, cols * k), dtype=bool)
        padded[: grid.rows, : grid.cols] = fine
        blocked = np.asarray(padded.reshape(rows, k, cols, k).any(axis=(1, 3)), dtype=bool)
        return Grid(
            blocked=blocked, cell_m=float(cell_m), origin_x_m=grid.origin_x_m, origin_y_m=grid.origin_y_m
        )

    row_of = np.minimum(((np.arange(grid.rows) + 0.5) / factor).astype(np.int64), rows - 1)
    col_of = np.minimum(((np.arange(grid.cols) + 0.5) / factor).astype(np.int64), cols - 1)
    fine_r, fine_c = np.nonzero(fine)
    hits = np.bincount(row_of[fine_r] * cols + col_of[fine_c], minlength=rows * cols)
    blocked = hits.reshape(rows, cols) > 0
    # A coarse cell reaching past the fine map's far edge is partly outside the map: blocked.
    if rows * factor > grid.rows + _INTEGER_MULTIPLE_TOL * factor:
        blocked[-1, :] = True
    if cols * factor > grid.cols + _INTEGER_MULTIPLE_TOL * factor:
        blocked[:, -1] = True
    return Grid(blocked=blocked, cell_m=float(cell_m), origin_x_m=grid.origin_x_m, origin_y_m=grid.origin_y_m)


def free_space(grid: Grid, seeds_xy: Iterable[Sequence[float]]) -> NDArray[np.bool_]:
    """bool[rows, cols]: the free cells 4-connected (the flood fill's moves, section 3.1) to any seed.

    ``seeds_xy`` are map-frame points in metres, e.g. the searchers' start positions. This is the space the
    target can be in and the particles are spread over (section 5.1). A seed outside the grid or in a
    blocked cell raises ``ValueError`` naming the point.
    """
    seeds = np.asarray(list(seeds_xy), dtype=np.float64).reshape(-1, 2)
    if seeds.shape[0] == 0:
        raise ValueError("free_space: give at least one seed point (x_m, y_m) in free space")
    labels, _ = ndimage.label(~np.asarray(grid.blocked, dtype=bool), structure=_FOUR_CONNECTED)
    row, col = grid.cell_of(seeds[:, 0], seeds[:, 1])
    inside = grid.inside(row, col)
    seed_labels = []
    for i in range(seeds.shape[0]):
        x_m, y_m = float(seeds[i, 0]), float(seeds[i, 1])
        if not inside[i]:
            raise ValueError(
                f"free_space: seed point ({x_m} m, {y_m} m) lies outside the map; pick a free point"
            )
        label = int(labels[row[i], col[i]])
        if label == 0:
            raise ValueError(
                f"free_space: seed point ({x_m} m, {y_m} m) lies in a blocked cell "
                f"(row {int(row[i])}, col {int(col[i])}); pick a point in free space"
            )
        seed_labels.append(label)
    return np.isin(labels, np.asarray(seed_labels))


def start_clearance(grid: Grid) -> NDArray[np.float64]:
    """float[rows, cols]: metres of clearance guaranteed everywhere in each cell (0 on blocked cells).

    A lower bound, valid for every point of a cell, on its distance to the nearest blocked cell (outside
    the grid counts as blocked): the centre-to-centre distance transform less a whole cell diagonal, since
    a point is at most half a diagonal from its cell's centre and the nearest blocked square's nearest
    point half a diagonal from that square's centre. The same bound as
    ``simserver.geometry.clearance_lower_bound`` over ``fleet.grid.distance_transform_m``.
    """
    edt_m = distance_transform_m(grid.blocked, grid.cell_m)
    return np.ascontiguousarray(np.maximum(edt_m - grid.cell_m * math.sqrt(2.0), 0.0))


def start_cells(grid: Grid, clearance_m: float) -> NDArray[np.bool_]:
    """bool[rows, cols]: the cells a random start with ``clearance_m`` of room may be drawn in.

    Free cells whose :func:`start_clearance` is at least ``clearance_m``: a body of that circumscribed
    radius placed anywhere in one touches no wall. This is exactly the set the simulator's random starts
    draw from (``simserver.world.random_poses``, before it picks one connected region of it); when it is
    empty no random start is possible, which ``fleet check`` reports as a ``sim.start_clearance_m`` error.
    ``ValueError`` for a negative or non-finite clearance.
    """
    if not (_is_number(clearance_m) and clearance_m >= 0):
        raise ValueError(f"start_cells: clearance_m must be a number of metres >= 0 (got {clearance_m!r})")
    blocked = np.asarray(grid.blocked, dtype=bool)
    return np.asarray((start_clearance(grid) >= clearance_m) & ~blocked, dtype=bool)
