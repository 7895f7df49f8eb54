"""How much of a lane batch's wall time is the compiled kernel, and how much is Python around it.

    .venv/bin/python benchmarks/batch_split.py              # N = 1,000 paper runs, 3 rounds
    .venv/bin/python benchmarks/batch_split.py --runs 10000 --chunks 256 1024

``run_batch`` builds each chunk's scenarios, packs them (:func:`quadtrack.engines.batch.pack`),
lays them out in lane groups (:func:`quadtrack.engines.lanes.run_lane_groups`) and only then
calls the compiled ``lanes_kernel``. That Python work runs on one core while the other one
idles. This script times the kernel calls inside ``run_batch`` (a forwarding wrapper around
``lanes.lanes_kernel``) on the varied paper runs of ``run_benchmarks.py``. It prints, per
round and chunk size, the batch's wall time, the kernel's share and the rate the kernel alone
would give: the most that overlapping or removing the Python side could buy.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from run_benchmarks import VARIED  # the same varied paper runs as make bench

ROOT = Path(__file__).resolve().parents[1]


class _TimedKernel:
    """``lanes_kernel`` with its calls' wall time summed in ``spent`` (every other attribute
    forwarded, so run_batch's is-it-compiled check still sees the dispatcher)."""

    def __init__(self, kernel) -> None:
        self.kernel, self.spent = kernel, 0.0

    def __getattr__(self, name: str):
        return getattr(self.kernel, name)

    def __call__(self, *args) -> None:
        t0 = time.perf_counter()
        self.kernel(*args)
        self.spent += time.perf_counter() - t0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=1000)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--chunks", type=int, nargs="+", default=[256, 1024])
    args = ap.parse_args()
    from quadtrack.config import load_scenario
    from quadtrack.engines import lanes, run_batch

    ns: dict = {}
    exec(VARIED, ns)
    Varied = ns["Varied"]
    base = load_scenario(ROOT / "scenarios" / "paper.toml")
    run_batch(Varied(base.with_(duration=0.05), 4, 0), engine="lanes")  # load the kernel
    timed = _TimedKernel(lanes.lanes_kernel)
    lanes.lanes_kernel = timed
    try:
        for r in range(args.rounds):
            for chunk in args.chunks:
                timed.spent = 0.0
                t0 = time.perf_counter()
                run_batch(Varied(base, args.runs, 1), chunk=chunk, engine="lanes")
                wall = time.perf_counter() - t0
                out = wall - timed.spent
                print(f"round {r + 1}, chunk {chunk:5d}: {args.runs / wall:6.1f} runs/s, wall "
                      f"{wall:.3f} s, kernel {timed.spent:.3f} s, Python around it {out:.3f} s "
                      f"({out / wall:.1%}); the kernel alone {args.runs / timed.spent:6.1f} "
                      f"runs/s")
    finally:
        lanes.lanes_kernel = timed.kernel
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
