"""The lane stage's vectorised loop under a static pipeline model: is it bound by the
machine's resources or by its own latency? (benchmarks/README.md, "What stands between the
lanes and 800 runs/s").

    .venv/bin/python benchmarks/stage_mca.py [--kind paper] [--avx2] [--llvm-option OPT]
    .venv/bin/python benchmarks/stage_mca.py --save loop.txt   # also the loop and llvm-mca's report

The VM has no hardware counters, so what binds the stage cannot be read from the core.
LLVM's machine-code analyser ``llvm-mca`` simulates a core's out-of-order pipeline on a
block of instructions: this script compiles a lane batch of ``--kind`` (as ab_batches.py
builds it) into a private, empty numba cache, takes the assembly of ``lane_stage`` (the
pass flown first), cuts out its vectorised loop over the lanes (the largest block between a
label and the last jump back to it; the loop's few branches dropped: a straight-line
approximation) and runs llvm-mca on it for 1, 2 and 100 iterations. Printed: the loop's
instruction count, the resource bound of an iteration (``Block RThroughput``: the busiest
pipe's cycles), the cycles of one iteration alone (its own latency and window) and of an
iteration in steady state, and how much of an iteration the next one hides (1 − steady /
alone: 0 when one iteration must finish before the next can start). Then the same stage is
timed alone on the host (a compiled loop calling it on one group of 32 runs, its state read
from 16 rotating copies so nothing is loop-invariant; the clock from a dependent
multiply-add chain, `fma_peak.py`), in cycles per iteration (8 lanes for AVX-512, 4 for
AVX2), beside the model's.

The newest llvm-mca on the path is used. The default compile is the host's. AVX-512 code
(``zmm`` registers in the loop) is analysed with the ``znver5`` model where that llvm-mca
has one (LLVM 19 and later, e.g. Debian's ``llvm-19``: in LLVM 19 it is Zen 4's
scheduling, one 512-bit multiply-add a cycle where Zen 5 has two), else with the Ice Lake
server model (LLVM 14, this image's own). AVX2 code (a Zen 3 host) is analysed with the
Zen 3 model. ``--avx2`` recompiles for Zen 3 (AVX2, ``NUMBA_CPU_NAME=znver3``) on any host
and uses the Zen 3 model. All are proxies for this core; what they agree on is the shape
of the bound, not its cycles. Needs ``llvm-mca`` or ``llvm-mca-NN`` on the path; exit code
2 without it.
"""

from __future__ import annotations

import argparse
import inspect
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

#: numba's target for ``--avx2``: Zen 3's name and its features without AVX-512 (numba
#: otherwise adds the host's features to a named CPU).
ZEN3 = {"NUMBA_CPU_NAME": "znver3",
        "NUMBA_CPU_FEATURES": "+avx2,+fma,+avx,+sse4.2,+sse4.1,+ssse3,+popcnt,+bmi,+bmi2,"
                              "+f16c,+lzcnt,+movbe,-avx512f"}


def _mca() -> str | None:
    """The newest ``llvm-mca`` on the path (``llvm-mca-NN`` or plain)."""
    for v in range(30, 9, -1):
        if (tool := shutil.which(f"llvm-mca-{v}")) is not None:
            return tool
    return shutil.which("llvm-mca")


def _zmm_model(tool: str) -> str:
    """The model for the host's AVX-512 code: ``znver5`` where this llvm-mca has it (LLVM
    19 and later; LLVM 19 gives it Zen 4's scheduling), else Ice Lake server's."""
    cpus = subprocess.run([tool, "-mcpu=help"], capture_output=True, text=True)
    return "znver5" if "znver5" in cpus.stdout + cpus.stderr else "icelake-server"


def loop_body(asm: str) -> list[str]:
    """The instructions of the largest loop of one function's assembly ``asm``: from a
    label to the last jump back to it, without directives, labels and jumps."""
    lines = asm.splitlines()
    label_at = {m.group(1): i for i, s in enumerate(lines)
                if (m := re.match(r"^(\.LBB\d+_\d+):", s))}
    best: tuple[int, int, int] = (0, 0, 0)
    for i, s in enumerate(lines):
        m = re.match(r"^\s+j[a-z]+\s+(\.LBB\d+_\d+)", s)
        if m and m.group(1) in label_at and label_at[m.group(1)] < i:
            a = label_at[m.group(1)]
            vec = sum(1 for t in lines[a:i] if "mm" in t)
            best = max(best, (vec, a, i))
    _, a, b = best
    out = []
    for s in lines[a:b + 1]:
        t = s.strip()
        if not t or t.startswith((".", "#")) or t.endswith(":") or re.match(r"j[a-z]+\s", t):
            continue
        out.append(t)
    return out


def stage_timer(kind: str, scenario: str):
    """A function ``reps -> ns a lane and evaluation`` (best of five) of ``lane_stage`` alone
    on one group of 32 runs of ``kind``: its state read from 16 rotating copies (with one
    fixed copy LLVM hoists work out of the loop), the driving loop compiled afresh (numba
    would key a cached copy by this file alone and keep the first stage it embedded)."""
    import numpy as np
    from ab_batches import _runs
    from fma_peak import _best

    from quadtrack.engines import controller_law
    from quadtrack.engines import lanes as ln
    from quadtrack.engines.batch import pack
    from quadtrack.engines.lane_jit import lane_kernel
    from quadtrack.layout import NNZ
    from quadtrack.references import reference_eval_call

    runs = _runs("quadtrack", scenario, kind, 32)
    arrs = pack(runs)
    flown = ln.lane_flown(arrs)
    args, _, _ = ln._kernel_args(arrs, controller_law(runs[0].controller), flown)
    k = dict(zip(inspect.signature(ln.lanes_kernel.py_func).parameters, args, strict=True))
    X, lanes = k["X"], k["lanes"]
    L = lanes.n
    n = X.shape[1] // L
    ref = np.zeros((4, 5))
    reference_eval_call(int(k["ref_kind"][0]), k["RP"][0], 0.5, ref)

    @lane_kernel(cache=False)
    def drive(reps, XB, KB, U, W, A, XM, NZ, ref, Pl, Cl, O, pm, rows, law, flown, lanes,
              kind, active):
        for r in range(reps):
            b = r % XB.shape[0]
            ln.lane_stage(0.5, XB[b], KB[b], U, W, A, XM, NZ, False, ref, Pl, Cl, O, pm,
                          rows, law, flown, lanes, kind, active)

    XB, KB = np.tile(X[0], (16, 1)), np.zeros((16, n * L))
    U, W, A = np.zeros(4 * L), np.zeros(4 * L), np.zeros(4 * L)
    a = (XB, KB, U, W, A, np.zeros(n * L), np.zeros(NNZ * L), ref, k["Pl"][0].copy(),
         k["Cl"][0].copy(), k["O"], int(k["plant_model"][0]), k["rows"], k["law"], flown,
         lanes, k["kind"], np.ones(L))

    def timed(reps: int) -> float:
        return _best(drive, reps, *a) / (reps * L) * 1e9
    return timed


def _time_stage(kind: str, scenario: str, reps: int = 100_000) -> tuple[float, float]:
    """(ns a lane and evaluation, GHz) of ``lane_stage`` alone (:func:`stage_timer`) and the
    clock measured just after."""
    from fma_peak import clock_ghz

    ns = stage_timer(kind, scenario)(reps)
    return ns, clock_ghz()


def _run_mca(tool: str, cpu: str, body: Path, iterations: int) -> tuple[dict[str, float], str]:
    """llvm-mca's total cycles and block throughput for ``iterations``, and its report."""
    text = subprocess.run([tool, f"-mcpu={cpu}", f"-iterations={iterations}", str(body)],
                          capture_output=True, text=True)
    if text.returncode != 0:
        raise RuntimeError(text.stderr.strip().splitlines()[0] if text.stderr else "llvm-mca")
    out = {}
    for key in ("Total Cycles", "Block RThroughput"):
        m = re.search(rf"{key}:\s+([\d.]+)", text.stdout)
        out[key] = float(m.group(1)) if m else float("nan")
    return out, text.stdout


def _inner(args: argparse.Namespace) -> int:
    import llvmlite.binding as llb

    for opt in args.llvm_option:  # before anything is compiled
        llb.set_option("", opt)
    from ab_batches import _runs

    from quadtrack.engines import run_batch
    from quadtrack.engines.lanes import lane_stage

    run_batch(_runs("quadtrack", args.scenario, args.kind, 40), engine="lanes")
    sigs = list(lane_stage.signatures)
    # the pass flown first: the unsaturated one where the kernel has it (StagePass(1))
    sig = next((s for s in sigs if str(s[-1]) == "StagePass(1)"), sigs[-1])
    asm = lane_stage.inspect_asm(sig)
    start = re.search(r"^_ZN9quadtrack\S*lane_stage\S*:", asm, re.M)
    func = asm[start.start():]
    end = re.search(r"^_ZN7cpython|^cfunc\.", func, re.M)
    body = loop_body(func[:end.start()] if end else func)
    tool = _mca()
    wide = any("zmm" in line for line in body)  # the host's own code may be AVX2 (Zen 3)
    cpu = _zmm_model(tool) if wide else "znver3"
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "loop.s"
        path.write_text("\n".join(body) + "\n")
        (one, _), (two, _), (many, report) = (_run_mca(tool, cpu, path, n)
                                               for n in (1, 2, 100))
        if args.save:  # the loop, and the report with its pressure per resource
            Path(args.save).write_text(path.read_text() + "\n# llvm-mca\n" + report)
    width = "zmm (AVX-512)" if wide else "ymm (AVX2)"
    steady = many["Total Cycles"] / 100
    extra = f", LLVM options {' '.join(args.llvm_option)}" if args.llvm_option else ""
    print(f"lane_stage of {args.kind} ({sig[-1]}), {width}, llvm-mca -mcpu={cpu}{extra}:")
    print(f"  loop body: {len(body)} instructions an iteration")
    print(f"  resource bound: {one['Block RThroughput']:.0f} cycles an iteration")
    print(f"  one iteration alone: {one['Total Cycles']:.0f} cycles; two: "
          f"{two['Total Cycles']:.0f}; steady state: {steady:.0f} an iteration")
    print(f"  steady state / resource bound: {steady / one['Block RThroughput']:.2f}; "
          f"of an iteration the next one hides: {1 - steady / one['Total Cycles']:.0%}")
    if not args.avx2:  # the host's own code: time it
        per = 8 if wide else 4
        ns, ghz = _time_stage(args.kind, args.scenario)
        print(f"measured on this host, the stage alone: {ns:.2f} ns a lane and evaluation "
              f"at {ghz:.2f} GHz = {ns * ghz:.1f} cycles a lane, {ns * ghz * per:.0f} per "
              f"{per} lanes (an iteration)")
    return 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--kind", default="paper", help="as ab_batches.py (default paper)")
    ap.add_argument("--scenario", default="paper")
    ap.add_argument("--avx2", action="store_true",
                    help="compile for Zen 3 (AVX2) and analyse with the Zen 3 model")
    ap.add_argument("--llvm-option", action="append", default=[], metavar="OPT",
                    help="an LLVM command-line option for this compile (repeatable), e.g. "
                    "-force-vector-interleave=2")
    ap.add_argument("--save", metavar="FILE",
                    help="write the loop's instructions and llvm-mca's full report to FILE")
    ap.add_argument("--inner", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if _mca() is None:
        print("stage_mca: `llvm-mca` is not installed", file=sys.stderr)
        return 2
    if args.inner:
        return _inner(args)
    with tempfile.TemporaryDirectory() as cache:  # a private, empty cache: code to inspect
        env = dict(os.environ, QUADTRACK_NUMBA_CACHE=cache, NUMBA_CACHE_DIR=cache)
        if args.avx2:
            env.update(ZEN3)
        return subprocess.run([sys.executable, __file__, *sys.argv[1:], "--inner"],
                              env=env).returncode


if __name__ == "__main__":
    raise SystemExit(main())
