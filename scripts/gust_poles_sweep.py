"""Sweep the poles of ``GUST_POLES`` against moderate Dryden turbulence alone and with every
mismatch at once (docs/disturbance-rejection.md §5): is there a pole set of the paper's law
with the observer of order 3 that keeps the circle's last-10-s error below 5 cm in both?

Each pole set: the observer's triple pole, the planar and estimator poles of ``GUST_POLES``
scaled; each case over seeds 0-2, the worst shown in metres (``stop`` for a run that did not
settle or stopped, the metric of ``scripts/rejection_numbers.py``).

    python scripts/gust_poles_sweep.py                       # the grid of the doc
    python scripts/gust_poles_sweep.py --observer -10 --planar 1 --estimator 1
"""

from __future__ import annotations

import argparse
import itertools
import math
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from rejection_numbers import CIRCLE, dryden, everything

import quadtrack as qt
from quadtrack.controllers.paper import GUST_POLES

SEEDS = range(3)


def error(sc: qt.Scenario) -> float:
    """The worst axis's last-10-s error [m]; inf for a run that is not settled."""
    m = qt.metrics(qt.simulate(sc))
    e = max(m["errors"][a]["last_10s_max"] for a in "xyz")
    return e if m["outcome"] == "settled" and math.isfinite(e) else math.inf


def controller(observer: float, planar: float, estimator: float) -> qt.PaperController:
    """``GUST_POLES`` with the observer at ``observer`` (triple) and the planar and estimator
    poles scaled by ``planar`` and ``estimator``."""
    g = dict(GUST_POLES)
    g["planar_observer"] = (observer,) * 3
    g["planar_integral"] = tuple(planar * p for p in GUST_POLES["planar_integral"])
    g["estimator"] = tuple(estimator * p for p in GUST_POLES["estimator"])
    return qt.PaperController(gains=qt.PaperGains.from_poles(**g),
                              options=qt.PaperOptions.robust(observer_order=3))


def cell(values: list[float]) -> str:
    worst = max(values)
    return "stop" if not math.isfinite(worst) else f"{worst:.3f}"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--observer", type=float, nargs="+", default=[-6, -8, -10, -13, -16])
    ap.add_argument("--planar", type=float, nargs="+", default=[0.7, 1.0, 1.3, 1.6])
    ap.add_argument("--estimator", type=float, nargs="+", default=[0.7, 1.0, 1.5])
    args = ap.parse_args(argv)
    print("| observer | planar × | estimator × | Dryden | all at once + | all at once − |")
    print("|---|---|---|---|---|---|")
    for obs, pl, est in itertools.product(args.observer, args.planar, args.estimator):
        base = CIRCLE.with_(controller=controller(obs, pl, est))
        cases = [[dryden(k) for k in SEEDS], [everything(1.2, 1.3, k) for k in SEEDS],
                 [everything(0.8, 0.7, k) for k in SEEDS]]
        cells = [cell([error(f(base)) for f in fs]) for fs in cases]
        print(f"| {obs:g} | {pl:g} | {est:g} | " + " | ".join(cells) + " |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
