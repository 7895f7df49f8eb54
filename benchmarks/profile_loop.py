"""Where the compiled time loop spends its time: sampled with ``perf``, attributed to the
loop's machine instructions.

    .venv/bin/python benchmarks/profile_loop.py                       # the ideal paper run
    .venv/bin/python benchmarks/profile_loop.py --kind sensors --top 40
    .venv/bin/python benchmarks/profile_loop.py --scenario rigid --runs 300

The scalar engine inlines the whole closed loop into one compiled function
(``fixed_step.rk4_loop``), so a profiler sees one symbol without names. This script compiles
the run into a private, empty numba cache (cached code cannot be inspected), writes the
address of every compiled function of the loop's library, dumps the loop's machine code,
then samples its own process with ``perf record -e cpu-clock`` (a software clock: this VM
has no hardware counters) while it flies ``--runs`` runs. It prints the time per run in
each compiled function and libm routine (a function that appears here is *called*, not
inlined), then the hottest instructions of the loop with the one before each (a sample
lands just after a slow instruction), disassembled by ``objdump``. Found this way
(891ecc6): the paper law called with ≈ 55 arguments a stage, an allocation fast path out of
line, zeroing loops compiled to AVX-512 scatters, square roots nobody read. Needs Linux
``perf``, ``objdump`` and ``nm``; exit code 2 if they are missing.
"""

from __future__ import annotations

import argparse
import collections
import ctypes
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))


def _short(name: str) -> str:
    """A numba-mangled name without its ABI tags and argument types."""
    return re.sub(r"B\d+v\d+B.*", "", name)


def _sizes(cres) -> dict[str, int]:
    """Bytes of machine code of each function in the compiled loop's library, from the
    symbol table of its object code (``nm -S``); empty if that cannot be read."""
    try:
        obj = cres.library._get_compiled_object()
    except Exception:  # object code not kept (a numba version without it)
        return {}
    with tempfile.NamedTemporaryFile(suffix=".o") as f:
        f.write(obj)
        f.flush()
        text = subprocess.run(["nm", "-S", "--defined-only", f.name], capture_output=True,
                              text=True).stdout
    out = {}
    for line in text.splitlines():
        p = line.split(maxsplit=3)
        if len(p) == 4 and p[2] in "TtWw":  # linked functions are weak (linkonce_odr)
            out[p[3]] = int(p[1], 16)
    return out


def _functions(cres) -> list[tuple[int, str, int]]:
    """(address, name, code size or 0 if unknown) of every function defined in the compiled
    loop's library."""
    sizes = _sizes(cres)
    out = []
    for f in cres.library._final_module.functions:
        if f.is_declaration:
            continue
        try:
            out.append((cres.library.get_pointer_to_function(f.name), _short(f.name),
                        sizes.get(f.name, 0)))
        except Exception:  # a symbol without code
            continue
    return sorted(a for a in out if a[0])


def _mapped_end(addr: int) -> int:
    """The end of the readable memory from ``addr`` on (/proc/self/maps, adjacent mappings
    merged; at most 400 kB): how far a function's code may be read when the next compiled
    function lies in another mapping (reading beyond it is a segfault)."""
    maps = []
    for line in Path("/proc/self/maps").read_text().splitlines():
        f = line.split()
        lo, hi = (int(v, 16) for v in f[0].split("-"))
        maps.append((lo, hi, f[1].startswith("r")))
    end = None
    for lo, hi, readable in sorted(maps):
        if end is None and lo <= addr < hi and readable:
            end = hi
        elif end is not None and lo == end and readable:
            end = hi
    return min(end, addr + 400_000) if end is not None else addr


def _disassemble(code: bytes) -> list[tuple[int, str]]:
    with tempfile.NamedTemporaryFile(suffix=".bin") as f:
        f.write(code)
        f.flush()
        text = subprocess.run(["objdump", "-D", "-b", "binary", "-mi386:x86-64", f.name],
                              capture_output=True, text=True, check=True).stdout
    ins = []
    for line in text.splitlines():
        m = re.match(r"\s+([0-9a-f]+):\s+(?:[0-9a-f]{2} )+\s*(.*)", line)
        if m:
            ins.append((int(m.group(1), 16), m.group(2).strip()))
    return ins


def _dump(path: Path, ins: list[tuple[int, str]]) -> None:
    """The disassembly to ``path``, then its instruction counts by mnemonic and register
    width (xmm/ymm/zmm), most common first: where the code is scalar, packed, or calls."""
    counts: collections.Counter = collections.Counter()
    for _, t in ins:
        p = t.split()
        if not p:
            continue
        width = next((w for w in ("zmm", "ymm", "xmm") if w in t), "")
        counts[f"{p[0]} {width}".strip()] += 1
    with path.open("w") as f:
        for off, t in ins:
            f.write(f"{off:6x} {t}\n")
        f.write("\n# instruction counts\n")
        for k, n in counts.most_common():
            f.write(f"{n:6d} {k}\n")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenario", default="paper")
    ap.add_argument("--kind", default="paper", help="as ab_batches.py: paper, models, "
                    "sensors, geometric, pid")
    ap.add_argument("--runs", type=int, default=150, help="runs sampled")
    ap.add_argument("--top", type=int, default=25, help="hottest instructions shown")
    ap.add_argument("--function", default=None, help="regular expression: the compiled "
                    "function whose instructions are shown (default: the loop)")
    ap.add_argument("--lanes", type=int, default=0, metavar="N",
                    help="profile the lane engine on batches of N runs (as ab_batches.py "
                    "builds them) instead of run_rk4")
    ap.add_argument("--dump", default=None, metavar="FILE",
                    help="also write the profiled function's disassembly to FILE, with a "
                    "count of its vector and scalar floating-point instructions")
    args = ap.parse_args()
    for tool in ("perf", "objdump", "nm"):
        if shutil.which(tool) is None:
            print(f"profile_loop: `{tool}` is not installed", file=sys.stderr)
            return 2
    if "QUADTRACK_PROFILE_CACHE" not in os.environ:  # re-run with a private, empty cache
        with tempfile.TemporaryDirectory() as cache:
            env = dict(os.environ, QUADTRACK_PROFILE_CACHE=cache, QUADTRACK_NUMBA_CACHE=cache,
                       NUMBA_CACHE_DIR=cache)
            return subprocess.run([sys.executable, *sys.argv], env=env).returncode
    from ab_batches import _base, _runs  # the same runs as the in-process A/B comparisons

    from quadtrack.engines import run_batch, run_rk4
    from quadtrack.engines.fixed_step import rk4_loop
    from quadtrack.engines.lanes import lanes_kernel

    if args.lanes:
        runs = _runs("quadtrack", args.scenario, args.kind, args.lanes)
        run_batch(runs[:4], engine="lanes")  # compiles

        def fly() -> None:
            run_batch(runs, engine="lanes", chunk=args.lanes)
        kern, args.function = lanes_kernel, args.function or "lanes10lane_stage"
        per_call = args.lanes
    else:
        run = _base("quadtrack", args.scenario, args.kind)
        run_rk4(run)  # compiles

        def fly() -> None:
            run_rk4(run)
        kern, args.function = rk4_loop, args.function or "fixed_step8rk4_loop"
        per_call = 1
    cres = kern.overloads[kern.signatures[-1]]
    funcs = _functions(cres)
    matches = [a for a, name, _ in funcs if re.search(args.function, name)
               and not name.startswith(("_ZN7cpython", "cfunc"))]
    if not matches:
        print(f"profile_loop: no compiled function matches {args.function!r}: "
              f"{sorted({n for _, n, _ in funcs})}", file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory() as tmp:
        data = Path(tmp) / "perf.data"
        perf = subprocess.Popen(["perf", "record", "-q", "-e", "cpu-clock", "-F", "4000",
                                 "-p", str(os.getpid()), "-o", str(data)],
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        time.sleep(1.0)  # perf attaches
        t0 = time.perf_counter()
        calls = max(1, args.runs // per_call)
        for _ in range(calls):
            fly()
        wall = (time.perf_counter() - t0) / (calls * per_call)
        perf.send_signal(2)
        perf.wait()
        ips = subprocess.run(["perf", "script", "-i", str(data), "-F", "ip,sym,dso"],
                             capture_output=True, text=True).stdout.splitlines()
    starts = [a for a, _, _ in funcs]
    size = {a: n for a, _, n in funcs}
    # a function's code ends where its symbol says (else at the next function or mapping)
    ends = {a: a + size[a] if size[a] else min([b for b in starts if b > a] + [_mapped_end(a)])
            for a in matches}
    # of several compiled functions that match (one per signature), the most sampled
    hits = collections.Counter(next((a for a in matches if a <= int(p.split()[0], 16) < ends[a]),
                                    None) for p in ips if p.split())
    hits.pop(None, None)
    loop = hits.most_common(1)[0][0] if hits else matches[0]
    code = ctypes.string_at(loop, ends[loop] - loop)
    per, inloop, total = collections.Counter(), collections.Counter(), 0
    for line in ips:
        p = line.split()
        if not p:
            continue
        total += 1
        ip = int(p[0], 16)
        if loop <= ip < loop + len(code):
            inloop[ip - loop] += 1
        k = next((i for i in range(len(starts) - 1, -1, -1) if starts[i] <= ip), None)
        if "perf-" in line and k is not None:
            per[funcs[k][1]] += 1
        elif "libm" in line:
            per[p[1]] += 1
    ms = wall * 1e3 / max(total, 1)  # ms a run per sample (both threads' samples on lanes)
    print(f"{args.kind} on {args.scenario}: {wall * 1e3:.2f} ms a run, {total} samples")
    for name, n in per.most_common(12):
        print(f"  {n * ms:7.2f} ms/run  {name}")
    ins = _disassemble(code)
    text = dict(ins)
    if args.dump:
        _dump(Path(args.dump), ins)
    order = {off: i for i, (off, _) in enumerate(ins)}
    n_loop = sum(inloop.values())
    print(f"hottest instructions of {args.function} ({n_loop} samples), with the one before:")
    for off, n in inloop.most_common(args.top):
        i = order.get(off)
        prev = ins[i - 1][1] if i else ""
        print(f"  {n / max(n_loop, 1):5.1%} {off:6x} {text.get(off, '?'):40s} <- {prev}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
