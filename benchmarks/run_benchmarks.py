"""Benchmarks of the compiled engine, the adaptive reference engine and the batch engine.

Run with ``make bench`` (``.venv/bin/python benchmarks/run_benchmarks.py --out
benchmarks/results.json``). Prints a table and writes JSON with machine info.

Measured:

* the paper's experiment (scenarios/paper.toml: 40 s, RK4 at 1 kHz), wall time and
  real-time factor after warm-up (median, best and spread of repeats spread over
  rounds), controller at every RK4 stage
  and with a 1 kHz zero-order hold, on the compiled engine and on the adaptive
  solve_ivp reference engine, and their ratio;
* first-call time (compile or cache load) in a fresh subprocess with a cold numba
  cache (new NUMBA_CACHE_DIR) and again with that cache warm;
* batch throughput (runs/s; best and median of 3 subprocesses for N = 1,000, one for
  10,000) and peak RSS (the subprocess's own high-water mark, ``PEAK_RSS``) for N = 1,000
  and 10,000 paper runs with varied initial states, on the lane engine (``run_batch``'s
  default for these batches) and, for N = 1,000, on the scalar kernel (``engine="scalar"``);
* the real-world models: the paper's experiment with motor lags (30 ms), typical drag,
  moderate Dryden turbulence in a 3 m/s wind and motion-capture sensor noise, against the
  same run on the ideal vehicle (ratio of the times), and a batch of such runs, each with
  its own seed.

Targets on the 2-core reference machine: paper experiment ≤ 20 ms (2000× real time),
batches ≥ 100 runs/s, peak memory < 1 GB at N = 10,000; every model on ≤ 2× the ideal
run; batches with per-run seeds ≥ 100 runs/s.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import math
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "scenarios" / "paper.toml"
RIGID = ROOT / "scenarios" / "rigid.toml"  # the paper's experiment on the rigid-body plant

# --- code run in subprocesses ---------------------------------------------------
_FIRST_CALL = r"""
import json, time, sys
t0 = time.perf_counter()
from quadtrack.config import load_scenario
from quadtrack.engines import run_batch, run_rk4
t1 = time.perf_counter()
sc = load_scenario(sys.argv[1]).with_(duration=0.01)
t2 = time.perf_counter(); run_rk4(sc); t3 = time.perf_counter()
run_rk4(sc.with_(control="zoh", control_rate=1000.0)); t4 = time.perf_counter()
run_batch([sc, sc]); t5 = time.perf_counter()
print(json.dumps({"import_s": t1 - t0, "rk4_first_call_s": t3 - t2,
                  "rk4_zoh_first_call_s": t4 - t3, "batch_first_call_s": t5 - t4}))
"""

#: N paper runs with varied initial states (position ± 2 m, Euler angles ± 0.2 rad, uniform,
#: seeded), built on access; shared by the subprocess scripts here and in c_reference.py
VARIED = r"""
import numpy as np
from collections.abc import Sequence
from quadtrack.simulation import InitialState

class Varied(Sequence):
    # lazy: scenario i is built on access (bounded memory for large N)
    def __init__(self, base, n, seed):
        rng = np.random.default_rng(seed)
        self.base, self.n = base, n
        self.dp = rng.uniform(-2.0, 2.0, (n, 3))
        self.de = rng.uniform(-0.2, 0.2, (n, 3))
    def __len__(self):
        return self.n
    def __getitem__(self, i):
        b = self.base.initial
        return self.base.with_(initial=InitialState(
            position=tuple(np.add(b.position, self.dp[i])),
            euler=tuple(np.add(b.euler, self.de[i]))))
"""

#: the process's own peak resident set in MB (VmHWM: the high-water mark of its address
#: space). Not getrusage's ru_maxrss alone: Linux carries that across exec from the parent,
#: so a child spawned by a 400 MB parent reports 400 MB before it has allocated anything
PEAK_RSS = r"""
import resource

def peak_rss_mb():
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
"""

_BATCH = r"""
import json, sys, time
from quadtrack.config import load_scenario
from quadtrack.engines import run_batch

""" + VARIED + PEAK_RSS + r"""
n = int(sys.argv[2])
base = load_scenario(sys.argv[1])
if len(sys.argv) > 3 and sys.argv[3] == "models":  # every model on, a seed per run
    from quadtrack.model.aerodynamics import AeroParams
    from quadtrack.model.motors import MotorModel
    from quadtrack.model.sensors import SensorModel
    from quadtrack.model.wind import DrydenParams, WindModel
    base = base.with_(motors=MotorModel(0.03), aero=AeroParams.typical(),
                      wind=WindModel(constant=(3.0, 0.0, 0.0),
                                     dryden=DrydenParams.moderate(10.0)),
                      sensors=SensorModel.motion_capture())
    _get = Varied.__getitem__
    Varied.__getitem__ = lambda self, i: _get(self, i).with_(seed=i)
elif len(sys.argv) > 3 and sys.argv[3] in ("geometric", "pid"):  # the baselines' laws
    import quadtrack as qt
    law = qt.GeometricController() if sys.argv[3] == "geometric" else qt.CascadedPIDController()
    base = base.with_(controller=law)
engine = sys.argv[4] if len(sys.argv) > 4 else "auto"
warm = "scalar" if engine == "scalar" else "lanes"
run_batch(Varied(base.with_(duration=0.05), 4, 0), engine=warm)  # load the compiled code
rss0 = peak_rss_mb()
t0 = time.perf_counter()
res = run_batch(Varied(base, n, 1), chunk=256, engine=engine)
wall = time.perf_counter() - t0
rss1 = peak_rss_mb()
print(json.dumps({"n": n, "wall_s": wall, "runs_per_s": n / wall,
                  "peak_rss_mb": rss1, "rss_before_batch_mb": rss0,
                  "status_counts": res.summary()["status_counts"]}))
"""


def _machine() -> dict:
    cpu = platform.processor()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    import numba
    import numpy
    import scipy

    return {"date": _dt.datetime.now().isoformat(timespec="seconds"),
            "platform": platform.platform(), "cpu": cpu, "cores": os.cpu_count(),
            "numba_threads": numba.config.NUMBA_NUM_THREADS,
            "python": platform.python_version(), "numpy": numpy.__version__,
            "scipy": scipy.__version__, "numba": numba.__version__,
            "loadavg_at_start": os.getloadavg()}


def _stats(ts: list[float]) -> dict:
    """Median, best, 90th percentile and the share of repeats within 10 % of the best.

    The VM's speed varies with its host (the same run takes 1.0× or 1.5-1.9× its best
    time for seconds at a time), so the spread is reported with the median."""
    ts = sorted(ts)
    if not ts:
        return {"median_s": math.nan, "best_s": math.nan, "p90_s": math.nan,
                "within_10pct_of_best": math.nan, "all_s": []}
    best = ts[0]
    return {"median_s": statistics.median(ts), "best_s": best,
            "p90_s": ts[min(len(ts) - 1, int(0.9 * len(ts)))],
            "within_10pct_of_best": sum(t <= 1.1 * best for t in ts) / len(ts), "all_s": ts}


def bench_paper(rounds: int, repeats: int, adaptive_zoh_repeats: int) -> dict:
    """Paper experiment on both engines, continuous control and 1 kHz ZOH.

    ``rounds`` rounds, each: ``repeats`` compiled runs of each mode and one adaptive
    continuous run, so the samples spread over the whole measurement (tens of seconds)
    instead of one burst."""
    from quadtrack.config import load_scenario
    from quadtrack.engines import run_adaptive, run_rk4

    sc = load_scenario(PAPER)
    modes = {"continuous": sc, "zoh_1kHz": sc.with_(control="zoh", control_rate=1000.0)}
    rk4_t: dict[str, list[float]] = {k: [] for k in modes}
    ad_t: dict[str, list[float]] = {k: [] for k in modes}
    for s in modes.values():  # warm-up (load the compiled code)
        run_rk4(s)
        run_adaptive(s.with_(duration=0.05))

    def timed(fn, s) -> float:
        t0 = time.perf_counter()
        fn(s)
        return time.perf_counter() - t0

    for _ in range(rounds):
        for label, s in modes.items():
            rk4_t[label] += [timed(run_rk4, s) for _ in range(repeats)]
        ad_t["continuous"].append(timed(run_adaptive, modes["continuous"]))
    ad_t["zoh_1kHz"] = [timed(run_adaptive, modes["zoh_1kHz"])
                        for _ in range(adaptive_zoh_repeats)]
    out = {}
    for label, s in modes.items():
        r, a = _stats(rk4_t[label]), _stats(ad_t[label])
        out[label] = {"duration_s": s.duration, "rk4": r, "adaptive": a,
                      "rk4_wall_s": r["median_s"], "rk4_best_s": r["best_s"],
                      "rk4_realtime_factor": s.duration / r["median_s"],
                      "rk4_realtime_factor_best": s.duration / r["best_s"],
                      "adaptive_wall_s": a["median_s"],
                      "adaptive_realtime_factor": s.duration / a["median_s"],
                      "adaptive_over_rk4": a["median_s"] / r["median_s"],
                      "adaptive_over_rk4_best": a["best_s"] / r["best_s"]}
    return out


def _py(code: str, *args: str, env: dict | None = None) -> dict:
    e = dict(os.environ)
    e.update(env or {})
    e["PYTHONPATH"] = str(ROOT / "src") + os.pathsep + e.get("PYTHONPATH", "")
    p = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True,
                       env=e, check=False)
    if p.returncode != 0:
        raise RuntimeError(f"benchmark subprocess failed:\n{p.stderr}")
    return json.loads(p.stdout.strip().splitlines()[-1])


def bench_models(rounds: int, repeats: int) -> dict:
    """The paper's experiment with every model on (motor lags, drag, Dryden turbulence,
    sensor noise) vs on the ideal vehicle, interleaved round by round."""
    from quadtrack.config import load_scenario
    from quadtrack.engines import run_rk4
    from quadtrack.model.aerodynamics import AeroParams
    from quadtrack.model.motors import MotorModel
    from quadtrack.model.sensors import SensorModel
    from quadtrack.model.wind import DrydenParams, WindModel

    ideal = load_scenario(PAPER)
    models = ideal.with_(motors=MotorModel(0.03), aero=AeroParams.typical(),
                         wind=WindModel(constant=(3.0, 0.0, 0.0),
                                        dryden=DrydenParams.moderate(10.0)),
                         sensors=SensorModel.motion_capture())
    t: dict[str, list[float]] = {"ideal": [], "models": []}
    for s in (ideal, models):
        run_rk4(s)
    for _ in range(rounds):
        for label, s in (("ideal", ideal), ("models", models)):
            for _ in range(repeats):
                t0 = time.perf_counter()
                run_rk4(s)
                t[label].append(time.perf_counter() - t0)
    i, m = _stats(t["ideal"]), _stats(t["models"])
    return {"ideal": i, "models": m, "ratio_median": m["median_s"] / i["median_s"],
            "ratio_best": m["best_s"] / i["best_s"]}


def bench_compile() -> dict:
    """First call with a cold numba cache (fresh dir), then with that cache warm."""
    with tempfile.TemporaryDirectory(prefix="qt-numba-cache-") as d:
        env = {"QUADTRACK_NUMBA_CACHE": d}
        cold = _py(_FIRST_CALL, str(PAPER), env=env)
        warm = _py(_FIRST_CALL, str(PAPER), env=env)
    return {"cold": cold, "warm": warm}


def bench_batch(sizes: Sequence[int], repeats: int, kind: str = "ideal",
                scenario: Path | None = None, engine: str = "auto") -> list[dict]:
    """Each N in fresh subprocesses: ``repeats`` times for N ≤ 2,000, once above
    (the VM's speed varies with its host: the best and the median are reported);
    ``kind`` "models": every model on, each run its own seed; "geometric", "pid": that
    law flies ``scenario`` (default: the paper's experiment) instead of its own;
    ``engine`` as ``run_batch``'s (auto: the lane engine for these batches)."""
    out = []
    for n in sizes:
        runs = [_py(_BATCH, str(scenario or PAPER), str(n), kind, engine)
                for _ in range(repeats if n <= 2000 else 1)]
        rates = [r["runs_per_s"] for r in runs]
        best = max(runs, key=lambda r: r["runs_per_s"])
        out.append({**best, "runs_per_s_best": max(rates),
                    "runs_per_s_median": statistics.median(rates), "runs_per_s_all": rates,
                    "peak_rss_mb": max(r["peak_rss_mb"] for r in runs)})
    return out


def _fmt(results: dict) -> str:
    lines = []
    for label, r in results["paper"].items():
        k = r["rk4"]
        lines.append(f"paper {label:11s} rk4 {1e3 * k['median_s']:6.1f} ms median, "
                     f"{1e3 * k['best_s']:.1f} best, {1e3 * k['p90_s']:.1f} p90 "
                     f"({100 * k['within_10pct_of_best']:.0f} % within 10 % of best; "
                     f"{r['rk4_realtime_factor']:.0f}x RT)   adaptive "
                     f"{1e3 * r['adaptive_wall_s']:8.1f} ms ({r['adaptive_realtime_factor']:5.0f}x"
                     f" RT)   adaptive/rk4 {r['adaptive_over_rk4']:6.1f}")
    c = results.get("compile")
    if c:
        for k in ("cold", "warm"):
            v = c[k]
            lines.append(f"first call, {k} cache: import {v['import_s']:.2f} s, rk4 "
                         f"{v['rk4_first_call_s']:.2f} s, rk4 zoh {v['rk4_zoh_first_call_s']:.2f}"
                         f" s, batch {v['batch_first_call_s']:.2f} s")
    m = results.get("models")
    if m:
        lines.append(f"every model on: {1e3 * m['models']['median_s']:.1f} ms median "
                     f"({1e3 * m['models']['best_s']:.1f} best) vs ideal "
                     f"{1e3 * m['ideal']['median_s']:.1f} ms ({1e3 * m['ideal']['best_s']:.1f}):"
                     f" {m['ratio_median']:.2f}x median, {m['ratio_best']:.2f}x best")
    for key, label in (("batch", "batch (lane engine)"), ("batch_scalar", "batch, scalar kernel"),
                       ("batch_models", "batch, models + seeds (lane engine)"),
                       ("batch_models_scalar", "batch, models + seeds, scalar kernel"),
                       ("batch_geometric", "batch, geometric (rigid.toml)"),
                       ("batch_pid", "batch, PID (rigid.toml)")):
        for b in results.get(key, []):
            rates = ", ".join(f"{r:.0f}" for r in b["runs_per_s_all"])
            lines.append(f"{label} N={b['n']:6d}: {b['wall_s']:8.1f} s, "
                         f"{b['runs_per_s_best']:6.1f} runs/s best, "
                         f"{b['runs_per_s_median']:6.1f} median (all: {rates}), "
                         f"peak RSS {b['peak_rss_mb']:.0f} MB ({b['status_counts']})")
    return "\n".join(lines)


def _batches(results: dict, args) -> None:
    """Every batch row into ``results``: the paper's batch on the lane engine and on the
    scalar kernel, every model on with seeds (both), the geometric and PID laws."""
    results["batch"] = bench_batch(args.batch_sizes, args.batch_repeats)
    results["batch_scalar"] = bench_batch(args.batch_sizes[:1], args.batch_repeats,
                                          engine="scalar")
    results["batch_models"] = bench_batch([1000], args.batch_repeats, "models")
    results["batch_models_scalar"] = bench_batch([1000], 1, "models", engine="scalar")
    for law in ("geometric", "pid"):  # issue 14: the baselines' batches, measured likewise
        results[f"batch_{law}"] = bench_batch(args.batch_sizes, args.batch_repeats, law, RIGID)


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results.json"))
    ap.add_argument("--rounds", type=int, default=7,
                    help="rounds (each: the compiled runs, then one adaptive run)")
    ap.add_argument("--repeats", type=int, default=9, help="compiled runs per mode per round")
    ap.add_argument("--adaptive-zoh-repeats", type=int, default=1,
                    help="the adaptive ZOH run is one solve_ivp per control period (slow)")
    ap.add_argument("--batch-sizes", type=int, nargs="*", default=[1000, 10000])
    ap.add_argument("--batch-repeats", type=int, default=3,
                    help="subprocesses per batch size up to N = 2,000")
    ap.add_argument("--skip-compile", action="store_true")
    ap.add_argument("--laws-only", action="store_true",
                    help="only the geometric and PID batches, merged into --out's results")
    ap.add_argument("--batches-only", action="store_true",
                    help="only the batch rows (lane engine and scalar kernel, models, "
                    "geometric, PID), merged into --out's results")
    args = ap.parse_args(argv)
    sys.path.insert(0, str(ROOT / "src"))
    if args.batches_only or args.laws_only:
        results = _previous(Path(args.out), ap)
        if args.batches_only:
            _batches(results, args)
        else:
            for law in ("geometric", "pid"):
                results[f"batch_{law}"] = bench_batch(args.batch_sizes, args.batch_repeats,
                                                      law, RIGID)
        print(_fmt({"paper": {}, "compile": None, "models": None, **results}))
        _write(Path(args.out), results)
        return 0
    results: dict = {"machine": _machine()}
    results["paper"] = bench_paper(args.rounds, args.repeats, args.adaptive_zoh_repeats)
    print(_fmt(results), flush=True)
    if not args.skip_compile:
        results["compile"] = bench_compile()
    results["models"] = bench_models(max(1, args.rounds // 2), args.repeats)
    _batches(results, args)
    results["machine"]["loadavg_at_end"] = os.getloadavg()
    print(_fmt(results))
    _write(Path(args.out), results)
    return 0


def _previous(out: Path, ap: argparse.ArgumentParser) -> dict:
    """The results the partial modes merge into: --out's, or a new set if it does not exist
    yet (a file that is not a results file is an error, left as it is)."""
    if not out.exists():
        return {"machine": _machine()}
    try:
        results = json.loads(out.read_text())
    except (OSError, ValueError) as exc:
        ap.error(f"--out {out}: not a results file to merge into ({exc})")
    if not isinstance(results, dict):
        ap.error(f"--out {out}: not a results file to merge into (a JSON object)")
    return results


def _write(out: Path, results: dict) -> None:
    """Write the results whole or not at all (a temporary file renamed over --out)."""
    tmp = out.with_name(out.name + ".tmp")
    tmp.write_text(json.dumps(results, indent=2) + "\n")
    tmp.replace(out)
    print(f"wrote {out}")


if __name__ == "__main__":
    sys.exit(main())
