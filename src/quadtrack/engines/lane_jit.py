"""The package's compiled functions, compiled a second way for the lane engine.

The lane engine (:mod:`quadtrack.engines.lanes`) advances L runs in lockstep and wants every
stage of the closed loop to be one loop over the lanes that the compiler vectorises. Three
things stop LLVM's vectoriser in the code the scalar engines compile
(docs/accelerators.md, points 1-6): calls it does not inline, branchy or libm
elementary functions, and per-run arrays it cannot prove disjoint. This module removes them
without writing any equation again:

* :func:`lane_variant` re-jits a compiled function from its own Python source with
  ``inline="always"`` and with every compiled function it reaches (globals, closure cells,
  the implementations of the package's overloads, :data:`quadtrack.jit.OVERLOADS`) replaced
  by its lane variant, recursively; ``math.tanh`` and :func:`~quadtrack.mathfn.tanh` become
  :func:`~quadtrack.mathfn.tanh_lanes` (≤ 3 ulp), ``math.sin``, ``math.cos`` and
  ``math.tan`` their inline forms (:data:`LANE_MATH`; ≤ 2.3e-16 of libm, tan ≤ 4 ulp) and
  :func:`~quadtrack.mathfn.sincos` becomes :func:`~quadtrack.mathfn.sincos_lanes` (equal
  for |x| < 1e5). :func:`lane_family` makes a second set of variants with some functions
  replaced (the lane engine's unsaturated pass).
* :class:`LaneColumnType`: run l's view of a flat struct-of-arrays buffer, element j of lane l
  at ``(off + j)·L + l`` with L a compile-time constant (:class:`Lanes`, carried by the
  column's type: a kernel is compiled for one lane count, :func:`lanes_for`). It supports what the
  model and the laws do with their arrays: ``a[j]``, ``a[j] = v``, ``a[i:k]`` (again a
  column), ``a.shape`` and ``len(a)``. With it every lane's rows are provably disjoint.
* :func:`lane_kernel`: ``njit`` with numba's internal ``noalias`` flag (array arguments do not
  alias each other), registered here as a jit option; without it (another numba) the engine
  computes the same numbers, only slower.
"""

from __future__ import annotations

import functools
import inspect
import math
import operator
import types

from numba import njit
from numba import types as nbtypes
from numba.core import cgutils, ir_utils
from numba.core.registry import CPUDispatcher
from numba.extending import (
    intrinsic,
    models,
    overload,
    overload_attribute,
    register_model,
)

from .. import mathfn
from ..jit import FASTMATH, OVERLOADS, ConstantType, constant_value, register_constant

#: Lanes per group of a kernel without optional models: runs advancing in lockstep (8
#: AVX-512 or 2 × 4 AVX2 doubles per instruction, unrolled four times).
LANES = 32
#: Lanes per group of a kernel that flies optional models (motors, environment, sensors,
#: noise): its group's working set (up to 33 state rows in eight buffers, P's model blocks,
#: the noise samples) fits the 48 KB L1 of a Zen 5 core at 8 lanes and not at 32; measured in
#: benchmarks/README.md ("The lane count per kernel").
LANES_MODELS = 8


def lanes_for(flown) -> int:
    """The lane count of the kernels that fly ``flown`` (:class:`~quadtrack.model.flown.Flown`):
    :data:`LANES_MODELS` with any optional model (:attr:`Flown.any_model`), else
    :data:`LANES`."""
    return LANES_MODELS if flown.any_model else LANES

_OPTS = {"fastmath": set(FASTMATH), "error_model": "numpy"}

try:  # numba's Flags.noalias as a jit option (not public: see the module docstring)
    from numba.core.cpu import CPUTargetOptions
    from numba.core.options import TargetOptions

    if not hasattr(CPUTargetOptions, "noalias"):
        CPUTargetOptions.noalias = TargetOptions.Mapping("noalias")
    NOALIAS = True
except (ImportError, AttributeError):  # pragma: no cover - another numba
    NOALIAS = False


def lane_kernel(func=None, **options):
    """``njit(cache=True, _nrt=False)`` with the project's math flags and array arguments
    declared not to alias (where numba allows it)."""
    opts = {"cache": True, "_nrt": False, **_OPTS, **options}
    if NOALIAS:
        opts["noalias"] = True
    deco = njit(**opts)
    return deco if func is None else deco(func)


# --- run l's column of a flat struct-of-arrays buffer -------------------------------------
class LaneRows:
    """A buffer's row count as a compile-time constant (its numba type carries ``n``): with
    it, loops over a column's rows (``range(IXC, x.shape[0])``) have a constant trip
    count, LLVM unrolls them, and the loop over the lanes around them vectorises (LLVM
    vectorises innermost loops only)."""

    def __init__(self, n: int) -> None:
        self.n = int(n)


class LaneRowsType(ConstantType):
    """:class:`LaneRows` in compiled code: ``value`` the row count."""


register_constant(LaneRows, LaneRowsType, "n")


row_count = constant_value(LaneRowsType, "The int n of a :class:`LaneRows` (a constant of "
                           "the compiled code).")


class Lanes:
    """A kernel's lane count L as a compile-time constant (its numba type carries it): the
    stride of every flat struct-of-arrays buffer (:func:`lane_column`) and the trip count
    of the loops over the lanes (:func:`lane_count`)."""

    def __init__(self, n: int) -> None:
        self.n = int(n)


class LanesType(ConstantType):
    """:class:`Lanes` in compiled code: ``value`` the lane count."""


register_constant(Lanes, LanesType, "n")


lane_count = constant_value(LanesType, "The int L of a :class:`Lanes` (a constant of the "
                            "compiled code).")


class LaneOptions:
    """A lane group's option array (the law's ``O``, int64) as a compile-time constant: its
    numba type carries the values, so in the lane kernels ``O[k]`` is a constant and LLVM
    drops the code of the options that are off. The scalar engines branch on them (cheap);
    a vectorised lane loop cannot branch and would compute every option's code for every
    lane and select (measured: the paper's stage 1.3× slower, docs/accelerators.md). One
    lane kernel is compiled per law, set of models *and* option set."""

    def __init__(self, values) -> None:
        self.values = tuple(int(v) for v in values)


class LaneOptionsType(ConstantType):
    """:class:`LaneOptions` in compiled code: ``value`` the tuple of option values."""


register_constant(LaneOptions, LaneOptionsType, "values")


@overload(operator.getitem, prefer_literal=True)
def _options_getitem(o, k):
    if not isinstance(o, LaneOptionsType):
        return None
    vals = o.value
    if isinstance(k, nbtypes.IntegerLiteral):
        v = vals[k.literal_value]

        def const(o, k):
            return v
        return const
    if isinstance(k, nbtypes.Integer):  # a run-time index: the constant tuple's entry
        def impl(o, k):
            return vals[k]
        return impl
    return None


@overload(len)
def _options_len(o):
    if isinstance(o, LaneOptionsType):
        n = len(o.value)

        def impl(o):
            return n
        return impl
    return None


class LaneColumnType(nbtypes.Type):
    """numba type of (array, lane, offset, stop): element j is ``arr[(off + j)·L + lane]``
    for 0 <= j < stop − off (the index is not checked, negative indices are not supported);
    the lane count L is the type's (``lanes``)."""

    def __init__(self, arr: nbtypes.Array, lanes: int) -> None:
        self.arr = arr
        self.lanes = int(lanes)
        super().__init__(name=f"LaneColumn({arr}, {self.lanes})")


@register_model(LaneColumnType)
class _LaneColumnModel(models.StructModel):
    def __init__(self, dmm, fe_type):
        super().__init__(dmm, fe_type, [("arr", fe_type.arr), ("col", nbtypes.intp),
                                        ("off", nbtypes.intp), ("stop", nbtypes.intp)])


@intrinsic
def _make_column(typingctx, arr, col, off, stop, lanes):
    if not (isinstance(arr, nbtypes.Array) and arr.ndim == 1
            and isinstance(lanes, LanesType)):
        return None
    sig = LaneColumnType(arr, lanes.value)(arr, col, off, stop, lanes)

    def codegen(context, builder, signature, args):
        st = cgutils.create_struct_proxy(signature.return_type)(context, builder)
        st.arr = args[0]
        for name, k in (("col", 1), ("off", 2), ("stop", 3)):
            setattr(st, name, context.cast(builder, args[k], signature.args[k], nbtypes.intp))
        return st._getvalue()
    return sig, codegen


@intrinsic
def _sub_column(typingctx, lc, off, stop):
    """The column ``lc`` with another offset and stop (a slice of it: the same type)."""
    if not isinstance(lc, LaneColumnType):
        return None
    sig = lc(lc, off, stop)

    def codegen(context, builder, signature, args):
        st = cgutils.create_struct_proxy(signature.return_type)(context, builder,
                                                               value=args[0])
        st.off = context.cast(builder, args[1], signature.args[1], nbtypes.intp)
        st.stop = context.cast(builder, args[2], signature.args[2], nbtypes.intp)
        return st._getvalue()
    return sig, codegen


def _field(name: str):
    @intrinsic
    def get(typingctx, lc):
        if not isinstance(lc, LaneColumnType):
            return None
        ret = lc.arr if name == "arr" else nbtypes.intp

        def codegen(context, builder, signature, args):
            st = cgutils.create_struct_proxy(signature.args[0])(context, builder, value=args[0])
            return getattr(st, name)
        return ret(lc), codegen
    return get


_arr, _col, _off, _stop = _field("arr"), _field("col"), _field("off"), _field("stop")


def lane_column(arr, col, lanes, rows=None):  # pragma: no cover - compiled only
    """Lane ``col``'s column of the flat struct-of-arrays buffer ``arr`` (length n·L, L the
    :class:`Lanes` ``lanes``); ``rows`` a :class:`LaneRows` to make n a compile-time
    constant."""
    raise NotImplementedError("compiled code only")


@overload(lane_column, inline="always")
def _lane_column(arr, col, lanes, rows=None):
    if not isinstance(lanes, LanesType):
        return None
    L = lanes.value
    if isinstance(rows, LaneRowsType):
        n = rows.value

        def impl(arr, col, lanes, rows=None):
            return _make_column(arr, col, 0, n, lanes)
    else:
        def impl(arr, col, lanes, rows=None):
            return _make_column(arr, col, 0, arr.shape[0] // L, lanes)
    return impl


def _column_alias(lhs, args, alias_map, arg_aliases) -> None:
    """numba's alias analysis: a lane column (``lane_column``, ``_make_column``) aliases its
    buffer, args[0]."""
    ir_utils._add_alias(lhs, args[0].name, alias_map, arg_aliases)


for _fn in ("lane_column", "_make_column", "_sub_column"):
    ir_utils.alias_func_extensions[(_fn, __name__)] = _column_alias

_find_aliases = ir_utils.find_potential_aliases


def _find_aliases_closed(blocks, args, typemap, func_ir, alias_map=None, arg_aliases=None):
    """numba's ``find_potential_aliases`` with the aliases of the arguments closed over the
    alias map. numba's dead-code elimination drops a ``setitem`` whose target is dead after
    it unless the target is an argument's alias; its analysis adds ``b`` to the arguments'
    aliases for ``b = a`` only if it has seen ``a`` become one already, so after numba-level
    inlining (every lane variant) a store into a lane column as the column variable's last
    use (``nz[NZ_DRY + 1] = v`` at the end of a function) was dropped — silently, measured,
    tests/test_lanes.py::test_stores_into_a_lane_column_are_kept. More aliases only keep
    more statements."""
    am, aa = _find_aliases(blocks, args, typemap, func_ir, alias_map, arg_aliases)
    for v in list(aa):
        aa |= am.get(v, set())
    return am, aa


if not getattr(ir_utils.find_potential_aliases, "quadtrack_closed", False):
    _find_aliases_closed.quadtrack_closed = True  # type: ignore[attr-defined]
    ir_utils.find_potential_aliases = _find_aliases_closed


@overload(operator.getitem)
def _getitem(lc, j):
    if not isinstance(lc, LaneColumnType):
        return None
    if isinstance(j, nbtypes.SliceType):
        def impl(lc, j):  # a[i:k] with 0 <= i (numba fills an omitted start with 0)
            off = _off(lc) + j.start
            return _sub_column(lc, off, min(_off(lc) + j.stop, _stop(lc)))
        return impl
    if isinstance(j, nbtypes.Integer):
        L = lc.lanes

        def impl(lc, j):
            return _arr(lc)[(_off(lc) + j) * L + _col(lc)]
        return impl
    return None


@overload(operator.setitem)
def _setitem(lc, j, v):
    if isinstance(lc, LaneColumnType) and isinstance(j, nbtypes.Integer):
        L = lc.lanes

        def impl(lc, j, v):
            _arr(lc)[(_off(lc) + j) * L + _col(lc)] = v
        return impl
    return None


@overload_attribute(LaneColumnType, "shape")
def _shape(lc):
    def impl(lc):
        return (_stop(lc) - _off(lc),)
    return impl


@overload(len)
def _len(lc):
    if isinstance(lc, LaneColumnType):
        def impl(lc):
            return _stop(lc) - _off(lc)
        return impl
    return None


# --- the same source, compiled inline and branch-free ---------------------------------------
_MATH = types.ModuleType("math_lanes")  # ``math`` as the lane variants see it
_MATH.__dict__.update({k: getattr(math, k) for k in dir(math) if not k.startswith("_")})
#: ``math``'s elementary functions the lane variants compute inline and branch-free
#: (:mod:`quadtrack.mathfn`): a libm call in a loop over the lanes is made lane by lane
#: (the geometric and PID laws' attitude sines were half of their lane batches' time).
LANE_MATH = {"tanh": mathfn.tanh_lanes, "sin": mathfn.sin_lanes, "cos": mathfn.cos_lanes,
             "tan": mathfn.tan_lanes}
for _name, _fn in LANE_MATH.items():
    setattr(_MATH, _name, njit(inline="always", **_OPTS)(_fn.py_func))


class LaneFamily:
    """A set of lane variants: what each compiled function reached is replaced by (its
    ``swap``: the base family's ``math`` and inline elementary functions, and a family's
    own replacements) and the variants made so far (``made``, keyed by the original's id)."""

    def __init__(self, name: str, swap: dict[int, object]) -> None:
        self.name = name
        self.swap = swap
        self.made: dict[int, object] = {}


_BASE = LaneFamily("", {id(math): _MATH})
_SWAP = _BASE.swap  # the base family's replacements (every family starts from them)
_OMITTED: dict[int, object] = {}  # lane_omit's stubs, in every family


def lane_family(name: str, swaps: dict) -> LaneFamily:
    """A family of lane variants in which each key of ``swaps`` (a compiled function
    reached by the code) is replaced by its value (compiled ``inline="always"``), on top of
    the base family's replacements: for a second compilation of the same closed loop that
    differs in one function (:data:`quadtrack.engines.lanes.UNSATURATED`)."""
    return LaneFamily(name, {**_SWAP, **{id(k): v for k, v in swaps.items()}})


def _code_names(code: types.CodeType) -> set[str]:
    names = set(code.co_names)
    for c in code.co_consts:
        if isinstance(c, types.CodeType):
            names |= _code_names(c)
    return names


def _swapped(v, family: LaneFamily):
    if id(v) in family.swap:
        return family.swap[id(v)]
    if isinstance(v, CPUDispatcher):
        return lane_variant(v, family)
    try:
        if v in OVERLOADS:
            return lane_overload(v, family)
    except TypeError:  # unhashable
        pass
    return v


def _rewritten(fn: types.FunctionType, family: LaneFamily = _BASE) -> types.FunctionType:
    """``fn`` with every global and closure cell it uses swapped for its lane variant."""
    g = fn.__globals__
    names = [n for n in _code_names(fn.__code__) if n in g]
    new_g = dict(g)
    for n in names:
        new_g[n] = _swapped(g[n], family)
    closure = None
    if fn.__closure__:
        closure = tuple(types.CellType(_swapped(c.cell_contents, family))
                        for c in fn.__closure__)
    out = types.FunctionType(fn.__code__, new_g, fn.__name__, fn.__defaults__, closure)
    out.__qualname__ = fn.__qualname__
    out.__module__ = fn.__module__
    return out


def lane_variant(f, family: LaneFamily = _BASE):
    """The lane variant of the compiled function ``f`` in ``family`` (made once; see the
    module docstring)."""
    key = id(f)
    if key not in family.made:
        family.made[key] = None  # a recursion guard
        family.made[key] = njit(inline="always", **_OPTS)(_rewritten(f.py_func, family))
    return family.made[key]


def lane_overload(stub, family: LaneFamily = _BASE):
    """The lane variant of a stub with a recorded overload (``jit.compiled_overload``): a
    new stub whose implementations are the overload's, rewritten (made once per family)."""
    key = id(stub)
    if key in _OMITTED:
        return _OMITTED[key]
    if key not in family.made:
        gen = OVERLOADS[stub]
        suffix = "_lanes" + (f"_{family.name}" if family.name else "")
        new = types.FunctionType(stub.__code__, stub.__globals__, stub.__name__ + suffix,
                                 stub.__defaults__, stub.__closure__)

        @functools.wraps(gen)
        def gen_lanes(*args, **kwargs):
            impl = gen(*args, **kwargs)
            return None if impl is None else _rewritten(impl, family)

        overload(new, inline="always")(gen_lanes)
        family.made[key] = new
    return family.made[key]


def lane_omit(stub) -> None:
    """Compile the recorded overload ``stub`` to nothing in the lane variants made from now
    on (every family): for a path the lane engine never takes (the held evaluation of
    zero-order hold), which would otherwise be typed and compiled with every stage
    (compile time only: the vectorised code is the same)."""
    gen = OVERLOADS[stub]
    names = list(inspect.signature(gen).parameters)
    ns: dict = {"__name__": __name__}
    exec(f"def impl({', '.join(names)}):\n    pass\n", ns)
    impl = ns["impl"]
    new = types.FunctionType(stub.__code__, stub.__globals__, stub.__name__ + "_omitted",
                             stub.__defaults__, stub.__closure__)

    @functools.wraps(gen)
    def gen_omitted(*args, **kwargs):
        return impl

    overload(new, inline="always")(gen_omitted)
    _OMITTED[id(stub)] = new


_SWAP[id(mathfn.sincos)] = lane_variant(mathfn.sincos_lanes)
_SWAP[id(mathfn.tanh)] = lane_variant(mathfn.tanh_lanes)
