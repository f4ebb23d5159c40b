"""Learning mean-variance portfolios, and judging them out of sample.

* :func:`plug_in`: the practitioner's baseline. Estimate mu - r and sigma from the training
  episodes' discounted returns (their log-returns are i.i.d. normal with mean
  (mu - r - sigma^2/2) dt and variance sigma^2 dt in a GBM market), then play the classical
  optimum of the estimated market, u = -(sharpe_hat / sigma_hat)(x - w_hat).
* :func:`terminal_moments`: the exact E[x_T] and Var(x_T) of a linear feedback u = gain (x - w)
  traded at every step of the grid in a GBM market. With Y = x - w, Y_{k+1} = Y_k (1 + gain R_k)
  and the returns R_k are i.i.d. and independent of Y_k, so E[Y_T] = Y_0 f1^K and
  E[Y_T^2] = Y_0^2 f2^K, f1 = 1 + gain E[R], f2 = 1 + 2 gain E[R] + gain^2 E[R^2]: no Monte Carlo
  error, so the mean constraint is judged on the exact mean. In a two-regime market without
  drift between episodes (:func:`regime_terminal_moments`) the same recursion runs on
  E[Y_k^j 1{regime k = i}], through the regime's transition matrix.
* :func:`out_of_sample`: run a policy *by its mean* on fresh market paths (a test seed) and
  report the terminal mean, variance and Sharpe ratio (E[x_T] - x0) / sd(x_T), beside the
  omniscient classical optimum run on the same paths, and, in a GBM market, the exact values
  of both (:func:`terminal_moments`). In a :class:`~.market.RegimeMarket` the
  omniscient investor plays, at each step, the classical feedback gain of the market in force
  (its current mu and sigma), with the multiplier of the market in force at the start: a
  reference, not the optimum of the switching market.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from functools import partial
from typing import Any

import numpy as np

from ..errors import ParameterError
from ..model.seeds import SeedLike, as_generator
from .emv import EMVProblem, multiplier
from .market import Market, MarketPaths, RegimeMarket, wealth

__all__ = [
    "EMVResult",
    "LinearPortfolio",
    "steps_of",
    "OutOfSample",
    "plug_in_portfolio",
    "plug_in_from_sample",
    "sample_limit_sharpe",
    "out_of_sample",
    "terminal_moments",
    "regime_terminal_moments",
    "episode_weights",
]

_REF = "mean-variance learning (docs/emv.md)"


@dataclass(frozen=True)
class EMVResult:
    """What every mean-variance learner returns (the plug-in, the martingale learner and the
    EMV algorithm alike).

    Attributes:
        policy: the learned portfolio u = gain (x - w), run by its mean out of sample (None if
            the run diverged).
        algorithm: the learner's name.
        episodes: the training episodes used.
        diverged: the episode at which the run left its parametrisation's domain, or None.
        exploratory: the learned exploratory (Gaussian) policy on the grid, where the learner
            has one, else None.
        parameters: the learner's own final parameters, by name (e.g. ``psi1``, ``theta``).
        history: per round or per averaging window, the parameters after it.
    """

    policy: LinearPortfolio | None
    algorithm: str
    episodes: int
    diverged: int | None = None
    exploratory: Any = None
    parameters: dict[str, Any] = field(default_factory=dict)
    history: list[dict[str, float]] = field(default_factory=list)


@dataclass(frozen=True)
class LinearPortfolio:
    """The feedback u = gain (x - w): the form of the classical and the exploratory optima's
    mean (Wang & Zhou 2020, Theorem 2)."""

    gain: float
    w: float

    def __call__(self, k: int, x: np.ndarray) -> np.ndarray:
        return self.gain * (x - self.w)


def steps_of(problem: EMVProblem, dt: float) -> int:
    """The number of trading steps of dt in [0, T] (dt must divide T)."""
    if not (np.isfinite(dt) and dt > 0):
        raise ParameterError("dt", f"must be finite and > 0, got {dt!r}", _REF)
    if dt > problem.T:
        raise ParameterError("dt", f"must be at most T = {problem.T:g}, got {dt:g}", _REF)
    steps = int(round(problem.T / dt))
    if abs(steps * dt - problem.T) > 1e-9 * problem.T:
        raise ParameterError(
            "dt",
            f"must divide T = {problem.T:g} into whole steps (T/dt = {problem.T / dt:.6g})",
            _REF,
        )
    return steps


def plug_in_portfolio(
    problem: EMVProblem,
    market: Market | RegimeMarket,
    *,
    episodes: int = 20_000,
    dt: float = 1 / 252,
    seed: SeedLike = None,
    half_life: float | None = None,
) -> EMVResult:
    """The plug-in baseline (module docstring), from ``episodes`` training episodes.

    With ``half_life`` (in episodes) the estimates weight episode e by 2^{-(E - 1 - e) /
    half_life}, E the number of episodes: the practitioner's answer to a drifting market."""
    steps = steps_of(problem, dt)
    paths = market.paths(episodes, steps, dt, seed=seed)
    wt = episode_weights(episodes, half_life)[:, None] * np.ones(paths.returns.shape)
    return _plug_in(problem, paths.returns, wt, dt, episodes)


def plug_in_from_sample(problem: EMVProblem, sample: np.ndarray, dt: float = 1 / 252) -> EMVResult:
    """The plug-in baseline (module docstring) from one sample of discounted returns, as under
    a fixed-sample protocol (Jia & Zhou's 20 years); ``episodes`` counts the sample's years."""
    sample = np.asarray(sample, dtype=float)
    return _plug_in(problem, sample, np.ones(sample.shape), dt, sample.size * dt / problem.T)


def _plug_in(problem: EMVProblem, returns: np.ndarray, wt: np.ndarray, dt: float, episodes):
    """The estimates from weighted log-returns, and the classical optimum of the estimate."""
    logret = np.log1p(returns)
    mean = float(np.average(logret, weights=wt))
    var = float(np.average((logret - mean) ** 2, weights=wt)) / dt
    excess = mean / dt + 0.5 * var
    est = EMVProblem(
        mu=problem.r + excess,
        sigma=math.sqrt(var),
        r=problem.r,
        x0=problem.x0,
        z=problem.z,
        T=problem.T,
        lam=problem.lam,
    )
    policy = LinearPortfolio(-est.sharpe / est.sigma, multiplier(est))
    params = {"mu": est.mu, "sigma": est.sigma}
    return EMVResult(policy, "plug-in", int(round(episodes)), parameters=params)


def sample_limit_sharpe(
    problem: EMVProblem, market: Market, years: float, dt: float = 1 / 252, nodes: int = 64
) -> float:
    """The expected out-of-sample Sharpe ratio of the classical optimum of an estimated market
    whose Sharpe ratio is known only from ``years`` years of data: the estimate
    sharpe_hat ~ N(sharpe, 1 / years) (the drift's error sigma / sqrt(years); sigma itself is
    known from the quadratic variation), the policy u = -(sharpe_hat / sigma)(x - w). Its
    terminal Sharpe ratio does not depend on w (> x0), only on the gain; the expectation over
    sharpe_hat is by Gauss-Hermite quadrature with ``nodes`` nodes. What the sample allows the
    efficient plug-in, not a proved bound for every learner."""
    u, weights = np.polynomial.hermite_e.hermegauss(nodes)
    total = 0.0
    for ui, wi in zip(u, weights):
        s_hat = problem.sharpe + ui / math.sqrt(years)
        mean, var = terminal_moments(problem, market, -s_hat / market.sigma, problem.z + 1, dt)
        total += wi * (mean - problem.x0) / math.sqrt(var)
    return total / math.sqrt(2 * math.pi)


def episode_weights(episodes: int, half_life: float | None) -> np.ndarray:
    """1 for every episode, or 2^{-(E - 1 - e) / half_life} for episode e of E."""
    if half_life is None:
        return np.ones(episodes)
    if not (np.isfinite(half_life) and half_life > 0):
        raise ParameterError("half_life", f"must be finite and > 0, got {half_life!r}", _REF)
    return np.exp2(-(episodes - 1 - np.arange(episodes)) / half_life)


def terminal_moments(
    problem: EMVProblem,
    market: Market,
    gain: float,
    w: float,
    dt: float = 1 / 252,
    variances: np.ndarray | None = None,
) -> tuple[float, float]:
    """The exact (E[x_T], Var(x_T)) of u = gain (x - w) in the GBM ``market`` on the grid of
    step ``dt`` (module docstring). With ``variances`` v_0..v_{K-1}, of the Gaussian policy
    N(gain (x - w), v_k) played by sampling: its independent noise e_k adds e_k R_k to step k,
    so E[Y_{k+1}^2] = f2 E[Y_k^2] + v_k E[R^2] and Var(x_T) gains E[R^2] sum_k v_k f2^{K-1-k}
    (f2 = 1 + 2 gain E[R] + gain^2 E[R^2]); the mean is unchanged."""
    K = steps_of(problem, dt)
    m1, m2 = market.step_moments(dt)
    e = (market.mu - market.r) * dt
    var_r = math.exp(2 * e) * math.expm1(market.sigma**2 * dt)  # Var(R), without cancellation
    f1 = 1.0 + gain * m1
    y0 = problem.x0 - w
    mean_y = y0 * f1**K
    if variances is None:
        extra = 0.0
    else:
        v = np.asarray(variances, dtype=float)
        if v.shape != (K,) or not np.all(np.isfinite(v)) or np.any(v < 0):
            raise ParameterError("variances", f"must be {K} finite values >= 0", _REF)
        f2 = 1.0 + 2 * gain * m1 + gain * gain * m2
        extra = m2 * float(np.sum(v * f2 ** (K - 1 - np.arange(K))))
    if f1 == 0.0:
        return w, y0**2 * (gain**2 * var_r) ** K + extra
    # Var(Y_T) = Y_0^2 (f2^K - f1^{2K}), f2 - f1^2 = gain^2 Var(R) >= 0
    growth = K * math.log1p(gain**2 * var_r / f1**2)
    return w + mean_y, y0**2 * f1 ** (2 * K) * math.expm1(growth) + extra


def regime_terminal_moments(
    problem: EMVProblem,
    market: RegimeMarket,
    gains: tuple[float, float],
    ws: tuple[float, float],
    dt: float = 1 / 252,
) -> tuple[float, float]:
    """The exact (E[x_T], Var(x_T)) in a two-regime ``market`` without drift (module
    docstring) of the feedback u = gains[i] (x - w), i the regime in force, w = ws[j] for the
    episodes that start in regime j (each with probability 1/2)."""
    if market.drift:
        raise ParameterError("market", "must not drift between episodes (use frozen())", _REF)
    K = steps_of(problem, dt)
    m1, m2 = market.step_moments(dt)
    P = market.transition(dt)
    g = np.asarray(gains, float)
    f1, f2 = 1 + g * m1, 1 + 2 * g * m1 + g * g * m2
    mean = second = 0.0
    for j, w in enumerate(ws):
        a, b = np.zeros(2), np.zeros(2)  # E[Y_k 1{i}], E[Y_k^2 1{i}] for the start j
        a[j], b[j] = problem.x0 - w, (problem.x0 - w) ** 2
        for _ in range(K):
            a, b = (a * f1) @ P, (b * f2) @ P
        ey, ey2 = float(a.sum()), float(b.sum())
        mean += 0.5 * (w + ey)
        second += 0.5 * (w * w + 2 * w * ey + ey2)
    return mean, max(second - mean * mean, 0.0)


def _sharpe(mean: float, var: float, x0: float) -> float:
    return (mean - x0) / math.sqrt(var) if var > 0 else math.inf


@dataclass(frozen=True)
class OutOfSample:
    """Terminal statistics of a policy and of the omniscient optimum on the same test paths."""

    terminal_mean: float
    terminal_variance: float
    sharpe: float
    mean_se: float
    omniscient_mean: float
    omniscient_variance: float
    omniscient_sharpe: float
    episodes: int
    seconds: float
    exact: dict[str, dict[str, float]] | None = None

    def to_dict(self) -> dict[str, Any]:
        """``learned`` and ``omniscient`` (Monte Carlo on the test paths), ``exact`` (in a GBM
        market: :func:`terminal_moments` of both) and ``test_episodes``."""
        out = {
            "learned": {
                "terminal_mean": self.terminal_mean,
                "terminal_mean_se": self.mean_se,
                "terminal_variance": self.terminal_variance,
                "sharpe": self.sharpe,
            },
            "omniscient": {
                "terminal_mean": self.omniscient_mean,
                "terminal_variance": self.omniscient_variance,
                "sharpe": self.omniscient_sharpe,
            },
            "test_episodes": self.episodes,
        }
        if self.exact is not None:
            out["exact"] = self.exact
        return out


def _stats(xT: np.ndarray, x0: float) -> tuple[float, float, float, float]:
    m, v = float(np.mean(xT)), float(np.var(xT, ddof=1))
    return m, v, _sharpe(m, v, x0), math.sqrt(v / len(xT))


def _exact(problem: EMVProblem, market, control, dt: float) -> dict | None:
    """Exact moments of a linear ``control`` and of the omniscient optimum in a GBM market,
    or in a regime market without drift; None elsewhere."""
    if not isinstance(control, LinearPortfolio):
        return None
    if isinstance(market, Market):
        moments = partial(terminal_moments, problem, market, dt=dt)
        learned = (control.gain, control.w)
        omniscient = (-problem.sharpe / problem.sigma, multiplier(problem))
    elif isinstance(market, RegimeMarket) and not market.drift:
        moments = partial(regime_terminal_moments, problem, market, dt=dt)
        regimes = [replace(problem, mu=mu, sigma=sig) for mu, sig in market.regimes]
        learned = ((control.gain,) * 2, (control.w,) * 2)
        omniscient = (tuple(-q.sharpe / q.sigma for q in regimes),
                      tuple(multiplier(q) for q in regimes))  # fmt: skip
    else:
        return None
    out = {}
    for name, (g, w) in (("learned", learned), ("omniscient", omniscient)):
        m, v = moments(g, w)
        out[name] = {
            "terminal_mean": m,
            "terminal_variance": v,
            "sharpe": _sharpe(m, v, problem.x0),
        }
    return out


def out_of_sample(
    problem: EMVProblem,
    market: Market | RegimeMarket,
    control: Callable[[int, np.ndarray], np.ndarray],
    *,
    episodes: int = 10_000,
    dt: float = 1 / 252,
    seed: SeedLike = None,
) -> OutOfSample:
    """Run ``control`` (k, x) -> u, and the omniscient optimum, on the same fresh paths."""
    t0 = time.perf_counter()
    steps = steps_of(problem, dt)
    paths = market.paths(episodes, steps, dt, seed=as_generator(seed))
    xT = wealth(paths, problem.x0, control)[:, -1]
    xo = wealth(paths, problem.x0, _omniscient_stationary(problem, paths))[:, -1]
    m, v, s, se = _stats(xT, problem.x0)
    mo, vo, so, _ = _stats(xo, problem.x0)
    exact = _exact(problem, market, control, dt)
    return OutOfSample(m, v, s, se, mo, vo, so, episodes, time.perf_counter() - t0, exact)


def _omniscient_stationary(problem: EMVProblem, paths: MarketPaths):
    """The classical optimum of the market in force at each step, its multiplier from the
    Sharpe ratio in force at the start (in a GBM market, the classical optimum itself)."""
    sharpe0 = (paths.mu[:, 0] - paths.r) / paths.sigma[:, 0]
    a = sharpe0**2 * problem.T
    w = (problem.z * np.exp(a) - problem.x0) / np.expm1(a)

    def control(k: int, x: np.ndarray) -> np.ndarray:
        sharpe = (paths.mu[:, k] - paths.r) / paths.sigma[:, k]
        return -(sharpe / paths.sigma[:, k]) * (x - w)

    return control
