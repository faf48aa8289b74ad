"""The searcher's brain: one tick of the paper's method, pure and I/O-free.

:class:`Brain` holds one robot's particle cloud over the target's pose and, per tick, runs the seven
steps of ``docs/architecture.md``, "The searcher's brain", each a module of this package (read them in
this order, it is the paper's):

1. ``motion``: predict, section 2.2.1: every particle moves by a draw from the two half-Gaussians
   around r_t, with heading noise, stopped at the last free point before a wall.
2. ``weighting``: negative information, section 2.2.2 case 1: particles inside this robot's unoccluded
   footprint (from its scan) or a teammate's (ray cast on the map from its shared pose) are eliminated.
3. ``weighting``: positive information, case 2: a detection, own or shared, reweights by a Gaussian
   around the measured target position; r_t is updated from successive observations.
4. ``resample``: systematic resampling; if no particle survived, respawn over the free space not seen
   now and report ``map_cleared``.
5. ``fields``: flood fills (section 3.1) from this robot's cell and, when coordinating, each teammate's,
   reused until the source changes cell; the direction field of section 3.2 from the same fill.
6. ``forces``: a random subset of N_s particles; eq. 5 alone, or eqs. 6 to 8 with teammates; plus the
   heading inertia of section 6.2.
7. ``vfh``: VFH+ as Player's driver turns the direction into (v, omega).

Communication (section 5.3) is ``BrainParams.comm_mode``: ``none`` ignores teammates altogether; ``pose``
uses their poses (footprints, eq. 6) and observations (positive information); ``particles`` also takes
the force subsets they share. Received particles enter the cloud at the start of the tick, before the
motion model, because they are the teammate's posterior of the previous tick like this robot's own cloud:
each received point that lies in this robot's reachable free space replaces one of its own particles,
chosen at random without replacement, and takes over that particle's heading (the wire carries
positions only). At most half the cloud is replaced a tick. With N_p = 2000 and N_s = 200, one
teammate renews 10 % of the cloud a tick, so the team's clouds converge towards one shared estimate
while each robot keeps its own filter (the paper: "approximately identical models").

Time runs on ``Observation.tick * Observation.dt_s``. The scan is taken to be centred on the robot, in
its frame (beam 0 at ``SensorGeometry.scan_angle_min_rad`` from the heading, counter-clockwise); the
sensors' geometry is fixed for a run and given to the brain at construction.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from controller.fields import FieldCache
from controller.forces import Force, coordinated_force, single_robot_force, steer
from controller.metrics import Coverage, cloud_entropy_nats
from controller.motion import SpeedEstimator, predict
from controller.params import BrainParams
from controller.resample import (
    effective_sample_size,
    normalise_log_weights,
    resample_survivors,
    systematic_resample,
    uniform_particles,
)
from controller.vfh import VFHPlanner, scan_to_bins
from controller.weighting import (
    Footprint,
    detection_xy,
    heading_log_likelihood,
    observation_log_likelihood,
    own_footprint,
    seen_by_any,
    teammate_footprints,
)
from fleet import portable_math as pm
from fleet.grid import Grid, wrap_angle_rad

OWN_KEY = "\x00self"  # field-cache key of this robot (no robot id can contain a NUL)


@dataclass(frozen=True)
class SensorGeometry:
    """This robot's sensors, fixed for a run and given to the brain once.

    The laser: beam k at ``scan_angle_min_rad + k * scan_angle_increment_rad`` from the heading
    (counter-clockwise), reading at most ``scan_range_max_m`` (a miss reads that). The target sensor
    (fiducial finder): ``fiducial_fov_rad`` centred on the heading, out to ``fiducial_range_m``.
    """

    scan_angle_min_rad: float
    scan_angle_increment_rad: float
    scan_range_max_m: float
    fiducial_fov_rad: float
    fiducial_range_m: float


@dataclass(frozen=True)
class Detection:
    """One fiducial seen by this robot: range and bearing in the robot frame, target heading relative."""

    target_id: int
    range_m: float
    bearing_rad: float
    heading_rad: float


@dataclass(frozen=True)
class Observation:
    """Everything this robot senses in one tick (pose from odometry, map frame).

    ``scan_ranges_m`` is the laser scan, one range per beam of :class:`SensorGeometry`.
    """

    tick: int
    dt_s: float
    x_m: float
    y_m: float
    theta_rad: float
    scan_ranges_m: NDArray[np.float64]
    detections: tuple[Detection, ...]


@dataclass(frozen=True)
class Teammate:
    """What a teammate shared last tick, plus its sensor geometry and priority w_i from the config."""

    robot_id: str
    x_m: float
    y_m: float
    theta_rad: float
    fov_rad: float
    range_m: float
    priority: float
    target_xy: tuple[float, float] | None
    particles_xy: NDArray[np.float64] | None
    # several intruders (controller.multi): per target filter, in the config's order, (observation, subset)
    targets: tuple[tuple[tuple[float, float] | None, NDArray[np.float64] | None], ...] = ()


@dataclass(frozen=True)
class ShareOut:
    """What this robot shares this tick; only what ``comm_mode`` needs (``none``: share nothing at all).

    ``target_xy`` is this robot's own detection (map frame) in ``pose`` and ``particles`` modes;
    ``particles_xy`` (N_s, 2) float32 the force subset, in ``particles`` mode only.
    """

    x_m: float
    y_m: float
    theta_rad: float
    target_xy: tuple[float, float] | None
    particles_xy: NDArray[np.float32] | None


@dataclass(frozen=True)
class Metrics:
    """Per-tick measures (see ``controller.metrics``).

    ``live_particles`` and ``ess`` are taken after reweighting, before resampling. ``seen_fraction`` is
    the share of reachable free cells ever inside this robot's footprint or a teammate's. One footprint
    is rasterised a tick: this robot's on even ticks, the teammates' in turn on odd ones (a footprint
    moves a few centimetres a tick, so the coverage lags by a tick or a few; the cost stays one
    footprint a tick, whatever the team's size). Alone, this robot's every tick.
    """

    live_particles: int
    ess: float
    entropy_nats: float
    seen_fraction: float
    force_x: float
    force_y: float


@dataclass(frozen=True)
class StepResult:
    """The command, what to share, the cloud to show, the metrics and this tick's events.

    Events: ``target_seen`` (this robot's own sensor sees the target and did not last tick),
    ``target_lost`` (it saw it last tick and not now), ``map_cleared`` (every particle was eliminated:
    the cloud was respawned over the unseen free space).
    """

    linear_mps: float
    angular_radps: float
    share: ShareOut
    cloud_xy: NDArray[np.float32]
    metrics: Metrics
    events: tuple[str, ...]


@dataclass(frozen=True)
class _Sightings:
    """The target as seen this tick: this robot's detections (map-frame position, heading) and the
    positions the teammates shared."""

    own: list[tuple[tuple[float, float], float]]
    mates: list[tuple[float, float]]

    @property
    def any(self) -> bool:
        return bool(self.own or self.mates)

    @property
    def fused_xy(self) -> tuple[float, float] | None:
        """Where the target is taken to be: this robot's own detection first, else the teammates' mean."""
        if self.own:
            return self.own[0][0]
        if not self.mates:
            return None
        x_m, y_m = np.mean(self.mates, axis=0)
        return float(x_m), float(y_m)


@dataclass(frozen=True)
class _Weights:
    """Steps 2 and 3's outcome: the normalised weights (positive information) or the survivors
    (negative information: 0/1 weights), with the live count and the ESS before resampling."""

    live: int
    ess: float
    weights: NDArray[np.float64] | None
    alive: NDArray[np.bool_] | None
    support: float = 1.0  # positive information: the cloud's mean position likelihood, peak 1


@dataclass(frozen=True)
class _Pull:
    """Step 5's outcome for the force subset: its positions, its map distances from this robot and the
    teammates, and the section 3.2 direction of each particle's pull."""

    subset_xy: NDArray[np.float64]
    own_distance_m: NDArray[np.float64]
    directions: NDArray[np.float64]
    mate_distances_m: NDArray[np.float64] | None
    mate_priorities: NDArray[np.float64] | None


class Brain:
    """One searcher's particle filter, potential field and local planner (module docstring).

    ``grid`` is the planning grid (the paper's 15 cm) with its blocked cells; ``free`` the reachable free
    space the target can occupy (bool, the grid's shape); ``sensors`` the robot's sensor geometry for
    the run. All randomness is drawn from ``rng``.

    ``sight_grid`` is the map the sensors see: the simulator's own map at its resolution (default:
    ``grid``). The footprints this robot cannot take from its own scan, its teammates' above all, are
    ray cast on it, so that the footprint it models for a teammate is what that teammate's sensor saw.
    On the planning grid a model misses part of it: downsampling keeps thin walls closed by growing
    them, so a fan of rays past a wall's end stops at the grown cell (over random poses in B1, a median
    2.6 % of the cells the robot's own scan saw, up to 62 % beside a wall's end, against at most 1 % on
    the 5 cm map). The particles a teammate's sensor cleared would stay in this robot's cloud, and in
    ``particles`` mode come back to the teammate in the next share.
    """

    def __init__(
        self,
        grid: Grid,
        free: NDArray[np.bool_],
        params: BrainParams,
        sensors: SensorGeometry,
        rng: np.random.Generator,
        sight_grid: Grid | None = None,
    ) -> None:
        free = np.asarray(free, dtype=bool)
        if free.shape != grid.blocked.shape:
            raise ValueError(f"free has shape {free.shape}, the grid {grid.blocked.shape}; they must match")
        free = free & ~grid.blocked
        if not free.any():
            raise ValueError("free has no free cell: the target would have nowhere to be")
        self.grid = grid
        self.sight_grid = grid if sight_grid is None else sight_grid
        self.free = free
        self.params = params
        self.sensors = sensors
        self.rng = rng
        self.target_grid = Grid(np.ascontiguousarray(~free), grid.cell_m, grid.origin_x_m, grid.origin_y_m)
        self._free_rows, self._free_cols = np.nonzero(free)
        self.fields = FieldCache(grid, free, params.lookahead_m, params.sight_range_m, params.sight_rays)
        self.vfh = VFHPlanner(params)
        self.coverage = Coverage(grid, free)
        self._entropy_scratch = np.zeros(grid.rows * grid.cols, dtype=np.int32)
        self.speed = SpeedEstimator(params.prior_speed_mps, params.min_speed_mps, params.speed_window_s)
        self.particles = self._uniform(params.particles, None)
        self._seen_prev = False
        self._own_seen_prev = False
        self._last_pose: tuple[float, float] | None = None

    def _uniform(self, n: int, footprints: list[Footprint] | None) -> NDArray[np.float64]:
        g = self.grid

        def exclude(x: NDArray[np.float64], y: NDArray[np.float64]) -> NDArray[np.bool_]:
            return seen_by_any(footprints or [], x, y, self.params.footprint_margin_m)

        return uniform_particles(
            self._free_rows,
            self._free_cols,
            g.cell_m,
            g.origin_x_m,
            g.origin_y_m,
            n,
            self.rng,
            exclude if footprints else None,
        )

    # ------------------------------------------------------------------------------------------------
    def step(self, obs: Observation, teammates: Sequence[Teammate]) -> StepResult:
        """One tick: the paper's steps in order, one method each (module docstring)."""
        mates = list(teammates) if self.params.comm_mode != "none" else []
        sightings = self._sightings(obs, mates)
        events = self._sighting_events(sightings)
        if self.params.comm_mode == "particles":
            self._merge_shared(mates)
        self._predict(float(obs.dt_s))
        footprints = self._footprints(obs, mates)
        if sightings.any:
            weights = self._positive_information(sightings)
        else:
            weights = self._negative_information(footprints)
        events += self._resample(weights, sightings, footprints)
        self._after_update(obs, sightings, footprints)
        pull = self._fields(obs, mates)
        force = self._forces(pull)
        linear_mps, angular_radps = self._plan(obs, force)
        return self._result(obs, sightings, weights, pull, force, linear_mps, angular_radps, events)

    def _sightings(self, obs: Observation, mates: list[Teammate]) -> _Sightings:
        """The target as seen this tick by this robot (only the target's fiducial) and by the teammates."""
        target_id = self.params.target_fiducial_id
        own = [
            (
                detection_xy(obs.x_m, obs.y_m, obs.theta_rad, d.range_m, d.bearing_rad),
                wrap_angle_rad(obs.theta_rad + d.heading_rad),
            )
            for d in obs.detections
            if target_id is None or d.target_id == target_id
        ]
        return _Sightings(own, [m.target_xy for m in mates if m.target_xy is not None])

    def _sighting_events(self, sightings: _Sightings) -> list[str]:
        if sightings.own and not self._own_seen_prev:
            return ["target_seen"]
        if self._own_seen_prev and not sightings.own:
            return ["target_lost"]
        return []

    def _predict(self, dt_s: float) -> None:
        """Step 1, section 2.2.1: the motion model around r_t; sigma1 = sigma2 while the target is seen."""
        params = self.params
        mu = self.speed.speed_mps * dt_s
        sigma2 = params.sigma2_ratio * mu
        sigma1 = sigma2 if self._seen_prev else params.sigma1_ratio * mu
        self.particles = predict(
            self.particles, mu, sigma1, sigma2, params.heading_noise_rad, self.target_grid, self.rng
        )

    def _footprints(self, obs: Observation, mates: list[Teammate]) -> list[Footprint]:
        """This robot's footprint from its scan, then the teammates' from their shared poses, each ray
        stopped at the robot bodies in its way (this robot's and the other teammates', as the laser's own
        footprint stops at them)."""
        g = self.sensors
        own = own_footprint(
            self.sight_grid,
            obs.x_m,
            obs.y_m,
            obs.theta_rad,
            angle_min_rad=g.scan_angle_min_rad,
            angle_increment_rad=g.scan_angle_increment_rad,
            ranges_m=obs.scan_ranges_m,
            range_max_m=g.scan_range_max_m,
            fov_rad=g.fiducial_fov_rad,
            sensor_range_m=g.fiducial_range_m,
        )
        poses = [(m.x_m, m.y_m, m.theta_rad, m.fov_rad, m.range_m) for m in mates]
        bodies = np.array([(obs.x_m, obs.y_m), *((m.x_m, m.y_m) for m in mates)], dtype=np.float64)
        mate_fps = teammate_footprints(
            self.sight_grid, poses, self.params.teammate_rays, bodies, self.params.body_radius_m
        )
        return [own, *mate_fps]

    def _negative_information(self, footprints: list[Footprint]) -> _Weights:
        """Step 2, section 2.2.2 case 1: a particle inside any footprint is eliminated (weight 0)."""
        xy = self.particles
        alive = ~seen_by_any(footprints, xy[:, 0], xy[:, 1], self.params.footprint_margin_m)
        live = int(np.count_nonzero(alive))
        return _Weights(live=live, ess=float(live), weights=None, alive=alive)  # 0/1: ESS = survivors

    def _positive_information(self, sightings: _Sightings) -> _Weights:
        """Step 3, section 2.2.2 case 2: a Gaussian around each measured target position (and heading)."""
        params = self.params
        log_w = np.zeros(self.particles.shape[0])
        position = np.zeros(self.particles.shape[0])  # the position terms alone, for ``support``
        for xy, heading in sightings.own:
            at = observation_log_likelihood(self.particles, xy, params.obs_noise_m)
            position += at
            log_w += at + heading_log_likelihood(self.particles, heading, params.obs_heading_noise_rad)
        for xy in sightings.mates:
            at = observation_log_likelihood(self.particles, xy, params.obs_noise_m)
            position += at
            log_w += at
        w = normalise_log_weights(log_w)
        return _Weights(
            live=int(np.count_nonzero(w > 0)),
            ess=effective_sample_size(w),
            weights=w,
            alive=None,
            support=float(pm.exp_array(position).mean()),
        )

    def _resample(self, weights: _Weights, sightings: _Sightings, footprints: list[Footprint]) -> list[str]:
        """Step 4: systematic resampling; a cloud wiped out is respawned where unseen (``map_cleared``),
        one with almost nothing near a detection redrawn from the observation."""
        n = self.particles.shape[0]
        if weights.live == 0:
            self.particles = self._uniform(n, footprints)
            return ["map_cleared"]
        k = self.params.reseed_support_sigmas
        far = weights.support < pm.exp(-0.5 * (k * k))
        if weights.weights is not None and (weights.ess < self.params.reseed_min_ess or far):
            self.particles = self._from_observation(n, sightings.own, sightings.mates)
        elif weights.weights is not None:
            self.particles = self.particles[systematic_resample(weights.weights, self.rng)]
        elif weights.alive is not None and weights.live < n:
            self.particles = resample_survivors(self.particles, weights.alive, self.rng)
        return []

    def _after_update(self, obs: Observation, sightings: _Sightings, footprints: list[Footprint]) -> None:
        """r_t from this tick's sighting; coverage: this robot's footprint on even ticks, the teammates'
        in turn on odd ones (``Metrics``)."""
        self.speed.update(obs.tick * float(obs.dt_s), sightings.fused_xy)
        self._seen_prev = sightings.any
        self._own_seen_prev = bool(sightings.own)
        if obs.tick % 2 == 0 or len(footprints) == 1:
            self.coverage.mark(footprints[0])
        else:
            self.coverage.mark(footprints[1 + (obs.tick // 2) % (len(footprints) - 1)])

    def _fields(self, obs: Observation, mates: list[Teammate]) -> _Pull:
        """Step 5, section 3: the force subset's map distances (flood fills) and pull directions."""
        params = self.params
        n = self.particles.shape[0]
        n_s = min(params.force_subset, n)
        subset = self.rng.choice(n, size=n_s, replace=False) if n_s < n else np.arange(n)
        sub_xy = self.particles[subset, :2]
        rows, cols = self.grid.cell_of(sub_xy[:, 0], sub_xy[:, 1])
        own_field = self.fields.get(OWN_KEY, obs.x_m, obs.y_m)
        own_d = own_field.distance_m(rows, cols)
        dirs = own_field.directions(self.grid, obs.x_m, obs.y_m, rows, cols)
        mate_d = prio = None
        if mates:
            slack = params.teammate_fill_slack_steps
            mate_d = np.stack(
                [self.fields.get(m.robot_id, m.x_m, m.y_m, slack).distance_m(rows, cols) for m in mates]
            )
            prio = np.array([m.priority for m in mates], dtype=np.float64)
        self.fields.forget_except({OWN_KEY, *(m.robot_id for m in mates)})
        return _Pull(sub_xy, own_d, dirs, mate_d, prio)

    def _forces(self, pull: _Pull) -> Force:
        """Step 6, section 4: eq. 5 alone, or eqs. 6 to 8 with teammates."""
        params = self.params
        if pull.mate_distances_m is not None and pull.mate_priorities is not None:
            return coordinated_force(
                pull.own_distance_m,
                pull.directions,
                pull.mate_distances_m,
                pull.mate_priorities,
                params.sigma_m,
                params.coordination_contrast,
            )
        return single_robot_force(pull.own_distance_m, pull.directions, params.sigma_m)

    def _plan(self, obs: Observation, force: Force) -> tuple[float, float]:
        """Step 7, section 3.2: section 6.2's heading inertia, then VFH+ turns the direction into (v, omega)."""
        params = self.params
        g = self.sensors
        sx, sy = steer(force, obs.theta_rad, params.inertia_weight)
        desired_deg = 90.0 + math.degrees(wrap_angle_rad(pm.atan2(sy, sx) - obs.theta_rad))
        ranges, near_m = self._without_target(obs)
        bins = scan_to_bins(g.scan_angle_min_rad, g.scan_angle_increment_rad, ranges, g.scan_range_max_m)
        dt = float(obs.dt_s)
        speed_now = 0.0
        if self._last_pose is not None and dt > 0:
            ddx = obs.x_m - self._last_pose[0]
            ddy = obs.y_m - self._last_pose[1]
            sin_th, cos_th = pm.sincos(float(obs.theta_rad))
            speed_now = (ddx * cos_th + ddy * sin_th) / dt
        self._last_pose = (obs.x_m, obs.y_m)
        v, w = self.vfh.step(
            bins, desired_deg, params.lookahead_m, params.vfh_distance_epsilon_m, speed_now, dt
        )
        if params.standoff_m > 0 and near_m is not None:
            cap = params.max_speed_mps * min(
                1.0, max(0.0, (near_m - params.standoff_m) / max(params.standoff_slow_m, 1e-9))
            )
            if v > cap:
                v = cap
                self.vfh.last_speed_mps = cap
        return v, w

    def _without_target(self, obs: Observation) -> tuple[NDArray[np.float64], float | None]:
        """The scan with the beams on the target this robot sees taken out (no return: the target is
        what the pull aims at, not an obstacle to steer round), and the nearest such target's range
        (None when it sees none). See ``BrainParams.standoff_m``."""
        target_id = self.params.target_fiducial_id
        seen = [d for d in obs.detections if target_id is None or d.target_id == target_id]
        if not seen:
            return obs.scan_ranges_m, None
        g = self.sensors
        ranges = np.array(obs.scan_ranges_m, dtype=np.float64)
        angles = g.scan_angle_min_rad + g.scan_angle_increment_rad * np.arange(ranges.size)
        for d in seen:
            half = pm.asin(min(1.0, (self.params.target_radius_m + 0.15) / max(d.range_m, 1e-6)))
            on_it = np.abs(wrap_angle_rad(angles - d.bearing_rad)) <= half
            ranges[on_it & (ranges < d.range_m + self.params.target_radius_m + 0.3)] = np.inf
        return ranges, min(d.range_m for d in seen)

    def _result(
        self,
        obs: Observation,
        sightings: _Sightings,
        weights: _Weights,
        pull: _Pull,
        force: Force,
        linear_mps: float,
        angular_radps: float,
        events: list[str],
    ) -> StepResult:
        """What to share (only what ``comm_mode`` needs), the cloud and the metrics."""
        mode = self.params.comm_mode
        own_xy = sightings.own[0][0] if sightings.own else None
        share = ShareOut(
            x_m=float(obs.x_m),
            y_m=float(obs.y_m),
            theta_rad=float(obs.theta_rad),
            target_xy=(float(own_xy[0]), float(own_xy[1])) if own_xy is not None and mode != "none" else None,
            particles_xy=pull.subset_xy.astype(np.float32) if mode == "particles" else None,
        )
        metrics = Metrics(
            live_particles=weights.live,
            ess=float(weights.ess),
            entropy_nats=cloud_entropy_nats(self.particles, self.grid, self._entropy_scratch),
            seen_fraction=self.coverage.fraction,
            force_x=force.total_xy[0],
            force_y=force.total_xy[1],
        )
        return StepResult(
            linear_mps=float(linear_mps),
            angular_radps=float(angular_radps),
            share=share,
            cloud_xy=self.particles[:, :2].astype(np.float32),
            metrics=metrics,
            events=tuple(events),
        )

    # ------------------------------------------------------------------------------------------------
    def _merge_shared(self, mates: list[Teammate]) -> None:
        """Received force subsets replace random own particles (module docstring)."""
        received = [m.particles_xy for m in mates if m.particles_xy is not None and len(m.particles_xy)]
        if not received:
            return
        pts = np.concatenate([np.asarray(r, dtype=np.float64).reshape(-1, 2) for r in received])
        pts = pts[np.all(np.isfinite(pts), axis=1)]
        pts = pts[self.target_grid.is_free_xy(pts[:, 0], pts[:, 1])] if len(pts) else pts
        n = self.particles.shape[0]
        k = min(len(pts), n // 2)
        if k == 0:
            return
        if k < len(pts):
            pts = pts[self.rng.choice(len(pts), size=k, replace=False)]
        slots = self.rng.choice(n, size=k, replace=False)
        self.particles[slots, :2] = pts

    def _from_observation(
        self, n: int, own_obs: list[tuple[tuple[float, float], float]], mate_obs: list[tuple[float, float]]
    ) -> NDArray[np.float64]:
        """Redraw the cloud from the observation Gaussian (the cloud had almost nothing near the target)."""
        params = self.params
        if own_obs:
            (cx, cy), heading = own_obs[0]
        else:
            cx, cy = (float(v) for v in np.mean(mate_obs, axis=0))
            heading = None
        out = np.empty((n, 3))
        todo = np.arange(n)
        for _ in range(10):
            out[todo, 0] = cx + params.obs_noise_m * self.rng.standard_normal(todo.size)
            out[todo, 1] = cy + params.obs_noise_m * self.rng.standard_normal(todo.size)
            todo = todo[~self.target_grid.is_free_xy(out[todo, 0], out[todo, 1])]
            if todo.size == 0:
                break
        if todo.size:
            ok = np.setdiff1d(np.arange(n), todo)
            if ok.size == 0:
                # the observation lies outside the free space altogether: keep the old cloud's resample
                return self.particles[systematic_resample(np.ones(n), self.rng)]
            out[todo, :2] = out[self.rng.choice(ok, size=todo.size), :2]
        if heading is None:
            out[:, 2] = self.rng.uniform(-np.pi, np.pi, size=n)
        else:
            out[:, 2] = wrap_angle_rad(heading) + params.obs_heading_noise_rad * self.rng.standard_normal(n)
        return out
