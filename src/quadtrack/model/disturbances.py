"""Time-varying external force [N] and torque [N m] on the vehicle, in the earth frame (NED).

Each of the two vectors is a constant + a step + a sinusoid::

    d(t) = c + H(t − t_s) s + a sin(ω t + φ),    H(τ) = 1 for τ ≥ 0, else 0

(c, s, a 3-vectors; step time t_s [s]; angular frequency ω [rad/s]; phase φ [rad]).
The force adds to the plant's translational equation as it stands (earth frame, like the
constant ``external_force`` of :class:`quadtrack.model.vehicle.VehicleParams`); the
torque must be rotated to the body frame for J Ω̇ + Ω × JΩ = M_b (eq 2): M_b += R τ_e
with R (eq 3, earth → body), e.g. :func:`to_body` with the rows of
:func:`quadtrack.model.rotations.rotation_rows`. The step makes the right-hand side
discontinuous at t_s: an adaptive integrator should stop there.

Parameter array (:meth:`Disturbance.to_array`, length :data:`NDIST`)::

    force  (offset 0):  0-2 constant [N]   3 step time [s]   4-6 step [N]
                        7-9 sinusoid amplitude [N]   10 ω [rad/s]   11 phase [rad]
    torque (offset 12): the same layout in [N m]

Tests: tests/test_model_wind.py (closed forms).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..jit import kernel
from ..mathfn import any_nonzero3, sincos
from ..validation import ConfigError, require_finite, require_nonnegative
from ..validation import require_vector as _require_vector

P_CONST = 0  # 0, 1, 2
P_STEP_TIME = 3
P_STEP = 4  # 4, 5, 6
P_SIN_AMP = 7  # 7, 8, 9
P_SIN_FREQ, P_SIN_PHASE = 10, 11
NPROFILE = 12
DIST_FORCE, DIST_TORQUE = 0, NPROFILE  #: offsets of the force and torque profiles
NDIST = 2 * NPROFILE

_ZERO3 = (0.0, 0.0, 0.0)


def _vec3(name: str, value) -> tuple[float, float, float]:
    if isinstance(value, np.ndarray):
        value = value.tolist()
    return _require_vector(name, value, 3)


@dataclass(frozen=True)
class DisturbanceProfile:
    """One earth-frame vector c + H(t − t_s) s + a sin(ω t + φ); units of the owner
    (force [N] or torque [N m]); ``name`` only labels validation errors."""

    constant: tuple[float, float, float] = field(default=_ZERO3)
    step_time: float = 0.0  #: t_s [s]
    step: tuple[float, float, float] = field(default=_ZERO3)
    amplitude: tuple[float, float, float] = field(default=_ZERO3)
    frequency: float = 0.0  #: ω, angular frequency [rad/s]
    phase: float = 0.0  #: φ [rad]
    name: str = field(default="disturbance", compare=False, repr=False)

    def __post_init__(self) -> None:
        n = self.name
        for f in ("constant", "step", "amplitude"):
            object.__setattr__(self, f, _vec3(f"{n}.{f}", getattr(self, f)))
        object.__setattr__(self, "step_time", require_finite(f"{n}.step_time", self.step_time))
        object.__setattr__(self, "frequency",
                           require_nonnegative(f"{n}.frequency", self.frequency))
        object.__setattr__(self, "phase", require_finite(f"{n}.phase", self.phase))

    def to_array(self) -> np.ndarray:
        """The profile block (length :data:`NPROFILE`)."""
        a = np.zeros(NPROFILE)
        a[P_CONST:P_CONST + 3] = self.constant
        a[P_STEP_TIME] = self.step_time
        a[P_STEP:P_STEP + 3] = self.step
        a[P_SIN_AMP:P_SIN_AMP + 3] = self.amplitude
        a[P_SIN_FREQ], a[P_SIN_PHASE] = self.frequency, self.phase
        return a


def _profile(name: str, value) -> DisturbanceProfile:
    if value is None:
        return DisturbanceProfile(name=name)
    if isinstance(value, DisturbanceProfile):
        return DisturbanceProfile(value.constant, value.step_time, value.step, value.amplitude,
                                  value.frequency, value.phase, name=name)
    if isinstance(value, dict):
        try:
            return DisturbanceProfile(**value, name=name)
        except TypeError as e:
            raise ConfigError(f"{name}: {e}") from None
    raise ConfigError(f"{name} must be a DisturbanceProfile, a table or None, got {value!r}")


@dataclass(frozen=True)
class Disturbance:
    """External force [N] and torque [N m] on the vehicle, earth frame; each a
    :class:`DisturbanceProfile` (or a dict of its fields, or None = zero)."""

    force: DisturbanceProfile | None = None  #: [disturbance.force] earth frame [N]
    torque: DisturbanceProfile | None = None  #: [disturbance.torque] earth frame [N m]

    def __post_init__(self) -> None:
        object.__setattr__(self, "force", _profile("disturbance.force", self.force))
        object.__setattr__(self, "torque", _profile("disturbance.torque", self.torque))

    def to_array(self) -> np.ndarray:
        """Pack into the flat array of :data:`NDIST` float64 (layout: module docstring)."""
        a = np.empty(NDIST)
        a[DIST_FORCE:DIST_FORCE + NPROFILE] = self.force.to_array()
        a[DIST_TORQUE:DIST_TORQUE + NPROFILE] = self.torque.to_array()
        return a


@kernel
def profile_at(t: float, params, off: int):
    """The 3-vector c + H(t − t_s) s + a sin(ω t + φ) of the profile at ``off``, time t [s]."""
    h = 1.0 if t >= params[off + P_STEP_TIME] else 0.0
    s = 0.0  # the sine only where the sinusoid has an amplitude
    if any_nonzero3(params, off + P_SIN_AMP):
        s, _ = sincos(params[off + P_SIN_FREQ] * t + params[off + P_SIN_PHASE])
    return (params[off + P_CONST] + h * params[off + P_STEP] + s * params[off + P_SIN_AMP],
            params[off + P_CONST + 1] + h * params[off + P_STEP + 1]
            + s * params[off + P_SIN_AMP + 1],
            params[off + P_CONST + 2] + h * params[off + P_STEP + 2]
            + s * params[off + P_SIN_AMP + 2])


@kernel
def disturbance_at(t: float, params):
    """(fx, fy, fz, tx, ty, tz): external force [N] and torque [N m], earth frame, at t [s]."""
    fx, fy, fz = profile_at(t, params, DIST_FORCE)
    tx, ty, tz = profile_at(t, params, DIST_TORQUE)
    return (fx, fy, fz, tx, ty, tz)


@kernel
def to_body(rows, x: float, y: float, z: float):
    """R v for the rows of R (earth → body, eq 3) as a tuple of three row tuples."""
    r0, r1, r2 = rows
    return (r0[0] * x + r0[1] * y + r0[2] * z,
            r1[0] * x + r1[1] * y + r1[2] * z,
            r2[0] * x + r2[1] * y + r2[2] * z)
