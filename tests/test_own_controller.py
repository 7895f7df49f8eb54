"""Fly your own controller: the law protocol in Python and compiled, the open plant and its
linearization, python-control, the step API and the gymnasium environment."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import quadtrack as qt
from laws_for_tests import PD_GAINS, pd_law, wrong_size_law
from quadtrack.controllers import CONTROLLERS, registered_laws
from quadtrack.controllers.lqr import lqr_gain, lqr_law
from quadtrack.engines import run_batch
from quadtrack.plant import Plant
from quadtrack.validation import ConfigError


@pytest.fixture(scope="module")
def circle():
    return qt.load_scenario("circle_rigid").with_(duration=3.0)


def _pd(cls, **kw):
    return cls(pd_law, n_states=1, params=PD_GAINS, state_names=("int_z",), **kw)


def test_python_and_compiled_paths_fly_the_same_trajectory(circle):
    """One law, two paths: identical trajectories (continuous control and zero-order hold,
    which exercises the held evaluation of the law's state)."""
    for sc in (circle, circle.with_(control="zoh", control_rate=250.0)):
        rc = qt.simulate(sc.with_(controller=_pd(qt.CompiledController)))
        rp = qt.simulate(sc.with_(controller=_pd(qt.PythonController)))
        assert rc.ok and rp.ok
        np.testing.assert_allclose(rp.x, rc.x, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(rp.wrench_cmd, rc.wrench_cmd, rtol=1e-12, atol=1e-12)
        assert np.ptp(rc["int_z"]) > 1e-3  # the law's state is integrated
    m = qt.metrics(rc)
    assert m["errors"]["x"]["rms"] < 0.5  # it tracks (start 0.5 m off)


def test_compiled_user_law_runs_in_batches(circle):
    """run_batch flies a compiled user law in its parallel kernel, next to a built-in law,
    with the single-run engine's numbers."""
    user = circle.with_(controller=_pd(qt.CompiledController), duration=2.0)
    paper = circle.with_(duration=2.0)
    b = run_batch([user, paper, user.with_(initial=qt.InitialState(position=(2.5, 0.0, 0.0)))])
    for i, sc in enumerate([user, paper]):
        single = qt.metrics(qt.simulate(sc))
        assert b.metrics(i)["errors"]["x"]["rms"] == pytest.approx(
            single["errors"]["x"]["rms"], rel=1e-12)
    assert b.metrics(2)["errors"]["x"]["rms"] != b.metrics(0)["errors"]["x"]["rms"]


def test_python_law_on_the_adaptive_engine_agrees_with_rk4(circle):
    sc = circle.with_(controller=_pd(qt.PythonController), duration=1.0)
    a, r = qt.simulate(sc, engine="adaptive"), qt.simulate(sc)
    assert a.ok and r.ok
    np.testing.assert_allclose(a.x[:, :12], r.x[:, :12], atol=1e-6)


def test_rotor_speed_output_gives_the_speeds_and_hovers():
    v = qt.VehicleParams()
    wh = v.hover_rotor_speed

    def hover_speeds(t, y, xc, ref, veh, p, u, dxc):
        u[:] = wh

    sc = qt.Scenario(controller=qt.PythonController(hover_speeds, output="rotor_speeds"),
                     reference=qt.Hover(), initial=qt.InitialState(), duration=1.0)
    res = qt.simulate(sc)
    np.testing.assert_allclose(res.omega, wh, rtol=1e-12)
    np.testing.assert_allclose(res.wrench[:, 0], v.mass * v.gravity, rtol=1e-12)
    assert np.abs(res.x[:, :12]).max() < 1e-9


def test_bad_user_laws_give_named_errors(circle):
    sc = circle.with_(duration=0.5)

    def three(t, y, xc, ref, veh, p, u, dxc):
        return np.zeros(3)

    with pytest.raises(qt.ControllerError, match=r"three: u has shape \(3,\), expected \(4,\)"):
        qt.simulate(sc.with_(controller=qt.PythonController(three)))

    def boom(t, y, xc, ref, veh, p, u, dxc):
        raise ZeroDivisionError("division by zero")

    with pytest.raises(qt.ControllerError, match="boom raised ZeroDivisionError"):
        qt.simulate(sc.with_(controller=qt.PythonController(boom)))

    def nan_after(t, y, xc, ref, veh, p, u, dxc):
        u[:] = (7.26, 0.0, 0.0, 0.0) if t < 0.2 else (math.nan, 0.0, 0.0, 0.0)

    res = qt.simulate(sc.with_(controller=qt.PythonController(nan_after)))
    assert res.status_name == "non_finite" and 0.19 < res.t_end < 0.21
    assert "nan_after returned u = [nan" in res.message and len(res.t) > 10
    with pytest.raises(qt.ControllerError, match=r"writes beyond u\[0:4\] or dxc\[0:1\]"):
        qt.CompiledController(wrong_size_law, n_states=1)
    with pytest.raises(ConfigError, match="needs a numba.njit function"):
        qt.CompiledController(three)
    with pytest.raises(ConfigError, match="n_states must be an integer in 0..12"):
        qt.PythonController(three, n_states=13)

    class NoLaw(qt.PaperController):
        law = None

    with pytest.raises(ConfigError, match="NoLaw has no compiled law"):
        qt.simulate(sc.with_(controller=NoLaw()))


def test_builtin_laws_are_registered_modules():
    keys = registered_laws()
    for k in ("quadtrack.paper", "quadtrack.geometric", "quadtrack.pid",
              "quadtrack.paper_fullstate", "quadtrack.python"):
        assert k in keys
    for name, cls in CONTROLLERS.items():
        if name != "lqr":
            assert cls.law is keys[f"quadtrack.{name}"]
    assert qt.PaperController().law.key == "quadtrack.paper"


# --- the open plant ----------------------------------------------------------------------
def _analytic_hover(v: qt.VehicleParams, psi: float):
    """A, B of the rigid body at hover with heading ψ, derived by hand from eqs (2), (4),
    (6)-(7): ẍ = −(T/m)(cψ sθ cφ + sψ sφ), ÿ = −(T/m)(sψ sθ cφ − cψ sφ), z̈ = g − T cθcφ/m."""
    g, m = v.gravity, v.mass
    A, B = np.zeros((12, 12)), np.zeros((12, 4))
    A[0:3, 3:6] = np.eye(3)
    A[3, 6], A[3, 7] = -g * math.sin(psi), -g * math.cos(psi)
    A[4, 6], A[4, 7] = g * math.cos(psi), -g * math.sin(psi)
    A[6:9, 9:12] = np.eye(3)
    B[5, 0] = -1.0 / m
    B[9, 1], B[10, 2], B[11, 3] = 1 / v.Jxx, 1 / v.Jyy, 1 / v.Jzz
    return A, B


def test_linearization_matches_the_analytic_hover_form():
    v = qt.VehicleParams()
    for psi in (0.0, 0.7):
        plant = Plant(v)
        x0, u0 = plant.hover(position=(1.0, -2.0, -3.0), yaw=psi)
        np.testing.assert_allclose(plant.f(0.0, x0, u0), 0.0, atol=1e-12)
        A, B = plant.linearize(x0, u0)
        Aa, Ba = _analytic_hover(v, psi)
        np.testing.assert_allclose(A, Aa, atol=1e-7)
        np.testing.assert_allclose(B, Ba, atol=1e-7)
    # rotor-speed input: B_ω = B · ∂(T, L, M, N)/∂ω, eq (8) differentiated at ω_h
    ps = Plant(v, input="rotor_speeds")
    x0, w0 = ps.hover()
    np.testing.assert_allclose(w0, v.hover_rotor_speed, rtol=1e-12)
    kt, kq, arm, wh = v.k_t, v.k_q, v.arm, v.hover_rotor_speed
    mix = np.array([[kt, kt, kt, kt], [-arm * kt, 0, arm * kt, 0], [0, arm * kt, 0, -arm * kt],
                    [kq, -kq, kq, -kq]]) * 2.0 * wh
    np.testing.assert_allclose(ps.linearize(x0, w0)[1], _analytic_hover(v, 0.0)[1] @ mix,
                               rtol=1e-6, atol=1e-9)


def test_trim_point_flies_the_reference_and_linearizes():
    """At a flat-output point of the circle, f gives the reference's velocity and
    acceleration and the rates of the trimmed attitude; A matches finite differences of f
    with another step (the two central differences agree to O(h²))."""
    plant = Plant()
    ref = qt.Circle(radius=2.0, omega=0.5).at(1.3)
    x, u = plant.trim(ref)
    dx = plant.f(0.0, x, u)
    np.testing.assert_allclose(dx[0:3], ref[:3, 1], atol=1e-12)
    np.testing.assert_allclose(dx[3:6], ref[:3, 2], atol=1e-12)
    A1, B1 = plant.linearize(x, u, eps=1e-6)
    A2, B2 = plant.linearize(x, u, eps=1e-4)
    np.testing.assert_allclose(A1, A2, atol=1e-6)
    np.testing.assert_allclose(B1, B2, atol=1e-6)
    assert np.abs(A1[3:6, 6:9]).max() > 1.0  # attitude → acceleration coupling


def test_open_loop_simulation_integrates_the_input_signal():
    """Constant thrust m g + δ from rest: z = −(δ/m) t²/2 (RK4 is exact for it)."""
    v = qt.VehicleParams()
    delta = 0.3
    res = Plant(v).simulate(lambda t, y: (v.mass * v.gravity + delta, 0.0, 0.0, 0.0),
                            duration=1.0)
    assert res.ok
    np.testing.assert_allclose(res["z"], -(delta / v.mass) * res.t ** 2 / 2.0, atol=1e-12)
    np.testing.assert_allclose(res.x[:, [0, 1, 6, 7, 8]], 0.0, atol=1e-14)


# --- python-control ----------------------------------------------------------------------
def test_python_control_systems_are_quadtrack_plant():
    control = pytest.importorskip("control")
    plant = Plant()
    sys = plant.to_control()
    assert isinstance(sys, control.NonlinearIOSystem)
    x = np.array([0.1, 0.2, -1.0, 0.3, -0.2, 0.1, 0.05, -0.04, 0.3, 0.1, -0.2, 0.05])
    u = np.array([7.0, 0.01, -0.02, 0.003])
    np.testing.assert_array_equal(sys.dynamics(0.0, x, u), plant.f(0.0, x, u))
    x0, u0 = plant.hover()
    ss = plant.statespace(x0, u0)
    assert isinstance(ss, control.StateSpace)
    np.testing.assert_array_equal(ss.A, plant.linearize(x0, u0)[0])


def test_lqr_from_python_control_flies_the_circle():
    """LQR designed with control.lqr on the linearization: the closed loop of the design is
    stable, the compiled and Python paths fly the same, and it settles on the circle."""
    pytest.importorskip("control")
    K, u0, A, B = lqr_gain()
    assert np.linalg.eigvals(A - B @ K).real.max() < -0.1
    sc = qt.load_scenario("circle_rigid")
    res = qt.simulate(sc.with_(controller=qt.LQRController()))
    m = qt.metrics(res)
    assert m["outcome"] == "settled"
    assert max(m["errors"][a]["last_quarter_max"] for a in "xyz") < 0.25
    p = np.concatenate([u0, K.ravel()])
    short = sc.with_(duration=2.0)
    rc = qt.simulate(short.with_(controller=qt.CompiledController(lqr_law, params=p)))
    rp = qt.simulate(short.with_(controller=qt.PythonController(lqr_law, params=p)))
    np.testing.assert_allclose(rp.x, rc.x, rtol=1e-12, atol=1e-12)


def test_compare_cli_with_lqr(tmp_path):
    pytest.importorskip("control")
    from quadtrack.cli import main

    s = tmp_path / "c.toml"
    s.write_text('extends = "circle_rigid"\n[simulation]\nduration = 6.0\n')
    assert main(["compare", str(s), "--controllers", "paper:design=rigid,geometric,lqr",
                 "--out", str(tmp_path / "o")]) == 0
    rows = json.loads((tmp_path / "o" / "compare.json").read_text())
    assert [r["variant"] for r in rows] == ["paper:design=rigid", "geometric", "lqr"]
    assert main(["compare", str(s), "--controllers", "lqr:q_position=-1", "--out",
                 str(tmp_path / "p")]) == 2


# --- step API and gymnasium ----------------------------------------------------------------
def test_simulator_steps_the_same_loop_as_a_compiled_zoh_law(circle):
    """You as the controller (Simulator, the PD law evaluated in Python on each observation)
    fly exactly what the compiled law flies under zero-order hold at the same rate."""
    rate = 100.0
    p = PD_GAINS.copy()
    p[2] = 0.0  # no integral: the Simulator's user keeps no state
    sc = circle.with_(duration=1.0, control="zoh", control_rate=rate, log_rate=rate)
    ref_run = qt.simulate(sc.with_(controller=qt.CompiledController(pd_law, n_states=1,
                                                                   params=p)))
    sim = qt.Simulator(sc)
    s = sim.reset()
    xs = [s.x]
    veh = sc.belief.to_array()
    while not s.done:
        u, d = np.zeros(4), np.zeros(1)
        pd_law.py_func(s.t, s.y, np.zeros(1), s.ref, veh, p, u, d)
        s = sim.step(u)
        xs.append(s.x)
    assert s.status == "completed" and s.t == pytest.approx(1.0)
    np.testing.assert_allclose(np.array(xs), ref_run.x[:, :12], rtol=1e-12, atol=1e-12)
    with pytest.raises(ConfigError, match="the run is over"):
        sim.step(np.zeros(4))
    sim.reset()
    with pytest.raises(ConfigError, match="u must be 4 finite numbers"):
        sim.step([1.0, 2.0])


def test_gym_env_passes_check_env_and_terminates_on_run_status():
    pytest.importorskip("gymnasium")
    from gymnasium.utils.env_checker import check_env

    from quadtrack.gym import QuadtrackEnv

    env = QuadtrackEnv()
    check_env(env, skip_render_check=True)
    obs, info = env.reset(seed=3)
    assert obs.shape == (19,) and info["status"] == "running"
    np.testing.assert_allclose(obs[12:15], obs[0:3])  # reference at the origin
    # full throttle: it climbs away until the position bound stops the run (terminated)
    done = False
    while not done:
        obs, r, term, trunc, info = env.step(np.ones(4, dtype=np.float32))
        done = term or trunc
    assert term and info["status"] == "diverged" and r < 0
    # hover speeds: the episode runs to the end (truncated)
    env.reset(seed=1)
    a = 2.0 * env.sim.scenario.vehicle.hover_rotor_speed / 70.0 - 1.0
    steps = 0
    while True:
        obs, r, term, trunc, info = env.step(np.full(4, a, dtype=np.float32))
        steps += 1
        if term or trunc:
            break
    assert trunc and not term and info["status"] == "completed" and steps == 500


def test_result_to_pandas(circle):
    pytest.importorskip("pandas")
    res = qt.simulate(circle.with_(duration=0.5))
    df = res.to_pandas()
    assert df.shape == (len(res.t), len(res.columns()) - 1)
    np.testing.assert_array_equal(df.index.to_numpy(), res.t)
    np.testing.assert_array_equal(df["vz"].to_numpy(), res["vz"])
