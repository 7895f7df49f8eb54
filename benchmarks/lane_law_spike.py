"""Spike for issue 14's lane engine, part 2: does the paper's *law* vectorise across lanes?

    .venv/bin/python benchmarks/lane_law_spike.py

benchmarks/lane_spike.py showed the rigid body vectorising across 64 runs in lockstep. The
controller is the larger piece (saturation with tanh, the estimator, the planar
linearisation with a 3×3 solve, run-time option flags). Here the package's law,
``controllers.paper.paper_output_t`` (the one copy of its equations), is evaluated for 64
lanes with different measurements and controller states, the same gains, options and
reference (a group of a batch), two ways:

(a) a loop over the lanes calling the package's compiled law as the engines do;
(b) the same loop with the law's whole call tree re-jitted from the package's Python
    source with numba's IR inlining (no call left), the libm tanh of γ+ and the branchy
    sincos of the attitude trig swapped for :func:`quadtrack.mathfn.tanh_lanes` and
    :func:`~quadtrack.mathfn.sincos_lanes`, and the arrays declared not to alias (numba's
    internal ``noalias`` flag as a jit option, spike only).

Prints the time per law evaluation, the largest difference between (a) and (b), and what
the machine code of (b)'s lane loop holds (packed vector instructions, calls), for the
paper's law with its defaults, with every option of ``PaperOptions.robust()``, and with
the observer of order 3.
"""

from __future__ import annotations

import math
import operator
import re
import sys
import time
import types
from pathlib import Path

import numpy as np
from numba import njit
from numba import types as numba_types
from numba.core import cgutils
from numba.core.cpu import CPUTargetOptions
from numba.core.options import TargetOptions
from numba.core.registry import CPUDispatcher
from numba.extending import intrinsic, models, overload, register_model

# spike only: numba's Flags.noalias (noalias on every array argument) as a jit option
CPUTargetOptions.noalias = TargetOptions.Mapping("noalias")

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

import quadtrack as qt  # noqa: E402
from quadtrack import mathfn  # noqa: E402
from quadtrack.controllers import paper  # noqa: E402
from quadtrack.jit import FASTMATH  # noqa: E402
from quadtrack.model import rotations  # noqa: E402

L = 64
OPTS = {"fastmath": set(FASTMATH), "error_model": "numpy"}

# --- u as "column l of U": the law writes u[j], the lane kernel gets U[j, l] ---------------
# A column view U[:, l] has a run-time stride, and with it LLVM cannot prove that u[1] of
# one lane is not u[0] of another: the lane loop does not vectorise. This type carries
# (U, l) and indexes U[j, l] directly, as the kernel's own state arrays are indexed.

class LaneColumnType(numba_types.Type):
    def __init__(self, arr):
        self.arr = arr
        super().__init__(name=f"LaneColumn({arr})")

@register_model(LaneColumnType)
class _Model(models.StructModel):
    def __init__(self, dmm, fe_type):
        super().__init__(dmm, fe_type, [("arr", fe_type.arr), ("col", numba_types.intp)])

@intrinsic
def lane_column(typingctx, arr, col):
    sig = LaneColumnType(arr)(arr, col)
    def codegen(context, builder, signature, args):
        st = cgutils.create_struct_proxy(signature.return_type)(context, builder)
        st.arr = args[0]
        st.col = context.cast(builder, args[1], signature.args[1], numba_types.intp)
        return st._getvalue()
    return sig, codegen

@intrinsic
def _arr(typingctx, lc):
    def codegen(context, builder, signature, args):
        st = cgutils.create_struct_proxy(signature.args[0])(context, builder, value=args[0])
        return st.arr
    return lc.arr(lc), codegen

@intrinsic
def _col(typingctx, lc):
    def codegen(context, builder, signature, args):
        st = cgutils.create_struct_proxy(signature.args[0])(context, builder, value=args[0])
        return st.col
    return numba_types.intp(lc), codegen

@overload(operator.setitem)
def _setitem(lc, j, v):
    if isinstance(lc, LaneColumnType):
        if lc.arr.ndim == 1:  # flat struct-of-arrays: row j of lane l at j·L + l, L constant
            def impl(lc, j, v):
                _arr(lc)[j * L + _col(lc)] = v
        else:
            def impl(lc, j, v):
                _arr(lc)[j, _col(lc)] = v
        return impl


@overload(operator.getitem)
def _getitem(lc, j):
    if isinstance(lc, LaneColumnType):
        if lc.arr.ndim == 1:
            def impl(lc, j):
                return _arr(lc)[j * L + _col(lc)]
        else:
            def impl(lc, j):
                return _arr(lc)[j, _col(lc)]
        return impl


# --- the law's call tree, re-jitted with no call left ---------------------------------------
_MATH_LANES = types.ModuleType("math_lanes")  # `math` as the law sees it, tanh branch-free
_MATH_LANES.__dict__.update({k: getattr(math, k) for k in dir(math) if not k.startswith("_")})
_done: dict[int, CPUDispatcher] = {}


def deep_inline(f: CPUDispatcher, swap: dict):
    """``f`` re-jitted with inline="always" from its Python source, every compiled function
    it calls (transitively) likewise, and the globals named in ``swap`` replaced."""
    if id(f) in _done:
        return _done[id(f)]
    py = f.py_func
    g = dict(py.__globals__)
    for name in py.__code__.co_names:
        v = g.get(name)
        if name in swap:
            g[name] = swap[name]
        elif isinstance(v, CPUDispatcher):
            g[name] = deep_inline(v, swap)
    new = types.FunctionType(py.__code__, g, py.__name__, py.__defaults__, py.__closure__)
    out = njit(inline="always", **OPTS)(new)
    _done[id(f)] = out
    return out


_tanh = njit(inline="always", **OPTS)(mathfn.tanh_lanes.py_func)
_MATH_LANES.tanh = _tanh
SWAP = {"math": _MATH_LANES, "sincos": deep_inline(mathfn.sincos_lanes, {})}
law_lanes = deep_inline(paper.paper_output_t, SWAP)
trig_lanes = deep_inline(rotations.attitude_trig, SWAP)
law_calls = paper.paper_output_t
trig_calls = rotations.attitude_trig


def make(law, trig, noalias: bool):
    @njit(noalias=noalias, _nrt=False, **OPTS)
    def lanes(Y, XC, ref, C, O, U, DX):
        for l in range(Y.shape[1]):
            y = (Y[0, l], Y[1, l], Y[2, l], Y[3, l], Y[4, l], Y[5, l], Y[6, l], Y[7, l],
                 Y[8, l], Y[9, l], Y[10, l])
            xc = (XC[0, l], XC[1, l], XC[2, l], XC[3, l], XC[4, l], XC[5, l], XC[6, l],
                  XC[7, l], XC[8, l], XC[9, l], XC[10, l], XC[11, l])
            tr = trig(y[5], y[6], y[7])
            d = law(y, tr, xc, ref, C, O, lane_column(U, l))
            DX[0, l], DX[1, l], DX[2, l], DX[3, l] = d[0], d[1], d[2], d[3]
            DX[4, l], DX[5, l], DX[6, l], DX[7, l] = d[4], d[5], d[6], d[7]
            DX[8, l], DX[9, l], DX[10, l], DX[11, l] = d[8], d[9], d[10], d[11]

    @njit(**OPTS)
    def repeat(n, Y, XC, ref, C, O, U, DX):
        for _ in range(n):
            lanes(Y, XC, ref, C, O, U, DX)
            Y[0, 0] += 1e-300 * DX[0, 0]  # a dependence, so the loop is not hoisted
    return lanes, repeat


def inputs(ctrl, seed: int = 0):
    rng = np.random.default_rng(seed)
    ref = qt.PaperTrajectory().at(3.0)
    y = np.zeros((11, L))
    y[:3] = ref[:3, 0:1] + rng.normal(0, 0.5, (3, L))
    y[3:5] = rng.normal(0, 0.5, (2, L))
    y[5:8] = rng.normal(0, 0.2, (3, L))
    y[8:11] = rng.normal(0, 0.3, (3, L))
    xc = np.zeros((12, L))
    xc[:ctrl.n_states] = rng.normal(0, 0.1, (ctrl.n_states, L))
    xc[1] += -9.81 + ref[2, 2]
    return (y, xc, ref, ctrl.param_array(qt.VehicleParams()), ctrl.option_array(),
            np.zeros((4, L)), np.zeros((12, L)))


def main() -> int:
    cases = {
        "paper's law, defaults": qt.PaperController(),
        "PaperOptions.robust()": qt.PaperController.robust(),
        "robust, observer of order 3": qt.PaperController(
            gains=qt.PaperGains.from_poles(**paper.GUST_POLES),
            options=qt.PaperOptions.robust(observer_order=3)),
    }
    variants = {"calls (as the engines)": make(law_calls, trig_calls, False),
                "inlined, branch-free, noalias": make(law_lanes, trig_lanes, True)}
    for label, ctrl in cases.items():
        print(label)
        outs = []
        for vname, (lanes, repeat) in variants.items():
            args = inputs(ctrl)
            lanes(*args)
            outs.append((args[5].copy(), args[6].copy()))
            repeat(10, *args)
            best = math.inf
            for _ in range(7):
                t0 = time.perf_counter()
                repeat(2000, *args)
                best = min(best, time.perf_counter() - t0)
            asm = "\n".join(lanes.inspect_asm().values())
            packed = len(re.findall(r"\bv\w+pd\s+[^\n]*%[yz]mm", asm))
            calls = len(re.findall(r"\bcall", asm))
            print(f"  {vname:30s} {best / (2000 * L) * 1e9:7.1f} ns per law evaluation"
                  f"   packed-double instructions {packed:5d}, calls {calls}")
        du = max(np.abs(outs[0][0] - outs[1][0]).max() / np.abs(outs[0][0]).max(),
                 np.abs(outs[0][1] - outs[1][1]).max() / max(np.abs(outs[0][1]).max(), 1e-300))
        print(f"  largest relative difference (u, ẋc): {du:.1e}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
