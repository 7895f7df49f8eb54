"""Sensor errors of the 12 measured plant states: constant bias + white noise, and a delay.

The controller sees x_meas = x + e(tick) for the plant states x, y, z, vx, vy, vz, φ, θ,
ψ, p, q, r (layout of :mod:`quadtrack.layout`), sampled once per control period
("tick"), and ``delay_periods`` whole control periods late. The error of channel i is

    (e_i, e_{i+1})(tick) = (b_i, b_{i+1})
                           + (σ_i, σ_{i+1}) · normal_pair(seed, CHANNEL_SENSORS + i, tick)

for the channel pairs i = 0, 2, …, 10 (both Box–Muller normals of one draw: independent
standard normals at the cost of one logarithm), with the counter-based generator of
:mod:`quadtrack.model.noise`: a pure function of
(seed, channel, tick), so both engines, and any re-run with the seed, see the same
errors. σ is a per-sample standard deviation (discrete-time noise of the measurement,
not a PSD); biases and σ are given per channel group (position [m], velocity [m/s],
attitude [rad], body rates [rad/s]), a bias as a 3-vector, σ as one value per group.

Parameter array (:meth:`SensorModel.to_array`, length :data:`NSENSOR`)::

    0-11   σ of each plant state, layout order (x, y, z, vx, …, r)
    12-23  bias of each plant state, layout order
    24     seed (integer-valued, < 2⁵³)
    25     delay in whole control periods (integer-valued, ≥ 0)

Tests: tests/test_model_sensors.py.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..jit import kernel
from ..layout import IP, IPHI, IPSI, IQ, IR, ITHETA, IVX, IVY, IVZ, IX, IY, IZ, NPLANT
from ..validation import ConfigError, require_nonnegative
from ..validation import require_vector as _require_vector
from .noise import CHANNEL_SENSORS, normal_pair, normal_pairs8, require_seed

S_SIGMA = 0  # 0..11
S_BIAS = NPLANT  # 12..23
S_SEED = 2 * NPLANT  # 24
S_DELAY = 2 * NPLANT + 1  # 25
NSENSOR = 2 * NPLANT + 2

# the tuple form below lists the 12 states in this order
assert (IX, IY, IZ, IVX, IVY, IVZ, IPHI, ITHETA, IPSI, IP, IQ, IR) == tuple(range(NPLANT))

#: channel groups: name, unit, first plant-state index
GROUPS = (("position", "m", IX), ("velocity", "m/s", IVX), ("attitude", "rad", IPHI),
          ("rate", "rad/s", IP))


def _vec3(name: str, value) -> tuple[float, float, float]:
    if isinstance(value, np.ndarray):
        value = value.tolist()
    return _require_vector(name, value, 3)


@dataclass(frozen=True)
class SensorModel:
    """White noise σ per group, constant bias per channel, delay and seed of the
    measurement of the 12 plant states; all zero by default (perfect sensors)."""

    position_noise: float = 0.0  #: σ [m]
    velocity_noise: float = 0.0  #: σ [m/s]
    attitude_noise: float = 0.0  #: σ [rad]
    rate_noise: float = 0.0  #: σ [rad/s]
    position_bias: tuple[float, float, float] = field(default=(0.0, 0.0, 0.0))  #: [m]
    velocity_bias: tuple[float, float, float] = field(default=(0.0, 0.0, 0.0))  #: [m/s]
    attitude_bias: tuple[float, float, float] = field(default=(0.0, 0.0, 0.0))  #: [rad]
    rate_bias: tuple[float, float, float] = field(default=(0.0, 0.0, 0.0))  #: [rad/s]
    delay_periods: int = 0  #: whole control periods, ≥ 0
    seed: int = 0  #: the sensors' own stream, combined with the run's simulation.seed

    def __post_init__(self) -> None:
        for group, _, _ in GROUPS:
            name = f"{group}_noise"
            object.__setattr__(self, name,
                               require_nonnegative(f"sensors.{name}", getattr(self, name)))
            name = f"{group}_bias"
            object.__setattr__(self, name, _vec3(f"sensors.{name}", getattr(self, name)))
        d = self.delay_periods
        if isinstance(d, bool) or not isinstance(d, int | np.integer) or d < 0:
            raise ConfigError(f"sensors.delay_periods must be an integer >= 0 (whole control "
                              f"periods), got {d!r}")
        object.__setattr__(self, "delay_periods", int(d))
        object.__setattr__(self, "seed", require_seed("sensors.seed", self.seed))

    @classmethod
    def motion_capture(cls, seed: int = 0, delay_periods: int = 0) -> SensorModel:
        """Typical of an indoor motion-capture arena (Vicon/OptiTrack class) plus a MEMS
        gyro, unbiased (biases calibrated out):

        * position σ = 1 mm: camera systems resolve a marker set to sub-mm when static
          and to about 1-2 mm in flight (e.g. Merriaux et al., "A Study of Vicon System
          Positioning Performance", Sensors 17(7):1591, 2017);
        * velocity σ = 1 cm/s: a derivative of sub-mm (static) marker noise sampled at
          100-200 Hz and low-pass filtered to ~10 Hz (the model's noise is white per
          tick; a real filtered derivative is correlated over a few ticks);
        * attitude σ = 1 mrad (0.06°): the orientation fitted to a marker set ~0.2 m
          across with 0.1-0.2 mm marker noise is good to ~0.5-1 mrad;
        * body rates σ = 1e-3 rad/s (0.057 °/s): a MEMS gyro's white noise at ~100 Hz
          bandwidth (InvenSense MPU-6000 data sheet: 0.005 °/s/√Hz rate-noise density,
          0.05 °/s rms total at 100 Hz filter bandwidth); vibration in flight raises it.
        """
        return cls(position_noise=1e-3, velocity_noise=1e-2, attitude_noise=1e-3,
                   rate_noise=1e-3, delay_periods=delay_periods, seed=seed)

    def sigmas(self) -> np.ndarray:
        """σ of the 12 plant states in layout order."""
        s = np.empty(NPLANT)
        for group, _, i0 in GROUPS:
            s[i0:i0 + 3] = getattr(self, f"{group}_noise")
        return s

    def biases(self) -> np.ndarray:
        """Bias of the 12 plant states in layout order."""
        b = np.empty(NPLANT)
        for group, _, i0 in GROUPS:
            b[i0:i0 + 3] = getattr(self, f"{group}_bias")
        return b

    def to_array(self) -> np.ndarray:
        """Pack into the flat array of :data:`NSENSOR` float64 (layout: module docstring)."""
        a = np.zeros(NSENSOR)
        a[S_SIGMA:S_SIGMA + NPLANT] = self.sigmas()
        a[S_BIAS:S_BIAS + NPLANT] = self.biases()
        a[S_SEED] = self.seed
        a[S_DELAY] = self.delay_periods
        return a


@kernel
def channel_error(params, i: int, n: float) -> float:
    """Error of plant state i for the standard normal sample n: b_i + σ_i·n.

    Branch-free (a channel without noise is b + 0·n = b exactly: n is always finite)."""
    return params[S_BIAS + i] + params[S_SIGMA + i] * n


@kernel
def pair_error(params, seed: int, i: int, tick: int):
    """Errors of plant states i and i + 1 (i even) at control tick ``tick``: their
    :func:`channel_error` for the two normals of :func:`~.noise.normal_pair`
    (seed, CHANNEL_SENSORS + i, tick); no branch, so neither has the loop over the six
    pairs in :func:`measurement_noise`."""
    n0, n1 = normal_pair(seed, CHANNEL_SENSORS + i, tick)
    return channel_error(params, i, n0), channel_error(params, i + 1, n1)


@kernel
def measurement_noise(params, tick: int, out) -> None:
    """The additive error of the 12 plant states (layout order) at control tick ``tick``
    into out[0:12] [m, m/s, rad, rad/s]: bias + noise sample of index ``tick`` with the
    seed of ``params``. One loop over the six channel pairs: one copy of the generator,
    compiled once, no branch (with the wind's sine skipped where it has no amplitude:
    0.92× the time of six calls that each tested for a zero σ, every model on;
    benchmarks/README.md)."""
    seed = int(params[S_SEED])
    for j in range(NPLANT // 2):
        out[2 * j], out[2 * j + 1] = pair_error(params, seed, 2 * j, tick)


@kernel
def measurement_noise_wide(params, tick: int, out, w) -> None:
    """:func:`measurement_noise` bit for bit, the six pairs' normals drawn in one 8-wide
    loop (:func:`~.noise.normal_pairs8`, two spare pairs; ``w``: 16 floats of scratch): one
    run's draw, where nothing else fills the vector lanes (the lane engine draws
    :func:`measurement_noise` across its runs instead)."""
    normal_pairs8(int(params[S_SEED]), CHANNEL_SENSORS, tick, w)
    for j in range(NPLANT // 2):
        out[2 * j] = channel_error(params, 2 * j, w[j])
        out[2 * j + 1] = channel_error(params, 2 * j + 1, w[8 + j])


@kernel
def measurement_error(params, tick: int):
    """:func:`measurement_noise` as a 12-tuple (tests and analysis)."""
    e = np.empty(NPLANT)
    measurement_noise(params, tick, e)
    return (e[0], e[1], e[2], e[3], e[4], e[5], e[6], e[7], e[8], e[9], e[10], e[11])


@kernel
def delay_periods(params) -> int:
    """The measurement delay in whole control periods."""
    return int(params[S_DELAY])


@kernel
def measurement_errors(params, tick0: int, n: int):
    """(n, 12) errors of ticks tick0 … tick0 + n − 1 (tests and analysis)."""
    out = np.empty((n, NPLANT))
    for k in range(n):
        measurement_noise(params, tick0 + k, out[k])
    return out
