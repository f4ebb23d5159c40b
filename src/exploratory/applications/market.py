"""Markets for mean-variance portfolio selection: geometric Brownian motion, and a
non-stationary variant whose parameters switch regime within episodes and drift between them.

Every market draws the risky asset's *discounted* one-step returns over a grid of ``steps``
steps of ``dt``, vectorised over episodes, exactly (no discretisation of the price):

    R_k = S~_{t_{k+1}} / S~_{t_k} - 1 = exp((mu - r - sigma^2/2) dt + sigma sqrt(dt) Z_k) - 1,

with S~ = e^{-rt}S. Holding the discounted amount u_k over the step moves the discounted
wealth by u_k R_k (:func:`wealth`), the exact self-financing dynamics under the piecewise
constant control; as dt -> 0 this is dx = sigma u (sharpe dt + dW). Every draw takes ``seed=``
or a :class:`numpy.random.Generator`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..errors import ParameterError
from ..model.seeds import SeedLike, as_generator
from ..simulate.kernels import jit

__all__ = [
    "Market",
    "RegimeMarket",
    "MarketPaths",
    "wealth",
    "training_sample",
    "ResampledMarket",
    "check_sample",
    "random_window",
]

_REF = "the market simulator (docs/emv.md)"


@dataclass(frozen=True)
class MarketPaths:
    """Discounted returns (episodes, steps), the (mu, sigma) in force at each step, and each
    episode's drift of mu (zero in a GBM market)."""

    returns: np.ndarray
    mu: np.ndarray
    sigma: np.ndarray
    r: float
    dt: float
    shift: np.ndarray | None = None


def _check_grid(episodes: int, steps: int, dt: float) -> None:
    if not (isinstance(episodes, (int, np.integer)) and episodes >= 1):
        raise ParameterError("episodes", f"must be an integer >= 1, got {episodes!r}", _REF)
    if not (isinstance(steps, (int, np.integer)) and steps >= 1):
        raise ParameterError("steps", f"must be an integer >= 1, got {steps!r}", _REF)
    if not (np.isfinite(dt) and dt > 0):
        raise ParameterError("dt", f"must be finite and > 0, got {dt!r}", _REF)


def _returns(mu: np.ndarray, sigma: np.ndarray, r: float, dt: float, z: np.ndarray) -> np.ndarray:
    return np.expm1((mu - r - 0.5 * sigma**2) * dt + sigma * np.sqrt(dt) * z)


@dataclass(frozen=True)
class Market:
    """Geometric Brownian motion dS = S(mu dt + sigma dW) and the riskless rate r."""

    mu: float
    sigma: float
    r: float

    def __post_init__(self) -> None:
        for k in ("mu", "sigma", "r"):
            v = getattr(self, k)
            if not np.isfinite(v):
                raise ParameterError(k, f"must be finite, got {v!r}", _REF)
        if self.sigma <= 0:
            raise ParameterError("sigma", f"must be > 0, got {self.sigma!r}", _REF)

    def paths(self, episodes: int, steps: int, dt: float, seed: SeedLike = None) -> MarketPaths:
        """``episodes`` independent episodes of ``steps`` discounted returns."""
        _check_grid(episodes, steps, dt)
        z = as_generator(seed).standard_normal((episodes, steps))
        # the constant coefficients as read-only views; the returns in place, with the bits
        # of ``_returns`` on full arrays (the same two scalars multiply and add)
        z *= self.sigma * np.sqrt(dt)
        z += (self.mu - self.r - 0.5 * self.sigma**2) * dt
        np.expm1(z, out=z)
        mu = np.broadcast_to(np.float64(self.mu), z.shape)
        sig = np.broadcast_to(np.float64(self.sigma), z.shape)
        return MarketPaths(z, mu, sig, self.r, dt)

    def step_moments(self, dt: float) -> tuple[float, float]:
        """The exact first two moments of one step's discounted return R (module docstring):
        E[R] = e^{(mu - r) dt} - 1 and
        E[R^2] = e^{(2(mu - r) + sigma^2) dt} - 2 e^{(mu - r) dt} + 1."""
        _check_grid(1, 1, dt)
        e = (self.mu - self.r) * dt
        return float(np.expm1(e)), float(np.expm1(2 * e + self.sigma**2 * dt) - 2 * np.expm1(e))


@dataclass(frozen=True)
class RegimeMarket:
    """A non-stationary market: (mu, sigma) follows a two-state Markov chain that switches at
    rate ``switch_rate`` per unit time within each episode (each episode starts in a regime
    drawn from the chain's stationary law, here 1/2 each); and the drifts of both regimes move
    between episodes by a Gaussian random walk of standard deviation ``drift`` per episode.

    Attributes:
        regimes: ((mu_1, sigma_1), (mu_2, sigma_2)).
        r: the riskless rate.
        switch_rate: the regime's switching intensity (>= 0).
        drift: the per-episode random-walk step of both mu (>= 0).
    """

    regimes: tuple[tuple[float, float], tuple[float, float]]
    r: float
    switch_rate: float = 1.0
    drift: float = 0.0
    _arr: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        arr = np.asarray(self.regimes, dtype=float)
        if arr.shape != (2, 2) or not np.all(np.isfinite(arr)):
            raise ParameterError("regimes", "must be two finite (mu, sigma) pairs", _REF)
        if np.any(arr[:, 1] <= 0):
            raise ParameterError("regimes", "each sigma must be > 0", _REF)
        for k in ("switch_rate", "drift"):
            v = getattr(self, k)
            if not (np.isfinite(v) and v >= 0):
                raise ParameterError(k, f"must be finite and >= 0, got {v!r}", _REF)
        object.__setattr__(self, "_arr", arr)

    def step_moments(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """Each regime's E[R] and E[R^2] over a step (:meth:`Market.step_moments`), before any
        drift between episodes."""
        moments = [Market(mu, sig, self.r).step_moments(dt) for mu, sig in self.regimes]
        return np.array([m[0] for m in moments]), np.array([m[1] for m in moments])

    def transition(self, dt: float) -> np.ndarray:
        """The regime's one-step transition matrix: switch with probability 1 - e^{-rate dt}."""
        p = -np.expm1(-self.switch_rate * dt)
        return np.array([[1 - p, p], [p, 1 - p]])

    def frozen(self, shift: float) -> RegimeMarket:
        """The market as it stands when both drifts have moved by ``shift``, without further
        drift: the market in which to test a policy learned on episodes that ended there."""
        (m1, s1), (m2, s2) = self.regimes
        return RegimeMarket(((m1 + shift, s1), (m2 + shift, s2)), self.r, self.switch_rate, 0.0)

    def paths(self, episodes: int, steps: int, dt: float, seed: SeedLike = None) -> MarketPaths:
        """``episodes`` consecutive episodes (the drifts move from one to the next; the first
        episode has moved by one step already)."""
        _check_grid(episodes, steps, dt)
        rng = as_generator(seed)
        p_switch = self.transition(dt)[0, 1]
        state = np.empty((episodes, steps), dtype=int)
        state[:, 0] = rng.integers(0, 2, size=episodes)
        flips = rng.uniform(size=(episodes, steps)) < p_switch
        for k in range(1, steps):
            state[:, k] = np.where(flips[:, k], 1 - state[:, k - 1], state[:, k - 1])
        shift = np.zeros(episodes)
        if self.drift:
            shift = np.cumsum(rng.normal(0.0, self.drift, size=episodes))
        mu = self._arr[state, 0] + shift[:, None]
        sig = self._arr[state, 1]
        z = rng.standard_normal((episodes, steps))
        return MarketPaths(_returns(mu, sig, self.r, dt, z), mu, sig, self.r, dt, shift)


def wealth(
    paths: MarketPaths,
    x0: float,
    control: Callable[[int, np.ndarray], np.ndarray],
) -> np.ndarray:
    """Discounted wealth over the paths: x_{k+1} = x_k + u_k R_k with u_k = control(k, x_k),
    vectorised over episodes; returns (episodes, steps + 1), a transposed view: the recursion
    runs over rows of a (steps, episodes) copy of the returns, contiguous in episodes (the same
    arithmetic, hence the same bits, as column by column, at a third less time)."""
    E, S = paths.returns.shape
    R = np.ascontiguousarray(paths.returns.T)
    x = np.empty((S + 1, E))
    x[0] = x0
    for k in range(S):
        x[k + 1] = x[k] + control(k, x[k]) * R[k]
    return x.T


def training_sample(market: Market, years: int, dt: float, seed: SeedLike = None) -> np.ndarray:
    """One sample path of ``years`` years of the market's discounted returns at step ``dt``
    (a single episode of years / dt steps of :meth:`Market.paths`): the training data of a
    fixed-sample protocol such as Jia & Zhou's 20 years."""
    return market.paths(1, int(round(years / dt)), dt, seed=seed).returns[0].copy()


@dataclass(frozen=True)
class ResampledMarket:
    """A fixed sample of discounted returns (a :func:`training_sample`) posed as a market:
    :meth:`paths` draws episodes as windows of consecutive steps at uniformly random start
    steps of the sample (the 20-year protocol's "one-year trajectories"), so that any learner
    that trains on a market trains on the sample alone. Its mu and sigma are unknown (NaN)."""

    sample: np.ndarray
    r: float

    def paths(self, episodes: int, steps: int, dt: float, seed: SeedLike = None) -> MarketPaths:
        """``episodes`` windows of ``steps`` consecutive returns of the sample."""
        _check_grid(episodes, steps, dt)
        sample = check_sample(self.sample, steps, _REF)
        starts = as_generator(seed).integers(0, sample.size - steps + 1, size=episodes)
        returns = sample[starts[:, None] + np.arange(steps)[None, :]]
        nan = np.broadcast_to(np.float64(np.nan), returns.shape)
        return MarketPaths(returns, nan, nan, self.r, dt)


def check_sample(sample: np.ndarray, steps: int, ref: str) -> np.ndarray:
    """The sample as a contiguous float array, or ParameterError: not 1-D, not finite, or
    shorter than one episode of ``steps``."""
    out = np.ascontiguousarray(sample, dtype=float)
    if out.ndim != 1 or out.size < steps or not np.all(np.isfinite(out)):
        raise ParameterError("sample", f"must be finite returns, at least {steps} of them", ref)
    return out


@jit
def random_window(rng, windows: int) -> int:
    """A start day drawn uniformly from the ``windows`` of a sample (compiled with the loops
    that call it)."""
    return min(int(rng.random() * windows), windows - 1)
