"""Lumped aerodynamic wrench of a quadrotor in air-relative motion (beyond the ideal rotor).

The model is the one documented for RotorPy (Folk, Paulos & Kumar 2023, "RotorPy: A
Python-based multirotor simulator with aerodynamics for education and research",
arXiv:2306.04485, and its vehicle documentation): lumped-parameter forms of effects
described e.g. by Hoffmann, Huang, Waslander & Tomlin (2007, "Quadrotor helicopter
flight dynamics and control: theory and experiment", AIAA GNC), Mahony, Kumar & Corke
(2012, "Multirotor aerial vehicles", IEEE RAM) and Kai, Allibert, Hua & Hamel (2017,
"Nonlinear feedback control of quadrotors exploiting first-order drag effects", IFAC),
with one coefficient each. Everything is written here in this package's body frame
(x forward, y right, z down) with the plus layout of :mod:`quadtrack.model.rotors`;
RotorPy writes the same physical vectors in a z-up body frame, so its e3 is −z_b here.

Air velocity. With wind w_e (earth frame), the vehicle's air-relative velocity in the
body frame is v_a = R (v − w_e) (R of eq 3, :func:`air_velocity_body`); the hub of rotor
i at r_i moves through the air with v_i = v_a + Ω × r_i = (u_i, v_i, w_i). Hubs:
r_1 = (0, ℓ, −h), r_2 = (ℓ, 0, −h), r_3 = (0, −ℓ, −h), r_4 = (−ℓ, 0, −h), h the height of
the rotor plane above the centre of mass (RotorPy's parameter files: h = 0).

Effects (coefficients of :class:`AeroParams`, all ≥ 0 except k_flap and h):

* parasitic (frame) drag at the centre of mass, quadratic per body axis:
  D = −|v_a| diag(c_Dx, c_Dy, c_Dz) v_a;
* rotor drag (H-force; RotorPy's lumped rotor drag, induced and translational drag) at
  hub i, in the rotor plane, linear in ω_i and the in-plane hub air velocity:
  H_i = −k_d ω_i (u_i, v_i, 0);
* induced inflow, an axial hub velocity changes the thrust: RotorPy's −k_z ω_i v_z,i
  with v_z,i along its up axis = +k_z ω_i w_i here (w_i > 0: the hub descends relative
  to the air → more thrust; climbing, w_i < 0 → less);
* translational lift: + k_h (u_i² + v_i²) on the thrust of rotor i;
* blade flapping, a moment at hub i: RotorPy's M_flap,i = −k_flap ω_i (v_i × e3_up),
  which here reads M_flap,i = k_flap ω_i (v_i × e3) = k_flap ω_i (v_i, −u_i, 0).
  Sign: with k_flap > 0 a forward air speed (u_i > 0) gives a nose-down moment and a
  rightward one a right roll, i.e. the moment tilts the vehicle *towards* its
  air-relative motion. The flap-back of a rotor disc (Hoffmann et al. 2007) tilts the
  disc away from the relative wind, whose hub moment tilts the vehicle *away* from its
  motion: that is k_flap < 0 in this form. The sign is left to the user (any finite
  k_flap is accepted; RotorPy's shipped parameter files use k_flap = 0).

Thrust of rotor i: T_i = k_T ω_i² + ΔT_i, ΔT_i = k_z ω_i w_i + k_h (u_i² + v_i²), along
−z_b at the hub. The reactive moments k_Q ω_i² are unchanged. :func:`aero_wrench`
returns the body-frame force and the moment about the centre of mass that these
effects *add* to the ideal rotor wrench: D + Σ(H_i − ΔT_i e3), and
Σ r_i × (H_i − ΔT_i e3) + Σ M_flap,i. With h = 0 the moments of ΔT_i are
(ℓ(ΔT_3 − ΔT_1), ℓ(ΔT_2 − ΔT_4)) as in eq (8), and the H-forces, acting in the plane of
the centre of mass, only give a yaw moment. ω_i ≥ 0 is assumed (non-reversible rotors).

Aerodynamic parameter block (length :data:`NAERO`, :meth:`AeroParams.to_array`)::

    0-2 c_Dx, c_Dy, c_Dz [N/(m/s)²]   3 k_d [N/(rad/s · m/s)]   4 k_z [N/(rad/s · m/s)]
    5 k_h [N/(m/s)²]   6 k_flap [N m/(rad/s · m/s)]   7 h, rotor plane above the CoM [m]
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields

import numpy as np

from ..jit import kernel
from ..validation import require_finite, require_nonnegative
from .rotations import rotation_rows

AE_CDX, AE_CDY, AE_CDZ = 0, 1, 2
AE_KD = 3
AE_KZ = 4
AE_KH = 5
AE_KFLAP = 6
AE_HUB = 7
NAERO = 8

_NONNEGATIVE = ("c_Dx", "c_Dy", "c_Dz", "k_d", "k_z", "k_h")


@dataclass(frozen=True)
class AeroParams:
    """Aerodynamic coefficients of one vehicle (Folk et al. 2023); all zero = ideal vehicle."""

    c_Dx: float = 0.0  #: parasitic drag along x_b [N/(m/s)²]
    c_Dy: float = 0.0  #: parasitic drag along y_b [N/(m/s)²]
    c_Dz: float = 0.0  #: parasitic drag along z_b [N/(m/s)²]
    k_d: float = 0.0  #: rotor drag (H-force) [N/(rad/s · m/s)] = [kg/rad]
    k_z: float = 0.0  #: induced inflow [N/(rad/s · m/s)] = [kg/rad]
    k_h: float = 0.0  #: translational lift [N/(m/s)²] = [kg/m]
    k_flap: float = 0.0  #: blade-flapping moment [N m/(rad/s · m/s)] = [kg m/rad], any sign
    hub_height: float = 0.0  #: h, rotor plane above the centre of mass (along −z_b) [m]

    def __post_init__(self) -> None:
        for name in _NONNEGATIVE:
            object.__setattr__(self, name, require_nonnegative(f"aero.{name}",
                                                               getattr(self, name)))
        for name in ("k_flap", "hub_height"):
            object.__setattr__(self, name, require_finite(f"aero.{name}", getattr(self, name)))

    @classmethod
    def typical(cls) -> AeroParams:
        """Order-of-magnitude coefficients for a vehicle of Table 1's size (0.74 kg, 0.25 m
        arms, hover at ≈ 48 rad/s), not identified from data: parasitic drag ½ρC_dA with
        ρ = 1.2 kg/m³, C_d ≈ 1, A ≈ 0.04 m² side-on and 0.1 m² from above; rotor drag and
        inflow of ≈ 0.05 N per rotor at hover speed and 5 m/s of air; translational lift
        ≈ 0.025 N per rotor at 5 m/s; no flapping. What a study of wind needs when the real
        coefficients are unknown; replace with identified ones when they are known."""
        return cls(c_Dx=0.024, c_Dy=0.024, c_Dz=0.06, k_d=2e-4, k_z=2e-4, k_h=1e-3)

    @property
    def is_ideal(self) -> bool:
        """True when every coefficient is zero (the wrench is then exactly zero)."""
        return all(getattr(self, n) == 0.0 for n in (*_NONNEGATIVE, "k_flap"))

    def replace(self, **changes) -> AeroParams:
        """A copy with some fields changed (validated)."""
        d = asdict(self)
        d.update(changes)
        return AeroParams(**d)

    def to_array(self) -> np.ndarray:
        """Pack into the flat block of the module docstring (index constants ``AE_*``)."""
        a = np.zeros(NAERO)
        a[AE_CDX], a[AE_CDY], a[AE_CDZ] = self.c_Dx, self.c_Dy, self.c_Dz
        a[AE_KD], a[AE_KZ], a[AE_KH] = self.k_d, self.k_z, self.k_h
        a[AE_KFLAP], a[AE_HUB] = self.k_flap, self.hub_height
        return a

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in fields(cls))


@kernel
def air_velocity_body(phi: float, theta: float, psi: float, v, wind):
    """v_a = R(ε)(v − w_e): air-relative velocity in the body frame [m/s].

    ``v`` (vehicle) and ``wind`` are earth-frame (NED) 3-tuples [m/s]."""
    r0, r1, r2 = rotation_rows(phi, theta, psi)
    dx, dy, dz = v[0] - wind[0], v[1] - wind[1], v[2] - wind[2]
    return (r0[0] * dx + r0[1] * dy + r0[2] * dz,
            r1[0] * dx + r1[1] * dy + r1[2] * dz,
            r2[0] * dx + r2[1] * dy + r2[2] * dz)


@kernel
def parasitic_drag(u: float, v: float, w: float, cdx: float, cdy: float, cdz: float):
    """D = −|v_a| diag(c_Dx, c_Dy, c_Dz) v_a [N], body frame, at the centre of mass."""
    s = math.sqrt(u * u + v * v + w * w)
    return (-s * cdx * u, -s * cdy * v, -s * cdz * w)


@kernel
def rotor_aero(x: float, y: float, z: float, om: float, u: float, v: float, w: float,
               p: float, q: float, r: float, kd: float, kz: float, kh: float, kf: float):
    """Additional wrench of one rotor with hub at r = (x, y, z) [m] and speed ω = ``om``
    [rad/s], vehicle air velocity (u, v, w) [m/s] and rates (p, q, r) [rad/s].

    Returns (Fx, Fy, Fz, Mx, My, Mz) [N, N m]: H-force and thrust change ΔT at the hub
    (force and its moment r × F) plus the flapping moment."""
    # hub air velocity v_i = v_a + Ω × r_i
    ui = u + (q * z - r * y)
    vi = v + (r * x - p * z)
    wi = w + (p * y - q * x)
    dT = kz * om * wi + kh * (ui * ui + vi * vi)
    fx = -kd * om * ui
    fy = -kd * om * vi
    fz = -dT
    kfo = kf * om
    return (fx, fy, fz,
            y * fz - z * fy + kfo * vi,
            z * fx - x * fz - kfo * ui,
            x * fy - y * fx)


@kernel(inline=True)  # called, its six arguments cost 10 % of a run with every model
def aero_wrench(v_air_b, pqr, omega, arm: float, k_T: float, k_Q: float, params):
    """Additional body-frame wrench (Fx, Fy, Fz, Mx, My, Mz) [N, N m] about the centre of
    mass, relative to the ideal rotor model (module docstring; Folk et al. 2023).

    ``v_air_b``: v_a = R(v − w_e) [m/s]; ``pqr``: Ω [rad/s]; ``omega``: (ω1..ω4) [rad/s];
    ``arm``: ℓ [m]; ``params``: :meth:`AeroParams.to_array`. ``k_T``, ``k_Q`` (the ideal
    rotor's T = k_T ω², Q = k_Q ω²) are not used by this lumped model, whose terms add to
    the ideal wrench; they are part of the interface. All coefficients zero → exact
    zeros. Allocation-free."""
    u, v, w = v_air_b[0], v_air_b[1], v_air_b[2]
    p, q, r = pqr[0], pqr[1], pqr[2]
    kd, kz, kh, kf = params[AE_KD], params[AE_KZ], params[AE_KH], params[AE_KFLAP]
    z = -params[AE_HUB]
    dx, dy, dz = parasitic_drag(u, v, w, params[AE_CDX], params[AE_CDY], params[AE_CDZ])
    a = rotor_aero(0.0, arm, z, omega[0], u, v, w, p, q, r, kd, kz, kh, kf)
    b = rotor_aero(arm, 0.0, z, omega[1], u, v, w, p, q, r, kd, kz, kh, kf)
    c = rotor_aero(0.0, -arm, z, omega[2], u, v, w, p, q, r, kd, kz, kh, kf)
    d = rotor_aero(-arm, 0.0, z, omega[3], u, v, w, p, q, r, kd, kz, kh, kf)
    return (dx + ((a[0] + c[0]) + (b[0] + d[0])),
            dy + ((a[1] + c[1]) + (b[1] + d[1])),
            dz + ((a[2] + c[2]) + (b[2] + d[2])),
            (a[3] + c[3]) + (b[3] + d[3]),
            (a[4] + c[4]) + (b[4] + d[4]),
            (a[5] + c[5]) + (b[5] + d[5]))
