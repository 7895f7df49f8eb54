"""Disturbance rejection beyond the paper (controllers/rejection.py,
docs/disturbance-rejection.md): the added loops place exactly the poles asked for, a
constant push costs no steady error, the recommended configuration tracks an uncertain
vehicle, the law still never reads ż, and with the options off nothing changes."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import quadtrack as qt
from quadtrack.controllers.altitude import gamma_rates
from quadtrack.controllers.paper import (
    GUST_POLES,
    NOPT,
    NSTATE,
    O_AINT,
    O_DOB,
    O_KAPPA,
    O_PINT,
    O_ZDD,
    ROBUST_POLES,
    Measurement,
    paper_law_held,
    paper_law_output,
)
from quadtrack.controllers.rejection import altitude_integral_matrix, planar_matrix
from quadtrack.controllers.saturation import gamma_plus_inverse
from quadtrack.layout import IVZ, IXC, NXC
from quadtrack.model.aerodynamics import AeroParams
from quadtrack.model.disturbances import Disturbance, DisturbanceProfile
from quadtrack.model.motors import MotorModel
from quadtrack.model.rotations import attitude_trig
from quadtrack.model.sensors import SensorModel
from quadtrack.model.wind import DrydenParams, WindModel
from quadtrack.validation import ConfigError

ROOT = Path(__file__).resolve().parents[1]
VEH = qt.VehicleParams()
F = 0.5  # N, the constant push of the issue
EVERY = dict(feedforward=True, gamma_dot=2, yaw="exact", estimator_init="at_rest")
HOVER = qt.Scenario(reference=qt.Hover(position=(0.0, 0.0, -2.0)),
                    initial=qt.InitialState(position=(0.0, 0.0, -2.0)), duration=40.0)
CIRCLE = qt.load_scenario("circle_rigid")


def _paper(gains=None, **options) -> qt.PaperController:
    return qt.PaperController(gains=gains or qt.PaperGains(), options=qt.PaperOptions(**options))


def _pushed(sc: qt.Scenario, force) -> qt.Scenario:
    """The plant pushed by ``force`` (earth frame); the belief does not know of it."""
    return sc.with_(vehicle=sc.vehicle.replace(external_force=force))


def _mismatched(sc: qt.Scenario, mass: float, inertia: float) -> qt.Scenario:
    v = sc.vehicle
    return sc.with_(vehicle=v.replace(mass=v.mass * mass, Jxx=v.Jxx * inertia,
                                      Jyy=v.Jyy * inertia, Jzz=v.Jzz * inertia))


def _last10(res) -> float:
    e = qt.metrics(res)["errors"]
    return max(e[a]["last_10s_max"] for a in "xyz")


def _points(n: int) -> np.ndarray:
    return 3.0 * np.exp(1j * np.linspace(0.1, 6.0, n + 3))


def _same_polynomial(coeffs, poles) -> None:
    """Monic polynomial ``coeffs`` is Π(z − p): compared at points off the real axis (as
    tests/test_trust.py does; np.roots would lose digits on repeated poles)."""
    z = _points(len(poles))
    np.testing.assert_allclose(np.polyval(np.asarray(coeffs, dtype=float), z),
                               np.prod([z - p for p in poles], axis=0), rtol=1e-9)


def _same_characteristic_polynomial(A, poles) -> None:
    """det(zI − A) = Π(z − p) at points off the real axis (no eigenvalue solver)."""
    z = _points(len(poles))
    det = [np.linalg.det(w * np.eye(len(A)) - A) for w in z]
    np.testing.assert_allclose(det, np.prod([z - p for p in poles], axis=0), rtol=1e-9)


# --- the added loops: closed forms ------------------------------------------------------------
pole = st.floats(-5.0, -0.05)


@settings(max_examples=30, deadline=None)
@given(st.lists(pole, min_size=3, max_size=3), st.lists(pole, min_size=5, max_size=5), pole)
def test_closed_form_loops_place_the_requested_poles(alt, planar, obs):
    """from_poles → gains → the matrices of (R1)-(R5): characteristic roots = the poles."""
    g = qt.PaperGains.from_poles(altitude_integral=alt, planar_integral=planar,
                                 planar_observer=obs)
    _same_polynomial([1.0, g.kd, g.kp, g.ki], alt)
    _same_polynomial([1.0, g.Kj, g.Ka, g.Kd, g.Kp, g.Ki], planar)
    assert g.Gamma21 == pytest.approx(obs, rel=1e-12)
    est = (-1.5, -1.75, -2.5)  # Table 2's estimator, untouched
    A = altitude_integral_matrix(g.kp, g.kd, g.ki, g.Gamma11, g.Gamma12, g.Gamma13)
    _same_characteristic_polynomial(A, [*alt, *est])
    A = planar_matrix(g.Kp, g.Kd, g.Ka, g.Kj, g.Ki, g.Gamma21, integral=True, observer=True)
    _same_characteristic_polynomial(A, [*planar, obs])
    g4 = qt.PaperGains.from_poles(planar=planar[:4], planar_observer=obs)
    A = planar_matrix(g4.Kp, g4.Kd, g4.Ka, g4.Kj, g4.Ki, g4.Gamma21, observer=True)
    _same_characteristic_polynomial(A, [*planar[:4], obs])  # the observer moves no pole


@pytest.mark.parametrize("observer", [(-4.1,), (-4.1, -4.4), (-4.1, -4.4 + 0.5j, -4.4 - 0.5j)])
def test_linearised_law_has_exactly_the_requested_poles(observer):
    """The compiled law with every option on, linearised at hover with an independent rigid-
    body plant (eqs 6-7, 2, 4): its 20 (observer of order 1), 22 or 24 eigenvalues are the
    union of the requested poles (altitude cubic, estimator, planar quintic and observer per
    axis, yaw). σ = g/δ puts the hover at s = σδ, where γ+' = 1 and w = 1."""
    poles = dict(altitude_integral=(-1.1, -1.6, -2.1), estimator=(-2.6, -3.1, -3.6),
                 planar_integral=(-0.9, -1.3, -1.7, -2.3, -2.7), planar_observer=observer,
                 yaw=(-1.2, -1.9))
    ctrl = qt.PaperController(gains=qt.PaperGains.from_poles(sigma=VEH.gravity / 1.02,
                                                             delta=1.02, **poles),
                              options=qt.PaperOptions.robust(observer_order=len(observer)))
    m, J = VEH.mass, np.array([VEH.Jxx, VEH.Jyy, VEH.Jzz])
    ref = qt.Hover(position=(0.3, -0.2, -2.0)).at(0.0)

    def f(x):
        u, dxc = ctrl.command(Measurement.from_state(x[:12]), x[12:], ref, VEH)
        sf, cf, st_, ct = np.sin(x[6]), np.cos(x[6]), np.sin(x[7]), np.cos(x[7])
        sp, cp = np.sin(x[8]), np.cos(x[8])
        p, q, r = x[9:12]
        acc = -(u[0] / m) * np.array([cp * st_ * cf + sp * sf, sp * st_ * cf - cp * sf, ct * cf])
        acc[2] += VEH.gravity
        eps_dot = [p + (sf * q + cf * r) * st_ / ct, cf * q - sf * r, (sf * q + cf * r) / ct]
        om_dot = (u[1:] - np.cross(x[9:12], J * x[9:12])) / J
        return np.concatenate([x[3:6], acc, eps_dot, om_dot, dxc])

    assert ctrl.n_states == 6 + 2 * len(observer) <= NXC
    x0 = np.zeros(IXC + ctrl.n_states)
    x0[:3] = ref[:3, 0]
    x0[IXC:] = ctrl.initial_state(x0[:12], ref, VEH)[:ctrl.n_states]
    assert np.abs(f(x0)).max() < 1e-12  # an equilibrium
    h = 1e-6
    A = np.column_stack([(f(x0 + h * e) - f(x0 - h * e)) / (2 * h) for e in np.eye(len(x0))])
    want = [*poles["altitude_integral"], *poles["estimator"], *poles["planar_integral"],
            *poles["planar_integral"], *observer, *observer, *poles["yaw"]]
    eig = np.linalg.eigvals(A)
    key = lambda z: (round(z.real, 3), round(z.imag, 3))  # noqa: E731
    np.testing.assert_allclose(sorted(eig, key=key), sorted(np.array(want, complex), key=key),
                               atol=1e-4)


def test_estimated_zddot_removes_the_gamma_ddot_bias():
    """(R6): at a hover where the vehicle needs γ+ = G ≠ g − z̈_d (a wrong mass), with the
    estimator at its equilibrium (ξ = 0 for the lumped vertical acceleration), the model
    form of z̈1 gives γ̈+ = γ+'(k_p − k_dΓ11 − Γ12)(g − G) (≈ −31 m/s⁴ at +10 % mass); the
    estimated form gives 0."""
    g = qt.PaperGains()
    G = 1.1 * VEH.gravity
    dgam, ddgam = 0.997, -0.01
    args = (0.0, 0.0, -G, 0.0, G, dgam, ddgam, VEH.gravity, 0.0, 0.0, g.kp, g.kd, g.Gamma11,
            g.Gamma12, g.Gamma13, 2, 0.0, 0.0)
    gdot, gddot = gamma_rates(*args, False)
    assert gdot == 0.0
    assert gddot == pytest.approx(dgam * (g.kp - g.kd * g.Gamma11 - g.Gamma12)
                                  * (VEH.gravity - G), rel=1e-12)
    assert gddot == pytest.approx(-31.4, abs=0.1)
    assert gamma_rates(*args, True) == (0.0, 0.0)


# --- constant pushes -----------------------------------------------------------------------------
def test_horizontal_push_costs_no_steady_error_with_the_observer():
    """0.5 N along x at hover: the paper's law settles K_a d/K_p off (9.19 m, d = F/m); the
    observer (R4) or the integral (R3) bring it under 1 cm."""
    plain = qt.simulate(_pushed(HOVER, (F, 0.0, 0.0)))
    g = qt.PaperGains()
    assert plain.errors()["x"][-1] == pytest.approx(g.Ka * F / VEH.mass / g.Kp, rel=1e-4)
    obs = qt.simulate(_pushed(HOVER.with_(controller=_paper(planar_observer=True)),
                              (F, 0.0, 0.0)))
    assert obs.status_name == "completed" and _last10(obs) < 1e-3
    gi = qt.PaperGains.from_poles(planar_integral=(-0.75, -1.0, -1.25, -1.5, -0.5))
    integ = qt.simulate(_pushed(HOVER.with_(controller=_paper(gi, planar_integral=True)),
                                (F, 0.0, 0.0)))
    assert integ.status_name == "completed" and _last10(integ) < 1e-3


@pytest.mark.parametrize("fz", [F, -F])
def test_vertical_push_steady_error_is_the_gamma_shape_and_the_integral_removes_it(fz):
    """The estimator (12) already rejects a constant vertical acceleration (σ11 estimates it);
    what is left is z1* = (γ+⁻¹(a) − a)/k_p for the vertical specific thrust a = g + F/m the
    vehicle needs (2.96e-5 m pushed down, −1.55e-3 m pushed up); the altitude integral (R2)
    removes it."""
    g = qt.PaperGains()
    a = VEH.gravity + fz / VEH.mass
    want = (gamma_plus_inverse(a, g.sigma, g.delta, 0) - a) / g.kp
    plain = qt.simulate(_pushed(HOVER, (0.0, 0.0, fz)))
    assert plain.errors()["z"][-1] == pytest.approx(want, rel=1e-6)
    integ = qt.simulate(_pushed(HOVER.with_(controller=_paper(altitude_integral=True)),
                                (0.0, 0.0, fz)))
    assert abs(integ.errors()["z"][-1]) < 1e-6 and _last10(integ) < 1e-4


@pytest.mark.parametrize("force", [(F, 0.0, 0.0), (0.0, 0.0, F)])
@pytest.mark.parametrize("control", ["continuous", "zoh"])
def test_recommended_configuration_on_the_pushed_circle(force, control):
    """The circle of scenarios/circle_rigid.toml pushed by 0.5 N: under 1 cm over the last
    10 s with PaperController.robust() (also at a 100 Hz zero-order hold); metres without
    for the horizontal push."""
    sc = CIRCLE.with_(control=control, control_rate=100.0)
    res = qt.simulate(_pushed(sc.with_(controller=qt.PaperController.robust()), force))
    assert qt.metrics(res)["outcome"] == "settled" and _last10(res) < 0.01
    if force[0] and control == "continuous":
        assert _last10(qt.simulate(_pushed(sc, force))) > 5.0


# --- uncertain vehicle ---------------------------------------------------------------------------
@pytest.mark.parametrize("mass,inertia", [(0.8, 0.7), (0.8, 1.3), (1.2, 0.7), (1.2, 1.3)])
def test_recommended_configuration_tracks_an_uncertain_vehicle(mass, inertia):
    """True vehicle ±20 % mass, ±30 % inertia against the belief: the circle's last-10-s
    error stays under 5 cm (measured ≈ 1.2 mm)."""
    res = qt.simulate(_mismatched(CIRCLE.with_(controller=qt.PaperController.robust()), mass,
                                  inertia))
    assert qt.metrics(res)["outcome"] == "settled" and _last10(res) < 0.05


def test_every_option_is_fragile_and_the_estimated_zddot_is_not():
    """"Every option" (rigid_all's options) on the circle with a 20 % heavier vehicle: the
    model form of z̈1 biases γ̈+ and the planar loop loses stability; with zddot =
    "estimated" the same options complete with a bounded error."""
    heavy = _mismatched(CIRCLE, 1.2, 1.0)
    every = qt.simulate(heavy.with_(controller=_paper(**EVERY)))
    assert qt.metrics(every)["outcome"] != "settled" and qt.metrics(every)["errors"]["x"][
        "peak"] > 10.0
    fixed = qt.simulate(heavy.with_(controller=_paper(**EVERY, zddot="estimated")))
    assert fixed.status_name == "completed" and _last10(fixed) < 1.0


# --- the law still never reads ż, and the options off change nothing ----------------------------
@pytest.mark.parametrize(("order", "lag"), [(1, False), (2, False), (3, False), (2, True)])
def test_law_with_every_option_never_reads_vz(order, lag):
    """Changing only ż = x[5] changes neither the command nor any controller-state
    derivative, for continuous control and for the zero-order-hold path, with the
    horizontal observer of each order (and with the lagged thrust of R10)."""
    ctrl = qt.PaperController(
        gains=qt.PaperGains.from_poles(**{**ROBUST_POLES,
                                          "planar_observer": (-5.0, -6.0, -7.0)[:order]}),
        options=qt.PaperOptions.robust(observer_order=order, thrust_lag=lag))
    C, O = ctrl.param_array(VEH), ctrl.option_array()
    rng = np.random.default_rng(1)
    for _ in range(20):
        x = np.zeros(IXC + NXC)
        x[:12] = rng.normal(0, [3, 3, 3, 1, 1, 1, 0.4, 0.4, 1, 0.5, 0.5, 0.5])
        x[IXC:] = rng.normal(0, 2, NXC)
        ref = qt.PaperTrajectory().at(rng.uniform(0, 30))
        # altitude error and estimator states small enough that γ+ is not saturated to the
        # last bit (there w(s) = sech² = 0 exactly and η_z' = 0 is right, not unused)
        x[2] = ref[2, 0] + rng.normal(0, 0.05)
        at_rest = np.array([ref[2, 1], ref[2, 2] - VEH.gravity, 0.0])
        x[IXC:IXC + 3] = at_rest + rng.normal(0, 0.05, 3)
        outs = []
        for vz in (x[IVZ], x[IVZ] + 7.3):
            x[IVZ] = vz
            u, dx, dx_held = np.zeros(4), np.zeros(len(x)), np.zeros(len(x))
            paper_law_output(0.0, x, attitude_trig(x[6], x[7], x[8]), ref, C, O, u, dx)
            paper_law_held(0.0, x, x, ref, u, C, O, dx_held)
            outs.append((u, dx[IXC:], dx_held[IXC:]))
        for a, b in zip(outs[0], outs[1], strict=True):
            np.testing.assert_array_equal(a, b)
        assert np.all(outs[0][1][:ctrl.n_states] != 0.0)  # every state is in use
        assert np.all(outs[0][1][ctrl.n_states:] == 0.0)  # and no other


def test_options_off_leave_the_law_as_it_was():
    """Defaults: the new option slots are 0, three states, and the law neither reads the
    free slots x[15:20] nor writes their derivatives (tests/test_golden.py checks the runs
    bit for bit)."""
    ctrl = qt.PaperController()
    o = ctrl.option_array()
    assert len(o) == NOPT and all(o[k] == 0 for k in (O_AINT, O_PINT, O_DOB, O_ZDD, O_KAPPA))
    assert ctrl.n_states == NSTATE and ctrl.state_names == ("zhat2", "sigma11", "sigma12")
    assert qt.PaperController.robust().state_names[NSTATE:] == (
        "eta_z", "eta_x", "eta_y", "zeta_x", "zeta_y")
    rng = np.random.default_rng(2)
    for opts in (qt.PaperOptions(), qt.PaperOptions(**EVERY), qt.PaperOptions.published()):
        ctrl = qt.PaperController(options=opts)
        meas = Measurement.from_state(rng.normal(0, 0.3, 12))
        ref = qt.PaperTrajectory().at(3.0)
        xc = np.concatenate([rng.normal(0, 2, 3), np.zeros(5)])
        u0, d0 = ctrl.command(meas, xc, ref)
        xc[3:] = rng.normal(0, 5, 5)
        u1, d1 = ctrl.command(meas, xc, ref)
        np.testing.assert_array_equal(u0, u1)
        np.testing.assert_array_equal(d0, d1)
        assert np.all(d0[NSTATE:] == 0.0)
        np.testing.assert_array_equal(ctrl.command(meas, xc[:3], ref)[1], d0[:3])


def test_integral_loops_must_be_hurwitz():
    with pytest.raises(ConfigError, match="controller.gains.ki"):
        qt.PaperController(gains=qt.PaperGains(ki=9.0),  # > k_d k_p = 8.53
                           options=qt.PaperOptions(altitude_integral=True))
    qt.PaperController(gains=qt.PaperGains(ki=9.0))  # not used: not checked
    with pytest.raises(ConfigError, match="controller.gains.Ki"):
        qt.PaperController(gains=qt.PaperGains(Ki=-0.01),
                           options=qt.PaperOptions(planar_integral=True))
    with pytest.raises(ConfigError, match="Gamma21"):
        qt.PaperController(gains=qt.PaperGains(Gamma21=0.5),
                           options=qt.PaperOptions(planar_observer=True))
    with pytest.raises(ConfigError, match="not both"):
        qt.PaperGains.from_poles(altitude=(-1, -2), altitude_integral=(-1, -2, -3))
    with pytest.raises(ConfigError, match="planar_integral"):
        qt.PaperGains.from_poles(planar_integral=(-1, -2, -3, -4))


def test_the_documented_scenario_file_is_the_recommended_configuration(tmp_path):
    """docs/disturbance-rejection.md's TOML example loads and is PaperController.robust()."""
    doc = (ROOT / "docs" / "disturbance-rejection.md").read_text(encoding="utf-8")
    block = re.search(r"```toml\n(.*?)```", doc, re.S).group(1)
    tomllib.loads(block)
    path = tmp_path / "circle_robust.toml"
    path.write_text(block, encoding="utf-8")
    sc = qt.load_scenario(str(path))
    robust = qt.PaperController.robust()
    assert sc.controller.options == robust.options
    np.testing.assert_allclose(sc.controller.gains.to_array(), robust.gains.to_array(),
                               rtol=1e-12)
    assert robust.gains == qt.PaperGains.from_poles(**ROBUST_POLES)


def test_packaged_rejection_scenarios_rerun_the_readme_cells():
    """circle_robust is PaperController.robust() on circle_rigid; under the 0.5 N push of
    robust_push its steady error is below 1 cm (the issue's goal; the plain law: 9.2 m);
    robust_dryden is the same with moderate Dryden turbulence and completes."""
    robust = qt.load_scenario("circle_robust")
    assert robust.controller == qt.PaperController.robust()
    assert robust.vehicle == CIRCLE.vehicle
    assert robust.reference.describe() == CIRCLE.reference.describe()
    push = qt.load_scenario("robust_push")
    assert push.vehicle.external_force == (0.5, 0.0, 0.0)
    assert push.belief.external_force == (0.0, 0.0, 0.0)  # the controller does not know of it
    res = qt.simulate(push)
    assert res.status_name == "completed" and _last10(res) < 0.01
    plain = qt.simulate(push.with_(controller=qt.PaperController()))
    assert _last10(plain) > 5.0
    gusty = qt.load_scenario("robust_dryden")
    assert gusty.wind.dryden is not None and gusty.aero.c_Dx > 0.0
    assert qt.simulate(gusty.with_(duration=5.0)).status_name == "completed"


# --- the observer of order 2 and 3 (R8)-(R9) ---------------------------------------------------
def _push_to_error(g: qt.PaperGains, order: int, w: float) -> float:
    """|X1/d|(jω) of one planar axis from the closed form (rejection.planar_matrix): the
    law's X3, X4, v are off by e_1, e_2, e_3 (R9), with e_k = −d⁽ᵏ⁻¹⁾ for the k > n the
    observer does not estimate, and the chain of (R8) is driven by e_(n+1) = −d⁽ⁿ⁾."""
    A = planar_matrix(g.Kp, g.Kd, g.Ka, g.Kj, g.Ki, g.Gamma21, integral=True, observer=True,
                      g22=g.Gamma22, g23=g.Gamma23, order=order)
    s = 1j * w
    b = np.zeros(len(A), complex)
    b[-1] = -(s ** order)  # into ė_n
    b[4] = sum(c * s ** (k - 1) for k, c in zip((1, 2, 3), (g.Ka, g.Kj, 1.0), strict=True)
               if k > order)  # into Ẋ4 = … − K_a e_1 − K_j e_2 − e_3
    x = np.linalg.solve(s * np.eye(len(A)) - A, b)
    return abs(x[1])  # X1 (after the integral state)


@pytest.mark.parametrize("order", [1, 2, 3])
def test_varying_push_error_matches_the_observer_closed_form(order):
    """A sinusoidal push (0.2 N at 0.5 rad/s along x, the circle's frequency) at hover: the
    steady x error of the compiled closed loop is the closed form's |X1/d(jω)| · F/m within
    3 %, and each order of (R8) divides it (order 1 leaves (K_j s + s²)d in the error)."""
    poles = {**ROBUST_POLES, "planar_observer": (-5.0, -5.0, -5.0)[:order]}
    g = qt.PaperGains.from_poles(**poles)
    ctrl = qt.PaperController(gains=g, options=qt.PaperOptions.robust(observer_order=order))
    F0, w = 0.2, 0.5
    sc = HOVER.with_(controller=ctrl, duration=60.0, disturbance=Disturbance(
        force=DisturbanceProfile(amplitude=(F0, 0.0, 0.0), frequency=w)))
    res = qt.simulate(sc)
    assert res.status_name == "completed"
    late = res.t >= 60.0 - 2 * (2 * np.pi / w)  # the last two periods
    ex = res.x[late, 0]
    got = 0.5 * (ex.max() - ex.min())
    want = _push_to_error(g, order, w) * F0 / VEH.mass
    assert got == pytest.approx(want, rel=0.03)
    if order > 1:
        lower = qt.PaperGains.from_poles(**{**poles, "planar_observer": (-5.0,) * (order - 1)})
        assert want < 0.35 * _push_to_error(lower, order - 1, w)


def test_observer_of_order_n_has_its_poles_and_needs_a_hurwitz_polynomial():
    """from_poles with 2 or 3 observer poles gives Γ21…Γ2n whose polynomial
    λⁿ − Γ21λⁿ⁻¹ − … − Γ2n has them as roots; the closed loop is block triangular (the
    observer moves no planar pole); a non-Hurwitz set is refused naming the gains."""
    for obs in ((-3.0, -4.0), (-3.0, -4.0 + 1.0j, -4.0 - 1.0j)):
        g = qt.PaperGains.from_poles(planar_integral=(-1.5, -1.75, -2.0, -2.25, -1.0),
                                     planar_observer=obs)
        n = len(obs)
        _same_polynomial([1.0, *(-np.array([g.Gamma21, g.Gamma22, g.Gamma23][:n]))], obs)
        A = planar_matrix(g.Kp, g.Kd, g.Ka, g.Kj, g.Ki, g.Gamma21, integral=True,
                          observer=True, g22=g.Gamma22, g23=g.Gamma23, order=n)
        _same_characteristic_polynomial(A, [-1.5, -1.75, -2.0, -2.25, -1.0, *obs])
        qt.PaperController(gains=g, options=qt.PaperOptions.robust(observer_order=n))
    with pytest.raises(ConfigError, match="Gamma21, Gamma22, Gamma23"):
        qt.PaperController(gains=qt.PaperGains(Gamma21=-3.0, Gamma22=-1.0, Gamma23=-50.0),
                           options=qt.PaperOptions.robust(observer_order=3))
    with pytest.raises(ConfigError, match="controller.observer_order"):
        qt.PaperOptions(observer_order=4)
    with pytest.raises(ConfigError, match="planar_observer"):
        qt.PaperGains.from_poles(planar_observer=(-1.0, -2.0, -3.0, -4.0))


def test_gust_poles_cut_the_turbulence_error_tenfold():
    """scenarios/gusts_dryden.toml is robust_dryden flown with ``PaperController.gusts()``
    (GUST_POLES, the observer of order 2, the lagged thrust of R10); on the same turbulence
    (seed 1) its last-10-s error is under a fifth of the robust configuration's (measured
    0.022 m against 0.31 m) and the run settles."""
    gust = qt.load_scenario("gusts_dryden")
    assert gust.controller == qt.PaperController.gusts()
    assert gust.controller == qt.PaperController(
        gains=qt.PaperGains.from_poles(**GUST_POLES),
        options=qt.PaperOptions.robust(observer_order=2, thrust_lag=True))
    robust = qt.load_scenario("robust_dryden")
    for f in ("vehicle", "wind", "aero", "seed", "duration", "initial"):
        assert getattr(gust, f) == getattr(robust, f)
    assert gust.reference.describe() == robust.reference.describe()
    r_gust = qt.simulate(gust.with_(seed=1))
    r_rob = qt.simulate(robust.with_(seed=1))
    assert qt.metrics(r_gust)["outcome"] == "settled"
    assert _last10(r_gust) < 0.2 * _last10(r_rob)


@pytest.mark.parametrize(("mass", "inertia"), [(0.8, 1.3), (1.2, 0.7)])
def test_gust_poles_hold_the_circle_with_every_mismatch_at_once(mass, inertia):
    """Issue 11's goal case: the gusts configuration on the circle in moderate Dryden
    turbulence with the mass and inertia off, a 30 ms motor lag and a 10 ms measurement delay
    at once settles, its last-10-s error under 5 cm (seed 5; measured 4.2 and 2.9 cm, the
    worst of 12 seeds ≤ 4.2 cm on every corner). Without the lagged thrust (R10) the same poles
    reach the tilt limit on the lighter vehicle, and so did the configuration before them
    (observer of order 3 at −10, altitude poles 2.5× the robust ones)."""
    sc = gust_circle_everything(mass, inertia, seed=5)
    r = qt.simulate(sc)
    assert qt.metrics(r)["outcome"] == "settled"
    assert _last10(r) < 0.05
    if mass < 1.0:
        plain = sc.with_(controller=qt.PaperController.gusts(thrust_lag=False))
        assert qt.simulate(plain).status_name == "tilt_limit"


@pytest.mark.parametrize("control", [("continuous", None), ("zoh", 100.0)])
def test_thrust_lag_state_is_the_thrust_the_motors_deliver(control):
    """(R10) with the motors' lag believed right (τ̂_m = τ_m = 30 ms): the law's lagged thrust
    f starts at the first command and follows the thrust the rotors deliver, T_T/m (their
    lag acts on the speeds, T ∝ ω²), to within 1 % of the command's own distance from it
    once the start's transient is over (t ≥ 0.5 s; measured 2.3e-4 against 0.074 m/s²),
    continuous and sampled at 100 Hz."""
    mode, rate = control
    sc = qt.load_scenario("circle_rigid").with_(
        controller=qt.PaperController.robust(thrust_lag=True), motors=MotorModel(0.03),
        duration=10.0, control=mode, **({"control_rate": rate} if rate else {}))
    r = qt.simulate(sc)
    df = r.to_pandas()
    m = sc.vehicle.mass
    f, flown, cmd = (df["thrust_lagged"].to_numpy(), df["thrust"].to_numpy() / m,
                     df["thrust_cmd"].to_numpy() / m)
    assert r.status_name == "completed"
    assert f[0] == cmd[0]
    late = df.index.to_numpy() >= 0.5
    assert np.abs(f - flown)[late].max() < 0.01 * np.abs(cmd - flown)[late].max()


def test_thrust_lag_is_validated():
    with pytest.raises(ConfigError, match="controller.thrust_lag"):
        qt.PaperOptions(planar_observer=True, observer_order=3, thrust_lag=True)
    with pytest.raises(ConfigError, match="controller.gains.tau_m"):
        qt.PaperGains(tau_m=0.0)
    assert qt.PaperOptions(thrust_lag=True).n_states == 11
    assert qt.PaperController.gusts().state_names[10] == "thrust_lagged"


def gust_circle_everything(mass: float, inertia: float, seed: int) -> qt.Scenario:
    """circle_rigid flown with ``PaperController.gusts()``, mass × ``mass``, inertia ×
    ``inertia``, 30 ms motor lag, 10 ms delay (1 kHz hold) and moderate Dryden at 5 m in a
    3 m/s mean wind through ``AeroParams.typical()`` (the cases of scripts/rejection_numbers)."""
    sc = qt.load_scenario("circle_rigid").with_(controller=qt.PaperController.gusts())
    v = sc.vehicle
    return sc.with_(
        vehicle=v.replace(mass=v.mass * mass, Jxx=v.Jxx * inertia, Jyy=v.Jyy * inertia,
                          Jzz=v.Jzz * inertia),
        motors=MotorModel(0.03), control="zoh", control_rate=1000.0,
        sensors=SensorModel(delay_periods=10), aero=AeroParams.typical(), seed=seed,
        wind=WindModel(constant=(3.0, 0.0, 0.0), dryden=DrydenParams.preset("moderate", 5.0)))


@pytest.mark.parametrize(("rate", "tol"), [(1000.0, 0.01), (100.0, 0.03)])
def test_sampled_observer_of_order_3_rejects_like_the_continuous_one(rate, tol):
    """Under a zero-order hold the observer of order 3 is integrated from the tick's
    estimates (paper_state_derivative): on the sinusoidal push of the test above its steady
    x error stays within 1 % (1 kHz) and 3 % (100 Hz) of the continuous closed form
    (measured: −0.12 % and −1.1 %, 2.0 mm)."""
    poles = {**ROBUST_POLES, "planar_observer": (-5.0, -5.0, -5.0)}
    g = qt.PaperGains.from_poles(**poles)
    ctrl = qt.PaperController(gains=g, options=qt.PaperOptions.robust(observer_order=3))
    F0, w = 0.2, 0.5
    sc = HOVER.with_(controller=ctrl, duration=60.0, control="zoh", control_rate=rate,
                     disturbance=Disturbance(force=DisturbanceProfile(amplitude=(F0, 0.0, 0.0),
                                                                      frequency=w)))
    res = qt.simulate(sc)
    assert res.status_name == "completed"
    ex = res.x[res.t >= 60.0 - 2 * (2 * np.pi / w), 0]
    got = 0.5 * (ex.max() - ex.min())
    want = _push_to_error(g, 3, w) * F0 / VEH.mass
    assert got == pytest.approx(want, rel=tol)
