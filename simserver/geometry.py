"""Exact body geometry for the simulator: footprints against the native map, against each other, and
against laser beams; and the collision-safe motion of every body over one tick.

The walls themselves are fleet.grid's business (``cast_rays`` for beams, ``distance_transform_m`` for
clearance); this module adds the bodies, which Stage's ray tracer also sees (paper section 5: Stage's
Pioneer-3DX and SICK LMS-200; the beams of one robot hit the others and the target).

Bodies are held as parallel arrays, one entry per body (searchers first, the target last):

- ``pose[N, 3]``: ``x_m, y_m, theta_rad`` of the centre of rotation;
- ``kind[N]``: ``RECT`` (a Pioneer: an oriented rectangle) or ``DISC`` (the target);
- ``off[N]``: the footprint's centre lies ``off`` metres ahead of the pose along the heading;
- ``hx[N], hy[N]``: half length and half width (a disc: its radius in both);
- ``rad[N]``: circumscribed radius about the pose (no point of the footprint is farther).

Footprint against the map, exactly: a footprint and a blocked cell (a closed square; outside the grid
counts as blocked) collide when they are closer than ``GAP_M`` (1 nm; touching counts), decided by the
separating-axis test over the four axes of rectangle and square (a disc: distance to the square's
nearest point). Only the cells under the footprint's bounding box are visited, and only near walls: the
distance transform of the native map gives, for any point, a lower bound on its distance to the nearest
blocked square (``edt - cell * sqrt 2``), and a footprint whose circumscribed circle clears that bound is
free. Footprints against each other: separating axes for two rectangles, nearest point for a rectangle
and a disc. Beams against footprints: the slab test in the rectangle's frame, the quadratic for a disc.

Motion without tunnelling (:func:`move_bodies`): over a tick a body follows the arc of constant
``(v, w)``; no point of it moves farther than ``D = |v| dt + |w| dt rad``. If the clearance bound at the
start exceeds ``rad + D`` against the walls and every other body, the whole arc is free. Otherwise the
arc is sampled so that no point moves more than a quarter cell between samples (a wall one pixel thin
cannot be skipped, whatever the speed or dt), each sample tested exactly; at the first colliding sample
the contact is bracketed and bisected (24 halvings), and the body stops at the last free fraction of the
arc: at contact, never inside.
Bodies move one after another in a fixed order against the others' current poses, so two bodies never
overlap and the result is deterministic.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numpy.typing import NDArray

from fleet import portable_math as pm
from fleet.grid import cell_center_m, cell_index

RECT = 0
DISC = 1
GAP_M = 1e-9  # bodies closer than this count as colliding: a stopped body keeps at least this gap
HIT_NONE = -1
HIT_WALL = -2
_BISECTIONS = 24


@numba.njit(cache=True, inline="always")
def _is_wall(blocked, r, c):
    rows, cols = blocked.shape
    return r < 0 or r >= rows or c < 0 or c >= cols or blocked[r, c]


@numba.njit(cache=True)
def footprint_hits_grid(
    blocked, cell_m, origin_x_m, origin_y_m, kind, offset_m, half_length_m, half_width_m, x_m, y_m, theta_rad
):
    """True if the footprint at pose (x_m, y_m, theta_rad) overlaps a blocked cell (or leaves the grid)."""
    s, c = pm.sincos(theta_rad)
    cx = x_m + offset_m * c
    cy = y_m + offset_m * s
    h = 0.5 * cell_m
    if kind == DISC:
        ex = half_length_m
        ey = half_length_m
    else:
        ex = abs(c) * half_length_m + abs(s) * half_width_m
        ey = abs(s) * half_length_m + abs(c) * half_width_m
    c0 = cell_index(cx - ex, origin_x_m, cell_m)
    c1 = cell_index(cx + ex, origin_x_m, cell_m)
    r0 = cell_index(cy - ey, origin_y_m, cell_m)
    r1 = cell_index(cy + ey, origin_y_m, cell_m)
    proj_h = h * (abs(c) + abs(s))
    r2 = (half_length_m + GAP_M) * (half_length_m + GAP_M)
    for r in range(r0, r1 + 1):
        dy = cell_center_m(r, origin_y_m, cell_m) - cy
        if abs(dy) >= ey + h + GAP_M:
            continue
        for col in range(c0, c1 + 1):
            if not _is_wall(blocked, r, col):
                continue
            dx = cell_center_m(col, origin_x_m, cell_m) - cx
            if abs(dx) >= ex + h + GAP_M:
                continue
            if kind == DISC:
                qx = max(abs(dx) - h, 0.0)
                qy = max(abs(dy) - h, 0.0)
                if qx * qx + qy * qy < r2:
                    return True
                continue
            if abs(dx * c + dy * s) >= half_length_m + proj_h + GAP_M:
                continue
            if abs(-dx * s + dy * c) >= half_width_m + proj_h + GAP_M:
                continue
            return True
    return False


@numba.njit(cache=True)
def _rect_disc(rect_x_m, rect_y_m, cos_th, sin_th, half_length_m, half_width_m, disc_x_m, disc_y_m, radius_m):
    # disc centre in the rectangle's frame, then its distance to the nearest point of the rectangle
    px = disc_x_m - rect_x_m
    py = disc_y_m - rect_y_m
    lx = px * cos_th + py * sin_th
    ly = -px * sin_th + py * cos_th
    qx = max(abs(lx) - half_length_m, 0.0)
    qy = max(abs(ly) - half_width_m, 0.0)
    rr = radius_m + GAP_M
    return qx * qx + qy * qy < rr * rr


@numba.njit(cache=True)
def footprints_overlap(
    kind_a,
    offset_a_m,
    half_length_a_m,
    half_width_a_m,
    x_a_m,
    y_a_m,
    theta_a_rad,
    kind_b,
    offset_b_m,
    half_length_b_m,
    half_width_b_m,
    x_b_m,
    y_b_m,
    theta_b_rad,
):
    """True if two footprints are closer than GAP_M (separating axes for two rectangles)."""
    sa, ca = pm.sincos(theta_a_rad)
    sb, cb = pm.sincos(theta_b_rad)
    ax = x_a_m + offset_a_m * ca
    ay = y_a_m + offset_a_m * sa
    bx = x_b_m + offset_b_m * cb
    by = y_b_m + offset_b_m * sb
    if kind_a == DISC and kind_b == DISC:
        rr = half_length_a_m + half_length_b_m + GAP_M
        return (bx - ax) ** 2 + (by - ay) ** 2 < rr * rr
    if kind_a == DISC:
        return _rect_disc(bx, by, cb, sb, half_length_b_m, half_width_b_m, ax, ay, half_length_a_m)
    if kind_b == DISC:
        return _rect_disc(ax, ay, ca, sa, half_length_a_m, half_width_a_m, bx, by, half_length_b_m)
    dx = bx - ax
    dy = by - ay
    for k in range(4):
        if k == 0:
            nx, ny = ca, sa
        elif k == 1:
            nx, ny = -sa, ca
        elif k == 2:
            nx, ny = cb, sb
        else:
            nx, ny = -sb, cb
        ra = half_length_a_m * abs(ca * nx + sa * ny) + half_width_a_m * abs(-sa * nx + ca * ny)
        rb = half_length_b_m * abs(cb * nx + sb * ny) + half_width_b_m * abs(-sb * nx + cb * ny)
        if abs(dx * nx + dy * ny) >= ra + rb + GAP_M:
            return False
    return True


@numba.njit(cache=True)
def ray_footprint(
    ray_x_m, ray_y_m, dir_x, dir_y, kind, offset_m, half_length_m, half_width_m, x_m, y_m, theta_rad
):
    """Distance along the unit ray (ray_x_m, ray_y_m) + t (dir_x, dir_y), t >= 0, to the footprint; inf for a miss."""
    s, c = pm.sincos(theta_rad)
    rel_x = ray_x_m - (x_m + offset_m * c)
    rel_y = ray_y_m - (y_m + offset_m * s)
    if kind == DISC:
        b = rel_x * dir_x + rel_y * dir_y
        q = rel_x * rel_x + rel_y * rel_y - half_length_m * half_length_m
        disc = b * b - q
        if disc < 0.0:
            return math.inf
        root = math.sqrt(disc)
        if -b + root < 0.0:
            return math.inf
        return max(-b - root, 0.0)
    # slab test in the rectangle's frame
    lpx = rel_x * c + rel_y * s
    lpy = -rel_x * s + rel_y * c
    ldx = dir_x * c + dir_y * s
    ldy = -dir_x * s + dir_y * c
    tmin = -math.inf
    tmax = math.inf
    for k in range(2):
        if k == 0:
            p, d, h = lpx, ldx, half_length_m
        else:
            p, d, h = lpy, ldy, half_width_m
        if abs(d) < 1e-15:
            if abs(p) > h:
                return math.inf
        else:
            t1 = (-h - p) / d
            t2 = (h - p) / d
            if t1 > t2:
                t1, t2 = t2, t1
            tmin = max(tmin, t1)
            tmax = min(tmax, t2)
    if tmax < max(tmin, 0.0):
        return math.inf
    return max(tmin, 0.0)


@numba.njit(cache=True)
def cast_bodies(ox, oy, angle, owner, ranges, hit, pose, kind, off, hx, hy, rad, present):
    """Shorten each beam to the first body it meets before ``ranges[k]`` (in place; ``hit[k]`` = body).

    Beam k starts at (ox[k], oy[k]) with map-frame ``angle[k]`` and ignores body ``owner[k]`` (the sensor's
    own body; -1: none). Bodies with ``present`` False are ignored. Consecutive beams from one origin
    (a scan) share one list of the bodies their ranges can reach at all.
    """
    n_bodies = pose.shape[0]
    cand = np.empty(n_bodies, np.int64)
    n_cand = 0
    last_x = math.nan
    last_y = math.nan
    last_owner = -3
    reach = 0.0
    for k in range(ox.size):
        if ox[k] != last_x or oy[k] != last_y or owner[k] != last_owner or ranges[k] > reach:
            last_x = ox[k]
            last_y = oy[k]
            last_owner = owner[k]
            # the farthest beam of this scan bounds the reach of all of them
            reach = ranges[k]
            m = k + 1
            while m < ox.size and ox[m] == last_x and oy[m] == last_y and owner[m] == last_owner:
                reach = max(reach, ranges[m])
                m += 1
            n_cand = 0
            for j in range(n_bodies):
                if j == last_owner or not present[j]:
                    continue
                lim = reach + rad[j]
                if (pose[j, 0] - last_x) ** 2 + (pose[j, 1] - last_y) ** 2 <= lim * lim:
                    cand[n_cand] = j
                    n_cand += 1
        if n_cand == 0:
            continue
        dy, dx = pm.sincos(angle[k])
        best = ranges[k]
        for q in range(n_cand):
            j = cand[q]
            rel_x = pose[j, 0] - ox[k]
            rel_y = pose[j, 1] - oy[k]
            tc = rel_x * dx + rel_y * dy
            if tc + rad[j] < 0.0 or tc - rad[j] > best:
                continue
            perp2 = rel_x * rel_x + rel_y * rel_y - tc * tc
            if perp2 > rad[j] * rad[j]:
                continue
            t = ray_footprint(
                ray_x_m=ox[k],
                ray_y_m=oy[k],
                dir_x=dx,
                dir_y=dy,
                kind=kind[j],
                offset_m=off[j],
                half_length_m=hx[j],
                half_width_m=hy[j],
                x_m=pose[j, 0],
                y_m=pose[j, 1],
                theta_rad=pose[j, 2],
            )
            if t < best:
                best = t
                hit[k] = j
        ranges[k] = best


@numba.njit(cache=True, inline="always")
def _arc(x0, y0, th0, v, w, t):
    if abs(w) < 1e-12:
        s0, c0 = pm.sincos(th0)
        return x0 + v * t * c0, y0 + v * t * s0, th0
    th = th0 + w * t
    k = v / w
    s0, c0 = pm.sincos(th0)
    s1, c1 = pm.sincos(th)
    return x0 + k * (s1 - s0), y0 - k * (c1 - c0), th


@numba.njit(cache=True)
def clearance_lb_at(clear_lb_m, cell_m, origin_x_m, origin_y_m, x_m, y_m):
    """Lower bound on the distance from (x_m, y_m) to the nearest blocked square (0 outside the grid)."""
    rows, cols = clear_lb_m.shape
    c = cell_index(x_m, origin_x_m, cell_m)
    r = cell_index(y_m, origin_y_m, cell_m)
    if r < 0 or r >= rows or c < 0 or c >= cols:
        return 0.0
    return clear_lb_m[r, c]


@numba.njit(cache=True)
def _collides(
    i, x_m, y_m, theta_rad, blocked, clear_lb_m, cell_m, origin_x_m, origin_y_m,
    pose, kind, off, hx, hy, rad, present, reach,
):  # fmt: skip
    """Obstacle hit by body i at pose (x_m, y_m, theta_rad): HIT_WALL, another body's index, or HIT_NONE.

    Bodies j with ``reach[j]`` False are not tested (too far to touch over this tick)."""
    near_wall = clearance_lb_at(clear_lb_m, cell_m, origin_x_m, origin_y_m, x_m, y_m) <= rad[i]
    if near_wall and footprint_hits_grid(
        blocked=blocked,
        cell_m=cell_m,
        origin_x_m=origin_x_m,
        origin_y_m=origin_y_m,
        kind=kind[i],
        offset_m=off[i],
        half_length_m=hx[i],
        half_width_m=hy[i],
        x_m=x_m,
        y_m=y_m,
        theta_rad=theta_rad,
    ):
        return HIT_WALL
    for j in range(pose.shape[0]):
        if j == i or not present[j] or not reach[j]:
            continue
        if (pose[j, 0] - x_m) ** 2 + (pose[j, 1] - y_m) ** 2 >= (rad[i] + rad[j]) ** 2:
            continue
        if footprints_overlap(
            kind_a=kind[i],
            offset_a_m=off[i],
            half_length_a_m=hx[i],
            half_width_a_m=hy[i],
            x_a_m=x_m,
            y_a_m=y_m,
            theta_a_rad=theta_rad,
            kind_b=kind[j],
            offset_b_m=off[j],
            half_length_b_m=hx[j],
            half_width_b_m=hy[j],
            x_b_m=pose[j, 0],
            y_b_m=pose[j, 1],
            theta_b_rad=pose[j, 2],
        ):
            return j
    return HIT_NONE


@numba.njit(cache=True)
def bound_velocities(cmd, vel, vw_max, dvw_max):
    """Stage's velocity_bounds, then its acceleration_bounds, in place: ``cmd[i, k]`` clipped to
    ``+-vw_max[k]``, then ``vel[i, k]`` moved towards it by at most ``dvw_max[k]`` (numpy's
    maximum/minimum rule for each clip: the first value when they are equal)."""
    for i in range(cmd.shape[0]):
        for k in range(2):
            c = cmd[i, k]
            lo = -vw_max[k]
            c = c if c >= lo else lo
            c = c if c <= vw_max[k] else vw_max[k]
            cmd[i, k] = c
            d = c - vel[i, k]
            lo = -dvw_max[k]
            d = d if d >= lo else lo
            d = d if d <= dvw_max[k] else dvw_max[k]
            vel[i, k] += d


@numba.njit(cache=True)
def move_bodies(walls, bodies, v, w, dt_s):
    """Move every present body along its arc (v[i], w[i]) for dt_s, in index order, stopping at contact.

    ``walls`` is the tuple ``(blocked, clear_lb_m, cell_m, origin_x_m, origin_y_m)`` (the native map, its
    :func:`clearance_lower_bound` and the grid's geometry), ``bodies`` the tuple ``(pose, kind, off, hx,
    hy, rad, present)`` (``simserver.sensors.BodyArrays.as_tuple``). ``pose`` is updated in place.
    Returns ``(hit, fraction)``: per body the obstacle that stopped it (HIT_WALL, a body index, or
    HIT_NONE) and the fraction of the arc travelled (1.0 when free).
    """
    _blocked, clear_lb_m, cell_m, origin_x_m, origin_y_m = walls
    pose, _kind, _off, _hx, _hy, rad, present = bodies
    n = pose.shape[0]
    hit = np.full(n, HIT_NONE, np.int64)
    frac = np.ones(n, np.float64)
    reach = np.zeros(n, np.bool_)
    step_m = 0.25 * cell_m
    for i in range(n):
        if not present[i] or (v[i] == 0.0 and w[i] == 0.0):
            continue
        x0 = pose[i, 0]
        y0 = pose[i, 1]
        th0 = pose[i, 2]
        reach_m = abs(v[i]) * dt_s + abs(w[i]) * dt_s * rad[i]
        # which other bodies could the swept footprint touch at all?
        any_near = False
        for j in range(n):
            reach[j] = False
            if j == i or not present[j]:
                continue
            lim = rad[i] + rad[j] + reach_m
            if (pose[j, 0] - x0) ** 2 + (pose[j, 1] - y0) ** 2 < lim * lim:
                reach[j] = True
                any_near = True
        near_wall = clearance_lb_at(clear_lb_m, cell_m, origin_x_m, origin_y_m, x0, y0) <= rad[i] + reach_m
        if not near_wall and not any_near:
            x1, y1, th1 = _arc(x0, y0, th0, v[i], w[i], dt_s)
            pose[i, 0] = x1
            pose[i, 1] = y1
            pose[i, 2] = th1
            continue
        n_steps = max(1, math.ceil(reach_m / step_m))
        s_free = 0.0
        s_hit = -1.0
        who = HIT_NONE
        for k in range(1, n_steps + 1):
            s = k / n_steps
            x, y, th = _arc(x0, y0, th0, v[i], w[i], s * dt_s)
            who = _collides(i, x, y, th, *walls, *bodies, reach)
            if who != HIT_NONE:
                s_hit = s
                break
            s_free = s
        if s_hit > 0.0:
            lo = s_free
            hi = s_hit
            for _ in range(_BISECTIONS):
                mid = 0.5 * (lo + hi)
                x, y, th = _arc(x0, y0, th0, v[i], w[i], mid * dt_s)
                h = _collides(i, x, y, th, *walls, *bodies, reach)
                if h == HIT_NONE:
                    lo = mid
                else:
                    hi = mid
                    who = h
            s_free = lo
            hit[i] = who
            frac[i] = s_free
        x1, y1, th1 = _arc(x0, y0, th0, v[i], w[i], s_free * dt_s)
        pose[i, 0] = x1
        pose[i, 1] = y1
        pose[i, 2] = th1
    return hit, frac


def clearance_lower_bound(edt_m: NDArray[np.float64], cell_m: float) -> NDArray[np.float64]:
    """From fleet.grid.distance_transform_m (centre to nearest blocked centre): a lower bound, valid for
    every point of a cell, on the distance to the nearest blocked square. The point is at most half a
    diagonal from its cell's centre and the square's nearest point half a diagonal from its own."""
    return np.ascontiguousarray(np.maximum(edt_m - cell_m * math.sqrt(2.0), 0.0))
