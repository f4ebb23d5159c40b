"""Episodic q-learning of the finite-horizon optimum: a time-dependent Gaussian policy.

The finite-horizon optimum is N(K(t)x + k(t), Sigma(t)) (``docs/theory.md``, "Settings"), so
the learner works with that family. It is the q-learning of :mod:`.q_learning` with time in the
features:

* **the model-free part.** For the target policy pi, the value J(t, x) and the q-function
  q(t, x, u) = r + L^u J + d_t J - rho J make e^{-rho t}J(t, X_t) + int e^{-rho s}(r - q) ds a
  martingale along any behaviour policy, with J(T, .) = h, the terminal reward. J is quadratic
  in x and q's u-part h(t, x, u) = 1/2 u'C_uu(t)u + u'C_ux(t)x + c_u(t)'u is a quadratic in u,
  as in the discounted case; every coefficient is a polynomial of degree ``degree`` in t
  (Legendre polynomials on [0, T]). The consistency condition centres q's u-part under pi_t,
  so the conditions stay linear in the coefficients (:mod:`.critic`, whose features are
  reused). The environment pays h(X_T) with the last step's reward; the last step's increment
  is then -J(t_{N-1}, X), since nothing is left after T.
* **the increment**: the control variate of :mod:`.critic` (grad J' b_hat dt + 1/2 e'K2 e, with
  the drift fit b_hat and its residual e, :mod:`.dynamics`), plus the exact change of the time
  polynomials at fixed x, minus rho J dt; on the last step, the plain increment. The
  conditions are solved unweighted for J (:func:`_solve` says why); q's u-part is then refitted
  with J fixed, each step weighted by the inverse variance of its increment's noise (that
  noise grows with |x|, and unweighted the few largest states decide q).
* **the improvement**: the Gibbs policy of q at every time, N(-C_uu^{-1}(C_ux x + c_u),
  -lam C_uu^{-1}), tabulated on the steps' times (a
  :class:`~exploratory.model.policy.TimeVaryingPolicy`);
  at the times where C_uu(t) is not negative definite (q has no Gibbs maximiser there) the
  current policy is kept, and the event says at how many.

Each round collects ``steps / rounds`` environment steps of whole episodes with the current
mean and the covariance raised to at least ``explore_variance``, refits the critic on all the
data (off-policy), and improves. Every finite-horizon policy has a finite value, so there is no
admissibility safeguard here.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.polynomial import legendre

from ..errors import ParameterError
from ..model.policy import TimeVaryingPolicy
from ..model.setting import FiniteHorizon
from ..options import SEED, option, positive
from .critic import value_features
from .determinism import one_blas_thread
from .dynamics import fit_dynamics
from .episodes import Episodes, collect_episodes, policy_tables
from .q_learning import ROUNDS, STEPS
from .result import Event, LearnResult, Progress
from .transitions import Transitions, check_budget, sym_features, sym_from

if TYPE_CHECKING:
    from .env import LQVectorEnv

__all__ = ["FiniteQConfig", "finite_horizon_q_learning"]


@dataclass
class FiniteQConfig:
    """The finite-horizon learner's settings; each field is also an ``exploratory learn``
    option."""

    steps: int = option(
        20_000, "total environment steps, over all copies of the environment", STEPS
    )
    rounds: int = option(
        4,
        "policy updates (each after steps / (rounds + 1) steps; the first after the warm-up with "
        "the initial policy)",
        ROUNDS,
    )
    degree: int = option(5, "the degree in t of the polynomial coefficients of J and q", ROUNDS)
    init_variance: float = option(
        1.0, "the variance of the first policy, N(0, init_variance I)", positive
    )
    explore_variance: float = option(
        1.0, "the behaviour policy's covariance is raised to at least this", positive
    )
    max_kl: float = option(
        1.0,
        "the trust region: the largest mean KL divergence between the behaviour policies before "
        "and after a step, over the data's x at each step time",
        positive,
    )
    seed: int = option(0, "seeds the environment and the action noise", SEED)

    def check(self, num_envs: int, episode: int) -> None:
        """Raise :class:`~exploratory.errors.ParameterError` naming a bad setting."""
        for name in ("rounds", "degree"):
            v = getattr(self, name)
            if not (isinstance(v, int) and v >= 1):
                raise ParameterError(name, f"must be an integer >= 1, got {v!r}")
        least = (self.rounds + 1) * num_envs * episode
        if not (isinstance(self.steps, int) and self.steps >= least):
            raise ParameterError(
                "steps",
                f"must be an integer >= (rounds + 1) num_envs T/dt = {least} (one episode per "
                f"copy and round), got {self.steps!r}",
            )
        for name in ("init_variance", "explore_variance", "max_kl"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ParameterError(name, f"must be finite and > 0, got {v!r}")
        if not (isinstance(self.seed, int) and self.seed >= 0):
            raise ParameterError("seed", f"must be a non-negative integer, got {self.seed!r}")


def _basis(t: np.ndarray, T: float, degree: int) -> np.ndarray:
    """Legendre polynomials P_0..P_degree of 2t/T - 1, shape (len(t), degree + 1)."""
    return legendre.legvander(2.0 * np.asarray(t) / T - 1.0, degree)


def _q_features(x, u, K, k, S) -> np.ndarray:
    """q's u-part features centred under the target policy N(K x + k, S) (per sample)."""
    mu = np.einsum("pij,pj->pi", K, x) + k
    m = u.shape[1]
    iu, ju = np.triu_indices(m)
    w = np.where(iu == ju, 0.5, 1.0)
    uu = w * (u[:, iu] * u[:, ju] - (mu[:, iu] * mu[:, ju] + S[:, iu, ju]))
    ux = ((u - mu)[:, :, None] * x[:, None, :]).reshape(len(x), -1)
    return np.concatenate([uu, ux, u - mu], axis=1)


def _kron_rows(f: np.ndarray, P: np.ndarray) -> np.ndarray:
    """Row-wise Kronecker product: column (i, b) is f_i P_b."""
    return (f[:, :, None] * P[:, None, :]).reshape(len(f), -1)


def _design(store: Episodes, fit, target_tables, env, lam: float, degree: int):
    """(instruments, design, target, nv) of the martingale conditions (module docstring)."""
    data = store.data
    ks, last = store.arrays()
    dt, T, rho = env.dt, env.episode, env.rho
    P0, P1 = _basis(ks * dt, T, degree), _basis((ks + 1) * dt, T, degree)
    x, u = data.x, data.u
    fv = value_features(x)
    v, e = fit.drift * dt, fit.residual
    quad = sym_features(x + v) - sym_features(x) - sym_features(v) + sym_features(e)
    lin = np.concatenate([np.zeros((len(x), 1)), v, quad], axis=1)
    inc = _kron_rows(lin, P1) + _kron_rows(fv, P1 - P0) - rho * dt * _kron_rows(fv, P0)
    inc[last] = -_kron_rows(fv[last], P0[last])  # J(T, .) = 0 once h(X_T) is paid
    K, k, S = (a[ks] for a in target_tables)
    fq = _kron_rows(_q_features(x, u, K, k, S), P0)
    logdet = np.linalg.slogdet(S)[1]
    ent = 0.5 * (logdet + u.shape[1] * np.log(2 * np.pi * np.e))
    target = -(data.rdt + lam * ent * dt)
    Z = np.concatenate([_kron_rows(fv, P0), fq], axis=1)
    return Z, np.concatenate([inc, -dt * fq], axis=1), target, fv.shape[1] * (degree + 1)


def _solve(Z, design, target) -> np.ndarray:
    """The instrumental-variables solve Z'(design theta - target) = 0, unweighted: weighting
    each step by its increment's inverse noise variance (as :mod:`.critic` does) makes the last
    steps, which alone carry the terminal reward, count 10^4 times less than the others, and
    any first-order error of the drift fit in the others then moves J(T-, .) (on a test problem
    K2(T-) came out between -0.8 and -1.4 for -1.0 over three seeds, against -0.98 to -0.99
    unweighted)."""
    A = Z.T @ design
    scale = np.max(np.abs(np.diag(A))) or 1.0
    return np.linalg.solve(A + 1e-10 * scale * np.eye(A.shape[0]), Z.T @ target)


def _noise_weights(store, fit, theta_J, n: int, degree: int, env) -> np.ndarray:
    """Inverse variances of each step's increment noise under the fitted J: 1/2 tr((K2(t) S)^2)
    dt^2 with the control variate, grad J' S grad J dt on the last steps (S = the noise fit),
    floored at 1e-2 times their median (as :mod:`.critic` weights)."""
    ks, last = store.arrays()
    per = _basis(ks * env.dt, env.episode, degree) @ theta_J.reshape(-1, degree + 1).T
    K2 = sym_from(per[:, 1 + n :], n)
    S = fit.noise
    KS = np.einsum("pij,pjl->pil", K2, S)
    var = 0.5 * np.einsum("pij,pji->p", KS, KS) * env.dt**2
    g = np.einsum("pij,pj->pi", K2, store.data.x) + per[:, 1 : 1 + n]
    var[last] = np.einsum("pi,pij,pj->p", g[last], S[last], g[last]) * env.dt
    return 1.0 / np.maximum(var, 1e-2 * np.median(var) + 1e-300)


def _gibbs(theta, n, m, degree, env, lam: float, current: TimeVaryingPolicy):
    """The Gibbs policy of q at every step time, and the number of times where q has none
    (C_uu(t) not negative definite), at which the current policy is kept."""
    nv = (1 + n + n * (n + 1) // 2) * (degree + 1)
    nuu = m * (m + 1) // 2
    tq = theta[nv:].reshape(-1, degree + 1)
    times = np.arange(env.max_steps + 1) * env.dt
    per = _basis(times, env.episode, degree) @ tq.T
    K, k, S, kept = [], [], [], 0
    for t, row in zip(times, per):
        Cuu = sym_from(row[:nuu], m)
        if np.max(np.linalg.eigvalsh(Cuu)) >= 0:
            Kc, kc, Sc = current.parts(min(t, current.horizon))
            K.append(Kc), k.append(kc), S.append(Sc)
            kept += 1
            continue
        inv = np.linalg.inv(Cuu)
        K.append(-inv @ row[nuu : nuu + m * n].reshape(m, n))
        k.append(-inv @ row[nuu + m * n :])
        Sig = -lam * inv
        S.append(0.5 * (Sig + Sig.T))
    return TimeVaryingPolicy(times, np.array(K), np.array(k), np.array(S)), kept


@one_blas_thread
def finite_horizon_q_learning(
    env: LQVectorEnv,
    config: FiniteQConfig | None = None,
    progress: Progress | None = None,
    initial_policy: TimeVaryingPolicy | None = None,
) -> LearnResult:
    """Learn the finite-horizon optimum N(K(t)x + k(t), Sigma(t)) from ``env`` (lam, rho, dt
    and T known; nothing else) (module docstring).

    Raises:
        ParameterError: a bad setting, an environment that is not finite-horizon, or a run in
            which no round offered a Gibbs policy (the critic's C_uu(t) was never negative
            definite at every t).
    """
    if not isinstance(env.setting, FiniteHorizon):
        raise ParameterError("env", "finite_horizon_q_learning needs a finite-horizon problem")
    cfg = config or FiniteQConfig()
    cfg.check(env.num_envs, env.max_steps)
    n, m = _sizes(env)
    check_budget(cfg.steps, n, m)
    env_seed, act_seed = np.random.SeedSequence(cfg.seed).spawn(2)
    obs, _ = env.reset(seed=int(env_seed.generate_state(1)[0]))
    rng = np.random.default_rng(act_seed)
    t2 = np.array([0.0, env.episode])
    first = initial_policy or TimeVaryingPolicy(
        t2, np.zeros((2, m, n)), np.zeros((2, m)), np.array([cfg.init_variance * np.eye(m)] * 2)
    )
    pol, events, done = first, [], 0
    store = Episodes(Transitions.empty(n, m), [], [])
    per_round = cfg.steps // (cfg.rounds + 1)
    try:
        for r in range(cfg.rounds + 1):
            budget = per_round if r < cfg.rounds else cfg.steps - done
            obs, escaped = collect_episodes(
                env, obs, rng, policy_tables(pol, env, cfg.explore_variance), budget, store
            )
            done += max(1, budget // env.num_envs) * env.num_envs
            if escaped:
                events.append(Event(done, "escape", f"{escaped} steps left the box", pol))
            if r == cfg.rounds:
                break
            pol = _round(store, pol, env, cfg, done, events)
            if progress:
                progress(done, cfg.steps)
    except KeyboardInterrupt:
        events.append(Event(done, "interrupted", "stopped by Ctrl-C", pol))
    if pol is first:
        raise ParameterError(
            "steps",
            f"no round offered a Gibbs policy in {done} steps (q's C_uu(t) was not negative "
            "definite at every t); give more steps",
        )
    events += _growing(store, pol, env, done)
    return LearnResult(pol, done, tuple(events), "finite-horizon q-learning")


def _growing(store, pol: TimeVaryingPolicy, env, done: int) -> list[Event]:
    """A ``growing`` event if the fitted dynamics say the returned policy's closed loop grows
    in mean square at some step time (a fact about the policy, not a verdict on it;
    ``docs/learning.md`` reports how the learner fares on such problems)."""
    fit = fit_dynamics(store.data, env.dt)
    times = np.linspace(0.0, env.episode - env.dt, 11)  # the times a step starts at
    rates = [fit.growth(pol.at(t)) for t in times]
    worst = int(np.argmax(rates))
    if rates[worst] <= 0:
        return []
    return [
        Event(
            done,
            "growing",
            f"the state's second moments under the learned policy are estimated to grow at rate "
            f"{rates[worst]:.3g} > 0 at t = {times[worst]:.3g}",
            pol,
        )
    ]


def _round(store, pol, env, cfg, done, events) -> TimeVaryingPolicy:
    """One critic fit on all data and the Gibbs step (the current policy if there is none)."""
    n, m = _sizes(env)
    fit = fit_dynamics(store.data, env.dt)
    target = policy_tables(pol, env, None)
    target = (target[0], target[1], np.einsum("tij,tkj->tik", target[2], target[2]))
    Z, design, y, nv = _design(store, fit, target, env, env.lam, cfg.degree)
    theta = _solve(Z, design, y)
    w = _noise_weights(store, fit, theta[:nv], n, cfg.degree, env)
    resid = y - design[:, :nv] @ theta[:nv]  # what q's u-part must explain, J fixed
    theta[nv:] = _solve(Z[:, nv:] * w[:, None], design[:, nv:], resid)
    gibbs, kept = _gibbs(theta, n, m, cfg.degree, env, env.lam, pol)
    if kept == len(gibbs.t):
        events.append(Event(done, "no-gibbs", "C_uu(t) not negative definite at any t", pol))
        return pol
    new, a, kl = _trust_region(pol, gibbs, store, env, cfg)
    if new is pol:
        events.append(Event(done, "refused", f"no step within the trust region ({kl:.3g})", pol))
        return pol
    note = f"; the current policy kept at {kept} of {len(gibbs.t)} times" if kept else ""
    if a < 1:
        events.append(Event(done, "halved", f"least step {a:g}: per-time mean KL {kl:.3g}", new))
    events.append(Event(done, "update", f"step {a:g} to the Gibbs policy of q" + note, new))
    return new


def _trust_region(pol, gibbs, store, env, cfg):
    """pi' with natural parameters (1 - a_t)(old) + a_t(Gibbs) at each step time t, each a_t
    halved from 1 until the mean KL divergence between the behaviour policies over the data at
    that time is at most ``max_kl`` (as :func:`.q_learning.natural_step`, time by time: a mean
    over all times let a Gibbs policy that q's time polynomials got wrong at a few times through,
    with gains off by a factor of six there); returns (policy, the least a_t, the largest
    per-time KL)."""
    ks, _ = store.arrays()
    x = store.data.x
    old = policy_tables(pol, env, None)
    Kg, kg, Lg = policy_tables(gibbs, env, None)
    Sg = np.einsum("tij,tkj->tik", Lg, Lg)
    So = np.einsum("tij,tkj->tik", old[2], old[2])
    Po, Pg = np.linalg.inv(So), np.linalg.inv(Sg)
    times = np.arange(env.max_steps) * env.dt
    nt = env.max_steps
    a = np.ones(nt)
    for _ in range(20):
        P = (1 - a)[:, None, None] * Po + a[:, None, None] * Pg
        S = np.linalg.inv(P)
        mix = (1 - a)[:, None, None] * Po @ old[0] + a[:, None, None] * Pg @ Kg
        K = S @ mix
        lin = (1 - a)[:, None] * np.einsum("tij,tj->ti", Po, old[1])
        lin = lin + a[:, None] * np.einsum("tij,tj->ti", Pg, kg)
        k = np.einsum("tij,tj->ti", S, lin)
        S = 0.5 * (S + S.transpose(0, 2, 1))
        kl_t = _kl_by_time((K, k, S), (old[0], old[1], So), ks, x, cfg.explore_variance, nt)
        over = kl_t > cfg.max_kl
        if not np.any(over):  # the last step's feedback also stands at t = T
            ext = (np.concatenate([v, v[-1:]]) for v in (K, k, S))
            pol_new = TimeVaryingPolicy(np.append(times, env.episode), *ext)
            return pol_new, float(np.min(a)), float(np.max(kl_t))
        a = np.where(over, 0.5 * a, a)
    return pol, 0.0, float(np.max(kl_t))


def _sizes(env) -> tuple[int, int]:
    """(n, m) from the spaces: the observation is the state and the time t."""
    return env.single_observation_space.shape[0] - 1, env.single_action_space.shape[0]


def _raised(S: np.ndarray, variance: float) -> np.ndarray:
    vals, vecs = np.linalg.eigh(S)
    return np.einsum("tij,tj,tkj->tik", vecs, np.maximum(vals, variance), vecs)


def _kl_by_time(new, old, ks, x, variance: float, nt: int) -> np.ndarray:
    """Per step time, the mean over its samples of KL(new_t(. | x) || old_t(. | x)), both
    behaviour policies (covariance raised to ``variance``); 0 at times without samples."""
    Sn, So = _raised(new[2], variance)[ks], _raised(old[2], variance)[ks]
    dmu = np.einsum("pij,pj->pi", new[0][ks] - old[0][ks], x) + new[1][ks] - old[1][ks]
    Pinv = np.linalg.inv(So)
    quad = np.einsum("pi,pij,pj->p", dmu, Pinv, dmu)
    tr = np.einsum("pij,pji->p", Pinv, Sn)
    ld = np.linalg.slogdet(So)[1] - np.linalg.slogdet(Sn)[1]
    kl = 0.5 * (tr + quad - Sn.shape[1] + ld)
    count = np.bincount(ks, minlength=nt)
    return np.bincount(ks, weights=kl, minlength=nt) / np.maximum(count, 1)
