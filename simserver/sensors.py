"""The simulated SICK LMS-200 and Stage's fiducial finder, vectorized over every robot.

Paper section 5: each searcher carries Stage's SICK LMS-200 (8 m, 180 deg, here 180 samples) and a
"fiducialfinder" that detects the target. Walls come from fleet.grid's exact grid traversal
(``cast_rays``, one implementation shared with the searchers' footprints); the bodies of the other
robots and of the target are intersected analytically (:func:`simserver.geometry.cast_bodies`), and a
beam reads the nearer of the two. A sense pass of all robots is one compiled call
(:func:`sense_kernel`: the rays, the wall cast of each through ``fleet.grid.cast_ray_m``, the body
pass and the range noise, drawn beforehand).

Laser (Stage ``model_ranger.cc``): beam ``i`` at ``theta - fov/2 + i fov/(samples-1)``; a miss reads
``range_max_m``; the optional noise, on hits only, is Stage's ``noise [const prop angular]``: Gaussian
``noise_std_m`` (Stage gives the variance), proportional ``range * noise_prop * U[-1, 1)``, and a
beam-angle jitter of ``increment * noise_angle * U[-1, 1) / 2``; noisy ranges are clipped to
``[0, range_max_m]``.

Fiducial finder (Stage ``model_fiducial.cc``, ``AddModelIfVisible``): the target is a candidate if the
distance between centres is at most ``range_max_m`` and its bearing within ``fov/2``; it is seen if a
ray from the sensor towards its centre meets it before any wall or other body. The reading carries the
centre-to-centre range, the bearing and the target's heading relative to the robot, and the target's id
when the range is below ``range_max_id_m`` (``-1`` otherwise; Stage reports 0). Optional Gaussian noise
on range, bearing and heading (Stage has none).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numba
import numpy as np
from numpy.typing import NDArray

from fleet import portable_math as pm
from fleet.grid import Grid, cast_ray_m, cast_rays_unchecked, ray_grid, wrap_angle_rad
from simserver.geometry import HIT_NONE, cast_bodies
from simserver.params import FiducialParams, LaserParams


@dataclass(frozen=True, eq=False)
class BodyArrays:
    """The bodies of the world as :mod:`simserver.geometry` wants them (see there), one row per body.

    ``pose`` (x, y, theta), ``kind`` (``RECT`` or ``DISC``), the footprint's centre ``offset_m`` ahead of
    the pose, its ``half_length_m`` and ``half_width_m`` (a disc: its radius in both), its circumscribed
    ``radius_m`` about the pose, and whether it is ``present``.
    """

    pose: NDArray[np.float64]
    kind: NDArray[np.int64]
    offset_m: NDArray[np.float64]
    half_length_m: NDArray[np.float64]
    half_width_m: NDArray[np.float64]
    radius_m: NDArray[np.float64]
    present: NDArray[np.bool_]

    def as_tuple(
        self,
    ) -> tuple[
        NDArray[np.float64],
        NDArray[np.int64],
        NDArray[np.float64],
        NDArray[np.float64],
        NDArray[np.float64],
        NDArray[np.float64],
        NDArray[np.bool_],
    ]:
        """The bodies as one argument of a compiled loop, in :mod:`simserver.geometry`'s order and names:
        ``(pose, kind, off, hx, hy, rad, present)``."""
        return (
            self.pose,
            self.kind,
            self.offset_m,
            self.half_length_m,
            self.half_width_m,
            self.radius_m,
            self.present,
        )


def _hit_bodies(bodies, ox, oy, angle, owner, ranges):
    """Shorten ``ranges`` in place where a ray meets a body other than its ``owner``; the body hit per ray
    (``HIT_NONE`` for none)."""
    hit = np.full(ranges.size, HIT_NONE, np.int64)
    cast_bodies(ox, oy, angle, owner, ranges, hit, *bodies.as_tuple())
    return hit


@numba.njit(cache=True)
def _rays(pose, sensors, rel, target):
    """The rays of one sense pass: every beam of every sensor (beam-major per sensor), then, when there is
    a target, one ray per sensor towards its centre. Also, per sensor, the target's centre-to-centre range,
    bearing relative to the sensor's heading and heading relative to the sensor's, in [-pi, pi)."""
    n_rob = sensors.size
    samples = rel.size
    n_beams = n_rob * samples
    n = n_beams + (n_rob if target >= 0 else 0)
    ox = np.empty(n, np.float64)
    oy = np.empty(n, np.float64)
    angle = np.empty(n, np.float64)
    owner = np.empty(n, np.int64)
    dist = np.zeros(n_rob, np.float64)
    bearing = np.zeros(n_rob, np.float64)
    heading = np.zeros(n_rob, np.float64)
    for i in range(n_rob):
        s = sensors[i]
        x = pose[s, 0]
        y = pose[s, 1]
        th = pose[s, 2]
        for k in range(samples):
            j = i * samples + k
            ox[j] = x
            oy[j] = y
            angle[j] = th + rel[k]
            owner[j] = s
        if target >= 0:
            dx = pose[target, 0] - x
            dy = pose[target, 1] - y
            world_bearing = pm.atan2(dy, dx)
            j = n_beams + i
            ox[j] = x
            oy[j] = y
            angle[j] = world_bearing
            owner[j] = s
            dist[i] = math.hypot(dx, dy)
            bearing[i] = wrap_angle_rad(world_bearing - th)
            heading[i] = wrap_angle_rad(pose[target, 2] - th)
    return ox, oy, angle, owner, dist, bearing, heading


@numba.njit(cache=True)
def sense_kernel(
    flat,
    rows,
    cols,
    cell_m,
    origin_x_m,
    origin_y_m,
    pose,
    kind,
    off,
    hx,
    hy,
    rad,
    present,
    sensors,
    rel,
    target,
    jitter_rad,
    u_angle,
    cast_max_m,
    range_max_m,
    noise_prop,
    u_prop,
    gauss_m,
):
    """One sense pass (:func:`observe`) in one compiled call, its noise drawn beforehand.

    The rays of :func:`_rays`; beam k's angle plus ``jitter_rad * u_angle[k]`` (no jitter when
    ``u_angle`` is empty); each ray cast on the grid (``flat`` is its ``_padded_flat``) to
    ``cast_max_m``, the beams clipped to ``range_max_m``, every ray shortened at the first body it
    meets (:func:`~simserver.geometry.cast_bodies`); then each beam with a return gets
    ``range * noise_prop * u_prop[k]`` and ``gauss_m[k]`` added (each when its array is not empty),
    clipped to [0, range_max_m]. Returns the beams, the body hit by each sensor's ray towards the
    target, and the target's range, bearing and heading per sensor.
    """
    ox, oy, angle, owner, dist, bearing, heading = _rays(pose, sensors, rel, target)
    n_beams = sensors.size * rel.size
    if u_angle.size:
        for k in range(n_beams):
            angle[k] += jitter_rad * u_angle[k]
    n = ox.size
    ranges = np.empty(n, np.float64)
    for k in range(n):
        ranges[k] = cast_ray_m(
            flat, rows, cols, cell_m, origin_x_m, origin_y_m, ox[k], oy[k], angle[k], cast_max_m
        )
    for k in range(n_beams):
        if ranges[k] > range_max_m:
            ranges[k] = range_max_m
    hit = np.full(n, HIT_NONE, np.int64)
    cast_bodies(ox, oy, angle, owner, ranges, hit, pose, kind, off, hx, hy, rad, present)
    beams = ranges[:n_beams].copy()
    if u_prop.size or gauss_m.size:
        for k in range(n_beams):
            b = beams[k]
            if b < range_max_m:
                noisy = b
                if u_prop.size:
                    noisy += b * noise_prop * u_prop[k]
                if gauss_m.size:
                    noisy += gauss_m[k]
                if noisy < 0.0:
                    noisy = 0.0
                if noisy > range_max_m:
                    noisy = range_max_m
                beams[k] = noisy
    return beams, hit[n_beams:].copy(), dist, bearing, heading


def observe(
    grid: Grid,
    sensors: NDArray[np.int64],
    target: int,
    fiducial_id: int,
    bodies: BodyArrays,
    laser: LaserParams,
    fiducial: FiducialParams,
    rng_laser: np.random.Generator,
    rng_fiducial: np.random.Generator,
) -> tuple[NDArray[np.float64], list[tuple[int, float, float, float] | None]]:
    """Laser scans and fiducial detections of the bodies with indices ``sensors``, in one ray pass.

    Returns ``ranges float64[len(sensors), samples]`` and, per sensor, ``(id, range_m, bearing_rad,
    heading_rad)`` of the target (body ``target``; -1: no target) if seen, else None; ``id`` is
    ``fiducial_id`` when the true range is below ``range_max_id_m``, else -1. Each sensor ignores its own
    body. Every beam and every sensor's ray towards the target go through one :func:`sense_kernel`
    call. Randomness (noise only) from the two generators.
    """
    n_rob = int(sensors.size)
    samples = laser.samples
    if n_rob == 0:
        return np.zeros((0, samples), np.float64), []
    rel = _beam_angles(laser.angle_min_rad, laser.angle_increment_rad, samples)
    n_beams = n_rob * samples
    none = np.zeros(0, np.float64)
    # the noise in the order it was always drawn (angles, then proportional, then Gaussian range noise)
    u_angle = rng_laser.uniform(-1.0, 1.0, n_beams) if laser.noise_angle > 0.0 else none
    u_prop = rng_laser.uniform(-1.0, 1.0, n_beams) if laser.noise_prop > 0.0 else none
    gauss = rng_laser.normal(0.0, laser.noise_std_m, n_beams) if laser.noise_std_m > 0.0 else none
    cast_max = max(laser.range_max_m, fiducial.range_max_m) if target >= 0 else laser.range_max_m
    beams, target_hit, dist, bearing, heading = sense_kernel(
        *ray_grid(grid),
        *bodies.as_tuple(),
        sensors,
        rel,
        target,
        laser.angle_increment_rad * laser.noise_angle * 0.5,
        u_angle,
        float(cast_max),
        float(laser.range_max_m),
        float(laser.noise_prop),
        u_prop,
        gauss,
    )
    readings: list[tuple[int, float, float, float] | None] = [None] * n_rob
    if target >= 0:
        half_fov = 0.5 * fiducial.fov_rad + 1e-12
        hits = target_hit.tolist()
        for k, (r, b, h) in enumerate(zip(dist.tolist(), bearing.tolist(), heading.tolist(), strict=True)):
            if r <= fiducial.range_max_m and abs(b) <= half_fov and hits[k] == target:
                readings[k] = _reading(
                    fiducial_id if r < fiducial.range_max_id_m else -1, r, b, h, fiducial, rng_fiducial
                )
    return beams.reshape(n_rob, samples), readings


@functools.lru_cache(maxsize=8)
def _beam_angles(angle_min_rad: float, angle_increment_rad: float, samples: int) -> NDArray[np.float64]:
    """The beams' angles from the heading (made once per laser geometry; read-only)."""
    rel = angle_min_rad + angle_increment_rad * np.arange(samples, dtype=np.float64)
    rel.setflags(write=False)
    return rel


def _reading(
    fid: int, r: float, b: float, h: float, params: FiducialParams, rng: np.random.Generator
) -> tuple[int, float, float, float]:
    if params.noise_range_m > 0.0:
        r = max(0.0, r + float(rng.normal(0.0, params.noise_range_m)))
    if params.noise_bearing_rad > 0.0:
        b = float(wrap_angle_rad(b + float(rng.normal(0.0, params.noise_bearing_rad))))
    if params.noise_heading_rad > 0.0:
        h = float(wrap_angle_rad(h + float(rng.normal(0.0, params.noise_heading_rad))))
    return fid, r, b, h


def sees(
    grid: Grid,
    observers: NDArray[np.int64],
    targets: NDArray[np.int64],
    bodies: BodyArrays,
    range_max_m: float,
    fov_rad: float,
) -> NDArray[np.bool_]:
    """Whether body ``observers[k]`` sees body ``targets[k]``, by Stage's fiducial rule: the centres at most
    ``range_max_m`` apart, the bearing within ``fov/2`` of the observer's heading, and the ray from the
    observer towards the other's centre meeting it before any wall or other body. One ray per pair."""
    pose = bodies.pose
    dx = pose[targets, 0] - pose[observers, 0]
    dy = pose[targets, 1] - pose[observers, 1]
    world_bearing = pm.atan2_array(dy, dx)
    bearing = wrap_angle_rad(world_bearing - pose[observers, 2])
    cand = (np.hypot(dx, dy) <= range_max_m) & (np.abs(bearing) <= 0.5 * fov_rad + 1e-12)
    seen = np.zeros(observers.size, dtype=bool)
    idx = np.flatnonzero(cand)
    if idx.size:
        ox = pose[observers[idx], 0]
        oy = pose[observers[idx], 1]
        ang = world_bearing[idx]
        ranges = cast_rays_unchecked(grid, ox, oy, ang, range_max_m)
        hit = _hit_bodies(bodies, ox, oy, ang, observers[idx].astype(np.int64), ranges)
        seen[idx] = hit == targets[idx]
    return seen
