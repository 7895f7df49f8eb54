"""Rotors and mixer: (T_T, L, M, N) ↔ (ω1², ω2², ω3², ω4²).

Rotor layout (eq 8, "plus" configuration, body axes x forward, y right, z down),
seen from above with x_b pointing up the page::

                 rotor 2 (+x_b, front)
                      |
    rotor 3 (-y_b) ---+--- rotor 1 (+y_b, right)
                      |
                 rotor 4 (-x_b, back)

With thrust along -z_b, r × F gives L = (T3 − T1) ℓ and M = (T2 − T4) ℓ, exactly
eq (8) (the paper's prose names the pairs the other way round; the equation wins).

Spin convention: rotors 1 and 3 spin counter-clockwise seen from above (about
-z_b), rotors 2 and 4 clockwise (about +z_b). The reactive moment on the frame is
opposite to the spin, so N = Q1 − Q2 + Q3 − Q4.

Rotor i: T_i = k_T ω_i², Q_i = k_Q ω_i² with k_T = C_T π r⁴ ρ, k_Q = C_Q π r⁵ ρ.
The map is linear and invertible in the squared speeds (the paper's globally
defined change of coordinates).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .layout import V_ARM, V_KQ, V_KT, V_LIMITS, V_WMAX, V_WMIN

#: Rotor positions in the body frame [unit arm], one row per rotor (1..4).
ROTOR_DIRECTIONS = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [-1.0, 0.0, 0.0]])
#: Reactive-moment sign of each rotor in N (+1: spins about -z_b).
ROTOR_SPIN_SIGNS = np.array([1.0, -1.0, 1.0, -1.0])


@njit(cache=True)
def rotor_thrust(omega: float, k_t: float) -> float:
    """T_i = C_T π r⁴ ρ ω_i² [N]."""
    return k_t * omega * omega


@njit(cache=True)
def rotor_reactive_moment(omega: float, k_q: float) -> float:
    """|Q_i| = C_Q π r⁵ ρ ω_i² [N m]."""
    return k_q * omega * omega


@njit(cache=True)
def wrench_from_squared_speeds(w2, veh, out) -> None:
    """(T_T, L, M, N) from (ω1², …, ω4²) with layout and spin above (eq 8)."""
    kt, kq, arm = veh[V_KT], veh[V_KQ], veh[V_ARM]
    out[0] = kt * (w2[0] + w2[1] + w2[2] + w2[3])
    out[1] = arm * kt * (w2[2] - w2[0])
    out[2] = arm * kt * (w2[1] - w2[3])
    out[3] = kq * (w2[0] - w2[1] + w2[2] - w2[3])


@njit(cache=True)
def squared_speeds_from_wrench(u, veh, out) -> None:
    """Exact inverse of :func:`wrench_from_squared_speeds` (may give ω² < 0)."""
    kt, kq, arm = veh[V_KT], veh[V_KQ], veh[V_ARM]
    a = u[0] / (4.0 * kt)
    b = u[1] / (2.0 * arm * kt)
    c = u[2] / (2.0 * arm * kt)
    d = u[3] / (4.0 * kq)
    out[0] = a - b + d
    out[1] = a + c - d
    out[2] = a + b + d
    out[3] = a - c - d


@njit(cache=True)
def actuate(u_cmd, veh_belief, veh_true, omega_out, u_out) -> None:
    """Commanded wrench → rotor speeds → wrench the rotors really produce.

    The flight computer allocates with its belief of k_T, k_Q, ℓ; the rotors act
    with the true ones. With rotor limits on (veh_true), commanded speeds are
    clipped to [ω_min, ω_max]. With limits off the actuator is ideal: the squared
    speeds may be negative and ``omega_out`` reports sign(ω²)·√|ω²|.
    """
    w2 = np.empty(4)
    squared_speeds_from_wrench(u_cmd, veh_belief, w2)
    limits = veh_true[V_LIMITS] > 0.5
    for i in range(4):
        if limits:
            w = math.sqrt(w2[i]) if w2[i] > 0.0 else 0.0
            w = min(max(w, veh_true[V_WMIN]), veh_true[V_WMAX])
            omega_out[i] = w
            w2[i] = w * w
        else:
            omega_out[i] = math.copysign(math.sqrt(abs(w2[i])), w2[i])
    wrench_from_squared_speeds(w2, veh_true, u_out)
