"""Compiled dispatch from a controller kind to its law: the one entry every engine calls.

Kinds: 0 the paper's law (:mod:`.paper`), 1 geometric SE(3) (:mod:`.geometric`),
2 cascaded PID (:mod:`.pid`), 3 full-state variant of the paper's law (:mod:`.fullstate`).
"""

from __future__ import annotations

from numba import njit

from .fullstate import CTRL_FULLSTATE, fullstate_output, fullstate_state_derivative
from .geometric import CTRL_GEOMETRIC, geometric_output, geometric_state_derivative
from .paper import paper_output, paper_state_derivative
from .pid import CTRL_PID, pid_output, pid_state_derivative

CTRL_PAPER = 0


@njit(cache=True, inline="always")
def paper_measurement(x):
    """The paper's measurement from the full state: every entry but ż = x[5]."""
    return (x[0], x[1], x[2], x[3], x[4], x[6], x[7], x[8], x[9], x[10], x[11])


@njit(cache=True, inline="always")
def controller_output(x, xc, ref, C, O, u, dxc) -> None:
    """Wrench command u (T_T, L, M, N) and controller-state derivative dxc at state x."""
    kind = O[0]
    if kind == CTRL_PAPER:
        paper_output(paper_measurement(x), xc, ref, C, O, u, dxc)
    elif kind == CTRL_GEOMETRIC:
        geometric_output(x, xc, ref, C, O, u, dxc)
    elif kind == CTRL_PID:
        pid_output(x, xc, ref, C, O, u, dxc)
    elif kind == CTRL_FULLSTATE:
        fullstate_output(paper_measurement(x), x[5], xc, ref, C, O, u, dxc)


@njit(cache=True, inline="always")
def controller_state_derivative(x, xc, ref, u, C, O, dxc) -> None:
    """dxc for a held command u, with x and ref sampled at the last control tick (ZOH)."""
    kind = O[0]
    if kind == CTRL_PAPER:
        paper_state_derivative(paper_measurement(x), xc, ref, u, C, O, dxc)
    elif kind == CTRL_GEOMETRIC:
        geometric_state_derivative(x, xc, ref, u, C, O, dxc)
    elif kind == CTRL_PID:
        pid_state_derivative(x, xc, ref, u, C, O, dxc)
    elif kind == CTRL_FULLSTATE:
        fullstate_state_derivative(paper_measurement(x), x[5], xc, ref, u, C, O, dxc)
