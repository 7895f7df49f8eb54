"""Write (or check) ``src/quadtrack/compile_plans.json``: which callees each kernel compiles.

    .venv/bin/python scripts/gen_compile_plans.py           # rewrite the file
    .venv/bin/python scripts/gen_compile_plans.py --check   # exit 1 if it is out of date

Each scenario below is run once in a fresh process with an empty numba cache and the
helper off; every top-level compile of a quadtrack kernel is recorded with its direct
quadtrack callees, their signatures and compile times (:func:`quadtrack._prefetch.recording`).
The check compares the kernels and callees (names and signatures), not the times.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PLAN = ROOT / "src" / "quadtrack" / "compile_plans.json"
#: What is planned: the first run of the paper's experiment (``quadtrack reproduce``; its
#: time loop is also that of rigid, circle_rigid and rigid_all and of their scalar batches)
#: and of Dryden turbulence, and the paper's lane batch ("name@lanes": a batch of it on the
#: lane engine).
SCENARIOS = ("paper", "gusts_dryden", "paper@lanes")

_CODE = r"""
import json, sys
import quadtrack as qt
from quadtrack import _prefetch
from quadtrack.engines import run_batch, run_rk4
name, _, engine = sys.argv[1].partition("@")
s = qt.load_scenario(name)
with _prefetch.recording() as plans:
    if engine:
        run_batch([s, s], engine=engine)
    else:
        run_rk4(s)
print(json.dumps(plans))
"""


def record(scenario: str) -> dict:
    """The plans of one scenario's first run, recorded in a fresh process."""
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, QUADTRACK_NUMBA_CACHE=cache, QUADTRACK_PREFETCH="0",
                   PYTHONPATH=str(ROOT / "src"))
        out = subprocess.run([sys.executable, "-c", _CODE, scenario], env=env, check=True,
                             capture_output=True, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def build() -> dict:
    import numba

    plans: dict = {}
    for name in SCENARIOS:
        plans.update(record(name))
    return {"numba": numba.__version__, "scenarios": list(SCENARIOS), "plans": plans}


def _shape(data: dict) -> dict:
    return {k: [(c["func"], c["sig"]) for c in v] for k, v in data["plans"].items()}


def main(argv: list[str]) -> int:
    data = build()
    if "--check" in argv:
        old = json.loads(PLAN.read_text())
        if old.get("numba") != data["numba"] or _shape(old) != _shape(data):
            print(f"{PLAN.relative_to(ROOT)} is out of date: run "
                  "scripts/gen_compile_plans.py", file=sys.stderr)
            return 1
        print(f"{PLAN.relative_to(ROOT)} is up to date ({len(data['plans'])} kernels)")
        return 0
    PLAN.write_text(json.dumps(data, indent=1) + "\n")
    print(f"wrote {PLAN.relative_to(ROOT)} ({len(data['plans'])} kernels)")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
