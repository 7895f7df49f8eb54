"""The inline sin/cos of :mod:`quadtrack.mathfn` against libm, as the engines compile it."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from quadtrack.jit import kernel
from quadtrack.mathfn import (
    PIO2_1,
    PIO2_2,
    PIO2_3,
    REDUCTION_LIMIT,
    TANH_C,
    TANH_SMALL,
    TINY,
    bits_float,
    cos_lanes,
    float_bits,
    float_int,
    int_float,
    log_lanes,
    sin_lanes,
    sincos,
    sincos_lanes,
    tan_lanes,
    tanh,
    tanh_lanes,
)
from quadtrack.model.rotations import attitude_trig, wrap_angle


@kernel(inline=False)
def _sincos_many(xs, out):
    # through attitude_trig: inlined with the project's fast-math flags, as in the engines
    for i in range(xs.shape[0]):
        tr = attitude_trig(xs[i], 0.5 * xs[i], -xs[i])
        out[i, 0], out[i, 1] = tr[0], tr[1]
        out[i, 2], out[i, 3] = tr[2], tr[3]
        out[i, 4], out[i, 5] = tr[4], tr[5]


def _errors(xs: np.ndarray) -> np.ndarray:
    out = np.empty((xs.size, 6))
    _sincos_many(xs, out)
    ref = np.array([[math.sin(x), math.cos(x), math.sin(0.5 * x), math.cos(0.5 * x),
                     math.sin(-x), math.cos(-x)] for x in xs])
    return np.abs(out - ref)


@pytest.mark.parametrize("span", [1.0, 4.0, 100.0, 1e4, 0.99 * REDUCTION_LIMIT])
def test_within_one_ulp_of_one_over_the_reduction_range(span):
    xs = np.random.default_rng(7).uniform(-span, span, 20000)
    assert _errors(xs).max() <= 2.3e-16  # 1 ulp of numbers in [0.5, 1)


@given(st.floats(-1e5, 1e5, allow_nan=False))
def test_sincos_matches_libm(x):
    s, c = sincos(x)
    assert abs(s - math.sin(x)) <= 2.3e-16
    assert abs(c - math.cos(x)) <= 2.3e-16
    assert abs(s * s + c * c - 1.0) <= 5e-16


def test_quadrant_boundaries_and_signs():
    for k in range(-8, 9):
        for d in (-1e-12, 0.0, 1e-12):
            x = k * math.pi / 4 + d
            s, c = sincos(x)
            assert abs(s - math.sin(x)) <= 2.3e-16 and abs(c - math.cos(x)) <= 2.3e-16
    assert sincos(0.0) == (0.0, 1.0)
    assert sincos(1e-300) == (1e-300, 1.0)


def test_large_and_non_finite_arguments_go_to_libm():
    for x in (REDUCTION_LIMIT, -3.3e7, 1e300):
        assert sincos(x) == (math.sin(x), math.cos(x))
    for x in (math.nan, math.inf, -math.inf):
        s, c = sincos(x)
        assert math.isnan(s) and math.isnan(c)


def test_pi_over_two_split():
    # the parts add to π/2 (checked in exact rational arithmetic against a 60-digit π)
    from fractions import Fraction

    pi60 = Fraction("3.14159265358979323846264338327950288419716939937510582097494")
    err = Fraction(PIO2_1) + Fraction(PIO2_2) + Fraction(PIO2_3) - pi60 / 2
    assert abs(float(err)) < 1e-36
    for part in (PIO2_1, PIO2_2):  # 33 significant bits: k·part exact for |k| < 2**20
        m, _ = math.frexp(part)
        assert (m * 2**33).is_integer()


# --- the branch-free variants for lane loops (issue 14) -----------------------------------------
@kernel(inline=False, cache=False)  # not cached: the test reads its machine code
def _tanh_many(xs, out):
    for i in range(xs.shape[0]):
        out[i] = tanh_lanes(xs[i])


@kernel(inline=False, cache=False)  # not cached: the test reads its machine code
def _sincos_lanes_many(xs, s, c):
    for i in range(xs.shape[0]):
        s[i], c[i] = sincos_lanes(xs[i])


@kernel(inline=False)
def _sincos_many_scalar(xs, s, c):
    for i in range(xs.shape[0]):
        s[i], c[i] = sincos(xs[i])


def _tanh_ulps(xs: np.ndarray) -> np.ndarray:
    out = np.empty_like(xs)
    _tanh_many(xs, out)
    ref = np.tanh(xs)
    return np.abs(out - ref) / np.spacing(np.abs(ref))


@pytest.mark.parametrize("span", [1e-3, TANH_SMALL, 1.0, 3.0, 10.0, 19.0, 40.0])
def test_tanh_lanes_within_3_ulp_of_libm(span):
    """Measured: ≤ 1 ulp below 0.4 (Taylor), ≤ 3 ulp above (exponential form)."""
    xs = np.random.default_rng(11).uniform(-span, span, 100_000)
    assert _tanh_ulps(xs).max() <= 3.0


@given(st.floats(allow_nan=False, allow_infinity=True))
def test_tanh_lanes_matches_libm_everywhere(x):
    got = _tanh_ulps(np.array([x]))[0]
    assert got <= 3.0 or abs(x) < 1e-300  # subnormal results: spacing is absolute there


def test_tanh_lanes_edges():
    xs = np.array([0.0, 1e-300, -5e-324, TANH_SMALL, -TANH_SMALL, np.nextafter(TANH_SMALL, 0),
                   19.1, -19.1, 1e300, math.inf, -math.inf, math.nan])
    out = np.empty_like(xs)
    _tanh_many(xs, out)
    np.testing.assert_array_equal(out[:3], xs[:3])  # tanh x = x for tiny x
    assert np.all(_tanh_ulps(xs[3:6]) <= 3.0)
    np.testing.assert_array_equal(out[6:11], [1.0, -1.0, 1.0, 1.0, -1.0])
    assert math.isnan(out[11])


@kernel(inline=False)
def _tanh_scalar_many(xs, out):
    for i in range(xs.shape[0]):
        out[i] = tanh(xs[i])


def _ulps_from_exact(got: np.ndarray, xs: np.ndarray) -> np.ndarray:
    """|got − tanh x| in ulp of tanh x, against tanh in x87 extended precision (64-bit
    significand: 2⁻¹¹ ulp of a double)."""
    exact = np.tanh(xs.astype(np.longdouble))
    return (np.abs(got.astype(np.longdouble) - exact)
            / np.spacing(np.abs(exact.astype(np.float64))).astype(np.longdouble)).astype(float)


@pytest.mark.skipif(np.finfo(np.longdouble).nmant < 63, reason="needs x87 extended precision")
@pytest.mark.parametrize("span", [1e-6, 1e-3, 0.05, 0.2, TANH_SMALL])
def test_tanh_series_is_within_0p7_ulp_of_tanh(span):
    """The inline series (the scalar engines' γ+) is at least as accurate as libm's tanh
    below 0.4 (measured: ≤ 0.64 ulp, glibc's 1.46–2.15 ulp on these draws)."""
    xs = np.random.default_rng(5).uniform(-span, span, 200_000)
    got = np.empty_like(xs)
    _tanh_scalar_many(xs, got)
    assert _ulps_from_exact(got, xs).max() <= 0.7
    libm = np.array([math.tanh(v) for v in xs])  # glibc: up to 2.2 ulp on these draws
    assert _ulps_from_exact(got, xs).max() <= _ulps_from_exact(libm, xs).max()


def test_tanh_is_libm_above_the_series_and_the_lane_form_below():
    """One series: :func:`tanh_lanes` (Horner) and :func:`tanh` (Estrin) agree within an ulp
    below 0.4; at and above 0.4, and for non-finite x, :func:`tanh` is libm's bit for bit."""
    rng = np.random.default_rng(6)
    below = np.concatenate([rng.uniform(-TANH_SMALL, TANH_SMALL, 50_000),
                            [0.0, 1e-300, -5e-324, np.nextafter(TANH_SMALL, 0)]])
    got, lanes = np.empty_like(below), np.empty_like(below)
    _tanh_scalar_many(below, got)
    _tanh_many(below, lanes)
    assert np.all(np.abs(got - lanes) <= np.spacing(np.abs(lanes)))
    assert np.mean(got == lanes) > 0.5  # the same series, rounded differently now and then
    above = np.concatenate([rng.uniform(TANH_SMALL, 25.0, 50_000) * rng.choice([-1, 1], 50_000),
                            [TANH_SMALL, -TANH_SMALL, 1e300, math.inf, -math.inf]])
    got = np.empty_like(above)
    _tanh_scalar_many(above, got)
    np.testing.assert_array_equal(got, [math.tanh(v) for v in above])  # numpy's is not libm's
    nan = np.array([math.nan])
    _tanh_scalar_many(nan, nan)
    assert math.isnan(nan[0])


def test_tanh_taylor_coefficients_are_the_series():
    # tanh x = x − x³/3 + 2x⁵/15 − 17x⁷/315 + 62x⁹/2835 − …
    np.testing.assert_allclose(TANH_C[:4], [-1 / 3, 2 / 15, -17 / 315, 62 / 2835], rtol=1e-15)


def test_sincos_lanes_equals_sincos_and_libm():
    """The select version is sincos (same reduction and polynomials) for |x| < 1e5, away
    from the ties of the rounding; NaN for non-finite x."""
    xs = np.random.default_rng(5).uniform(-0.99 * REDUCTION_LIMIT, 0.99 * REDUCTION_LIMIT,
                                          50_000)
    xs[:20_000] *= 1e-4  # small arguments too
    s1, c1, s2, c2 = (np.empty_like(xs) for _ in range(4))
    _sincos_lanes_many(xs, s1, c1)
    _sincos_many_scalar(xs, s2, c2)
    np.testing.assert_array_equal(s1, s2)
    np.testing.assert_array_equal(c1, c2)
    assert np.abs(s1 - np.sin(xs)).max() <= 2.3e-16 and np.abs(c1 - np.cos(xs)).max() <= 2.3e-16
    bad = np.array([math.nan, math.inf, -math.inf])
    s, c = np.empty(3), np.empty(3)
    _sincos_lanes_many(bad, s, c)
    assert np.all(np.isnan(s)) and np.all(np.isnan(c))


@given(st.floats(-1e5, 1e5, allow_nan=False))
def test_sincos_lanes_matches_libm(x):
    s, c = sincos_lanes(x)
    assert abs(s - math.sin(x)) <= 2.3e-16 and abs(c - math.cos(x)) <= 2.3e-16


@kernel(inline=False, cache=False)  # not cached: a test reads its machine code
def _log_lanes_many(xs, out):
    for i in range(xs.shape[0]):
        out[i] = log_lanes(xs[i])


def _log_ulps(xs: np.ndarray) -> np.ndarray:
    out = np.empty_like(xs)
    _log_lanes_many(xs, out)
    ref = np.log(xs)
    return np.abs(out - ref) / np.spacing(np.abs(ref))


@pytest.mark.parametrize("lo, hi", [(0.5, 2.0), (np.sqrt(0.5) - 1e-3, np.sqrt(0.5) + 1e-3),
                                    (1.0 - 1e-6, 1.0 + 1e-6), (1e-300, 1.0), (1.0, 1e300)])
def test_log_lanes_within_one_ulp_of_libm(lo, hi):
    """Measured ≤ 1 ulp, the bound of fdlibm's e_log.c (whose decomposition it uses)."""
    rng = np.random.default_rng(13)
    xs = np.exp(rng.uniform(np.log(lo), np.log(hi), 100_000))
    assert _log_ulps(xs).max() <= 1.0


@given(st.floats(min_value=0.0, exclude_min=True, allow_infinity=False))
def test_log_lanes_matches_libm_everywhere(x):
    # subnormals included (scaled by 2⁵⁴ first); near x = 1 ln x → 0 and 1 ulp is relative
    assert _log_ulps(np.array([x]))[0] <= 1.0 or x == 1.0


def test_log_lanes_edges_and_the_noise_range():
    xs = np.array([1.0, 2.0, 0.5, TINY, np.nextafter(TINY, 0.0), 5e-324, 0.0, -0.0,
                   math.inf, -1.0, -math.inf, math.nan, 2.0**-54, 1.0 - 2.0**-53])
    out = np.empty_like(xs)
    _log_lanes_many(xs, out)
    assert out[0] == 0.0 and out[1] == math.log(2.0) and out[2] == -math.log(2.0)
    np.testing.assert_allclose(out[3:6], np.log(xs[3:6]), rtol=2.3e-16)
    assert out[6] == -math.inf and out[7] == -math.inf and out[8] == math.inf
    assert np.all(np.isnan(out[9:12]))
    # the ends of the Box–Muller uniforms u ∈ [2⁻⁵⁴, 1 − 2⁻⁵³]
    np.testing.assert_allclose(out[12:], np.log(xs[12:]), rtol=2.3e-16)


@kernel
def _round_trip(x):
    b = float_bits(x)
    return b, bits_float(b)


def test_float_bits_round_trip():
    for x in (0.0, 1.0, -2.5, 5e-324, math.inf):
        b, back = _round_trip(x)
        assert b == int(np.float64(x).view(np.int64)) and back == x


@given(st.floats(-1e5, 1e5, allow_nan=False))
def test_cos_lanes_is_the_cosine_of_sincos_lanes(x):
    assert cos_lanes(x) == sincos_lanes(x)[1]


def _has_avx2() -> bool:
    try:
        return " avx2" in open("/proc/cpuinfo").read()
    except OSError:
        return False


@pytest.mark.skipif(not _has_avx2(), reason="the vector check is written for AVX2 machines")
def test_lane_loops_of_the_branch_free_functions_vectorise():
    """What they exist for: a loop over lanes calling them compiles to packed-double
    vector instructions (LLVM's loop vectoriser), where the libm versions stay calls."""
    xs = np.linspace(-3.0, 3.0, 64)
    _tanh_many(xs, np.empty_like(xs))
    _sincos_lanes_many(xs, np.empty_like(xs), np.empty_like(xs))
    _log_lanes_many(xs + 4.0, np.empty_like(xs))
    _wrap_many(xs * 10.0, np.empty_like(xs))
    for f in (_tanh_many, _sincos_lanes_many, _log_lanes_many, _wrap_many):
        asm = "\n".join(f.inspect_asm().values())
        assert re.search(r"\bv(fmadd|mul|add|div)\w*pd\s+[^\n]*%[yz]mm", asm), f
        # no float <-> int64 conversion: AVX2 has no vector form of it (LLVM converts one
        # element at a time), and none is needed (np.floor, mathfn.float_int / int_float)
        assert not re.search(r"\bv?cvt(t?sd2si|si2sd|t?pd2qq|qq2pd)", asm), f


@kernel(inline=False, cache=False)
def _wrap_many(xs, out):
    for i in range(xs.shape[0]):
        out[i] = wrap_angle(xs[i])


@kernel
def _float_int_many(ks, es, ints, floats):
    for i in range(ks.shape[0]):
        ints[i] = float_int(ks[i])
        floats[i] = int_float(es[i])


def test_float_int_and_int_float_are_exact_conversions():
    """The conversions by the 1.5·2⁵² sum equal int() and float() over their whole range
    |k| < 2⁵¹, at its ends, at 0 and at powers of two."""
    top = 2**51 - 1
    special = [0, 1, -1, 55, -1075, 1024, top, -top] + [2**j for j in range(51)] \
        + [-(2**j) for j in range(51)]
    rand = np.random.default_rng(3).integers(-top, top, 10_000, endpoint=True).tolist()
    es = np.array(special + rand, dtype=np.int64)
    ks = es.astype(np.float64)
    ints, floats = np.empty_like(es), np.empty_like(ks)
    _float_int_many(ks, es, ints, floats)
    assert np.array_equal(ints, es) and np.array_equal(floats, ks)


def test_wrap_angle_range_and_value():
    """wrap_angle(a) ∈ [−π, π] (up to the round-off of a − 2πk, a few ulp of |a|) and
    differs from a by a whole number of turns."""
    xs = np.concatenate([np.random.default_rng(5).uniform(-1e4, 1e4, 5000),
                         np.arange(-20, 21) * math.pi])
    out = np.empty_like(xs)
    _wrap_many(xs, out)
    assert np.all(np.abs(out) <= math.pi + 8.0 * np.spacing(np.abs(xs) + math.pi))
    turns = (xs - out) / (2.0 * math.pi)
    assert np.abs(turns - np.round(turns)).max() < 1e-9
    # its own source over a numpy array (SimulationResult.errors' ψ): the same values
    # within π, beyond it within the round-off of a − 2πk (the compiled one contracts it)
    py = wrap_angle.py_func(xs)
    assert np.all(np.abs(py - out) <= 4.0 * np.spacing(np.abs(xs) + math.pi))
    small = np.linspace(-math.pi, math.pi, 10_001)[:-1]
    out_small = np.empty_like(small)
    _wrap_many(small, out_small)
    assert np.array_equal(wrap_angle.py_func(small), out_small)


@kernel(inline=False, cache=False)
def _sin_tan_lanes_many(xs, s, t):
    for i in range(xs.shape[0]):
        s[i], t[i] = sin_lanes(xs[i]), tan_lanes(xs[i])


@pytest.mark.parametrize("span", [1e-3, 1.0, 1.5, 10.0, 1e4])
def test_sin_and_tan_lanes_against_libm(span):
    """The lane variants' ``math.sin`` and ``math.tan`` (lane_jit.LANE_MATH; the geometric and
    PID laws' attitude sines and tilt bound): sin within 2.3e-16 of libm (sincos_lanes'),
    tan (sin/cos) within 4 ulp of libm (measured: 4.0, 3 at the 99.9th percentile) wherever
    |cos x| > 1e-3, NaN for non-finite x."""
    xs = np.random.default_rng(13).uniform(-span, span, 100_000)
    s, t = np.empty_like(xs), np.empty_like(xs)
    _sin_tan_lanes_many(xs, s, t)
    assert np.abs(s - np.array([math.sin(v) for v in xs])).max() <= 2.3e-16
    ok = np.abs(np.cos(xs)) > 1e-3
    libm = np.array([math.tan(v) for v in xs[ok]])
    assert (np.abs(t[ok] - libm) / np.spacing(np.abs(libm))).max() <= 4.0
    edge = np.array([0.0, math.inf, -math.inf, math.nan])
    s, t = np.empty_like(edge), np.empty_like(edge)
    _sin_tan_lanes_many(edge, s, t)
    assert s[0] == 0.0 and t[0] == 0.0
    assert np.all(np.isnan(s[1:])) and np.all(np.isnan(t[1:]))
    from quadtrack.engines import lane_jit

    assert {"sin", "cos", "tan", "tanh"} <= set(lane_jit.LANE_MATH)
