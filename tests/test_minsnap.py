"""Minimum-snap references: waypoints, continuity, rest at the ends, optimality, closed loop."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.polynomial import Polynomial

import quadtrack as qt
from quadtrack.config import scenario_from_dict
from quadtrack.controllers import GeometricController
from quadtrack.minsnap import MinimumSnap
from quadtrack.references import SMOOTHSTEP9
from quadtrack.validation import ConfigError

WP = np.array([[0.0, 0.0, -1.0, 0.0], [2.0, 0.0, -2.0, 0.5], [2.0, 2.0, -2.5, 1.0],
               [0.0, 2.0, -2.0, 0.5], [0.0, 0.0, -1.0, 0.0]])
TIMES = np.array([0.0, 3.0, 5.0, 8.0, 12.0])


def _poly(ms: MinimumSnap, axis: int, seg: int) -> Polynomial:
    return Polynomial(ms.coeffs[axis, seg])


@pytest.mark.parametrize("degree", [7, 9, 11])
def test_passes_waypoints_exactly(degree):
    ms = MinimumSnap(WP, TIMES, degree=degree)
    assert np.abs(ms.evaluate(TIMES)[:, :, 0] - WP).max() < 1e-9
    # and the compiled kernel agrees with the coefficients inside a segment
    t = 4.2
    assert ms.at(t)[1, 2] == pytest.approx(_poly(ms, 1, 1).deriv(2)(t - 3.0), rel=1e-12)


@pytest.mark.parametrize("degree", [7, 9, 11])
def test_derivatives_continuous_at_interior_waypoints(degree):
    """Left and right limits agree for orders 0..6 (the promise); order 7 does jump."""
    ms = MinimumSnap(WP, TIMES, degree=degree)
    assert ms.continuity_order == 6
    jump7 = 0.0
    for j in range(1, len(TIMES) - 1):
        T = TIMES[j] - TIMES[j - 1]
        for a in range(4):
            for k in range(0, 8):
                left = _poly(ms, a, j - 1).deriv(k)(T)
                right = _poly(ms, a, j).deriv(k)(0.0)
                scale = 1.0 + abs(left)
                if k <= ms.continuity_order:
                    assert abs(left - right) < 1e-8 * scale, (j, a, k)
                else:
                    jump7 = max(jump7, abs(left - right))
    assert jump7 > 1e-3  # the spline is exactly C⁶, not smoother (measured 7 for degree 7)


@pytest.mark.parametrize("degree, rest", [(7, 3), (9, 4), (11, 4)])
def test_rest_at_the_ends(degree, rest):
    """Derivatives 1..rest vanish at both ends (one-sided limits of the polynomials)."""
    ms = MinimumSnap(WP, TIMES, degree=degree)
    assert ms.rest_order == rest
    Tlast = TIMES[-1] - TIMES[-2]
    for a in range(4):
        for k in range(1, rest + 1):
            assert abs(_poly(ms, a, 0).deriv(k)(0.0)) < 1e-9
            assert abs(_poly(ms, a, len(TIMES) - 2).deriv(k)(Tlast)) < 1e-9
    # degree ≥ 9: the held reference is C⁴ through the end points (the controllers need 4)
    if degree >= 9:
        ref = ms.evaluate([TIMES[0] - 1e-9, TIMES[0] + 1e-9, TIMES[-1] - 1e-9, TIMES[-1] + 1e-9])
        assert np.abs(ref[0] - ref[1]).max() < 1e-6 and np.abs(ref[2] - ref[3]).max() < 1e-6


def test_two_waypoints_degree9_is_the_smooth_step():
    """With K = 2 and degree 9 the constraints fix the polynomial: the C⁴ smooth step."""
    ms = MinimumSnap([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]], [0.0, 1.0])
    assert np.allclose(ms.coeffs[0, 0], SMOOTHSTEP9, atol=1e-8)


def test_first_order_optimality():
    """The snap cost is stationary along feasible directions: for a C^∞ polynomial δ that
    vanishes at every waypoint with derivatives 1..4 zero at the ends (degree 11 here),
    ∫ p⁽⁴⁾ δ⁽⁴⁾ dt = 0, while ∫ (δ⁽⁴⁾)² > 0 (so p + εδ costs more for every ε ≠ 0)."""
    w = np.array([[0.0], [1.5], [0.5]])
    t = np.array([0.0, 2.0, 3.5])
    ms = MinimumSnap(np.column_stack((w, np.zeros((3, 2)))), t, degree=11)
    delta = (Polynomial.fromroots([t[0]] * 5 + [t[1]] + [t[2]] * 5))
    inner, norm = 0.0, 0.0
    for j in range(2):
        p4 = _poly(ms, 0, j).deriv(4)
        d4 = Polynomial(delta(Polynomial([t[j], 1.0])).coef).deriv(4)  # δ in local time
        T = t[j + 1] - t[j]
        inner += (p4 * d4).integ()(T)
        norm += (d4 * d4).integ()(T)
    assert abs(inner) < 1e-8 * np.sqrt(norm * ms.snap_cost()[0])
    assert norm > 0.0


def test_yaw_default_and_validation():
    ms = MinimumSnap(WP[:, :3], TIMES, yaw=0.3)
    assert np.allclose(ms.evaluate(TIMES)[:, 3, 0], 0.3)
    for kwargs, field in [({"waypoints": [[0, 0], [1, 1]], "times": [0, 1]}, "waypoints"),
                          ({"waypoints": WP, "times": TIMES[:-1]}, "times"),
                          ({"waypoints": WP, "times": TIMES[::-1]}, "times"),
                          ({"waypoints": WP, "times": TIMES, "degree": 5}, "degree"),
                          ({"waypoints": [[0, 0, float("nan")], [1, 1, 1]], "times": [0, 1]},
                           "waypoints")]:
        with pytest.raises(ConfigError, match=field):
            MinimumSnap(**kwargs)


def test_closed_loop_on_minsnap_from_a_scenario_table():
    """A scenario file selects it by name ("minsnap"). Measured over 25 s from the first
    waypoint: geometric max error 1.4e-13 m; the paper law (rigid design) lags by up to
    1.37 m without feed-forward (its planar poles are slow) and ends 3e-3 m off; with
    feedforward, gamma_dot = 2 and estimator_init = "at_rest" it stays within 4.2e-4 m."""
    d = {"plant": {"model": "rigid"},
         "controller": {"type": "geometric"},
         "reference": {"type": "minsnap", "waypoints": WP.tolist(), "times": TIMES.tolist()},
         "initial": {"position": WP[0, :3].tolist()},
         "simulation": {"duration": 25.0}}
    sc = scenario_from_dict(d)
    assert isinstance(sc.reference, MinimumSnap)
    assert isinstance(sc.controller, GeometricController)

    def err(table):
        res = qt.simulate(scenario_from_dict({**d, "controller": table}))
        assert res.status_name == "completed"
        return np.linalg.norm(res.x[:, :3] - res.ref[:, :3, 0], axis=1)

    assert err({"type": "geometric"}).max() < 1e-9
    e = err({"type": "paper", "design": "rigid"})
    assert e.max() > 0.5 and e[-1] < 0.01
    e = err({"type": "paper", "design": "rigid", "feedforward": True, "gamma_dot": 2,
             "estimator_init": "at_rest"})
    assert e.max() < 2e-3
