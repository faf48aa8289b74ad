"""``fleet bench fleet``: the whole fleet in lockstep over zenoh, measured as a user runs it.

For R = 1, 2, 4, 8 coordinated robots on the paper's B2 building (``configs/b2_tasc.yaml``; robots 5 to
8 start further along the same corridors), one fleet run of a fixed number of ticks with the recorder
on, through the embedded router, exactly as ``fleet run`` starts it. One JSON line per R::

    {"fleet": {"robots": R, "ticks": N, "rtf": X, "cpu_ms_per_tick": {"simserver": ..., "controller": ...,
     "recorder": ...}, "ideal_rtf": Y, "efficiency": X / Y, "startup_s": S, "summary_s": T,
     "mcap_mb_per_sim_s": M, "startup_reused_s": U}}

- ``rtf``: sim time over the wall time from tick 0's clock to the final clock (start-up apart);
- ``cpu_ms_per_tick``: each process's user + system CPU from tick 0 to its exit (start-up and
  warm-up apart), per tick (``controller`` is the mean over the robots; ``launcher`` is the
  launcher with its embedded router, from tick 0 to the summary);
- ``ideal_rtf`` = cores x dt / (CPU per tick summed over every process): the rate if no process ever
  waited; ``efficiency`` = rtf / ideal_rtf;
- ``startup_s``: from the launcher's start to tick 0; ``summary_s``: from the final clock to the
  summary printed (every process done, the summary read);
- ``mcap_mb_per_sim_s``: the log's size per simulated second;
- ``startup_reused_s``: from the launcher's start to tick 0 for a trial on a reusable fleet
  (:mod:`fleet.tools.run.pool`, as the experiment runner runs trials) whose processes ran a trial before:
  its own router, credentials and nodes, no process started.

CPU figures hold still on a shared machine where wall-clock ones swing: compare them, side by side in
one run.
"""

from __future__ import annotations

import argparse
import io
import json
import os
import resource
import sys
import tempfile
import time
from pathlib import Path

from fleet.config import load_config
from fleet.examples import CONFIGS
from fleet.proc import EXIT_OK
from fleet.tools.formats.mcaplog import read_summary
from fleet.tools.run.launcher import Launcher
from fleet.tools.run.options import RunOptions

B2 = CONFIGS / "b2_tasc.yaml"  # the package's own copy: the benchmark runs from any folder
# The first four are b2_tasc.yaml's own; four more further along the two corridors.
EXTRA_STARTS = ((17.0, 5.35, 180.0), (29.0, 5.35, 0.0), (17.0, 13.65, 180.0), (29.0, 13.65, 0.0))
ROBOTS = (1, 2, 4, 8)


def overrides(robots: int, ticks: int, log_dir: Path) -> list[str]:
    sets = [f"sim.duration_s={ticks / 10}", "sim.dt_s=0.1", f"logging.dir={json.dumps(str(log_dir))}"]
    base = load_config(B2)
    listed = [
        {"id": r.id, "start": {"x_m": r.start.x_m, "y_m": r.start.y_m, "theta_deg": r.start.theta_deg}}
        for r in base.robots
        if r.start is not None
    ]
    listed += [
        {"id": f"r{len(listed) + i + 1}", "start": {"x_m": x, "y_m": y, "theta_deg": th}}
        for i, (x, y, th) in enumerate(EXTRA_STARTS)
    ]
    sets.append(f"robots={json.dumps(listed[:robots])}")
    return sets


def bench_one(robots: int, ticks: int) -> dict[str, object]:
    with tempfile.TemporaryDirectory(prefix="fleet-bench-") as tmp:
        folder = Path(tmp)
        cfg = load_config(B2, overrides(robots, ticks, folder / "logs"))
        from fleet.config import write_resolved

        path = write_resolved(cfg, folder)
        launcher = Launcher(
            RunOptions(cfg=cfg, config_path=path, run_id=f"bench-r{robots}"), err=io.StringIO()
        )
        result = launcher.run()
        after = resource.getrusage(resource.RUSAGE_SELF)
        summary = read_summary(result.mcap_path, cfg.robot_ids)
        done_at = time.monotonic()
        if result.code != EXIT_OK or launcher.first_clock_at is None or launcher.final_clock_at is None:
            raise RuntimeError(f"the fleet of {robots} robots failed: {'; '.join(result.failures)}")
        run_wall_s = launcher.final_clock_at - launcher.first_clock_at
        n = summary.ticks
        sim_s = n * cfg.sim.dt_s
        cpu = result.cpu_run_s
        launcher_s = (after.ru_utime + after.ru_stime) - (launcher.own_cpu_at_tick0_s or 0.0)
        ctl = [v for k, v in cpu.items() if k.startswith("controller/")]
        per_tick = {
            "simserver": 1e3 * cpu.get("simserver/sim", 0.0) / n,
            "controller": 1e3 * (sum(ctl) / len(ctl)) / n if ctl else 0.0,
            "recorder": 1e3 * cpu.get("recorder/rec", 0.0) / n,
            "launcher": 1e3 * launcher_s / n,
        }
        total_ms = (
            per_tick["simserver"]
            + per_tick["recorder"]
            + per_tick["launcher"]
            + per_tick["controller"] * len(ctl)
        )
        cores = len(os.sched_getaffinity(0))
        rtf = sim_s / run_wall_s
        ideal = cores * cfg.sim.dt_s * 1e3 / total_ms
        return {
            "fleet": {
                "robots": robots,
                "ticks": n,
                "rtf": round(rtf, 2),
                "cpu_ms_per_tick": {k: round(v, 3) for k, v in per_tick.items()},
                "cpu_ms_per_tick_total": round(total_ms, 3),
                "ideal_rtf": round(ideal, 2),
                "efficiency": round(rtf / ideal, 3),
                "startup_s": round(launcher.first_clock_at - launcher.started_at, 3),
                "summary_s": round(done_at - launcher.final_clock_at, 3),
                "mcap_mb_per_sim_s": round(result.mcap_path.stat().st_size / 1e6 / sim_s, 4),
            }
        }


def reused_startup_s(robots: int, ticks: int = 10) -> float:
    """Start-up to tick 0 of the second of two short trials on one reusable fleet."""
    from fleet.config import write_resolved
    from fleet.tools.run.pool import ProcessPool

    with tempfile.TemporaryDirectory(prefix="fleet-bench-pool-") as tmp:
        folder = Path(tmp)
        pool = ProcessPool(folder / "pool")
        try:
            cfg = load_config(B2, overrides(robots, ticks, folder / "logs"))
            path = write_resolved(cfg, folder)
            startup = 0.0
            for i in range(2):
                run_id = f"bench-pool-r{robots}-{i}"
                options = RunOptions(cfg=cfg, config_path=path, run_id=run_id)
                launcher = Launcher(options, err=io.StringIO(), pool=pool)
                result = launcher.run()
                if result.code != EXIT_OK or launcher.first_clock_at is None:
                    raise RuntimeError(
                        f"the reused fleet of {robots} robots failed: {'; '.join(result.failures)}"
                    )
                startup = launcher.first_clock_at - launcher.started_at
            return startup
        finally:
            pool.close()


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m fleet.tools.experiments.bench", description=__doc__.split("\n\n")[0]
    )
    p.add_argument(
        "--ticks", type=int, default=300, help="ticks per fleet run (default 300: 30 s of sim time)"
    )
    p.add_argument("--robots", type=int, nargs="*", default=list(ROBOTS), help="team sizes (default 1 2 4 8)")
    p.add_argument("--json", action="store_true", help="one JSON line per team size (the default output too)")
    ns = p.parse_args(argv)
    for r in ns.robots:
        line = bench_one(r, ns.ticks)
        line["fleet"]["startup_reused_s"] = round(reused_startup_s(r), 3)  # type: ignore[index]
        print(json.dumps(line), flush=True)
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
