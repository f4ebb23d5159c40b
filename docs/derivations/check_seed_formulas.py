"""Independent checks of the seed's printed formulas (see docs/departures.md).

Run: ``python docs/derivations/check_seed_formulas.py`` (needs sympy; not a library dependency).

1. The HJB residual of (32) with the printed eq. (37) and with the corrected k1.
2. Appendix B's eq. (54): its second line, its third line as printed, the third
   line with squared denominators, and the identity -sqrt(discriminant)/(N - k2 D^2).
3. Appendix C's explicit moment solutions (a)-(e), substituted into their ODE with sympy:
   a residual of 0 means the printed formula is right.

The code is deliberately self-contained (plain formulas, no import of the library), so that it is
an independent route.
"""

from __future__ import annotations

import numpy as np
import sympy as sp


def check_k1_and_decay() -> None:
    A, B, C, D, M, R, N, P, Q = -0.3, 0.8, 0.4, 0.5, 1.2, 0.2, 1.1, 0.3, -0.4
    rho, lam = 1.0, 0.2
    E = B + C * D
    rh = rho - 2 * A - C**2
    a = E**2 + rh * D**2
    b = -(rh * N + 2 * E * R - D**2 * M)
    c = R**2 - M * N
    k2 = (-b - np.sqrt(b * b - 4 * a * c)) / (2 * a)
    al = N - k2 * D**2
    K = (k2 * E - R) / al
    k1_corrected = -(P + K * Q) / (rho - (A + B * K))
    k1_printed = (P * al - Q * R) / (k2 * B * E + (A - rho) * al - B * R)
    x = np.linspace(-3, 3, 7)
    for name, k1 in (("corrected", k1_corrected), ("printed", k1_printed)):
        k0 = (k1 * B - Q) ** 2 / (2 * rho * al) + lam / (2 * rho) * np.log(2 * np.pi * lam / al)
        v, dv, d2v = 0.5 * k2 * x**2 + k1 * x + k0, k2 * x + k1, k2
        beta = C * D * x * d2v + B * dv - R * x - Q
        alpha = N - D**2 * d2v
        H = (
            beta**2 / (2 * alpha)
            + lam / 2 * (np.log(2 * np.pi * np.e * lam / alpha) - 1)
            + 0.5 * (C**2 * d2v - M) * x**2
            + (A * dv - P) * x
        )
        print(f"k1 {name:9s}: max HJB residual {np.max(np.abs(rho * v - H)):.3e}")
    At, C1 = A + B * K, C + D * K
    second = 2 * A + C**2 - rho + 2 * E * (k2 * E - R) / al + D**2 * (k2 * E - R) ** 2 / al**2
    num = k2 * (2 * N - k2 * D**2) * E**2 - (2 * N * R * E - D**2 * R**2)
    third_printed = (
        2 * A
        + C**2
        - rho
        + k2 * (2 * N - k2 * D**2) * E**2 / al
        - (2 * N * R * E - D**2 * R**2) / al
    )
    third_squared = 2 * A + C**2 - rho + num / al**2
    print(f"decay: 2A~+C~1^2-rho = {2 * At + C1**2 - rho:.12f}, second line {second:.12f}")
    print(f"       third line printed {third_printed:.12f}, with (N-k2D^2)^2 {third_squared:.12f}")
    print(f"       -sqrt(disc)/(N-k2D^2) = {-np.sqrt(b * b - 4 * a * c) / al:.12f}")


def check_appendix_c() -> None:
    t, x, A1, A2, B1, B2, C1 = sp.symbols("t x A1 A2 B1 B2 C1")
    gam = A2 + B1 * B2
    c = B2**2 + C1

    def residual(m, A1v, n):
        return sp.simplify(sp.diff(m, t) - ((2 * A1v + B1**2) * m + 2 * gam * n + c))

    n0 = x + A2 * t
    nA = (x + A2 / A1) * sp.exp(A1 * t) - A2 / A1
    m_a = x**2 + A2 * (x + A2 * t) * t + c * t
    print("(a) printed:", residual(m_a, 0, n0).subs(B1, 0))
    m_a_fix = x**2 + A2 * (2 * x + A2 * t) * t + c * t
    print("(a) corrected:", residual(m_a_fix, 0, n0).subs(B1, 0))
    k = 2 * gam * (A2 + B1**2 * (x + c)) / B1**4
    m_b = (x**2 + k) * sp.exp(B1**2 * t) - k
    print("(b) printed:", residual(m_b, 0, n0))
    beta = B1**2
    bb = -2 * gam * A2 / beta
    aa = -(2 * gam * A2 + 2 * gam * beta * x + beta * c) / beta**2
    m_b_fix = (x**2 - aa) * sp.exp(beta * t) + aa + bb * t
    print("(b) corrected:", residual(m_b_fix, 0, n0))
    kc = (A1 * c - 2 * A2 * gam) / A1**2
    m_c = (x**2 + kc) * sp.exp(A1 * t) + 2 * gam * (A1 * x + A2) / A1 * t * sp.exp(A1 * t) - kc
    print("(c) printed:", sp.simplify(residual(m_c, A1, nA).subs(B1**2, -A1)))
    kd = 2 * gam * (A1 * x + A2) / A1**2
    m_d = kd * sp.exp(A1 * t) + (A1 * c - 2 * A2 * gam) / A1**2 * t + x**2 - kd
    # case (d) has 2 A1 + B1^2 = 0: substitute B1^2 = -2 A1 in the ODE's rate
    res_d = sp.simplify(sp.diff(m_d, t) - (2 * gam * nA + c))
    print("(d) printed:", res_d)
    m_d_fix = kd * sp.exp(A1 * t) + (A1 * c - 2 * A2 * gam) / A1 * t + x**2 - kd
    print("(d) corrected:", sp.simplify(sp.diff(m_d_fix, t) - (2 * gam * nA + c)))
    g = 2 * A1 + B1**2
    e1 = 2 * gam * (A1 * x + A2) / (A1 * (A1 + B1**2))
    e2 = (A1 * c - 2 * A2 * gam) / (A1 * g)
    m_e = (x**2 + e1 + e2) * sp.exp(g * t) - e1 * sp.exp(A1 * t) - e2
    print("(e) printed:", residual(m_e, A1, nA))


if __name__ == "__main__":
    check_k1_and_decay()
    check_appendix_c()
