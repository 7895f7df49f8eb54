"""Geometric tracking controller on SE(3): Lee, Leok & McClamroch (2010),
"Geometric tracking control of a quadrotor UAV on SE(3)", 49th IEEE CDC.

Their frames are ours: e3 points down (NED) and the thrust acts along −b3. Their
attitude R_L maps body → earth, i.e. R_L = Rᵀ with our R (earth → body, eq 3), so the
rigid-body plant reads m ẍ = m g e3 − f R_L e3 exactly as in the paper. The law::

    e_x = x − x_d,  e_v = ẋ − ẋ_d
    A   = −k_x e_x − k_v e_v − m g e3 + m ẍ_d            (desired force, earth frame)
    f   = −A · R_L e3                                    (thrust, eq 15)
    b3c = −A/‖A‖,  b1d = (cos ψ_d, sin ψ_d, 0)
    b2c = (b3c × b1d)/‖b3c × b1d‖,  b1c = b2c × b3c,  R_c = [b1c b2c b3c]
    e_R = ½ (R_cᵀ R_L − R_Lᵀ R_c)^∨,  e_Ω = Ω − R_Lᵀ R_c Ω_c
    M   = −k_R e_R − k_Ω e_Ω + Ω × JΩ − J(Ω̂ R_LᵀR_c Ω_c − R_LᵀR_c Ω̇_c)   (eq 16)

Ω_c and Ω̇_c (Ṙ_c = R_c Ω̂_c) are computed *exactly* by analytic differentiation of R_c,
not by numerical differentiation: Ȧ and Ä follow from the reference up to its snap
and from the vehicle's acceleration predicted by the belief model
(ẍ = g e3 − (f/m) R_L e3 + F_ext/m, ẋ⃛ = −(ḟ/m) R_L e3 − (f/m) R_L Ω̂ e3), which needs the
measured Ω but not Ω̇. When belief = plant (continuous control) these are the true
derivatives of R_c along the closed-loop trajectory. A force the belief does not know of
biases them: the predicted acceleration is then wrong at rest and the steady state
keeps an attitude offset (see docs/controllers.md). The option
``desired_rates = "zero"`` drops them (Ω_c = Ω̇_c = 0, a common simplification).

There is no cos φ in the law: it is defined on all of SO(3) except where ‖A‖ = 0 or
b3c ∥ b1d. The only singularity the simulation sees is the plant's Euler kinematics
at θ = ±90°.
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
    V_FEXT,
    V_G,
    V_JXX,
    V_JYY,
    V_JZZ,
    V_M,
)
from ..model.rotations import rotation_rows
from ..model.vehicle import VehicleParams
from ..validation import ConfigError, reject_unknown, require_choice, require_positive
from .base import Controller
from .registry import Law

# --- gain block offsets inside C --------------------------------------------
G_KX, G_KV, G_KR, G_KOM = NVEH, NVEH + 1, NVEH + 2, NVEH + 3
# --- option slots -------------------------------------------------------------
O_KIND, O_RATES = 0, 1
NOPT = 2
DESIRED_RATES = {"exact": 1, "zero": 0}

CTRL_GEOMETRIC = 1


# --- small allocation-free vector algebra on 3-tuples ---------------------------
@kernel
def vdot(a, b) -> float:
    """a · b."""
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@kernel
def vcross(a, b):
    """a × b."""
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@kernel
def vlin(ca, a, cb, b):
    """ca a + cb b."""
    return (ca * a[0] + cb * b[0], ca * a[1] + cb * b[1], ca * a[2] + cb * b[2])


@kernel
def vlin3(ca, a, cb, b, cc, c):
    """ca a + cb b + cc c."""
    return (ca * a[0] + cb * b[0] + cc * c[0], ca * a[1] + cb * b[1] + cc * c[1],
            ca * a[2] + cb * b[2] + cc * c[2])


@kernel
def unit_with_derivatives(a, da, dda):
    """u = a/‖a‖ and its first two time derivatives given ȧ, ä.

    With n = ‖a‖, ṅ = u·ȧ, n̈ = u̇·ȧ + u·ä: u̇ = (ȧ − u ṅ)/n, ü = (ä − 2u̇ṅ − u n̈)/n.
    """
    n = math.sqrt(vdot(a, a))
    u = vlin(1.0 / n, a, 0.0, a)
    nd = vdot(u, da)
    ud = vlin(1.0 / n, da, -nd / n, u)
    ndd = vdot(ud, da) + vdot(u, dda)
    udd = vlin3(1.0 / n, dda, -2.0 * nd / n, ud, -ndd / n, u)
    return u, ud, udd


@kernel
def desired_frame(b3, db3, ddb3, psi, dpsi, ddpsi):
    """R_c = [b1c b2c b3c] from b3c and b1d = (cos ψ_d, sin ψ_d, 0) (Lee et al. 2010, §III),
    with Ω_c = (R_cᵀṘ_c)^∨ and Ω̇_c from the derivatives of b3c and ψ_d.

    Returns (b1, b2, b3, Ω_c, Ω̇_c) as 3-tuples. (R_cᵀṘ_c)_ij = b_i·ḃ_j, so
    Ω_c = (b3·ḃ2, b1·ḃ3, b2·ḃ1) and Ω̇_c = (ḃ3·ḃ2 + b3·b̈2, ḃ1·ḃ3 + b1·b̈3, ḃ2·ḃ1 + b2·b̈1).
    """
    sp, cp = math.sin(psi), math.cos(psi)
    b1d = (cp, sp, 0.0)
    tp = (-sp, cp, 0.0)
    db1d = vlin(dpsi, tp, 0.0, tp)
    ddb1d = vlin(ddpsi, tp, -dpsi * dpsi, b1d)
    c = vcross(b3, b1d)
    dc = vlin(1.0, vcross(db3, b1d), 1.0, vcross(b3, db1d))
    ddc = vlin3(1.0, vcross(ddb3, b1d), 2.0, vcross(db3, db1d), 1.0, vcross(b3, ddb1d))
    b2, db2, ddb2 = unit_with_derivatives(c, dc, ddc)
    b1 = vcross(b2, b3)
    db1 = vlin(1.0, vcross(db2, b3), 1.0, vcross(b2, db3))
    ddb1 = vlin3(1.0, vcross(ddb2, b3), 2.0, vcross(db2, db3), 1.0, vcross(b2, ddb3))
    om = (vdot(b3, db2), vdot(b1, db3), vdot(b2, db1))
    dom = (vdot(db3, db2) + vdot(b3, ddb2), vdot(db1, db3) + vdot(b1, ddb3),
           vdot(db2, db1) + vdot(b2, ddb1))
    return b1, b2, b3, om, dom


@kernel
def body_axes(phi: float, theta: float, psi: float):
    """Columns (r1, r2, r3) of R_L = Rᵀ (body → earth): the body axes in the earth frame."""
    return rotation_rows(phi, theta, psi)


@kernel
def attitude_error(b1, b2, b3, r1, r2, r3):
    """E = R_cᵀ R_L (E_ij = b_i·r_j), e_R = ½(E − Eᵀ)^∨ and Ψ = ½ tr(I − E).

    Returns (E as a 9-tuple row major, e_R, Ψ).
    """
    E = (vdot(b1, r1), vdot(b1, r2), vdot(b1, r3),
         vdot(b2, r1), vdot(b2, r2), vdot(b2, r3),
         vdot(b3, r1), vdot(b3, r2), vdot(b3, r3))
    eR = (0.5 * (E[7] - E[5]), 0.5 * (E[2] - E[6]), 0.5 * (E[3] - E[1]))
    psi_err = 0.5 * (3.0 - E[0] - E[4] - E[8])
    return E, eR, psi_err


@kernel
def transpose_apply(E, v):
    """Eᵀ v for E = R_cᵀR_L (row major 9-tuple): R_LᵀR_c v, a desired-frame vector in body axes."""
    return (E[0] * v[0] + E[3] * v[1] + E[6] * v[2],
            E[1] * v[0] + E[4] * v[1] + E[7] * v[2],
            E[2] * v[0] + E[5] * v[1] + E[8] * v[2])


@kernel
def geometric_terms(x, ref, C, O):
    """Thrust f, desired frame and errors of the SE(3) law at state x.

    Returns (f, E, e_R, Ψ, Ω_d, Ω̇_d) where Ω_d = R_LᵀR_c Ω_c and Ω̇_d = R_LᵀR_c Ω̇_c are the
    desired rates in body axes.
    """
    m, g = C[V_M], C[V_G]
    kx, kv = C[G_KX], C[G_KV]
    r1, r2, r3 = body_axes(x[IPHI], x[ITHETA], x[IPSI])
    p, q = x[IP], x[IQ]
    ex = (x[IX] - ref[0, 0], x[IX + 1] - ref[1, 0], x[IX + 2] - ref[2, 0])
    ev = (x[IVX] - ref[0, 1], x[IVX + 1] - ref[1, 1], x[IVX + 2] - ref[2, 1])
    A = (-kx * ex[0] - kv * ev[0] + m * ref[0, 2],
         -kx * ex[1] - kv * ev[1] + m * ref[1, 2],
         -kx * ex[2] - kv * ev[2] - m * g + m * ref[2, 2])
    f = -vdot(A, r3)
    # derivatives along the belief model: ẍ = g e3 − (f/m) b3 + F_ext/m (the force the
    # belief knows of), ḃ3 = R_L(Ω × e3) = q r1 − p r2
    db3 = vlin(q, r1, -p, r2)
    acc = ((C[V_FEXT] - f * r3[0]) / m, (C[V_FEXT + 1] - f * r3[1]) / m,
           g + (C[V_FEXT + 2] - f * r3[2]) / m)
    dA = (-kx * ev[0] - kv * (acc[0] - ref[0, 2]) + m * ref[0, 3],
          -kx * ev[1] - kv * (acc[1] - ref[1, 2]) + m * ref[1, 3],
          -kx * ev[2] - kv * (acc[2] - ref[2, 2]) + m * ref[2, 3])
    df = -vdot(dA, r3) - vdot(A, db3)
    jerk = vlin(-df / m, r3, -f / m, db3)
    ddA = (-kx * (acc[0] - ref[0, 2]) - kv * (jerk[0] - ref[0, 3]) + m * ref[0, 4],
           -kx * (acc[1] - ref[1, 2]) - kv * (jerk[1] - ref[1, 3]) + m * ref[1, 4],
           -kx * (acc[2] - ref[2, 2]) - kv * (jerk[2] - ref[2, 3]) + m * ref[2, 4])
    u, du, ddu = unit_with_derivatives(A, dA, ddA)
    b3c = (-u[0], -u[1], -u[2])
    db3c = (-du[0], -du[1], -du[2])
    ddb3c = (-ddu[0], -ddu[1], -ddu[2])
    b1, b2, b3, om, dom = desired_frame(b3c, db3c, ddb3c, ref[3, 0], ref[3, 1], ref[3, 2])
    if O[O_RATES] == 0:
        om = (0.0, 0.0, 0.0)
        dom = (0.0, 0.0, 0.0)
    E, eR, psi_err = attitude_error(b1, b2, b3, r1, r2, r3)
    return f, E, eR, psi_err, transpose_apply(E, om), transpose_apply(E, dom)


@kernel
def geometric_output(x, ref, C, O, u) -> None:
    """Wrench u = (f, M) of Lee et al. (2010) eqs (15)-(16); the law has no states."""
    f, _, eR, _, od, dod = geometric_terms(x, ref, C, O)
    kR, kO = C[G_KR], C[G_KOM]
    jx, jy, jz = C[V_JXX], C[V_JYY], C[V_JZZ]
    p, q, r = x[IP], x[IQ], x[IR]
    w = (p, q, r)
    jw = (jx * p, jy * q, jz * r)
    gyro = vcross(w, jw)
    wod = vcross(w, od)
    u[0] = f
    u[1] = -kR * eR[0] - kO * (p - od[0]) + gyro[0] - jx * (wod[0] - dod[0])
    u[2] = -kR * eR[1] - kO * (q - od[1]) + gyro[1] - jy * (wod[1] - dod[1])
    u[3] = -kR * eR[2] - kO * (r - od[2]) + gyro[2] - jz * (wod[2] - dod[2])


@kernel
def geometric_attitude_error_series(X, REF, C, O, out) -> None:
    """Ψ = ½ tr(I − R_cᵀR_L) for every logged sample (rows of X, REF), written to out."""
    for i in range(X.shape[0]):
        out[i] = geometric_terms(X[i], REF[i], C, O)[3]


@dataclass(frozen=True)
class GeometricGains:
    """Gains of Lee et al. (2010) for the Table-1 vehicle (m = 0.74 kg, J = diag(4, 4, 8.4) g m²).

    k_x [N/m], k_v [N s/m], k_R [N m], k_Omega [N m s]. Position gains are the paper's
    (k_x = 16m, k_v = 5.6m: ω_n = 4 rad/s, ζ = 0.7) for m = 0.74 kg. The attitude gains
    give roll/pitch ω_n = 15.8 rad/s, ζ = 0.91 (yaw 10.9 rad/s, ζ = 0.63): the paper's
    ratio (k_R/J ≈ 107 s⁻², ζ ≈ 1.5) leaves a slow attitude pole near 4 rad/s, which
    is fine with the exact Ω_c but makes ``desired_rates = "zero"`` oscillate.
    """

    k_x: float = 11.84  #: position gain [N/m]
    k_v: float = 4.144  #: velocity gain [N s/m]
    k_R: float = 1.0  #: attitude gain [N m]
    k_Omega: float = 0.115  #: angular-rate gain [N m s]

    def __post_init__(self) -> None:
        for f in fields(self):
            require_positive(f"controller.gains.{f.name}", getattr(self, f.name))

    def to_array(self) -> np.ndarray:
        return np.array([getattr(self, f.name) for f in fields(self)])


@dataclass(frozen=True)
class GeometricController(Controller):
    """Lee, Leok & McClamroch (2010) SE(3) tracking law (kind 1), full-state feedback.

    >>> ctrl = GeometricController()
    >>> ctrl = GeometricController(gains=GeometricGains(k_x=8.0), desired_rates="zero")
    """

    gains: GeometricGains = field(default_factory=GeometricGains)
    desired_rates: str = "exact"  #: 'exact' (analytic Ω_c, Ω̇_c) or 'zero'

    kind = CTRL_GEOMETRIC
    n_states = 0
    name = "geometric"
    state_names = ()
    roll_limited = False

    def __post_init__(self) -> None:
        require_choice("controller.desired_rates", self.desired_rates, DESIRED_RATES)
        if not isinstance(self.gains, GeometricGains):
            raise ConfigError("controller.gains must be a GeometricGains")

    def gain_array(self) -> np.ndarray:
        return self.gains.to_array()

    def option_array(self) -> np.ndarray:
        o = np.zeros(NOPT, dtype=np.int64)
        o[O_KIND] = self.kind
        o[O_RATES] = DESIRED_RATES[self.desired_rates]
        return o

    def attitude_error(self, x: np.ndarray, ref: np.ndarray,
                       belief: VehicleParams | None = None) -> np.ndarray:
        """Ψ = ½ tr(I − R_cᵀR) along logged states x (n, ≥12) and references ref (n, 4, 5)
        (``belief``: the scenario's, Table 1 if not given)."""
        X = np.ascontiguousarray(np.atleast_2d(x), dtype=float)
        REF = np.ascontiguousarray(np.reshape(ref, (-1, 4, 5)), dtype=float)
        out = np.empty(X.shape[0])
        geometric_attitude_error_series(X, REF, self.param_array(belief), self.option_array(),
                                        out)
        return out

    @classmethod
    def from_config(cls, table: dict) -> GeometricController:
        """[controller] table: type = "geometric", desired_rates, [controller.gains] k_x, …"""
        reject_unknown("controller", table, ["type", "gains", "desired_rates"])
        gains = table.get("gains", {})
        if not isinstance(gains, dict):
            raise ConfigError("controller.gains must be a table")
        reject_unknown("controller.gains", gains, [f.name for f in fields(GeometricGains)])
        return cls(gains=GeometricGains(**gains),
                   desired_rates=table.get("desired_rates", "exact"))

    def describe(self) -> dict:
        return {"name": self.name, "gains": asdict(self.gains),
                "options": {"desired_rates": self.desired_rates}}


@kernel(inline=True)  # numba-inlined: forceinline (as the other laws) changed its last bits
def geometric_law_output(t, y, ty, ref, C, O, u, dx) -> None:
    """The SE(3) law for the engines (:mod:`.registry`); it has no states."""
    geometric_output(y, ref, C, O, u)


#: The geometric law in the registry of compiled laws.
GEOMETRIC_LAW = Law("quadtrack.geometric", geometric_law_output)
GeometricController.law = GEOMETRIC_LAW
