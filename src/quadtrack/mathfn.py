"""Elementary functions of the compiled hot path, inlined (no libm call).

Every RK4 stage takes the sines of the three Euler angles and, at every other stage,
of the reference's phases. As libm calls they were the largest single cost of the
compiled engine (a call also spills every live floating-point register).
:func:`sincos` reduces x = kπ/2 + r, |r| ≤ π/4, exactly (Cody–Waite: π/2 split into
three parts of 33 significant bits, so k·part is exact for |k| < 2²⁰) and evaluates
the Taylor series of sin and cos to degree 17 and 16 (truncation < 3e-18) by Estrin's
scheme. Within 2.3e-16 of libm for |x| < 1e5; larger |x| and non-finite x go to libm.

It is inlined with the project's fast-math flags, which exclude ``reassoc`` for this
reason: re-association would fold the three parts of π/2 back into one and the
reduction error would grow to 4e-17·|x| (measured). Tests: tests/test_mathfn.py.

(An inline tanh for γ+ was tried the same way: within 3 ulp of libm, but no faster —
its latency, not the call, is what costs.)"""

from __future__ import annotations

import math

from .jit import kernel

#: π/2 = PIO2_1 + PIO2_2 + PIO2_3 (+ 1e-37); PIO2_1, PIO2_2 have 33 significant bits.
PIO2_1 = 1.5707963267341256
PIO2_2 = 6.077100506303966e-11
PIO2_3 = 2.0222662487959506e-21
TWO_OVER_PI = 0.6366197723675814
#: beyond this |x| the reduction is left to libm (k·PIO2_1 stays exact far beyond it)
REDUCTION_LIMIT = 1.0e5

# Taylor coefficients (−1)^k/(2k+1)! and (−1)^k/(2k)!, k = 0..8; on |r| ≤ π/4 the first
# omitted terms are < 1e-19 (sin) and < 3e-18 (cos)
S1, S3, S5, S7, S9, S11, S13, S15, S17 = ((-1.0) ** k / math.factorial(2 * k + 1)
                                          for k in range(9))
C0, C2, C4, C6, C8, C10, C12, C14, C16 = ((-1.0) ** k / math.factorial(2 * k) for k in range(9))


@kernel
def _poly8(z, z2, z4, z8, a0, a1, a2, a3, a4, a5, a6, a7, a8) -> float:
    """a0 + a1 z + … + a8 z⁸ by Estrin's scheme (short dependency chains, not Horner's)."""
    return ((a0 + a1 * z) + (a2 + a3 * z) * z2) + ((a4 + a5 * z) + (a6 + a7 * z) * z2) * z4 \
        + a8 * z8


@kernel(inline=True)
def sincos(x: float) -> tuple[float, float]:
    """(sin x, cos x) [x in rad]; see the module docstring for the accuracy."""
    if not abs(x) < REDUCTION_LIMIT:  # also NaN and ±inf: libm's answer
        return math.sin(x), math.cos(x)
    k = round(x * TWO_OVER_PI)
    r = ((x - k * PIO2_1) - k * PIO2_2) - k * PIO2_3
    z = r * r
    z2 = z * z
    z4 = z2 * z2
    z8 = z4 * z4
    s = r * _poly8(z, z2, z4, z8, S1, S3, S5, S7, S9, S11, S13, S15, S17)
    c = _poly8(z, z2, z4, z8, C0, C2, C4, C6, C8, C10, C12, C14, C16)
    q = int(k) & 3
    if q == 0:
        return s, c
    if q == 1:
        return c, -s
    if q == 2:
        return -s, -c
    return -c, s

