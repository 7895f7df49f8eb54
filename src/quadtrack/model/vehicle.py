"""6-DOF rotorcraft model (Section II): parameters of Table 1 and the plant ODE.

Two translational plants, selected by name (SPEC "The paper's own errata"):

* ``"eq9"``   the paper's eq (9): m Ẍ = R·[0, 0, −T_T]ᵀ + m g e3;
* ``"rigid"`` the rigid-body eq (6)-(7): m Ẍ = Rᵀ·[0, 0, −T_T]ᵀ + m g e3.

Both share the rotational dynamics J Ω̇ + Ω × JΩ = M_b (eq 2) and the kinematics
ε̇ = W⁻¹Ω (eq 4). An optional constant earth-frame force models wind or a payload.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields

import numpy as np

from ..jit import kernel
from ..layout import (
    IP,
    IPHI,
    IPSI,
    IQ,
    IR,
    ITHETA,
    IVX,
    IVY,
    IVZ,
    NVEH,
    PLANT_EQ9,
    PLANT_MODELS,
    V_ALLOC,
    V_ARM,
    V_FEXT,
    V_G,
    V_IJXX,
    V_IJYY,
    V_IJZZ,
    V_IKL2,
    V_IKQ4,
    V_IKT4,
    V_IM,
    V_JXX,
    V_JYY,
    V_JZZ,
    V_KQ,
    V_KT,
    V_M,
    V_REVERSIBLE,
    V_S_HI,
    V_S_LO,
    V_WMAX,
    V_WMIN,
)
from ..validation import (
    ConfigError,
    require_bool,
    require_choice,
    require_nonnegative,
    require_positive,
    require_vector,
)
from .actuator import rotor_speed_limits
from .allocation import ALLOCATION_MODES
from .rotations import attitude_trig, euler_rates_t


@dataclass(frozen=True)
class VehicleParams:
    """Physical parameters of the vehicle; defaults are Table 1 of the paper.

    Rotor coefficients follow T_i = C_T π r⁴ ρ ω_i² and Q_i = C_Q π r⁵ ρ ω_i².
    Rotors cannot reverse by default: ω ∈ [ω_min, ω_max] with ω_min = 0 and ω_max = ∞
    unless given. ``reversible_rotors = True`` is the ideal actuator of a paper
    analysis: ω² < 0 gives negative thrust, |ω| ≤ ω_max (ω_min must then be unset).
    """

    mass: float = 0.74  #: m [kg]
    gravity: float = 9.81  #: g [m/s²]
    Jxx: float = 0.004  #: moment of inertia about x_b [kg m²]
    Jyy: float = 0.004  #: moment of inertia about y_b [kg m²]
    Jzz: float = 0.0084  #: moment of inertia about z_b [kg m²]
    arm: float = 0.25  #: ℓ, rotor axis to centre of mass [m]
    rotor_radius: float = 0.15  #: r [m]
    air_density: float = 1.0  #: ρ [kg/m³]
    C_T: float = 0.5  #: thrust coefficient
    C_Q: float = 0.1  #: reactive-moment coefficient
    omega_min: float | None = None  #: lowest rotor speed [rad/s], None = 0
    omega_max: float | None = None  #: highest rotor speed [rad/s], None = unlimited
    #: a constant push on the vehicle from outside, earth frame NED [N] (the controller's default
    #: belief does not know of it)
    external_force: tuple[float, float, float] = field(default=(0.0, 0.0, 0.0))
    reversible_rotors: bool = False  #: True: ω² < 0 allowed (ideal actuator, negative thrust)
    #: the flight computer's mixer (read from the true vehicle; it allocates within the
    #: belief's limits): "attitude_priority" (desaturation keeping roll/pitch, then
    #: collective, then yaw, as autopilots do) or "clip" (exact inverse, rotors clip)
    allocation: str = "attitude_priority"

    def __post_init__(self) -> None:
        for name in ("mass", "gravity", "Jxx", "Jyy", "Jzz", "arm", "rotor_radius",
                     "air_density", "C_T", "C_Q"):
            object.__setattr__(self, name, require_positive(f"vehicle.{name}",
                                                            getattr(self, name)))
        if self.omega_min is not None:
            object.__setattr__(self, "omega_min",
                               require_nonnegative("vehicle.omega_min", self.omega_min))
        if self.omega_max is not None:
            object.__setattr__(self, "omega_max",
                               require_positive("vehicle.omega_max", self.omega_max))
        object.__setattr__(self, "reversible_rotors",
                           require_bool("vehicle.reversible_rotors", self.reversible_rotors))
        require_choice("vehicle.allocation", self.allocation, ALLOCATION_MODES)
        if self.reversible_rotors and self.omega_min is not None:
            raise ConfigError("vehicle.omega_min: reversible rotors have no lowest speed "
                              "(|ω| ≤ omega_max); unset it or set reversible_rotors = false")
        if (self.omega_min is not None and self.omega_max is not None
                and self.omega_min >= self.omega_max):
            raise ConfigError(
                f"vehicle.omega_min must be < vehicle.omega_max, got {self.omega_min} >= "
                f"{self.omega_max}"
            )
        object.__setattr__(self, "external_force",
                           require_vector("vehicle.external_force", self.external_force, 3))

    @property
    def k_t(self) -> float:
        """Thrust constant C_T π r⁴ ρ [N s²]."""
        return self.C_T * math.pi * self.rotor_radius**4 * self.air_density

    @property
    def k_q(self) -> float:
        """Reactive-moment constant C_Q π r⁵ ρ [N m s²]."""
        return self.C_Q * math.pi * self.rotor_radius**5 * self.air_density

    @property
    def rotor_speed_range(self) -> tuple[float, float]:
        """(lowest, highest) rotor speed [rad/s]: [ω_min or 0, ω_max or ∞], or [−ω_max, ω_max]
        for reversible rotors (:func:`quadtrack.model.actuator.rotor_speed_limits`)."""
        lo, hi = _speed_limits(self.to_array())
        return float(lo), float(hi)

    @property
    def hover_rotor_speed(self) -> float:
        """ω at which four equal rotors carry m g [rad/s]."""
        return math.sqrt(self.mass * self.gravity / (4.0 * self.k_t))

    def replace(self, **changes) -> VehicleParams:
        """A copy with some fields changed (validated)."""
        d = asdict(self)
        d.update(changes)
        d["external_force"] = tuple(d["external_force"])
        return VehicleParams(**d)

    def to_array(self) -> np.ndarray:
        """Pack into the flat block the compiled functions read (see :mod:`quadtrack.layout`)."""
        a = np.zeros(NVEH)
        a[V_M], a[V_G] = self.mass, self.gravity
        a[V_JXX], a[V_JYY], a[V_JZZ] = self.Jxx, self.Jyy, self.Jzz
        a[V_ARM], a[V_KT], a[V_KQ] = self.arm, self.k_t, self.k_q
        a[V_WMIN] = 0.0 if self.omega_min is None else self.omega_min
        a[V_WMAX] = np.inf if self.omega_max is None else self.omega_max
        a[V_REVERSIBLE] = 1.0 if self.reversible_rotors else 0.0
        a[V_ALLOC] = ALLOCATION_MODES[self.allocation]
        lo, hi = _speed_limits(a)
        a[V_S_LO], a[V_S_HI] = lo * abs(lo), hi * abs(hi)
        a[V_FEXT:V_FEXT + 3] = self.external_force
        pack_reciprocals(a)
        return a

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in fields(cls))


def pack_reciprocals(a: np.ndarray) -> np.ndarray:
    """Fill the reciprocals of vehicle block ``a`` (1/m, 1/J, the inverse mixer's
    1/(4k_T), 1/(2ℓk_T), 1/(4k_Q); :mod:`quadtrack.layout`) from its parameters, in place.
    The same IEEE divisions the compiled code did at every evaluation, done once: results
    unchanged to the last bit."""
    a[V_IM] = 1.0 / a[V_M]
    a[V_IJXX], a[V_IJYY], a[V_IJZZ] = 1.0 / a[V_JXX], 1.0 / a[V_JYY], 1.0 / a[V_JZZ]
    kt, kq, arm = a[V_KT], a[V_KQ], a[V_ARM]
    a[V_IKT4], a[V_IKL2], a[V_IKQ4] = 1.0 / (4.0 * kt), 1.0 / (2.0 * arm * kt), 1.0 / (4.0 * kq)
    return a


_speed_limits = rotor_speed_limits.py_func  # the same source, in Python (no compilation)


def plant_model_code(name: str) -> int:
    """Integer code of a translational plant model, by name ('eq9' or 'rigid')."""
    return PLANT_MODELS[require_choice("plant.model", name, PLANT_MODELS)]


@kernel
def thrust_acceleration(model: int, phi: float, theta: float, psi: float, thrust: float,
                        mass: float):
    """Earth-frame acceleration of the total thrust T_T, (ax, ay, az) [m/s²].

    ``model`` 0: eq (9), R·[0,0,−T_T]/m; 1: rigid body, Rᵀ·[0,0,−T_T]/m (eq 6-7).
    """
    return thrust_acceleration_t(model, attitude_trig(phi, theta, psi), thrust, 1.0 / mass)


@kernel
def thrust_acceleration_t(model: int, tr, thrust: float, inv_mass: float):
    """:func:`thrust_acceleration` from the attitude trig tuple (sφ, cφ, sθ, cθ, sψ, cψ)
    and 1/m [1/kg] (the vehicle block's V_IM)."""
    sf, cf, st, ct, sp, cp = tr
    a = thrust * inv_mass
    if model == PLANT_EQ9:
        return (a * st, -a * ct * sf, -a * ct * cf)
    return (-a * (cp * st * cf + sp * sf), -a * (sp * st * cf - cp * sf), -a * ct * cf)


@kernel
def rigid_body_rotation(p: float, q: float, r: float, L: float, M: float, N: float, veh):
    """Ω̇ from J Ω̇ + Ω × JΩ = M_b (eq 2), J = diag(Jxx, Jyy, Jzz)."""
    jx, jy, jz = veh[V_JXX], veh[V_JYY], veh[V_JZZ]
    # multiply by 1/J, packed with the block (a division at every evaluation was not free)
    return (
        (L - (jz - jy) * q * r) * veh[V_IJXX],
        (M - (jx - jz) * p * r) * veh[V_IJYY],
        (N - (jy - jx) * p * q) * veh[V_IJZZ],
    )


ZERO3 = (0.0, 0.0, 0.0)


@kernel
def plant_derivative(model: int, x, wrench, veh, dx) -> None:
    """ẋ of the 12 plant states (layout of :mod:`quadtrack.layout`) under wrench (T_T, L, M, N).

    Writes dx[0:12]; the wrench is the one the rotors actually produce.
    """
    plant_derivative_t(model, x, attitude_trig(x[IPHI], x[ITHETA], x[IPSI]), wrench, veh,
                       ZERO3, ZERO3, dx)


@kernel
def plant_derivative_t(model: int, x, tr, wrench, veh, fe, mb, dx) -> None:
    """:func:`plant_derivative` with the attitude trig tuple ``tr`` of x's Euler angles given,
    and the forces of the environment: ``fe`` an earth-frame force [N] and ``mb`` a body
    moment [N m] (3-tuples: aerodynamics, disturbances) on top of the rotors' wrench and the
    vehicle's constant external force."""
    p, q, r = x[IP], x[IQ], x[IR]
    im = veh[V_IM]
    ax, ay, az = thrust_acceleration_t(model, tr, wrench[0], im)
    dx[0] = x[IVX]
    dx[1] = x[IVY]
    dx[2] = x[IVZ]
    dx[3] = ax + (veh[V_FEXT] + fe[0]) * im
    dx[4] = ay + (veh[V_FEXT + 1] + fe[1]) * im
    dx[5] = az + veh[V_G] + (veh[V_FEXT + 2] + fe[2]) * im
    dx[6], dx[7], dx[8] = euler_rates_t(tr, p, q, r)
    dx[9], dx[10], dx[11] = rigid_body_rotation(p, q, r, wrench[1] + mb[0], wrench[2] + mb[1],
                                                wrench[3] + mb[2], veh)
