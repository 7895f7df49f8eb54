"""Your own controller: one protocol, flown in Python or compiled with numba.

A control law is a function with this signature (the *law protocol*)::

    law(t, y, xc, ref, veh, p, u, dxc) -> None

    t    time [s]
    y    the measurement: y[0:12] = x, y, z, vx, vy, vz, φ, θ, ψ, p, q, r (NED, SI, body
         rates; with sensor errors and delay when the scenario has a sensor model)
    xc   the law's own states (length n_states, 0 to 8), read-only
    ref  (4, 5) reference: rows x_d, y_d, z_d, ψ_d, columns the derivatives 0..4
    veh  the belief vehicle block (quadtrack.layout: veh[V_M] mass, veh[V_G] g, V_JXX …)
    p    the law's parameters (a float64 array you give)
    u    output, 4 entries: the wrench (T_T [N], L, M, N [N m]) or, with
         output = "rotor_speeds", the rotor speeds ω1..ω4 [rad/s]
    dxc  output, length n_states: the derivatives of xc

It writes u and dxc. :class:`PythonController` flies a plain Python function (which may
instead return u, or (u, dxc)); :class:`CompiledController` flies a ``numba.njit``
function at native speed, inlined into the compiled engines (fixed-step, batch) without
editing quadtrack. Both go through the engines exactly as the built-in laws do: the same
measurement (sensor errors, delay), zero-order hold (the held evaluation calls the law
with the measurement and reference of the tick and keeps only dxc), allocation, rotor
limits and domain checks. A rotor-speed command is turned into the wrench it produces
with the belief's rotor constants (eq 8) and then allocated like any wrench command: for
speeds within the believed limits the rotors get exactly those speeds.

The Python path reaches the interpreter through a ctypes callback from the compiled loop,
so the same engine code runs both paths (their trajectories agree to round-off); a
function that raises, returns the wrong shape or a non-number stops the run and the
error is raised with the law's name; non-finite values stop it with status
``non_finite`` and a message naming the law, the time and the output.
"""

from __future__ import annotations

import ctypes
import hashlib
import inspect
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from llvmlite import ir
from numba import types
from numba.core.dispatcher import Dispatcher
from numba.core.errors import NumbaError
from numba.extending import intrinsic

from ..jit import kernel
from ..layout import IXC, NPLANT, NVEH, NXC
from ..model.rotors import wrench_from_squared_speeds_scalar
from ..model.vehicle import VehicleParams
from ..validation import ConfigError, require_choice
from .base import Controller
from .registry import Law

OUTPUTS = {"wrench": 0, "rotor_speeds": 1}
#: Option array of a user law: kind, output mode, n_states, number of parameters.
U_KIND, U_OUTPUT, U_NSTATES, U_NPARAMS = 0, 1, 2, 3
KIND_USER = -2
NSCRATCH = 4  # scratch command for the held evaluation, after the parameters in C


class ControllerError(ConfigError):
    """A user's control law misbehaved (wrong shape, not a number, an exception)."""


# --- the adapters every user law goes through ----------------------------------------
@kernel(inline=True)
def _speeds_to_wrench(u, C) -> None:
    """Rotor speeds in u → the wrench they produce with the belief's constants (eq 8)."""
    w0, w1, w2, w3 = u[0], u[1], u[2], u[3]
    u[0], u[1], u[2], u[3] = wrench_from_squared_speeds_scalar(
        math.copysign(w0 * w0, w0), math.copysign(w1 * w1, w1), math.copysign(w2 * w2, w2),
        math.copysign(w3 * w3, w3), C)


@kernel(inline=True)
def user_output(fn, t, y, ref, C, O, u, dx) -> None:
    """Fresh evaluation of a user's law ``fn`` (module docstring): u, and dxc into dx[IXC:]."""
    ns, npar = O[U_NSTATES], O[U_NPARAMS]
    fn(t, y, y[IXC:IXC + ns], ref, C[:NVEH], C[NVEH:NVEH + npar], u, dx[IXC:IXC + ns])
    if O[U_OUTPUT] == 1:
        _speeds_to_wrench(u, C)


@kernel(inline=True)
def user_held(fn, t, x_tick, x, ref, u, C, O, dx) -> None:
    """Held evaluation: dxc of ``fn`` on the tick's measurement and reference with the
    states now; its command goes to scratch slots (the held command u stays)."""
    ns, npar = O[U_NSTATES], O[U_NPARAMS]
    if ns > 0:
        fn(t, x_tick, x[IXC:IXC + ns], ref, C[:NVEH], C[NVEH:NVEH + npar],
           C[NVEH + npar:NVEH + npar + NSCRATCH], dx[IXC:IXC + ns])


# --- the Python path: a ctypes callback from compiled code ---------------------------
# exchange buffer: t, y (12), xc (8), ref (20), u (4), dxc (8)
B_T, B_Y, B_XC, B_REF, B_U, B_DXC = 0, 1, 13, 21, 41, 45
NBUF = 53
_CALLBACK = ctypes.CFUNCTYPE(ctypes.c_int)


@intrinsic
def _get(typingctx, addr, i):
    """The float64 at index i of the buffer at address ``addr``."""
    def codegen(context, builder, sig, args):
        ptr = builder.inttoptr(args[0], ir.DoubleType().as_pointer())
        return builder.load(builder.gep(ptr, [args[1]]))
    return types.float64(types.int64, types.int64), codegen


@intrinsic
def _set(typingctx, addr, i, v):
    """Store the float64 v at index i of the buffer at address ``addr``."""
    def codegen(context, builder, sig, args):
        ptr = builder.inttoptr(args[0], ir.DoubleType().as_pointer())
        builder.store(args[2], builder.gep(ptr, [args[1]]))
        return context.get_dummy_value()
    return types.none(types.int64, types.int64, types.float64), codegen


@intrinsic
def _call_address(typingctx, addr):
    """Call the C function ``int f(void)`` at ``addr``."""
    def codegen(context, builder, sig, args):
        fnty = ir.FunctionType(ir.IntType(32), [])
        return builder.call(builder.inttoptr(args[0], fnty.as_pointer()), [])
    return types.int32(types.int64), codegen


@kernel(inline=True)
def python_trampoline(t, y, xc, ref, veh, p, u, dxc) -> None:
    """The law protocol for a Python law: copies the inputs into the exchange buffer at
    p[1], calls the callback at p[0], copies the outputs back (NaN if it failed)."""
    b = np.int64(p[1])
    _set(b, np.int64(B_T), float(t))
    for i in range(NPLANT):
        _set(b, np.int64(B_Y + i), float(y[i]))
    for i in range(xc.shape[0]):
        _set(b, np.int64(B_XC + i), float(xc[i]))
    for a in range(4):
        for k in range(5):
            _set(b, np.int64(B_REF + 5 * a + k), float(ref[a, k]))
    ok = _call_address(np.int64(p[0])) == 0
    for i in range(4):
        u[i] = _get(b, np.int64(B_U + i)) if ok else np.nan
    for i in range(dxc.shape[0]):
        dxc[i] = _get(b, np.int64(B_DXC + i)) if ok else np.nan


PYTHON_LAW = Law("quadtrack.python", user_output, user_held, user=python_trampoline)


def _initial(init, n: int, name: str) -> Callable:
    if init is None:
        return lambda x0, ref0, belief: np.zeros(n)
    if callable(init):
        return init
    a = np.asarray(init, dtype=float)
    if a.shape != (n,) or not np.all(np.isfinite(a)):
        raise ConfigError(f"controller {name}: initial_state must be {n} finite numbers "
                          f"(n_states), got shape {a.shape}")
    return lambda x0, ref0, belief: a.copy()


class _UserController(Controller):
    """What both user controllers share: states, outputs, parameters, the initial state."""

    roll_limited = True
    __eq__ = object.__eq__
    __hash__ = object.__hash__

    def __init__(self, law: Callable, *, n_states: int = 0, params=(), output: str = "wrench",
                 initial_state=None, name: str | None = None,
                 state_names: tuple[str, ...] | None = None, roll_limited: bool = True) -> None:
        name = name or getattr(law, "__name__", None) or type(self).__name__
        if isinstance(n_states, bool) or not isinstance(n_states, int | np.integer) \
                or not 0 <= n_states <= NXC:
            raise ConfigError(f"controller {name}: n_states must be an integer in 0..{NXC}, "
                              f"got {n_states!r}")
        require_choice("controller.output", output, OUTPUTS)
        p = np.atleast_1d(np.asarray(params, dtype=float)).ravel() if np.size(params) \
            else np.zeros(0)
        if not np.all(np.isfinite(p)):
            raise ConfigError(f"controller {name}: params must be finite numbers")
        names = tuple(state_names) if state_names is not None else tuple(
            f"{name}_xc{i}" for i in range(n_states))
        if len(names) != n_states:
            raise ConfigError(f"controller {name}: state_names must have n_states = "
                              f"{n_states} entries, got {len(names)}")
        object.__setattr__(self, "fn", law)
        object.__setattr__(self, "n_states", int(n_states))
        object.__setattr__(self, "params", p)
        object.__setattr__(self, "output", output)
        object.__setattr__(self, "name", name)
        object.__setattr__(self, "state_names", names)
        object.__setattr__(self, "roll_limited", bool(roll_limited))
        object.__setattr__(self, "_init", _initial(initial_state, int(n_states), name))

    def _user_params(self, belief: VehicleParams | None) -> np.ndarray:
        return self.params

    def _param_count(self) -> int:
        return int(self._user_params(None).size)

    def param_array(self, belief: VehicleParams | None = None) -> np.ndarray:
        """Belief vehicle block, the law's parameters, scratch for the held evaluation."""
        veh = (belief or VehicleParams()).to_array()
        return np.concatenate((veh, self._user_params(belief), np.zeros(NSCRATCH)))

    def option_array(self) -> np.ndarray:
        o = np.zeros(4, dtype=np.int64)
        o[U_KIND], o[U_OUTPUT], o[U_NSTATES] = KIND_USER, OUTPUTS[self.output], self.n_states
        o[U_NPARAMS] = self._param_count()
        return o

    def initial_state(self, x0: np.ndarray, ref0: np.ndarray,
                      belief: VehicleParams | None = None) -> np.ndarray:
        xc = np.zeros(NXC)
        v = np.asarray(self._init(np.asarray(x0, float), np.asarray(ref0, float),
                                  belief or VehicleParams()), dtype=float)
        if v.shape != (self.n_states,) or not np.all(np.isfinite(v)):
            raise ControllerError(f"controller {self.name}: initial_state returned shape "
                                  f"{v.shape}, expected ({self.n_states},) finite numbers")
        xc[:self.n_states] = v
        return xc

    def describe(self) -> dict:
        return {"name": self.name, "law": getattr(self.fn, "__qualname__", repr(self.fn)),
                "n_states": self.n_states, "output": self.output,
                "params": self.params.tolist()}

    @classmethod
    def from_config(cls, table: dict):  # pragma: no cover - not selectable in files
        raise ConfigError("controller: a user's law is given in Python, not in a file")


class PythonController(_UserController):
    """A control law written in Python (module docstring), flown by every engine.

    >>> def hover(t, y, xc, ref, veh, p, u, dxc):
    ...     u[:] = (veh[0] * veh[1], 0.0, 0.0, 0.0)
    >>> ctrl = PythonController(hover)

    ``law`` may also return u (4 numbers) or (u, dxc) instead of writing them. Slower than a
    compiled law (one interpreter call per evaluation: four per RK4 step under continuous
    control, one per tick under zero-order hold); batches run it one run at a time.
    """

    calls_python = True
    law = PYTHON_LAW

    def __init__(self, law: Callable, **kw: Any) -> None:
        if not callable(law):
            raise ConfigError(f"controller: the law must be a function, got {law!r}")
        if isinstance(law, Dispatcher):
            law = law.py_func  # a numba function flown as Python: its own source
        super().__init__(law, **kw)
        buf = np.zeros(NBUF)
        object.__setattr__(self, "_buf", buf)
        object.__setattr__(self, "_cb", _CALLBACK(self._callback))
        object.__setattr__(self, "_error", None)
        object.__setattr__(self, "_nonfinite", None)
        ns = self.n_states
        object.__setattr__(self, "_views", (buf[B_Y:B_Y + NPLANT], buf[B_XC:B_XC + ns],
                                            buf[B_REF:B_REF + 20].reshape(4, 5)))
        object.__setattr__(self, "_veh", VehicleParams().to_array())

    def _user_params(self, belief: VehicleParams | None) -> np.ndarray:
        addr = ctypes.cast(self._cb, ctypes.c_void_p).value
        return np.array([float(addr), float(self._buf.ctypes.data)])

    def param_array(self, belief: VehicleParams | None = None) -> np.ndarray:
        object.__setattr__(self, "_veh", (belief or VehicleParams()).to_array())
        return super().param_array(belief)

    def _callback(self) -> int:
        try:
            self._evaluate()
            return 0
        except BaseException as exc:
            if self._error is None:
                object.__setattr__(self, "_error", exc)
            return 1

    def _evaluate(self) -> None:
        buf = self._buf
        y, xc, ref = (v.copy() for v in self._views)
        u, dxc = np.zeros(4), np.zeros(self.n_states)
        t = float(buf[B_T])
        out = self.fn(t, y, xc, ref, self._veh.copy(), self.params.copy(), u, dxc)
        if out is not None:
            if isinstance(out, tuple) and len(out) == 2:
                u = self._shaped(out[0], 4, "u")
                dxc = self._shaped(out[1], self.n_states, "dxc")
            else:
                u = self._shaped(out, 4, "u")
        else:
            u = self._shaped(u, 4, "u")
            dxc = self._shaped(dxc, self.n_states, "dxc")
        if self._nonfinite is None and not (np.all(np.isfinite(u))
                                            and np.all(np.isfinite(dxc))):
            object.__setattr__(self, "_nonfinite", (t, u.copy(), dxc.copy()))
        buf[B_U:B_U + 4] = u
        buf[B_DXC:B_DXC + self.n_states] = dxc

    def _shaped(self, v, n: int, what: str) -> np.ndarray:
        try:
            a = np.asarray(v, dtype=float)
        except (TypeError, ValueError) as exc:
            raise ControllerError(f"controller {self.name}: {what} must be {n} numbers, got "
                                  f"{v!r}") from exc
        if a.shape != (n,):
            meaning = "(T_T, L, M, N)" if self.output == "wrench" else "(ω1, ω2, ω3, ω4)"
            raise ControllerError(
                f"controller {self.name}: {what} has shape {a.shape}, expected ({n},)"
                + (f" {meaning}" if what == "u" else " (n_states)"))
        return a

    def start_run(self) -> None:
        """Forget the errors of a previous run (the engines call it before a run)."""
        object.__setattr__(self, "_error", None)
        object.__setattr__(self, "_nonfinite", None)

    def finish_run(self) -> dict:
        """Raise the law's exception, if it raised during the run; else details of a
        non-finite output (for the run's message)."""
        err = self._error
        if err is not None:
            object.__setattr__(self, "_error", None)
            if isinstance(err, KeyboardInterrupt | ControllerError):
                raise err
            raise ControllerError(f"controller {self.name} raised {type(err).__name__}: "
                                  f"{err}") from err
        if self._nonfinite is not None:
            t, u, dxc = self._nonfinite
            return {"detail": f"controller {self.name} returned u = {u.tolist()}"
                              + (f", dxc = {dxc.tolist()}" if dxc.size else "")
                              + f" at t = {t:.6g} s"}
        return {}


def _law_key(fn: Dispatcher) -> str:
    """Registry key of a compiled user law: its name and a hash of its code and of its
    source file, so an edited law never runs the engine's cached machine code of the old."""
    py = fn.py_func
    h = hashlib.sha1()
    code = py.__code__
    h.update(code.co_code)
    h.update(repr(code.co_consts).encode())
    h.update(repr(code.co_names).encode())
    h.update(repr(sorted(fn.targetoptions.items())).encode())
    try:
        src = inspect.getsourcefile(py)
        if src and Path(src).is_file():
            h.update(Path(src).read_bytes())
    except (TypeError, OSError):
        pass
    return f"user:{py.__module__}.{py.__qualname__}:{h.hexdigest()[:16]}"


class CompiledController(_UserController):
    """A control law compiled with numba (module docstring), inlined into the compiled
    engines: it runs at native speed in :func:`quadtrack.simulate` and ``run_batch``.

    >>> from numba import njit
    >>> @njit
    ... def hover(t, y, xc, ref, veh, p, u, dxc):
    ...     u[0] = veh[0] * veh[1]
    ...     u[1] = u[2] = u[3] = 0.0
    >>> ctrl = CompiledController(hover)

    The law is called once from Python when the controller is made (a hover state, the
    Table-1 vehicle) to check that it compiles with the protocol's argument types and writes
    only u[0:4] and dxc[0:n_states]. Each law compiles the engine once (cached on disk:
    a second process loads it; editing the law's file compiles it afresh; a law defined by
    ``exec`` outside any importable module is compiled once per process, not cached).
    """

    calls_python = False

    def __init__(self, law: Dispatcher, **kw: Any) -> None:
        if not isinstance(law, Dispatcher):
            raise ConfigError(
                f"controller: CompiledController needs a numba.njit function, got {law!r} "
                f"(fly a Python function with quadtrack.PythonController)")
        super().__init__(law, **kw)
        self._probe()
        object.__setattr__(self, "law", Law(_law_key(law), user_output, user_held, user=law))

    def _probe(self) -> None:
        n, guard = self.n_states, 4
        y = np.zeros(IXC + NXC)
        veh = VehicleParams()
        ref = np.zeros((4, 5))
        u = np.full(4 + guard, -7.25e301)
        dxc = np.full(n + guard, -7.25e301)
        try:
            self.fn(0.0, y, y[IXC:IXC + n], ref, veh.to_array(), self.params.copy(), u[:4],
                    dxc[:n])
        except NumbaError as exc:
            raise ControllerError(
                f"controller {self.name}: numba could not compile the law with the protocol "
                f"law(t: float, y: float64[:], xc: float64[:], ref: float64[:, :], veh: "
                f"float64[:], p: float64[:], u: float64[:], dxc: float64[:]): "
                f"{str(exc).splitlines()[0]}") from exc
        except Exception as exc:
            raise ControllerError(f"controller {self.name}: the law raised "
                                  f"{type(exc).__name__}: {exc} at a hover state") from exc
        if np.any(u[4:] != -7.25e301) or np.any(dxc[n:] != -7.25e301):
            raise ControllerError(
                f"controller {self.name}: the law writes beyond u[0:4] or dxc[0:{n}] "
                f"(n_states = {n}); give n_states = the number of states it integrates")


__all__ = ["OUTPUTS", "CompiledController", "ControllerError", "PythonController"]
