"""Which optional models a run flies, as a compile-time argument of the engines.

The true-plant array ``P`` switches each model on or off at run time
(:mod:`quadtrack.layout`); :class:`Flown` carries the same switches as a *type*, so the
compiled loop of an ideal run contains no motor, environment, sensor or noise code at all
(it is not even compiled), and a run with motors compiles the motor chain only. The
engines pass ``Flown.of(P)`` next to the control law; numba compiles (and caches) the loop
once per law and per combination flown. One more switch is the engines' own: ``held``
compiles the controller's zero-order-hold evaluation (its states integrated between two
ticks), which a run under continuous control never calls; the engines set it from the run's
hold (``Flown.of(P, held=hold_steps > 0)``), so a continuous run does not compile the held
law (≈ 10 % of the first run's compile time).

In compiled code the switches are read through overloads that pick an implementation from
the type (the closed loop's dispatchers :func:`~quadtrack.closedloop.actuator_chain`,
:func:`~quadtrack.closedloop.environment_forces`, …). A switch on means the code is
compiled; whether a given run uses it is still its ``P`` flag, so one loop compiled for the
union of several runs' switches (:meth:`Flown.union`) flies each of them exactly.

The lane engine goes one step further (:meth:`Flown.exact_of`): where every run of a batch
has the same per-run flags (:data:`EXACT`: motors, environment, wind, Dryden, aerodynamics,
disturbances, the wind's sinusoid and gust, the attitude-priority allocation), their values
are compile-time constants too (:func:`known`). A per-run branch in a loop vectorised
across runs computes both sides for every lane; with the flags known, the side no run takes
is not computed (an every-model batch: 1.26× the runs/s, benchmarks/README.md).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from numba import types
from numba.core.errors import TypingError
from numba.extending import NativeValue, models, register_model, typeof_impl, unbox

from ..jit import compiled_overload, interpreted, kernel
from ..layout import P_AERO, P_DIST, P_MOT, P_SENS, P_STEPS, P_WIND
from .actuator import allocation_priority
from .wind import D_ON, NWIND, gust_on, sine_on

#: The switches, in the order of the type's key.
SWITCHES = ("motors", "environment", "sensors", "noise")


# --- the switches of a true-plant array P: one definition each, used by Flown.of (what is
# compiled) and by the compiled code (whether this run uses it) ------------------------
@kernel
def has_motors(P) -> bool:
    """The run's motors are lagged (speeds as states)."""
    return P[P_MOT] > 0.5


@kernel
def has_environment(P) -> bool:
    """The run has wind, aerodynamics or time-varying disturbances."""
    return P[P_WIND] + P[P_AERO] + P[P_DIST] > 0.5


@kernel
def has_wind(P) -> bool:
    """The run has wind (mean, sinusoid, gust or turbulence)."""
    return P[P_WIND] > 0.5


@kernel
def has_aero(P) -> bool:
    """The run has aerodynamic effects (drag, rotor drag, flapping …)."""
    return P[P_AERO] > 0.5


@kernel
def has_disturbance(P) -> bool:
    """The run has time-varying external forces or torques."""
    return P[P_DIST] > 0.5


@kernel
def has_sensors(P) -> bool:
    """The controller measures with sensor errors (bias, noise, delay)."""
    return P[P_SENS] > 0.5


@kernel
def has_dryden(P) -> bool:
    """The run's wind has Dryden turbulence (forcing drawn every hold interval)."""
    return P[P_WIND] > 0.5 and P[P_WIND + 1 + D_ON] > 0.5


@kernel
def has_motor_noise(P) -> bool:
    """The run's lagged motors get command noise (σ > 0)."""
    return P[P_MOT] > 0.5 and P[P_MOT + 2] > 0.0


@kernel
def noise_sources(P) -> bool:
    """True if the run has any random input (turbulence, sensor errors, motor noise)."""
    if P.shape[0] <= P_STEPS:
        return False
    return has_dryden(P) or has_sensors(P) or has_motor_noise(P)


#: The per-run flags :meth:`Flown.exact_of` can make compile-time, in the order of
#: :func:`model_flags` (indices K_…, the ``k`` of :func:`known`).
EXACT = ("motors", "environment", "wind", "dryden", "aero", "disturbance", "wind_sine",
         "wind_gust", "attitude_priority")
(K_MOTORS, K_ENV, K_WIND, K_DRYDEN, K_AERO, K_DIST, K_WIND_SINE, K_WIND_GUST,
 K_PRIORITY) = range(len(EXACT))


def model_flags(P) -> tuple[bool, ...]:
    """The :data:`EXACT` flags of one run's true-plant array P (the tests above, read from
    Python)."""
    P = np.ascontiguousarray(P, dtype=float)
    priority = _read(allocation_priority, P)  # the vehicle block's: every P has it
    if P.shape[0] <= P_STEPS:
        return (False,) * (len(EXACT) - 1) + (priority,)
    wind = _read(has_wind, P)
    wp = P[P_WIND + 1:P_WIND + 1 + NWIND]
    return (_read(has_motors, P), _read(has_environment, P), wind,
            _read(has_dryden, P), _read(has_aero, P), _read(has_disturbance, P),
            wind and _read(sine_on, wp), wind and _read(gust_on, wp), priority)


def _read(test, arr) -> bool:
    """A switch above read from Python: ``test(arr)`` interpreted
    (:func:`quadtrack.jit.interpreted`), so a first run compiles only what its loop needs."""
    return bool(interpreted(test)(arr))


@dataclass(frozen=True)
class Flown:
    """The optional models of a run: motor lags, environment (wind, aerodynamics,
    time-varying disturbances), sensor errors, random inputs (turbulence forcing, sensor
    and motor noise)."""

    motors: bool = False
    environment: bool = False
    sensors: bool = False
    noise: bool = False
    held: bool = False  #: the zero-order-hold evaluation is compiled (not a model: the engine's)
    #: () or every run's :func:`model_flags` (the same for all runs of the loop)
    exact: tuple[bool, ...] = ()

    @classmethod
    def of(cls, P, held: bool = False) -> Flown:
        """The switches of the true-plant array P (the flags its model blocks carry), and
        ``held``: the run is under zero-order hold (hold_steps > 0)."""
        P = np.ascontiguousarray(P, dtype=float)
        if P.shape[0] <= P_STEPS:
            return cls(held=bool(held))
        return cls(motors=_read(has_motors, P), environment=_read(has_environment, P),
                   sensors=_read(has_sensors, P), noise=_read(noise_sources, P),
                   held=bool(held))

    @classmethod
    def union(cls, rows, held: bool = False) -> Flown:
        """The switches of several runs' P rows flown by one compiled loop (``held``: any of
        them is under zero-order hold)."""
        fl = [cls.of(r) for r in rows]
        return cls(*(any(getattr(f, s) for f in fl) for s in SWITCHES), held=bool(held))

    @classmethod
    def exact_of(cls, rows, held: bool = False) -> Flown:
        """:meth:`union`, and where every row has the same :func:`model_flags`, those
        flags (``exact``: the lane engine compiles them as constants; one kernel per
        combination, as per set of switches)."""
        fl = cls.union(rows, held=held)
        flags = {model_flags(r) for r in rows}
        return replace(fl, exact=flags.pop()) if len(flags) == 1 else fl

    @property
    def any_model(self) -> bool:
        """True if any optional model is flown (a switch of :data:`SWITCHES` is on)."""
        return any(getattr(self, s) for s in SWITCHES)

    @property
    def key(self) -> str:
        on = [s for s in (*SWITCHES, "held") if getattr(self, s)]
        key = "+".join(on) if on else "ideal"
        if self.exact:
            key += "/exact:" + "".join("1" if f else "0" for f in self.exact)
        return key


class FlownType(types.Type):
    """numba type of a :class:`Flown` argument: the switches only (no run-time data)."""

    def __init__(self, flown: Flown) -> None:
        self.flown = flown
        super().__init__(name=f"Flown({flown.key})")

    @property
    def key(self):
        return self.flown.key


_TYPES: dict[Flown, FlownType] = {}


@typeof_impl.register(Flown)
def _typeof_flown(val: Flown, c) -> FlownType:
    # called at every call from Python (the adaptive engine calls the loop thousands of
    # times a run): one type per set of switches, made once
    t = _TYPES.get(val)
    if t is None:
        t = _TYPES[val] = FlownType(val)
    return t


register_model(FlownType)(models.OpaqueModel)


@unbox(FlownType)
def _unbox_flown(typ, obj, c):
    return NativeValue(c.context.get_dummy_value())


def known(flown, k, cond) -> bool:  # pragma: no cover - compiled only
    """``cond`` (this run's flag k of :data:`EXACT`, tested at run time), or the value every
    run has where ``flown`` knows it (:attr:`Flown.exact`): then a compile-time constant,
    and the branch it guards is compiled away where no run takes it."""
    raise NotImplementedError("compiled code only")


@compiled_overload(known)
def _known(flown, k, cond):
    if not isinstance(flown, FlownType):
        return None
    if not flown.flown.exact:
        def runtime(flown, k, cond):
            return cond
        return runtime
    if not isinstance(k, types.IntegerLiteral):
        raise TypingError("known(): the flag index must be a constant (flown.K_...)")
    value = flown.flown.exact[k.literal_value]

    def constant(flown, k, cond):
        return value
    return constant
