"""User-written control laws for the tests and the benchmark: what a user would write, in
their own file, with the law protocol of quadtrack.controllers.user."""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def pd_law(t, y, xc, ref, veh, p, u, dxc):
    """PD on position with an attitude PD inner loop and an integral on z (1 state).

    a = ẍ_d + kp (x_d − x) + kd (ẋ_d − ẋ) (+ ki ∫ e_z on z); T = m (g − a_z)/(cφ cθ);
    small-angle attitude set points of the rigid body (NED): θ_d = −(cψ a_x + sψ a_y)/f,
    φ_d = (−sψ a_x + cψ a_y)/f with f = g − a_z; moments J (kpa e − kda Ω).
    p = (kp, kd, ki, kpa, kda, kpy, kdy)."""
    kp, kd, ki, kpa, kda, kpy, kdy = p[0], p[1], p[2], p[3], p[4], p[5], p[6]
    m, g = veh[0], veh[1]
    ax = ref[0, 2] + kp * (ref[0, 0] - y[0]) + kd * (ref[0, 1] - y[3])
    ay = ref[1, 2] + kp * (ref[1, 0] - y[1]) + kd * (ref[1, 1] - y[4])
    ez = ref[2, 0] - y[2]
    az = ref[2, 2] + kp * ez + kd * (ref[2, 1] - y[5]) + ki * xc[0]
    f = g - az
    psi = y[8]
    sp, cp = math.sin(psi), math.cos(psi)
    theta_d = -(cp * ax + sp * ay) / f
    phi_d = (-sp * ax + cp * ay) / f
    u[0] = m * f / (math.cos(y[6]) * math.cos(y[7]))
    epsi = math.atan2(math.sin(ref[3, 0] - psi), math.cos(ref[3, 0] - psi))
    u[1] = veh[2] * (kpa * (phi_d - y[6]) - kda * y[9])
    u[2] = veh[3] * (kpa * (theta_d - y[7]) - kda * y[10])
    u[3] = veh[4] * (kpy * epsi + kdy * (ref[3, 1] - y[11]))
    dxc[0] = ez


PD_GAINS = np.array([1.0, 1.8, 0.3, 60.0, 14.0, 16.0, 8.0])


@njit(cache=True)
def wrong_size_law(t, y, xc, ref, veh, p, u, dxc):
    """Writes two state derivatives: flown with n_states = 1 it writes beyond dxc."""
    u[0] = veh[0] * veh[1]
    u[1] = u[2] = u[3] = 0.0
    dxc[0] = 0.0
    dxc[1] = 0.0


@njit(cache=True)
def pd_law_summing(t, y, xc, ref, veh, p, u, dxc):
    """pd_law, plus a term written with np.sum over a slice of the state (exactly zero for a
    finite state): the lane engine's columns have no np.sum, so its runs fall back to the
    scalar batch kernel."""
    pd_law(t, y, xc, ref, veh, p, u, dxc)
    u[3] += 0.0 * np.sum(y[9:12])
