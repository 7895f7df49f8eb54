"""A step API: you are the controller, quadtrack advances the closed loop one period at a time.

:class:`Simulator` flies a scenario whose controller is you: ``step(u)`` holds the command u
(a wrench, or rotor speeds with ``input="rotor_speeds"``) for one control period
(1/``control_rate``) and advances the compiled RK4 engine over it, with the scenario's
actuator chain (allocation, rotor limits, motor lags), environment (wind, drag,
disturbances) and domain checks, exactly as a compiled law would be flown under zero-order
hold (the command is a compiled law that reads u from its parameters: no Python call in
the loop). A run that leaves the domain ends with its status (``tilt_limit``,
``diverged``, ``non_finite``); one that reaches the scenario's duration is ``completed``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from .analysis import NACC, new_stats
from .closedloop import measurement
from .controllers.user import CompiledController
from .engines import _arrays, compiled_reference, controller_law
from .engines.fixed_step import rk4_loop, workspace_for
from .layout import (
    NNZ,
    NPLANT,
    NVEH,
    P_SENS,
    STATUS_NAMES,
    STOP_NONE,
    STOP_RUNNING,
    STOP_STATUS,
)
from .model.flown import Flown
from .model.noise_inputs import refresh_noise
from .references import RefKind
from .simulation import InitialState, Scenario
from .validation import ConfigError


@njit(cache=True)
def external_law(t, y, xc, ref, veh, p, u, dxc):
    """The command set by :meth:`Simulator.step`, held in p[0:4]."""
    u[0], u[1], u[2], u[3] = p[0], p[1], p[2], p[3]


@dataclass
class Step:
    """What one step returns: the time [s], the true state x (12), the measurement y (12,
    with the scenario's sensor errors, without its delay), the reference (4, 5) at t, the
    run's status ('running', 'completed', 'tilt_limit', 'diverged', 'non_finite') and
    ``done`` (the run is over)."""

    t: float
    x: np.ndarray
    y: np.ndarray
    ref: np.ndarray
    status: str
    done: bool


class Simulator:
    """Step a scenario's closed loop from Python (module docstring).

    >>> sim = Simulator(Scenario(duration=1.0))
    >>> s = sim.reset(seed=0)
    >>> s = sim.step([0.74 * 9.81, 0.0, 0.0, 0.0])   # hover thrust for one period
    """

    def __init__(self, scenario: Scenario | None = None, *, input: str = "wrench",
                 control_rate: float | None = None) -> None:
        sc = scenario if scenario is not None else Scenario()
        if not isinstance(sc, Scenario):
            raise ConfigError("scenario must be a quadtrack.Scenario")
        if sc.engine != "rk4":
            raise ConfigError("Simulator: steps the compiled RK4 engine (simulation.engine = "
                              "\"rk4\")")
        self.input = input
        self._ctrl = CompiledController(external_law, params=np.zeros(4), output=input,
                                        name="external", roll_limited=False)
        self.scenario = sc.with_(controller=self._ctrl, control="zoh",
                                 control_rate=control_rate or sc.control_rate)
        self.period = self.scenario.hold_steps * self.scenario.dt  #: one step [s]
        self._ready = False

    def reset(self, seed: int | None = None, initial: InitialState | None = None) -> Step:
        """Start the run again (``seed``: the run's random streams; ``initial``: another
        initial state); returns the first observation."""
        changes = {}
        if seed is not None:
            changes["seed"] = seed
        if initial is not None:
            changes["initial"] = initial
        if changes:
            self.scenario = self.scenario.with_(**changes)
        sc = self.scenario
        self._pm, self._P, self._C, self._O = _arrays(sc)
        self._law = controller_law(sc.controller)
        rk, self._RP = compiled_reference(sc)
        self._kind = RefKind(rk)  # made once: the step passes it on every call
        self._x0 = sc.initial_vector()
        self._Wk, self._K, self._Rb = workspace_for(self._x0, self._P, self._C, self._RP)
        self._Wk[:self._x0.shape[0]] = self._x0  # the state slot the observations read
        self._i = 0
        self._status = "running"
        self._ready = True
        return self._observe()

    def step(self, u) -> Step:
        """Hold the command u for one control period and advance; returns the observation
        at the end of it."""
        if not self._ready:
            raise ConfigError("Simulator: call reset() before step()")
        if self._status != "running":
            raise ConfigError(f"Simulator: the run is over ({self._status}); call reset()")
        ua = np.asarray(u, dtype=float)
        if ua.shape != (4,) or not np.all(np.isfinite(ua)):
            raise ConfigError(f"Simulator.step: u must be 4 finite numbers "
                              f"({'T_T, L, M, N' if self.input == 'wrench' else 'ω1..ω4'}), "
                              f"got {u!r}")
        sc = self.scenario
        self._C[NVEH:NVEH + 4] = ua
        empty = np.zeros((0, 1))
        _, reason, _, i = rk4_loop(
            self._x0, self._i, self._i + sc.hold_steps, sc.dt, sc.n_steps, sc.hold_steps, 1,
            self._pm, self._P, self._C, self._O, self._kind, self._RP, sc.limits,
            np.zeros(0),
            empty, empty, empty, empty, 0, sc.duration, np.zeros((0, NACC)), new_stats(),
            self._Wk, self._K, self._Rb, np.zeros(4), self._law,
            Flown.of(self._P, held=sc.hold_steps > 0))
        self._i = int(i)
        if reason != STOP_RUNNING:
            self._status = STATUS_NAMES[STOP_STATUS[int(reason)]] if reason != STOP_NONE \
                else "completed"
        return self._observe()

    @property
    def t(self) -> float:
        return self._i * self.scenario.dt

    def _observe(self) -> Step:
        sc = self.scenario
        x = self._Wk[:self._x0.shape[0]].copy()
        y = x.copy()
        if self._P[P_SENS] > 0.5:
            nz = np.zeros(NNZ)
            refresh_noise(self._i, True, self._P, nz)
            measurement(x, nz, y)
        return Step(t=self.t, x=x[:NPLANT], y=y[:NPLANT], ref=sc.reference.evaluate(self.t),
                    status=self._status, done=self._status != "running")


__all__ = ["Simulator", "Step", "external_law"]
