"""The real-world models inside the closed loop (engines), by closed forms and exact
relations: motor lags, drag, turbulence, sensors (noise, bias, delay), disturbances, and
both engines agreeing with every model on."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import signal

import quadtrack as qt
from quadtrack.closedloop import MEASURE_GIVEN, MODE_FRESH, loop_call
from quadtrack.engines import _arrays, compiled_reference
from quadtrack.layout import IDRY, IMOT, NNZ, P_SENS, P_WIND, V_WMAX, V_WMIN
from quadtrack.model.actuator import allocate_speeds_signed, allocation_priority
from quadtrack.model.aerodynamics import AeroParams
from quadtrack.model.disturbances import Disturbance, DisturbanceProfile
from quadtrack.model.flown import Flown
from quadtrack.model.motors import MotorModel
from quadtrack.model.sensors import NSENSOR, SensorModel, measurement_error
from quadtrack.model.wind import (
    NWIND,
    DrydenParams,
    WindGust,
    WindModel,
    WindSinusoid,
    dryden_output,
    simulate_dryden,
)
from quadtrack.simulation import stream_seed

HOVER = qt.Hover(position=(0.0, 0.0, -2.0))
START = qt.InitialState(position=(0.3, -0.2, -1.8), euler=(0.1, -0.05, 0.2))


def _base(**kw) -> qt.Scenario:
    return qt.Scenario(controller=qt.GeometricController(), reference=HOVER, initial=START,
                       **kw)


def test_motor_states_follow_the_first_order_lag_of_the_allocated_command():
    """ω̇ = (clip(ω_cmd) − ω)/τ_m along the run, with ω_cmd the flight computer's allocation
    of the logged wrench command (central differences of the 1 kHz log)."""
    tau = 0.03
    sc = _base(motors=MotorModel(tau), duration=2.0, log_rate=1000.0,
               vehicle=qt.VehicleParams(omega_max=70.0))
    res = qt.simulate(sc)
    assert res.x.shape[1] == IMOT + 4
    np.testing.assert_array_equal(res.omega, res.x[:, IMOT:IMOT + 4])
    _, P, C, _ = _arrays(sc)
    raw = np.array([allocate_speeds_signed(u, C, allocation_priority(P)) for u in res.wrench_cmd])
    cmd = np.clip(raw, P[V_WMIN], P[V_WMAX])
    dw = (res.omega[2:] - res.omega[:-2]) / (res.t[2:] - res.t[:-2])[:, None]
    rhs = (cmd[1:-1] - res.omega[1:-1]) / tau
    scale = np.abs(rhs).max()
    assert scale > 10.0  # the lag is exercised (rad/s²)
    # away from the instants where a command enters or leaves its clip (a kink in ω̇ that
    # a central difference straddles)
    clipped = raw != cmd
    smooth = ~(clipped[:-2] ^ clipped[2:]).any(axis=1)
    assert smooth.mean() > 0.99
    # 2 % of the largest ω̇: the central difference over the 1 kHz log of the fast initial
    # transient (τ_m = 30 ms) is only that accurate; elsewhere it is far closer
    np.testing.assert_allclose(dw[smooth], rhs[smooth], atol=2e-2 * scale)
    late = smooth & (res.t[1:-1] > 0.5)
    np.testing.assert_allclose(dw[late], rhs[late], atol=1e-3 * scale)
    # and the motors start at the commanded speeds: no artificial transient at t = 0
    np.testing.assert_allclose(res.omega[0], cmd[0], rtol=1e-12)


def test_free_fall_with_parasitic_drag_reaches_the_terminal_velocity():
    """Rotors that cannot spin (ω_max ≈ 0), drag c_Dz along z: v(t) = v_t tanh(g t/v_t),
    v_t = √(m g/c_Dz)."""
    c, m, g = 0.06, 0.74, 9.81
    sc = qt.Scenario(vehicle=qt.VehicleParams(omega_max=1e-9), aero=AeroParams(c_Dz=c),
                     reference=HOVER, initial=qt.InitialState(position=(0, 0, -100.0)),
                     duration=15.0, max_position_error=math.inf)
    res = qt.simulate(sc)
    vt = math.sqrt(m * g / c)
    np.testing.assert_allclose(res["vz"], vt * np.tanh(g * res.t / vt), rtol=1e-6, atol=1e-9)
    assert res["vz"][-1] == pytest.approx(vt, rel=1e-4)


def test_engine_turbulence_is_the_dryden_filter_integrated_alone():
    """The Dryden states in the closed loop equal the filter integrated by itself
    (wind.simulate_dryden, same seed, forcing and RK4 step): the engine feeds it exactly
    the documented forcing; its spectrum matches the MIL-F-8785C form (welch)."""
    dry = DrydenParams(sigma_u=1.0, sigma_v=0.8, sigma_w=0.5, L_u=20.0, L_v=20.0, L_w=5.0)
    wind = WindModel(constant=(5.0, 0.0, 0.0), dryden=dry, noise_dt=0.01)
    sc = _base(aero=AeroParams.typical(), wind=wind, dt=0.005, duration=1200.0, seed=3,
               max_position_error=math.inf)
    res = qt.simulate(sc)
    assert res.ok and res.x.shape[1] == IDRY + 5
    wp = sc.plant_array()[P_WIND + 1:P_WIND + 1 + NWIND]
    seed = stream_seed(3, 0)
    alone = simulate_dryden(wp, seed, 0.005, sc.n_steps)[::sc.log_every]
    engine = np.array([dryden_output(tuple(x[IDRY:IDRY + 5]), wp) for x in res.x])
    np.testing.assert_allclose(engine, alone, rtol=1e-9, atol=1e-12)
    # spectrum of u against the analytic one, band by band (one-sided, per Hz)
    f, pxx = signal.welch(engine[:, 0], fs=100.0, nperseg=8192)
    psd = dry.psd(f, wind.constant)[0]
    band = (f > 0.01) & (f < 2.0)
    ratio = np.exp(np.mean(np.log(pxx[band] / psd[band])))
    assert ratio == pytest.approx(1.0, abs=0.15)
    assert engine[:, 0].var() == pytest.approx(1.0, rel=0.15)


def _controller_at(sc: qt.Scenario, t: float, x_meas: np.ndarray) -> np.ndarray:
    """The wrench command of the scenario's controller on a given measurement at t."""
    pm, P, C, O = _arrays(sc)
    rk, RP = compiled_reference(sc)
    n = x_meas.shape[0]
    u, w, ua, dx = np.empty(4), np.empty(4), np.empty(4), np.empty(n)
    loop_call(MODE_FRESH, float(t), x_meas.copy(), x_meas.copy(), False, MEASURE_GIVEN,
              x_meas.copy(), True, rk, RP, np.empty((4, 5)), pm, P, C, O, np.zeros(NNZ), u, w,
              ua, dx, sc.controller.law, Flown.of(P))
    return u


@pytest.mark.parametrize("delay", [0, 2])
def test_zoh_command_uses_the_measurement_of_exactly_delay_ticks_ago(delay):
    """Zero-order hold at 100 Hz, sensor noise and bias, a delay of d control periods: the
    command at tick k is the controller on x(t_{k−d}) + e(k−d), e the documented error."""
    sens = SensorModel(position_noise=0.01, attitude_noise=0.002, rate_noise=0.01,
                       position_bias=(0.02, 0.0, -0.01), delay_periods=delay)
    sc = _base(control="zoh", control_rate=100.0, sensors=sens, duration=1.0, seed=7)
    res = qt.simulate(sc)
    sp = sc.plant_array()[P_SENS + 1:P_SENS + 1 + NSENSOR]
    for k in range(3, len(res.t) - 1, 7):
        j = max(k - delay, 0)
        xm = res.x[k].copy()
        xm[:12] = res.x[j, :12] + np.array(measurement_error(sp, j))
        np.testing.assert_allclose(res.wrench_cmd[k], _controller_at(sc, res.t[k], xm),
                                   rtol=1e-10, atol=1e-12)


def test_continuous_command_uses_the_noisy_measurement_of_its_step():
    sens = SensorModel.motion_capture()
    sc = _base(sensors=sens, duration=0.5, seed=11)
    res = qt.simulate(sc)
    sp = sc.plant_array()[P_SENS + 1:P_SENS + 1 + NSENSOR]
    steps = sc.noise_steps[1]
    for k in (0, 5, 17, 40):
        i = round(res.t[k] / sc.dt)
        xm = res.x[k].copy()
        xm[:12] += np.array(measurement_error(sp, i // steps))
        np.testing.assert_allclose(res.wrench_cmd[k], _controller_at(sc, res.t[k], xm),
                                   rtol=1e-10, atol=1e-12)
    clean = qt.simulate(sc.with_(sensors=None))
    assert np.abs(res.x[:, :3] - clean.x[:, :3]).max() > 1e-6  # the noise was felt


def test_a_force_step_and_sinusoid_are_felt_as_they_are_written():
    """An earth-frame force that steps at t_s: with the rotors off the acceleration jumps by
    exactly F/m at t_s (the disturbance is not something the controller knows of)."""
    F = (0.5, -0.2, 0.0)
    dist = Disturbance(force=DisturbanceProfile(step_time=0.5, step=F))
    sc = qt.Scenario(vehicle=qt.VehicleParams(omega_max=1e-9), disturbance=dist,
                     reference=HOVER, initial=qt.InitialState(position=(0, 0, -100.0)),
                     duration=1.0, log_rate=1000.0, max_position_error=math.inf)
    res = qt.simulate(sc)
    late = res.t >= 0.6
    m = sc.vehicle.mass
    # after the step: ẍ = F/m exactly (velocity linear in t)
    vx = res["vx"][late]
    np.testing.assert_allclose(np.diff(vx) / np.diff(res.t[late]), F[0] / m, rtol=1e-9)
    # before the step (the RK4 step ending at t_s already sees it at its last stage)
    assert np.abs(res["vx"][res.t < 0.5 - sc.dt / 2]).max() < 1e-12


def test_wind_without_drag_is_called_out():
    sc = _base(wind=WindModel(constant=(5.0, 0.0, 0.0)))
    assert any("no force" in w for w in sc.warnings())
    assert not any("no force" in w for w in sc.with_(aero=AeroParams.typical()).warnings())


ALL_DETERMINISTIC = dict(
    motors=MotorModel(0.02), aero=AeroParams.typical(),
    wind=WindModel(constant=(2.0, 1.0, 0.0), sinusoid=WindSinusoid((0.5, 0.0, 0.2), 1.3),
                   gust=WindGust((0.0, 1.5, 0.0), start=1.0, rise_time=0.8)),
    disturbance=Disturbance(force=DisturbanceProfile(amplitude=(0.1, 0.0, 0.05),
                                                     frequency=2.0),
                            torque=DisturbanceProfile(constant=(1e-3, 0.0, 0.0))))


@pytest.mark.parametrize("random", [False, True])
def test_fixed_step_and_adaptive_engines_agree_with_every_model_on(random):
    """Every deterministic model at once (and, with ``random``, turbulence and sensor noise,
    whose samples both engines take from the same streams at the same times)."""
    kw = dict(ALL_DETERMINISTIC)
    if random:
        kw["wind"] = WindModel(constant=(2.0, 1.0, 0.0), noise_dt=0.01,
                               dryden=DrydenParams(0.5, 0.5, 0.3, 20.0, 20.0, 5.0))
        kw["sensors"] = SensorModel(position_noise=1e-3, attitude_noise=1e-3)
    sc = _base(duration=3.0 if random else 5.0, **kw)
    a, r = qt.simulate(sc, engine="adaptive"), qt.simulate(sc, engine="rk4")
    assert a.status == r.status == 0
    n = min(len(a.t), len(r.t))
    np.testing.assert_allclose(a.t[:n], r.t[:n], atol=1e-12)
    gap = np.abs(a.x[:n, :12] - r.x[:n, :12]).max()
    assert gap < (1e-6 if random else 1e-7), gap


def test_models_change_the_run_and_off_means_off():
    base = qt.load_scenario("circle_rigid").with_(duration=5.0)
    ideal = qt.simulate(base)
    for name, model in (("aero", AeroParams.typical()), ("motors", MotorModel(0.03)),
                        ("sensors", SensorModel.motion_capture())):
        res = qt.simulate(base.with_(**{name: model}))
        assert np.abs(res.x[:, :12] - ideal.x[:, :12]).max() > 1e-6, name
    zero = qt.simulate(base.with_(aero=AeroParams()))  # every coefficient zero
    np.testing.assert_array_equal(zero.x, ideal.x)


def test_batch_of_one_with_models_equals_the_single_run():
    sc = _base(duration=2.0, seed=5, **ALL_DETERMINISTIC,
               sensors=SensorModel.motion_capture())
    b = qt.engines.run_batch([sc, qt.Scenario.paper(duration=2.0)])
    single = qt.metrics(qt.simulate(sc))
    assert b.metrics(0)["errors"]["x"]["rms"] == pytest.approx(single["errors"]["x"]["rms"],
                                                               rel=1e-12)
