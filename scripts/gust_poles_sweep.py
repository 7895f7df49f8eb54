"""Sweep the poles of ``GUST_POLES`` against moderate Dryden turbulence alone and with every
mismatch at once (docs/disturbance-rejection.md §5): which pole sets of the paper's law keep
the circle's last-10-s error below 5 cm in both, on every corner of the mismatch?

Each pole set: the observer's pole (``--order`` times), the planar, estimator and altitude
poles of ``GUST_POLES`` scaled; each case over ``--seeds`` seeds, the worst shown in metres
(``stop`` for a run that did not settle or stopped, the metric of
``scripts/rejection_numbers.py``). "All at once" is ±20 % mass, ±30 % inertia (the four
corners, mass sign first), 30 ms motor lag, 10 ms delay and the turbulence. Two processes.

    python scripts/gust_poles_sweep.py                    # around GUST_POLES (about 2 min)
    python scripts/gust_poles_sweep.py --order 3 --observer -10 --planar 1 --estimator 1
    python scripts/gust_poles_sweep.py --margins          # GUST_POLES beyond the goal's case

``--margins`` flies ``PaperController.gusts()`` (τ̂_m = 30 ms) through the goal's case with one
thing changed at a time (the motors' true lag, the delay, the mass error) and prints the
worst of the four corners over the seeds.
"""

from __future__ import annotations

import argparse
import itertools
import math
import sys
from multiprocessing import Pool
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from rejection_numbers import CIRCLE, dryden, everything, mismatched

import quadtrack as qt
from quadtrack.controllers.paper import GUST_POLES
from quadtrack.model.motors import MotorModel
from quadtrack.model.sensors import SensorModel


def corners(dm: float, dj: float = 0.3) -> tuple[tuple[float, float], ...]:
    """The mismatch corners (mass factor, inertia factor) for mass ± dm, inertia ± dj, in
    the order ++, −−, +−, −+."""
    return ((1 + dm, 1 + dj), (1 - dm, 1 - dj), (1 + dm, 1 - dj), (1 - dm, 1 + dj))


#: the goal's corners: mass ±20 %, inertia ±30 %
CORNERS = corners(0.2)


def error(sc: qt.Scenario) -> float:
    """The worst axis's last-10-s error [m]; inf for a run that is not settled."""
    m = qt.metrics(qt.simulate(sc))
    e = max(m["errors"][a]["last_10s_max"] for a in "xyz")
    return e if m["outcome"] == "settled" and math.isfinite(e) else math.inf


def controller(observer: float, planar: float, estimator: float, altitude: float = 1.0,
               order: int = 2, thrust_lag: bool = True) -> qt.PaperController:
    """``GUST_POLES`` with the observer of ``order`` at ``observer`` (a multiple pole) and the
    planar, estimator and altitude poles scaled by ``planar``, ``estimator``, ``altitude``;
    the law models the motors' lag (``thrust_lag``, τ̂_m = 30 ms) unless told not to."""
    g = {k: tuple(s * p for p in GUST_POLES[k]) for k, s in
         (("altitude_integral", altitude), ("planar_integral", planar),
          ("estimator", estimator))}
    g["planar_observer"] = (observer,) * order
    return qt.PaperController(gains=qt.PaperGains.from_poles(**g),
                              options=qt.PaperOptions.robust(observer_order=order,
                                                             thrust_lag=thrust_lag))


def cell(values: list[float]) -> str:
    worst = max(values)
    return "stop" if not math.isfinite(worst) else f"{worst:.3f}"


def _row(job: tuple[tuple[float, float, float, float], int, int, bool]) -> str:
    (obs, pl, est, alt), order, seeds, lag = job
    base = CIRCLE.with_(controller=controller(obs, pl, est, alt, order, lag))
    cases = [[dryden(k) for k in range(seeds)]]
    cases += [[everything(a, b, k) for k in range(seeds)] for a, b in CORNERS]
    cells = [cell([error(f(base)) for f in fs]) for fs in cases]
    return f"| {obs:g} | {pl:g} | {est:g} | {alt:g} | " + " | ".join(cells) + " |"


#: --margins: (label, motor time constant [s] or None for ideal motors, delay [ms], mass ±)
MARGINS = (("the goal's case", 0.03, 10, 0.2), ("ideal motors", None, 10, 0.2),
           ("motor lag 15 ms", 0.015, 10, 0.2), ("motor lag 45 ms", 0.045, 10, 0.2),
           ("motor lag 60 ms", 0.06, 10, 0.2), ("delay 20 ms", 0.03, 20, 0.2),
           ("delay 30 ms", 0.03, 30, 0.2), ("mass ±30 %", 0.03, 10, 0.3))


def _margin(job: tuple[tuple, int]) -> str:
    (label, tau, delay_ms, dm), seeds = job
    worst = []
    for a, b in corners(dm):
        runs = []
        for k in range(seeds):
            sc = dryden(k)(mismatched(CIRCLE.with_(controller=qt.PaperController.gusts()), a,
                                      b)).with_(control="zoh", control_rate=1000.0,
                                                sensors=SensorModel(delay_periods=delay_ms))
            runs.append(error(sc.with_(motors=None if tau is None else MotorModel(tau))))
        worst.append(cell(runs))
    return f"| {label} | " + " | ".join(worst) + " |"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--order", type=int, default=2, choices=(1, 2, 3))
    ap.add_argument("--observer", type=float, nargs="+", default=[-6.0, -8.0, -10.0])
    ap.add_argument("--planar", type=float, nargs="+", default=[0.9, 1.0, 1.1])
    ap.add_argument("--estimator", type=float, nargs="+", default=[0.8, 1.0, 1.2])
    ap.add_argument("--altitude", type=float, nargs="+", default=[0.75, 1.0, 1.25])
    ap.add_argument("--seeds", type=int, default=6)
    ap.add_argument("--no-thrust-lag", action="store_true",
                    help="the law takes its command for the thrust flown (no R10)")
    ap.add_argument("--margins", action="store_true",
                    help="PaperController.gusts() beyond the goal's case (see above)")
    args = ap.parse_args(argv)
    if args.margins:
        print("| case (corners ++, −−, +−, −+) | ++ | −− | +− | −+ |\n|---|---|---|---|---|")
        with Pool(2) as pool:
            for row in pool.imap(_margin, [(m, args.seeds) for m in MARGINS]):
                print(row, flush=True)
        return 0
    corners = " | ".join(f"all at once {'+' if a > 1 else '−'}{'+' if b > 1 else '−'}"
                         for a, b in CORNERS)
    print(f"| observer (order {args.order}) | planar × | estimator × | altitude × | Dryden | "
          f"{corners} |")
    print("|---" * 9 + "|")
    grid = itertools.product(args.observer, args.planar, args.estimator, args.altitude)
    with Pool(2) as pool:
        jobs = [(g, args.order, args.seeds, not args.no_thrust_lag) for g in grid]
        for row in pool.imap(_row, jobs):
            print(row, flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
