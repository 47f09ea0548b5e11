"""sin, cos, exp, log and arccos in IEEE arithmetic alone, the same bits on every CPU (paper-notes E23).

The library versions differ from machine to machine: glibc picks another ``sin``, ``exp``,
``log``, ``acos`` or ``pow`` on a CPU with FMA, NumPy computes ``np.sin`` of an array with
AVX-512 code where the CPU has it and with the C library where it does not, and both round
some results differently. The closed loop amplifies one such rounding to a different walk
(E14), so a kernel built without fast-math gave other touchdown times on another CPU. These
functions use only +, −, ×, ÷, √, ``floor``, ``frexp`` and ``ldexp``, each exact or rounded as
IEEE 754 prescribes, so they give the same bits wherever they run: in the compiled kernel, in
the interpreter (:func:`mlflc._jit.interpreted`) and, for :func:`sincos_array`, over NumPy arrays.

The algorithms are those of fdlibm (Sun Microsystems, 1993; the FreeBSD versions): a
Cody–Waite reduction by π/2 or ln 2 with a constant split so that its products are exact,
then the minimax polynomials of ``k_sin.c``, ``k_cos.c``, ``e_exp.c``, ``e_log.c`` and ``e_acos.c``.

Accuracy (``tests/test_elementary.py``, against NumPy over the walk's range and beyond): sin
and cos within 1 ulp of the library for |x| ≤ 10⁵ rad (the reduction stays exact up to about
8·10⁵ rad; past it the error grows with |x|, a walk has fallen long before); exp and log
within 1 ulp everywhere they are finite, arccos within 1 ulp on [−1, 1].

References
----------
Sun Microsystems, fdlibm 5.3 (``e_rem_pio2.c``, ``k_sin.c``, ``k_cos.c``, ``e_exp.c``, ``e_log.c``,
``e_acos.c``).
W. J. Cody and W. Waite, *Software Manual for the Elementary Functions*, Prentice-Hall, 1980.

Examples
--------
>>> from mlflc.elementary import sincos_array
>>> s, c = sincos_array([0.5, 4.0])
>>> [float(v) for v in s], [float(v) for v in c]
([0.479425538604203, -0.7568024953079282], [0.8775825618903728, -0.6536436208636119])
"""

from __future__ import annotations

import math

import numpy as np

from ._jit import jit

# π/2 as PIO2_1 + PIO2_2 + PIO2_2T, the first two of 33 bits (fdlibm's pio2_1, pio2_2, pio2_2t):
# n·PIO2_1 and n·PIO2_2 are exact for |n| < 2^20.
INV_PIO2 = 6.36619772367581382433e-01
PIO2_1 = 1.57079632673412561417e00
PIO2_2 = 6.07710050630396597660e-11
PIO2_2T = 2.02226624879595063154e-21

# k_sin.c and k_cos.c: minimax polynomials on [−π/4, π/4].
S1, S2, S3 = -1.66666666666666324348e-01, 8.33333333332248946124e-03, -1.98412698298579493134e-04
S4, S5, S6 = 2.75573137070700676789e-06, -2.50507602534068634195e-08, 1.58969099521155010221e-10
C1, C2, C3 = 4.16666666666666019037e-02, -1.38888888888741095749e-03, 2.48015872894767294178e-05
C4, C5, C6 = -2.75573143513906633035e-07, 2.08757232129817482790e-09, -1.13596475577881948265e-11

# e_exp.c and e_log.c: ln 2 split so that k·LN2_HI is exact, and the minimax polynomials.
LN2_HI, LN2_LO = 6.93147180369123816490e-01, 1.90821492927058770002e-10
INV_LN2 = 1.44269504088896338700e00
P1, P2, P3 = 1.66666666666666019037e-01, -2.77777777770155933842e-03, 6.61375632143793436117e-05
P4, P5 = -1.65339022054652515390e-06, 4.13813679705723846039e-08
LG1, LG2, LG3 = 6.666666666666735130e-01, 3.999999999940941908e-01, 2.857142874366239149e-01
LG4, LG5, LG6 = 2.222219843214978396e-01, 1.818357216161805012e-01, 1.531383769920937332e-01
LG7 = 1.479819860511658591e-01
SQRT_HALF = 7.07106781186547524401e-01
# e_acos.c: π/2 as PIO2_HI + PIO2_LO, and the rational approximation of (asin √z − √z)/√z³.
PIO2_HI, PIO2_LO = 1.57079632679489655800e00, 6.12323399573676603587e-17
PI = 3.14159265358979311600e00
PS0, PS1, PS2 = 1.66666666666666657415e-01, -3.25565818622400915405e-01, 2.01212532134862925881e-01
PS3, PS4, PS5 = -4.00555345006794114027e-02, 7.91534994289814532176e-04, 3.47933107596021167570e-05
QS1, QS2 = -2.40339491173441421878e00, 2.02094576023350569471e00
QS3, QS4 = -6.88283971605453293030e-01, 7.70381505559019352791e-02
#: Dekker's splitter 2^27 + 1: SPLIT·x − (SPLIT·x − x) is x's leading 26 bits, exactly.
SPLIT = 134217729.0
INV_LN10 = 4.34294481903251827651e-01
#: exp overflows above this and underflows to 0 below EXP_UNDERFLOW.
EXP_OVERFLOW = 7.09782712893383973096e02
EXP_UNDERFLOW = -7.45133219101941108420e02


@jit(inline=True)
def _reduced_sincos(y, tail):
    """(sin, cos) of y + tail, |y| ≲ π/4, tail ≪ ulp(y): fdlibm's ``__kernel_sin``, ``__kernel_cos``."""
    z = y * y
    v = z * y
    s = y - ((z * (0.5 * tail - v * (S2 + z * (S3 + z * (S4 + z * (S5 + z * S6))))) - tail) - v * S1)
    hz = 0.5 * z
    one_minus = 1.0 - hz
    cos_poly = z * (C1 + z * (C2 + z * (C3 + z * (C4 + z * (C5 + z * C6)))))
    return s, one_minus + (((1.0 - one_minus) - hz) + (z * cos_poly - y * tail))


@jit
def _reduction(x, n):
    """y, tail with y + tail = x − n π/2 to about 1e-36 rad: two rounds of fdlibm's reduction."""
    t = x - n * PIO2_1
    w = n * PIO2_2
    r = t - w
    w = n * PIO2_2T - ((t - r) - w)
    y = r - w
    return y, (r - y) - w


@jit
def _by_quadrant(n, s, c):
    """sin and cos of x = n π/2 + y from s = sin y, c = cos y.

    sin x is ±s or ±c by the quadrant n mod 4, cos x that of n + 1; selected by arithmetic
    (exact: it multiplies by 0 or ±1), so that it also runs over arrays.
    """
    quadrant = n - 4.0 * np.floor(0.25 * n)
    next_quadrant = quadrant + 1.0 - 4.0 * np.floor(0.25 * (quadrant + 1.0))
    odd = quadrant - 2.0 * np.floor(0.5 * quadrant)
    sign_sin = 1.0 - 2.0 * np.floor(0.5 * quadrant)
    sign_cos = 1.0 - 2.0 * np.floor(0.5 * next_quadrant)
    return sign_sin * ((1.0 - odd) * s + odd * c), sign_cos * ((1.0 - odd) * c + odd * s)


@jit
def _reduced_and_placed(x, n):
    """:func:`sincos` of an x beyond ±π/4: reduced by n π/2, then placed by the quadrant."""
    y, tail = _reduction(x, n)
    s, c = _reduced_sincos(y, tail)
    return _by_quadrant(n, s, c)


@jit(inline=True)
def sincos(x):
    """(sin x, cos x) of a float, in IEEE arithmetic alone.

    Parameters
    ----------
    x : float
        Angle, rad.

    Returns
    -------
    sin, cos : float
    """
    n = np.floor(x * INV_PIO2 + 0.5)
    if n == 0.0:  # |x| ≲ π/4, every angle of a walk: no reduction, no quadrant (inlined where called)
        return _reduced_sincos(x, 0.0)
    return _reduced_and_placed(x, n)


def sincos_array(x):
    """:func:`sincos` elementwise over an array, the same bits (but for the sign of a zero).

    Parameters
    ----------
    x : array_like
        Angles, rad.

    Returns
    -------
    sin, cos : ndarray
    """
    x = np.asarray(x, dtype=float)
    n = np.floor(x * INV_PIO2 + 0.5)
    y, tail = _reduction.py_func(x, n)
    s, c = _reduced_sincos.py_func(y, tail)
    return _by_quadrant.py_func(n, s, c)


@jit
def sin(x):
    """sin x (see :func:`sincos`).

    Parameters
    ----------
    x : float
        The angle, rad.

    Returns
    -------
    float
        sin x, in IEEE arithmetic alone.
    """
    return sincos(x)[0]


@jit
def cos(x):
    """cos x (see :func:`sincos`).

    Parameters
    ----------
    x : float
        The angle, rad.

    Returns
    -------
    float
        cos x, in IEEE arithmetic alone.
    """
    return sincos(x)[1]


@jit
def exp(x):
    """e^x of a float, in IEEE arithmetic alone (fdlibm's ``e_exp.c``).

    Parameters
    ----------
    x : float

    Returns
    -------
    float
        inf above :data:`EXP_OVERFLOW`, 0 below :data:`EXP_UNDERFLOW`, NaN for NaN.
    """
    if x != x:
        return x
    if x > EXP_OVERFLOW:
        return math.inf
    if x < EXP_UNDERFLOW:
        return 0.0
    k = math.floor(x * INV_LN2 + 0.5)
    hi = x - k * LN2_HI
    lo = k * LN2_LO
    r = hi - lo
    t = r * r
    c = r - t * (P1 + t * (P2 + t * (P3 + t * (P4 + t * P5))))
    y = 1.0 - ((lo - (r * c) / (2.0 - c)) - hi)
    return math.ldexp(y, int(k))


@jit
def log(x):
    """Natural logarithm of a float, in IEEE arithmetic alone (fdlibm's ``e_log.c``).

    Parameters
    ----------
    x : float

    Returns
    -------
    float
        −inf at 0, NaN below 0 or for NaN, inf at inf.
    """
    if not x > 0.0:
        return -math.inf if x == 0.0 else math.nan
    if x == math.inf:
        return x
    m, e = math.frexp(x)
    if m < SQRT_HALF:
        m *= 2.0
        e -= 1
    f = m - 1.0
    dk = float(e)
    hfsq = 0.5 * f * f
    s = f / (2.0 + f)
    z = s * s
    w = z * z
    t1 = w * (LG2 + w * (LG4 + w * LG6))
    t2 = z * (LG1 + w * (LG3 + w * (LG5 + w * LG7)))
    return dk * LN2_HI - ((hfsq - (s * (hfsq + (t2 + t1)) + dk * LN2_LO)) - f)


@jit
def _asin_ratio(z):
    """fdlibm's R(z) = p(z)/q(z), with asin √z = √z + √z³ R(z) for 0 ≤ z ≤ ½."""
    p = z * (PS0 + z * (PS1 + z * (PS2 + z * (PS3 + z * (PS4 + z * PS5)))))
    return p / (1.0 + z * (QS1 + z * (QS2 + z * (QS3 + z * QS4))))


@jit
def acos(x):
    """arccos x of a float in [−1, 1], rad, in IEEE arithmetic alone (fdlibm's ``e_acos.c``).

    Parameters
    ----------
    x : float

    Returns
    -------
    float
        In [0, π]; NaN outside [−1, 1].
    """
    if not abs(x) < 1.0:
        if x == 1.0:
            return 0.0
        return PI + 2.0 * PIO2_LO if x == -1.0 else math.nan
    if abs(x) < 0.5:
        return PIO2_HI - (x - (PIO2_LO - x * _asin_ratio(x * x)))
    if x < 0.0:
        z = (1.0 + x) * 0.5
        s = math.sqrt(z)
        return PI - 2.0 * (s + (_asin_ratio(z) * s - PIO2_LO))
    z = (1.0 - x) * 0.5
    s = math.sqrt(z)
    head = SPLIT * s - (SPLIT * s - s)  # s's leading bits, so that head² is exact
    correction = (z - head * head) / (s + head)
    return 2.0 * (head + (_asin_ratio(z) * s + correction))


@jit
def log10(x):
    """log₁₀ x, from :func:`log`.

    Parameters
    ----------
    x : float
        The argument.

    Returns
    -------
    float
        log x divided by ln 10 (−inf at 0, NaN below 0, as :func:`log`).
    """
    return log(x) * INV_LN10


@jit
def expm1(x):
    """e^x − 1, accurate also for small |x| (Kahan's correction of :func:`exp`).

    Parameters
    ----------
    x : float
        The exponent.

    Returns
    -------
    float
        e^x − 1; x itself where e^x rounds to 1 or overflows, −1 where it rounds to 0.
    """
    u = exp(x)
    if u == 1.0 or u == math.inf:
        return x
    if u - 1.0 == -1.0:
        return -1.0
    return (u - 1.0) * (x / log(u))  # x / log u ≈ 1 first: (u − 1)·x overflows near x = 709


@jit
def hyperbolic(x):
    """(sinh x, cosh x, tanh x) of a float, from one :func:`expm1` (accurate also near 0).

    Parameters
    ----------
    x : float

    Returns
    -------
    sinh, cosh, tanh : float
    """
    a = abs(x)  # from e^|x|: e^−|x| as 1 + expm1 would cancel
    sign = 1.0 if x >= 0.0 else -1.0
    if a > 22.0:  # e^−2|x| is below half an ulp of 1: tanh is ±1, sinh is ±cosh
        half = 0.5 * exp(a)
        return sign * half, half, sign
    em1 = expm1(a)
    e = em1 + 1.0
    sinh = 0.5 * (em1 + em1 / e)
    cosh = 0.5 * (e + 1.0 / e)
    return sign * sinh, cosh, sign * (sinh / cosh)
