"""The searcher's brain: one tick of the paper's method, pure and I/O-free.

:class:`Brain` holds one robot's particle cloud over the target's pose and, per tick, runs DESIGN's seven
steps, each a module of this package (read them in this order, it is the paper's):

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
its frame (beam 0 at ``angle_min_rad`` from the heading, counter-clockwise).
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
    observation_log_likelihood,
    own_footprint,
    seen_by_any,
    teammate_footprints,
)
from fleet.grid import Grid

OWN_KEY = "\x00self"  # field-cache key of this robot (no robot id can contain a NUL)


@dataclass(frozen=True)
class Scan:
    """A laser scan in the robot frame: beam k at ``angle_min_rad + k * angle_increment_rad``."""

    angle_min_rad: float
    angle_increment_rad: float
    ranges_m: NDArray[np.float64]
    range_max_m: float


@dataclass(frozen=True)
class Detection:
    """One fiducial seen by this robot: range and bearing in the robot frame, target heading relative."""

    target_id: int
    range_m: float
    bearing_rad: float
    heading_rad: float


@dataclass(frozen=True)
class Observation:
    """Everything this robot senses in one tick (pose from odometry, map frame)."""

    tick: int
    dt_s: float
    x_m: float
    y_m: float
    theta_rad: float
    scan: Scan
    detections: tuple[Detection, ...]
    fiducial_fov_rad: float
    fiducial_range_m: float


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


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


class Brain:
    """One searcher's particle filter, potential field and local planner (module docstring).

    ``grid`` is the planning grid (the paper's 15 cm) with its blocked cells; ``free`` the reachable free
    space the target can occupy (bool, the grid's shape). All randomness is drawn from ``rng``.
    """

    def __init__(
        self, grid: Grid, free: NDArray[np.bool_], params: BrainParams, rng: np.random.Generator
    ) -> None:
        free = np.asarray(free, dtype=bool)
        if free.shape != grid.blocked.shape:
            raise ValueError(f"free has shape {free.shape}, the grid {grid.blocked.shape}; they must match")
        free = free & ~grid.blocked
        if not free.any():
            raise ValueError("free has no free cell: the target would have nowhere to be")
        self.grid = grid
        self.free = free
        self.p = params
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
            return seen_by_any(footprints or [], x, y, self.p.footprint_margin_m)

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
        """One tick: predict, reweight, resample, fields, forces, VFH+ (module docstring)."""
        p = self.p
        rng = self.rng
        mates = list(teammates) if p.comm_mode != "none" else []
        events: list[str] = []
        dt = float(obs.dt_s)
        t_s = obs.tick * dt

        # the target, as seen this tick by this robot and by the teammates
        own_obs: list[tuple[tuple[float, float], float]] = []
        for d in obs.detections:
            if p.target_fiducial_id is not None and d.target_id != p.target_fiducial_id:
                continue
            xy = detection_xy(obs.x_m, obs.y_m, obs.theta_rad, d.range_m, d.bearing_rad)
            own_obs.append((xy, _wrap(obs.theta_rad + d.heading_rad)))
        mate_obs = [m.target_xy for m in mates if m.target_xy is not None]
        seen_now = bool(own_obs or mate_obs)
        if own_obs and not self._own_seen_prev:
            events.append("target_seen")
        if self._own_seen_prev and not own_obs:
            events.append("target_lost")

        # shared particles join the cloud (comm_mode "particles")
        if p.comm_mode == "particles":
            self._merge_shared(mates)

        # 1. predict (section 2.2.1)
        mu = self.speed.speed_mps * dt
        sigma2 = p.sigma2_ratio * mu
        sigma1 = sigma2 if self._seen_prev else p.sigma1_ratio * mu
        n = self.particles.shape[0]
        self.particles = predict(
            self.particles, mu, sigma1, sigma2, p.heading_noise_rad, self.target_grid, rng
        )

        # 2. and 3. reweight (section 2.2.2)
        s = obs.scan
        footprints = [
            own_footprint(
                self.grid,
                obs.x_m,
                obs.y_m,
                obs.theta_rad,
                s.angle_min_rad,
                s.angle_increment_rad,
                s.ranges_m,
                s.range_max_m,
                obs.fiducial_fov_rad,
                obs.fiducial_range_m,
            )
        ]
        footprints += teammate_footprints(
            self.grid, [(m.x_m, m.y_m, m.theta_rad, m.fov_rad, m.range_m) for m in mates], p.teammate_rays
        )
        if seen_now:
            log_w = np.zeros(n)
            for xy, heading in own_obs:
                log_w += observation_log_likelihood(
                    self.particles, xy, p.obs_noise_m, heading, p.obs_heading_noise_rad
                )
            for xy in mate_obs:
                log_w += observation_log_likelihood(self.particles, xy, p.obs_noise_m)
            w = normalise_log_weights(log_w)
            live = int(np.count_nonzero(w > 0))
            ess = effective_sample_size(w)
        else:
            # weights 0 (seen) or equal: ESS is the survivors' count exactly
            alive = ~seen_by_any(footprints, self.particles[:, 0], self.particles[:, 1], p.footprint_margin_m)
            live = int(np.count_nonzero(alive))
            ess = float(live)

        # 4. resample, or respawn
        if live == 0:
            self.particles = self._uniform(n, footprints)
            events.append("map_cleared")
        elif seen_now and ess < p.reseed_min_ess:
            self.particles = self._from_observation(n, own_obs, mate_obs)
        elif seen_now:
            self.particles = self.particles[systematic_resample(w, rng)]
        elif live < n:
            self.particles = resample_survivors(self.particles, alive, rng)

        fused = own_obs[0][0] if own_obs else (tuple(np.mean(mate_obs, axis=0)) if mate_obs else None)
        self.speed.update(t_s, fused)
        self._seen_prev = seen_now
        self._own_seen_prev = bool(own_obs)
        # coverage (metrics): this robot's footprint on even ticks, the teammates' in turn on odd ones
        if obs.tick % 2 == 0 or len(footprints) == 1:
            self.coverage.mark(footprints[0])
        else:
            self.coverage.mark(footprints[1 + (obs.tick // 2) % (len(footprints) - 1)])

        # 5. and 6. fields and forces (sections 3 and 4)
        n_s = min(p.force_subset, n)
        subset = rng.choice(n, size=n_s, replace=False) if n_s < n else np.arange(n)
        sub_xy = self.particles[subset, :2]
        rows, cols = self.grid.cell_of(sub_xy[:, 0], sub_xy[:, 1])
        own_field = self.fields.get(OWN_KEY, obs.x_m, obs.y_m)
        own_d = own_field.distance_m(rows, cols)
        dirs = own_field.directions(self.grid, obs.x_m, obs.y_m, rows, cols)
        if mates:
            mate_d = np.stack(
                [
                    self.fields.get(m.robot_id, m.x_m, m.y_m, p.teammate_fill_slack_steps).distance_m(
                        rows, cols
                    )
                    for m in mates
                ]
            )
            prio = np.array([m.priority for m in mates], dtype=np.float64)
            force: Force = coordinated_force(own_d, dirs, mate_d, prio, p.sigma_m, p.coordination_contrast)
        else:
            force = single_robot_force(own_d, dirs, p.sigma_m)
        self.fields.forget_except({OWN_KEY, *(m.robot_id for m in mates)})
        sx, sy = steer(force, obs.theta_rad, p.inertia_weight)

        # 7. local planner
        desired_deg = 90.0 + math.degrees(_wrap(math.atan2(sy, sx) - obs.theta_rad))
        bins = scan_to_bins(s.angle_min_rad, s.angle_increment_rad, s.ranges_m, s.range_max_m)
        speed_now = 0.0
        if self._last_pose is not None and dt > 0:
            ddx = obs.x_m - self._last_pose[0]
            ddy = obs.y_m - self._last_pose[1]
            speed_now = (ddx * math.cos(obs.theta_rad) + ddy * math.sin(obs.theta_rad)) / dt
        self._last_pose = (obs.x_m, obs.y_m)
        v, omega = self.vfh.step(bins, desired_deg, p.lookahead_m, p.vfh_distance_epsilon_m, speed_now, dt)

        # share and metrics
        share = ShareOut(
            x_m=float(obs.x_m),
            y_m=float(obs.y_m),
            theta_rad=float(obs.theta_rad),
            target_xy=(float(own_obs[0][0][0]), float(own_obs[0][0][1]))
            if own_obs and p.comm_mode != "none"
            else None,
            particles_xy=sub_xy.astype(np.float32) if p.comm_mode == "particles" else None,
        )
        entropy = cloud_entropy_nats(self.particles, self.grid, self._entropy_scratch)
        metrics = Metrics(
            live_particles=live,
            ess=float(ess),
            entropy_nats=float(entropy),
            seen_fraction=self.coverage.fraction,
            force_x=force.total_xy[0],
            force_y=force.total_xy[1],
        )
        return StepResult(
            linear_mps=float(v),
            angular_radps=float(omega),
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
        p = self.p
        if own_obs:
            (cx, cy), heading = own_obs[0]
        else:
            cx, cy = (float(v) for v in np.mean(mate_obs, axis=0))
            heading = None
        out = np.empty((n, 3))
        todo = np.arange(n)
        for _ in range(10):
            out[todo, 0] = cx + p.obs_noise_m * self.rng.standard_normal(todo.size)
            out[todo, 1] = cy + p.obs_noise_m * self.rng.standard_normal(todo.size)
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
            out[:, 2] = _wrap(heading) + p.obs_heading_noise_rad * self.rng.standard_normal(n)
        return out
