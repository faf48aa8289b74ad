"""Compile before the first tick: real brain steps on a tiny world.

The searcher's process (``docs/architecture.md``, "Processes") runs them before it joins the run.

The brain's loops are numba kernels (each beside its paper step; ``cache=True``). numba compiles a
kernel for the exact types of its arguments on the first call that uses them, 2 to 3 s for the lot on
a cold cache, which in a lockstep run would land in tick 0 and time the simulator out. So the process
runs :func:`warm_up` before it declares its liveliness token: a few real :meth:`Brain.step` calls on a
tiny room, with the run's own parameters and sensor geometry, going through the same code as the run
and hence compiling (or loading from the cache) exactly the signatures the run will call. The kernels'
types do not depend on the map's size, the cloud's size or the number of teammates, only on which
paths a step takes, so the steps take each path a run can take:

- tick 0 alone (as every run's tick 0: no teammate has shared yet), the target unseen: negative
  information, resampling the survivors, eq. 5;
- tick 1 with a teammate, when ``comm_mode`` has teammates (its footprint, its fill, eqs. 6 to 8, its
  shared particles in ``particles`` mode);
- tick 2 with the target detected: positive information and its resampling or reseed.

(Respawning a cleared cloud calls the footprint test again, on arrays of the same types.) With
``localization: mcl`` a localizer on the same room takes a first scan, a move and a turn
(``controller.localize``'s kernels).

The cloud is given a high prior speed (a hypothesis moving more than a cell a tick), so that some
particles' segments meet a wall and take the motion model's exact traversal. Only values differ from a
run, never types: the parameters are copied with ``dataclasses.replace``.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from controller.brain import Brain, Detection, Observation, SensorGeometry, Teammate
from controller.localize import localized, new_localizer
from controller.params import BrainParams
from fleet.config import FleetConfig
from fleet.grid import Grid, cast_scan
from fleet.maps import free_space

ROOM_M = (4.5, 3.0)  # the tiny world: a room of 30 x 20 cells at 0.15 m
CELL_M = 0.15
TICK_S = 0.1


def tiny_room() -> Grid:
    """A 4.5 m x 3 m room with a pillar: walls for particles to run into, a corner out of sight."""
    cols, rows = round(ROOM_M[0] / CELL_M), round(ROOM_M[1] / CELL_M)
    blocked = np.zeros((rows, cols), dtype=bool)
    blocked[0, :] = blocked[-1, :] = True
    blocked[:, 0] = blocked[:, -1] = True
    blocked[8:12, 20:22] = True
    return Grid(blocked, CELL_M)


def warm_up(params: BrainParams, sensors: SensorGeometry, teammates: int) -> Brain:
    """Run the steps of the module docstring on :func:`tiny_room`; returns the brain (for tests).

    ``params`` and ``sensors`` are the run's; ``teammates`` how many the robot has in its comm mode.
    """
    grid = tiny_room()
    x_m, y_m = 1.0, 1.5
    free = free_space(grid, np.array([[x_m, y_m]]))  # as the node builds its brain's free space
    fast = dataclasses.replace(params, prior_speed_mps=max(params.prior_speed_mps, 3.0 * CELL_M / TICK_S))
    brain = Brain(grid, free, fast, sensors, np.random.default_rng(0))
    fov = sensors.fiducial_fov_rad
    mate = Teammate(
        robot_id="warm-up mate",
        x_m=3.5,
        y_m=2.2,
        theta_rad=math.pi,
        fov_rad=fov,
        range_m=sensors.fiducial_range_m,
        priority=1.0,
        target_xy=None,
        particles_xy=np.array([[4.0, 2.5], [3.8, 0.6]]) if params.comm_mode == "particles" else None,
    )
    mates = [mate] if teammates > 0 and params.comm_mode != "none" else []
    target = Detection(
        target_id=params.target_fiducial_id or 0, range_m=1.0, bearing_rad=0.0, heading_rad=0.5
    )
    script: list[tuple[float, tuple[Detection, ...], list[Teammate]]] = [
        (0.0, (), []),
        (0.1, (), mates),
        (0.2, (target,), mates),
    ]
    for tick, (theta_rad, detections, with_mates) in enumerate(script):
        brain.step(_observation(grid, sensors, tick, x_m, y_m, theta_rad, detections), with_mates)
    if params.localization == "mcl":  # its kernels too: a first update, a move and a turn on the spot
        first = _observation(grid, sensors, 0, x_m, y_m, 0.0, ())
        localizer = new_localizer(params, brain, first, np.random.default_rng(0))
        assert localizer is not None
        for dx_m, theta_rad in ((0.0, 0.0), (0.2, 0.0), (0.2, 0.3)):
            localized(_observation(grid, sensors, 0, x_m + dx_m, y_m, theta_rad, ()), localizer)
    return brain


def _observation(
    grid: Grid,
    sensors: SensorGeometry,
    tick: int,
    x_m: float,
    y_m: float,
    theta_rad: float,
    detections: tuple[Detection, ...],
) -> Observation:
    """A sense frame as the node builds it: the scan ray cast on the grid, as float64."""
    n = round(2 * abs(sensors.scan_angle_min_rad) / sensors.scan_angle_increment_rad) + 1
    fan = sensors.scan_angle_increment_rad * (n - 1)
    ranges = cast_scan(grid, x_m, y_m, theta_rad, fan, max(n, 2), sensors.scan_range_max_m)
    return Observation(
        tick=tick,
        dt_s=TICK_S,
        x_m=x_m,
        y_m=y_m,
        theta_rad=theta_rad,
        scan_ranges_m=np.asarray(ranges, dtype=np.float64),
        detections=detections,
    )


def sensor_geometry(cfg: FleetConfig) -> SensorGeometry:
    """The sensors as the config gives them (the simulator's laser: beam 0 at -fov/2)."""
    laser, fiducial = cfg.sensors.laser, cfg.sensors.fiducial
    fov = math.radians(laser.fov_deg)
    return SensorGeometry(
        scan_angle_min_rad=-0.5 * fov,
        scan_angle_increment_rad=fov / (laser.samples - 1),
        scan_range_max_m=laser.range_max_m,
        fiducial_fov_rad=math.radians(fiducial.fov_deg),
        fiducial_range_m=fiducial.range_max_m,
    )


def warm_for(cfg: FleetConfig) -> None:
    """Load (or compile) the kernels a searcher of ``cfg`` calls, by the warm-up each searcher runs
    (:func:`warm_up`): a standing fork server (``fleet.tools.run.spawner``) runs it
    once, and every searcher it forks finds them loaded."""
    teammates = len(cfg.robot_ids) - 1 if cfg.comms.mode != "none" else 0
    warm_up(BrainParams.from_config(cfg, cfg.robot_ids[0]), sensor_geometry(cfg), teammates)
