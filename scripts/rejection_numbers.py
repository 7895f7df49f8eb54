"""Measure the disturbance-rejection tables of docs/disturbance-rejection.md §4 and write them
between its ``<!-- numbers:KEY -->`` markers (``--check`` only prints).

Every number is ``max over x, y, z of the last-10-s |error|`` [m] of one run of ``qt.simulate``
(the metric of ``qt.metrics``); a run that is not ``settled`` shows its outcome. Random
conditions (Dryden) are run over ``--seeds`` seeds and show the worst.

    python scripts/rejection_numbers.py            # measure and rewrite the doc
    python scripts/rejection_numbers.py --check    # measure and print only
"""

from __future__ import annotations

import argparse
import math
import re
import sys
from collections.abc import Callable
from pathlib import Path

import quadtrack as qt
from quadtrack.model.aerodynamics import AeroParams
from quadtrack.model.motors import MotorModel
from quadtrack.model.sensors import SensorModel
from quadtrack.model.wind import DrydenParams, WindModel

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "disturbance-rejection.md"
EVERY = dict(feedforward=True, gamma_dot=2, yaw="exact", estimator_init="at_rest")
HOVER = qt.Scenario(reference=qt.Hover(position=(0.0, 0.0, -2.0)),
                    initial=qt.InitialState(position=(0.0, 0.0, -2.0)), duration=40.0)
CIRCLE = qt.load_scenario("circle_rigid")

#: faster poles for turbulence (§5): altitude and estimator 2.5×, planar 3× the recommended
#: ones, observer −10: less error in gusts, less margin for a large initial error
FAST_POLES = {"altitude_integral": (-3.75, -4.375, -5.0), "estimator": (-3.75, -4.375, -6.25),
              "planar_integral": (-4.5, -5.25, -6.0, -6.75, -3.0), "planar_observer": -10.0}

#: the rows: label → controller
CONFIGS: dict[str, qt.Controller] = {
    "paper's law, rigid design": qt.PaperController(),
    "every option": qt.PaperController(options=qt.PaperOptions(**EVERY)),
    "every option, estimated z̈1": qt.PaperController(
        options=qt.PaperOptions(**EVERY, zddot="estimated")),
    "recommended (`PaperController.robust()`)": qt.PaperController.robust(),
    "recommended, fast poles (`FAST_POLES`)": qt.PaperController(
        gains=qt.PaperGains.from_poles(**FAST_POLES), options=qt.PaperOptions.robust()),
    "for gusts: order-2 observer, lagged thrust (`PaperController.gusts()`)":
        qt.PaperController.gusts(),
    "geometric": qt.GeometricController(),
    "PID": qt.CascadedPIDController(),
}


def last10(sc: qt.Scenario) -> str:
    """The cell: the worst axis's last-10-s error, and the outcome when it is not settled."""
    res = qt.simulate(sc)
    m = qt.metrics(res)
    e = max(m["errors"][a]["last_10s_max"] for a in "xyz")
    if not math.isfinite(e):  # stopped before the last 10 s
        return f"stopped ({m['outcome']})"
    text = f"{e:.2g}" if e < 0.1 else f"{e:.3g}"
    return text if m["outcome"] == "settled" else f"{text} ({m['outcome']})"


def worst(cells: list[str]) -> str:
    """The worst of several seeds' cells (unsettled ones first)."""
    def key(c: str) -> tuple[bool, float]:
        head = c.split()[0]
        return ("(" in c, math.inf if head == "stopped" else float(head))
    return max(cells, key=key)


def pushed(sc: qt.Scenario, f) -> qt.Scenario:
    return sc.with_(vehicle=sc.vehicle.replace(external_force=f))


def mismatched(sc: qt.Scenario, a: float, b: float) -> qt.Scenario:
    v = sc.vehicle
    return sc.with_(vehicle=v.replace(mass=v.mass * a, Jxx=v.Jxx * b, Jyy=v.Jyy * b,
                                      Jzz=v.Jzz * b))


def lag(sc: qt.Scenario) -> qt.Scenario:
    return sc.with_(motors=MotorModel(0.03))


def delay(sc: qt.Scenario) -> qt.Scenario:
    """10 ms measurement delay: 10 periods of a 1 kHz zero-order hold."""
    return sc.with_(control="zoh", control_rate=1000.0, sensors=SensorModel(delay_periods=10))


def dryden(seed: int) -> Callable[[qt.Scenario], qt.Scenario]:
    def f(sc: qt.Scenario) -> qt.Scenario:
        return sc.with_(aero=AeroParams.typical(), seed=seed, wind=WindModel(
            constant=(3.0, 0.0, 0.0), dryden=DrydenParams.preset("moderate", 5.0)))
    return f


def everything(a: float, b: float, seed: int) -> Callable[[qt.Scenario], qt.Scenario]:
    """Mass × a and inertia × b, the motor lag, the delay and Dryden (seed) at once."""
    def f(sc: qt.Scenario) -> qt.Scenario:
        return dryden(seed)(delay(lag(mismatched(sc, a, b))))
    return f


def table(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def push_table() -> str:
    cases = [("hover, 0.5 N along x", HOVER, (0.5, 0.0, 0.0)),
             ("hover, 0.5 N down", HOVER, (0.0, 0.0, 0.5)),
             ("circle, 0.5 N along x", CIRCLE, (0.5, 0.0, 0.0)),
             ("circle, 0.5 N along x and down", CIRCLE, (0.5, 0.0, 0.5))]
    rows = [[label] + [last10(pushed(sc.with_(controller=c), f)) for _, sc, f in cases]
            for label, c in CONFIGS.items()]
    return table(["controller", *[c[0] for c in cases]], rows)


def mismatch_table(seeds: int) -> str:
    cases: list[tuple[str, list[Callable[[qt.Scenario], qt.Scenario]]]] = [
        ("nominal", [lambda s: s]),
        ("mass −20 %", [lambda s: mismatched(s, 0.8, 1.0)]),
        ("mass +20 %", [lambda s: mismatched(s, 1.2, 1.0)]),
        ("inertia −30 %", [lambda s: mismatched(s, 1.0, 0.7)]),
        ("inertia +30 %", [lambda s: mismatched(s, 1.0, 1.3)]),
        ("motor lag 30 ms", [lag]),
        ("delay 10 ms", [delay]),
        ("Dryden moderate", [dryden(k) for k in range(seeds)]),
        ("all at once, mass and inertia +", [everything(1.2, 1.3, k) for k in range(seeds)]),
        ("all at once, mass and inertia −", [everything(0.8, 0.7, k) for k in range(seeds)]),
        ("all at once, mass +, inertia −", [everything(1.2, 0.7, k) for k in range(seeds)]),
        ("all at once, mass −, inertia +", [everything(0.8, 1.3, k) for k in range(seeds)]),
    ]
    rows = []
    for label, c in CONFIGS.items():
        base = CIRCLE.with_(controller=c)
        rows.append([label] + [worst([last10(f(base)) for f in fs]) for _, fs in cases])
        print(label, rows[-1][1:], file=sys.stderr)
    return table(["controller (circle)", *[c[0] for c in cases]], rows)


def fill(doc: str, key: str, text: str) -> str:
    """Replace what stands between ``<!-- numbers:KEY -->`` and the next marker or heading."""
    pat = re.compile(rf"(<!-- numbers:{key} -->\n)(.*?)(?=\n<!-- numbers:|\n## )", re.S)
    if not pat.search(doc):
        raise SystemExit(f"marker numbers:{key} not found in {DOC}")
    return pat.sub(lambda m: m.group(1) + "\n" + text + "\n", doc, count=1)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="print the tables, do not write")
    ap.add_argument("--seeds", type=int, default=3, help="seeds of the random conditions")
    args = ap.parse_args(argv)
    tables = {"push": "Constant push (last-10-s error [m]):\n\n" + push_table(),
              "mismatch": ("The circle under mismatch, motor lag, delay and turbulence "
                           f"(last-10-s error [m], worst of {args.seeds} seeds where random; "
                           "Dryden = moderate at 5 m in a 3 m/s mean wind with "
                           "`AeroParams.typical()`):\n\n" + mismatch_table(args.seeds))}
    for k, t in tables.items():
        print(f"--- {k}\n{t}\n")
    if not args.check:
        doc = DOC.read_text(encoding="utf-8")
        for k, t in tables.items():
            doc = fill(doc, k, t)
        DOC.write_text(doc, encoding="utf-8")
        print(f"wrote {DOC}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
