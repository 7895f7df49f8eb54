"""quadtrack._numba_patches: numba's inliner copies IR the same way, only faster; compile-flag
equality and hash give numba's own results."""

from __future__ import annotations

import copy
import os
import subprocess
import sys

import numpy as np
import pytest
from numba import njit
from numba.core import inline_closurecall as icc
from numba.core.compiler import Flags, run_frontend

import quadtrack  # noqa: F401  (installs the patches)
from quadtrack import _numba_patches as patches


def _branchy(x, n):
    s = 0.0
    for i in range(n):
        if x > i:
            s += x * i
        elif x < -i:
            s -= x
        else:
            s += 1.0
    while s > 100.0:
        s *= 0.5
    return s


def test_installed_on_this_numba():
    # the numba the package pins has the internals the patches were written for
    assert patches.INSTALLED == {"inline_copy", "config_eq", "live_map", "inline_typing",
                                 "inline_memo", "remove_dead", "list_vars", "gc_thresholds"}
    assert icc.copy.__name__ == patches._SHIM_NAME
    from numba.core import analysis, ir_utils
    from numba.parfors import parfor
    assert analysis.compute_live_map is ir_utils.compute_live_map is patches.compute_live_map
    assert parfor.compute_live_map is patches.compute_live_map
    assert ir_utils.remove_dead_block is patches.remove_dead_block
    assert patches.NUMBA_LIVE_MAP.__module__ == "numba.core.analysis"


def _copy_blocks(the_ir, deep):
    """What inline_ir's nested copy_ir does, with ``deep`` as its ``copy.deepcopy``."""
    def copy_ir(the_ir):  # named as numba's: the patch recognises its frame
        kernel_copy = the_ir.copy()
        kernel_copy.blocks = {}
        for label in the_ir.blocks:
            kernel_copy.blocks[label] = deep(the_ir.blocks[label])
        return kernel_copy
    return copy_ir(the_ir)


def test_inline_copy_same_ir_one_scope():
    fir = run_frontend(_branchy)
    before = fir.dump_to_string() if hasattr(fir, "dump_to_string") else None
    plain = _copy_blocks(fir, copy.deepcopy)
    fast = _copy_blocks(fir, patches._deepcopy)
    assert len(fir.blocks) > 5
    for label in fir.blocks:  # statement for statement the same IR
        a, b = plain.blocks[label], fast.blocks[label]
        assert [str(s) for s in a.body] == [str(s) for s in b.body]
        assert a.scope == b.scope == fir.blocks[label].scope
    scopes = {id(b.scope) for b in fast.blocks.values()}
    assert len(scopes) == 1  # one copy of the scope, shared (numba: one per block)
    assert len({id(b.scope) for b in plain.blocks.values()}) == len(fir.blocks)
    assert scopes.isdisjoint({id(b.scope) for b in fir.blocks.values()})
    # a second copy of the same IR is a new copy (the memo is per IR copy)
    again = _copy_blocks(fir, patches._deepcopy)
    assert {id(b.scope) for b in again.blocks.values()}.isdisjoint(scopes)
    # renaming in the copy (as inline_ir does) leaves the original alone
    n0 = len(fir.blocks[min(fir.blocks)].scope.localvars._con)
    next(iter(fast.blocks.values())).scope.redefine("x", loc=fir.loc)
    assert len(fir.blocks[min(fir.blocks)].scope.localvars._con) == n0
    if before is not None:
        assert fir.dump_to_string() == before


def test_inlined_function_compiles_and_agrees():
    inner = njit(inline="always")(_branchy)

    @njit
    def outer(x, n):
        return inner(x, n) + inner(-x, n + 1)

    for x in (-7.5, -0.3, 0.0, 2.25, 40.0):
        assert outer(x, 9) == _branchy(x, 9) + _branchy(-x, 10)


def test_config_eq_and_hash_are_numbas():
    rng = np.random.default_rng(3)
    names = ["nrt", "boundscheck", "debuginfo", "no_cpython_wrapper", "release_gil",
             "auto_parallel", "noalias", "forceinline", "no_rewrites", "error_model"]
    names = [n for n in names if n in Flags.options]
    flags = []
    for _ in range(60):
        f = Flags()
        for n in rng.choice(names, size=rng.integers(0, 4), replace=False):
            default = Flags.options[n].default
            if n == "error_model":
                setattr(f, n, str(rng.choice(["python", "numpy"])))
            elif rng.random() < 0.3:
                setattr(f, n, default)  # set explicitly to its default: still equal
            elif isinstance(default, bool):
                setattr(f, n, not default)
        flags.append(f)
    flags.append(Flags())
    equal_pairs = 0
    for a in flags:
        for b in flags:
            want = a.values() == b.values()
            assert (a == b) is want
            equal_pairs += want
            assert hash(a) == hash(tuple(sorted(a.values())))
    assert equal_pairs > len(flags)  # the sample has equal flag sets built differently
    assert (Flags() == object()) is False


def test_opt_out_leaves_numba_alone():
    env = {**os.environ, "QUADTRACK_NUMBA_PATCHES": "0"}
    code = ("import copy, quadtrack; from quadtrack import _numba_patches as p; "
            "from numba.core import inline_closurecall as icc; "
            "from numba.core import dispatcher as d; from numba.core.typing import templates as t; "
            "print(sorted(p.INSTALLED), icc.copy is copy, "
            "d._DispatcherBase.get_call_template.__module__, "
            "t._OverloadFunctionTemplate.generic.__module__)")
    r = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                       check=True)
    assert r.stdout.split() == ["[]", "True", "numba.core.dispatcher",
                                "numba.core.typing.templates"]


def _random_flow(rng, n: int, nvars: int):
    """A random control-flow graph of n blocks (all reachable from block 0, with loops, self
    loops and several exits) and random use and definition sets."""
    from numba.core.controlflow import CFGraph

    g = CFGraph()
    for i in range(n):
        g.add_node(i)
    for i in range(1, n):
        g.add_edge(int(rng.integers(0, i)), i)  # a tree from the entry: all reachable
    for _ in range(int(rng.integers(0, 2 * n))):
        g.add_edge(int(rng.integers(0, n)), int(rng.integers(0, n)))  # loops, joins
    g.set_entry_point(0)
    g.process()
    names = [f"v{k}" for k in range(nvars)]
    use = {i: set(rng.choice(names, size=rng.integers(0, 6))) for i in range(n)}
    dfn = {i: set(rng.choice(names, size=rng.integers(0, 6))) for i in range(n)}
    return g, {i: None for i in range(n)}, use, dfn


def test_live_map_is_numbas_on_random_graphs():
    """The bit-set liveness gives numba's sets exactly, on 300 random graphs."""
    rng = np.random.default_rng(11)
    nonempty = 0
    for _ in range(300):
        g, blocks, use, dfn = _random_flow(rng, int(rng.integers(1, 40)),
                                           int(rng.integers(1, 60)))
        want = patches.NUMBA_LIVE_MAP(g, blocks, use, dfn)
        got = patches.compute_live_map(g, blocks, use, dfn)
        assert got == want
        assert list(got) == list(want)  # the same blocks, in the same order
        nonempty += sum(bool(v) for v in want.values())
    assert nonempty > 1000  # the sample exercises the fix points


def test_live_map_is_numbas_in_a_real_compile(monkeypatch):
    """Every liveness numba asks for while compiling (and inlining) a function with loops and
    branches: the patched result equals numba's own."""
    from numba.core import analysis, ir_utils

    calls = []

    def both(cfg, blocks, use, dfn):
        want = patches.NUMBA_LIVE_MAP(cfg, blocks, use, dfn)
        got = patches.compute_live_map(cfg, blocks, use, dfn)
        calls.append(got == want and sum(map(len, want.values())))
        return want

    monkeypatch.setattr(analysis, "compute_live_map", both)
    monkeypatch.setattr(ir_utils, "compute_live_map", both)
    inner = njit(inline="always")(_branchy)

    @njit
    def outer(x, n):
        return inner(x, n) + inner(-x, n + 1)

    assert outer(2.25, 9) == _branchy(2.25, 9) + _branchy(-2.25, 10)
    assert len(calls) > 5 and all(c is not False for c in calls) and sum(calls) > 50


# --- inline overloads: typed once, never compiled alone --------------------------------
_OVERLOAD_CODE = r"""
import sys
import quadtrack  # the patches (unless QUADTRACK_NUMBA_PATCHES=0)
import numba
from numba import njit
from numba.core import event, inline_closurecall as icc
from numba.extending import overload

def poly(x, k):
    raise NotImplementedError

@overload(poly, inline="always")
def _poly(x, k):
    if isinstance(k, numba.types.Integer):
        def impl(x, k):  # branchy enough to be worth typing
            s = 0.0
            for i in range(k):
                s = s * x + (i if i % 2 else -i)
            return s
        return impl

def lit(x, k):
    raise NotImplementedError

@overload(lit, inline="always")
def _lit(x, k):
    if isinstance(k, numba.types.IntegerLiteral):
        v = k.literal_value
        def impl(x, k):
            return x * v
        return impl
    def impl(x, k):
        return numba.literally(k)
    return impl

@njit(cache=False)
def caller(x, y):
    return poly(x, 5) + poly(y, 5) + poly(x + y, 7) + lit(x, 3)

compiled, untyped = [], []
class L(event.Listener):
    def on_start(self, ev):
        compiled.append(ev.data["dispatcher"].py_func.__qualname__)
    def on_end(self, ev):
        pass
event.register("numba:compile", L())
orig = icc.InlineWorker.run_untyped_passes
def count(self, func, enable_ssa=False):
    untyped.append(func.__qualname__)
    return orig(self, func, enable_ssa)
icc.InlineWorker.run_untyped_passes = count
print(repr(caller(0.75, -1.5)))
print(sum(c.startswith("_poly") for c in compiled), sum(u.startswith("_poly") for u in untyped))
"""


def _run_overload_code(patched: bool) -> tuple[float, int, int]:
    env = {**os.environ, "QUADTRACK_NUMBA_PATCHES": "1" if patched else "0"}
    r = subprocess.run([sys.executable, "-c", _OVERLOAD_CODE], env=env, capture_output=True,
                       text=True, check=True)
    value, counts = r.stdout.strip().splitlines()[-2:]
    n_compiled, n_untyped = map(int, counts.split())
    return float(value), n_compiled, n_untyped


def _poly(x: float, k: int) -> float:
    s = 0.0
    for i in range(k):
        s = s * x + (i if i % 2 else -i)
    return s


def test_inline_overloads_typed_once_not_compiled_alone():
    """An ``inline="always"`` overload called at three sites (two signatures) plus one that
    needs ``literally``: the same value with and without the patches; unpatched, numba
    compiles the implementation alone and runs its untyped passes at every re-typing;
    patched it compiles nothing alone and types it once per signature."""
    want = _poly(0.75, 5) + _poly(-1.5, 5) + _poly(-0.75, 7) + 0.75 * 3
    v0, c0, u0 = _run_overload_code(False)
    v1, c1, u1 = _run_overload_code(True)
    assert v0 == v1 == want
    assert c0 >= 1 and c1 == 0
    assert u1 < u0  # typed again at every re-typing unpatched, once patched


def test_inline_overload_typing_error_still_raised():
    """Skipping the implementation's own compile must not hide its errors."""
    import pytest
    from numba.core.errors import TypingError
    from numba.extending import overload

    def broken(x):
        raise NotImplementedError

    @overload(broken, inline="always")
    def _broken(x):
        def impl(x):
            return x.no_such_attribute + 1
        return impl

    @njit(cache=False)
    def call(x):
        return broken(x)

    with pytest.raises(TypingError):
        call(1.0)


def _aliasing(a, n):
    """Views, set items, dead stores and a self-assignment: what dead-code removal reads."""
    b = a[1:]
    c = b
    tmp = a.sum() * 0.0  # noqa: F841 - dead
    s = 0.0
    for i in range(n):
        c[i % b.shape[0]] = i * 0.5
        unused = i * 3  # noqa: F841 - dead
        s = s + a[i % a.shape[0]]
        if s > 10.0:
            s = s
    d = a.copy()
    d[0] = 7.0  # a set item on a dead array
    return s


def test_remove_dead_block_is_numbas_in_real_compiles(monkeypatch):
    """Every block numba's dead-code removal visits while compiling functions with views,
    set items, dead stores and inlined code (with and without parallel loops): the patched
    walk keeps the same statements, leaves the same live set and returns the same flag."""
    from numba import prange
    from numba.core import ir_utils

    seen = []

    def both(block, lives, call_table, arg_aliases, alias_map, alias_set, func_ir, typemap):
        mine = copy.copy(block)
        mine.body = list(block.body)
        lives_mine = set(lives)
        got = patches.remove_dead_block(mine, lives_mine, call_table, arg_aliases, alias_map,
                                        alias_set, func_ir, typemap)
        want = patches.NUMBA_REMOVE_DEAD_BLOCK(block, lives, call_table, arg_aliases,
                                               alias_map, alias_set, func_ir, typemap)
        seen.append((got == want, [id(x) for x in mine.body] == [id(x) for x in block.body],
                     lives_mine == lives, want, len(block.body)))
        return want

    monkeypatch.setattr(ir_utils, "remove_dead_block", both)
    inner = njit(inline="always")(_branchy)

    @njit(cache=False)
    def outer(a, n):
        return _aliasing_j(a, n) + inner(a[0], n)

    @njit(cache=False, parallel=True)
    def par(a):
        s = 0.0
        for i in prange(a.shape[0]):
            dead = a[i] * 2.0  # noqa: F841
            s += a[i]
        return s

    _aliasing_j = njit(inline="always")(_aliasing)
    a = np.arange(5.0)
    assert outer(a.copy(), 9) == _aliasing(a.copy(), 9) + _branchy(0.0, 9)
    assert par(a) == a.sum()
    assert len(seen) > 20
    assert all(f and b and lv for f, b, lv, _, _ in seen)
    assert any(removed for *_, removed, _ in seen)  # the sample removes something
    assert sum(n for *_, n in seen) > 100


def test_list_vars_are_numbas_on_real_ir(monkeypatch):
    """Every statement (and every expression) of the IR of functions with loops, branches,
    calls with keywords, tuples, slices and inlined code: the patched ``list_vars`` gives
    the same variable objects in the same order as numba's own."""
    from numba.core import ir

    def kw(a, b=2.0, *, c=1):
        t = (a, b, c)
        return t[0] * t[1] + c

    def many(x, n):
        s = _branchy(x, n)
        arr = np.arange(n)[1:n - 1:2]
        return kw(s, b=x, c=n) + arr.sum() + max(x, s, 3.0)

    irs = [run_frontend(f) for f in (_branchy, many, kw, _aliasing)]
    stmts = []
    for fir in irs:
        for block in fir.blocks.values():
            for st in block.body:
                stmts.append(st)
                if isinstance(st, ir.Assign) and isinstance(st.value, ir.Expr):
                    stmts.append(st.value)

    def listed():
        return [[id(v) for v in st.list_vars()] for st in stmts]

    fast = listed()
    monkeypatch.setattr(ir.Inst, "_rec_list_vars", patches.NUMBA_REC_LIST_VARS)
    want = listed()
    assert fast == want
    assert len(stmts) > 150 and sum(map(len, want)) > 200


def test_gc_thresholds_raised_during_a_compile_and_restored():
    # the youngest generation's threshold is COMPILE_GC_THRESHOLD0 inside an outermost
    # compile and its callees' compiles, the caller's own thresholds after it, even when the
    # compile fails
    import gc

    import numba
    from numba.core import event

    seen: list[tuple[int, int, int]] = []

    class Probe(event.Listener):
        def on_start(self, ev) -> None:
            seen.append(gc.get_threshold())

        def on_end(self, ev) -> None:
            seen.append(gc.get_threshold())

    @numba.njit(cache=False)
    def inner(x):
        return x + 1.0

    @numba.njit(cache=False)
    def outer(x):
        return inner(x) * 2.0

    @numba.njit(cache=False)
    def broken(x):
        return x.no_such_attribute

    before = gc.get_threshold()
    gc.set_threshold(700, 9, 8)
    try:
        with event.install_listener("numba:compile", Probe()):
            assert outer(1.0) == 4.0
            with pytest.raises(numba.core.errors.TypingError):
                broken(1.0)
        assert gc.get_threshold() == (700, 9, 8)
    finally:
        gc.set_threshold(*before)
    # outer start, inner start and end: raised; outer end (our listener, registered first,
    # has restored them); broken start: raised, its end (a typing error): restored
    hi, lo = (patches.COMPILE_GC_THRESHOLD0, 9, 8), (700, 9, 8)
    assert seen == [hi, hi, hi, lo, hi, lo]
