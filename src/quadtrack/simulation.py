"""What to simulate (:class:`Scenario`) and the one entry point :func:`simulate`.

A scenario bundles the true vehicle and plant model, what the controller believes of
the vehicle, the controller, the reference, the initial state and the numerics. It is
engine-independent: ``simulate(scenario, engine="rk4" | "adaptive")``.

**One rule for the belief.** The belief is fixed when the scenario is made: it is the
``belief`` given, or else the vehicle the scenario is made with (less its
``external_force``: a push from outside is not something the controller knows of unless
its belief says so). Changing the vehicle
afterwards (``with_(vehicle=…)``, ``--vary vehicle.mass``, a ``[batch]`` table) changes the
plant only; change ``belief`` to change what the controller believes.

**Defaults are the physical ones**: the rigid-body plant (eqs 6-7) with the paper's law on
its rigid-body design, rotors that cannot reverse. The published experiment (eq-9 plant
and design, Section IV) is :meth:`Scenario.paper`.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, field, replace

import numpy as np

from .controllers import Controller, PaperController
from .layout import (
    IDRY,
    IMOT,
    IXC,
    NDRY,
    NMOTS,
    NP,
    NVEH,
    NXC,
    P_AERO,
    P_DIST,
    P_MOT,
    P_SENS,
    P_STEPS,
    P_WIND,
    PLANT_MODELS,
    state_size,
)
from .model.aerodynamics import AeroParams
from .model.disturbances import Disturbance
from .model.motors import MotorModel
from .model.noise import require_seed
from .model.sensors import S_SEED, SensorModel
from .model.vehicle import VehicleParams, plant_model_code
from .model.wind import D_SEED, NWIND, WindModel, dryden_initial_state
from .references import PaperTrajectory, Trajectory, reference_at
from .validation import (
    ConfigError,
    require_bound,
    require_choice,
    require_positive,
    require_range,
    require_type,
    require_vector,
)

ENGINES = ("rk4", "adaptive")
CONTROL_MODES = ("continuous", "zoh")
#: Smallest fixed step [s]: below it round-off dominates and runs take hours.
DT_MIN = 1e-6
#: Work budget of one run without ``force``: RK4 steps (≈ a minute of compiled time) and
#: bytes of logged series held in memory.
MAX_STEPS = 100_000_000
MAX_LOG_BYTES = 1 << 30
#: Rough cost of the engines on this class of machine, for the estimate [s].
COST_RK4_STEP = 1.0e-6
COST_ADAPTIVE_PER_S = 5.0e-3
COST_ADAPTIVE_PER_PERIOD = 5.0e-4
MAX_ADAPTIVE_SECONDS = 1800.0


def stream_seed(run_seed: int, model_seed: int) -> int:
    """The seed of a model's random stream in a run: a hash of the run's seed and the
    model's own (48 bits), so runs and models get independent streams."""
    digest = hashlib.sha256(f"quadtrack:{run_seed}:{model_seed}".encode()).digest()
    return int.from_bytes(digest[:6], "little")


def nominal_belief(vehicle: VehicleParams) -> VehicleParams:
    """What a controller believes by default of ``vehicle``: all of it but the external force
    (the environment's, not the vehicle's)."""
    if any(vehicle.external_force):
        return vehicle.replace(external_force=(0.0, 0.0, 0.0))
    return vehicle


@dataclass(frozen=True)
class InitialState:
    """Initial plant state: position, earth-frame velocity, Euler angles, body rates (SI)."""

    position: tuple[float, float, float] = (0.0, 0.0, 0.0)  #: x, y, z, earth frame NED [m]
    velocity: tuple[float, float, float] = (0.0, 0.0, 0.0)  #: ẋ, ẏ, ż, earth frame [m/s]
    euler: tuple[float, float, float] = (0.0, 0.0, 0.0)  #: φ, θ, ψ, ZYX Euler angles [rad]
    rates: tuple[float, float, float] = (0.0, 0.0, 0.0)  #: p, q, r, body rates [rad/s]

    def __post_init__(self) -> None:
        for name in ("position", "velocity", "euler", "rates"):
            object.__setattr__(self, name,
                               require_vector(f"initial.{name}", getattr(self, name), 3))

    def to_array(self) -> np.ndarray:
        return np.array([*self.position, *self.velocity, *self.euler, *self.rates])

    @classmethod
    def paper(cls) -> InitialState:
        """Section IV: (x, y, z, φ, θ, ψ) = (10, 0, 0, π/4, −π/4, 0), all rates zero."""
        return cls(position=(10.0, 0.0, 0.0), euler=(math.pi / 4, -math.pi / 4, 0.0))


@dataclass(frozen=True)
class Scenario:
    """A closed-loop simulation, independent of the engine that runs it."""

    vehicle: VehicleParams = field(default_factory=VehicleParams)  #: the true vehicle
    #: translational plant: "rigid" (eqs 6-7) or "eq9" (the paper's eq 9, an erratum)
    plant_model: str = "rigid"
    controller: Controller = field(default_factory=PaperController)
    belief: VehicleParams | None = None  #: what the controller believes; None = ``vehicle``
    reference: Trajectory = field(default_factory=PaperTrajectory)
    initial: InitialState = field(default_factory=InitialState.paper)
    duration: float = 40.0  #: simulated time [s]; a whole number of steps dt
    dt: float = 1e-3  #: fixed RK4 step [s]
    control: str = "continuous"  #: 'continuous' (every RK4 stage) or 'zoh'
    control_rate: float = 1000.0  #: ZOH rate [Hz]; must be dt⁻¹ divided by an integer
    log_rate: float = 100.0  #: logged samples per second [Hz]
    engine: str = "rk4"  #: "rk4" (compiled, fixed step) or "adaptive" (DOP853 reference)
    rtol: float = 1e-9  #: relative tolerance of the adaptive engine
    atol: float = 1e-9  #: absolute tolerance of the adaptive engine
    #: stop when |θ| (and |φ| for laws that divide by cos φ) reaches 90° − margin [deg]
    tilt_margin_deg: float = 1.0
    max_position_error: float = 1000.0  #: stop as diverged beyond this error [m] (inf: off)
    max_speed: float = 100.0  #: stop as diverged beyond this speed [m/s] (inf: off)
    settle_tol: float = 0.25  #: position error [m] within which a run counts as settled
    motors: MotorModel | None = None  #: motor lags (rotor speeds become states); None: none
    aero: AeroParams | None = None  #: aerodynamic effects in air-relative velocity; None: none
    wind: WindModel | None = None  #: wind (mean, sinusoid, gust, Dryden); None: still air
    disturbance: Disturbance | None = None  #: time-varying force and torque; None: none
    sensors: SensorModel | None = None  #: sensor errors and delay; None: perfect sensors
    #: the run's random streams (turbulence, sensor and motor noise), with each model's own
    #: seed; a batch gives each run its own
    seed: int = 0
    name: str = "scenario"  #: a label for outputs

    def __post_init__(self) -> None:
        require_type("vehicle", self.vehicle, VehicleParams, "a quadtrack.VehicleParams")
        if self.belief is None:
            object.__setattr__(self, "belief", nominal_belief(self.vehicle))
        require_type("belief", self.belief, VehicleParams, "a quadtrack.VehicleParams")
        require_type("controller", self.controller, Controller,
                     "a quadtrack controller (e.g. quadtrack.PaperController())")
        require_type("reference", self.reference, Trajectory,
                     "a quadtrack.Trajectory (e.g. quadtrack.Circle())")
        require_type("initial", self.initial, InitialState, "a quadtrack.InitialState")
        require_type("name", self.name, str, "a string")
        require_choice("plant.model", self.plant_model, PLANT_MODELS)
        require_choice("simulation.engine", self.engine, ENGINES)
        require_choice("simulation.control", self.control, CONTROL_MODES)
        for f in ("duration", "dt", "control_rate", "log_rate", "settle_tol"):
            object.__setattr__(self, f, require_positive(f"simulation.{f}", getattr(self, f)))
        for f in ("max_position_error", "max_speed"):
            object.__setattr__(self, f, require_bound(f"simulation.{f}", getattr(self, f)))
        # below ~100 eps the adaptive solver cannot honour the tolerance
        object.__setattr__(self, "rtol", require_range("simulation.rtol", self.rtol, 1e-13, 0.1))
        object.__setattr__(self, "atol", require_range("simulation.atol", self.atol, 1e-15, 1.0))
        m = require_range("simulation.tilt_margin_deg", self.tilt_margin_deg, 0.0, 90.0)
        if not 0.0 < m < 90.0:
            raise ConfigError(f"simulation.tilt_margin_deg must be in (0, 90), got {m!r}")
        object.__setattr__(self, "tilt_margin_deg", m)
        if self.dt < DT_MIN:
            raise ConfigError(f"simulation.dt must be >= {DT_MIN:g} s, got {self.dt!r}")
        if self.dt > self.duration:
            raise ConfigError(f"simulation.duration ({self.duration:g} s) must be at least one "
                              f"step of simulation.dt ({self.dt:g} s)")
        _ = self.n_steps, self.hold_steps, self.log_every  # each validates its ratio to dt
        for f, cls in (("motors", MotorModel), ("aero", AeroParams), ("wind", WindModel),
                       ("disturbance", Disturbance), ("sensors", SensorModel)):
            v = getattr(self, f)
            if v is not None:
                require_type(f, v, cls, f"a quadtrack.model {cls.__name__} or None")
        object.__setattr__(self, "seed", require_seed("simulation.seed", self.seed))
        _ = self.noise_steps  # the hold intervals of the random inputs
        if self.sensors is not None and self.sensors.delay_periods and self.control != "zoh":
            raise ConfigError("sensors.delay_periods counts control periods: it needs "
                              "simulation.control = \"zoh\"")

    # --- derived numerics ---------------------------------------------------
    @property
    def n_steps(self) -> int:
        """RK4 steps; the duration must be a whole number of steps (the run ends exactly
        at the duration asked for)."""
        k = round(self.duration / self.dt)
        if k < 1 or abs(k * self.dt - self.duration) > 1e-9 * self.duration:
            raise ConfigError(f"simulation.duration = {self.duration:g} s must be a whole "
                              f"multiple of simulation.dt = {self.dt:g} s (nearest: "
                              f"{max(k, 1) * self.dt:g} s)")
        return k

    @staticmethod
    def _ratio(field_name: str, period: float, dt: float) -> int:
        k = round(period / dt)
        if k < 1 or abs(k * dt - period) > 1e-9 * max(period, 1.0):
            raise ConfigError(f"{field_name}: its period {period:g} s must be a whole multiple of "
                              f"simulation.dt = {dt:g} s")
        return k

    @property
    def hold_steps(self) -> int:
        """RK4 steps per control period in ZOH mode (0 = continuous control)."""
        if self.control == "continuous":
            return 0
        return self._ratio("simulation.control_rate", 1.0 / self.control_rate, self.dt)

    @property
    def log_every(self) -> int:
        return self._ratio("simulation.log_rate", 1.0 / self.log_rate, self.dt)

    @property
    def tilt_limit(self) -> tuple[float, float]:
        """(roll, pitch) limits [rad]: 90° − margin; roll unlimited for laws without that edge."""
        lim = math.radians(90.0 - self.tilt_margin_deg)
        return (lim if self.controller.roll_limited else math.inf, lim)

    @property
    def limits(self) -> tuple[float, float, float, float, float]:
        """The run limits the engines check (:data:`quadtrack.layout.LIM_ROLL` …): roll and
        pitch [rad], position error [m], speed [m/s], settling tolerance [m]."""
        roll, pitch = self.tilt_limit
        return (roll, pitch, self.max_position_error, self.max_speed, self.settle_tol)

    def work_estimate(self, engine: str | None = None) -> dict:
        """What the run will cost: RK4 steps, logged samples, bytes of logged series in
        memory and a rough time [s] for ``engine`` (default: the scenario's)."""
        eng = engine or self.engine
        nlog = self.n_steps // self.log_every + 2
        nbytes = nlog * 8 * (1 + self.state_size + 12 + 20)  # t, x, 3 four-vectors, ref
        if eng == "rk4":
            seconds = self.n_steps * COST_RK4_STEP
        elif self.control == "continuous":
            seconds = self.duration * COST_ADAPTIVE_PER_S
        else:
            seconds = self.n_steps / self.hold_steps * COST_ADAPTIVE_PER_PERIOD
        return {"steps": self.n_steps, "log_samples": nlog, "log_bytes": nbytes,
                "seconds": seconds, "engine": eng}

    def check_budget(self, engine: str | None = None, *, stream: bool = False) -> dict:
        """Raise ConfigError when the run would exceed the budget (:data:`MAX_STEPS`,
        :data:`MAX_LOG_BYTES` unless the log is streamed to disk, :data:`MAX_ADAPTIVE_SECONDS`);
        pass ``force=True`` to the engines (``--force``) to run it anyway."""
        w = self.work_estimate(engine)
        hint = "; lower simulation.duration or raise simulation.dt, or use --force (force=True)"
        if w["engine"] == "rk4" and w["steps"] > MAX_STEPS:
            raise ConfigError(f"simulation.duration / simulation.dt = {w['steps']:.3g} RK4 steps "
                              f"exceeds the budget of {MAX_STEPS:.3g} (≈ {w['seconds']:.0f} s)"
                              + hint)
        if w["engine"] == "adaptive" and w["seconds"] > MAX_ADAPTIVE_SECONDS:
            raise ConfigError(f"the adaptive engine would need ≈ {w['seconds']:.0f} s for "
                              f"simulation.duration = {self.duration:g} s (budget "
                              f"{MAX_ADAPTIVE_SECONDS:.0f} s); use engine = \"rk4\"" + hint)
        if not stream and w["log_bytes"] > MAX_LOG_BYTES:
            raise ConfigError(f"the logged series would take {w['log_bytes'] / 2**30:.1f} GiB "
                              f"({w['log_samples']:.3g} samples at simulation.log_rate = "
                              f"{self.log_rate:g} Hz); lower simulation.log_rate, or run it with "
                              f"`quadtrack run`, which streams the log to disk, or use --force")
        return w

    @property
    def plant_code(self) -> int:
        return plant_model_code(self.plant_model)

    @property
    def turbulence(self) -> bool:
        return self.wind is not None and self.wind.dryden is not None

    @property
    def state_size(self) -> int:
        """Entries of the state vector: 24, 28 with motor lags, 33 with turbulence."""
        return state_size(self.motors is not None, self.turbulence)

    @property
    def noise_steps(self) -> tuple[int, int]:
        """RK4 steps per hold interval of the turbulence forcing and of the sensor and motor
        noise (the control period), each a whole number (validated)."""
        wind = (self._ratio("wind.noise_dt", self.wind.noise_dt, self.dt) if self.turbulence
                else 1)
        noisy = self.sensors is not None or (self.motors is not None and
                                             self.motors.noise_std > 0.0)
        sens = (self._ratio("simulation.control_rate", 1.0 / self.control_rate, self.dt)
                if noisy else 1)
        return wind, sens

    def plant_array(self) -> np.ndarray:
        """The true plant ``P``: vehicle block then the model blocks (quadtrack.layout)."""
        P = np.zeros(NP)
        P[:NVEH] = self.vehicle.to_array()
        blocks = ((P_MOT, self.motors), (P_AERO, self.aero), (P_WIND, self.wind),
                  (P_DIST, self.disturbance), (P_SENS, self.sensors))
        for off, model in blocks:
            if model is None:
                continue
            a = model.to_array()
            if model is self.wind:
                a[D_SEED] = stream_seed(self.seed, self.wind.seed)
            if model is self.sensors:
                a[S_SEED] = stream_seed(self.seed, self.sensors.seed)
            P[off] = 1.0
            P[off + 1:off + 1 + a.size] = a
        P[P_STEPS], P[P_STEPS + 1] = self.noise_steps
        P[P_STEPS + 2] = stream_seed(self.seed, 1)  # the motors' stream
        return P

    def initial_vector(self) -> np.ndarray:
        """Full initial state: 12 plant states, the controller's states (those that start at
        the first command set from it), then the model states: rotor speeds at what the
        controller commands at t = 0 (within the limits),
        Dryden states drawn from their stationary distribution (turbulence fully developed)."""
        x0 = np.zeros(self.state_size)
        x0[:IXC] = self.initial.to_array()
        ref0 = reference_at(self.reference, 0.0)
        x0[IXC:IXC + NXC] = self.controller.initial_state(x0[:IXC], ref0, self.belief)
        P = self.plant_array()
        if self.motors is not None or self.controller.starts_at_command:
            from .engines import command_at

            P_ideal = P.copy()
            P_ideal[P_MOT] = 0.0
            u0, w0 = command_at(self, x0, P_ideal)
            if self.motors is not None:
                x0[IMOT:IMOT + NMOTS] = w0
            if self.controller.starts_at_command:
                x0[IXC:IXC + NXC] = self.controller.start_at_command(x0[IXC:IXC + NXC], u0,
                                                                     self.belief)
        if self.turbulence:
            x0[IDRY:IDRY + NDRY] = dryden_initial_state(P[P_WIND + 1:P_WIND + 1 + NWIND])
        return x0

    def with_(self, **changes) -> Scenario:
        """A copy with some fields changed (validated again). The belief stays what it was
        (see the module docstring): ``with_(vehicle=v)`` changes the plant only."""
        return replace(self, **changes)

    @classmethod
    def paper(cls, **changes) -> Scenario:
        """The paper's experiment as published (Section IV): eq-9 plant and eq-9 design,
        Table 1, Table 2, reference (19), initial state (10, 0, 0, π/4, −π/4, 0), 40 s."""
        return cls(plant_model="eq9", controller=PaperController.published(), name="paper",
                   **changes)

    def warnings(self) -> list[str]:
        """Settings that are known to give misleading results, in words."""
        out = []
        design = getattr(getattr(self.controller, "options", None), "design", None)
        if design is not None and design != self.plant_model:
            if design == "eq9":
                out.append("the paper's law uses its eq-9 design on the rigid-body plant: eq (9) "
                           "is an erratum (R for Rᵀ), so the planar law pushes the vehicle the "
                           "wrong way and the run diverges (use design = \"rigid\")")
            else:
                out.append("the paper's law uses its rigid-body design on the eq-9 plant: the "
                           "design model does not match the plant (use design = \"eq9\")")
        if self.wind is not None and (self.aero is None or self.aero.is_ideal):
            out.append("wind is set but no aerodynamic coefficient is: in this model the wind "
                       "acts only through drag, so it exerts no force (set [aero], e.g. "
                       "AeroParams.typical())")
        if self.vehicle.reversible_rotors:
            out.append("rotors may reverse (vehicle.reversible_rotors = true): negative thrust "
                       "is an idealisation no fixed-pitch rotor provides")
        return out

    def describe(self) -> dict:
        return {
            "name": self.name,
            "plant_model": self.plant_model,
            "controller": self.controller.describe(),
            "reference": self.reference.describe(),
            "duration": self.duration,
            "dt": self.dt,
            "control": self.control,
            "control_rate": self.control_rate if self.control == "zoh" else None,
            "engine": self.engine,
            "rotor_limits": list(self.vehicle.rotor_speed_range),
            "models": {name: (None if getattr(self, name) is None
                              else repr(getattr(self, name)))
                       for name in ("motors", "aero", "wind", "disturbance", "sensors")},
            "seed": self.seed,
            "belief_differs": self.belief != self.vehicle,
            "limits": {"max_position_error": self.max_position_error,
                       "max_speed": self.max_speed, "tilt_margin_deg": self.tilt_margin_deg,
                       "settle_tol": self.settle_tol},
        }


def simulate(scenario: Scenario, engine: str | None = None, *, force: bool = False):
    """Run ``scenario`` on ``engine`` (default: the scenario's) and return a SimulationResult.

    The run is checked against the work budget first (:meth:`Scenario.check_budget`;
    ``force=True`` skips it). Ctrl-C stops it cleanly: the result has status
    ``interrupted`` and keeps the data up to there."""
    from .engines import run_adaptive, run_rk4

    require_type("scenario", scenario, Scenario, "a quadtrack.Scenario")
    eng = require_choice("engine", engine or scenario.engine, ENGINES)
    return (run_rk4(scenario, force=force) if eng == "rk4"
            else run_adaptive(scenario, force=force))
