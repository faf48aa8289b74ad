"""Math whose bits do not depend on the CPU: exp, log, sin, cos, atan, atan2 and asin as numba functions.

numpy's ``exp``, ``sin``, ``arctan2`` ... dispatch at run time to the SIMD level of the CPU (AVX-512,
AVX2 + FMA, SSE), glibc's libm picks FMA variants of the same functions when it loads, and OpenBLAS
picks its dot kernels by CPU: each gives results that differ in the last bit from one machine to the
next, and one bit in a particle's weight is a different wire digest a few ticks later
(``docs/architecture.md``, "Same bytes on every machine"). The functions here are ports of FreeBSD's
msun (Sun's fdlibm: ``e_exp.c``, ``e_log.c``, ``k_sin.c``, ``k_cos.c``, ``e_rem_pio2.c``,
``s_atan.c``, ``e_atan2.c``, ``e_asin.c``) that use only IEEE 754 double additions, subtractions,
multiplications, divisions, square roots and comparisons, each correctly rounded and so the same on
every CPU, plus exact scalings by powers of two (a table, ``frexp``, ``ldexp``). numba compiles them
without fast-math, so LLVM neither reorders nor fuses their operations, whatever CPU it targets. Each
is within 1 ulp of the true value, atan2 within 2 (y/x rounds before the arc tangent, as in fdlibm);
``tests/test_portable_math.py`` holds them to that on a million arguments per range, and to C99's
special values.

Scalars (numba functions, callable from Python and from other numba functions; float in, float out)::

    exp(x)  log(x)  sin(x)  cos(x)  sincos(x) -> (sin, cos)  atan(x)  atan2(y, x)  asin(x)

Arrays (Python wrappers over one compiled loop each; any shape, float64 out)::

    exp_array(a)  sincos_array(a) -> (sin, cos)  atan2_array(y, x)  asin_array(a)  dot(a, b)

:func:`dot` is the plain sequential sum ``a[0] b[0] + a[1] b[1] + ...`` of two 1-D arrays, where BLAS
would split the sum by its CPU's vector width.

The trigonometric functions reduce their argument by pi/2 with fdlibm's three-part Cody-Waite
reduction (``e_rem_pio2.c``'s "medium" case), exact for ``|x| < MAX_TRIG_ARG`` (1647099.0, just
under 2^20 pi/2); beyond it, and for an infinite argument, they return NaN. Every angle of the project
is a few turns at most.

What the project uses that is already the same on every CPU, and stays numpy's or libm's: ``sqrt``,
``hypot``, ``floor``/``ceil``/``rint``, ``degrees``/``radians``, ``fmod`` and the modulo, ``min`` and
``max``, ``sum``/``mean``/``cumsum`` (numpy sums pairwise in a fixed order on every SIMD level),
``searchsorted``, ``interp``, ``median`` and the ``numpy.random.Generator`` draws.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable
from typing import cast

import numba
import numpy as np
from llvmlite import ir
from numba.core import types
from numba.extending import intrinsic
from numpy.typing import ArrayLike, NDArray

import fleet.numba_setup  # noqa: F401  (its import sets numba up before any kernel loads)


def _w(hi: int, lo: int) -> float:
    """The double whose two 32-bit words are ``hi`` and ``lo``, as fdlibm's sources write constants."""
    return float(struct.unpack(">d", struct.pack(">II", hi, lo))[0])


def _bits_of(typingctx: object, x: types.Type) -> tuple[object, object]:
    def codegen(context: object, builder: ir.IRBuilder, signature: object, args: list[ir.Value]) -> ir.Value:
        return builder.bitcast(args[0], ir.IntType(64))

    return types.int64(types.float64), codegen


def _double_of(typingctx: object, b: types.Type) -> tuple[object, object]:
    def codegen(context: object, builder: ir.IRBuilder, signature: object, args: list[ir.Value]) -> ir.Value:
        return builder.bitcast(args[0], ir.DoubleType())

    return types.float64(types.int64), codegen


# The 64 bits of a double as an int64 (fdlibm's EXTRACT_WORDS), and back (INSERT_WORDS): inside numba
# functions only.
_bits = cast("Callable[[float], int]", intrinsic(_bits_of))
_double = cast("Callable[[int], float]", intrinsic(_double_of))


MAX_TRIG_ARG = _w(0x413921FB, 0x00000000)  # 2^20 pi/2, rounded down: the reduction is exact below it

# --------------------------------------------------------------------------------------------------
# exp (e_exp.c)

_LN2_HI = _w(0x3FE62E42, 0xFEE00000)  # 6.93147180369123816490e-01
_LN2_LO = _w(0x3DEA39EF, 0x35793C76)  # 1.90821492927058770002e-10
_INV_LN2 = _w(0x3FF71547, 0x652B82FE)  # 1.44269504088896338700e+00
_EXP_P1 = _w(0x3FC55555, 0x5555553E)  # 1.66666666666666019037e-01
_EXP_P2 = _w(0xBF66C16C, 0x16BEBD93)  # -2.77777777770155933842e-03
_EXP_P3 = _w(0x3F11566A, 0xAF25DE2C)  # 6.61375632143793436117e-05
_EXP_P4 = _w(0xBEBBBD41, 0xC5D26BF1)  # -1.65339022054652515390e-06
_EXP_P5 = _w(0x3E663769, 0x72BEA4D0)  # 4.13813679705723846039e-08
_EXP_OVER = _w(0x40862E42, 0xFEFA39EF)  # 7.09782712893383973096e+02: exp(x) overflows above
_EXP_UNDER = _w(0xC0874910, 0xD52D3051)  # -7.45133219101941108420e+02: exp(x) is 0 below
_HALF_LN2 = _w(0x3FD62E43, 0)  # |x| at or above it is reduced (fdlibm: high word > 0x3fd62e42)
_THREE_HALF_LN2 = _w(0x3FF0A2B2, 0)  # below it the reduction is by one ln 2
_TWO_M28 = _w(0x3E300000, 0)  # 2^-28
_TWO_M1000 = math.ldexp(1.0, -1000)
_TWO_1023 = math.ldexp(1.0, 1023)


@numba.njit(cache=True)
def exp(x: float) -> float:
    """e^x, within 1 ulp (fdlibm's ``__ieee754_exp``)."""
    if x != x:
        return x + x
    if x > _EXP_OVER:
        return math.inf
    if x < _EXP_UNDER:
        return 0.0
    ax = abs(x)
    k, hi, lo = 0, 0.0, 0.0
    if ax >= _HALF_LN2:
        if ax < _THREE_HALF_LN2:
            if x > 0.0:
                hi = x - _LN2_HI
                lo = _LN2_LO
                k = 1
            else:
                hi = x + _LN2_HI
                lo = -_LN2_LO
                k = -1
        else:
            k = int(_INV_LN2 * x + (0.5 if x > 0.0 else -0.5))  # C's cast: toward zero
            t = float(k)
            hi = x - t * _LN2_HI  # exact: t * _LN2_HI has at most 43 significant bits
            lo = t * _LN2_LO
        x = hi - lo
    elif ax < _TWO_M28:
        return 1.0 + x
    t = x * x
    c = x - t * (_EXP_P1 + t * (_EXP_P2 + t * (_EXP_P3 + t * (_EXP_P4 + t * _EXP_P5))))
    if k == 0:
        return 1.0 - ((x * c) / (c - 2.0) - x)
    y = 1.0 - ((lo - (x * c) / (2.0 - c)) - hi)
    if k >= -1021:
        if k == 1024:
            return y * 2.0 * _TWO_1023
        return y * _double((0x3FF + k) << 52)  # 2^k
    return y * _double((0x3FF + k + 1000) << 52) * _TWO_M1000


# --------------------------------------------------------------------------------------------------
# log (e_log.c)

_LG1 = _w(0x3FE55555, 0x55555593)  # 6.666666666666735130e-01
_LG2 = _w(0x3FD99999, 0x9997FA04)  # 3.999999999940941908e-01
_LG3 = _w(0x3FD24924, 0x94229359)  # 2.857142874366239149e-01
_LG4 = _w(0x3FCC71C5, 0x1D8E78AF)  # 2.222219843214978396e-01
_LG5 = _w(0x3FC74664, 0x96CB03DE)  # 1.818357216161805012e-01
_LG6 = _w(0x3FC39A09, 0xD078C69F)  # 1.531383769920937332e-01
_LG7 = _w(0x3FC2F112, 0xDF3E5244)  # 1.479819860511658591e-01
_TWO_54 = 2.0**54


@numba.njit(cache=True)
def log(x: float) -> float:
    """The natural logarithm, within 1 ulp (fdlibm's ``__ieee754_log``): -inf at 0, NaN below."""
    b = _bits(x)
    hx = b >> 32  # the high word, signed as fdlibm's int
    lx = b & 0xFFFFFFFF
    k = 0
    if hx < 0x00100000:  # x < 2^-1022
        if ((hx & 0x7FFFFFFF) | lx) == 0:
            return -math.inf
        if hx < 0:
            return math.nan
        k -= 54
        x *= _TWO_54  # a subnormal, scaled up
        b = _bits(x)
        hx = b >> 32
        lx = b & 0xFFFFFFFF
    if hx >= 0x7FF00000:
        return x + x
    k += (hx >> 20) - 1023
    hx &= 0x000FFFFF
    i = (hx + 0x95F64) & 0x100000
    x = _double(((hx | (i ^ 0x3FF00000)) << 32) | lx)  # x or x/2 into [sqrt(2)/2, sqrt(2))
    k += i >> 20
    f = x - 1.0
    dk = float(k)
    if (0x000FFFFF & (2 + hx)) < 3:  # -2^-20 <= f < 2^-20
        if f == 0.0:
            if k == 0:
                return 0.0
            return dk * _LN2_HI + dk * _LN2_LO
        r = f * f * (0.5 - 0.33333333333333333 * f)
        if k == 0:
            return f - r
        return dk * _LN2_HI - ((r - dk * _LN2_LO) - f)
    s = f / (2.0 + f)
    z = s * s
    i = hx - 0x6147A
    w = z * z
    j = 0x6B851 - hx
    t1 = w * (_LG2 + w * (_LG4 + w * _LG6))
    t2 = z * (_LG1 + w * (_LG3 + w * (_LG5 + w * _LG7)))
    i |= j
    r = t2 + t1
    if i > 0:
        hfsq = 0.5 * f * f
        if k == 0:
            return f - (hfsq - s * (hfsq + r))
        return dk * _LN2_HI - ((hfsq - (s * (hfsq + r) + dk * _LN2_LO)) - f)
    if k == 0:
        return f - s * (f - r)
    return dk * _LN2_HI - ((s * (f - r) - dk * _LN2_LO) - f)


# --------------------------------------------------------------------------------------------------
# sin and cos (k_sin.c, k_cos.c, s_sin.c, s_cos.c, e_rem_pio2.c)

_S1 = _w(0xBFC55555, 0x55555549)  # -1.66666666666666324348e-01
_S2 = _w(0x3F811111, 0x1110F8A6)  # 8.33333333332248946124e-03
_S3 = _w(0xBF2A01A0, 0x19C161D5)  # -1.98412698298579493134e-04
_S4 = _w(0x3EC71DE3, 0x57B1FE7D)  # 2.75573137070700676789e-06
_S5 = _w(0xBE5AE5E6, 0x8A2B9CEB)  # -2.50507602534068634195e-08
_S6 = _w(0x3DE5D93A, 0x5ACFD57C)  # 1.58969099521155010221e-10
_C1 = _w(0x3FA55555, 0x5555554C)  # 4.16666666666666019037e-02
_C2 = _w(0xBF56C16C, 0x16C15177)  # -1.38888888888741095749e-03
_C3 = _w(0x3EFA01A0, 0x19CB1590)  # 2.48015872894767294178e-05
_C4 = _w(0xBE927E4F, 0x809C52AD)  # -2.75573143513906633035e-07
_C5 = _w(0x3E21EE9E, 0xBDB4B1C4)  # 2.08757232129817482790e-09
_C6 = _w(0xBDA8FAE9, 0xBE8838D4)  # -1.13596475577881948265e-11
_INV_PIO2 = _w(0x3FE45F30, 0x6DC9C883)  # 6.36619772367581382433e-01
_PIO2_1 = _w(0x3FF921FB, 0x54400000)  # the first 33 bits of pi/2
_PIO2_1T = _w(0x3DD0B461, 0x1A626331)  # pi/2 - _PIO2_1
_PIO2_2 = _w(0x3DD0B461, 0x1A600000)  # the next 33 bits
_PIO2_2T = _w(0x3BA3198A, 0x2E037073)  # pi/2 - (_PIO2_1 + _PIO2_2)
_PIO2_3 = _w(0x3BA3198A, 0x2E000000)  # the third 33 bits
_PIO2_3T = _w(0x397B839A, 0x252049C1)  # pi/2 - (_PIO2_1 + _PIO2_2 + _PIO2_3)
_ROUND = 6755399441055744.0  # 1.5 * 2^52: x + _ROUND - _ROUND rounds x to an integer (|x| < 2^51)
_PIO4_TOP = _w(0x3FE921FC, 0)  # |x| below it needs no reduction (fdlibm: high word <= 0x3fe921fb)
_TWO_M26 = _w(0x3E500000, 0)  # 2^-26
_COS_TINY = _w(0x3E46A09E, 0)  # 2^-27 sqrt(2)


@numba.njit(cache=True)
def _ksin(x: float, y: float, tail: bool) -> float:
    """sin(x + y) for |x + y| <= about pi/4, y the tail of x (fdlibm's ``__kernel_sin``)."""
    z = x * x
    w = z * z
    r = _S2 + z * (_S3 + z * _S4) + z * w * (_S5 + z * _S6)
    v = z * x
    if not tail:
        return x + v * (_S1 + z * r)
    return x - ((z * (0.5 * y - v * r) - y) - v * _S1)


@numba.njit(cache=True)
def _kcos(x: float, y: float) -> float:
    """cos(x + y) for |x + y| <= about pi/4, y the tail of x (FreeBSD's ``__kernel_cos``)."""
    z = x * x
    w = z * z
    r = z * (_C1 + z * (_C2 + z * _C3)) + w * w * (_C4 + z * (_C5 + z * _C6))
    hz = 0.5 * z
    w = 1.0 - hz
    return w + (((1.0 - w) - hz) + (z * r - x * y))


@numba.njit(cache=True)
def _rem_pio2(x: float) -> tuple[int, float, float]:
    """(n, y0, y1) with x = n pi/2 + y0 + y1, |y0 + y1| <= about pi/4, for pi/4 < |x| < MAX_TRIG_ARG.

    fdlibm's medium-size reduction: pi/2 in 33-bit pieces, so that ``n * piece`` is exact for
    n < 2^20, and a second (third) piece where x lies so near a multiple of pi/2 that the first
    subtraction cancelled more than 16 (49) bits, read off the exponents of x and y0.
    """
    fn = (x * _INV_PIO2 + _ROUND) - _ROUND
    n = int(fn)
    r = x - fn * _PIO2_1
    w = fn * _PIO2_1T
    y0 = r - w
    j = (_bits(x) >> 52) & 0x7FF
    if j - ((_bits(y0) >> 52) & 0x7FF) > 16:
        t = r
        w = fn * _PIO2_2
        r = t - w
        w = fn * _PIO2_2T - ((t - r) - w)
        y0 = r - w
        if j - ((_bits(y0) >> 52) & 0x7FF) > 49:
            t = r
            w = fn * _PIO2_3
            r = t - w
            w = fn * _PIO2_3T - ((t - r) - w)
            y0 = r - w
    y1 = (r - y0) - w
    return n, y0, y1


@numba.njit(cache=True)
def sin(x: float) -> float:
    """sin(x), within 1 ulp, for |x| < MAX_TRIG_ARG; NaN beyond (and for inf, NaN)."""
    ax = abs(x)
    if ax < _PIO4_TOP:
        if ax < _TWO_M26:
            return x
        return _ksin(x, 0.0, False)
    if not ax < MAX_TRIG_ARG:
        return math.nan
    n, y0, y1 = _rem_pio2(x)
    q = n & 3
    if q == 0:
        return _ksin(y0, y1, True)
    if q == 1:
        return _kcos(y0, y1)
    if q == 2:
        return -_ksin(y0, y1, True)
    return -_kcos(y0, y1)


@numba.njit(cache=True)
def cos(x: float) -> float:
    """cos(x), within 1 ulp, for |x| < MAX_TRIG_ARG; NaN beyond (and for inf, NaN)."""
    ax = abs(x)
    if ax < _PIO4_TOP:
        if ax < _COS_TINY:
            return 1.0
        return _kcos(x, 0.0)
    if not ax < MAX_TRIG_ARG:
        return math.nan
    n, y0, y1 = _rem_pio2(x)
    q = n & 3
    if q == 0:
        return _kcos(y0, y1)
    if q == 1:
        return -_ksin(y0, y1, True)
    if q == 2:
        return -_kcos(y0, y1)
    return _ksin(y0, y1, True)


@numba.njit(cache=True)
def sincos(x: float) -> tuple[float, float]:
    """(sin(x), cos(x)) with one argument reduction: the same bits as :func:`sin` and :func:`cos`."""
    ax = abs(x)
    if ax < _PIO4_TOP:
        s = x if ax < _TWO_M26 else _ksin(x, 0.0, False)
        c = 1.0 if ax < _COS_TINY else _kcos(x, 0.0)
        return s, c
    if not ax < MAX_TRIG_ARG:
        return math.nan, math.nan
    n, y0, y1 = _rem_pio2(x)
    s = _ksin(y0, y1, True)
    c = _kcos(y0, y1)
    q = n & 3
    if q == 0:
        return s, c
    if q == 1:
        return c, -s
    if q == 2:
        return -s, -c
    return -c, s


# --------------------------------------------------------------------------------------------------
# atan and atan2 (s_atan.c, e_atan2.c)

_ATAN_HI0 = _w(0x3FDDAC67, 0x0561BB4F)  # atan(0.5) hi
_ATAN_HI1 = _w(0x3FE921FB, 0x54442D18)  # atan(1.0) hi
_ATAN_HI2 = _w(0x3FEF730B, 0xD281F69B)  # atan(1.5) hi
_ATAN_HI3 = _w(0x3FF921FB, 0x54442D18)  # atan(inf) hi
_ATAN_LO0 = _w(0x3C7A2B7F, 0x222F65E2)
_ATAN_LO1 = _w(0x3C81A626, 0x33145C07)
_ATAN_LO2 = _w(0x3C700788, 0x7AF0CBBD)
_ATAN_LO3 = _w(0x3C91A626, 0x33145C07)
_AT0 = _w(0x3FD55555, 0x5555550D)  # 3.33333333333329318027e-01
_AT1 = _w(0xBFC99999, 0x9998EBC4)  # -1.99999999998764832476e-01
_AT2 = _w(0x3FC24924, 0x920083FF)  # 1.42857142725034663711e-01
_AT3 = _w(0xBFBC71C6, 0xFE231671)  # -1.11111104054623557880e-01
_AT4 = _w(0x3FB745CD, 0xC54C206E)  # 9.09088713343650656196e-02
_AT5 = _w(0xBFB3B0F2, 0xAF749A6D)  # -7.69187620504482999495e-02
_AT6 = _w(0x3FB10D66, 0xA0D03D51)  # 6.66107313738753120669e-02
_AT7 = _w(0xBFADDE2D, 0x52DEFD9A)  # -5.83357013379057348645e-02
_AT8 = _w(0x3FA97B4B, 0x24760DEB)  # 4.97687799461593236017e-02
_AT9 = _w(0xBFA2B444, 0x2C6A6C2F)  # -3.65315727442169155270e-02
_AT10 = _w(0x3F90AD3A, 0xE322DA11)  # 1.62858201153657823623e-02
_TWO_66 = 2.0**66
_TWO_M27 = 2.0**-27
_PI = _w(0x400921FB, 0x54442D18)  # 3.1415926535897931160e+00
_PI_LO = _w(0x3CA1A626, 0x33145C07)  # 1.2246467991473531772e-16
_PIO2 = _ATAN_HI3
_PIO4 = _ATAN_HI1


@numba.njit(cache=True)
def atan(x: float) -> float:
    """The arc tangent in [-pi/2, pi/2], within 1 ulp (fdlibm's ``atan``)."""
    if x != x:
        return x + x
    ax = abs(x)
    if ax >= _TWO_66:
        return _ATAN_HI3 + _ATAN_LO3 if x > 0.0 else -_ATAN_HI3 - _ATAN_LO3
    part = -1
    t = x
    if ax < 0.4375:
        if ax < _TWO_M27:
            return x
    elif ax < 1.1875:
        if ax < 0.6875:
            part = 0
            t = (2.0 * ax - 1.0) / (2.0 + ax)
        else:
            part = 1
            t = (ax - 1.0) / (ax + 1.0)
    elif ax < 2.4375:
        part = 2
        t = (ax - 1.5) / (1.0 + 1.5 * ax)
    else:
        part = 3
        t = -1.0 / ax
    z = t * t
    w = z * z
    s1 = z * (_AT0 + w * (_AT2 + w * (_AT4 + w * (_AT6 + w * (_AT8 + w * _AT10)))))
    s2 = w * (_AT1 + w * (_AT3 + w * (_AT5 + w * (_AT7 + w * _AT9))))
    if part < 0:
        return t - t * (s1 + s2)
    if part == 0:
        hi, lo = _ATAN_HI0, _ATAN_LO0
    elif part == 1:
        hi, lo = _ATAN_HI1, _ATAN_LO1
    elif part == 2:
        hi, lo = _ATAN_HI2, _ATAN_LO2
    else:
        hi, lo = _ATAN_HI3, _ATAN_LO3
    z = hi - ((t * (s1 + s2) - lo) - t)
    return -z if x < 0.0 else z


@numba.njit(cache=True)
def atan2(y: float, x: float) -> float:
    """The angle of (x, y) in [-pi, pi], within 1 ulp, with C's special values (fdlibm's
    ``__ieee754_atan2``): signed zeros choose the side, ``atan2(0, -0) = pi``."""
    if x != x or y != y:
        return x + y
    if x == 1.0:
        return atan(y)
    m = (1 if math.copysign(1.0, y) < 0.0 else 0) | (2 if math.copysign(1.0, x) < 0.0 else 0)
    if y == 0.0:
        if m <= 1:
            return y
        return _PI if m == 2 else -_PI
    if x == 0.0:
        return -_PIO2 if y < 0.0 else _PIO2
    if math.isinf(x):  # m is 2 * (x < 0) + (y < 0)
        z = (3.0 * _PIO4 if m & 2 else _PIO4) if math.isinf(y) else (_PI if m & 2 else 0.0)
        return -z if m & 1 else z
    if math.isinf(y):
        return -_PIO2 if y < 0.0 else _PIO2
    k = (((_bits(y) >> 32) & 0x7FFFFFFF) - ((_bits(x) >> 32) & 0x7FFFFFFF)) >> 20  # about log2 |y/x|
    if k > 60:  # |y/x| > 2^60: pi/2 to the last bit
        z = _PIO2 + 0.5 * _PI_LO
        m &= 1
    elif x < 0.0 and k < -60:  # |y/x| < 2^-60 on the left: pi to the last bit
        z = 0.0
    else:
        z = atan(abs(y / x))
    if m == 0:
        return z
    if m == 1:
        return -z
    if m == 2:
        return _PI - (z - _PI_LO)
    return (z - _PI_LO) - _PI


# --------------------------------------------------------------------------------------------------
# asin (e_asin.c)

_PIO2_HI = _ATAN_HI3
_PIO2_LO = _ATAN_LO3
_PIO4_HI = _ATAN_HI1
_PS0 = _w(0x3FC55555, 0x55555555)  # 1.66666666666666657415e-01
_PS1 = _w(0xBFD4D612, 0x03EB6F7D)  # -3.25565818622400915405e-01
_PS2 = _w(0x3FC9C155, 0x0E884455)  # 2.01212532134862925881e-01
_PS3 = _w(0xBFA48228, 0xB5688F3B)  # -4.00555345006794114027e-02
_PS4 = _w(0x3F49EFE0, 0x7501B288)  # 7.91534994289814532176e-04
_PS5 = _w(0x3F023DE1, 0x0DFDF709)  # 3.47933107596021167570e-05
_QS1 = _w(0xC0033A27, 0x1C8A2D4B)  # -2.40339491173441421878e+00
_QS2 = _w(0x40002AE5, 0x9C598AC8)  # 2.02094576023350569471e+00
_QS3 = _w(0xBFE6066C, 0x1B8D0159)  # -6.88283971605453293030e-01
_QS4 = _w(0x3FB3B8C5, 0xB12E9282)  # 7.70381505559019352791e-02
_ASIN_NEAR_1 = _w(0x3FEF3333, 0)  # about 0.975


@numba.njit(cache=True)
def asin(x: float) -> float:
    """The arc sine in [-pi/2, pi/2], within 1 ulp (fdlibm's ``__ieee754_asin``); NaN outside [-1, 1]."""
    if x != x:
        return x + x
    ax = abs(x)
    if ax >= 1.0:
        if ax == 1.0:
            return x * _PIO2_HI + x * _PIO2_LO
        return math.nan
    if ax < 0.5:
        if ax < _TWO_M26:
            return x
        t = x * x
        p = t * (_PS0 + t * (_PS1 + t * (_PS2 + t * (_PS3 + t * (_PS4 + t * _PS5)))))
        q = 1.0 + t * (_QS1 + t * (_QS2 + t * (_QS3 + t * _QS4)))
        return x + x * (p / q)
    w = 1.0 - ax
    t = w * 0.5
    p = t * (_PS0 + t * (_PS1 + t * (_PS2 + t * (_PS3 + t * (_PS4 + t * _PS5)))))
    q = 1.0 + t * (_QS1 + t * (_QS2 + t * (_QS3 + t * _QS4)))
    s = math.sqrt(t)
    if ax >= _ASIN_NEAR_1:
        w = p / q
        t = _PIO2_HI - (2.0 * (s + s * w) - _PIO2_LO)
    else:
        w = _double(_bits(s) & ~0xFFFFFFFF)  # s with its low word cleared: w * w is exact
        c = (t - w * w) / (s + w)
        r = p / q
        p = 2.0 * s * r - (_PIO2_LO - 2.0 * c)
        q = _PIO4_HI - 2.0 * w
        t = _PIO4_HI - (p - q)
    return t if x > 0.0 else -t


# --------------------------------------------------------------------------------------------------
# Arrays


@numba.njit(cache=True)
def _exp_each(a: NDArray[np.float64]) -> NDArray[np.float64]:
    out = np.empty(a.size)
    for i in range(a.size):
        out[i] = exp(a[i])
    return out


@numba.njit(cache=True)
def _sincos_each(a: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    s = np.empty(a.size)
    c = np.empty(a.size)
    for i in range(a.size):
        s[i], c[i] = sincos(a[i])
    return s, c


@numba.njit(cache=True)
def _atan2_each(y: NDArray[np.float64], x: NDArray[np.float64]) -> NDArray[np.float64]:
    out = np.empty(y.size)
    for i in range(y.size):
        out[i] = atan2(y[i], x[i])
    return out


@numba.njit(cache=True)
def _asin_each(a: NDArray[np.float64]) -> NDArray[np.float64]:
    out = np.empty(a.size)
    for i in range(a.size):
        out[i] = asin(a[i])
    return out


@numba.njit(cache=True)
def _dot_1d(a: NDArray[np.float64], b: NDArray[np.float64]) -> float:
    s = 0.0
    for i in range(a.size):
        s += a[i] * b[i]
    return s


def _flat(a: ArrayLike) -> NDArray[np.float64]:
    """``a`` as a C-contiguous 1-D float64 array: the one layout the compiled loops take."""
    if type(a) is np.ndarray and a.dtype == np.float64 and a.ndim == 1 and a.flags.c_contiguous:
        return a
    return np.ascontiguousarray(a, dtype=np.float64).reshape(-1)


def exp_array(a: ArrayLike) -> NDArray[np.float64]:
    """:func:`exp` of every element of ``a``, in ``a``'s shape (float64)."""
    return _exp_each(_flat(a)).reshape(np.shape(a))


def sincos_array(a: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(:func:`sin`, :func:`cos`) of every element of ``a``, each in ``a``'s shape (float64)."""
    s, c = _sincos_each(_flat(a))
    return s.reshape(np.shape(a)), c.reshape(np.shape(a))


def atan2_array(y: ArrayLike, x: ArrayLike) -> NDArray[np.float64]:
    """:func:`atan2` element by element of ``y`` and ``x`` (broadcast together), float64."""
    yb, xb = np.broadcast_arrays(np.asarray(y, dtype=np.float64), np.asarray(x, dtype=np.float64))
    return _atan2_each(_flat(yb), _flat(xb)).reshape(yb.shape)


def asin_array(a: ArrayLike) -> NDArray[np.float64]:
    """:func:`asin` of every element of ``a``, in ``a``'s shape (float64)."""
    return _asin_each(_flat(a)).reshape(np.shape(a))


def dot(a: ArrayLike, b: ArrayLike) -> float:
    """``sum(a[i] * b[i])`` of two 1-D arrays of one length, summed in index order."""
    if np.ndim(a) != 1 or np.shape(a) != np.shape(b):
        raise ValueError(f"dot: two 1-D arrays of one length, not shapes {np.shape(a)} and {np.shape(b)}")
    return float(_dot_1d(_flat(a), _flat(b)))
