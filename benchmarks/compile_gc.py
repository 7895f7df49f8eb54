"""The cyclic garbage collector's share of a cold first run, at two thresholds.

    .venv/bin/python benchmarks/compile_gc.py                   # paper, 3 rounds
    .venv/bin/python benchmarks/compile_gc.py circle_rigid --rounds 2

Runs the scenario's first run in fresh subprocesses with empty numba cache directories
(``QUADTRACK_PREFETCH=0``: this process's compile alone), in turn with the collector's
youngest-generation threshold during a compile at Python's default (700) and at
``quadtrack._numba_patches.COMPILE_GC_THRESHOLD0``, and prints for each the compile wall
time, the time inside the collector (``gc.callbacks``), the collections by generation and
the peak RSS. The two kinds alternate so a drift of the host's speed touches both alike;
the collector's own seconds are the figure to compare (the wall times move with the host).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from run_benchmarks import PEAK_RSS  # the subprocess's own peak RSS

ROOT = Path(__file__).resolve().parents[1]

_CODE = PEAK_RSS + r"""
import gc, json, sys, time
import quadtrack as qt
from quadtrack import _numba_patches
from quadtrack.engines import run_rk4
if sys.argv[2] != "default":
    _numba_patches.COMPILE_GC_THRESHOLD0 = int(sys.argv[2])
else:
    _numba_patches.COMPILE_GC_THRESHOLD0 = gc.get_threshold()[0]  # the listener: no change
s = qt.load_scenario(sys.argv[1])
spent, count, t_start = [0.0], [0, 0, 0], [0.0]
def probe(phase, info):
    if phase == "start":
        t_start[0] = time.perf_counter()
    else:
        spent[0] += time.perf_counter() - t_start[0]
        count[info["generation"]] += 1
gc.callbacks.append(probe)
t0 = time.perf_counter()
run_rk4(s)
wall = time.perf_counter() - t0
gc.callbacks.remove(probe)
print(json.dumps({"wall_s": wall, "gc_s": spent[0], "collections": count,
                  "peak_mb": peak_rss_mb()}))
"""


def once(scenario: str, threshold: str) -> dict:
    """One cold first run of ``scenario`` in a fresh process; its figures."""
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, QUADTRACK_NUMBA_CACHE=cache, QUADTRACK_PREFETCH="0",
                   PYTHONPATH=str(ROOT / "src"))
        out = subprocess.run([sys.executable, "-c", _CODE, scenario, threshold], env=env,
                             capture_output=True, text=True, check=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def main() -> None:
    sys.path.insert(0, str(ROOT / "src"))
    from quadtrack import _numba_patches

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("scenario", nargs="?", default="paper")
    ap.add_argument("--rounds", type=int, default=3)
    args = ap.parse_args()
    kinds = ("default", str(_numba_patches.COMPILE_GC_THRESHOLD0))
    for r in range(args.rounds):
        for kind in kinds:
            m = once(args.scenario, kind)
            label = "700 (Python's)" if kind == "default" else f"{kind} (quadtrack's)"
            print(f"round {r + 1}  threshold {label:20s} compile {m['wall_s']:6.2f} s  "
                  f"in the collector {m['gc_s']:5.2f} s  collections (gen 0/1/2) "
                  f"{'/'.join(map(str, m['collections']))}  peak {m['peak_mb']:.0f} MB",
                  flush=True)


if __name__ == "__main__":
    main()
