"""Registry of compiled control laws: how every engine calls a controller.

A :class:`Law` names two compiled functions of one controller, with fixed signatures::

    output(t, y, ty, ref, C, O, u, dx)      fresh evaluation: the command u (T_T, L, M, N)
                                            and the controller-state derivatives dx[IXC:]
    held(t, x_tick, x, ref, u, C, O, dx)    zero-order hold: the controller-state
                                            derivatives for the held command u (None: the
                                            law has no states)

(y: the measured state, ``ty`` the trig tuple of its Euler angles, ref (4, 5), C the belief
vehicle block + gains, O the option array.) A law is registered by creating it (its key must
be unique); a controller returns its law from ``Controller.law``.

The engines take the law as an argument of the compiled loop. Its numba type,
:class:`LawType`, carries the law's key only, so the loop is compiled once per law (only what
a scenario flies is compiled), the law's functions are inlined into the RK4 step, and the
specialisation is cached on disk like any other signature (a numba dispatcher passed as an
argument would not be: its type does not survive a new process). The calls go through
:func:`law_output` and :func:`law_held`, resolved at compile time from the key.
Adding a law is adding a module that creates a :class:`Law`; nothing here changes.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from numba import types
from numba.extending import NativeValue, models, register_model, typeof_impl, unbox

from ..jit import compiled_overload, kernel
from ..layout import IXC, NXC

_LAWS: dict[str, Law] = {}


@dataclass(frozen=True, eq=False)
class Law:
    """A compiled control law: ``output`` and ``held`` (see the module docstring), and, for a
    user's law, the user's own function ``user`` that the adapters call."""

    key: str
    output: Any
    held: Any = None
    user: Any = None

    def __post_init__(self) -> None:
        old = _LAWS.get(self.key)
        if old is not None and self.user is None and (old.output is not self.output
                                                      or old.held is not self.held):
            # the same key for other functions would reuse the other law's cached code
            raise ValueError(f"a control law with key {self.key!r} is already registered")
        _LAWS[self.key] = self  # a user's law of the same key has the same code (its hash)


def registered_laws() -> dict[str, Law]:
    """The registered laws by key (a copy)."""
    return dict(_LAWS)


class LawType(types.Type):
    """numba type of a :class:`Law` argument: the key only (no run-time data)."""

    def __init__(self, key: str) -> None:
        self.law_key = key
        super().__init__(name=f"Law({key})")

    @property
    def key(self):
        return self.law_key


@typeof_impl.register(Law)
def _typeof_law(val: Law, c) -> LawType:
    # called at every call from Python (the adaptive engine: thousands a run): made once
    t = _TYPES.get(val.key)
    if t is None:
        t = _TYPES[val.key] = LawType(val.key)
    return t


_TYPES: dict[str, LawType] = {}


register_model(LawType)(models.OpaqueModel)


@unbox(LawType)
def _unbox_law(typ, obj, c):
    return NativeValue(c.context.get_dummy_value())


def law_output(law, t, y, ty, ref, C, O, u, dx) -> None:  # pragma: no cover - compiled only
    """Fresh evaluation of ``law`` (compiled code only)."""
    raise NotImplementedError("law_output is only callable from compiled code")


def law_held(law, t, x_tick, x, ref, u, C, O, dx) -> None:  # pragma: no cover - compiled only
    """Held (zero-order-hold) evaluation of ``law`` (compiled code only)."""
    raise NotImplementedError("law_held is only callable from compiled code")


def _lookup(law) -> Law:
    if not isinstance(law, LawType):
        return None
    return _LAWS[law.law_key]


@compiled_overload(law_output)
def _law_output(law, t, y, ty, ref, C, O, u, dx):
    reg = _lookup(law)
    if reg is None:
        return None
    out, user = reg.output, reg.user
    if user is None:
        def impl(law, t, y, ty, ref, C, O, u, dx):
            out(t, y, ty, ref, C, O, u, dx)
    else:
        def impl(law, t, y, ty, ref, C, O, u, dx):
            out(user, t, y, ref, C, O, u, dx)
    return impl


@compiled_overload(law_held)
def _law_held(law, t, x_tick, x, ref, u, C, O, dx):
    reg = _lookup(law)
    if reg is None:
        return None
    held, user = reg.held, reg.user
    if held is None:
        def impl(law, t, x_tick, x, ref, u, C, O, dx):
            pass
    elif user is None:
        def impl(law, t, x_tick, x, ref, u, C, O, dx):
            held(t, x_tick, x, ref, u, C, O, dx)
    else:
        def impl(law, t, x_tick, x, ref, u, C, O, dx):
            held(user, t, x_tick, x, ref, u, C, O, dx)
    return impl


# --- helpers the built-in laws share -------------------------------------------------
@kernel(inline=True)
def paper_measurement(x):
    """The paper's measurement from the full state: every entry but ż = x[5]."""
    return (x[0], x[1], x[2], x[3], x[4], x[6], x[7], x[8], x[9], x[10], x[11])


@kernel(inline=True)
def controller_states(x):
    """The controller-state slots x[IXC:IXC+NXC] as a tuple (values, not an array view)."""
    return (x[IXC], x[IXC + 1], x[IXC + 2], x[IXC + 3], x[IXC + 4], x[IXC + 5], x[IXC + 6],
            x[IXC + 7], x[IXC + 8], x[IXC + 9], x[IXC + 10], x[IXC + 11])


def store_states(dx, d) -> None:  # pragma: no cover
    """dx[IXC:IXC+len(d)] = the tuple d, and zero in the law's unused slots up to NXC."""
    raise NotImplementedError("compiled code only")


@compiled_overload(store_states)
def _store_states(dx, d):
    # one store per slot, written out: a loop with the tuple indexed at run time would put
    # the tuple in memory, and a lane loop around the law would no longer vectorise
    # (benchmarks/lane_loop_spike.py)
    if not isinstance(d, types.BaseTuple):
        return None
    lines = [f"    dx[{IXC + i}] = d[{i}]" for i in range(len(d))]
    lines += [f"    dx[{IXC + i}] = 0.0" for i in range(len(d), NXC)]
    ns: dict = {"__name__": __name__}  # the generated function's module: this one
    exec("def impl(dx, d):\n" + "\n".join(lines) + "\n", ns)
    return ns["impl"]
