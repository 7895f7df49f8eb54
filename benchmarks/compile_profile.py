"""Where a cold first run spends its compile time, function by function.

    .venv/bin/python benchmarks/compile_profile.py                 # the paper's experiment
    .venv/bin/python benchmarks/compile_profile.py circle_robust   # any scenario

Runs the scenario once in a fresh subprocess with an empty numba cache directory and
records numba's own compile events ("numba:compile", one per function and signature that
is compiled, nested as the calls are): prints the total and, per function, the time spent
compiling it alone (self) and with the functions it made numba compile (incl.).
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

_CODE = r"""
import sys, time
from numba.core import event
t0 = time.perf_counter()
import quadtrack as qt
from quadtrack.engines import run_rk4
t_import = time.perf_counter() - t0
s = qt.load_scenario(sys.argv[1])
stack, rows = [], []
class Profile(event.Listener):
    def on_start(self, ev):
        f = ev.data["dispatcher"].py_func
        stack.append((f.__module__ + "." + f.__qualname__, time.perf_counter(), [0.0]))
    def on_end(self, ev):
        name, t, child = stack.pop()
        dt = time.perf_counter() - t
        rows.append((dt - child[0], dt, name))
        if stack:
            stack[-1][2][0] += dt
t1 = time.perf_counter()
with event.install_listener("numba:compile", Profile()):
    run_rk4(s)
first = time.perf_counter() - t1
t2 = time.perf_counter(); run_rk4(s); again = time.perf_counter() - t2
print(f"import {t_import:.1f} s; first run {first:.1f} s ({len(rows)} functions compiled); "
      f"the same run again {1e3 * again:.0f} ms")
print(f"{'self s':>7} {'incl. s':>8}  function")
for self_t, tot, name in sorted(rows, reverse=True)[:20]:
    print(f"{self_t:7.2f} {tot:8.2f}  {name}")
"""


def main() -> int:
    scenario = sys.argv[1] if len(sys.argv) > 1 else "paper"
    with tempfile.TemporaryDirectory(prefix="qt-cold-") as d:
        env = {**os.environ, "QUADTRACK_NUMBA_CACHE": d}
        env.pop("NUMBA_CACHE_DIR", None)
        env["PYTHONPATH"] = str(ROOT / "src") + os.pathsep + env.get("PYTHONPATH", "")
        return subprocess.run([sys.executable, "-c", _CODE, scenario], env=env,
                              check=False).returncode


if __name__ == "__main__":
    sys.exit(main())
