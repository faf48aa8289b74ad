"""The ``fleet`` command: run a fleet, check a config, benchmark the cores.

    fleet run CONFIG [--set PATH=VALUE ...] [--connect ENDPOINT | --zenoh-config FILE] [--run-id ID] [--no-progress]
              [--viewer [--viewer-url URL]] [--foxglove [PORT]]
              [--listen tls/ADDR:PORT --certs DIR [--remote-robots r3,r4 [--join-timeout-s S]]]
    fleet join CONFIG --connect tls/HOST:PORT --robots r3,r4 --certs DIR --run-id ID [--set PATH=VALUE ...]
    fleet certs DIR (--config CONFIG | --robots r1,r2) [--host ADDR ...] [--viewer]
    fleet replay LOG [--rrd OUT | --viewer-url URL]
    fleet replay LOG --bus [--rate X] [--run-id ID] [--connect ENDPOINT] [--wait-s S] [--linger-s S]
    fleet info LOG [--config]
    fleet experiment FILE [--trials N] [--workers K] [--out DIR] [--resume] [--keep-logs] [--cluster ADDR] [--fresh-fleets]
    fleet check CONFIG [--set PATH=VALUE ...]
    fleet map CONFIG [--png OUT] [--set PATH=VALUE ...]
    fleet bench {controller,sim,fleet} [--json] [the benchmark's own options]
    fleet examples DIR [--force]
    fleet --version

Exit codes: 0 success, 1 a run or process failed, 2 a bad config or bad arguments (one line on stderr
naming the file, the field and the fix), 3 (``fleet run`` only) the run finished but lost a robot whose
controller died (``sim.on_controller_failure: continue``, paper section 6.3; the summary names it).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
from collections.abc import Callable
from typing import TYPE_CHECKING

from fleet.proc import EXIT_CONFIG, EXIT_OK
from fleet.tools.run.options import add_arguments as add_run_arguments

EXIT_BROKEN_PIPE = 141  # what a shell reports for a program killed by SIGPIPE (128 + 13)

if TYPE_CHECKING:
    from fleet.config import FleetConfig


def _cmd_run(ns: argparse.Namespace) -> int:
    from fleet.config import ConfigError, check_against_map, load_config
    from fleet.tools.run.launcher import run_command
    from fleet.tools.run.options import OptionsError, RunOptions
    from fleet.tools.run.spawner import wanted

    # the run's fork server has numba and the simulator loaded: a child of it checks the config against
    # its map and places the starts, so that the launcher imports neither (a world served over ROS 2 has
    # no simulator to fork from, and an own-process run no server: the launcher checks those itself)
    try:
        cfg = load_config(ns.config, ns.set or (), check_map=False)
        checked = not wanted(os.environ) or cfg.sim.world == "ros"
        if checked:
            check_against_map(cfg)
    except ConfigError as exc:
        print(exc, file=sys.stderr)
        return EXIT_CONFIG
    if checked and _checked_starts(cfg) is None:
        return EXIT_CONFIG

    def run(config: str) -> int:
        try:
            options = RunOptions.from_args(ns, cfg, config, starts_checked=checked)
        except OptionsError as exc:
            print(exc, file=sys.stderr)
            return EXIT_CONFIG
        return run_command(options)

    return _with_overrides(ns.config, ns.set, run, cfg)


def _load(config: str, sets: list[str] | None) -> FleetConfig | None:
    """The validated config with its overrides, its starts placed as the simulator places them, or
    None after its one line on stderr."""
    from fleet.config import ConfigError, load_config

    try:
        return _checked_starts(load_config(config, sets or ()))
    except ConfigError as exc:
        print(exc, file=sys.stderr)
        return None


def _checked_starts(cfg: FleetConfig) -> FleetConfig | None:
    """``cfg`` once its starts are placed as the simulator places them, or None after the one line of
    one that cannot run."""
    from fleet.config import ConfigError
    from fleet.tools.mapreport import check_starts

    try:
        check_starts(cfg)
        return cfg
    except ConfigError as exc:
        print(exc, file=sys.stderr)
        return None


def _with_overrides(
    config: str, sets: list[str] | None, fn: Callable[[str], int], cfg: FleetConfig | None = None
) -> int:
    """``fn(config)``, or with ``--set`` overrides ``fn`` of a resolved copy: every process of the run
    reads a config file, so they get one with the overrides applied (a bad override: one line, exit 2).
    ``cfg`` is the config already loaded with ``sets``, if the caller has it."""
    if not sets:
        return fn(config)
    import tempfile

    from fleet.config import write_resolved

    cfg = cfg or _load(config, sets)
    if cfg is None:
        return EXIT_CONFIG
    with tempfile.TemporaryDirectory(prefix="fleet-set-") as folder:
        return fn(str(write_resolved(cfg, folder)))


def _cmd_join(ns: argparse.Namespace) -> int:
    from fleet.tools.run.join import join_command

    def join(config: str) -> int:
        return join_command(config, connect=ns.connect, robots=ns.robots, certs=ns.certs, run_id=ns.run_id)

    return _with_overrides(ns.config, ns.set, join)  # the same overrides as the launcher's


def _cmd_certs(ns: argparse.Namespace) -> int:
    from fleet.tools.access.certs import certs_command

    return certs_command(ns.dir, ns.config, ns.robots, ns.host, ns.viewer)


def _cmd_replay(ns: argparse.Namespace) -> int:
    from pathlib import Path

    from fleet.keys import valid_chunk
    from fleet.tools.logs.replay import replay_bus, replay_rerun

    if not Path(ns.log).is_file():
        print(
            f"{ns.log}: no such file; give the path of a run's MCAP log (logs/<run_id>.mcap)", file=sys.stderr
        )
        return EXIT_CONFIG
    if ns.run_id is not None and not valid_chunk(ns.run_id):
        print(f"--run-id {ns.run_id!r}: use letters, digits, '_', '-' or '.'", file=sys.stderr)
        return EXIT_CONFIG
    if ns.rate < 0:
        print(f"--rate {ns.rate:g}: must be >= 0 (0: as fast as possible)", file=sys.stderr)
        return EXIT_CONFIG
    for flag, value in (("--wait-s", ns.wait_s), ("--linger-s", ns.linger_s)):
        if not value >= 0:
            print(f"{flag} {value:g}: must be a number of seconds >= 0", file=sys.stderr)
            return EXIT_CONFIG
    if ns.bus:
        if ns.rrd is not None or ns.viewer_url is not None:
            print("--bus re-publishes onto zenoh; it takes no --rrd or --viewer-url", file=sys.stderr)
            return EXIT_CONFIG
        return replay_bus(
            ns.log, connect=ns.connect, run_id=ns.run_id, rate=ns.rate, wait_s=ns.wait_s, linger_s=ns.linger_s
        )
    if ns.rrd is not None and ns.viewer_url is not None:
        print("give one of --rrd and --viewer-url", file=sys.stderr)
        return EXIT_CONFIG
    return replay_rerun(ns.log, rrd=ns.rrd, viewer_url=ns.viewer_url, progress=not ns.no_progress)


def _cmd_info(ns: argparse.Namespace) -> int:
    from pathlib import Path

    from fleet.tools.logs.info import info_command

    if not Path(ns.log).is_file():
        print(
            f"{ns.log}: no such file; give the path of a run's MCAP log (logs/<run_id>.mcap)", file=sys.stderr
        )
        return EXIT_CONFIG
    return info_command(ns.log, config=ns.config)


def _cmd_experiment(ns: argparse.Namespace) -> int:
    from fleet.tools.experiments.runner import run_experiment

    return run_experiment(
        ns.file,
        trials=ns.trials,
        workers=ns.workers,
        out=ns.out,
        resume=ns.resume,
        keep_logs=ns.keep_logs,
        cluster=ns.cluster,
        progress=not ns.no_progress,
        reuse=not ns.fresh_fleets,
    )


def _cmd_ros_sim(ns: argparse.Namespace) -> int:
    cfg = _load(ns.config, ns.set)
    if cfg is None:
        return EXIT_CONFIG
    from fleet.tools.ros.commands import ros_sim

    return ros_sim(cfg, ns)


def _cmd_export(ns: argparse.Namespace) -> int:
    from pathlib import Path

    from fleet.tools.ros.commands import export

    if not Path(ns.log).is_file():
        print(
            f"{ns.log}: no such file; give the path of a run's MCAP log (logs/<run_id>.mcap)", file=sys.stderr
        )
        return EXIT_CONFIG
    return export(ns)


def _cmd_check(ns: argparse.Namespace) -> int:
    cfg = _load(ns.config, ns.set)
    if cfg is None:
        return EXIT_CONFIG
    print(
        f"{ns.config}: ok ({len(cfg.robots)} robots, map {cfg.map.path}, {cfg.ticks} ticks of {cfg.sim.dt_s:g} s, "
        f"mode {cfg.sim.mode}, comms {cfg.comms.mode})"
    )
    from fleet.tools.mapreport import report

    for line in report(cfg).lines():
        print(line)
    return EXIT_OK


def _cmd_map(ns: argparse.Namespace) -> int:
    from fleet.tools.mapreport import draw_png, report

    cfg = _load(ns.config, ns.set)
    if cfg is None:
        return EXIT_CONFIG
    for line in report(cfg).lines():
        print(line)
    if ns.png:
        print(
            f"wrote {draw_png(cfg, ns.png)} (free white, wall black, unknown grey, outside blue; starts, legend, scale)"
        )
    return EXIT_OK


def _cmd_bench(ns: argparse.Namespace) -> int:
    # fleet/ reaches the cores only as processes (docs/architecture.md, "Layout"), benchmarks included.
    module = {
        "controller": "controller.bench",
        "sim": "simserver.bench",
        "fleet": "fleet.tools.experiments.bench",
    }[ns.what]
    from fleet.proc import child_env, python_module

    argv = [*python_module(module), *(["--json"] if ns.json else []), *ns.options]
    return subprocess.call(argv, env=child_env(os.environ))


def _cmd_examples(ns: argparse.Namespace) -> int:
    from fleet.examples import ExamplesExistError, write_examples

    try:
        written = write_examples(ns.dir, force=ns.force)
    except ExamplesExistError as exc:
        print(exc, file=sys.stderr)
        return EXIT_CONFIG
    except OSError as exc:
        print(
            f"fleet examples {ns.dir}: cannot write there ({exc.strerror}); give a folder you can write",
            file=sys.stderr,
        )
        return EXIT_CONFIG
    print(
        f"wrote {len(written)} files under {ns.dir}: configs/ (the demo, B1, B2 and their maps) and "
        f"experiments/ (the paper's); try fleet run {os.path.join(ns.dir, 'configs', 'demo.yaml')}"
    )
    return EXIT_OK


def version() -> str:
    """``searchfleet X.Y.Z``, from the installed distribution's metadata."""
    from importlib.metadata import PackageNotFoundError
    from importlib.metadata import version as dist_version

    try:
        return f"searchfleet {dist_version('searchfleet')}"
    except PackageNotFoundError:
        return "searchfleet (not installed: no distribution metadata; pip install the project)"


class _Version(argparse.Action):
    """``--version``: the version read only when asked for (the metadata lookup is not free)."""

    def __init__(self, option_strings: list[str], dest: str = argparse.SUPPRESS, **kwargs: object) -> None:
        super().__init__(
            option_strings, dest, nargs=0, default=argparse.SUPPRESS, help="print the version and exit"
        )

    def __call__(self, parser: argparse.ArgumentParser, *_args: object) -> None:
        print(version())
        parser.exit()


def _add_set(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="PATH=VALUE",
        help="override one config field before validation, e.g. --set sim.seed=3 --set comms.mode=none "
        "--set robots[0].start.x_m=2; PATH names the field as errors do, VALUE is read as YAML; "
        "repeatable, later ones win; validated like the file (a bad one exits 2)",
    )


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="fleet", description="Searchfleet: cooperative multi-robot search and tracking"
    )
    p.add_argument("--version", action=_Version)
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    run = sub.add_parser(
        "run",
        help="start a router, the simulator, one controller per robot and a recorder",
        description="Run a fleet from one config; writes logs/<run_id>.mcap and prints a summary. Exit 0 "
        "when the run finished, 1 when a process failed or stalled, 2 on a bad config, 3 when it finished "
        "without a robot whose controller died (sim.on_controller_failure: continue).",
    )
    run.add_argument("config", help="fleet config YAML (e.g. configs/demo.yaml)")
    add_run_arguments(run)
    _add_set(run)
    run.set_defaults(fn=_cmd_run)

    join = sub.add_parser(
        "join",
        help="start some robots' controllers here, as clients of a fleet run on another machine",
        description="Start the controllers of --robots on this machine, each a zenoh client (mutual TLS, "
        "its certificate from --certs) of the router of a `fleet run --listen tls/... --remote-robots ...`; "
        "exits when they do: 0 when all finished the run, 1 when one failed, 2 on bad arguments.",
    )
    join.add_argument("config", help="the same fleet config YAML as the run's")
    join.add_argument("--connect", required=True, metavar="ENDPOINT", help="the run's router, tls/HOST:PORT")
    join.add_argument("--robots", required=True, metavar="IDS", help="robot ids, comma separated (r3,r4)")
    join.add_argument(
        "--certs", required=True, metavar="DIR", help="the run's CA and these robots' certificates"
    )
    join.add_argument("--run-id", required=True, help="the run id the launcher printed")
    _add_set(join)  # the same --set as the run's: both sides must run the same config
    join.set_defaults(fn=_cmd_join)

    certs = sub.add_parser(
        "certs",
        help="make a development CA and a key and certificate per identity of a run (for --listen tls/...)",
        description="Write DIR (new, 0700): ca.pem and ca.key, router.pem/key and <role>-<id>.pem/key for "
        "each process of the run, every file 0600. Copy DIR without ca.key to the machines that join.",
    )
    certs.add_argument("dir", help="a new folder")
    certs.add_argument("--config", help="the fleet config whose robots to certify")
    certs.add_argument("--robots", metavar="IDS", help="robot ids instead of --config (r1,r2)")
    certs.add_argument(
        "--host",
        action="append",
        default=[],
        metavar="ADDR",
        help="an address or name the router is reached by (repeatable; localhost, 127.0.0.1 and this "
        "host's name are always in)",
    )
    certs.add_argument(
        "--viewer",
        action="store_true",
        help="also certify the viewing taps (the rerun bridge, the Foxglove tap)",
    )
    certs.set_defaults(fn=_cmd_certs)

    replay = sub.add_parser(
        "replay",
        help="show a recorded run in rerun, or re-publish it onto zenoh",
        description="Open a run's MCAP log in a rerun viewer (same entities and blueprint as live), write it "
        "as an .rrd (--rrd), or re-publish its wire messages onto zenoh (--bus).",
    )
    replay.add_argument("log", help="a run's MCAP log (logs/<run_id>.mcap)")
    replay.add_argument(
        "--rrd", metavar="OUT", help="write a rerun recording to OUT instead of opening a viewer"
    )
    replay.add_argument("--viewer-url", metavar="URL", help="log to a running rerun viewer at URL")
    replay.add_argument("--bus", action="store_true", help="re-publish the wire messages onto zenoh")
    replay.add_argument(
        "--rate",
        type=float,
        default=1.0,
        help="--bus: sim seconds per wall second relative to the recording (default 1; 0: no pacing)",
    )
    replay.add_argument("--run-id", help="--bus: publish under this run id (default: the recorded one)")
    replay.add_argument(
        "--connect",
        metavar="ENDPOINT",
        help="--bus: an existing zenoh router (default: start one here and print its endpoint)",
    )
    replay.add_argument(
        "--wait-s",
        type=float,
        default=10.0,
        help="--bus: wait this long for a subscriber before publishing (default 10)",
    )
    replay.add_argument(
        "--linger-s",
        type=float,
        default=5.0,
        help="--bus: after the last message, stay up at most this long while a subscriber listens, so "
        "that what zenoh still queues reaches it (default 5)",
    )
    replay.add_argument("--no-progress", action="store_true", help="no progress bar (rerun only)")
    replay.set_defaults(fn=_cmd_replay)

    info = sub.add_parser(
        "info",
        help="what a recorded run holds: duration, channels, start poses, events, missed commands",
        description="Summarise a run's MCAP log, as ros2 bag info does for a bag. A log cut short or "
        "damaged is read up to the damage (one warning, exit 0); a file that is not MCAP exits 2.",
    )
    info.add_argument("log", help="a run's MCAP log (logs/<run_id>.mcap)")
    info.add_argument("--config", action="store_true", help="also print the run's resolved config")
    info.set_defaults(fn=_cmd_info)

    export = sub.add_parser(
        "export",
        help="write a run's log for other tools: --rosbag2 OUT, a rosbag2 of the ROS 2 messages of --ros",
        description="Write a run's MCAP log as a rosbag2 folder (MCAP storage, CDR; ros2 bag play reads it) "
        "holding the messages fleet run --ros publishes, stamped in sim time (docs/ros2.md). Needs rosbags "
        "(the ros extra), not ROS 2 itself. Exit 2 when LOG is not a log or OUT exists.",
    )
    export.add_argument("log", help="a run's MCAP log (logs/<run_id>.mcap)")
    export.add_argument(
        "--rosbag2", required=True, metavar="OUT", help="the bag folder to write (must not exist)"
    )
    export.add_argument("--tf", action="store_true", help="also write /tf (map -> <id>/base_link) every tick")
    export.set_defaults(fn=_cmd_export)

    ros_sim = sub.add_parser(
        "ros-sim",
        help="serve the config's simulated world over ROS 2, as stage_ros2 serves Stage",
        description="Tick the config's world on the wall clock and serve it over ROS 2: /clock, per robot "
        "the ros section's odom, scan and fiducials topics and the target's pose out, cmd_vel in "
        "(docs/ros2.md). It starts once every robot's cmd_vel has a publisher (a fleet with "
        "sim.world: ros) and ends 0 when they have gone, or after --duration-s; exit 2 on a bad config "
        "or without ROS 2.",
    )
    ros_sim.add_argument("config", help="fleet config YAML (e.g. configs/demo.yaml)")
    ros_sim.add_argument("--no-wait", action="store_true", help="start ticking at once, driven or not")
    ros_sim.add_argument("--duration-s", type=float, metavar="S", help="stop after S sim seconds")
    ros_sim.add_argument("--log-level", default="INFO", help="logging level (default INFO)")
    _add_set(ros_sim)
    ros_sim.set_defaults(fn=_cmd_ros_sim)

    exp = sub.add_parser(
        "experiment",
        help="run one of the paper's experiments as paired trials of real fleets and write its report",
        description="Expand an experiment file (experiments/*.yaml) into trials, run each as a real fleet "
        "(own run id, router and processes), and write reports/<name>-<time>/: trials.jsonl and trials.csv "
        "(a row per trial and robot), report.md with the paper's tables beside ours, and PNG plots. "
        "Exit 0 when every trial was valid, 1 when some were not (they are listed), 2 on a bad file.",
    )
    exp.add_argument("file", help="experiment file, e.g. experiments/b1.yaml")
    exp.add_argument("--trials", type=int, help="trials per condition (default: the file's)")
    exp.add_argument("--workers", type=int, help="trials at once on this machine (default: one per core)")
    exp.add_argument("--out", help="report folder (default reports/<name>-<date>-<time>)")
    exp.add_argument("--resume", action="store_true", help="keep the trials already in --out, run the rest")
    exp.add_argument("--keep-logs", action="store_true", help="keep every trial's MCAP under OUT/logs")
    exp.add_argument(
        "--cluster",
        metavar="ADDRESS",
        help="run the trials on a dask.distributed scheduler (tcp://HOST:PORT)",
    )
    exp.add_argument(
        "--fresh-fleets",
        action="store_true",
        help="start a new fleet (every process) for each trial; by default each worker keeps one fleet "
        "whose processes run its trials one after another (the same rows, without the start-up)",
    )
    exp.add_argument("--no-progress", action="store_true", help="no progress bar")
    exp.set_defaults(fn=_cmd_experiment)

    check = sub.add_parser("check", help="validate a config and its map without running anything")
    check.add_argument("config")
    _add_set(check)
    check.set_defaults(fn=_cmd_check)

    map_ = sub.add_parser(
        "map",
        help="report a config's map; --png draws the planning grid as the robots see it, with the starts",
    )
    map_.add_argument("config")
    map_.add_argument("--png", metavar="OUT", help="write the planning grid and the starts to this PNG")
    _add_set(map_)
    map_.set_defaults(fn=_cmd_map)

    bench = sub.add_parser(
        "bench",
        help="benchmark the searcher's brain or the simulator alone (no network), or the whole fleet "
        "in lockstep over zenoh (fleet: R = 1, 2, 4, 8 robots on B2)",
    )
    bench.add_argument("what", choices=("controller", "sim", "fleet"))
    bench.add_argument("--json", action="store_true", help="print one JSON object")
    bench.add_argument(
        "options",
        nargs=argparse.REMAINDER,
        help="the benchmark's own options, passed on (fleet bench WHAT --help lists them; e.g. "
        "fleet bench fleet --robots 4 --ticks 600)",
    )
    bench.set_defaults(fn=_cmd_bench)

    examples = sub.add_parser(
        "examples",
        help="write the example configs, maps and experiment files that ship with the package into DIR",
        description="Write DIR/configs/ (demo.yaml, b1_office.yaml, b2_tasc.yaml and their maps under "
        "maps/) and DIR/experiments/ (the paper's experiments, whose base configs are ../configs/...). "
        "A file that exists already is one line and exit 2, unless --force.",
    )
    examples.add_argument("dir", help="a folder (made if missing)")
    examples.add_argument("--force", action="store_true", help="overwrite example files already in DIR")
    examples.set_defaults(fn=_cmd_examples)
    return p


TOOL_MODULES = (
    "mcap",
    "mcap_protobuf",
    "rerun",
    "tqdm",
    "matplotlib",
    "distributed",
    "dask",
    "cryptography",
)  # the `tools` extra of pyproject.toml


def main(argv: list[str] | None = None) -> int:
    from fleet.tools.formats import NotMcapError

    ns = build_parser().parse_args(argv)
    try:
        return int(ns.fn(ns))
    except NotMcapError as exc:
        print(exc, file=sys.stderr)
        return EXIT_CONFIG
    except ModuleNotFoundError as exc:
        if exc.name is None or exc.name.split(".")[0] not in TOOL_MODULES:
            raise
        print(
            f"fleet: the fleet tools need {exc.name!r}, which is not installed; "
            "install them with pip install 'searchfleet[tools]'",
            file=sys.stderr,
        )
        return EXIT_CONFIG
    except BrokenPipeError:
        # the reader went away (``fleet check CONFIG | head``): no traceback, and none at exit either
        # when Python flushes stdout into the closed pipe
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
        return EXIT_BROKEN_PIPE


if __name__ == "__main__":
    sys.exit(main())
