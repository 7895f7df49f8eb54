"""Tracking-error metrics and run outcomes, computed by one compiled accumulator.

The engines stream every logged sample into :func:`record_sample` (the batch engine
keeps nothing else), and :func:`metrics` of a stored result runs the same function over
the stored series, so a batch of one reports exactly what a single run reports.

Definitions (over the logged samples, e = actual − desired, ψ error wrapped to (−π, π]):
RMS, peak |e|, and the largest |e| over the last quarter of the *requested* duration
(``last_quarter``) and over the last 10 s (``last_10s``); actuator and tilt peaks; the
settling time (the first logged time after which the position error, max over x, y, z,
stays within ``settle_tol`` to the end); the rotor-saturation time (time during which at
least one rotor sat at a speed limit).

**Outcome** of a run (:func:`outcome`): ``settled`` (completed, and the position error
stayed within ``settle_tol`` over the whole last quarter of the duration), ``unsettled``
(completed otherwise: it ran to the end without tracking), or the stop status
(``diverged``, ``tilt_limit``, ``non_finite``, ``interrupted``, ``solver_failed``).
"""

from __future__ import annotations

import math

import numpy as np

from .jit import interpreted, kernel
from .layout import IPHI, IPSI, ITHETA, IX, IY, IZ, STATUS_NAMES, STATUS_OK
from .model.rotations import wrap_angle

AXES = ("x", "y", "z", "psi")
# per-axis accumulator columns, acc (4, NACC)
A_SUMSQ, A_PEAK, A_LASTQ, A_LAST10, A_COUNT = 0, 1, 2, 3, 4
NACC = 5

# run statistics, S (NSTAT)
(S_THRUST_MAX, S_THRUST_MIN, S_L, S_M, S_N, S_TILT, S_SETTLE_T, S_PENDING, S_SAT_TIME,
 S_T_PREV, S_SAT_PREV) = range(11)
NSTAT = 11
#: Actuator/attitude peaks, the first entries of S (tilt in rad there, in deg in the tables).
PEAK_NAMES = ("thrust_max", "thrust_min", "L_abs_max", "M_abs_max", "N_abs_max",
              "tilt_abs_max_deg")
NPEAK = len(PEAK_NAMES)
#: Rotor speed within this of a limit counts as saturated [rad/s].
SAT_ATOL = 1e-9
#: A rotor at a lower limit ω_min >= 0 counts as saturated when ω² − ω_min² is below this
#: fraction of the sample's Σω²: the allocation trims ω² to the limit up to its round-off
#: (≈ 1e-16 Σω²), which the square root turns into ω ≈ 1e-7 rad/s at ω_min = 0, far above
#: SAT_ATOL (the flag flickered with the last bits of a run).
SAT_RTOL2 = 1e-12
OUTCOMES = ("settled", "unsettled", "diverged", "tilt_limit", "non_finite", "interrupted",
            "solver_failed")


def new_stats() -> np.ndarray:
    """An initialised statistics vector S (peaks at their identities, nothing settled), by
    :func:`init_stats` interpreted (a single run does not compile it; the batch kernel,
    which calls it per run, does)."""
    S = np.zeros(NSTAT)
    interpreted(init_stats)(S)
    return S


@kernel
def init_stats(S) -> None:
    """Initialise S in place (compiled: the batch kernel calls it per run)."""
    for k in range(NSTAT):
        S[k] = 0.0
    S[S_THRUST_MAX] = -np.inf
    S[S_THRUST_MIN] = np.inf
    S[S_SETTLE_T] = np.nan
    S[S_PENDING] = 1.0  # no good sample yet
    S[S_T_PREV] = np.nan


@kernel
def error_sample(x, ref):
    """(e_x, e_y, e_z, e_ψ) at one sample: position error [m], wrapped yaw error [rad]."""
    return (x[IX] - ref[0, 0], x[IY] - ref[1, 0], x[IZ] - ref[2, 0],
            wrap_angle(x[IPSI] - ref[3, 0]))


@kernel
def accumulate(acc, t, e0, e1, e2, e3, t_final) -> None:
    """Add one error sample to acc (4, NACC): Σe², peak, last-quarter peak, last-10-s peak."""
    e = (e0, e1, e2, e3)
    for a in range(4):
        v = abs(e[a])
        acc[a, A_SUMSQ] += v * v
        acc[a, A_COUNT] += 1.0
        if v > acc[a, A_PEAK]:
            acc[a, A_PEAK] = v
        if t >= 0.75 * t_final and v > acc[a, A_LASTQ]:
            acc[a, A_LASTQ] = v
        if t >= t_final - 10.0 and v > acc[a, A_LAST10]:
            acc[a, A_LAST10] = v


@kernel
def record_sample(acc, S, t, x, ref, u_act, omega, t_final, settle_tol, wlo, whi) -> None:
    """Stream one logged sample into the error accumulator ``acc`` and the statistics ``S``.

    ``u_act`` the wrench the rotors produced, ``omega`` the rotor speeds, [wlo, whi] their
    limits [rad/s] (±inf when unlimited)."""
    e0, e1, e2, e3 = error_sample(x, ref)
    accumulate(acc, t, e0, e1, e2, e3, t_final)
    S[S_THRUST_MAX] = max(S[S_THRUST_MAX], u_act[0])
    S[S_THRUST_MIN] = min(S[S_THRUST_MIN], u_act[0])
    S[S_L] = max(S[S_L], abs(u_act[1]))
    S[S_M] = max(S[S_M], abs(u_act[2]))
    S[S_N] = max(S[S_N], abs(u_act[3]))
    S[S_TILT] = max(S[S_TILT], abs(x[IPHI]), abs(x[ITHETA]))
    # settling: the sample after the last one outside the tolerance
    if max(abs(e0), abs(e1), abs(e2)) > settle_tol:
        S[S_PENDING] = 1.0
    elif S[S_PENDING] > 0.5:
        S[S_SETTLE_T] = t
        S[S_PENDING] = 0.0
    # saturation: the interval after a sample with a rotor at a limit
    if S[S_SAT_PREV] > 0.5:
        S[S_SAT_TIME] += t - S[S_T_PREV]
    sat = False
    tol2 = SAT_RTOL2 * (omega[0] * omega[0] + omega[1] * omega[1] + omega[2] * omega[2]
                        + omega[3] * omega[3])
    for j in range(4):
        w = omega[j]
        if w <= wlo + SAT_ATOL or w >= whi - SAT_ATOL:
            sat = True
        elif wlo >= 0.0 and w * w - wlo * wlo <= tol2:
            sat = True
    S[S_SAT_PREV] = 1.0 if sat else 0.0
    S[S_T_PREV] = t


@kernel
def accumulate_series(t, X, R, U, W, t_final, settle_tol, wlo, whi):
    """(acc, S) over a logged series: t (n,), X (n, NX), R (n, 4, 5), U, W (n, 4)."""
    acc = np.zeros((4, NACC))
    S = np.zeros(NSTAT)
    init_stats(S)
    for i in range(t.shape[0]):
        record_sample(acc, S, t[i], X[i], R[i], U[i], W[i], t_final, settle_tol, wlo, whi)
    return acc, S


def summarize(acc: np.ndarray, t_end: float = math.inf, t_final: float = 0.0
              ) -> dict[str, dict[str, float]]:
    """Accumulator → {axis: {rms, peak, last_quarter_max, last_10s_max}}.

    A run that stopped before the last quarter (or the last 10 s) of its requested
    duration t_final has no value there: nan, not 0.
    """
    out = {}
    for a, name in enumerate(AXES):
        n = acc[a, A_COUNT]
        out[name] = {
            "rms": math.sqrt(acc[a, A_SUMSQ] / n) if n else math.nan,
            "peak": float(acc[a, A_PEAK]),
            "last_quarter_max": float(acc[a, A_LASTQ]) if t_end >= 0.75 * t_final
            else math.nan,
            "last_10s_max": float(acc[a, A_LAST10]) if t_end >= t_final - 10.0 else math.nan,
        }
    return out


def settling_time_of(S: np.ndarray) -> float:
    """Settling time from S: nan if the error was outside the tolerance at the end."""
    return math.nan if S[S_PENDING] > 0.5 else float(S[S_SETTLE_T])


def is_settled(status: int, settling_time: float, t_final: float) -> bool:
    """Completed, and within the tolerance over the whole last quarter of the duration."""
    return status == STATUS_OK and settling_time <= 0.75 * t_final


def outcome(status: int, settled: bool) -> str:
    """One word for what happened (see the module docstring)."""
    if status == STATUS_OK:
        return "settled" if settled else "unsettled"
    return STATUS_NAMES[status]


def peaks_of(S: np.ndarray) -> dict[str, float]:
    """Actuator and tilt peaks from S (nan where nothing was logged)."""
    have = np.isfinite(S[S_THRUST_MAX])
    vals = [S[S_THRUST_MAX], S[S_THRUST_MIN], S[S_L], S[S_M], S[S_N], math.degrees(S[S_TILT])]
    return {k: float(v) if have else math.nan for k, v in zip(PEAK_NAMES, vals, strict=True)}


def metrics_from(acc: np.ndarray, S: np.ndarray, status: int, t_end: float, t_final: float,
                 settle_tol: float, engine: str) -> dict:
    """The metrics dict (see :func:`metrics`) from an accumulator and statistics."""
    ts = settling_time_of(S)
    settled = is_settled(status, ts, t_final)
    return {
        "status": STATUS_NAMES[status],
        "outcome": outcome(status, settled),
        "settled": settled,
        "t_end": float(t_end),
        "duration": float(t_final),
        "engine": engine,
        "errors": summarize(acc, t_end, t_final),
        "peaks": peaks_of(S),
        "settling_time": ts,
        "settle_tol": float(settle_tol),
        "rotor_saturation_time": float(S[S_SAT_TIME]),
    }


def metrics(result, duration: float | None = None, settle_tol: float | None = None) -> dict:
    """Metrics of a SimulationResult: status, outcome, per-axis errors, actuator peaks,
    settling and rotor-saturation times (the engine's streamed statistics when the result
    carries them, else the same accumulator over the stored series)."""
    info = result.info
    t_final = float(duration if duration is not None else info.get("duration", result.t_end))
    tol = float(settle_tol if settle_tol is not None
                else info.get("limits", {}).get("settle_tol", 0.1))
    stats = getattr(result, "stats", None)
    if stats is not None and duration is None and settle_tol is None:
        acc, S = stats
    else:
        lo, hi = info.get("rotor_limits") or (-math.inf, math.inf)
        acc, S = accumulate_series(result.t, np.ascontiguousarray(result.x),
                                   np.ascontiguousarray(result.ref),
                                   np.ascontiguousarray(result.wrench),
                                   np.ascontiguousarray(result.omega), t_final, tol,
                                   float(lo), float(hi))
    return metrics_from(acc, S, result.status, result.t_end, t_final, tol, result.engine)
