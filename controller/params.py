"""Every number the searcher's brain uses, in one frozen dataclass.

The paper (Mottaghi & Vaughan) fixes only a few of them: the motion model's sigma2 = mu and
sigma1 = mu / 3 (section 5), the searchers' 0.2 m/s (section 5.4) and the 15 cm grid (the planning grid
is built by the caller). Everything else is a choice this module documents next to its default.

:class:`BrainParams` is the config's ``controller:`` section (``fleet.config.ControllerConfig``) with
the brain's own figures added: a setting of that section is declared once, in the config schema, with
its default, bounds and help, and reaches the brain by its name (``BrainParams.from_config``); its
documentation is here with the others. The figures the brain takes from other sections (the comms
mode, a robot's priority, the target's and the body's radius) are named in ``from_config``.

Units are in the names: ``_m`` metres, ``_mps`` metres per second, ``_rad`` radians, ``_deg`` degrees,
``_s`` seconds; a setting the config gives in degrees is also read in radians (``heading_noise_rad``).
The local planner's figures keep Player's ``vfh`` driver's names and units (degrees, because its
histogram is in whole degrees), with ``vfh_`` in front; their defaults are that driver's defaults.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from fleet.config import (
    BodyConfig,
    CommsConfig,
    ControllerConfig,
    FleetConfig,
    RobotConfig,
    TargetConfig,
    choices_of,
    default_of,
    setting_values,
)

COMM_MODES = choices_of(CommsConfig, "mode")
_WORDS = ("localization", "mcl_start", "mcl_odom_alpha")  # settings that are not one number
ALLOCATIONS = choices_of(ControllerConfig, "allocation")


@dataclass(frozen=True, kw_only=True)
class BrainParams(ControllerConfig):
    """Parameters of :class:`controller.brain.Brain` (all keyword-only, all with defaults).

    The fields of ``ControllerConfig`` (the config's ``controller:`` section) are inherited, with their
    defaults, and listed below with the brain's own figures. ``cloud_max_points`` and
    ``cloud_density_cell_m`` are among them though the brain does not read them: they shape the cloud
    messages ``controller.node`` publishes (the points, and the density of every particle).

    Particle filter (paper section 2.2):

    - ``particles`` N_p. The paper gives no figure. 2000 covers a 70 m x 19 m floor at about one particle
      per 0.5 m^2 and keeps a step well inside the 1 ms budget (docs/architecture.md, "Performance
      budget").
    - ``force_subset`` N_s (section 3): particles drawn at random each tick for the forces. 200: the force
      direction's sampling error is then a few degrees, and the paper says only "a small set".
    - ``prior_speed_mps``: r_t / dt before the target has ever been seen. The target's top speed (0.3 m/s in
      the paper's experiments) is the conservative choice: the cloud spreads as fast as the target can.
      It also decides whether "no target" can ever be concluded (section 5.2, A2): a cloud that spreads
      faster than the searchers sweep regrows behind them on a map with loops (two searchers at 0.2 m/s
      never clear Stage's cave against 0.3 m/s; against 0.1 m/s they do, in 150 to 350 s).
    - ``min_speed_mps``: floor under the observed speed. The paper's model with an observed r_t = 0 (the
      target stood still when last seen) would freeze the cloud for ever; 0.05 m/s lets it creep.
    - ``speed_window_s``: r_t is the displacement between the first and last sighting in the current
      unbroken run of sightings, at most this far back, per tick (section 2.2.1 "from successive
      observations"). One second smooths fiducial noise at 10 Hz.
    - ``sigma1_ratio``, ``sigma2_ratio``: sigma1 = ratio * mu below r_t, sigma2 = ratio * mu above (the
      paper's experiments: 1/3 and 1). While the target is seen both sides use sigma2 (the paper:
      "when the target is observed sigma1 would be equal to sigma2").
    - ``heading_noise_deg``: standard deviation of the Gaussian added to each particle's heading every
      tick, 8 degrees per 0.1 s tick (read in radians as ``heading_noise_rad``). After k ticks a heading
      keeps exp(-k sigma^2 / 2) of its direction: about ten seconds at 8 degrees. Section 2.2.1 expects
      "the current motion of the target [to be] the same as its previously observed motion", and the
      headings must hold long enough for that: with much more noise the cloud of a target lost walking
      away only diffuses, falls metres behind it, and the footprints then sweep it away as a false "map
      cleared" (``tests/test_controller_lost_walker.py`` compares 8 and 17 degrees). A particle
      stopped by a wall turns away from it as its heading wanders: 90 degrees takes about (90 / 8)^2
      ticks, 13 s.
    - ``obs_noise_m``: standard deviation of the positive-information Gaussian around a measured target
      position (section 2.2.2, case 2). 0.3 m: the target's radius plus fiducial noise.
    - ``obs_heading_noise_rad``: standard deviation of the Gaussian on a particle's heading against the
      target's measured heading (own detections only: a teammate shares a position, not a heading). 0.5 rad.
    - ``reseed_min_ess``: when positive information leaves fewer effective particles than this (the target
      turned up where the cloud had almost nothing), the whole cloud is redrawn from the observation
      Gaussian instead (factored sampling with a degenerate prior). 20.
    - ``reseed_support_sigmas``: the cloud is also redrawn from the observation when the particles' mean
      position likelihood (the Gaussian's peak taken as 1) is below that of a cloud lying this many
      ``obs_noise_m`` from the measured position: 2, so exp(-2) = 0.135. The ESS alone misses a tight
      cloud lying off the observation: every particle is about as far from it, the weights are even and
      the ESS is high, so resampling leaves the cloud where it is: a cloud that collapsed short of the
      target after a teammate's first sighting from far off would stay there, pressed on a wall, until
      a footprint covered every particle, a false "map cleared". The paper does not say how a cloud
      that misses the target recovers; this is sensor resetting (Lenser and Veloso 2000) with an
      all-or-nothing redraw, since a fiducial detection is never false.
    - ``teammate_rays``: rays cast over a teammate's field of view to rebuild its unoccluded footprint
      from its shared pose (section 2.2.2 case 1; docs/architecture.md, "The searcher's brain", step 2).
      181: one per degree over 180 degrees, about a cell apart at 8 m on the 15 cm grid.
    - ``footprint_margin_m``: a particle counts as seen when nearer than the beam range at its bearing
      (interpolated) plus this margin; 5 cm, a third of a planning cell (see ``controller.weighting``).
    - ``body_radius_m``: a teammate's footprint stops at the robot bodies in its way (this robot's and the
      other teammates', from their poses), discs of this radius: the body's circumscribed radius
      (``sim.body``, a Pioneer's 0.361 m: half its 0.511 m length plus the 4.5 cm origin offset, and
      half its width), the cautious size, since a shadow drawn too small wipes out a target standing
      in it (``controller.weighting``).
    - ``allocation``: with several targets (paper 6.7), which filters' particles pull this robot and
      against which teammates (``controller.multi``, where each rule is); one target: unused.
    - ``target_fiducial_id``: only fiducials with this id are the target; ``None`` (the default) takes every
      detection. Keep ``None`` while the target is the only fiducial: Stage's finder reads id -1 beyond
      ``range_max_id`` (5 m) of its 8 m range, and dropping those would let the 8 m footprint "see" the
      target's spot empty and wipe the true hypothesis out.

    Self-localization (section 2.1; ``controller.localize``, whose docstring has the models):

    - ``localization``: ``truth`` takes the pose the simulator's odometry reports (``sim.body.odom``:
      ``gps`` the true pose, ``odom`` dead reckoning with Stage's error); ``mcl`` estimates it by Monte
      Carlo localization from that odometry and the scan on the map, and the estimate is the pose
      everywhere (this robot's footprint, its fields, its share). ``mcl`` with ``gps`` is MCL on
      noise-free odometry: allowed, and the run's summary says so.
    - ``mcl_particles``: the localizer's sample count, fixed (not KLD-adaptive, so a tick's cost is
      bounded). 500: with a known start on the paper's maps the estimate stays within about 10 cm
      (median) at a twentieth of the step's budget.
    - ``mcl_start``: ``known`` (a Gaussian of 0.1 m and 0.05 rad around the start pose) or ``global``
      (uniform over the reachable free space; the config check wants a particle per 0.5 m^2 of floor).
    - ``mcl_beams``: beams of the scan weighed, evenly spaced (30 of 180: the beams of one scan are far
      from independent, and fewer keep the filter from growing too sure).
    - ``mcl_sigma_hit_m``: sigma_hit of the likelihood field, 0.2 m (Thrun et al.'s example uses about
      this for a laser on a 5 cm map).
    - ``mcl_odom_alpha``: alpha1..alpha4 of the odometry motion model, 0.05 each (std ~22 % of each
      motion component a tick: several times Stage's 3 % / 5 % odometry error, so the cloud covers the
      drift between sensor updates).

    Potential field and coordination (sections 3 and 4):

    - ``sigma_m``: sigma of eq. 5, in metres of map distance. 3 m: a robot prefers particles within a few
      metres but still feels a big cloud 10 m away (eq. 5 at 10 m is e^-5.6 of its peak).
    - ``lookahead_m``: radius of the direction field's circle (section 3.2, Figure 7; "a few multiples of
      robot radius"). 0.8 m, about three Pioneer radii.
    - ``sight_range_m``, ``sight_rays``: the direction walk of section 3.2 also stops at the first cell on
      the path in plain sight of the robot's cell within this range (so the pull is the straight vector
      wherever that "does not intersect the obstacles"), judged by a fan of ``sight_rays`` rays cast once
      per fill. 5 m and 360 rays (one per degree: 9 cm apart at 5 m, under a 15 cm cell). 0 m turns it
      off (the walk then stops only in the lookahead circle, as printed).
    - ``teammate_fill_slack_steps``: a teammate's flood fill is reused until it is more than this many
      steps (map distance) from the fill's source; its distances are then off by at most that much,
      2 steps = 0.3 m, a tenth of sigma. The robot's own fill is always exact. 0: refill on every cell
      change (docs/architecture.md, "The searcher's brain"), which with three teammates puts a 0.3 ms
      fill in every other tick.
    - ``coordination_contrast``: kappa of the normalised eq. 7, ``F = exp(-(kappa (V - V_min) / |V_min|)^2)``
      (controller.forces.eq7_scale). The paper's eq. 7 on raw V has no contrast at all (V spans ~0.2 at
      sigma = 2 m; docs/architecture.md, "The searcher's brain"); measured from V_min in units of
      |V_min|, this robot's own particles pull by how near they are, a far particle nobody is near
      (V ~ 0) with e^-kappa^2 = 1.8 % of the most desirable one's pull at kappa = 2, a teammate's
      particles with less.
    - ``inertia_weight``: lambda of section 6.2, the heading term added to the coherence-normalised force
      (see :func:`controller.forces.steer`). 0.5: to turn the robot round, the cloud behind must pull at
      least three times harder than the cloud ahead.
    - ``priority``: w_i of eq. 6 for this robot. Eq. 6 uses teammates' priorities only; this one is what
      the node shares (it reaches teammates as ``Teammate.priority``).
    - ``comm_mode``: section 5.3: ``none`` (no teammate is known), ``pose`` (poses and observations),
      ``particles`` (also the force subset).

    Robot and local planner (section 3.2: Player's ``vfh`` driver, VFH+ of Ulrich & Borenstein 1998):

    - ``max_speed_mps`` (Player ``max_speed``, 0.2 m/s, also the paper's searcher speed),
      ``robot_radius_m`` (Player takes half the larger body dimension; 0.3 m covers the 0.511 x 0.4 m
      Pioneer's half-diagonal, 0.32 m, better than Player's 0.256 m).
    - ``standoff_m``, ``standoff_slow_m``, ``target_radius_m``: tracking (paper B1, Figure 12: the
      searchers close in on the intruder and keep it in view; they do not ram it). While this robot
      sees the target, the laser beams that fall on the target's body (its bearing, +/- the angle its
      ``target_radius_m`` plus 0.15 m subtends) are no obstacle to VFH+, which would otherwise steer
      round the very thing the pull aims at and drive past it out of view; and the speed falls
      linearly from ``max_speed_mps`` at ``standoff_m + standoff_slow_m`` to 0 at ``standoff_m``
      (1.2 m centre to centre: half a metre between the bodies), so the robot turns to keep it in
      view rather than closing in. 0 turns the standoff off.
    - ``vfh_*``: Player's defaults, named after Player's options: cell 0.1 m, window 61 cells, sector
      5 degrees, safety distance 0.1 m at 0 and at 1 m/s, acceleration 0.2 m/s^2, turn rate 10 to 40
      degrees/s (40 at 0 and at 1 m/s), weights desired 5 / current 3, free-space and obstacle cutoffs
      2e6, goal tolerance (``distance_epsilon``) 0.5 m. ``None`` for the narrow/wide-opening speed limits
      means ``max_speed_mps`` (Player's default).
    """

    # The config's controller section comes first, inherited from ControllerConfig. Below: the brain's
    # own figures, which no config exposes, and four figures from other sections of the config.
    # --- particle filter (section 2.2)
    min_speed_mps: float = 0.05
    speed_window_s: float = 1.0
    obs_heading_noise_rad: float = 0.5
    reseed_min_ess: float = 20.0
    reseed_support_sigmas: float = 2.0
    teammate_rays: int = 181
    footprint_margin_m: float = 0.05
    body_radius_m: float = BodyConfig().radius_m  # sim.body
    target_fiducial_id: int | None = None
    # --- fields, forces and coordination (sections 3, 4, 6.2)
    sight_range_m: float = 5.0
    sight_rays: int = 360
    teammate_fill_slack_steps: int = 2
    coordination_contrast: float = 2.0
    priority: float = default_of(RobotConfig, "priority")  # robots[i].priority
    comm_mode: str = default_of(CommsConfig, "mode")  # comms.mode
    # --- robot and VFH+ local planner (Player vfh driver defaults)
    standoff_slow_m: float = 1.0
    target_radius_m: float = default_of(TargetConfig, "radius_m")  # target.radius_m
    vfh_cell_size_m: float = 0.1
    vfh_window_diameter: int = 61
    vfh_sector_angle_deg: int = 5
    vfh_safety_dist_0ms_m: float = 0.1
    vfh_safety_dist_1ms_m: float = 0.1
    vfh_max_speed_narrow_opening_mps: float | None = None
    vfh_max_speed_wide_opening_mps: float | None = None
    vfh_max_acceleration_mps2: float = 0.2
    vfh_min_turnrate_degps: float = 10.0
    vfh_max_turnrate_0ms_degps: float = 40.0
    vfh_max_turnrate_1ms_degps: float = 40.0
    vfh_min_turn_radius_safety_factor: float = 1.0
    vfh_free_space_cutoff_0ms: float = 2_000_000.0
    vfh_obs_cutoff_0ms: float = 2_000_000.0
    vfh_free_space_cutoff_1ms: float = 2_000_000.0
    vfh_obs_cutoff_1ms: float = 2_000_000.0
    vfh_weight_desired_dir: float = 5.0
    vfh_weight_current_dir: float = 3.0
    vfh_distance_epsilon_m: float = 0.5

    @property
    def heading_noise_rad(self) -> float:
        """``heading_noise_deg`` in radians, as the motion model takes it."""
        return math.radians(self.heading_noise_deg)

    @classmethod
    def from_config(cls, cfg: FleetConfig, robot_id: str | None = None) -> BrainParams:
        """The brain's parameters from a validated fleet config (the one place the two meet).

        Every setting of ``controller:`` is copied by its name (a BrainParams is a ControllerConfig);
        the figures from other sections are named here: ``comms.mode``, ``target.radius_m``, the body's
        circumscribed radius (``sim.body``) and the priority of ``robot_id`` (the first robot's when
        None). The brain's own figures keep the defaults documented above."""
        robots = cfg.robots or cfg.roster
        robot = next((r for r in robots if r.id == robot_id), None) if robot_id is not None else None
        if robot_id is not None and robot is None:
            raise ValueError(f"BrainParams.from_config: no robot {robot_id!r} in the config")
        if robot is None and robots:
            robot = robots[0]
        priority = robot.priority if robot is not None else default_of(RobotConfig, "priority")
        return cls(
            **setting_values(cfg.controller),
            priority=priority,
            comm_mode=cfg.comms.mode,
            target_radius_m=cfg.target.radius_m,
            body_radius_m=cfg.sim.body.radius_m,
        )

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name in ("comm_mode", "target_fiducial_id", "allocation", *_WORDS) or value is None:
                continue
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ValueError(f"BrainParams.{f.name} must be a number (got {value!r})")
            if not math.isfinite(value):
                raise ValueError(f"BrainParams.{f.name} must be finite (got {value!r})")
            if value < 0:
                raise ValueError(f"BrainParams.{f.name} must be >= 0 (got {value!r})")
        if self.allocation not in ALLOCATIONS:
            raise ValueError(f"BrainParams.allocation must be one of {', '.join(ALLOCATIONS)}")
        if self.comm_mode not in COMM_MODES:
            raise ValueError(
                f"BrainParams.comm_mode must be one of {', '.join(COMM_MODES)} (got {self.comm_mode!r})"
            )
        positive = (
            "particles",
            "force_subset",
            "sigma_m",
            "obs_noise_m",
            "obs_heading_noise_rad",
            "reseed_support_sigmas",
            "max_speed_mps",
            "robot_radius_m",
            "vfh_cell_size_m",
            "vfh_sector_angle_deg",
        )
        for name in positive:
            if not getattr(self, name) > 0:
                raise ValueError(f"BrainParams.{name} must be > 0 (got {getattr(self, name)!r})")
        for name in (
            "particles",
            "force_subset",
            "teammate_rays",
            "sight_rays",
            "teammate_fill_slack_steps",
            "vfh_window_diameter",
            "vfh_sector_angle_deg",
        ):
            if not isinstance(getattr(self, name), int):
                raise ValueError(f"BrainParams.{name} must be an integer (got {getattr(self, name)!r})")
        if 360 % self.vfh_sector_angle_deg:
            raise ValueError(
                f"BrainParams.vfh_sector_angle_deg must divide 360 (got {self.vfh_sector_angle_deg})"
            )
        if self.vfh_window_diameter < 3 or self.vfh_window_diameter % 2 == 0:
            raise ValueError(
                f"BrainParams.vfh_window_diameter must be odd and >= 3 (got {self.vfh_window_diameter})"
            )
        if self.teammate_rays < 2:
            raise ValueError(f"BrainParams.teammate_rays must be >= 2 (got {self.teammate_rays})")
