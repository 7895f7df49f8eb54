"""Attitude kinematics of the ZYX (yaw-pitch-roll) Euler angles ε = (φ, θ, ψ).

R (eq 3) maps earth-frame vectors to the body frame, V_b = R V_e (eq 5);
W (eq 4) maps Euler-angle rates to body rates, Ω = W ε̇.
All functions are compiled (numba) and pure; they are the single copy used by the
vehicle model, the controllers and the tests.
"""

from __future__ import annotations

import math

import numpy as np

from ..jit import kernel
from ..mathfn import sincos


@kernel
def rotation_rows(phi: float, theta: float, psi: float):
    """R(ε) of eq (3) as three row tuples (allocation-free): earth → body, R = R_x R_y R_z."""
    sf, cf = math.sin(phi), math.cos(phi)
    st, ct = math.sin(theta), math.cos(theta)
    sp, cp = math.sin(psi), math.cos(psi)
    return ((ct * cp, ct * sp, -st),
            (cp * st * sf - sp * cf, sp * st * sf + cp * cf, ct * sf),
            (cp * st * cf + sp * sf, sp * st * cf - cp * sf, ct * cf))


@kernel
def rotation_rows_t(tr):
    """R(ε) of eq (3) as three row tuples from the attitude trig tuple (sφ, cφ, sθ, cθ, sψ, cψ)."""
    sf, cf, st, ct, sp, cp = tr
    return ((ct * cp, ct * sp, -st),
            (cp * st * sf - sp * cf, sp * st * sf + cp * cf, ct * sf),
            (cp * st * cf + sp * sf, sp * st * cf - cp * sf, ct * cf))


@kernel
def earth_to_body(rows, v0: float, v1: float, v2: float):
    """R v: an earth-frame vector in body axes (``rows``: the rows of R, eq 3)."""
    r0, r1, r2 = rows
    return (r0[0] * v0 + r0[1] * v1 + r0[2] * v2, r1[0] * v0 + r1[1] * v1 + r1[2] * v2,
            r2[0] * v0 + r2[1] * v1 + r2[2] * v2)


@kernel
def body_to_earth(rows, b0: float, b1: float, b2: float):
    """Rᵀ b: a body-frame vector in earth axes (``rows``: the rows of R, eq 3)."""
    r0, r1, r2 = rows
    return (r0[0] * b0 + r1[0] * b1 + r2[0] * b2, r0[1] * b0 + r1[1] * b1 + r2[1] * b2,
            r0[2] * b0 + r1[2] * b1 + r2[2] * b2)


@kernel
def rotation_matrix(phi: float, theta: float, psi: float) -> np.ndarray:
    """R(ε) of eq (3) as a 3×3 array: earth → body (ZYX sequence)."""
    rows = rotation_rows(phi, theta, psi)
    R = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            R[i, j] = rows[i][j]
    return R


@kernel
def euler_rate_matrix(phi: float, theta: float) -> np.ndarray:
    """W(φ, θ) of eq (4): Ω = W ε̇."""
    sf, cf = math.sin(phi), math.cos(phi)
    st, ct = math.sin(theta), math.cos(theta)
    W = np.zeros((3, 3))
    W[0, 0] = 1.0
    W[0, 2] = -st
    W[1, 1] = cf
    W[1, 2] = ct * sf
    W[2, 1] = -sf
    W[2, 2] = ct * cf
    return W


@kernel
def euler_rate_matrix_inv(phi: float, theta: float) -> np.ndarray:
    """W⁻¹(φ, θ): ε̇ = W⁻¹ Ω; singular at θ = ±90° (the controller's domain edge)."""
    sf, cf = math.sin(phi), math.cos(phi)
    ct = math.cos(theta)
    tt = math.tan(theta)
    Wi = np.zeros((3, 3))
    Wi[0, 0] = 1.0
    Wi[0, 1] = sf * tt
    Wi[0, 2] = cf * tt
    Wi[1, 1] = cf
    Wi[1, 2] = -sf
    Wi[2, 1] = sf / ct
    Wi[2, 2] = cf / ct
    return Wi


@kernel(forceinline=True)
def attitude_trig(phi: float, theta: float, psi: float):
    """(sφ, cφ, sθ, cθ, sψ, cψ): computed once per evaluation and passed to the ``*_t``
    functions, so the hot path takes each sine and cosine once."""
    sf, cf = sincos(phi)
    st, ct = sincos(theta)
    sp, cp = sincos(psi)
    return (sf, cf, st, ct, sp, cp)


@kernel
def attitude_trig_shifted(tr, se):
    """The attitude trig tuple of the angles shifted by constant errors e, from the
    unshifted ``tr`` and ``se`` = (sin e_φ, cos e_φ − 1, sin e_θ, cos e_θ − 1, sin e_ψ,
    cos e_ψ − 1): sin(a + e) = sin a + (sin a·(cos e − 1) + cos a·sin e), cos(a + e) =
    cos a + (cos a·(cos e − 1) − sin a·sin e). Three sines fewer per evaluation where the
    errors are held over a control period (the sensor model); zero errors give ``tr``
    exactly."""
    sf = tr[0] + (tr[0] * se[1] + tr[1] * se[0])
    cf = tr[1] + (tr[1] * se[1] - tr[0] * se[0])
    st = tr[2] + (tr[2] * se[3] + tr[3] * se[2])
    ct = tr[3] + (tr[3] * se[3] - tr[2] * se[2])
    sp = tr[4] + (tr[4] * se[5] + tr[5] * se[4])
    cp = tr[5] + (tr[5] * se[5] - tr[4] * se[4])
    return (sf, cf, st, ct, sp, cp)


@kernel
def euler_rates_t(tr, p: float, q: float, r: float):
    """ε̇ = W⁻¹ Ω as a tuple (φ̇, θ̇, ψ̇) from the attitude trig tuple ``tr``."""
    sf, cf, st, ct = tr[0], tr[1], tr[2], tr[3]
    a = (sf * q + cf * r) * (1.0 / ct)  # the reciprocal is shared with the other users of cθ
    return (p + a * st, cf * q - sf * r, a)


@kernel
def euler_rates(phi: float, theta: float, p: float, q: float, r: float):
    """ε̇ = W⁻¹ Ω as a tuple (φ̇, θ̇, ψ̇), allocation-free."""
    return euler_rates_t(attitude_trig(phi, theta, 0.0), p, q, r)


@kernel
def euler_rates_dot_drift(phi: float, theta: float, p: float, q: float, r: float):
    """(d/dt W⁻¹) Ω: the part of ε̈ = (d/dt W⁻¹)Ω + W⁻¹Ω̇ that does not depend on Ω̇.

    Returned as a tuple of three components; d/dt is taken along ε̇ = W⁻¹Ω.
    """
    return euler_rates_dot_drift_t(attitude_trig(phi, theta, 0.0), p, q, r)


@kernel
def euler_rates_dot_drift_t(tr, p: float, q: float, r: float):
    """:func:`euler_rates_dot_drift` from the attitude trig tuple ``tr``."""
    sf, cf, st, ct = tr[0], tr[1], tr[2], tr[3]
    sec = 1.0 / ct
    tt = st * sec
    sec2 = sec * sec
    a = sf * q + cf * r  # appears in every row
    b = cf * q - sf * r  # d a / d φ
    fd = p + a * tt
    td = b
    return (
        fd * b * tt + td * a * sec2,
        -fd * a,
        fd * b * sec + td * a * st * sec2,
    )


@kernel
def wrap_angle(a: float) -> float:
    """Wrap an angle to [-π, π) (a − 2πk, k = ⌊(a + π)/2π⌋; np.floor keeps k a float,
    where math.floor's int would cost a lane loop two conversions with no AVX2 vector
    form: the same value)."""
    return a - 2.0 * math.pi * np.floor((a + math.pi) / (2.0 * math.pi))
