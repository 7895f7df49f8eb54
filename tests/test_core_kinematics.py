"""Attitude kinematics (eqs 3-4) and the rotor mixer (eq 8)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from quadtrack import VehicleParams
from quadtrack.model.actuator import actuate, allocation_priority
from quadtrack.model.rotations import (
    euler_rate_matrix,
    euler_rate_matrix_inv,
    euler_rates,
    euler_rates_dot_drift,
    rotation_matrix,
    wrap_angle,
)
from quadtrack.model.rotors import (
    squared_speeds_from_wrench,
    wrench_from_squared_speeds,
)

angle = st.floats(-3.0, 3.0)
tilt = st.floats(-1.4, 1.4)


def _rx(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, s], [0, -s, c]])


def _ry(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, -s], [0, 1, 0], [s, 0, c]])


def _rz(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, s, 0], [-s, c, 0], [0, 0, 1]])


def _hat(w):
    return np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])


@given(angle, tilt, angle)
def test_rotation_is_orthonormal_zyx_composition(phi, theta, psi):
    R = rotation_matrix(phi, theta, psi)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-12)
    # earth → body: yaw, then pitch, then roll (frame rotations)
    np.testing.assert_allclose(R, _rx(phi) @ _ry(theta) @ _rz(psi), atol=1e-12)
    # third column is gravity's direction in the body frame (eq 7)
    np.testing.assert_allclose(R[:, 2], [-math.sin(theta), math.cos(theta) * math.sin(phi),
                                         math.cos(theta) * math.cos(phi)], atol=1e-12)


@given(angle, tilt)
def test_w_inverse(phi, theta):
    W = euler_rate_matrix(phi, theta)
    np.testing.assert_allclose(euler_rate_matrix_inv(phi, theta) @ W, np.eye(3), atol=1e-9)


@settings(max_examples=50)
@given(angle, tilt, angle, st.floats(-2, 2), st.floats(-2, 2), st.floats(-2, 2))
def test_euler_rates_match_rotation_derivative(phi, theta, psi, p, q, r):
    """With ε̇ = W⁻¹Ω, Ṙ = −[Ω]× R for R earth → body (finite differences of R(ε(t)))."""
    eps = np.array([phi, theta, psi])
    ed = np.array(euler_rates(phi, theta, p, q, r))
    np.testing.assert_allclose(ed, euler_rate_matrix_inv(phi, theta) @ [p, q, r], atol=1e-12)
    h = 1e-6
    Rp = rotation_matrix(*(eps + h * ed))
    Rm = rotation_matrix(*(eps - h * ed))
    Rdot = (Rp - Rm) / (2 * h)
    R = rotation_matrix(*eps)
    np.testing.assert_allclose(Rdot, -_hat([p, q, r]) @ R, atol=1e-6 * (1 + np.abs(ed).max()))


@settings(max_examples=50)
@given(angle, tilt, st.floats(-2, 2), st.floats(-2, 2), st.floats(-2, 2))
def test_euler_rate_drift_is_derivative_of_w_inverse(phi, theta, p, q, r):
    """(d/dt W⁻¹)Ω along ε̇ = W⁻¹Ω, checked by central differences."""
    fd, td, _ = euler_rates(phi, theta, p, q, r)
    h = 1e-6
    Wp = euler_rate_matrix_inv(phi + h * fd, theta + h * td)
    Wm = euler_rate_matrix_inv(phi - h * fd, theta - h * td)
    expected = (Wp - Wm) / (2 * h) @ np.array([p, q, r])
    scale = 1 + np.abs(expected).max()
    np.testing.assert_allclose(euler_rates_dot_drift(phi, theta, p, q, r), expected,
                               atol=1e-5 * scale)


def test_wrap_angle():
    assert wrap_angle(3 * math.pi / 2) == pytest.approx(-math.pi / 2)
    assert wrap_angle(-0.1) == pytest.approx(-0.1)
    assert abs(wrap_angle(2 * math.pi + 0.2) - 0.2) < 1e-12


@given(st.lists(st.floats(0, 1e4), min_size=4, max_size=4))
def test_mixer_round_trip(w2):
    veh = VehicleParams().to_array()
    u = np.empty(4)
    back = np.empty(4)
    wrench_from_squared_speeds(np.array(w2), veh, u)
    squared_speeds_from_wrench(u, veh, back)
    np.testing.assert_allclose(back, w2, atol=1e-9 * (1 + max(w2)))


@given(st.floats(0.05, 50.0), st.floats(1e-4, 1.0), st.floats(1e-4, 1.0), st.floats(1e-4, 1.0),
       st.floats(0.02, 2.0), st.floats(0.05, 5.0), st.floats(0.005, 0.5))
def test_vehicle_block_packs_the_exact_reciprocals(m, jx, jy, jz, arm, ct, cq):
    """The block's reciprocals (layout: V_IM …) are the IEEE quotients of its parameters,
    the ones the compiled code divided at every evaluation before they were packed, and
    the mixer's inverse with them inverts the forward mixer."""
    from quadtrack.layout import V_IJXX, V_IJYY, V_IJZZ, V_IKL2, V_IKQ4, V_IKT4, V_IM
    v = VehicleParams(mass=m, Jxx=jx, Jyy=jy, Jzz=jz, arm=arm, C_T=ct, C_Q=cq)
    a = v.to_array()
    kt, kq = v.k_t, v.k_q
    assert a[V_IM] == 1.0 / m and a[V_IJXX] == 1.0 / jx and a[V_IJYY] == 1.0 / jy
    assert a[V_IJZZ] == 1.0 / jz and a[V_IKT4] == 1.0 / (4.0 * kt)
    assert a[V_IKL2] == 1.0 / (2.0 * arm * kt) and a[V_IKQ4] == 1.0 / (4.0 * kq)
    u, back = np.empty(4), np.empty(4)
    w2 = np.array([900.0, 1600.0, 2500.0, 400.0])
    wrench_from_squared_speeds(w2, a, u)
    squared_speeds_from_wrench(u, a, back)
    np.testing.assert_allclose(back, w2, rtol=1e-12)


def test_allocation_priority_is_the_true_vehicles_mode():
    assert allocation_priority(VehicleParams().to_array())  # the default firmware
    assert not allocation_priority(VehicleParams(allocation="clip").to_array())


def test_mixer_layout_and_hover():
    v = VehicleParams()
    veh = v.to_array()
    kt = 0.5 * math.pi * 0.15**4 * 1.0
    assert v.k_t == pytest.approx(kt)
    u = np.empty(4)
    # rotor 3 alone (−y_b) rolls right: L > 0; rotor 2 alone (+x_b) pitches up: M > 0
    wrench_from_squared_speeds(np.array([0, 0, 1.0, 0]), veh, u)
    assert u[1] == pytest.approx(v.arm * kt) and u[2] == 0 and u[3] > 0
    wrench_from_squared_speeds(np.array([0, 1.0, 0, 0]), veh, u)
    assert u[2] == pytest.approx(v.arm * kt) and u[1] == 0 and u[3] < 0
    # hover: four equal rotors at the hover speed carry m g
    w = v.hover_rotor_speed
    wrench_from_squared_speeds(np.full(4, w * w), veh, u)
    assert u[0] == pytest.approx(v.mass * v.gravity, rel=1e-12)
    np.testing.assert_allclose(u[1:], 0, atol=1e-15)
    assert w == pytest.approx(47.78, abs=0.01)


def test_rotor_limits_clip_and_wrench_is_that_of_clipped_rotors():
    v = VehicleParams(omega_min=10.0, omega_max=60.0)
    P = v.to_array()
    u_cmd = np.array([12.0, 0.3, -0.2, 0.01])  # far beyond what 60 rad/s rotors give
    omega, u_act = np.empty(4), np.empty(4)
    actuate(u_cmd, P, P, omega, u_act, True, allocation_priority(P))
    assert np.all(omega <= 60.0) and np.all(omega >= 10.0)
    expected = np.empty(4)
    wrench_from_squared_speeds(omega**2, P, expected)
    np.testing.assert_allclose(u_act, expected, rtol=1e-12, atol=1e-15)
    assert u_act[0] < u_cmd[0]
    # without limits the actuator is ideal: the wrench passes unchanged
    Pf = VehicleParams().to_array()
    actuate(u_cmd, Pf, Pf, omega, u_act, True, allocation_priority(Pf))
    np.testing.assert_allclose(u_act, u_cmd, rtol=1e-12, atol=1e-15)


def test_belief_mismatch_changes_produced_wrench():
    """The computer allocates with its belief of k_T; the rotors act with the true one."""
    true = VehicleParams(C_T=0.45).to_array()
    belief = VehicleParams().to_array()
    u_cmd = np.array([7.0, 0.0, 0.0, 0.0])
    omega, u_act = np.empty(4), np.empty(4)
    actuate(u_cmd, belief, true, omega, u_act, True, allocation_priority(true))
    assert u_act[0] == pytest.approx(7.0 * 0.45 / 0.5, rel=1e-12)


def test_vehicle_validation_names_field():
    with pytest.raises(ValueError, match="vehicle.mass"):
        VehicleParams(mass=-1)
    with pytest.raises(ValueError, match="omega_min"):
        VehicleParams(omega_min=100, omega_max=50)
