"""Monte Carlo localization of the searcher itself, paper section 2.1 (``controller.localization: mcl``).

The paper's robots take their poses from MCL on the map with odometry and laser (section 2.1), and
section 2.2.2 claims that "not having perfect localization will not affect the method". With
``localization: mcl`` each controller estimates its own pose with the particle filter of Thrun, Burgard
and Fox, *Probabilistic Robotics* (2005), chapter 8 (Table 8.2), built from:

- the **odometry motion model** of section 5.4 (Table 5.6, ``sample_motion_model_odometry``): the
  odometry's change between two ticks as a first rotation, a translation and a second rotation, each
  disturbed by a zero-mean Gaussian of variance ``alpha1 rot^2 + alpha2 trans^2`` (rotations) or
  ``alpha3 trans^2 + alpha4 (rot1^2 + rot2^2)`` (translation). Two choices the book leaves open are
  ROS amcl's: a translation under 1 cm is taken as a turn on the spot (its first rotation 0, else the
  heading of a millimetre's jitter would decide it), and the rotations' noise is scaled by their
  smaller angle to the line of travel either way, so a robot that backs up is not taken for one that
  turned round twice (:func:`motion_kernel`);
- the **likelihood field** sensor model of section 6.4 (Table 6.3): each beam's end point is looked up
  in a field of ``log(z_hit N(d; 0, sigma_hit^2) + z_rand / z_max)`` of the distance d to the nearest
  obstacle surface of the map the simulator serves (its native resolution; from inside a wall too, so
  that the field peaks on a wall's face, where a beam ends: measured to the blocked cells alone, the
  estimate sat 8 cm off on noise-free odometry, 1 cm with the surface); beams that read the maximum range
  are skipped, as the table does. The field is computed once, so a beam costs one lookup
  (:func:`log_likelihood_field`, :func:`sensor_kernel`); ``mcl_beams`` beams evenly spaced over the scan
  are used. A particle whose own pose is on an obstacle or off the map scores ``OFF_MAP_LOG``;
- **selective resampling** (section 4.2.4): weights carry over between updates and the cloud is
  resampled with the low-variance sampler (Table 4.4, ``controller.resample.systematic_resample``)
  when the effective sample size falls below half the particles. The sensor update runs only once the
  odometry has moved ``mcl_update_min_m`` or turned ``mcl_update_min_rad`` since the last one (amcl's
  ``update_min_d`` and ``update_min_a``): scans of a robot standing still are one measurement, not
  many, and folding them in again and again would make the filter sure of whatever it believes.

The sample count is **fixed** (``controller.mcl_particles``, 500 by default): KLD-sampling (Table 8.4)
would save particles once the filter converges, but a fixed count keeps a tick's cost bounded and the
same, which the lockstep budget is about. The start (``controller.mcl_start``) is ``known`` (a
Gaussian of ``MclParams.start_sigma_m`` and ``start_sigma_rad`` around the first odometry reading, the
robot's start pose) or ``global`` (uniform over the reachable free space, uniform headings: the robot
does not know where it starts; the config check refuses a map with more than
``fleet.config.GLOBAL_M2_PER_PARTICLE`` square metres of free space per particle).

The estimate is the weighted mean of the positions and the circular mean of the headings
(:func:`estimate_kernel`). The arithmetic is numba kernels over arrays; the random draws come from the
``numpy.random.Generator`` handed in, and every transcendental function from ``fleet.portable_math``,
so the same run gives the same bytes on every machine (docs/determinism.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np
from numpy.typing import NDArray

from controller.brain import Brain, Observation
from controller.params import BrainParams
from controller.resample import systematic_resample
from fleet import portable_math as pm
from fleet.cells import wrap_angle_rad
from fleet.grid import Grid, distance_transform_m

OFF_MAP_LOG = -1.0e6  # the log weight of a particle whose pose lies on an obstacle or off the map
TURN_ON_SPOT_M = 0.01  # below this translation the first rotation is 0 (amcl's choice, module docstring)


@dataclass(frozen=True)
class MclParams:
    """The localizer's figures (``controller.mcl_*`` in the config, documented in ``BrainParams``).

    ``alpha`` is Table 5.6's (alpha1, alpha2, alpha3, alpha4); ``z_hit`` and ``z_rand`` Table 6.3's
    mixture (they need not sum to 1: z_max's share is the skipped beams)."""

    particles: int = 500
    beams: int = 30
    sigma_hit_m: float = 0.2
    z_hit: float = 0.9
    z_rand: float = 0.1
    alpha: tuple[float, float, float, float] = (0.05, 0.05, 0.05, 0.05)
    update_min_m: float = 0.05
    update_min_rad: float = 0.1
    start: str = "known"
    start_sigma_m: float = 0.1
    start_sigma_rad: float = 0.05


def mcl_params(params: BrainParams) -> MclParams:
    """The localizer's figures from the brain's (the config's ``controller.mcl_*``)."""
    return MclParams(
        particles=params.mcl_particles,
        beams=params.mcl_beams,
        sigma_hit_m=params.mcl_sigma_hit_m,
        alpha=params.mcl_odom_alpha,
        start=params.mcl_start,
    )


# ---------------------------------------------------------------------------------------------------
# kernels


@numba.njit(cache=True)
def _min_turn(a: float) -> float:
    """The smaller of |a| and |a - pi| (wrapped): a rotation's size against the line of travel."""
    d0 = abs(wrap_angle_rad(a))
    d1 = abs(wrap_angle_rad(a - math.pi))
    return d0 if d0 < d1 else d1


@numba.njit(cache=True)
def motion_kernel(
    particles: NDArray[np.float64],
    prev: NDArray[np.float64],
    now: NDArray[np.float64],
    alpha: NDArray[np.float64],
    z: NDArray[np.float64],
) -> None:
    """Table 5.6 for every particle, in place: the odometry went from ``prev`` to ``now`` (x, y, theta);
    ``z`` (3, N) standard normals for the first rotation, the translation and the second rotation."""
    dx = now[0] - prev[0]
    dy = now[1] - prev[1]
    trans = math.sqrt(dx * dx + dy * dy)
    rot1 = 0.0 if trans < TURN_ON_SPOT_M else wrap_angle_rad(pm.atan2(dy, dx) - prev[2])
    rot2 = wrap_angle_rad(now[2] - prev[2] - rot1)
    r1 = _min_turn(rot1)
    r2 = _min_turn(rot2)
    sd_rot1 = math.sqrt(alpha[0] * r1 * r1 + alpha[1] * trans * trans)
    sd_trans = math.sqrt(alpha[2] * trans * trans + alpha[3] * (r1 * r1 + r2 * r2))
    sd_rot2 = math.sqrt(alpha[0] * r2 * r2 + alpha[1] * trans * trans)
    for i in range(particles.shape[0]):
        h1 = rot1 - sd_rot1 * z[0, i]
        ht = trans - sd_trans * z[1, i]
        h2 = rot2 - sd_rot2 * z[2, i]
        s, c = pm.sincos(particles[i, 2] + h1)
        particles[i, 0] += ht * c
        particles[i, 1] += ht * s
        particles[i, 2] = wrap_angle_rad(particles[i, 2] + h1 + h2)


@numba.njit(cache=True)
def _field_kernel(dist_m: NDArray[np.float64], sigma_hit_m: float, z_hit: float, z_rand_per_m: float):
    out = np.empty(dist_m.shape, np.float64)
    norm = z_hit / (math.sqrt(2.0 * math.pi) * sigma_hit_m)
    inv = 1.0 / (2.0 * sigma_hit_m * sigma_hit_m)
    for r in range(dist_m.shape[0]):
        for c in range(dist_m.shape[1]):
            d = dist_m[r, c]
            out[r, c] = pm.log(norm * pm.exp(-d * d * inv) + z_rand_per_m)
    return out


def surface_distance_m(grid: Grid) -> NDArray[np.float64]:
    """Metres from each cell's centre to the nearest obstacle surface, on either side of it: a free
    cell's distance to the nearest blocked cell, a blocked cell's to the nearest free one, each less
    half a cell (centre to face), never below 0. A beam ends on a wall's face; measured to the blocked
    cells alone, every end point inside a wall would score as well as one on its face, and a particle
    standing back from the walls as well as the true pose."""
    half = 0.5 * grid.cell_m
    outside = distance_transform_m(grid.blocked, grid.cell_m)
    inside = distance_transform_m(~grid.blocked, grid.cell_m)
    return np.maximum(np.where(grid.blocked, inside, outside) - half, 0.0)


def log_likelihood_field(
    grid: Grid, sigma_hit_m: float, z_hit: float, z_rand: float, range_max_m: float
) -> NDArray[np.float64]:
    """Table 6.3's per-beam log likelihood at every cell of ``grid``: ``log(z_hit N(d; 0, sigma_hit^2) +
    z_rand / z_max)``, d the metres from the cell's centre to the nearest obstacle surface
    (:func:`surface_distance_m`)."""
    dist = surface_distance_m(grid)
    return np.ascontiguousarray(_field_kernel(dist, float(sigma_hit_m), float(z_hit), z_rand / range_max_m))


@numba.njit(cache=True)
def sensor_kernel(
    particles: NDArray[np.float64],
    angles_rad: NDArray[np.float64],
    ranges_m: NDArray[np.float64],
    range_max_m: float,
    field: NDArray[np.float64],
    blocked: NDArray[np.bool_],
    cell_m: float,
    origin_x_m: float,
    origin_y_m: float,
    outside_log: float,
) -> NDArray[np.float64]:
    """Each particle's log likelihood of the beams (Table 6.3, in logs): the sum over the beams that
    did not read ``range_max_m`` of the field at the beam's end point (``outside_log`` off the map);
    ``OFF_MAP_LOG`` for a particle whose own cell is blocked or off the map.

    A beam's direction is the particle's heading turned by the beam's angle, by the angle-sum
    identities from one sine and cosine per particle and one per beam: a scan of B beams over N
    particles takes N + B of them where N B would be most of the update's cost. The arithmetic is in
    grid units (cell k spans [k, k + 1)): each beam's reach is scaled to cells once, each particle's
    position once, by a multiplication, so an end point costs two multiply-adds and no division."""
    rows, cols = field.shape
    inv_cell = 1.0 / cell_m
    n_beams = angles_rad.shape[0]
    reach_sin = np.empty(n_beams, np.float64)  # the beams that returned: range in cells times sin, cos
    reach_cos = np.empty(n_beams, np.float64)
    m = 0
    for k in range(n_beams):
        z = ranges_m[k]
        if z < range_max_m:
            s, c = pm.sincos(angles_rad[k])
            reach_sin[m] = z * inv_cell * s
            reach_cos[m] = z * inv_cell * c
            m += 1
    out = np.zeros(particles.shape[0], np.float64)
    for i in range(particles.shape[0]):
        gx = (particles[i, 0] - origin_x_m) * inv_cell
        gy = (particles[i, 1] - origin_y_m) * inv_cell
        if not (0.0 <= gx < cols and 0.0 <= gy < rows) or blocked[int(gy), int(gx)]:
            out[i] = OFF_MAP_LOG
            continue
        head_sin, head_cos = pm.sincos(particles[i, 2])
        total = 0.0
        for k in range(m):
            # the end point: the reach turned by the heading (sin and cos of heading + beam angle)
            ex = gx + (head_cos * reach_cos[k] - head_sin * reach_sin[k])
            ey = gy + (head_sin * reach_cos[k] + head_cos * reach_sin[k])
            if 0.0 <= ex < cols and 0.0 <= ey < rows:
                total += field[int(ey), int(ex)]
            else:
                total += outside_log
        out[i] = total
    return out


@numba.njit(cache=True)
def weights_kernel(weights: NDArray[np.float64], log_l: NDArray[np.float64]) -> float:
    """``weights *= exp(log_l - max(log_l))``, normalised to sum 1, in place (every weight > 0 stays
    so unless its likelihood underflows; all underflowing leaves the weights as they were). Returns the
    effective sample size of the weights left, ``1 / sum(w^2)``, summed in index order."""
    top = log_l[0]
    for v in log_l:
        if v > top:
            top = v
    total = 0.0
    new = np.empty(weights.shape[0], np.float64)
    for i in range(weights.shape[0]):
        new[i] = weights[i] * pm.exp(log_l[i] - top)
        total += new[i]
    if total > 0.0:
        for i in range(weights.shape[0]):
            weights[i] = new[i] / total
    squares = 0.0
    for i in range(weights.shape[0]):
        squares += weights[i] * weights[i]
    return 1.0 / squares if squares > 0.0 else 0.0


@numba.njit(cache=True)
def estimate_kernel(
    particles: NDArray[np.float64], weights: NDArray[np.float64]
) -> tuple[float, float, float]:
    """The weighted mean position and the weighted circular mean heading (weights summing to 1)."""
    x = 0.0
    y = 0.0
    s = 0.0
    c = 0.0
    for i in range(particles.shape[0]):
        w = weights[i]
        x += w * particles[i, 0]
        y += w * particles[i, 1]
        si, ci = pm.sincos(particles[i, 2])
        s += w * si
        c += w * ci
    return x, y, pm.atan2(s, c)


def _wrap(angle_rad: float) -> float:
    """:func:`fleet.cells.wrap_angle_rad` on a Python float, without a call into a compiled loop."""
    return (angle_rad + math.pi) % (2.0 * math.pi) - math.pi


# ---------------------------------------------------------------------------------------------------
# the filter


class Localizer:
    """One robot's MCL (module docstring): :meth:`step` takes the tick's odometry and scan and returns
    the pose estimate.

    ``sight_grid`` is the map the laser sees (the simulator's); ``free`` the reachable free space on
    ``plan_grid`` (a global start spreads over it); ``start`` the first odometry reading;
    ``scan_angles_rad`` every beam's angle from the heading; ``rng`` draws every random number."""

    def __init__(
        self,
        params: MclParams,
        sight_grid: Grid,
        plan_grid: Grid,
        free: NDArray[np.bool_],
        start: tuple[float, float, float],
        scan_angles_rad: NDArray[np.float64],
        range_max_m: float,
        rng: np.random.Generator,
    ) -> None:
        self.params = params
        self.grid = sight_grid
        self.rng = rng
        self.range_max_m = float(range_max_m)
        self.field = log_likelihood_field(
            sight_grid, params.sigma_hit_m, params.z_hit, params.z_rand, self.range_max_m
        )
        self.outside_log = float(pm.log(params.z_rand / self.range_max_m))
        self.blocked = np.ascontiguousarray(sight_grid.blocked)
        n_beams = len(scan_angles_rad)
        self.beams = np.unique(
            np.round(np.linspace(0, n_beams - 1, min(params.beams, n_beams))).astype(np.int64)
        )
        self.angles = np.ascontiguousarray(np.asarray(scan_angles_rad, np.float64)[self.beams])
        self.alpha = np.asarray(params.alpha, np.float64)
        n = params.particles
        if params.start == "global":
            self.particles = global_spread(plan_grid, free, n, rng)
        else:
            self.particles = np.empty((n, 3), np.float64)
            self.particles[:, 0] = start[0] + params.start_sigma_m * rng.standard_normal(n)
            self.particles[:, 1] = start[1] + params.start_sigma_m * rng.standard_normal(n)
            self.particles[:, 2] = wrap_angle_rad(start[2] + params.start_sigma_rad * rng.standard_normal(n))
        self.weights = np.full(n, 1.0 / n)
        self.odom = np.array(start, np.float64)  # the odometry at the last motion update
        self.moved_m = 0.0  # metres and radians of odometry since the last sensor update
        self.turned_rad = 0.0
        self.updates = 0  # sensor updates so far
        self.resamples = 0
        self.first = True

    def step(
        self, odom: tuple[float, float, float], ranges_m: NDArray[np.float64]
    ) -> tuple[float, float, float]:
        """One tick: move every particle by the odometry's change, weigh by the scan when due (and
        always on the first tick), resample when the ESS is under half; returns the estimate."""
        x, y, th = float(odom[0]), float(odom[1]), float(odom[2])
        dx, dy = x - self.odom[0], y - self.odom[1]
        moved = math.sqrt(dx * dx + dy * dy)
        turned = abs(_wrap(th - self.odom[2]))
        if moved > 0.0 or turned > 0.0:
            z = self.rng.standard_normal((3, self.particles.shape[0]))
            now = np.array((x, y, th), np.float64)
            motion_kernel(self.particles, self.odom, now, self.alpha, z)
            self.odom = now
            self.moved_m += moved
            self.turned_rad += turned
        p = self.params
        if self.first or self.moved_m >= p.update_min_m or self.turned_rad >= p.update_min_rad:
            self.first = False
            self.moved_m = self.turned_rad = 0.0
            self._weigh(ranges_m)
        return self.estimate()

    def _weigh(self, ranges_m: NDArray[np.float64]) -> None:
        g = self.grid
        log_l = sensor_kernel(
            self.particles, self.angles, np.asarray(ranges_m, np.float64)[self.beams], self.range_max_m,
            self.field, self.blocked, g.cell_m, g.origin_x_m, g.origin_y_m, self.outside_log,
        )  # fmt: skip
        ess = weights_kernel(self.weights, log_l)
        self.updates += 1
        n = self.particles.shape[0]
        if ess < 0.5 * n:
            self.particles = self.particles[systematic_resample(self.weights, self.rng)]
            self.weights = np.full(n, 1.0 / n)
            self.resamples += 1

    def estimate(self) -> tuple[float, float, float]:
        x, y, th = estimate_kernel(self.particles, self.weights)
        return float(x), float(y), float(th)


def global_spread(
    plan_grid: Grid, free: NDArray[np.bool_], n: int, rng: np.random.Generator
) -> NDArray[np.float64]:
    """``n`` poses uniform over the free cells of ``plan_grid`` (``free``), uniform headings."""
    rows, cols = np.nonzero(free)
    pick = rng.integers(0, rows.size, size=n)
    out = np.empty((n, 3), np.float64)
    g = plan_grid
    out[:, 0] = g.origin_x_m + (cols[pick] + rng.random(n)) * g.cell_m
    out[:, 1] = g.origin_y_m + (rows[pick] + rng.random(n)) * g.cell_m
    out[:, 2] = rng.uniform(-math.pi, math.pi, size=n)
    return out


def new_localizer(
    params: BrainParams, brain: Brain, first: Observation, rng: np.random.Generator
) -> Localizer | None:
    """The robot's localizer when ``params.localization`` is ``mcl`` (None for ``truth``), on the maps
    and sensors of its ``brain``, from the ``first`` observation's odometry pose and beam count."""
    if params.localization != "mcl":
        return None
    g = brain.sensors
    angles = g.scan_angle_min_rad + g.scan_angle_increment_rad * np.arange(len(first.scan_ranges_m))
    start = (float(first.x_m), float(first.y_m), float(first.theta_rad))
    return Localizer(
        mcl_params(params), brain.sight_grid, brain.grid, brain.free, start, angles, g.scan_range_max_m, rng
    )


def localized(obs: Observation, localizer: Localizer) -> Observation:
    """``obs`` with its odometry pose replaced by the localizer's estimate after this tick's update."""
    x_m, y_m, theta_rad = localizer.step((obs.x_m, obs.y_m, obs.theta_rad), obs.scan_ranges_m)
    # built field by field: dataclasses.replace re-reads the class's fields on every call
    return Observation(
        tick=obs.tick, dt_s=obs.dt_s, x_m=x_m, y_m=y_m, theta_rad=theta_rad,
        scan_ranges_m=obs.scan_ranges_m, detections=obs.detections,
    )  # fmt: skip
