"""Grid geometry shared by the simulator and the searchers, in one import.

One implementation of everything that reasons about cells, so the simulator's SICK scans, bodies and
fiducial occlusion, the target's path planning and the searchers' fields and footprints agree cell for
cell. It lives in four modules, each named for its job, and this module re-exports their public
functions:

- :mod:`fleet.occupancy`: the occupancy grid itself (:class:`Grid`, plain numpy, no numba);
- :mod:`fleet.cells`: the scalar arithmetic every compiled loop shares (world to grid units and cells,
  the angle wraps);
- :mod:`fleet.flood`: the 4-connected flood fill of the paper's section 3.1 (map distance), the
  reachable free space, connected regions and the distance transform;
- :mod:`fleet.rays`: ray casting for the laser and for a teammate's sensor footprint, and line of sight.

Conventions (used everywhere in the project):

- ``Grid.blocked[row, col]`` is a bool array; ``True`` means a robot or the target cannot be there
  (occupied or unknown). Row 0 is the *lowest* y: the map frame is y up, as in ROS.
- Cell ``(row, col)`` spans ``x in [origin_x_m + col*cell_m, origin_x_m + (col+1)*cell_m)`` and likewise
  in y; its centre is at ``+0.5`` cell.
- Outside the array counts as blocked.

Public API::

    grid_units(coord_m, origin_m, cell_m) -> float        (numba; also callable from Python)
    cell_index(coord_m, origin_m, cell_m) -> int          (numba; Grid.cell_of is its array form)
    cell_center_m(index, origin_m, cell_m) -> float       (numba; Grid.center_of is its array form)
    wrap_angle_rad(angle_rad) -> float or float64[N]      (numba; scalars and arrays)
    fold_angle_rad(angle_rad) -> float                    (numba)
    cast_ray_m(flat, rows, cols, cell_m, origin_x_m, origin_y_m, x_m, y_m, angle_rad,
               range_max_m) -> float                      (numba: one ray, for other compiled loops)
    ray_grid(grid) -> (flat, rows, cols, cell_m, origin_x_m, origin_y_m)   (cast_ray_m's grid arguments)
    flood_fill(blocked, start_rc) -> int32[R, C]
    reachable(blocked, seeds_rc) -> bool[R, C]
    label_regions(mask, eight=False) -> (int32[R, C], count)
    distance_transform_m(blocked, cell_m) -> float64[R, C]
    cast_rays(grid, origin_x_m, origin_y_m, angle_rad, range_max_m) -> float64[N]
    cast_scan(grid, x_m, y_m, theta_rad, fov_rad, samples, range_max_m) -> float64[samples]
    scan_angles_rad(theta_rad, fov_rad, samples) -> float64[samples]
    line_of_sight(grid, x0_m, y0_m, x1_m, y1_m) -> bool[N]
    line_of_sight_unchecked(grid, x0_m, y0_m, x1_m, y1_m) -> bool[N]   (one origin, no checks)
    cast_rays_unchecked(grid, origin_x_m, origin_y_m, angle_rad, range_max_m) -> float64[N]

The breadth-first searches and the grid traversal are numba kernels (``cache=True``, so a process after
the first loads them from ``__pycache__`` instead of compiling); the public functions are plain Python
wrappers that validate their inputs and raise ``ValueError`` with a message naming the argument. Each
process compiles (or loads) them before its first tick by running one real step of its own work
(``controller.warmup``, ``simserver.world.warm_up``), so exactly the signatures a run uses are ready.
Importing any of these modules first sets numba up for the process (:mod:`fleet.numba_setup`: no BLAS
probe, lean cache loads).
"""

from __future__ import annotations

from fleet.cells import cell_center_m, cell_index, fold_angle_rad, grid_units, wrap_angle_rad
from fleet.flood import distance_transform_m, flood_fill, label_regions, reachable
from fleet.occupancy import Grid
from fleet.rays import (
    cast_ray_m,
    cast_rays,
    cast_rays_unchecked,
    cast_scan,
    line_of_sight,
    line_of_sight_unchecked,
    ray_grid,
    scan_angles_rad,
)

__all__ = [
    "Grid",
    "cast_ray_m",
    "cast_rays",
    "cast_rays_unchecked",
    "cast_scan",
    "cell_center_m",
    "cell_index",
    "distance_transform_m",
    "flood_fill",
    "fold_angle_rad",
    "grid_units",
    "label_regions",
    "line_of_sight",
    "line_of_sight_unchecked",
    "ray_grid",
    "reachable",
    "scan_angles_rad",
    "wrap_angle_rad",
]
