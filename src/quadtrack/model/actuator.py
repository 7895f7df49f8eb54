"""The actuator chain: commanded wrench → allocation → rotor speeds within the true limits →
the wrench the rotors really produce.

The flight computer allocates with its *belief* (k_T, k_Q, ℓ, its speed limits) in the
vehicle's allocation mode (``VehicleParams.allocation`` of the true vehicle: the
firmware's): ``"clip"`` is the exact inverse mixer (eq 8) left to the rotors' limits,
``"attitude_priority"`` desaturates within the believed limits keeping roll/pitch first
(:mod:`quadtrack.model.allocation`). The rotors then act
with the *true* coefficients, within the *true* limits: ω ∈ [ω_min, ω_max] (ω_min = 0:
they cannot reverse), or for reversible rotors ω² of either sign with |ω| ≤ ω_max.
"""

from __future__ import annotations

import math

from ..jit import kernel
from ..layout import V_ALLOC, V_REVERSIBLE, V_S_HI, V_S_LO, V_WMAX, V_WMIN
from .allocation import ALLOC_ATTITUDE_PRIORITY, allocate_attitude_priority
from .rotors import squared_speeds_from_wrench_scalar, wrench_from_squared_speeds_scalar


@kernel
def rotor_speed_limits(veh):
    """(lowest, highest) rotor speed [rad/s] of the vehicle block ``veh``: [ω_min, ω_max],
    or [−ω_max, ω_max] for reversible rotors (their ω² takes either sign)."""
    if veh[V_REVERSIBLE] > 0.5:
        return -veh[V_WMAX], veh[V_WMAX]
    return veh[V_WMIN], veh[V_WMAX]


@kernel
def applied_square(w2: float, reversible: bool, wmin: float, wmax: float) -> float:
    """The ω² a rotor applies for a commanded ω² (see :func:`actuate`): clipped to
    [ω_min², ω_max²], or to ±ω_max² for reversible rotors.

    The clip is taken on ω², so a command inside the limits is applied exactly. A NaN
    command stays NaN (the engines stop the run on a non-finite command)."""
    hi = wmax * wmax
    if reversible:
        return math.copysign(hi, w2) if abs(w2) > hi else w2  # NaN compares false: kept
    lo = wmin * wmin
    a = lo if w2 < lo else w2
    return hi if a > hi else a


@kernel(forceinline=True)
def signed_speed(a: float) -> float:
    """The rotor speed sign(ω²)·√|ω²| [rad/s] of a signed squared speed ω² = a (√a for
    a ≥ 0): the speed reported for an applied ω², the motor command for an allocated one."""
    return math.copysign(math.sqrt(abs(a)), a)


@kernel
def allocation_priority(veh_true) -> bool:
    """The true vehicle's firmware allocates with attitude priority (V_ALLOC)."""
    return veh_true[V_ALLOC] == ALLOC_ATTITUDE_PRIORITY


@kernel(inline=True)
def allocate_speeds(u_cmd, veh_belief, priority: bool):
    """The flight computer's squared rotor speeds (ω1², …, ω4²) for a wrench command: the
    exact inverse mixer with the belief's coefficients, desaturated within the belief's
    limits if ``priority`` (the true vehicle's firmware in "attitude_priority" mode:
    :func:`allocation_priority`; the engines pass it as a compile-time constant where
    every run of a batch shares it, :func:`~quadtrack.model.flown.known`)."""
    if priority:  # within the belief's squared limits
        s, _ = allocate_attitude_priority(u_cmd[0], u_cmd[1], u_cmd[2], u_cmd[3], veh_belief,
                                          veh_belief[V_S_LO], veh_belief[V_S_HI])
        return s
    # "clip": the exact inverse; the rotors' own limits clip it
    return squared_speeds_from_wrench_scalar(u_cmd[0], u_cmd[1], u_cmd[2], u_cmd[3],
                                             veh_belief)


@kernel(inline=True)
def allocate_speeds_signed(u_cmd, veh_belief, priority: bool):
    """Commanded rotor speeds sign(ω²)·√|ω²| [rad/s] of :func:`allocate_speeds` (motor
    commands)."""
    s0, s1, s2, s3 = allocate_speeds(u_cmd, veh_belief, priority)
    return signed_speed(s0), signed_speed(s1), signed_speed(s2), signed_speed(s3)


@kernel(inline=True)
def actuate(u_cmd, veh_belief, veh_true, omega_out, u_out, report, priority) -> None:
    """Commanded wrench → allocation (belief) → rotor speeds (true limits) → the wrench
    the rotors really produce (module docstring). ``omega_out`` reports sign(ω²)·√|ω²|
    (for reversible rotors negative speeds), written only if ``report``: an RK4 stage whose
    speeds nobody reads skips the four square roots (6 % of the ideal run). Allocation-free:
    it runs at every RK4 stage. ``priority``: :func:`allocation_priority` of ``veh_true``.
    """
    c0, c1, c2, c3 = allocate_speeds(u_cmd, veh_belief, priority)
    rev = veh_true[V_REVERSIBLE] > 0.5
    wmin, wmax = veh_true[V_WMIN], veh_true[V_WMAX]
    a0 = applied_square(c0, rev, wmin, wmax)
    a1 = applied_square(c1, rev, wmin, wmax)
    a2 = applied_square(c2, rev, wmin, wmax)
    a3 = applied_square(c3, rev, wmin, wmax)
    if report:
        omega_out[0], omega_out[1] = signed_speed(a0), signed_speed(a1)
        omega_out[2], omega_out[3] = signed_speed(a2), signed_speed(a3)
    u_out[0], u_out[1], u_out[2], u_out[3] = wrench_from_squared_speeds_scalar(a0, a1, a2, a3,
                                                                               veh_true)
