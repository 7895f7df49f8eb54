"""The closed loop, wired once: reference → sensors → controller → actuator (motors) →
environment (wind, aerodynamics, disturbances) → plant.

Every engine (fixed-step RK4, adaptive DOP853, batch) evaluates the loop through these
compiled functions, so the model and the controller exist in one copy only.

* :func:`loop_eval` — the loop at (t, x) for a reference already evaluated, in one of two
  modes: fresh (the controller evaluated on what it measures: x, or a measurement with
  sensor errors and delay) or held (zero-order hold between ticks: the plant side driven by
  the held command, the controller's own states by the measurement held at the tick).
  The fixed-step engine inlines it once into its RK4 step.
* :func:`loop_call` — the same as one compiled entry point for callers in Python (the
  adaptive engine), and :func:`closed_loop_eval`, the loop under continuous control.
* :func:`plant_side` — everything after the command: the actuator chain (instantaneous, or
  the motor lags whose speeds are states), wind (with the Dryden filter states),
  aerodynamics in air-relative velocity, time-varying forces and torques, the rigid body.

Models are switched by the flags of the true-plant array ``P`` (:mod:`quadtrack.layout`);
with every model off the loop is exactly the ideal vehicle's. Random inputs are read from
the noise buffer ``nz``, which the engines refresh when a hold interval starts, so every
RK4 stage of a step (and the adaptive engine between two boundaries) sees the same sample.
"""

from __future__ import annotations

import math

from .controllers.registry import law_held, law_output
from .jit import compiled_overload, kernel
from .layout import (
    IDRY,
    IMOT,
    IP,
    IPHI,
    IPSI,
    IQ,
    IR,
    ITHETA,
    IVX,
    IVY,
    IVZ,
    IX,
    IXC,
    IY,
    IZ,
    LIM_PITCH,
    LIM_POSITION,
    LIM_ROLL,
    LIM_SPEED,
    NPLANT,
    NZ_DRY,
    NZ_MOT,
    NZ_SENS,
    NZ_SENS_TRIG,
    P_AERO,
    P_DIST,
    P_MOT,
    P_SENS,
    P_WIND,
    STOP_COMMAND_NONFINITE,
    STOP_NONE,
    STOP_PITCH,
    STOP_POSITION,
    STOP_ROLL,
    STOP_SPEED,
    STOP_STATE_NONFINITE,
    V_ARM,
    V_KQ,
    V_KT,
)
from .model.actuator import (
    actuate,
    allocate_speeds_signed,
    allocation_priority,
    rotor_speed_limits,
)
from .model.aerodynamics import NAERO, aero_wrench
from .model.disturbances import NDIST, disturbance_at
from .model.flown import (
    K_AERO,
    K_DIST,
    K_DRYDEN,
    K_ENV,
    K_MOTORS,
    K_PRIORITY,
    K_WIND,
    K_WIND_GUST,
    K_WIND_SINE,
    Flown,
    FlownType,
    has_aero,
    has_disturbance,
    has_dryden,
    has_environment,
    has_motors,
    has_wind,
    known,
)
from .model.motors import MOT_RATE, motor_command, motor_derivative_rate
from .model.rotations import (
    attitude_trig,
    attitude_trig_shifted,
    body_to_earth,
    earth_to_body,
    rotation_rows_t,
)
from .model.rotors import wrench_from_squared_speeds_scalar
from .model.vehicle import plant_derivative_t
from .model.wind import NWIND, dryden_derivative, wind_velocity
from .references import reference_eval

MODE_FRESH = 0  # the controller evaluated at (t, x): command and controller-state derivatives
MODE_HELD = 1  # zero-order hold: command held, controller states integrate the held tick
#: MODE_FRESH at an RK4 stage whose rotor speeds nobody reads (not the logged sample): the
#: instantaneous actuator chain skips the reported speeds' square roots unless the
#: environment (rotor aerodynamics) reads them
MODE_STAGE = 2

# what the law reads (``measured`` of :func:`loop_eval`); a bool True is MEASURE_GIVEN
MEASURE_TRUTH = 0  # the state x itself
MEASURE_GIVEN = 1  # a measurement xm of its own (a zero-order-hold tick, maybe delayed)
MEASURE_NOISY = 2  # xm = x + the held sensor errors of nz (continuous control)


@kernel
def loop_call(mode, t, x, xm, measure_now, measured, x_tick, eval_ref, ref_kind, RP, ref,
              plant_model, P, C, O, nz, u_cmd, omega, u_act, dx, law, flown) -> None:
    """:func:`loop_eval` as one compiled entry point for callers in Python (the adaptive
    engine): optionally evaluates the reference into ``ref`` first (``eval_ref``) and fills
    the measurement ``xm`` from x (``measure_now``). One entry point, compiled once."""
    if eval_ref:
        reference_eval(ref_kind, RP, t, ref)
    if measure_now:
        sensor_read(flown, x, nz, xm)
    loop_eval(mode, t, x, xm, measured, x_tick, ref, plant_model, P, C, O, nz, u_cmd, omega,
              u_act, dx, law, flown)


def closed_loop_eval(t, x, xm, plant_model, P, C, O, ref_kind, RP, nz, ref, u_cmd, omega,
                     u_act, dx, law, flown=None) -> None:
    """ẋ of the full closed loop at (t, x) under continuous control; also fills ref, u_cmd,
    omega and u_act (``xm``: scratch for the measurement when sensors are on)."""
    measured = bool(P[P_SENS] > 0.5)
    loop_call(MODE_FRESH, float(t), x, xm, measured,
              MEASURE_NOISY if measured else MEASURE_TRUTH, x, True, ref_kind, RP, ref,
              plant_model, P, C, O, nz, u_cmd, omega, u_act, dx, law,
              Flown.of(P) if flown is None else flown)


@kernel(inline=True)
def measurement(x, nz, xm) -> None:
    """What the sensors report: xm[0:12] = x + the errors in the noise buffer (bias and
    white noise of the current sample), the controller's own states unchanged."""
    for i in range(NPLANT):
        xm[i] = x[i] + nz[NZ_SENS + i]
    for i in range(x.shape[0] - NPLANT):  # from 0: a range from NPLANT compiles to scatters
        xm[NPLANT + i] = x[NPLANT + i]


@kernel(inline=True)
def loop_eval(mode, t, x, xm, measured, x_tick, ref, plant_model, P, C, O, nz, u_cmd, omega,
              u_act, dx, law, flown) -> None:
    """ẋ of the closed loop at (t, x), every path through one call of each piece (each is
    inlined once, which keeps compile time down).

    ``law``: the controller's compiled law (:class:`~quadtrack.controllers.registry.Law`),
    resolved when the caller is compiled. MODE_FRESH: the controller is evaluated on ``xm``
    if ``measured`` (MEASURE_GIVEN: a tick's measurement, maybe delayed; MEASURE_NOISY:
    xm = x + the sensor errors held in ``nz``, whose attitude sines follow from x's by the
    angle sum) else on x (MEASURE_TRUTH), for the reference ``ref`` at t; it fills u_cmd
    and the controller-state derivatives, and the actuator chain fills omega and u_act.
    MODE_HELD (zero-order hold between ticks): the command u_cmd (and, without motor lags,
    omega and u_act) are the tick's; the controller's states integrate with the
    measurement x_tick and reference ``ref`` of the tick.
    """
    for i in range(x.shape[0] - IXC):  # a range from IXC compiled to scatters (2.5 % a run)
        dx[IXC + i] = 0.0
    # the attitude's sines once, for the controller and the plant (the stores to u and dx
    # in between would otherwise make the compiler reload x and take them again)
    tr = attitude_trig(x[IPHI], x[ITHETA], x[IPSI])
    fresh = mode != MODE_HELD
    if fresh:
        y = xm if measured else x
        ty = tr
        if measured == MEASURE_NOISY:  # the errors are constant: sines by the angle sum
            ty = attitude_trig_shifted(tr, (nz[NZ_SENS_TRIG], nz[NZ_SENS_TRIG + 1],
                                            nz[NZ_SENS_TRIG + 2], nz[NZ_SENS_TRIG + 3],
                                            nz[NZ_SENS_TRIG + 4], nz[NZ_SENS_TRIG + 5]))
        elif measured:
            ty = attitude_trig(xm[IPHI], xm[ITHETA], xm[IPSI])
        law_output(law, t, y, ty, ref, C, O, u_cmd, dx)
    else:
        held_law(flown, law, t, x_tick, x, ref, u_cmd, C, O, dx)
    plant_side(t, x, tr, fresh, mode == MODE_FRESH, plant_model, P, C, nz, u_cmd, omega, u_act,
               dx, flown)


@kernel(inline=True)
def plant_side(t, x, tr, fresh, report, plant_model, P, C, nz, u_cmd, omega, u_act, dx,
               flown) -> None:
    """Command → produced wrench → environment → ẋ of the plant and model states.

    ``fresh``: compute the instantaneous actuator chain (the controller was just evaluated);
    under zero-order hold without motors the held u_act and omega are used as they are.
    With motors the produced wrench always follows the motor states. ``report``: the
    rotor speeds are read (omega filled; see :data:`MODE_STAGE`). ``flown``
    (:class:`~quadtrack.model.flown.Flown`) selects at compile time what is compiled."""
    actuator_chain(flown, fresh, report, x, P, C, nz, u_cmd, omega, u_act, dx)
    fe, mb = environment_forces(flown, t, x, tr, omega, P, nz, dx)
    plant_derivative_t(plant_model, x, tr, u_act, P, fe, mb, dx)


def held_law(flown, law, t, x_tick, x, ref, u_cmd, C, O, dx) -> None:  # pragma: no cover
    """The law's zero-order-hold evaluation (:func:`~quadtrack.controllers.registry.law_held`)
    if ``flown`` compiles the hold, else NaN for the controller states' derivatives: a held
    evaluation in a loop compiled without it (an engine's bug) stops the run as non-finite,
    never silently (the model states' derivatives come after, from the plant side)."""
    raise NotImplementedError("compiled code only")


@compiled_overload(held_law)
def _held_law(flown, law, t, x_tick, x, ref, u_cmd, C, O, dx):
    if not isinstance(flown, FlownType):
        return None
    if flown.flown.held:
        def impl(flown, law, t, x_tick, x, ref, u_cmd, C, O, dx):
            law_held(law, t, x_tick, x, ref, u_cmd, C, O, dx)
    else:
        def impl(flown, law, t, x_tick, x, ref, u_cmd, C, O, dx):
            for i in range(dx.shape[0] - IXC):
                dx[IXC + i] = math.nan
    return impl


def actuator_chain(flown, fresh, report, x, P, C, nz, u_cmd, omega, u_act,
                   dx) -> None:  # pragma: no cover
    """The motor lags (:func:`motor_side`) if ``flown`` flies motors, else, on a fresh
    evaluation, the instantaneous chain (:func:`~quadtrack.model.actuator.actuate`; the
    speeds reported if ``report`` or if the environment, which reads them, is flown)."""
    raise NotImplementedError("compiled code only")


@compiled_overload(actuator_chain)
def _actuator_chain(flown, fresh, report, x, P, C, nz, u_cmd, omega, u_act, dx):
    if not isinstance(flown, FlownType):
        return None
    env = flown.flown.environment  # aerodynamics read the rotor speeds at every stage
    if flown.flown.motors:  # compiled with motors; P says whether this run has them
        def impl(flown, fresh, report, x, P, C, nz, u_cmd, omega, u_act, dx):
            priority = known(flown, K_PRIORITY, allocation_priority(P))
            if known(flown, K_MOTORS, has_motors(P)):
                motor_side(x, P, C, nz, u_cmd, omega, u_act, dx, priority)
            elif fresh:
                actuate(u_cmd, C, P, omega, u_act, report or env, priority)
    else:
        def impl(flown, fresh, report, x, P, C, nz, u_cmd, omega, u_act, dx):
            if fresh:  # C starts with the belief vehicle block
                actuate(u_cmd, C, P, omega, u_act, report or env,
                        known(flown, K_PRIORITY, allocation_priority(P)))
    return impl


def environment_forces(flown, t, x, tr, omega, P, nz, dx):  # pragma: no cover
    """(earth-frame force, body moment) of :func:`environment` if ``flown`` flies wind,
    aerodynamics or disturbances, else zeros (and nothing of it is compiled)."""
    raise NotImplementedError("compiled code only")


@compiled_overload(environment_forces)
def _environment_forces(flown, t, x, tr, omega, P, nz, dx):
    if not isinstance(flown, FlownType):
        return None
    if flown.flown.environment:
        def impl(flown, t, x, tr, omega, P, nz, dx):
            if known(flown, K_ENV, has_environment(P)):
                return environment(flown, t, x, tr, omega, P, nz, dx)
            return (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
    else:
        def impl(flown, t, x, tr, omega, P, nz, dx):
            return (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
    return impl


def sensor_read(flown, x, nz, xm) -> None:  # pragma: no cover
    """:func:`measurement` if ``flown`` flies sensor errors, else nothing."""
    raise NotImplementedError("compiled code only")


@compiled_overload(sensor_read)
def _sensor_read(flown, x, nz, xm):
    if not isinstance(flown, FlownType):
        return None
    if flown.flown.sensors:
        def impl(flown, x, nz, xm):
            measurement(x, nz, xm)
    else:
        def impl(flown, x, nz, xm):
            pass
    return impl


@kernel(inline=True)  # called, its eight arrays cost 4 % of a run with models
def motor_side(x, P, C, nz, u_cmd, omega, u_act, dx, priority) -> None:
    """Motor lags: the flight computer's allocation gives commanded speeds (desaturated if
    ``priority``); each motor follows its (noisy, clipped to the true limits) command with
    time constant τ_m; the rotors produce the wrench of the motor *states* with the true
    coefficients."""
    c0, c1, c2, c3 = allocate_speeds_signed(u_cmd, C, priority)
    wmin, wmax = rotor_speed_limits(P)
    cmd = motor_command((c0, c1, c2, c3), (nz[NZ_MOT], nz[NZ_MOT + 1], nz[NZ_MOT + 2],
                                            nz[NZ_MOT + 3]), P[P_MOT + 2], wmin, wmax)
    w = (x[IMOT], x[IMOT + 1], x[IMOT + 2], x[IMOT + 3])
    dx[IMOT], dx[IMOT + 1], dx[IMOT + 2], dx[IMOT + 3] = motor_derivative_rate(
        w, cmd, P[P_MOT + 1 + MOT_RATE])
    omega[0], omega[1], omega[2], omega[3] = w
    u_act[0], u_act[1], u_act[2], u_act[3] = wrench_from_squared_speeds_scalar(
        math.copysign(w[0] * w[0], w[0]), math.copysign(w[1] * w[1], w[1]),
        math.copysign(w[2] * w[2], w[2]), math.copysign(w[3] * w[3], w[3]), P)


@kernel(inline=True)  # called, 8 % of a run with every model (seven arguments' fields)
def environment(flown, t, x, tr, omega, P, nz, dx):
    """(earth-frame force [N], body moment [N m]) of the wind and aerodynamics and of the
    time-varying disturbances at (t, x); writes the Dryden filter derivatives into dx.
    Each part is tested per run, or known for every run (:func:`~.model.flown.known`)."""
    rows = rotation_rows_t(tr)
    fe0, fe1, fe2 = 0.0, 0.0, 0.0
    mb0, mb1, mb2 = 0.0, 0.0, 0.0
    wn, we, wd = 0.0, 0.0, 0.0
    if known(flown, K_WIND, has_wind(P)):
        wp = P[P_WIND + 1:P_WIND + 1 + NWIND]
        if known(flown, K_DRYDEN, has_dryden(P)):
            xd = (x[IDRY], x[IDRY + 1], x[IDRY + 2], x[IDRY + 3], x[IDRY + 4])
            (dx[IDRY], dx[IDRY + 1], dx[IDRY + 2], dx[IDRY + 3], dx[IDRY + 4]) = \
                dryden_derivative(xd, (nz[NZ_DRY], nz[NZ_DRY + 1], nz[NZ_DRY + 2]), wp)
        else:
            xd = (0.0, 0.0, 0.0, 0.0, 0.0)
        wn, we, wd = wind_velocity(t, xd, wp, known(flown, K_WIND_SINE, True),
                                   known(flown, K_WIND_GUST, True))
    if known(flown, K_AERO, has_aero(P)):
        vb = earth_to_body(rows, x[IVX] - wn, x[IVY] - we, x[IVZ] - wd)
        fx, fy, fz, mx, my, mz = aero_wrench(vb, (x[IP], x[IQ], x[IR]),
                                             (omega[0], omega[1], omega[2], omega[3]),
                                             P[V_ARM], P[V_KT], P[V_KQ],
                                             P[P_AERO + 1:P_AERO + 1 + NAERO])
        a0, a1, a2 = body_to_earth(rows, fx, fy, fz)
        fe0, fe1, fe2 = fe0 + a0, fe1 + a1, fe2 + a2
        mb0, mb1, mb2 = mb0 + mx, mb1 + my, mb2 + mz
    if known(flown, K_DIST, has_disturbance(P)):
        fx, fy, fz, tx, ty, tz = disturbance_at(t, P[P_DIST + 1:P_DIST + 1 + NDIST])
        b0, b1, b2 = earth_to_body(rows, tx, ty, tz)
        fe0, fe1, fe2 = fe0 + fx, fe1 + fy, fe2 + fz
        mb0, mb1, mb2 = mb0 + b0, mb1 + b1, mb2 + b2
    return (fe0, fe1, fe2), (mb0, mb1, mb2)


@kernel(forceinline=True)
def domain_check(x, ref, limits) -> int:
    """STOP_NONE inside the domain, else why not (:data:`quadtrack.layout.STOP_ROLL` …).

    ``limits`` = (roll, pitch [rad], position error [m], speed [m/s], …) (inf: no bound):
    the pitch limit guards the Euler-angle singularity of the plant's kinematics
    (θ = ±90°), the roll limit the controller's own domain (cθcφ = 0 for the paper's
    law; +inf for laws without one); the position error is taken against ``ref`` (the
    reference at the time of x), the speed is |v|. Without branches, the tests in that
    order of precedence (a non-finite state first): in the lane engine's loop over the
    runs each test is then a select across the lanes (with early returns that loop was
    not vectorised: 10 % of a lane batch).
    """
    finite = True
    for i in range(x.shape[0]):
        finite = finite & math.isfinite(x[i])
    # squared norms against squared bounds: no square root on the hot path (inf² = inf)
    ex, ey, ez = x[IX] - ref[0, 0], x[IY] - ref[1, 0], x[IZ] - ref[2, 0]
    vx, vy, vz = x[IVX], x[IVY], x[IVZ]
    code = STOP_NONE
    if vx * vx + vy * vy + vz * vz > limits[LIM_SPEED] * limits[LIM_SPEED]:
        code = STOP_SPEED
    if ex * ex + ey * ey + ez * ez > limits[LIM_POSITION] * limits[LIM_POSITION]:
        code = STOP_POSITION
    if abs(x[ITHETA]) >= limits[LIM_PITCH]:
        code = STOP_PITCH
    if abs(x[IPHI]) >= limits[LIM_ROLL]:
        code = STOP_ROLL
    return code if finite else STOP_STATE_NONFINITE


@kernel(inline=True)
def command_check(u) -> int:
    """STOP_NONE if the wrench command is finite, else STOP_COMMAND_NONFINITE (without
    branches, as :func:`domain_check`)."""
    finite = True
    for j in range(4):
        finite = finite & math.isfinite(u[j])
    return STOP_NONE if finite else STOP_COMMAND_NONFINITE
