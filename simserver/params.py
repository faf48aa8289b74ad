"""Parameters of the simulated world, with Stage's defaults (the paper's section 5 uses Stage's
Pioneer-3DX and SICK LMS-200 "in their default configurations", plus a fiducial finder).

Every figure below comes from Stage's own files unless it says otherwise:

- ``worlds/pioneer.inc`` (``pioneer_base`` and ``pioneer3dx``): size ``[0.511 0.4]``, origin
  ``[-0.04465 0 0]`` (the centre of rotation is 4.5 cm ahead of the centre of area), ``velocity_bounds
  [-0.5 0.5 0 0 0 0 -90 90]``, ``acceleration_bounds [-0.5 0.5 0 0 0 0 -90 90]``, ``localization "gps"``
  with ``localization_origin [0 0 0 0]`` (the true global pose).
- ``libstage/model_position.cc``: the ``odom`` error model. Each axis gets one error fraction, drawn at
  start-up uniformly in ``[-E/2, E/2]``, that scales every integrated increment; the default
  ``odom_error [0.03 0.03 0.00 0.05]`` (x, y, z, a) gives ``(0.03, 0.03, 0.05)`` here.
- ``worlds/sick.inc`` (Stage 4: ``sicksensor``): ``range [0.0 8.0]``, ``fov 180``, ``samples 180``.
- ``libstage/model_ranger.cc``: beams at ``-fov/2 + i * fov/(samples-1)``; the optional ``noise
  [const prop angular]`` model, applied to hits only: range ``+ N(0, const)`` (a variance) ``+ range *
  prop * U[-1, 1)``, beam angle ``+ increment * angular * U[-1, 1) / 2``. All zero by default.
- ``libstage/model_fiducial.cc``: ``range_max 8.0``, ``range_max_id 5.0``, ``fov pi``; a fiducial is
  seen when its centre is within range and FOV and the ray to its centre hits it first; its id reads 0
  (here ``-1``) beyond ``range_max_id``. Stage has no fiducial noise; the noise fields are ours.

What Stage does not fix, and what we chose:

- Stage 4's velocity mode ignores ``acceleration_bounds``; the fleet's bodies have acceleration limits,
  the bounds pioneer.inc declares (0.5 m/s^2, 90 deg/s^2).
- The target's footprint is a disc of ``radius_m`` (0.2 m, half a Pioneer's width): a disc turns on the
  spot without ever touching a wall, so the target's planner needs only a clearance, not a heading.

Each class is its config section (``fleet.config``: ``sim.body``, ``sensors.laser``, ``sensors.fiducial``,
``target``) with the simulator's own figures added: a setting is declared once, in the config schema,
and ``from_config`` copies every one by its name. A setting the config gives in degrees the simulator
reads in radians through a property (``w_max_radps`` of ``w_max_dps``, ``fov_rad`` of ``fov_deg``).

All classes are frozen, keyword-only, validated in ``__post_init__`` (``ValueError`` naming the field).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from fleet.config import (
    PIONEER_OFFSET_X_M,
    BodyConfig,
    FiducialConfig,
    FleetConfig,
    LaserConfig,
    TargetConfig,
    choices_of,
    setting_values,
)

BEHAVIOURS = choices_of(TargetConfig, "behaviour")
ODOM_MODES = choices_of(BodyConfig, "odom")


def _check_positive(obj: object, *names: str, allow_zero: bool = False) -> None:
    for name in names:
        value = getattr(obj, name)
        if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
            raise ValueError(f"{type(obj).__name__}.{name} must be a finite number (got {value!r})")
        if value < 0 or (value == 0 and not allow_zero):
            bound = ">= 0" if allow_zero else "> 0"
            raise ValueError(f"{type(obj).__name__}.{name} must be {bound} (got {value!r})")


@dataclass(frozen=True, kw_only=True)
class BodyParams(BodyConfig):
    """A Pioneer-3DX (Stage ``pioneer3dx``): an oriented rectangle on a differential drive.

    The pose of a body is its centre of rotation; the rectangle's centre is ``offset_x_m`` ahead of it
    along the heading (Stage's ``origin``; negative: the box extends further behind the axle).
    """

    offset_x_m: float = PIONEER_OFFSET_X_M

    @classmethod
    def from_config(cls, b: BodyConfig) -> BodyParams:
        """From the config's ``sim.body``, every setting by its name."""
        return cls(**setting_values(b))

    @property
    def w_max_radps(self) -> float:
        """``w_max_dps`` in radians per second."""
        return math.radians(self.w_max_dps)

    @property
    def alpha_radps2(self) -> float:
        """``alpha_dps2`` in radians per second squared."""
        return math.radians(self.alpha_dps2)

    def __post_init__(self) -> None:
        _check_positive(self, "length_m", "width_m", "v_max_mps", "w_max_dps", "accel_mps2", "alpha_dps2")
        if not math.isfinite(self.offset_x_m) or abs(self.offset_x_m) >= 0.5 * self.length_m:
            raise ValueError(
                f"BodyParams.offset_x_m must be finite and inside the body, |offset| < length/2 "
                f"(got {self.offset_x_m!r})"
            )
        if self.odom not in ODOM_MODES:
            raise ValueError(f"BodyParams.odom must be one of {ODOM_MODES} (got {self.odom!r})")
        if len(self.odom_error) != 3 or not all(math.isfinite(e) and e >= 0 for e in self.odom_error):
            raise ValueError(
                f"BodyParams.odom_error must be three fractions >= 0 (x, y, theta) (got {self.odom_error!r})"
            )

    @property
    def half_length_m(self) -> float:
        return 0.5 * self.length_m

    @property
    def half_width_m(self) -> float:
        return 0.5 * self.width_m

    @property
    def radius_m(self) -> float:
        """Circumscribed radius about the centre of rotation: no point of the body is farther."""
        return math.hypot(abs(self.offset_x_m) + self.half_length_m, self.half_width_m)


@dataclass(frozen=True, kw_only=True)
class LaserParams(LaserConfig):
    """A SICK LMS-200 as Stage models it, mounted at the body's centre of rotation, facing forward."""

    @classmethod
    def from_config(cls, las: LaserConfig) -> LaserParams:
        """From the config's ``sensors.laser``, every setting by its name."""
        return cls(**setting_values(las))

    @property
    def fov_rad(self) -> float:
        """``fov_deg`` in radians."""
        return math.radians(self.fov_deg)

    @property
    def noise_angle(self) -> float:
        """``noise_angle_deg`` in radians; the sense pass scales the beam increment by it (Stage's
        ``angular``, simserver.sensors)."""
        return math.radians(self.noise_angle_deg)

    def __post_init__(self) -> None:
        _check_positive(self, "range_max_m", "fov_deg")
        _check_positive(self, "noise_std_m", "noise_prop", "noise_angle_deg", allow_zero=True)
        if self.fov_rad > 2.0 * math.pi:
            raise ValueError(f"LaserParams.fov_deg must be <= 360 (got {self.fov_deg!r})")
        if isinstance(self.samples, bool) or not isinstance(self.samples, int) or self.samples < 1:
            raise ValueError(f"LaserParams.samples must be an int >= 1 (got {self.samples!r})")

    @property
    def angle_min_rad(self) -> float:
        return -0.5 * self.fov_rad if self.samples > 1 else 0.0

    @property
    def angle_increment_rad(self) -> float:
        return self.fov_rad / (self.samples - 1) if self.samples > 1 else 0.0


@dataclass(frozen=True, kw_only=True)
class FiducialParams(FiducialConfig):
    """Stage's fiducial finder, at the body's centre of rotation, facing forward."""

    @classmethod
    def from_config(cls, fid: FiducialConfig) -> FiducialParams:
        """From the config's ``sensors.fiducial``, every setting by its name."""
        return cls(**setting_values(fid))

    @property
    def fov_rad(self) -> float:
        """``fov_deg`` in radians."""
        return math.radians(self.fov_deg)

    @property
    def noise_bearing_rad(self) -> float:
        """``noise_bearing_deg`` in radians."""
        return math.radians(self.noise_bearing_deg)

    @property
    def noise_heading_rad(self) -> float:
        """``noise_heading_deg`` in radians."""
        return math.radians(self.noise_heading_deg)

    def __post_init__(self) -> None:
        _check_positive(self, "range_max_m", "fov_deg")
        _check_positive(
            self, "range_max_id_m", "noise_range_m", "noise_bearing_deg", "noise_heading_deg", allow_zero=True
        )
        if self.fov_rad > 2.0 * math.pi:
            raise ValueError(f"FiducialParams.fov_deg must be <= 360 (got {self.fov_deg!r})")


@dataclass(frozen=True, kw_only=True)
class TargetParams(TargetConfig):
    """The intruder (paper section 5.3: random goal, planned path, new goal after a fixed interval,
    0.3 m/s) and the other behaviours a config may choose (``target.behaviour``).

    - ``wander``: a random goal reachable with clearance, a shortest path by flood fill, string-pulled;
      a new goal on arrival (within ``goal_tolerance_m``), after ``goal_interval_s``, or after being
      blocked for ``stuck_s``. It keeps out of searchers: one whose centre is within ``avoid_m`` (1 m:
      the Pioneer's half-diagonal 0.32 m, the target's radius 0.2 m and half a metre to spare) ahead of
      it holds it back, and after ``stuck_s`` held up it plans round them (simserver.target). A
      searcher holds it only inside the lane its body sweeps: ``radius_m`` + ``searcher_reach_m`` (how
      far a searcher's body reaches from its centre: 0.32 m, the Pioneer's half-diagonal) +
      ``clearance_m`` from its leg to the aim point.
    - ``evade``: wanders while it sees no searcher; while it sees one (within ``sight_range_m``, all
      round, walls and bodies occlude), every ``replan_interval_s`` it heads for the cell within
      ``evade_horizon_m`` of path that lies farthest, by map distance, from the searchers it sees.
    - ``waypoints``: straight to each point in turn (``waypoints_loop``: start over), then holds still.
    - ``none``: no target (the paper's A2).

    Paths are planned on a grid of about ``plan_cell_m`` (a whole number of native cells) in which a
    cell is free only if every point in it is at least ``radius_m + clearance_m`` from a wall of the
    native map. The section's ``start`` and ``min_start_distance_m`` come along; the node places the
    target with them (simserver.node, simserver.starts).
    """

    w_max_radps: float = math.radians(90.0)
    waypoints_loop: bool = False
    clearance_m: float = 0.1
    plan_cell_m: float = 0.1
    goal_tolerance_m: float = 0.3
    stuck_s: float = 2.0
    avoid_m: float = 1.0
    searcher_reach_m: float = 0.32
    replan_interval_s: float = 1.0

    @classmethod
    def from_config(cls, tgt: TargetConfig) -> TargetParams:
        """From the config's ``target``, every setting by its name."""
        return cls(**setting_values(tgt))

    def __post_init__(self) -> None:
        if self.behaviour not in BEHAVIOURS:
            raise ValueError(f"TargetParams.behaviour must be one of {BEHAVIOURS} (got {self.behaviour!r})")
        _check_positive(
            self,
            "w_max_radps",
            "goal_interval_s",
            "radius_m",
            "plan_cell_m",
            "goal_tolerance_m",
            "stuck_s",
            "avoid_m",
            "sight_range_m",
            "evade_horizon_m",
            "replan_interval_s",
        )
        _check_positive(self, "speed_mps", "clearance_m", "searcher_reach_m", allow_zero=True)
        if (
            isinstance(self.fiducial_id, bool)
            or not isinstance(self.fiducial_id, int)
            or self.fiducial_id < 0
        ):
            raise ValueError(f"TargetParams.fiducial_id must be an int >= 0 (got {self.fiducial_id!r})")
        for i, p in enumerate(self.waypoints):
            if len(p) != 2 or not all(math.isfinite(v) for v in p):
                raise ValueError(f"TargetParams.waypoints[{i}] must be a finite (x_m, y_m) pair (got {p!r})")
        if self.behaviour == "waypoints" and not self.waypoints:
            raise ValueError("TargetParams.waypoints must not be empty when behaviour is 'waypoints'")


@dataclass(frozen=True)
class SimParams:
    """The simulated world's parameters of a validated config, built once (:meth:`from_config`)."""

    body: BodyParams
    laser: LaserParams
    fiducial: FiducialParams
    target: TargetParams

    @classmethod
    def from_config(cls, cfg: FleetConfig) -> SimParams:
        return cls(
            body=BodyParams.from_config(cfg.sim.body),
            laser=LaserParams.from_config(cfg.sensors.laser),
            fiducial=FiducialParams.from_config(cfg.sensors.fiducial),
            target=TargetParams.from_config(cfg.target),
        )
