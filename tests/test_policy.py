"""Policies: moments, sampling (seeded), log-density and entropy agree with each other and
with independent numerical integration."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import integrate

from exploratory import (
    DiracPolicy,
    GaussianPolicy,
    GridPolicy,
    LinearGaussianPolicy,
    ParameterError,
)


def test_scalar_gaussian_float_in_float_out():
    pi = LinearGaussianPolicy(-0.5, 0.1, 0.04)
    assert pi.mean(2.0) == pytest.approx(-0.9) and isinstance(pi.mean(2.0), float)
    assert pi.cov(2.0) == pytest.approx(0.04)
    assert pi.entropy(0.0) == pytest.approx(0.5 * np.log(2 * np.pi * np.e * 0.04))
    mass, _ = integrate.quad(lambda u: np.exp(pi.log_prob(u, 2.0)), -5, 5)
    assert mass == pytest.approx(1.0, abs=1e-10)
    ent, _ = integrate.quad(lambda u: -np.exp(pi.log_prob(u, 2.0)) * pi.log_prob(u, 2.0), -5, 5)
    assert ent == pytest.approx(pi.entropy(2.0), abs=1e-9)


def test_sampling_is_seeded_and_matches_moments():
    pi = LinearGaussianPolicy([[0.5, -1.0], [0.2, 0.3]], [0.1, -0.2], [[0.3, 0.1], [0.1, 0.2]])
    x = np.broadcast_to(np.array([1.0, 2.0]), (200_000, 2))
    u1 = pi.sample(x, seed=5)
    u2 = pi.sample(x, seed=np.random.default_rng(5))
    assert np.array_equal(u1, u2)
    n = len(u1)
    mean = u1.mean(axis=0)
    se = np.sqrt(np.diag(pi.covariance) / n)
    assert np.all(np.abs(mean - pi.mean(np.array([1.0, 2.0]))) < 4 * se)
    cov = np.cov(u1.T)
    se_cov = np.sqrt(
        (pi.covariance**2 + np.outer(np.diag(pi.covariance), np.diag(pi.covariance))) / n
    )
    assert np.all(np.abs(cov - pi.covariance) < 4 * se_cov)


def test_matrix_log_prob_and_entropy():
    S = np.array([[0.3, 0.1], [0.1, 0.2]])
    pi = LinearGaussianPolicy(np.zeros((2, 1)), [0.0, 0.0], S)
    u = np.array([0.3, -0.1])
    expected = -0.5 * (u @ np.linalg.solve(S, u) + np.log(np.linalg.det(2 * np.pi * S)))
    assert pi.log_prob(u, np.array([0.0])) == pytest.approx(expected)
    assert pi.entropy(np.array([0.0])) == pytest.approx(
        0.5 * np.log(np.linalg.det(2 * np.pi * np.e * S))
    )


def test_invalid_covariance_named():
    with pytest.raises(ParameterError, match="covariance"):
        LinearGaussianPolicy(0.0, 0.0, -1.0)
    with pytest.raises(ParameterError, match="covariance"):
        LinearGaussianPolicy([[0.0]], [0.0], [[1.0, 0.0], [0.0, 1.0]])


def test_dirac_policy():
    pi = DiracPolicy(-0.5, 0.2)
    assert pi.mean(1.0) == pytest.approx(-0.3) and pi.cov(1.0) == 0.0
    assert pi.entropy(1.0) == -np.inf
    assert pi.sample(1.0, seed=1) == pytest.approx(-0.3)
    assert pi.log_prob(-0.3, 1.0) == np.inf and pi.log_prob(0.0, 1.0) == -np.inf


def test_state_dependent_gaussian():
    """Its log-density is the normal one with the state's mean and variance (by quadrature,
    it integrates to 1 and its entropy is 1/2 ln(2 pi e var(x))), and its samples have those
    moments."""
    pi = GaussianPolicy(lambda x: np.sin(x), lambda x: (0.1 + x**2)[..., None], n=1, m=1)
    for x in (0.5, -1.2):
        mu, var = np.sin(x), 0.1 + x * x
        mass, _ = integrate.quad(lambda u: np.exp(pi.log_prob(u, x)), mu - 12, mu + 12)
        mean, _ = integrate.quad(lambda u: u * np.exp(pi.log_prob(u, x)), mu - 12, mu + 12)
        assert mass == pytest.approx(1.0, abs=1e-10) and mean == pytest.approx(mu, abs=1e-10)
        assert pi.entropy(x) == pytest.approx(0.5 * np.log(2 * np.pi * np.e * var), abs=1e-12)
        s = pi.sample(np.full(100_000, x), seed=1)
        assert abs(s.mean() - mu) < 4 * np.sqrt(var / s.size)
        assert abs(s.var() - var) < 4 * var * np.sqrt(2 / s.size)


def test_grid_policy_is_a_consistent_histogram_density():
    u = np.linspace(-3, 3, 61)
    pi = GridPolicy(u, lambda x: -((u - x[..., :1]) ** 2) / 0.5 - 0.3 * u**4)
    x = 0.4
    w = pi.weights(x)
    assert w.sum() == pytest.approx(1.0, abs=1e-14)
    # the histogram density integrates the log-density exactly cell by cell
    f = lambda v: np.exp(pi.log_prob(v, x))  # noqa: E731
    mass = sum(integrate.quad(f, a, b)[0] for a, b in zip(pi.edges[:-1], pi.edges[1:]))
    assert mass == pytest.approx(1.0, abs=1e-12)
    mean = sum(
        integrate.quad(lambda v: v * f(v), a, b)[0] for a, b in zip(pi.edges[:-1], pi.edges[1:])
    )
    assert pi.mean(x) == pytest.approx(mean, abs=1e-12)
    var = sum(
        integrate.quad(lambda v: (v - mean) ** 2 * f(v), a, b)[0]
        for a, b in zip(pi.edges[:-1], pi.edges[1:])
    )
    assert pi.cov(x) == pytest.approx(var, abs=1e-12)
    ent = sum(
        integrate.quad(lambda v: -f(v) * np.log(f(v)), a, b)[0]
        for a, b in zip(pi.edges[:-1], pi.edges[1:])
    )
    assert pi.entropy(x) == pytest.approx(ent, abs=1e-10)
    s = pi.sample(np.full(200_000, x), seed=3)
    assert abs(s.mean() - pi.mean(x)) < 4 * np.sqrt(pi.cov(x) / s.size)
    assert np.all((s >= pi.edges[0]) & (s <= pi.edges[-1]))


def test_grid_policy_validation():
    with pytest.raises(ParameterError, match="u_grid"):
        GridPolicy([0.0, 0.0, 1.0], lambda x: x)
    with pytest.raises(ParameterError, match="seed"):
        LinearGaussianPolicy(0.0, 0.0, 1.0).sample(0.0, seed="abc")
