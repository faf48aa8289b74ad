"""Step 7 of the brain: the local planner, VFH+ as Player's ``vfh`` driver runs it (paper section 3.2).

The paper steers with "the well-known VFH implementation that is provided with the Player robot server"
(Ulrich & Borenstein's VFH+): the potential field gives a direction, VFH+ turns it into wheel commands
that avoid what the laser sees. :class:`VFHPlanner` follows Player's ``vfh_algorithm.cc`` step by step,
in Player's own frame: angles in degrees, 0 = right, 90 = straight ahead, 180 = left, and a laser
profile of 361 half-degree bins over the front half-plane.

1. Cells. A square window of ``vfh_window_diameter`` cells of ``vfh_cell_size_m`` (61 x 0.1 m) around
   the robot; only its front half is used (the laser sees nothing behind). A cell is an obstacle when it
   lies at or beyond the laser range in its direction (``dist + cell/2 > range``); its magnitude is
   ``(a - d)^4 / 1e8`` with d in mm and a the window's radius (Player hard-codes a = 3000 mm, the
   radius of the default window). If an obstacle cell lies within the robot radius plus the safety
   distance, the robot is told to stop at once and turn on the spot: nothing moves it towards an
   obstacle inside the safety distance.
2. Primary polar histogram: each obstacle cell adds its magnitude to every 5-degree sector overlapped by
   the cell enlarged by the angle ``asin((robot radius + safety) / d)``.
3. Binary histogram with hysteresis: blocked above the obstacle cutoff, free below the free-space
   cutoff, unchanged in between (both 2e6 by default).
4. Masked histogram (the "+" of VFH+): the robot's dynamics. Its minimum turning radius at the current
   speed (speed over the maximum turn rate) puts a blocked circle on each side; obstacle cells inside
   them limit how far right (phi_right) and left (phi_left) the robot can still head. Everything outside
   [phi_right, phi_left], the whole rear half-plane included, is blocked.
5. Direction: if the front half is all free, head for the goal. Otherwise every opening (run of free
   sectors) of at least 10 degrees gives candidates: a narrow one (< 80 degrees) its centre; a wide one
   its centre, 40 degrees in from each border, and the goal direction if it lies between those two.
   The candidate with the least ``5 |goal - c| + 3 |previous - c|`` wins; none: stop and turn on the spot.
6. Speed: up by ``max_acceleration * dt`` a tick, to the candidate's speed limit; down instead when the
   goal lies inside a blocked turning circle (it cannot be reached at this speed). Turn rate: full right
   for directions in (270, 360), full left in (180, 270), else ``(picked - 90) / 75`` of the maximum.

Deviations, all deliberate and small: Player turns on the spot always to the left; here it turns towards
the direction it last picked (the opening it was turning into), else towards the goal, else the way it
turned last (turning towards the goal instead makes a robot facing a wall with the goal straight ahead
swing left and right for ever between "no opening: spin" and "opening on the right: go"). Player reads the laser assuming exactly 180 degrees at its native spacing; here each
half-degree bin takes the nearest beam of whatever scan arrives (bins beyond the scan's span take its edge
beam), and a beam at the scan's maximum range counts as no return. Player's ``6.28`` for 2 pi in its
angle table is 2 pi here. The goal is the point ``lookahead`` metres along the force direction (the paper:
"we apply the normalized total force to the robot to find its next target position"); since that goal
moves with the robot, the driver's "within twice distance_epsilon of the goal: half speed" hack and its
stop-at-goal case are left out (they would halve the speed for ever).

Steps 1, 2 and the limits of step 4 run in one compiled pass over the window's cells
(:func:`vfh_histogram`, numba), each cell adding to the few sectors it overlaps rather than a dense
(cells x sectors) product.
"""

from __future__ import annotations

import functools
import math

import numba
import numpy as np
from numpy.typing import NDArray

from controller.params import BrainParams
from fleet import portable_math as pm

N_BINS = 361  # Player's half-degree laser profile over the front half-plane


def scan_to_bins(
    angle_min_rad: float, angle_increment_rad: float, ranges_m: NDArray[np.floating], range_max_m: float
) -> NDArray[np.float64]:
    """Player's 361-bin laser profile: bin b looks at ``b/2 - 90`` degrees from ahead (left positive).

    Each bin takes the nearest beam (edge beams beyond the scan's span). Readings at or beyond the
    scan's maximum range, and non-finite ones, are "no return": ``inf``.
    """
    r = np.asarray(ranges_m, dtype=np.float64)
    out = r[_bin_beams(float(angle_min_rad), float(angle_increment_rad), r.size)]
    return np.where(np.isfinite(out) & (out < range_max_m), out, np.inf)


@functools.lru_cache(maxsize=8)
def _bin_beams(angle_min_rad: float, angle_increment_rad: float, n: int) -> NDArray[np.int64]:
    """Index of the nearest beam for each of the 361 bins (cached per scan geometry)."""
    rel = np.radians(np.arange(N_BINS) * 0.5 - 90.0)
    if n >= 2 and angle_increment_rad > 0:
        return np.clip(np.rint((rel - angle_min_rad) / angle_increment_rad).astype(np.int64), 0, n - 1)
    return np.zeros(N_BINS, dtype=np.int64)


def delta_angle(a1: float, a2: float) -> float:
    """Player's ``Delta_Angle``: a2 - a1 wrapped into [-180, 180] degrees."""
    diff = a2 - a1
    if diff > 180.0:
        diff -= 360.0
    elif diff < -180.0:
        diff += 360.0
    return diff


class VFHPlanner:
    """Player's VFH+ with its state (last binary histogram, last picked direction, last chosen speed)."""

    def __init__(self, params: BrainParams) -> None:
        self.params = params
        self.cell_m = params.vfh_cell_size_m
        self.sector_deg = int(params.vfh_sector_angle_deg)
        self.hist_size = 360 // self.sector_deg
        self.robot_radius_m = params.robot_radius_m
        self.max_speed_mps = params.max_speed_mps
        self.narrow_speed_mps = min(
            params.max_speed_mps, params.vfh_max_speed_narrow_opening_mps or params.max_speed_mps
        )
        self.wide_speed_mps = min(
            params.max_speed_mps, params.vfh_max_speed_wide_opening_mps or params.max_speed_mps
        )
        w = int(params.vfh_window_diameter)
        c = w // 2
        # front half of the window, Player's y in [0, ceil(w/2)): forward offset >= 0
        xs, ys = np.meshgrid(np.arange(w), np.arange((w + 1) // 2), indexing="xy")
        right = (xs - c).ravel() * self.cell_m
        fwd = (c - ys).ravel() * self.cell_m
        centre = (right == 0) & (fwd == 0)
        self._right_m = right[~centre]
        self._fwd_m = fwd[~centre]
        self._dist_m = np.hypot(self._right_m, self._fwd_m)
        # 0 right, 90 ahead, 180 left (numpy's arctan2 and power would differ by CPU in the last bit)
        self._dir_deg = np.degrees(pm.atan2_array(self._fwd_m, self._right_m))
        self._bin = np.rint(self._dir_deg * 2.0).astype(np.int64)
        a_mm = c * self.cell_m * 1000.0
        q = a_mm - self._dist_m * 1000.0
        self._base_mag = (q * q) * (q * q) / 1e8
        # Player: one table when the safety distance does not depend on speed, else 20
        self._n_tables = 1 if params.vfh_safety_dist_0ms_m == params.vfh_safety_dist_1ms_m else 20
        self._tables = [self._sector_table(self._table_speed(k)) for k in range(self._n_tables)]
        self._sector_angles = np.arange(self.hist_size) * self.sector_deg
        self._hist = np.zeros(self.hist_size)
        self._phi = np.array([0.0, 180.0])
        self.last_binary = np.ones(self.hist_size, dtype=bool)
        self.last_picked_deg = 90.0
        self.last_speed_mps = 0.0
        self.blocked_circle_radius_m = 0.0
        self._last_spin = 1.0

    # --- speed-dependent figures (Player: linear in speed between the 0 m/s and 1 m/s values)
    def _table_speed(self, k: int) -> float:
        return (k + 1) / self._n_tables * self.max_speed_mps

    def safety_dist_m(self, speed_mps: float) -> float:
        params = self.params
        return max(
            0.0,
            params.vfh_safety_dist_0ms_m
            + speed_mps * (params.vfh_safety_dist_1ms_m - params.vfh_safety_dist_0ms_m),
        )

    def max_turnrate_degps(self, speed_mps: float) -> float:
        params = self.params
        return max(
            0.0,
            params.vfh_max_turnrate_0ms_degps
            - speed_mps * (params.vfh_max_turnrate_0ms_degps - params.vfh_max_turnrate_1ms_degps),
        )

    def _cutoffs(self, speed_mps: float) -> tuple[float, float]:
        params = self.params
        low = params.vfh_free_space_cutoff_0ms - speed_mps * (
            params.vfh_free_space_cutoff_0ms - params.vfh_free_space_cutoff_1ms
        )
        high = params.vfh_obs_cutoff_0ms - speed_mps * (params.vfh_obs_cutoff_0ms - params.vfh_obs_cutoff_1ms)
        return low, high

    def min_turning_radius_m(self, speed_mps: float) -> float:
        turn = math.radians(self.max_turnrate_degps(speed_mps))
        if speed_mps <= 0:
            return 0.0
        if turn <= 0:
            return math.inf
        return speed_mps / turn * self.params.vfh_min_turn_radius_safety_factor

    def _sector_table(self, speed_mps: float) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        """Per cell, the sectors ``lo .. hi`` (modulo the histogram) that the enlarged cell overlaps.

        Player's Cell_Sector: sector i spans [i s, (i + 1) s] degrees and is counted when it meets the
        closed interval ``direction +- asin((robot radius + safety) / d)``. Cells within that radius get
        no sector (``lo > hi``), as the arcsin is undefined there in Player too.
        """
        r = self.robot_radius_m + self.safety_dist_m(speed_mps)
        enlarge = np.degrees(pm.asin_array(r / self._dist_m))  # NaN where r > d
        s = float(self.sector_deg)
        ok = np.isfinite(enlarge)
        lo = np.where(ok, np.ceil((self._dir_deg - enlarge) / s - 1.0 - 1e-9), 0).astype(np.int64)
        hi = np.where(ok, np.floor((self._dir_deg + enlarge) / s + 1e-9), -1).astype(np.int64)
        return lo, hi

    # --- one update
    def step(
        self,
        bins_m: NDArray[np.float64],
        desired_deg: float,
        goal_distance_m: float,
        goal_tolerance_m: float,
        current_speed_mps: float,
        dt_s: float,
    ) -> tuple[float, float]:
        """(linear m/s, angular rad/s) towards ``desired_deg`` (Player's frame) given the laser profile."""
        desired = desired_deg % 360.0
        speed = max(current_speed_mps, 0.0, self.last_speed_mps)
        r = self.robot_radius_m + self.safety_dist_m(speed)
        k = min(int(speed / self.max_speed_mps * self._n_tables), self._n_tables - 1)
        lo, hi = self._tables[k]
        hist = self._hist
        r_min = self.min_turning_radius_m(speed)
        bcr = r_min + self.robot_radius_m + self.safety_dist_m(speed)
        emergency = vfh_histogram(
            dist_m=self._dist_m,
            bin_idx=self._bin,
            base_mag=self._base_mag,
            sector_lo=lo,
            sector_hi=hi,
            right_m=self._right_m,
            fwd_m=self._fwd_m,
            dir_deg=self._dir_deg,
            bins_m=bins_m,
            half_cell_m=0.5 * self.cell_m,
            safety_m=r,
            r_min_m=r_min,
            blocked_radius_m=bcr,
            hist_size=self.hist_size,
            hist=hist,
            phi=self._phi,
        )
        if emergency:
            # something inside the safety distance: brake hard and turn on the spot
            picked = self.last_picked_deg
            max_speed_for_picked = 0.0
        else:
            low, high = self._cutoffs(speed)
            binary = np.where(hist > high, True, np.where(hist < low, False, self.last_binary))
            self.last_binary = binary
            # masked histogram (Player's Build_Masked_Polar_Histogram): free only between phi_right and
            # phi_left, through straight ahead; the whole rear half-plane is blocked
            self.blocked_circle_radius_m = bcr
            a = self._sector_angles
            masked = binary | ~((a >= self._phi[0]) & (a <= self._phi[1]))
            picked, max_speed_for_picked = self._select(masked, desired)
        self.last_picked_deg = picked

        # Player: on the first update, or after a long gap, a small step rather than a burst
        incr = 0.01 if dt_s > 0.3 or dt_s < 0 else self.params.vfh_max_acceleration_mps2 * dt_s
        if self._cant_turn_to_goal(desired, goal_distance_m, goal_tolerance_m):
            incr = -incr
        chosen = min(self.last_speed_mps + incr, max_speed_for_picked)
        max_turn = self.max_turnrate_degps(speed)
        if chosen <= 0:
            chosen = 0.0
            turn = self._spin_sign(picked, desired) * max_turn
        elif 270.0 < picked < 360.0:
            turn = -max_turn
        elif 180.0 < picked < 270.0:
            turn = max_turn
        else:
            turn = min(max((picked - 90.0) / 75.0 * max_turn, -max_turn), max_turn)  # np.clip's value
        self.last_speed_mps = chosen
        return chosen, math.radians(turn)

    def _spin_sign(self, picked: float, desired: float) -> float:
        """Which way to turn on the spot: towards the direction last picked (the opening the robot was
        turning into), else towards the goal, else the way it spun last time (Player: always left)."""
        half = 0.5 * self.sector_deg
        for a in (picked, desired):
            d = delta_angle(90.0, a)
            if abs(d) > half:
                self._last_spin = 1.0 if d > 0 else -1.0
                return self._last_spin
        return self._last_spin

    def _select(self, masked: NDArray[np.bool_], desired: float) -> tuple[float, float]:
        """Player's Select_Direction and Select_Candidate_Angle: (picked degrees, its speed limit)."""
        n = self.hist_size
        m = masked.tolist()  # Python bools: the scan below is a plain loop
        if not any(m[: n // 2]):
            return desired, self.max_speed_mps
        start = m.index(True)
        borders: list[tuple[int, int]] = []
        left = True
        first = 0
        for i in range(start, start + n + 1):
            blocked = m[i % n]
            if not blocked and left:
                first = (i % n) * self.sector_deg
                left = False
            if blocked and not left:
                second = ((i % n) - 1) * self.sector_deg
                if second < 0:
                    second += 360
                borders.append((first, second))
                left = True
        cands: list[tuple[float, float]] = []
        for first, second in borders:
            width = abs(delta_angle(first, second))
            if width < 10:
                continue
            centre = first + (second - first) / 2.0
            if width < 80:
                cands.append((centre, self.narrow_speed_mps))
                continue
            cands.append((centre, self.max_speed_mps))
            a1 = float((first + 40) % 360)
            a2 = float(second - 40 + (360 if second - 40 < 0 else 0))
            cands.append((a1, self.wide_speed_mps))
            cands.append((a2, self.wide_speed_mps))
            if delta_angle(desired, a1) < 0 and delta_angle(desired, a2) > 0:
                cands.append((desired, self.wide_speed_mps))
        if not cands:
            return self.last_picked_deg, 0.0
        u1, u2 = self.params.vfh_weight_desired_dir, self.params.vfh_weight_current_dir
        best = min(
            cands,
            key=lambda c: (
                u1 * abs(delta_angle(desired, c[0])) + u2 * abs(delta_angle(self.last_picked_deg, c[0]))
            ),
        )
        return best

    def _cant_turn_to_goal(self, desired: float, goal_distance_m: float, tolerance_m: float) -> bool:
        """Player's Cant_Turn_To_Goal: the goal lies inside a turning circle we are too fast for."""
        bcr = self.blocked_circle_radius_m
        sin_d, cos_d = pm.sincos(math.radians(desired))
        gx = goal_distance_m * cos_d
        gy = goal_distance_m * sin_d
        if math.hypot(gx - bcr, gy) + tolerance_m < bcr:
            return True
        return math.hypot(-gx - bcr, gy) + tolerance_m < bcr


# --------------------------------------------------------------------------------------------------
# The compiled loop of VFHPlanner.step


@numba.njit(cache=True)
def vfh_histogram(
    dist_m: NDArray[np.float64],
    bin_idx: NDArray[np.int64],
    base_mag: NDArray[np.float64],
    sector_lo: NDArray[np.int64],
    sector_hi: NDArray[np.int64],
    right_m: NDArray[np.float64],
    fwd_m: NDArray[np.float64],
    dir_deg: NDArray[np.float64],
    bins_m: NDArray[np.float64],
    half_cell_m: float,
    safety_m: float,
    r_min_m: float,
    blocked_radius_m: float,
    hist_size: int,
    hist: NDArray[np.float64],
    phi: NDArray[np.float64],
) -> bool:
    """VFH+ steps 1, 2 and the limits of step 4 (:meth:`VFHPlanner.step`), in one pass over the window's cells.

    A cell at or beyond the laser range in its direction is an obstacle; its magnitude goes to the
    sectors ``sector_lo .. sector_hi`` (inclusive, modulo ``hist_size``; none when lo > hi) of ``hist``.
    ``phi`` receives (phi_right, phi_left): the largest direction below 90 degrees of an obstacle cell
    inside the right turning circle (centre ``r_min_m`` to the right, radius ``blocked_radius_m``) and the
    smallest at or above 90 inside the left one (defaults 0 and 180). Returns True, unfinished, as soon as
    an obstacle cell lies within ``safety_m``: Player's "something's inside our safety distance".
    """
    for s in range(hist_size):
        hist[s] = 0.0
    phi_right = 0.0
    phi_left = 180.0
    rr2 = blocked_radius_m * blocked_radius_m
    for i in range(dist_m.size):
        if dist_m[i] + half_cell_m <= bins_m[bin_idx[i]]:
            continue
        if dist_m[i] < safety_m:
            return True
        m = base_mag[i]
        for s in range(sector_lo[i], sector_hi[i] + 1):
            hist[s % hist_size] += m
        a = dir_deg[i]
        if a < 90.0:
            dx = right_m[i] - r_min_m
            if dx * dx + fwd_m[i] * fwd_m[i] < rr2 and a > phi_right:
                phi_right = a
        else:
            dx = right_m[i] + r_min_m
            if dx * dx + fwd_m[i] * fwd_m[i] < rr2 and a < phi_left:
                phi_left = a
    phi[0] = phi_right
    phi[1] = phi_left
    return False
