"""The exploratory Merton problem with log utility: the closed form against the Hamiltonian by
quadrature over the fraction, against Monte Carlo of the policy in the GBM market, and the
information that 20 years of prices hold about the Merton fraction."""

from __future__ import annotations

import math

import numpy as np
import pytest

from exploratory.applications.market import Market, training_sample
from exploratory.applications.merton import (
    MertonProblem,
    fraction_error,
    solve_merton,
)
from exploratory.errors import ParameterError

P = MertonProblem(mu=0.1, sigma=0.2, r=0.02, T=1.0, lam=0.1)


@pytest.mark.parametrize("x", [0.5, 1.0, 3.0])
def test_the_value_solves_the_hjb_equation_by_quadrature(x):
    """V = ln x + (T - t) kappa: V_t + lam ln int exp(f(pi)/lam) dpi = 0 with
    f = x pi (mu - r) V_x + x^2 pi^2 sigma^2 V_xx / 2, the integral by quadrature (no Gaussian
    formula), at several wealths: the Hamiltonian does not depend on x."""
    sol = solve_merton(P)
    pi = np.linspace(-60, 60, 240_001)
    Vx, Vxx = 1 / x, -1 / x**2
    f = x * pi * (P.mu - P.r) * Vx + 0.5 * x**2 * pi**2 * P.sigma**2 * Vxx
    top = f.max()
    H = top + P.lam * math.log(np.trapezoid(np.exp((f - top) / P.lam), pi))
    assert H == pytest.approx(sol.kappa, abs=1e-9)  # -V_t = kappa
    assert sol.value(0.0, x) == pytest.approx(math.log(x) + P.T * sol.kappa)


def test_monte_carlo_of_the_exploratory_policy_gives_its_expected_log_wealth():
    """The Gaussian fraction N((mu - r)/sigma^2, lam/sigma^2) sampled at every step of a daily
    grid in the exact GBM market: E[ln x_T], extrapolated to dt -> 0 from 126 and 252 steps
    (Richardson, the grid's error being O(dt)), is ln x0 + T (sharpe^2 - lam) / 2 within four
    standard errors; the classical fraction gives ln x0 + T sharpe^2 / 2."""
    sol = solve_merton(P)
    m = Market(P.mu, P.sigma, P.r)
    for lam, want in ((P.lam, sol.expected_log_wealth), (0.0, P.T * P.sharpe**2 / 2)):
        est = []
        for steps, seed in ((126, 1), (252, 2)):
            R = m.paths(40_000, steps, P.T / steps, seed=seed).returns
            rng = np.random.default_rng(seed + 10)
            frac = sol.fraction_mean + math.sqrt(lam) / P.sigma * rng.standard_normal(R.shape)
            logx = np.sum(np.log1p(frac * R), axis=1)
            est.append((logx.mean(), logx.std() / math.sqrt(logx.size)))
        value = 2 * est[1][0] - est[0][0]
        se = math.hypot(2 * est[1][1], est[0][1])
        assert abs(value - want) < 4 * se, (lam, value, want, se)


def test_twenty_years_know_the_fraction_to_one_over_sharpe_root_twenty():
    """The plug-in fraction (mu_hat - r) / sigma_hat^2 from 400 independent 20-year samples:
    its relative standard deviation is fraction_error = 1 / (sharpe sqrt(20)) within four
    standard errors; so 2 % needs sharpe^2 years >= 2500, which 20 years of this market
    (sharpe 0.4) do not give."""
    m = Market(P.mu, P.sigma, P.r)
    est = []
    for s in np.random.SeedSequence(21).spawn(400):
        logret = np.log1p(training_sample(m, 20, 1 / 252, seed=s))
        var = logret.var() * 252
        excess = logret.mean() * 252 + var / 2
        est.append(excess / var)
    rel = np.array(est) / solve_merton(P).fraction_mean
    want = fraction_error(P, 20)
    assert abs(rel.std(ddof=1) - want) < 4 * want / math.sqrt(2 * 399)
    assert want > 0.02


def test_bad_input_names_the_parameter():
    with pytest.raises(ParameterError, match="sigma"):
        MertonProblem(mu=0.1, sigma=0.0, r=0.02)
    with pytest.raises(ParameterError, match="lam"):
        MertonProblem(mu=0.1, sigma=0.2, r=0.02, lam=-1)
    with pytest.raises(ParameterError, match="years"):
        fraction_error(P, 0)
