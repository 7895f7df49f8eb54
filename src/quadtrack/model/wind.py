"""Wind velocity in the earth frame (NED, m/s): mean wind, sinusoid, discrete gust, Dryden.

w(t) = w_mean + a sin(ω t + φ) + g(t) a_g + R_χ (u, v, w)_turbulence

* **Mean wind** ``constant`` (north, east, down) [m/s].
* **Sinusoid** amplitude vector a [m/s], angular frequency ω [rad/s], phase φ [rad].
* **Discrete gust**, the "1 − cosine" shape of MIL-F-8785C §3.7, there in distance x
  flown through the gust with gust length d_m: v = 0 (x < 0), (v_m/2)(1 − cos(πx/d_m))
  (0 ≤ x ≤ d_m), v_m (x > d_m). Here in time, x = V (t − t0): the gust builds up over
  ``rise_time`` = d_m/V [s] from ``start`` t0 [s] to the amplitude vector a_g [m/s], stays
  there for ``hold`` [s] and decays by the mirrored half-cosine over another
  ``rise_time``. ``hold = inf`` is the standard's rise-and-stay form; ``hold = 0`` (the
  default) is the full 1 − cos pulse of length 2 d_m (the shape of FAR/CS 25.341,
  U = (U_ds/2)(1 − cos(πs/H)), 0 ≤ s ≤ 2H), peak at t0 + rise_time. The shape is C¹.
* **Dryden turbulence**, MIL-F-8785C §3.7 (also MIL-HDBK-1797) continuous forms:
  spatial PSDs, one-sided in Ω ≥ 0 [rad/m] with σ² = ∫₀^∞ Φ(Ω) dΩ::

      Φ_u(Ω) = σ_u² (2L_u/π) / (1 + (L_u Ω)²)
      Φ_v(Ω) = σ_v² (L_v/π) (1 + 3(L_v Ω)²) / (1 + (L_v Ω)²)²       (Φ_w likewise)

  In time (frozen field flown at airspeed V: ω = VΩ, Φ(ω) = Φ(Ω)/V) these are
  |H(jω)|² of the forming filters of the standard, H_u = σ_u √(2L_u/(πV)) / (1 + (L_u/V)s),
  H_v = σ_v √(L_v/(πV)) (1 + √3 (L_v/V)s) / (1 + (L_v/V)s)², *driven by white noise of
  unit one-sided PSD in the same convention* (Φ_n(ω) = 1, i.e. E[n(t)n(t+τ)] = π δ(τ)).
  :mod:`quadtrack.model.noise` gives unit-*intensity* noise (E[n n] = δ(τ)), so the gains
  here carry the factor √π: K_u = σ_u √(2L_u/V), K_v = σ_v √(L_v/V), K_w = σ_w √(L_w/V).
  Check: the output variance (1/2π)∫|K H̃|² dω is σ² for each component (tested), and
  the one-sided PSD per Hz of the output is G(f) = 2π Φ(2πf/V)/V (:meth:`DrydenParams.psd`,
  what ``scipy.signal.welch`` estimates).

  State space, 5 states (m/s each, strictly proper)::

      ẋ_u = r_u (K_u n_u − x_u)                              u = x_u
      ȧ_v = r_v (K_v n_v − a_v),  ḃ_v = r_v (a_v − b_v)       v = √3 a_v + (1 − √3) b_v
      ȧ_w, ḃ_w likewise with r_w = V/L_w                       w = √3 a_w + (1 − √3) b_w

  with r = V/L [1/s]: (1 + √3τs)/(1 + τs)² = [1/(1 + τs)]·[√3 + (1 − √3)/(1 + τs)].
  The forcing n = (n_u, n_v, n_w) is :func:`quadtrack.model.noise.white_noise_sample` on
  channels 0, 1, 2 of the wind seed, held over ``noise_dt``.

  Low altitude (MIL-F-8785C, 10 ft ≤ h ≤ 1000 ft, h in ft): L_w = h,
  L_u = L_v = h/(0.177 + 0.000823 h)^1.2, σ_w = 0.1 W20, σ_u = σ_v = σ_w/(0.177 +
  0.000823 h)^0.4, W20 the wind speed at 20 ft: light 15 kt, moderate 30 kt, severe 45 kt.
  :meth:`DrydenParams.low_altitude` takes SI and converts.

  Axes: u along the horizontal mean-wind direction (heading χ = atan2(east, north) of
  ``constant``; north when the horizontal mean wind is zero), v to its right (horizontal,
  χ + 90°), w down; R_χ rotates (u, v, w) to (north, east, down).

  Airspeed V sets the time scales L/V and the gains. For a hovering vehicle the air
  moves past it at the mean wind, so ``airspeed=None`` means V = max(|w_mean|, V_min)
  with V_min = :data:`AIRSPEED_MIN` = 1 m/s: the filters degenerate as V → 0 (gains
  ∝ V^-½, correlation times L/V → ∞) and the frozen-turbulence hypothesis has no basis
  in still air anyway. A given airspeed must be ≥ V_min too.

Parameter array (:meth:`WindModel.to_array`, length :data:`NWIND`)::

    Dryden block, the head (length ND = 18; DrydenParams.to_array() is this block alone):
    0 on (1.0) / off (0.0)   1 seed   2 noise_dt [s]   3 airspeed V [m/s]
    4-6 σ_u, σ_v, σ_w [m/s]   7-9 L_u, L_v, L_w [m]   10-12 rates V/L [1/s]
    13-15 gains K_u, K_v, K_w [m/s·s^½]   16-17 cos χ, sin χ of the turbulence axes
    deterministic part:
    18-20 mean wind (N, E, D) [m/s]
    21-23 sinusoid amplitude [m/s]   24 ω [rad/s]   25 phase [rad]
    26 gust start [s]   27 rise time [s]   28 hold [s] (may be inf)   29-31 gust amplitude [m/s]

The Dryden kernels read only the head, so they accept either array.

Engines: the 5 filter states are ODE states (start them with
:func:`dryden_initial_state`, a stationary draw: the build-up time L_u/V is 200 s at
50 m when hovering at V_min); the forcing is piecewise constant over ``noise_dt``, so
every stage of a step must use one hold interval (take the index from the step's
midpoint, or use :func:`dryden_noise_at_index`) and an adaptive integrator must stop
at the boundaries k·noise_dt (see :mod:`quadtrack.model.noise`). Tests:
tests/test_model_wind.py.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..jit import kernel
from ..mathfn import any_nonzero3, sincos
from ..validation import ConfigError, require_finite, require_nonnegative, require_positive
from ..validation import require_vector as _require_vector
from .noise import (
    CHANNEL_DRYDEN,
    CHANNEL_DRYDEN_INIT,
    normal,
    require_seed,
    white_noise_at_index,
    white_noise_sample,
)

FT = 0.3048  #: [m] per ft
KNOT = 1852.0 / 3600.0  #: [m/s] per kt
LOW_ALTITUDE_MIN = 10.0 * FT  #: 3.048 m: lower end of the low-altitude model
LOW_ALTITUDE_MAX = 1000.0 * FT  #: 304.8 m: upper end of the low-altitude model
AIRSPEED_MIN = 1.0  #: V_min [m/s], floor of the Dryden airspeed (module docstring)
#: wind speed at 20 ft [kt] of the MIL-F-8785C low-altitude severities
SEVERITY_W20_KT = {"light": 15.0, "moderate": 30.0, "severe": 45.0}
DEFAULT_NOISE_DT = 0.01  #: hold interval of the turbulence forcing [s] (100 Hz)
SQRT3 = math.sqrt(3.0)

# --- parameter layout ------------------------------------------------------------
D_ON, D_SEED, D_NOISE_DT, D_V = 0, 1, 2, 3
D_SIGMA = 4  # 4, 5, 6
D_L = 7  # 7, 8, 9
D_RATE = 10  # 10, 11, 12
D_GAIN = 13  # 13, 14, 15
D_COS, D_SIN = 16, 17
ND = 18
W_CONST = 18  # 18, 19, 20
W_SIN_AMP = 21  # 21, 22, 23
W_SIN_FREQ, W_SIN_PHASE = 24, 25
W_GUST_START, W_GUST_RISE, W_GUST_HOLD = 26, 27, 28
W_GUST_AMP = 29  # 29, 30, 31
NWIND = 32
NDRYDEN = 5  #: Dryden filter states (x_u, a_v, b_v, a_w, b_w)


def _vec3(name: str, value) -> tuple[float, float, float]:
    if isinstance(value, np.ndarray):
        value = value.tolist()
    return _require_vector(name, value, 3)


def _set(obj, name: str, value) -> None:
    object.__setattr__(obj, name, value)


# --- parameter objects ---------------------------------------------------------------
@dataclass(frozen=True)
class WindSinusoid:
    """Sinusoidal wind a sin(ω t + φ): amplitude vector (N, E, D) [m/s], ω [rad/s], φ [rad]."""

    amplitude: tuple[float, float, float]
    frequency: float  #: ω, angular frequency [rad/s]
    phase: float = 0.0  #: φ [rad]

    def __post_init__(self) -> None:
        _set(self, "amplitude", _vec3("wind.sinusoid.amplitude", self.amplitude))
        _set(self, "frequency", require_nonnegative("wind.sinusoid.frequency", self.frequency))
        _set(self, "phase", require_finite("wind.sinusoid.phase", self.phase))


@dataclass(frozen=True)
class WindGust:
    """Discrete 1 − cos gust (MIL-F-8785C §3.7) in time: rises from ``start`` [s] over
    ``rise_time`` [s] (= d_m/V) to ``amplitude`` (N, E, D) [m/s], holds ``hold`` [s] (inf:
    stays, the standard's form; 0: the full pulse, peak at start + rise_time), decays."""

    amplitude: tuple[float, float, float]
    start: float = 0.0  #: t0 [s]
    rise_time: float = 1.0  #: d_m/V [s]
    hold: float = 0.0  #: time at the peak [s], may be math.inf

    def __post_init__(self) -> None:
        _set(self, "amplitude", _vec3("wind.gust.amplitude", self.amplitude))
        _set(self, "start", require_finite("wind.gust.start", self.start))
        _set(self, "rise_time", require_positive("wind.gust.rise_time", self.rise_time))
        inf = isinstance(self.hold, float) and self.hold == math.inf
        _set(self, "hold", math.inf if inf else require_nonnegative("wind.gust.hold", self.hold))

    @classmethod
    def from_length(cls, amplitude, gust_length_m: float, airspeed_mps: float,
                    start: float = 0.0, hold: float = 0.0) -> WindGust:
        """The gust of the standard's length d_m [m] flown through at V [m/s]."""
        d = require_positive("wind.gust.length", gust_length_m)
        v = require_positive("wind.gust.airspeed", airspeed_mps)
        return cls(amplitude, start=start, rise_time=d / v, hold=hold)

    @property
    def duration(self) -> float:
        """Total time with a non-zero gust, 2·rise_time + hold [s]."""
        return 2.0 * self.rise_time + self.hold


@dataclass(frozen=True)
class DrydenParams:
    """Dryden turbulence (MIL-F-8785C): intensities σ [m/s], scale lengths L [m] and the
    airspeed V [m/s] through the frozen field (None: from the mean wind, floored at
    :data:`AIRSPEED_MIN`; see the module docstring)."""

    sigma_u: float
    sigma_v: float
    sigma_w: float
    L_u: float
    L_v: float
    L_w: float
    airspeed: float | None = None

    def __post_init__(self) -> None:
        for name in ("sigma_u", "sigma_v", "sigma_w"):
            _set(self, name, require_nonnegative(f"wind.dryden.{name}", getattr(self, name)))
        for name in ("L_u", "L_v", "L_w"):
            _set(self, name, require_positive(f"wind.dryden.{name}", getattr(self, name)))
        if self.airspeed is not None:
            v = require_positive("wind.dryden.airspeed", self.airspeed)
            if v < AIRSPEED_MIN:
                raise ConfigError(f"wind.dryden.airspeed must be >= {AIRSPEED_MIN} m/s (the "
                                  f"Dryden filters degenerate as V -> 0), got {self.airspeed!r}")
            _set(self, "airspeed", v)

    @classmethod
    def low_altitude(cls, altitude_m: float, w20_mps: float,
                     airspeed_mps: float | None = None) -> DrydenParams:
        """MIL-F-8785C low-altitude intensities and scale lengths at altitude h [m] above
        ground (3.048-304.8 m, i.e. 10-1000 ft) for wind speed W20 [m/s] at 20 ft."""
        h = require_finite("wind.dryden.altitude", altitude_m)
        if not LOW_ALTITUDE_MIN <= h <= LOW_ALTITUDE_MAX:
            raise ConfigError(f"wind.dryden.altitude must be in [{LOW_ALTITUDE_MIN:.4g}, "
                              f"{LOW_ALTITUDE_MAX:.4g}] m (10-1000 ft, the low-altitude "
                              f"model), got {altitude_m!r}")
        w20 = require_nonnegative("wind.dryden.w20", w20_mps)
        h_ft = h / FT
        c = 0.177 + 0.000823 * h_ft
        L_uv = h_ft / c**1.2 * FT
        sigma_w = 0.1 * w20
        sigma_uv = sigma_w / c**0.4
        return cls(sigma_uv, sigma_uv, sigma_w, L_uv, L_uv, h, airspeed_mps)

    @classmethod
    def preset(cls, severity: str, altitude_m: float,
               airspeed_mps: float | None = None) -> DrydenParams:
        """Low-altitude turbulence of a named severity: 'light' (W20 = 15 kt), 'moderate'
        (30 kt) or 'severe' (45 kt)."""
        if severity not in SEVERITY_W20_KT:
            raise ConfigError(f"wind.dryden.severity must be one of "
                              f"{', '.join(map(repr, SEVERITY_W20_KT))}; got {severity!r}")
        return cls.low_altitude(altitude_m, SEVERITY_W20_KT[severity] * KNOT, airspeed_mps)

    @classmethod
    def light(cls, altitude_m: float, airspeed_mps: float | None = None) -> DrydenParams:
        """Light low-altitude turbulence, W20 = 15 kt."""
        return cls.preset("light", altitude_m, airspeed_mps)

    @classmethod
    def moderate(cls, altitude_m: float, airspeed_mps: float | None = None) -> DrydenParams:
        """Moderate low-altitude turbulence, W20 = 30 kt."""
        return cls.preset("moderate", altitude_m, airspeed_mps)

    @classmethod
    def severe(cls, altitude_m: float, airspeed_mps: float | None = None) -> DrydenParams:
        """Severe low-altitude turbulence, W20 = 45 kt."""
        return cls.preset("severe", altitude_m, airspeed_mps)

    @property
    def sigmas(self) -> tuple[float, float, float]:
        return (self.sigma_u, self.sigma_v, self.sigma_w)

    @property
    def lengths(self) -> tuple[float, float, float]:
        return (self.L_u, self.L_v, self.L_w)

    def resolved_airspeed(self, mean_wind=(0.0, 0.0, 0.0)) -> float:
        """V [m/s]: ``airspeed`` if given, else max(|mean_wind|, AIRSPEED_MIN)."""
        if self.airspeed is not None:
            return self.airspeed
        return max(math.hypot(*_vec3("wind.constant", mean_wind)), AIRSPEED_MIN)

    def to_array(self, mean_wind=(0.0, 0.0, 0.0), seed: int = 0,
                 noise_dt: float = DEFAULT_NOISE_DT) -> np.ndarray:
        """The Dryden block (length :data:`ND`, layout in the module docstring)."""
        a = np.zeros(ND)
        mean = _vec3("wind.constant", mean_wind)
        v = self.resolved_airspeed(mean)
        a[D_ON] = 1.0
        a[D_SEED] = require_seed("wind.seed", seed)
        a[D_NOISE_DT] = require_positive("wind.noise_dt", noise_dt)
        a[D_V] = v
        gains = (math.sqrt(2.0 * self.L_u / v), math.sqrt(self.L_v / v),
                 math.sqrt(self.L_w / v))
        for i in range(3):
            a[D_SIGMA + i] = self.sigmas[i]
            a[D_L + i] = self.lengths[i]
            a[D_RATE + i] = v / self.lengths[i]
            a[D_GAIN + i] = self.sigmas[i] * gains[i]
        a[D_COS], a[D_SIN] = turbulence_axes(mean)
        return a

    def spatial_psd(self, Omega) -> np.ndarray:
        """Φ_u, Φ_v, Φ_w (MIL-F-8785C) at spatial frequency Ω [rad/m], one-sided:
        shape (3, len Ω) [(m/s)² per rad/m]."""
        Om = np.asarray(Omega, dtype=float)
        Lu, Lv, Lw = self.lengths
        su, sv, sw = self.sigmas
        pu = su**2 * (2.0 * Lu / math.pi) / (1.0 + (Lu * Om) ** 2)
        pv = sv**2 * (Lv / math.pi) * (1.0 + 3.0 * (Lv * Om) ** 2) / (1.0 + (Lv * Om) ** 2) ** 2
        pw = sw**2 * (Lw / math.pi) * (1.0 + 3.0 * (Lw * Om) ** 2) / (1.0 + (Lw * Om) ** 2) ** 2
        return np.array([pu, pv, pw])

    def psd(self, f_hz, mean_wind=(0.0, 0.0, 0.0)) -> np.ndarray:
        """One-sided PSD per Hz of u, v, w in time, G(f) = 2π Φ(2πf/V)/V, f [Hz] ≥ 0:
        shape (3, len f) [(m/s)²/Hz]; ∫₀^∞ G df = σ². (The convention of scipy's welch.)"""
        v = self.resolved_airspeed(mean_wind)
        f = np.asarray(f_hz, dtype=float)
        return 2.0 * math.pi * self.spatial_psd(2.0 * math.pi * f / v) / v


def turbulence_axes(mean_wind) -> tuple[float, float]:
    """(cos χ, sin χ) of the heading χ of the horizontal mean wind (north if it is zero)."""
    n, e = float(mean_wind[0]), float(mean_wind[1])
    h = math.hypot(n, e)
    if h == 0.0:
        return 1.0, 0.0
    return n / h, e / h


@dataclass(frozen=True)
class WindModel:
    """Earth-frame wind: mean (N, E, D) [m/s] + optional sinusoid, gust and Dryden
    turbulence; ``seed`` (int ≥ 0) and ``noise_dt`` [s] set the turbulence forcing."""

    constant: tuple[float, float, float] = field(default=(0.0, 0.0, 0.0))  #: mean wind NED [m/s]
    sinusoid: WindSinusoid | None = None  #: [wind.sinusoid] amplitude [m/s], frequency, phase
    gust: WindGust | None = None  #: [wind.gust] 1 − cos gust: amplitude, start, rise_time, hold
    dryden: DrydenParams | None = None  #: [wind.dryden] Dryden turbulence (MIL-F-8785C)
    #: the turbulence's own stream, combined with the run's simulation.seed
    seed: int = 0
    noise_dt: float = DEFAULT_NOISE_DT  #: hold interval of the turbulence forcing [s]

    def __post_init__(self) -> None:
        _set(self, "constant", _vec3("wind.constant", self.constant))
        for name, cls in (("sinusoid", WindSinusoid), ("gust", WindGust),
                          ("dryden", DrydenParams)):
            v = getattr(self, name)
            if v is not None and not isinstance(v, cls):
                raise ConfigError(f"wind.{name} must be a {cls.__name__} or None, got {v!r}")
        _set(self, "seed", require_seed("wind.seed", self.seed))
        _set(self, "noise_dt", require_positive("wind.noise_dt", self.noise_dt))

    @property
    def has_turbulence(self) -> bool:
        return self.dryden is not None

    @property
    def airspeed(self) -> float | None:
        """The Dryden airspeed V [m/s] (None without turbulence)."""
        return None if self.dryden is None else self.dryden.resolved_airspeed(self.constant)

    def to_array(self) -> np.ndarray:
        """Pack into the flat array of :data:`NWIND` float64 (layout: module docstring)."""
        a = np.zeros(NWIND)
        if self.dryden is not None:
            a[:ND] = self.dryden.to_array(self.constant, self.seed, self.noise_dt)
        else:
            a[D_SEED], a[D_NOISE_DT] = self.seed, self.noise_dt
            a[D_V] = AIRSPEED_MIN
            a[D_RATE:D_RATE + 3] = 1.0
            a[D_COS], a[D_SIN] = turbulence_axes(self.constant)
        a[W_CONST:W_CONST + 3] = self.constant
        if self.sinusoid is not None:
            a[W_SIN_AMP:W_SIN_AMP + 3] = self.sinusoid.amplitude
            a[W_SIN_FREQ] = self.sinusoid.frequency
            a[W_SIN_PHASE] = self.sinusoid.phase
        g = self.gust if self.gust is not None else WindGust((0.0, 0.0, 0.0))
        a[W_GUST_START], a[W_GUST_RISE], a[W_GUST_HOLD] = g.start, g.rise_time, g.hold
        a[W_GUST_AMP:W_GUST_AMP + 3] = g.amplitude
        return a


# --- compiled kernels ----------------------------------------------------------------
@kernel
def gust_shape(tau: float, rise: float, hold: float) -> float:
    """1 − cos gust shape in [0, 1] at time tau [s] after the start: rise over ``rise``,
    plateau for ``hold``, mirrored decay (MIL-F-8785C §3.7 in time)."""
    if tau <= 0.0:
        return 0.0
    if tau < rise:
        _, c = sincos(math.pi * tau / rise)
        return 0.5 * (1.0 - c)
    if tau <= rise + hold:
        return 1.0
    if tau < 2.0 * rise + hold:
        _, c = sincos(math.pi * (tau - hold) / rise)
        return 0.5 * (1.0 - c)
    return 0.0


@kernel
def sine_on(params) -> bool:
    """The wind's sinusoid has an amplitude (its sine is taken only then)."""
    return any_nonzero3(params, W_SIN_AMP)


@kernel
def gust_on(params) -> bool:
    """The wind's 1 − cos gust has an amplitude (its shape is evaluated only then)."""
    return any_nonzero3(params, W_GUST_AMP)


@kernel
def wind_deterministic(t: float, params, sine: bool = True, gust: bool = True):
    """Mean + sinusoid + gust wind (north, east, down) [m/s] at time t [s]. ``sine``,
    ``gust`` False: the caller knows the term is off (a compile-time constant in the lane
    engine, where a branch taken by no lane would still be computed for every lane)."""
    s = 0.0  # the sine only where the sinusoid has an amplitude (ideal and mean winds skip it)
    if sine and sine_on(params):
        s, _ = sincos(params[W_SIN_FREQ] * t + params[W_SIN_PHASE])
    g = 0.0  # the gust's shape only where it has an amplitude, as the sine
    if gust and gust_on(params):
        g = gust_shape(t - params[W_GUST_START], params[W_GUST_RISE], params[W_GUST_HOLD])
    return (params[W_CONST] + s * params[W_SIN_AMP] + g * params[W_GUST_AMP],
            params[W_CONST + 1] + s * params[W_SIN_AMP + 1] + g * params[W_GUST_AMP + 1],
            params[W_CONST + 2] + s * params[W_SIN_AMP + 2] + g * params[W_GUST_AMP + 2])


@kernel
def dryden_derivative(x, n, params):
    """ẋ of the 5 Dryden states x = (x_u, a_v, b_v, a_w, b_w) [m/s] driven by the white
    noise n = (n_u, n_v, n_w) (unit intensity); 5-tuple [m/s²]."""
    ru, rv, rw = params[D_RATE], params[D_RATE + 1], params[D_RATE + 2]
    av, aw = x[1], x[3]
    return (ru * (params[D_GAIN] * n[0] - x[0]),
            rv * (params[D_GAIN + 1] * n[1] - av),
            rv * (av - x[2]),
            rw * (params[D_GAIN + 2] * n[2] - aw),
            rw * (aw - x[4]))


@kernel
def dryden_output(x, params):
    """Turbulence (u, v, w) [m/s] in the turbulence axes from the 5 filter states (no
    feed-through). ``params`` is unused (kept for a uniform interface)."""
    return (x[0], SQRT3 * x[1] + (1.0 - SQRT3) * x[2], SQRT3 * x[3] + (1.0 - SQRT3) * x[4])


@kernel
def turbulence_to_earth(u: float, v: float, w: float, params):
    """(u, v, w) of the turbulence axes → (north, east, down) [m/s]: rotation by χ."""
    c, s = params[D_COS], params[D_SIN]
    return (c * u - s * v, s * u + c * v, w)


@kernel
def dryden_noise_seeded(seed: int, t: float, params):
    """(n_u, n_v, n_w): held unit-intensity white noise of ``seed`` at time t [s]."""
    dt = params[D_NOISE_DT]
    return (white_noise_sample(seed, CHANNEL_DRYDEN, t, dt),
            white_noise_sample(seed, CHANNEL_DRYDEN + 1, t, dt),
            white_noise_sample(seed, CHANNEL_DRYDEN + 2, t, dt))


@kernel
def dryden_noise(t: float, params):
    """(n_u, n_v, n_w) at time t [s] with the seed and hold interval of ``params``."""
    return dryden_noise_seeded(int(params[D_SEED]), t, params)


@kernel
def dryden_noise_at_index(seed: int, k: int, params):
    """(n_u, n_v, n_w) of hold interval k (the engines' exact-index form)."""
    dt = params[D_NOISE_DT]
    return (white_noise_at_index(seed, CHANNEL_DRYDEN, k, dt),
            white_noise_at_index(seed, CHANNEL_DRYDEN + 1, k, dt),
            white_noise_at_index(seed, CHANNEL_DRYDEN + 2, k, dt))


@kernel
def dryden_rhs(t: float, x, params):
    """ẋ of the Dryden states at time t [s] with the forcing of ``params``' seed."""
    return dryden_derivative(x, dryden_noise(t, params), params)


@kernel
def dryden_initial_state_seeded(seed: int, params):
    """A draw of the 5 filter states from their stationary distribution (so turbulence
    starts fully developed; its build-up time L/V can exceed a run). Stationary
    covariances: var x_u = σ_u²; (a, b) of v and w: σ²[[1/2, 1/4], [1/4, 1/4]]."""
    su, sv, sw = params[D_SIGMA], params[D_SIGMA + 1], params[D_SIGMA + 2]
    k = 1.0 / math.sqrt(2.0)
    c = 0.5 / math.sqrt(2.0)
    g0 = normal(seed, CHANNEL_DRYDEN_INIT, 0)
    g1 = normal(seed, CHANNEL_DRYDEN_INIT + 1, 0)
    g2 = normal(seed, CHANNEL_DRYDEN_INIT + 2, 0)
    g3 = normal(seed, CHANNEL_DRYDEN_INIT + 3, 0)
    g4 = normal(seed, CHANNEL_DRYDEN_INIT + 4, 0)
    on = params[D_ON]
    return (on * su * g0,
            on * sv * k * g1, on * sv * c * (g1 + g2),
            on * sw * k * g3, on * sw * c * (g3 + g4))


@kernel
def dryden_initial_state(params):
    """:func:`dryden_initial_state_seeded` with the seed of ``params``."""
    return dryden_initial_state_seeded(int(params[D_SEED]), params)


@kernel
def wind_velocity(t: float, x, params, sine: bool = True, gust: bool = True):
    """Total wind (north, east, down) [m/s] at t [s], Dryden filter states x (5-tuple);
    ``sine``, ``gust`` as :func:`wind_deterministic`."""
    wn, we, wd = wind_deterministic(t, params, sine, gust)
    u, v, w = dryden_output(x, params)
    tn, te, td = turbulence_to_earth(u, v, w, params)
    return (wn + tn, we + te, wd + td)


@kernel
def simulate_dryden(params, seed: int, dt: float, n: int, stationary_start: bool = True):
    """Integrate the Dryden filter alone with classical RK4, step dt [s], n steps.

    The forcing of step k is the hold interval of its midpoint (dt should divide
    noise_dt); returns (n + 1, 3) turbulence (u, v, w) [m/s] in the turbulence axes at
    t = 0, dt, …, n dt. A utility for tests and studies; the engines integrate the same
    kernels as part of the state."""
    out = np.empty((n + 1, 3))
    if stationary_start:
        x = dryden_initial_state_seeded(seed, params)
    else:
        x = (0.0, 0.0, 0.0, 0.0, 0.0)
    y = dryden_output(x, params)
    out[0, 0], out[0, 1], out[0, 2] = y[0], y[1], y[2]
    h2 = 0.5 * dt
    h6 = dt / 6.0
    for k in range(n):
        nz = dryden_noise_seeded(seed, (k + 0.5) * dt, params)
        k1 = dryden_derivative(x, nz, params)
        x2 = (x[0] + h2 * k1[0], x[1] + h2 * k1[1], x[2] + h2 * k1[2], x[3] + h2 * k1[3],
              x[4] + h2 * k1[4])
        k2 = dryden_derivative(x2, nz, params)
        x3 = (x[0] + h2 * k2[0], x[1] + h2 * k2[1], x[2] + h2 * k2[2], x[3] + h2 * k2[3],
              x[4] + h2 * k2[4])
        k3 = dryden_derivative(x3, nz, params)
        x4 = (x[0] + dt * k3[0], x[1] + dt * k3[1], x[2] + dt * k3[2], x[3] + dt * k3[3],
              x[4] + dt * k3[4])
        k4 = dryden_derivative(x4, nz, params)
        x = (x[0] + h6 * (k1[0] + 2.0 * (k2[0] + k3[0]) + k4[0]),
             x[1] + h6 * (k1[1] + 2.0 * (k2[1] + k3[1]) + k4[1]),
             x[2] + h6 * (k1[2] + 2.0 * (k2[2] + k3[2]) + k4[2]),
             x[3] + h6 * (k1[3] + 2.0 * (k2[3] + k3[3]) + k4[3]),
             x[4] + h6 * (k1[4] + 2.0 * (k2[4] + k3[4]) + k4[4]))
        y = dryden_output(x, params)
        out[k + 1, 0], out[k + 1, 1], out[k + 1, 2] = y[0], y[1], y[2]
    return out


def dryden_matrices(params) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(A 5×5, B 5×3, C 3×5) of ẋ = A x + B n, (u, v, w) = C x from a packed array
    (for analysis: transfer functions, Lyapunov equations, exact discretisation)."""
    p = np.asarray(params, dtype=float)
    ru, rv, rw = p[D_RATE:D_RATE + 3]
    ku, kv, kw = p[D_GAIN:D_GAIN + 3]
    A = np.zeros((5, 5))
    B = np.zeros((5, 3))
    C = np.zeros((3, 5))
    A[0, 0] = -ru
    A[1, 1], A[2, 1], A[2, 2] = -rv, rv, -rv
    A[3, 3], A[4, 3], A[4, 4] = -rw, rw, -rw
    B[0, 0], B[1, 1], B[3, 2] = ru * ku, rv * kv, rw * kw
    C[0, 0] = 1.0
    C[1, 1], C[1, 2] = SQRT3, 1.0 - SQRT3
    C[2, 3], C[2, 4] = SQRT3, 1.0 - SQRT3
    return A, B, C
