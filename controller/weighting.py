"""Steps 2 and 3 of the brain: reweighting, paper section 2.2.2.

Case 1, negative information (Figure 5a). The sensor's visibility area S is a circular sector centred on
the robot, from theta - F/2 to theta + F/2, of radius the sensor range. A particle inside S whose line
to the robot meets no obstacle cannot be the target (it was not detected), so its weight becomes zero.
A :class:`Footprint` is that area with its occlusion, stored as a polar range profile: a fan of beams
(start angle, increment, range per beam, relative to the heading). A point is seen when it lies within
the field of view and the range, and nearer than the beam range at its bearing, interpolated linearly
between the two beams either side, plus a small margin (``BrainParams.footprint_margin_m``, 5 cm).
Interpolation and margin matter because particles stop *on* wall faces (section 2.2.1): the range to a
flat wall is convex in the bearing, so the interpolated range over-reaches a little and a particle on
the wall is seen; across a room's concave corner the chord cuts the corner by a centimetre or so at a
degree's spacing, which the margin absorbs. (Taking the shorter of the two beams instead, the cautious
choice, leaves every particle that hugs a wall alive for ever, and a map is then never cleared.)

- Own footprint (:func:`own_footprint`): the profile *is* the laser scan, which also sees other robots
  and the target itself; where the target sensor's field of view is wider than the laser's (the paper's
  B1 narrows the laser to 120 degrees), the missing bearings are ray cast on the map.
- A teammate's footprint (:func:`teammate_footprints`): rebuilt from its shared pose by casting
  ``BrainParams.teammate_rays`` rays over its field of view on the map (the brain's step 2), each stopped
  at the first robot body it meets (``bodies_xy``: this robot and the other teammates, discs of
  ``BrainParams.body_radius_m``). The teammate's real sensor stops there, and a target standing behind
  a robot is not seen by it: cast on the map alone, the footprint would run through the body and wipe
  out the true hypothesis behind it, a false "map cleared".

Case 2, positive information (Figure 5b): the target was detected, by this robot or a teammate, and the
particles are reweighted by factored sampling (Isard & Blake) with a Gaussian around the measured
target position (:func:`observation_log_likelihood`); an own detection also measures the target's heading.
While there is a detection this tick only case 2 applies: the footprint then contains the target, and
zeroing particles next to it would fight the Gaussian (the paper lists the two cases as alternatives).

Weights are handled as log-weights (``-inf`` for an eliminated particle) so that a sharp Gaussian far
from the cloud degrades to "all equally unlikely" rather than underflowing to zero.

The footprint test is one compiled pass over the points (:func:`footprint_hits`, numba): per point and
footprint a squared-distance test, and only for a point in range its bearing and beam lookup.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np
from numpy.typing import NDArray

from fleet import portable_math as pm
from fleet.grid import Grid, cast_ray_m, cast_rays_unchecked, fold_angle_rad, ray_grid, wrap_angle_rad


@dataclass(frozen=True)
class Footprint:
    """The unoccluded sensor area of one robot this tick (section 2.2.2 case 1), as a range profile.

    Beam k points at ``theta_rad + angle_min_rad + k * angle_increment_rad`` (map frame) and sees up to
    ``ranges_m[k]``; the sensor itself sees within ``half_fov_rad`` of the heading and ``range_m``.
    """

    x_m: float
    y_m: float
    theta_rad: float
    half_fov_rad: float
    range_m: float
    angle_min_rad: float
    angle_increment_rad: float
    ranges_m: NDArray[np.float64]


def _clean_ranges(ranges_m: NDArray[np.floating], range_max_m: float) -> NDArray[np.float64]:
    r = np.asarray(ranges_m, dtype=np.float64)
    # a miss reads range_max (or inf); NaN means no reading: treat as seeing nothing
    return np.where(np.isnan(r), 0.0, np.minimum(r, range_max_m))


def own_footprint(
    grid: Grid,
    x_m: float,
    y_m: float,
    theta_rad: float,
    angle_min_rad: float,
    angle_increment_rad: float,
    ranges_m: NDArray[np.floating],
    range_max_m: float,
    fov_rad: float,
    sensor_range_m: float,
) -> Footprint:
    """This robot's footprint from its own laser scan, extended by map ray casts outside the scan's span.

    The scan is in the robot frame (beam 0 at ``angle_min_rad`` from the heading). Bearings of the target
    sensor's field of view that the scan does not cover are ray cast on ``grid`` at the scan's spacing.
    """
    ranges = _clean_ranges(ranges_m, range_max_m)
    n = ranges.size
    inc = float(angle_increment_rad)
    half = 0.5 * float(fov_rad)
    if n >= 2 and inc > 0:
        k_lo = int(np.floor((-half - angle_min_rad) / inc + 1e-9))
        k_hi = int(np.ceil((half - angle_min_rad) / inc - 1e-9))
    else:
        k_lo, k_hi = 0, max(n - 1, 0)
    if k_lo < 0 or k_hi > n - 1:
        ks = np.arange(min(k_lo, 0), max(k_hi, n - 1) + 1)
        outside = (ks < 0) | (ks > n - 1)
        full = np.empty(ks.size, dtype=np.float64)
        full[~outside] = ranges
        angles = theta_rad + angle_min_rad + ks[outside] * inc
        full[outside] = cast_rays_unchecked(grid, x_m, y_m, angles, min(sensor_range_m, range_max_m))
        ranges = full
        angle_min_rad = angle_min_rad + ks[0] * inc
    return Footprint(
        x_m=float(x_m),
        y_m=float(y_m),
        theta_rad=float(theta_rad),
        half_fov_rad=half,
        range_m=float(sensor_range_m),
        angle_min_rad=float(angle_min_rad),
        angle_increment_rad=inc,
        ranges_m=ranges,
    )


def teammate_footprints(
    grid: Grid,
    poses: list[tuple[float, float, float, float, float]],
    rays: int,
    bodies_xy: NDArray[np.float64] | None = None,
    body_radius_m: float = 0.0,
) -> list[Footprint]:
    """Teammates' footprints from their shared poses (x, y, theta, fov, range), in one compiled call.

    Each is ``rays`` rays cast on the map across the teammate's field of view, from ``-fov/2`` to
    ``+fov/2`` of its heading.

    ``bodies_xy`` (k, 2), optional: robots known to stand in the way (this robot and the teammates, from
    their shared poses), discs of ``body_radius_m``; a ray stops at the first it meets, as the
    teammate's real sensor stops at that body. Without them a footprint cast on the map alone runs
    through a robot and "sees" empty the spot behind it, where the target may hide.
    """
    if not poses:
        return []
    m = len(poses)
    pose = np.array(poses, dtype=np.float64).reshape(m, 5)  # x, y, theta, fov, range
    shade = bodies_xy is not None and body_radius_m > 0.0
    discs = np.ascontiguousarray(bodies_xy if shade else np.zeros((0, 2)), dtype=np.float64).reshape(-1, 2)
    ranges = np.empty((m, rays), dtype=np.float64)
    teammate_fans(
        *ray_grid(grid),
        pose,
        int(rays),
        discs,
        float(body_radius_m) * float(body_radius_m),
        ranges,
    )
    return [
        Footprint(
            x_m=float(x),
            y_m=float(y),
            theta_rad=float(theta),
            half_fov_rad=0.5 * float(fov),
            range_m=float(r),
            angle_min_rad=-0.5 * float(fov),
            angle_increment_rad=float(fov) / (rays - 1),
            ranges_m=ranges[i],
        )
        for i, (x, y, theta, fov, r) in enumerate(poses)
    ]


def seen_by_any(
    footprints: list[Footprint], x_m: NDArray[np.float64], y_m: NDArray[np.float64], margin_m: float = 0.05
) -> NDArray[np.bool_]:
    """True where a point lies inside any of the footprints: in the field of view, in range, before the beams.

    "Nearer" means nearer than the interpolated beam plus ``margin_m`` (module docstring). One compiled
    pass over the points (:func:`footprint_hits`); a point out of a footprint's range
    costs one squared-distance test.
    """
    x = np.ascontiguousarray(x_m, dtype=np.float64).reshape(-1)
    y = np.ascontiguousarray(y_m, dtype=np.float64).reshape(-1)
    if not footprints:
        return np.zeros(x.shape, dtype=bool)
    k = len(footprints)
    nb = np.array([fp.ranges_m.size for fp in footprints], dtype=np.int64)
    ranges = np.zeros((k, max(int(nb.max()), 1)), dtype=np.float64)
    for i, fp in enumerate(footprints):
        ranges[i, : nb[i]] = fp.ranges_m
    params = np.array(
        [
            (
                fp.x_m,
                fp.y_m,
                fp.theta_rad,
                fp.half_fov_rad,
                fp.range_m,
                fp.angle_min_rad,
                fp.angle_increment_rad,
            )
            for fp in footprints
        ],
        dtype=np.float64,
    )
    out = footprint_hits(x, y, params, ranges, nb, float(margin_m))
    return out.reshape(np.shape(x_m))


def detection_xy(
    x_m: float, y_m: float, theta_rad: float, range_m: float, bearing_rad: float
) -> tuple[float, float]:
    """Map-frame position of a detection at ``range_m`` and ``bearing_rad`` (robot frame) from the pose."""
    a = theta_rad + bearing_rad
    s, c = pm.sincos(float(a))
    return x_m + range_m * c, y_m + range_m * s


def observation_log_likelihood(
    particles: NDArray[np.float64],
    target_xy: tuple[float, float],
    noise_m: float,
    target_heading_rad: float | None = None,
    heading_noise_rad: float = 1.0,
) -> NDArray[np.float64]:
    """log p(z | x) up to a constant: the positive-information Gaussian of section 2.2.2, case 2.

    Isotropic in position with standard deviation ``noise_m``; with a measured heading also a Gaussian in
    the wrapped heading difference.
    """
    dx = particles[:, 0] - target_xy[0]
    dy = particles[:, 1] - target_xy[1]
    out = -0.5 * (dx * dx + dy * dy) / (noise_m * noise_m)
    if target_heading_rad is not None:
        out += heading_log_likelihood(particles, target_heading_rad, heading_noise_rad)
    return out


def heading_log_likelihood(
    particles: NDArray[np.float64], target_heading_rad: float, heading_noise_rad: float
) -> NDArray[np.float64]:
    """The heading part of :func:`observation_log_likelihood`: a Gaussian in the wrapped difference."""
    dth = wrap_angle_rad(particles[:, 2] - target_heading_rad)
    return -0.5 * dth * dth / (heading_noise_rad * heading_noise_rad)


# --------------------------------------------------------------------------------------------------
# The compiled loops of teammate_footprints and seen_by_any


@numba.njit(cache=True)
def _shaded_m(
    x_m: float,
    y_m: float,
    c: float,
    s: float,
    range_m: float,
    discs_xy: NDArray[np.float64],
    radius2_m2: float,
) -> float:
    """One ray's range, from (x_m, y_m) along (c, s), stopped where it enters the first disc of squared
    radius ``radius2_m2`` that does not hold its origin (at ``along - sqrt(r^2 - across^2)``, never
    below 0)."""
    first = math.inf
    for j in range(discs_xy.shape[0]):
        wx = discs_xy[j, 0] - x_m
        wy = discs_xy[j, 1] - y_m
        along = wx * c + wy * s
        w2 = wx * wx + wy * wy
        across2 = w2 - along * along
        if w2 > radius2_m2 and along > 0.0 and across2 < radius2_m2:
            gap = radius2_m2 - across2
            entry = along - math.sqrt(gap if gap > 0.0 else 0.0)
            if entry < first:
                first = entry
    if first < 0.0:
        first = 0.0
    return first if first < range_m else range_m


@numba.njit(cache=True)
def teammate_fans(
    flat: NDArray[np.bool_],
    rows: int,
    cols: int,
    cell_m: float,
    origin_x_m: float,
    origin_y_m: float,
    pose: NDArray[np.float64],
    rays: int,
    discs_xy: NDArray[np.float64],
    radius2_m2: float,
    out: NDArray[np.float64],
) -> None:
    """:func:`teammate_footprints`' ranges: ``out[f, k]`` for fan f (``pose[f]`` = x, y, theta, fov,
    range) and ray k at ``theta - fov/2 + k * fov/(rays - 1)``, cast on the grid (``flat`` is its
    ``_padded_flat``) to the longest fan's range, clipped to the fan's own, then stopped at the discs
    (none: no shading)."""
    reach_m = 0.0
    for f in range(pose.shape[0]):
        if pose[f, 4] > reach_m:
            reach_m = pose[f, 4]
    for f in range(pose.shape[0]):
        x = pose[f, 0]
        y = pose[f, 1]
        fov = pose[f, 3]
        inc = fov / (rays - 1)
        lo = -0.5 * fov
        for k in range(rays):
            a = pose[f, 2] + (lo + inc * k)
            d = cast_ray_m(flat, rows, cols, cell_m, origin_x_m, origin_y_m, x, y, a, reach_m)
            if pose[f, 4] < d:
                d = pose[f, 4]
            if discs_xy.shape[0]:
                s, c = pm.sincos(a)
                d = _shaded_m(x, y, c, s, d, discs_xy, radius2_m2)
            out[f, k] = d


@numba.njit(cache=True)
def footprint_hits(
    point_x_m: NDArray[np.float64],
    point_y_m: NDArray[np.float64],
    footprints: NDArray[np.float64],
    beam_ranges_m: NDArray[np.float64],
    beam_count: NDArray[np.int64],
    margin_m: float,
) -> NDArray[np.bool_]:
    """True for each point inside any footprint k (see :class:`Footprint`), one row per footprint.

    Footprint k, ``footprints[k]``: origin x, origin y, heading, half field of view, range, the beam
    fan's first bearing (relative to the heading) and its step; its ranges are ``beam_ranges_m[k,
    :beam_count[k]]``. A point is inside when within the range and the field of view and nearer than
    the beam range at its bearing (linearly interpolated between the two beams either side) plus
    ``margin_m``.
    """
    n = point_x_m.size
    n_fp = footprints.shape[0]
    out = np.zeros(n, np.bool_)
    for i in range(n):
        for k in range(n_fp):
            dx = point_x_m[i] - footprints[k, 0]
            dy = point_y_m[i] - footprints[k, 1]
            d2 = dx * dx + dy * dy
            reach = footprints[k, 4]
            if d2 > reach * reach:
                continue
            rel = fold_angle_rad(pm.atan2(dy, dx) - footprints[k, 2])
            if abs(rel) > footprints[k, 3]:
                continue
            nb = beam_count[k]
            step = footprints[k, 6]
            f = (rel - footprints[k, 5]) / step if step > 0.0 else 0.0
            if f <= 0.0:
                beam = beam_ranges_m[k, 0]
            elif f >= nb - 1:
                beam = beam_ranges_m[k, nb - 1]
            else:
                i0 = int(f)
                t = f - i0
                beam = (1.0 - t) * beam_ranges_m[k, i0] + t * beam_ranges_m[k, i0 + 1]
            if math.sqrt(d2) < beam + margin_m:
                out[i] = True
                break
    return out
