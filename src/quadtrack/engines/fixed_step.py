"""Fast fixed-step engine: classical RK4, compiled end to end (numba, cached to disk).

The controller is either evaluated at every RK4 stage (continuous control) or
sampled every ``hold_steps`` steps and held (zero-order hold). Both paths call
:func:`quadtrack.closedloop.closed_loop_eval` / :func:`held_loop_eval`, the same
functions the adaptive engine uses.

Structure (one copy of each piece, shared by the single-run and the batch engine):

* :func:`rk4_sample` — the first RK4 stage k1 = ẋ(t, x), which is also the logged
  sample (reference, command, rotor speeds, wrench) at (t, x); in ZOH mode it takes
  the control tick.
* :func:`rk4_step` — one complete RK4 step (continuous or ZOH): k1 via
  :func:`rk4_sample`, then stages 2-4 and the update.
* :func:`rk4_loop` — the time loop with the domain check, early stop and logging
  policy; it either stores the logged samples (``store``) or streams them into the
  metrics accumulator of :mod:`quadtrack.analysis` (``stats``), or both.
* :func:`rk4_run` — the single-run entry point (logged series), and
  :mod:`quadtrack.engines.batch` — many runs in parallel (summaries only); both
  call :func:`rk4_loop`.

Compiled-code caching: every function is ``njit(cache=True)`` (the batch kernel also
``parallel=True``); the machine code is written to numba's disk cache on first use, so
a second process loads it instead of compiling (``benchmarks/run_benchmarks.py``
measures both: ≈ 16 s + 6 s cold, ≈ 0.2 s warm). The cache directory is chosen by
:mod:`quadtrack._cache` (keyed by a hash of the package source, so an edit in a callee's
file cannot leave stale machine code; ``NUMBA_CACHE_DIR`` set by the user wins).

References the compiled engine runs: the HARMONIC and PPOLY kernels of
:mod:`quadtrack.references` natively (paper eq 19, hover, circle, helix, lemniscate,
smooth step, piecewise polynomials / minimum snap), and any other Python
:class:`~quadtrack.references.Trajectory` through tabulation at dt/2 (the TABLE
kernel, exact on the RK4 stage grid; see :func:`quadtrack.engines.compiled_reference`).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..analysis import NACC, accumulate, error_sample
from ..closedloop import closed_loop_eval, domain_status, held_loop_eval
from ..layout import IPHI, ITHETA, NX, STATUS_NONFINITE, STATUS_OK
from ..references import reference_eval

#: Actuator/attitude peaks streamed by :func:`rk4_loop` (``peaks`` array, length NPEAK).
PK_THRUST_MAX, PK_THRUST_MIN, PK_L, PK_M, PK_N, PK_TILT = 0, 1, 2, 3, 4, 5
NPEAK = 6
PEAK_NAMES = ("thrust_max", "thrust_min", "L_abs_max", "M_abs_max", "N_abs_max",
              "tilt_abs_max_deg")


@njit(cache=True, inline="always")
def rk4_sample(t, x, hold, tick, plant_model, P, C, O, ref_kind, RP, ref, u_cmd, omega, u_act,
               k1, x_tick, ref_tick) -> None:
    """Stage 1 of RK4: k1 = ẋ(t, x); fills the sample buffers at (t, x).

    Continuous control (``hold`` False): the controller runs at (t, x). ZOH: on a
    control tick (``tick``) the controller runs at (t, x) and its measurement and
    reference are held (x_tick, ref_tick); the derivative is the held loop's.
    """
    if hold:
        if tick:
            closed_loop_eval(t, x, plant_model, P, C, O, ref_kind, RP, ref, u_cmd, omega, u_act,
                             k1)
            x_tick[:] = x
            ref_tick[:, :] = ref
        held_loop_eval(x, x_tick, ref_tick, u_cmd, u_act, plant_model, P, C, O, k1)
    else:
        closed_loop_eval(t, x, plant_model, P, C, O, ref_kind, RP, ref, u_cmd, omega, u_act, k1)


@njit(cache=True, inline="always")
def rk4_step(t, h, x, hold, tick, plant_model, P, C, O, ref_kind, RP, ref, u_cmd, omega, u_act,
             k1, k2, k3, k4, xs, x_tick, ref_tick, s_ref, s_u, s_w, s_a, xn) -> None:
    """One classical RK4 step of ``h`` from (t, x) into ``xn`` (continuous or ZOH).

    The sample buffers (ref, u_cmd, omega, u_act) hold the controller's values at
    (t, x) afterwards (the logged sample); k1..k4, xs and s_* are scratch buffers;
    x_tick, ref_tick the held measurement and reference (ZOH).
    """
    n = x.shape[0]
    rk4_sample(t, x, hold, tick, plant_model, P, C, O, ref_kind, RP, ref, u_cmd, omega, u_act,
               k1, x_tick, ref_tick)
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
        closed_loop_eval(t + h, xs, plant_model, P, C, O, ref_kind, RP, s_ref, s_u, s_w, s_a, k4)
    for j in range(n):
        xn[j] = x[j] + h / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])


@njit(cache=True, inline="always")
def _record(ilog, t, x, u_act, u_cmd, omega, store, T, X, U, UC, W, stats, ref_kind, RP, ref_log,
            t_final, acc, peaks) -> None:
    """One logged sample: store it (``store``) and/or stream it into acc/peaks (``stats``)."""
    if store:
        T[ilog] = t
        X[ilog, :] = x
        U[ilog, :] = u_act
        UC[ilog, :] = u_cmd
        W[ilog, :] = omega
    if stats:
        reference_eval(ref_kind, RP, t, ref_log)
        e0, e1, e2, e3 = error_sample(x, ref_log)
        accumulate(acc, t, e0, e1, e2, e3, t_final)
        peaks[PK_THRUST_MAX] = max(peaks[PK_THRUST_MAX], u_act[0])
        peaks[PK_THRUST_MIN] = min(peaks[PK_THRUST_MIN], u_act[0])
        peaks[PK_L] = max(peaks[PK_L], abs(u_act[1]))
        peaks[PK_M] = max(peaks[PK_M], abs(u_act[2]))
        peaks[PK_N] = max(peaks[PK_N], abs(u_act[3]))
        peaks[PK_TILT] = max(peaks[PK_TILT], abs(x[IPHI]), abs(x[ITHETA]))


@njit(cache=True)
def rk4_loop(x0, t0, dt, nsteps, hold_steps, log_every, plant_model, P, C, O, ref_kind, RP,
             tilt_limit, store, T, X, U, UC, W, stats, t_final, acc, peaks):
    """The fixed-step time loop shared by :func:`rk4_run` and the batch engine.

    Logs every ``log_every`` steps and the last sample; stops early, keeping the data,
    when the state leaves the domain (tilt or non-finite). ``store``: write the logged
    samples into T (nlog,), X (nlog, n), U, UC, W (nlog, 4); ``stats``: stream them
    into ``acc`` (4, NACC, see :func:`quadtrack.analysis.accumulate`, with ``t_final``
    the requested duration) and ``peaks`` (NPEAK; initialise thrust_min to +inf,
    the others to -inf or 0; tilt in rad). Returns (number logged, status, t_end).
    """
    n = x0.shape[0]
    x = x0.copy()
    xn = np.empty(n)
    k1, k2, k3, k4 = np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n)
    xs, x_tick = np.zeros(n), np.zeros(n)
    ref = np.empty((4, 5))
    u_cmd, omega, u_act = np.zeros(4), np.zeros(4), np.zeros(4)
    s_ref = np.empty((4, 5))
    s_u, s_w, s_a = np.empty(4), np.empty(4), np.empty(4)
    ref_tick = np.empty((4, 5))
    ref_log = np.empty((4, 5))
    hold = hold_steps > 0
    status = domain_status(x, tilt_limit)
    ilog = 0
    i = 0
    h = dt
    while True:
        t = t0 + i * dt
        tick = hold and i % hold_steps == 0
        final = status != STATUS_OK or i == nsteps
        if final:
            rk4_sample(t, x, hold, tick, plant_model, P, C, O, ref_kind, RP, ref, u_cmd, omega,
                       u_act, k1, x_tick, ref_tick)
            _record(ilog, t, x, u_act, u_cmd, omega, store, T, X, U, UC, W, stats, ref_kind, RP,
                    ref_log, t_final, acc, peaks)
            ilog += 1
            break
        rk4_step(t, h, x, hold, tick, plant_model, P, C, O, ref_kind, RP, ref, u_cmd, omega,
                 u_act, k1, k2, k3, k4, xs, x_tick, ref_tick, s_ref, s_u, s_w, s_a, xn)
        logged = i % log_every == 0
        if logged:
            _record(ilog, t, x, u_act, u_cmd, omega, store, T, X, U, UC, W, stats, ref_kind, RP,
                    ref_log, t_final, acc, peaks)
            ilog += 1
        st = domain_status(xn, tilt_limit)
        if st == STATUS_NONFINITE:
            # keep everything up to the last finite state
            if not logged:
                _record(ilog, t, x, u_act, u_cmd, omega, store, T, X, U, UC, W, stats, ref_kind,
                        RP, ref_log, t_final, acc, peaks)
                ilog += 1
            return ilog, st, t
        status = st
        x, xn = xn, x
        i += 1
    return ilog, status, t0 + i * dt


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
    acc = np.zeros((4, NACC))
    peaks = np.zeros(NPEAK)
    ilog, status, t_end = rk4_loop(x0, t0, dt, nsteps, hold_steps, log_every, plant_model, P, C,
                                   O, ref_kind, RP, tilt_limit, True, T, X, U, UC, W, False, 0.0,
                                   acc, peaks)
    return T[:ilog], X[:ilog], U[:ilog], UC[:ilog], W[:ilog], status, t_end


def _assert_layout(x0: np.ndarray) -> None:
    if x0.shape != (NX,):
        raise ValueError(f"initial state must have {NX} entries, got {x0.shape}")
