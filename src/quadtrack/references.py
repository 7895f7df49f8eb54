"""Reference trajectories (x_d, y_d, z_d, ψ_d) with exact derivatives up to order 4.

The controller of Section III needs X_d up to X_d⁽⁴⁾ and z_d up to z_d⁽⁴⁾. A
trajectory is a small object with one method, ``at(t) -> (4, 5) array`` (rows
x_d, y_d, z_d, ψ_d; columns derivative orders 0..4). Write your own by
subclassing :class:`Trajectory`; every engine accepts it (the compiled engine
tabulates it on its step grid).

Built-in trajectories reduce to two compiled kernels, so each formula exists once:

* ``HARMONIC``: per axis ``c + v t + Σ_k a_k sin(w_k t + φ_k)`` (paper eq 19, hover,
  circle, helix, lemniscate);
* ``PPOLY``: a piecewise polynomial in local time (smooth step, minimum snap),
  holding its end points outside its time span.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numba import types as nbtypes

from .jit import ConstantType, compiled_overload, kernel, register_constant
from .layout import NREF_ORDER, NREF_OUT
from .mathfn import sincos
from .validation import (
    ConfigError,
    require_bool,
    require_finite,
    require_positive,
    require_vector,
)

REF_HARMONIC = 0
REF_PPOLY = 1
REF_TABLE = 2


class RefKind:
    """A reference kind (REF_HARMONIC, REF_PPOLY, REF_TABLE) as a compile-time constant: the
    engines compile only that kind's evaluation for it (a single run of the paper's
    harmonic reference compiles neither the piecewise polynomial nor the table, ≈ 1.5 s of
    a first run); an int kind compiles all three and branches."""

    def __init__(self, kind: int) -> None:
        self.kind = int(kind)


class RefKindType(ConstantType):
    """:class:`RefKind` in compiled code: ``value`` the kind."""


register_constant(RefKind, RefKindType, "kind")


def kind_constant(kinds: np.ndarray):
    """A :class:`RefKind` if every run of ``kinds`` flies the same kind (their engines then
    compile only it), else the array itself."""
    k = np.unique(np.asarray(kinds))
    return RefKind(int(k[0])) if k.size == 1 else kinds


def kind_of_run(kinds, r):  # pragma: no cover - compiled only
    """Run r's reference kind: ``kinds`` itself if it is a :class:`RefKind`, else kinds[r]."""
    raise NotImplementedError("compiled code only")


@compiled_overload(kind_of_run)
def _kind_of_run(kinds, r):
    if isinstance(kinds, RefKindType):
        def one(kinds, r):
            return kinds
        return one
    if isinstance(kinds, nbtypes.Array):
        def each(kinds, r):
            return kinds[r]
        return each
    return None


@kernel(forceinline=True)
def _harmonic_eval(rp, t, out) -> None:
    # layout (see Harmonic._pack): [nfreq, offsets(4), rates(4), then per frequency
    # w, nterm, nterm × (axis, α, β)] with a·sin(wt + φ) = α sin wt + β cos wt
    for a in range(NREF_OUT):
        out[a, 0] = rp[1 + a] + rp[5 + a] * t
        out[a, 1] = rp[5 + a]
        for k in range(2, NREF_ORDER):
            out[a, k] = 0.0
    nfreq = int(rp[0])
    i = 9
    for _ in range(nfreq):
        w, nterm = rp[i], int(rp[i + 1])
        i += 2
        s, c = sincos(w * t)  # once per distinct frequency
        w2 = w * w
        for _ in range(nterm):
            a, al, be = int(rp[i]), rp[i + 1], rp[i + 2]
            i += 3
            v0 = al * s + be * c
            v1 = w * (al * c - be * s)
            # d^k/dt^k: v0, v1, −w²v0, −w²v1, w⁴v0
            out[a, 0] += v0
            out[a, 1] += v1
            out[a, 2] -= w2 * v0
            out[a, 3] -= w2 * v1
            out[a, 4] += w2 * w2 * v0


@kernel
def _ppoly_eval(rp, t, out) -> None:
    nseg = int(rp[0])
    ncoef = int(rp[1])
    breaks = rp[2:3 + nseg]
    coef0 = 3 + nseg
    hold = False
    if t <= breaks[0]:
        j, tau, hold = 0, 0.0, True
    elif t >= breaks[nseg]:
        j, tau, hold = nseg - 1, breaks[nseg] - breaks[nseg - 1], True
    else:
        j = np.searchsorted(breaks, t, side="right") - 1
        tau = t - breaks[j]
    for a in range(NREF_OUT):
        base = coef0 + (a * nseg + j) * ncoef
        for k in range(NREF_ORDER):
            acc = 0.0
            if not (hold and k > 0):
                # Horner on the k-th derivative: Σ_i c_i i!/(i-k)! τ^(i-k)
                for i in range(ncoef - 1, k - 1, -1):
                    fac = 1.0
                    for m in range(i - k + 1, i + 1):
                        fac *= m
                    acc = acc * tau + rp[base + i] * fac
            out[a, k] = acc


@kernel
def _table_eval(rp, t, out) -> None:
    t0, dt, n = rp[0], rp[1], int(rp[2])
    u = (t - t0) / dt
    i = math.floor(u)
    i = min(max(i, 0), n - 2)
    w = min(max(u - i, 0.0), 1.0)
    base = 3
    size = NREF_OUT * NREF_ORDER
    for a in range(NREF_OUT):
        for k in range(NREF_ORDER):
            lo = rp[base + i * size + a * NREF_ORDER + k]
            hi = rp[base + (i + 1) * size + a * NREF_ORDER + k]
            out[a, k] = lo + w * (hi - lo)


@kernel(inline=True)
def reference_eval_any(kind: int, rp, t: float, out) -> None:
    """Fill out[4, 5] with the reference of an int ``kind`` and its derivatives at time t
    [s] (every kind compiled, one taken)."""
    if kind == REF_HARMONIC:
        _harmonic_eval(rp, t, out)
    elif kind == REF_PPOLY:
        _ppoly_eval(rp, t, out)
    else:
        _table_eval(rp, t, out)


def reference_eval(kind, rp, t: float, out) -> None:  # pragma: no cover - compiled only
    """Fill out[4, 5] with the reference and its derivatives at time t [s]; ``kind`` an int
    (:func:`reference_eval_any`) or a :class:`RefKind` (only that kind compiled)."""
    raise NotImplementedError("compiled code only")


@compiled_overload(reference_eval)
def _reference_eval(kind, rp, t, out):
    if isinstance(kind, RefKindType):
        ev = {REF_HARMONIC: _harmonic_eval, REF_PPOLY: _ppoly_eval,
              REF_TABLE: _table_eval}[kind.value]

        def one(kind, rp, t, out):
            ev(rp, t, out)
        return one
    if isinstance(kind, nbtypes.Integer):
        def any_kind(kind, rp, t, out):
            reference_eval_any(kind, rp, t, out)
        return any_kind
    return None


@kernel
def reference_eval_call(kind, rp, t: float, out) -> None:
    """:func:`reference_eval` as a real call: for the engines' cold paths (the initial
    state, a logged sample), where inlining it would only cost compile time."""
    reference_eval(kind, rp, t, out)


@kernel
def reference_eval_many(kind: int, rp, t, out) -> None:
    """:func:`reference_eval` over an array of times; out has shape (n, 4, 5). Through the
    real call :func:`reference_eval_call` (for results and plots, off the hot path): a
    third inlined copy of every reference kind cost ≈ 0.5 s of a first run's compile."""
    for i in range(t.shape[0]):
        reference_eval_call(kind, rp, t[i], out[i])


def reference_at(traj, t: float) -> np.ndarray:
    """``traj.at(t)`` checked: a finite (4, 5) float array, else a ConfigError that names
    the trajectory (a custom ``at`` returning the wrong shape is never broadcast)."""
    name = type(traj).__name__
    try:
        v = traj.at(float(t))
    except ConfigError:
        raise
    except Exception as exc:  # a user's at() may raise anything: say whose it was
        raise ConfigError(f"reference {name}.at({t:g}) raised {type(exc).__name__}: {exc}"
                          ) from exc
    try:
        a = np.asarray(v, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"reference {name}.at({t:g}) must return a (4, 5) array of numbers "
                          f"(rows x_d, y_d, z_d, ψ_d; columns derivatives 0..4): {exc}") from exc
    if a.shape != (NREF_OUT, NREF_ORDER):
        raise ConfigError(f"reference {name}.at({t:g}) must return shape (4, 5) (rows x_d, y_d, "
                          f"z_d, ψ_d; columns derivatives 0..4), got {a.shape}")
    if not np.all(np.isfinite(a)):
        bad = np.argwhere(~np.isfinite(a))[0]
        raise ConfigError(f"reference {name}.at({t:g}) is not finite: row {bad[0]} "
                          f"(x_d, y_d, z_d, ψ_d), derivative {bad[1]} = {a[tuple(bad)]}")
    return a


class Trajectory:
    """Base class: subclass and implement :meth:`at`, or supply a compiled spec."""

    #: (kind, params) when the trajectory is one of the compiled kernels.
    _spec: tuple[int, np.ndarray] | None = None

    def at(self, t: float) -> np.ndarray:
        """Reference and derivatives at time t: array (4, 5), rows x_d, y_d, z_d, ψ_d."""
        if self._spec is None:
            raise NotImplementedError("a custom Trajectory must implement at(t)")
        out = np.empty((NREF_OUT, NREF_ORDER))
        # the engines' called copy (compiled for their cold paths anyway), for this kind only
        reference_eval_call(RefKind(self._spec[0]), self._spec[1], float(t), out)
        return out

    def evaluate(self, t: float | Sequence[float] | np.ndarray) -> np.ndarray:
        """Vectorised :meth:`at`: scalar t gives (4, 5), an array of n times gives (n, 4, 5)."""
        ts = np.asarray(t, dtype=float)
        if ts.ndim == 0:
            return self.at(float(ts))
        out = np.empty((ts.size, NREF_OUT, NREF_ORDER))
        if self._spec is not None:
            reference_eval_many(RefKind(self._spec[0]), self._spec[1], ts.ravel(), out)
        else:
            for i, ti in enumerate(ts.ravel()):
                out[i] = reference_at(self, ti)
        return out

    def compiled_spec(self) -> tuple[int, np.ndarray] | None:
        """(kernel kind, parameter array) for compiled engines, None for Python-only objects."""
        return self._spec

    def tabulate(self, t0: float, dt: float, n: int) -> tuple[int, np.ndarray]:
        """A compiled TABLE spec sampling at t0 + i·dt, i < n (exact on the grid)."""
        ts = t0 + dt * np.arange(n)
        vals = self.evaluate(ts).reshape(n, -1)
        return REF_TABLE, np.concatenate(([t0, dt, float(n)], vals.ravel()))

    def describe(self) -> dict:
        """Parameters, for logs and metrics files."""
        return {"type": type(self).__name__}


# --------------------------------------------------------------------------
# harmonic family
# --------------------------------------------------------------------------
class Harmonic(Trajectory):
    """Each axis ``offset + rate·t + Σ amp·sin(freq·t + phase)``; exact derivatives to any order.

    ``terms[a]`` is a list of (amp, freq [rad/s], phase [rad]) for axis a
    (0 x, 1 y, 2 z, 3 ψ).
    """

    def __init__(self, offset: Sequence[float] = (0, 0, 0, 0), rate: Sequence[float] = (0, 0, 0, 0),
                 terms: Sequence[Sequence[tuple[float, float, float]]] = ((), (), (), ())) -> None:
        offset = require_vector("reference.offset", offset, 4)
        rate = require_vector("reference.rate", rate, 4)
        if len(terms) != 4:
            raise ConfigError("reference.terms must have 4 lists (x, y, z, psi)")
        terms = [[require_vector(f"reference.terms[{a}][{j}] (amp, freq, phase)", term, 3)
                  for j, term in enumerate(ts)] for a, ts in enumerate(terms)]
        self._spec = (REF_HARMONIC, self._pack(offset, rate, terms))
        self.offset, self.rate, self.terms = offset, rate, [list(t) for t in terms]

    @staticmethod
    def _pack(offset, rate, terms) -> np.ndarray:
        """Kernel parameters, terms grouped by frequency so each sin/cos pair is taken once
        per distinct frequency (eq 19 has two: ω and 2ω)."""
        groups: dict[float, list[float]] = {}
        for a, ts in enumerate(terms):
            for amp, w, ph in ts:
                groups.setdefault(float(w), []).extend(
                    [float(a), amp * math.cos(ph), amp * math.sin(ph)])
        rp = [float(len(groups)), *offset, *rate]
        for w, vals in groups.items():
            rp += [w, len(vals) / 3, *vals]
        return np.array(rp, dtype=float)

    def describe(self) -> dict:
        return {"type": "harmonic", "offset": list(self.offset), "rate": list(self.rate),
                "terms": self.terms}


class PaperTrajectory(Harmonic):
    """Eq (19): x_d = A sin(ωt), y_d = A cos(ωt), z_d = z0 + A_z cos²(ωt), ψ_d = A_ψ sin(ωt).

    Defaults A = 10 m, ω = 0.2 rad/s, z0 = 0.2 m, A_z = 10 m, A_ψ = 1 rad.
    cos²(ωt) is written (1 + cos 2ωt)/2 so the harmonic kernel is exact.
    """

    def __init__(self, amplitude: float = 10.0, omega: float = 0.2, z_offset: float = 0.2,
                 z_amplitude: float = 10.0, yaw_amplitude: float = 1.0) -> None:
        A = require_finite("reference.amplitude", amplitude)
        w = require_finite("reference.omega", omega)
        z0 = require_finite("reference.z_offset", z_offset)
        Az = require_finite("reference.z_amplitude", z_amplitude)
        Ap = require_finite("reference.yaw_amplitude", yaw_amplitude)
        super().__init__(
            offset=(0.0, 0.0, z0 + Az / 2.0, 0.0),
            terms=(
                [(A, w, 0.0)],
                [(A, w, math.pi / 2.0)],
                [(Az / 2.0, 2.0 * w, math.pi / 2.0)],
                [(Ap, w, 0.0)],
            ),
        )
        self.params = {"amplitude": A, "omega": w, "z_offset": z0, "z_amplitude": Az,
                       "yaw_amplitude": Ap}

    def describe(self) -> dict:
        return {"type": "paper", **self.params}


class Hover(Harmonic):
    """Constant set point (x, y, z, ψ)."""

    def __init__(self, position: Sequence[float] = (0.0, 0.0, 0.0), yaw: float = 0.0) -> None:
        p = require_vector("reference.position", position, 3)
        y = require_finite("reference.yaw", yaw)
        super().__init__(offset=(*p, y))
        self.position, self.yaw = p, y

    def describe(self) -> dict:
        return {"type": "hover", "position": list(self.position), "yaw": self.yaw}


class Circle(Harmonic):
    """Horizontal circle of radius ρ about ``center`` at angular rate ω, optional climb rate.

    x_d = c_x + ρ cos(ωt), y_d = c_y + ρ sin(ωt), z_d = c_z + v_z t; ψ_d constant or,
    with ``face_velocity``, ψ_d = ωt + π/2 (nose along the path).
    """

    def __init__(self, radius: float = 2.0, omega: float = 0.5,
                 center: Sequence[float] = (0.0, 0.0, -2.0), climb_rate: float = 0.0,
                 yaw: float = 0.0, face_velocity: bool = False) -> None:
        rho = require_positive("reference.radius", radius)
        w = require_finite("reference.omega", omega)
        c = require_vector("reference.center", center, 3)
        vz = require_finite("reference.climb_rate", climb_rate)
        y0 = require_finite("reference.yaw", yaw)
        face_velocity = require_bool("reference.face_velocity", face_velocity)
        yaw_rate = w if face_velocity else 0.0
        super().__init__(
            offset=(c[0], c[1], c[2], y0 + (math.pi / 2.0 if face_velocity else 0.0)),
            rate=(0.0, 0.0, vz, yaw_rate),
            terms=([(rho, w, math.pi / 2.0)], [(rho, w, 0.0)], [], []),
        )
        self.params = {"radius": rho, "omega": w, "center": list(c), "climb_rate": vz,
                       "yaw": y0, "face_velocity": bool(face_velocity)}

    def describe(self) -> dict:
        return {"type": "circle", **self.params}


class Helix(Circle):
    """Circle with a constant vertical rate (NED: negative climb_rate climbs)."""

    def __init__(self, radius: float = 2.0, omega: float = 0.5,
                 center: Sequence[float] = (0.0, 0.0, -2.0), climb_rate: float = -0.2,
                 yaw: float = 0.0, face_velocity: bool = False) -> None:
        super().__init__(radius, omega, center, climb_rate, yaw, face_velocity)

    def describe(self) -> dict:
        return {**super().describe(), "type": "helix"}


class Lemniscate(Harmonic):
    """Figure eight (lemniscate of Gerono): x_d = c_x + a sin(ωt), y_d = c_y + (a/2) sin(2ωt)."""

    def __init__(self, amplitude: float = 2.0, omega: float = 0.5,
                 center: Sequence[float] = (0.0, 0.0, -2.0), yaw: float = 0.0) -> None:
        a = require_positive("reference.amplitude", amplitude)
        w = require_finite("reference.omega", omega)
        c = require_vector("reference.center", center, 3)
        y0 = require_finite("reference.yaw", yaw)
        super().__init__(offset=(*c, y0),
                         terms=([(a, w, 0.0)], [(a / 2.0, 2.0 * w, 0.0)], [], []))
        self.params = {"amplitude": a, "omega": w, "center": list(c), "yaw": y0}

    def describe(self) -> dict:
        return {"type": "lemniscate", **self.params}


# --------------------------------------------------------------------------
# piecewise polynomials
# --------------------------------------------------------------------------
class PiecewisePolynomial(Trajectory):
    """Piecewise polynomial: ``coeffs[a, j, i]`` multiplies (t − breaks[j])^i on segment j.

    Outside [breaks[0], breaks[-1]] the end point is held with zero derivatives,
    so the trajectory is as smooth as its end conditions make it.
    """

    def __init__(self, breaks: Sequence[float], coeffs: np.ndarray) -> None:
        b = np.asarray(breaks, dtype=float)
        c = np.asarray(coeffs, dtype=float)
        if b.ndim != 1 or b.size < 2 or np.any(np.diff(b) <= 0):
            raise ConfigError("reference.breaks must be at least 2 strictly increasing times")
        if c.ndim != 3 or c.shape[0] != 4 or c.shape[1] != b.size - 1:
            raise ConfigError(
                f"reference.coeffs must have shape (4, {b.size - 1}, degree+1), got {c.shape}")
        self.breaks, self.coeffs = b, c
        rp = np.concatenate(([float(b.size - 1), float(c.shape[2])], b, c.ravel()))
        self._spec = (REF_PPOLY, rp)

    def describe(self) -> dict:
        return {"type": "piecewise_polynomial", "breaks": self.breaks.tolist(),
                "degree": int(self.coeffs.shape[2] - 1)}


#: s(τ) = 126τ⁵ − 420τ⁶ + 540τ⁷ − 315τ⁸ + 70τ⁹: s(0)=0, s(1)=1, s⁽ᵏ⁾ = 0 at both ends, k ≤ 4.
SMOOTHSTEP9 = np.array([0, 0, 0, 0, 0, 126, -420, 540, -315, 70], dtype=float)


class SmoothStep(PiecewisePolynomial):
    """Straight line from ``start`` to ``end`` (x, y, z, ψ) over [t0, t0 + duration].

    The profile is the degree-9 smooth step, so the reference is C⁴ everywhere
    (derivatives 1..4 vanish at both ends): a step the controller can follow.
    """

    def __init__(self, start: Sequence[float] = (0, 0, 0, 0), end: Sequence[float] = (1, 0, 0, 0),
                 t0: float = 1.0, duration: float = 4.0) -> None:
        p0 = np.array(require_vector("reference.start", start, 4))
        p1 = np.array(require_vector("reference.end", end, 4))
        T = require_positive("reference.duration", duration)
        t0 = require_finite("reference.t0", t0)
        scale = T ** -np.arange(SMOOTHSTEP9.size)
        coeffs = np.zeros((4, 1, SMOOTHSTEP9.size))
        coeffs[:, 0, :] = np.outer(p1 - p0, SMOOTHSTEP9 * scale)
        coeffs[:, 0, 0] += p0
        super().__init__([t0, t0 + T], coeffs)
        self.params = {"start": p0.tolist(), "end": p1.tolist(), "t0": t0, "duration": T}

    def describe(self) -> dict:
        return {"type": "step", **self.params}
