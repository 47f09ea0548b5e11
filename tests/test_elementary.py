"""mlflc.elementary against NumPy's library functions, and its one source over scalars and arrays.

The functions are fdlibm's algorithms in plain IEEE arithmetic (paper-notes E23); NumPy's
``sin``, ``cos``, ``exp`` and ``log`` (the C library's, or SVML's where the CPU has AVX-512)
are within about half an ulp of the true value, so agreement to 1 ulp (3 for the hyperbolic
functions, which combine several roundings) bounds our error at about 1.5 ulp.
"""

import math

import numpy as np
import pytest

from mlflc import elementary
from mlflc._jit import interpreted

RNG = np.random.default_rng(20261222)
#: The walk's angles and rates: a step swings ±35°, a fall is stopped at a right angle; the
#: multiples of π/4 are where the reduction by π/2 is closest to cancellation.
WALK_ANGLES = np.concatenate(
    [RNG.uniform(-2 * np.pi, 2 * np.pi, 200_000), np.arange(-400, 401) * (np.pi / 4), [0.0, 1e-300, -1e-12]]
)
LARGE_ANGLES = RNG.uniform(-1e5, 1e5, 50_000)


def ulps(got, expected):
    """|got − expected| in units of the last place of expected."""
    expected = np.asarray(expected, dtype=float)
    return np.abs(np.asarray(got, dtype=float) - expected) / np.spacing(np.abs(expected))


@pytest.mark.parametrize("angles", [WALK_ANGLES, LARGE_ANGLES], ids=["walk", "large"])
def test_sincos_is_within_one_ulp_of_the_library(angles):
    s, c = elementary.sincos_array(angles)
    assert ulps(s, np.sin(angles)).max() <= 1.0
    assert ulps(c, np.cos(angles)).max() <= 1.0


def test_sincos_of_a_float_is_the_bits_of_the_array_version():
    s, c = elementary.sincos_array(WALK_ANGLES)
    sincos = interpreted(elementary.sincos)
    for i in [*RNG.choice(WALK_ANGLES.size, 2000, replace=False), *range(WALK_ANGLES.size - 804, WALK_ANGLES.size)]:
        assert sincos(float(WALK_ANGLES[i])) == (s[i], c[i]), WALK_ANGLES[i]


def test_sincos_of_non_finite_is_nan():
    with np.errstate(invalid="ignore"):
        for value in (math.inf, -math.inf, math.nan):
            assert all(math.isnan(v) for v in elementary.sincos_array(value))
            assert all(math.isnan(v) for v in interpreted(elementary.sincos)(value))


def test_exp_log_expm1_hyperbolic_against_the_library():
    x = np.concatenate([RNG.uniform(-745, 709, 20_000), RNG.uniform(-1, 1, 20_000), [0.0, -1e-300, 1e-12]])
    assert ulps([interpreted(elementary.exp)(v) for v in x], np.exp(x)).max() <= 1.0
    assert ulps([interpreted(elementary.expm1)(v) for v in x], np.expm1(x)).max() <= 2.0
    positive = np.concatenate([np.exp(RNG.uniform(-700, 700, 20_000)), RNG.uniform(0.5, 2.0, 20_000), [5e-324]])
    assert ulps([interpreted(elementary.log)(v) for v in positive], np.log(positive)).max() <= 1.0
    assert ulps([interpreted(elementary.log10)(v) for v in positive], np.log10(positive)).max() <= 2.0
    h = np.array([interpreted(elementary.hyperbolic)(v) for v in x[20_000:40_000] * 30])
    for column, reference in enumerate((np.sinh, np.cosh, np.tanh)):
        assert ulps(h[:, column], reference(x[20_000:40_000] * 30)).max() <= 3.0


def test_acos_against_the_library():
    x = np.concatenate([RNG.uniform(-1, 1, 100_000), [-1.0, 1.0, 0.5, -0.5, 0.0, 1e-300]])
    assert ulps([interpreted(elementary.acos)(v) for v in x], np.arccos(x)).max() <= 1.0
    assert math.isnan(interpreted(elementary.acos)(1.0 + 2**-52))


def test_edge_values():
    exp, log = interpreted(elementary.exp), interpreted(elementary.log)
    assert exp(1000.0) == math.inf and exp(-1000.0) == 0.0 and math.isnan(exp(math.nan))
    assert log(0.0) == -math.inf and math.isnan(log(-1.0)) and log(math.inf) == math.inf
    assert interpreted(elementary.hyperbolic)(40.0) == (0.5 * exp(40.0), 0.5 * exp(40.0), 1.0)


@pytest.mark.parametrize("name", ["sincos", "exp", "log", "expm1", "hyperbolic", "acos"])
def test_compiled_and_interpreted_versions_agree(name):
    # This process's build may use fast-math, which lets LLVM fuse multiply-adds: agreement to an
    # ulp or two here; the same bits without fast-math are checked by tests/test_exact.py.
    compiled, python = getattr(elementary, name), interpreted(getattr(elementary, name))
    values = RNG.uniform(0.01, 0.99, 200) if name == "acos" else RNG.uniform(0.01, 5.0, 200)
    for v in values:
        np.testing.assert_allclose(np.ravel(compiled(float(v))), np.ravel(python(float(v))), rtol=4e-16, atol=0)
