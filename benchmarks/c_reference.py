"""Issue 14's measured ceiling: an independent C implementation of the paper's closed loop.

Compiles ``benchmarks/c_reference/paper_loop.c`` (plain C11, libm and OpenMP) with
``gcc -O3 -march=native -fopenmp -ffp-contract=fast`` (no fast-math) into a temporary
directory, once per lane count, then

1. checks it: the run without offsets (paper.toml) dumped at 100 Hz by the scalar mode and
   by every lane mode, against quadtrack's own ``run_rk4(load_scenario("paper"))``; 64
   offset runs, scalar mode against lane mode; a few offset runs (the most saturated among
   them) against quadtrack's ``run_rk4`` from the same initial states;
2. times N runs (default 1,000) with varied initial states: the scalar mode (one run at a
   time, libm) and the lane modes (L runs in lockstep, vectorised), on 1 and 2 threads,
   best of 3 rounds (every configuration once per round);
3. alternates the fastest C lane mode on 2 threads with quadtrack's lane batch
   (``run_batch(..., engine="lanes")`` of N varied paper runs, a fresh process after a
   warm-up) and reports the ratio quadtrack / C.

Writes everything to ``--out`` (default ``benchmarks/c_reference.json``)::

    .venv/bin/python benchmarks/c_reference.py                  # all of it (~6 min)
    .venv/bin/python benchmarks/c_reference.py --large-n 10000  # and N = 10,000 once
    .venv/bin/python benchmarks/c_reference.py --skip-timing    # the checks only
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import os
import platform
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from run_benchmarks import VARIED  # the same varied paper runs as make bench

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "benchmarks" / "c_reference" / "paper_loop.c"
OUT = ROOT / "benchmarks" / "c_reference.json"
CFLAGS = ("-O3", "-march=native", "-fopenmp", "-ffp-contract=fast")
LANE_COUNTS = (4, 8, 16, 32)
#: x[0:15] of quadtrack's state layout, the C program's state
STATE = ("x", "y", "z", "vx", "vy", "vz", "phi", "theta", "psi", "p", "q", "r", "zhat2",
         "sigma11", "sigma12")
#: the agreement asked for: normwise relative difference of every state component
TOLERANCE = 1e-12

#: quadtrack's lane batch, as benchmarks/run_benchmarks.py times it: N paper runs with
#: position offsets uniform in ±2 m and Euler offsets in ±0.2 rad, after a warm-up
_QT_BATCH = r"""
import json, sys, time
from quadtrack.config import load_scenario
from quadtrack.engines import run_batch
""" + VARIED + r"""
n = int(sys.argv[1])
base = load_scenario("paper")
run_batch(Varied(base.with_(duration=0.05), 4, 0), engine="lanes")  # load the kernel
t0 = time.perf_counter()
res = run_batch(Varied(base, n, 1), chunk=256, engine="lanes")
wall = time.perf_counter() - t0
print(json.dumps({"n": n, "wall_s": wall, "runs_per_s": n / wall,
                  "status_counts": res.summary()["status_counts"]}))
"""


def machine() -> dict:
    """CPU model, its vector extensions, cores and the load average."""
    info = {"cpu": platform.processor(), "flags": {}, "cores": os.cpu_count(),
            "platform": platform.platform(), "loadavg_at_start": os.getloadavg()}
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return info
    for line in text.splitlines():
        if line.startswith("model name"):
            info["cpu"] = line.split(":", 1)[1].strip()
        elif line.startswith("cpu family"):
            info["cpu_family"] = int(line.split(":", 1)[1])
        elif line.startswith("flags"):
            flags = set(line.split(":", 1)[1].split())
            info["flags"] = {f: f in flags for f in ("avx2", "fma", "avx512f")}
            break
    return info


def gcc_version(gcc: str) -> str:
    """First line of ``gcc --version``."""
    return subprocess.run([gcc, "--version"], capture_output=True, text=True,
                          check=True).stdout.splitlines()[0]


def lane_loop_lines() -> dict[int, str]:
    """Source lines of the loops over lanes (marked ``/* lane loop: ... */``) by line."""
    out = {}
    for i, line in enumerate(SRC.read_text().splitlines(), 1):
        m = re.search(r"/\* lane loop: (.*?) \*/", line)
        if m:
            out[i] = m.group(1)
    return out


def build(gcc: str, tmp: Path, lanes: int, extra: tuple[str, ...] = ()) -> tuple[Path, dict]:
    """Compile paper_loop.c with ``-DLANES=lanes``; returns the binary and which marked
    lane loops gcc reports vectorised (``-fopt-info-vec-optimized``)."""
    exe = tmp / f"paper_loop_L{lanes}"
    report = tmp / f"vec_L{lanes}.txt"
    cmd = [gcc, *CFLAGS, *extra, f"-DLANES={lanes}", f"-fopt-info-vec-optimized={report}",
           "-o", str(exe), str(SRC), "-lm"]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        sys.exit(f"compiling {SRC.name} failed:\n{' '.join(cmd)}\n{proc.stderr}")
    text = report.read_text() if report.exists() else ""
    vec = {}
    for line, name in lane_loop_lines().items():
        widths = sorted({int(w) for w in re.findall(
            rf"paper_loop\.c:{line}:\d+: optimized: loop vectorized using (\d+) byte vectors",
            text)}, reverse=True)
        # the widest is the loop's; a narrower one is an epilogue gcc also emits
        vec[name] = ([f"{widths[0]} byte vectors"] + [f"epilogue {w} B" for w in widths[1:]]
                     if widths else "NOT vectorised")
    return exe, vec


def run_c(exe: Path, *args: str) -> dict:
    """Run the C program; its JSON line."""
    proc = subprocess.run([str(exe), *args], capture_output=True, text=True)
    if proc.returncode != 0:
        sys.exit(f"{exe.name} {' '.join(args)} failed ({proc.returncode}):\n{proc.stderr}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def compare(c: np.ndarray, q: np.ndarray) -> dict:
    """Differences of two trajectories (rows t, x[15]): the largest absolute one, the
    largest normwise relative one (max_t |Δx_i| / max_t |x_i| over components i), and
    the relative difference of the state vector at t = 1, 10, 40 s."""
    if c.shape != q.shape:
        return {"error": f"shapes differ: C {c.shape}, quadtrack {q.shape}"}
    d = np.abs(c[:, 1:] - q[:, 1:])
    rel = d.max(axis=0) / np.maximum(np.abs(q[:, 1:]).max(axis=0), 1e-300)
    at = {}
    for t in (1.0, 10.0, 40.0):
        i = int(np.argmin(np.abs(q[:, 0] - t)))
        at[f"{t:g}"] = float(np.linalg.norm(c[i, 1:] - q[i, 1:]) / np.linalg.norm(q[i, 1:]))
    return {"max_abs": float(d.max()), "max_rel_normwise": float(rel.max()),
            "worst_component": STATE[int(rel.argmax())],
            "max_abs_by_component": dict(zip(STATE, map(float, d.max(axis=0)), strict=True)),
            "rel_state_at_t": at, "max_time_diff": float(np.abs(c[:, 0] - q[:, 0]).max())}


def quadtrack_final(x0: np.ndarray) -> tuple[np.ndarray, str]:
    """quadtrack's paper run (run_rk4) from the initial state x0[0:15]: (x at the end,
    status)."""
    from quadtrack.config import load_scenario
    from quadtrack.engines import run_rk4
    from quadtrack.simulation import InitialState

    sc = load_scenario("paper")
    sc = sc.with_(initial=InitialState(position=tuple(x0[0:3]), euler=tuple(x0[6:9])))
    res = run_rk4(sc)
    return res.x[-1, :15], res.status_name


def check(exes: dict[int, Path], tmp: Path) -> dict:
    """The correctness checks (module docstring, 1); prints them as it goes."""
    from quadtrack.config import load_scenario
    from quadtrack.engines import run_rk4

    res = run_rk4(load_scenario("paper"))
    q = np.column_stack([res.t, res.x[:, :15]])
    print(f"quadtrack run_rk4(paper): {res.status_name}, {q.shape[0]} samples")
    out: dict = {"tolerance_rel": TOLERANCE, "reference": "quadtrack run_rk4(load_scenario("
                 "'paper')), x[:, 0:15] at 100 Hz", "trajectory": {}}
    modes = [("scalar", exes[LANE_COUNTS[0]], "scalar")]
    modes += [(f"lanes L={n}", exes[n], "lanes") for n in exes]
    print(f"{'mode':<12} {'max abs':>10} {'max rel':>10} {'worst':>8}  rel |x| at t = 1, 10, 40 s")
    ok = True
    for name, exe, mode in modes:
        path = tmp / f"dump_{name.replace(' ', '_').replace('=', '')}.txt"
        run_c(exe, "dump", mode, str(path))
        r = compare(np.loadtxt(path), q)
        out["trajectory"][name] = r
        if "error" in r:
            print(f"{name:<12} {r['error']}")
            ok = False
            continue
        ok &= r["max_rel_normwise"] <= TOLERANCE
        print(f"{name:<12} {r['max_abs']:10.2e} {r['max_rel_normwise']:10.2e} "
              f"{r['worst_component']:>8}  " + ", ".join(f"{v:.1e}"
                                                          for v in r["rel_state_at_t"].values()))
    # offset runs: scalar against lanes, and a few against quadtrack
    n_off = 64
    fs, fl = tmp / "finals_scalar.txt", tmp / "finals_lanes.txt"
    run_c(exes[LANE_COUNTS[0]], "scalar", str(n_off), "2", "--finals", str(fs))
    lmax = max(exes)
    run_c(exes[lmax], "lanes", str(n_off), "2", "--finals", str(fl))
    a, b = np.loadtxt(fs), np.loadtxt(fl)
    both = (a[:, 0] == 0) & (b[:, 0] == 0)
    d_sl = np.abs(a[both, 19:] - b[both, 19:]).max()
    scale = np.abs(a[both, 19:]).max()
    print(f"{n_off} offset runs, scalar vs lanes L={lmax}: statuses equal "
          f"{bool(np.array_equal(a[:, 0], b[:, 0]))}, final states max abs {d_sl:.2e} "
          f"(rel {d_sl / scale:.2e}); desaturated stages per run: max {a[:, 3].max():g}, "
          f"{int((a[:, 3] > 0).sum())} runs with any")
    pick = list(dict.fromkeys([0, 1, *np.argsort(-a[:, 3])[:2].tolist()]))
    vs_qt = []
    for r in pick:
        xq, status = quadtrack_final(a[r, 4:19])
        d = float(np.abs(a[r, 19:] - xq).max())
        rel = d / float(np.abs(xq).max())
        vs_qt.append({"run": int(r), "desaturated_stages": float(a[r, 3]), "quadtrack_status":
                      status, "c_status": float(a[r, 0]), "final_max_abs": d,
                      "final_rel": rel})
        print(f"  offset run {r:2d} ({a[r, 3]:g} stages desaturated) against quadtrack run_rk4: "
              f"final state max abs {d:.2e} (rel {rel:.2e}), quadtrack {status}")
        ok &= rel <= TOLERANCE and status == "completed" and a[r, 0] == 0
    out["offset_runs"] = {"n": n_off, "scalar_vs_lanes_L": lmax,
                          "statuses_equal": bool(np.array_equal(a[:, 0], b[:, 0])),
                          "final_max_abs": float(d_sl), "final_rel": float(d_sl / scale),
                          "max_desaturated_stages": float(a[:, 3].max()),
                          "runs_desaturated": int((a[:, 3] > 0).sum()),
                          "against_quadtrack": vs_qt}
    out["passed"] = bool(ok)
    print("correctness:", "PASSED" if ok else "FAILED", f"(tolerance {TOLERANCE:g} relative)")
    return out


def summary(rs: list[dict]) -> dict:
    """Best (and every) runs/s of repeated runs of one configuration of the C program."""
    best = max(rs, key=lambda r: r["runs_per_s"])
    return {"best_runs_per_s": best["runs_per_s"],
            "all_runs_per_s": [round(r["runs_per_s"], 2) for r in rs],
            "completed": best["completed"], "full_stages": best["full_stages"],
            "checksum": best["checksum"]}


def quadtrack_batch(n: int, threads: int) -> dict:
    """quadtrack's lane batch of n varied paper runs in a fresh process (warm cache)."""
    env = {**os.environ, "NUMBA_NUM_THREADS": str(threads)}
    proc = subprocess.run([sys.executable, "-c", _QT_BATCH, str(n)], capture_output=True,
                          text=True, env=env, cwd=ROOT)
    if proc.returncode != 0:
        return {"error": proc.stderr[-2000:]}
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> int:
    """Command line: see the module docstring and ``--help``."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=OUT)
    ap.add_argument("--gcc", default=os.environ.get("CC", "gcc"))
    ap.add_argument("--n", type=int, nargs="+", default=[1000], help="batch sizes to time")
    ap.add_argument("--repeats", type=int, default=3,
                    help="rounds of timed runs (each runs every configuration once)")
    ap.add_argument("--lanes", type=int, nargs="+", default=list(LANE_COUNTS))
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--qt-rounds", type=int, default=3,
                    help="rounds of C lanes / quadtrack lane batch, alternated (0: none)")
    ap.add_argument("--large-n", type=int, default=0,
                    help="also one run of the fastest C lanes (2 threads) and of quadtrack's "
                         "lane batch at this N (e.g. 10000)")
    ap.add_argument("--skip-check", action="store_true")
    ap.add_argument("--skip-timing", action="store_true")
    args = ap.parse_args(argv)

    gcc = shutil.which(args.gcc)
    if gcc is None:
        print(f"error: no C compiler '{args.gcc}' on PATH; install gcc (e.g. apt-get install "
              f"gcc) or pass --gcc", file=sys.stderr)
        return 1
    result: dict = {"date": _dt.datetime.now().isoformat(timespec="seconds"),
                    "machine": machine(), "gcc": gcc_version(gcc),
                    "cflags": " ".join(CFLAGS), "source": str(SRC.relative_to(ROOT))}
    print(f"{result['machine']['cpu']} ({result['machine']['flags']}), {result['gcc']}")
    with tempfile.TemporaryDirectory(prefix="c_reference_") as td:
        tmp = Path(td)
        lanes = sorted(set(args.lanes) | {LANE_COUNTS[0]})
        exes, vec = {}, {}
        for n in lanes:
            exes[n], vec[n] = build(gcc, tmp, n)
        result["vectorised_lane_loops"] = {f"L={n}": v for n, v in vec.items()}
        for n, v in vec.items():
            print(f"L={n:2d}: " + "; ".join(f"{k}: {w if isinstance(w, str) else ', '.join(w)}"
                                           for k, w in v.items()))
        result["mathtest"] = run_c(exes[lanes[0]], "mathtest")
        print("inline math against libm (max ulp):", result["mathtest"])
        if not args.skip_check:
            result["correctness"] = check(exes, tmp)
        if not args.skip_timing:
            result["timing"] = timing(exes, args)
            if args.qt_rounds > 0:
                result["quadtrack_comparison"] = alternate(exes, result["timing"], args)
    args.out.write_text(json.dumps(result, indent=1) + "\n")
    print(f"wrote {args.out}")
    return 0 if result.get("correctness", {}).get("passed", True) else 2


def timing(exes: dict[int, Path], args: argparse.Namespace) -> dict:
    """Runs/s of every mode, lane count and thread count: the best of ``args.repeats``
    rounds, each round one run of every configuration in turn (a burst of load on this
    shared host then costs one repeat of several configurations, not all of one)."""
    rows: dict = {}
    configs = [("scalar", exes[min(exes)], "scalar")]
    configs += [(f"lanes L={k}", exes[k], "lanes") for k in sorted(args.lanes)]
    for n in args.n:
        runs: dict = {(c[0], t): [] for c in configs for t in args.threads}
        print(f"\nN = {n:,} runs of 40 s: {args.repeats} rounds of every configuration")
        for i in range(args.repeats):
            for name, exe, mode in configs:
                for t in args.threads:
                    runs[(name, t)].append(run_c(exe, mode, str(n), str(t)))
            print(f"  round {i + 1} done, load average {os.getloadavg()[0]:.2f}", flush=True)
        rows[str(n)] = {c[0]: {f"{t}_threads": summary(runs[(c[0], t)]) for t in args.threads}
                        for c in configs}
        print(f"best runs/s, N = {n:,}")
        print(f"{'mode':<12}" + "".join(f"{t:>2} thread{'s' if t > 1 else ' '}  "
                                        for t in args.threads))
        for name, _, _ in configs:
            print(f"{name:<12}" + "".join(
                f"{rows[str(n)][name][f'{t}_threads']['best_runs_per_s']:>10.1f}  "
                for t in args.threads))
    return rows


def alternate(exes: dict[int, Path], timing_rows: dict, args: argparse.Namespace) -> dict:
    """The fastest C lane count on 2 threads alternated with quadtrack's lane batch."""
    n = args.n[0]
    rows = timing_rows[str(n)]
    lane_rows = {k: v for k, v in rows.items() if k.startswith("lanes")}
    best = max(lane_rows, key=lambda k: lane_rows[k].get("2_threads", {}).get(
        "best_runs_per_s", 0.0))
    k = int(best.split("=")[1])
    print(f"\nalternating C {best} (2 threads) with quadtrack's lane batch, N = {n:,}")
    rounds = []
    for i in range(args.qt_rounds):
        c = run_c(exes[k], "lanes", str(n), "2")["runs_per_s"]
        q = quadtrack_batch(n, 2)
        if "error" in q:
            print("quadtrack batch failed:", q["error"])
            return {"error": q["error"], "rounds": rounds}
        rounds.append({"c_runs_per_s": c, "quadtrack_runs_per_s": q["runs_per_s"],
                       "ratio": q["runs_per_s"] / c, "quadtrack_status": q["status_counts"]})
        print(f"  round {i + 1}: C {c:7.1f}  quadtrack {q['runs_per_s']:7.1f}  "
              f"ratio {q['runs_per_s'] / c:.3f}", flush=True)
    if args.large_n:
        c = run_c(exes[k], "lanes", str(args.large_n), "2")["runs_per_s"]
        q = quadtrack_batch(args.large_n, 2)
        large = {"n": args.large_n, "c_runs_per_s": c,
                 "quadtrack_runs_per_s": q.get("runs_per_s"), "error": q.get("error")}
        if "error" not in q:
            large["ratio"] = q["runs_per_s"] / c
            print(f"  N = {args.large_n:,}: C {c:7.1f}  quadtrack {q['runs_per_s']:7.1f}  "
                  f"ratio {large['ratio']:.3f}", flush=True)
    c_best = max(r["c_runs_per_s"] for r in rounds)
    q_best = max(r["quadtrack_runs_per_s"] for r in rounds)
    out = {"n": n, "threads": 2, "c_mode": best, "rounds": rounds,
           "ratio_median": statistics.median(r["ratio"] for r in rounds),
           "ratio_best_vs_best": q_best / c_best, "c_best": c_best, "quadtrack_best": q_best,
           "target": 0.8}
    if args.large_n:
        out["large"] = large
    print(f"quadtrack / C: median of rounds {out['ratio_median']:.3f}, best against best "
          f"{out['ratio_best_vs_best']:.3f} (issue 14's target: >= 0.8)")
    return out


if __name__ == "__main__":
    sys.exit(main())
