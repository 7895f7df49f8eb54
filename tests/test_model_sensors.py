"""Counter-based noise (:mod:`quadtrack.model.noise`) and the sensor model
(:mod:`quadtrack.model.sensors`): statistics within stated tolerances, reproducibility.

Tolerances are 5 standard errors of the estimate unless stated; the seeds are fixed, so
the tests are deterministic."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import signal, stats

from quadtrack.layout import IP, IPHI, IVX, IX, NPLANT
from quadtrack.model import noise as nz
from quadtrack.model.sensors import (
    NSENSOR,
    S_BIAS,
    S_DELAY,
    S_SEED,
    S_SIGMA,
    SensorModel,
    delay_periods,
    measurement_error,
    measurement_errors,
    measurement_noise,
)
from quadtrack.validation import ConfigError

N = 10**6
MASK = (1 << 64) - 1


# --- noise ---------------------------------------------------------------------------
def _mix(z: int) -> int:
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & MASK
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & MASK
    return z ^ (z >> 31)


def _reference(seed: int, channel: int, index: int) -> tuple[float, float]:
    """The generator of the module docstring in Python integers: (uniform, normal)."""
    g, c, d = 0x9E3779B97F4A7C15, 0xD1B54A32D192ED03, 0xA0761D6478BD642F
    k = _mix((_mix((seed & MASK) ^ g) + (channel + 1) * c) & MASK)
    z1 = _mix((k + ((index + 1) & MASK) * g) & MASK)
    z2 = _mix(z1 ^ d)
    u1 = ((z1 >> 11) + 0.5) * 2.0**-53
    u2 = ((z2 >> 11) + 0.5) * 2.0**-53
    return u1, math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)


def _normals(seed: int, channel: int, n: int = N, start: int = 0) -> np.ndarray:
    out = np.empty(n)
    nz.fill_normal(seed, channel, start, out)
    return out


@pytest.mark.parametrize("seed, channel, index", [
    (0, 0, 0), (1, 2, 3), (12345, 27, 10**9), (2**53 - 1, 0, -1), (7, 16, -123456789)])
def test_compiled_generator_matches_the_documented_hash(seed, channel, index):
    u_ref, n_ref = _reference(seed, channel, index)
    assert nz.uniform(seed, channel, index) == u_ref  # exact: integer arithmetic in uint64
    assert nz.normal(seed, channel, index) == pytest.approx(n_ref, rel=1e-13, abs=1e-15)


def test_uniform_moments_and_histogram():
    u = np.empty(N)
    nz.fill_uniform(3, 5, 0, u)
    assert 0.0 < u.min() and u.max() < 1.0
    assert abs(u.mean() - 0.5) < 5 * math.sqrt(1 / 12 / N)
    assert abs(u.var() - 1 / 12) < 5 * math.sqrt((1 / 80 - 1 / 144) / N)
    counts, _ = np.histogram(u, bins=100, range=(0.0, 1.0))
    assert stats.chisquare(counts).pvalue > 1e-3


def test_normal_moments_over_a_million_samples():
    x = _normals(11, 0)
    assert abs(x.mean()) < 5 / math.sqrt(N)
    assert abs(x.var() - 1.0) < 5 * math.sqrt(2 / N)
    assert abs(stats.skew(x)) < 5 * math.sqrt(6 / N)
    assert abs(stats.kurtosis(x)) < 5 * math.sqrt(24 / N)  # excess kurtosis
    assert stats.kstest(x, "norm").pvalue > 1e-3
    # the tails: P(|x| > 3) = 0.0027
    p3 = np.mean(np.abs(x) > 3.0)
    assert abs(p3 - 2 * stats.norm.sf(3.0)) < 5 * math.sqrt(0.0027 / N)


def test_independence_across_channels_seeds_and_consecutive_indices():
    tol = 5 / math.sqrt(N)
    x = _normals(1, 0)
    pairs = {
        "next channel": (x, _normals(1, 1)),
        "far channel": (x, _normals(1, nz.CHANNEL_SENSORS)),
        "next seed": (x, _normals(2, 0)),
        "seed and channel swapped": (_normals(1, 2), _normals(2, 1)),
        "shifted index, next channel": (x[1:], _normals(1, 1, N - 1, start=0)),
    }
    for name, (a, b) in pairs.items():
        assert abs(np.corrcoef(a, b)[0, 1]) < tol, name
    for lag in (1, 2, 3, 64):
        assert abs(np.corrcoef(x[lag:], x[:-lag])[0, 1]) < tol, lag
    # the square (a test of dependence beyond correlation) of neighbours
    assert abs(np.corrcoef(x[1:] ** 2, x[:-1] ** 2)[0, 1]) < tol


def test_reproducible_and_seed_dependent():
    a = _normals(42, 3, 1000, start=500)
    assert np.array_equal(a, _normals(42, 3, 1000, start=500))
    assert np.array_equal(a[10:], _normals(42, 3, 990, start=510))  # counter, not state
    assert not np.any(a == _normals(43, 3, 1000, start=500))
    assert nz.normal(42, 3, 505) == a[5]


def test_white_noise_sample_is_held_and_scaled():
    dt = 0.02
    k = 37
    ref = nz.normal(9, 1, k) / math.sqrt(dt)
    for t in (k * dt + 1e-9, (k + 0.5) * dt, (k + 1) * dt - 1e-9):
        assert nz.white_noise_sample(9, 1, t, dt) == ref
    assert nz.white_noise_at_index(9, 1, k, dt) == ref
    assert nz.noise_index(-0.5 * dt, dt) == -1


def test_white_noise_has_unit_two_sided_psd():
    """Held at Δ = 0.01 s: one-sided welch PSD = 2 sinc²(πfΔ) per Hz (two-sided 1)."""
    dt = 0.01
    x = _normals(5, 2, 2**20) / math.sqrt(dt)
    f, p = signal.welch(x, fs=1.0 / dt, nperseg=4096)
    band = (f > 0.5) & (f < 5.0)  # sinc² > 0.992 here
    g = 2.0 * np.sinc(f[band] * dt) ** 2  # numpy's sinc(x) = sin(πx)/(πx)
    assert abs(np.mean(p[band] / g) - 1.0) < 0.02
    assert x.var() * dt == pytest.approx(1.0, abs=0.01)


def test_require_seed():
    assert nz.require_seed("s", 5) == 5
    for bad in (-1, 2**53, 1.0, True, "3"):
        with pytest.raises(ConfigError, match="s must be"):
            nz.require_seed("s", bad)


# --- sensors -------------------------------------------------------------------------
def _model(seed: int = 4) -> SensorModel:
    return SensorModel(position_noise=2e-3, velocity_noise=0.03, attitude_noise=1e-3,
                       rate_noise=5e-3, position_bias=(0.01, -0.02, 0.005),
                       velocity_bias=(0.0, 0.1, -0.1), attitude_bias=(0.002, 0.0, -0.01),
                       rate_bias=(0.001, 0.002, -0.003), delay_periods=2, seed=seed)


def test_layout_of_the_packed_array():
    m = _model()
    a = m.to_array()
    assert a.shape == (NSENSOR,)
    assert a[S_SIGMA + IX] == 2e-3 and a[S_SIGMA + IVX + 2] == 0.03
    assert a[S_SIGMA + IPHI + 1] == 1e-3 and a[S_SIGMA + IP] == 5e-3
    assert a[S_BIAS + IX + 1] == -0.02 and a[S_BIAS + IVX + 2] == -0.1
    assert a[S_BIAS + IPHI + 2] == -0.01 and a[S_BIAS + IP + 2] == -0.003
    assert a[S_SEED] == 4 and a[S_DELAY] == 2 and delay_periods(a) == 2


def test_sigma_and_bias_recovered_from_1e5_ticks():
    m = _model()
    n = 10**5
    e = measurement_errors(m.to_array(), 0, n)
    sig, bias = m.sigmas(), m.biases()
    assert np.all(np.abs(e.mean(axis=0) - bias) < 5 * sig / math.sqrt(n))
    assert np.all(np.abs(e.std(axis=0) / sig - 1.0) < 5 / math.sqrt(2 * n))
    # channels independent: the correlation matrix of the 12 channels is the identity
    c = np.corrcoef(((e - bias) / sig).T)
    assert np.max(np.abs(c - np.eye(NPLANT))) < 5 / math.sqrt(n)
    # and ticks: lag-1 correlation of each channel
    z = (e - bias) / sig
    lag1 = np.mean(z[1:] * z[:-1], axis=0)
    assert np.max(np.abs(lag1)) < 5 / math.sqrt(n)


def test_tuple_array_and_batch_forms_agree_and_are_reproducible():
    a = _model().to_array()
    out = np.empty(NPLANT)
    rows = measurement_errors(a, 1000, 5)
    for k in range(5):
        tup = measurement_error(a, 1000 + k)
        measurement_noise(a, 1000 + k, out)
        assert np.array_equal(np.array(tup), out)
        assert np.array_equal(out, rows[k])
        assert measurement_error(a, 1000 + k) == tup  # same (seed, tick) -> same value
    b = _model(seed=5).to_array()
    assert not np.any(np.array(measurement_error(b, 1000)) == rows[0])


def test_noise_channels_are_the_documented_streams():
    """Channels 2k, 2k+1 are the cosine and sine normals of the pair (CHANNEL_SENSORS + 2k):
    the cosine one is nz.normal's sample (to the inline sincos's rounding), both are
    σ√(−2 ln u1)·(cos, sin)(2πu2)."""
    m = _model()
    e = measurement_error(m.to_array(), 77)
    for i in range(0, NPLANT, 2):
        c = nz.CHANNEL_SENSORS + i
        n0, n1 = nz.normal_pair(m.seed, c, 77)
        assert n0 == pytest.approx(nz.normal(m.seed, c, 77), rel=1e-13, abs=1e-15)
        z1, z2 = (int(w) for w in nz.hash_words(m.seed, c, 77))
        u1, u2 = ((z1 >> 11) + 0.5) * 2.0**-53, ((z2 >> 11) + 0.5) * 2.0**-53
        r = math.sqrt(-2.0 * math.log(u1))
        assert n1 == pytest.approx(r * math.sin(2.0 * math.pi * u2), rel=1e-13, abs=1e-15)
        for j, n in ((i, n0), (i + 1, n1)):
            ref = m.biases()[j] + m.sigmas()[j] * n
            assert e[j] == pytest.approx(ref, rel=1e-15, abs=1e-18)


def test_the_two_normals_of_a_pair_are_independent():
    """cos and sin branches of Box–Muller: mean 0, variance 1, uncorrelated (n = 40,000:
    bounds at about 5 standard errors), also their squares (independence, not only zero
    correlation)."""
    n = 40_000
    a = np.array([nz.normal_pair(3, 11, k) for k in range(n)])
    se = 1.0 / math.sqrt(n)
    assert np.all(np.abs(a.mean(axis=0)) < 5 * se)
    assert np.all(np.abs(a.var(axis=0) - 1.0) < 5 * math.sqrt(2.0) * se)
    assert abs(np.corrcoef(a[:, 0], a[:, 1])[0, 1]) < 5 * se
    assert abs(np.corrcoef(a[:, 0] ** 2, a[:, 1] ** 2)[0, 1]) < 5 * se


def test_perfect_sensors_by_default_and_motion_capture_preset():
    assert not np.any(measurement_errors(SensorModel().to_array(), 0, 100))
    mc = SensorModel.motion_capture(seed=3)
    assert 2e-4 <= mc.position_noise <= 2e-3  # mm level
    assert 5e-4 <= mc.attitude_noise <= 1e-3  # 0.5-1 mrad
    assert 2e-4 <= mc.rate_noise <= 5e-3  # MEMS gyro white noise
    assert mc.seed == 3 and mc.delay_periods == 0


@pytest.mark.parametrize("kwargs, field", [
    ({"position_noise": -1.0}, "sensors.position_noise"),
    ({"rate_noise": math.nan}, "sensors.rate_noise"),
    ({"velocity_bias": (0.0, 1.0)}, "sensors.velocity_bias"),
    ({"attitude_bias": (0.0, "a", 0.0)}, r"sensors.attitude_bias\[1\]"),
    ({"delay_periods": -1}, "sensors.delay_periods"),
    ({"delay_periods": 1.5}, "sensors.delay_periods"),
    ({"delay_periods": True}, "sensors.delay_periods"),
    ({"seed": -3}, "sensors.seed"),
])
def test_bad_input_names_the_field(kwargs, field):
    with pytest.raises(ConfigError, match=field):
        SensorModel(**kwargs)


def test_numpy_inputs_are_accepted_and_frozen_to_tuples():
    m = SensorModel(position_bias=np.array([1.0, 2.0, 3.0]), seed=np.int64(7))
    assert m.position_bias == (1.0, 2.0, 3.0) and m.seed == 7
    assert hash(m) == hash(SensorModel(position_bias=(1.0, 2.0, 3.0), seed=7))


def test_sensor_draw_holds_the_attitude_errors_sines_and_the_angle_sum_gives_the_measured_trig():
    """draw_sensors_run stores sin e and cos e − 1 of the three attitude errors beside them; the
    measured attitude's trig by the angle sum (what continuous control evaluates instead of
    three more sines) equals the trig of x + e to a few ulp, and zero errors give the
    state's trig exactly (bit for bit)."""
    from quadtrack.layout import NNZ, NZ_SENS, NZ_SENS_TRIG, P_SENS
    from quadtrack.model.noise_inputs import draw_sensors_run
    from quadtrack.model.rotations import attitude_trig, attitude_trig_shifted
    from quadtrack.simulation import Scenario

    m = SensorModel(attitude_noise=0.05, attitude_bias=(0.01, -0.02, 0.3), seed=3)
    P = Scenario(sensors=m).plant_array()
    rng = np.random.default_rng(4)
    worst = 0.0
    for k in range(200):
        buf = np.zeros(NNZ)
        draw_sensors_run(P, k, buf)
        e = buf[NZ_SENS + IPHI:NZ_SENS + IPHI + 3]
        np.testing.assert_array_equal(e, np.array(measurement_error(
            P[P_SENS + 1:P_SENS + 1 + NSENSOR], k))[IPHI:IPHI + 3])
        se = buf[NZ_SENS_TRIG:NZ_SENS_TRIG + 6]
        np.testing.assert_allclose(se[0::2], np.sin(e), rtol=0, atol=1e-16)
        np.testing.assert_allclose(se[1::2], np.cos(e) - 1.0, rtol=0, atol=2e-16)
        a = rng.uniform(-1.5, 1.5, 3)
        tr = attitude_trig(*a)
        got = np.array(attitude_trig_shifted(tr, tuple(se)))
        want = np.array(attitude_trig(*(a + e)))
        worst = max(worst, float(np.max(np.abs(got - want))))
        assert attitude_trig_shifted(tr, (0.0,) * 6) == tr
    assert worst < 1e-15


def test_the_one_run_draw_is_the_lane_draw_bit_for_bit():
    """draw_sensors_run (one run: the normals 8-wide into the buffer's scratch) fills the
    samples of the lane engine's draw (draw_sensor_pair for the six pairs, each across the
    lanes, then attitude_error_trig) bit for bit, for random sensor models, ticks (negative
    and large included) and seeds; each pair writes its two states and nothing else."""
    from quadtrack.layout import NNZ, NZ_SENS, NZ_WORK
    from quadtrack.model.noise_inputs import (
        attitude_error_trig,
        draw_sensor_pair,
        draw_sensors_run,
    )
    from quadtrack.simulation import Scenario

    rng = np.random.default_rng(12)
    for _ in range(30):
        sd = rng.uniform(0.0, 1.0, 4) * (rng.uniform(size=4) > 0.3)  # some channels exact
        m = SensorModel(position_noise=sd[0], velocity_noise=sd[1], attitude_noise=sd[2],
                        rate_noise=sd[3], position_bias=tuple(rng.normal(size=3)),
                        rate_bias=tuple(rng.normal(size=3)),
                        seed=int(rng.integers(0, 2**53 - 1)))
        P = Scenario(sensors=m).plant_array()
        for k in (0, 1, 7, -5, 10**6, 2**40 + 3, int(rng.integers(0, 2**31))):
            a, b = np.zeros(NNZ), np.zeros(NNZ)
            for j in range(6):
                before = a.copy()
                draw_sensor_pair(P, k, j, a)
                assert set(np.flatnonzero(a != before)) <= {NZ_SENS + 2 * j, NZ_SENS + 2 * j + 1}
            attitude_error_trig(a)
            draw_sensors_run(P, k, b)
            np.testing.assert_array_equal(b[:NZ_WORK], a[:NZ_WORK])
            assert np.all(np.isfinite(b[:NZ_WORK])) and np.any(b[:NZ_WORK] != 0.0)
