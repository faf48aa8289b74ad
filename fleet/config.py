"""The fleet config: one YAML file describes a whole run.

``load_config(path)`` reads and validates a file into a frozen :class:`FleetConfig`. Validation is strict
so that a typo never silently becomes a default: unknown keys are rejected with a did-you-mean, a key
given twice is rejected (YAML would keep the last silently), wrong types and out-of-range values are
rejected, and the map is loaded to check that every configured start pose lies in free space and that
a random start (no ``start:`` given) has room (``sim.start_clearance_m``).
Numbers are read as YAML 1.2 reads them, so ``1e-3`` is a number, not a string.
``load_config(path, overrides)`` first applies ``PATH=VALUE`` overrides (``fleet run --set sim.seed=3``)
to the file's mapping, so they are validated by the same schema, and :func:`write_resolved` writes the
result as a file for the processes of a run. Every failure is one :class:`ConfigError` whose text is a single line naming
the file, the field and the fix, e.g.::

    configs/demo.yaml: robots[0].start: (1.00, 2.00) is inside a wall of configs/maps/a1_figure8.yaml; move it to free space

Sections (every figure the paper gives is the default; the paper's symbol is named in the field help):

- ``map``: the ROS map_server YAML and the planning cell size (paper: 15 cm).
- ``sim``: seed, step, time limit, lockstep or real time, the Pioneer-3DX body.
- ``robots``: the searchers, each with an id, optional start pose (random when omitted) and priority w_i.
- ``sensors``: SICK LMS-200 laser and fiducial finder (Stage defaults).
- ``target``: the intruder's behaviour.
- ``controller``: the searcher's brain (particle filter, potential field, local planner).
- ``comms``: what teammates share (paper section 5.3: none, pose, particles).
- ``logging``: where the MCAP goes.
"""

from __future__ import annotations

import copy
import dataclasses
import difflib
import math
import re
import types
import typing
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from fleet.keys import valid_chunk


class ConfigError(ValueError):
    """A config problem, as one line: ``FILE: FIELD: PROBLEM; FIX``."""

    def __init__(self, file: str | Path, field_path: str, problem: str, fix: str) -> None:
        self.file = str(file)
        self.field_path = field_path
        self.problem = problem
        self.fix = fix
        where = f"{self.file}: {field_path}: " if field_path else f"{self.file}: "
        super().__init__(f"{where}{problem}; {fix}")


#: pioneer.inc's ``origin [-0.04465 0 0 0]``: the centre of rotation sits this far behind the body's centre.
#: The simulator's ``BodyParams.offset_x_m`` default; tests/test_config_starts.py keeps the two equal.
PIONEER_OFFSET_X_M = -0.04465


def _f(
    default: Any = dataclasses.MISSING,
    *,
    lo: float | None = None,
    hi: float | None = None,
    lo_open: bool = False,
    choices: tuple[str, ...] | None = None,
    help: str = "",
    factory: Any = None,
) -> Any:
    meta = {"lo": lo, "hi": hi, "lo_open": lo_open, "choices": choices, "help": help}
    if factory is not None:
        return field(default_factory=factory, metadata=meta)
    return field(default=default, metadata=meta)


@dataclass(frozen=True, kw_only=True)
class PoseConfig:
    x_m: float = _f(help="x in the map frame, metres")
    y_m: float = _f(help="y in the map frame, metres")
    theta_deg: float = _f(0.0, lo=-360.0, hi=360.0, help="heading, degrees counter-clockwise from +x")

    @property
    def theta_rad(self) -> float:
        return math.radians(self.theta_deg)


@dataclass(frozen=True, kw_only=True)
class MapConfig:
    path: str = _f(help="ROS map_server YAML, relative to the config file")
    cell_m: float = _f(0.15, lo=0.01, hi=2.0, help="planning grid cell size (paper: 15 cm)")
    exterior: str = _f(
        "free",
        choices=("free", "outside"),
        help="free: every free pixel is floor; outside: free space connected to the image border (white "
        "around a building) is neither searched nor driven (blocked, reported as outside, not as walls)",
    )
    unknown: str = _f(
        "blocked",
        choices=("blocked", "free"),
        help="what the map's unknown pixels (between free_thresh and occupied_thresh) are",
    )
    min_obstacle_px: int = _f(
        0,
        lo=0,
        hi=1_000_000,
        help="planning grid only: drop obstacle blobs (8-connected) of fewer pixels than this, the speckle "
        "of a scanned map (0: keep all; the simulated laser still sees them)",
    )


@dataclass(frozen=True, kw_only=True)
class BodyConfig:
    """Pioneer-3DX as Stage's pioneer.inc models it."""

    length_m: float = _f(0.511, lo=0.05, hi=5.0, lo_open=True)
    width_m: float = _f(0.4, lo=0.05, hi=5.0, lo_open=True)
    v_max_mps: float = _f(0.5, lo=0.0, hi=10.0, lo_open=True, help="linear velocity bound")
    w_max_dps: float = _f(90.0, lo=0.0, hi=720.0, lo_open=True, help="angular velocity bound")
    accel_mps2: float = _f(
        0.5, lo=0.0, hi=100.0, lo_open=True, help="linear acceleration limit (pioneer.inc)"
    )
    alpha_dps2: float = _f(
        90.0, lo=0.0, hi=10000.0, lo_open=True, help="angular acceleration limit (pioneer.inc)"
    )
    odom: str = _f("gps", choices=("gps", "odom"), help="gps: true pose; odom: integrated with error")
    odom_error: tuple[float, float, float] = _f(
        (0.03, 0.03, 0.05), help="odom only: error fractions of x, y, theta (Stage's odom_error)"
    )

    @property
    def radius_m(self) -> float:
        """Circumscribed radius about the centre of rotation, as the simulator computes it for this body
        (``simserver.params.BodyParams.radius_m`` with pioneer.inc's origin offset): the least clearance
        a random start gets, whatever ``sim.start_clearance_m`` says."""
        return math.hypot(abs(PIONEER_OFFSET_X_M) + 0.5 * self.length_m, 0.5 * self.width_m)


@dataclass(frozen=True, kw_only=True)
class SimConfig:
    seed: int = _f(1, lo=0, hi=2**63 - 1, help="run seed; every random draw derives from it")
    dt_s: float = _f(0.1, lo=0.001, hi=1.0, help="simulation step (Stage interval_sim: 100 ms)")
    duration_s: float = _f(120.0, lo=0.0, hi=1e6, lo_open=True, help="time limit of the run, sim seconds")
    mode: str = _f(
        "lockstep",
        choices=("lockstep", "realtime"),
        help="lockstep: deterministic, as fast as the CPUs allow; realtime: ticks on the wall clock",
    )
    realtime_factor: float = _f(1.0, lo=0.01, hi=1000.0, help="realtime only: sim seconds per wall second")
    cmd_timeout_s: float = _f(
        10.0,
        lo=0.01,
        hi=600.0,
        help="lockstep watchdog: a tick that waits this long (wall seconds) is reported as stalled, naming "
        "who it waits for, and again every cmd_timeout_s; it never decides a tick",
    )
    stall_abort_s: float = _f(
        60.0,
        lo=0.1,
        hi=86400.0,
        help="lockstep: a tick stalled this long (wall seconds) stops the run, naming who it waited for (exit 1)",
    )
    start_clearance_m: float = _f(
        0.5,
        lo=0.0,
        hi=10.0,
        help="random starts: minimum clearance from walls (never below the body's radius)",
    )
    stop_when: str = _f(
        "duration",
        choices=("duration", "first_observation", "map_cleared"),
        help="end the run at its time limit, or after the tick a searcher first sees the target, or after "
        "the tick a searcher's cloud is first eliminated (map cleared, the paper's A2)",
    )
    team_size: int = _f(
        0,
        lo=0,
        hi=10_000,
        help="run the first k robots of the list (0: all); the target's random start is judged against all",
    )
    on_controller_failure: str = _f(
        "stop",
        choices=("stop", "continue"),
        help="a controller process that dies: stop the run (exit 1), or lose that robot and let the team go "
        "on (paper 6.3): its body holds still, teammates stop waiting for it, the run exits 3",
    )
    body: BodyConfig = _f(factory=BodyConfig)


@dataclass(frozen=True, kw_only=True)
class RobotConfig:
    id: str = _f(help="robot id: letters, digits, '_', '-', '.'")
    start: PoseConfig | None = _f(None, help="start pose; omitted: random in reachable free space")
    priority: float = _f(1.0, lo=0.0, hi=1e6, lo_open=True, help="w_i of the paper's eq. 6")


@dataclass(frozen=True, kw_only=True)
class LaserConfig:
    """SICK LMS-200 as Stage's sick.inc models it."""

    range_max_m: float = _f(8.0, lo=0.1, hi=100.0)
    fov_deg: float = _f(180.0, lo=1.0, hi=360.0, help="field of view (paper B1: 120)")
    samples: int = _f(180, lo=2, hi=4096, help="beams, spaced fov/(samples-1)")
    noise_std_m: float = _f(0.0, lo=0.0, hi=1.0, help="Stage ranger noise: constant part")
    noise_prop: float = _f(0.0, lo=0.0, hi=1.0, help="Stage ranger noise: proportional to range")
    noise_angle_deg: float = _f(0.0, lo=0.0, hi=10.0, help="Stage ranger noise: beam angle")


@dataclass(frozen=True, kw_only=True)
class FiducialConfig:
    """Stage's fiducial finder (model_fiducial.cc defaults)."""

    range_max_m: float = _f(8.0, lo=0.1, hi=100.0)
    range_max_id_m: float = _f(5.0, lo=0.0, hi=100.0, help="ids are readable up to this range")
    fov_deg: float = _f(180.0, lo=1.0, hi=360.0)
    noise_range_m: float = _f(0.0, lo=0.0, hi=1.0)
    noise_bearing_deg: float = _f(0.0, lo=0.0, hi=10.0)
    noise_heading_deg: float = _f(0.0, lo=0.0, hi=180.0)


@dataclass(frozen=True, kw_only=True)
class SensorsConfig:
    laser: LaserConfig = _f(factory=LaserConfig)
    fiducial: FiducialConfig = _f(factory=FiducialConfig)


@dataclass(frozen=True, kw_only=True)
class TargetConfig:
    behaviour: str = _f(
        "wander", choices=("wander", "evade", "waypoints", "none"), help="none: no target (the paper's A2)"
    )
    speed_mps: float = _f(0.3, lo=0.0, hi=5.0, help="paper: the target moves at 0.3 m/s")
    goal_interval_s: float = _f(30.0, lo=0.1, hi=1e5, help="wander: a new goal after this long")
    start: PoseConfig | None = _f(None, help="omitted: random in reachable free space")
    waypoints: tuple[tuple[float, float], ...] = _f((), help="waypoints: [[x_m, y_m], ...]")
    fiducial_id: int = _f(1, lo=0, hi=1_000_000)
    radius_m: float = _f(0.2, lo=0.05, hi=2.0)
    sight_range_m: float = _f(8.0, lo=0.0, hi=100.0, help="evade: sees searchers this far")
    evade_horizon_m: float = _f(5.0, lo=0.1, hi=100.0, help="evade: how far ahead it plans its escape")
    min_start_distance_m: float = _f(
        0.0,
        lo=0.0,
        hi=10_000.0,
        help="random start: redrawn until no searcher sees it and every searcher is at least this far by map distance",
    )


@dataclass(frozen=True, kw_only=True)
class ControllerConfig:
    """The searcher's brain. The paper gives none of these figures but sigma1/sigma2; see controller/."""

    particles: int = _f(2000, lo=1, hi=1_000_000, help="N_p")
    force_subset: int = _f(200, lo=1, hi=1_000_000, help="N_s, particles drawn for the forces")
    sigma_m: float = _f(3.0, lo=0.01, hi=1000.0, help="sigma of eq. 5, metres of map distance")
    lookahead_m: float = _f(0.8, lo=0.0, hi=100.0, help="direction-field circle (a few robot radii)")
    prior_speed_mps: float = _f(0.3, lo=0.0, hi=10.0, help="r_t/dt before any observation")
    sigma1_ratio: float = _f(1.0 / 3.0, lo=0.0, hi=10.0, help="sigma1 = ratio * mu (paper: 1/3)")
    sigma2_ratio: float = _f(1.0, lo=0.0, hi=10.0, help="sigma2 = ratio * mu (paper: 1)")
    heading_noise_deg: float = _f(8.0, lo=0.0, hi=180.0, help="Gaussian on each particle's heading, per tick")
    obs_noise_m: float = _f(0.3, lo=0.001, hi=100.0, help="Gaussian of positive information")
    inertia_weight: float = _f(0.5, lo=0.0, hi=100.0, help="section 6.2 heading term")
    max_speed_mps: float = _f(0.2, lo=0.0, hi=10.0, lo_open=True, help="paper: searchers move at 0.2 m/s")
    robot_radius_m: float = _f(0.3, lo=0.01, hi=5.0)
    standoff_m: float = _f(
        1.2, lo=0.0, hi=100.0, help="tracking: no nearer the target it sees than this (centres); 0: no limit"
    )
    cloud_max_points: int = _f(
        200,
        lo=0,
        hi=1_000_000,
        help="cloud messages (for viewing only) carry at most this many, evenly spaced",
    )


@dataclass(frozen=True, kw_only=True)
class CommsConfig:
    mode: str = _f(
        "pose",
        choices=("none", "pose", "particles"),
        help="paper 5.3: none, pose+observation, or also the force particles",
    )


@dataclass(frozen=True, kw_only=True)
class ProcessFault:
    """One process stopped (SIGSTOP, then SIGCONT) or killed (SIGKILL) when the run reaches a sim time.

    A controller's kill with ``sim.on_controller_failure: continue`` (paper section 6.3) is timed by the
    simulator: it takes the robot out at the first tick at or after ``at_s`` and the launcher kills the
    process when it sees that tick's clock, so the run stays deterministic."""

    process: str = _f(help="role/id of the process, e.g. controller/r2 or simserver/sim")
    at_s: float = _f(lo=0.0, hi=1e6, help="sim time at which it happens")
    action: str = _f("stop", choices=("stop", "kill"), help="stop: frozen for for_s wall seconds; kill: gone")
    for_s: float = _f(3.0, lo=0.0, hi=3600.0, help="stop only: how long it stays frozen, wall seconds")


@dataclass(frozen=True, kw_only=True)
class FaultsConfig:
    """Seeded, deterministic faults (paper section 6.3): processes stopped or killed, shares lost, late or
    out of range. The comms model is controller.comms; its draws are keyed by (seed, tick, sender, receiver)."""

    processes: tuple[ProcessFault, ...] = _f(
        (), help="[{process: controller/r2, at_s: 30, action: stop, for_s: 3}]"
    )
    share_drop_prob: float = _f(0.0, lo=0.0, hi=1.0, help="each share is lost with this probability")
    share_delay_ticks: int = _f(0, lo=0, hi=10_000, help="a share of tick t is used at tick t + delay")
    share_range_m: float = _f(0.0, lo=0.0, hi=1e6, help="shares travel at most this far (0: no limit)")
    share_relay: bool = _f(False, help="with share_range_m: teammates in range pass shares on (one hop)")


def view_every_ticks(view_hz: float, dt_s: float) -> int:
    """Every how many ticks the views are drawn (``logging.view_hz`` at ``sim.dt_s``, at least every
    tick): the recorder's Foxglove channels, the rerun bridge and the cloud points a controller puts on
    the wire all keep the ticks that are multiples of it.

    >>> view_every_ticks(2.0, 0.1), view_every_ticks(100.0, 0.1)
    (5, 1)
    """
    return max(1, round(1.0 / (view_hz * dt_s)))


@dataclass(frozen=True, kw_only=True)
class LoggingConfig:
    dir: str = _f("logs", help="MCAP output folder, relative to the working directory")
    chunk_s: float = _f(1.0, lo=0.01, hi=60.0, help="close an MCAP chunk at least this often (sim time)")
    view_hz: float = _f(
        2.0,
        lo=0.01,
        hi=1000.0,
        help="views at this rate of sim time: the Foxglove channels (view/...), the viewer, and the cloud points on the wire",
    )
    compression: str = _f(
        "zstd",
        choices=("zstd", "lz4", "none"),
        help="MCAP chunk compression: zstd is about half the size of lz4, lz4 costs the recorder less CPU",
    )


@dataclass(frozen=True, kw_only=True)
class SecurityConfig:
    mode: str = _f(
        "usrpwd",
        choices=("usrpwd", "none"),
        help="usrpwd: the launcher's router admits one fresh identity per process and applies access "
        "control made from the key space; none: any client may read and write the run",
    )


@dataclass(frozen=True, kw_only=True)
class FleetConfig:
    map: MapConfig = _f()
    robots: tuple[RobotConfig, ...] = _f()
    sim: SimConfig = _f(factory=SimConfig)
    sensors: SensorsConfig = _f(factory=SensorsConfig)
    target: TargetConfig = _f(factory=TargetConfig)
    controller: ControllerConfig = _f(factory=ControllerConfig)
    comms: CommsConfig = _f(factory=CommsConfig)
    security: SecurityConfig = _f(factory=SecurityConfig)
    logging: LoggingConfig = _f(factory=LoggingConfig)
    faults: FaultsConfig = _f(factory=FaultsConfig)
    source: str = field(default="", metadata={"internal": True})
    overrides: tuple[str, ...] = field(default=(), metadata={"internal": True})
    roster: tuple[RobotConfig, ...] = field(default=(), metadata={"internal": True})  # every robot listed

    @property
    def map_path(self) -> Path:
        """The map YAML, resolved against the config file's folder."""
        p = Path(self.map.path)
        return p if p.is_absolute() else Path(self.source).resolve().parent / p

    @property
    def robot_ids(self) -> tuple[str, ...]:
        return tuple(r.id for r in self.robots)

    @property
    def ticks(self) -> int:
        """Number of ticks of the run: duration over dt, rounded."""
        return max(1, round(self.sim.duration_s / self.sim.dt_s))


# ---------------------------------------------------------------------------------------------------------
# generic validation over the dataclasses above

_TYPE_NAMES = {int: "an integer", float: "a number", str: "a string", bool: "true or false"}


def _hints(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def _describe(tp: Any) -> str:
    if tp in _TYPE_NAMES:
        return _TYPE_NAMES[tp]
    if dataclasses.is_dataclass(tp):
        return "a mapping"
    origin = typing.get_origin(tp)
    if origin is tuple:
        return "a list"
    return str(tp)


def did_you_mean(key: str, known: typing.Iterable[str]) -> str:
    """The fix for an unknown key: the closest known key, else the list of known keys."""
    names = list(known)
    close = difflib.get_close_matches(key, names, n=1)
    return f"did you mean '{close[0]}'?" if close else f"known keys: {', '.join(names)}"


class _Validator:
    def __init__(self, file: str) -> None:
        self.file = file

    def fail(self, path: str, problem: str, fix: str) -> typing.NoReturn:
        raise ConfigError(self.file, path, problem, fix)

    def build(self, cls: type, data: Any, path: str) -> Any:
        if not isinstance(data, Mapping):
            self.fail(
                path or "(top level)",
                f"expected a mapping, got {type(data).__name__}",
                f"write {path or 'the file'} as 'key: value' lines",
            )
        fields = {f.name: f for f in dataclasses.fields(cls) if not f.metadata.get("internal")}
        for key in data:
            if not isinstance(key, str) or key not in fields:
                self.fail(self.join(path, str(key)), "unknown key", did_you_mean(str(key), fields))
        hints = _hints(cls)
        kwargs: dict[str, Any] = {}
        for name, f in fields.items():
            sub = self.join(path, name)
            if name not in data:
                if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                    self.fail(
                        sub, "missing", f"add '{name}:' ({f.metadata.get('help') or _describe(hints[name])})"
                    )
                continue
            kwargs[name] = self.value(hints[name], data[name], sub, f.metadata)
        return cls(**kwargs)

    @staticmethod
    def join(path: str, name: str) -> str:
        return f"{path}.{name}" if path else name

    def value(self, tp: Any, raw: Any, path: str, meta: Mapping[str, Any]) -> Any:
        origin = typing.get_origin(tp)
        if origin in (typing.Union, types.UnionType):
            args = [a for a in typing.get_args(tp) if a is not type(None)]
            if raw is None:
                return None
            return self.value(args[0], raw, path, meta)
        if dataclasses.is_dataclass(tp):
            return self.build(typing.cast(type, tp), raw, path)
        if origin is tuple:
            items = typing.get_args(tp)
            if not isinstance(raw, list | tuple):
                self.fail(
                    path, f"expected a list, got {type(raw).__name__} {raw!r}", "write it as a YAML list"
                )
            if len(items) == 2 and items[1] is Ellipsis:
                return tuple(self.value(items[0], item, f"{path}[{i}]", {}) for i, item in enumerate(raw))
            if len(raw) != len(items):
                self.fail(
                    path,
                    f"expected {len(items)} items, got {len(raw)}",
                    f"write a list of {len(items)} numbers",
                )
            return tuple(
                self.value(a, item, f"{path}[{i}]", {})
                for i, (a, item) in enumerate(zip(items, raw, strict=True))
            )
        return self.scalar(tp, raw, path, meta)

    def scalar(self, tp: Any, raw: Any, path: str, meta: Mapping[str, Any]) -> Any:
        ok: bool
        if tp is bool:
            ok = isinstance(raw, bool)
        elif tp is int:
            ok = isinstance(raw, int) and not isinstance(raw, bool)
        elif tp is float:
            ok = isinstance(raw, int | float) and not isinstance(raw, bool)
        elif tp is str:
            ok = isinstance(raw, str)
        else:  # pragma: no cover - schema bug
            raise TypeError(f"unsupported config type {tp}")
        if not ok:
            self.fail(
                path,
                f"expected {_describe(tp)}, got {type(raw).__name__} {raw!r}",
                f"write {_describe(tp)}" + (f" ({meta['help']})" if meta.get("help") else ""),
            )
        value = float(raw) if tp is float else raw
        if tp is float and not math.isfinite(value):
            self.fail(path, f"{raw!r} is not finite", "write a finite number")
        choices = meta.get("choices")
        if choices and value not in choices:
            close = difflib.get_close_matches(str(value), list(choices), n=1)
            hint = f"did you mean '{close[0]}'? " if close else ""
            self.fail(
                path,
                f"{value!r} is not one of {', '.join(choices)}",
                f"{hint}use one of {', '.join(choices)}",
            )
        lo, hi = meta.get("lo"), meta.get("hi")
        if lo is not None and (value < lo or (meta.get("lo_open") and value == lo)):
            rel = ">" if meta.get("lo_open") else ">="
            self.fail(
                path,
                f"{value!r} is out of range",
                f"use a value {rel} {lo:g}" + (f" and <= {hi:g}" if hi is not None else ""),
            )
        if hi is not None and value > hi:
            self.fail(path, f"{value!r} is out of range", f"use a value <= {hi:g}")
        return value


def parse_config(data: Any, source: str | Path) -> FleetConfig:
    """Validate already-parsed YAML; structural checks only (no map loading)."""
    v = _Validator(str(source))
    cfg: FleetConfig = v.build(FleetConfig, data, "")
    cfg = dataclasses.replace(cfg, source=str(source))
    if not cfg.robots:
        v.fail("robots", "no robots", "list at least one robot, e.g. '- id: r1'")
    seen: set[str] = set()
    for i, robot in enumerate(cfg.robots):
        if not valid_chunk(robot.id):
            v.fail(
                f"robots[{i}].id", f"{robot.id!r} is not a valid id", "use letters, digits, '_', '-' or '.'"
            )
        if robot.id in seen:
            v.fail(f"robots[{i}].id", f"duplicate id {robot.id!r}", "give every robot its own id")
        seen.add(robot.id)
    if cfg.sim.team_size > len(cfg.robots):
        v.fail(
            "sim.team_size",
            f"{cfg.sim.team_size} exceeds the {len(cfg.robots)} robots listed",
            f"use at most {len(cfg.robots)}, or list more robots",
        )
    k = cfg.sim.team_size or len(cfg.robots)
    cfg = dataclasses.replace(cfg, roster=cfg.robots, robots=cfg.robots[:k])
    processes = ["simserver/sim", "recorder/rec", *(f"controller/{r.id}" for r in cfg.robots)]
    for i, fault in enumerate(cfg.faults.processes):
        if fault.process not in processes:
            v.fail(
                f"faults.processes[{i}].process",
                f"{fault.process!r} is no process of this run",
                f"name one of {', '.join(processes)}",
            )
    if cfg.target.behaviour == "waypoints" and not cfg.target.waypoints:
        v.fail(
            "target.waypoints", "behaviour 'waypoints' needs waypoints", "add 'waypoints: [[x_m, y_m], ...]'"
        )
    if cfg.controller.force_subset > cfg.controller.particles:
        v.fail(
            "controller.force_subset",
            f"{cfg.controller.force_subset} exceeds particles ({cfg.controller.particles})",
            "use a subset no larger than controller.particles",
        )
    if cfg.sensors.fiducial.range_max_id_m > cfg.sensors.fiducial.range_max_m:
        v.fail(
            "sensors.fiducial.range_max_id_m",
            "exceeds range_max_m",
            "keep the id range within the detection range",
        )
    return cfg


def check_against_map(cfg: FleetConfig) -> None:
    """Load the map and check every configured pose, and that random starts fit; raises ConfigError."""
    from fleet.maps import KIND_WORDS, MapError, cell_kind_at, load_map, resolve

    v = _Validator(cfg.source)
    path = cfg.map_path
    if not path.exists():
        v.fail(
            "map.path",
            f"map file {path} does not exist",
            "point map.path at a ROS map_server YAML (relative to the config file)",
        )
    try:
        info = load_map(path)
    except MapError as exc:
        v.fail("map.path", f"cannot load the map: {exc}", "fix the map file or choose another map")
    resolved = resolve(info, cfg.map.exterior, cfg.map.unknown)
    grid = resolved.grid
    if cfg.map.cell_m < grid.cell_m - 1e-9:
        v.fail(
            "map.cell_m",
            f"{cfg.map.cell_m:g} m is finer than the map's resolution {grid.cell_m:g} m",
            f"use map.cell_m >= {grid.cell_m:g}",
        )
    poses: list[tuple[str, PoseConfig]] = [
        (f"robots[{i}].start", r.start) for i, r in enumerate(cfg.roster or cfg.robots) if r.start is not None
    ]
    if cfg.target.start is not None and cfg.target.behaviour != "none":
        poses.append(("target.start", cfg.target.start))
    for name, pose in poses:
        if not bool(grid.is_free_xy(pose.x_m, pose.y_m)):
            kind = cell_kind_at(resolved, pose.x_m, pose.y_m)
            where = f"({pose.x_m:.2f}, {pose.y_m:.2f})"
            if kind is None:
                problem = f"{where} is outside the map {cfg.map.path}"
            else:
                problem = f"{where} is {KIND_WORDS.get(kind, 'inside a wall')} of {cfg.map.path}"
                if kind == 2:
                    problem += " (map.unknown: blocked)"
                elif kind == 3:
                    problem += " (map.exterior: outside: free space connected to the image border)"
            v.fail(name, problem, "move it to free space")
    _check_random_starts(cfg, grid, v)
    _check_fair_start(cfg, grid, v)
    for i, (x, y) in enumerate(cfg.target.waypoints):
        if not bool(grid.is_free_xy(x, y)):
            v.fail(
                f"target.waypoints[{i}]",
                f"({x:.2f}, {y:.2f}) is not in free space of {cfg.map.path}",
                "move it to free space",
            )


def random_start_clearance_m(cfg: FleetConfig) -> float:
    """The clearance from walls a random start gets: ``sim.start_clearance_m``, but never less than the
    body's circumscribed radius (:attr:`BodyConfig.radius_m`), as the simulator places random starts."""
    return max(cfg.sim.start_clearance_m, cfg.sim.body.radius_m)


def random_starts(cfg: FleetConfig) -> list[str]:
    """The fields that start at random: each robot without ``start``, and a target without ``start``
    (unless its behaviour is ``none``: then there is no target). Every robot listed counts, also those
    ``sim.team_size`` leaves out: the simulator draws their starts too (the target's is judged against them)."""
    out = [f"robots[{i}]" for i, r in enumerate(cfg.roster or cfg.robots) if r.start is None]
    if cfg.target.start is None and cfg.target.behaviour != "none":
        out.append("target")
    return out


def _check_random_starts(cfg: FleetConfig, grid: Any, v: _Validator) -> None:
    """Fail on ``sim.start_clearance_m`` when something starts at random and no cell of the map (at its
    native resolution, the simulator's grid) has the clearance a random start needs."""
    from fleet.maps import start_cells, start_clearance

    who = random_starts(cfg)
    if not who:
        return
    clearance = random_start_clearance_m(cfg)
    if bool(start_cells(grid, clearance).any()):
        return
    room = start_clearance(grid)
    best = float(room[~grid.blocked].max()) if bool((~grid.blocked).any()) else 0.0
    best = math.floor(best * 100.0) / 100.0  # shown and suggested: a value that works
    named = who[:3] + ([f"{len(who) - 3} more"] if len(who) > 3 else [])
    starts = named[0] if len(named) == 1 else ", ".join(named[:-1]) + " and " + named[-1]
    give = f"give {starts} a 'start:' pose in free space"
    radius = cfg.sim.body.radius_m
    if clearance > cfg.sim.start_clearance_m:
        problem = (
            f"no free cell of {cfg.map.path} has {clearance:.2f} m clearance (the body's radius) "
            f"for the random start of {starts}; the most is {best:g} m"
        )
        fix = give
    else:
        problem = (
            f"no free cell of {cfg.map.path} has {clearance:g} m clearance for the random start of "
            f"{starts}; the most is {best:g} m"
        )
        fix = f"lower sim.start_clearance_m to {best:g} or less, or {give}" if best >= radius else give
    v.fail("sim.start_clearance_m", problem, fix)


def _check_fair_start(cfg: FleetConfig, grid: Any, v: _Validator) -> None:
    """Fail on ``target.min_start_distance_m`` when the target starts at random, every robot listed has a
    fixed start, and no random-start cell (in the first robot's region) is that far by map distance from
    all of them: the simulator's fair start (``simserver.starts``) would find none. Whether a start is
    in a searcher's view is left to the simulator's own draw."""
    from fleet.grid import flood_fill, reachable
    from fleet.maps import start_cells

    t = cfg.target
    roster = cfg.roster or cfg.robots
    if t.min_start_distance_m <= 0 or t.start is not None or t.behaviour == "none":
        return
    if any(r.start is None for r in roster) or not roster:
        return
    ok = start_cells(grid, random_start_clearance_m(cfg))
    cells = [grid.cell_of(r.start.x_m, r.start.y_m) for r in roster if r.start is not None]
    r0, c0 = (int(cells[0][0]), int(cells[0][1]))
    if not ok[r0, c0]:
        return  # the simulator then draws in the largest region; it reports there
    ok &= reachable(~ok, [(r0, c0)])
    for r, c in cells:
        fill = flood_fill(grid.blocked, (int(r), int(c)))
        ok &= (fill < 0) | (fill * grid.cell_m >= t.min_start_distance_m - 1e-9)
    if not ok.any():
        v.fail(
            "target.min_start_distance_m",
            f"no free cell of {cfg.map.path} with room for the target's random start is "
            f"{t.min_start_distance_m:g} m of map distance from every robot's start",
            "lower target.min_start_distance_m or move the robots' starts",
        )


def _inside(grid: Any, pose: PoseConfig) -> bool:
    row, col = grid.cell_of(pose.x_m, pose.y_m)
    return bool(grid.inside(row, col))


# ---------------------------------------------------------------------------------------------------------
# reading YAML: the loader, duplicate keys, overrides

#: YAML 1.2 floats that YAML 1.1 (PyYAML's resolver) reads as strings: an exponent without a dot or without
#: a sign (1e-3, 1E-3, 5e2, 1.5e3, .5e3). Dotted forms without an exponent (0.5, .5, 5.) it already reads.
_FLOAT_EXPONENT = re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$")


class ConfigLoader(yaml.SafeLoader):
    """PyYAML's safe loader that also reads YAML 1.2 exponent floats (``1e-3``, ``5E2``) as numbers.

    A subclass, so the global ``yaml.SafeLoader`` is untouched. Fleet configs are read with it
    (see :func:`read_yaml`, which also rejects duplicate keys) and so are ``--set`` values.
    """


ConfigLoader.add_implicit_resolver("tag:yaml.org,2002:float", _FLOAT_EXPONENT, list("-+0123456789."))

_MERGE_TAG = "tag:yaml.org,2002:merge"


def _join(path: str, name: str) -> str:
    return f"{path}.{name}" if path else name


def _check_duplicates(node: yaml.Node, path: str, source: str, seen: set[int]) -> None:
    """Raise ConfigError at the first key that appears twice in one mapping (PyYAML keeps the last one)."""
    if id(node) in seen:  # an alias of a node already walked (or a recursive one)
        return
    seen.add(id(node))
    if isinstance(node, yaml.MappingNode):
        first_line: dict[tuple[str, str], int] = {}
        for key_node, value_node in node.value:
            sub = path
            if isinstance(key_node, yaml.ScalarNode) and key_node.tag != _MERGE_TAG:
                key = (key_node.tag, key_node.value)
                sub = _join(path, key_node.value)
                line = key_node.start_mark.line + 1
                if key in first_line:
                    raise ConfigError(
                        source,
                        sub,
                        f"duplicate key '{key_node.value}' at line {line} (first at line {first_line[key]})",
                        f"keep one '{key_node.value}:' and merge the two into it",
                    )
                first_line[key] = line
            _check_duplicates(value_node, sub, source, seen)
    elif isinstance(node, yaml.SequenceNode):
        for i, item in enumerate(node.value):
            _check_duplicates(item, f"{path}[{i}]", source, seen)


def read_yaml(text: str, source: str | Path) -> Any:
    """Parse YAML text with :class:`ConfigLoader`; a duplicate key raises ConfigError naming it.

    ``source`` names the file in the error. YAML syntax errors propagate as ``yaml.YAMLError``.
    """
    loader = ConfigLoader(text)
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        _check_duplicates(node, "", str(source), set())
        return loader.construct_document(node)
    finally:
        loader.dispose()


_PATH_STEP = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)((?:\[[0-9]+\])*)")
_SET_EXAMPLE = "e.g. --set sim.seed=3 or --set robots[0].start.x_m=2"


def _parse_override_path(text: str) -> list[str | int] | None:
    """``a.b[0].c`` as steps ``['a', 'b', 0, 'c']``; None if it is not of that form."""
    steps: list[str | int] = []
    for part in text.split("."):
        m = _PATH_STEP.fullmatch(part)
        if m is None:
            return None
        steps.append(m.group(1))
        steps.extend(int(i) for i in re.findall(r"\[([0-9]+)\]", m.group(2)))
    return steps


def _field_types(cls: type) -> dict[str, Any]:
    hints = _hints(cls)
    return {f.name: hints[f.name] for f in dataclasses.fields(cls) if not f.metadata.get("internal")}


def _blank(cls: type, name: str) -> Any:
    """What an override into field ``name`` of ``cls`` starts from when the file does not give it: the
    default list (so ``sim.body.odom_error[2]=0.1`` keeps the other two), else an empty mapping or list."""
    f = next(f for f in dataclasses.fields(cls) if f.name == name)
    tp = _unwrap_optional(_hints(cls)[name])
    if typing.get_origin(tp) is not tuple:
        return {}
    default = f.default if f.default is not dataclasses.MISSING else ()
    return typing.cast(list[Any], _plain(default))


def _unwrap_optional(tp: Any) -> Any:
    if typing.get_origin(tp) in (typing.Union, types.UnionType):
        return next(a for a in typing.get_args(tp) if a is not type(None))
    return tp


def _apply_one(data: dict[str, Any], text: str, source: str) -> None:
    """Set one ``PATH=VALUE`` override in the raw mapping ``data`` (in place), the path checked against
    the schema (FleetConfig) so that a typo is an unknown key with a did-you-mean."""
    path_text, eq, value_text = text.partition("=")
    path_text = path_text.strip()
    if not eq:
        raise ConfigError(
            source,
            path_text,
            f"--set {text!r} has no '='",
            f"write --set {path_text or 'PATH'}=VALUE, {_SET_EXAMPLE}",
        )
    steps = _parse_override_path(path_text)
    if not steps:
        indexed = re.sub(r"\.([0-9]+)(?=\.|$)", r"[\1]", path_text)
        raise ConfigError(
            source,
            path_text or "(empty)",
            f"--set {text!r}: the path is not of the form a.b[0].c",
            f"index a list in brackets, --set {indexed}={value_text}"
            if indexed != path_text and _parse_override_path(indexed)
            else f"name a config field as errors do, {_SET_EXAMPLE}",
        )
    try:
        value = read_yaml(value_text, source)
    except ConfigError as exc:  # a key twice inside the value
        inner = exc.field_path
        raise ConfigError(
            source,
            path_text + (inner if inner.startswith("[") else f".{inner}"),
            f"{exc.problem} of the --set value",
            exc.fix,
        ) from None
    except yaml.YAMLError as exc:
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise ConfigError(
            source,
            path_text,
            f"--set value {value_text!r} is not valid YAML ({problem})",
            "quote the value for the shell, e.g. --set 'robots=[{id: r1}]'",
        ) from None
    tp: Any = FleetConfig
    node: Any = data
    where = ""
    for i, step in enumerate(steps):
        last = i == len(steps) - 1
        tp = _unwrap_optional(tp)
        if isinstance(step, str):
            if not dataclasses.is_dataclass(tp):
                raise ConfigError(
                    source,
                    where,
                    f"--set {path_text}: {where} is {_describe(tp)}, it has no key '{step}'",
                    f"set {where} itself, {_SET_EXAMPLE}",
                )
            owner = tp
            fields = _field_types(typing.cast(type, tp))
            sub = _join(where, step)
            if step not in fields:
                raise ConfigError(
                    source, sub, f"unknown key in --set {path_text}", did_you_mean(step, fields)
                )
            tp = fields[step]
            if not isinstance(node, dict):
                raise ConfigError(
                    source,
                    where,
                    f"--set {path_text}: the file gives {where} as {type(node).__name__}, not a mapping",
                    f"fix {where} in the file first",
                )
            if last:
                node[step] = value
            else:
                if node.get(step) is None:
                    node[step] = _blank(typing.cast(type, owner), step)
                node = node[step]
            where = sub
        else:
            sub = f"{where}[{step}]"
            if typing.get_origin(tp) is not tuple:
                raise ConfigError(
                    source,
                    sub,
                    f"--set {path_text}: {where} is {_describe(tp)}, not a list",
                    f"drop the index, {_SET_EXAMPLE}",
                )
            items = typing.get_args(tp)
            if not isinstance(node, list):
                raise ConfigError(
                    source,
                    where,
                    f"--set {path_text}: the file gives {where} as {type(node).__name__}, not a list",
                    f"fix {where} in the file first",
                )
            if step >= len(node):
                raise ConfigError(
                    source,
                    sub,
                    f"--set {path_text}: {where} has {len(node)} items",
                    (f"use an index below {len(node)}, or " if node else "")
                    + f"set the whole list, e.g. --set '{where}=[...]'",
                )
            tp = items[0] if len(items) == 2 and items[1] is Ellipsis else items[min(step, len(items) - 1)]
            if last:
                node[step] = value
            else:
                if node[step] is None:
                    node[step] = {}
                node = node[step]
            where = sub


def apply_overrides(data: Any, overrides: Sequence[str], source: str | Path) -> Any:
    """The raw config mapping with each ``PATH=VALUE`` override applied in order (later ones win).

    ``PATH`` names a field as errors do (``sim.seed``, ``robots[0].start.x_m``, ``target.waypoints[1]``);
    ``VALUE`` is read as YAML with :class:`ConfigLoader` (``3``, ``1e-3``, ``none``, ``[1, 2]``, ``{x_m: 1,
    y_m: 2}``, empty or ``null`` for "not given"). Missing mappings on the way are created; a list index
    must exist. ``data`` is not modified. The result still goes through :func:`parse_config`, so an
    override is validated exactly as the same value written in the file. Raises ConfigError.
    """
    if not overrides:
        return data
    out: Any = {} if data is None else copy.deepcopy(data)
    if not isinstance(out, dict):
        return out  # parse_config reports that the file is not a mapping
    for text in overrides:
        _apply_one(out, text, str(source))
    return out


def load_config(path: str | Path, overrides: Sequence[str] = (), *, check_map: bool = True) -> FleetConfig:
    """Read, validate and (by default) check a fleet config against its map. Raises ConfigError.

    ``overrides`` are ``PATH=VALUE`` strings (``fleet run --set``), applied to the file's mapping before
    validation (:func:`apply_overrides`); the returned config records them in ``overrides``.
    """
    p = Path(path)
    if not p.exists():
        raise ConfigError(p, "", "no such file", "check the path of the config file")
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(p, "", f"cannot read it ({exc})", "make it a readable UTF-8 YAML file") from None
    try:
        data = read_yaml(text, p)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}" if mark else "somewhere"
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise ConfigError(p, "", f"YAML syntax error at {where}: {problem}", "fix the YAML syntax") from None
    data = apply_overrides(data, overrides, p)
    cfg = parse_config(data if data is not None else {}, p)
    cfg = dataclasses.replace(cfg, overrides=tuple(overrides))
    if check_map:
        check_against_map(cfg)
    return cfg


def write_resolved(cfg: FleetConfig, folder: str | Path) -> Path:
    """Write the resolved config as a standalone file ``folder/<config stem>.yaml`` and return its path.

    This is how a run with ``--set`` overrides reaches its processes, which each read a config file: the
    file holds every value (defaults filled in, overrides applied) and the map as an absolute path, so it
    loads from any folder to the same config. A comment header names the source file and the overrides.
    """
    data = to_dict(cfg)
    data["map"]["path"] = str(cfg.map_path)
    header = [f"# resolved from {cfg.source}"] + [f"#   --set {o}" for o in cfg.overrides]
    out = Path(folder) / f"{Path(cfg.source).stem or 'fleet'}.yaml"
    body = yaml.safe_dump(data, sort_keys=True, default_flow_style=False)
    out.write_text("\n".join(header) + "\n" + body, encoding="utf-8")
    return out


def to_dict(cfg: FleetConfig) -> dict[str, Any]:
    """The resolved config as plain data (defaults filled in), e.g. for MCAP metadata."""
    out = dataclasses.asdict(cfg)
    out.pop("source", None)
    out.pop("overrides", None)
    out["robots"] = out.pop("roster") or out["robots"]  # every robot listed; sim.team_size picks the first k
    return typing.cast(dict[str, Any], _plain(out))


def _plain(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {k: _plain(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_plain(v) for v in obj]
    return obj


def dump_resolved(cfg: FleetConfig) -> str:
    """The resolved config as canonical YAML (sorted keys), the form stored in every log."""
    return yaml.safe_dump(to_dict(cfg), sort_keys=True, default_flow_style=False)
