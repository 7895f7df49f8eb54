"""The lane engine (engines/lanes.py) against the scalar batch kernel, run by run.

A mixed batch (laws, options, references, optional models with and without random
inputs, runs stopping at the tilt limit or diverging mid-batch; groups of N not a multiple
of L and N < L) gives every run the same status, end time and metrics on both engines: the
continuous metrics within 1e-12 relative (the lane engine's tanh is within 3 ulp of
libm's and the compiler contracts multiply-adds in vector form; measured ≤ 4.2e-13), the
event metrics (settling time, rotor-saturation time) equal, or one logging interval apart
for at most one run (a sample on the threshold to round-off).
"""

from __future__ import annotations

import numpy as np
import pytest

import quadtrack as qt
from laws_for_tests import PD_GAINS, pd_law, pd_law_summing
from quadtrack.analysis import NACC
from quadtrack.config import load_scenario
from quadtrack.controllers import CascadedPIDController, GeometricController
from quadtrack.controllers.paper import ROBUST_POLES
from quadtrack.engines import controller_law, run_batch
from quadtrack.engines.batch import METRIC_COLUMNS, pack
from quadtrack.engines.lane_jit import LANES, LANES_MODELS
from quadtrack.engines.lanes import (
    PASS_FULL,
    PASS_SQUARED,
    PASS_UNSATURATED,
    lane_eligible,
    lane_flown,
    stage_passes,
)
from quadtrack.model.flown import Flown
from quadtrack.simulation import InitialState
from quadtrack.validation import ConfigError

EVENTS = ("settling_time", "rotor_saturation_time")


#: a global index offset, as the model's layout constants are
G_TEST = 3


@pytest.mark.parametrize("L", [LANES, LANES_MODELS])
def test_stores_into_a_lane_column_are_kept(L):
    """A numba-inlined store into a lane column at a computed constant index, the column
    variable's last use: numba's dead-code elimination dropped it (no write at all) until
    lane_jit closed the alias analysis over the arguments' aliases. With either lane count
    (the column's stride is its type's), and through a slice of the column."""
    from numba import njit

    from quadtrack.engines.lane_jit import Lanes, lane_column, lane_count

    @njit(inline="always")
    def store(col):
        col[G_TEST + 1] = 2.0
        tail = col[3:8]
        tail[0] = 3.0

    @njit(_nrt=False)
    def run(buf, lanes):
        for lane in range(lane_count(lanes)):
            store(lane_column(buf, lane, lanes))

    buf = np.zeros(8 * L)
    run(buf, Lanes(L))
    rows = buf.reshape(8, L)
    np.testing.assert_array_equal(rows[G_TEST + 1], 2.0)
    np.testing.assert_array_equal(rows[3], 3.0)
    assert np.count_nonzero(buf) == 2 * L


def test_lane_options_are_compile_time_constants():
    """A group's options (lane_jit.LaneOptions) read as constants in a lane kernel: the
    values at global (constant) and run-time indices, len, one compilation per option set,
    and, for a constant index, no load at all in the compiled function (LLVM can drop the
    code of an option that is off: the lanes compute no select for it)."""
    from numba import njit

    from quadtrack.engines.lane_jit import LaneOptions

    @njit
    def read(O, k):
        return O[G_TEST], O[k], len(O)

    @njit
    def flag(O):
        return 2.5 if O[G_TEST] != 0 else -1.0

    a, b = LaneOptions(np.array([0, 0, 0, 7, 1])), LaneOptions([0, 0, 0, 0, 1])
    assert read(a, 4) == (7, 1, 5) and read(b, 3) == (0, 0, 5)
    assert flag(a) == 2.5 and flag(b) == -1.0
    assert len(flag.signatures) == 2  # the values are part of the type
    for sig in flag.signatures:
        ir = flag.inspect_llvm(sig)
        body = ir[ir.index("define"):]
        assert " load " not in body.split("\n}\n")[0]


def _jitter(base, n: int, seed: int, dpos: float = 1.5, deul: float = 0.15,
            duration: float = 8.0) -> list:
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        b = base.initial
        out.append(base.with_(duration=duration, initial=InitialState(
            position=tuple(np.add(b.position, rng.uniform(-dpos, dpos, 3))),
            euler=tuple(np.add(b.euler, rng.uniform(-deul, deul, 3))))))
    return out


def _mixed() -> list:
    paper = load_scenario("paper")
    rigid = load_scenario("rigid")
    runs = _jitter(paper, LANES + 7, 1)  # a full group and a part group
    # a run that stops mid-batch: the recommended options on the eq-9 plant leave the
    # speed bound at 1.9 s (docs/disturbance-rejection.md); the PD law's runs below stop
    # at the tilt limit
    runs += [paper.with_(duration=8.0, controller=qt.PaperController.robust())]
    runs += _jitter(rigid.with_(controller=qt.PaperController.robust()), 5, 2)
    runs += _jitter(load_scenario("circle_rigid"), 4, 3)
    # motor lag, drag, constant wind (deterministic), then with Dryden turbulence and
    # motion-capture noise too (a seed per run): one kernel for the models
    motors = load_scenario("conditions/motor_lag")
    env = motors.with_(aero=load_scenario("conditions/drag").aero,
                       wind=load_scenario("conditions/wind_constant").wind)
    runs += _jitter(env, 3, 4)
    # the law's model of the motors' lag (R10) on the same kernel, with the robust poles (the
    # fast gains of PaperController.gusts(), with or without R10, amplify the engines' last-bit
    # differences to ≈ 1e-9 relative: measured, not a difference of the equations)
    lagged = qt.PaperController(
        gains=qt.PaperGains.from_poles(**{**ROBUST_POLES, "planar_observer": (-5.0, -5.0)}),
        options=qt.PaperOptions.robust(observer_order=2, thrust_lag=True))
    runs += _jitter(env.with_(controller=lagged), 2, 9, dpos=0.3, deul=0.05)
    noisy = env.with_(wind=load_scenario("conditions/dryden_moderate").wind,
                      sensors=load_scenario("conditions/sensor_noise").sensors)
    runs += [s.with_(seed=k) for k, s in enumerate(_jitter(noisy, 5, 5))]
    runs += _jitter(rigid.with_(controller=GeometricController()), 6, 6)
    runs += _jitter(rigid.with_(controller=CascadedPIDController()), 6, 7)
    runs += _jitter(rigid.with_(controller=qt.CompiledController(
        pd_law, n_states=1, params=PD_GAINS)), 4, 8)
    return runs


@pytest.fixture(scope="module")
def both():
    runs = _mixed()
    return runs, run_batch(runs, engine="lanes"), run_batch(runs, engine="scalar")


def test_every_run_is_lane_eligible(both):
    runs, _, _ = both
    assert all(lane_eligible(s) for s in runs)


def test_lanes_equal_scalar_run_by_run(both):
    runs, lane, scal = both
    assert list(lane.status_names()) == list(scal.status_names())
    assert np.array_equal(lane.reason, scal.reason)
    assert np.array_equal(lane.t_end, scal.t_end)
    # the batch exercises stops mid-run, not only completed runs
    assert {"diverged", "tilt_limit"} <= set(scal.outcomes())
    a, b = lane.metrics_array(), scal.metrics_array()
    # and the attitude-priority desaturation (both sides of it in the lanes' vectorised
    # loop): a circle_rigid run saturates its rotors
    assert np.nanmax(b[:, METRIC_COLUMNS.index("rotor_saturation_time")]) > 0
    ev = [METRIC_COLUMNS.index(c) for c in EVENTS]
    cont = [j for j in range(len(METRIC_COLUMNS)) if j not in ev]
    both_nan = np.isnan(a) & np.isnan(b)
    assert np.array_equal(np.isnan(a), np.isnan(b))
    # relative to the metric, or to 0.01 (m, rad, N, N m) below that: a 1e-6 m error of a
    # position of order 1 m carries that position's round-off, ≈ 1e-16 m
    scale = np.maximum(np.abs(b[:, cont]), 1e-2)
    rel = np.where(both_nan[:, cont], 0.0, np.abs(a[:, cont] - b[:, cont]) / scale)
    assert rel.max() < 1e-12, METRIC_COLUMNS[cont[int(np.argmax(rel.max(axis=0)))]]
    dt_log = np.array([s.dt * s.log_every for s in runs])
    for j in ev:
        d = np.where(both_nan[:, j], 0.0, np.abs(a[:, j] - b[:, j]))
        assert np.all((d < 1e-12) | (np.abs(d - dt_log) < 1e-9)), METRIC_COLUMNS[j]
        assert np.count_nonzero(d > 1e-12) <= 1
    assert np.abs(lane.acc[:, :, 4] - scal.acc[:, :, 4]).max() == 0  # samples logged
    assert lane.acc.shape[2] == NACC


def test_saturating_runs_take_the_desaturating_second_pass(both):
    """The ideal-vehicle kernels of the mixed batch evaluate each stage unsaturated first
    (attitude priority known for every run, squared speeds reported) and again with the
    desaturation where a lane needed it; their group holds runs that saturate their rotors
    (the circle), so the equality above covers the second pass and the logged speeds the
    lane loop takes from the squared ones. The kernels with motors or environment keep one
    pass of the closed loop itself."""
    runs, _, scal = both
    sat = scal.metrics_array()[:, METRIC_COLUMNS.index("rotor_saturation_time")]
    groups: dict[tuple, list[int]] = {}
    for k, s in enumerate(runs):
        fl = Flown.of(s.plant_array())
        groups.setdefault((controller_law(s.controller).key, fl.key), []).append(k)
    codes = {key: tuple(p.code for p in stage_passes(lane_flown(pack([runs[k] for k in m]))))
             for key, m in groups.items()}
    assert codes[("quadtrack.paper", "ideal")] == (PASS_UNSATURATED, PASS_SQUARED)
    assert np.nanmax(sat[groups[("quadtrack.paper", "ideal")]]) > 0
    assert {c for key, c in codes.items() if key[1] != "ideal"} == {(PASS_FULL, PASS_FULL)}
    assert codes[("quadtrack.geometric", "ideal")][0] == PASS_UNSATURATED


def test_unused_controller_slots_stay_at_their_initial_value():
    """The lane engine integrates only the controller slots in use (``n_states``): it relies
    on every law's derivative being zero in the others. Flown by the scalar engine (which
    integrates every slot), each law and option set of the mixed batch keeps those slots
    exactly at their initial value."""
    from quadtrack.engines import run_rk4
    from quadtrack.layout import IXC, NX

    seen = set()
    for s in _mixed():
        key = (controller_law(s.controller).key, s.controller.option_array().tobytes())
        if key in seen:
            continue
        seen.add(key)
        res = run_rk4(s.with_(duration=1.0))
        dead = res.x[:, IXC + s.controller.n_states:NX]
        assert np.array_equal(dead, np.broadcast_to(dead[0], dead.shape)), key[0]
    assert len(seen) >= 6


def _assert_equal_runs(lane, scal) -> None:
    assert np.array_equal(lane.reason, scal.reason)
    assert np.array_equal(lane.t_end, scal.t_end)
    a, b = lane.metrics_array(), scal.metrics_array()
    assert np.array_equal(np.isnan(a), np.isnan(b))
    ok = ~np.isnan(b)
    rel = np.abs(a - b)[ok] / np.maximum(np.abs(b), 1e-2)[ok]
    assert rel.max() < 1e-12


def test_clipping_allocation_runs_take_one_squared_pass():
    """The saturating circle allocated by clipping, on an ideal-vehicle kernel: with every
    run clipping (known), and beside runs with attitude priority (the mode tested per lane,
    so the desaturation is computed in every lane): one pass reporting squared speeds, and
    every run as on the scalar kernel (the rotor-saturation time included)."""
    circle = load_scenario("circle_rigid")
    clip = _jitter(circle.with_(vehicle=circle.vehicle.replace(allocation="clip")), 3, 21,
                   dpos=2.0, deul=0.35)
    mixed = clip + _jitter(circle, 3, 22, dpos=2.0, deul=0.35)
    for runs, passes in ((clip, (PASS_SQUARED, PASS_SQUARED)),
                         (mixed, (PASS_SQUARED, PASS_SQUARED))):
        assert tuple(p.code for p in stage_passes(lane_flown(pack(runs)))) == passes
        lane, scal = run_batch(runs, engine="lanes"), run_batch(runs, engine="scalar")
        _assert_equal_runs(lane, scal)
        sat = scal.metrics_array()[:, METRIC_COLUMNS.index("rotor_saturation_time")]
        assert sat[:3].max() > 0 and (runs is clip or sat[3:].max() > 0)  # (measured)


def test_lanes_fewer_runs_than_lanes_and_auto():
    runs = _jitter(load_scenario("paper"), 3, 9, duration=4.0)
    lane = run_batch(runs, engine="lanes")
    auto = run_batch(runs)  # too few for lanes: the scalar kernel
    m1, m2 = lane.metrics_array(), auto.metrics_array()
    assert list(lane.status_names()) == list(auto.status_names())
    np.testing.assert_allclose(m1, m2, rtol=1e-12, atol=1e-15)


def test_a_lane_batch_does_not_compile_the_scalar_batch_kernel(monkeypatch):
    """A batch all of whose runs fly on lanes prepares only the lane kernel (the scalar
    kernel's zero-step probe compiled it too: ≈ 25 s of a cold lane batch for nothing)."""
    from quadtrack.engines import batch

    probes = []
    real = batch._compile_law
    monkeypatch.setattr(batch, "_compile_law", lambda arrs, law: (probes.append(law.key),
                                                                   real(arrs, law)))
    runs = _jitter(load_scenario("paper"), 3, 9, duration=1.0)
    run_batch(runs, engine="lanes")
    assert probes == []
    run_batch(runs, engine="scalar")
    assert len(probes) == 1


def test_engine_is_checked():
    with pytest.raises(ConfigError, match="engine must be one of auto, lanes, scalar"):
        run_batch([load_scenario("paper")], engine="gpu")


def test_ineligible_runs_go_to_the_scalar_kernel():
    base = load_scenario("paper").with_(duration=2.0)
    held = load_scenario("conditions/control_100hz").with_(duration=2.0)
    delayed = load_scenario("conditions/delay_10ms").with_(duration=2.0)
    assert lane_eligible(base) and not lane_eligible(held) and not lane_eligible(delayed)
    runs = [base, held, delayed]
    a, b = run_batch(runs, engine="lanes"), run_batch(runs, engine="scalar")
    np.testing.assert_array_equal(a.metrics_array()[1:], b.metrics_array()[1:])
    np.testing.assert_allclose(a.metrics_array()[0], b.metrics_array()[0], rtol=1e-12)


def test_a_law_the_lanes_cannot_compile_falls_back_with_a_warning():
    law = qt.CompiledController(pd_law_summing, n_states=1, params=PD_GAINS)
    runs = _jitter(load_scenario("rigid").with_(controller=law), LANES, 10, duration=2.0)
    with pytest.warns(RuntimeWarning, match="not compiled for the lane engine.*scalar batch"):
        lane = run_batch(runs, engine="lanes")
    scalar = run_batch(runs, engine="scalar")
    assert list(lane.status_names()) == list(scalar.status_names())
    np.testing.assert_array_equal(lane.metrics_array(), scalar.metrics_array())


def test_cli_engine_choices_are_the_batch_engines(tmp_path, capsys):
    from quadtrack.cli.batch import BATCH_ENGINES
    from quadtrack.cli.main import main
    from quadtrack.engines.batch import ENGINES

    assert BATCH_ENGINES == ENGINES
    assert main(["batch", "paper", "--samples", "2", "--out", str(tmp_path / "o"),
                 "--engine", "gpu"]) == 2
    assert "invalid choice: 'gpu' (choose from 'auto', 'lanes', 'scalar')" in \
        capsys.readouterr().err


def test_auto_sends_only_full_enough_groups_to_the_lanes():
    from quadtrack.engines.batch import LANES_MIN, _by_engine

    base = load_scenario("paper").with_(duration=1.0)
    same = _jitter(base, LANES_MIN, 10, duration=1.0)
    # a sweep over the reference: every run its own lane group
    swept = [base.with_(reference=qt.PaperTrajectory(omega=0.4 + 0.01 * k)) for k in range(20)]
    runs = same + swept
    split = dict(_by_engine("auto", runs, list(range(len(runs)))))
    assert split["lanes"] == list(range(LANES_MIN))
    assert split["scalar"] == list(range(LANES_MIN, len(runs)))
    assert dict(_by_engine("lanes", runs, list(range(len(runs)))))["lanes"] == \
        list(range(len(runs)))
    assert dict(_by_engine("scalar", runs, list(range(len(runs))))) == \
        {"scalar": list(range(len(runs)))}


def test_auto_uses_a_compiled_lane_kernel_and_does_not_compile_one_for_a_short_batch(
        monkeypatch):
    import quadtrack.engines.batch as batch
    from quadtrack.engines import controller_law
    from quadtrack.engines.lanes import lanes_compiled

    base = load_scenario("paper").with_(duration=0.5)
    runs = _jitter(base, LANES, 11, duration=0.5)
    run_batch(runs, engine="lanes")  # compiled (or loaded) now
    assert lanes_compiled(batch.pack(runs[:1]), controller_law(base.controller))
    calls = []
    real = batch.run_lane_groups
    monkeypatch.setattr(batch, "run_lane_groups", lambda a, law: calls.append(1) or real(a, law))
    run_batch(runs)
    assert calls  # auto took the lanes: the kernel is there
    calls.clear()
    monkeypatch.setattr(batch, "uncompiled_option_sets", lambda arrs, law: 1)
    run_batch(runs)
    assert not calls  # a short batch does not compile a lane kernel


def test_lane_noise_draws_the_samples_of_refresh_noise():
    """The lanes' vectorised draws (engines/lanes.lane_noise) are, sample by sample and
    bit for bit, those model.noise_inputs.refresh_noise draws for one run: lanes with their
    own seeds, hold intervals of 1 and 5 steps (Dryden) and 1 and 2 (1,000 / 500 Hz control),
    motor noise on some, a lane without random inputs and padding lanes."""
    import dataclasses

    from quadtrack.engines import batch
    from quadtrack.engines.lane_jit import Lanes
    from quadtrack.engines.lanes import _flat, lane_noise
    from quadtrack.layout import NNZ, NZ_MOT, NZ_WORK
    from quadtrack.model.flown import Flown, noise_sources
    from quadtrack.model.motors import MotorModel
    from quadtrack.model.noise_inputs import refresh_noise

    base = load_scenario("conditions/dryden_moderate").with_(
        sensors=load_scenario("conditions/sensor_noise").sensors)
    runs = []
    for k in range(9):
        s = base.with_(seed=100 + k)
        if k % 3 == 1:
            s = s.with_(wind=dataclasses.replace(s.wind, noise_dt=5 * s.dt),
                        control_rate=0.5 / s.dt)
        if k % 2 == 1:
            s = s.with_(motors=MotorModel(0.03, noise_std=20.0))
        runs.append(s)
    runs.append(load_scenario("paper"))  # no random input
    P = batch.pack(runs)["P"]
    idx = list(range(len(runs))) + [0] * (LANES - len(runs))
    Pl = _flat(P[idx])
    noisy = np.array([float(noise_sources(p)) for p in P[idx]])
    active = np.zeros(LANES)
    active[:len(runs)] = 1.0
    assert noisy[:len(runs)].tolist() == [1.0] * 9 + [0.0]
    NZ, TZ, F = np.zeros(NNZ * LANES), np.zeros(NNZ * LANES), np.zeros(5 * LANES)
    nz = np.zeros((len(runs), NNZ))
    for i in range(12):
        lane_noise(i, Pl, NZ, TZ, F, noisy, active, Flown.union(P), Lanes(LANES))
        for r in range(len(runs)):
            if noisy[r]:
                refresh_noise(i, i == 0, P[r], nz[r])
        got = NZ.reshape(NNZ, LANES).T  # the samples; NZ_WORK on: one run's draw scratch
        np.testing.assert_array_equal(got[:len(runs), :NZ_WORK], nz[:, :NZ_WORK])
        assert np.all(got[len(runs):] == 0.0)  # padding lanes draw nothing
    assert np.count_nonzero(nz[:9, NZ_MOT:NZ_MOT + 4]) == 4 * 4  # the odd runs' motor noise


def test_model_flags_are_constants_only_where_every_run_shares_them():
    """Flown.exact_of: the per-run model flags (model_flags, the compiled tests of P) become
    the kernel's constants when all runs agree, and stay per-run tests when they do not
    (the same switches either way); the two kinds of kernel are told apart by their key."""
    from quadtrack.model.flown import (
        EXACT,
        K_AERO,
        K_MOTORS,
        K_PRIORITY,
        K_WIND_GUST,
        Flown,
        model_flags,
    )
    from quadtrack.model.wind import WindGust, WindModel

    lag = load_scenario("conditions/motor_lag")
    drag = lag.with_(aero=load_scenario("conditions/drag").aero)
    gust = lag.with_(wind=WindModel(gust=WindGust((0.0, 2.0, 0.0), start=3.0)))
    f_drag = model_flags(drag.plant_array())
    assert len(f_drag) == len(EXACT) and f_drag[K_MOTORS] and f_drag[K_AERO]
    assert not f_drag[K_WIND_GUST] and model_flags(gust.plant_array())[K_WIND_GUST]
    same = Flown.exact_of([drag.plant_array(), drag.with_(seed=3).plant_array()])
    assert same.exact == f_drag and "/exact:" in same.key
    mixed = Flown.exact_of([drag.plant_array(), gust.plant_array()])
    assert mixed.exact == () and mixed == Flown.union([drag.plant_array(), gust.plant_array()])
    assert mixed.key != same.key and mixed.motors and mixed.environment
    # the allocation mode: the vehicle block's, known for any P (the paper's: attitude
    # priority, the default firmware)
    paper = load_scenario("paper")
    assert Flown.exact_of([paper.plant_array()]).exact == (False,) * (len(EXACT) - 1) + (True,)
    clip = paper.with_(vehicle=paper.vehicle.replace(allocation="clip"))
    assert not model_flags(clip.plant_array())[K_PRIORITY]
    assert Flown.exact_of([paper.plant_array(), clip.plant_array()]).exact == ()


def test_runs_with_different_environments_on_one_lane_kernel_equal_the_scalar_runs():
    """Runs whose models differ under one set of switches (motors on some; drag, a wind
    sinusoid and gust, a sinusoidal external force, clipping allocation on others): the
    lane kernel tests those flags per lane (both sides computed, the run's taken), and
    every run ends as on the scalar kernel, metrics within 1e-12."""
    from quadtrack.model.disturbances import Disturbance, DisturbanceProfile
    from quadtrack.model.wind import WindGust, WindModel, WindSinusoid

    lag = load_scenario("conditions/motor_lag")
    circle = load_scenario("circle_rigid")
    runs = _jitter(lag.with_(aero=load_scenario("conditions/drag").aero), 3, 11)
    runs += _jitter(lag.with_(wind=WindModel(
        constant=(1.0, 0.0, 0.0), sinusoid=WindSinusoid((0.0, 1.0, 0.0), 1.5),
        gust=WindGust((0.0, 0.0, 0.5), start=4.0, rise_time=0.8))), 3, 12)
    runs += _jitter(circle.with_(disturbance=Disturbance(force=DisturbanceProfile(
        amplitude=(0.3, 0.0, 0.0), frequency=2.0))), 3, 13)
    # and the circle's saturating rotors allocated by clipping beside the others'
    # attitude priority (the allocation mode tested per lane too)
    runs += _jitter(circle.with_(vehicle=circle.vehicle.replace(allocation="clip")), 2, 14)
    lane, scal = run_batch(runs, engine="lanes"), run_batch(runs, engine="scalar")
    assert np.array_equal(lane.reason, scal.reason)
    assert np.array_equal(lane.t_end, scal.t_end)
    a, b = lane.metrics_array(), scal.metrics_array()
    cont = [j for j, c in enumerate(METRIC_COLUMNS) if c not in EVENTS]
    assert np.array_equal(np.isnan(a), np.isnan(b))
    ok = ~np.isnan(b[:, cont])
    rel = np.abs(a[:, cont] - b[:, cont])[ok] / np.maximum(np.abs(b[:, cont]), 1e-2)[ok]
    assert rel.max() < 1e-12
    # the three environments moved the vehicle differently (each part was flown)
    err = b[:, METRIC_COLUMNS.index("e_x_rms")]
    assert len({round(float(e), 6) for e in err}) == len(runs)


def test_switches_read_from_python_are_the_compiled_ones_and_compile_nothing():
    """Flown.of and model_flags read the switches interpreted (quadtrack.jit.interpreted):
    the same answers as the compiled switches on runs with and without each model, and a
    fresh process that reads them compiles none of them (their compile is the loop's)."""
    import subprocess
    import sys

    from quadtrack.jit import interpreted
    from quadtrack.layout import P_WIND
    from quadtrack.model import flown as fl
    from quadtrack.model.actuator import allocation_priority
    from quadtrack.model.disturbances import Disturbance, DisturbanceProfile
    from quadtrack.model.motors import MotorModel
    from quadtrack.model.wind import NWIND, WindGust, WindModel, WindSinusoid, gust_on, sine_on

    paper = load_scenario("paper")
    lag = load_scenario("conditions/motor_lag")
    runs = [paper, paper.with_(vehicle=paper.vehicle.replace(allocation="clip")), lag,
            lag.with_(aero=load_scenario("conditions/drag").aero),
            lag.with_(wind=WindModel(gust=WindGust((0.0, 2.0, 0.0), start=3.0))),
            lag.with_(wind=WindModel(sinusoid=WindSinusoid((1.0, 0.0, 0.0), 0.5)))]
    runs += [load_scenario(f"conditions/{c}") for c in ("dryden_light", "sensor_noise",
                                                         "push_0p5N", "wind_constant")]
    runs += [lag.with_(motors=MotorModel(0.02, noise_std=5.0)),
             paper.with_(disturbance=Disturbance(force=DisturbanceProfile(step_time=0.5,
                                                                          step=(0.5, 0, 0))))]
    switches = [fl.has_motors, fl.has_environment, fl.has_wind, fl.has_aero,
                fl.has_disturbance, fl.has_sensors, fl.has_dryden, fl.has_motor_noise,
                fl.noise_sources, allocation_priority]
    seen = set()
    for s in runs:
        P = s.plant_array()
        for f in switches:
            assert bool(interpreted(f)(P)) == bool(f(P)), (s.name, f.__name__)
            seen.add((f.__name__, bool(f(P))))
        wp = P[P_WIND + 1:P_WIND + 1 + NWIND]
        if wp.size == NWIND:
            for f in (sine_on, gust_on):
                assert bool(interpreted(f)(wp)) == bool(f(wp))
                seen.add((f.__name__, bool(f(wp))))
    # every switch seen both on and off (the runs above exercise each model)
    assert {n for n, v in seen if v} == {n for n, v in seen if not v}
    code = ("import quadtrack as qt; from quadtrack.model import flown as fl; "
            "from quadtrack.model.actuator import allocation_priority as a; "
            "P = qt.load_scenario('conditions/dryden_light').plant_array(); "
            "fl.Flown.of(P); fl.model_flags(P); fl.Flown.exact_of([P]); "
            "print(sum(len(f.signatures) for f in (fl.has_motors, fl.has_environment, "
            "fl.has_sensors, fl.noise_sources, fl.has_dryden, fl.has_wind, a)))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == "0"
