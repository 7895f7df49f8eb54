"""Rotor allocation: commanded wrench (T_T, L, M, N) → squared rotor speeds within limits.

The exact inverse mixer of :mod:`quadtrack.model.rotors` (eq 8, with the controller's
*belief* of k_T, k_Q, ℓ) writes the squared speeds s_i = ω_i² as::

    s1 = A − B + D,   s3 = A + B + D,   s2 = A + C − D,   s4 = A − C − D
    A = T_T/(4k_T),   B = L/(2ℓk_T),   C = M/(2ℓk_T),   D = N/(4k_Q)

(A collective, B roll, C pitch, D yaw, all in rad²/s²). Rotors can only produce
s_i ∈ [s_lo, s_hi] (non-reversible rotors: [ω_min², ω_max²], ω_min ≥ 0; the
algorithms below hold for any box, e.g. [−ω_max², ω_max²] for reversible rotors, see
:func:`squared_speed_range`). Two allocators:

* :func:`allocate_clip` — the exact inverse, then each s_i clipped to the box (what
  :func:`quadtrack.model.rotors.actuate` does). Clipping one rotor changes every
  component of the wrench, roll and pitch included.
* :func:`allocate_attitude_priority` — desaturation with the priorities
  roll/pitch > collective > yaw:

  (a) The roll/pitch part fits at some collective iff 2·max(|B|, |C|) ≤ s_hi − s_lo
      (s3 − s1 = 2B and s2 − s4 = 2C). Otherwise B, C are scaled by the common factor
      κ = (s_hi − s_lo)/(2 max(|B|, |C|)) < 1 (ratio and signs kept). This κ is the
      largest of any allocation within the box, with or without yaw.
  (b) The collective A* is the one closest to the commanded A among those at which the
      (scaled) roll/pitch part fits together with some share λD, λ ∈ [0, 1], of the
      commanded yaw (λ = 0 always qualifies).
  (c) The yaw is λ*·D with λ* the largest λ ∈ [0, 1] that still fits at A*.
  (d) The squared speeds follow from (A*, κB, κC, λ*D), clipped to the box only to
      remove rounding (they are inside it in exact arithmetic).

  A command whose exact inverse lies within the box is returned unchanged, bit for bit
  (the result of :func:`~quadtrack.model.rotors.squared_speeds_from_wrench_scalar`).
  Reading used for (b): the collective is chosen before the yaw, so a feasible
  command is never altered; yaw is the first thing given up.

Both return ``((s1, s2, s3, s4), saturated)`` and allocate nothing. ``saturated`` is
True when the command could not be produced exactly (clipped / desaturated). Non-finite
commands are passed through unchanged (flag True) so that the engines see them.
"""

from __future__ import annotations

import math

from ..jit import kernel
from .rotors import squared_speeds_from_wrench_scalar

ALLOC_CLIP = 0  #: exact inverse mixer, then each ω² clipped
ALLOC_ATTITUDE_PRIORITY = 1  #: roll/pitch first, then collective, then yaw
#: Allocator codes by name.
ALLOCATION_MODES = {"clip": ALLOC_CLIP, "attitude_priority": ALLOC_ATTITUDE_PRIORITY}


@kernel
def squared_speed_range(wmin: float, wmax: float):
    """(s_lo, s_hi) of the signed squared speed s = ω|ω| for ω ∈ [ω_min, ω_max] [rad²/s²].

    Non-reversible rotors (0 ≤ ω_min): (ω_min², ω_max²); reversible ones, ω_min = −ω_max:
    (−ω_max², ω_max²); ω_max = ∞ gives s_hi = ∞."""
    return wmin * abs(wmin), wmax * abs(wmax)


@kernel
def _clip(x: float, lo: float, hi: float) -> float:
    """x clipped to [lo, hi]; NaN stays NaN."""
    a = lo if x < lo else x
    return hi if a > hi else a


@kernel
def allocate_clip(u0: float, u1: float, u2: float, u3: float, veh, s_lo: float, s_hi: float):
    """Exact inverse mixer for (T_T, L, M, N) = (u0..u3) [N, N m] with the belief block
    ``veh`` (k_T, k_Q, ℓ), then each ω² clipped to [s_lo, s_hi].

    Returns ``((ω1², ω2², ω3², ω4²), saturated)`` [rad²/s²]; saturated: some ω² was clipped."""
    s0, s1, s2, s3 = squared_speeds_from_wrench_scalar(u0, u1, u2, u3, veh)
    sat = not (s_lo <= s0 <= s_hi and s_lo <= s1 <= s_hi and s_lo <= s2 <= s_hi
               and s_lo <= s3 <= s_hi)
    return ((_clip(s0, s_lo, s_hi), _clip(s1, s_lo, s_hi), _clip(s2, s_lo, s_hi),
             _clip(s3, s_lo, s_hi)), sat)


@kernel
def desaturate(s0: float, s1: float, s2: float, s3: float, s_lo: float, s_hi: float):
    """Steps (a)-(d) of the module docstring for an exact inverse (s0..s3) outside the box.

    Returns ``((ω1², …, ω4²), True)``. Kept out of line: it runs only when saturated."""
    # back to collective, roll, pitch and yaw parts (exact up to rounding)
    A = 0.25 * ((s0 + s2) + (s1 + s3))
    B = 0.5 * (s2 - s0)
    C = 0.5 * (s1 - s3)
    D = 0.25 * ((s0 + s2) - (s1 + s3))
    if not (math.isfinite(A) and math.isfinite(B) and math.isfinite(C) and math.isfinite(D)):
        return (s0, s1, s2, s3), True
    span = s_hi - s_lo
    bb, cc = abs(B), abs(C)
    m = max(bb, cc)
    # (a) common roll/pitch scale: pair (1, 3) spans 2|B|, pair (2, 4) spans 2|C|
    if 2.0 * m > span:
        k = span / (2.0 * m)
        B *= k
        C *= k
        bb *= k
        cc *= k
    # pair sums P = A + λD (rotors 1, 3) and Q = A − λD (rotors 2, 4) must lie in
    # [loP, hiP] and [loQ, hiQ] for the roll/pitch part to fit
    loP, hiP = s_lo + bb, s_hi - bb
    loQ, hiQ = s_lo + cc, s_hi - cc
    if D == 0.0:
        a_star = _clip(A, max(loP, loQ), min(hiP, hiQ))
        lam = 0.0
    else:
        # λ ∈ [0, λmax] is the share of yaw with which the roll/pitch part fits at all
        room = span - bb - cc
        lam_max = min(1.0, max(room, 0.0) / (2.0 * abs(D)))
        # (b) collective range: A ≥ f(λ) = max(loP − λD, loQ + λD), A ≤ g(λ) =
        # min(hiP − λD, hiQ + λD); f is V-shaped, g Λ-shaped, both in λ
        lf = _clip((bb - cc) / (2.0 * D), 0.0, lam_max)
        lg = _clip((cc - bb) / (2.0 * D), 0.0, lam_max)
        a_lo = max(loP - lf * D, loQ + lf * D)
        a_hi = min(hiP - lg * D, hiQ + lg * D)
        a_star = _clip(A, a_lo, a_hi)
        # (c) the largest share of the commanded yaw that fits at A*
        if D > 0.0:
            lam = min(1.0, (hiP - a_star) / D, (a_star - loQ) / D)
        else:
            lam = min(1.0, (a_star - loP) / (-D), (hiQ - a_star) / (-D))
        lam = max(lam, 0.0)
    # (d)
    P = a_star + lam * D
    Q = a_star - lam * D
    return ((_clip(P - B, s_lo, s_hi), _clip(Q + C, s_lo, s_hi), _clip(P + B, s_lo, s_hi),
             _clip(Q - C, s_lo, s_hi)), True)


@kernel(inline=True)
def allocate_attitude_priority(u0: float, u1: float, u2: float, u3: float, veh, s_lo: float,
                               s_hi: float):
    """Desaturating allocation (roll/pitch > collective > yaw) of (T_T, L, M, N) = (u0..u3)
    [N, N m] with the belief block ``veh`` (k_T, k_Q, ℓ), ω² ∈ [s_lo, s_hi] [rad²/s²].

    Returns ``((ω1², ω2², ω3², ω4²), saturated)``; unsaturated: exactly the inverse mixer."""
    s0, s1, s2, s3 = squared_speeds_from_wrench_scalar(u0, u1, u2, u3, veh)
    if (s_lo <= s0 <= s_hi and s_lo <= s1 <= s_hi and s_lo <= s2 <= s_hi
            and s_lo <= s3 <= s_hi):
        return (s0, s1, s2, s3), False
    return desaturate(s0, s1, s2, s3, s_lo, s_hi)


@kernel
def allocate(mode: int, u0: float, u1: float, u2: float, u3: float, veh, s_lo: float,
             s_hi: float):
    """Allocator by code (:data:`ALLOCATION_MODES`): ``((ω1², …, ω4²), saturated)``."""
    if mode == ALLOC_ATTITUDE_PRIORITY:
        return allocate_attitude_priority(u0, u1, u2, u3, veh, s_lo, s_hi)
    return allocate_clip(u0, u1, u2, u3, veh, s_lo, s_hi)
