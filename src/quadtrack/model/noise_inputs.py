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
from ..layout import NNZ, NZ_DRY, NZ_MOT, NZ_SENS, P_MOT, P_SENS, P_STEPS, P_WIND
from .flown import FlownType, noise_sources  # noqa: F401  (noise_sources: re-exported)
from .noise import normal
from .sensors import NSENSOR, measurement_error
from .wind import D_ON, D_SEED, NWIND, dryden_noise_at_index

#: Noise channels of the motor-command noise (one per rotor).
CHANNEL_MOTORS = 32


@kernel
def refresh_noise(i, force, P, nz) -> None:
    """Samples of step i (t = i·dt) into nz where their hold interval starts at step i (or
    always with ``force``: the first step of a segment or of an adaptive interval)."""
    wind_steps, sens_steps = int(P[P_STEPS]), int(P[P_STEPS + 1])
    if P[P_WIND] > 0.5 and P[P_WIND + 1 + D_ON] > 0.5 and (force or i % wind_steps == 0):
        wp = P[P_WIND + 1:P_WIND + 1 + NWIND]
        nz[NZ_DRY], nz[NZ_DRY + 1], nz[NZ_DRY + 2] = dryden_noise_at_index(
            int(wp[D_SEED]), i // wind_steps, wp)
    if force or i % sens_steps == 0:
        k = i // sens_steps
        if P[P_SENS] > 0.5:
            err = measurement_error(P[P_SENS + 1:P_SENS + 1 + NSENSOR], k)
            for j in range(12):
                nz[NZ_SENS + j] = err[j]
        if P[P_MOT] > 0.5 and P[P_MOT + 2] > 0.0:
            seed = int(P[P_STEPS + 2])
            o = k - k  # a run-time 0: literal channels would compile normal() four times
            for j in range(4):
                nz[NZ_MOT + j] = normal(seed, CHANNEL_MOTORS + o + j, k)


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
