"""What each real-world model adds to the paper run's time (best of N, one process, rows
taken in turn).

    .venv/bin/python benchmarks/model_costs.py            # 15 repeats per row
    .venv/bin/python benchmarks/model_costs.py 40

Rows: the ideal paper experiment (40 s, RK4 at 1 kHz, law at every stage), then each
model alone (30 ms motor lags; typical drag; 3 m/s wind with moderate Dryden turbulence;
motion-capture sensors), every model at once (the "every model on" row of
run_benchmarks.py), and the sensor path taken apart: sensors on with no error at all, a
constant bias, position noise of σ = 1e-3, 1e-12 and 1e-300 m (the last changes no
measured value: what it costs is drawing the noise, not its effect on the flight).
"""

from __future__ import annotations

import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from quadtrack.config import load_scenario
from quadtrack.engines import run_rk4
from quadtrack.model.aerodynamics import AeroParams
from quadtrack.model.motors import MotorModel
from quadtrack.model.sensors import SensorModel
from quadtrack.model.wind import DrydenParams, WindModel


def rows() -> dict:
    ideal = load_scenario("paper")
    models = {"motors": dict(motors=MotorModel(0.03)), "drag": dict(aero=AeroParams.typical()),
              "wind + Dryden": dict(wind=WindModel(constant=(3.0, 0.0, 0.0),
                                                   dryden=DrydenParams.moderate(10.0))),
              "sensors (motion capture)": dict(sensors=SensorModel.motion_capture())}
    out = {"ideal": ideal}
    out.update({k: ideal.with_(**v) for k, v in models.items()})
    out["every model on"] = ideal.with_(**{k: v for d in models.values() for k, v in d.items()})
    zero = dict(position_noise=0.0, velocity_noise=0.0, attitude_noise=0.0, rate_noise=0.0)
    out["sensors, no error"] = ideal.with_(sensors=SensorModel(**zero))
    out["sensors, bias only"] = ideal.with_(sensors=SensorModel(position_bias=(1e-3,) * 3))
    for sd in (1e-3, 1e-12, 1e-300):
        out[f"sensors, position σ = {sd:g} m"] = ideal.with_(sensors=SensorModel(
            position_noise=sd))
    return out


def main() -> int:
    repeats = int(sys.argv[1]) if len(sys.argv) > 1 else 15
    scen = rows()
    for s in scen.values():
        run_rk4(s)
    names = list(scen)
    times: dict[str, list[float]] = {k: [] for k in names}
    # round robin, the order rotated each repeat: every row sees the same spells of a
    # noisy host (rows timed one after the other gave ratios that followed its drift)
    for r in range(repeats):
        for name in names[r % len(names):] + names[:r % len(names)]:
            t0 = time.perf_counter()
            run_rk4(scen[name])
            times[name].append(time.perf_counter() - t0)
    best0, med0 = min(times["ideal"]), statistics.median(times["ideal"])
    for name in names:
        best, med = min(times[name]), statistics.median(times[name])
        print(f"{name:34s} {1e3 * best:6.2f} ms  ({best / best0:.2f}× ideal; median "
              f"{1e3 * med:6.2f} ms, {med / med0:.2f}×)", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
