"""rampmerge.detmath: accurate against mpmath, the same bits compiled and in numpy, and a pinned digest.

The pinned digest is the point of the module: the values it gives for a fixed set of inputs are recorded once, and
any x86-64 CPU (any numpy SIMD level, any BLAS kernel, any glibc variant) must give them again
(tests/test_cpu_variants.py runs the toolkit's result paths under imitated CPUs).
"""

from __future__ import annotations

import hashlib
import math

import mpmath
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rampmerge import detmath
from rampmerge.detmath import scalar

mpmath.mp.prec = 120

REFERENCE = {
    "sin": mpmath.sin,
    "cos": mpmath.cos,
    "tan": mpmath.tan,
    "atan": mpmath.atan,
    "exp": mpmath.exp,
    "exp10": lambda x: mpmath.mpf(10) ** x,
    "expm1": mpmath.expm1,
    "tanh": mpmath.tanh,
    "log": mpmath.log,
    "log10": mpmath.log10,
    "log1p": mpmath.log1p,
    "softplus": lambda x: mpmath.log(1 + mpmath.exp(x)),
}
BOUND_ULP = {"tanh": 2.0, "log10": 2.0, "log1p": 2.0, "softplus": 2.5}
"""Measured maxima are below these (fdlibm's < 1 ulp for the rest); the test allows them."""
POSITIVE = ("log", "log10")


def _inputs(name: str) -> np.ndarray:
    rng = np.random.default_rng(7)
    if name in POSITIVE:
        return np.concatenate([10.0 ** rng.uniform(-300, 300, 400), rng.uniform(0.5, 2.0, 400), [1.0, 2.0, 10.0]])
    if name == "log1p":
        return np.concatenate([rng.uniform(-0.9, 3.0, 600), 10.0 ** rng.uniform(-20, 0, 200), [0.0]])
    wide = {"exp": 700.0, "exp10": 300.0, "expm1": 50.0, "tanh": 30.0, "softplus": 40.0}.get(name, 1e5)
    return np.concatenate([rng.uniform(-10.0, 10.0, 600), rng.uniform(-wide, wide, 200), rng.uniform(-1e-6, 1e-6, 50)])


def _ulps(got: float, exact: mpmath.mpf) -> float:
    e = float(exact)
    return float(abs((mpmath.mpf(got) - exact) / mpmath.mpf(math.ulp(e)))) if e != 0.0 else abs(got) / 5e-324


@pytest.mark.parametrize("name", list(REFERENCE))
def test_within_its_ulp_bound_of_the_exact_value(name):
    x = _inputs(name)
    got = getattr(detmath, name)(x)
    worst = max(_ulps(float(g), REFERENCE[name](mpmath.mpf(float(v)))) for g, v in zip(got, x, strict=True))
    assert worst < BOUND_ULP.get(name, 1.0)


def test_atan2_within_about_an_ulp_and_its_quadrants():
    rng = np.random.default_rng(8)
    y, x = rng.uniform(-5, 5, 800), rng.uniform(-5, 5, 800)
    got = detmath.atan2(y, x)
    worst = max(_ulps(float(g), mpmath.atan2(float(a), float(b))) for g, a, b in zip(got, y, x, strict=True))
    assert worst < 1.5
    inf, pi = math.inf, math.pi
    cases = [(0.0, 1.0), (-0.0, 1.0), (0.0, -1.0), (-0.0, -1.0), (1.0, 0.0), (-1.0, -0.0), (inf, inf), (-inf, -inf)]
    cases += [(1.0, inf), (1.0, -inf), (-1.0, -inf), (inf, 1.0), (-inf, -3.0)]
    for a, b in cases:
        want = math.atan2(a, b)  # exact in these cases on any C library
        assert scalar.atan2(a, b) == want and math.copysign(1, scalar.atan2(a, b)) == math.copysign(1, want)
    assert scalar.atan2(2.0, -2.0) == 3 * pi / 4 or abs(scalar.atan2(2.0, -2.0) - 3 * pi / 4) <= math.ulp(3 * pi / 4)


@pytest.mark.parametrize("name", list(REFERENCE))
def test_special_values(name):
    fn = getattr(scalar, name)
    assert math.isnan(fn(math.nan))
    if name in ("sin", "cos", "tan"):
        assert math.isnan(fn(math.inf)) and math.isnan(fn(2.0**30))
        assert fn(0.0) == (1.0 if name == "cos" else 0.0)
    if name in ("exp", "exp10"):
        assert (fn(math.inf), fn(-math.inf), fn(0.0), fn(800.0), fn(-800.0)) == (math.inf, 0.0, 1.0, math.inf, 0.0)
    if name in POSITIVE:
        assert (fn(0.0), fn(math.inf), fn(1.0)) == (-math.inf, math.inf, 0.0) and math.isnan(fn(-1.0))
    if name == "tanh":
        assert (fn(math.inf), fn(-math.inf), fn(40.0)) == (1.0, -1.0, 1.0)
    if name == "expm1":
        assert (fn(math.inf), fn(-math.inf), fn(0.0)) == (math.inf, -1.0, 0.0)


def _bits(values: np.ndarray) -> bytes:
    """The bits of the values, signed zeros kept; NaN payloads are not results (every NaN reads as one)."""
    a = np.array(values, dtype=np.float64)
    a[np.isnan(a)] = np.nan
    return a.view(np.int64).tobytes()


@settings(max_examples=200, deadline=None)
@given(st.floats(allow_nan=True, allow_infinity=True, width=64), st.floats(allow_nan=True, width=64))
def test_compiled_scalar_and_array_functions_are_numpy_reference_bit_for_bit(x, y):
    for name in REFERENCE:
        ref = getattr(detmath.reference, name)(np.array([x]))
        assert _bits(getattr(detmath, name)(np.array([x]))) == _bits(ref), name
        assert _bits(np.array([getattr(scalar, name)(x)])) == _bits(ref), name
    for name in ("atan2", "hypot"):
        ref = getattr(detmath.reference, name)(np.array([x]), np.array([y]))
        assert _bits(getattr(detmath, name)(x, y)) == _bits(ref), name
        assert _bits(np.array([getattr(scalar, name)(x, y)])) == _bits(ref), name


def test_compiled_arrays_equal_the_reference_on_a_wide_draw():
    rng = np.random.default_rng(9)
    x = np.concatenate([rng.uniform(-30, 30, 3000), 10.0 ** rng.uniform(-300, 300, 1000), [0.0, -0.0, math.inf]])
    for name in REFERENCE:
        arg = np.abs(x) if name in POSITIVE else x
        assert _bits(getattr(detmath, name)(arg)) == _bits(getattr(detmath.reference, name)(arg)), name
    assert _bits(detmath.atan2(x, x[::-1])) == _bits(detmath.reference.atan2(x, x[::-1]))


def test_the_kernels_call_the_same_compiled_functions():
    from rampmerge.v2x import channel_kernels, rng_kernels

    assert channel_kernels.dm_log10 is detmath.compiled_scalar().log10
    assert rng_kernels.dm_cos is scalar.cos


def test_dense_sums_left_to_right_like_its_numpy_reference():
    rng = np.random.default_rng(10)
    h, w = rng.standard_normal((5, 3, 64)), rng.standard_normal((16, 64))
    assert _bits(detmath.dense(h, w)) == _bits(detmath.dense_reference(h, w))
    assert np.allclose(detmath.dense(h, w), h @ w.T, rtol=0, atol=1e-12)
    # by hand: ((0 + 1e16) + 1) - 1e16 is 0 left to right (pairwise or BLAS orders may give 2 or 1)
    assert detmath.dense(np.array([1e16, 1.0, -1e16, 1.0]), np.ones((1, 4)))[0] == 1.0


def test_numpy_face_takes_array_likes_and_gives_numpy_scalars():
    assert isinstance(detmath.sin(0.5), np.float64) and detmath.sin(0.5) == scalar.sin(0.5)
    assert detmath.cos([0.0, 1.0]).shape == (2,)
    assert detmath.atan2(np.zeros((2, 3)), 1.0).shape == (2, 3)


PINNED = "b4ced9ebf1b1085e"


def pinned_digest() -> str:
    """Every function on a fixed input set (two seeded draws and the special values), by its bits."""
    rng = np.random.default_rng(2026)
    x = np.concatenate([rng.uniform(-20, 20, 5000), rng.standard_normal(5000), [0.0, -0.0, 1e-310, math.inf]])
    h = hashlib.sha256()
    for name in REFERENCE:
        h.update(_bits(getattr(detmath, name)(np.abs(x) if name in POSITIVE else x)))
    h.update(_bits(detmath.atan2(x, x[::-1])))
    h.update(_bits(detmath.hypot(x[:-1], x[-2::-1])))
    return h.hexdigest()[:16]


def test_pinned_digest_holds_on_every_cpu():
    """Recorded on the machine that wrote the module; every x86-64 CPU must give these bits (re-record only with a
    reason in docs/reference.md: it means every result of the toolkit moves)."""
    assert pinned_digest() == PINNED
