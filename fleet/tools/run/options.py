"""``fleet run``'s options, declared once: the command-line flags, and the one frozen object they make.

:func:`add_arguments` puts the flags on a parser; :meth:`RunOptions.from_args` turns the parsed flags
and the validated config into one :class:`RunOptions`, checking them together (a bad combination is
:class:`OptionsError`, one line naming the flag and the fix, exit 2 before any process starts). The
launcher, the router and the children take that object and nothing else, so a new flag is one field
here, one ``add_argument`` and the code that reads it.

The checks: ``--zenoh-config`` names a file and goes without ``--connect``; ``--run-id`` is one key
chunk; ``--listen``, ``--certs`` and ``--remote-robots`` together (:func:`check_network`: off loopback the
router takes TLS only, TLS needs a certificates folder holding every local identity, remote robots must
be the config's); ``--join-timeout-s`` within the simulator's own start-up wait.
"""

from __future__ import annotations

import argparse
import datetime as dt
import ipaddress
import os
from dataclasses import dataclass
from pathlib import Path

from fleet.config import FleetConfig
from fleet.keys import controller_name, valid_chunk
from fleet.tools.access.certs import CertsError, check_folder
from fleet.tools.access.names import ROUTER, identities

MAX_RUN_ID_CHARS = 100  # a run id names files (logs/<run_id>.mcap, temporary folders): well within NAME_MAX
JOIN_TIMEOUT_S = 110.0  # joiners must be up before the simulator's own start-up wait (120 s) ends


class OptionsError(ValueError):
    """A flag, or a combination of flags, that cannot run. One line with the fix."""


def default_run_id(cfg: FleetConfig) -> str:
    """``<config stem>-s<seed>-<date>-<time>-<pid>``: unique on one machine, readable in ``logs/``."""
    stem = "".join(ch if valid_chunk(ch) else "-" for ch in Path(cfg.source).stem) or "run"
    return f"{stem}-s{cfg.sim.seed}-{dt.datetime.now().strftime('%Y%m%d-%H%M%S')}-{os.getpid()}"


@dataclass(frozen=True, kw_only=True)
class RunOptions:
    """Everything one ``fleet run`` is told: the config and how to run it.

    ``config_path`` is the file every process of the run reads (with ``--set`` a resolved copy of the
    user's file). ``certs`` is the certificates folder, resolved and checked; ``viewer`` is true when
    the rerun bridge runs (``--viewer`` or ``--viewer-url``); ``foxglove`` the port the Foxglove tap
    serves on (``--foxglove [PORT]``; None: no tap); ``ros`` whether the ROS 2 mirror runs (``--ros``);
    ``starts_checked`` whether the starts are placed and checked already (else the launcher has a child
    check them, :func:`fleet.tools.run.children.check_starts`)."""

    cfg: FleetConfig
    config_path: Path
    run_id: str
    connect: str | None = None
    progress: bool = False
    viewer: bool = False
    viewer_url: str | None = None
    foxglove: int | None = None
    ros: bool = False
    zenoh_config: str | None = None
    listen: str | None = None
    certs: Path | None = None
    remote_robots: tuple[str, ...] = ()
    join_timeout_s: float = JOIN_TIMEOUT_S
    starts_checked: bool = True

    @classmethod
    def from_args(
        cls, ns: argparse.Namespace, cfg: FleetConfig, config_path: str | Path, *, starts_checked: bool = True
    ) -> RunOptions:
        """The options of a parsed ``fleet run`` command line (:func:`add_arguments`), checked together;
        :class:`OptionsError` names the first flag that cannot run."""
        if ns.zenoh_config is not None and not Path(ns.zenoh_config).is_file():
            raise OptionsError(
                f"--zenoh-config {ns.zenoh_config}: no such file; give a zenoh JSON5 config file"
            )
        if ns.zenoh_config is not None and ns.connect is not None:
            raise OptionsError(
                "--zenoh-config configures the launcher's own router; with --connect there is none, leave one out"
            )
        if ns.run_id is not None and not valid_chunk(ns.run_id):
            raise OptionsError(f"--run-id {ns.run_id!r}: use letters, digits, '_', '-' or '.'")
        if ns.run_id is not None and len(ns.run_id) > MAX_RUN_ID_CHARS:
            raise OptionsError(
                f"--run-id {ns.run_id[:20]}...: {len(ns.run_id)} characters; give at most {MAX_RUN_ID_CHARS} "
                "(it names the log file and the run's folders)"
            )
        if not 0 < ns.join_timeout_s <= JOIN_TIMEOUT_S:
            raise OptionsError(
                f"--join-timeout-s {ns.join_timeout_s:g}: give 0 < S <= {JOIN_TIMEOUT_S:g} (the simulator "
                "waits 120 s for the whole fleet)"
            )
        check_log_dir(cfg)
        viewer = ns.viewer or ns.viewer_url is not None
        if ns.foxglove is not None and not 0 < ns.foxglove < 65536:
            raise OptionsError(f"--foxglove {ns.foxglove}: give a port, 0 < PORT < 65536 (default 8765)")
        remote, certs = check_network(
            cfg, ns.connect, ns.listen, ns.certs, ns.remote_robots, viewer, ns.foxglove is not None, ns.ros
        )
        if ns.ros and cfg.sim.world == "ros":
            raise OptionsError(
                "--ros with sim.world: ros: the world's topics are ROS 2's already, and the mirror would "
                "publish on them; leave --ros out"
            )
        if ns.ros or cfg.sim.world == "ros":
            check_ros()
        return cls(
            cfg=cfg,
            config_path=Path(config_path),
            run_id=ns.run_id or default_run_id(cfg),
            connect=ns.connect,
            progress=not ns.no_progress,
            viewer=viewer,
            viewer_url=ns.viewer_url,
            foxglove=ns.foxglove,
            ros=ns.ros,
            zenoh_config=ns.zenoh_config,
            listen=ns.listen,
            certs=certs,
            remote_robots=remote,
            join_timeout_s=ns.join_timeout_s,
            starts_checked=starts_checked,
        )

    @property
    def local_robots(self) -> tuple[str, ...]:
        """The robots whose controllers this machine starts (all but ``--remote-robots``)."""
        return tuple(r for r in self.cfg.robot_ids if r not in self.remote_robots)


def add_arguments(run: argparse.ArgumentParser) -> None:
    """``fleet run``'s flags (the config and ``--set`` apart), read back by :meth:`RunOptions.from_args`."""
    run.add_argument(
        "--connect",
        metavar="ENDPOINT",
        help="use an existing zenoh router (e.g. tcp/127.0.0.1:7447) "
        "instead of starting one inside the launcher",
    )
    run.add_argument(
        "--run-id", help="run id (default: <config>-s<seed>-<date>-<pid>); keys live under fleet/<run-id>/"
    )
    run.add_argument(
        "--zenoh-config",
        metavar="FILE",
        help="a zenoh JSON5 config file for the launcher's router (a site's own settings); the fleet's "
        "settings (mode, endpoints, scouting, lease, authentication, access control) are merged over it",
    )
    run.add_argument(
        "--listen",
        metavar="ENDPOINT",
        help="where the launcher's router listens, e.g. tls/0.0.0.0:7447 for other machines (off loopback "
        "TLS only, with --certs; every process then uses mutual TLS)",
    )
    run.add_argument(
        "--certs", metavar="DIR", help="the run's CA and certificates for --listen tls/... (fleet certs DIR)"
    )
    run.add_argument(
        "--remote-robots",
        metavar="IDS",
        help="robots whose controllers fleet join starts on another machine (comma separated); the "
        "launcher waits for them to join",
    )
    run.add_argument(
        "--join-timeout-s",
        type=float,
        default=JOIN_TIMEOUT_S,
        metavar="S",
        help=f"how long the launcher waits for the --remote-robots to join (default {JOIN_TIMEOUT_S:g})",
    )
    run.add_argument("--no-progress", action="store_true", help="no progress bar")
    run.add_argument(
        "--viewer",
        action="store_true",
        help="stream the run to rerun: spawn a viewer if there is a display, else connect to --viewer-url "
        "if given, else save logs/<run_id>.rrd",
    )
    run.add_argument(
        "--viewer-url",
        metavar="URL",
        help="a running rerun viewer, e.g. rerun+http://127.0.0.1:9876/proxy (implies --viewer)",
    )
    run.add_argument(
        "--foxglove",
        nargs="?",
        type=int,
        const=8765,
        metavar="PORT",
        help="also serve the run live to Foxglove (its WebSocket protocol) on 127.0.0.1:PORT (default 8765)",
    )
    run.add_argument(
        "--ros",
        action="store_true",
        help="also mirror the run into ROS 2 (/clock, /map, /<id>/odom, /<id>/scan, /<id>/particles, "
        "/target/pose, /markers; docs/ros2.md), on the ROS_DOMAIN_ID of the environment",
    )


def check_ros() -> None:
    """ROS 2 imports here (``--ros``, ``sim.world: ros``): else one line saying what to install."""
    import importlib.util

    missing = [
        m
        for m in ("rclpy", "nav_msgs", "sensor_msgs", "geometry_msgs", "visualization_msgs", "rosgraph_msgs")
        if importlib.util.find_spec(m) is None
    ]
    if missing:
        raise OptionsError(
            f"ROS 2 is not installed here (no {', '.join(missing)}); pip install 'searchfleet[ros]' (make installs it)"
        )


def check_log_dir(cfg: FleetConfig) -> None:
    """``logging.dir`` is a folder this user can make and write in (one line naming the config file)."""
    folder = Path(cfg.logging.dir)
    made = [p for p in (folder, *folder.parents) if not p.exists()]  # the folders the run would make
    try:
        folder.mkdir(parents=True, exist_ok=True)
        probe = folder / f".fleet-write-test-{os.getpid()}"
        probe.write_bytes(b"")
        probe.unlink()
        for p in made:  # deepest first: the check leaves the disk as it found it
            p.rmdir()
    except OSError as exc:
        raise OptionsError(
            f"{cfg.source}: logging.dir: {folder}: {exc.strerror or exc}; choose a folder you can write to"
        ) from None


def _is_loopback(endpoint: str) -> bool:
    host = endpoint.partition("/")[2].rpartition(":")[0].strip("[]")
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def check_network(
    cfg: FleetConfig,
    connect: str | None,
    listen: str | None,
    certs: str | None,
    remote_robots: str | None,
    viewer: bool,
    foxglove: bool = False,
    ros: bool = False,
) -> tuple[tuple[str, ...], Path | None]:
    """Check ``--listen``, ``--certs`` and ``--remote-robots`` together: the remote robots and the
    certificates folder (resolved), or :class:`OptionsError` with one line naming the flag and the fix."""
    remote = tuple(r for r in (remote_robots or "").split(",") if r)
    if listen is not None:
        if connect is not None:
            raise OptionsError(
                "--listen sets where the launcher's own router listens; with --connect there is none, leave one out"
            )
        proto, _, addr = listen.partition("/")
        host, _, port = addr.rpartition(":")
        if proto not in ("tcp", "tls") or not host or not port.isdigit() or not 0 < int(port) < 65536:
            raise OptionsError(f"--listen {listen}: write tls/<address>:<port>, e.g. tls/0.0.0.0:7447")
        if proto != "tls" and not _is_loopback(listen):
            raise OptionsError(
                f"--listen {listen}: off loopback the router takes TLS only; write tls/{addr} and give "
                "--certs DIR (fleet certs DIR --config CONFIG)"
            )
        if proto == "tls" and certs is None:
            raise OptionsError(
                f"--listen {listen}: TLS needs --certs DIR (make one with fleet certs DIR --config CONFIG)"
            )
    if certs is not None and (listen is None or not listen.startswith("tls/")):
        raise OptionsError("--certs is for the router's TLS: give --listen tls/<address>:<port> with it")
    unknown = [r for r in remote if r not in cfg.robot_ids]
    if unknown:
        raise OptionsError(
            f"--remote-robots {remote_robots}: {', '.join(unknown)} not in the config's robots ({', '.join(cfg.robot_ids)})"
        )
    if remote and certs is None:
        raise OptionsError(
            f"--remote-robots {remote_robots}: joiners reach the router over TLS; give --listen tls/<address>:<port> --certs DIR"
        )
    if certs is None:
        return remote, None
    local = [
        n
        for n in identities(cfg.robot_ids, bridge=viewer, foxglove=foxglove, ros=ros)
        if n not in {controller_name(r) for r in remote}
    ]
    try:
        return remote, check_folder(certs, [ROUTER, *local])
    except CertsError as exc:
        raise OptionsError(str(exc)) from None
