"""Spike for issue 14's lane engine: do lanes pay with numba, and does LLVM vectorise them?

    .venv/bin/python benchmarks/lane_spike.py

The rigid body alone (no controller): 64 runs of 4,000 midpoint (RK2) steps with a constant
wrench each, (a) one run after the other, (b) in lockstep, the innermost loop over the 64
lanes with the state as struct-of-arrays X[j, lane], the same scalar model functions of
quadtrack.model inlined into both. The attitude's trig is either the package's
(quadtrack.mathfn.sincos: quadrant by branches, libm for huge arguments) or a branch-free
variant (quadrant by selects, no libm fallback). Prints the time per derivative evaluation,
the largest difference between (a) and (b), and whether the lane loop's machine code uses
vector instructions.

Third variant, "lockstep, noalias": the same lane loops with the arrays declared not to
alias (numba's internal ``noalias`` compiler flag, exposed here as a jit option for the
spike only) and each stage written as K = f(X) over the lanes, then X_stage = X + a·K:
without the declaration LLVM's vectoriser gives up ("too many memory checks needed": every
row of every array might overlap every other), with it the derivative loop vectorises.
"""

from __future__ import annotations

import re
import sys
import time
import types
from pathlib import Path

import numpy as np
from numba import njit
from numba.core.cpu import CPUTargetOptions
from numba.core.options import TargetOptions

# spike only: numba's Flags.noalias (noalias on every array argument) as a jit option
CPUTargetOptions.noalias = TargetOptions.Mapping("noalias")

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

import quadtrack as qt  # noqa: E402
from quadtrack import mathfn as mf  # noqa: E402
from quadtrack.model import rotations, vehicle  # noqa: E402

FM = {"contract", "arcp", "nsz", "afn"}
OPTS = {"fastmath": FM, "error_model": "numpy"}
L, STEPS, H = 64, 4000, 1e-3


def inlined(f):
    """The package's kernel ``f`` (its Python source, the one copy) inlined by numba, so no
    call is left in a lane loop (LLVM does not vectorise a loop with calls)."""
    return njit(inline="always", **OPTS)(f.py_func)


poly8 = inlined(mf._poly8)
attitude_trig = rotations.attitude_trig
euler_rates_t = inlined(rotations.euler_rates_t)
thrust_acceleration_t = inlined(vehicle.thrust_acceleration_t)
rigid_body_rotation = inlined(vehicle.rigid_body_rotation)


def inlined_with(f, **callees):
    """:func:`inlined` with some of the globals ``f`` calls replaced (their inlined copies),
    so that no call is left inside it either."""
    py = f.py_func
    g = dict(py.__globals__, **callees)
    return njit(inline="always", **OPTS)(types.FunctionType(py.__code__, g, py.__name__,
                                                             py.__defaults__, py.__closure__))


#: the package's branch-free sincos (quadrant by selects, no libm fallback), re-jitted inline
sincos_select = inlined_with(mf.sincos_lanes, _poly8=poly8)


@njit(inline="always", **OPTS)
def trig_select(phi, theta, psi):
    """attitude_trig with :func:`sincos_select`."""
    a, b = sincos_select(phi)
    c, d = sincos_select(theta)
    e, f = sincos_select(psi)
    return (a, b, c, d, e, f)


def make(trig):
    """The integrators (one at a time, lockstep, lockstep noalias) with the given trig."""

    @njit(inline="always", **OPTS)
    def deriv(s, w, veh):
        tr = trig(s[6], s[7], s[8])
        ax, ay, az = thrust_acceleration_t(1, tr, w[0], veh[0])
        e0, e1, e2 = euler_rates_t(tr, s[9], s[10], s[11])
        p0, p1, p2 = rigid_body_rotation(s[9], s[10], s[11], w[1], w[2], w[3], veh)
        return (s[3], s[4], s[5], ax, ay, az + 9.81, e0, e1, e2, p0, p1, p2)

    @njit(**OPTS)
    def one_at_a_time(X0, W, veh, nsteps, h):
        out = np.empty_like(X0)
        xs = np.empty(12)
        for lane in range(X0.shape[1]):
            x = X0[:, lane].copy()
            w = (W[0, lane], W[1, lane], W[2, lane], W[3, lane])
            for _ in range(nsteps):
                k1 = deriv(x, w, veh)
                for j in range(12):
                    xs[j] = x[j] + 0.5 * h * k1[j]
                k2 = deriv(xs, w, veh)
                for j in range(12):
                    x[j] = x[j] + h * k2[j]
            out[:, lane] = x
        return out

    @njit(**OPTS)
    def lockstep(X0, W, veh, nsteps, h):
        X = X0.copy()
        Xs = np.empty_like(X0)
        for _ in range(nsteps):
            for src, dst, a in ((X, Xs, 0.5 * h), (Xs, X, h)):
                for lane in range(X.shape[1]):  # innermost: one evaluation per lane
                    s = (src[0, lane], src[1, lane], src[2, lane], src[3, lane], src[4, lane],
                         src[5, lane], src[6, lane], src[7, lane], src[8, lane], src[9, lane],
                         src[10, lane], src[11, lane])
                    k = deriv(s, (W[0, lane], W[1, lane], W[2, lane], W[3, lane]), veh)
                    for j in range(12):
                        dst[j, lane] = X[j, lane] + a * k[j]
        return X

    @njit(noalias=True, **OPTS)
    def derivatives(X, W, K, veh):
        for lane in range(X.shape[1]):
            s = (X[0, lane], X[1, lane], X[2, lane], X[3, lane], X[4, lane], X[5, lane],
                 X[6, lane], X[7, lane], X[8, lane], X[9, lane], X[10, lane], X[11, lane])
            k = deriv(s, (W[0, lane], W[1, lane], W[2, lane], W[3, lane]), veh)
            K[0, lane], K[1, lane], K[2, lane], K[3, lane] = k[0], k[1], k[2], k[3]
            K[4, lane], K[5, lane], K[6, lane], K[7, lane] = k[4], k[5], k[6], k[7]
            K[8, lane], K[9, lane], K[10, lane], K[11, lane] = k[8], k[9], k[10], k[11]

    @njit(noalias=True, **OPTS)
    def combine(X, K, a, out):
        for j in range(X.shape[0]):
            for lane in range(X.shape[1]):
                out[j, lane] = X[j, lane] + a * K[j, lane]

    @njit(**OPTS)
    def lockstep_noalias(X0, W, veh, nsteps, h):
        X = X0.copy()
        Xs = np.empty_like(X0)
        K = np.empty_like(X0)
        for _ in range(nsteps):
            derivatives(X, W, K, veh)
            combine(X, K, 0.5 * h, Xs)
            derivatives(Xs, W, K, veh)
            combine(X, K, h, X)
        return X

    return one_at_a_time, lockstep, lockstep_noalias, derivatives


def main() -> int:
    veh = qt.Scenario.paper().vehicle.to_array()
    rng = np.random.default_rng(1)
    X0 = np.zeros((12, L))
    X0[6:9] = rng.normal(0, 0.3, (3, L))
    X0[9:12] = rng.normal(0, 0.5, (3, L))
    W = np.zeros((4, L))
    W[0] = 0.74 * 9.81 + rng.normal(0, 0.1, L)
    W[1:] = rng.normal(0, 1e-3, (3, L))
    for select in (False, True):
        *fns, derivatives = make(trig_select if select else attitude_trig)
        res = [f(X0, W, veh, 10, H) for f in fns]
        print(f"trig {'by selects' if select else 'mathfn.sincos'}: largest difference to one "
              f"at a time: lockstep {np.abs(res[0] - res[1]).max():.1e}, lockstep noalias "
              f"{np.abs(res[0] - res[2]).max():.1e}")
        for f in fns:
            t0 = time.perf_counter()
            f(X0, W, veh, STEPS, H)
            dt = time.perf_counter() - t0
            print(f"  {f.__name__:17s} {1e9 * dt / (STEPS * L * 2):6.1f} ns per evaluation")
        for f in (fns[1], derivatives):
            ir = f.inspect_llvm(f.signatures[0])
            asm = f.inspect_asm(f.signatures[0])
            print(f"  {f.__name__:17s} LLVM IR: {len(re.findall(r'<[0-9]+ x double>', ir))} "
                  f"vector values; machine code: {asm.count('ymm')} ymm, {asm.count('zmm')} zmm "
                  f"register uses")
    return 0


if __name__ == "__main__":
    sys.exit(main())
