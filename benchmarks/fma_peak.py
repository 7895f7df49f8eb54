"""This core's multiply-add peak and clock, measured: the ceiling the lane stage's
operation count is compared with (benchmarks/README.md, "What stands between the lanes
and 800 runs/s").

    .venv/bin/python benchmarks/fma_peak.py

Two compiled loops on one thread: a chain of dependent float64 additions (each waits for
the last: its time is the adder's latency, 3 cycles on Zen 4, which gives the clock), and
16 multiply-adds on each of 256 independent lanes (LLVM vectorises the lanes: 32 chains of
8 doubles, enough to keep the FMA pipes full), which gives the multiply-add throughput in
vector operations of 8 doubles a second. Best of five repeats; the VM has no hardware
counters, so these two are what stands in for them.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from numba import njit

FADD_LATENCY = 3  # cycles of a dependent float64 addition on Zen 4 (AMD's optimisation guide)


@njit
def _adds(n: int) -> float:
    x = 0.0
    for _ in range(n):
        x = x + 1e-9  # strict IEEE order (no fast-math): one dependent chain
    return x


@njit(fastmath={"contract"})
def _fmas(X: np.ndarray, reps: int, m: float, c: float) -> np.ndarray:
    for _ in range(reps):
        for j in range(X.shape[0]):
            v = X[j]
            for _k in range(16):  # unrolled by LLVM: 16 dependent FMAs per lane
                v = v * m + c
            X[j] = v
    return X


def _best(fn, *args) -> float:
    fn(*args)  # compiled and warm
    out = []
    for _ in range(5):
        t0 = time.perf_counter()
        fn(*args)
        out.append(time.perf_counter() - t0)
    return min(out)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--adds", type=int, default=200_000_000)
    ap.add_argument("--reps", type=int, default=200_000)
    args = ap.parse_args()
    ns_add = _best(_adds, args.adds) / args.adds * 1e9
    ghz = FADD_LATENCY / ns_add
    X = np.ones(256)
    dt = _best(_fmas, X, args.reps, 0.999999, 1e-7)
    zmm = args.reps * 256 * 16 / 8 / dt
    print(f"dependent addition: {ns_add:.3f} ns -> clock {ghz:.2f} GHz "
          f"(at {FADD_LATENCY} cycles of latency)")
    print(f"multiply-adds: {zmm * 8 / 1e9:.1f} G float64/s = {zmm / 1e9:.2f} G 8-wide "
          f"operations/s, {zmm / (ghz * 1e9):.2f} a cycle")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
