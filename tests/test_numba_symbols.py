"""quadtrack._numba_symbols: a compiled caller runs the code it was compiled with, so a run
gives the same bits on its first (cold) and later (cached) runs and whatever ran before it."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest
from llvmlite import binding as ll

import quadtrack  # noqa: F401  (installs the renaming)
from quadtrack import _numba_symbols as sym

# The piecewise-polynomial reference through the engines' real call, at a time where its
# Horner sums (two products into one sum) were fused differently by the callee's own code
# and by its caller's copy: 64 of its 120 numbers differed in the last bits before the fix.
_REF = r"""
import sys, numpy as np
from quadtrack import references as R
kind, rp = R.SmoothStep((0, 0, 0, 0), (1.0, -2.0, 3.0, 0.5), 0.5, 4.0).compiled_spec()
if sys.argv[1] == "direct-first":  # the callee compiled or loaded on its own, first
    R._ppoly_eval(rp, 1.7, np.empty((4, 5)))
out = np.empty((6, 4, 5))
for i, t in enumerate((0.013, 0.9, 1.7, 2.6, 3.999, 4.2)):
    R.reference_eval_call(kind, rp, t, out[i])
sys.stdout.write(out.tobytes().hex())
"""


def _ref(cache: str, mode: str) -> np.ndarray:
    env = {**os.environ, "QUADTRACK_NUMBA_CACHE": cache, "QUADTRACK_PREFETCH": "0"}
    r = subprocess.run([sys.executable, "-c", _REF, mode], env=env, capture_output=True,
                       text=True, check=True, timeout=600)
    return np.frombuffer(bytes.fromhex(r.stdout), dtype=np.float64)


def test_cold_warm_and_order_give_the_same_bits(tmp_path):
    cold = _ref(str(tmp_path / "a"), "plain")  # an empty cache: everything compiled here
    warm = _ref(str(tmp_path / "a"), "plain")  # everything loaded from the cache
    callee_first = _ref(str(tmp_path / "a"), "direct-first")
    cold_callee_first = _ref(str(tmp_path / "b"), "direct-first")
    assert np.array_equal(cold, warm)
    assert np.array_equal(cold, callee_first)
    assert np.array_equal(cold, cold_callee_first)


_LEAF = """
define linkonce_odr double @_ZN4leafE(double %x) {{
  %y = fmul contract double %x, {c}
  ret double %y
}}
define linkonce_odr double @_ZN3midE(double %x) {{
  %y = call double @_ZN4leafE(double %x)
  ret double %y
}}
define double @_ZN6callerE(double %x) {{
  %y = call double @_ZN3midE(double %x)
  ret double %y
}}
define linkonce_odr void @NRT_incref(i8* %p) {{
  ret void
}}
"""


def _names(m) -> dict[str, str]:
    return {sym._base(f.name): f.name for f in m.functions}


def test_copies_are_named_by_their_code():
    a, b, c = (ll.parse_assembly(_LEAF.format(c=c)) for c in ("2.0", "2.0", "3.0"))
    for m in (a, b, c):
        assert sym.name_copies_by_content(m) == 2  # the leaf and the middle copy
        m.verify()
    na, nb, nc = _names(a), _names(b), _names(c)
    assert na == nb  # the same code: the same names (linking still merges them)
    assert na["_ZN4leafE"] != nc["_ZN4leafE"]  # other code: another name
    # the middle copies have the same text but call different leaves: other names too
    assert na["_ZN3midE"] != nc["_ZN3midE"]
    for n in (na, nc):  # an exported function and numba's C helpers keep their names
        assert n["_ZN6callerE"] == "_ZN6callerE" and n["NRT_incref"] == "NRT_incref"
    assert sorted(sym.copies_in(a)) == sorted([na["_ZN4leafE"], na["_ZN3midE"]])
    assert f'call double @{na["_ZN3midE"]}(' in str(a.get_function("_ZN6callerE"))
    # renaming again (a copy linked into a further caller) keeps names of unchanged code
    before = _names(a)
    sym.name_copies_by_content(a)
    assert _names(a) == before


def test_a_recursive_cycle_is_named_and_stops():
    m = ll.parse_assembly("""
define linkonce_odr double @_ZN4pingE(double %x) {
  %c = fcmp olt double %x, 1.0
  br i1 %c, label %done, label %more
more:
  %h = fmul double %x, 0.5
  %r = call double @_ZN4pongE(double %h)
  ret double %r
done:
  ret double %x
}
define linkonce_odr double @_ZN4pongE(double %x) {
  %r = call double @_ZN4pingE(double %x)
  ret double %r
}
""")
    assert sym.name_copies_by_content(m) == 2
    m.verify()
    assert len(sym.copies_in(m)) == 2


@pytest.mark.parametrize("patches", ["1", "0"])
def test_installed_whatever_the_compile_patches(patches):
    env = {**os.environ, "QUADTRACK_NUMBA_PATCHES": patches}
    code = ("import quadtrack; from numba.core.codegen import CPUCodeLibrary as C; "
            "print(hasattr(C._optimize_final_module, '__wrapped__'))")
    r = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                       check=True)
    assert r.stdout.strip() == "True"
