"""The config's schema: one frozen dataclass per section, each field one setting with its default.

A field is declared with :func:`setting`, which records its bounds, its words and its help next to the
default; the validator (:mod:`fleet.config.validate`) reads them, so a setting is declared in one place.
Every figure the paper gives is the default; the paper's symbol is named in the field help.

Sections (the keys of :class:`FleetConfig`):

- ``map``: the ROS map_server YAML and the planning cell size (paper: 15 cm).
- ``sim``: seed, step, time limit, lockstep or real time, the Pioneer-3DX body.
- ``robots``: the searchers, each with an id, optional start pose (random when omitted) and priority w_i.
- ``sensors``: SICK LMS-200 laser and fiducial finder (Stage defaults).
- ``target``: the intruder's behaviour; ``targets``: several intruders (paper section 6.7), a list of
  the same sections, each with its own ``id`` and ``fiducial_id`` (``target:`` stays valid for one).
- ``controller``: the searcher's brain (particle filter, potential field, local planner).
- ``comms``: what teammates share (paper section 5.3: none, pose, particles).
- ``security``: the router's access control.
- ``logging``: where the MCAP goes.
- ``faults``: processes stopped or killed, shares lost, late or out of range (paper section 6.3).
- ``ros``: the ROS 2 topics of a world served over ROS 2 (``sim.world: ros``, docs/ros2.md).

The processes read some sections whole: ``controller.params.BrainParams`` is a ``ControllerConfig``
with the brain's own figures added, ``simserver.params`` does the same for the body, the sensors and
the target, so a setting reaches them by its field name. This module imports nothing of the package.
"""

from __future__ import annotations

import dataclasses
import math
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

#: pioneer.inc's ``origin [-0.04465 0 0 0]``: the body's centre lies this far ahead of the centre of
#: rotation (negative: 4.5 cm behind it). The simulator's ``BodyParams.offset_x_m`` default.
PIONEER_OFFSET_X_M = -0.04465


def setting(
    default: Any = dataclasses.MISSING,
    *,
    lo: float | None = None,
    hi: float | None = None,
    lo_open: bool = False,
    choices: tuple[str, ...] | None = None,
    help: str = "",
    factory: Any = None,
) -> Any:
    """Declare one config setting: a dataclass field with its default and what the validator checks.

    ``lo``/``hi`` bound a number (``lo_open``: the bound itself is out), ``choices`` lists the words a
    string may be, ``help`` is the text an error's fix quotes. No ``default`` (and no ``factory``, the
    default of a nested section): the key is required. The bounds and words live in the field's
    metadata, read by :class:`fleet.config.validate.Validator`; the field's name is the YAML key and,
    for the sections a process reads whole, the name of the process's own parameter
    (``controller.params.BrainParams``, ``simserver.params``).
    """
    meta = {"lo": lo, "hi": hi, "lo_open": lo_open, "choices": choices, "help": help}
    if factory is not None:
        return field(default_factory=factory, metadata=meta)
    return field(default=default, metadata=meta)


@dataclass(frozen=True, kw_only=True)
class PoseConfig:
    x_m: float = setting(help="x in the map frame, metres")
    y_m: float = setting(help="y in the map frame, metres")
    theta_deg: float = setting(0.0, lo=-360.0, hi=360.0, help="heading, degrees counter-clockwise from +x")

    @property
    def theta_rad(self) -> float:
        return math.radians(self.theta_deg)


@dataclass(frozen=True, kw_only=True)
class MapConfig:
    path: str = setting(help="ROS map_server YAML, relative to the config file")
    cell_m: float = setting(0.15, lo=0.01, hi=2.0, help="planning grid cell size (paper: 15 cm)")
    exterior: str = setting(
        "free",
        choices=("free", "outside"),
        help="free: every free pixel is floor; outside: free space connected to the image border (white "
        "around a building) is neither searched nor driven (blocked, reported as outside, not as walls)",
    )
    unknown: str = setting(
        "blocked",
        choices=("blocked", "free"),
        help="what the map's unknown pixels (between free_thresh and occupied_thresh) are",
    )
    min_obstacle_px: int = setting(
        0,
        lo=0,
        hi=1_000_000,
        help="planning grid only: drop obstacle blobs (8-connected) of fewer pixels than this, the speckle "
        "of a scanned map (0: keep all; the simulated laser still sees them)",
    )


@dataclass(frozen=True, kw_only=True)
class BodyConfig:
    """Pioneer-3DX as Stage's pioneer.inc models it. ``simserver.params.BodyParams`` is this section with
    the simulator's own figures added: a field declared here reaches the simulator by its name."""

    length_m: float = setting(0.511, lo=0.05, hi=5.0, lo_open=True)
    width_m: float = setting(0.4, lo=0.05, hi=5.0, lo_open=True)
    v_max_mps: float = setting(0.5, lo=0.0, hi=10.0, lo_open=True, help="linear velocity bound")
    w_max_dps: float = setting(90.0, lo=0.0, hi=720.0, lo_open=True, help="angular velocity bound")
    accel_mps2: float = setting(
        0.5, lo=0.0, hi=100.0, lo_open=True, help="linear acceleration limit (pioneer.inc)"
    )
    alpha_dps2: float = setting(
        90.0, lo=0.0, hi=10000.0, lo_open=True, help="angular acceleration limit (pioneer.inc)"
    )
    odom: str = setting("gps", choices=("gps", "odom"), help="gps: true pose; odom: integrated with error")
    odom_error: tuple[float, float, float] = setting(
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
    seed: int = setting(1, lo=0, hi=2**63 - 1, help="run seed; every random draw derives from it")
    dt_s: float = setting(0.1, lo=0.001, hi=1.0, help="simulation step (Stage interval_sim: 100 ms)")
    duration_s: float = setting(
        120.0, lo=0.0, hi=1e6, lo_open=True, help="time limit of the run, sim seconds"
    )
    mode: str = setting(
        "lockstep",
        choices=("lockstep", "realtime"),
        help="lockstep: deterministic, as fast as the CPUs allow; realtime: ticks on the wall clock",
    )
    realtime_factor: float = setting(
        1.0, lo=0.01, hi=1000.0, help="realtime only: sim seconds per wall second"
    )
    realtime_hold_s: float = setting(
        0.5,
        lo=0.0,
        hi=3600.0,
        help="realtime only: a robot whose newest command is older than this (sim seconds) stops until "
        "the next one comes (a real base's command watchdog)",
    )
    cmd_timeout_s: float = setting(
        10.0,
        lo=0.01,
        hi=600.0,
        help="lockstep watchdog: a tick that waits this long (wall seconds) is reported as stalled, naming "
        "who it waits for, and again every cmd_timeout_s; it never decides a tick",
    )
    stall_abort_s: float = setting(
        60.0,
        lo=0.1,
        hi=86400.0,
        help="lockstep: a tick stalled this long (wall seconds) stops the run, naming who it waited for (exit 1)",
    )
    start_clearance_m: float = setting(
        0.5,
        lo=0.0,
        hi=10.0,
        help="random starts: minimum clearance from walls (never below the body's radius)",
    )
    stop_when: str = setting(
        "duration",
        choices=("duration", "first_observation", "map_cleared", "all_seen"),
        help="end the run at its time limit, or after the tick a searcher first sees the target, or after "
        "the tick a searcher's cloud is first eliminated (map cleared, the paper's A2), or (several "
        "targets) after the tick by which every target has been seen",
    )
    team_size: int = setting(
        0,
        lo=0,
        hi=10_000,
        help="run the first k robots of the list (0: all); the target's random start is judged against all",
    )
    on_controller_failure: str = setting(
        "stop",
        choices=("stop", "continue"),
        help="a controller process that dies: stop the run (exit 1), or lose that robot and let the team go "
        "on (paper 6.3): its body holds still, teammates stop waiting for it, the run exits 3",
    )
    world: str = setting(
        "sim",
        choices=("sim", "ros"),
        help="sim: the project's simulator; ros: a world served over ROS 2 (fleet ros-sim, or real robots), "
        "reached through the gateway with the topics of the ros section; needs sim.mode: realtime",
    )
    body: BodyConfig = setting(factory=BodyConfig)


@dataclass(frozen=True, kw_only=True)
class RosConfig:
    """The ROS 2 topics of ``sim.world: ros`` (docs/ros2.md): templates where ``{id}`` is the robot id."""

    odom_topic: str = setting("/{id}/odom", help="nav_msgs/Odometry in, per robot ({id}: its id)")
    scan_topic: str = setting("/{id}/scan", help="sensor_msgs/LaserScan in, per robot")
    fiducials_topic: str = setting(
        "/{id}/fiducials", help="visualization_msgs/MarkerArray of target detections in, per robot"
    )
    cmd_vel_topic: str = setting("/{id}/cmd_vel", help="geometry_msgs/Twist out, per robot")
    target_topic: str = setting(
        "/target/pose",
        help="geometry_msgs/PoseStamped of the target's true pose, if the world publishes one (a simulated "
        "world does; a real one may not): the run's truth, never read by a controller",
    )
    wait_s: float = setting(
        30.0,
        lo=0.1,
        hi=3600.0,
        help="how long (wall seconds) the gateway waits for every robot's odometry and scan to appear "
        "before the run starts; a robot still missing is named and the run exits 2",
    )
    stale_s: float = setting(
        0.5,
        lo=0.01,
        hi=3600.0,
        help="a robot whose newest odometry or scan is older than this (wall seconds) is late: its frame is "
        "not sent, the lateness counted and reported, and the robot stopped (zero cmd_vel) until it is back",
    )

    def topic(self, template: str, robot_id: str) -> str:
        """A per-robot topic: ``ros.topic(ros.odom_topic, "r1") == "/r1/odom"``."""
        return template.replace("{id}", robot_id)


@dataclass(frozen=True, kw_only=True)
class RobotConfig:
    id: str = setting(help="robot id: letters, digits, '_', '-', '.'")
    start: PoseConfig | None = setting(None, help="start pose; omitted: random in reachable free space")
    priority: float = setting(1.0, lo=0.0, hi=1e6, lo_open=True, help="w_i of the paper's eq. 6")


@dataclass(frozen=True, kw_only=True)
class LaserConfig:
    """SICK LMS-200 as Stage's sick.inc models it (``simserver.params.LaserParams`` is this section)."""

    range_max_m: float = setting(8.0, lo=0.1, hi=100.0)
    fov_deg: float = setting(180.0, lo=1.0, hi=360.0, help="field of view (paper B1: 120)")
    samples: int = setting(180, lo=2, hi=4096, help="beams, spaced fov/(samples-1)")
    noise_std_m: float = setting(0.0, lo=0.0, hi=1.0, help="Stage ranger noise: constant part")
    noise_prop: float = setting(0.0, lo=0.0, hi=1.0, help="Stage ranger noise: proportional to range")
    noise_angle_deg: float = setting(0.0, lo=0.0, hi=10.0, help="Stage ranger noise: beam angle")


@dataclass(frozen=True, kw_only=True)
class FiducialConfig:
    """Stage's fiducial finder (model_fiducial.cc defaults; ``simserver.params.FiducialParams`` is this
    section)."""

    range_max_m: float = setting(8.0, lo=0.1, hi=100.0)
    range_max_id_m: float = setting(5.0, lo=0.0, hi=100.0, help="ids are readable up to this range")
    fov_deg: float = setting(180.0, lo=1.0, hi=360.0)
    noise_range_m: float = setting(0.0, lo=0.0, hi=1.0)
    noise_bearing_deg: float = setting(0.0, lo=0.0, hi=10.0)
    noise_heading_deg: float = setting(0.0, lo=0.0, hi=180.0)


@dataclass(frozen=True, kw_only=True)
class SensorsConfig:
    laser: LaserConfig = setting(factory=LaserConfig)
    fiducial: FiducialConfig = setting(factory=FiducialConfig)


@dataclass(frozen=True, kw_only=True)
class TargetConfig:
    """The intruder. ``simserver.params.TargetParams`` is this section with the simulator's own figures
    added (its planner's); the behaviours are documented there. Under ``targets:`` (several intruders,
    paper section 6.7) each entry is one of these, told apart by ``id`` and ``fiducial_id``."""

    id: str = setting("t1", help="target id (targets: every one its own): letters, digits, '_', '-', '.'")
    behaviour: str = setting(
        "wander", choices=("wander", "evade", "waypoints", "none"), help="none: no target (the paper's A2)"
    )
    speed_mps: float = setting(0.3, lo=0.0, hi=5.0, help="paper: the target moves at 0.3 m/s")
    goal_interval_s: float = setting(30.0, lo=0.1, hi=1e5, help="wander: a new goal after this long")
    start: PoseConfig | None = setting(None, help="omitted: random in reachable free space")
    waypoints: tuple[tuple[float, float], ...] = setting((), help="waypoints: [[x_m, y_m], ...]")
    fiducial_id: int = setting(1, lo=0, hi=1_000_000)
    radius_m: float = setting(0.2, lo=0.05, hi=2.0)
    sight_range_m: float = setting(8.0, lo=0.0, hi=100.0, help="evade: sees searchers this far")
    evade_horizon_m: float = setting(5.0, lo=0.1, hi=100.0, help="evade: how far ahead it plans its escape")
    min_start_distance_m: float = setting(
        0.0,
        lo=0.0,
        hi=10_000.0,
        help="random start: redrawn until no searcher sees it and every searcher is at least this far by map distance",
    )


@dataclass(frozen=True, kw_only=True)
class ControllerConfig:
    """The searcher's brain. The paper gives none of these figures but sigma1/sigma2.

    ``controller.params.BrainParams`` is this class with the brain's own figures added, so a field
    declared here reaches the brain by its name; its documentation is with the others in BrainParams'
    docstring. ``cloud_max_points`` and ``cloud_density_cell_m`` are the node's (``controller.node``),
    not the brain's."""

    particles: int = setting(2000, lo=1, hi=1_000_000, help="N_p")
    force_subset: int = setting(200, lo=1, hi=1_000_000, help="N_s, particles drawn for the forces")
    sigma_m: float = setting(3.0, lo=0.01, hi=1000.0, help="sigma of eq. 5, metres of map distance")
    lookahead_m: float = setting(0.8, lo=0.0, hi=100.0, help="direction-field circle (a few robot radii)")
    prior_speed_mps: float = setting(0.3, lo=0.0, hi=10.0, help="r_t/dt before any observation")
    sigma1_ratio: float = setting(1.0 / 3.0, lo=0.0, hi=10.0, help="sigma1 = ratio * mu (paper: 1/3)")
    sigma2_ratio: float = setting(1.0, lo=0.0, hi=10.0, help="sigma2 = ratio * mu (paper: 1)")
    heading_noise_deg: float = setting(
        8.0, lo=0.0, hi=180.0, help="Gaussian on each particle's heading, per tick"
    )
    obs_noise_m: float = setting(0.3, lo=0.001, hi=100.0, help="Gaussian of positive information")
    inertia_weight: float = setting(0.5, lo=0.0, hi=100.0, help="section 6.2 heading term")
    max_speed_mps: float = setting(
        0.2, lo=0.0, hi=10.0, lo_open=True, help="paper: searchers move at 0.2 m/s"
    )
    robot_radius_m: float = setting(0.3, lo=0.01, hi=5.0)
    standoff_m: float = setting(
        1.2, lo=0.0, hi=100.0, help="tracking: no nearer the target it sees than this (centres); 0: no limit"
    )
    localization: str = setting(
        "truth",
        choices=("truth", "mcl"),
        help="truth: the pose sim.body.odom reports; mcl: Monte Carlo localization from odometry and "
        "scan on the map (paper section 2.1)",
    )
    mcl_particles: int = setting(500, lo=1, hi=1_000_000, help="mcl: the localizer's (fixed) sample count")
    mcl_start: str = setting(
        "known",
        choices=("known", "global"),
        help="mcl: known (around the start pose) or global (spread over the free space)",
    )
    mcl_beams: int = setting(30, lo=1, hi=4096, help="mcl: laser beams weighed, evenly spaced over the scan")
    mcl_sigma_hit_m: float = setting(
        0.2, lo=0.001, hi=10.0, help="mcl: sigma_hit of the likelihood field (Thrun et al., Table 6.3)"
    )
    mcl_odom_alpha: tuple[float, float, float, float] = setting(
        (0.05, 0.05, 0.05, 0.05),
        help="mcl: alpha1..alpha4 of the odometry motion model (Thrun et al., Table 5.6), each >= 0",
    )
    cloud_max_points: int = setting(
        200,
        lo=0,
        hi=1_000_000,
        help="cloud messages (for viewing only) carry at most this many, evenly spaced",
    )
    cloud_density_cell_m: float = setting(
        0.0,
        lo=0.0,
        hi=100.0,
        help="cloud messages also count every particle per cell of this size (a whole number of "
        "planning cells) on the view ticks, for the density views; 0: the map's longer side in about 100 cells",
    )
    allocation: str = setting(
        "pooled",
        choices=("none", "pooled", "assigned", "optimal"),
        help="several targets (paper 6.7): which particles pull whom (controller.allocation); none: every "
        "filter pooled, no division among teammates; pooled: pooled, divided by eqs. 6-8; assigned: each "
        "target its nearest searcher, the rest pooled; optimal: a min-cost assignment of every searcher",
    )


@dataclass(frozen=True, kw_only=True)
class CommsConfig:
    mode: str = setting(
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

    process: str = setting(help="role/id of the process, e.g. controller/r2 or simserver/sim")
    at_s: float = setting(lo=0.0, hi=1e6, help="sim time at which it happens")
    action: str = setting(
        "stop", choices=("stop", "kill"), help="stop: frozen for for_s wall seconds; kill: gone"
    )
    for_s: float = setting(3.0, lo=0.0, hi=3600.0, help="stop only: how long it stays frozen, wall seconds")


@dataclass(frozen=True, kw_only=True)
class FaultsConfig:
    """Seeded, deterministic faults (paper section 6.3): processes stopped or killed, shares lost, late or
    out of range. The comms model is controller.comms; its draws are keyed by (seed, tick, sender, receiver)."""

    processes: tuple[ProcessFault, ...] = setting(
        (), help="[{process: controller/r2, at_s: 30, action: stop, for_s: 3}]"
    )
    share_drop_prob: float = setting(0.0, lo=0.0, hi=1.0, help="each share is lost with this probability")
    share_delay_ticks: int = setting(0, lo=0, hi=10_000, help="a share of tick t is used at tick t + delay")
    share_range_m: float = setting(0.0, lo=0.0, hi=1e6, help="shares travel at most this far (0: no limit)")
    share_relay: bool = setting(False, help="with share_range_m: teammates in range pass shares on (one hop)")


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
    dir: str = setting("logs", help="MCAP output folder, relative to the working directory")
    chunk_s: float = setting(1.0, lo=0.01, hi=60.0, help="close an MCAP chunk at least this often (sim time)")
    view_hz: float = setting(
        2.0,
        lo=0.01,
        hi=1000.0,
        help="views at this rate of sim time: the Foxglove channels (view/...), the viewer, and the cloud points on the wire",
    )
    cloud_view: str = setting(
        "density",
        choices=("density", "points", "both"),
        help="how the rerun viewer draws each particle cloud: the density of every particle as an image, "
        "the points on the wire (controller.cloud_max_points), or both",
    )
    compression: str = setting(
        "zstd",
        choices=("zstd", "lz4", "none"),
        help="MCAP chunk compression: zstd is about half the size of lz4, lz4 costs the recorder less CPU",
    )


@dataclass(frozen=True, kw_only=True)
class SecurityConfig:
    mode: str = setting(
        "usrpwd",
        choices=("usrpwd", "none"),
        help="usrpwd: the launcher's router admits one fresh identity per process and applies access "
        "control made from the key space; none: any client may read and write the run",
    )


@dataclass(frozen=True, kw_only=True)
class FleetConfig:
    map: MapConfig = setting()
    robots: tuple[RobotConfig, ...] = setting()
    sim: SimConfig = setting(factory=SimConfig)
    sensors: SensorsConfig = setting(factory=SensorsConfig)
    target: TargetConfig = setting(factory=TargetConfig)
    targets: tuple[TargetConfig, ...] = setting(
        (), help="several intruders: [{id: t1, fiducial_id: 1, ...}, {id: t2, fiducial_id: 2, ...}]"
    )
    controller: ControllerConfig = setting(factory=ControllerConfig)
    comms: CommsConfig = setting(factory=CommsConfig)
    security: SecurityConfig = setting(factory=SecurityConfig)
    logging: LoggingConfig = setting(factory=LoggingConfig)
    faults: FaultsConfig = setting(factory=FaultsConfig)
    ros: RosConfig = setting(factory=RosConfig)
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
    def target_list(self) -> tuple[TargetConfig, ...]:
        """Every intruder of the run: ``targets`` when given, else ``target`` alone (the paper's one; a
        behaviour ``none`` still counts, as the one target slot that is empty)."""
        return self.targets or (self.target,)

    @property
    def multi_target(self) -> bool:
        """Whether the run has several intruders (each searcher then keeps one filter per target)."""
        return len(self.targets) > 1

    @property
    def ticks(self) -> int:
        """Number of ticks of the run: duration over dt, rounded."""
        return max(1, round(self.sim.duration_s / self.sim.dt_s))


# ---------------------------------------------------------------------------------------------------------
# reading the schema: what the validator, the overrides and the writers share


def join_path(path: str, name: str) -> str:
    """A field's path as errors name it: ``sim`` and ``seed`` give ``sim.seed``."""
    return f"{path}.{name}" if path else name


def type_hints(cls: type) -> dict[str, Any]:
    """The resolved type of every field of ``cls`` (the annotations are strings here)."""
    return typing.get_type_hints(cls)


def settings_of(cls: type) -> dict[str, dataclasses.Field[Any]]:
    """The fields of section ``cls`` a config file may give, by name (not those the loader fills in)."""
    return {f.name: f for f in dataclasses.fields(cls) if not f.metadata.get("internal")}


def default_of(cls: type, name: str) -> Any:
    """The default of setting ``name`` of section ``cls`` (a section's default is built from its factory).

    >>> default_of(CommsConfig, "mode")
    'pose'
    """
    f = settings_of(cls)[name]
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    if f.default is dataclasses.MISSING:
        raise KeyError(f"{cls.__name__}.{name} has no default: a config must give it")
    return f.default


def choices_of(cls: type, name: str) -> tuple[str, ...]:
    """The words setting ``name`` of section ``cls`` may be, as declared with :func:`setting`.

    >>> choices_of(CommsConfig, "mode")
    ('none', 'pose', 'particles')
    """
    return tuple(settings_of(cls)[name].metadata["choices"])


def setting_values(section: Any) -> dict[str, Any]:
    """Every field of a config section (a dataclass instance) by name, the values as they are (nested
    sections stay dataclasses): what a process's parameters built on that section take over whole."""
    return {f.name: getattr(section, f.name) for f in dataclasses.fields(section)}


def plain(obj: Any) -> Any:
    """Plain YAML data of ``dataclasses.asdict`` output: tuples as lists, all the way down."""
    if isinstance(obj, dict):
        return {k: plain(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [plain(v) for v in obj]
    return obj
