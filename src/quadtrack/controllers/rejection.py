"""Disturbance rejection beyond the paper: integral action and a horizontal disturbance
observer for the paper's law, still without ż (docs/disturbance-rejection.md).

Equations (R1)-(R6) are numbered here; (10)-(16) are the paper's. Each is a
:class:`~quadtrack.controllers.paper.PaperOptions` field, off by default (the law is then
exactly the paper's). The states live in the free controller-state slots x[15:24].

* ``altitude_integral`` -- integral action in the altitude law (11)::

      η_z' = w(s) z1,   w(s) = sech²(u(s)) = 1 − (γ+(s)/σ − δ)²                  (R1)
      s    = k_p z1 + k_d(−ẑ2 − Γ11 z1) − (σ11 + Γ12 z1) + k_i η_z               (R2)

  The estimator (12) already is an extended-state observer for a constant vertical
  acceleration (σ11 + Γ12 z1 → z̈_d − g − d: ξ12 of eq 13 is unchanged by d), so a constant
  vertical force is rejected without it; what remains is B_Z[s − γ+(s)] of eq (13), the
  shape of γ+: z1* = (γ+⁻¹(a) − a)/k_p for the vertical specific thrust a the vehicle
  needs. (R2) makes z1 = 0 the only equilibrium. In the Ξ coordinates of eq (13) the
  linear part is block triangular: λ³ + k_d λ² + k_p λ + k_i (altitude) times
  λ³ − Γ11λ² − Γ12λ − Γ13 (estimator). The weight w (the slope of γ+ over its slope at the
  centre, w = 1 at s = σδ) stops the integration while γ+ saturates: anti-windup.
* ``planar_integral`` -- integral action on X1 = X − X_d in law (16)::

      η' = X1,   v = −K_p X1 − K_d X2 − K_a X3 − K_j X4 − K_i η  (per axis)         (R3)

  closed loop λ⁵ + K_j λ⁴ + K_a λ³ + K_d λ² + K_p λ + K_i.
* ``planar_observer`` -- a reduced-order (Luenberger) observer of a constant horizontal
  acceleration d the design model (15) does not know, from the measured horizontal
  velocity V = (vx, vy) (which the law reads anyway, X2 = V − Ẋ_d)::

      d̂ = ζ − Γ21 V,   ζ' = Γ21 (γ+ N(ε) + d̂)                                      (R4)
      X3 = γ+ N(ε) + d̂ − Ẍ_d   in law (16)                                           (R5)

  With V̇ = γ+N + d, d̂' = Γ21(d̂ − d): the observer error decays with the pole Γ21 < 0
  whatever the planar loop does, and the planar loop sees K_a(d̂ − d) only: the closed loop
  is block triangular, poles of λ⁴ + K_j λ³ + K_a λ² + K_d λ + K_p (or the quintic of R3)
  and λ − Γ21.
* ``observer_order`` 2 or 3 -- the observer (R4) extended to a slowly varying d (an
  extended-state observer of d, ḋ and d̈; wind is not constant)::

      d̂_k = ζ_k − Γ2k V,   ζ_k' = d̂_(k+1) + Γ2k (γ+ N(ε) + d̂_1),   d̂_(n+1) = 0   (R8)
      X3 = γ+N + d̂_1 − Ẍ_d,   X4 = γ̇+N + γ+MΩ + d̂_2 − X_d⁽³⁾,   v − d̂_3       (R9)

  (k = 1 … n, n = ``observer_order``; d̂_1 = d̂, d̂_2 = ḋ̂, d̂_3 = d̈̂). With V̇ = γ+N + d the
  errors e_k = d̂_k − d^(k−1) obey e_k' = e_(k+1) + Γ2k e_1 with e_(n+1) = −d^(n):
  characteristic polynomial λⁿ − Γ21λⁿ⁻¹ − … − Γ2n, and a disturbance whose n-th
  derivative vanishes is estimated exactly. (R9) gives the law the true X3, X4 and Ẋ4 of
  the disturbed vehicle, so the planar loop sees only the estimation errors
  (K_a e_1 + K_j e_2 + e_3): with order 1 a varying push leaves (K_j s + s²) d in the
  error, which is what a gust excites (docs/disturbance-rejection.md §5).
* ``zddot = "estimated"`` -- the γ̈+ reconstruction (``gamma_dot = 2``) takes z̈1 from the
  estimator instead of from the belief's model::

      z̈1 ≈ −γ+ − σ11 − Γ12 z1        (instead of −γ+ + g − z̈_d)                   (R6)

  Both are equal once ξ12 = 0 with a correct belief; with a wrong mass (or any constant
  vertical force) the model form is off by a constant δa, which s̈ multiplies by
  k_p − k_d Γ11 − Γ12 (32 s⁻² with Table 2): γ̈+ gets a bias of ≈ 32 δa, and −γ̈+ N in (16)
  then acts like a change of K_a by −32 δa/γ+, which loses Hurwitz stability at ≈ +10 %
  mass. (R6) uses the estimator's own estimate of the lumped vertical acceleration.
* ``thrust_scale`` -- the planar law (16) takes the thrust the estimator says the vehicle
  makes, not the one the belief says::

      κ = γ̂/γ+ = 1 + (σ11 + Γ12 z1 + g − z̈_d)/γ+,  clipped to [0.5, 2];
      (16) and (R4) with κγ+, κγ̇+, κγ̈+ in place of γ+, γ̇+, γ̈+                       (R7)

  Under eq (11) the vehicle's vertical specific thrust is kγ+ (k = m_belief/m_true, or the
  ratio of the rotor constants), and its horizontal acceleration is exactly kγ+N(ε) (rigid
  body); the estimator's σ11 + Γ12 z1 → z̈_d − g − (1 − k)γ+, so κ → k. The planar model is
  then right, not off by the factor k that the integral and the observer can only partly
  absorb on a manoeuvre. κ is algebraic (no state) and treated as constant in γ̇+, γ̈+. The
  vertical channel cannot tell a thrust error from a vertical force d_z: a vertical force
  makes κ = 1 − d_z/γ+ (0.936 for 0.5 N on 0.74 kg), a 6 % error of the planar model.
"""

from __future__ import annotations

import numpy as np

from ..jit import kernel


@kernel(inline=True)
def integral_weight(gam: float, sigma: float, delta: float):
    """(w, dw/ds) of (R1): w = sech²(u) = 1 − tanh²(u) with tanh(u) = γ+/σ − δ.

    dw/ds = −2 tanh(u) sech²(u) u'(s) = −2 tanh(u) γ+'(s)/σ needs γ+'; this returns
    (w, −2 tanh(u)/σ), to be multiplied by γ+'(s).
    """
    th = gam / sigma - delta
    return 1.0 - th * th, -2.0 * th / sigma


@kernel(inline=True)
def horizontal_disturbance(zeta, vx: float, vy: float, g21: float, g22: float, g23: float,
                           order: int):
    """(d̂_x, d̂_y, ḋ̂_x, ḋ̂_y, d̈̂_x, d̈̂_y) of (R4)/(R8): d̂_k = ζ_k − Γ2k V for the k ≤
    ``order`` estimates of the observer, zero beyond it; ``zeta`` = (ζ1_x, ζ1_y, ζ2_x, ζ2_y,
    ζ3_x, ζ3_y), the observer's states."""
    d1x, d1y = zeta[0] - g21 * vx, zeta[1] - g21 * vy
    d2x, d2y, d3x, d3y = 0.0, 0.0, 0.0, 0.0
    if order >= 2:
        d2x, d2y = zeta[2] - g22 * vx, zeta[3] - g22 * vy
    if order >= 3:
        d3x, d3y = zeta[4] - g23 * vx, zeta[5] - g23 * vy
    return d1x, d1y, d2x, d2y, d3x, d3y


@kernel(inline=True)
def rejection_derivative(z1: float, w: float, x1x: float, x1y: float, ax: float, ay: float,
                         dist, g21: float, g22: float, g23: float, aint: bool, pint: bool,
                         order: int):
    """(η_z', η_x', η_y', ζ1_x', ζ1_y', ζ2_x', ζ2_y', ζ3_x', ζ3_y') of (R1), (R3), (R4)/(R8);
    zero for the options that are off (``order`` 0: no observer).

    (ax, ay) = γ+ N(ε) + d̂ = X3 + Ẍ_d: the law's estimate of the horizontal acceleration,
    the design model (15) for the command (under zero-order hold, the held command) plus d̂;
    ``dist`` the estimates of :func:`horizontal_disturbance`. ζ_k' = d̂_(k+1) + Γ2k (ax, ay),
    with d̂_(order+1) = 0 (R8); order 1 is (R4).
    """
    dob = order >= 1
    o2, o3 = order >= 2, order >= 3
    return (w * z1 if aint else 0.0,
            x1x if pint else 0.0,
            x1y if pint else 0.0,
            dist[2] + g21 * ax if dob else 0.0,
            dist[3] + g21 * ay if dob else 0.0,
            dist[4] + g22 * ax if o2 else 0.0,
            dist[5] + g22 * ay if o2 else 0.0,
            g23 * ax if o3 else 0.0,
            g23 * ay if o3 else 0.0)


@kernel(inline=True)
def thrust_scale(gam: float, s11: float, z1: float, g12: float, g: float, zd2: float) -> float:
    """κ = γ̂/γ+ (R7): the estimator's true vertical specific thrust
    γ̂ = γ+ + σ11 + Γ12 z1 + g − z̈_d over the believed one, within [0.5, 2]."""
    k = 1.0 + (s11 + g12 * z1 + g - zd2) / gam
    return min(max(k, 0.5), 2.0)


@kernel(inline=True)
def lagged_thrust_rate(thrust_over_m: float, f: float, tau_m: float) -> float:
    """f' = (T_T/m̂ − f)/τ̂_m (R10): the law's model of the thrust flown, its command T_T/m̂
    through the motors' first-order lag τ̂_m."""
    return (thrust_over_m - f) / tau_m


@kernel(inline=True)
def vertical_thrust_flown(cc: float, f: float, gamma: float, lagged: bool) -> float:
    """The vertical specific thrust the law believes flown: cφcθ f of its lagged thrust f
    (R10) with ``lagged``, else its command γ+ itself (``cc`` = cφcθ)."""
    return cc * f if lagged else gamma


# --- linear closed loops (closed forms for the docs and the tests) -------------------------
def altitude_integral_matrix(kp: float, kd: float, ki: float, g11: float, g12: float,
                             g13: float) -> np.ndarray:
    """Linear part of the altitude loop with (R1)-(R2), γ+(s) = s and w = 1, in the
    coordinates (η_z, z1, z2, ξ11, ξ12, ξ13) of eq (13) extended by η_z.

    z̈1 = −(K̄χ + k_i η_z): block triangular, eigenvalues the roots of
    λ³ + k_d λ² + k_p λ + k_i and of λ³ − Γ11λ² − Γ12λ − Γ13.
    """
    A = np.zeros((6, 6))
    A[0, 1] = 1.0
    A[1, 2] = 1.0
    A[2, :] = [-ki, -kp, -kd, kd, 1.0, 0.0]
    A[3, 3], A[3, 4] = g11, 1.0
    A[4, 3], A[4, 5] = g12, 1.0
    A[5, 3] = g13
    return A


def planar_matrix(Kp: float, Kd: float, Ka: float, Kj: float, Ki: float = 0.0,
                  g21: float = 0.0, integral: bool = False,
                  observer: bool = False, g22: float = 0.0, g23: float = 0.0,
                  order: int = 1) -> np.ndarray:
    """Linear closed loop of one planar axis under (16) with γ̇+, γ̈+ and X_d⁽⁴⁾ cancelled:
    states ([η], X1, X2, X3, X4, [e_1 … e_n]); X1⁽⁴⁾ = v of (R3), with the law's X3, X4 and
    v off by e_1, e_2, e_3 (R9) and e_k' = e_(k+1) + Γ2k e_1 (R8) for a constant d."""
    no = order if observer else 0
    n = 4 + int(integral) + no
    A = np.zeros((n, n))
    i0 = int(integral)
    if integral:
        A[0, 1] = 1.0
    for k in range(3):
        A[i0 + k, i0 + k + 1] = 1.0
    row = i0 + 3
    A[row, i0:i0 + 4] = [-Kp, -Kd, -Ka, -Kj]
    if integral:
        A[row, 0] = -Ki
    e0 = i0 + 4
    gains = (g21, g22, g23)
    for k in range(no):
        A[row, e0 + k] = (-Ka, -Kj, -1.0)[k]
        A[e0 + k, e0] = gains[k]
        if k + 1 < no:
            A[e0 + k, e0 + k + 1] = 1.0
    return A


__all__ = [
    "altitude_integral_matrix",
    "horizontal_disturbance",
    "integral_weight",
    "lagged_thrust_rate",
    "planar_matrix",
    "rejection_derivative",
]
