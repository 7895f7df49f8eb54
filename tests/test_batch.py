"""Batch engine, engine agreement and the ``quadtrack batch`` command."""

from __future__ import annotations

import argparse
import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest

from quadtrack.analysis import metrics
from quadtrack.cli.batch import register
from quadtrack.config import load_scenario
from quadtrack.engines import run_adaptive, run_batch, run_rk4
from quadtrack.layout import STATUS_OK, STATUS_TILT
from quadtrack.simulation import InitialState
from quadtrack.validation import ConfigError

PAPER = Path(__file__).resolve().parents[1] / "scenarios" / "paper.toml"


@pytest.fixture(scope="module")
def paper():
    return load_scenario(PAPER)


def _state_gap(a, b) -> np.ndarray:
    """Max |a − b| per plant state over the common logged instants."""
    n = min(len(a.t), len(b.t))
    assert np.allclose(a.t[:n], b.t[:n], rtol=0, atol=1e-12)
    return np.abs(a.x[:n, :12] - b.x[:n, :12]).max(axis=0)


def test_rk4_matches_adaptive_on_paper_experiment(paper):
    # measured: position 1.1e-8 m, velocity 6e-9 m/s, angles 1.2e-9 rad, rates 1.4e-8 rad/s
    a, r = run_adaptive(paper), run_rk4(paper)
    assert a.status == r.status == STATUS_OK
    gap = _state_gap(a, r)
    assert gap[:3].max() < 1e-6
    assert gap[3:6].max() < 1e-6
    assert gap[6:9].max() < 1e-7
    assert gap[9:12].max() < 1e-6


def test_rk4_matches_adaptive_zoh_short(paper):
    # 1 kHz zero-order hold, 2 s (the adaptive ZOH engine is one solve_ivp per period)
    s = paper.with_(control="zoh", control_rate=1000.0, duration=2.0)
    gap = _state_gap(run_adaptive(s), run_rk4(s))
    assert gap.max() < 1e-9  # measured over 40 s: 2.5e-11


def test_rk4_matches_adaptive_random_initial_states(paper):
    """Smooth dynamics (reversible rotors): measured position ≤ 3.5e-8 m over 10 s. With the
    default non-reversible rotors these starts clip a rotor at ω = 0 for a while: the kink
    costs RK4 its order there (measured ≤ 1.1e-6 m), still far below any physical scale."""
    rng = np.random.default_rng(7)
    for _ in range(3):
        ini = InitialState(position=tuple(np.array([10.0, 0, 0]) + rng.uniform(-2, 2, 3)),
                           euler=tuple(rng.uniform(-0.2, 0.2, 3)))
        s = paper.with_(initial=ini, duration=10.0)
        for reversible, bound in ((True, 1e-7), (False, 5e-6)):
            ss = s.with_(vehicle=s.vehicle.replace(reversible_rotors=reversible),
                         belief=s.belief.replace(reversible_rotors=reversible))
            a, r = run_adaptive(ss), run_rk4(ss)
            assert a.status == r.status == STATUS_OK
            gap = _state_gap(a, r)
            assert gap[:6].max() < bound
            assert gap[6:].max() < 10 * bound
            assert (r.omega.min() < 0.0) == reversible  # the clip was really active


def _assert_metrics_equal(m_single: dict, m_batch: dict, rel: float = 1e-12) -> None:
    assert m_single["status"] == m_batch["status"]
    assert m_single["t_end"] == pytest.approx(m_batch["t_end"], rel=rel, abs=1e-12)
    for axis, vals in m_single["errors"].items():
        for k, v in vals.items():
            assert m_batch["errors"][axis][k] == pytest.approx(v, rel=rel, abs=1e-300,
                                                               nan_ok=True), (axis, k)
    for k, v in m_single["peaks"].items():
        assert m_batch["peaks"][k] == pytest.approx(v, rel=rel, abs=1e-300), k


def test_batch_of_one_equals_single_run(paper):
    s = paper.with_(duration=10.0)
    b = run_batch([s], keep_series=[0])
    assert len(b) == 1
    _assert_metrics_equal(metrics(run_rk4(s)), b.metrics(0))
    np.testing.assert_array_equal(b.series[0].x, run_rk4(s).x)


def test_batch_zoh_equals_single_run(paper):
    s = paper.with_(duration=5.0, control="zoh", control_rate=100.0)
    _assert_metrics_equal(metrics(run_rk4(s)), run_batch([s]).metrics(0))


def test_diverging_run_does_not_disturb_others(paper):
    base = paper.with_(duration=5.0)
    bad = base.with_(initial=InitialState(position=(10.0, 0.0, 0.0),
                                          euler=(math.radians(88.5), 0.0, 0.0),
                                          rates=(5.0, 0.0, 0.0)))
    other = base.with_(initial=InitialState(position=(12.0, 1.0, 0.0), euler=(0.2, -0.1, 0.0)))
    runs = [base, bad, other, bad.with_(control="zoh", control_rate=500.0)]
    b = run_batch(runs, chunk=3)
    assert list(b.status) == [STATUS_OK, STATUS_TILT, STATUS_OK, STATUS_TILT]
    for i, s in enumerate(runs):
        _assert_metrics_equal(metrics(run_rk4(s)), b.metrics(i))
    summ = b.summary()
    assert summ["status_counts"]["completed"] == 2
    assert summ["status_counts"]["tilt_limit"] == 2
    tab = b.table()
    assert list(tab["status"]) == ["completed", "tilt_limit", "completed", "tilt_limit"]
    assert b.t_end[1] < 0.1
    assert np.isnan(tab["e_x_last_quarter_max"][1]) and np.isfinite(tab["e_x_peak"][1])


def test_batch_table_and_csv(paper, tmp_path):
    runs = [paper.with_(duration=2.0), paper.with_(duration=2.0, plant_model="rigid")]
    b = run_batch(runs, params={"plant": np.array(["eq9", "rigid"])})
    rows = b.rows()
    assert rows[1]["plant"] == "rigid" and rows[0]["index"] == 0
    p = b.to_csv(tmp_path / "runs.csv")
    with p.open() as fh:
        got = list(csv.DictReader(fh))
    assert len(got) == 2 and got[1]["status"] == "completed"
    assert float(got[0]["e_x_rms"]) == pytest.approx(rows[0]["e_x_rms"], rel=1e-9)


def _cli(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="quadtrack")
    register(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    return args.func(args)


def test_batch_cli_writes_outputs(tmp_path):
    out = tmp_path / "batch"
    rc = _cli(["batch", str(PAPER), "--samples", "8", "--seed", "3",
               "--vary", "initial.position[0]=uniform(5,15)",
               "--vary", "belief.mass=normal(0.74,0.02)",
               "--vary", "simulation.duration=5", "--out", str(out), "--keep", "1",
               "--no-progress"])
    assert rc == 0
    with (out / "runs.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 8
    assert {"index", "initial.position[0]", "belief.mass", "status", "t_end",
            "e_x_rms", "thrust_max"} <= set(rows[0])
    assert all(5.0 <= float(r["initial.position[0]"]) <= 15.0 for r in rows)
    summ = json.loads((out / "summary.json").read_text())
    assert summ["runs"] == 8 and sum(summ["status_counts"].values()) == 8
    assert sum(summ["outcome_counts"].values()) == 8 and summ["complete"] is True
    # the rate is the runs' own: the kernel's compile (or cache load) time is reported apart
    assert 0.0 <= summ["compile_time_s"] < summ["wall_time_s"]
    assert summ["runs_per_second"] == pytest.approx(
        8 / (summ["wall_time_s"] - summ["compile_time_s"]))
    assert {r["outcome"] for r in rows} <= {"settled", "unsettled", "diverged", "tilt_limit",
                                            "non_finite"}
    assert (out / "series" / "run_00000.csv").exists()
    # a single run of sample 0 reproduces its row
    base = load_scenario(PAPER)
    s = base.with_(duration=5.0, initial=InitialState(
        position=(float(rows[0]["initial.position[0]"]), 0.0, 0.0), euler=base.initial.euler))
    s = s.with_(belief=s.vehicle.replace(mass=float(rows[0]["belief.mass"])))
    m = metrics(run_rk4(s))
    assert float(rows[0]["e_x_rms"]) == pytest.approx(m["errors"]["x"]["rms"], rel=1e-8)


def test_batch_table_in_scenario_file(tmp_path):
    text = PAPER.read_text() + (
        '\n[batch]\nsamples = 3\nseed = 2\n'
        'vary = {"initial.position[1]" = "choice(-1,0,1)", "simulation.duration" = 1.0}\n')
    f = tmp_path / "mc.toml"
    f.write_text(text)
    assert _cli(["batch", str(f), "--out", str(tmp_path / "o"), "--no-progress"]) == 0
    with (tmp_path / "o" / "runs.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 3
    assert {float(r["initial.position[1]"]) for r in rows} <= {-1.0, 0.0, 1.0}


@pytest.mark.parametrize("vary, needle", [
    ("vehicle.mas=1.0", "vehicle.mas"),
    ("controller.gains.kq=normal(1,2)", "controller.gains.kq"),
    ("vehicle.mass=gauss(1,2)", "vehicle.mass"),
    ("initial.position[7]=1", "initial.position[7]"),
    ("vehicle.mass", "vehicle.mass"),
])
def test_batch_cli_bad_vary_names_field(tmp_path, vary, needle):
    with pytest.raises(ConfigError) as exc:
        _cli(["batch", str(PAPER), "--samples", "2", "--vary", vary,
              "--out", str(tmp_path / "x"), "--no-progress"])
    msg = str(exc.value)
    assert needle in msg
    assert "normal(mu,sd)" in msg or "dotted path" in msg


def test_non_finite_run_in_kernel_is_isolated(paper):
    # a NaN belief mass (impossible through validation; injected into the packed arrays)
    # makes the thrust command non-finite: that run reports non_finite, the others are exact
    from quadtrack.engines.batch import _run_chunk, pack
    from quadtrack.layout import STATUS_NONFINITE, V_M

    s = paper.with_(duration=3.0)
    arrs = pack([s, s, s])
    arrs["C"][1, V_M] = np.nan
    reason, t_end, acc, _ = _run_chunk(arrs, s.controller.law)
    from quadtrack.layout import STOP_STATUS

    assert [STOP_STATUS[int(r)] for r in reason] == [STATUS_OK, STATUS_NONFINITE, STATUS_OK]
    assert t_end[1] == 0.0 and t_end[0] == t_end[2] == 3.0
    ref = run_batch([s]).acc[0]
    np.testing.assert_array_equal(acc[0], ref)
    np.testing.assert_array_equal(acc[2], ref)


def test_mixed_batch_ragged_parameters(monkeypatch):
    # every registered controller (ragged C, O), a tabulated Python trajectory (long RP)
    # and chunks cut short by the packing budget: each run equals its single run
    import quadtrack.engines.batch as batch
    from quadtrack.config import read_scenario_dict, scenario_from_dict
    from quadtrack.controllers import CONTROLLERS
    from quadtrack.references import Circle, Trajectory

    class PyCircle(Trajectory):
        def at(self, t):
            return Circle().at(t)

    d = read_scenario_dict(PAPER)
    d["simulation"]["duration"] = 2.0
    d["plant"] = {"model": "rigid"}
    runs = []
    for ct in CONTROLLERS:
        dd = dict(d, controller={"type": ct} if ct != "paper" else d["controller"])
        runs.append(scenario_from_dict(dd))
    runs.append(runs[0].with_(reference=PyCircle()))
    monkeypatch.setattr(batch, "PACK_BUDGET", 10_000)
    b = run_batch(runs, chunk=3)
    for i, s in enumerate(runs):
        _assert_metrics_equal(metrics(run_rk4(s)), b.metrics(i))


def test_varying_the_plant_keeps_the_controllers_belief():
    """--vary vehicle.mass perturbs the true plant; the controller still believes 0.74 kg."""
    from quadtrack.cli.batch import VariedScenarios
    from quadtrack.config import packaged_scenario, read_scenario_dict

    base = read_scenario_dict(packaged_scenario("paper"))
    vs = VariedScenarios(base, {"vehicle.mass": [0.70, 0.80]}, 2)
    for i, m in enumerate((0.70, 0.80)):
        sc = vs[i]
        assert sc.vehicle.mass == m
        assert sc.belief.mass == 0.74
    vb = VariedScenarios(base, {"belief.mass": [0.9, 0.6]}, 2)
    assert vb[0].belief.mass == 0.9 and vb[0].vehicle.mass == 0.74


def test_one_rule_for_the_belief_in_a_file_that_spells_out_little(tmp_path):
    """circle_rigid.toml gives only rotor limits in [vehicle]: varying vehicle.mass must
    change the plant (different errors per run), not the belief (fixed at the file's
    vehicle); varying belief.mass changes the errors too, independently."""
    from quadtrack.cli.batch import VariedScenarios
    from quadtrack.config import packaged_scenario, read_scenario_dict

    base = read_scenario_dict(packaged_scenario("circle_rigid"))
    base["simulation"] = {**base.get("simulation", {}), "duration": 4.0}
    masses = [0.6, 0.74, 0.9]
    plant = VariedScenarios(base, {"vehicle.mass": masses}, 3)
    belief = VariedScenarios(base, {"belief.mass": masses}, 3)
    for i, m in enumerate(masses):
        assert plant[i].vehicle.mass == m and plant[i].belief.mass == 0.74
        assert belief[i].belief.mass == m and belief[i].vehicle.mass == 0.74
        assert plant[i].belief.omega_max == 70.0  # the rest of the belief is the file's
    bp, bb = run_batch(plant), run_batch(belief)
    rms = bp.table()["e_z_rms"]
    assert len(set(np.round(rms, 12))) == 3
    assert len(set(np.round(bb.table()["e_z_rms"], 12))) == 3
    # the nominal run is the same in both
    assert bp.table()["e_z_rms"][1] == bb.table()["e_z_rms"][1]


def test_python_and_toml_scenarios_believe_the_same(tmp_path):
    """The same scenario built in Python and in TOML gives identical runs."""
    import quadtrack as qt
    from quadtrack.config import load_scenario

    p = tmp_path / "heavy.toml"
    p.write_text('[vehicle]\nmass = 1.2\n[controller]\ntype = "geometric"\n'
                 '[reference]\ntype = "hover"\nposition = [0.0, 0.0, -1.0]\n'
                 '[initial]\nposition = [0.5, 0.0, -1.0]\n[simulation]\nduration = 3.0\n')
    toml = load_scenario(p)
    py = qt.Scenario(vehicle=qt.VehicleParams(mass=1.2), controller=qt.GeometricController(),
                     reference=qt.Hover(position=(0.0, 0.0, -1.0)),
                     initial=qt.InitialState(position=(0.5, 0.0, -1.0)), duration=3.0)
    assert py.belief.mass == toml.belief.mass == 1.2
    a, b = run_rk4(py), run_rk4(toml)
    np.testing.assert_array_equal(a.x, b.x)
    # changing the vehicle afterwards changes the plant only
    lighter = py.with_(vehicle=py.vehicle.replace(mass=1.0))
    assert lighter.belief.mass == 1.2


def test_batches_run_on_the_tbb_threading_layer_when_tbb_is_installed(paper):
    # numba falls back to OpenMP (static split: a slowed core leaves the other idle)
    # unless quadtrack.preload_tbb made pip's libtbb loadable
    import importlib.metadata

    import numba

    import quadtrack

    try:
        importlib.metadata.version("tbb")
    except importlib.metadata.PackageNotFoundError:
        pytest.skip("tbb is not installed")
    assert quadtrack.TBB_LIBRARY is not None and quadtrack.TBB_LIBRARY.exists()
    run_batch([paper.with_(duration=0.01)] * 2)
    assert numba.threading_layer() == "tbb"


@pytest.mark.parametrize("field, attr", [
    ("motors.time_constant", lambda s: s.motors.time_constant),
    ("aero.c_Dx", lambda s: s.aero.c_Dx),
    ("wind.constant[0]", lambda s: s.wind.constant[0]),
    ("disturbance.force.constant[2]", lambda s: s.disturbance.force.constant[2]),
    ("sensors.position_bias[1]", lambda s: s.sensors.position_bias[1]),
])
def test_vary_a_model_the_file_leaves_out(field, attr):
    """--vary reaches every model section, also one the file does not have (its defaults
    fill the rest, lists included), and the drawn values are the models' values."""
    from quadtrack.cli.batch import VariedScenarios, batch_definition, resolved_base, sample_values

    d, spec = batch_definition("circle_rigid", 4, 3, [f"{field}=uniform(0.01,0.05)"], 0)
    values = sample_values(spec["vary"], 4, 3)
    runs = VariedScenarios(resolved_base(d, list(spec["vary"])), values, 4)
    got = [attr(runs[i]) for i in range(4)]
    assert got == pytest.approx(values[field]) and len(set(got)) == 4
    assert runs[0].vehicle == load_scenario("circle_rigid").vehicle
