"""The exploratory operators of §2-§3: closed form against quadrature, the volatility factor,
the Gaussian Hamiltonian against the soft-max integral, and the Gibbs maximiser against
Theorem 4."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import integrate

from exploratory import (
    GridPolicy,
    exploratory_diffusion_sq,
    exploratory_drift,
    exploratory_reward,
    exploratory_volatility,
    gibbs_policy,
    lq_hamiltonian,
    solve,
)

XS = np.linspace(-2.0, 2.0, 9)


def test_closed_form_matches_gauss_hermite_scalar(scalar_problem):
    pol = solve(scalar_problem).policy
    diff = scalar_problem.as_diffusion()
    assert np.allclose(exploratory_drift(scalar_problem, pol, XS), exploratory_drift(diff, pol, XS))
    assert np.allclose(
        exploratory_diffusion_sq(scalar_problem, pol, XS), exploratory_diffusion_sq(diff, pol, XS)
    )
    assert np.allclose(
        exploratory_reward(scalar_problem, pol, XS), exploratory_reward(diff, pol, XS)
    )


def test_closed_form_matches_quadrature_matrix(matrix_problem):
    p = matrix_problem
    pol = solve(p).policy
    diff = p.as_diffusion()
    xs = np.random.default_rng(0).normal(size=(5, p.n))
    assert np.allclose(exploratory_drift(p, pol, xs), exploratory_drift(diff, pol, xs, order=6))
    assert np.allclose(
        exploratory_diffusion_sq(p, pol, xs), exploratory_diffusion_sq(diff, pol, xs, order=6)
    )
    assert np.allclose(exploratory_reward(p, pol, xs), exploratory_reward(diff, pol, xs, order=6))
    f = exploratory_volatility(p, pol, xs)
    assert f.shape == (5, p.n, p.d * (1 + p.m))
    assert np.allclose(np.einsum("...ik,...jk->...ij", f, f), exploratory_diffusion_sq(p, pol, xs))
    g = exploratory_volatility(diff, pol, xs, order=6)
    assert g.shape == (5, p.n, p.n)
    assert np.allclose(np.einsum("...ik,...jk->...ij", g, g), exploratory_diffusion_sq(p, pol, xs))


def test_scalar_volatility_is_seed_formula(scalar_problem):
    p = scalar_problem
    pol = solve(p).policy
    C, D = float(p.C.ravel()[0]), float(p.D.ravel()[0])
    mu, s2 = pol.mean(XS), pol.cov(0.0)
    assert np.allclose(
        exploratory_volatility(p, pol, XS), np.sqrt((C * XS + D * mu) ** 2 + D * D * s2)
    )


def test_hamiltonian_is_the_soft_max_integral(scalar_problem):
    """sup_pi [...] = lam ln int exp(f(u)/lam) du, computed by adaptive quadrature."""
    p = scalar_problem
    A, B, C, D, M, R, N, P, Q = (float(getattr(p, k).ravel()[0]) for k in "ABCDMRNPQ")
    for x, g, h in [(0.7, -0.3, -0.5), (-1.5, 0.8, 0.2), (2.0, 0.0, -2.0)]:

        def f(u):
            r = -(0.5 * M * x * x + R * x * u + 0.5 * N * u * u + P * x + Q * u)
            return r + 0.5 * (C * x + D * u) ** 2 * h + (A * x + B * u) * g

        umax = -np.inf
        grid = np.linspace(-50, 50, 20001)
        umax = grid[np.argmax(f(grid))]
        fmax = f(umax)
        val, _ = integrate.quad(
            lambda u: np.exp((f(u) - fmax) / p.lam), -np.inf, np.inf, points=None
        )
        soft = fmax + p.lam * np.log(val)
        H = lq_hamiltonian(p, x, g, h)
        assert float(H.value) == pytest.approx(soft, abs=1e-9)


def test_gibbs_reproduces_theorem_4(scalar_problem):
    sol = solve(scalar_problem)
    u = np.linspace(-4, 4, 2001)
    h = u[1] - u[0]
    gibbs = gibbs_policy(scalar_problem, sol.gradient, lambda x: np.full_like(x, sol.k2), u)
    assert isinstance(gibbs, GridPolicy)
    assert np.allclose(gibbs.mean(XS), sol.policy.mean(XS), atol=1e-10)
    # the histogram density adds the cell variance h^2/12 to the Gaussian's
    assert np.allclose(gibbs.cov(XS), sol.policy.cov(0.0) + h * h / 12, atol=1e-10)


def test_grid_policy_quadrature_route(scalar_problem):
    """r~ of a Gibbs grid policy by the nodal rule: spectrally accurate for the smooth Gibbs
    density (the integrand decays like a Gaussian), so already ~1e-10 at 201 nodes."""
    sol = solve(scalar_problem)
    errs = []
    for K in (201, 401, 801):
        u = np.linspace(-4, 4, K)
        gibbs = gibbs_policy(scalar_problem, sol.gradient, lambda x: np.full_like(x, sol.k2), u)
        errs.append(
            np.max(
                np.abs(
                    exploratory_reward(scalar_problem.as_diffusion(), gibbs, XS)
                    - exploratory_reward(scalar_problem, sol.policy, XS)
                )
            )
        )
    assert max(errs) < 1e-9
