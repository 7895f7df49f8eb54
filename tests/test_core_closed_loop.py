"""Closed loop on the paper's experiment: completion, decay, engine agreement, domain stops."""

from __future__ import annotations

import math

import numpy as np
import pytest

import quadtrack as qt
from quadtrack.closedloop import closed_loop_eval
from quadtrack.engines import run_adaptive
from quadtrack.layout import IVZ, IXC, NNZ, NX
from quadtrack.validation import ConfigError


def test_paper_experiment_completes_and_errors_decay(paper_run):
    res = paper_run
    assert res.ok and res.t_end == pytest.approx(40.0)
    assert res.t.size == 4001  # 100 Hz log
    e = res.errors()
    first, last = res.t < 10.0, res.t >= 30.0
    # measured (make test): last-10-s max |e| x 0.0997 m, y 0.112 m, z 0.0586 m
    for axis, bound in (("x", 0.15), ("y", 0.15), ("z", 0.08)):
        assert np.abs(e[axis][last]).max() < bound, axis
        assert np.sqrt(np.mean(e[axis][last] ** 2)) < 0.02 * np.sqrt(np.mean(e[axis][first] ** 2))
    # yaw law of Remark 2 (PD on ψ − ψ_d, D on r) lags ψ_d = sin 0.2t by a bounded 0.262 rad
    assert np.abs(e["psi"]).max() < 0.3


def test_rk4_and_solve_ivp_agree_on_paper_experiment(paper_scenario, paper_run):
    ref = run_adaptive(paper_scenario)
    assert ref.ok
    # measured: 2e-8 on every state
    np.testing.assert_allclose(paper_run.x, ref.x, atol=1e-6)
    np.testing.assert_allclose(paper_run.wrench, ref.wrench, atol=1e-6)


def test_rk4_and_solve_ivp_agree_under_zero_order_hold(paper_scenario):
    sc = paper_scenario.with_(control="zoh", control_rate=100.0, duration=10.0)
    a, b = qt.simulate(sc, engine="rk4"), qt.simulate(sc, engine="adaptive")
    assert a.ok and b.ok
    np.testing.assert_allclose(a.x, b.x, atol=1e-6)
    # and ZOH at 100 Hz really differs from continuous control
    c = qt.simulate(sc.with_(control="continuous"))
    assert np.abs(c.x - a.x).max() > 1e-3


def test_a_held_run_in_a_loop_compiled_without_the_hold_stops_as_non_finite(paper_scenario):
    """The law's zero-order-hold evaluation is compiled only where the engine asks for it
    (``Flown.held``): a held run given a loop compiled without it (an engine's bug) stops
    with a non-finite state at its first step, never with a silently wrong trajectory; the
    same run in the loop compiled with it completes."""
    from quadtrack.analysis import NACC, new_stats
    from quadtrack.engines import controller_law
    from quadtrack.engines.fixed_step import new_workspace, rk4_loop
    from quadtrack.layout import STOP_NONE, STOP_STATE_NONFINITE
    from quadtrack.model.flown import Flown

    s = paper_scenario.with_(duration=0.05, control="zoh", control_rate=100.0)
    assert s.hold_steps == 10
    P, C, O = s.plant_array(), s.controller.param_array(s.belief), s.controller.option_array()
    rk, RP = s.reference.compiled_spec()

    def reason(held: bool) -> tuple[int, float]:
        x0 = s.initial_vector()
        Wk, K, Rb = new_workspace(x0, P, C, RP)
        e = np.zeros((0, 1))
        _, why, t_end, _ = rk4_loop(x0, 0, s.n_steps, s.dt, s.n_steps, s.hold_steps, 1,
                                    s.plant_code, P, C, O, rk, RP, s.limits, np.zeros(0), e,
                                    e, e, e, 0, s.duration, np.zeros((0, NACC)), new_stats(),
                                    Wk, K, Rb, np.zeros(4), controller_law(s.controller),
                                    Flown.of(P, held=held))
        return int(why), float(t_end)

    assert reason(True) == (STOP_NONE, pytest.approx(0.05))
    assert reason(False)[0] == STOP_STATE_NONFINITE
    assert reason(False)[1] <= s.dt


def test_commands_ignore_vertical_velocity(paper_scenario):
    """Changing only ż changes no controller output: the law cannot read it."""
    ctrl = paper_scenario.controller
    rk, RP = paper_scenario.reference.compiled_spec()
    P, C, O = paper_scenario.plant_array(), ctrl.param_array(), ctrl.option_array()
    rng = np.random.default_rng(0)
    for _ in range(20):
        x = np.zeros(NX)
        x[:12] = rng.normal(0, [3, 3, 3, 1, 1, 1, 0.4, 0.4, 1, 0.5, 0.5, 0.5])
        x[IXC:IXC + 3] = rng.normal(0, 2, 3)
        outs = []
        for vz in (x[IVZ], x[IVZ] + 7.3):
            x[IVZ] = vz
            ref, u, w, ua, dx = np.empty((4, 5)), np.empty(4), np.empty(4), np.empty(4), \
                np.empty(NX)
            closed_loop_eval(3.0, x, x.copy(), 0, P, C, O, rk, RP, np.zeros(NNZ), ref, u, w,
                             ua, dx, ctrl.law)
            outs.append((u.copy(), dx[IXC:].copy(), dx[2]))
        np.testing.assert_array_equal(outs[0][0], outs[1][0])
        np.testing.assert_array_equal(outs[0][1], outs[1][1])
        assert outs[0][2] != outs[1][2]  # ż itself did change
    assert "vz" not in qt.Measurement.__dataclass_fields__


def test_tilt_limit_stops_with_status_and_keeps_data(paper_scenario):
    """The paper's design on the rigid-body plant leaves the domain (see also test_rigid_body);
    with the divergence bounds off it runs on to the tilt limit and names the angle."""
    res = qt.simulate(paper_scenario.with_(plant_model="rigid", max_speed=math.inf,
                                           max_position_error=math.inf))
    assert res.status_name == "tilt_limit"
    assert "roll |φ| reached" in res.message and "simulation.tilt_margin_deg" in res.message
    assert 5.0 < res.t_end < 40.0
    assert res.t[-1] == pytest.approx(res.t_end)
    assert np.all(np.isfinite(res.x))
    limit = math.radians(89.0)
    assert max(abs(res["phi"][-1]), abs(res["theta"][-1])) >= limit
    assert np.all(np.abs(res.x[:-1, 6:8]) < limit)
    assert "stopped" in res.message


class Broken(qt.Trajectory):
    """A trajectory that turns non-finite at t = 2 s."""

    def at(self, t):
        out = np.zeros((4, 5))
        out[2, 0] = -1.0 if t < 2.0 else math.nan
        return out


@pytest.mark.parametrize("engine", ["rk4", "adaptive"])
def test_non_finite_reference_is_rejected_naming_it(engine):
    sc = qt.Scenario(reference=Broken(), initial=qt.InitialState(position=(0, 0, -1.0)),
                     duration=5.0)
    with pytest.raises(ConfigError, match=r"reference Broken\.at\(2\) is not finite"):
        qt.simulate(sc, engine=engine)


@pytest.mark.parametrize("engine", ["rk4", "adaptive"])
def test_non_finite_stops_with_status_and_keeps_finite_data(engine):
    """An absurd gain (k_v = 1e8, ../shared/repro r07) overflows the geometric law: numpy's
    error model gives inf/NaN instead of raising, and the run stops with a status."""
    sc = qt.Scenario(controller=qt.GeometricController(gains=qt.GeometricGains(k_x=1.0,
                                                                                k_v=1e8)),
                     initial=qt.InitialState(position=(10.0, 0, 0),
                                             euler=(math.pi / 4, -math.pi / 4, 0)),
                     duration=0.5)
    res = qt.simulate(sc, engine=engine)
    assert res.status_name in ("non_finite", "diverged", "tilt_limit"), res.message
    assert res.t_end < 0.5
    assert np.all(np.isfinite(res.x))
    assert res.t.size >= 1


def test_initial_state_outside_domain_stops_at_once():
    sc = qt.Scenario(initial=qt.InitialState(euler=(math.radians(89.5), 0, 0)), duration=1.0)
    res = qt.simulate(sc)
    assert res.status_name == "tilt_limit" and res.t_end == 0.0 and res.t.size == 1


def test_rotor_limits_are_felt_by_the_plant(paper_scenario):
    lim = paper_scenario.vehicle.replace(omega_min=5.0, omega_max=60.0)
    res = qt.simulate(paper_scenario.with_(vehicle=lim))
    assert res.omega.max() <= 60.0 + 1e-12 and res.omega.min() >= 5.0 - 1e-12
    assert res.wrench[:, 0].max() <= 4 * lim.k_t * 60.0**2 + 1e-9
    # the commanded thrust exceeded what the rotors could give at some point
    assert (res.wrench_cmd[:, 0] > res.wrench[:, 0] + 1e-6).any()


def test_domain_and_command_checks_keep_their_order_of_precedence():
    """The branch-free checks (every test computed, one code selected) give the code of the
    first test that fails in the documented order: non-finite, roll, pitch, position, speed;
    a non-finite command is its own code."""
    from quadtrack.closedloop import command_check, domain_check
    from quadtrack.layout import (
        IPHI,
        ITHETA,
        IVX,
        IX,
        STOP_COMMAND_NONFINITE,
        STOP_NONE,
        STOP_PITCH,
        STOP_POSITION,
        STOP_ROLL,
        STOP_SPEED,
        STOP_STATE_NONFINITE,
    )

    ref = np.zeros((4, 5))
    lim = np.array([1.0, 1.2, 10.0, 20.0, math.inf])  # roll, pitch, position, speed

    def code(**bad):
        x = np.zeros(NX)
        for k, v in bad.items():
            x[{"phi": IPHI, "theta": ITHETA, "x": IX, "vx": IVX, "slot": NX - 1}[k]] = v
        return domain_check(x, ref, lim)

    assert code() == STOP_NONE
    assert code(vx=25.0) == STOP_SPEED
    assert code(vx=25.0, x=11.0) == STOP_POSITION
    assert code(vx=25.0, x=11.0, theta=-1.3) == STOP_PITCH
    assert code(vx=25.0, x=11.0, theta=-1.3, phi=1.0) == STOP_ROLL  # |φ| ≥ limit
    for v in (math.nan, math.inf, -math.inf):
        assert code(vx=25.0, x=11.0, theta=-1.3, phi=1.0, slot=v) == STOP_STATE_NONFINITE
        assert code(phi=v) == STOP_STATE_NONFINITE
    assert code(phi=0.999, theta=1.199, x=10.0, vx=20.0) == STOP_NONE  # on the bounds
    no_bounds = np.full(5, math.inf)
    assert domain_check(np.full(NX, 1e300), ref, no_bounds) == STOP_NONE
    assert command_check(np.array([1.0, 0.0, -2.0, 3.0])) == STOP_NONE
    for j in range(4):
        u = np.ones(4)
        u[j] = math.nan if j % 2 else math.inf
        assert command_check(u) == STOP_COMMAND_NONFINITE
