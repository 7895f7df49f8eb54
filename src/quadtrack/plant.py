"""The open plant: f(t, x, u; params), open-loop simulation, linearization, python-control.

State x (12): x, y, z, vx, vy, vz (earth frame NED), φ, θ, ψ (ZYX Euler), p, q, r (body
rates) — the first 12 entries of the engines' state (:mod:`quadtrack.layout`). Input u (4):
``input = "wrench"``: (T_T [N], L, M, N [N m]) applied as the rotors' wrench;
``input = "rotor_speeds"``: ω1..ω4 [rad/s] (rotor order of eq 8), clipped to the vehicle's
limits and turned into the wrench with its rotor constants (eq 8). f is the compiled
plant of every engine (:func:`quadtrack.model.vehicle.plant_derivative`: eqs 2, 4 and
6-7 or 9, with the vehicle's constant external force); the environment models (motors,
drag, wind, sensors) belong to the closed loop of a :class:`~quadtrack.Scenario`.

:func:`linearize` gives A = ∂f/∂x, B = ∂f/∂u by central differences of that same f, about
:meth:`Plant.hover` or any :meth:`Plant.trim` point of a trajectory (the flat-output
state and input that fly the reference exactly, rigid-body plant), or any (x, u) you give.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np

from .controllers.geometric import desired_frame, unit_with_derivatives
from .jit import kernel
from .layout import NPLANT, STATE_NAMES, V_REVERSIBLE, V_WMAX, V_WMIN
from .model.actuator import applied_square
from .model.rotors import wrench_from_squared_speeds_scalar
from .model.vehicle import VehicleParams, plant_derivative, plant_model_code
from .validation import ConfigError, require_choice, require_vector

INPUTS = ("wrench", "rotor_speeds")
INPUT_NAMES = {"wrench": ("thrust", "L", "M", "N"), "rotor_speeds": ("w1", "w2", "w3", "w4")}


@kernel
def open_plant_rhs(model, x, u, speeds, veh, dx) -> None:
    """ẋ of the 12 plant states for input u (wrench, or rotor speeds if ``speeds``)."""
    if speeds:
        rev, lo, hi = veh[V_REVERSIBLE] > 0.5, veh[V_WMIN], veh[V_WMAX]
        a0 = applied_square(math.copysign(u[0] * u[0], u[0]), rev, lo, hi)
        a1 = applied_square(math.copysign(u[1] * u[1], u[1]), rev, lo, hi)
        a2 = applied_square(math.copysign(u[2] * u[2], u[2]), rev, lo, hi)
        a3 = applied_square(math.copysign(u[3] * u[3], u[3]), rev, lo, hi)
        w = wrench_from_squared_speeds_scalar(a0, a1, a2, a3, veh)
        plant_derivative(model, x, w, veh, dx)
    else:
        plant_derivative(model, x, u, veh, dx)


class Plant:
    """The vehicle as an open system ẋ = f(t, x, u) (module docstring).

    >>> plant = Plant()                                   # Table 1, rigid body, wrench input
    >>> x0, u0 = plant.hover()
    >>> A, B = plant.linearize(x0, u0)
    """

    def __init__(self, vehicle: VehicleParams | None = None, model: str = "rigid",
                 input: str = "wrench") -> None:
        self.vehicle = vehicle or VehicleParams()
        if not isinstance(self.vehicle, VehicleParams):
            raise ConfigError("vehicle must be a quadtrack.VehicleParams")
        self.model = model
        self.model_code = plant_model_code(model)
        self.input = require_choice("input", input, INPUTS)
        self._veh = self.vehicle.to_array()

    state_names = STATE_NAMES
    nx, nu = NPLANT, 4

    @property
    def input_names(self) -> tuple[str, ...]:
        return INPUT_NAMES[self.input]

    def f(self, t: float, x: Sequence[float], u: Sequence[float]) -> np.ndarray:
        """ẋ (12,) at state x (12, or longer: the plant states are the first 12) and input u."""
        xa = np.ascontiguousarray(x, dtype=float)
        ua = np.ascontiguousarray(u, dtype=float)
        if xa.ndim != 1 or xa.shape[0] < NPLANT:
            raise ConfigError(f"x must hold the {NPLANT} plant states, got shape {xa.shape}")
        if ua.shape != (4,):
            raise ConfigError(f"u must be 4 numbers {self.input_names}, got shape {ua.shape}")
        dx = np.empty(NPLANT)
        open_plant_rhs(self.model_code, xa, ua, self.input == "rotor_speeds", self._veh, dx)
        return dx

    def hover(self, position: Sequence[float] = (0.0, 0.0, 0.0), yaw: float = 0.0
              ) -> tuple[np.ndarray, np.ndarray]:
        """(x0, u0) of hover at ``position`` with heading ``yaw``: level, at rest, thrust m g
        less the external force's vertical part (u0 in this plant's input)."""
        v = self.vehicle
        x0 = np.zeros(NPLANT)
        x0[0:3] = require_vector("position", position, 3)
        x0[8] = float(yaw)
        thrust = v.mass * v.gravity + v.external_force[2]
        return x0, self._input_of_wrench(np.array([thrust, 0.0, 0.0, 0.0]))

    def trim(self, ref: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(x, u) that fly the reference point ``ref`` (4, 5) exactly (rigid-body plant, no
        external force): differential flatness, with the desired frame of the geometric law
        (R_c from b3 = −F/‖F‖, F = m(ẍ_d − g e3), and heading ψ_d; Ω_c, Ω̇_c from the jerk
        and snap); thrust ‖F‖, moments JΩ̇_c + Ω_c × JΩ_c (eq 2). The Euler angles are R_c's
        ZYX angles, so ψ may differ from ψ_d when the vehicle is tilted."""
        if self.model != "rigid":
            raise ConfigError("trim: the flat-output point is that of the rigid-body plant "
                              "(plant model 'rigid')")
        r = np.asarray(ref, dtype=float)
        if r.shape != (4, 5):
            raise ConfigError(f"ref must be a (4, 5) array, got shape {r.shape}")
        v = self.vehicle
        m, g = v.mass, v.gravity
        F = tuple(-m * r[i, 2] + (m * g if i == 2 else 0.0) for i in range(3))  # −F direction
        dF = tuple(-m * r[i, 3] for i in range(3))
        ddF = tuple(-m * r[i, 4] for i in range(3))
        b3, db3, ddb3 = unit_with_derivatives(F, dF, ddF)
        b1, b2, b3, om, dom = desired_frame(b3, db3, ddb3, r[3, 0], r[3, 1], r[3, 2])
        RL = np.column_stack([b1, b2, b3])  # body → earth
        theta = -math.asin(max(-1.0, min(1.0, RL[2, 0])))
        phi = math.atan2(RL[2, 1], RL[2, 2])
        psi = math.atan2(RL[1, 0], RL[0, 0])
        J = np.array([v.Jxx, v.Jyy, v.Jzz])
        w = np.array(om)
        M = J * np.array(dom) + np.cross(w, J * w)
        x = np.concatenate([r[:3, 0], r[:3, 1], [phi, theta, psi], w])
        thrust = math.sqrt(sum(c * c for c in F))
        return x, self._input_of_wrench(np.array([thrust, *M]))

    def _input_of_wrench(self, wrench: np.ndarray) -> np.ndarray:
        if self.input == "wrench":
            return wrench
        from .model.rotors import squared_speeds_from_wrench

        s = np.empty(4)
        squared_speeds_from_wrench(wrench, self._veh, s)
        return np.sign(s) * np.sqrt(np.abs(s))

    def linearize(self, x0: Sequence[float], u0: Sequence[float], t: float = 0.0,
                  eps: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
        """(A (12, 12), B (12, 4)) = ∂f/∂x, ∂f/∂u at (x0, u0), central differences with steps
        eps·max(1, |x_i|) (error O(eps²))."""
        return linearize(self, x0, u0, t, eps)

    def simulate(self, u: Callable[[float, np.ndarray], Sequence[float]],
                 x0: Sequence[float] | None = None, duration: float = 1.0, dt: float = 1e-3,
                 log_rate: float = 100.0, **scenario):
        """Open-loop run: the input ``u(t, y)`` (y: the 12 measured states) through the
        compiled RK4 engine, continuous (evaluated at every stage); returns a
        :class:`~quadtrack.SimulationResult` (its ``wrench_cmd`` is the wrench of u). The
        run keeps the engines' domain checks (tilt, speed; no position bound: the
        reference is a hover at x0). ``scenario``: further :class:`~quadtrack.Scenario`
        fields (``control="zoh"``, ``sensors`` …)."""
        from .controllers.user import PythonController
        from .references import Hover
        from .simulation import InitialState, Scenario, simulate

        xa = np.zeros(NPLANT) if x0 is None else np.asarray(require_vector("x0", x0, NPLANT))

        def law(t, y, xc, ref, veh, p, out, dxc):
            return np.asarray(u(t, y), dtype=float)

        ctrl = PythonController(law, output="wrench" if self.input == "wrench"
                                else "rotor_speeds", name="open_loop", roll_limited=False)
        sc = Scenario(vehicle=self.vehicle, plant_model=self.model, controller=ctrl,
                      reference=Hover(position=xa[0:3], yaw=xa[8]),
                      initial=InitialState(position=xa[0:3], velocity=xa[3:6],
                                           euler=xa[6:9], rates=xa[9:12]),
                      duration=duration, dt=dt, log_rate=log_rate,
                      max_position_error=math.inf, name="open_loop", **scenario)
        return simulate(sc)

    def to_control(self, name: str = "quadtrack"):
        """The plant as a python-control ``NonlinearIOSystem`` (extra ``control``):
        states and inputs named, outputs = the 12 states."""
        control = _control()
        return control.nlsys(lambda t, x, u, params: self.f(t, x, u), None, inputs=list(
            self.input_names), outputs=list(self.state_names), states=list(self.state_names),
            name=name)

    def statespace(self, x0: Sequence[float], u0: Sequence[float], **kw):
        """The linearization at (x0, u0) as a python-control ``StateSpace`` (C = I, D = 0)."""
        return to_statespace(*self.linearize(x0, u0, **kw), self.input_names)


def linearize(plant: Plant, x0: Sequence[float], u0: Sequence[float], t: float = 0.0,
              eps: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
    """A = ∂f/∂x (12, 12), B = ∂f/∂u (12, 4) of ``plant`` at (x0, u0) by central differences
    (steps eps·max(1, |·|))."""
    x = np.array(require_vector("x0", x0, NPLANT))
    u = np.array(require_vector("u0", u0, 4))
    A, B = np.empty((NPLANT, NPLANT)), np.empty((NPLANT, 4))
    for M, v, n in ((A, x, NPLANT), (B, u, 4)):
        for j in range(n):
            h = eps * max(1.0, abs(v[j]))
            vp, vm = v.copy(), v.copy()
            vp[j] += h
            vm[j] -= h
            if v is x:
                M[:, j] = (plant.f(t, vp, u) - plant.f(t, vm, u)) / (2.0 * h)
            else:
                M[:, j] = (plant.f(t, x, vp) - plant.f(t, x, vm)) / (2.0 * h)
    return A, B


def _control():
    try:
        import control
    except ImportError as exc:  # pragma: no cover - the extra is installed in the tests
        raise ImportError("python-control is needed: pip install 'quadtrack[control]'") from exc
    return control


def to_statespace(A: np.ndarray, B: np.ndarray, input_names: Sequence[str] | None = None):
    """python-control ``StateSpace`` of (A, B) with C = I (outputs = the 12 states), D = 0."""
    control = _control()
    kw = {"states": list(STATE_NAMES), "outputs": list(STATE_NAMES)}
    if input_names is not None:
        kw["inputs"] = list(input_names)
    return control.ss(A, B, np.eye(A.shape[0]), np.zeros((A.shape[0], B.shape[1])), **kw)


__all__ = ["INPUTS", "Plant", "linearize", "open_plant_rhs", "to_statespace"]
