"""Batch speed of this checkout against an older commit, both in one process, timed in turn.

    .venv/bin/python benchmarks/ab_batches.py 39a0307                 # the paper's batch
    .venv/bin/python benchmarks/ab_batches.py 39a0307 --kind models --rounds 6
    .venv/bin/python benchmarks/ab_batches.py 39a0307 --kind geometric --scenario rigid
    .venv/bin/python benchmarks/ab_batches.py 39a0307 --kind saturating --scenario circle_rigid
    .venv/bin/python benchmarks/ab_batches.py 59770fe --single --runs 20   # one run at a time

On a shared host whose speed drifts by 2× within minutes, whole processes timed in pairs
spread too widely to show a 20 % change. Here the older commit's ``src/quadtrack`` is
extracted (``git archive``) and imported under another name (``quadtrack_b``: the package
imports itself relatively, and its numba cache is keyed by its own source), the same runs
are built with each package, both kernels are compiled or loaded first, and then the two
``run_batch(runs, engine=...)`` calls alternate, the order swapped each round. Prints runs/s
(median and max of the rounds) and the median of the per-round ratios new / old.
``--single`` times ``run_rk4`` of the scenario itself, ``--runs`` times per round, instead
of a batch (issue 11: "the ideal paper run stays within 5 % of today's time").
``--old-llvm-option OPT`` compiles the older copy under an LLVM option, afresh (``old`` =
HEAD: an option's A/B; the printed ratio is then default / option).

Compare copies alternated in one process, never two processes against each other: on
this VM the same code runs ≈ 14 or ≈ 19–21 ns a lane and stage as the host's load switches,
every few seconds to minutes (benchmarks/README.md, "Two speeds of one code"), which
alternating both copies in short rounds spreads over both.
"""

from __future__ import annotations

import argparse
import importlib
import os
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
KINDS = ("paper", "models", "sensors", "geometric", "pid", "saturating")


def _base(pkg: str, scenario: str, kind: str):
    """The scenario flown with the law and models of ``kind``, built by package ``pkg``."""
    qt = importlib.import_module(pkg)
    shipped = ROOT / "scenarios" / f"{scenario}.toml"  # older commits load files only
    base = importlib.import_module(pkg + ".config").load_scenario(
        shipped if shipped.is_file() else scenario)
    if kind in ("geometric", "pid"):
        base = base.with_(controller=qt.GeometricController() if kind == "geometric"
                          else qt.CascadedPIDController())
    if kind == "saturating":  # rotors at their limit much of the time (hover needs 47.8)
        base = base.with_(vehicle=base.vehicle.replace(omega_max=52.0))
    if kind == "sensors":  # motion-capture sensor errors alone
        sens = importlib.import_module(pkg + ".model.sensors")
        base = base.with_(sensors=sens.SensorModel.motion_capture())
    if kind == "models":  # the "every model on" row of run_benchmarks.py
        mot = importlib.import_module(pkg + ".model.motors")
        aero = importlib.import_module(pkg + ".model.aerodynamics")
        wind = importlib.import_module(pkg + ".model.wind")
        sens = importlib.import_module(pkg + ".model.sensors")
        base = base.with_(motors=mot.MotorModel(0.03), aero=aero.AeroParams.typical(),
                          wind=wind.WindModel(constant=(3.0, 0.0, 0.0),
                                              dryden=wind.DrydenParams.moderate(10.0)),
                          sensors=sens.SensorModel.motion_capture())
    return base


def _runs(pkg: str, scenario: str, kind: str, n: int) -> list:
    """``n`` runs of ``scenario`` with varied initial states, built by package ``pkg``."""
    import numpy as np

    sim = importlib.import_module(pkg + ".simulation")
    base = _base(pkg, scenario, kind)
    rng = np.random.default_rng(1)
    runs = []
    for i in range(n):
        b = base.initial
        s = base.with_(initial=sim.InitialState(
            position=tuple(np.add(b.position, rng.uniform(-2.0, 2.0, 3))),
            euler=tuple(np.add(b.euler, rng.uniform(-0.2, 0.2, 3)))))
        runs.append(s.with_(seed=i) if kind in ("models", "sensors") else s)
    return runs


def _single(eng, run, n: int):
    """``n`` runs of ``run`` one after the other on the compiled RK4 engine."""
    def go() -> None:
        for _ in range(n):
            eng.run_rk4(run)
    return go


def _measure(args: argparse.Namespace) -> int:
    fns = {}
    for pkg in ("quadtrack", "quadtrack_b"):
        if pkg == "quadtrack_b" and args.old_llvm_option:
            # the older copy compiled under these LLVM options (global to the process: set
            # once the newer copy's kernels are ready) into a private, empty cache, which
            # its package reads when it is imported (its numba cache is keyed by source,
            # not by options: a shared directory would hand it default-option code)
            import llvmlite.binding as llb

            os.environ["QUADTRACK_NUMBA_CACHE"] = tempfile.mkdtemp(prefix="ab_llvm_")
            for opt in args.old_llvm_option:
                llb.set_option("", opt)
        eng = importlib.import_module(pkg + ".engines")
        try:
            runs = ([_base(pkg, args.scenario, args.kind)] if args.single
                    else _runs(pkg, args.scenario, args.kind, args.runs))
        except (ImportError, AttributeError) as exc:  # an old commit without that model
            print(f"ab_batches: {pkg} cannot build --kind {args.kind}: {exc}", file=sys.stderr)
            return 2
        if args.single:
            t0 = time.perf_counter()
            eng.run_rk4(runs[0])
            print(f"{pkg}: kernel ready in {time.perf_counter() - t0:.1f} s", file=sys.stderr)
            fns[pkg] = _single(eng, runs[0], args.runs)
            continue
        t0 = time.perf_counter()
        eng.run_batch(runs[:4], engine=args.engine)  # compile or load the kernels
        print(f"{pkg}: kernels ready in {time.perf_counter() - t0:.1f} s", file=sys.stderr)
        fns[pkg] = (lambda e, r: lambda: e.run_batch(r, engine=args.engine, chunk=256))(eng,
                                                                                       runs)
    rate: dict[str, list[float]] = {k: [] for k in fns}
    for r in range(args.rounds):
        for pkg in (("quadtrack", "quadtrack_b") if r % 2 == 0 else ("quadtrack_b", "quadtrack")):
            t0 = time.perf_counter()
            fns[pkg]()
            rate[pkg].append(args.runs / (time.perf_counter() - t0))
    new, old = rate["quadtrack"], rate["quadtrack_b"]
    ratio = statistics.median(a / b for a, b in zip(new, old, strict=True))
    if args.single:
        print(f"{args.kind} ({args.scenario}), one run at a time, {args.runs} per round, "
              f"{args.rounds} rounds: new {1e3 / max(new):.2f} ms best ("
              f"{1e3 / statistics.median(new):.2f} median), {args.old} {1e3 / max(old):.2f} "
              f"ms best ({1e3 / statistics.median(old):.2f} median); time new / old per "
              f"round, median {1 / ratio:.3f}")
        return 0
    print(f"{args.kind} ({args.scenario}, N = {args.runs}, {args.rounds} rounds, "
          f"engine {args.engine}): new {statistics.median(new):.1f} runs/s (max "
          f"{max(new):.1f}), {args.old} {statistics.median(old):.1f} (max {max(old):.1f}); "
          f"new / old per round, median {ratio:.3f}")
    return 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("old", help="the older commit (any git revision)")
    ap.add_argument("--kind", choices=KINDS, default="paper")
    ap.add_argument("--scenario", default="paper", help="scenario name or file (default paper)")
    ap.add_argument("--runs", type=int, default=256)
    ap.add_argument("--rounds", type=int, default=8)
    ap.add_argument("--engine", choices=("lanes", "scalar", "auto"), default="lanes")
    ap.add_argument("--single", action="store_true",
                    help="time run_rk4 of one run (--runs per round) instead of a batch")
    ap.add_argument("--old-llvm-option", action="append", default=[], metavar="OPT",
                    help="compile the older copy with this LLVM option (e.g. "
                         "-misched=ilpmax; repeatable), freshly; with 'old' = HEAD the ratio is "
                         "the default's speed over the option's")
    ap.add_argument("--inner", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.runs < 4 or args.rounds < 2:
        ap.error("--runs must be >= 4 and --rounds >= 2")
    if args.inner:
        return _measure(args)
    with tempfile.TemporaryDirectory() as tmp:
        tar = Path(tmp) / "old.tar"
        with tar.open("wb") as fh:
            done = subprocess.run(["git", "-C", str(ROOT), "archive", args.old, "src/quadtrack"],
                                  stdout=fh, stderr=subprocess.PIPE, text=False)
        if done.returncode != 0:
            ap.error(f"git archive {args.old}: {done.stderr.decode().strip()}")
        with tarfile.open(tar) as tf:
            tf.extractall(tmp, filter="data")
        (Path(tmp) / "src" / "quadtrack").rename(Path(tmp) / "quadtrack_b")
        env = dict(os.environ)
        env["PYTHONPATH"] = os.pathsep.join([str(ROOT / "src"), tmp,
                                             env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
        return subprocess.call([sys.executable, __file__, *(argv or sys.argv[1:]), "--inner"],
                               env=env)


if __name__ == "__main__":
    sys.exit(main())
