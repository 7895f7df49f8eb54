"""Adaptive reference engine: scipy's solve_ivp (DOP853 by default) on the same
compiled closed-loop functions as the fast engine. Slower; used to check it."""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from ..closedloop import closed_loop_eval, domain_status, held_loop_eval
from ..layout import IPHI, ITHETA, NX, STATUS_NONFINITE, STATUS_OK, STATUS_TILT


class _Loop:
    """Buffers and parameters for repeated closed-loop evaluations from Python."""

    def __init__(self, plant_model, P, C, O, ref_kind, RP):
        self.args = (plant_model, P, C, O, ref_kind, RP)
        self.ref = np.empty((4, 5))
        self.u_cmd, self.omega, self.u_act = np.empty(4), np.empty(4), np.empty(4)

    def rhs(self, t: float, x: np.ndarray) -> np.ndarray:
        dx = np.empty(NX)
        pm, P, C, O, rk, RP = self.args
        closed_loop_eval(t, x, pm, P, C, O, rk, RP, self.ref, self.u_cmd, self.omega, self.u_act,
                         dx)
        return dx

    def sample(self, t: float, x: np.ndarray):
        """(ref, u_cmd, omega, u_act) of the controller at (t, x), copied."""
        self.rhs(t, x)
        return self.ref.copy(), self.u_cmd.copy(), self.omega.copy(), self.u_act.copy()


def _tilt_event(limit: float):
    def event(t, x):
        return min(limit[0] - abs(x[IPHI]), limit[1] - abs(x[ITHETA]))

    event.terminal = True
    event.direction = -1
    return event


def adaptive_run(x0, t_final, t_log, hold_period, loop: _Loop, tilt_limit, rtol, atol,
                 method="DOP853"):
    """Integrate with solve_ivp; returns (t, x, wrench, wrench_cmd, omega, status, t_end).

    hold_period = 0: continuous control; > 0: zero-order hold, one solve_ivp per period.
    """
    status = domain_status(x0, tilt_limit)
    if status != STATUS_OK:
        _, uc, om, ua = loop.sample(0.0, x0)
        return (np.array([0.0]), x0[None, :].copy(), ua[None], uc[None], om[None], status, 0.0)
    ev = _tilt_event(tilt_limit)
    if hold_period == 0.0:
        with np.errstate(all="ignore"):
            sol = solve_ivp(loop.rhs, (0.0, t_final), x0, method=method, t_eval=t_log,
                            rtol=rtol, atol=atol, events=ev)
        ts, xs = sol.t, sol.y.T
        t_end = t_final
        if sol.status == 1 and len(sol.t_events[0]):
            status, t_end = STATUS_TILT, float(sol.t_events[0][0])
            ts = np.append(ts, t_end)
            xs = np.vstack([xs, sol.y_events[0][0]])
        elif sol.status != 0 or not np.all(np.isfinite(xs)):
            status = STATUS_NONFINITE
            good = np.all(np.isfinite(xs), axis=1)
            ts, xs = ts[good], xs[good]
            t_end = float(ts[-1]) if ts.size else 0.0
        samples = [loop.sample(t, x) for t, x in zip(ts, xs, strict=True)]
        U = np.array([s[3] for s in samples])
        UC = np.array([s[1] for s in samples])
        W = np.array([s[2] for s in samples])
        return ts, xs, U, UC, W, status, t_end
    return _adaptive_zoh(x0, t_final, t_log, hold_period, loop, tilt_limit, rtol, atol, method, ev)


def _adaptive_zoh(x0, t_final, t_log, period, loop, tilt_limit, rtol, atol, method, ev):
    pm, P, C, O, _, _ = loop.args
    nper = round(t_final / period)
    x = x0.copy()
    out_t, out_x, out_u, out_uc, out_w = [], [], [], [], []
    status, t_end = STATUS_OK, t_final
    li = 0
    for k in range(nper):
        t0 = k * period
        ref, uc, om, ua = loop.sample(t0, x)
        x_tick = x.copy()

        def rhs(t, xx, x_tick=x_tick, ref=ref, uc=uc, ua=ua):
            dx = np.empty(NX)
            held_loop_eval(xx, x_tick, ref, uc, ua, pm, P, C, O, dx)
            return dx

        t1 = min(t0 + period, t_final)
        # logged times in [t0, t1)
        j = li
        while j < len(t_log) and t_log[j] < t1 - 1e-12:
            j += 1
        t_eval = np.append(t_log[li:j], t1)
        with np.errstate(all="ignore"):
            sol = solve_ivp(rhs, (t0, t1), x, method=method, t_eval=t_eval, rtol=rtol,
                            atol=atol, events=ev)
        ys = sol.y.T
        m = j - li
        if sol.status == 1 and len(sol.t_events[0]):
            keep = sol.t[:-1] < sol.t_events[0][0] if sol.t.size else np.array([], bool)
            ts_k = np.append(sol.t[: keep.sum()], sol.t_events[0][0])
            ys_k = np.vstack([ys[: keep.sum()], sol.y_events[0][0]])
            status, t_end = STATUS_TILT, float(sol.t_events[0][0])
        elif sol.status != 0 or not np.all(np.isfinite(ys)):
            good = np.all(np.isfinite(ys), axis=1)
            ts_k, ys_k = sol.t[good][:m], ys[good][:m]
            status = STATUS_NONFINITE
            t_end = float(ts_k[-1]) if ts_k.size else t0
        else:
            ts_k, ys_k = sol.t[:m], ys[:m]
        for tt, yy in zip(ts_k, ys_k, strict=True):
            out_t.append(tt)
            out_x.append(yy)
            out_u.append(ua)
            out_uc.append(uc)
            out_w.append(om)
        li = j
        if status != STATUS_OK:
            break
        x = ys[-1].copy()
        st = domain_status(x, tilt_limit)
        if st != STATUS_OK:
            status, t_end = st, t1
            break
    if status == STATUS_OK:
        ref, uc, om, ua = loop.sample(t_final, x)
        out_t.append(t_final)
        out_x.append(x)
        out_u.append(out_u[-1] if out_u else ua)
        out_uc.append(out_uc[-1] if out_uc else uc)
        out_w.append(out_w[-1] if out_w else om)
    return (np.array(out_t), np.array(out_x), np.array(out_u), np.array(out_uc),
            np.array(out_w), status, t_end)
