"""The bounded function γ+ of Definition 1 and its derivatives.

γ+(s) = σ[δ + tanh(u(s))], σ > 0, δ > 1, so 0 < σ(δ − 1) < γ+ < σ(δ + 1).
The extraction loses the argument of tanh; three readings are selectable:

* ``"shifted"`` (default): u = s/σ − δ. Then γ+(s) = s + O((s − σδ)³) near s = σδ ≈ g,
  and the altitude equilibrium has (almost) zero error.
* ``"scaled"``: u = s/σ.  * ``"unscaled"``: u = s.  Both leave the altitude
  equilibrium metres off (see :func:`quadtrack.controllers.altitude.equilibrium_offset`).
"""

from __future__ import annotations

import math

from ..jit import kernel
from ..mathfn import tanh

GAMMA_SHIFTED = 0
GAMMA_SCALED = 1
GAMMA_UNSCALED = 2
GAMMA_READINGS = {"shifted": GAMMA_SHIFTED, "scaled": GAMMA_SCALED, "unscaled": GAMMA_UNSCALED}


@kernel
def gamma_plus(s: float, sigma: float, delta: float, reading: int):
    """(γ+(s), γ+'(s), γ+''(s)) for the selected reading of Definition 1."""
    if reading == GAMMA_SHIFTED:
        u, du = s / sigma - delta, 1.0 / sigma
    elif reading == GAMMA_SCALED:
        u, du = s / sigma, 1.0 / sigma
    else:
        u, du = s, 1.0
    th = tanh(u)  # inline Taylor series near the hover point, libm beyond
    sech2 = 1.0 - th * th
    return sigma * (delta + th), sigma * sech2 * du, -2.0 * sigma * th * sech2 * du * du


@kernel
def gamma_plus_inverse(g: float, sigma: float, delta: float, reading: int) -> float:
    """s such that γ+(s) = g, for σ(δ − 1) < g < σ(δ + 1)."""
    u = math.atanh(g / sigma - delta)
    if reading == GAMMA_SHIFTED:
        return sigma * (u + delta)
    if reading == GAMMA_SCALED:
        return sigma * u
    return u
