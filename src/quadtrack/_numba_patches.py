"""Eight compile-time fixes to numba internals: same IR and machine code, less time to get it.

A first run spends most of its time in numba's Python-side passes, and two of their costs
grow faster than the code does (measured on the paper's first run, benchmarks/README.md,
"Compile time"):

* **Inlining copies an inlined function's scope once per block.**
  ``numba.core.inline_closurecall.InlineWorker.inline_ir`` (the inliner behind every
  ``inline="always"`` function and overload) deep-copies the callee's IR block by block,
  each with a fresh ``copy.deepcopy`` memo. Every variable refers to the function's scope,
  which holds all its variables, so each block copy copies the whole scope again: blocks ×
  variables. :func:`install_inline_copy` gives that module a ``copy`` whose ``deepcopy``
  shares one memo among the blocks of one IR copy, as one ``deepcopy`` of the whole IR
  would (the scope is copied once; the blocks' contents exactly as before).
* **Compile flags compared option by option.** The overload templates cache their
  implementations under a key holding the compile flags, whose hash is the same for every
  flag set (numba hashes the option names) and whose equality reads every option:
  ~10⁵ comparisons of ~60 options a first run. :func:`install_config_eq` compares the
  options set explicitly (an option set in neither has its default in both), with the
  same result.
* **Liveness computed on sets of variable names.** ``numba.core.analysis.compute_live_map``
  (behind every dead-code removal and every ``del`` placement, ≈ 1,000 calls a first run)
  runs its two fix points on Python sets: each pass unions, block by block, sets that hold
  most of the function's variables (3.5 s of a cold paper run). :func:`install_live_map`
  runs the same fix points on the same sets held as the bits of Python integers (0.3 s) and
  returns the same sets (the least fixed point does not depend on the visiting order;
  tests/test_numba_patches.py compares the two on random graphs and on real compiles).

* **An inline overload compiled alone, and typed again at every re-typing.** For every
  ``inline="always"`` overload (the control law's and the models' switches) numba first
  compiles the implementation to machine code it never uses (its body is inlined), and
  its typing runs the implementation's untyped passes and type inference again each time
  type inference revisits the call (the law: three times, ≈ 1 s each).
  :func:`install_inline_typing` types it without the compile (kept where the
  implementation names ``literally``), :func:`install_inline_memo` keeps the signature
  per argument types. Together: 60 functions compiled instead of 73, the paper's first
  run 20.3 → 15.0 s (``benchmarks/compile_profile.py``), trajectories bit-identical.
* **Dead-code removal unions the live set with its aliases at every statement.**
  ``ir_utils.remove_dead_block`` forms "live variables, their aliases and the arguments'
  aliases" before looking at each statement, a union of sets of the function's size,
  though only a dead assignment, a ``setitem`` or an IR extension reads it: 1.15 s of the
  paper's first run, seven rounds over the time loop after the overloads are inlined.
  :func:`install_remove_dead` forms it only where it is read (0.15 s), the same statements
  kept (tests/test_numba_patches.py compares the two on every block of real compiles).
* **Each statement's variables listed by lists made and extended at every level.**
  :func:`install_list_vars` fills one list (``Inst._rec_list_vars``; the same variables in
  the same order).

* **The cyclic garbage collector walking the compiler's live objects over and over.** A
  compile allocates millions of small objects (IR, types, templates) that live until it
  ends; at Python's default thresholds the collector runs ≈ 1,100 times during the paper's
  first run (8 of them full collections) for ≈ 1.0 s of the main process's ≈ 9 s, reclaiming
  next to nothing. :func:`install_gc_thresholds` raises the youngest generation's threshold
  to :data:`COMPILE_GC_THRESHOLD0` from the start of an outermost numba compile to its end
  (the previous thresholds restored after; collection stays on): 150 collections, 1 full,
  0.29–0.33 s, peak memory +2 MB (``benchmarks/compile_gc.py``, three rounds).

Installed on import of :mod:`quadtrack.jit` (they then serve any numba code in the
process); ``QUADTRACK_NUMBA_PATCHES=0`` leaves numba untouched, and a numba whose internals
do not look as expected is left alone (:data:`INSTALLED` says what was patched).
"""

from __future__ import annotations

import copy
import os
import sys
import types
from collections import defaultdict

#: What :func:`install` patched in this process: "inline_copy", "config_eq", "live_map",
#: "inline_typing", "inline_memo", "remove_dead", "list_vars", "gc_thresholds".
INSTALLED: set[str] = set()

_SHIM_NAME = "quadtrack_inline_copy"
_last: list = [None, None]  # (the IR copy being filled, the memo its blocks share)


def _deepcopy(x, memo=None):
    """``copy.deepcopy``; for the blocks of one IR copy made by ``inline_ir``'s nested
    ``copy_ir`` (recognised from the calling frame and its new IR ``kernel_copy``), one
    memo for all of them."""
    if memo is None:
        f = sys._getframe(1)
        if f.f_code.co_name == "copy_ir":
            target = f.f_locals.get("kernel_copy")
            if target is not None:
                if _last[0] is not target:
                    _last[0], _last[1] = target, {}
                return copy.deepcopy(x, _last[1])
    return copy.deepcopy(x, memo)


def install_inline_copy() -> bool:
    """Patch numba's inliner's IR copy (see the module docstring); False if this numba's
    inliner is not the one the patch was written for."""
    try:
        from numba.core import inline_closurecall as icc
    except ImportError:  # pragma: no cover - another numba
        return False
    if getattr(icc.copy, "__name__", "") == _SHIM_NAME:
        return True
    inline_ir = getattr(getattr(icc, "InlineWorker", None), "inline_ir", None)
    nested = [c for c in getattr(getattr(inline_ir, "__code__", None), "co_consts", ())
              if isinstance(c, types.CodeType)]
    if icc.copy is not copy or not any(c.co_name == "copy_ir" and "kernel_copy" in
                                       c.co_varnames for c in nested):
        return False  # pragma: no cover - another numba
    shim = types.ModuleType(_SHIM_NAME)
    shim.__dict__.update({k: getattr(copy, k) for k in dir(copy) if not k.startswith("__")})
    shim.deepcopy = _deepcopy
    icc.copy = shim
    return True


def _config_eq(self, other):
    """``TargetConfig.__eq__`` (equal values of every option), reading only the options set
    explicitly in either."""
    from numba.core.targetconfig import TargetConfig

    if not isinstance(other, TargetConfig):
        return NotImplemented
    if self is other:
        return True
    if type(self) is not type(other):
        return self.values() == other.values()
    a, b = self._values, other._values
    if a == b:
        return True
    opts = self.options
    return all(a.get(k, opts[k].default) == b.get(k, opts[k].default)
               for k in a.keys() | b.keys())


def _config_hash(self):
    """``TargetConfig.__hash__`` as numba defines it (the sorted option names), without
    reading every option's value to list the names."""
    return hash(tuple(sorted(self.options)))


def install_config_eq() -> bool:
    """Faster equality and hash for numba's compile flags (the same results); False if this
    numba's flags are not the ones the patch was written for."""
    try:
        from numba.core.targetconfig import TargetConfig
    except ImportError:  # pragma: no cover - another numba
        return False
    if not (hasattr(TargetConfig, "options") and "_values" in TargetConfig.__slots__
            and hasattr(TargetConfig, "values")):
        return False  # pragma: no cover - another numba
    TargetConfig.__eq__ = _config_eq
    TargetConfig.__hash__ = _config_hash
    return True


#: numba's own ``compute_live_map``, once :func:`install_live_map` has replaced it (tests).
NUMBA_LIVE_MAP = None


class _Bits(dict):
    """A block's variable set of ``source`` as an integer's bits, made when first asked for
    (numba reads the use and definition maps only for the blocks its fix points visit)."""

    def __init__(self, source, bits) -> None:
        super().__init__()
        self.source, self.bits = source, bits

    def __missing__(self, block) -> int:
        b = self[block] = self.bits(self.source[block])
        return b


def compute_live_map(cfg, blocks, var_use_map, var_def_map):
    """``numba.core.analysis.compute_live_map`` (the variables alive at each block's entry),
    its fix points run on variable sets held as the bits of Python integers: the same
    reachable definitions (forward, in topological order) and the same liveness (backward,
    a variable alive in a block is alive at the end of each predecessor it reaches and does
    not define there); returns a dict of sets, as numba's."""
    index: dict = {}
    names: list = []

    def bits(vs) -> int:
        b = 0
        for v in vs:
            i = index.get(v)
            if i is None:
                i = index[v] = len(names)
                names.append(v)
            b |= 1 << i
        return b

    use, dfn = _Bits(var_use_map, bits), _Bits(var_def_map, bits)
    order = list(cfg.topo_order())
    succs = {o: [s for s, _ in cfg.successors(o)] for o in order}
    reach: dict = defaultdict(int)
    changed = True
    while changed:  # the definitions (or uses) reaching each block's entry
        changed = False
        for o in order:
            r = reach[o] | dfn[o] | use[o]
            if r != reach[o]:
                reach[o], changed = r, True
            for s in succs[o]:
                n = reach[s] | r
                if n != reach[s]:
                    reach[s], changed = n, True
    live = {o: use[o] for o in blocks.keys()}
    preds = {o: [p for p, _ in cfg.predecessors(o)] for o in order}
    order.reverse()
    changed = True
    while changed:  # push each block's live variables back to its predecessors
        changed = False
        for o in order:
            lv = live[o]
            for p in preds[o]:
                n = live[p] | (lv & reach[p] & ~dfn[p])
                if n != live[p]:
                    live[p], changed = n, True
    out = {}
    for o, b in live.items():
        vs = set()
        while b:
            low = b & -b
            vs.add(names[low.bit_length() - 1])
            b ^= low
        out[o] = vs
    return out


def install_live_map() -> bool:
    """Replace numba's ``compute_live_map`` where numba calls it (the analysis module and the
    two modules that import it by name) with :func:`compute_live_map`; False if this
    numba's function is not the one the patch was written for."""
    try:
        from numba.core import analysis, ir_utils
        from numba.parfors import parfor
    except ImportError:  # pragma: no cover - another numba
        return False
    orig = analysis.compute_live_map
    if orig is compute_live_map:
        return True
    code = getattr(orig, "__code__", None)
    if code is None or code.co_varnames[:4] != ("cfg", "blocks", "var_use_map",
                                                "var_def_map") or not {
            "def_reach", "liveness", "fix_point"} <= set(code.co_varnames + code.co_cellvars):
        return False  # pragma: no cover - another numba
    global NUMBA_LIVE_MAP
    NUMBA_LIVE_MAP = orig
    for mod in (analysis, ir_utils, parfor):
        if getattr(mod, "compute_live_map", None) is orig:
            mod.compute_live_map = compute_live_map
    return True


_LITERAL_NAMES = frozenset({"literally", "literal_unroll"})


def _names_literal(code) -> bool:
    """True if ``code`` (or a function nested in it) names ``literally`` or
    ``literal_unroll`` (then numba's compile-first typing is kept, see
    :func:`install_inline_typing`)."""
    if _LITERAL_NAMES & set(code.co_names):
        return True
    return any(_names_literal(c) for c in code.co_consts if isinstance(c, types.CodeType))


def install_inline_typing() -> bool:
    """Type an ``inline="always"`` overload's implementation without compiling it first; False
    if this numba's overload typing is not the one the patch was written for.

    ``_OverloadFunctionTemplate.generic`` asks the implementation's dispatcher for a call
    template before it runs the untyped passes and type inference on the implementation
    itself, and keeps only the folded argument types of the answer; but the dispatcher
    answers by compiling the implementation to machine code, which is then thrown away (the
    body is always inlined). numba does it so that a ``literally`` in the implementation
    raises where the dispatcher can handle it (numba issue 5887); implementations that name
    neither ``literally`` nor ``literal_unroll`` get the folded types without the compile.
    """
    try:
        from numba.core import dispatcher, typing
        from numba.core.typing import templates
    except ImportError:  # pragma: no cover - another numba
        return False
    from numba.core import types as nbtypes

    cls = dispatcher._DispatcherBase
    orig = getattr(cls, "get_call_template", None)
    if getattr(orig, "__name__", "") == "_get_call_template":
        return True
    generic = getattr(getattr(templates, "_OverloadFunctionTemplate", None), "generic", None)
    gcode = getattr(generic, "__code__", None)
    build = getattr(getattr(templates, "_OverloadFunctionTemplate", None), "_build_impl", None)
    bcode = getattr(build, "__code__", None)
    dcode = getattr(getattr(nbtypes.Dispatcher, "get_call_type", None), "__code__", None)
    if orig is None or gcode is None or bcode is None or dcode is None or \
            "get_call_type" not in bcode.co_names or "get_call_template" not in gcode.co_names or \
            "type_inference_stage" not in gcode.co_names or not {
                "_compiler", "fold_argument_types", "compile"} <= set(orig.__code__.co_names):
        return False  # pragma: no cover - another numba

    def _get_call_template(self, args, kws):
        f = sys._getframe(1)
        if f.f_code is not gcode:  # or _build_impl's check, via types.Dispatcher
            g = f.f_back
            if f.f_code is not dcode or g is None or g.f_code is not bcode or \
                    not getattr(getattr(g.f_locals.get("self"), "_inline", None),
                                "is_always_inline", False):
                return orig(self, args, kws)
        if not self._can_compile or _names_literal(self.py_func.__code__):
            return orig(self, args, kws)
        pysig, args = self._compiler.fold_argument_types(args, kws)
        tmpl = typing.make_concrete_template(f"CallTemplate({self.py_func.__name__})",
                                             key=self.py_func.__name__,
                                             signatures=self.nopython_signatures)
        return tmpl, pysig, args, {}

    cls.get_call_template = _get_call_template
    return True


def install_inline_memo() -> bool:
    """Type each ``inline="always"`` overload once per argument types; False if this numba's
    overload templates are not the ones the patch was written for.

    Type inference resolves a call again whenever it revisits the call's constraint, and
    ``_OverloadFunctionTemplate.generic`` then runs the implementation's untyped passes and
    type inference again from its bytecode (the control law's overload: three times a first
    paper run, ≈ 1 s each), although the answer is the same: the signature, and the typed IR
    it stores for the inliner under the argument types (which the inliner copies at each
    call site). The signature is kept per template class, argument types and compile
    flags (the key numba's ``_get_impl`` caches the implementation under), the typed IR
    stays where numba stored it the first time.
    """
    try:
        from numba.core import targetconfig
        from numba.core.typing import templates
    except ImportError:  # pragma: no cover - another numba
        return False
    tcls = getattr(templates, "_OverloadFunctionTemplate", None)
    orig = getattr(tcls, "generic", None)
    if getattr(orig, "__name__", "") == "_generic":
        return True
    if orig is None or not hasattr(targetconfig.ConfigStack, "top_or_none") or \
            "_inline_overloads" not in orig.__code__.co_names:
        return False  # pragma: no cover - another numba

    def _generic(self, args, kws):
        inline = getattr(self, "_inline", None)
        if inline is None or not inline.is_always_inline:
            return orig(self, args, kws)
        cls = type(self)
        memo = cls.__dict__.get("_quadtrack_generic")
        if memo is None:
            memo = {}
            cls._quadtrack_generic = memo
        try:
            key = (self.context, tuple(args), tuple(kws.items()),
                   targetconfig.ConfigStack.top_or_none())
            sig = memo.get(key)
        except TypeError:  # an unhashable argument type: as numba does it
            return orig(self, args, kws)
        if sig is None or tuple(sig.args) not in self._inline_overloads:
            sig = orig(self, args, kws)
            if sig is not None:
                memo[key] = sig
        return sig

    tcls.generic = _generic
    return True


def remove_dead_block(block, lives, call_table, arg_aliases, alias_map, alias_set, func_ir,
                      typemap):
    """``numba.core.ir_utils.remove_dead_block`` (drop the block's dead statements, walking
    it backwards with the live set ``lives``), with the set "live variables, their aliases
    and the arguments' aliases" formed only for the statements that read it (an assignment
    whose target is dead, a ``setitem``, an IR extension) instead of for every statement:
    numba unions sets of the function's size at each statement of each block, at every
    round of dead-code elimination. The same statements are kept and the same flag is
    returned."""
    from numba.core import analysis, ir
    from numba.core.ir_utils import has_no_side_effect, remove_dead_extensions

    def with_aliases():
        out = lives | arg_aliases
        for v in lives & alias_set:
            out |= alias_map[v]
        return out

    removed = False
    kept = [block.terminator]
    for stmt in reversed(block.body[:-1]):
        ext = remove_dead_extensions.get(type(stmt))
        if ext is not None:
            stmt = ext(stmt, lives, with_aliases(), arg_aliases, alias_map, func_ir, typemap)
            if stmt is None:
                removed = True
                continue
        is_assign = isinstance(stmt, ir.Assign)
        if is_assign:
            lhs, rhs = stmt.target, stmt.value
            if lhs.name not in lives and has_no_side_effect(rhs, with_aliases(), call_table):
                removed = True
                continue
            if isinstance(rhs, ir.Var) and lhs.name == rhs.name:
                removed = True
                continue
        elif isinstance(stmt, ir.Del):
            if stmt.value not in lives:
                removed = True
                continue
        elif isinstance(stmt, ir.SetItem):
            if stmt.target.name not in with_aliases():
                continue  # dropped without setting the flag, as numba does
        usedefs = analysis.ir_extension_usedefs.get(type(stmt))
        if usedefs is not None:
            uses, defs = usedefs(stmt)
            lives -= defs
            lives |= uses
        else:
            lives |= {v.name for v in stmt.list_vars()}
            if is_assign:  # the target is dead above, unless the value reads it (a = f(a))
                if not isinstance(rhs, ir.Expr) or \
                        lhs.name not in {v.name for v in rhs.list_vars()}:
                    lives.remove(lhs.name)
        kept.append(stmt)
    kept.reverse()
    block.body = kept
    return removed


#: numba's own ``remove_dead_block``, once :func:`install_remove_dead` has replaced it.
NUMBA_REMOVE_DEAD_BLOCK = None


def install_remove_dead() -> bool:
    """Replace ``numba.core.ir_utils.remove_dead_block`` (called by ``remove_dead``, behind
    every dead-code elimination) with :func:`remove_dead_block`; False if this numba's
    function is not the one the patch was written for."""
    try:
        from numba.core import ir_utils
    except ImportError:  # pragma: no cover - another numba
        return False
    orig = ir_utils.remove_dead_block
    if orig is remove_dead_block:
        return True
    code = getattr(orig, "__code__", None)
    if code is None or code.co_varnames[:8] != (
            "block", "lives", "call_table", "arg_aliases", "alias_map", "alias_set",
            "func_ir", "typemap") or not {"lives_n_aliases", "alias_lives"} <= set(
            code.co_varnames) or "remove_dead_block" not in ir_utils.remove_dead.__code__.co_names:
        return False  # pragma: no cover - another numba
    global NUMBA_REMOVE_DEAD_BLOCK
    NUMBA_REMOVE_DEAD_BLOCK = orig
    ir_utils.remove_dead_block = remove_dead_block
    return True


def _collect_vars(val, out: list, Var, Inst) -> None:
    """The variables in ``val`` into ``out``, in the order numba's ``Inst._rec_list_vars``
    lists them (a variable; an instruction's own ``list_vars``; the items of a list or tuple;
    the values of a dict; nothing else), the common exact types tested first."""
    t = type(val)
    if t is Var:
        out.append(val)
    elif t is dict:
        for v in val.values():
            _collect_vars(v, out, Var, Inst)
    elif t is list or t is tuple:
        for v in val:
            _collect_vars(v, out, Var, Inst)
    elif isinstance(val, Var):
        out.append(val)
    elif isinstance(val, Inst):
        out.extend(val.list_vars())
    elif isinstance(val, (list, tuple)):
        for v in val:
            _collect_vars(v, out, Var, Inst)
    elif isinstance(val, dict):
        for v in val.values():
            _collect_vars(v, out, Var, Inst)


#: numba's own ``Inst._rec_list_vars``, once :func:`install_list_vars` has replaced it.
NUMBA_REC_LIST_VARS = None


def install_list_vars() -> bool:
    """``Inst._rec_list_vars`` (behind every statement's ``list_vars``: the use-def,
    liveness and dead-code walks ask for it ≈ 400,000 times a first paper run) as one list
    filled by :func:`_collect_vars` instead of a list made and extended at every level of
    the recursion; the same variables in the same order. False if this numba's IR is not
    the one the patch was written for."""
    try:
        from numba.core import ir
    except ImportError:  # pragma: no cover - another numba
        return False
    orig = getattr(ir.Inst, "_rec_list_vars", None)
    if getattr(orig, "__name__", "") == "_rec_list_vars_fast":
        return True
    code = getattr(orig, "__code__", None)
    if code is None or code.co_varnames[:2] != ("self", "val") or \
            "_rec_list_vars" not in code.co_names:
        return False  # pragma: no cover - another numba
    Var, Inst = ir.Var, ir.Inst

    def _rec_list_vars_fast(self, val):
        out: list = []
        _collect_vars(val, out, Var, Inst)
        return out

    global NUMBA_REC_LIST_VARS
    NUMBA_REC_LIST_VARS = orig
    ir.Inst._rec_list_vars = _rec_list_vars_fast
    return True


#: The collector's youngest-generation threshold during a compile (Python's default: 700).
#: Measured on the paper's first run: 5,000 and 20,000 alike (0.37 s of collection),
#: 100,000 more (0.59 s: each young collection then walks more survivors).
COMPILE_GC_THRESHOLD0 = 10_000


def _compile_gc_listener():
    """A numba ``numba:compile`` listener: the collector's thresholds raised from the start
    of an outermost compile to its end (nested compiles, the callees, are inside it)."""
    import gc

    from numba.core import event

    class CompileGC(event.Listener):
        depth = 0
        saved: tuple[int, ...] | None = None

        def on_start(self, ev) -> None:
            self.depth += 1
            if self.depth == 1:
                self.saved = gc.get_threshold()
                if 0 < self.saved[0] < COMPILE_GC_THRESHOLD0:  # (0: automatic collection off)
                    gc.set_threshold(COMPILE_GC_THRESHOLD0, *self.saved[1:])

        def on_end(self, ev) -> None:
            self.depth = max(self.depth - 1, 0)
            if self.depth == 0 and self.saved is not None:
                gc.set_threshold(*self.saved)
                self.saved = None

    return CompileGC()


_compile_gc: list = []  #: the listener, once registered


def install_gc_thresholds() -> bool:
    """Register :func:`_compile_gc_listener`'s listener for every numba compile in this
    process (once)."""
    if _compile_gc:
        return True
    try:
        from numba.core import event
    except ImportError:  # pragma: no cover - another numba
        return False
    _compile_gc.append(_compile_gc_listener())
    event.register("numba:compile", _compile_gc[0])
    return True


def install() -> set[str]:
    """Install the patches unless ``QUADTRACK_NUMBA_PATCHES=0``; returns :data:`INSTALLED`."""
    if os.environ.get("QUADTRACK_NUMBA_PATCHES", "1").strip() == "0":
        return INSTALLED
    if install_inline_copy():
        INSTALLED.add("inline_copy")
    if install_config_eq():
        INSTALLED.add("config_eq")
    if install_live_map():
        INSTALLED.add("live_map")
    if install_inline_typing():
        INSTALLED.add("inline_typing")
    if install_inline_memo():
        INSTALLED.add("inline_memo")
    if install_remove_dead():
        INSTALLED.add("remove_dead")
    if install_list_vars():
        INSTALLED.add("list_vars")
    if install_gc_thresholds():
        INSTALLED.add("gc_thresholds")
    return INSTALLED
