"""Fast fixed-step engine: classical RK4, compiled end to end (numba, cached to disk).

The controller is either evaluated at every RK4 stage (continuous control) or
sampled every ``hold_steps`` steps and held (zero-order hold). Both paths call
:func:`quadtrack.closedloop.closed_loop_eval` / :func:`held_loop_eval`, the same
functions the adaptive engine uses.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..closedloop import closed_loop_eval, domain_status, held_loop_eval
from ..layout import NX, STATUS_NONFINITE, STATUS_OK


@njit(cache=True)
def rk4_run(x0, t0, dt, nsteps, hold_steps, log_every, plant_model, P, C, O, ref_kind, RP,
            tilt_limit):
    """Integrate the closed loop for ``nsteps`` RK4 steps of ``dt`` from (t0, x0).

    hold_steps = 0: controller at every stage; k > 0: zero-order hold over k steps.
    Logs every ``log_every`` steps and the last sample. Stops early, keeping the data,
    when the state leaves the domain (tilt or non-finite).
    Returns (t, x, wrench, wrench_cmd, omega, status, t_end), trimmed to the logged rows.
    """
    n = x0.shape[0]
    nlog = nsteps // log_every + 2
    T = np.zeros(nlog)
    X = np.zeros((nlog, n))
    U = np.zeros((nlog, 4))
    UC = np.zeros((nlog, 4))
    W = np.zeros((nlog, 4))
    x = x0.copy()
    xn = np.empty(n)
    xs = np.empty(n)
    k1, k2, k3, k4 = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    ref = np.empty((4, 5))
    u_cmd, omega, u_act = np.zeros(4), np.zeros(4), np.zeros(4)
    s_ref = np.empty((4, 5))
    s_u, s_w, s_a = np.empty(4), np.empty(4), np.empty(4)
    x_tick = np.empty(n)
    ref_tick = np.empty((4, 5))
    hold = hold_steps > 0
    status = domain_status(x, tilt_limit)
    ilog = 0
    i = 0
    h = dt
    while True:
        t = t0 + i * dt
        if hold:
            if i % hold_steps == 0:
                closed_loop_eval(t, x, plant_model, P, C, O, ref_kind, RP, ref, u_cmd, omega,
                                 u_act, k1)
                x_tick[:] = x
                ref_tick[:, :] = ref
            held_loop_eval(x, x_tick, ref_tick, u_cmd, u_act, plant_model, P, C, O, k1)
        else:
            closed_loop_eval(t, x, plant_model, P, C, O, ref_kind, RP, ref, u_cmd, omega, u_act,
                             k1)
        final = status != STATUS_OK or i == nsteps
        logged = False
        if i % log_every == 0 or final:
            T[ilog] = t
            X[ilog, :] = x
            U[ilog, :] = u_act
            UC[ilog, :] = u_cmd
            W[ilog, :] = omega
            ilog += 1
            logged = True
        if final:
            break
        for j in range(n):
            xs[j] = x[j] + 0.5 * h * k1[j]
        if hold:
            held_loop_eval(xs, x_tick, ref_tick, u_cmd, u_act, plant_model, P, C, O, k2)
        else:
            closed_loop_eval(t + 0.5 * h, xs, plant_model, P, C, O, ref_kind, RP, s_ref, s_u, s_w,
                             s_a, k2)
        for j in range(n):
            xs[j] = x[j] + 0.5 * h * k2[j]
        if hold:
            held_loop_eval(xs, x_tick, ref_tick, u_cmd, u_act, plant_model, P, C, O, k3)
        else:
            closed_loop_eval(t + 0.5 * h, xs, plant_model, P, C, O, ref_kind, RP, s_ref, s_u, s_w,
                             s_a, k3)
        for j in range(n):
            xs[j] = x[j] + h * k3[j]
        if hold:
            held_loop_eval(xs, x_tick, ref_tick, u_cmd, u_act, plant_model, P, C, O, k4)
        else:
            closed_loop_eval(t + h, xs, plant_model, P, C, O, ref_kind, RP, s_ref, s_u, s_w, s_a,
                             k4)
        for j in range(n):
            xn[j] = x[j] + h / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
        st = domain_status(xn, tilt_limit)
        if st == STATUS_NONFINITE:
            # keep everything up to the last finite state
            status = st
            if not logged:
                T[ilog] = t
                X[ilog, :] = x
                U[ilog, :] = u_act
                UC[ilog, :] = u_cmd
                W[ilog, :] = omega
                ilog += 1
            return T[:ilog], X[:ilog], U[:ilog], UC[:ilog], W[:ilog], status, t
        status = st
        x, xn = xn, x
        i += 1
    return T[:ilog], X[:ilog], U[:ilog], UC[:ilog], W[:ilog], status, t0 + i * dt


def _assert_layout(x0: np.ndarray) -> None:
    if x0.shape != (NX,):
        raise ValueError(f"initial state must have {NX} entries, got {x0.shape}")
