"""Throughput of a study: a 10,000-run sweep here vs on a 2-worker Dask LocalCluster.

    .venv/bin/python benchmarks/bench_sweep.py --out benchmarks/results_sweep.json
    .venv/bin/python benchmarks/bench_sweep.py --runs 2000 --rounds 1      # a quick look

The sweep: the paper's experiment (scenarios/paper.toml, 40 s at 1 kHz) over 10,000 random samples
(uniform) of the initial x, y (± 2 m about the paper's) and roll, pitch (± 11°), the
study's default chunks. Each measurement is a fresh subprocess with a warm
numba cache:

* **local**: ``run_sweep`` with no client, each chunk one ``run_batch`` on both cores
  (numba threads);
* **dask**: ``run_sweep`` on a ``LocalCluster`` of 2 worker processes × 1 thread, each
  chunk a ``run_batch`` on one worker; the cluster is started (and the kernels loaded in
  every worker) before the clock starts, and its start-up time is reported apart.

Reported: the run phase's runs/s (chunks computed and written as Parquet; the
``runs_per_second`` of summary.json), the end-to-end wall time of ``run_sweep`` (plus the
combined runs.parquet / runs.csv, study.nc, summary), the peak RSS of the client process
(workers apart), and Dask's overhead = 1 − dask runs/s ÷ local runs/s of the same round.
Rounds alternate local and dask, so a slow spell of the host (see README.md, "Noise")
hits both. Target: overhead ≤ 10 %.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from run_benchmarks import PEAK_RSS  # the subprocess's own peak RSS

ROOT = Path(__file__).resolve().parents[1]

_SWEEP = PEAK_RSS + r"""
import json, sys, tempfile, time
mode, n = sys.argv[1], int(sys.argv[2])
import quadtrack as qt
from quadtrack.engines import run_batch
from quadtrack.studies import Design, run_sweep
design = Design(vary={"initial.position[0]": "uniform(8,12)",
                      "initial.position[1]": "uniform(-2,2)",
                      "initial.euler_deg[0]": "uniform(34,56)",
                      "initial.euler_deg[1]": "uniform(-56,-34)"}, samples=n, seed=1)
client = cluster = None
t_start = 0.0
run_batch([qt.Scenario.paper(duration=0.01)])       # kernels loaded in this process
if mode == "dask":
    from quadtrack.studies.cluster import close, make_client, warm_up
    t0 = time.perf_counter()
    client, cluster = make_client(workers=2, threads_per_worker=1)
    client.run(warm_up)
    t_start = time.perf_counter() - t0
with tempfile.TemporaryDirectory() as d:
    t0 = time.perf_counter()
    res = run_sweep(design, "paper", d, client=client, progress=False, figures=False)
    wall = time.perf_counter() - t0
s = res.summary
if client is not None:
    close(client, cluster)
print(json.dumps({"mode": mode, "n": n, "chunk": s["chunk"], "chunks": s["chunks"],
                  "runs_per_s": s["runs_per_second"], "run_wall_s": s["run_wall_time_s"],
                  "wall_s": wall, "cluster_start_s": t_start,
                  "peak_rss_mb": peak_rss_mb(),
                  "outcome_counts": {k: v for k, v in s["outcome_counts"].items() if v}}))
"""


def _run(mode: str, n: int) -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT / "src") + os.pathsep + env.get("PYTHONPATH", "")
    load = os.getloadavg()[0]
    p = subprocess.run([sys.executable, "-c", _SWEEP, mode, str(n)], capture_output=True,
                       text=True, env=env, check=False)
    if p.returncode != 0:
        raise RuntimeError(f"benchmark subprocess ({mode}) failed:\n{p.stderr}")
    # the 1-min load average before and after: other work on the machine shows there
    return {**json.loads(p.stdout.strip().splitlines()[-1]), "loadavg_1min_before": load,
            "loadavg_1min_after": os.getloadavg()[0]}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=10_000)
    ap.add_argument("--rounds", type=int, default=2, help="rounds of (local, dask)")
    ap.add_argument("--out", default=None, help="JSON file for every measurement")
    args = ap.parse_args(argv)
    rounds = []
    for k in range(args.rounds):
        order = ("local", "dask") if k % 2 == 0 else ("dask", "local")
        r = {m: _run(m, args.runs) for m in order}
        r["overhead"] = 1 - r["dask"]["runs_per_s"] / r["local"]["runs_per_s"]
        rounds.append(r)
        for m in ("local", "dask"):
            v = r[m]
            print(f"round {k + 1} {m:5s}: {v['runs_per_s']:6.1f} runs/s ({v['n']} runs, "
                  f"{v['chunks']} chunks of {v['chunk']}; run phase {v['run_wall_s']:.1f} s, "
                  f"run_sweep {v['wall_s']:.1f} s"
                  + (f", cluster start {v['cluster_start_s']:.1f} s" if m == "dask" else "")
                  + f"; client peak RSS {v['peak_rss_mb']:.0f} MB; load average "
                  f"{v['loadavg_1min_before']:.1f} -> {v['loadavg_1min_after']:.1f})", flush=True)
        print(f"round {k + 1} Dask overhead: {100 * r['overhead']:.1f} %", flush=True)
    over = [r["overhead"] for r in rounds]
    print(f"Dask overhead over {len(over)} rounds: median {100 * statistics.median(over):.1f} %"
          f" (all: {', '.join(f'{100 * o:.1f}' for o in over)} %; target <= 10 %)")
    if args.out:
        Path(args.out).write_text(json.dumps({"rounds": rounds, "time": time.strftime(
            "%Y-%m-%d %H:%M:%S"), "loadavg": os.getloadavg()}, indent=2) + "\n")
        print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
