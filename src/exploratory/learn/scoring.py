"""Scoring learned policies exactly, from the moment equations (no Monte Carlo noise).

* gap left = E[V*(X0) - J(X0)] / E[V*(X0) - J0(X0)], a ratio of means over X0 ~ U(lo, hi)^n,
  with J0 the value of the trivial policy N(0, Sigma*);
* the gap at a state x0, (V*(x0) - J(x0)) / (V*(x0) - J0(x0)): the regret over the trivial
  policy's regret there (well conditioned where V*(x0) is near 0, unlike the relative regret);
* relative regret (V*(x) - J(x)) / |V*(x)| at given states;
* parameter errors: the mean gain and offset, and the covariance relative to Sigma*.

A quadratic f(x) = 1/2 x'K2x + k1'x + k0 has E f(X0) = 1/2 tr(K2) s2 + k1'1 m1 + k0 under the
uniform law, with m1 = (lo + hi)/2 and s2 = E[X0_i^2] = (lo^2 + lo hi + hi^2)/3; the
off-diagonal terms use m1^2.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError
from ..evaluate import evaluate_policy
from ..lq import solve
from ..policy import LinearGaussianPolicy
from ..problem import LQProblem

__all__ = ["Score", "score_policy", "GapEnds", "gap_ends", "mean_value", "pointwise_gap"]


@dataclass(frozen=True)
class Score:
    """The score of a policy. ``gap_left`` is inf for an inadmissible policy."""

    gap_left: float
    regret: dict[float, float]
    gain_error: float
    offset_error: float
    variance_ratio: float
    admissible: bool


def _mean_uniform(problem: LQProblem, K2, k1, k0, lo: float, hi: float) -> float:
    n = problem.n
    K2 = np.atleast_2d(np.asarray(K2, float))
    k1 = np.atleast_1d(np.asarray(k1, float))
    m1 = 0.5 * (lo + hi)
    s2 = (lo * lo + lo * hi + hi * hi) / 3.0
    Exx = np.full((n, n), m1 * m1)
    np.fill_diagonal(Exx, s2)
    return float(0.5 * np.sum(K2 * Exx) + k1.sum() * m1 + k0)


@dataclass(frozen=True)
class GapEnds:
    """The two ends of the gap left: E V*(X0), the optimum, and E J0(X0), the trivial policy
    N(0, Sigma*) (-inf if J0 is not finite), X0 ~ U(lo, hi)^n."""

    optimal: float
    trivial: float


def trivial_policy(star: LinearGaussianPolicy) -> LinearGaussianPolicy:
    """N(0, Sigma*): the optimum's covariance with the mean set to 0 (the gap's reference)."""
    return LinearGaussianPolicy(
        np.zeros_like(star.mean_gain), np.zeros_like(star.mean_offset), star.covariance
    )


def gap_ends(problem: LQProblem, x0_low: float = -2.0, x0_high: float = 2.0) -> GapEnds:
    """E V*(X0) and E J0(X0) (see :class:`GapEnds`), exact.

    Raises:
        ParameterError: if J0 is not finite (the trivial policy is not admissible) or if
            E V* = E J0 (the gap left would be 0/0).
    """
    opt = solve(problem)
    ev0 = evaluate_policy(problem, trivial_policy(opt.policy))
    if not ev0.admissible:
        raise ParameterError(
            "A, C",
            "the gap left needs the trivial policy N(0, Sigma*) to be admissible (for a scalar "
            f"problem 2A + C^2 < rho); its second moments grow at rate {ev0.growth_rate:.6g} "
            f">= rho = {problem.rho:g}",
            "the scoring of issue 4; conditions (iv)-(v) of Section 4",
        )
    vstar = _mean_uniform(problem, opt.k2, opt.k1, opt.k0, x0_low, x0_high)
    j0 = _mean_uniform(problem, ev0.k2, ev0.k1, ev0.k0, x0_low, x0_high)
    if not vstar - j0 > 1e-12 * max(1.0, abs(vstar)):
        raise ParameterError(
            "B, D, R, Q",
            "the gap left is undefined: the trivial policy N(0, Sigma*) is already optimal "
            f"(E V* - E J0 = {vstar - j0:.3g}); the mean of the control does not matter, as "
            "when B = D = 0 and R = Q = 0",
            "the scoring of issue 4",
        )
    return GapEnds(vstar, j0)


def mean_value(
    problem: LQProblem, policy: LinearGaussianPolicy, x0_low: float = -2.0, x0_high: float = 2.0
) -> float:
    """E J(X0) of a linear-Gaussian policy, X0 ~ U(lo, hi)^n, exact (-inf if inadmissible)."""
    ev = evaluate_policy(problem, policy)
    if not ev.admissible:
        return -np.inf
    return _mean_uniform(problem, ev.k2, ev.k1, ev.k0, x0_low, x0_high)


def score_policy(
    problem: LQProblem,
    policy: LinearGaussianPolicy,
    *,
    x0_low: float = -2.0,
    x0_high: float = 2.0,
    states=(-1.0, 1.0),
) -> Score:
    """Exact scores of ``policy`` on ``problem`` (see the module docstring)."""
    opt = solve(problem)
    star = opt.policy
    ends = gap_ends(problem, x0_low, x0_high)
    vstar, j0 = ends.optimal, ends.trivial
    ev = evaluate_policy(problem, policy)
    gain_err = float(np.max(np.abs(policy.mean_gain - star.mean_gain)))
    off_err = float(np.max(np.abs(policy.mean_offset - star.mean_offset)))
    vr = float(np.max(np.linalg.eigvals(np.linalg.solve(star.covariance, policy.covariance)).real))
    if not ev.admissible:
        return Score(np.inf, {}, gain_err, off_err, vr, False)
    j = _mean_uniform(problem, ev.k2, ev.k1, ev.k0, x0_low, x0_high)
    gap = (vstar - j) / (vstar - j0)
    regret = {}
    for s in states:
        x = s if problem.is_scalar else np.full(problem.n, s)
        v = float(opt.value(x))
        regret[s] = (v - float(ev.value(x))) / abs(v)
    return Score(float(gap), regret, gain_err, off_err, vr, True)


def pointwise_gap(problem: LQProblem, policy: LinearGaussianPolicy, x0) -> float:
    """(V*(x0) - J(x0)) / (V*(x0) - J0(x0)), exact: the regret at ``x0`` over the regret of the
    trivial policy N(0, Sigma*) there (inf for an inadmissible policy).

    Raises:
        ParameterError: as :func:`gap_ends`, if J0 is not finite.
    """
    gap_ends(problem)
    opt = solve(problem)
    x = x0 if problem.is_scalar else np.broadcast_to(np.asarray(x0, float), (problem.n,))
    ev = evaluate_policy(problem, policy)
    if not ev.admissible:
        return np.inf
    v = float(opt.value(x))
    j0 = float(evaluate_policy(problem, trivial_policy(opt.policy)).value(x))
    return (v - float(ev.value(x))) / (v - j0)
