"""Counter-based random numbers: a pure function of (seed, channel, index), no state.

Every random input of a simulation (turbulence forcing, sensor noise) is the value of a
hash at an integer counter, so the fixed-step and the adaptive engine see exactly the
same sample at the same time whatever the order in which they evaluate the model, any
run is reproduced from its seed, and a batch gives each run its own seed.

Generator. 64-bit keys and counters are mixed with the splitmix64 finaliser
(Steele, Lea & Flood, "Fast splittable pseudorandom number generators", OOPSLA 2014;
constants of Stafford's "Mix13"), a bijection of uint64 with full avalanche::

    k = mix(mix(seed ⊕ G) + (channel + 1)·C)      (key of one stream)
    z1 = mix(k + (index + 1)·G),  z2 = mix(z1 ⊕ D)  (two 64-bit words per sample)
    u_i = ((z_i >> 11) + ½)·2⁻⁵³ ∈ (0, 1)          (53 bits, never 0 or 1)
    n = √(−2 ln u1) · cos(2π u2)                    (Box–Muller, cosine branch)

with G = 0x9E3779B97F4A7C15 (2⁶⁴/golden ratio), C = 0xD1B54A32D192ED03, D a third odd
constant. :func:`normal` uses the cosine of the Box–Muller pair, so every (seed, channel,
index) gives one standard normal sample independent of its neighbours;
:func:`normal_pair` returns the sine too (the two are independent standard normals),
which the sensors use for two channels at one tick, at half the cost. All integer
arithmetic is uint64 and wraps modulo 2⁶⁴; negative indices are valid (two's
complement). No branches and no libm call: the logarithm and the cosine are
:func:`quadtrack.mathfn.log_lanes` and :func:`~quadtrack.mathfn.sincos_lanes` (within 1 ulp
of libm), in every engine, so a loop over runs vectorises and the lane engine draws bit for
bit the samples of the scalar engines (tests/test_lanes.py): a run that diverges would
amplify even a 1-ulp difference of its inputs.

White noise. :func:`white_noise_sample` holds the normal sample of index
⌊t/Δ⌋ over [kΔ, (k+1)Δ) scaled by 1/√Δ. This piecewise-constant signal approximates
*unit-intensity* white noise n(t): E[n(t) n(t+τ)] = δ(τ), i.e. a **two-sided** power
spectral density S(f) = 1 per Hz on f ∈ (−∞, ∞) (equivalently one-sided 2 per Hz on
f ≥ 0, or 1 per rad/s two-sided with the 1/2π inverse transform); its integral over a
hold interval has variance Δ, as a Wiener increment. The held signal's exact PSD is
sinc²(π f Δ), flat to 1 % below f = 0.055/Δ. :mod:`quadtrack.model.wind` uses this
convention for the Dryden forming filters.

Engines: every stage of a fixed step, and every evaluation of the adaptive engine, must
use the index of the hold interval it lies in; at an exact boundary t = kΔ the quotient
t/Δ may round to either side, so evaluate the index from a time inside the interval
(e.g. the step's midpoint) or call :func:`white_noise_at_index` with an integer index.
An adaptive integrator should stop at every boundary kΔ (the forcing is discontinuous
there).

Channels: streams of one seed are told apart by the channel number; the ranges used by
the model are :data:`CHANNEL_DRYDEN` (3) and :data:`CHANNEL_SENSORS` (12). Tests:
tests/test_model_sensors.py.
"""

from __future__ import annotations

import math

import numpy as np

from ..jit import kernel
from ..mathfn import cos_lanes, log_lanes, sincos_lanes
from ..validation import ConfigError

#: first channel of the Dryden turbulence forcing (u, v, w: channels 0, 1, 2)
CHANNEL_DRYDEN = 0
#: first channel of the Dryden filter's random initial state (5 states: channels 3..7)
CHANNEL_DRYDEN_INIT = 3
#: first channel of the sensor noise (the 12 plant states in layout order: 16..27)
CHANNEL_SENSORS = 16
#: seeds are packed into float64 parameter arrays: they must be exact there
SEED_MAX = 2**53 - 1

_G = np.uint64(0x9E3779B97F4A7C15)  # 2^64 / golden ratio (Weyl increment of splitmix64)
_C = np.uint64(0xD1B54A32D192ED03)  # odd multiplier that spreads the channel number
_D = np.uint64(0xA0761D6478BD642F)  # odd constant separating the two words of a sample
_M1 = np.uint64(0xBF58476D1CE4E5B9)  # splitmix64 finaliser multipliers (Mix13)
_M2 = np.uint64(0x94D049BB133111EB)
_S30, _S27, _S31, _S11 = np.uint64(30), np.uint64(27), np.uint64(31), np.uint64(11)
_ONE = np.uint64(1)
_TWO_M53 = 2.0**-53
_TWO_PI = 2.0 * math.pi


def require_seed(field: str, value) -> int:
    """Return ``value`` if it is an integer in [0, 2⁵³ − 1] (exact in a float64 array)."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise ConfigError(f"{field} must be an integer, got {value!r}")
    if not 0 <= int(value) <= SEED_MAX:
        raise ConfigError(f"{field} must be in [0, 2**53 - 1], got {value!r}")
    return int(value)


@kernel
def mix64(z):
    """splitmix64 finaliser: a bijection of uint64 with full avalanche (uint64 in, out)."""
    z = (z ^ (z >> _S30)) * _M1
    z = (z ^ (z >> _S27)) * _M2
    return z ^ (z >> _S31)


@kernel
def stream_key(seed: int, channel: int):
    """uint64 key of the stream (seed, channel); seed and channel are integers."""
    k = mix64(np.uint64(seed) ^ _G)
    return mix64(k + (np.uint64(channel) + _ONE) * _C)


@kernel
def hash_words(seed: int, channel: int, index: int):
    """The two uint64 words of sample ``index`` of the stream (seed, channel)."""
    z1 = mix64(stream_key(seed, channel) + (np.uint64(index) + _ONE) * _G)
    return z1, mix64(z1 ^ _D)


@kernel
def to_unit_open(z) -> float:
    """The top 53 bits of uint64 ``z`` as a float in (0, 1): ((z >> 11) + ½)·2⁻⁵³."""
    return (float(z >> _S11) + 0.5) * _TWO_M53


@kernel
def uniform(seed: int, channel: int, index: int) -> float:
    """Uniform sample in (0, 1) (53-bit resolution) of (seed, channel, index)."""
    z1, _ = hash_words(seed, channel, index)
    return to_unit_open(z1)


@kernel
def normal(seed: int, channel: int, index: int) -> float:
    """Standard normal sample of (seed, channel, index): Box–Muller, cosine branch."""
    z1, z2 = hash_words(seed, channel, index)
    u1 = to_unit_open(z1)
    return math.sqrt(-2.0 * log_lanes(u1)) * cos_lanes(_TWO_PI * to_unit_open(z2))


@kernel(inline=True)  # inlined, so that normal_pairs8's loop vectorises
def normal_pair(seed: int, channel: int, index: int):
    """Both Box–Muller normals of (seed, channel, index): (√(−2 ln u1)·cos 2πu2,
    √(−2 ln u1)·sin 2πu2), independent standard normals (the first is
    :func:`normal`). For two channels at one index, at the cost of one logarithm."""
    z1, z2 = hash_words(seed, channel, index)
    r = math.sqrt(-2.0 * log_lanes(to_unit_open(z1)))
    s, c = sincos_lanes(_TWO_PI * to_unit_open(z2))  # one reduction for both
    return r * c, r * s


@kernel
def normal_pairs8(seed: int, channel0: int, index: int, w) -> None:
    """w[j], w[8 + j] = :func:`normal_pair` (seed, channel0 + 2j, index) for j = 0 … 7, in
    one loop of unit-stride stores that the compiler vectorises (eight lanes of AVX-512):
    ≈ 3.4× faster than eight calls for one run's sensor draw (benchmarks/README.md)."""
    for j in range(8):
        w[j], w[8 + j] = normal_pair(seed, channel0 + 2 * j, index)


@kernel
def noise_index(t: float, dt_noise: float) -> int:
    """Index ⌊t/Δ⌋ of the hold interval that contains time t [s] (Δ = dt_noise [s])."""
    return math.floor(t / dt_noise)


@kernel
def white_noise_at_index(seed: int, channel: int, index: int, dt_noise: float) -> float:
    """Sample ``index`` of unit-intensity white noise held over Δ = dt_noise [s]:
    N(0, 1/Δ) (see the module docstring for the PSD convention)."""
    return normal(seed, channel, index) * (1.0 / math.sqrt(dt_noise))


@kernel
def white_noise_sample(seed: int, channel: int, t: float, dt_noise: float) -> float:
    """Held unit-intensity white noise at time t [s]: the sample of index ⌊t/Δ⌋, variance
    1/Δ, two-sided PSD ≈ 1 per Hz below f ≈ 0.05/Δ (Δ = dt_noise [s])."""
    return white_noise_at_index(seed, channel, noise_index(t, dt_noise), dt_noise)


@kernel
def fill_uniform(seed: int, channel: int, start: int, out) -> None:
    """out[i] = uniform(seed, channel, start + i) (tests, vectorised use)."""
    for i in range(out.shape[0]):
        out[i] = uniform(seed, channel, start + i)


@kernel
def fill_normal(seed: int, channel: int, start: int, out) -> None:
    """out[i] = normal(seed, channel, start + i) (tests, vectorised use)."""
    for i in range(out.shape[0]):
        out[i] = normal(seed, channel, start + i)
