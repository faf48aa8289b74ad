"""Map files: the ROS map_server loader.

:func:`load_map` reads a ROS ``map_server`` pair (a YAML file naming a PGM/PNG image, its resolution,
origin, ``negate``, ``occupied_thresh``, ``free_thresh`` and optional ``mode``) into a :class:`MapInfo`
holding a :class:`fleet.occupancy.Grid` at the image's native resolution, with which pixels are
occupied and which unknown. Unknown pixels count as blocked. Image row 0 is the top of the picture;
grid row 0 is the bottom (the map frame is y up). What the fleet then makes of the grid (the planning
grid, the free space, the map report) is :mod:`fleet.maps`'s.

Every malformed map raises :class:`MapError` (a ``ValueError``) with one line naming the file, the field and
the fix.
"""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from numpy.typing import NDArray
from PIL import Image, UnidentifiedImageError

from fleet.occupancy import Grid

#: ROS map_server's documented default thresholds, used when the YAML leaves them out.
DEFAULT_OCCUPIED_THRESH = 0.65
DEFAULT_FREE_THRESH = 0.196
MODES = ("trinary", "scale", "raw")
_KNOWN_FIELDS = ("image", "resolution", "origin", "negate", "occupied_thresh", "free_thresh", "mode")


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


_IMAGE_SUFFIXES = (".pgm", ".png", ".ppm", ".pbm", ".bmp", ".jpg", ".jpeg", ".gif", ".tif", ".tiff")


def _read_yaml(path: Path) -> dict[str, Any]:
    if path.suffix.lower() in _IMAGE_SUFFIXES:
        beside = path.with_suffix(".yaml")
        hint = f" ({beside.name} is beside it)" if beside.is_file() else ""
        raise MapError(
            f"{path}: this is the map's image, not its YAML; point at the map's YAML{hint}, the "
            "ROS map_server file that names this image with its resolution and origin"
        )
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
