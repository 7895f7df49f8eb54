"""Compiled dispatch from a controller kind to its law: the one entry every engine calls."""

from __future__ import annotations

from numba import njit

from .paper import paper_output, paper_state_derivative

CTRL_PAPER = 0


@njit(cache=True)
def paper_measurement(x):
    """The paper's measurement from the full state: every entry but ż = x[5]."""
    return (x[0], x[1], x[2], x[3], x[4], x[6], x[7], x[8], x[9], x[10], x[11])


@njit(cache=True)
def controller_output(x, xc, ref, C, O, u, dxc) -> None:
    """Wrench command u (T_T, L, M, N) and controller-state derivative dxc at state x."""
    kind = O[0]
    if kind == CTRL_PAPER:
        paper_output(paper_measurement(x), xc, ref, C, O, u, dxc)


@njit(cache=True)
def controller_state_derivative(x, xc, ref, u, C, O, dxc) -> None:
    """dxc for a held command u, with x and ref sampled at the last control tick (ZOH)."""
    kind = O[0]
    if kind == CTRL_PAPER:
        paper_state_derivative(paper_measurement(x), xc, ref, u, C, O, dxc)
