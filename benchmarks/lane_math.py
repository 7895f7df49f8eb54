"""The branch-free elementary functions of quadtrack.mathfn (issue 14) in a lane loop,
against libm: time per element and whether the loop's machine code is vectorised.

    .venv/bin/python benchmarks/lane_math.py

A loop ``out[i] = f(xs[i])`` over 65,536 arguments in [−3, 3] (best of 50), compiled with
the package's ``kernel`` options; "vector" means packed-double AVX (ymm) or AVX-512 (zmm)
arithmetic in the loop's machine code.
"""

from __future__ import annotations

import math
import re
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from quadtrack.jit import kernel
from quadtrack.mathfn import sincos_lanes, tanh_lanes


@kernel(cache=False)
def tanh_branch_free(xs, out, _):
    for i in range(xs.shape[0]):
        out[i] = tanh_lanes(xs[i])


@kernel(cache=False)
def tanh_libm(xs, out, _):
    for i in range(xs.shape[0]):
        out[i] = math.tanh(xs[i])


@kernel(cache=False)
def sincos_branch_free(xs, o1, o2):
    for i in range(xs.shape[0]):
        o1[i], o2[i] = sincos_lanes(xs[i])


@kernel(cache=False)
def sincos_libm(xs, o1, o2):
    for i in range(xs.shape[0]):
        o1[i], o2[i] = math.sin(xs[i]), math.cos(xs[i])


def main() -> int:
    xs = np.random.default_rng(0).uniform(-3.0, 3.0, 1 << 16)
    o1, o2 = np.empty_like(xs), np.empty_like(xs)
    for f in (tanh_branch_free, tanh_libm, sincos_branch_free, sincos_libm):
        f(xs, o1, o2)
        best = math.inf
        for _ in range(50):
            t0 = time.perf_counter()
            f(xs, o1, o2)
            best = min(best, time.perf_counter() - t0)
        asm = "\n".join(f.inspect_asm().values())
        vec = bool(re.search(r"\bv(fmadd|mul|add|div)\w*pd\s+[^\n]*%[yz]mm", asm))
        print(f"{f.__name__:20s} {best / xs.size * 1e9:6.2f} ns/element   "
              f"{'vector' if vec else 'scalar'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
