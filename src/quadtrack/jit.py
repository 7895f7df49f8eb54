"""The one decorator for compiled model, controller and engine code.

``@kernel`` = ``numba.njit(cache=True, fastmath=FASTMATH, error_model="numpy",
no_cfunc_wrapper=True)``: cached on disk (see :mod:`quadtrack._cache`), without the C-callable
wrapper numba otherwise builds for every function (nothing here takes a function's C
address; 58 wrappers less to lower and compile on a first run), with the fast-math flags
that only contract (FMA), use reciprocals, ignore the sign of zero and allow approximate
library functions. Not set:
``reassoc`` (re-association would undo compensated arithmetic such as the argument
reduction of :func:`quadtrack.mathfn.sincos`) and ``nnan``/``ninf`` (the engines' domain
check must see non-finite values exactly). Measured effect of the flags on the paper's
run: see benchmarks/README.md.

Inlining, two kinds (the split decides compile time; see benchmarks/README.md, "Compile
time"):

* ``@kernel`` (the default): the function is compiled once per signature and called;
  LLVM inlines it where its cost model says it pays (the small scalar model functions:
  rotations, rotor wrench, saturations, wind and aerodynamics). Compiling these once
  instead of at every call site cut the first run from 84 s to 38 s.
* ``@kernel(inline=True)``: numba inlines the body into every caller before typing. For
  the wiring that passes arrays (the closed loop, the RK4 step, the laws' inner pieces,
  compiled into one function without reference counting) and hot leaves the measurement
  showed LLVM leaving as calls (:func:`~quadtrack.mathfn.sincos`, the actuator chain):
  each costs compile time at every call site, so the list stays short.
* ``@kernel(forceinline=True)`` (numba's own option): compiled once by numba, its LLVM
  function marked ``alwaysinline``, so LLVM inlines it into every caller after numba's
  typing. For the laws' entry points (one call site, a large body: typed once instead of
  inside the time loop and again at the overload's inlining) and for the hot leaves LLVM's
  cost model left as calls (the harmonic reference, the attitude's trig, the domain check,
  the signed rotor speed): the paper's cold first run 0.82× (benchmarks/README.md,
  "Compile time"), the same machine code for every scenario the switch was checked on.
  Where it changed the last bits of a trajectory (``sincos``, the geometric law) or cost
  more than it saved (the RK4 step) the function stays numba-inlined.
"""

from __future__ import annotations

from numba import njit
from numba import types as nbtypes
from numba.extending import NativeValue, models, register_model, typeof_impl, unbox

from . import _numba_patches, _numba_symbols

_numba_patches.install()  # compile time: numba's inliner and flag comparisons (see there)
_numba_symbols.install()  # one machine code per symbol: a caller runs the code it was built with

FASTMATH = {"contract", "arcp", "nsz", "afn"}


def kernel(func=None, *, inline: bool = False, **options):
    """Compile ``func`` with the project's options; ``inline=True`` has numba inline it into
    every caller (see the module docstring); extra numba options pass on."""
    opts = {"cache": True, "fastmath": set(FASTMATH), "error_model": "numpy",
            "no_cfunc_wrapper": True, **options}
    if inline:
        opts["inline"] = "always"
    deco = njit(**opts)
    return deco if func is None else deco(func)


#: Every stub given a compiled implementation by :func:`compiled_overload`, with its
#: generator: the lane engine (:mod:`quadtrack.engines.lane_jit`) compiles the same
#: generators a second way, without re-writing them.
OVERLOADS: dict = {}


class ConstantType(nbtypes.Type):
    """numba type of a Python object that carries a compile-time constant ``value`` (in the
    type's name, so numba compiles and caches one function per value); at run time the
    argument is a dummy."""

    def __init__(self, value) -> None:
        self.value = value
        super().__init__(name=f"{type(self).__name__.removesuffix('Type')}({value!r})")


def register_constant(cls: type, numba_type: type, attr: str) -> None:
    """Type instances of ``cls`` as ``numba_type(obj.<attr>)``, passed as a dummy."""
    typeof_impl.register(cls)(lambda val, c: numba_type(getattr(val, attr)))
    register_model(numba_type)(models.OpaqueModel)
    unbox(numba_type)(lambda typ, obj, c: NativeValue(c.context.get_dummy_value()))


def constant_value(numba_type: type, doc: str):
    """A function of compiled code only that returns the ``value`` of its argument of type
    ``numba_type`` (a :class:`ConstantType`) as a compile-time constant; ``doc`` its
    docstring."""
    from numba.extending import overload

    def read(c):  # pragma: no cover - compiled only
        raise NotImplementedError("compiled code only")
    read.__doc__ = doc

    @overload(read, inline="always")
    def _read(c):
        if isinstance(c, numba_type):
            v = c.value

            def impl(c):
                return v
            return impl
        return None
    return read


def compiled_overload(stub):
    """``numba.extending.overload(stub, inline="always")``, recorded in :data:`OVERLOADS`
    (the one way the package gives a Python stub a compile-time implementation)."""
    from numba.extending import overload

    def deco(generator):
        OVERLOADS[stub] = generator
        return overload(stub, inline="always")(generator)
    return deco


def interpreted(func):
    """The Python function of a ``@kernel`` as the interpreter runs it, the kernels it calls
    interpreted too (no compile): for a switch read once from Python, such as
    :meth:`quadtrack.model.flown.Flown.of` reading ``has_motors(P)``, whose compiled version
    only the engines' loops need. Each of those costs ≈ 0.05 s of numba's compile on a first
    run, for a comparison or two; interpreted it costs microseconds and is the same source.
    Only for functions of comparisons and logic (the compiled ones use fast-math arithmetic,
    which may round differently)."""
    from numba.core.registry import CPUDispatcher

    return _interpreted(func) if isinstance(func, CPUDispatcher) else func


_INTERPRETED: dict = {}  #: dispatcher → its interpreted function


def _interpreted(disp):
    if disp in _INTERPRETED:
        return _INTERPRETED[disp]
    import types

    from numba.core.registry import CPUDispatcher

    f = disp.py_func
    names = f.__code__.co_names
    env = dict(f.__globals__)
    fn = types.FunctionType(f.__code__, env, f.__name__, f.__defaults__, f.__closure__)
    _INTERPRETED[disp] = fn  # before the callees: a recursive call finds it
    for name in names:
        if isinstance(env.get(name), CPUDispatcher):
            env[name] = _interpreted(env[name])
    return fn
