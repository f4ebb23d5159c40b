"""The exploratory Merton problem with log utility: a problem nonlinear in the state, solved in
closed form (``docs/emv.md``, "Merton, log utility").

A riskless rate r and one risky asset dS = S(mu dt + sigma dW). The investor holds the fraction
pi of the (discounted) wealth x in the risky asset, so dx = x pi ((mu - r) dt + sigma dW), and
maximises E[ln x_T] plus lam times the differential entropy of the relaxed control over
[0, T] (the seed's §2 with a terminal reward and no running one).

**The solution** (derived here; the HJB equation of the seed's §3 in this setting): try
V(t, x) = ln x + (T - t) kappa. Then V_x = 1/x, V_xx = -1/x^2, and the Hamiltonian's integrand
at a fraction pi is x pi (mu - r) V_x + 1/2 x^2 pi^2 sigma^2 V_xx = (mu - r) pi - sigma^2 pi^2 / 2,
free of x: the Gibbs maximiser is N((mu - r) / sigma^2, lam / sigma^2), the same at every
(t, x), and the supremum is sharpe^2 / 2 + (lam / 2) ln(2 pi lam / sigma^2) with
sharpe = (mu - r) / sigma. V_t + sup = 0 gives kappa equal to that supremum. The classical
(lam = 0) optimum is Merton's fraction (mu - r) / sigma^2 with V = ln x + (T - t) sharpe^2 / 2;
under the exploratory policy E[ln x_T] = ln x_0 + T (sharpe^2 / 2 - lam / 2): exploring costs
lam T / 2 of log-utility, as Theorem 8's lam / (2 rho) in the discounted LQ problem.

**What data allow.** From Y years of prices the excess return mu - r is known to
sigma / sqrt(Y) (sigma from the quadratic variation), so the Merton fraction to
1 / (sigma sqrt(Y)): relative to the fraction, 1 / (sharpe sqrt(Y)) (:func:`fraction_error`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..errors import ParameterError

__all__ = ["MertonProblem", "MertonSolution", "solve_merton", "fraction_error"]

_REF = "the exploratory Merton problem (docs/emv.md)"


@dataclass(frozen=True)
class MertonProblem:
    """The market (mu, sigma, r), the horizon T, the temperature lam and the start x0 > 0.

    Raises:
        ParameterError: a non-finite number, sigma, T or x0 not > 0, or lam < 0.
    """

    mu: float
    sigma: float
    r: float
    T: float = 1.0
    lam: float = 0.1
    x0: float = 1.0

    def __post_init__(self) -> None:
        for k in ("mu", "sigma", "r", "T", "lam", "x0"):
            v = getattr(self, k)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ParameterError(k, f"must be a finite number, got {v!r}", _REF)
        for k in ("sigma", "T", "x0"):
            if getattr(self, k) <= 0:
                raise ParameterError(k, f"must be > 0, got {getattr(self, k)!r}", _REF)
        if self.lam < 0:
            raise ParameterError("lam", f"must be >= 0, got {self.lam!r}", _REF)

    @property
    def sharpe(self) -> float:
        """(mu - r) / sigma."""
        return (self.mu - self.r) / self.sigma


@dataclass(frozen=True)
class MertonSolution:
    """The closed form (module docstring).

    Attributes:
        problem: the problem.
        fraction_mean: (mu - r) / sigma^2, the mean of the optimal fraction.
        fraction_variance: lam / sigma^2, its variance (0 for lam = 0).
        kappa: the value's rate, V(t, x) = ln x + (T - t) kappa.
        expected_log_wealth: E[ln x_T] under the optimum (without the entropy).
        exploration_cost: lam T / 2, the log-utility given up by exploring.
    """

    problem: MertonProblem
    fraction_mean: float
    fraction_variance: float
    kappa: float
    expected_log_wealth: float
    exploration_cost: float

    def value(self, t: float, x: float) -> float:
        """V(t, x) = ln x + (T - t) kappa, for 0 <= t <= T and x > 0."""
        if not (0 <= t <= self.problem.T) or not x > 0:
            raise ParameterError("t, x", "need 0 <= t <= T and x > 0", _REF)
        return math.log(x) + (self.problem.T - t) * self.kappa


def solve_merton(problem: MertonProblem) -> MertonSolution:
    """The exploratory optimum of the log-utility Merton problem (module docstring)."""
    p = problem
    s2 = p.sharpe**2
    entropy = 0.0 if p.lam == 0 else 0.5 * p.lam * math.log(2 * math.pi * p.lam / p.sigma**2)
    return MertonSolution(
        problem=p,
        fraction_mean=(p.mu - p.r) / p.sigma**2,
        fraction_variance=p.lam / p.sigma**2,
        kappa=s2 / 2 + entropy,
        expected_log_wealth=math.log(p.x0) + p.T * (s2 - p.lam) / 2,
        exploration_cost=p.lam * p.T / 2,
    )


def fraction_error(problem: MertonProblem, years: float) -> float:
    """The standard deviation of the Merton fraction estimated from ``years`` years of prices,
    relative to the fraction: 1 / (|sharpe| sqrt(years)) (module docstring)."""
    if not (math.isfinite(years) and years > 0):
        raise ParameterError("years", f"must be finite and > 0, got {years!r}", _REF)
    if problem.sharpe == 0:
        return math.inf
    return 1.0 / (abs(problem.sharpe) * math.sqrt(years))
