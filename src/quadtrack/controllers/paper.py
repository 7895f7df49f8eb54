"""The paper's controller (Section III): altitude law (11)-(12), attitude cancellation
(14, corrected), planar law (16) and the yaw law of Remark 2.

Its input is a :class:`Measurement`, which has no ż field: the law cannot read the
vertical velocity. Gains are a :class:`PaperGains` (Table 2); the readings and
beyond-the-paper options are a :class:`PaperOptions`. Both pack into the flat
arrays that the compiled engines pass to :func:`paper_output`.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields, replace

import numpy as np

from ..jit import kernel
from ..layout import NVEH, NXC, V_G, V_JXX, V_JYY, V_JZZ, V_M
from ..model.rotations import attitude_trig
from ..model.vehicle import VehicleParams
from ..validation import (
    ConfigError,
    reject_unknown,
    require_bool,
    require_choice,
    require_finite,
    require_int,
    require_positive,
    require_type,
)
from .altitude import altitude_s, estimator_derivative, gamma_rates
from .base import Controller
from .planar import DESIGN_MODELS, YAW_MODES, planar_law, specific_thrust_xy
from .registry import Law, controller_states, paper_measurement, store_states
from .rejection import (
    horizontal_disturbance,
    integral_weight,
    lagged_thrust_rate,
    rejection_derivative,
    thrust_scale,
    vertical_thrust_flown,
)
from .saturation import GAMMA_READINGS, gamma_plus

# --- partial measurement layout (no ż by construction) -------------------
MEAS_FIELDS = ("x", "y", "z", "vx", "vy", "phi", "theta", "psi", "p", "q", "r")
NMEAS = len(MEAS_FIELDS)

# --- gain block offsets inside the controller parameter array -------------
_G = NVEH
G_KP, G_KD, G_G11, G_G12, G_G13 = _G, _G + 1, _G + 2, _G + 3, _G + 4
G_KPX, G_KDX, G_KAX, G_KJX = _G + 5, _G + 6, _G + 7, _G + 8
G_KPPSI, G_KDPSI, G_SIGMA, G_DELTA = _G + 9, _G + 10, _G + 11, _G + 12
G_KI, G_KIX, G_G21 = _G + 13, _G + 14, _G + 15  # disturbance rejection (.rejection)
G_G22, G_G23 = _G + 16, _G + 17  # observer of order 2 and 3 (R8)
G_TAUM = _G + 18  # believed motor time constant of thrust_lag (R10)
NPARAM = _G + 19

# --- option slots in the controller option (int) array --------------------
O_KIND, O_GAMMA, O_DESIGN, O_YAW, O_CANCEL, O_FF, O_GDOT = 0, 1, 2, 3, 4, 5, 6
O_AINT, O_PINT, O_DOB, O_ZDD, O_KAPPA, O_TLAG = 7, 8, 9, 10, 11, 12
NOPT = 13

CANCEL_MODES = {"corrected": 0, "printed": 1}
ESTIMATOR_INITS = ("zero", "at_rest")
ZDDOT_SOURCES = {"model": 0, "estimated": 1}
NSTATE = 3  # ẑ2, σ11, σ12: the paper's states
#: every controller-state slot of the law, x[12:24]; the last nine are the
#: disturbance-rejection states of :mod:`.rejection` (zero unless their option is on)
STATE_NAMES = ("zhat2", "sigma11", "sigma12", "eta_z", "eta_x", "eta_y", "zeta_x", "zeta_y",
               "zeta2_x", "zeta2_y", "zeta3_x", "zeta3_y")
XC_ETA_Z, XC_ETA_X, XC_ETA_Y, XC_ZETA_X, XC_ZETA_Y = 3, 4, 5, 6, 7
XC_ZETA2_X, XC_ZETA2_Y, XC_ZETA3_X, XC_ZETA3_Y = 8, 9, 10, 11  # observer of order 2, 3 (R8)
#: thrust_lag's state, the lagged specific thrust f (R10): the slot of ζ3_x, which is free
#: with observer_order ≤ 2
XC_THRUST = XC_ZETA3_X
THRUST_STATE_NAME = "thrust_lagged"


@kernel(inline=True)
def observer_states(xc):
    """(ζ1_x, ζ1_y, ζ2_x, ζ2_y, ζ3_x, ζ3_y): the horizontal observer's slots of ``xc``."""
    return (xc[XC_ZETA_X], xc[XC_ZETA_Y], xc[XC_ZETA2_X], xc[XC_ZETA2_Y], xc[XC_ZETA3_X],
            xc[XC_ZETA3_Y])


@dataclass(frozen=True)
class Measurement:
    """What the paper's controller may read: the full state except ż (SI, NED)."""

    x: float
    y: float
    z: float
    vx: float
    vy: float
    phi: float
    theta: float
    psi: float
    p: float
    q: float
    r: float

    def to_array(self) -> np.ndarray:
        return np.array([getattr(self, f) for f in MEAS_FIELDS])

    @classmethod
    def from_state(cls, x: np.ndarray) -> Measurement:
        """Take the measurement from a full 12-state vector, dropping ż."""
        return cls(*(float(x[i]) for i in (0, 1, 2, 3, 4, 6, 7, 8, 9, 10, 11)))


@dataclass(frozen=True)
class PaperGains:
    """Gains of Table 2 (pole placements: altitude (−1.5, −1.75), estimator
    (−1.5, −1.75, −2.5), planar (−0.5, −0.5, −0.75, −1.25))."""

    kp: float = 2.625  #: altitude position gain k_p of eq (11) [1/s²]
    kd: float = 3.25  #: altitude velocity gain k_d of eq (11) [1/s]
    Gamma11: float = -5.75  #: estimator gain Γ11 of eq (12) [1/s]
    Gamma12: float = -10.75  #: estimator gain Γ12 of eq (12) [1/s²]
    Gamma13: float = -6.5625  #: estimator gain Γ13 of eq (12) [1/s³]
    Kp: float = 0.234375  #: planar gain on X1 = X − X_d in eq (16) [1/s⁴]
    Kd: float = 1.4375  #: planar gain on X2 = Ẋ1 in eq (16) [1/s³]
    Ka: float = 3.1875  #: planar gain on X3 = Ẍ1 in eq (16) [1/s²]
    Kj: float = 3.0  #: planar gain on X4 = X1⁽³⁾ in eq (16) [1/s]
    kp_psi: float = 2.625  #: yaw gain k_pψ of Remark 2 [1/s²]
    kd_psi: float = 3.5  #: yaw rate gain k_dψ of Remark 2 [1/s]
    sigma: float = 10.0  #: σ of the bounded function γ+ (Definition 1) [m/s²]
    delta: float = 1.02  #: δ > 1 of γ+ (Definition 1): γ+ ∈ (σ(δ − 1), σ(δ + 1))
    #: altitude integral gain k_i of (R2), used with altitude_integral: λ³ + k_dλ² + k_pλ + k_i
    #: (0.625 with Table 2's k_p, k_d: poles −2.17, −0.54 ± 0.06j) [1/s³]
    ki: float = 0.625
    #: planar integral gain K_i of (R3), used with planar_integral:
    #: λ⁵ + K_jλ⁴ + K_aλ³ + K_dλ² + K_pλ + K_i (0.0125 with Table 2: slowest pole −0.127) [1/s⁵]
    Ki: float = 0.0125
    #: pole Γ21 < 0 of the horizontal disturbance observer (R4), used with planar_observer;
    #: with observer_order n > 1 the first coefficient of λⁿ − Γ21λⁿ⁻¹ − … − Γ2n (R8) [1/s]
    Gamma21: float = -2.5
    #: observer gain Γ22 of (R8), used with observer_order ≥ 2 [1/s²]
    Gamma22: float = 0.0
    #: observer gain Γ23 of (R8), used with observer_order = 3 [1/s³]
    Gamma23: float = 0.0
    #: believed motor time constant τ̂_m of (R10), used with thrust_lag: the law's model of
    #: the lag between its thrust command and the thrust flown (MotorModel.time_constant) [s]
    tau_m: float = 0.03

    def __post_init__(self) -> None:
        for f in fields(self):
            require_finite(f"controller.gains.{f.name}", getattr(self, f.name))
        require_positive("controller.gains.sigma", self.sigma)
        require_positive("controller.gains.tau_m", self.tau_m)
        if self.delta <= 1.0:
            raise ConfigError(f"controller.gains.delta must be > 1 (Definition 1), got "
                              f"{self.delta}")

    def to_array(self) -> np.ndarray:
        return np.array([getattr(self, f.name) for f in fields(self)])

    @classmethod
    def from_poles(cls, altitude=None, estimator=(-1.5, -1.75, -2.5),
                   planar=None, yaw=None, sigma: float = 10.0,
                   delta: float = 1.02, *, altitude_integral=None, planar_integral=None,
                   planar_observer=None) -> PaperGains:
        """Gains that place the closed-loop poles of the altitude, estimator, planar and yaw loops.

        Altitude: λ² + k_d λ + k_p (2 poles; default Table 2's (−1.5, −1.75)); estimator:
        λ³ − Γ11λ² − Γ12λ − Γ13 (3); planar: λ⁴ + K_j λ³ + K_a λ² + K_d λ + K_p (4; default
        (−0.5, −0.5, −0.75, −1.25)); yaw: λ² + k_dψ λ + k_pψ (2; default: the poles of
        Table 2's k_pψ = 2.625, k_dψ = 3.5, i.e. −1.75 ± √0.4375). Each set must
        have exactly that many poles, all with negative real part (Hurwitz), complex ones in
        conjugate pairs (real gains); otherwise a ConfigError names the loop.

        Disturbance rejection (:mod:`.rejection`), keyword only:
        ``altitude_integral``: 3 poles of λ³ + k_d λ² + k_p λ + k_i (sets k_p, k_d and k_i;
        then ``altitude`` must not be given); ``planar_integral``: 5 poles of
        λ⁵ + K_j λ⁴ + K_a λ³ + K_d λ² + K_p λ + K_i (sets K_p … K_j and K_i; then ``planar``
        must not be given); ``planar_observer``: 1 pole, Γ21 of (R4), or n = 2 or 3 poles of
        λⁿ − Γ21λⁿ⁻¹ − … − Γ2n (R8), for ``PaperOptions(observer_order=n)``. Gains not placed
        keep their defaults (k_i = 0.625, K_i = 0.0125, Γ21 = −2.5, Γ22 = Γ23 = 0).
        """
        extra = {}
        a, ki = _loop_coefficients("altitude", altitude, (-1.5, -1.75), altitude_integral)
        pl, Ki = _loop_coefficients("planar", planar, (-0.5, -0.5, -0.75, -1.25),
                                    planar_integral)
        if ki is not None:
            extra["ki"] = ki
        if Ki is not None:
            extra["Ki"] = Ki
        if planar_observer is not None:
            obs = planar_observer if np.ndim(planar_observer) else (planar_observer,)
            n = len(obs)
            if not 1 <= n <= 3:
                raise ConfigError(f"poles of the planar_observer loop: expected 1, 2 or 3 poles "
                                  f"(observer_order 1, 2, 3), got {n} ({planar_observer!r})")
            c = characteristic_coefficients("planar_observer", obs, n)
            for k in range(1, n + 1):
                extra[f"Gamma2{k}"] = -c[k]
        e = characteristic_coefficients("estimator", estimator, 3)
        # yaw not given: Table 2's gains themselves (their roots −1.75 ± √0.4375 would come
        # back as k_pψ = 2.6249999999999996)
        yw = ([1.0, 3.5, 2.625] if yaw is None
              else characteristic_coefficients("yaw", yaw, 2))
        return cls(kp=a[2], kd=a[1], Gamma11=-e[1], Gamma12=-e[2], Gamma13=-e[3],
                   Kp=pl[4], Kd=pl[3], Ka=pl[2], Kj=pl[1], kp_psi=yw[2], kd_psi=yw[1],
                   sigma=sigma, delta=delta, **extra)

    @classmethod
    def robust(cls) -> PaperGains:
        """Gains for :meth:`PaperOptions.robust`: the poles of :data:`ROBUST_POLES`.

        k_p = 9.125, k_d = 5.25, k_i = 5.25; Γ of Table 2; K_p = 37.59375, K_d = 46.71875,
        K_a = 28.4375, K_j = 8.5, K_i = 11.8125; Γ21 = −5; k_pψ, k_dψ of Table 2."""
        return cls.from_poles(**ROBUST_POLES)


#: Poles of :meth:`PaperGains.robust` (docs/disturbance-rejection.md): Table 2's altitude
#: poles with an integral pole at −2, Table 2's estimator, planar poles (−1.5 … −2.25) with an
#: integral pole at −1, the horizontal observer at −5, Table 2's yaw.
ROBUST_POLES = {"altitude_integral": (-1.5, -1.75, -2.0), "estimator": (-1.5, -1.75, -2.5),
                "planar_integral": (-1.5, -1.75, -2.0, -2.25, -1.0), "planar_observer": -5.0}

#: Poles for gusts on an uncertain, lagging vehicle (docs/disturbance-rejection.md §5), with
#: ``PaperOptions.robust(observer_order=2, thrust_lag=True)`` (:meth:`PaperController.gusts`):
#: the robust altitude poles, the estimator 8× Table 2's, planar 3.3× the robust poles and the
#: observer of order 2 at (−8, −8). Measured on the circle in moderate Dryden turbulence and
#: with ±20 % mass, ±30 % inertia, 30 ms motor lag and 10 ms delay at once in the doc.
#: Fragile for a large initial error (the tilt limit), like every fast set.
GUST_POLES = {"altitude_integral": (-1.5, -1.75, -2.0), "estimator": (-12.0, -14.0, -20.0),
              "planar_integral": (-4.95, -5.775, -6.6, -7.425, -3.3),
              "planar_observer": (-8.0, -8.0)}


def _loop_coefficients(loop: str, poles, default, integral_poles):
    """(monic coefficients of the loop without its integral, integral gain or None): from
    ``poles`` (n = len(default) of them; ``default`` if None), or from ``integral_poles``
    (n + 1, the last coefficient the integral gain); a ConfigError if both are given."""
    n = len(default)
    if integral_poles is None:
        return characteristic_coefficients(loop, default if poles is None else poles, n), None
    if poles is not None:
        raise ConfigError(f"poles of the {loop} loop: give either {loop} ({n} poles, no "
                          f"integral) or {loop}_integral ({n + 1} poles), not both")
    c = characteristic_coefficients(f"{loop}_integral", integral_poles, n + 1)
    return c[:n + 1], c[n + 1]


def characteristic_coefficients(loop: str, poles, n: int) -> list[float]:
    """Monic characteristic polynomial [1, c1, …, cn] with roots ``poles`` (validated)."""
    field = f"poles of the {loop} loop"
    try:
        p = np.asarray(list(poles), dtype=complex)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{field}: expected {n} numbers, got {poles!r}") from exc
    if p.shape != (n,):
        raise ConfigError(f"{field}: expected exactly {n} poles, got {p.size} ({poles!r})")
    if not np.all(np.isfinite(p)):
        raise ConfigError(f"{field} must be finite, got {poles!r}")
    if np.any(p.real >= 0.0):
        raise ConfigError(f"{field} must all have negative real parts (a stable loop), got "
                          f"{poles!r}")
    rest = list(p[np.abs(p.imag) > 0.0])
    while rest:  # every complex pole needs its conjugate: real coefficients
        z = rest.pop()
        k = np.argmin([abs(w - np.conj(z)) for w in rest]) if rest else None
        if k is None or abs(rest[k] - np.conj(z)) > 1e-9 * max(1.0, abs(z)):
            raise ConfigError(f"{field}: the complex pole {z} has no conjugate "
                              f"{np.conj(z)} (real gains need conjugate pairs), got {poles!r}")
        rest.pop(int(k))
    return [float(c) for c in np.real(np.poly(p))]


@dataclass(frozen=True)
class PaperOptions:
    """Readings of the paper and the options that go beyond it.

    The defaults are the paper's law on the rigid-body design model (the vehicle a user
    flies); :meth:`published` is the law exactly as printed, eq-9 design included.

    gamma:         reading of Definition 1's tanh argument ('shifted', 'scaled', 'unscaled')
    design:        planar design model ('rigid' the rigid body, default; 'eq9' the paper's)
    yaw:           'regulation' (as printed), 'error' (on ψ − ψ_d), 'exact' (decoupled tracking)
    cancellation:  attitude cancellation 'corrected' (Ω×JΩ + Jτ) or 'printed' (−Ω×JΩ + Jτ)
    feedforward:   add X_d⁽⁴⁾ to the planar law and z_d⁽⁴⁾ to the estimator (B_Ξ z_d⁽⁴⁾)
    gamma_dot:     0 drop γ̇+, γ̈+ (Remark 1); 1 use γ̇+; 2 use γ̇+ and γ̈+ (from the estimator)
    estimator_init: 'zero' (the paper: all estimator states 0) or 'at_rest' (states that make
                   Ξ(0) = 0 when the vehicle starts at rest, ż(0) = 0: no estimator transient)

    Disturbance rejection (:mod:`.rejection`, docs/disturbance-rejection.md), all off by
    default; none of them reads ż:

    altitude_integral: integral action in the altitude law, s + k_i η_z, η_z' = w(s) z1
                   (R1-R2): no steady altitude error whatever the needed thrust (the γ+
                   shape leaves (γ+⁻¹(a) − a)/k_p without it)
    planar_integral: integral action on X1 in law (16), v − K_i η, η' = X1 (R3)
    planar_observer: observer of a constant horizontal acceleration d̂ = ζ − Γ21 V,
                   ζ' = Γ21(γ+N + d̂), added to X3 of law (16) (R4-R5): a constant push (wind,
                   tether) costs no steady error
    observer_order: 1 (R4, a constant d), 2 or 3: the observer also estimates ḋ (and d̈),
                   which the law adds to X4 (and subtracts from v) (R8-R9): a varying push
                   (gusts) is rejected too; gains Γ21, Γ22, Γ23
    zddot:         z̈1 in the γ̈+ reconstruction (gamma_dot = 2): 'model' (−γ+ + g − z̈_d, exact
                   only for a correct belief) or 'estimated' (−γ+ − σ11 − Γ12 z1, from the
                   estimator; R6): the model form makes γ̈+ fragile under mass error
    thrust_scale:  the planar law (16) and the observer use κγ+, κγ̇+, κγ̈+ with
                   κ = 1 + (σ11 + Γ12 z1 + g − z̈_d)/γ+ (R7), the estimator's ratio of the
                   true to the believed vertical specific thrust: a wrong mass or rotor
                   constant no longer scales the planar loop (a vertical force is taken
                   for a thrust error too: 0.5 N makes κ 6 % off)
    thrust_lag:    the estimator, κ and the observer model the thrust flown as the command
                   passed through the motors' first-order lag, f' = (T_T/m − f)/τ̂_m (R10),
                   instead of the command itself; gain tau_m. Uses the slot of ζ3_x: needs
                   observer_order ≤ 2

    :meth:`robust` is the set recommended for a vehicle that is not known exactly (with
    :meth:`PaperGains.robust`).
    """

    gamma: str = "shifted"
    design: str = "rigid"
    yaw: str = "error"
    cancellation: str = "corrected"
    feedforward: bool = False
    gamma_dot: int = 0
    estimator_init: str = "zero"
    altitude_integral: bool = False
    planar_integral: bool = False
    planar_observer: bool = False
    zddot: str = "model"
    thrust_scale: bool = False
    observer_order: int = 1
    thrust_lag: bool = False

    def __post_init__(self) -> None:
        require_choice("controller.gamma", self.gamma, GAMMA_READINGS)
        require_choice("controller.design", self.design, DESIGN_MODELS)
        require_choice("controller.yaw", self.yaw, YAW_MODES)
        require_choice("controller.cancellation", self.cancellation, CANCEL_MODES)
        object.__setattr__(self, "feedforward",
                           require_bool("controller.feedforward", self.feedforward))
        require_choice("controller.estimator_init", self.estimator_init, ESTIMATOR_INITS)
        object.__setattr__(self, "gamma_dot",
                           require_int("controller.gamma_dot", self.gamma_dot, 0, 2))
        for name in ("altitude_integral", "planar_integral", "planar_observer", "thrust_scale",
                     "thrust_lag"):
            object.__setattr__(self, name, require_bool(f"controller.{name}",
                                                        getattr(self, name)))
        require_choice("controller.zddot", self.zddot, ZDDOT_SOURCES)
        object.__setattr__(self, "observer_order",
                           require_int("controller.observer_order", self.observer_order, 1, 3))
        if self.thrust_lag and self.planar_observer and self.observer_order == 3:
            raise ConfigError("controller.thrust_lag: the lagged thrust uses the slot of the "
                              "observer of order 3 (zeta3_x); allowed with observer_order 1 "
                              "or 2, or without planar_observer")

    @classmethod
    def robust(cls, **changes) -> PaperOptions:
        """The options recommended for a vehicle whose mass, inertia or push are not known
        exactly (docs/disturbance-rejection.md): feed-forward, γ̇+ and γ̈+ with the estimated
        z̈1, exact yaw, at-rest estimator, both integrals, the horizontal disturbance
        observer and the thrust scale. Fly it with :meth:`PaperGains.robust`."""
        return cls(**{"feedforward": True, "gamma_dot": 2, "zddot": "estimated",
                      "yaw": "exact", "estimator_init": "at_rest", "altitude_integral": True,
                      "planar_integral": True, "planar_observer": True, "thrust_scale": True,
                      **changes})

    @property
    def n_states(self) -> int:
        """Controller-state slots the law uses: 3 (ẑ2, σ11, σ12), up to the last option's."""
        if self.thrust_lag:
            return XC_THRUST + 1
        if self.planar_observer:
            return XC_ZETA_Y + 1 + 2 * (self.observer_order - 1)
        if self.planar_integral:
            return XC_ETA_Y + 1
        return XC_ETA_Z + 1 if self.altitude_integral else NSTATE

    @classmethod
    def published(cls, **changes) -> PaperOptions:
        """The law as published: eq-9 design, every option off (Section III, Remarks 1-2)."""
        return cls(**{"design": "eq9", **changes})

    def to_array(self, kind: int) -> np.ndarray:
        o = np.zeros(NOPT, dtype=np.int64)
        o[O_KIND] = kind
        o[O_GAMMA] = GAMMA_READINGS[self.gamma]
        o[O_DESIGN] = DESIGN_MODELS[self.design]
        o[O_YAW] = YAW_MODES[self.yaw]
        o[O_CANCEL] = CANCEL_MODES[self.cancellation]
        o[O_FF] = int(self.feedforward)
        o[O_GDOT] = self.gamma_dot
        o[O_AINT] = int(self.altitude_integral)
        o[O_PINT] = int(self.planar_integral)
        o[O_DOB] = self.observer_order if self.planar_observer else 0
        o[O_ZDD] = ZDDOT_SOURCES[self.zddot]
        o[O_KAPPA] = int(self.thrust_scale)
        o[O_TLAG] = int(self.thrust_lag)
        return o

    def as_dict(self) -> dict:
        return asdict(self)


def check_integral_loops(gains: PaperGains, options: PaperOptions) -> None:
    """With an integral option on, its loop polynomial must be Hurwitz (ConfigError naming
    the gain otherwise): λ³ + k_dλ² + k_pλ + k_i (R2), λ⁵ + K_jλ⁴ + K_aλ³ + K_dλ² + K_pλ + K_i
    (R3), and the horizontal observer's λⁿ − Γ21λⁿ⁻¹ − … − Γ2n (R4, R8; n = 1: Γ21 < 0)."""
    g = gains
    checks = []
    if options.altitude_integral:
        checks.append(("ki", "altitude_integral", "λ³ + k_d λ² + k_p λ + k_i",
                       [1.0, g.kd, g.kp, g.ki]))
    if options.planar_integral:
        checks.append(("Ki", "planar_integral", "λ⁵ + K_j λ⁴ + K_a λ³ + K_d λ² + K_p λ + K_i",
                       [1.0, g.Kj, g.Ka, g.Kd, g.Kp, g.Ki]))
    if options.planar_observer:  # λⁿ − Γ21λⁿ⁻¹ − … − Γ2n (R8); n = 1: Γ21 < 0 (R4)
        n = options.observer_order
        poly = ("λ − Γ21", "λ² − Γ21λ − Γ22", "λ³ − Γ21λ² − Γ22λ − Γ23")[n - 1]
        checks.append((", ".join(f"Gamma2{k}" for k in range(1, n + 1)), "planar_observer",
                       poly, [1.0, -g.Gamma21, -g.Gamma22, -g.Gamma23][:n + 1]))
    for gain, option, poly, coeffs in checks:
        roots = np.roots(coeffs)
        if coeffs[-1] <= 0.0 or np.any(roots.real >= 0.0):
            raise ConfigError(
                f"controller.gains.{gain}: with {option} = true the loop {poly} must be Hurwitz; "
                f"its roots are {np.round(roots, 4).tolist()} (PaperGains.from_poles("
                f"{option}=...) places them)")


@kernel(inline=True)
def attitude_cancellation(p, q, r, tp, tq, tr, veh, printed: bool):
    """M_b = Ω × JΩ + Jτ (corrected eq 14, gives Ω̇ = τ); ``printed`` uses −Ω × JΩ."""
    jx, jy, jz = veh[V_JXX], veh[V_JYY], veh[V_JZZ]
    sgn = -1.0 if printed else 1.0
    return (
        sgn * (jz - jy) * q * r + jx * tp,
        sgn * (jx - jz) * p * r + jy * tq,
        sgn * (jy - jx) * p * q + jz * tr,
    )


@kernel(inline=True)
def _altitude(y, xc, ref, C, O):
    z1 = y[2] - ref[2, 0]
    s = altitude_s(z1, xc[0], xc[1], C[G_KP], C[G_KD], C[G_G11], C[G_G12])
    if O[O_AINT]:
        s = s + C[G_KI] * xc[XC_ETA_Z]  # (R2)
    gam, dgam, ddgam = gamma_plus(s, C[G_SIGMA], C[G_DELTA], O[O_GAMMA])
    return z1, gam, dgam, ddgam


@kernel(inline=True)
def paper_output(y, xc, ref, C, O, u):
    """Wrench command u = (T_T, L, M, N); returns the controller-state derivative
    (ẑ2', σ11', σ12' of eq 12, then η_z', η_x', η_y', ζ_x', ζ_y' of (R1), (R3), (R4)).

    y: measurement (see :data:`MEAS_FIELDS`, no ż); xc: the 8 states (ẑ2, σ11, σ12, η_z,
    η_x, η_y, ζ_x, ζ_y) (tuple or array); ref: (4, 5); C: belief vehicle block +
    :class:`PaperGains`; O: options.
    """
    return paper_output_t(y, attitude_trig(y[5], y[6], y[7]), xc, ref, C, O, u)


@kernel(inline=True)
def paper_output_t(y, tr, xc, ref, C, O, u):
    """:func:`paper_output` with the attitude trig tuple ``tr`` of y[5:8] given (the
    closed loop takes the sines once for controller and plant)."""
    z1, gam, dgam, ddgam = _altitude(y, xc, ref, C, O)
    u[0] = C[V_M] * gam * (1.0 / tr[1]) * (1.0 / tr[3])  # eq (11), T_T = m γ+ /(cφ cθ)
    ff4 = 1.0 if O[O_FF] else 0.0
    g11, g12, g13 = C[G_G11], C[G_G12], C[G_G13]
    tlag = O[O_TLAG] != 0
    gfl = vertical_thrust_flown(tr[1] * tr[3], xc[XC_THRUST], gam, tlag)
    dxc = estimator_derivative(z1, xc[0], xc[1], xc[2], gfl, ff4 * ref[2, 4], g11, g12, g13)
    aint, pint, dob = O[O_AINT] != 0, O[O_PINT] != 0, O[O_DOB] != 0
    w, dw = integral_weight(gam, C[G_SIGMA], C[G_DELTA]) if aint else (0.0, 0.0)
    gdot, gddot = gamma_rates(z1, xc[0], xc[1], xc[2], gam, dgam, ddgam, C[V_G], ref[2, 2],
                              ff4 * ref[2, 4], C[G_KP], C[G_KD], g11, g12, g13, O[O_GDOT],
                              C[G_KI] * w, C[G_KI] * dw, O[O_ZDD] != 0)
    order = O[O_DOB]
    dist = (horizontal_disturbance(observer_states(xc), y[3], y[4], C[G_G21], C[G_G22],
                                   C[G_G23], order)
            if dob else (0.0, 0.0, 0.0, 0.0, 0.0, 0.0))
    kix = C[G_KIX] if pint else 0.0
    gp, gpd, gpdd = gam, gdot, gddot
    kap = 1.0
    if O[O_KAPPA]:
        kap = thrust_scale(gfl, xc[1], z1, g12, C[V_G], ref[2, 2])
        gp, gpd, gpdd = kap * gam, kap * gdot, kap * gddot
    tp, tq, t_r, a1, a2 = planar_law(O[O_DESIGN], O[O_YAW], y, tr, ref, gp, gpd, gpdd, ff4,
                                     C[G_KPX], C[G_KDX], C[G_KAX], C[G_KJX], C[G_KPPSI],
                                     C[G_KDPSI], dist, kix * xc[XC_ETA_X],
                                     kix * xc[XC_ETA_Y])
    u[1], u[2], u[3] = attitude_cancellation(y[8], y[9], y[10], tp, tq, t_r, C,
                                             O[O_CANCEL] == 1)
    fdot = 0.0
    if tlag:  # (R10): the observer models the lagged thrust, not the command
        fdot = lagged_thrust_rate(u[0] / C[V_M], xc[XC_THRUST], C[G_TAUM])
        hx, hy = specific_thrust_xy(O[O_DESIGN], tr, kap * xc[XC_THRUST])
        a1, a2 = hx + dist[0], hy + dist[1]
    r = rejection_derivative(z1, w, y[0] - ref[0, 0], y[1] - ref[1, 0], a1, a2, dist,
                             C[G_G21], C[G_G22], C[G_G23], aint, pint, order)
    return (dxc[0], dxc[1], dxc[2], r[0], r[1], r[2], r[3], r[4], r[5], r[6],
            fdot if tlag else r[7], r[8])


@kernel(inline=True)
def paper_state_derivative(y, xc, xt, ref, u, C, O):
    """Controller-state derivatives (12), (R1), (R3), (R4) for a given thrust command u[0]
    (zero-order hold: y, ref and the controller states ``xt`` are the tick's, u the held
    command, ``xc`` the current controller states).

    The estimator (12) integrates with the current states (as the paper's law always has).
    The observer (R4) is integrated as the discrete observer a sampled controller runs:
    ζ' = Γ21(γ+N + d̂) with d̂ = ζ − Γ21 V *of the tick* held over the period, so that
    d̂_{k+1} = d̂_k + hΓ21(d̂_k − d̄_k) for the period's mean disturbance d̄_k (stable for
    h|Γ21| < 2). With the current ζ against the tick's V, d̂ would lag by −Γ21 h/2 times
    the acceleration (≈ 1 cm on the circle at 100 Hz).
    """
    z1 = y[2] - ref[2, 0]
    cc = np.cos(y[5]) * np.cos(y[6])
    a = cc * u[0] / C[V_M]
    tlag = O[O_TLAG] != 0
    gfl = vertical_thrust_flown(cc, xc[XC_THRUST], a, tlag)  # a: the held γ+
    ff4 = ref[2, 4] if O[O_FF] else 0.0
    d0, d1, d2 = estimator_derivative(z1, xc[0], xc[1], xc[2], gfl, ff4, C[G_G11], C[G_G12],
                                      C[G_G13])
    aint, pint, dob = O[O_AINT] != 0, O[O_PINT] != 0, O[O_DOB] != 0
    # under eq (11) a = cθcφ T_T/m is γ+(s) of the tick
    w = integral_weight(a, C[G_SIGMA], C[G_DELTA])[0] if aint else 0.0
    ax, ay = 0.0, 0.0
    order = O[O_DOB]
    dist = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    if dob:
        dist = horizontal_disturbance(observer_states(xt), y[3], y[4], C[G_G21], C[G_G22],
                                      C[G_G23], order)
        tm = xc[XC_THRUST] if tlag else u[0] / C[V_M]
        if O[O_KAPPA]:  # κ of the tick's estimator states and thrust flown
            gt = vertical_thrust_flown(cc, xt[XC_THRUST], a, tlag)
            tm = tm * thrust_scale(gt, xt[1], z1, C[G_G12], C[V_G], ref[2, 2])
        # libm sines here (the inline sincos of attitude_trig is for the hot path)
        trig = (np.sin(y[5]), np.cos(y[5]), np.sin(y[6]), np.cos(y[6]), np.sin(y[7]),
                np.cos(y[7]))
        hx, hy = specific_thrust_xy(O[O_DESIGN], trig, tm)
        ax, ay = hx + dist[0], hy + dist[1]  # (κ)γ+N + d̂ of the held command
    r = rejection_derivative(z1, w, y[0] - ref[0, 0], y[1] - ref[1, 0], ax, ay, dist,
                             C[G_G21], C[G_G22], C[G_G23], aint, pint, order)
    fdot = lagged_thrust_rate(u[0] / C[V_M], xc[XC_THRUST], C[G_TAUM]) if tlag else r[7]
    return d0, d1, d2, r[0], r[1], r[2], r[3], r[4], r[5], r[6], fdot, r[8]


@dataclass(frozen=True)
class PaperController(Controller):
    """The paper's law as a flyable controller (kind 0).

    >>> ctrl = PaperController()                      # Table 2, rigid-body design
    >>> ctrl = PaperController.published()            # exactly as printed (eq-9 design)
    >>> ctrl = PaperController(options=PaperOptions(yaw="exact", feedforward=True))
    """

    gains: PaperGains = field(default_factory=PaperGains)
    options: PaperOptions = field(default_factory=PaperOptions)

    kind = 0
    name = "paper"

    def __post_init__(self) -> None:
        require_type("controller.gains", self.gains, PaperGains, "a PaperGains")
        require_type("controller.options", self.options, PaperOptions, "a PaperOptions")
        check_integral_loops(self.gains, self.options)

    @property
    def n_states(self) -> int:  # type: ignore[override]
        """Controller states in use: ẑ2, σ11, σ12, then the disturbance-rejection states up
        to the last option that is on (:attr:`PaperOptions.n_states`)."""
        return self.options.n_states

    @property
    def state_names(self) -> tuple[str, ...]:  # type: ignore[override]
        """Names of the slots x[12:12 + n_states] (:data:`STATE_NAMES`; slot 10 is
        ``thrust_lagged`` with thrust_lag)."""
        names = STATE_NAMES[:self.n_states]
        if self.options.thrust_lag:
            names = (*names[:XC_THRUST], THRUST_STATE_NAME, *names[XC_THRUST + 1:])
        return names

    @classmethod
    def published(cls) -> PaperController:
        """The paper's law exactly as published: Table 2 gains, eq-9 design, no options."""
        return cls(options=PaperOptions.published())

    @classmethod
    def robust(cls, **changes) -> PaperController:
        """The configuration recommended for an uncertain vehicle (docs/disturbance-rejection.md):
        :meth:`PaperOptions.robust` (``changes`` override its fields) with
        :meth:`PaperGains.robust`."""
        return cls(gains=PaperGains.robust(), options=PaperOptions.robust(**changes))

    @classmethod
    def gusts(cls, tau_m: float = 0.03, **changes) -> PaperController:
        """The configuration for turbulence (docs/disturbance-rejection.md §5):
        :meth:`PaperOptions.robust` with the observer of order 2 and ``thrust_lag``
        (``changes`` override its fields), the gains of :data:`GUST_POLES` and the believed
        motor time constant ``tau_m`` [s]; for a vehicle that starts near its reference."""
        gains = replace(PaperGains.from_poles(**GUST_POLES), tau_m=tau_m)
        return cls(gains=gains, options=PaperOptions.robust(
            **{"observer_order": 2, "thrust_lag": True, **changes}))

    def gain_array(self) -> np.ndarray:
        return self.gains.to_array()

    def option_array(self) -> np.ndarray:
        return self.options.to_array(self.kind)

    def initial_state(self, x0: np.ndarray, ref0: np.ndarray,
                      belief: VehicleParams | None = None) -> np.ndarray:
        """Controller states at t = 0. Estimator (ẑ2, σ11, σ12): zero (the paper) or
        'at_rest'. Integrals η_z, η_x, η_y: zero. Observer ζ = Γ21 V(0), so d̂(0) = 0 (R4).

        'at_rest' solves Ξ(0) = 0 of eq (13) with ż(0) = 0: ẑ2 = ż_d − Γ11 z1,
        σ11 = z̈_d − g − Γ12 z1, σ12 = z_d⁽³⁾ − Γ13 z1. It reads z(0) and the reference only.
        """
        xc = np.zeros(NXC)
        g = self.gains
        if self.options.estimator_init == "at_rest":
            z1 = x0[2] - ref0[2, 0]
            xc[0] = ref0[2, 1] - g.Gamma11 * z1
            xc[1] = ref0[2, 2] - (belief or VehicleParams()).gravity - g.Gamma12 * z1
            xc[2] = ref0[2, 3] - g.Gamma13 * z1
        if self.options.planar_observer:
            slots = ((XC_ZETA_X, XC_ZETA_Y), (XC_ZETA2_X, XC_ZETA2_Y), (XC_ZETA3_X, XC_ZETA3_Y))
            gk = (g.Gamma21, g.Gamma22, g.Gamma23)
            for k in range(self.options.observer_order):  # d̂_k(0) = 0 (R8)
                xc[slots[k][0]] = gk[k] * x0[3]
                xc[slots[k][1]] = gk[k] * x0[4]
        if self.options.thrust_lag:  # the hover thrust of the attitude, until the first
            gravity = (belief or VehicleParams()).gravity  # command is known (below)
            xc[XC_THRUST] = gravity / (np.cos(x0[6]) * np.cos(x0[7]))
        return xc

    @property
    def starts_at_command(self) -> bool:  # type: ignore[override]
        """With thrust_lag the lagged thrust starts at the first command (R10)."""
        return self.options.thrust_lag

    def start_at_command(self, xc: np.ndarray, u0: np.ndarray,
                         belief: VehicleParams | None = None) -> np.ndarray:
        """f(0) = T_T(0)/m̂: the motors start at the first command, and so does the law's
        model of them (R10); u0[0] does not depend on f."""
        xc = xc.copy()
        if self.options.thrust_lag:
            xc[XC_THRUST] = u0[0] / (belief or VehicleParams()).mass
        return xc

    @classmethod
    def from_config(cls, table: dict) -> PaperController:
        """[controller] table: type = "paper", option fields of PaperOptions, [controller.gains]."""
        opt_names = [f.name for f in fields(PaperOptions)]
        gain_names = [f.name for f in fields(PaperGains)]
        reject_unknown("controller", table, ["type", "gains", *opt_names])
        gains = table.get("gains", {})
        if not isinstance(gains, dict):
            raise ConfigError("controller.gains must be a table")
        reject_unknown("controller.gains", gains, gain_names)
        return cls(gains=PaperGains(**gains),
                   options=PaperOptions(**{k: v for k, v in table.items() if k in opt_names}))

    def command(self, meas: Measurement, xc, ref, belief: VehicleParams | None = None
                ) -> tuple[np.ndarray, np.ndarray]:
        """(u, ẋc): wrench (T_T, L, M, N) and controller-state derivative for one measurement.

        ``meas`` is a :class:`Measurement`, which has no ż: the law cannot read it;
        ``xc`` the controller states (ẑ2, σ11, σ12, …; missing trailing states are zero);
        ``belief`` the vehicle the law believes it flies (Table 1 if not given). ẋc has the
        length of ``xc``.
        """
        if not isinstance(meas, Measurement):
            raise TypeError("meas must be a quadtrack Measurement (it has no vertical velocity)")
        xc = np.asarray(xc, dtype=float)
        if xc.ndim != 1 or len(xc) > NXC:
            raise ValueError(f"xc must hold at most {NXC} controller states, got shape "
                             f"{xc.shape}")
        full = np.zeros(NXC)
        full[:len(xc)] = xc
        u = np.zeros(4)
        d = paper_output(meas.to_array(), full, np.asarray(ref, dtype=float),
                         self.param_array(belief), self.option_array(), u)
        return u, np.array(d[:len(xc)])

    def describe(self) -> dict:
        return {"name": self.name, "gains": asdict(self.gains), "options": self.options.as_dict()}


@kernel(forceinline=True)
def paper_law_output(t, y, ty, ref, C, O, u, dx) -> None:
    """The paper's law for the engines (:mod:`.registry`): eqs (11)-(12), (14), (16) on the
    measurement without ż; ẑ2, σ11, σ12 and the rejection states into dx[IXC:]."""
    store_states(dx, paper_output_t(paper_measurement(y), ty, controller_states(y), ref, C, O,
                                    u))


@kernel
def paper_law_held(t, x_tick, x, ref, u, C, O, dx) -> None:
    """Estimator (12) and rejection states under zero-order hold: measurement and controller
    states of the tick, the controller's own states now (:func:`paper_state_derivative`)."""
    store_states(dx, paper_state_derivative(paper_measurement(x_tick), controller_states(x),
                                            controller_states(x_tick), ref, u, C, O))


#: The paper's law in the registry of compiled laws.
PAPER_LAW = Law("quadtrack.paper", paper_law_output, paper_law_held)
PaperController.law = PAPER_LAW
