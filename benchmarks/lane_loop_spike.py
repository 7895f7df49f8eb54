"""Spike for issue 14's lane engine, part 3: the whole closed loop in lockstep.

    .venv/bin/python benchmarks/lane_loop_spike.py [--runs 128]

Parts 1 and 2 (lane_spike.py, lane_law_spike.py) showed the rigid body and the paper's law
each vectorising across lanes. Here the complete closed loop of the paper's experiment on
the ideal vehicle (the law at every RK4 stage, the allocation with the rotor limits, the
plant, the paper's reference: what ``closedloop.loop_eval`` does for a run without optional
models) advances 64 runs (``lane_law_spike.L``) with different initial states in lockstep
for the full 40 s at 1 kHz, with the package's functions (the one copy: ``paper_law_output``,
``model.actuator.actuate``, ``model.vehicle.plant_derivative_t``,
``model.rotations.attitude_trig``) re-jitted inline as in part 2, state as struct-of-arrays
flat, X[j·L + lane] with L a compile-time constant (with 2-D arrays and their run-time
row stride LLVM needs a run-time overlap check per pair of rows, gives up beyond its limit,
and nothing vectorises), every per-lane argument an (array, lane) column
(lane_law_spike.LaneColumnType),
the reference evaluated once per stage for the group (the runs share it).

Prints the batch rate on one thread against ``run_batch`` (the engine, 2 threads) and the
largest difference of the final states from the engine's runs (``run_rk4``, one by one).
No stops, no metrics, no masks: a measurement of the ceiling, not an engine.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np
from numba import njit

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from lane_law_spike import OPTS, SWAP, L, deep_inline, lane_column

import quadtrack as qt
from quadtrack.controllers import paper
from quadtrack.engines import run_batch, run_rk4
from quadtrack.engines.batch import pack
from quadtrack.model import actuator, rotations, vehicle
from quadtrack.references import reference_eval_call
from quadtrack.simulation import InitialState

law = deep_inline(paper.paper_law_output, SWAP)
actuate = deep_inline(actuator.actuate, SWAP)
plant = deep_inline(vehicle.plant_derivative_t, SWAP)
trig = deep_inline(rotations.attitude_trig, SWAP)
ZERO3 = (0.0, 0.0, 0.0)


@njit(noalias=True, _nrt=False, **OPTS)
def stage_eval(t, Xs, Kd, U, W, A, ref, P, C, O, plant_model):
    """Kd = ẋ(t, Xs) for every lane: the closed loop of one RK4 stage. The arrays are flat
    struct-of-arrays (row j of lane l at j·L + l, L a compile-time constant), so LLVM can
    prove that the rows do not overlap without a run-time check per pair of rows."""
    for l in range(L):
        x, dx = lane_column(Xs, l), lane_column(Kd, l)
        u, w, a = lane_column(U, l), lane_column(W, l), lane_column(A, l)
        tr = trig(x[6], x[7], x[8])
        law(t, x, tr, ref, C, O, u, dx)
        actuate(u, C, P, w, a)
        plant(plant_model, x, tr, a, P, ZERO3, ZERO3, dx)


@njit(noalias=True, _nrt=False, **OPTS)
def axpy(X, K, a, out):
    for i in range(X.shape[0]):
        out[i] = X[i] + a * K[i]


@njit(noalias=True, _nrt=False, **OPTS)
def rk4_combine(X, K0, K1, K2, K3, h6, out):
    for i in range(X.shape[0]):
        out[i] = X[i] + h6 * (K0[i] + 2.0 * K1[i] + 2.0 * K2[i] + K3[i])


@njit(_nrt=False, **OPTS)
def run_lanes(X, nsteps, h, ref_kind, RP, P, C, O, plant_model, Xs, K0, K1, K2, K3, U, W, A,
              ref):
    """RK4 in lockstep, as fixed_step.rk4_step computes it (same stage times and sums)."""
    for i in range(nsteps):
        t = i * h
        reference_eval_call(ref_kind, RP, t, ref)
        stage_eval(t, X, K0, U, W, A, ref, P, C, O, plant_model)
        axpy(X, K0, 0.5 * h, Xs)
        reference_eval_call(ref_kind, RP, t + 0.5 * h, ref)
        stage_eval(t + 0.5 * h, Xs, K1, U, W, A, ref, P, C, O, plant_model)
        axpy(X, K1, 0.5 * h, Xs)
        stage_eval(t + 0.5 * h, Xs, K2, U, W, A, ref, P, C, O, plant_model)
        axpy(X, K2, h, Xs)
        reference_eval_call(ref_kind, RP, (i + 1) * h, ref)
        stage_eval((i + 1) * h, Xs, K3, U, W, A, ref, P, C, O, plant_model)
        rk4_combine(X, K0, K1, K2, K3, h / 6.0, Xs)
        for j in range(X.shape[0]):
            X[j] = Xs[j]


def scenarios(n: int, seed: int = 1) -> list:
    base = qt.load_scenario("paper")
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        b = base.initial
        out.append(base.with_(initial=InitialState(
            position=tuple(np.add(b.position, rng.uniform(-2.0, 2.0, 3))),
            euler=tuple(np.add(b.euler, rng.uniform(-0.2, 0.2, 3))))))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=128, help="runs (a multiple of L = 64)")
    ap.add_argument("--vector-width", type=int, default=0,
                    help="force LLVM's vector width (8: AVX-512 for doubles; 0: its choice)")
    args = ap.parse_args(argv)
    if args.vector_width:  # before the first compilation
        import llvmlite.binding as llvm
        llvm.set_option("", f"-force-vector-width={args.vector_width}")
    runs = scenarios(args.runs)
    arrs = pack(runs)
    nsteps, h = int(arrs["nsteps"][0]), float(arrs["dt"][0])
    P, C, O = arrs["P"][0].copy(), arrs["C"][0].copy(), arrs["O"][0].copy()
    RP, rk, pm = arrs["RP"][0].copy(), int(arrs["ref_kind"][0]), int(arrs["plant_model"][0])
    n = arrs["X0"].shape[1]

    def group(k):  # flat struct-of-arrays: X[j·L + l]
        X = np.ascontiguousarray(arrs["X0"][k * L:(k + 1) * L].T).ravel()
        bufs = [np.zeros(n * L) for _ in range(5)] + [np.zeros(4 * L) for _ in range(3)]
        return X, bufs

    X, bufs = group(0)  # compile
    run_lanes(X, 2, h, rk, RP, P, C, O, pm, *bufs, np.zeros((4, 5)))
    t0 = time.perf_counter()
    finals = []
    for k in range(args.runs // L):
        X, bufs = group(k)
        run_lanes(X, nsteps, h, rk, RP, P, C, O, pm, *bufs, np.zeros((4, 5)))
        finals.append(X.reshape(n, L).T.copy())
    wall = time.perf_counter() - t0
    finals = np.concatenate(finals)
    ref_final = np.array([run_rk4(s).x[-1] for s in runs[:16]])
    diff = np.abs(finals[:16, :12] - ref_final[:, :12]).max()
    scale = np.abs(ref_final[:, :12]).max()
    one = math.inf
    for _ in range(5):
        t2 = time.perf_counter()
        run_rk4(runs[0])
        one = min(one, time.perf_counter() - t2)
    run_batch(runs[:4])
    t1 = time.perf_counter()
    run_batch(runs)
    batch_wall = time.perf_counter() - t1
    print(f"lockstep, {L} lanes, 1 thread: {args.runs / wall:7.1f} runs/s "
          f"({wall / args.runs * 1e3:.2f} ms per run)")
    print(f"run_rk4, one run (best of 5):  {1.0 / one:7.1f} runs/s ({one * 1e3:.2f} ms per run)")
    print(f"run_batch, 2 threads:          {args.runs / batch_wall:7.1f} runs/s")
    print(f"final states, largest difference from run_rk4 (16 runs): {diff:.1e} "
          f"(relative to the largest entry {diff / scale:.1e})")
    return 0 if math.isfinite(diff) else 1


if __name__ == "__main__":
    sys.exit(main())
