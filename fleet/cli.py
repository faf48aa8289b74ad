"""The ``fleet`` command: run a fleet, check a config, benchmark the cores.

    fleet run CONFIG [--connect ENDPOINT] [--run-id ID] [--no-progress]
    fleet check CONFIG
    fleet bench {controller,sim} [--json]

Exit codes: 0 success, 1 a run or process failed, 2 a bad config or bad arguments (one line on stderr
naming the file, the field and the fix).
"""

from __future__ import annotations

import argparse
import subprocess
import sys

from fleet.proc import EXIT_CONFIG, EXIT_OK


def _cmd_run(ns: argparse.Namespace) -> int:
    from fleet.launcher import run_command

    return run_command(ns.config, run_id=ns.run_id, connect=ns.connect, progress=not ns.no_progress)


def _cmd_check(ns: argparse.Namespace) -> int:
    from fleet.config import ConfigError, load_config

    try:
        cfg = load_config(ns.config)
    except ConfigError as exc:
        print(exc, file=sys.stderr)
        return EXIT_CONFIG
    print(
        f"{ns.config}: ok ({len(cfg.robots)} robots, map {cfg.map.path}, {cfg.ticks} ticks of {cfg.sim.dt_s:g} s, "
        f"mode {cfg.sim.mode}, comms {cfg.comms.mode})"
    )
    return EXIT_OK


def _cmd_bench(ns: argparse.Namespace) -> int:
    # fleet/ reaches the cores only as processes (DESIGN, "Layout"), benchmarks included.
    module = {"controller": "controller.bench", "sim": "simserver.bench"}[ns.what]
    argv = [sys.executable, "-m", module] + (["--json"] if ns.json else [])
    return subprocess.call(argv)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="fleet", description="Searchfleet: cooperative multi-robot search and tracking"
    )
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    run = sub.add_parser(
        "run",
        help="start a router, the simulator, one controller per robot and a recorder",
        description="Run a fleet from one config; writes logs/<run_id>.mcap and prints a summary.",
    )
    run.add_argument("config", help="fleet config YAML (e.g. configs/demo.yaml)")
    run.add_argument(
        "--connect",
        metavar="ENDPOINT",
        help="use an existing zenoh router (e.g. tcp/127.0.0.1:7447) "
        "instead of starting one inside the launcher",
    )
    run.add_argument(
        "--run-id", help="run id (default: <config>-s<seed>-<date>-<pid>); keys live under fleet/<run-id>/"
    )
    run.add_argument("--no-progress", action="store_true", help="no progress bar")
    run.set_defaults(fn=_cmd_run)

    check = sub.add_parser("check", help="validate a config and its map without running anything")
    check.add_argument("config")
    check.set_defaults(fn=_cmd_check)

    bench = sub.add_parser("bench", help="benchmark the searcher's brain or the simulator (no network)")
    bench.add_argument("what", choices=("controller", "sim"))
    bench.add_argument("--json", action="store_true", help="print one JSON object")
    bench.set_defaults(fn=_cmd_bench)
    return p


def main(argv: list[str] | None = None) -> int:
    ns = build_parser().parse_args(argv)
    return int(ns.fn(ns))


if __name__ == "__main__":
    sys.exit(main())
