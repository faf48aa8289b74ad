"""Occupancy maps as the fleet uses them: the planning grid, the reachable free space, the map report.

The paper's searchers plan on an occupancy grid of 15 cm cells (section 5.4, experiment B2) and measure
map distance by a 4-connected flood fill over it (section 3.1); its particles live in the "traversible free
space" (section 5.1). This module turns a loaded map (:func:`load_map`, the ROS map_server loader of
:mod:`fleet.mapfile`, re-exported here with :class:`MapInfo` and :class:`MapError`) into that grid:

- :func:`downsample` coarsens a grid to the planning cell size. A coarse cell is blocked if *any* fine
  pixel in it is blocked, so a wall one pixel thin stays closed and particles and robots never leak
  through it; a partial cell at the far border is padded as blocked.
- :func:`free_space` is the space a target can occupy: the free cells 4-connected to the searchers'
  start points (a white exterior around a building, or a closed-off room, is not part of it).
- :func:`start_clearance` and :func:`start_cells` are where a random start pose may be drawn: the cells
  every point of which is at least a given clearance from every wall. The config check
  (``fleet check``) and the simulator's random starts use them, so the two never disagree.
- :func:`resolve` applies the config's ``map.exterior`` (``outside``: free space connected to the image
  border is neither searched nor driven) and ``map.unknown`` (``blocked`` or ``free``) and keeps what each
  cell is (free, wall, unknown, outside); :func:`map_report` is ``fleet check``'s report of it, with the
  warning when free space touches the image border; :func:`planning_grid` is the searchers' grid, with
  ``map.min_obstacle_px``'s speckle removal (:func:`despeckle`) before the downsampling.

Typical use::

    info = load_map("configs/maps/b2_tasc.yaml")
    grid = downsample(info.grid, 0.15)
    space = free_space(grid, [(3.0, 5.3), (5.0, 5.3)])

A malformed map file raises :class:`MapError` (a ``ValueError``) with one line naming the file, the field
and the fix.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from fleet.grid import Grid, distance_transform_m, label_regions
from fleet.mapfile import MapError, MapInfo, _is_number, load_map

__all__ = [
    "CELL_FREE",
    "CELL_OUTSIDE",
    "CELL_UNKNOWN",
    "CELL_WALL",
    "MapError",
    "MapInfo",
    "MapReport",
    "ResolvedMap",
    "border_free_cells",
    "despeckle",
    "downsample",
    "free_space",
    "load_map",
    "map_report",
    "resolve",
    "start_cells",
    "start_clearance",
]

_INTEGER_MULTIPLE_TOL = 1e-6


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
    labels, _ = label_regions(~np.asarray(grid.blocked, dtype=bool))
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


# ---------------------------------------------------------------------------------------------------------
# what the cells are: free, wall, unknown, outside

#: Cell kinds of :class:`ResolvedMap` (``kind``): free space, a wall (occupied pixel), an unknown pixel, and
#: free space connected to the image border taken as outside the building (``map.exterior: outside``).
CELL_FREE, CELL_WALL, CELL_UNKNOWN, CELL_OUTSIDE = 0, 1, 2, 3
EXTERIOR_MODES = ("free", "outside")
UNKNOWN_MODES = ("blocked", "free")


def border_free_cells(free: NDArray[np.bool_]) -> int:
    """How many cells of the outermost ring of ``free`` (bool[rows, cols]) are free."""
    f = np.asarray(free, dtype=bool)
    if f.size == 0:
        return 0
    ring = np.zeros_like(f)
    ring[0, :] = ring[-1, :] = ring[:, 0] = ring[:, -1] = True
    return int(np.count_nonzero(f & ring))


def exterior(free: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """bool[rows, cols]: the free cells 4-connected to the image border (an exterior drawn as free)."""
    f = np.asarray(free, dtype=bool)
    labels, _ = label_regions(f)
    edge = np.concatenate([labels[0, :], labels[-1, :], labels[:, 0], labels[:, -1]])
    edge = np.unique(edge[edge > 0])
    return np.isin(labels, edge) if edge.size else np.zeros_like(f)


def despeckle(occupied: NDArray[np.bool_], min_px: int) -> NDArray[np.bool_]:
    """``occupied`` without its obstacle blobs (8-connected) of fewer than ``min_px`` pixels (0: unchanged).

    ``map.min_obstacle_px``: a scanned or hand-drawn map often carries single dark pixels in open floor
    (sensor noise, dust); downsampled with "any pixel blocks the cell" each blocks a whole planning cell.
    Applied to the planning grid only: the simulated laser still sees every pixel.
    """
    occ = np.asarray(occupied, dtype=bool)
    if min_px <= 1 or not occ.any():
        return occ.copy()
    labels, n = label_regions(occ, eight=True)
    sizes = np.bincount(labels.ravel(), minlength=n + 1)
    small = sizes < min_px
    small[0] = False
    return occ & ~small[labels]


@dataclass(frozen=True, eq=False)
class ResolvedMap:
    """A loaded map with ``map.exterior`` and ``map.unknown`` applied, at the image's native resolution.

    ``grid.blocked`` is what the fleet drives and searches in: walls, unknown cells when ``unknown`` is
    ``blocked``, and the outside when ``exterior`` is ``outside``. ``kind`` (uint8, grid orientation) says
    what each cell is (``CELL_FREE``, ``CELL_WALL``, ``CELL_UNKNOWN``, ``CELL_OUTSIDE``), for reports,
    errors and pictures. With the defaults (``free``, ``blocked``) ``grid`` equals ``MapInfo.grid``.
    """

    info: MapInfo
    grid: Grid
    kind: NDArray[np.uint8]
    exterior: str
    unknown: str


def resolve(info: MapInfo, exterior_mode: str = "free", unknown_mode: str = "blocked") -> ResolvedMap:
    """Apply ``map.exterior`` (``free`` | ``outside``) and ``map.unknown`` (``blocked`` | ``free``).

    ``outside``: the free cells 4-connected to the image border (with unknown cells counted as free when
    ``unknown`` is ``free``) are neither searched nor driven: blocked, and reported as outside, not as
    walls. ``ValueError`` for another mode.
    """
    if exterior_mode not in EXTERIOR_MODES:
        raise ValueError(f"map.exterior must be one of {', '.join(EXTERIOR_MODES)} (got {exterior_mode!r})")
    if unknown_mode not in UNKNOWN_MODES:
        raise ValueError(f"map.unknown must be one of {', '.join(UNKNOWN_MODES)} (got {unknown_mode!r})")
    kind = np.full(info.occupied.shape, CELL_FREE, dtype=np.uint8)
    kind[info.unknown] = CELL_UNKNOWN
    kind[info.occupied] = CELL_WALL
    open_ = ~info.occupied & (~info.unknown if unknown_mode == "blocked" else True)
    if exterior_mode == "outside":
        out = exterior(open_)
        kind[out] = CELL_OUTSIDE
        open_ = open_ & ~out
    if exterior_mode == "free" and unknown_mode == "blocked":
        grid = info.grid
    else:
        g = info.grid
        grid = Grid(
            blocked=np.ascontiguousarray(~open_),
            cell_m=g.cell_m,
            origin_x_m=g.origin_x_m,
            origin_y_m=g.origin_y_m,
        )
    return ResolvedMap(info=info, grid=grid, kind=kind, exterior=exterior_mode, unknown=unknown_mode)


def cell_kind_at(resolved: ResolvedMap, x_m: float, y_m: float) -> int | None:
    """The kind of the native cell holding a point, or None outside the image."""
    row, col = resolved.grid.cell_of(x_m, y_m)
    if not bool(resolved.grid.inside(row, col)):
        return None
    return int(resolved.kind[int(row), int(col)])


KIND_WORDS = {
    CELL_WALL: "inside a wall",
    CELL_UNKNOWN: "in an unknown cell",
    CELL_OUTSIDE: "outside the building",
}


@dataclass(frozen=True)
class MapReport:
    """What ``fleet check`` says about a map (:func:`map_report`); ``lines()`` prints it."""

    path: Path
    width_m: float
    height_m: float
    cols: int
    rows: int
    resolution_m: float
    shares: dict[str, float]
    components: int
    largest_m2: float
    reachable_m2: float
    start_m2: float
    start_clearance_m: float
    border_free: int
    exterior: str
    warnings: tuple[str, ...]

    def lines(self) -> list[str]:
        s = self.shares
        out = [
            f"map {self.path}",
            f"  size        {self.width_m:.2f} x {self.height_m:.2f} m, {self.cols} x {self.rows} cells of "
            f"{self.resolution_m:g} m",
            "  cells       "
            + ", ".join(f"{name} {100.0 * s[name]:.1f} %" for name in ("free", "wall", "unknown", "outside")),
            f"  free space  {self.components} 4-connected component(s), the largest {self.largest_m2:.1f} m^2",
            f"  reachable   {self.reachable_m2:.1f} m^2 (the free space connected to the searchers' starts)",
            f"  starts      random starts land on {self.start_m2:.1f} m^2 (cells with "
            f"{self.start_clearance_m:g} m clearance)",
        ]
        out += [f"  warning: {w}" for w in self.warnings]
        return out


def map_report(
    resolved: ResolvedMap,
    seeds_xy: Sequence[Sequence[float]],
    start_clearance_m: float,
) -> MapReport:
    """The map as the fleet sees it: size, resolution, the share of free / wall / unknown / outside
    cells, the free components, the reachable area (from ``seeds_xy``, e.g. the starts; the largest
    component without seeds), where random starts can land, and a warning when free space touches the
    image border while ``map.exterior`` is ``free`` (an exterior counted as free space)."""
    g = resolved.grid
    kind = resolved.kind
    total = max(kind.size, 1)
    cell_area = g.cell_m * g.cell_m
    free = ~np.asarray(g.blocked, dtype=bool)
    shares = {
        "free": float(np.count_nonzero(free)) / total,
        "wall": float(np.count_nonzero(kind == CELL_WALL)) / total,
        "unknown": float(np.count_nonzero((kind == CELL_UNKNOWN) & ~free)) / total,
        "outside": float(np.count_nonzero(kind == CELL_OUTSIDE)) / total,
    }
    labels, n = label_regions(free)
    sizes = np.bincount(labels.ravel(), minlength=n + 1)[1:] if n else np.zeros(0, dtype=np.int64)
    largest = int(sizes.max()) if n else 0
    seed_labels = set()
    for x_m, y_m in seeds_xy:
        row, col = g.cell_of(float(x_m), float(y_m))
        if bool(g.inside(row, col)) and labels[int(row), int(col)] > 0:
            seed_labels.add(int(labels[int(row), int(col)]))
    if not seed_labels and n:
        seed_labels = {int(np.argmax(sizes)) + 1}
    reach_mask = np.isin(labels, np.asarray(sorted(seed_labels), dtype=np.int64))
    reachable = int(np.count_nonzero(reach_mask))
    starts = int(np.count_nonzero(start_cells(g, start_clearance_m) & reach_mask))
    border = border_free_cells(free)
    edge_labels = set(
        np.unique(np.concatenate([labels[0], labels[-1], labels[:, 0], labels[:, -1]])).tolist()
    )
    edge_labels.discard(0)
    warnings = []
    if border and resolved.exterior == "free":
        if edge_labels and not (seed_labels & edge_labels):
            warnings.append(
                f"free space touches the image border ({border} border cells) apart from the searched "
                "space: an exterior drawn as free (white around the building) counts as free space, where "
                "random starts and the target can land; set map.exterior: outside"
            )
        else:
            warnings.append(
                f"the searched free space runs to the image border ({border} border cells): the border is "
                "taken as a wall (Stage's floorplan boundary); if that white is an exterior around the "
                "building, set map.exterior: outside, or close the building's outline in the image"
            )
    if n == 0:
        warnings.append("the map has no free cell")
    return MapReport(
        path=resolved.info.path,
        width_m=g.cols * g.cell_m,
        height_m=g.rows * g.cell_m,
        cols=g.cols,
        rows=g.rows,
        resolution_m=g.cell_m,
        shares=shares,
        components=int(n),
        largest_m2=largest * cell_area,
        reachable_m2=reachable * cell_area,
        start_m2=starts * cell_area,
        start_clearance_m=float(start_clearance_m),
        border_free=border,
        exterior=resolved.exterior,
        warnings=tuple(warnings),
    )


def planning_grid(fine: Grid, cell_m: float, min_obstacle_px: int = 0) -> Grid:
    """The planning grid the searchers use: ``fine`` (the simulator's map) without obstacle blobs of fewer
    than ``min_obstacle_px`` pixels (:func:`despeckle`, ``map.min_obstacle_px``), downsampled to ``cell_m``
    (:func:`downsample`). With ``min_obstacle_px`` 0 it is ``downsample(fine, cell_m)``."""
    if min_obstacle_px > 1:
        fine = Grid(
            blocked=np.ascontiguousarray(despeckle(fine.blocked, min_obstacle_px)),
            cell_m=fine.cell_m,
            origin_x_m=fine.origin_x_m,
            origin_y_m=fine.origin_y_m,
        )
    return downsample(fine, cell_m)


def planning_kinds(
    resolved: ResolvedMap, cell_m: float, min_obstacle_px: int = 0
) -> tuple[Grid, NDArray[np.uint8]]:
    """The planning grid (:func:`planning_grid` of the resolved map) and what each of its blocked cells is:
    a wall if any wall pixel (after :func:`despeckle`) is in it or it sticks out past the image, else
    unknown if an unknown pixel blocks it, else outside."""
    grid = planning_grid(resolved.grid, cell_m, min_obstacle_px)
    g = resolved.grid
    kinds = np.full(grid.blocked.shape, CELL_FREE, dtype=np.uint8)
    wall = resolved.kind == CELL_WALL
    if min_obstacle_px > 1:
        wall = despeckle(wall, min_obstacle_px)
    layers = [
        (CELL_OUTSIDE, resolved.kind == CELL_OUTSIDE),
        (CELL_UNKNOWN, (resolved.kind == CELL_UNKNOWN) & np.asarray(g.blocked, dtype=bool)),
        (CELL_WALL, wall),
    ]
    for kind, mask in layers:
        coarse = downsample(Grid(np.ascontiguousarray(mask), g.cell_m, g.origin_x_m, g.origin_y_m), cell_m)
        kinds[coarse.blocked] = kind
    pad = downsample(Grid(np.zeros_like(wall), g.cell_m, g.origin_x_m, g.origin_y_m), cell_m).blocked
    kinds[pad] = CELL_WALL
    kinds[~grid.blocked] = CELL_FREE
    return grid, kinds
