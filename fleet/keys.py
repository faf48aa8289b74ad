"""The fleet's zenoh key space, built in one place.

Every key of a run lives under ``fleet/<run_id>/`` so several runs can share one zenoh network
(``docs/architecture.md``, "Key space and messages"). Nobody else in the project writes a key string:
processes ask a :class:`Keys` for the key they need, and the recorder names MCAP channels by
:meth:`Keys.relative`.

>>> k = Keys("demo")
>>> k.sense("r1")
'fleet/demo/robot/r1/sense'
>>> k.relative("fleet/demo/robot/r1/sense")
'robot/r1/sense'
"""

from __future__ import annotations

import re
from dataclasses import dataclass

_CHUNK = re.compile(r"^[A-Za-z0-9_.-]+$")
ROLES = ("simserver", "controller", "recorder", "launcher", "bridge", "foxglove", "replay", "ros")


def process_name(role: str, ident: str) -> str:
    """The name a process goes by in presence tracking: ``role/id`` (the tail of its liveliness key).

    >>> process_name("controller", "r1")
    'controller/r1'
    """
    return f"{role}/{ident}"


def describe_process(role: str, ident: str) -> str:
    """How a process is named to a person: ``controller r1``, but ``simserver``, ``recorder``.

    >>> describe_process("controller", "r2"), describe_process("simserver", "sim")
    ('controller r2', 'simserver')
    """
    return f"{role} {ident}" if role == "controller" else role


def controller_name(robot_id: str) -> str:
    """The process name of the controller of ``robot_id``."""
    return process_name("controller", robot_id)


SIMSERVER = process_name("simserver", "sim")  # the one simulator of a run
RECORDER = process_name("recorder", "rec")  # the one recorder of a run
BRIDGE = process_name("bridge", "viewer")  # the live rerun bridge, when there is one
FOXGLOVE = process_name("foxglove", "live")  # the live Foxglove tap, when there is one
ROS_MIRROR = process_name("ros", "mirror")  # the ROS 2 mirror tap (fleet run --ros), when there is one
SENDER_ROLES = ("simserver", "controller")  # the processes whose messages make up the run
TAP_ROLES = ("recorder", "bridge", "foxglove", "ros")  # the processes that listen to the whole run


def valid_chunk(name: str) -> bool:
    """True if ``name`` can be one chunk of a key (no '/', no wildcards, no '$')."""
    return bool(_CHUNK.match(name))


@dataclass(frozen=True)
class Keys:
    """Key expressions of one run."""

    run_id: str

    def __post_init__(self) -> None:
        if not valid_chunk(self.run_id):
            raise ValueError(f"run id {self.run_id!r} must match [A-Za-z0-9_.-]+")

    @property
    def prefix(self) -> str:
        return f"fleet/{self.run_id}"

    def _robot(self, robot_id: str, leaf: str) -> str:
        if not valid_chunk(robot_id):
            raise ValueError(f"robot id {robot_id!r} must match [A-Za-z0-9_.-]+")
        return f"{self.prefix}/robot/{robot_id}/{leaf}"

    def sense(self, robot_id: str) -> str:
        return self._robot(robot_id, "sense")

    def cmd(self, robot_id: str) -> str:
        return self._robot(robot_id, "cmd")

    def share(self, robot_id: str) -> str:
        return self._robot(robot_id, "share")

    def cloud(self, robot_id: str) -> str:
        return self._robot(robot_id, "cloud")

    def all_robots(self, leaf: str) -> str:
        """Every robot's ``leaf`` channel (``sense``, ``cmd``, ``share``, ``cloud``) of the run."""
        if leaf not in ("sense", "cmd", "share", "cloud"):
            raise ValueError(f"no robot channel {leaf!r}")
        return f"{self.prefix}/robot/*/{leaf}"

    @property
    def truth(self) -> str:
        return f"{self.prefix}/truth"

    @property
    def clock(self) -> str:
        return f"{self.prefix}/clock"

    @property
    def map(self) -> str:
        return f"{self.prefix}/map"

    @property
    def watchdog(self) -> str:
        """The simulator's stall reports (``Watchdog``), for the launcher; not a wire channel."""
        return f"{self.prefix}/watchdog"

    @property
    def lost(self) -> str:
        """The launcher's word that a controller died (``Lost``), for the simulator (``sim.on_controller_failure:
        continue``); not a wire channel."""
        return f"{self.prefix}/lost"

    @property
    def recorded(self) -> str:
        """The recorder's progress (``Progress``), for the simulator's bound; not a wire channel."""
        return f"{self.prefix}/recorded"

    def stats(self, name: str) -> str:
        """Where the process ``role/id`` says what it dropped over the run (``ProcessStats``), for the
        recorder's summary; not a wire channel."""
        role, _, ident = name.partition("/")
        self.alive(role, ident)  # the same checks of role and id
        return f"{self.prefix}/stats/{role}/{ident}"

    def parse_stats(self, key: str) -> str | None:
        """The process name ``role/id`` of a ``stats`` key of this run, or None.

        >>> Keys("x").parse_stats("fleet/x/stats/controller/r1"), Keys("x").parse_stats("fleet/x/truth")
        ('controller/r1', None)
        """
        parts = key.split("/")
        if len(parts) == 5 and parts[:3] == ["fleet", self.run_id, "stats"] and parts[3] in ROLES:
            return process_name(parts[3], parts[4])
        return None

    @property
    def everything(self) -> str:
        """Every data key of the run (liveliness tokens are not data)."""
        return f"{self.prefix}/**"

    def alive(self, role: str, ident: str) -> str:
        if role not in ROLES:
            raise ValueError(f"unknown role {role!r}; one of {', '.join(ROLES)}")
        if not valid_chunk(ident):
            raise ValueError(f"process id {ident!r} must match [A-Za-z0-9_.-]+")
        return f"{self.prefix}/alive/{role}/{ident}"

    def alive_of(self, name: str) -> str:
        """The liveliness key of a process named ``role/id`` (see :func:`process_name`)."""
        role, _, ident = name.partition("/")
        return self.alive(role, ident)

    def alive_all(self, role: str | None = None) -> str:
        return f"{self.prefix}/alive/{role}/*" if role else f"{self.prefix}/alive/*/*"

    def parse_alive(self, key: str) -> tuple[str, str] | None:
        """(role, id) of a liveliness key of this run, or None."""
        parts = key.split("/")
        if len(parts) == 5 and parts[:3] == ["fleet", self.run_id, "alive"]:
            return parts[3], parts[4]
        return None

    def relative(self, key: str) -> str:
        """The key without the run prefix: the MCAP channel name."""
        head = self.prefix + "/"
        if not key.startswith(head):
            raise ValueError(f"key {key!r} is not under {head!r}")
        return key[len(head) :]

    def absolute(self, relative_key: str) -> str:
        return f"{self.prefix}/{relative_key}"

    def robot_of(self, key: str) -> str | None:
        """The robot id in ``fleet/<run>/robot/<id>/...``, or None."""
        parts = self.relative(key).split("/")
        return parts[1] if len(parts) == 3 and parts[0] == "robot" else None
