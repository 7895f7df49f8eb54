"""First-order motor lag: the rotor speeds become plant states.

Each motor follows its commanded speed with one time constant τ_m (Folk, Paulos & Kumar
2023, RotorPy, "actuator dynamics": ω̇_i = (ω_cmd,i − ω_i)/τ_m), after the command has
been clipped to the rotor's speed range::

    ω_c,i = clip(ω_cmd,i + σ_ω ξ_i, ω_min, ω_max)
    ω̇_i   = (ω_c,i − ω_i) / τ_m

The optional motor-speed noise σ_ω ξ_i is additive to the command (ξ_i a standard
normal sample supplied by the caller, e.g. from :mod:`quadtrack.model.noise`, held
constant over an integration step). Because the clipped command lies in
[ω_min, ω_max] and the lag is a convex combination, a speed that starts in the range
stays in it. For reversible rotors pass ω_min = −ω_max.

Motor parameter block (length :data:`NMOT`, :meth:`MotorModel.to_array`)::

    0 τ_m, motor time constant [s]
    1 σ_ω, standard deviation of the additive command noise [rad/s]
    2 1/τ_m [1/s] (packed once: the engines multiply by it instead of dividing by τ_m)

Kernels take and return 4-tuples (rotors 1..4 in the order of
:mod:`quadtrack.model.rotors`) and allocate nothing.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields

import numpy as np

from ..jit import kernel
from ..validation import require_nonnegative, require_positive

MOT_TAU = 0  #: τ_m [s]
MOT_NOISE = 1  #: σ_ω [rad/s]
MOT_RATE = 2  #: 1/τ_m [1/s]
NMOT = 3


@dataclass(frozen=True)
class MotorModel:
    """First-order motor lag of every rotor (RotorPy's ``tau_m``, ``motor_noise_std``)."""

    time_constant: float  #: τ_m [s], > 0
    noise_std: float = 0.0  #: σ_ω [rad/s], standard deviation of the command noise, >= 0

    def __post_init__(self) -> None:
        object.__setattr__(self, "time_constant",
                           require_positive("motors.time_constant", self.time_constant))
        object.__setattr__(self, "noise_std",
                           require_nonnegative("motors.noise_std", self.noise_std))

    def replace(self, **changes) -> MotorModel:
        """A copy with some fields changed (validated)."""
        d = asdict(self)
        d.update(changes)
        return MotorModel(**d)

    def to_array(self) -> np.ndarray:
        """Pack into the flat block of the module docstring (index constants ``MOT_*``)."""
        a = np.zeros(NMOT)
        a[MOT_TAU] = self.time_constant
        a[MOT_NOISE] = self.noise_std
        a[MOT_RATE] = 1.0 / self.time_constant
        return a

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in fields(cls))


@kernel
def clip_speed(w: float, wmin: float, wmax: float) -> float:
    """ω clipped to [ω_min, ω_max] [rad/s]; a NaN command stays NaN (the engines see it)."""
    a = wmin if w < wmin else w
    return wmax if a > wmax else a


@kernel
def motor_command(cmd, xi, noise_std: float, wmin: float, wmax: float):
    """The command the lags follow: clip(ω_cmd,i + σ_ω ξ_i, ω_min, ω_max) for i = 1..4.

    ``cmd`` and ``xi`` are 4-tuples (rad/s, standard normal samples); σ_ω = 0 ignores ξ."""
    return (clip_speed(cmd[0] + noise_std * xi[0], wmin, wmax),
            clip_speed(cmd[1] + noise_std * xi[1], wmin, wmax),
            clip_speed(cmd[2] + noise_std * xi[2], wmin, wmax),
            clip_speed(cmd[3] + noise_std * xi[3], wmin, wmax))


@kernel
def motor_derivative(w, cmd, tau: float):
    """ω̇_i = (ω_cmd,i − ω_i)/τ_m for the four rotors [rad/s²].

    ``w``, ``cmd``: 4-tuples [rad/s] (``cmd`` already clipped, see :func:`motor_command`);
    ``tau``: τ_m [s]."""
    return motor_derivative_rate(w, cmd, 1.0 / tau)


@kernel
def motor_derivative_rate(w, cmd, rate: float):
    """:func:`motor_derivative` with the rate 1/τ_m [1/s] given (the packed block's
    :data:`MOT_RATE`: no division at every evaluation)."""
    return ((cmd[0] - w[0]) * rate, (cmd[1] - w[1]) * rate, (cmd[2] - w[2]) * rate,
            (cmd[3] - w[3]) * rate)


@kernel
def motor_derivative_p(w, cmd, xi, mot, wmin: float, wmax: float):
    """:func:`motor_derivative` of the clipped, noisy command, τ_m and σ_ω read from the
    motor block ``mot`` (:meth:`MotorModel.to_array`); speed range [ω_min, ω_max] [rad/s]."""
    c = motor_command(cmd, xi, mot[MOT_NOISE], wmin, wmax)
    return motor_derivative_rate(w, c, mot[MOT_RATE])
