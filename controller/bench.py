"""Benchmark of one brain step: ``python -m controller.bench --json``.

:func:`bench_controller` times :meth:`controller.brain.Brain.step` for robot 0 of a team of R robots
(so R - 1 teammates in comms mode ``pose``: their footprints, observations and fills) with P particles,
on a planning grid, and returns one JSON object::

    {"controller": {"map": NAME, "cells": N, "clock": "wall" | "cpu",
                    "cases": [{"robots": R, "particles": P, "median_ms": ..., "p95_ms": ...}, ...]}}

One step is the whole tick: predict, reweight, resample, fields, forces, VFH+. With ``--mcl`` each
case also times, in a pass of its own after the plain brain's, a second brain whose robot localizes itself
(``controller.localization: mcl``, :mod:`controller.localize`: the MCL update on the tick's odometry and
scan on the map at its own resolution, then the step on its estimate), on the same inputs; the JSON then has ``mcl_median_ms`` and ``mcl_p95_ms`` beside each case's figures. The team drives as the
paper's searchers do, 0.2 m/s (2 cm a 0.1 s tick) along straight lines through free space, turning to a
new random heading before a wall, so each fill is reused for the ticks its robot stays in one cell and
recomputed when it moves on (every seventh tick or so per robot): the median is a tick whose fills are
cached, the 95th percentile one that refills. Scans are ray cast on the planning grid itself (SICK
LMS-200: 180 beams over 180 degrees, 8 m). Inputs are prepared before the clock starts; each case first
runs ``warmup`` untimed steps (numba's kernels compile or load from the cache on the first). Wall-clock time
(``time.perf_counter``), so a loaded machine reads slower, or with ``--cpu`` the process's CPU time
(``time.process_time``), which a shared machine's load moves less; the JSON says which (``clock``). The
benchmark is a measurement, never a test.

``--targets 1 2 4`` runs every case with that many targets too: one filter of P particles per target
(:class:`controller.multi.MultiBrain`, allocation ``pooled``), each filter's steps 1 to 4 and one field,
force and planner for the robot, which is what several intruders cost a searcher.

The default cases are R in 1, 2, 4, 8, 16 and P in 1000, 4000, 16000, 64000, less the largest (R x P
above 262,144 particle-robots, whose steps run to tens of milliseconds and say nothing the others do not).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import scipy.ndimage

from controller.brain import Brain, Observation, SensorGeometry, Teammate
from controller.localize import Localizer, localized
from controller.localize import mcl_params as mcl_params_of
from controller.multi import MultiBrain
from controller.params import BrainParams
from fleet.examples import MAPS
from fleet.grid import Grid, cast_scan, distance_transform_m

DEFAULT_ROBOTS = (1, 2, 4, 8, 16)
DEFAULT_PARTICLES = (1000, 4000, 16000, 64000)
MAX_ROBOT_PARTICLES = 262_144
DEFAULT_MAP = MAPS / "b2_tasc.yaml"  # the package's own copy: the benchmark runs from any folder

SPEED_MPS = 0.2
DT_S = 0.1
FOV_RAD = math.pi
SAMPLES = 180
RANGE_M = 8.0
CLEARANCE_M = 0.5


def default_cases(robots_list: Sequence[int], particles_list: Sequence[int]) -> list[tuple[int, int]]:
    """The (robots, particles) pairs to run: the cross product without the ones above the size limit."""
    return [(r, p) for r in robots_list for p in particles_list if r * p <= MAX_ROBOT_PARTICLES]


def _largest_free_component(grid: Grid) -> np.ndarray:
    labels, n = scipy.ndimage.label(~grid.blocked, structure=[[0, 1, 0], [1, 1, 1], [0, 1, 0]])
    if n == 0:
        raise ValueError("the map has no free cell")
    sizes = np.bincount(labels.ravel())
    sizes[0] = 0
    return labels == int(np.argmax(sizes))


def drive_team(grid: Grid, free: np.ndarray, robots: int, ticks: int, rng: np.random.Generator) -> np.ndarray:
    """(ticks, robots, 3) poses: straight runs at 0.2 m/s, a new random heading before a wall."""
    clear = distance_transform_m(grid.blocked, grid.cell_m)
    ok = free & (clear >= CLEARANCE_M)
    rows, cols = np.nonzero(ok)
    if rows.size == 0:
        raise ValueError(f"no free cell with {CLEARANCE_M} m clearance to start a robot on")
    k = rng.choice(rows.size, size=robots, replace=rows.size < robots)
    x, y = grid.center_of(rows[k], cols[k])
    pose = np.stack([x, y, rng.uniform(-math.pi, math.pi, robots)], axis=1)
    out = np.empty((ticks, robots, 3))
    step = SPEED_MPS * DT_S
    for t in range(ticks):
        out[t] = pose
        for i in range(robots):
            for _ in range(32):
                nx = pose[i, 0] + step * math.cos(pose[i, 2])
                ny = pose[i, 1] + step * math.sin(pose[i, 2])
                r, c = grid.cell_of(nx, ny)
                if grid.inside(r, c) and ok[int(r), int(c)]:
                    pose[i, 0], pose[i, 1] = nx, ny
                    break
                pose[i, 2] = rng.uniform(-math.pi, math.pi)
    return out


def bench_controller(
    grid: Grid,
    robots_list: Sequence[int] = DEFAULT_ROBOTS,
    particles_list: Sequence[int] = DEFAULT_PARTICLES,
    reps: int = 200,
    rng: np.random.Generator | None = None,
    *,
    map_name: str = "grid",
    warmup: int = 10,
    cases: Sequence[tuple[int, int]] | None = None,
    cpu: bool = False,
    mcl_grid: Grid | None = None,
    targets: Sequence[int] = (1,),
) -> dict[str, Any]:
    """Median and 95th percentile of one Brain.step per (robots, particles) case (module docstring),
    for each number of targets in ``targets`` (several: :class:`controller.multi.MultiBrain`, one filter
    of ``particles`` per target, allocation ``pooled``); with ``mcl_grid`` (the map at the laser's
    resolution) also of a step with MCL, side by side."""
    rng = rng if rng is not None else np.random.default_rng(0)
    clock = time.process_time if cpu else time.perf_counter
    free = _largest_free_component(grid)
    out_cases = []
    todo = cases if cases is not None else default_cases(robots_list, particles_list)
    for robots, particles, n_targets in [(r, p, k) for k in targets for r, p in todo]:
        ticks = warmup + reps
        poses = drive_team(grid, free, robots, ticks + 1, rng)
        params = BrainParams(particles=particles, comm_mode="pose")
        sensors = SensorGeometry(-FOV_RAD / 2, FOV_RAD / (SAMPLES - 1), RANGE_M, FOV_RAD, RANGE_M)
        brain_seed = int(rng.integers(2**63))
        brain_rng = np.random.default_rng(brain_seed)
        ids = [f"r{j}" for j in range(robots)]
        brain: Brain | MultiBrain = (
            Brain(grid, free, params, sensors, brain_rng)
            if n_targets == 1
            else MultiBrain(
                grid,
                free,
                params,
                sensors,
                brain_rng,
                None,
                [(f"t{k + 1}", k + 1) for k in range(n_targets)],
                ids,
                "r0",
            )
        )
        mate_targets = ((None, None),) * n_targets if n_targets > 1 else ()
        obs_list = []
        mates_list = []
        for t in range(ticks):
            x, y, th = poses[t + 1, 0]
            ranges = cast_scan(grid, float(x), float(y), float(th), FOV_RAD, SAMPLES, RANGE_M)
            obs_list.append(Observation(t, DT_S, float(x), float(y), float(th), ranges, ()))
            mates_list.append(
                [
                    Teammate(
                        robot_id=f"r{j}",
                        x_m=float(poses[t, j, 0]),
                        y_m=float(poses[t, j, 1]),
                        theta_rad=float(poses[t, j, 2]),
                        fov_rad=FOV_RAD,
                        range_m=RANGE_M,
                        priority=1.0,
                        target_xy=None,
                        particles_xy=None,
                        targets=mate_targets,
                    )
                    for j in range(1, robots)
                ]
            )
        times_ms, mcl_ms = [], []
        located = localizer = None
        if mcl_grid is not None:
            mcl_params = dataclasses.replace(params, localization="mcl")
            located = Brain(grid, free, mcl_params, sensors, np.random.default_rng(brain_seed))
            o = obs_list[0]
            angles = sensors.scan_angle_min_rad + sensors.scan_angle_increment_rad * np.arange(SAMPLES)
            localizer = Localizer(
                mcl_params_of(mcl_params), mcl_grid, grid, free, (o.x_m, o.y_m, o.theta_rad), angles, RANGE_M,
                np.random.default_rng(brain_seed + 1),
            )  # fmt: skip
        for t in range(ticks):
            t0 = clock()
            brain.step(obs_list[t], mates_list[t])
            dt_ms = (clock() - t0) * 1e3
            if t >= warmup:
                times_ms.append(dt_ms)
        if located is not None and localizer is not None:
            # a pass of its own after the plain brain's: a controller holds one brain, and two stepped
            # in turn evict each other's cloud, fills and maps from the caches
            for t in range(ticks):
                t0 = clock()
                located.step(localized(obs_list[t], localizer), mates_list[t])
                dt_ms = (clock() - t0) * 1e3
                if t >= warmup:
                    mcl_ms.append(dt_ms)
        a = np.asarray(times_ms)
        case = {
            "robots": int(robots),
            "particles": int(particles),
            "targets": int(n_targets),
            "median_ms": round(float(np.median(a)), 4),
            "p95_ms": round(float(np.percentile(a, 95)), 4),
        }
        if mcl_ms:
            case["mcl_median_ms"] = round(float(np.median(mcl_ms)), 4)
            case["mcl_p95_ms"] = round(float(np.percentile(mcl_ms, 95)), 4)
        out_cases.append(case)
    return {
        "controller": {
            "map": map_name,
            "cells": int(grid.rows * grid.cols),
            "clock": "cpu" if cpu else "wall",
            "cases": out_cases,
        }
    }


def format_table(result: dict[str, Any]) -> str:
    """A Markdown table of a :func:`bench_controller` result (for the README)."""
    c = result["controller"]
    mcl = any("mcl_median_ms" in case for case in c["cases"])
    head = "| robots | particles | median ms | p95 ms | targets |" + (
        " MCL median ms | MCL p95 ms |" if mcl else ""
    )
    lines = [f"map {c['map']}, {c['cells']} cells", "", head, "|" + " ---: |" * (head.count("|") - 1)]
    for case in c["cases"]:
        row = (
            f"| {case['robots']} | {case['particles']} | {case['median_ms']:.3f} | {case['p95_ms']:.3f} "
            f"| {case.get('targets', 1)} |"
        )
        if mcl:
            row += f" {case.get('mcl_median_ms', float('nan')):.3f} | {case.get('mcl_p95_ms', float('nan')):.3f} |"
        lines.append(row)
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    from fleet.maps import MapError, downsample, load_map

    ap = argparse.ArgumentParser(prog="python -m controller.bench", description=__doc__.splitlines()[0])
    ap.add_argument(
        "--map", default=str(DEFAULT_MAP), help="ROS map_server YAML (default: b2_tasc, 70 m x 19 m)"
    )
    ap.add_argument("--cell", type=float, default=0.15, help="planning cell, metres (paper: 0.15)")
    ap.add_argument("--robots", type=int, nargs="+", default=list(DEFAULT_ROBOTS))
    ap.add_argument("--particles", type=int, nargs="+", default=list(DEFAULT_PARTICLES))
    ap.add_argument(
        "--targets",
        type=int,
        nargs="+",
        default=[1],
        help="targets per case (several: one filter of --particles each, paper 6.7)",
    )
    ap.add_argument("--reps", type=int, default=200, help="timed steps per case")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--cpu", action="store_true", help="time on the process's CPU clock, not the wall clock")
    ap.add_argument("--json", action="store_true", help="print the JSON object only")
    ap.add_argument(
        "--mcl",
        action="store_true",
        help="also time each step with MCL (controller.localization: mcl), side by side",
    )
    args = ap.parse_args(argv)
    try:
        fine = load_map(args.map).grid
        grid = downsample(fine, args.cell)
    except (MapError, OSError) as exc:
        print(exc, file=sys.stderr)
        return 2
    result = bench_controller(
        grid,
        args.robots,
        args.particles,
        args.reps,
        np.random.default_rng(args.seed),
        map_name=Path(args.map).stem,
        cpu=args.cpu,
        mcl_grid=fine if args.mcl else None,
        targets=args.targets,
    )
    print(json.dumps(result) if args.json else format_table(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
