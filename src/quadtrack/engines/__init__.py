"""Simulation engines. Each takes a :class:`~quadtrack.simulation.Scenario` and returns a
:class:`~quadtrack.results.SimulationResult`, calling the same compiled closed loop.

:func:`run_rk4` drives the compiled time loop (:func:`~.fixed_step.rk4_loop`) in
segments of :data:`SEGMENT_STEPS` steps: Ctrl-C between two segments stops the run with
status ``interrupted`` and keeps everything logged so far, and a ``sink`` receives the
logged rows segment by segment (the CLI streams long logs to disk that way, with bounded
memory). The segments give exactly the trajectory of one uninterrupted loop.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from .. import _interrupt, _prefetch
from ..analysis import NACC, new_stats
from ..layout import STOP_INTERRUPT, STOP_NONE, STOP_RUNNING, STOP_STATUS
from ..model.flown import Flown
from ..references import RefKind
from ..results import SimulationResult
from .adaptive import adaptive_run
from .fixed_step import log_rows, rk4_loop, workspace_for

#: RK4 steps per segment of a single run (≈ 0.1 s of compiled time): the latency of Ctrl-C.
SEGMENT_STEPS = 200_000
#: Rows kept in memory for the figures of a run whose log streams to disk.
STREAM_KEEP_ROWS = 200_000


def compiled_reference(scenario) -> tuple[int, np.ndarray]:
    """The reference as a compiled kernel (kind, parameters) for the compiled engines.

    Supported natively: the HARMONIC kernel (paper eq 19, hover, circle, helix,
    lemniscate, any :class:`~quadtrack.references.Harmonic`) and the PPOLY kernel
    (smooth step, piecewise polynomials such as minimum-snap trajectories). Any other
    Python :class:`~quadtrack.references.Trajectory` is tabulated at dt/2 over the run
    (TABLE kernel: exact at every RK4 stage time, linear in between).
    """
    spec = scenario.reference.compiled_spec()
    if spec is not None:
        return spec
    return scenario.reference.tabulate(0.0, scenario.dt / 2.0, 2 * scenario.n_steps + 1)


def _arrays(scenario):
    ctrl = scenario.controller
    return (scenario.plant_code, scenario.plant_array(), ctrl.param_array(scenario.belief),
            ctrl.option_array())


def controller_law(controller):
    """The compiled law of ``controller`` (:mod:`quadtrack.controllers.registry`), or a
    ConfigError that says how to give one."""
    from ..controllers.registry import Law
    from ..validation import ConfigError

    law = getattr(controller, "law", None)
    if not isinstance(law, Law):
        raise ConfigError(
            f"controller: {type(controller).__name__} has no compiled law (its `law` is "
            f"{law!r}); fly your own law with quadtrack.PythonController(fn) or "
            f"quadtrack.CompiledController(njit_fn) (docs/own-controller.md)")
    return law


def command_at(scenario, x0: np.ndarray, P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(u_cmd, omega) the controller of ``scenario`` commands at t = 0 in state x0 with the
    true-plant array P (the sample a zero-step run of the compiled loop logs; used to start
    motor states at the commanded speeds)."""
    _, _, C, O = _arrays(scenario)
    law = controller_law(scenario.controller)
    rk, RP = compiled_reference(scenario)
    T, X = np.zeros(1), np.zeros((1, x0.shape[0]))
    U, UC, W = np.zeros((1, 4)), np.zeros((1, 4)), np.zeros((1, 4))
    Wk, K, Rb = workspace_for(x0, P, C, RP)
    rk4_loop(x0.copy(), 0, 0, scenario.dt, 0, scenario.hold_steps, 1, scenario.plant_code, P,
             C, O, RefKind(rk), RP, scenario.limits, T, X, U, UC, W, 0, scenario.duration,
             np.zeros((0, NACC)), new_stats(), Wk, K, Rb, np.zeros(4), law,
             Flown.of(P, held=scenario.hold_steps > 0))
    return UC[0], W[0]


def stop_info(scenario, reason: int, t_end: float, x_end: np.ndarray | None) -> dict:
    """What stopped a run, in words and numbers (for the result's message)."""
    info: dict = {"reason": int(reason)}
    if x_end is None or reason in (STOP_NONE, STOP_INTERRUPT):
        return info
    lim = scenario.limits
    if reason in (1, 2):  # roll, pitch
        k = 6 if reason == 1 else 7
        info.update(quantity="roll |φ|" if reason == 1 else "pitch |θ|",
                    value=math.degrees(abs(float(x_end[k]))), unit="deg",
                    bound=math.degrees(lim[reason - 1]), field="simulation.tilt_margin_deg")
    elif reason == 5:
        ref = scenario.reference.evaluate(t_end)
        e = np.linalg.norm(np.asarray(x_end[:3], float) - ref[:3, 0])
        info.update(quantity="position error", value=float(e), unit="m", bound=lim[2],
                    field="simulation.max_position_error")
    elif reason == 6:
        info.update(quantity="speed", value=float(np.linalg.norm(x_end[3:6])), unit="m/s",
                    bound=lim[3], field="simulation.max_speed")
    return info


def result_from(scenario, engine, t, x, u, uc, w, reason, t_end, stats=None,
                extra: dict | None = None, detail: dict | None = None) -> SimulationResult:
    """A SimulationResult of ``scenario`` from logged arrays and the stop reason
    (``detail``: what the controller adds to the stop information)."""
    ref = scenario.reference.evaluate(t) if t.size else np.zeros((0, 4, 5))
    info = scenario.describe()
    info["stop"] = stop_info(scenario, reason, t_end, x[-1] if len(x) else None)
    if detail and reason not in (STOP_NONE, STOP_INTERRUPT):
        info["stop"].update(detail)
    if extra:
        info.update(extra)
    return SimulationResult(t=t, x=x, ref=ref, wrench=u, wrench_cmd=uc, omega=w,
                            status=STOP_STATUS[int(reason)], t_end=float(t_end), engine=engine,
                            controller_state_names=scenario.controller.state_names,
                            info=info, stats=stats)


def run_rk4(scenario, *, force: bool = False,
            sink: Callable[[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray], None]
            | None = None) -> SimulationResult:
    """Fixed-step compiled RK4 at ``scenario.dt`` (continuous control or ZOH).

    Checked against the work budget first (``force=True`` skips it). With ``sink``, the
    logged rows (t, x, wrench, wrench_cmd, omega) are handed to ``sink`` segment by segment
    and the result keeps an evenly thinned copy of at most :data:`STREAM_KEEP_ROWS` rows
    (its metrics come from the engine's statistics over every row)."""
    if not force:
        scenario.check_budget("rk4", stream=sink is not None)
    pm, P, C, O = _arrays(scenario)
    law = controller_law(scenario.controller)
    rk, RP = compiled_reference(scenario)
    kind = RefKind(rk)  # once: every segment passes it
    n, every = scenario.n_steps, scenario.log_every
    x0 = np.zeros(scenario.state_size)  # its values below, once the loop's compile is begun
    rows = log_rows(min(n, SEGMENT_STEPS) if sink else n, every)
    T, X = np.zeros(rows), np.zeros((rows, x0.shape[0]))
    U, UC, W = np.zeros((rows, 4)), np.zeros((rows, 4)), np.zeros((rows, 4))
    acc, S = np.zeros((4, NACC)), new_stats()
    Wk, K, Rb = workspace_for(x0, P, C, RP)
    progress = np.zeros(4)
    flown = Flown.of(P, held=scenario.hold_steps > 0)
    stream = _Stream(sink, max(1, math.ceil((n // every + 1) / STREAM_KEEP_ROWS)),
                     x0.shape[0]) if sink else None
    i, ilog, reason = 0, 0, STOP_RUNNING

    def segment(i: int, ilog: int) -> tuple:  # the time loop's arguments from step i
        return (x0, i, i + SEGMENT_STEPS, scenario.dt, n, scenario.hold_steps, every, pm, P, C,
                O, kind, RP, scenario.limits, T, X, U, UC, W, 0 if stream else ilog,
                scenario.duration, acc, S, Wk, K, Rb, progress, law, flown)

    # a first run: the helper compiles its share of the loop while this process compiles
    # the initial state's reference
    _prefetch.ahead(rk4_loop, segment(0, 0))
    x0[:] = scenario.initial_vector()
    scenario.controller.start_run()
    with _interrupt.deferred():
        while reason == STOP_RUNNING:
            ilog, reason, _, i = rk4_loop(*segment(i, ilog))
            if stream:
                stream.flush(T, X, U, UC, W, ilog)
            if reason == STOP_RUNNING and _interrupt.requested():
                reason = STOP_INTERRUPT
    detail = scenario.controller.finish_run()
    if stream:
        cols = stream.series()
        t_end = (float(cols[0][-1]) if cols[0].size else 0.0) if reason == STOP_INTERRUPT \
            else i * scenario.dt
        return result_from(scenario, "rk4", *cols, reason, t_end, stats=(acc, S),
                           extra={"streamed_rows": stream.count, "kept_every": stream.thin},
                           detail=detail)
    t_end = (T[ilog - 1] if ilog else 0.0) if reason == STOP_INTERRUPT else i * scenario.dt
    return result_from(scenario, "rk4", T[:ilog], X[:ilog], U[:ilog], UC[:ilog], W[:ilog],
                       reason, t_end, stats=(acc, S), detail=detail)


class _Stream:
    """Rows of a streamed run: handed to the sink once each, every ``thin``-th row (and the
    newest) kept in memory."""

    def __init__(self, sink, thin: int, n: int) -> None:
        self.sink, self.thin, self.n = sink, thin, n
        self.count = 0
        self.kept: list[tuple] = []
        self.newest: tuple | None = None

    def flush(self, T, X, U, UC, W, ilog: int) -> None:
        if ilog == 0:
            return
        new = np.arange(ilog)
        cols = (T[new], X[new], U[new], UC[new], W[new])
        self.sink(*cols)
        sel = np.flatnonzero((self.count + np.arange(new.size)) % self.thin == 0)
        self.kept.append(tuple(c[sel].copy() for c in cols))
        self.newest = tuple(c[-1:].copy() for c in cols)
        self.count += new.size

    def series(self) -> list[np.ndarray]:
        """The kept rows, ending with the newest row handed on."""
        parts = list(self.kept)
        if self.newest is not None and not (parts and parts[-1][0].size
                                            and parts[-1][0][-1] == self.newest[0][0]):
            parts.append(self.newest)
        shapes = ((), (self.n,), (4,), (4,), (4,))
        return [np.concatenate([p[j] for p in parts]) if parts else np.zeros((0, *d))
                for j, d in enumerate(shapes)]


def run_adaptive(scenario, *, force: bool = False) -> SimulationResult:
    """Adaptive reference: scipy's DOP853 (rtol/atol of the scenario) on the same closed loop."""
    if not force:
        scenario.check_budget("adaptive")
    pm, P, C, O = _arrays(scenario)
    law = controller_law(scenario.controller)
    rk, RP = compiled_reference(scenario)
    t_log = np.arange(0, scenario.n_steps + 1, scenario.log_every) * scenario.dt
    if t_log[-1] < scenario.duration - 1e-12 * scenario.duration:
        t_log = np.append(t_log, scenario.duration)  # the last sample, as the RK4 engine logs it
    t_log[-1] = scenario.duration
    scenario.controller.start_run()
    t, x, u, uc, w, reason, t_end, msg = adaptive_run(
        scenario.initial_vector(), scenario.n_steps, scenario.dt, t_log, scenario.hold_steps,
        (pm, P, C, O, rk, RP, law), scenario.limits, scenario.rtol, scenario.atol,
        scenario.noise_steps)
    detail = scenario.controller.finish_run()
    return result_from(scenario, "adaptive", t, x, u, uc, w, reason, t_end,
                       extra={"solver_message": msg} if msg else None, detail=detail)


from .batch import BatchResult, run_batch  # noqa: E402  (needs run_rk4 defined above)

__all__ = ["BatchResult", "compiled_reference", "run_adaptive", "run_batch", "run_rk4"]
