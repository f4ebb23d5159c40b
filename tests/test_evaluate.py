"""Exact policy evaluation from the moment equations (Appendix C)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import integrate

from exploratory import (
    LinearGaussianPolicy,
    LQProblem,
    NotAdmissibleError,
    ParameterError,
    evaluate_policy,
)


def test_moments_match_seed_case_e_formula(scalar_problem):
    """Appendix C's case (e) closed form (correct as printed) against the matrix exponential."""
    p = scalar_problem
    pol = LinearGaussianPolicy(-0.7, 0.2, 0.3)
    A, B, C, D = (float(getattr(p, k).ravel()[0]) for k in "ABCD")
    K, k, phi = -0.7, 0.2, 0.3
    A1, A2, B1, B2, C1 = A + B * K, B * k, C + D * K, D * k, D * D * phi
    ev = evaluate_policy(p, pol)
    x = 1.3
    for t in (0.1, 1.0, 3.0):
        n = (x + A2 / A1) * np.exp(A1 * t) - A2 / A1
        g = 2 * A1 + B1**2
        c1 = 2 * (A2 + B1 * B2) * (A1 * x + A2) / (A1 * (A1 + B1**2))
        c2 = (A1 * (B2**2 + C1) - 2 * A2 * (A2 + B1 * B2)) / (A1 * g)
        m = (x * x + c1 + c2) * np.exp(g * t) - c1 * np.exp(A1 * t) - c2
        mean, second = ev.moments(x, t)
        assert mean == pytest.approx(n, rel=1e-12) and second == pytest.approx(m, rel=1e-11)


def test_moments_seed_case_a_is_misprinted_and_corrected():
    """Case (a), A1 = B1 = 0: m(t) = x^2 + A2 (2x + A2 t) t + (B2^2 + C1) t.

    The seed prints A2 (x + A2 t) t: the factor 2 is missing."""
    p = LQProblem(A=0.0, B=1.0, C=0.0, D=0.5, M=1.0, R=0.0, N=1.0, P=0.0, Q=0.0, rho=1.0, lam=0.1)
    pol = LinearGaussianPolicy(0.0, 0.4, 0.2)
    A2, B2, C1, x, t = 0.4, 0.5 * 0.4, 0.25 * 0.2, 1.5, 2.0
    _, second = evaluate_policy(p, pol).moments(x, t)
    corrected = x * x + A2 * (2 * x + A2 * t) * t + (B2**2 + C1) * t
    printed = x * x + A2 * (x + A2 * t) * t + (B2**2 + C1) * t
    assert second == pytest.approx(corrected, rel=1e-12)
    assert abs(second - printed) > 0.1


def test_appendix_A_C0_mean_sign():
    """C = 0, state-independent reward: E X_t = x e^{At} + (BQ/(AN))(1 - e^{At}) (the seed
    prints a minus sign)."""
    A, B, N, Q, x, t = -0.7, 0.9, 1.3, 0.6, 0.4, 1.7
    p = LQProblem(A=A, B=B, C=0.0, D=0.5, M=0.0, R=0.0, N=N, P=0.0, Q=Q, rho=1.0, lam=0.2)
    from exploratory import solve

    mean, _ = evaluate_policy(p, solve(p).policy).moments(x, t)
    corrected = x * np.exp(A * t) + B * Q / (A * N) * (1 - np.exp(A * t))
    printed = x * np.exp(A * t) - B * Q / (A * N) * (1 - np.exp(A * t))
    assert mean == pytest.approx(corrected, rel=1e-12)
    assert abs(mean - printed) > 0.1


def test_value_is_laplace_transform_of_expected_reward(scalar_problem):
    """J(x) = int e^{-rho t} E[r~ + lam H] dt, by adaptive quadrature in t, with E[X_t] and
    E[X_t^2] from Appendix C's case (e) (checked against the print above) and the expected
    reward written out from the problem's coefficients: none of the code's G or ell."""
    p = scalar_problem
    K, k, phi = -0.6, 0.1, 0.15
    pol = LinearGaussianPolicy(K, k, phi)
    ev = evaluate_policy(p, pol)
    A, B, C, D, M, R, N, P, Q = (float(getattr(p, s).ravel()[0]) for s in "ABCDMRNPQ")
    A1, A2, B1, B2, C1 = A + B * K, B * k, C + D * K, D * k, D * D * phi
    x = -0.8
    g = 2 * A1 + B1**2
    c1 = 2 * (A2 + B1 * B2) * (A1 * x + A2) / (A1 * (A1 + B1**2))
    c2 = (A1 * (B2**2 + C1) - 2 * A2 * (A2 + B1 * B2)) / (A1 * g)

    def reward(t):  # E[r(X, u) + lam H] with u ~ N(K X + k, phi)
        n = (x + A2 / A1) * np.exp(A1 * t) - A2 / A1
        m = (x * x + c1 + c2) * np.exp(g * t) - c1 * np.exp(A1 * t) - c2
        eu, eu2, exu = K * n + k, K * K * m + 2 * K * k * n + k * k + phi, K * m + k * n
        r = -(0.5 * M * m + R * exu + 0.5 * N * eu2 + P * n + Q * eu)
        return r + p.lam * 0.5 * np.log(2 * np.pi * np.e * phi)

    f = lambda t: np.exp(-p.rho * t) * reward(t)  # noqa: E731
    direct, _ = integrate.quad(f, 0, 60, limit=200)
    assert ev.value(x) == pytest.approx(direct, rel=1e-9)
    trunc, _ = integrate.quad(f, 0, 2.5)
    assert ev.value(x, horizon=2.5) == pytest.approx(trunc, rel=1e-10)


def test_inadmissible_policy_raises(scalar_problem):
    p = scalar_problem.replace(A=2.0)
    ev = evaluate_policy(p, LinearGaussianPolicy(0.0, 0.0, 0.1))
    assert not ev.admissible and ev.growth_rate >= p.rho and ev.k2 is None
    with pytest.raises(NotAdmissibleError, match="grow at rate"):
        ev.value(0.0)


def test_unsupported_policy_named(scalar_problem):
    from exploratory import GaussianPolicy

    with pytest.raises(ParameterError, match="policy"):
        evaluate_policy(scalar_problem, GaussianPolicy(lambda x: x, lambda x: x[..., None] ** 0))
