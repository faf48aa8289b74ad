"""Benchmark of the simulator core alone: simulated seconds per wall second of World.sense + World.step.

The performance budget (``docs/architecture.md``, "Performance budget"): with 4 laser Pioneers on
hospital_section, Stage 4.3 headless runs about 150x real time (1 robot 460x, 40 robots 15x); the
simulator must be at least 200x with 4 robots and faster than Stage at every team size. Usage::

    from simserver.bench import bench_sim
    rows = bench_sim(grid, (1, 4, 16, 40), seconds_sim=60.0, rng=np.random.default_rng(0), map_name="hospital_section")
    # [{"sim": {"map": "hospital_section", "robots": 4, "beams": 720, "rtf_median": ...}}, ...]

or ``python -m simserver.bench [MAP.yaml] [--seconds S] [--json]`` (a Markdown table, beside Stage's
figures on hospital_section, or one JSON object per line). Without a map it runs on the package's own
``b2_tasc`` building (:mod:`fleet.examples`), so it runs from any folder, unless Stage's floorplan is
beside the checkout (``../shared/maps/hospital_section.yaml``): then that one, the map the Stage
comparison script runs a bare ``fleet bench sim --json`` on. Each team starts at random
poses (0.5 m clearance, the target wandering among them), every robot driven by a trivial reactive
wanderer computed from its own scan *outside* the timed region, so the timing holds bodies, collisions,
scans, fiducials and the target, and nothing else. The run is cut into ``chunks`` equal slices; the
real-time factor of each slice is simulated seconds over wall seconds of sense + step, and the median
over the slices is reported (with the slowest and fastest) so a hiccup of the machine does not decide
the number. With ``--cpu`` the seconds are the process's CPU time (``time.process_time``) instead of the
wall clock's, which a shared machine's load moves less; each row says which (``clock``). Wall-clock
measurement lives here, never in a unit test.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from fleet.grid import Grid
from simserver.params import BodyParams, FiducialParams, LaserParams, TargetParams
from simserver.world import RobotSense, World, random_poses


def _reactive(frames: list[RobotSense]) -> dict[str, tuple[float, float]]:
    """A stand-in controller: drive on unless something is within 0.8 m ahead, turn to the open side."""
    out = {}
    for f in frames:
        r = f.ranges_m
        n = r.size
        third = max(1, n // 3)
        front = float(r[third : n - third].min())
        right = float(r[:third].mean())
        left = float(r[n - third :].mean())
        turn = 0.6 if left >= right else -0.6
        out[f.robot_id] = (0.4, 0.2 * turn) if front > 0.8 else (0.0, turn)
    return out


def bench_sim(
    grid: Grid,
    robots_list: Sequence[int] = (1, 4, 16, 40),
    seconds_sim: float = 60.0,
    rng: np.random.Generator | None = None,
    *,
    map_name: str = "map",
    dt_s: float = 0.1,
    chunks: int = 10,
    laser: LaserParams | None = None,
    cpu: bool = False,
) -> list[dict[str, dict[str, object]]]:
    """One ``{"sim": {...}}`` row per team size: map, robots, beams per tick, rtf_median (simulated
    seconds per wall second of World.sense + World.step, or per CPU second with ``cpu``), rtf_min,
    rtf_max, ticks, clock (``wall`` or ``cpu``)."""
    rng = np.random.default_rng(0) if rng is None else rng
    laser = LaserParams() if laser is None else laser
    clock = time.process_time if cpu else time.perf_counter
    rows: list[dict[str, dict[str, object]]] = []
    ticks = max(chunks, round(seconds_sim / dt_s))
    per_chunk = max(1, ticks // chunks)
    for n_rob in robots_list:
        poses = random_poses(grid, None, n_rob + 1, 0.5, rng)
        world = World(
            grid,
            [(f"r{i}", p) for i, p in enumerate(poses[:n_rob])],
            poses[n_rob],
            BodyParams(),
            laser,
            FiducialParams(),
            TargetParams(),
            dt_s,
            rng,
        )
        frames = world.sense()  # compiles / loads every kernel before timing
        world.step(_reactive(frames))
        rtfs = []
        for _ in range(chunks):
            wall = 0.0
            for _ in range(per_chunk):
                t0 = clock()
                frames = world.sense()
                t1 = clock()
                cmds = _reactive(frames)
                t2 = clock()
                world.step(cmds)
                t3 = clock()
                wall += (t1 - t0) + (t3 - t2)
            rtfs.append(per_chunk * dt_s / wall)
        rows.append(
            {
                "sim": {
                    "map": map_name,
                    "robots": int(n_rob),
                    "beams": int(n_rob * laser.samples),
                    "rtf_median": round(float(np.median(rtfs)), 1),
                    "rtf_min": round(float(min(rtfs)), 1),
                    "rtf_max": round(float(max(rtfs)), 1),
                    "ticks": int(per_chunk * chunks),
                    "clock": "cpu" if cpu else "wall",
                }
            }
        )
    return rows


# the performance budget's Stage figures: Stage 4.3 headless, laser Pioneers, hospital_section
STAGE_RTF = {1: 460.0, 4: 150.0, 40: 15.0}
STAGE_MAP = "hospital_section"


def table(rows: Sequence[dict[str, dict[str, object]]]) -> str:
    """The rows as a Markdown table beside Stage's figures (for the README)."""
    lines = [
        "| map | robots | beams/tick | rtf median | rtf min..max | Stage 4.3 |",
        "| --- | ---: | ---: | ---: | ---: | ---: |",
    ]
    for row in rows:
        r = row["sim"]
        # Stage's figures are for its hospital_section floorplan: beside another map they compare nothing
        on_stage_map = r["map"] == STAGE_MAP
        stage = STAGE_RTF.get(int(r["robots"])) if on_stage_map else None  # type: ignore[call-overload]
        lines.append(
            f"| {r['map']} | {r['robots']} | {r['beams']} | {r['rtf_median']}x | {r['rtf_min']}..{r['rtf_max']}x"
            f" | {f'{stage:.0f}x' if stage else '-'} |"
        )
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    from fleet.examples import MAPS
    from fleet.maps import MapError, load_map

    # beside a checkout with the shared floorplans, Stage's own (what the Stage comparison script runs
    # a bare `fleet bench sim --json` against); elsewhere the package's own building
    beside = Path(__file__).resolve().parents[2] / "shared" / "maps" / f"{STAGE_MAP}.yaml"
    default = beside if beside.is_file() else MAPS / "b2_tasc.yaml"
    ap = argparse.ArgumentParser(prog="python -m simserver.bench", description=__doc__.splitlines()[0])
    ap.add_argument(
        "map",
        nargs="?",
        default=str(default),
        help=f"ROS map_server YAML (default: {STAGE_MAP} from the shared floorplans beside the checkout, "
        "where they are, for the Stage comparison; else the package's b2_tasc, 70 m x 19 m)",
    )
    ap.add_argument("--seconds", type=float, default=60.0, help="simulated seconds per team size")
    ap.add_argument("--robots", type=int, nargs="+", default=[1, 4, 16, 40])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--cpu", action="store_true", help="time on the process's CPU clock, not the wall clock")
    ap.add_argument("--json", action="store_true", help="one JSON object per line instead of a table")
    args = ap.parse_args(argv)
    try:
        info = load_map(args.map)
    except MapError as exc:
        print(exc, file=sys.stderr)
        return 2
    rows = bench_sim(
        info.grid,
        args.robots,
        args.seconds,
        np.random.default_rng(args.seed),
        map_name=Path(args.map).stem,
        cpu=args.cpu,
    )
    if args.json:
        for row in rows:
            print(json.dumps(row))
    else:
        print(table(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
