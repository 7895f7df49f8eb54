"""Full-state variant of the paper's law: ż is measured, so the altitude loop needs no
estimator (a baseline for what the velocity-free estimator of eq (12) costs).

Altitude, with z1 = z − z_d and z2 = ż − ż_d::

    s   = k_p z1 + k_d z2 + g − z̈_d,        T_T = m γ+(s) / (cθ cφ)       (cf. eq 11)

so that z̈1 = g − γ+(s) − z̈_d = −k_p z1 − k_d z2 wherever γ+(s) = s. Because ż is
measured, γ̇+ and γ̈+ (which Remark 1 must drop) are exact here:

    ṡ = k_p z2 + k_d(−γ+ + g − z̈_d) − z_d⁽³⁾,                γ̇+ = γ+'(s) ṡ
    s̈ = k_p(−γ+ + g − z̈_d) + k_d(−γ̇+ − z_d⁽³⁾) − z_d⁽⁴⁾,      γ̈+ = γ+''(s) ṡ² + γ+'(s) s̈

(using z̈ = g − cθcφ T_T/m, true for both plant models). ``PaperOptions.gamma_dot``
selects 0 (drop, as Remark 1), 1 (γ̇+) or 2 (γ̇+ and γ̈+, the default here). The planar
law (16), the yaw law and the attitude cancellation are the paper's compiled functions
(:func:`~quadtrack.controllers.planar.planar_torques`,
:func:`~quadtrack.controllers.paper.attitude_cancellation`), called unchanged; the
bounded function is :func:`~quadtrack.controllers.saturation.gamma_plus`.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields

import numpy as np

from ..jit import kernel
from ..layout import V_G, V_M
from ..model.rotations import attitude_trig
from ..validation import ConfigError, reject_unknown
from .base import Controller
from .paper import (
    G_DELTA,
    G_KAX,
    G_KD,
    G_KDPSI,
    G_KDX,
    G_KJX,
    G_KP,
    G_KPPSI,
    G_KPX,
    G_SIGMA,
    O_CANCEL,
    O_DESIGN,
    O_FF,
    O_GAMMA,
    O_GDOT,
    O_YAW,
    PaperGains,
    PaperOptions,
    attitude_cancellation,
)
from .planar import planar_torques
from .registry import Law, paper_measurement
from .saturation import gamma_plus

CTRL_FULLSTATE = 3
#: PaperOptions fields this law uses (estimator_init has no meaning without an estimator).
OPTION_FIELDS = ("gamma", "design", "yaw", "cancellation", "feedforward", "gamma_dot")


@kernel
def fullstate_altitude(z1: float, z2: float, ref, C, O):
    """(γ+, γ̇+, γ̈+) of the full-state altitude law; rates up to order O[O_GDOT]."""
    g = C[V_G]
    s = C[G_KP] * z1 + C[G_KD] * z2 + g - ref[2, 2]
    gam, dgam, ddgam = gamma_plus(s, C[G_SIGMA], C[G_DELTA], O[O_GAMMA])
    order = O[O_GDOT]
    if order <= 0:
        return gam, 0.0, 0.0
    zdd1 = -gam + g - ref[2, 2]
    sd = C[G_KP] * z2 + C[G_KD] * zdd1 - ref[2, 3]
    gdot = dgam * sd
    if order == 1:
        return gam, gdot, 0.0
    sdd = C[G_KP] * zdd1 + C[G_KD] * (-gdot - ref[2, 3]) - ref[2, 4]
    return gam, gdot, ddgam * sd * sd + dgam * sdd


@kernel
def fullstate_output(y, vz, ref, C, O, u) -> None:
    """Wrench u = (T_T, L, M, N) from the paper's measurement y (no ż) plus the measured ż.

    C: belief vehicle block + :class:`PaperGains` (Γ unused); O: PaperOptions array (kind 3).
    """
    z1 = y[2] - ref[2, 0]
    z2 = vz - ref[2, 1]
    gam, gdot, gddot = fullstate_altitude(z1, z2, ref, C, O)
    trig = attitude_trig(y[5], y[6], y[7])
    u[0] = C[V_M] * gam / (trig[1] * trig[3])
    ff4 = 1.0 if O[O_FF] else 0.0
    tp, tq, tr = planar_torques(O[O_DESIGN], O[O_YAW], y, trig, ref, gam, gdot, gddot, ff4,
                                C[G_KPX], C[G_KDX], C[G_KAX], C[G_KJX], C[G_KPPSI], C[G_KDPSI])
    u[1], u[2], u[3] = attitude_cancellation(y[8], y[9], y[10], tp, tq, tr, C, O[O_CANCEL] == 1)


@dataclass(frozen=True)
class FullStatePaperController(Controller):
    """The paper's planar and yaw laws with a full-state altitude law (kind 3).

    Reuses :class:`PaperGains` (Γ11..Γ13 unused) and :class:`PaperOptions`
    (``estimator_init`` unused); default ``gamma_dot = 2`` (exact, ż is measured).

    >>> ctrl = FullStatePaperController(options=PaperOptions(design="rigid", gamma_dot=2))
    """

    gains: PaperGains = field(default_factory=PaperGains)
    options: PaperOptions = field(default_factory=lambda: PaperOptions(gamma_dot=2))

    kind = CTRL_FULLSTATE
    n_states = 0
    name = "paper_fullstate"
    state_names = ()

    def gain_array(self) -> np.ndarray:
        return self.gains.to_array()

    def option_array(self) -> np.ndarray:
        return self.options.to_array(self.kind)

    @classmethod
    def from_config(cls, table: dict) -> FullStatePaperController:
        """[controller] table: type = "paper_fullstate", options of PaperOptions except
        estimator_init (default gamma_dot = 2), [controller.gains] as for "paper"."""
        reject_unknown("controller", table, ["type", "gains", *OPTION_FIELDS])
        gains = table.get("gains", {})
        if not isinstance(gains, dict):
            raise ConfigError("controller.gains must be a table")
        reject_unknown("controller.gains", gains, [f.name for f in fields(PaperGains)])
        opts = {"gamma_dot": 2, **{k: v for k, v in table.items() if k in OPTION_FIELDS}}
        return cls(gains=PaperGains(**gains), options=PaperOptions(**opts))

    def describe(self) -> dict:
        opts = {k: v for k, v in self.options.as_dict().items() if k in OPTION_FIELDS}
        return {"name": self.name, "gains": asdict(self.gains), "options": opts}


@kernel(forceinline=True)
def fullstate_law_output(t, y, ty, ref, C, O, u, dx) -> None:
    """The full-state law for the engines (:mod:`.registry`); it has no states."""
    fullstate_output(paper_measurement(y), y[5], ref, C, O, u)


#: The full-state paper law in the registry of compiled laws.
FULLSTATE_LAW = Law("quadtrack.paper_fullstate", fullstate_law_output)
FullStatePaperController.law = FULLSTATE_LAW
