"""How a run's identities are named: one per process, and the file and certificate names that go with it.

Both halves of access control stand on this module: :mod:`fleet.tools.access.security` (credentials and
the router's rules) and :mod:`fleet.tools.access.certs` (a development CA and one certificate per
identity). A process name is ``role/id`` (:func:`fleet.keys.process_name`); its certificate's common
name, and the stem of its files in a certificates folder, is the same with ``-`` for ``/``.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from fleet.keys import BRIDGE, FOXGLOVE, RECORDER, ROS_MIRROR, SIMSERVER, controller_name, process_name

LAUNCHER = process_name("launcher", "main")
ROUTER = "router"


def identities(
    robot_ids: Sequence[str], *, bridge: bool, foxglove: bool = False, ros: bool = False
) -> list[str]:
    """The process names of a run: the launcher, the simulator (or the ROS 2 gateway in its place, under
    its name), one controller per robot, the recorder, (with a viewer) the bridge, (with ``--foxglove``)
    the Foxglove tap and (with ``--ros``) the ROS 2 mirror."""
    out = [LAUNCHER, SIMSERVER, *(controller_name(r) for r in robot_ids), RECORDER]
    return [
        *out,
        *([BRIDGE] if bridge else []),
        *([FOXGLOVE] if foxglove else []),
        *([ROS_MIRROR] if ros else []),
    ]


def common_name(process: str) -> str:
    """The certificate common name (and file stem) of a process name: ``controller/r1`` -> ``controller-r1``."""
    return process.replace("/", "-")


def files_of(folder: Path, process: str) -> tuple[Path, Path]:
    """(certificate, key) of ``process`` (or ``router``) in a certificates folder."""
    stem = common_name(process)
    return folder / f"{stem}.pem", folder / f"{stem}.key"
