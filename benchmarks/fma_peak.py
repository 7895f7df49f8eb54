"""This core's clock, its float64 latencies and its multiply-add peak, measured: the
ceiling the lane stage's operation count is compared with (benchmarks/README.md, "What
stands between the lanes and 800 runs/s").

    .venv/bin/python benchmarks/fma_peak.py

Three compiled chains of dependent float64 operations on one thread (an addition, a
multiplication, a multiply-add: each waits for the last, so each takes its latency) and
loops of independent multiply-adds over lanes that LLVM vectorises (8 doubles a zmm
operation), in several shapes (multiply-adds a lane × lanes: a long chain per lane needs
many lanes in flight to fill the pipes). The clock is taken from the multiply-add chain at
4 cycles (Zen 4, Zen 5 and recent Intel cores alike); the other two latencies in cycles
then name the core (an addition of 2 cycles is Zen 5, of 3 Zen 4). The peak is the best
shape's rate, in vector operations a second and a cycle. Best of five repeats; the VM has
no hardware counters, so these stand in for them.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from numba import njit

FMA_LATENCY = 4  # cycles of a dependent float64 multiply-add (Zen 4, Zen 5: AMD's guides)


@njit
def _adds(n: int) -> float:
    x = 0.0
    for _ in range(n):
        x = x + 1e-9  # strict IEEE order (no fast-math): one dependent chain
    return x


@njit
def _muls(n: int) -> float:
    x = 1.0
    for _ in range(n):
        x = x * 1.0000000001
    return x


@njit(fastmath={"contract"})
def _fma_chain(n: int) -> float:
    x = 1.0
    for _ in range(n):
        x = x * 0.999999 + 1e-7  # contracted to one multiply-add
    return x


def _fmas(depth: int):
    """A loop of ``depth`` dependent multiply-adds on each of ``X``'s lanes (independent
    across lanes: vectorised)."""

    @njit(fastmath={"contract"})
    def fmas(X: np.ndarray, reps: int, m: float, c: float) -> np.ndarray:
        for _ in range(reps):
            for j in range(X.shape[0]):
                v = X[j]
                for _k in range(depth):  # unrolled by LLVM
                    v = v * m + c
                X[j] = v
        return X
    return fmas


#: (multiply-adds a lane, lanes): the throughput loop's shapes; the best one counts.
SHAPES = ((16, 256), (8, 512), (4, 1024), (16, 1024))


def _best(fn, *args) -> float:
    fn(*args)  # compiled and warm
    out = []
    for _ in range(5):
        t0 = time.perf_counter()
        fn(*args)
        out.append(time.perf_counter() - t0)
    return min(out)


def clock_ghz(chain: int = 20_000_000) -> float:
    """The clock now [GHz], from the dependent multiply-add chain at :data:`FMA_LATENCY`."""
    return FMA_LATENCY / (_best(_fma_chain, chain) / chain * 1e9)


def fma_rate(fmas, lanes: int, depth: int, reps: int) -> float:
    """8-wide multiply-adds a second of ``fmas = _fmas(depth)`` on ``lanes`` lanes."""
    X = np.ones(lanes)
    return reps * lanes * depth / 8 / _best(fmas, X, reps, 0.999999, 1e-7)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--chain", type=int, default=100_000_000, help="operations a chain")
    ap.add_argument("--work", type=float, default=4e8, help="multiply-adds a shape")
    args = ap.parse_args()
    t_add, t_mul, t_fma = (_best(f, args.chain) / args.chain * 1e9
                           for f in (_adds, _muls, _fma_chain))
    ghz = FMA_LATENCY / t_fma
    print(f"dependent chains: addition {t_add:.3f} ns, multiplication {t_mul:.3f} ns, "
          f"multiply-add {t_fma:.3f} ns -> clock {ghz:.2f} GHz at {FMA_LATENCY} cycles a "
          f"multiply-add; addition {t_add * ghz:.2f} cycles, multiplication "
          f"{t_mul * ghz:.2f}")
    best = 0.0
    for depth, lanes in SHAPES:
        zmm = fma_rate(_fmas(depth), lanes, depth, max(1, int(args.work / (depth * lanes))))
        best = max(best, zmm)
        print(f"  {depth:2d} multiply-adds a lane x {lanes:4d} lanes: {zmm / 1e9:.2f} G "
              f"8-wide operations/s, {zmm / (ghz * 1e9):.2f} a cycle")
    print(f"multiply-add peak: {best / 1e9:.2f} G 8-wide operations/s = "
          f"{best * 8 / 1e9:.1f} G float64/s, {best / (ghz * 1e9):.2f} a cycle")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
