"""q-learning with function approximation for one-state problems beyond LQ, after Jia & Zhou,
*q-Learning in continuous time* (JMLR 2023), in the Gaussian class of the seed's Remark 1
(drift and volatility linear in u, reward quadratic in u, any dependence on the state).

For a Gaussian policy pi = N(mu(x), s^2(x)) the q-function q = r + L^u J - rho J is quadratic in
u, so it is written as

    q(x, u) = b(x) (u - mu(x)) + c(x) ((u - mu(x))^2 - s^2(x)) - (lam / 2) ln(2 pi e s^2(x)),

whose last term is the consistency condition E_pi[q] = lam E_pi[ln pi] (the centred u-part
integrates to zero under pi). With J(x) = theta'psi(x), b = beta'phi(x), c = gamma'phi(x), the
martingale condition's increment over a transition (x, u, r dt, x') of any behaviour,

    delta = e^{-rho dt} J(x') - J(x) + r dt - q(x, u) dt,

is linear in (theta, beta, gamma). **Ergodic** (rho = 0): q = r + L^u J - V with V the long-run
average, delta = J(x') - J(x) + r dt - q(x, u) dt - V dt, and V takes the place of J's constant
(whose increment is 0): theta[0] is V. **Finite horizon** (the observation (x, t)): every feature
is multiplied by the Legendre polynomials in t on [0, T] of degree ``time_degree``, and after
the last step J(T, .) is 0, since the environment pays h(X_T) with that step's reward (it is
then discounted as that step's reward is, a relative error of rho dt in h's weight). The TD(0)
orthogonality conditions E[xi delta] = 0 with
the test functions xi = (psi(x), phi(x)(u - mu), phi(x)((u - mu)^2 - s^2)) (the gradients of
J and of q's u-part) are a linear system, solved on all the transitions so far (off policy,
which the martingale condition allows): first unweighted, then twice weighted, each condition
by the inverse of its increment's variance, J'(x)^2 sigma^2(x, u) dt to first order. The
noise sigma^2 comes from the data: the drift dx/dt regressed on phi(x) (1, u), the squared
residual / dt on phi(x) (1, u, u^2) (the Remark-1 class's sigma^2 is quadratic in u), floored
at 0.05 of its median, as is the variance; J' from the previous pass. Unweighted, the
transitions of large noise (where sigma grows with |x|) decide the global coefficients of c,
and c came out barely negative at states where the optimum's is far from 0.

**The improvement** is the Gibbs policy of q, N(mu - b / (2c), -lam / (2c)), at the states of
the range the data cover, [the ``coverage`` and 1 - ``coverage`` quantiles of the states
visited], where c < -lam / (2 ``max_variance``) (at the others of that range the current
policy is kept), reached in natural parameters by the largest step a in {1, 1/2, ..., 1/128} at
which the KL divergence from the current policy at that state is at most ``max_kl`` (1, the
finite-horizon learner's): a trust region per state, which the Gibbs step alone lacks (a barely
negative c sends its mean far off). Beyond that range the improved policy is held at its value
at the range's end: there the data are too few to fit q (the fit at the last visited states
is noisy), and the policy played there would otherwise stay the first one, N(0,
``init_variance``), from which the optimum's mean can be far where the optimal feedback is
strong; the value from X0 in [-2, 2] pays for it whenever the noise carries the state there.

**The generator form** (``q_form = "generator"``, ``fa_generator.py``) writes q's u-part
through J's derivatives, with the reward's u-part read off the rewards and the drift's and
the noise's fitted, so that the conditions fit J alone (test functions psi(x)) and the
weights are functions of the state; the improvement is the same. It is the default: on the
held-out splits of the nonlinear family it is at least as good as the free form in every
setting, and far better on the finite horizon (``docs/learning.md``).

**The features** (``fa_features.py``, the core's numpy only): psi = (1, x, x^2, Gaussian
bumps at ``centres`` equally spaced points of [lo, hi] with width ``width``), phi = (1, x, the
same bumps). Rounds collect ``steps / rounds`` steps each with the current mean and the
variance raised to at least ``explore_variance``. The learner reads only the environment's
public API.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import partial
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import ParameterError
from ..model.policy import GaussianPolicy
from ..options import SEED, count, option, positive, tail_share
from .collect import collect, start
from .fa_features import design, dynamics_fit, in_time, phi
from .fa_generator import Generator, generator_coef, generator_system, read_generator
from .result import Progress
from .transitions import Transitions

if TYPE_CHECKING:
    from .env import LQVectorEnv

__all__ = ["FAQConfig", "FAQResult", "fa_q_learning"]


@dataclass
class FAQConfig:
    """The learner's settings (module docstring)."""

    steps: int = option(100_000, "total environment steps", count(100, "a whole number >= 100"))
    rounds: int = option(5, "policy updates", count(1, "a whole number >= 1"))
    centres: int = option(9, "Gaussian bumps of the features", count(0, "a whole number >= 0"))
    lo: float = option(-3.0, "the bumps' span: from")
    hi: float = option(3.0, "the bumps' span: to")
    width: float = option(0.75, "the bumps' width", positive)
    init_variance: float = option(1.0, "the first policy's variance, N(0, init_variance)", positive)
    explore_variance: float = option(0.5, "the behaviour's variance is at least this", positive)
    max_variance: float = option(
        10.0, "the Gibbs step is taken where its variance -lam/(2c) is at most this", positive
    )
    max_kl: float = option(1.0, "the trust region: KL from the current policy, per state", positive)
    coverage: float = option(
        0.03,
        "the improvement is held constant beyond the data's coverage and 1 - coverage quantiles",
        tail_share,
    )
    time_degree: int = option(
        3, "finite horizon: the degree of the Legendre polynomials in t of every feature",
        count(0, "a whole number >= 0"),
    )  # fmt: skip
    q_form: str = option(
        "generator",
        "q's u-part: its own coefficients (free), or written through J's derivatives with the "
        "rewards' and the fitted dynamics' u-parts (generator)",
        choices=("free", "generator"),
    )
    seed: int = option(0, "seeds the environment and the action noise", SEED)


@dataclass(frozen=True)
class FAQResult:
    """The learned policy (also as its mean and variance, functions of 1-D arrays of states),
    the last fit's parameters (``beta``, ``gamma`` the free form's, empty in the generator
    form, whose fitted u-parts are ``generator``), and per round the share of the data's
    states where the policy was kept."""

    policy: GaussianPolicy
    mean: Callable[[np.ndarray], np.ndarray]
    variance: Callable[[np.ndarray], np.ndarray]
    theta: np.ndarray
    beta: np.ndarray
    gamma: np.ndarray
    kept: tuple[float, ...]
    env_steps: int
    time_mean: Callable[[float, np.ndarray], np.ndarray] | None = None
    time_variance: Callable[[float, np.ndarray], np.ndarray] | None = None
    generator: Generator | None = None


def _weights(data: Transitions, dt: float, cfg: FAQConfig, grad: np.ndarray,
             policy: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:  # fmt: skip
    """1 / (J'(x)^2 sigma^2(x, u) dt), the noise fitted from the data and J'(x) = ``grad`` at
    each transition's state (module docstring). Given the target ``policy`` (its mean and
    variance at the transitions), sigma^2 is its mean over the policy's actions instead, a
    function of the state alone: weights that depend on u would bias J wherever the
    increment's u-dependence is not all in q (the generator form's fixed q)."""
    x, u = data.x[:, 0], data.u[:, 0]
    _, s = dynamics_fit(data, dt, cfg)
    ph = phi(x, cfg)
    if policy is None:
        u1, u2 = u, u * u
    else:
        u1, u2 = policy[0], policy[0] ** 2 + policy[1]
    s2 = np.hstack([ph, ph * u1[:, None], ph * u2[:, None]]) @ s
    s2 = np.maximum(s2, 0.05 * np.median(np.abs(s2)))
    v = grad**2 * s2 * dt
    return 1.0 / np.maximum(v, 0.05 * np.median(v))


@dataclass(frozen=True)
class QFit:
    """A fit of the martingale conditions: J's coefficients ``theta``; the free form's q
    coefficients ``beta``, ``gamma`` (empty in the generator form) or the generator form's
    :class:`fa_generator.Generator`; and ``coef``, (x, t, mean) -> (b, c), q's slope at the
    mean and its curvature, ``t`` a tuple holding the times on a finite horizon."""

    theta: np.ndarray
    beta: np.ndarray
    gamma: np.ndarray
    generator: Generator | None
    coef: Callable[[np.ndarray, tuple, np.ndarray], tuple[np.ndarray, np.ndarray]]


def free_coef(
    beta: np.ndarray, gamma: np.ndarray, cfg: FAQConfig, horizon: float | None
) -> Callable[[np.ndarray, tuple, np.ndarray], tuple[np.ndarray, np.ndarray]]:
    """b = beta'phi and c = gamma'phi (times the time polynomials on a finite ``horizon``) as
    a ``coef`` function of :class:`QFit`."""

    def coef(x: np.ndarray, t: tuple, mean: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        f = in_time(phi(x, cfg), t, horizon, cfg)
        return f @ beta, f @ gamma

    return coef


def _solve(data: Transitions, d, F: np.ndarray, y: np.ndarray, xi: np.ndarray, dt: float,
           cfg: FAQConfig, policy=None) -> np.ndarray:  # fmt: skip
    """The conditions xi'(F w + y) = 0 solved unweighted, then twice weighted (module
    docstring, ``policy`` as for :func:`_weights`), J's coefficients being the first of w."""
    W, k = np.ones(F.shape[0]), d.ps.shape[1]
    for it in range(3):
        xw = xi * W[:, None]
        w, *_ = np.linalg.lstsq(xw.T @ F, -(xw.T @ y), rcond=None)
        if it < 2:
            W = _weights(data, dt, cfg, d.dps @ w[:k], policy)
    return w


def _fit(data: Transitions, mv, dt: float, rho: float, lam: float, cfg: FAQConfig,
         ergodic: bool = False, horizon: float | None = None) -> QFit:  # fmt: skip
    """The :class:`QFit` of the orthogonality conditions, of q's ``cfg.q_form`` (module
    docstring). Ergodic: theta[0], the coefficient of J's constant feature (whose increment is
    0), is the long-run average V instead, with the column -dt. Finite ``horizon`` T: the
    observations carry t, every feature is multiplied by the Legendre polynomials in t, and
    J(T, .) = 0 after the last step (whose reward carries h)."""
    x, u, rdt = data.x[:, 0], data.u[:, 0], data.rdt
    m, s2 = mv(x) if horizon is None else mv(x, data.x[:, 1])
    d = design(data, dt, cfg, horizon)
    if cfg.q_form == "generator":
        gen = read_generator(data, d, dt, cfg)
        F, y = generator_system(data, d, gen, m, s2, dt, rho, lam, cfg)
        if ergodic:
            F[:, 0] = -dt
        theta = _solve(data, d, F, y, d.ps, dt, cfg, (m, s2))
        coef = generator_coef(theta, gen, cfg, horizon)
        return QFit(theta, np.zeros(0), np.zeros(0), gen, coef)
    dJ = math.exp(-rho * dt) * d.psn - d.ps
    if ergodic:
        dJ[:, 0] = -dt
    qb, qc = d.ph * (u - m)[:, None], d.ph * ((u - m) ** 2 - s2)[:, None]
    F = np.hstack([dJ, -dt * qb, -dt * qc])  # delta = F w + y
    y = rdt + dt * 0.5 * lam * np.log(2 * math.pi * math.e * s2)
    w = _solve(data, d, F, y, np.hstack([d.ps, qb, qc]), dt, cfg)
    k, j = d.ps.shape[1], d.ph.shape[1]
    beta, gamma = w[k : k + j], w[k + j :]
    return QFit(w[:k], beta, gamma, None, free_coef(beta, gamma, cfg, horizon))


def fa_q_learning(
    env: LQVectorEnv, config: FAQConfig | None = None, progress: Progress | None = None
) -> FAQResult:
    """Learn the Gaussian optimum of a one-state problem from ``env``, discounted, ergodic or
    on a finite horizon (module docstring); ``progress(steps done, steps)`` is called after
    each round.

    Raises:
        ParameterError: an environment of more than one state or control, or an unknown
            ``q_form``.
    """
    cfg = config or FAQConfig()
    if cfg.q_form not in ("free", "generator"):
        raise ParameterError("q_form", f"must be free or generator, got {cfg.q_form!r}")
    n, m = env.single_observation_space.shape[0], env.single_action_space.shape[0]
    finite = env.objective == "finite-horizon"
    if (n - finite, m) != (1, 1):
        raise ParameterError("env", "takes a problem of one state and one control")
    horizon = env.episode if finite else None
    ro = start(env, cfg.seed)
    data = Transitions.empty(n, 1)

    def mv(x, *t):  # the first policy, N(0, init_variance)
        x = np.asarray(x, float)
        return 0.0 * x, cfg.init_variance + 0.0 * x

    kept, per = [], max(1, cfg.steps // (cfg.rounds + 1))
    for _ in range(cfg.rounds + 1):
        floor = np.maximum if kept else (lambda a, b: a)

        def draw(x, rng, mv=mv, floor=floor):
            z = rng.standard_normal((x.shape[0], 1))
            m, v = mv(x[:, 0], *((x[:, 1],) if finite else ()))
            return m[:, None] + np.sqrt(floor(v, cfg.explore_variance))[:, None] * z

        collect(ro, draw, per, data)
        fit = _fit(data, mv, env.dt, env.rho, env.lam, cfg, env.objective == "ergodic", horizon)
        mv, share = _improve(mv, fit.coef, env.lam, cfg, data.x[:, 0],
                             data.x[:, 1] if finite else None)  # fmt: skip
        kept.append(share)
        if progress:
            progress(ro.steps, cfg.steps)
    return _result(mv, finite, fit, tuple(kept[1:]), ro.steps)


def _result(mv, finite: bool, fit: QFit, kept, steps: int) -> FAQResult:
    """The learned policy as a :class:`FAQResult`: on a finite horizon, its mean and variance
    are those at t = 0, and ``time_mean``, ``time_variance`` give them at any t."""

    def at(t: Any, x: Any, i: int) -> np.ndarray:
        x = np.atleast_1d(np.asarray(x, float))
        return mv(x, np.broadcast_to(np.asarray(t, float), x.shape))[i] if finite else mv(x)[i]

    def mu(x):
        return at(0.0, x, 0)

    def var(x):
        return at(0.0, x, 1)

    def obs(i: int, x: Any) -> np.ndarray:
        x = np.asarray(x, float)
        return at(x[..., 1] if finite else 0.0, x[..., 0], i)

    policy = GaussianPolicy(lambda x: obs(0, x)[..., None], lambda x: obs(1, x)[..., None, None])
    extra = (partial(at, i=0), partial(at, i=1)) if finite else (None, None)
    return FAQResult(policy, mu, var, fit.theta, fit.beta, fit.gamma, kept, steps, *extra,
                     fit.generator)  # fmt: skip


def _improve(mv, coef, lam: float, cfg: FAQConfig, xs: np.ndarray,
             ts: np.ndarray | None = None):  # fmt: skip
    """The trust-region step toward the Gibbs policy of the fitted q, whose slope and curvature
    are ``coef`` (``QFit.coef``; module docstring), as one function of the states (and on a
    finite horizon the times, ``ts`` the data's) giving (mean, variance); and the share of the
    data's states where the current policy was kept (c(x) >= -lam / (2 max_variance))."""
    cap = -lam / (2 * cfg.max_variance)
    lo, hi = (float(q) for q in np.quantile(xs, [cfg.coverage, 1 - cfg.coverage]))

    def new_mv(x, *t, mv=mv):
        x = np.clip(np.atleast_1d(np.asarray(x, float)), lo, hi)
        t = tuple(np.broadcast_to(np.asarray(v, float), x.shape) for v in t)
        m0, v0 = mv(x, *t)
        bb, cc = coef(x, t, m0)
        ok = cc < cap
        safe = np.where(ok, cc, -1.0)
        m1 = np.where(ok, m0 - bb / (2 * safe), m0)
        v1 = np.where(ok, -lam / (2 * safe), v0)
        m, v = m0.copy(), v0.copy()
        done = ~ok
        for a in 0.5 ** np.arange(8):  # natural parameters mu / v and -1 / (2 v), interpolated
            e1 = (1 - a) * m0 / v0 + a * m1 / v1
            e2 = (1 - a) * (-0.5 / v0) + a * (-0.5 / v1)
            vt = -0.5 / e2
            mt = e1 * vt
            kl = 0.5 * (vt / v0 + (mt - m0) ** 2 / v0 - 1 + np.log(v0 / vt))
            take = (kl <= cfg.max_kl) & ~done
            m[take], v[take] = mt[take], vt[take]
            done |= take
        return m, v

    here = () if ts is None else (ts,)
    _, c_data = coef(xs, here, mv(xs, *here)[0])
    return new_mv, float(np.mean(c_data >= cap))
