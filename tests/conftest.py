"""Shared fixtures: the paper's scenario and its runs (computed once per session)."""

from __future__ import annotations

import pytest
from hypothesis import settings

import quadtrack as qt
from quadtrack.config import load_scenario, packaged_scenario

# compiled functions load from the numba cache on first call: no per-example deadline
settings.register_profile("quadtrack", deadline=None)
settings.load_profile("quadtrack")


@pytest.fixture(scope="session")
def paper_scenario() -> qt.Scenario:
    return load_scenario(packaged_scenario("paper"))


@pytest.fixture(scope="session")
def paper_run(paper_scenario):
    return qt.simulate(paper_scenario, engine="rk4")
