"""The random inputs of a run, refreshed when their hold interval starts.

Every random input is a deterministic function of (seed, channel, sample index) (see
:mod:`quadtrack.model.noise`), held constant over its hold interval: the Dryden forcing
over ``wind.noise_dt``, the sensor errors and the motor-command noise over the control
period. The engines keep the current samples in the noise buffer ``nz``
(:data:`quadtrack.layout.NZ_DRY` …) and call :func:`refresh_noise` at the first step of
each interval (and of each segment of a run), so all four RK4 stages of a step, and the
adaptive engine between two interval boundaries, see exactly the same samples.
"""

from __future__ import annotations

from ..jit import compiled_overload, kernel
from ..layout import (
    IPHI,
    NNZ,
    NZ_DRY,
    NZ_MOT,
    NZ_SENS,
    NZ_SENS_TRIG,
    NZ_WORK,
    P_SENS,
    P_STEPS,
    P_WIND,
)
from ..mathfn import sincos
from .flown import (
    FlownType,
    has_dryden,
    has_motor_noise,
    has_sensors,
    noise_sources,  # noqa: F401  (re-exported)
)
from .noise import normal
from .sensors import NSENSOR, S_SEED, measurement_noise_wide, pair_error
from .wind import D_SEED, NWIND, dryden_noise_at_index

#: Noise channels of the motor-command noise (one per rotor).
CHANNEL_MOTORS = 32


@kernel
def noise_due(i, force, P):
    """Which random inputs start a hold interval at step i (every one with ``force``: the
    first step of a segment or of an adaptive interval), and their sample indices:
    (Dryden due, its interval k_w, control-tick inputs due, the tick k)."""
    wind_steps, sens_steps = int(P[P_STEPS]), int(P[P_STEPS + 1])
    dry = has_dryden(P) and (force or i % wind_steps == 0)
    tick = force or i % sens_steps == 0
    return dry, i // wind_steps if dry else 0, tick, i // sens_steps if tick else 0


@kernel
def draw_dryden(P, k, nz) -> None:
    """The Dryden forcing of hold interval k into nz."""
    wp = P[P_WIND + 1:P_WIND + 1 + NWIND]
    out = nz[NZ_DRY:NZ_DRY + 3]
    out[0], out[1], out[2] = dryden_noise_at_index(int(wp[D_SEED]), k, wp)


@kernel
def attitude_error_trig(nz) -> None:
    """sin e, cos e − 1 of the attitude errors in nz, held with them (the measured
    attitude's sines by the angle sum, :func:`~quadtrack.model.rotations.attitude_trig_shifted`)."""
    for j in range(3):
        s, c = sincos(nz[NZ_SENS + IPHI + j])
        nz[NZ_SENS_TRIG + 2 * j] = s
        nz[NZ_SENS_TRIG + 2 * j + 1] = c - 1.0


@kernel
def draw_sensor_pair(P, k, j, nz) -> None:
    """Pair j (plant states 2j, 2j + 1) of the sensor errors of control tick k into nz: one
    turn of :func:`~.sensors.measurement_noise`'s loop (then :func:`attitude_error_trig`).
    The lane engine draws pair after pair, each across all its lanes: with the pairs' loop
    inside the lanes' loop, the compiler vectorised the six pairs (gathers, two of eight
    slots idle) and left the lanes' attitude sines scalar."""
    params = P[P_SENS + 1:P_SENS + 1 + NSENSOR]
    nz[NZ_SENS + 2 * j], nz[NZ_SENS + 2 * j + 1] = pair_error(params, int(params[S_SEED]),
                                                              2 * j, k)


@kernel
def draw_sensors_run(P, k, nz) -> None:
    """The sensor errors of control tick k into nz and their :func:`attitude_error_trig`
    (bit for bit the lane engine's :func:`draw_sensor_pair` draws), the normals drawn 8-wide
    into the buffer's scratch block (:func:`~.sensors.measurement_noise_wide`)."""
    measurement_noise_wide(P[P_SENS + 1:P_SENS + 1 + NSENSOR], k, nz[NZ_SENS:NZ_SENS + 12],
                           nz[NZ_WORK:NZ_WORK + 16])
    attitude_error_trig(nz)


@kernel
def draw_motors(P, k, nz) -> None:
    """The motor-command noise of control tick k into nz."""
    seed = int(P[P_STEPS + 2])
    o = k - k  # a run-time 0: literal channels would compile normal() four times
    for j in range(4):
        nz[NZ_MOT + j] = normal(seed, CHANNEL_MOTORS + o + j, k)


@kernel
def refresh_noise(i, force, P, nz) -> None:
    """Samples of step i (t = i·dt) into nz where their hold interval starts at step i (or
    always with ``force``: the first step of a segment or of an adaptive interval)."""
    dry, kw, tick, k = noise_due(i, force, P)
    if dry:
        draw_dryden(P, kw, nz)
    if tick:
        if has_sensors(P):
            draw_sensors_run(P, k, nz)
        if has_motor_noise(P):
            draw_motors(P, k, nz)


def noise_refresh(flown, i, force, P, nz) -> None:  # pragma: no cover
    """:func:`refresh_noise` if ``flown`` flies a random input, else nothing (not compiled)."""
    raise NotImplementedError("compiled code only")


@compiled_overload(noise_refresh)
def _noise_refresh(flown, i, force, P, nz):
    if not isinstance(flown, FlownType):
        return None
    if flown.flown.noise:
        def impl(flown, i, force, P, nz):
            refresh_noise(i, force, P, nz)
    else:
        def impl(flown, i, force, P, nz):
            pass
    return impl


def empty_noise():
    """A zeroed noise buffer (no random input yet)."""
    import numpy as np

    return np.zeros(NNZ)
