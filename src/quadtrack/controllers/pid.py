"""Cascaded PID in the style of common autopilots (PX4-like multicopter cascade), full state.

Loops, outer to inner (earth frame NED, body axes x fwd / y right / z down)::

    position P     v_sp  = ẋ_d + K_pos ⊙ (x_d − x)
    velocity PI    a_sp  = ẍ_d + K_vel ⊙ (v_sp − v) + I_v,   İ_v = K_vi ⊙ (v_sp − v)
    thrust vector  F     = m (a_sp − g e3), horizontal part limited to a tilt of max_tilt
                   T_T   = −F · b3            (projection on the current body z axis)
    attitude       R_c from b3c = −F/‖F‖ and the heading b1d = (cos ψ_d, sin ψ_d, 0)
                   (the same construction as the geometric law), error on SO(3)
                   e_R = ½(R_cᵀR_L − R_LᵀR_c)^∨ (≈ the rotation vector for small errors)
    attitude P     Ω_sp  = −K_att ⊙ e_R + ψ̇_d R e3, clipped to ±max_rate per axis
    rate PID       τ     = K_rate ⊙ e_Ω + I_Ω + K_d ⊙ ė_Ω,   e_Ω = Ω_sp − Ω,  İ_Ω = K_ri ⊙ e_Ω
                   M_b   = J τ   (inertia-normalised rate loop, no gyroscopic cancellation)

No derivative of the measured rate is available, so the D term acts on the rate error
through a first-order filter: with state ē, ė_Ω ≈ ω_f (e_Ω − ē), ē' = ω_f (e_Ω − ē)
(transfer function s ω_f/(s + ω_f)); as in PX4's defaults the yaw D gain is zero, so only
roll and pitch carry a filter state. The velocity loop has no D term (it would need
the acceleration). Anti-windup: each integrator stops integrating when it sits at its
clamp and the error would push it further, and its value is clipped to the clamp.

Controller states (8 = layout.NXC): 0-2 I_v [m/s²] (earth x, y, z), 3-5 I_Ω [rad/s²]
(p, q, r), 6-7 ē for p, q [rad/s].
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields

import numpy as np

from ..jit import kernel
from ..layout import (
    IP,
    IPHI,
    IPSI,
    IQ,
    IR,
    ITHETA,
    IVX,
    IX,
    NVEH,
    NXC,
    V_G,
    V_JXX,
    V_JYY,
    V_JZZ,
    V_M,
)
from ..model.vehicle import VehicleParams
from ..validation import (
    ConfigError,
    reject_unknown,
    require_finite,
    require_nonnegative,
    require_positive,
)
from .base import Controller
from .geometric import attitude_error, body_axes, desired_frame, vdot
from .registry import Law, controller_states, store_states

CTRL_PID = 2
NSTATE = 8

_G = NVEH
(G_POS_XY, G_POS_Z, G_VEL_XY, G_VEL_Z, G_VELI_XY, G_VELI_Z, G_VELI_LIM, G_TILT,
 G_ATT_RP, G_ATT_Y, G_MAXR_RP, G_MAXR_Y, G_RATE_RP, G_RATE_Y, G_RATEI_RP, G_RATEI_Y,
 G_RATED_RP, G_RATEI_LIM, G_DCUT) = range(_G, _G + 19)


@kernel
def _clip(v: float, lim: float) -> float:
    return min(max(v, -lim), lim)


@kernel
def _integrate(state: float, rate: float, lim: float) -> float:
    """Integrator derivative with conditional-integration anti-windup at ±lim."""
    if (state >= lim and rate > 0.0) or (state <= -lim and rate < 0.0):
        return 0.0
    return rate


@kernel
def pid_terms(x, xc, ref, C):
    """The cascade at state x: returns (T_T, L, M, N, dxc as 8-tuple, rate error (p, q, r))."""
    m, g = C[V_M], C[V_G]
    # position P → velocity set point
    kpos = (C[G_POS_XY], C[G_POS_XY], C[G_POS_Z])
    kvel = (C[G_VEL_XY], C[G_VEL_XY], C[G_VEL_Z])
    kvi = (C[G_VELI_XY], C[G_VELI_XY], C[G_VELI_Z])
    vlim = C[G_VELI_LIM]
    ev0 = ref[0, 1] + kpos[0] * (ref[0, 0] - x[IX]) - x[IVX]
    ev1 = ref[1, 1] + kpos[1] * (ref[1, 0] - x[IX + 1]) - x[IVX + 1]
    ev2 = ref[2, 1] + kpos[2] * (ref[2, 0] - x[IX + 2]) - x[IVX + 2]
    # velocity PI → acceleration set point → force
    ax = ref[0, 2] + kvel[0] * ev0 + _clip(xc[0], vlim)
    ay = ref[1, 2] + kvel[1] * ev1 + _clip(xc[1], vlim)
    az = ref[2, 2] + kvel[2] * ev2 + _clip(xc[2], vlim)
    fx, fy = m * ax, m * ay
    up = max(-m * (az - g), 0.1 * m * g)  # upward component, kept positive
    hmax = up * math.tan(C[G_TILT])
    h = math.sqrt(fx * fx + fy * fy)
    if h > hmax:
        fx, fy = fx * hmax / h, fy * hmax / h
    n = math.sqrt(fx * fx + fy * fy + up * up)
    b3c = (-fx / n, -fy / n, up / n)
    r1, r2, r3 = body_axes(x[IPHI], x[ITHETA], x[IPSI])
    thrust = -vdot((fx, fy, -up), r3)
    # attitude P on the SO(3) error
    zero = (0.0, 0.0, 0.0)
    b1, b2, b3, _, _ = desired_frame(b3c, zero, zero, ref[3, 0], 0.0, 0.0)
    _, eR, _ = attitude_error(b1, b2, b3, r1, r2, r3)
    wff = ref[3, 1]
    wsp0 = _clip(-C[G_ATT_RP] * eR[0] + wff * r1[2], C[G_MAXR_RP])
    wsp1 = _clip(-C[G_ATT_RP] * eR[1] + wff * r2[2], C[G_MAXR_RP])
    wsp2 = _clip(-C[G_ATT_Y] * eR[2] + wff * r3[2], C[G_MAXR_Y])
    # rate PID (D on the filtered rate error, roll and pitch)
    e0, e1, e2 = wsp0 - x[IP], wsp1 - x[IQ], wsp2 - x[IR]
    ilim, wf = C[G_RATEI_LIM], 2.0 * math.pi * C[G_DCUT]
    d0, d1 = wf * (e0 - xc[6]), wf * (e1 - xc[7])
    t0 = C[G_RATE_RP] * e0 + _clip(xc[3], ilim) + C[G_RATED_RP] * d0
    t1 = C[G_RATE_RP] * e1 + _clip(xc[4], ilim) + C[G_RATED_RP] * d1
    t2 = C[G_RATE_Y] * e2 + _clip(xc[5], ilim)
    dxc = (_integrate(xc[0], kvi[0] * ev0, vlim), _integrate(xc[1], kvi[1] * ev1, vlim),
           _integrate(xc[2], kvi[2] * ev2, vlim),
           _integrate(xc[3], C[G_RATEI_RP] * e0, ilim), _integrate(xc[4], C[G_RATEI_RP] * e1, ilim),
           _integrate(xc[5], C[G_RATEI_Y] * e2, ilim), d0, d1)
    return (thrust, C[V_JXX] * t0, C[V_JYY] * t1, C[V_JZZ] * t2, dxc, (e0, e1, e2))


@kernel
def pid_output(x, xc, ref, C, O, u):
    """Wrench u = (T_T, L, M, N); returns the integrator/filter derivatives (8-tuple)."""
    u[0], u[1], u[2], u[3], d, _ = pid_terms(x, xc, ref, C)
    return d


@kernel
def pid_state_derivative(x, xc, ref, u, C, O):
    """Integrator/filter derivatives with x and ref held at the last control tick (ZOH)."""
    return pid_terms(x, xc, ref, C)[4]


@kernel
def pid_rate_error(x, xc, ref, C):
    """Rate error e_Ω = Ω_sp − Ω at state x (used to start the D filter without a kick)."""
    return pid_terms(x, xc, ref, C)[5]


@dataclass(frozen=True)
class PIDGains:
    """Gains of the cascade, tuned for the Table-1 vehicle (rate loops are J-normalised,
    so they carry over to other inertias).

    Bandwidths step down by ~3 per loop: rate 25 s⁻¹, attitude 8 s⁻¹, velocity 2.5–4 s⁻¹,
    position 1–1.5 s⁻¹.
    """

    pos_p_xy: float = 1.0  #: [1/s]
    pos_p_z: float = 1.5  #: [1/s]
    vel_p_xy: float = 2.5  #: [1/s]
    vel_p_z: float = 4.0  #: [1/s]
    vel_i_xy: float = 1.0  #: [1/s²]
    vel_i_z: float = 2.0  #: [1/s²]
    vel_int_limit: float = 3.0  #: velocity-integrator clamp [m/s²]
    max_tilt: float = 0.7853981633974483  #: largest commanded tilt of b3c [rad] (45°)
    att_p_rp: float = 8.0  #: [1/s]
    att_p_yaw: float = 4.0  #: [1/s]
    max_rate_rp: float = 4.0  #: roll/pitch rate set-point limit [rad/s]
    max_rate_yaw: float = 3.0  #: yaw rate set-point limit [rad/s]
    rate_p_rp: float = 25.0  #: [1/s]
    rate_p_yaw: float = 10.0  #: [1/s]
    rate_i_rp: float = 10.0  #: [1/s²]
    rate_i_yaw: float = 5.0  #: [1/s²]
    rate_d_rp: float = 0.05  #: D gain on the filtered rate error [-]
    rate_int_limit: float = 5.0  #: rate-integrator clamp [rad/s²]
    rate_d_cutoff_hz: float = 30.0  #: D-filter cutoff [Hz]

    def __post_init__(self) -> None:
        for f in fields(self):
            require_finite(f"controller.gains.{f.name}", getattr(self, f.name))
        for name in ("pos_p_xy", "pos_p_z", "vel_p_xy", "vel_p_z", "vel_int_limit", "att_p_rp",
                     "att_p_yaw", "max_rate_rp", "max_rate_yaw", "rate_p_rp", "rate_p_yaw",
                     "rate_int_limit", "rate_d_cutoff_hz"):
            require_positive(f"controller.gains.{name}", getattr(self, name))
        for name in ("vel_i_xy", "vel_i_z", "rate_i_rp", "rate_i_yaw", "rate_d_rp"):
            require_nonnegative(f"controller.gains.{name}", getattr(self, name))
        if not 0.0 < self.max_tilt < math.pi / 2.0:
            raise ConfigError(f"controller.gains.max_tilt must be in (0, π/2) rad, got "
                              f"{self.max_tilt!r}")

    def to_array(self) -> np.ndarray:
        return np.array([getattr(self, f.name) for f in fields(self)])


@dataclass(frozen=True)
class CascadedPIDController(Controller):
    """PX4-style cascaded PID (kind 2), full-state feedback; no cos φ in the law.

    >>> ctrl = CascadedPIDController(gains=PIDGains(pos_p_xy=0.8))
    """

    gains: PIDGains = field(default_factory=PIDGains)

    kind = CTRL_PID
    n_states = NSTATE
    name = "pid"
    state_names = ("int_vx", "int_vy", "int_vz", "int_p", "int_q", "int_r", "dfilt_p",
                   "dfilt_q")
    roll_limited = False

    def __post_init__(self) -> None:
        if not isinstance(self.gains, PIDGains):
            raise ConfigError("controller.gains must be a PIDGains")

    def gain_array(self) -> np.ndarray:
        return self.gains.to_array()

    def option_array(self) -> np.ndarray:
        return np.array([self.kind], dtype=np.int64)

    def initial_state(self, x0: np.ndarray, ref0: np.ndarray,
                      belief: VehicleParams | None = None) -> np.ndarray:
        """Integrators zero; the D filters start at the initial rate error (no derivative kick)."""
        xc = np.zeros(NXC)
        x = np.zeros(x0.shape[0] + NXC)
        x[:x0.shape[0]] = x0
        e = pid_rate_error(x, xc, np.ascontiguousarray(ref0, dtype=float),
                           self.param_array(belief))
        xc[6], xc[7] = e[0], e[1]
        return xc

    @classmethod
    def from_config(cls, table: dict) -> CascadedPIDController:
        """[controller] table: type = "pid", [controller.gains] with PIDGains fields."""
        reject_unknown("controller", table, ["type", "gains"])
        gains = table.get("gains", {})
        if not isinstance(gains, dict):
            raise ConfigError("controller.gains must be a table")
        reject_unknown("controller.gains", gains, [f.name for f in fields(PIDGains)])
        return cls(gains=PIDGains(**gains))

    def describe(self) -> dict:
        return {"name": self.name, "gains": asdict(self.gains)}


@kernel(forceinline=True)
def pid_law_output(t, y, ty, ref, C, O, u, dx) -> None:
    """The cascade for the engines (:mod:`.registry`): wrench and integrator derivatives."""
    store_states(dx, pid_output(y, controller_states(y), ref, C, O, u))


@kernel(inline=True)
def pid_law_held(t, x_tick, x, ref, u, C, O, dx) -> None:
    """Integrator and filter derivatives under zero-order hold."""
    store_states(dx, pid_state_derivative(x_tick, controller_states(x), ref, u, C, O))


#: The cascaded PID in the registry of compiled laws.
PID_LAW = Law("quadtrack.pid", pid_law_output, pid_law_held)
CascadedPIDController.law = PID_LAW
