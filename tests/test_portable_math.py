"""fleet.portable_math: the CPU-independent exp, log, sin, cos, atan, atan2 and asin are accurate.

Each function is held, on a million random arguments per range, to the true value (numpy's long double
functions, 64-bit mantissa on x86-64: the error is measured in ulps of the double result) and to libm's
double (``math``); and to the special values C99's Annex F gives (zeros and their signs, infinities,
NaN, overflow and underflow, the quadrants of atan2) and a few values checked by hand. That the bits do
not depend on the CPU is ``tests/test_same_bytes.py``'s.
"""

from __future__ import annotations

import math
import struct

import numpy as np
import pytest

from fleet import portable_math as pm

N = 1_000_000
EXTENDED = np.finfo(np.longdouble).nmant >= 63  # long double is the x87 80-bit format (or wider)
LD = np.longdouble


def ulp_error(got: np.ndarray, truth: np.ndarray) -> float:
    """The largest |got - truth| in ulps of got (both finite)."""
    return float(np.max(np.abs((got.astype(LD) - truth) / np.spacing(np.abs(got)).astype(LD))))


def ulps_apart(a: np.ndarray, b: np.ndarray) -> int:
    """The largest distance between a and b in representable doubles."""
    ia, ib = a.view(np.int64), b.view(np.int64)
    ia = np.where(ia < 0, np.int64(-(2**63)) - ia, ia)
    ib = np.where(ib < 0, np.int64(-(2**63)) - ib, ib)
    return int(np.max(np.abs(ia - ib)))


def bits(x: float) -> str:
    return struct.pack(">d", x).hex()


def sincos_one_by_one(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    pairs = [pm.sincos(float(x)) for x in a]
    return np.array([s for s, _ in pairs]), np.array([c for _, c in pairs])


def sin_array(a: np.ndarray) -> np.ndarray:
    return pm.sincos_array(a)[0]


def cos_array(a: np.ndarray) -> np.ndarray:
    return pm.sincos_array(a)[1]


RNG = np.random.default_rng(20261220)

# name: (portable, numpy long double reference, libm, arguments, bound in ulps of the true value)
CASES = {
    "exp [-745, 709.78]": (pm.exp_array, np.exp, math.exp, (RNG.uniform(-745.0, 709.78, N),), 1.0),
    "exp [-1, 1]": (pm.exp_array, np.exp, math.exp, (RNG.uniform(-1.0, 1.0, N),), 1.0),
    "log (0, 1e300]": (
        np.vectorize(pm.log, otypes=[float]),
        np.log,
        math.log,
        (np.exp(RNG.uniform(-745.0, 690.0, N // 10)),),
        1.0,
    ),
    "log [0.5, 2]": (
        np.vectorize(pm.log, otypes=[float]),
        np.log,
        math.log,
        (RNG.uniform(0.5, 2.0, N // 10),),
        1.0,
    ),
    "sin [-10, 10]": (sin_array, np.sin, math.sin, (RNG.uniform(-10.0, 10.0, N),), 1.0),
    "cos [-10, 10]": (cos_array, np.cos, math.cos, (RNG.uniform(-10.0, 10.0, N),), 1.0),
    "sin to MAX_TRIG_ARG": (
        sin_array,
        np.sin,
        math.sin,
        (RNG.uniform(-1.0, 1.0, N) * pm.MAX_TRIG_ARG,),
        1.0,
    ),
    "cos to MAX_TRIG_ARG": (
        cos_array,
        np.cos,
        math.cos,
        (RNG.uniform(-1.0, 1.0, N) * pm.MAX_TRIG_ARG,),
        1.0,
    ),
    "atan": (
        np.vectorize(pm.atan, otypes=[float]),
        np.arctan,
        math.atan,
        (RNG.standard_normal(N // 10) * np.exp(RNG.uniform(-30.0, 30.0, N // 10)),),
        1.0,
    ),
    # y / x rounds before the arc tangent, as in fdlibm: within 2 ulps, not 1
    "atan2": (pm.atan2_array, np.arctan2, math.atan2, (RNG.standard_normal(N), RNG.standard_normal(N)), 2.0),
    "atan2 wide": (
        pm.atan2_array,
        np.arctan2,
        math.atan2,
        (
            RNG.standard_normal(N) * np.exp(RNG.uniform(-300.0, 300.0, N)),
            RNG.standard_normal(N) * np.exp(RNG.uniform(-300.0, 300.0, N)),
        ),
        2.0,
    ),
    "asin [-1, 1]": (pm.asin_array, np.arcsin, math.asin, (RNG.uniform(-1.0, 1.0, N),), 1.0),
    "asin near 1": (pm.asin_array, np.arcsin, math.asin, (1.0 - RNG.uniform(0.0, 0.05, N),), 1.0),
}


@pytest.mark.parametrize("name", list(CASES))
def test_within_the_bound_of_the_true_value_and_of_libm(name):
    portable, ref, libm, args, bound = CASES[name]
    got = portable(*args)
    assert np.all(np.isfinite(got))
    if EXTENDED:
        assert ulp_error(got, ref(*(a.astype(LD) for a in args))) < bound
    expect = np.array([libm(*t) for t in zip(*(a.tolist() for a in args), strict=True)])
    assert ulps_apart(got, expect) <= bound


def test_sincos_is_sin_and_cos():
    x = np.concatenate(
        [RNG.uniform(-20.0, 20.0, 20_000), RNG.uniform(-1e6, 1e6, 20_000), [0.0, -0.0, 1e-300]]
    )
    s, c = sincos_one_by_one(x)
    assert s.tobytes() == np.array([pm.sin(v) for v in x.tolist()]).tobytes()
    assert c.tobytes() == np.array([pm.cos(v) for v in x.tolist()]).tobytes()
    assert s.tobytes() == sin_array(x).tobytes() and c.tobytes() == cos_array(x).tobytes()


def test_sin_and_cos_at_the_multiples_of_pi_over_2():
    # the doubles nearest k pi/2, where the reduction cancels most: the argument's tail decides the result
    k = np.concatenate([np.arange(-2000, 2001), RNG.integers(-(2**20), 2**20, 20_000)])
    x = (k.astype(LD) * (LD(np.pi) + LD(1.2246467991473532e-16)) / 2).astype(np.float64)
    x = x[np.abs(x) < pm.MAX_TRIG_ARG]
    for portable, libm in ((sin_array, math.sin), (cos_array, math.cos)):
        got = portable(x)
        assert ulps_apart(got, np.array([libm(v) for v in x.tolist()])) <= 1


def test_exp_special_values():
    assert pm.exp(0.0) == 1.0 and pm.exp(-0.0) == 1.0
    assert abs(pm.exp(1.0) - math.e) <= math.ulp(math.e)
    assert pm.exp(math.log(2.0)) == 2.0
    assert pm.exp(math.inf) == math.inf and pm.exp(-math.inf) == 0.0
    assert math.isnan(pm.exp(math.nan))
    assert math.isfinite(pm.exp(709.782712893383)) and pm.exp(709.7828) == math.inf
    assert pm.exp(-745.13) == 5e-324 and pm.exp(-745.2) == 0.0  # the smallest subnormal, then 0
    assert abs(pm.exp(-720.0) - math.exp(-720.0)) <= 5e-324  # a subnormal result, rounded once
    assert pm.exp(1e-300) == 1.0 and pm.exp(-1e-300) == 1.0
    for k in range(-1074, 1024):  # exact powers of two stay exact where libm's are
        x = k * math.log(2.0)
        assert abs(pm.exp(x) - math.exp(x)) <= math.ulp(math.exp(x)), k


def test_log_special_values():
    assert bits(pm.log(1.0)) == bits(0.0)
    assert pm.log(0.0) == -math.inf and pm.log(-0.0) == -math.inf
    assert math.isnan(pm.log(-1.0)) and math.isnan(pm.log(-math.inf)) and math.isnan(pm.log(math.nan))
    assert pm.log(math.inf) == math.inf
    assert abs(pm.log(math.e) - 1.0) <= math.ulp(1.0)
    assert pm.log(2.0) == math.log(2.0) and pm.log(0.5) == -math.log(2.0)
    for x in (5e-324, 2.2250738585072014e-308, 1.7976931348623157e308):  # subnormal, normal, largest
        assert abs(pm.log(x) - math.log(x)) <= math.ulp(math.log(x))
    for k in range(-1074, 1024):
        assert abs(pm.log(math.ldexp(1.0, k)) - k * math.log(2.0)) <= 2 * math.ulp(k * math.log(2.0)), k


def test_sin_cos_special_values_and_range():
    assert bits(pm.sin(0.0)) == bits(0.0) and bits(pm.sin(-0.0)) == bits(-0.0)
    assert pm.cos(0.0) == 1.0 and pm.cos(-0.0) == 1.0
    assert pm.sin(1e-300) == 1e-300 and pm.cos(1e-300) == 1.0
    assert pm.sin(math.pi / 2) == 1.0 and pm.cos(math.pi) == -1.0
    assert abs(pm.sin(math.pi) - math.sin(math.pi)) <= math.ulp(math.sin(math.pi))  # 1.2246e-16
    assert abs(pm.sin(math.pi / 6) - 0.5) <= math.ulp(0.5)
    for x in (math.inf, -math.inf, math.nan, pm.MAX_TRIG_ARG, -pm.MAX_TRIG_ARG, 1e22):
        assert math.isnan(pm.sin(x)) and math.isnan(pm.cos(x)) and all(map(math.isnan, pm.sincos(x)))
    below = math.nextafter(pm.MAX_TRIG_ARG, 0.0)
    assert 2**20 * math.pi / 2 - 1 < pm.MAX_TRIG_ARG < 2**20 * math.pi / 2  # 1647099.0
    assert abs(pm.sin(below) - math.sin(below)) <= math.ulp(math.sin(below))
    assert abs(pm.cos(-below) - math.cos(-below)) <= math.ulp(math.cos(-below))


SPECIAL = [0.0, -0.0, 1e-310, -1e-310, 1.0, -1.0, 2.5, -2.5, 1e300, -1e300, math.inf, -math.inf, math.nan]


def test_atan2_matches_libm_on_every_pair_of_special_values():
    for y in SPECIAL:
        for x in SPECIAL:
            got, expect = pm.atan2(y, x), math.atan2(y, x)
            if math.isnan(expect):
                assert math.isnan(got), (y, x)
            else:
                assert bits(got) == bits(expect) or abs(got - expect) <= math.ulp(expect), (y, x, got, expect)
                assert math.copysign(1.0, got) == math.copysign(1.0, expect), (y, x)


def test_atan2_quadrants_and_atan():
    assert pm.atan2(1.0, 1.0) == math.pi / 4 and pm.atan2(-1.0, 1.0) == -math.pi / 4
    assert pm.atan2(1.0, -1.0) == math.atan2(1.0, -1.0) == pytest.approx(3 * math.pi / 4, rel=1e-16)
    assert pm.atan2(-1.0, -1.0) == math.atan2(-1.0, -1.0) == pytest.approx(-3 * math.pi / 4, rel=1e-16)
    assert pm.atan2(3.0, 4.0) == pytest.approx(math.atan(0.75), rel=2e-16)
    assert pm.atan2(-3.0, -4.0) == pytest.approx(math.atan(0.75) - math.pi, rel=2e-16)
    assert pm.atan2(0.0, -1.0) == math.pi and pm.atan2(-0.0, -1.0) == -math.pi
    assert pm.atan2(1.0, 0.0) == math.pi / 2 and pm.atan2(-1.0, 0.0) == -math.pi / 2
    assert pm.atan(math.inf) == math.pi / 2 and pm.atan(-math.inf) == -math.pi / 2
    assert pm.atan(1.0) == math.pi / 4 and bits(pm.atan(-0.0)) == bits(-0.0)
    assert pm.atan(1e-300) == 1e-300 and pm.atan(1e300) == math.pi / 2
    assert math.isnan(pm.atan(math.nan))


def test_asin_special_values():
    assert pm.asin(1.0) == math.pi / 2 and pm.asin(-1.0) == -math.pi / 2
    assert bits(pm.asin(-0.0)) == bits(-0.0) and pm.asin(1e-300) == 1e-300
    assert abs(pm.asin(0.5) - math.pi / 6) <= math.ulp(math.pi / 6)
    for x in (math.nextafter(1.0, 2.0), -1.5, math.inf, math.nan):
        assert math.isnan(pm.asin(x))


def test_arrays_keep_their_shape_and_dot_sums_in_order():
    a = RNG.uniform(-3.0, 3.0, (3, 4))
    for portable, scalar in ((pm.exp_array, pm.exp), (sin_array, pm.sin), (cos_array, pm.cos)):
        out = portable(a)
        assert out.shape == (3, 4) and out.dtype == np.float64
        assert out[1, 2] == scalar(float(a[1, 2]))
    clipped = np.clip(a, -1.0, 1.0)
    assert pm.asin_array(clipped)[2, 3] == pm.asin(float(clipped[2, 3]))
    assert pm.atan2_array(a, 1.0).shape == (3, 4)
    assert pm.atan2_array(a[:, ::2], a[:, 1::2])[0, 1] == pm.atan2(float(a[0, 2]), float(a[0, 3]))
    assert pm.exp_array(np.array(0.5)).shape == () and pm.exp_array(np.zeros(0)).shape == (0,)
    # the sum in index order: (1e16 + 1) + 1 - 1e16 rounds to 0 at each step, where a pairwise sum gives 2
    assert pm.dot(np.array([1e16, 1.0, 1.0, -1e16]), np.ones(4)) == 0.0
    w = RNG.random(2001)
    assert pm.dot(w, w) == pytest.approx(float(np.dot(w, w)), rel=1e-13)
    with pytest.raises(ValueError, match="1-D"):
        pm.dot(np.ones(3), np.ones(4))
    with pytest.raises(ValueError, match="1-D"):
        pm.dot(np.ones((2, 2)), np.ones((2, 2)))
