"""Reference trajectories: exact derivatives up to order 4."""

from __future__ import annotations

import math

import numpy as np
import pytest

import quadtrack as qt
from quadtrack.references import SMOOTHSTEP9
from quadtrack.validation import ConfigError

TRAJECTORIES = {
    "paper": qt.PaperTrajectory(),
    "hover": qt.Hover(position=(1.0, -2.0, -3.0), yaw=0.4),
    "step": qt.SmoothStep(start=(0, 0, -1, 0), end=(3, -2, -4, 1.0), t0=1.0, duration=4.0),
    "circle": qt.Circle(radius=2.0, omega=0.7, face_velocity=True),
    "helix": qt.Helix(radius=1.5, omega=0.4, climb_rate=-0.3),
    "lemniscate": qt.Lemniscate(amplitude=3.0, omega=0.3),
}


@pytest.mark.parametrize("name", list(TRAJECTORIES))
def test_derivatives_match_finite_differences(name):
    traj = TRAJECTORIES[name]
    h = 1e-4
    for t in np.linspace(0.3, 12.0, 23):
        d0, dp, dm = traj.at(t), traj.at(t + h), traj.at(t - h)
        for k in range(4):
            fd = (dp[:, k] - dm[:, k]) / (2 * h)
            np.testing.assert_allclose(d0[:, k + 1], fd, atol=2e-6 * (1 + np.abs(d0).max()),
                                       err_msg=f"{name} order {k + 1} at t={t}")


def test_paper_reference_is_eq19():
    ref = qt.PaperTrajectory()
    for t in (0.0, 1.3, 7.7, 33.0):
        r = ref.at(t)
        assert r[0, 0] == pytest.approx(10 * math.sin(0.2 * t), abs=1e-12)
        assert r[1, 0] == pytest.approx(10 * math.cos(0.2 * t), abs=1e-12)
        assert r[2, 0] == pytest.approx(0.2 + 10 * math.cos(0.2 * t) ** 2, abs=1e-12)
        assert r[3, 0] == pytest.approx(math.sin(0.2 * t), abs=1e-12)
        # z_d⁽⁴⁾ of 5 cos(0.4 t): 5·0.4⁴ cos(0.4 t)
        assert r[2, 4] == pytest.approx(5 * 0.4**4 * math.cos(0.4 * t), abs=1e-12)


def test_smooth_step_is_c4_and_reaches_end():
    step = TRAJECTORIES["step"]
    # ends: derivatives 1..4 vanish; positions are the given points
    for t, pos in ((1.0, (0, 0, -1, 0)), (5.0, (3, -2, -4, 1.0))):
        r = step.at(t)
        np.testing.assert_allclose(r[:, 0], pos, atol=1e-12)
        np.testing.assert_allclose(r[:, 1:], 0, atol=1e-9)
    # continuity across the junctions (held end points outside the span)
    for tj in (1.0, 5.0):
        np.testing.assert_allclose(step.at(tj - 1e-9), step.at(tj + 1e-9), atol=1e-6)
    s = np.polynomial.Polynomial(SMOOTHSTEP9)
    assert s(1.0) == pytest.approx(1.0)


def test_vectorised_evaluate_matches_at():
    traj = TRAJECTORIES["lemniscate"]
    ts = np.linspace(0, 5, 7)
    np.testing.assert_allclose(traj.evaluate(ts), np.stack([traj.at(t) for t in ts]))


class Spiral(qt.Trajectory):
    """A user-written trajectory (Python only): the engines tabulate it."""

    def at(self, t):
        w = 0.3
        out = np.zeros((4, 5))
        for k in range(5):
            out[0, k] = 2 * w**k * math.cos(w * t + k * math.pi / 2)
            out[1, k] = 2 * w**k * math.sin(w * t + k * math.pi / 2)
        out[2, 0] = -3.0
        return out


def test_custom_trajectory_flies_like_the_builtin_equivalent():
    """A Python-only trajectory gives the same run as the compiled kernel of the same curve."""
    builtin = qt.Harmonic(offset=(0, 0, -3.0, 0),
                          terms=([(2.0, 0.3, math.pi / 2)], [(2.0, 0.3, 0.0)], [], []))
    base = qt.Scenario(initial=qt.InitialState(position=(2.0, 0.0, -3.0)), duration=10.0)
    r1 = qt.simulate(base.with_(reference=Spiral()))
    r2 = qt.simulate(base.with_(reference=builtin))
    assert r1.ok and r2.ok
    np.testing.assert_allclose(r1.x, r2.x, atol=1e-9)


def test_bad_reference_parameters_name_the_field():
    with pytest.raises(ValueError, match="reference.radius"):
        qt.Circle(radius=-1)
    with pytest.raises(ValueError, match="reference.start"):
        qt.SmoothStep(start=(0, 0))


def test_harmonic_terms_sharing_a_frequency_match_closed_form():
    # the kernel takes one sin/cos pair per distinct frequency and rotates it by each
    # term's phase: check against each term evaluated on its own, all orders
    terms = ([(1.5, 0.7, 0.3), (0.4, 2.1, -1.0)], [(2.0, 0.7, 2.0)], [(0.5, 0.7, -0.3)],
             [(0.25, 2.1, 0.9), (0.1, 5.0, 0.0)])
    traj = qt.Harmonic(offset=(1.0, -2.0, 0.5, 0.1), rate=(0.2, 0.0, -0.1, 0.0), terms=terms)
    assert traj.compiled_spec()[1][0] == 3  # three distinct frequencies
    for t in (0.0, 0.37, 4.2, 61.0):
        r = traj.at(t)
        for a in range(4):
            expect = [traj.offset[a] + traj.rate[a] * t, traj.rate[a], 0.0, 0.0, 0.0]
            for amp, w, ph in terms[a]:
                for k in range(5):
                    expect[k] += amp * w**k * math.sin(w * t + ph + k * math.pi / 2)
            np.testing.assert_allclose(r[a], expect, rtol=1e-13, atol=1e-13)


def test_harmonic_term_must_be_a_triple():
    with pytest.raises(ConfigError, match=r"reference.terms\[1\]\[0\]"):
        qt.Harmonic(terms=([], [(1.0, 2.0)], [], []))


def test_constant_kind_evaluates_as_the_int_kind():
    """The engines' two ways to name a reference kind, a RefKind constant (only that kind
    compiled) and an int (all kinds compiled, one taken), give the same numbers for a
    harmonic, a piecewise-polynomial and a tabulated reference."""
    from quadtrack import references as R

    trajs = [R.PaperTrajectory(), R.SmoothStep((0, 0, 0, 0), (1.0, -2.0, 3.0, 0.5), 0.5, 4.0)]
    specs = [t.compiled_spec() for t in trajs] + [trajs[0].tabulate(0.0, 0.01, 801)]
    assert sorted(k for k, _ in specs) == [R.REF_HARMONIC, R.REF_PPOLY, R.REF_TABLE]
    ts = np.array([0.0, 0.013, 1.7, 3.999, 7.9, 12.0])
    for kind, rp in specs:
        want = np.empty((ts.size, 4, 5))
        for i, t in enumerate(ts):
            R.reference_eval_call(kind, rp, float(t), want[i])
            got = np.empty((4, 5))
            R.reference_eval_call(R.RefKind(kind), rp, float(t), got)
            assert np.array_equal(got, want[i])
        many = np.empty_like(want)
        R.reference_eval_many(R.RefKind(kind), rp, ts, many)
        assert np.array_equal(many, want)
        assert np.abs(want).max() > 0.1  # a real reference, not zeros
    assert R.kind_constant(np.array([2, 2, 2])).kind == 2
    mixed = np.array([0, 1])
    assert R.kind_constant(mixed) is mixed


def test_a_harmonic_run_compiles_no_other_reference_kind(tmp_path):
    """Only what the scenario flies is compiled: the paper's run (a harmonic reference)
    compiles neither the piecewise polynomial nor the table evaluation."""
    import os
    import subprocess
    import sys

    code = ("import quadtrack as qt; from quadtrack import references as R; "
            "qt.simulate(qt.load_scenario('paper').with_(duration=0.5)); "
            "print(len(R._ppoly_eval.signatures), len(R._table_eval.signatures), "
            "len(R._harmonic_eval.signatures) > 0)")
    env = {**os.environ, "QUADTRACK_NUMBA_CACHE": str(tmp_path / "cache")}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                         text=True, check=True).stdout.split()
    assert out == ["0", "0", "True"]
