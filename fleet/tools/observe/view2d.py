"""The run in rerun's 2D view frame: pure numpy geometry the rerun module draws (no rerun here).

Rerun's 2D view draws y *down* and the map frame is y up (ROS, and the project's Grid), so every
position goes through :func:`to_view_xy` (``(x, y) -> (x, -y)``) and images are flipped to match (row 0
of an image is the top, the highest y). :func:`map_image` and :func:`density_image` are the map and a
particle cloud's density as images, :func:`scale_marks` the metre grid and scale bar,
:func:`view_bounds` the rectangle the 2D view is framed on, :func:`wide_layout` whether the map goes
above the plots rather than beside them; the rest places bodies, scans and footprints.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from fleet import wire
from fleet.density import DensityGrid
from fleet.occupancy import Grid
from fleet.proto import fleet_pb2 as pb
from fleet.tools.observe.views import MAP_GREYS, density_alpha

# the viewer's area for the map and the plots at a usual window (1600 x 900 less the viewer's bars)
NOMINAL_AREA_PX = (1600.0, 760.0)
MAP_SHARE = 0.6  # the map's share of the width beside the plots, or of the height above them


def to_view_xy(xy_m: ArrayLike) -> NDArray[np.float32]:
    """Map frame (y up) -> rerun's 2D view (y down): (x, y) -> (x, -y). Works on (2,) and (N, 2)."""
    out = np.array(xy_m, dtype=np.float32, copy=True)
    out[..., 1] *= -1.0
    return out


def map_image(grid: Grid, occupancy: NDArray[np.uint8] | None = None) -> NDArray[np.uint8]:
    """The grid as a greyscale image whose row 0 is the top of the map (the highest y).

    Free cells light, walls dark (:data:`fleet.tools.observe.views.MAP_GREYS`); with the wire's
    ``occupancy`` (``fleet.wire.OCC_*``) unknown cells mid grey and the outside a pale grey, apart from
    walls."""
    img = np.where(grid.blocked, MAP_GREYS[wire.OCC_WALL], MAP_GREYS[wire.OCC_FREE]).astype(np.uint8)
    if occupancy is not None:
        img[occupancy == wire.OCC_UNKNOWN] = MAP_GREYS[wire.OCC_UNKNOWN]
        img[occupancy == wire.OCC_OUTSIDE] = MAP_GREYS[wire.OCC_OUTSIDE]
    return np.ascontiguousarray(img[::-1])


def walls_image(grid: Grid, occupancy: NDArray[np.uint8] | None = None) -> NDArray[np.uint8]:
    """The walls alone as an RGBA image (row 0 the top), everything else transparent: drawn over the
    densities, so that a wall stays a crisp dark line under any cloud."""
    walls = np.asarray(grid.blocked) if occupancy is None else occupancy == wire.OCC_WALL
    img = np.zeros((*walls.shape, 4), dtype=np.uint8)
    img[walls] = (MAP_GREYS[wire.OCC_WALL],) * 3 + (255,)
    return np.ascontiguousarray(img[::-1])


def density_image(
    counts: NDArray[np.integer], rgb: tuple[int, int, int], free: NDArray[np.floating] | None = None
) -> NDArray[np.uint8]:
    """A cloud's density (counts[rows, cols], row 0 the lowest y) as an RGBA image whose row 0 is the
    top: the robot's colour, transparent where no particle is
    (:func:`~fleet.tools.observe.views.density_alpha`, ``free`` its free cells)."""
    c = np.asarray(counts)
    img = np.empty((*c.shape, 4), dtype=np.uint8)
    img[..., :3] = rgb
    img[..., 3] = density_alpha(c, free)
    return np.ascontiguousarray(img[::-1])


def density_translation(g: DensityGrid) -> tuple[float, float, float]:
    """Where a density image's top-left pixel corner goes in the view frame."""
    return float(g.origin_x_m), -float(g.origin_y_m + g.rows * g.cell_m), 0.0


def map_image_translation(grid: Grid) -> tuple[float, float, float]:
    """Where the image's top-left pixel corner goes in the view frame (the map's top-left corner)."""
    return float(grid.origin_x_m), -float(grid.origin_y_m + grid.rows * grid.cell_m), 0.0


def scale_bar_m(width_m: float) -> float:
    """A scale bar's length for a map ``width_m`` across: a fifth of it, rounded down to 1, 2, 5, 10,
    20 or 50 m (at least 1 m)."""
    return next((b for b in (50.0, 20.0, 10.0, 5.0, 2.0) if b <= width_m / 5.0), 1.0)


def scale_marks(grid: Grid) -> tuple[list[NDArray[np.float32]], NDArray[np.float32], list[float], str]:
    """View-frame lines of a metre grid over the map (every 1 m, or 5 m on a map over 30 m across), a
    scale bar under its lower left corner (a fifth of the width, rounded to 1, 2, 5, 10, 20 or 50 m) and
    where its label goes."""
    x0, y0 = float(grid.origin_x_m), float(grid.origin_y_m)
    x1, y1 = x0 + grid.cols * grid.cell_m, y0 + grid.rows * grid.cell_m
    step = 1.0 if max(x1 - x0, y1 - y0) <= 30.0 else 5.0
    lines = [
        to_view_xy([[x, y0], [x, y1]]) for x in np.arange(math.ceil(x0 / step) * step, x1 + 1e-9, step)
    ] + [to_view_xy([[x0, y], [x1, y]]) for y in np.arange(math.ceil(y0 / step) * step, y1 + 1e-9, step)]
    bar_m = scale_bar_m(x1 - x0)
    below = y0 - max(0.4, 0.02 * (y1 - y0))
    bar = to_view_xy([[x0, below], [x0 + bar_m, below]])
    label_xy = [float(x0 + bar_m / 2.0), float(-(below - max(0.4, 0.02 * (y1 - y0))))]
    return lines, bar, label_xy, f"{bar_m:g} m"


NOSE_M = 0.45  # the heading mark: from the body's centre this far ahead


def body_strip(
    x_m: float, y_m: float, theta_rad: float, length_m: float, width_m: float, nose_m: float = NOSE_M
) -> NDArray[np.float64]:
    """The body's outline and its heading mark as one line strip (8, 2), map frame: from the centre to
    the middle of the front edge, round the outline back to it, then on to the nose's tip. The same
    segments as the closed outline and a centre-to-tip line, in one strip that rerun takes as one
    array (a list of strips costs a conversion each)."""
    hl, hw = 0.5 * length_m, 0.5 * width_m
    local = np.array(
        [[0.0, 0.0], [hl, 0.0], [hl, hw], [-hl, hw], [-hl, -hw], [hl, -hw], [hl, 0.0], [nose_m, 0.0]]
    )
    c, s = math.cos(theta_rad), math.sin(theta_rad)
    return np.column_stack([x_m + c * local[:, 0] - s * local[:, 1], y_m + s * local[:, 0] + c * local[:, 1]])


def beam_angles(s: pb.SensorFrame) -> NDArray[np.float64]:
    """World angle of each beam: heading + angle_min + i * increment."""
    n = len(s.scan.ranges_m)
    return (
        s.odom.theta_rad + s.scan.angle_min_rad + s.scan.angle_increment_rad * np.arange(n, dtype=np.float64)
    )


def scan_endpoints(s: pb.SensorFrame, clip_m: float | None = None) -> NDArray[np.float64]:
    """(N, 2) beam end points in the map frame, ranges clipped to ``clip_m`` if given."""
    r = np.asarray(s.scan.ranges_m, dtype=np.float64)
    if clip_m is not None:
        r = np.minimum(r, clip_m)
    a = beam_angles(s)
    return np.column_stack([s.odom.x_m + r * np.cos(a), s.odom.y_m + r * np.sin(a)])


def footprint_polygon(s: pb.SensorFrame, range_m: float, fov_rad: float) -> NDArray[np.float64]:
    """The fiducial finder's unoccluded footprint as a closed polygon (map frame): the robot, then each
    beam inside the finder's field of view cut at min(beam range, finder range), then the robot again."""
    rel = s.scan.angle_min_rad + s.scan.angle_increment_rad * np.arange(len(s.scan.ranges_m))
    keep = np.abs(rel) <= 0.5 * fov_rad + 1e-9
    ends = scan_endpoints(s, clip_m=range_m)[keep]
    origin = np.array([[s.odom.x_m, s.odom.y_m]])
    return np.concatenate([origin, ends, origin])


def sighting_xy(s: pb.SensorFrame) -> NDArray[np.float64]:
    """Where each fiducial detection puts the target, (K, 2) in the map frame."""
    out = [
        (
            s.odom.x_m + f.range_m * math.cos(s.odom.theta_rad + f.bearing_rad),
            s.odom.y_m + f.range_m * math.sin(s.odom.theta_rad + f.bearing_rad),
        )
        for f in s.fiducials
    ]
    return np.asarray(out, dtype=np.float64).reshape(-1, 2)


def view_bounds(grid: Grid) -> tuple[tuple[float, float], tuple[float, float]]:
    """(x range, y range) of the view frame the 2D view is framed on: the map, the scale bar and its
    label under it, and a margin of 2 % of the map's longer side."""
    x0, y0 = float(grid.origin_x_m), float(grid.origin_y_m)
    w, h = grid.cols * grid.cell_m, grid.rows * grid.cell_m
    gap = max(0.4, 0.02 * h)
    margin = 0.02 * max(w, h)
    return (x0 - margin, x0 + w + margin), (-(y0 + h) - margin, -(y0 - 3.0 * gap) + margin)


def wide_layout(grid: Grid, area_px: tuple[float, float] = NOMINAL_AREA_PX) -> bool:
    """Whether the map shows larger above the plots than beside them (a long, low building such as B2),
    in a viewer of ``area_px``."""
    (x0, x1), (y0, y1) = view_bounds(grid)
    w, h = x1 - x0, y1 - y0
    W, H = area_px
    beside = min(MAP_SHARE * W / w, H / h)
    above = min(W / w, MAP_SHARE * H / h)
    return above > beside
