"""The bodies of ``fleet ros-sim`` and ``fleet export --rosbag2`` (the parsers are in fleet/tools/cli.py)."""

from __future__ import annotations

import argparse
import sys

from fleet.config import FleetConfig
from fleet.proc import EXIT_CONFIG, EXIT_OK, StopFlag, setup_logging


def ros_sim(cfg: FleetConfig, ns: argparse.Namespace) -> int:
    """``fleet ros-sim CONFIG``: serve the config's world over ROS 2 until its drivers leave."""
    from fleet.tools.ros.dds import RosMissingError, RosNode
    from fleet.tools.ros.sim import RosSim

    if ns.duration_s is not None and not ns.duration_s > 0:
        print(f"--duration-s {ns.duration_s:g}: give a positive number of sim seconds", file=sys.stderr)
        return EXIT_CONFIG
    log = setup_logging("ros-sim", ns.log_level)
    try:
        ros = RosNode("searchfleet_sim")
    except RosMissingError as exc:
        print(exc, file=sys.stderr)
        return EXIT_CONFIG
    stop = StopFlag().install()
    try:
        return RosSim(cfg, ros, log, stop).run(wait=not ns.no_wait, duration_s=ns.duration_s)
    finally:
        ros.close()


def export(ns: argparse.Namespace) -> int:
    """``fleet export LOG --rosbag2 OUT``."""
    try:
        from fleet.tools.ros.export import ExportError, export_rosbag2
    except ModuleNotFoundError as exc:
        if exc.name is None or exc.name.split(".")[0] != "rosbags":
            raise
        print("fleet export --rosbag2 needs rosbags; pip install 'searchfleet[ros]'", file=sys.stderr)
        return EXIT_CONFIG
    try:
        count, truncated = export_rosbag2(ns.log, ns.rosbag2, tf=ns.tf)
    except ExportError as exc:
        print(exc, file=sys.stderr)
        return EXIT_CONFIG
    if truncated:
        print(f"export: {ns.log} is cut short; the bag holds the run up to the damage", file=sys.stderr)
    print(f"wrote {count} messages to {ns.rosbag2} (rosbag2, MCAP storage, CDR)")
    return EXIT_OK
