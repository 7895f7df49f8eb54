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

import numpy as np

from ..jit import kernel
from ..layout import V_ARM, V_IKL2, V_IKQ4, V_IKT4, V_KQ, V_KT

#: Rotor positions in the body frame [unit arm], one row per rotor (1..4).
ROTOR_DIRECTIONS = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [-1.0, 0.0, 0.0]])
#: Reactive-moment sign of each rotor in N (+1: spins about -z_b).
ROTOR_SPIN_SIGNS = np.array([1.0, -1.0, 1.0, -1.0])


@kernel
def rotor_thrust(omega: float, k_t: float) -> float:
    """T_i = C_T π r⁴ ρ ω_i² [N]."""
    return k_t * omega * omega


@kernel
def rotor_reactive_moment(omega: float, k_q: float) -> float:
    """|Q_i| = C_Q π r⁵ ρ ω_i² [N m]."""
    return k_q * omega * omega


@kernel
def wrench_from_squared_speeds_scalar(w0: float, w1: float, w2: float, w3: float, veh):
    """(T_T, L, M, N) from (ω1², …, ω4²) with layout and spin above (eq 8); a tuple."""
    kt, kq, arm = veh[V_KT], veh[V_KQ], veh[V_ARM]
    return (kt * (w0 + w1 + w2 + w3), arm * kt * (w2 - w0), arm * kt * (w1 - w3),
            kq * (w0 - w1 + w2 - w3))


@kernel
def squared_speeds_from_wrench_scalar(u0: float, u1: float, u2: float, u3: float, veh):
    """Exact inverse of :func:`wrench_from_squared_speeds_scalar` (may give ω² < 0)."""
    # the reciprocals 1/(4k_T), 1/(2ℓk_T), 1/(4k_Q), packed with the block
    ikt, ikl, ikq = veh[V_IKT4], veh[V_IKL2], veh[V_IKQ4]
    a = u0 * ikt
    b = u1 * ikl
    c = u2 * ikl
    d = u3 * ikq
    return a - b + d, a + c - d, a + b + d, a - c - d


@kernel
def wrench_from_squared_speeds(w2, veh, out) -> None:
    """(T_T, L, M, N) from (ω1², …, ω4²) with layout and spin above (eq 8), into ``out``."""
    out[0], out[1], out[2], out[3] = wrench_from_squared_speeds_scalar(w2[0], w2[1], w2[2],
                                                                       w2[3], veh)


@kernel
def squared_speeds_from_wrench(u, veh, out) -> None:
    """Exact inverse of :func:`wrench_from_squared_speeds` (may give ω² < 0), into ``out``."""
    out[0], out[1], out[2], out[3] = squared_speeds_from_wrench_scalar(u[0], u[1], u[2], u[3],
                                                                       veh)
