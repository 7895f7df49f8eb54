"""Is this host slow now, and how: the clock, or a neighbour on the core's pipes?

    .venv/bin/python benchmarks/host_modes.py [--seconds 60]

On this VM the same compiled code runs at two speeds that switch within one process every
few seconds to minutes (the lane stage alone ≈ 14 or ≈ 19–21 ns a lane and evaluation;
benchmarks/README.md, "Two speeds of one code"). This probe separates the two usual causes
by timing, in turn, for ``--seconds``:

* a dependent multiply-add chain (its latency: the clock; a neighbour on the same core's
  other hardware thread hardly lengthens it),
* independent 8-wide multiply-adds (the FMA pipes' throughput: what a neighbour sharing the
  pipes takes away),
* the paper's lane stage alone on one group of 32 runs (what a batch sees; built as
  ``stage_mca.py`` times it).

Prints one line a round and, at the end, each quantity's range and the stage's time against
the pipes' throughput per cycle (their correlation): the clock flat while throughput and the
stage drop together is the signature of a co-tenant on the core (SMT), not of frequency
scaling. Hardware counters would say it outright; this VM exposes none.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=60.0)
    args = ap.parse_args()
    from fma_peak import _fmas, clock_ghz, fma_rate
    from stage_mca import stage_timer

    depth, lanes, reps = 8, 512, 200_000
    fmas = _fmas(depth)
    stage = stage_timer("paper", "paper")
    rows = []
    t_end = time.perf_counter() + args.seconds
    print("round  clock GHz  FMA pipes (8-wide a cycle)  stage ns a lane-eval  "
          "stage cycles/8 lanes")
    while time.perf_counter() < t_end:
        ghz = clock_ghz()
        per_cycle = fma_rate(fmas, lanes, depth, reps) / (ghz * 1e9)
        ns = stage(50_000)
        rows.append((ghz, per_cycle, ns))
        print(f"{len(rows):5d}  {ghz:9.2f}  {per_cycle:26.2f}  {ns:20.2f}  {ns * ghz * 8:20.0f}",
              flush=True)
    if len(rows) < 3:
        print("host_modes: too few rounds for a summary (raise --seconds)", file=sys.stderr)
        return 0
    g, p, s = (np.array(c) for c in zip(*rows, strict=True))
    for name, v in (("clock GHz", g), ("FMA pipes a cycle", p), ("stage ns", s)):
        print(f"{name:>18}: min {v.min():.2f}, median {statistics.median(v):.2f}, "
              f"max {v.max():.2f} (max/min {v.max() / v.min():.2f})")
    print(f"correlation of the stage's time with the pipes' throughput: "
          f"{np.corrcoef(s, p)[0, 1]:+.2f}, with the clock: {np.corrcoef(s, g)[0, 1]:+.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
