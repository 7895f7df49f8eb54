"""Adaptive reference engine: scipy's DOP853 on the same compiled closed-loop functions as
the fast engine. Slower; used to check it.

The solver is stepped here (``scipy.integrate.DOP853``, as ``solve_ivp`` would), so the run
keeps control between steps: the same domain checks as the fixed-step engine (tilt,
position error, speed: the crossing time is found on the dense output), a non-finite
derivative or command stops the run at the last good state instead of shrinking the step
forever, a work budget (:data:`MAX_EVALS` right-hand-side evaluations) turns a run that
cannot make progress into ``solver_failed``, and Ctrl-C stops it with ``interrupted``.
Each stop keeps the data up to there.

The run is integrated piece by piece where its inputs jump: at every control tick under
zero-order hold, and at every boundary of a hold interval of a random input (turbulence
forcing, sensor and motor noise), whose samples are refreshed there exactly as the
fixed-step engine refreshes them (:func:`quadtrack.model.noise_inputs.refresh_noise`), so
both engines integrate the same equations with the same noise.
"""

from __future__ import annotations

import math

import numpy as np

from .. import _interrupt
from ..closedloop import (
    MEASURE_GIVEN,
    MEASURE_NOISY,
    MEASURE_TRUTH,
    MODE_FRESH,
    MODE_HELD,
    command_check,
    domain_check,
    loop_call,
    measurement,
)
from ..layout import (
    IPHI,
    ITHETA,
    IVX,
    IX,
    LIM_PITCH,
    LIM_POSITION,
    LIM_ROLL,
    LIM_SPEED,
    NNZ,
    NPLANT,
    P_SENS,
    P_WIND,
    STOP_COMMAND_NONFINITE,
    STOP_INTERRUPT,
    STOP_NONE,
    STOP_PITCH,
    STOP_POSITION,
    STOP_ROLL,
    STOP_SOLVER,
    STOP_SPEED,
    STOP_STATE_NONFINITE,
)
from ..model.flown import Flown
from ..model.noise_inputs import noise_sources, refresh_noise
from ..model.sensors import S_DELAY
from ..model.wind import D_ON
from ..references import reference_eval_call

#: Right-hand-side evaluations after which a run is given up as ``solver_failed``.
MAX_EVALS = 10_000_000


class _Stop(Exception):
    """Raised inside the right-hand side to end the integration with a stop reason."""

    def __init__(self, reason: int) -> None:
        super().__init__(reason)
        self.reason = reason


class _Loop:
    """Buffers, parameters, the noise buffer and the evaluation count for closed-loop
    evaluations from Python."""

    def __init__(self, plant_model, P, C, O, ref_kind, RP, law, n: int, held: bool):
        self.args = (plant_model, P, C, O, ref_kind, RP)
        self.law = law
        self.n = n
        self.ref = np.empty((4, 5))
        self.u_cmd, self.omega, self.u_act = np.empty(4), np.empty(4), np.empty(4)
        self.xm = np.empty(n)
        self.nz = np.zeros(NNZ)
        # the optional models flown and the zero-order hold (compile-time switches)
        self.flown = Flown.of(self.args[1], held=held)
        self.evals = 0

    def set_noise(self, i: int) -> None:
        """The random inputs of step i (t = i·dt), as the fixed-step engine has them there."""
        refresh_noise(i, True, self.args[1], self.nz)

    def _count(self) -> None:
        self.evals += 1
        if self.evals > MAX_EVALS:
            raise _Stop(STOP_SOLVER)

    def _fresh(self, t: float, x: np.ndarray, dx: np.ndarray) -> None:
        pm, P, C, O, rk, RP = self.args
        measured = bool(P[P_SENS] > 0.5)
        loop_call(MODE_FRESH, float(t), x, self.xm, measured,
                  MEASURE_NOISY if measured else MEASURE_TRUTH, x, True, rk, RP,
                  self.ref, pm, P, C, O, self.nz, self.u_cmd, self.omega, self.u_act, dx,
                  self.law, self.flown)

    def rhs(self, t: float, x: np.ndarray) -> np.ndarray:
        """ẋ of the closed loop (continuous control); stops on a non-finite ẋ or command."""
        self._count()
        dx = np.empty(self.n)
        self._fresh(t, x, dx)
        if command_check(self.u_cmd) != STOP_NONE:
            raise _Stop(STOP_COMMAND_NONFINITE)
        if not np.all(np.isfinite(dx)):
            raise _Stop(STOP_STATE_NONFINITE)
        return dx

    def held_eval(self, t, x, x_tick, ref, uc, ua, om):
        """(ẋ, u_act, omega) under zero-order hold (copies: motors change u_act and omega)."""
        dx = np.empty(self.n)
        pm, P, C, O, rk, RP = self.args
        ua, om = ua.copy(), om.copy()
        loop_call(MODE_HELD, float(t), x, x_tick, False, MEASURE_TRUTH, x_tick, False, rk, RP,
                  ref, pm, P, C, O, self.nz, uc, om, ua, dx, self.law, self.flown)
        return dx, ua, om

    def held_rhs(self, x_tick, ref, uc, ua, om):
        """ẋ under zero-order hold with the measurement, reference and command of the tick."""

        def rhs(t, xx):
            self._count()
            dx = self.held_eval(t, xx, x_tick, ref, uc, ua, om)[0]
            if not np.all(np.isfinite(dx)):
                raise _Stop(STOP_STATE_NONFINITE)
            return dx

        return rhs

    def reference(self, t: float) -> np.ndarray:
        out = np.empty((4, 5))
        reference_eval_call(self.args[4], self.args[5], t, out)
        return out

    def sample(self, t: float, x: np.ndarray):
        """(ref, u_cmd, omega, u_act) of the controller at (t, x), copied (no checks)."""
        self._fresh(t, x, np.empty(self.n))
        return self.ref.copy(), self.u_cmd.copy(), self.omega.copy(), self.u_act.copy()


def _margin(reason: int, loop: _Loop, limits, t: float, x: np.ndarray) -> float:
    """Distance to the bound that ``reason`` names (> 0 inside, 0 on it)."""
    if reason == STOP_ROLL:
        return limits[LIM_ROLL] - abs(x[IPHI])
    if reason == STOP_PITCH:
        return limits[LIM_PITCH] - abs(x[ITHETA])
    if reason == STOP_POSITION:
        ref = loop.reference(t)
        return limits[LIM_POSITION] - math.dist(x[IX:IX + 3], ref[:3, 0])
    if reason == STOP_SPEED:
        return limits[LIM_SPEED] - math.hypot(*x[IVX:IVX + 3])
    raise ValueError(reason)


def _integrate(fun, t0: float, y0: np.ndarray, t1: float, t_eval: np.ndarray, loop: _Loop,
               limits, rtol: float, atol: float):
    """Step DOP853 from (t0, y0) to t1; returns (times, states, reason, t_stop, message) with
    the states at the ``t_eval`` times reached and, for a stop, the state where it happened."""
    # imported here: scipy.integrate is 40 % of importing quadtrack (0.27 of 0.70 s), and
    # only an adaptive run needs it
    from scipy.integrate import DOP853
    from scipy.optimize import brentq

    ts: list[float] = []
    ys: list[np.ndarray] = []
    k = 0
    try:
        solver = DOP853(fun, t0, y0, t1, rtol=rtol, atol=atol)
    except _Stop as stop:
        return ts, ys, stop.reason, t0, ""
    while solver.status == "running":
        if _interrupt.requested():
            return ts, ys, STOP_INTERRUPT, solver.t, ""
        t_old, y_old = solver.t, solver.y.copy()
        try:
            msg = solver.step()
        except _Stop as stop:  # a non-finite trial point or the budget: end at the last state
            if stop.reason == STOP_SOLVER:
                return ts, ys, STOP_SOLVER, t_old, (
                    f"more than {MAX_EVALS:.0e} right-hand-side evaluations before "
                    f"t = {t1:g} s (stiff or diverging)")
            return ts, ys, stop.reason, t_old, ""
        if solver.status == "failed":
            return ts, ys, STOP_SOLVER, t_old, str(msg)
        t_new = solver.t
        dense = solver.dense_output()
        reason = domain_check(solver.y, loop.reference(t_new), limits)
        t_cut = t_new
        if reason == STOP_STATE_NONFINITE:
            return ts, ys, reason, t_old, ""
        if reason != STOP_NONE:
            g = _margin(reason, loop, limits, t_old, y_old)
            t_cut = t_new if g <= 0 else brentq(
                lambda tt, r=reason, d=dense: _margin(r, loop, limits, tt, d(tt)), t_old,
                t_new, xtol=1e-12)
        while k < len(t_eval) and t_eval[k] <= t_cut:
            ts.append(float(t_eval[k]))
            ys.append(dense(t_eval[k]) if t_eval[k] != t_new else solver.y.copy())
            k += 1
        if reason != STOP_NONE:
            if not ts or ts[-1] < t_cut:
                ts.append(float(t_cut))
                ys.append(dense(t_cut))
            return ts, ys, reason, t_cut, ""
    return ts, ys, STOP_NONE, t1, ""


def _pieces(nsteps: int, hold_steps: int, noise_steps: tuple[int, int], noisy: bool,
            dryden: bool) -> int:
    """Steps per piece: the input is smooth within a piece (one control period under ZOH,
    one hold interval of every random input)."""
    piece = nsteps
    if hold_steps:
        piece = hold_steps
    if noisy:
        wind, sens = noise_steps
        piece = math.gcd(piece, sens) if piece != nsteps else sens
        if dryden:
            piece = math.gcd(piece, wind)
    return max(1, piece)


def adaptive_run(x0, nsteps: int, dt: float, t_log, hold_steps: int, arrays, limits, rtol,
                 atol, noise_steps=(1, 1)):
    """Integrate with DOP853; returns (t, x, wrench, wrench_cmd, omega, reason, t_end, message).

    ``arrays`` = (plant_model, P, C, O, ref_kind, RP, law); hold_steps = 0: continuous control;
    > 0: zero-order hold over that many steps of dt. The run is integrated piecewise
    (module docstring)."""
    loop = _Loop(*arrays, x0.shape[0], hold_steps > 0)
    P = arrays[1]
    t_final = nsteps * dt
    noisy = noise_sources(P)
    if noisy:
        loop.set_noise(0)
    reason = domain_check(x0, loop.reference(0.0), limits)
    if reason != STOP_NONE or command_check(loop.sample(0.0, x0)[1]) != STOP_NONE:
        _, uc, om, ua = loop.sample(0.0, x0)
        if reason == STOP_NONE:
            reason = STOP_COMMAND_NONFINITE
        return (np.array([0.0]), x0[None, :].copy(), ua[None], uc[None], om[None], reason, 0.0,
                "")
    out: tuple[list, ...] = ([], [], [], [], [])
    dryden = P[P_WIND] > 0.5 and P[P_WIND + 1 + D_ON] > 0.5
    piece = _pieces(nsteps, hold_steps, noise_steps, noisy, dryden)
    msg = ""
    t_end = t_final
    try:
        with _interrupt.deferred():
            reason, t_end, msg = _run_pieces(loop, x0, nsteps, dt, t_log, hold_steps, piece,
                                             noisy, limits, rtol, atol, out)
    except KeyboardInterrupt:
        reason, msg = STOP_INTERRUPT, ""
    n = min(map(len, out))
    for lst in out:
        del lst[n:]
    out_t, out_x, out_u, out_uc, out_w = out
    if reason == STOP_INTERRUPT:  # as the fixed-step engine: the run ends at its last sample
        t_end = out_t[-1] if out_t else 0.0
    if not out_t:  # stopped before the first sample: log the initial state
        _, uc, om, ua = loop.sample(0.0, x0)
        out_t, out_x, out_u, out_uc, out_w = [0.0], [x0.copy()], [ua], [uc], [om]
    return (np.array(out_t), np.array(out_x), np.array(out_u), np.array(out_uc),
            np.array(out_w), reason, float(t_end), msg)


def _run_pieces(loop: _Loop, x0, nsteps, dt, t_log, hold_steps, piece, noisy, limits, rtol,
                atol, out):
    """Integrate piece by piece; append the logged samples to the lists in ``out``."""
    out_t, out_x, out_u, out_uc, out_w = out
    P = loop.args[1]
    t_final = nsteps * dt
    x = x0.copy()
    li = 0
    ring: list[np.ndarray] = []
    delay = int(P[P_SENS + 1 + S_DELAY]) if P[P_SENS] > 0.5 else 0
    held = None
    i = 0
    while i < nsteps:
        j_end = min(i + piece, nsteps)
        t0, t1 = i * dt, j_end * dt
        if noisy:
            loop.set_noise(i)
        if hold_steps and i % hold_steps == 0:  # a control tick: measure, command, hold
            x_tick = _tick_measurement(loop, x, i // hold_steps, delay, ring)
            ref_tick = loop.reference(t0)
            _, uc, om, ua = _sample_at(loop, t0, x, x_tick)
            if command_check(uc) != STOP_NONE:
                for lst, v in zip(out, (t0, x.copy(), ua, uc, om), strict=True):
                    lst.append(v)
                return STOP_COMMAND_NONFINITE, t0, ""
            held = (x_tick, ref_tick, uc, ua, om)
        fun = loop.rhs if not hold_steps else loop.held_rhs(*held)
        k = li
        last = j_end == nsteps
        while k < len(t_log) and (t_log[k] < t1 - 1e-12 * max(t1, 1.0) or last):
            k += 1
        t_eval = t_log[li:k] if last else np.append(t_log[li:k], t1)
        ts, ys, reason, t_stop, msg = _integrate(fun, t0, x, t1, t_eval, loop, limits, rtol,
                                                 atol)
        for t, y in zip(ts, ys, strict=True):
            if not last and reason == STOP_NONE and t >= t1:
                continue  # the piece's end state starts the next piece, not a logged sample
            ua, uc, om = _logged(loop, t, y, held)
            out_t.append(t)
            out_x.append(y)
            out_u.append(ua)
            out_uc.append(uc)
            out_w.append(om)
        li = k
        if reason != STOP_NONE:
            return reason, t_stop, msg
        x = ys[-1].copy()
        i = j_end
    return STOP_NONE, t_final, ""


def _tick_measurement(loop: _Loop, x, k: int, delay: int, ring: list) -> np.ndarray:
    """The measurement held at tick k (sensor errors, delay; see fixed_step.tick_measurement)."""
    P = loop.args[1]
    if P[P_SENS] <= 0.5:
        return x.copy()
    xm = np.empty_like(x)
    measurement(x, loop.nz, xm)
    ring.append(xm[:NPLANT].copy())
    if len(ring) > delay + 1:
        ring.pop(0)
    x_tick = x.copy()
    x_tick[:NPLANT] = ring[0]  # tick max(k − delay, 0): the ring holds the last delay + 1
    return x_tick


def _sample_at(loop: _Loop, t, x, x_tick):
    """(ref, u_cmd, omega, u_act) of the controller evaluated on the measurement x_tick at a
    tick, the plant at x."""
    pm, P, C, O, rk, RP = loop.args
    dx = np.empty(loop.n)
    ref = loop.reference(t)
    uc, om, ua = np.empty(4), np.empty(4), np.empty(4)
    loop_call(MODE_FRESH, float(t), x, x_tick, False,
              MEASURE_GIVEN if P[P_SENS] > 0.5 else MEASURE_TRUTH, x_tick, False, rk,
              RP, ref, pm, P, C, O, loop.nz, uc, om, ua, dx, loop.law, loop.flown)
    return ref, uc, om, ua


def _logged(loop: _Loop, t, y, held):
    """(u_act, u_cmd, omega) of a logged sample: the controller at (t, y) under continuous
    control, the held command (and the motor states' wrench) under zero-order hold."""
    if held is None:
        _, uc, om, ua = loop.sample(t, y)
        return ua, uc, om
    x_tick, ref_tick, uc, ua, om = held
    _, ua2, om2 = loop.held_eval(t, y, x_tick, ref_tick, uc, ua, om)
    return ua2, uc.copy(), om2
