"""Partial feedback linearization of the planar position, eqs (15)-(16), and the yaw law.

Under the altitude law the planar dynamics are Ẍ = γ+ N(ε) (eq 15). Two design
models give N:

* ``"eq9"``  (the paper): N = [tθ/cφ, −tφ];
* ``"rigid"`` (rigid body, m Ẍ = −T_T Rᵀe3): N = −R_z(ψ)[tθ, −tφ/cθ], which depends on ψ.

With J_N = ∂N/∂ε, M = J_N W⁻¹ = [M̄ m̄] and, along ε̇ = W⁻¹Ω,
ṀΩ = ε̇ᵀ(∂²N/∂ε²)ε̇ + J_N (d/dt W⁻¹) Ω. One generic routine builds M and ṀΩ from
each model's N, J_N and Hessian form, so no formula is written per frame.
"""

from __future__ import annotations

from ..jit import kernel
from ..model.rotations import attitude_trig, euler_rates_dot_drift_t, euler_rates_t, wrap_angle

DESIGN_EQ9 = 0
DESIGN_RIGID = 1
DESIGN_MODELS = {"eq9": DESIGN_EQ9, "rigid": DESIGN_RIGID}

YAW_REGULATION = 0  # τr = −k_pψ ψ − k_dψ r (Remark 2 as printed)
YAW_ERROR = 1  # τr = −k_pψ (ψ − ψ_d) − k_dψ r (Remark 2 on the tracking error)
YAW_EXACT = 2  # ψ̈ = ψ̈_d − k_dψ(ψ̇ − ψ̇_d) − k_pψ(ψ − ψ_d), decoupled from τp, τq
YAW_MODES = {"regulation": YAW_REGULATION, "error": YAW_ERROR, "exact": YAW_EXACT}


@kernel(inline=True)
def design_N_jacobian(design: int, tr, fd: float, td: float, pd: float):
    """N(ε), J_N = ∂N/∂ε (row major, 2×3) and q = ε̇ᵀ(∂²N/∂ε²)ε̇ for ε̇ = (fd, td, pd).

    ``tr`` is the attitude trig tuple (sφ, cφ, sθ, cθ, sψ, cψ) of
    :func:`quadtrack.model.rotations.attitude_trig`. Returns a flat tuple
    (N1, N2, J00, J01, J02, J10, J11, J12, q1, q2).
    """
    sf, cf, st, ct, sp, cp = tr
    # two reciprocals, then products only: divisions are slow and sit on the critical
    # path of every RK4 stage (the compiler shares 1/cθ with the other kinematics)
    secf, sect = 1.0 / cf, 1.0 / ct
    tf, tt = sf * secf, st * sect
    secf2, sect2 = secf * secf, sect * sect
    if design == DESIGN_EQ9:
        # N = [tθ/cφ, −tφ]
        n1, n2 = tt * secf, -tf
        j00, j01, j02 = tt * sf * secf2, sect2 * secf, 0.0
        j10, j11, j12 = -secf2, 0.0, 0.0
        h_ff = tt * (1.0 + sf * sf) * secf2 * secf
        h_ft = sf * secf2 * sect2
        h_tt = 2.0 * tt * sect2 * secf
        q1 = h_ff * fd * fd + 2.0 * h_ft * fd * td + h_tt * td * td
        q2 = -2.0 * tf * secf2 * fd * fd
        return n1, n2, j00, j01, j02, j10, j11, j12, q1, q2
    # rigid body: N = −R_z(ψ) v, v = [tθ, −tφ secθ]
    v1, v2 = tt, -tf * sect
    v1_t, v1_tt = sect2, 2.0 * sect2 * tt
    v2_f, v2_t = -secf2 * sect, -tf * sect * tt
    v2_ff, v2_ft = -2.0 * secf2 * tf * sect, -secf2 * sect * tt
    v2_tt = -tf * sect * (tt * tt + sect2)
    # R_z v, R_z' v with R_z = [[c, -s], [s, c]], R_z' = [[-s, -c], [c, -s]]
    n1 = -(cp * v1 - sp * v2)
    n2 = -(sp * v1 + cp * v2)
    j00, j10 = sp * v2_f, -cp * v2_f  # −R_z v_φ, v_φ = (0, v2_f)
    j01, j11 = -(cp * v1_t - sp * v2_t), -(sp * v1_t + cp * v2_t)
    j02, j12 = (sp * v1 + cp * v2), -(cp * v1 - sp * v2)  # −R_z' v
    # second-order terms
    a1 = v1_tt * td * td  # v1 Hessian form (depends on θ only)
    a2 = v2_ff * fd * fd + 2.0 * v2_ft * fd * td + v2_tt * td * td
    b1 = v1_t * td  # v̇1
    b2 = v2_f * fd + v2_t * td
    q1 = -(cp * a1 - sp * a2) - 2.0 * pd * (-sp * b1 - cp * b2) + pd * pd * (cp * v1 - sp * v2)
    q2 = -(sp * a1 + cp * a2) - 2.0 * pd * (cp * b1 - sp * b2) + pd * pd * (sp * v1 + cp * v2)
    return n1, n2, j00, j01, j02, j10, j11, j12, q1, q2


@kernel(inline=True)
def specific_thrust_xy(design: int, tr, thrust_over_m: float):
    """γ+N(ε) = −(T_T/m)(B e3)_xy for a thrust T_T, without N's divisions: B = R for the
    eq-9 design, (T/m)(sθ, −cθsφ); B = Rᵀ for the rigid body,
    −(T/m)(cψsθcφ + sψsφ, sψsθcφ − cψsφ) (``tr`` = (sφ, cφ, sθ, cθ, sψ, cψ))."""
    sf, cf, st, ct, sp, cp = tr
    if design == DESIGN_EQ9:
        return thrust_over_m * st, -thrust_over_m * ct * sf
    return (-thrust_over_m * (cp * st * cf + sp * sf),
            -thrust_over_m * (sp * st * cf - cp * sf))


@kernel(inline=True)
def design_terms(design: int, phi: float, theta: float, psi: float, p: float, q: float, r: float):
    """N, M = (∂N/∂ε)W⁻¹ (2×3, row major) and ṀΩ for the design model.

    Returns (N1, N2, M00, M01, M02, M10, M11, M12, Md1, Md2).
    """
    return design_terms_t(design, attitude_trig(phi, theta, psi), p, q, r)


@kernel(inline=True)
def design_terms_t(design: int, tr, p: float, q: float, r: float):
    """:func:`design_terms` from the attitude trig tuple ``tr``."""
    fd, td, pd = euler_rates_t(tr, p, q, r)
    n1, n2, j00, j01, j02, j10, j11, j12, q1, q2 = design_N_jacobian(design, tr, fd, td, pd)
    sf, cf, st, ct = tr[0], tr[1], tr[2], tr[3]
    sect = 1.0 / ct
    tt = st * sect
    # M = J W⁻¹, W⁻¹ = [[1, sφtθ, cφtθ], [0, cφ, −sφ], [0, sφ/cθ, cφ/cθ]]
    m00 = j00
    m01 = j00 * sf * tt + j01 * cf + j02 * sf * sect
    m02 = j00 * cf * tt - j01 * sf + j02 * cf * sect
    m10 = j10
    m11 = j10 * sf * tt + j11 * cf + j12 * sf * sect
    m12 = j10 * cf * tt - j11 * sf + j12 * cf * sect
    w1, w2, w3 = euler_rates_dot_drift_t(tr, p, q, r)
    md1 = q1 + j00 * w1 + j01 * w2 + j02 * w3
    md2 = q2 + j10 * w1 + j11 * w2 + j12 * w3
    return n1, n2, m00, m01, m02, m10, m11, m12, md1, md2


@kernel(inline=True)
def yaw_torque(mode: int, psi: float, r: float, psi_d: float, kp: float, kd: float) -> float:
    """τr of Remark 2: regulation as printed (mode 0) or on the tracking error (mode 1)."""
    if mode == YAW_REGULATION:
        return -kp * psi - kd * r
    return -kp * wrap_angle(psi - psi_d) - kd * r


@kernel(inline=True)
def planar_torques(design: int, yaw_mode: int, y, tr, ref, gam: float, gdot: float,
                   gddot: float, ff4: float, Kp: float, Kd: float, Ka: float, Kj: float,
                   kpp: float, kdp: float):
    """Body angular accelerations τ = (τp, τq, τr) of eq (16) and the yaw law.

    ``y`` is the measurement (x, y, z, vx, vy, φ, θ, ψ, p, q, r) (no ż), ``tr`` its
    attitude trig tuple (:func:`~quadtrack.model.rotations.attitude_trig` of y[5:8]); ``ref`` the
    (4, 5) reference. With γ̇+ = γ̈+ = 0 and ff4 = 0 this is the paper's law:
    [τp τq]ᵀ = M̄⁻¹((1/γ+)(−K_p X1 − K_d X2 − K_a X3 − K_j X4) − ṀΩ − m̄ τr),
    X3 = γ+N − Ẍ_d, X4 = γ̇+N + γ+MΩ − X_d⁽³⁾. With them it cancels every term of Ẋ4.
    (:func:`planar_law` without the disturbance-rejection terms.)
    """
    tp, tq, t_r, _, _ = planar_law(design, yaw_mode, y, tr, ref, gam, gdot, gddot, ff4, Kp,
                                   Kd, Ka, Kj, kpp, kdp, (0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
                                   0.0, 0.0)
    return tp, tq, t_r


@kernel(inline=True)
def planar_law(design: int, yaw_mode: int, y, tr, ref, gam: float, gdot: float,
               gddot: float, ff4: float, Kp: float, Kd: float, Ka: float, Kj: float,
               kpp: float, kdp: float, dist, ei1: float, ei2: float):
    """:func:`planar_torques` with the disturbance-rejection terms of
    :mod:`quadtrack.controllers.rejection`; returns (τp, τq, τr, a1, a2) with
    (a1, a2) = X3 + Ẍ_d = γ+N + d̂, the law's estimate of the horizontal acceleration.

    ``dist`` = (d̂_x, d̂_y, ḋ̂_x, ḋ̂_y, d̈̂_x, d̈̂_y), the estimated horizontal acceleration the
    design model (15) does not know and its derivatives: d̂ is added to X3 = γ+N + d̂ − Ẍ_d
    (R5), ḋ̂ to X4 and d̈̂ subtracted from v (R9); ``(ei1, ei2)`` = K_i η, the integral term
    subtracted from v (R3). All zero give exactly the paper's law.
    """
    psi = y[7]
    p, q, r = y[8], y[9], y[10]
    n1, n2, m00, m01, m02, m10, m11, m12, md1, md2 = design_terms_t(design, tr, p, q, r)
    mo1 = m00 * p + m01 * q + m02 * r
    mo2 = m10 * p + m11 * q + m12 * r
    x1 = (y[0] - ref[0, 0], y[1] - ref[1, 0])
    x2 = (y[3] - ref[0, 1], y[4] - ref[1, 1])
    # d̂ is added last and γ+N is not reused: with d̂ = 0 the paper's X3 to the last bit
    # (a second use of the product γ+N would stop the compiler fusing it into X3's FMA)
    x3 = (gam * n1 - ref[0, 2] + dist[0], gam * n2 - ref[1, 2] + dist[1])
    a1, a2 = x3[0] + ref[0, 2], x3[1] + ref[1, 2]
    x4 = (gdot * n1 + gam * mo1 - ref[0, 3] + dist[2],
          gdot * n2 + gam * mo2 - ref[1, 3] + dist[3])
    v1 = (-Kp * x1[0] - Kd * x2[0] - Ka * x3[0] - Kj * x4[0] + ff4 * ref[0, 4]
          - gddot * n1 - 2.0 * gdot * mo1 - ei1 - dist[4])
    v2 = (-Kp * x1[1] - Kd * x2[1] - Ka * x3[1] - Kj * x4[1] + ff4 * ref[1, 4]
          - gddot * n2 - 2.0 * gdot * mo2 - ei2 - dist[5])
    igam = 1.0 / gam  # γ+ is known early (altitude law): off the critical path
    b1 = v1 * igam - md1
    b2 = v2 * igam - md2
    if yaw_mode == YAW_EXACT:
        # ψ̈ = w3 + (sφ τq + cφ τr)/cθ; solve [[M̄, m̄], [0, sφ/cθ, cφ/cθ]] τ = [b; vψ − w3]
        sf, cf, ct = tr[0], tr[1], tr[3]
        _, _, pd = euler_rates_t(tr, p, q, r)
        _, _, w3 = euler_rates_dot_drift_t(tr, p, q, r)
        vpsi = ref[3, 2] - kdp * (pd - ref[3, 1]) - kpp * wrap_angle(psi - ref[3, 0])
        sect = 1.0 / ct
        tx, ty, tz = solve3(m00, m01, m02, m10, m11, m12, 0.0, sf * sect, cf * sect, b1, b2,
                            vpsi - w3)
        return tx, ty, tz, a1, a2
    t_r = yaw_torque(yaw_mode, psi, r, ref[3, 0], kpp, kdp)
    idet = 1.0 / (m00 * m11 - m01 * m10)
    c1 = b1 - m02 * t_r
    c2 = b2 - m12 * t_r
    return (m11 * c1 - m01 * c2) * idet, (m00 * c2 - m10 * c1) * idet, t_r, a1, a2


@kernel(inline=True)
def solve3(a00, a01, a02, a10, a11, a12, a20, a21, a22, b0, b1, b2):
    """Solve a 3×3 linear system by Cramer's rule (allocation-free)."""
    c00 = a11 * a22 - a12 * a21
    c01 = a12 * a20 - a10 * a22
    c02 = a10 * a21 - a11 * a20
    det = a00 * c00 + a01 * c01 + a02 * c02
    x0 = (b0 * c00 + a01 * (a12 * b2 - b1 * a22) + a02 * (b1 * a21 - a11 * b2)) / det
    x1 = (a00 * (b1 * a22 - a12 * b2) + b0 * c01 + a02 * (a10 * b2 - b1 * a20)) / det
    x2 = (a00 * (a11 * b2 - b1 * a21) + a01 * (b1 * a20 - a10 * b2) + b0 * c02) / det
    return x0, x1, x2
