"""Common interface of the controllers the engines can fly.

A controller is a frozen description (gains, options) that packs into flat arrays for
its compiled law (:class:`~quadtrack.controllers.registry.Law`, its ``law``): every engine
flies the law it is given, so a new controller is a new module with its law and its
``Controller`` subclass (or a user's law: :mod:`quadtrack.controllers.user`). What the
controller believes of the vehicle is not part of the law: it is the scenario's
``belief`` (:class:`quadtrack.Scenario`), packed in front of the gains.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ..layout import NXC
from ..model.vehicle import VehicleParams
from .registry import Law


@dataclass(frozen=True)
class Controller:
    """Base: subclasses define ``kind``, ``n_states``, ``gain_array`` and ``option_array``."""

    kind = -1
    n_states = 0
    name = "controller"
    state_names: ClassVar[tuple[str, ...]] = ()
    #: True for laws that divide by cos φ (Euler-angle laws): the run stops near |φ| = 90°.
    roll_limited: ClassVar[bool] = True
    #: the compiled law the engines fly (each law module sets its controller's)
    law: ClassVar[Law | None] = None

    def gain_array(self) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def option_array(self) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def param_array(self, belief: VehicleParams | None = None) -> np.ndarray:
        """Belief vehicle block (Table 1 if not given) followed by the gains (the compiled
        law's ``C``)."""
        return np.concatenate(((belief or VehicleParams()).to_array(), self.gain_array()))

    def initial_state(self, x0: np.ndarray, ref0: np.ndarray,
                      belief: VehicleParams | None = None) -> np.ndarray:
        """Controller states at t = 0 given the initial plant state x0 (12), reference
        ref0 (4, 5) and the belief; zero unless a subclass says otherwise."""
        return np.zeros(NXC)

    #: True if some controller state starts at the first command (:meth:`start_at_command`)
    starts_at_command = False

    def start_at_command(self, xc: np.ndarray, u0: np.ndarray,
                         belief: VehicleParams | None = None) -> np.ndarray:
        """Controller states ``xc`` at t = 0 given the wrench ``u0`` commanded then (a law's
        model of its motors starts where they start); used if :attr:`starts_at_command`."""
        return xc

    @classmethod
    def from_config(cls, table: dict) -> Controller:  # pragma: no cover
        """Build from a scenario file's [controller] table (validated, errors name the field)."""
        raise NotImplementedError

    def start_run(self) -> None:
        """Called by the engines before a run (a law that calls Python resets its errors)."""

    def finish_run(self) -> dict:
        """Called by the engines after a run: raises what the law raised during it, else
        returns details for the run's stop information (empty for compiled laws)."""
        return {}

    def describe(self) -> dict:
        return {"name": self.name}
