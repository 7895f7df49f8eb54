"""Index layout of the flat float64 arrays that the compiled functions exchange.

Every compiled function (model, controller, engines) reads states, parameters and
references through these named indices, so the layout is stated exactly once.

State vector ``x`` (length :data:`NX`), SI units, NED earth frame::

    0-2   x, y, z          position of the centre of mass, earth frame [m]
    3-5   vx, vy, vz       velocity, earth frame [m/s]   (vz = ż, never read by the paper's law)
    6-8   phi, theta, psi  ZYX Euler angles (roll, pitch, yaw) [rad]
    9-11  p, q, r          body angular rates Ω [rad/s]
    12-23 controller states (the paper's law uses 12-14: ẑ2, σ11, σ12 of eq 12)
    24-27 rotor speeds ω1..ω4 [rad/s]   (present with a motor model: motors lag)
    28-32 Dryden filter states [m/s]    (present with Dryden turbulence)

A run's state has 24 entries, 28 with motors, 33 with turbulence (:func:`state_size`):
the model states are only carried when their model is on, so the ideal vehicle
integrates exactly what it did before they existed.

Reference array ``ref`` has shape (4, 5): rows x_d, y_d, z_d, ψ_d, columns the
derivative orders 0..4.

Vehicle parameter block (length :data:`NVEH`), used both for the true plant and
for the controller's belief of it::

    0 m [kg]   1 g [m/s²]   2-4 Jxx, Jyy, Jzz [kg m²]   5 arm ℓ [m]
    6 k_T = C_T π r⁴ ρ [N s²]   7 k_Q = C_Q π r⁵ ρ [N m s²]
    8 ω_min [rad/s]   9 ω_max [rad/s] (+inf: none)   10 reversible rotors (1.0) or not (0.0)
    11-13 constant external force on the body, earth frame [N] (wind, payload)
    14 allocation mode (0 clip, 1 attitude priority; the true vehicle's)
    15-16 the signed squared-speed range [s_lo, s_hi] of ω|ω| [rad²/s²] (from 8-10, packed
          once so the mixer's feasibility test is two comparisons per rotor)
    17 1/m   18-20 1/Jxx, 1/Jyy, 1/Jzz   21 1/(4k_T)   22 1/(2ℓk_T)   23 1/(4k_Q)
          (reciprocals of 0-7, packed once: each was a division at every evaluation, and a
          division of 8 lanes is the slowest instruction of the lane engine's stage)

True-plant parameter array ``P`` (what :meth:`quadtrack.Scenario.plant_array` packs): the
vehicle block above, then one block per model, each starting with an on flag (1.0/0.0)::

    P_MOT   motors (quadtrack.model.motors: τ_m, σ_ω, 1/τ_m)
    P_AERO  aerodynamics (quadtrack.model.aerodynamics.AeroParams)
    P_WIND  wind (quadtrack.model.wind.WindModel; its Dryden block has its own flag)
    P_DIST  time-varying force and torque (quadtrack.model.disturbances.Disturbance)
    P_SENS  sensor errors (quadtrack.model.sensors.SensorModel)
    P_STEPS hold intervals, in RK4 steps, of the turbulence forcing and of the sensor
            and motor noise (the control period), and the motor-noise seed

Noise buffer ``nz`` (the engines refresh it when a hold interval starts)::

    0-2 Dryden forcing   3-14 sensor errors (12 plant states)   15-18 motor-command noise

Run limits (a 5-tuple, :func:`quadtrack.closedloop.domain_check`): roll and pitch
limits [rad], bound on the position error [m], bound on the speed [m/s] (+inf
disables a bound), and the settling tolerance [m] of the metrics.
"""

from __future__ import annotations

# --- state -----------------------------------------------------------------
IX, IY, IZ = 0, 1, 2
IVX, IVY, IVZ = 3, 4, 5
IPHI, ITHETA, IPSI = 6, 7, 8
IP, IQ, IR = 9, 10, 11
NPLANT = 12
IXC = 12  # first controller state
NXC = 12  # controller state slots
NX = NPLANT + NXC  # the state of the ideal vehicle (no model states)
IMOT = NX  # rotor speeds (motor model)
NMOTS = 4
IDRY = IMOT + NMOTS  # Dryden filter states
NDRY = 5
NX_MAX = IDRY + NDRY


def state_size(motors: bool, turbulence: bool) -> int:
    """Entries of a run's state: the ideal vehicle's, then the motor and Dryden states."""
    return NX_MAX if turbulence else (IMOT + NMOTS if motors else NX)


STATE_NAMES = (
    "x", "y", "z", "vx", "vy", "vz", "phi", "theta", "psi", "p", "q", "r",
)

# --- reference -------------------------------------------------------------
NREF_OUT = 4  # x_d, y_d, z_d, psi_d
NREF_ORDER = 5  # derivative orders 0..4

# --- vehicle parameter block ----------------------------------------------
V_M, V_G, V_JXX, V_JYY, V_JZZ, V_ARM, V_KT, V_KQ = 0, 1, 2, 3, 4, 5, 6, 7
V_WMIN, V_WMAX, V_REVERSIBLE = 8, 9, 10
V_FEXT = 11  # 11, 12, 13
V_ALLOC = 14
V_S_LO, V_S_HI = 15, 16
V_IM = 17  # 1/m
V_IJXX, V_IJYY, V_IJZZ = 18, 19, 20  # 1/Jxx, 1/Jyy, 1/Jzz
V_IKT4, V_IKL2, V_IKQ4 = 21, 22, 23  # 1/(4 k_T), 1/(2 ℓ k_T), 1/(4 k_Q)
NVEH = 24

# --- true-plant parameter blocks after the vehicle block ----------------------
NMOT_BLOCK = 1 + 3  # flag + motors.NMOT
NAERO_BLOCK = 1 + 8  # flag + aerodynamics.NAERO
NWIND_BLOCK = 1 + 32  # flag + wind.NWIND
NDIST_BLOCK = 1 + 24  # flag + disturbances.NDIST
NSENS_BLOCK = 1 + 26  # flag + sensors.NSENSOR
P_MOT = NVEH
P_AERO = P_MOT + NMOT_BLOCK
P_WIND = P_AERO + NAERO_BLOCK
P_DIST = P_WIND + NWIND_BLOCK
P_SENS = P_DIST + NDIST_BLOCK
P_STEPS = P_SENS + NSENS_BLOCK  # wind steps, sensor steps, motor-noise seed
NP = P_STEPS + 3

# --- noise buffer ---------------------------------------------------------------
# sensors: the 12 errors (layout order), then sin e and cos e − 1 of the three attitude
# errors (φ, θ, ψ; zeros: no error), for the measured attitude's sines by the angle sum
NZ_DRY, NZ_SENS, NZ_MOT = 0, 3, 21
NZ_SENS_TRIG = NZ_SENS + 12
# then scratch for one run's sensor draw (sixteen normals in one 8-wide loop,
# model.sensors.measurement_noise_wide): not a sample, the lane engine leaves it zero
NZ_WORK = NZ_MOT + 4
NNZ = NZ_WORK + 16

# --- plant translational models -------------------------------------------
PLANT_EQ9 = 0  # the paper's eq (9): m Ẍ = R·[0, 0, -T_T] + m g e3
PLANT_RIGID = 1  # rigid body eq (6)-(7): m Ẍ = Rᵀ·[0, 0, -T_T] + m g e3
PLANT_MODELS = {"eq9": PLANT_EQ9, "rigid": PLANT_RIGID}

# --- simulation status -----------------------------------------------------
STATUS_OK = 0
STATUS_TILT = 1
STATUS_NONFINITE = 2
STATUS_DIVERGED = 3
STATUS_INTERRUPTED = 4
STATUS_SOLVER = 5
STATUS_RUNNING = -1
STATUS_NAMES = {
    STATUS_OK: "completed",
    STATUS_TILT: "tilt_limit",
    STATUS_NONFINITE: "non_finite",
    STATUS_DIVERGED: "diverged",
    STATUS_INTERRUPTED: "interrupted",
    STATUS_SOLVER: "solver_failed",
    STATUS_RUNNING: "running",
}

# --- why a run stopped (the compiled domain check returns one of these) ------
STOP_NONE = 0  # inside the domain / ran to the end
STOP_ROLL = 1  # |φ| reached its limit
STOP_PITCH = 2  # |θ| reached its limit
STOP_STATE_NONFINITE = 3  # a state became NaN or ±inf
STOP_COMMAND_NONFINITE = 4  # the controller commanded NaN or ±inf
STOP_POSITION = 5  # position error beyond simulation.max_position_error
STOP_SPEED = 6  # speed beyond simulation.max_speed
STOP_INTERRUPT = 7  # the user interrupted the run (SIGINT)
STOP_SOLVER = 8  # the adaptive solver failed (step size or work budget)
STOP_RUNNING = -1  # a segment of the run ended; the run goes on
#: The status each stop reason gives.
STOP_STATUS = {
    STOP_NONE: STATUS_OK,
    STOP_ROLL: STATUS_TILT,
    STOP_PITCH: STATUS_TILT,
    STOP_STATE_NONFINITE: STATUS_NONFINITE,
    STOP_COMMAND_NONFINITE: STATUS_NONFINITE,
    STOP_POSITION: STATUS_DIVERGED,
    STOP_SPEED: STATUS_DIVERGED,
    STOP_INTERRUPT: STATUS_INTERRUPTED,
    STOP_SOLVER: STATUS_SOLVER,
}
#: Limits tuple slots.
LIM_ROLL, LIM_PITCH, LIM_POSITION, LIM_SPEED, LIM_SETTLE = 0, 1, 2, 3, 4
