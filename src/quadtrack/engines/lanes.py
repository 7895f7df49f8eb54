"""Lane engine: batches of runs advancing in lockstep, vectorised across runs.

A group of L runs (:func:`~quadtrack.engines.lane_jit.lanes_for`: 32, or 8 for a kernel with
optional models; a compile-time constant, :class:`~.lane_jit.Lanes`) that fly the same law, options,
optional models, plant form, reference and time grid (they may differ in initial state,
true vehicle and belief/gains: P and C are per lane) advances step by step together. Each
RK4 stage is one loop over the lanes calling the closed loop
(:func:`quadtrack.closedloop.loop_eval`, the one copy every engine calls, compiled a
second way by :mod:`~quadtrack.engines.lane_jit`: inlined, branch-free, on struct-of-arrays
columns), which LLVM vectorises across lanes. The bookkeeping of
:func:`quadtrack.engines.fixed_step.rk4_loop` (the domain and command checks, the logging
instants, the metrics accumulators of :mod:`quadtrack.analysis`) runs per lane after each
step, the same code as there; a lane whose run has stopped is masked (its status, end
time and metrics are kept and it is no longer logged; its state flies on unobserved) and
the group ends when its last run does.

Each stage is evaluated in one or two passes (:func:`stage_passes`): where every run of a
group allocates with attitude priority, first with the desaturation replaced by NaN (the
:data:`UNSATURATED` variants: a vectorised loop computes both sides of every branch, and
the desaturation, which a lane rarely needs, was 8 of the stage's 14 divisions), and again
with it only when a running lane came out NaN. Without motor lags or environment the
stages report signed squared rotor speeds, the loop takes the root where it logs. The
RK4 sums skip the controller slots the runs do not use (:func:`_integrated`).

Differences from the scalar engine are round-off: tanh within 3 ulp of libm, the
compiler's FMA contraction in vector form (measured ≤ 4.2e-13 relative on the metrics, tests
in tests/test_lanes.py). Random inputs (Dryden turbulence, sensor and motor noise) are the
same counter-based samples, drawn when rk4_loop draws them (:func:`lane_noise`). What it runs:
continuous control (no zero-order hold) on the compiled RK4 engine with a compiled law;
:func:`lane_eligible` says so for one scenario, and :func:`quadtrack.engines.run_batch`
sends the rest to the scalar batch kernel.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence

import numpy as np
from numba import njit, prange
from numba.extending import overload

from ..analysis import NACC, NSTAT, new_stats, record_sample
from ..closedloop import (
    MEASURE_NOISY,
    MEASURE_TRUTH,
    MODE_FRESH,
    command_check,
    domain_check,
    loop_eval,
    sensor_read,
)
from ..controllers.registry import law_held
from ..jit import ConstantType, constant_value, kernel, register_constant
from ..layout import (
    IXC,
    NNZ,
    NPLANT,
    NX,
    NZ_DRY,
    NZ_MOT,
    NZ_SENS,
    P_SENS,
    STOP_NONE,
)
from ..model.actuator import rotor_speed_limits, signed_speed
from ..model.allocation import desaturate
from ..model.flown import (
    K_PRIORITY,
    Flown,
    FlownType,
    has_motor_noise,
    has_sensors,
    noise_sources,
)
from ..model.noise_inputs import (
    attitude_error_trig,
    draw_dryden,
    draw_motors,
    draw_sensor_pair,
    noise_due,
)
from ..references import reference_eval_call
from .fixed_step import step_outcome
from .lane_jit import (
    LaneOptions,
    LaneRows,
    Lanes,
    lane_column,
    lane_count,
    lane_family,
    lane_kernel,
    lane_omit,
    lane_overload,
    lane_variant,
    lanes_for,
    row_count,
)

_speed_limits = rotor_speed_limits.py_func  # per lane, in Python (the same source)
lane_omit(law_held)  # continuous control only: the held evaluation is never called
_loop_eval = lane_variant(loop_eval)
_domain_check = lane_variant(domain_check)
_command_check = lane_variant(command_check)
_sensor_read = lane_overload(sensor_read)
_noise_due = lane_variant(noise_due)
_has_sensors = lane_variant(has_sensors)
_has_motor_noise = lane_variant(has_motor_noise)
_draw_dryden = lane_variant(draw_dryden)
_draw_sensor_pair = lane_variant(draw_sensor_pair)
_attitude_error_trig = lane_variant(attitude_error_trig)
_draw_motors = lane_variant(draw_motors)


@njit(inline="always")
def _desaturation_unknown(s0, s1, s2, s3, s_lo, s_hi):
    """The unsaturated pass's stand-in for :func:`~quadtrack.model.allocation.desaturate`:
    NaN rotor speeds (the stage is then evaluated again with the desaturation)."""
    return (math.nan, math.nan, math.nan, math.nan), True


@njit(inline="always")
def _squared(a):
    """The squared-speed passes' stand-in for :func:`~quadtrack.model.actuator.signed_speed`:
    the signed ω² itself; the lane loop takes the speed where it logs (the four square roots
    of a stage otherwise wait on the divider at every stage, for a log every few steps)."""
    return a


#: Lane variants that report signed squared rotor speeds in ``omega`` (kernels without
#: motor lags or environment, which read the speeds): with the desaturation, and the
#: *unsaturated pass* whose desaturation (8 divisions and ≈ 100 operations, computed for
#: every lane of a vectorised loop though a lane rarely needs it) gives NaN speeds.
SQUARED = lane_family("squared", {signed_speed: _squared})
UNSATURATED = lane_family("unsaturated", {signed_speed: _squared,
                                          desaturate: _desaturation_unknown})
PASS_FULL, PASS_UNSATURATED, PASS_SQUARED = 0, 1, 2
_PASS_EVAL = {PASS_FULL: _loop_eval, PASS_UNSATURATED: lane_variant(loop_eval, UNSATURATED),
              PASS_SQUARED: lane_variant(loop_eval, SQUARED)}


class StagePass:
    """Which closed loop a lane stage evaluates, as a compile-time constant (``code``):
    PASS_FULL the closed loop itself, PASS_UNSATURATED the :data:`UNSATURATED` variants (a
    lane whose command needs desaturation gets NaN), PASS_SQUARED the :data:`SQUARED`
    ones."""

    def __init__(self, code: int) -> None:
        self.code = int(code)


class StagePassType(ConstantType):
    """:class:`StagePass` in compiled code: ``value`` its code."""


register_constant(StagePass, StagePassType, "code")


pass_code = constant_value(StagePassType, "The code of a :class:`StagePass` (a constant of "
                           "the compiled code).")


def stage_eval(kind, mode, t, x, xm, measured, x_tick, ref, plant_model, P, C, O, nz, u_cmd,
               omega, u_act, dx, law, flown):  # pragma: no cover - compiled only
    """:func:`~quadtrack.closedloop.loop_eval`'s lane variant of the pass ``kind``."""


@overload(stage_eval, inline="always")
def _stage_eval(kind, mode, t, x, xm, measured, x_tick, ref, plant_model, P, C, O, nz, u_cmd,
                omega, u_act, dx, law, flown):
    if not isinstance(kind, StagePassType):
        return None
    ev = _PASS_EVAL[kind.value]

    def impl(kind, mode, t, x, xm, measured, x_tick, ref, plant_model, P, C, O, nz, u_cmd,
             omega, u_act, dx, law, flown):
        ev(mode, t, x, xm, measured, x_tick, ref, plant_model, P, C, O, nz, u_cmd, omega,
           u_act, dx, law, flown)
    return impl


def stage_passes(flown: Flown) -> tuple[StagePass, StagePass]:
    """(first, second) pass of each stage of the lane kernels that fly ``flown``. Without
    motor lags or environment: squared speeds reported, and where every run allocates with
    attitude priority (known, :meth:`Flown.exact_of`) the unsaturated pass first (the
    produced wrench then shows a lane's NaN speeds), the desaturating one after it where a
    lane needed it. Otherwise the closed loop itself, one pass."""
    if flown.motors or flown.environment:
        return StagePass(PASS_FULL), StagePass(PASS_FULL)
    if flown.exact and flown.exact[K_PRIORITY]:
        return StagePass(PASS_UNSATURATED), StagePass(PASS_SQUARED)
    return StagePass(PASS_SQUARED), StagePass(PASS_SQUARED)


def sensors_flown(flown):  # pragma: no cover - compiled only
    """True if ``flown`` flies sensor errors, as a compile-time constant."""


@overload(sensors_flown, inline="always")
def _sensors_flown(flown):
    if isinstance(flown, FlownType):
        on = flown.flown.sensors

        def impl(flown):
            return on
        return impl


@lane_kernel
def lane_stage(t, Xs, Kd, U, W, A, XM, NZ, measured, ref, Pl, Cl, O, plant_model, rows, law,
               flown, lanes, kind, active) -> bool:
    """Kd = ẋ(t, Xs) for every lane (one RK4 stage; fills the lanes' command U, rotor speeds
    W and produced wrench A). Flat struct-of-arrays: row j of lane l at j·L + l; ``rows``
    the state's length as a compile-time constant (:class:`~.lane_jit.LaneRows`). As
    fixed_step.rk4_step under continuous control: with ``measured`` the law gets the
    sensor model's measurement XM of Xs (the lanes' noise samples in NZ).

    Where the models fly sensors, the law always reads XM (a group without them gets an
    exact copy of Xs: the same values, so the same numbers as the scalar engine's
    unmeasured path), and XM is filled in a loop of its own: whether the law reads XM or
    Xs is then known to the compiler, and XM is not written and read in the loop that
    evaluates the closed loop (either kept that loop from vectorising with the
    environment models on). ``kind``: the pass (:class:`StagePass`).

    Returns True if a running lane's produced thrust (row 0 of A) is NaN: after the
    unsaturated pass its command needed desaturation (or its run is non-finite), so the
    stage is evaluated again with the desaturation (the other lanes' numbers are the same
    either way). Tested in the same loop (a pass of its own cost 3.6 % of a paper batch). A
    stopped lane (``active`` 0) does not count: its state flies on unobserved (it may well
    saturate or diverge) and would otherwise double every later stage of its group."""
    L = lane_count(lanes)
    sensed = sensors_flown(flown)
    if sensed:
        for l in range(L):
            x, xm = lane_column(Xs, l, lanes, rows), lane_column(XM, l, lanes, rows)
            if measured:
                _sensor_read(flown, x, lane_column(NZ, l, lanes), xm)
            else:
                for j in range(x.shape[0]):
                    xm[j] = x[j]
    bad = False
    for l in range(L):
        x, xm = lane_column(Xs, l, lanes, rows), lane_column(XM, l, lanes, rows)
        stage_eval(kind, MODE_FRESH, t, x, xm, MEASURE_NOISY if sensed else MEASURE_TRUTH, x,
                   ref, plant_model, lane_column(Pl, l, lanes), lane_column(Cl, l, lanes), O,
                   lane_column(NZ, l, lanes), lane_column(U, l, lanes),
                   lane_column(W, l, lanes), lane_column(A, l, lanes),
                   lane_column(Kd, l, lanes, rows), law, flown)
        bad = bad | ((A[l] != A[l]) & (active[l] > 0.5))
    return bad


def noise_block(flown, i, Pl, NZ, TZ, F, noisy, active, lanes):  # pragma: no cover
    """:func:`_noise_block`'s stub: nothing where ``flown`` flies no random input."""


@overload(noise_block, inline="always")
def _noise_block(flown, i, Pl, NZ, TZ, F, noisy, active, lanes):
    if not isinstance(flown, FlownType):
        return None
    if not flown.flown.noise:
        def nothing(flown, i, Pl, NZ, TZ, F, noisy, active, lanes):
            pass
        return nothing

    def impl(flown, i, Pl, NZ, TZ, F, noisy, active, lanes):
        # which lanes start a hold interval now, and the sample indices (integer work)
        L = lane_count(lanes)
        any_w = any_s = any_m = False
        for l in range(L):
            P = lane_column(Pl, l, lanes)
            dry, kw, tick, k = _noise_due(i, i == 0, P)
            on = noisy[l] > 0.5 and active[l] > 0.5
            F[l] = 1.0 if on and dry else 0.0
            F[L + l] = float(kw)
            F[2 * L + l] = 1.0 if on and tick and _has_sensors(P) else 0.0
            F[3 * L + l] = 1.0 if on and tick and _has_motor_noise(P) else 0.0
            F[4 * L + l] = float(k)
            any_w = any_w or F[l] > 0.5
            any_s = any_s or F[2 * L + l] > 0.5
            any_m = any_m or F[3 * L + l] > 0.5
        # the samples of every lane, drawn branch-free (vectorised), kept where due
        if any_w:
            for l in range(L):
                _draw_dryden(lane_column(Pl, l, lanes), int(F[L + l]),
                             lane_column(TZ, l, lanes))
            _keep(NZ, TZ, F[0:L], NZ_DRY, NZ_DRY + 3, lanes)
        if any_s:  # pair by pair across the lanes (draw_sensor_pair says why)
            for j in range(NPLANT // 2):
                for l in range(L):
                    _draw_sensor_pair(lane_column(Pl, l, lanes), int(F[4 * L + l]), j,
                                      lane_column(TZ, l, lanes))
            for l in range(L):
                _attitude_error_trig(lane_column(TZ, l, lanes))
            _keep(NZ, TZ, F[2 * L:3 * L], NZ_SENS, NZ_MOT, lanes)
        if any_m:
            for l in range(L):
                _draw_motors(lane_column(Pl, l, lanes), int(F[4 * L + l]),
                             lane_column(TZ, l, lanes))
            _keep(NZ, TZ, F[3 * L:4 * L], NZ_MOT, NZ_MOT + 4, lanes)
    return impl


@lane_kernel(inline="always")
def _keep(NZ, TZ, due, j0, j1, lanes) -> None:
    """Rows j0 … j1 − 1 of NZ from TZ in the lanes where ``due``."""
    L = lane_count(lanes)
    for j in range(j0, j1):
        for l in range(L):
            NZ[j * L + l] = TZ[j * L + l] if due[l] > 0.5 else NZ[j * L + l]


@lane_kernel
def lane_noise(i, Pl, NZ, TZ, F, noisy, active, flown, lanes) -> None:
    """The lanes' random inputs whose hold interval starts at step i into NZ, as
    :func:`~quadtrack.model.noise_inputs.refresh_noise` fills a run's: the due flags and
    sample indices lane by lane, then each input's samples for every lane in one loop the
    compiler vectorises (the lane variants' logarithm and cosine are branch-free; a lane
    not due keeps its sample). TZ (NNZ·L) and F (5·L) are scratch."""
    noise_block(flown, i, Pl, NZ, TZ, F, noisy, active, lanes)


@lane_kernel(inline="always")
def _integrated(live, rows, lanes):
    """The two ranges of a flat state buffer's entries that the RK4 sums touch: rows
    [0, live) (plant and the controller slots in use) and [NX, rows) (model states). The
    slots in between are the controller's unused ones (``n_states``): their derivative is
    zero (:func:`~quadtrack.controllers.registry.store_states`), so they stay 0 as in the
    scalar engine, without 37 % of a paper group's RK4 sums and copies."""
    L = lane_count(lanes)
    return row_count(live) * L, NX * L, row_count(rows) * L


@lane_kernel
def _axpy(X, K, a, out, live, rows, lanes) -> None:
    a0, b0, b1 = _integrated(live, rows, lanes)
    for i in range(a0):
        out[i] = X[i] + a * K[i]
    for i in range(b0, b1):
        out[i] = X[i] + a * K[i]


@lane_kernel
def _rk4_sum(X, K0, K1, K2, K3, h, out, live, rows, lanes) -> None:
    a0, b0, b1 = _integrated(live, rows, lanes)
    for i in range(a0):  # as fixed_step.rk4_step writes it
        out[i] = X[i] + h / 6.0 * (K0[i] + 2.0 * K1[i] + 2.0 * K2[i] + K3[i])
    for i in range(b0, b1):
        out[i] = X[i] + h / 6.0 * (K0[i] + 2.0 * K1[i] + 2.0 * K2[i] + K3[i])


@lane_kernel
def lane_status(Xn, U, ref, LIMS, st_dom, st_cmd, rows, lanes) -> None:
    """Every lane's domain check of the step's end state Xn (reference ``ref`` at its time)
    and command check of its command U, as fixed_step.rk4_loop does them for one run
    (vectorised; the per-lane bookkeeping then only reads the codes). LIMS: the lanes'
    limits, flat (5·L)."""
    for l in range(lane_count(lanes)):
        st_dom[l] = _domain_check(lane_column(Xn, l, lanes, rows), ref,
                                  lane_column(LIMS, l, lanes))
        st_cmd[l] = _command_check(lane_column(U, l, lanes))


@kernel(_nrt=False)
def lane_loop(X, nsteps, dt, log_every, plant_model, Pl, Cl, O, ref_kind, RP, LIMS, t_final,
              settle_tol, wlo, whi, Wk, SI, acc, S, reason, t_end, active, noisy, measured,
              rows, live, law, flown, lanes, kind, full) -> None:
    """One group's runs from t = 0 to the end (step ``nsteps``) in lockstep.

    X (n·L) the lanes' initial states, flat; Pl, Cl, LIMS the lanes' P, C and limits, flat;
    O, RP, the reference, the time grid, law and models the group's; t_final, settle_tol,
    wlo, whi (L,) per lane; Wk the workspace (:func:`workspace_size`), SI (2 L,) int64
    scratch. Writes
    reason, t_end (L,), acc (L, 4, NACC) and S (L, NSTAT) (initialised by the caller), and
    ``active`` (L,): 1 for a lane to run, 0 for a padding lane (its outputs are untouched).
    ``noisy`` (L,): 1 for a lane with random inputs (its samples are drawn when
    rk4_loop draws them, :func:`lane_noise`); ``measured``: the group's controllers read a
    sensor model. ``rows``, ``live``: the state's length and its rows the RK4 sums
    integrate (:func:`_integrated`), :class:`~.lane_jit.LaneRows`. ``lanes``: L
    (:class:`~.lane_jit.Lanes`). ``kind``: each stage's first
    pass (:func:`stage_passes`); after an unsaturated pass in which a lane needed the
    desaturation, the stage is evaluated again as ``full``.
    """
    L = lane_count(lanes)
    nL = X.shape[0]
    n = nL // L
    sL = nL + _PAD  # buffer starts not 4 KiB apart (loads would wait on unrelated stores)
    Xn, Xs = Wk[0:nL], Wk[sL:sL + nL]
    K0, K1 = Wk[2 * sL:2 * sL + nL], Wk[3 * sL:3 * sL + nL]
    K2, K3 = Wk[4 * sL:4 * sL + nL], Wk[5 * sL:5 * sL + nL]
    XM = Wk[6 * sL:6 * sL + nL]
    st_dom, st_cmd = SI[0:L], SI[L:2 * L]
    o = 7 * sL
    U, W, A = Wk[o:o + 4 * L], Wk[o + 4 * L:o + 8 * L], Wk[o + 8 * L:o + 12 * L]
    U2, W2, A2 = Wk[o + 12 * L:o + 16 * L], Wk[o + 16 * L:o + 20 * L], Wk[o + 20 * L:o + 24 * L]
    o += 24 * L
    xl, ul, wl = Wk[o:o + n], Wk[o + n:o + n + 4], Wk[o + n + 4:o + n + 8]
    NZ = Wk[o + n + 8:o + n + 8 + NNZ * L]  # the lanes' noise samples (zeros without)
    o += n + 8 + NNZ * L
    TZ, F = Wk[o:o + NNZ * L], Wk[o + NNZ * L:o + (NNZ + 5) * L]  # lane_noise's scratch
    o += (NNZ + 5) * L
    ref = Wk[o:o + 20].reshape((4, 5))
    ref_h = Wk[o + 20:o + 40].reshape((4, 5))
    ref_n = Wk[o + 40:o + 60].reshape((4, 5))
    reference_eval_call(ref_kind, RP, 0.0, ref)
    for j in range(nL):  # the rows the RK4 sums do not write, equal in both buffers
        Xn[j] = X[j]
    left = 0
    any_noisy = False
    for l in range(L):
        any_noisy = any_noisy or (noisy[l] > 0.5 and active[l] > 0.5)
        if active[l] > 0.5:
            reason[l] = _domain_check(lane_column(X, l, lanes, rows), ref,
                                      lane_column(LIMS, l, lanes))
            left += 1
    h = dt
    i = 0
    full_until = 0  # steps before it: each stage in the second pass alone
    hold = 1  # steps of it after the next step that needs the desaturation
    while left > 0:
        t = i * dt
        t_next = (i + 1) * dt
        if any_noisy:  # the samples whose hold interval starts now
            lane_noise(i, Pl, NZ, TZ, F, noisy, active, flown, lanes)
        # ref: the reference at t, the previous step's ref_n (at (i + 1)·dt: the same
        # product, so the same numbers) or, at step 0, evaluated before the loop
        two = pass_code(kind) == PASS_UNSATURATED  # this step: unsaturated pass first
        bad = False
        if two and i < full_until:  # a lane needed the desaturation a few steps ago
            two = False
            lane_stage(t, X, K0, U, W, A, XM, NZ, measured, ref, Pl, Cl, O, plant_model, rows,
                       law, flown, lanes, full, active)
        else:
            bad = lane_stage(t, X, K0, U, W, A, XM, NZ, measured, ref, Pl, Cl, O, plant_model,
                             rows, law, flown, lanes, kind, active)
        tried = two
        if two and bad:
            two = False
            lane_stage(t, X, K0, U, W, A, XM, NZ, measured, ref, Pl, Cl, O, plant_model, rows,
                       law, flown, lanes, full, active)
        _axpy(X, K0, 0.5 * h, Xs, live, rows, lanes)
        reference_eval_call(ref_kind, RP, t + 0.5 * h, ref_h)
        for k in range(3):  # the later stages: at t + h/2 (twice), then at t + h
            tk, rk = (t + 0.5 * h, ref_h) if k < 2 else (t_next, ref_n)
            if k == 2:
                reference_eval_call(ref_kind, RP, t_next, ref_n)
            Kk = K1 if k == 0 else (K2 if k == 1 else K3)
            bad = False
            if two:
                bad = lane_stage(tk, Xs, Kk, U2, W2, A2, XM, NZ, measured, rk, Pl, Cl, O,
                                 plant_model, rows, law, flown, lanes, kind, active)
            if not two or bad:
                two = False
                lane_stage(tk, Xs, Kk, U2, W2, A2, XM, NZ, measured, rk, Pl, Cl, O,
                           plant_model, rows, law, flown, lanes, full, active)
            if k < 2:
                _axpy(X, Kk, 0.5 * h if k == 0 else h, Xs, live, rows, lanes)
        if tried:  # the unsaturated pass was tried this step
            if two:
                hold = 1
            else:  # and a lane needed the desaturation: the second pass alone for a while
                full_until = i + 1 + hold
                hold = min(2 * hold, FULL_HOLD)
        _rk4_sum(X, K0, K1, K2, K3, h, Xn, live, rows, lanes)
        lane_status(Xn, U, ref_n, LIMS, st_dom, st_cmd, rows, lanes)
        # the bookkeeping of fixed_step.rk4_loop, lane by lane
        for l in range(L):
            if active[l] < 0.5:
                continue
            final = reason[l] != STOP_NONE or i == nsteps
            log, done, reason[l] = step_outcome(i, log_every, final, reason[l], st_cmd[l],
                                                st_dom[l])
            if log:
                for j in range(n):
                    xl[j] = X[j * L + l]
                for j in range(4):
                    ul[j] = A[j * L + l]
                    wl[j] = W[j * L + l]
                    if pass_code(kind) != PASS_FULL:  # the squared passes' ω²
                        wl[j] = signed_speed(wl[j])
                record_sample(acc[l], S[l], t, xl, ref, ul, wl, t_final[l], settle_tol[l],
                              wlo[l], whi[l])
            if done:
                t_end[l] = t
                active[l] = 0.0
                left -= 1
        # the step's end state becomes the state in every lane, by swapping the buffers: a
        # stopped run's lane flies on unobserved (its status, end time and metrics are
        # kept; lane_stage's NaN test ignores it), which costs less than keeping it (a masked copy
        # LLVM left scalar, 8 % of a paper lane batch)
        X, Xn = Xn, X
        ref, ref_n = ref_n, ref
        i += 1


_PAD = 72  # doubles between the workspace's state-sized buffers
#: The most steps a group evaluates in the desaturating pass alone after a step in which a
#: lane needed it: the hold doubles from 1 with every such step in a row (a group whose
#: rotors saturate for a while pays one pass a stage, not two) and is 1 again after a step
#: without (a sporadic saturation costs its stages twice, no more); measured in
#: benchmarks/README.md, "The unsaturated pass".
FULL_HOLD = 64


def workspace_size(n: int, L: int) -> int:
    """Doubles of a group's workspace for a state of n entries and L lanes (see
    :func:`lane_loop`)."""
    return 7 * (n * L + _PAD) + 24 * L + n + 8 + (2 * NNZ + 5) * L + 60


@kernel(parallel=True)
def lanes_kernel(X, nsteps, dt, log_every, plant_model, Pl, Cl, O, ref_kind, RP, LIMS,
                 t_final, settle_tol, wlo, whi, Wk, SI, acc, S, reason, t_end, active, noisy,
                 measured, rows, live, law, flown, lanes, kind, full) -> None:
    """The groups of a batch in parallel (``prange`` over groups). Per group g (rows of the
    inputs): X[g], Pl[g], Cl[g], LIMS[g] … as in :func:`lane_loop`; every group shares
    law, models and options O (a :class:`~.lane_jit.LaneOptions`: one kernel per option
    set), and each has its own reference and time grid (rows of RP …)."""
    for g in prange(X.shape[0]):
        lane_loop(X[g], nsteps[g], dt[g], log_every[g], plant_model[g], Pl[g], Cl[g], O,
                  ref_kind[g], RP[g], LIMS[g], t_final[g], settle_tol[g], wlo[g], whi[g],
                  Wk[g], SI[g], acc[g], S[g], reason[g], t_end[g], active[g], noisy[g],
                  measured[g] > 0.5, rows, live, law, flown, lanes, kind, full)


def lane_eligible(s) -> bool:
    """True if the lane engine runs scenario ``s``: the compiled RK4 engine, continuous
    control (no zero-order hold), a compiled law."""
    return s.engine == "rk4" and s.hold_steps == 0 and \
        not getattr(s.controller, "calls_python", False)


def group_key(arrs: dict[str, np.ndarray], k: int) -> tuple:
    """What the runs of one lane group share (law and models are grouped by the caller)."""
    return (int(arrs["nsteps"][k]), float(arrs["dt"][k]), int(arrs["log_every"][k]),
            int(arrs["plant_model"][k]), int(arrs["ref_kind"][k]), arrs["O"][k].tobytes(),
            arrs["RP"][k].tobytes(), bool(arrs["P"][k, P_SENS] > 0.5))


def _flat(rows: np.ndarray) -> np.ndarray:
    """(L, m) rows of L lanes → the flat struct-of-arrays column buffer (m·L,)."""
    return np.ascontiguousarray(rows.T).ravel()


def option_sets(arrs: dict[str, np.ndarray]) -> list[np.ndarray]:
    """The packed runs' indices by option set (rows of O), in order of first appearance:
    each set is flown by a lane kernel of its own (:class:`~.lane_jit.LaneOptions`)."""
    sets: dict[bytes, list[int]] = {}
    for k in range(arrs["O"].shape[0]):
        sets.setdefault(arrs["O"][k].tobytes(), []).append(k)
    return [np.array(v) for v in sets.values()]


def _subset(arrs: dict[str, np.ndarray], idx: np.ndarray) -> dict[str, np.ndarray]:
    return {k: v[idx] for k, v in arrs.items()}


def lane_flown(arrs: dict[str, np.ndarray]) -> Flown:
    """The models the lane kernels of these packed runs compile: their union, with the
    per-run flags as constants where all runs share them (:meth:`Flown.exact_of`)."""
    return Flown.exact_of(arrs["P"])


def _kernel_args(arrs: dict[str, np.ndarray], law, flown: Flown
                 ) -> tuple[tuple, tuple[np.ndarray, ...], list[list[int]]]:
    """(the arguments of :func:`lanes_kernel`, the outputs among them: reason, t_end, acc,
    stats, the runs of each group) for packed runs of one option set; ``flown``: the
    whole batch's :func:`lane_flown` (these runs may be a part of it)."""
    N, n = arrs["X0"].shape
    L = lanes_for(flown)
    if N and np.any(arrs["O"] != arrs["O"][0]):
        raise ValueError("lane kernel arguments: the runs must share one option set")
    groups: dict[tuple, list[int]] = {}
    for k in range(N):
        groups.setdefault(group_key(arrs, k), []).append(k)
    lanes = []  # (group member indices, padded to L)
    for members in groups.values():
        for a in range(0, len(members), L):
            lanes.append(members[a:a + L])
    G = len(lanes)
    X = np.empty((G, n * L))
    Pl = np.empty((G, arrs["P"].shape[1] * L))
    Cl = np.empty((G, arrs["C"].shape[1] * L))
    LIMS = np.empty((G, 5 * L))
    t_final, settle_tol = np.empty((G, L)), np.empty((G, L))
    wlo, whi, active = np.empty((G, L)), np.empty((G, L)), np.zeros((G, L))
    noisy, measured = np.zeros((G, L)), np.zeros(G)
    first = np.array([m[0] for m in lanes])
    # rows integrated: the plant's, the controller slots any of these runs uses
    live = IXC + (int(arrs["n_states"].max()) if N else 0)
    for g, m in enumerate(lanes):
        idx = np.array(m + [m[0]] * (L - len(m)))
        X[g] = _flat(arrs["X0"][idx])
        Pl[g] = _flat(arrs["P"][idx])
        Cl[g] = _flat(arrs["C"][idx])
        LIMS[g] = _flat(arrs["limits"][idx])
        t_final[g] = arrs["t_final"][idx]
        settle_tol[g] = arrs["settle_tol"][idx]
        P = arrs["P"][idx]
        wlo[g], whi[g] = np.array([_speed_limits(p) for p in P]).T
        active[g, :len(m)] = 1.0
        noisy[g] = [float(noise_sources(p)) for p in P]
        measured[g] = float(P[0, P_SENS] > 0.5)
    acc = np.zeros((G, L, 4, NACC))
    S = np.tile(new_stats(), (G, L, 1))
    reason = np.zeros((G, L), dtype=np.int64)
    t_end = np.zeros((G, L))
    Wk = np.zeros((G, workspace_size(n, L)))
    SI = np.zeros((G, 2 * L), dtype=np.int64)
    args = (X, arrs["nsteps"][first], arrs["dt"][first], arrs["log_every"][first],
            arrs["plant_model"][first], Pl, Cl, LaneOptions(arrs["O"][0]), arrs["ref_kind"][first],
            arrs["RP"][first], LIMS, t_final, settle_tol, wlo, whi, Wk, SI, acc, S, reason,
            t_end, active, noisy, measured, LaneRows(n), LaneRows(live), law, flown, Lanes(L),
            *stage_passes(flown))
    return args, (reason, t_end, acc, S), lanes


def run_lane_groups(arrs: dict[str, np.ndarray], law, flown: Flown | None = None
                    ) -> tuple[np.ndarray, ...]:
    """(reason, t_end, acc, stats) of the packed runs (:func:`quadtrack.engines.batch.pack`)
    of one law and one set of models, every run :func:`lane_eligible`: grouped by
    :func:`group_key`, padded to whole groups (the padding lanes copy a run and are not
    reported); the groups of an option set in parallel, one option set after the other.
    ``flown``: the kernels' models (default :func:`lane_flown` of these runs)."""
    N = arrs["X0"].shape[0]
    flown = lane_flown(arrs) if flown is None else flown
    out_reason = np.empty(N, dtype=np.int64)
    out_t = np.empty(N)
    out_acc = np.empty((N, 4, NACC))
    out_S = np.empty((N, NSTAT))
    for idx in option_sets(arrs):
        args, (reason, t_end, acc, S), lanes = _kernel_args(_subset(arrs, idx), law, flown)
        lanes_kernel(*args)
        for g, m in enumerate(lanes):
            k, runs = len(m), idx[m]
            out_reason[runs], out_t[runs] = reason[g, :k], t_end[g, :k]
            out_acc[runs], out_S[runs] = acc[g, :k], S[g, :k]
    return out_reason, out_t, out_acc, out_S


_UNSUPPORTED: set[tuple[str, str]] = set()


def probe_run(arrs: dict[str, np.ndarray], runs: Sequence[int] | np.ndarray = (0,)
              ) -> dict[str, np.ndarray]:
    """Some of these packed runs (``runs``, default the first) alone, with zero steps:
    running them compiles (or loads) the kernel the runs need and simulates nothing."""
    one = {k: v[list(runs)].copy() for k, v in arrs.items()}
    one["nsteps"][:] = 0
    return one


def lanes_probe(arrs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """:func:`probe_run` for the lane engine: the first run of each option set (a lane
    kernel is compiled per option set)."""
    return probe_run(arrs, [int(idx[0]) for idx in option_sets(arrs)])


def uncompiled_option_sets(arrs: dict[str, np.ndarray], law) -> int:
    """How many of these packed runs' option sets have no lane kernel (for their law and
    models) compiled in this process or in numba's disk cache: running them on lanes would
    compile that many kernels. Reads numba's dispatcher cache (internal API): every set
    counts as uncompiled where it cannot tell."""
    sets = option_sets(arrs)
    flown = lane_flown(arrs)
    missing = 0
    for idx in sets:
        args, _, _ = _kernel_args(probe_run(arrs, idx[:1]), law, flown)
        try:
            sig = tuple(lanes_kernel.typeof_pyval(a) for a in args)
            if sig in lanes_kernel.overloads or \
                    lanes_kernel._cache.load_overload(sig, lanes_kernel.targetctx) is not None:
                continue
        except Exception:  # another numba: do not guess
            return len(sets)
        missing += 1
    return missing


def lanes_compiled(arrs: dict[str, np.ndarray], law) -> bool:
    """True if the lane kernels for these packed runs' law, models and option sets are all
    compiled in this process or in numba's disk cache (so running them on lanes costs no
    compilation)."""
    return uncompiled_option_sets(arrs, law) == 0


def lanes_supported(law, flown_key: str, arrs: dict[str, np.ndarray]) -> bool:
    """Compile (or load) the lane kernels for ``law``, these models and option sets with
    zero-step groups; False (with a warning, once) if the law cannot be compiled for lanes
    (the scalar batch kernel then runs it: same numbers, slower)."""
    key = (law.key, flown_key)
    if key in _UNSUPPORTED:
        return False
    try:
        run_lane_groups(lanes_probe(arrs), law, lane_flown(arrs))
    except Exception as exc:  # a numba typing or lowering error: the law's code
        from numba.core.errors import NumbaError

        if not isinstance(exc, NumbaError):
            raise
        _UNSUPPORTED.add(key)
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        warnings.warn(f"law {law.key!r}: not compiled for the lane engine ({first}); its "
                      "runs use the scalar batch kernel (same results, slower)",
                      RuntimeWarning, stacklevel=3)
        return False
    return True
