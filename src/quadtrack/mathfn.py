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

:func:`tanh` (γ+ of Definition 1 takes one at every stage) is the Taylor series x + x³P(x²)
(16 terms, exact rational coefficients rounded once) by Estrin's scheme for |x| < 0.4 and
libm above: within 0.7 ulp of tanh there (glibc's: up to 2.2 ulp), and the ideal run 8 %
faster than with libm's call (benchmarks/README.md). Its latency is what costs: γ+ feeds the whole
law, so the Horner form (a chain of 15 multiply-adds, tried first) was no faster than libm.

**Branch-free variants for lane loops** (:func:`sincos_lanes`, :func:`tanh_lanes`): a loop
over runs in lockstep vectorises only if its body has no call and no branch LLVM cannot
turn into selects (docs/accelerators.md, "The lane engine on the CPU first"). These
compute every candidate and select: :func:`sincos_lanes` is :func:`sincos` with the
quadrant chosen by selects and no libm fallback (equal to it for |x| < 1e5 but at the
ties of the rounding, NaN for non-finite x, less accurate beyond 1e5); :func:`tanh_lanes`
is :func:`tanh`'s Taylor series (by Horner) for |x| < 0.4 and
(1 − e^(−2|x|))/(1 + e^(−2|x|)) above, with e^(−y) by Cody–Waite reduction (k ln 2, ln 2
split in two), a degree-13 Taylor polynomial and an exact scale 2^(−k) from an integer
shift. :func:`log_lanes` (the
Box–Muller logarithm of the noise samples) reads the exponent from the bits:
x = 2^k m with m ∈ [√½, √2) (a bit cast and an integer shift), then
ln m = 2 atanh s = f − f²/2 + s(f²/2 + R(s²)) with f = m − 1, s = f/(2 + f) and
R(z) = Σ_{j=1…10} 2z^j/(2j + 1) (the decomposition of fdlibm's e_log.c with Taylor
coefficients; |s| ≤ 0.172, truncation < 1e-18 relative), and ln x = k ln 2 (ln 2 in two
parts) + ln m;
subnormal x scaled by 2⁵⁴ first, 0 → −inf, x < 0 or NaN → NaN, +inf → +inf, all by
selects. Tests against libm: tests/test_mathfn.py."""

from __future__ import annotations

import math

import numpy as np
from llvmlite import ir
from numba import types as nbtypes
from numba.extending import intrinsic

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


def _tanh_taylor(n: int) -> tuple[float, ...]:
    """c_k of tanh x = Σ_k c_k x^(2k−1), k = 1..n: c_k = 2^(2k)(2^(2k) − 1) B_(2k)/(2k)!
    (Bernoulli numbers B in exact rational arithmetic, then rounded once)."""
    from fractions import Fraction

    b = [Fraction(1)] + [Fraction(0)] * (2 * n)
    for m in range(1, 2 * n + 1):
        b[m] = -sum(math.comb(m + 1, k) * b[k] for k in range(m)) / (m + 1)
    return tuple(float(Fraction(2 ** (2 * k) * (2 ** (2 * k) - 1)) * b[2 * k]
                       / math.factorial(2 * k)) for k in range(1, n + 1))


#: below this |x| tanh_lanes uses the Taylor series (the first omitted term, k = 17, is
#: below 3e-20·|x| there; above it the exponential form loses no more than 2 ulp)
TANH_SMALL = 0.4
#: tanh x = x + x³ Σ_{k≥2} c_k x^(2k−4): c_2 … c_16
TANH_C = _tanh_taylor(16)[1:]
#: |x| at which tanh rounds to ±1 (2 e^(−2x) < 2⁻⁵⁴ beyond 19.06): the exponent is clamped
TANH_ONE = 20.0
#: ln 2 = LN2_HI + LN2_LO, LN2_HI with 32 significant bits (k·LN2_HI exact for |k| < 2²¹)
LN2_HI = 6.93147180369123816490e-01
LN2_LO = 1.90821492927058770002e-10
INV_LN2 = 1.4426950408889634
#: 1/k!, k = 13 … 0 (Horner order): e^r on |r| ≤ ln2/2 to < 2e-18
EXP_C = tuple(1.0 / math.factorial(k) for k in range(13, -1, -1))


@kernel
def any_nonzero3(a, i: int) -> bool:
    """True if a[i], a[i + 1] or a[i + 2] is nonzero: a three-vector amplitude that is on
    (the models take a sinusoid's or a gust's shape only then)."""
    return a[i] != 0.0 or a[i + 1] != 0.0 or a[i + 2] != 0.0


@kernel
def _poly8(z, z2, z4, z8, a0, a1, a2, a3, a4, a5, a6, a7, a8) -> float:
    """a0 + a1 z + … + a8 z⁸ by Estrin's scheme (short dependency chains, not Horner's)."""
    return ((a0 + a1 * z) + (a2 + a3 * z) * z2) + ((a4 + a5 * z) + (a6 + a7 * z) * z2) * z4 \
        + a8 * z8


@kernel(inline=True)
def _reduced_sincos(x: float, k) -> tuple[float, float]:
    """(sin r, cos r) of r = x − kπ/2 (Cody–Waite, three parts of π/2), Taylor by Estrin."""
    r = ((x - k * PIO2_1) - k * PIO2_2) - k * PIO2_3
    z = r * r
    z2 = z * z
    z4 = z2 * z2
    z8 = z4 * z4
    s = r * _poly8(z, z2, z4, z8, S1, S3, S5, S7, S9, S11, S13, S15, S17)
    c = _poly8(z, z2, z4, z8, C0, C2, C4, C6, C8, C10, C12, C14, C16)
    return s, c


@kernel(inline=True)  # numba-inlined: forceinline changed a Dryden run's last bits
def sincos(x: float) -> tuple[float, float]:
    """(sin x, cos x) [x in rad]; see the module docstring for the accuracy."""
    if not abs(x) < REDUCTION_LIMIT:  # also NaN and ±inf: libm's answer
        return math.sin(x), math.cos(x)
    k = round(x * TWO_OVER_PI)
    s, c = _reduced_sincos(x, k)
    q = int(k) & 3
    if q == 0:
        return s, c
    if q == 1:
        return c, -s
    if q == 2:
        return -s, -c
    return -c, s



@kernel(inline=True)
def sincos_lanes(x: float) -> tuple[float, float]:
    """(sin x, cos x) without branches (:func:`sincos`'s reduction and polynomials, the
    quadrant by selects, no libm fallback): for loops LLVM vectorises across lanes."""
    # np.floor, not math.floor: numba's math.floor returns an int, and the float -> int64
    # -> float round trip has no AVX2 instruction (LLVM split every such vector into four
    # scalar conversions each way: 48 of the 66 conversions of the paper's lane stage on
    # an AVX2 host came from the three sine-cosine pairs)
    k = np.floor(x * TWO_OVER_PI + 0.5)
    s, c = _reduced_sincos(x, k)
    q = k - 4.0 * np.floor(k * 0.25)  # k mod 4 in {0, 1, 2, 3}
    odd = (q == 1.0) | (q == 3.0)
    ss = c if odd else s
    cc = s if odd else c
    ss = -ss if q >= 2.0 else ss
    cc = -cc if (q == 1.0) | (q == 2.0) else cc
    return ss, cc


@kernel(inline=True)
def exp_neg_lanes(y: float) -> float:
    """e^(−y) for 0 ≤ y ≤ 2·TANH_ONE, without branches: y = k ln 2 − r, |r| ≤ ln2/2,
    e^(−y) = e^r 2^(−k): the scale exact, a product with 2^(−k) built from its exponent
    bits (the same value as a division by 2^k, without the division: the slowest
    instruction of a lane loop)."""
    k = np.floor(y * INV_LN2 + 0.5)
    r = (k * LN2_HI - y) + k * LN2_LO
    p = 0.0
    for c in EXP_C:
        p = p * r + c
    return p * bits_float((1023 - float_int(k)) << 52)


@kernel(inline=True)
def _tanh_taylor_at(x: float) -> float:
    """x + x³ Σ_k c_k x^(2k−4) (tanh's series, :data:`TANH_C`) by Estrin's scheme: the
    dependency chain is 6 operations deep instead of Horner's 15 (a run's γ+ waits for it;
    :func:`tanh_lanes` keeps Horner's, fewer operations)."""
    z = x * x
    z2 = z * z
    z4 = z2 * z2
    z8 = z4 * z4
    c = TANH_C
    p = _poly8(z, z2, z4, z8, c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7], c[8]) \
        + (z8 * z) * ((c[9] + c[10] * z) + (c[11] + c[12] * z) * z2 + (c[13] + c[14] * z) * z4)
    return x + x * z * p


@kernel  # LLVM inlines it; numba-inlined, the run with every model was 1.10× slower, 1.03× so
def tanh(x: float) -> float:
    """tanh x: the Taylor series (Estrin) for |x| < :data:`TANH_SMALL` (within 0.7 ulp of
    tanh, tests/test_mathfn.py), libm's tanh above and for non-finite x."""
    if abs(x) < TANH_SMALL:
        return _tanh_taylor_at(x)
    return math.tanh(x)


@kernel(inline=True)
def tanh_lanes(x: float) -> float:
    """tanh x without branches (both forms computed, one selected; see the module
    docstring): within 3 ulp of libm, ±1 beyond ±19.06 and for ±inf, NaN for NaN (the sign
    of a zero is not kept: the project's fast-math flags include ``nsz``). Below 0.4
    :func:`tanh`'s series by Horner's scheme: a lane loop is bound by throughput, not
    latency, and Estrin's extra products cost the paper's lane batch 2.5 %."""
    a = abs(x)
    z = x * x
    p = 0.0
    for c in TANH_C[::-1]:  # Horner: fewer operations than Estrin (lanes: throughput counts)
        p = p * z + c
    small = x + x * z * p
    e = exp_neg_lanes(2.0 * (a if a < TANH_ONE else TANH_ONE))
    big = (1.0 - e) / (1.0 + e)
    big = big if x > 0.0 else -big
    t = small if a < TANH_SMALL else big
    return t if x == x else x


@kernel(inline=True)
def cos_lanes(x: float) -> float:
    """cos x without branches (:func:`sincos_lanes`'s cosine)."""
    return sincos_lanes(x)[1]


@kernel(inline=True)
def sin_lanes(x: float) -> float:
    """sin x without branches (:func:`sincos_lanes`'s sine)."""
    return sincos_lanes(x)[0]


@kernel(inline=True)
def tan_lanes(x: float) -> float:
    """tan x without branches: sin x / cos x of :func:`sincos_lanes` (within 4 ulp of libm
    away from the poles, tests/test_mathfn.py)."""
    s, c = sincos_lanes(x)
    return s / c


@intrinsic
def float_bits(typingctx, x):
    """The IEEE-754 bits of a float64 as an int64 (a bit cast: no conversion, no call)."""
    if not isinstance(x, nbtypes.Float) or x.bitwidth != 64:
        return None

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.IntType(64))
    return nbtypes.int64(x), codegen


@intrinsic
def bits_float(typingctx, b):
    """The float64 whose IEEE-754 bits are the int64 ``b`` (the inverse of :func:`float_bits`)."""
    if not isinstance(b, nbtypes.Integer) or b.bitwidth != 64:
        return None

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.DoubleType())
    return nbtypes.float64(b), codegen


#: 1.5·2⁵²: for an integer-valued |k| < 2⁵¹, k + this is exact and its low bits are k
ROUND_MAGIC = 6755399441055744.0
ROUND_MAGIC_BITS = 0x4338000000000000


@kernel(inline=True)
def float_int(k: float) -> int:
    """The int64 of an integer-valued float |k| < 2⁵¹ from its sum with 1.5·2⁵² (two
    integer operations): ``int(k)`` without a conversion instruction, which AVX2 lacks
    for vectors of int64 (LLVM converts such a vector one element at a time)."""
    return float_bits(k + ROUND_MAGIC) - ROUND_MAGIC_BITS


@kernel(inline=True)
def int_float(e: int) -> float:
    """float(e) of an int64 |e| < 2⁵¹, exactly, by the same sum read backwards (no
    int64 → float conversion: see :func:`float_int`)."""
    return bits_float(e + ROUND_MAGIC_BITS) - ROUND_MAGIC


#: bits of √½: x − this, shifted right by 52, is k of x = 2^k m with m ∈ [√½, √2)
SQRT_HALF_BITS = 0x3FE6A09E667F3BCD
#: smallest positive normal float64; below it log_lanes scales x by 2⁵⁴ first
TINY = 2.2250738585072014e-308
TWO54 = 2.0**54
#: 2/(2j + 1), j = 10 … 1 (Horner order): R(z) = Σ_j 2 z^j/(2j + 1), z = s², |s| ≤ 0.1716
LOG_C = tuple(2.0 / (2 * j + 1) for j in range(10, 0, -1))


@kernel(inline=True)
def log_lanes(x: float) -> float:
    """ln x without branches or calls (see the module docstring): within 1 ulp of libm for
    positive finite x (tests), −inf at 0, NaN below 0 and for NaN, +inf at +inf."""
    sub = x < TINY
    xs = x * TWO54 if sub else x
    b = float_bits(xs)
    e = (b - SQRT_HALF_BITS) >> 52
    m = bits_float(b - (e << 52))
    k = int_float(e) - (54.0 if sub else 0.0)
    f = m - 1.0
    s = f / (2.0 + f)
    z = s * s
    c10, c9, c8, c7, c6, c5, c4, c3, c2, c1 = LOG_C
    p = ((((((((c10 * z + c9) * z + c8) * z + c7) * z + c6) * z + c5) * z + c4) * z + c3)
         * z + c2) * z + c1
    r = z * p
    hfsq = 0.5 * f * f
    out = k * LN2_HI - ((hfsq - (s * (hfsq + r) + k * LN2_LO)) - f)
    out = -math.inf if x == 0.0 else out
    out = x if x > 1.7976931348623157e308 else out  # +inf
    return out if x >= 0.0 else math.nan  # x < 0 and NaN
