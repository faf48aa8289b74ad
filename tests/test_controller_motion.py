"""The target's motion model (paper section 2.2.1): half-Gaussian speeds, walls, r_t."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray

from controller.motion import SpeedEstimator, half_gaussian, predict
from fleet import portable_math as pm
from fleet.grid import Grid, cast_rays, line_of_sight


def sample_distances(
    mu_m: float, sigma1_m: float, sigma2_m: float, n: int, rng: np.random.Generator
) -> NDArray[np.float64]:
    """n draws from the paper's two half-Gaussians around ``mu_m``: the array form of
    :func:`controller.motion.half_gaussian`, which :func:`controller.motion.predict` draws with."""
    z = rng.standard_normal(n)
    return float(mu_m) + np.where(z > 0.0, float(sigma2_m), float(sigma1_m)) * z


def test_half_gaussians_have_the_configured_sigma_each_side():
    rng = np.random.default_rng(3)
    mu, s1, s2 = 0.03, 0.01, 0.03  # the paper's sigma1 = mu / 3, sigma2 = mu
    d = sample_distances(mu, s1, s2, 200_000, rng)
    above = d[d > mu] - mu
    below = mu - d[d < mu]
    assert above.size / d.size == pytest.approx(0.5, abs=0.005)  # G1 or G2 with probability 1/2
    # a folded Gaussian of scale sigma: mean square sigma^2, mean sigma sqrt(2 / pi)
    assert math.sqrt(np.mean(above**2)) == pytest.approx(s2, rel=0.01)
    assert math.sqrt(np.mean(below**2)) == pytest.approx(s1, rel=0.01)
    assert np.mean(above) == pytest.approx(s2 * math.sqrt(2 / math.pi), rel=0.01)
    assert np.mean(below) == pytest.approx(s1 * math.sqrt(2 / math.pi), rel=0.01)
    # sigma1 = sigma2 (target seen): one plain Gaussian around mu
    d = sample_distances(mu, s2, s2, 200_000, rng)
    assert np.std(d) == pytest.approx(s2, rel=0.01) and np.mean(d) == pytest.approx(mu, abs=3e-4)


def test_half_gaussian_formula():
    assert half_gaussian(1.0, 0.5, 2.0, 1.5) == pytest.approx(4.0)  # above: mu + sigma2 z
    assert half_gaussian(1.0, 0.5, 2.0, -1.5) == pytest.approx(0.25)  # below: mu + sigma1 z
    # sample_distances is the same formula over an array of standard normals
    z = np.random.default_rng(4).standard_normal(100)
    d = sample_distances(1.0, 0.5, 2.0, 100, np.random.default_rng(4))
    assert d.tolist() == [half_gaussian(1.0, 0.5, 2.0, float(v)) for v in z]


def test_particle_stops_at_the_last_free_point_before_a_wall():
    b = np.zeros((10, 20), dtype=bool)
    b[:, 10] = True  # wall: x in [1.0, 1.1)
    g = Grid(b, 0.1)
    p = np.array([[0.95, 0.55, 0.0], [0.55, 0.55, math.pi / 2], [0.95, 0.55, math.pi]])
    # mu = 0.3, sigmas 0: every particle travels exactly 0.3 m, no heading noise
    out = predict(p, 0.3, 0.0, 0.0, 0.0, g, np.random.default_rng(0))
    assert out[0, 0] == pytest.approx(1.0, abs=1e-6) and out[0, 0] < 1.0  # stopped at the wall's face
    assert out[0, 1] == 0.55 and out[0, 2] == 0.0  # keeps its heading (Figure 4)
    assert out[1, :2] == pytest.approx([0.55, 0.85])  # free way up: the full 0.3 m
    assert out[2, :2] == pytest.approx([0.65, 0.55])  # free way back
    # a negative draw moves it backwards along its heading
    out = predict(p[1:2], -0.2, 0.0, 0.0, 0.0, g, np.random.default_rng(0))
    assert out[0, :2] == pytest.approx([0.55, 0.35])
    assert out[0, 2] == pytest.approx(math.pi / 2)


def test_heading_noise_and_wrap():
    g = Grid(np.zeros((4, 4), dtype=bool), 1.0)
    p = np.tile([[2.0, 2.0, math.pi - 0.01]], (50_000, 1))
    out = predict(p, 0.0, 0.0, 0.0, 0.3, g, np.random.default_rng(1))
    assert np.all(out[:, :2] == 2.0)  # no distance: no move
    assert np.all((out[:, 2] >= -math.pi) & (out[:, 2] < math.pi))
    dth = np.angle(np.exp(1j * (out[:, 2] - p[:, 2])))
    assert np.std(dth) == pytest.approx(0.3, rel=0.02)


@st.composite
def maps_and_particles(draw):
    rows = draw(st.integers(4, 24))
    cols = draw(st.integers(4, 24))
    seed = draw(st.integers(0, 2**32 - 1))
    density = draw(st.floats(0.0, 0.6))
    rng = np.random.default_rng(seed)
    b = rng.random((rows, cols)) < density
    cell = draw(st.sampled_from([0.05, 0.15, 0.5]))
    free_r, free_c = np.nonzero(~b)
    if free_r.size == 0:
        b[0, 0] = False
        free_r, free_c = np.array([0]), np.array([0])
    n = 300
    k = rng.integers(0, free_r.size, n)
    # anywhere in the cell, corners and edges included
    fx = rng.choice([0.0, 1e-9, 0.5, 1 - 1e-9], n) if draw(st.booleans()) else rng.random(n)
    fy = rng.random(n)
    x = (free_c[k] + fx) * cell
    y = (free_r[k] + fy) * cell
    th = rng.uniform(-math.pi, math.pi, n)
    p = np.stack([x, y, th], axis=1)
    g = Grid(b, cell)
    keep = g.is_free_xy(x, y)
    mu = draw(st.floats(0.0, 3.0)) * cell
    s1 = draw(st.floats(0.0, 2.0)) * cell
    s2 = draw(st.floats(0.0, 3.0)) * cell
    return g, p[keep], mu, s1, s2, draw(st.floats(0.0, 3.0)), seed


@settings(max_examples=60, deadline=None)
@given(maps_and_particles())
def test_no_particle_ends_in_or_crosses_a_wall(case):
    g, p, mu, s1, s2, noise, seed = case
    rng = np.random.default_rng(seed)
    for _ in range(3):
        out = predict(p, mu, s1, s2, noise, g, rng)
        assert np.all(g.is_free_xy(out[:, 0], out[:, 1]))
        assert np.all(line_of_sight(g, p[:, 0], p[:, 1], out[:, 0], out[:, 1]))
        p = out


def test_speed_estimator_from_successive_observations():
    est = SpeedEstimator(prior_speed_mps=0.3, min_speed_mps=0.05, window_s=1.0)
    assert est.speed_mps == 0.3  # the prior, before any sighting
    assert est.update(0.0, (0.0, 0.0)) == 0.3  # one sighting: no displacement yet
    assert est.update(0.1, (0.02, 0.0)) == pytest.approx(0.2)
    assert est.update(0.2, (0.05, 0.04)) == pytest.approx(math.hypot(0.05, 0.04) / 0.2)
    assert est.update(0.3, None) == pytest.approx(math.hypot(0.05, 0.04) / 0.2)  # lost: keeps the last
    est.update(0.4, (1.0, 1.0))  # a new run of sightings starts from scratch
    assert est.update(0.5, (1.0, 1.0)) == 0.05  # standing still: the floor
    # the window keeps the last second: positions 0, 0.1, ..., 2.0 m at 1 m/s, then a stop
    est = SpeedEstimator(0.3, 0.0, 1.0)
    for k in range(21):
        est.update(k * 0.1, (k * 0.1, 0.0))
    assert est.speed_mps == pytest.approx(1.0)
    for k in range(21, 32):
        est.update(k * 0.1, (2.0, 0.0))
    assert est.speed_mps == pytest.approx(0.0, abs=1e-9)


def test_walls_do_stop_particles_on_a_dense_map():
    """The property above is not vacuous: here a fifth of the moves meet a wall, and none crosses."""
    rng = np.random.default_rng(11)
    b = rng.random((30, 30)) < 0.35
    g = Grid(b, 0.15)
    r, c = np.nonzero(~b)
    k = rng.integers(0, r.size, 2000)
    p = np.stack(
        [(c[k] + rng.random(2000)) * 0.15, (r[k] + rng.random(2000)) * 0.15, rng.uniform(-3, 3, 2000)], axis=1
    )
    out = predict(p, 0.2, 0.0, 0.0, 0.0, g, rng)  # every particle tries 0.2 m, more than a cell
    moved = np.hypot(out[:, 0] - p[:, 0], out[:, 1] - p[:, 1])
    stopped = moved < 0.2 - 1e-9
    assert 0.15 < stopped.mean() < 0.9
    assert np.all(moved <= 0.2 + 1e-12)
    assert np.all(g.is_free_xy(out[:, 0], out[:, 1]))
    assert np.all(line_of_sight(g, p[:, 0], p[:, 1], out[:, 0], out[:, 1]))


def _two_pass_predict(p, z, mu, s1, s2, noise, g):
    """The motion model as it ran before its wall part joined the compiled loop, in plain Python: first
    every particle's unobstructed move (an edge stop for a blocked side neighbour), then one cast of all
    the risky segments to the longest one's length, then the stops."""

    def cell(v, o):
        return math.floor((v - o) / g.cell_m)

    def blocked_at(r, c):
        return r < 0 or r >= g.rows or c < 0 or c >= g.cols or bool(g.blocked[r, c])

    def fold(a):
        while a >= math.pi:
            a -= 2.0 * math.pi
        while a < -math.pi:
            a += 2.0 * math.pi
        return a

    n = p.shape[0]
    out = np.empty((n, 3))
    move_dir = np.empty(n)
    travel = np.empty(n)
    risky = []
    ox, oy, eps = g.origin_x_m, g.origin_y_m, 1e-6 * g.cell_m
    for i in range(n):
        x, y = float(p[i, 0]), float(p[i, 1])
        z0, z1 = float(z[0, i]), float(z[1, i])
        d = mu + (s2 if z0 > 0.0 else s1) * z0
        t = fold(float(p[i, 2]) + noise * z1)
        a = t + math.pi if d < 0.0 else t
        length = abs(d)
        sa, ca = pm.sincos(a)
        nx, ny = x + length * ca, y + length * sa
        out[i] = (nx, ny, t)
        move_dir[i], travel[i] = a, length
        c0, r0, c1, r1 = cell(x, ox), cell(y, oy), cell(nx, ox), cell(ny, oy)
        dr, dc = r1 - r0, c1 - c0
        if dr == 0 and dc == 0:
            continue
        if abs(dr) > 1 or abs(dc) > 1:
            risky.append(i)
        elif dr != 0 and dc != 0:
            if blocked_at(r1, c1) or blocked_at(r0, c1) or blocked_at(r1, c0):
                risky.append(i)
        elif blocked_at(r1, c1):
            if dc != 0:
                t_hit = (ox + (c0 + (1 if dc > 0 else 0)) * g.cell_m - x) / ca
            else:
                t_hit = (oy + (r0 + (1 if dr > 0 else 0)) * g.cell_m - y) / sa
            stop = max(t_hit - eps, 0.0)
            sx, sy = x + stop * ca, y + stop * sa
            out[i, :2] = (sx, sy) if (cell(sx, ox), cell(sy, oy)) == (c0, r0) else (x, y)
    if risky:
        idx = np.array(risky)
        hit = cast_rays(g, p[idx, 0], p[idx, 1], move_dir[idx], float(travel[idx].max()) + 1e-9)
        for k, i in enumerate(idx):
            x, y = float(p[i, 0]), float(p[i, 1])
            if hit[k] < travel[i]:
                stop = max(hit[k] - eps, 0.0)
                sa, ca = pm.sincos(float(move_dir[i]))
                nx, ny = x + stop * ca, y + stop * sa
            else:
                nx, ny = out[i, 0], out[i, 1]
            out[i, :2] = (x, y) if blocked_at(cell(ny, oy), cell(nx, ox)) else (nx, ny)
    return out


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_compiled_motion_model_equals_the_two_pass_one_to_the_bit(seed):
    """Casting each risky segment to its own length inside the loop stops every particle where the
    separate cast to the longest segment's length did."""
    rng = np.random.default_rng(seed)
    b = rng.random((40, 50)) < 0.3
    g = Grid(b, 0.15, -1.0, 2.0)
    r, c = np.nonzero(~b)
    k = rng.integers(0, r.size, 3000)
    p = np.stack(
        [
            -1.0 + (c[k] + rng.random(3000)) * 0.15,
            2.0 + (r[k] + rng.random(3000)) * 0.15,
            rng.uniform(-4, 4, 3000),
        ],
        axis=1,
    )
    for mu, s1, s2, noise in [(0.05, 0.0167, 0.05, 0.3), (0.4, 0.1, 0.4, 1.0), (0.0, 0.2, 0.2, 0.1)]:
        state = rng.bit_generator.state
        got = predict(p, mu, s1, s2, noise, g, rng)
        again = np.random.default_rng()
        again.bit_generator.state = state
        z = again.standard_normal((2, p.shape[0]), dtype=np.float32)
        want = _two_pass_predict(p, z, mu, s1, s2, noise, g)
        assert got.tobytes() == want.tobytes()
        assert np.count_nonzero(got[:, :2] != p[:, :2] + 0.0) > 0
        p = got
