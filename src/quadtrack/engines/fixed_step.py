"""Fast fixed-step engine: classical RK4, compiled end to end (numba, cached to disk).

The controller is either evaluated at every RK4 stage (continuous control) or
sampled every ``hold_steps`` steps and held (zero-order hold). Both paths call
:func:`quadtrack.closedloop.loop_eval_at_reference` / :func:`held_loop_eval`, the
closed loop the adaptive engine uses too (its ``closed_loop_eval`` is the reference
evaluation followed by ``loop_eval_at_reference``).

Structure (one copy of each piece, shared by the single-run and the batch engine):

* :func:`rk4_step` — one complete RK4 step (continuous or ZOH). Its first stage
  k1 = ẋ(t, x) is also the logged sample (reference, command, rotor speeds, wrench) at
  (t, x); in ZOH mode it takes the control tick. The four stages run in one loop, so
  the closed-loop functions have one call site each and are inlined once.
* :func:`rk4_loop` — the time loop with the domain check, early stop and logging
  policy; it stores the logged samples, streams them into the metrics accumulator of
  :mod:`quadtrack.analysis`, or both (whichever outputs are not empty). The step is
  inlined into it and the whole loop is compiled without reference counting; every
  buffer it touches lives in one workspace (:func:`new_workspace`,
  :func:`workspace_views`) that the caller allocates.
* :func:`quadtrack.engines.run_rk4` — the single run, driven segment by segment from
  Python (Ctrl-C stops it cleanly; a long log streams to disk), and
  :mod:`quadtrack.engines.batch` — many runs in parallel (summaries only); both
  call :func:`rk4_loop`.

Compiled-code caching: every function is compiled with :func:`quadtrack.jit.kernel`
(``njit(cache=True)``; the batch kernel also ``parallel=True``); the machine code is
written to numba's disk cache on first use, so a second process loads it instead of
compiling (``benchmarks/run_benchmarks.py`` measures both, cold and warm). The cache
directory is chosen by :mod:`quadtrack._cache` (keyed by a hash of the package source,
so an edit in a callee's file cannot leave stale machine code; ``NUMBA_CACHE_DIR`` set
by the user wins).

References the compiled engine runs: the HARMONIC and PPOLY kernels of
:mod:`quadtrack.references` natively (paper eq 19, hover, circle, helix, lemniscate,
smooth step, piecewise polynomials / minimum snap), and any other Python
:class:`~quadtrack.references.Trajectory` through tabulation at dt/2 (the TABLE
kernel, exact on the RK4 stage grid; see :func:`quadtrack.engines.compiled_reference`).
"""

from __future__ import annotations

import numpy as np

from ..analysis import record_sample
from ..closedloop import (
    MEASURE_GIVEN,
    MEASURE_NOISY,
    MEASURE_TRUTH,
    MODE_FRESH,
    MODE_HELD,
    MODE_STAGE,
    command_check,
    domain_check,
    loop_eval,
    measurement,
    sensor_read,
)
from ..jit import compiled_overload, kernel
from ..layout import (
    LIM_POSITION,
    LIM_SETTLE,
    NNZ,
    NPLANT,
    P_SENS,
    STOP_COMMAND_NONFINITE,
    STOP_NONE,
    STOP_RUNNING,
    STOP_STATE_NONFINITE,
)
from ..model.actuator import rotor_speed_limits
from ..model.flown import FlownType
from ..model.noise_inputs import noise_refresh, noise_sources
from ..model.sensors import S_DELAY
from ..references import reference_eval, reference_eval_call

#: Classical RK4 tableau: stage times c and the stage weights of the final sum.
_RK4_C = (0.0, 0.5, 0.5, 1.0)


@kernel(inline=True)
def workspace_dims(x0, P, C, RP):
    """(n, npp, ncc, nrp, nring): state, plant, controller and copied reference lengths (a
    large, tabulated reference is read in place: nrp = 0) and the measurement-delay ring
    buffer (12 × (delay + 1) with a delayed sensor model, else 0)."""
    nring = 0
    if P.shape[0] > P_SENS and P[P_SENS] > 0.5:
        nring = NPLANT * (int(P[P_SENS + 1 + S_DELAY]) + 1)
    return (x0.shape[0], P.shape[0], C.shape[0], RP.shape[0] if RP.shape[0] <= 512 else 0,
            nring)


@kernel(inline=True)
def workspace_length(n, npp, ncc, nrp, nring):
    """Doubles of the RK4 workspace: 8 state-sized buffers (x, xn, xs, x_tick, K), 5
    references of 4 × 5, 6 four-vectors, the parameter copies, then the models' buffers
    (measurement, noise, delay ring): the layout :func:`workspace_views` reads."""
    return 8 * n + 5 * 20 + 6 * 4 + npp + ncc + nrp + n + NNZ + nring


@kernel(inline=True)
def workspace_blocks(Wk, n):
    """(K (4, n), Rb (5, 4, 5)): the 2-D and 3-D views of the workspace's stage derivatives
    and references."""
    return Wk[4 * n:8 * n].reshape((4, n)), Wk[8 * n:8 * n + 100].reshape((5, 4, 5))


@kernel
def new_workspace(x0, P, C, RP):
    """(Wk, K, Rb): a zeroed RK4 workspace for this run and its 2-D/3-D views
    (see :func:`workspace_views`), made in compiled code (the batch kernel's runs)."""
    n, npp, ncc, nrp, nring = workspace_dims(x0, P, C, RP)
    Wk = np.zeros(workspace_length(n, npp, ncc, nrp, nring))
    K, Rb = workspace_blocks(Wk, n)
    return Wk, K, Rb


def workspace_for(x0, P, C, RP):
    """:func:`new_workspace` from Python: the same functions run by the interpreter, so a
    single run does not compile an allocation (≈ 0.5 s of a first run)."""
    dims = workspace_dims.py_func(x0, P, C, RP)
    Wk = np.zeros(workspace_length.py_func(*dims))
    K, Rb = workspace_blocks.py_func(Wk, dims[0])
    return Wk, K, Rb


@kernel(inline=True)
def workspace_views(Wk, K, Rb, n, npp, ncc, nrp, nring, RP):
    """The named buffers of the one contiguous RK4 workspace, as views.

    (x, xn, xs, x_tick, K (4, n), xm, ref, s_ref, ref_tick, ref_log, ref_next (4, 5 each),
    u_cmd, omega, u_act, s_u, s_w, s_a (4 each), nz (noise buffer), ring (delayed
    measurements), P, C copies, RP copy, or ``RP`` itself when nrp = 0). K and Rb (5, 4, 5)
    are the 2-D and 3-D views of their parts of Wk, made once per run (a reshape is a
    helper call: made per step it cost 3 ms a run). One contiguous block fixes the
    buffers' relative placement, so a run's speed does not depend on where the allocator
    puts them (measured before: 28 vs 45 ms for the same run, from 4K aliasing).
    """
    x, xn, xs, x_tick = Wk[0:n], Wk[n:2 * n], Wk[2 * n:3 * n], Wk[3 * n:4 * n]
    ref, s_ref, ref_tick, ref_log, ref_next = Rb[0], Rb[1], Rb[2], Rb[3], Rb[4]
    o = 8 * n + 100
    u_cmd, omega, u_act = Wk[o:o + 4], Wk[o + 4:o + 8], Wk[o + 8:o + 12]
    s_u, s_w, s_a = Wk[o + 12:o + 16], Wk[o + 16:o + 20], Wk[o + 20:o + 24]
    o += 24
    Pw, Cw = Wk[o:o + npp], Wk[o + npp:o + npp + ncc]
    o += npp + ncc
    RPw = Wk[o:o + nrp] if nrp > 0 else RP
    o += nrp
    xm = Wk[o:o + n]
    nz = Wk[o + n:o + n + NNZ]
    ring = Wk[o + n + NNZ:o + n + NNZ + nring]
    return (x, xn, xs, x_tick, K, xm, ref, s_ref, ref_tick, ref_log, ref_next, u_cmd, omega,
            u_act, s_u, s_w, s_a, nz, ring, Pw, Cw, RPw)


@kernel
def tick_measurement(i, hold_steps, x, P, nz, xm, ring, x_tick) -> None:
    """The measurement the controller gets at a zero-order-hold tick (step i): x plus the
    sensor errors, from ``delay`` ticks ago (the first measurement until then); the
    controller's own states are the current ones."""
    measurement(x, nz, xm)
    d = int(P[P_SENS + 1 + S_DELAY])
    k = i // hold_steps
    slot = (k % (d + 1)) * NPLANT
    for j in range(NPLANT):
        ring[slot + j] = xm[j]
    src = ((k - d if k > d else 0) % (d + 1)) * NPLANT
    for j in range(NPLANT):
        x_tick[j] = ring[src + j]
    for j in range(x.shape[0] - NPLANT):  # from 0: a range from NPLANT compiles to scatters
        x_tick[NPLANT + j] = x[NPLANT + j]


def sensor_tick(flown, measured, i, hold_steps, x, P, nz, xm, ring, x_tick) -> None:
    """The zero-order-hold tick's measurement into x_tick: :func:`tick_measurement` if the
    run measures with sensor errors (only compiled if ``flown`` flies them), else x."""
    raise NotImplementedError("compiled code only")


@compiled_overload(sensor_tick)
def _sensor_tick(flown, measured, i, hold_steps, x, P, nz, xm, ring, x_tick):
    if not isinstance(flown, FlownType):
        return None
    if flown.flown.sensors:
        def impl(flown, measured, i, hold_steps, x, P, nz, xm, ring, x_tick):
            if measured:
                tick_measurement(i, hold_steps, x, P, nz, xm, ring, x_tick)
            else:  # element-wise copies: slice assignment would need the allocator
                for j in range(x.shape[0]):
                    x_tick[j] = x[j]
    else:
        def impl(flown, measured, i, hold_steps, x, P, nz, xm, ring, x_tick):
            for j in range(x.shape[0]):
                x_tick[j] = x[j]
    return impl


@kernel(inline=True)  # numba-inlined: forceinline cost 1.5 s more of a first run's compile
def rk4_step(t, h, t_next, i, Wk, K, Rb, n, npp, ncc, nrp, nring, RP, hold, hold_steps, tick,
             ref_ready, measured, plant_model, O, ref_kind, law, flown) -> None:
    """One classical RK4 step of ``h`` from (t, x) into ``xn`` (continuous or ZOH).

    All buffers live in the workspace ``Wk`` (:func:`workspace_views`; RP is the
    reference's own array when nrp = 0). Inlined into :func:`rk4_loop` (one call site).
    The sample buffers (ref, u_cmd, omega, u_act) hold the controller's values at (t, x)
    afterwards (the logged sample); K (4, n) holds the stage derivatives k1..k4 (each
    stage writes its row directly), xs, xm and s_* are scratch; x_tick, ref_tick the held
    measurement and reference (ZOH). ``measured``: the controller reads the sensor model's
    measurement (xm, or the delayed x_tick at a ZOH tick) instead of the state.
    Continuous control evaluates the reference of the last stage at ``t_next`` (= t + h,
    as the time loop computes it) into ``ref_next``; the next step passes ``ref_ready`` and
    starts from it instead of evaluating the reference at the same time again. The stages
    run in one loop so each closed-loop function has a single call site (it is inlined
    once: compile time stays small).
    """
    (x, xn, xs, x_tick, K, xm, ref, s_ref, ref_tick, _, ref_next, u_cmd, omega, u_act, s_u,
     s_w, s_a, nz, ring, P, C, RP) = workspace_views(Wk, K, Rb, n, npp, ncc, nrp, nring, RP)
    for stage in range(4):
        a = h * _RK4_C[stage]
        ts = t_next if stage == 3 else t + a
        kd = K[stage]  # a view: free here, the step is compiled without reference counting
        for j in range(n):
            xs[j] = x[j] + (a * K[stage - 1, j] if stage > 0 else 0.0)
        # up to two closed-loop evaluations per stage, through one call site (the loop is
        # inlined once): a fresh controller evaluation (every stage under continuous
        # control, the tick under zero-order hold; stage 0 fills the sample buffers), then,
        # under zero-order hold, the held evaluation that gives the stage derivative
        for pass_ in range(2):
            fresh = pass_ == 0
            if fresh and not (not hold or (stage == 0 and tick)):
                continue
            if not fresh and not hold:
                continue
            if fresh:
                if stage == 0:
                    rb, ub, wb, ab = ref, u_cmd, omega, u_act
                elif stage == 3:
                    rb, ub, wb, ab = ref_next, s_u, s_w, s_a
                else:
                    rb, ub, wb, ab = s_ref, s_u, s_w, s_a
                if stage == 0 and ref_ready:
                    for a_ in range(ref.shape[0]):
                        for k in range(ref.shape[1]):
                            ref[a_, k] = ref_next[a_, k]
                elif stage != 2:  # stages 2 and 3 share the time t + h/2: one evaluation
                    reference_eval(ref_kind, RP, ts, rb)
                if hold:  # the tick's measurement (with sensor errors and delay) is held
                    sensor_tick(flown, measured, i, hold_steps, x, P, nz, xm, ring, x_tick)
                    for a_ in range(ref.shape[0]):
                        for k in range(ref.shape[1]):
                            ref_tick[a_, k] = ref[a_, k]
                elif measured:
                    sensor_read(flown, xs, nz, xm)
                # the sample (stage 0) reports the rotor speeds; the other stages need not
                mode = MODE_FRESH if stage == 0 else MODE_STAGE
                ym, rr = (x_tick if hold else xm), rb
            else:
                if stage == 0:
                    wb, ab = omega, u_act
                else:  # scratch copies of the held rotor speeds and wrench (motors change them)
                    for j in range(4):
                        s_w[j] = omega[j]
                        s_a[j] = u_act[j]
                    wb, ab = s_w, s_a
                ub = u_cmd
                mode, ym, rr = MODE_HELD, x_tick, ref_tick
            meas = (MEASURE_GIVEN if hold else MEASURE_NOISY) if measured else MEASURE_TRUTH
            loop_eval(mode, ts, xs, ym, meas, x_tick, rr, plant_model, P, C, O, nz, ub, wb, ab,
                      kd, law, flown)
    for j in range(n):
        xn[j] = x[j] + h / 6.0 * (K[0, j] + 2.0 * K[1, j] + 2.0 * K[2, j] + K[3, j])


@kernel(inline=True)
def _record(ilog, t, x, u_act, u_cmd, omega, store, T, X, U, UC, W, stats, ref_kind, RP, ref,
            ref_ready, ref_log, t_final, acc, S, settle_tol, wlo, whi) -> None:
    """One logged sample: store it (``store``) and/or stream it into acc/S (``stats``).

    ``ref_ready``: ``ref`` holds the reference at t (continuous control); else it is
    evaluated into ``ref_log``."""
    if store:  # element-wise: slice assignment would create (reference-counted) views
        T[ilog] = t
        for j in range(x.shape[0]):
            X[ilog, j] = x[j]
        for j in range(4):
            U[ilog, j] = u_act[j]
            UC[ilog, j] = u_cmd[j]
            W[ilog, j] = omega[j]
    if stats:
        if ref_ready:  # continuous control: ref(t) is already in the sample buffer
            ref_log = ref
        else:
            reference_eval_call(ref_kind, RP, t, ref_log)
        record_sample(acc, S, t, x, ref_log, u_act, omega, t_final, settle_tol, wlo, whi)


@kernel(inline=True)
def step_outcome(i, log_every, final, reason, cmd, dom):
    """What a fixed-step loop does after step i (shared by :func:`rk4_loop` and the lane
    engine's loop): (log the sample at (t_i, x_i)?, stop here?, the run's stop reason).

    ``final``: the step only closes the run (the previous step stopped it, ``reason``, or
    i is the last step); ``cmd``: the check of step i's command; ``dom``: the domain check
    of the state step i reached (read only if the run goes on and the command is finite).
    Logs every ``log_every`` steps, the last sample, and the last finite one before a
    non-finite step or command; a run that ends on a non-finite command says so."""
    st = STOP_NONE
    if not final:
        st = cmd if cmd != STOP_NONE else dom
    stop_here = st == STOP_STATE_NONFINITE or st == STOP_COMMAND_NONFINITE
    log = final or i % log_every == 0 or stop_here
    if final:
        if reason == STOP_NONE and cmd != STOP_NONE:
            return log, True, cmd  # the last sample's command is non-finite
        return log, True, reason
    return log, stop_here, st  # a non-finite step: keep everything up to the last finite


@kernel(_nrt=False)
def rk4_loop(x0, i0, i_end, dt, nsteps, hold_steps, log_every, plant_model, P, C, O, ref_kind,
             RP, limits, T, X, U, UC, W, ilog0, t_final, acc, S, Wk, K, Rb, progress, law,
             flown):
    """The fixed-step time loop shared by :func:`rk4_run` and the batch engine.

    Runs steps i0, i0 + 1, … (t = i·dt) from the state x0 at step i0, up to the end of the
    run (step ``nsteps``) or of the segment (step ``i_end``), so a run can be driven in
    segments (Ctrl-C between them, bounded buffers): a segment that ends before the run
    does writes the state reached into x0 and returns the reason STOP_RUNNING; the next
    call continues with i0 = that step and the same workspace (Wk, K, Rb from
    :func:`new_workspace`, which holds the zero-order-hold tick), giving exactly the
    trajectory of one call.

    Logs every ``log_every`` steps and the last sample; stops early, keeping the data,
    when the state leaves the domain (:func:`~quadtrack.closedloop.domain_check` with
    ``limits``) or the command is non-finite. Writes the logged samples from row ilog0 on
    into T (nlog,), X (nlog, n), U, UC, W (nlog, 4) unless T is empty; streams them into
    ``acc`` (4, NACC) and ``S`` (NSTAT, from :func:`quadtrack.analysis.init_stats`) unless
    acc is empty (``t_final`` the requested duration). Returns (rows logged, stop reason,
    t_end, step reached) and writes the same four numbers into ``progress``, so a caller
    interrupted right after the call still finds them.

    ``law`` is the controller's compiled law (:mod:`quadtrack.controllers.registry`): the
    loop is compiled (and cached) once per law, with the law inlined into the step.

    Compiled without reference counting (the step, inlined, takes array views at every
    stage; counted, they cost 40 % of the run) and allocation-free, so the caller
    allocates the workspace.
    """
    n, npp, ncc, nrp, nring = workspace_dims(x0, P, C, RP)
    (x, xn, _, _, _, _, ref, s_ref, _, ref_log, ref_next, u_cmd, omega, u_act, _, _, _, nz, _,
     Pw, Cw, RPw) = workspace_views(Wk, K, Rb, n, npp, ncc, nrp, nring, RP)
    # what to record follows from the outputs given (flags would be typed as literals and
    # compile the whole loop twice, once for rk4_run and once for the batch)
    store, stats = T.shape[0] > 0, acc.shape[0] > 0
    for j in range(n):
        x[j] = x0[j]
    for j in range(npp):
        Pw[j] = P[j]
    for j in range(ncc):
        Cw[j] = C[j]
    for j in range(nrp):
        RPw[j] = RP[j]
    settle_tol = limits[LIM_SETTLE]
    wlo, whi = rotor_speed_limits(P)
    check_position = limits[LIM_POSITION] < np.inf
    hold = hold_steps > 0
    measured = P[P_SENS] > 0.5
    noisy = noise_sources(P)
    reason = STOP_NONE
    if i0 == 0:  # the initial state (later segments start from a state already checked)
        reference_eval_call(ref_kind, RPw, 0.0, s_ref)
        reason = domain_check(x, s_ref, limits)
    ilog = ilog0
    i = i0
    h = dt
    while True:
        t = i * dt
        t_next = (i + 1) * dt
        final = reason != STOP_NONE or i == nsteps
        if not final and i == i_end:  # end of the segment: hand the state back
            for j in range(n):
                x0[j] = x[j]
            reason = STOP_RUNNING
            break
        tick = hold and i % hold_steps == 0
        ref_ready = not hold and i > i0  # the previous step's last stage evaluated ref(t)
        if noisy:  # a new hold interval of a random input (or the first step of a segment)
            noise_refresh(flown, i, i == i0, Pw, nz)
        # one call site (the step is inlined once); on the final pass it only fills the
        # sample buffers at (t, x) and xn is discarded
        rk4_step(t, h, t_next, i, Wk, K, Rb, n, npp, ncc, nrp, nring, RP, hold, hold_steps,
                 tick, ref_ready, measured, plant_model, O, ref_kind, law, flown)
        cmd = command_check(u_cmd)
        dom = STOP_NONE  # the domain check of the step's end state, where it matters
        if not final and cmd == STOP_NONE:
            if hold and check_position:
                # every step under zero-order hold: inlined (a call cost 5 % of the run)
                reference_eval(ref_kind, RPw, t_next, s_ref)
                dom = domain_check(xn, s_ref, limits)
            else:  # continuous: the last stage evaluated ref(t + h)
                dom = domain_check(xn, ref_next, limits)
        log, done, reason = step_outcome(i, log_every, final, reason, cmd, dom)
        if log:  # one call site as well
            _record(ilog, t, x, u_act, u_cmd, omega, store, T, X, U, UC, W, stats, ref_kind,
                    RPw, ref, not hold, ref_log, t_final, acc, S, settle_tol, wlo, whi)
            ilog += 1
        if done:
            break
        for j in range(n):  # accept the step (rk4_step always reads x and writes xn)
            x[j] = xn[j]
        i += 1
    t_end = i * dt
    progress[0], progress[1], progress[2], progress[3] = ilog, reason, t_end, i
    return ilog, reason, t_end, i


def log_rows(nsteps: int, log_every: int) -> int:
    """Rows a run of nsteps logs at most (every log_every steps, the last sample, and one
    extra finite sample before a non-finite step)."""
    return nsteps // log_every + 3
