"""Simulation engines. Each takes a :class:`~quadtrack.simulation.Scenario` and returns a
:class:`~quadtrack.results.SimulationResult`, calling the same compiled closed loop."""

from __future__ import annotations

import numpy as np

from ..results import SimulationResult
from .adaptive import _Loop, adaptive_run
from .fixed_step import rk4_run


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
    return (scenario.plant_code, scenario.vehicle.to_array(), ctrl.param_array(),
            ctrl.option_array())


def _result(scenario, engine, t, x, u, uc, w, status, t_end) -> SimulationResult:
    ref = scenario.reference.evaluate(t) if t.size else np.zeros((0, 4, 5))
    return SimulationResult(t=t, x=x, ref=ref, wrench=u, wrench_cmd=uc, omega=w,
                            status=int(status), t_end=float(t_end), engine=engine,
                            controller_state_names=scenario.controller.state_names,
                            info=scenario.describe())


def run_rk4(scenario) -> SimulationResult:
    """Fixed-step compiled RK4 at ``scenario.dt`` (continuous control or ZOH)."""
    pm, P, C, O = _arrays(scenario)
    rk, RP = compiled_reference(scenario)
    out = rk4_run(scenario.initial_vector(), 0.0, scenario.dt, scenario.n_steps,
                  scenario.hold_steps, scenario.log_every, pm, P, C, O, rk, RP,
                  scenario.tilt_limit)
    return _result(scenario, "rk4", *out)


def run_adaptive(scenario) -> SimulationResult:
    """Adaptive reference: solve_ivp (DOP853, rtol/atol of the scenario)."""
    pm, P, C, O = _arrays(scenario)
    loop = _Loop(pm, P, C, O, *compiled_reference(scenario))
    t_log = np.arange(0, scenario.n_steps + 1, scenario.log_every) * scenario.dt
    period = 0.0 if scenario.control == "continuous" else scenario.hold_steps * scenario.dt
    out = adaptive_run(scenario.initial_vector(), scenario.n_steps * scenario.dt, t_log, period,
                       loop, scenario.tilt_limit, scenario.rtol, scenario.atol)
    return _result(scenario, "adaptive", *out)


from .batch import BatchResult, run_batch  # noqa: E402  (needs run_rk4 defined above)

__all__ = ["BatchResult", "compiled_reference", "run_adaptive", "run_batch", "run_rk4"]
