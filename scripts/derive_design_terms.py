"""Symbolic derivation (sympy) of the planar design terms N(ε), M = (∂N/∂ε)W⁻¹ and ṀΩ.

Both design models start from the thrust direction as the SPEC states it:

* eq (9):     m Ẍ = R·[0, 0, −T_T]   →  N = −(R e3)_xy/(cθcφ)
* rigid body: m Ẍ = Rᵀ·[0, 0, −T_T]  →  N = −(Rᵀ e3)_xy/(cθcφ)

with T_T = m γ+/(cθcφ) from eq (11), so Ẍ = γ+ N. Run it to print the simplified
expressions; the test suite imports :func:`symbolic_design_terms` and checks the
compiled functions against it at random points.
"""

from __future__ import annotations

import sympy as sp

phi, theta, psi = sp.symbols("phi theta psi", real=True)
p, q, r = sp.symbols("p q r", real=True)
EPS = sp.Matrix([phi, theta, psi])
OMEGA = sp.Matrix([p, q, r])


def rotation() -> sp.Matrix:
    """R of eq (3), earth → body."""
    cf, sf, ct, st, cp, s_p = (sp.cos(phi), sp.sin(phi), sp.cos(theta), sp.sin(theta),
                               sp.cos(psi), sp.sin(psi))
    return sp.Matrix([
        [ct * cp, ct * s_p, -st],
        [cp * st * sf - s_p * cf, s_p * st * sf + cp * cf, ct * sf],
        [cp * st * cf + s_p * sf, s_p * st * cf - cp * sf, ct * cf],
    ])


def w_matrix() -> sp.Matrix:
    """W of eq (4), Ω = W ε̇."""
    return sp.Matrix([[1, 0, -sp.sin(theta)],
                      [0, sp.cos(phi), sp.cos(theta) * sp.sin(phi)],
                      [0, -sp.sin(phi), sp.cos(theta) * sp.cos(phi)]])


def symbolic_design_terms(model: str):
    """(N, M, ṀΩ) as sympy matrices for model 'eq9' or 'rigid'."""
    R = rotation()
    e3 = sp.Matrix([0, 0, 1])
    b = R * e3 if model == "eq9" else R.T * e3
    N = -sp.Matrix([b[0], b[1]]) / (sp.cos(theta) * sp.cos(phi))
    Winv = w_matrix().inv()
    M = N.jacobian(EPS) * Winv
    eps_dot = Winv * OMEGA
    Mdot = sp.zeros(2, 3)
    for k in range(3):
        Mdot += M.diff(EPS[k]) * eps_dot[k]
    return N, M, Mdot * OMEGA


def lambdified(model: str):
    """Numeric callables f(phi, theta, psi, p, q, r) → (N, M, ṀΩ)."""
    N, M, MdO = symbolic_design_terms(model)
    args = (phi, theta, psi, p, q, r)
    return (sp.lambdify(args, N, "numpy"), sp.lambdify(args, M, "numpy"),
            sp.lambdify(args, MdO, "numpy"))


if __name__ == "__main__":
    for model in ("eq9", "rigid"):
        N, M, _ = symbolic_design_terms(model)
        print(f"== {model} ==")
        print("N =", sp.simplify(N).T)
        print("M =", sp.simplify(M))
