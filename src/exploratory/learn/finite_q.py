"""Episodic q-learning of the finite-horizon optimum: a time-dependent Gaussian policy.

The finite-horizon optimum is N(K(t)x + k(t), Sigma(t)) (``docs/theory.md``, "Settings"), so
the learner works with that family. It is the q-learning of :mod:`.q_learning`, after Jia &
Zhou, "q-Learning in continuous time" (JMLR 2023), with time in the features:

* **the martingale conditions.** For the target policy pi, the value J(t, x) and the
  q-function q(t, x, u) = d_t J + H(x, u, grad J, Hess J) - rho J (Jia and Zhou's definition,
  H the Hamiltonian) make e^{-rho t}J(t, X_t) + int e^{-rho s}(r - q) ds a martingale along any
  behaviour policy, with J(T, .) = h, the terminal reward. J is quadratic in x, each
  coefficient a polynomial of degree ``degree`` in t (Legendre polynomials on [0, T]).
* **the terminal reward by its control variate.** The running reward r(x, u) and the
  terminal reward h(x) are observed without noise, so both are fitted exactly (to round-off)
  from the rewards received: r on the steps before the last, h from the last step's reward
  less r. On the last step, whose increment is -J(t_{N-1}, X) once h(X_T) is paid, the
  observed h(X_T) is replaced by h(x) + grad h' b_hat dt + 1/2 e'Hess h e, the control variate
  every other step's increment already has (:mod:`.critic`: the drift fit b_hat and its
  residual e, :mod:`.dynamics`). Every step's noise is then of order dt, and the conditions
  are weighted by the inverse of its variance up to J's Hessian, 1/2 tr(S^2) dt^2 with S the
  noise fit (:func:`_noise_weights`), the last steps included. (Before this, the last steps
  carried a noise of order sqrt(dt), so that weighting let them count 10^4 times less than the
  others and moved J(T-, .), and J was fitted unweighted, inefficiently.)
* **q in the class of LQ q-functions.** q's u-part, 1/2 u'C_uu(t)u + u'C_ux(t)x + c_u(t)'u,
  is H's, which is affine in grad J and Hess J with coefficients constant in time: C_uu(t) and
  C_ux(t) are linear in K2(t) (the Hessian of J) plus the reward's -N and -R', and c_u(t) is
  linear in k1(t) plus the reward's -Q. With J fitted, the linear maps (m(m+1)/2 + mn) x
  n(n+1)/2 + m x n constants, time-free) solve the same conditions, weighted, with the
  reward's part known. (Before this, each of q's coefficients was a free polynomial in t: six
  times the unknowns, and on development problems C_uu(t) came out near 0 or positive at
  some times where the truth was -4.) The features are centred under pi_t, so the conditions
  stay linear (:mod:`.critic`, whose features are reused).
* **the generator form** (``q_form = "generator"``, the default): the same maps read off the
  dynamics' fit (:mod:`.dynamics`: the drift's B and the noise's quadratic form), not fitted
  from the increments' u-dependence, whose noise is of the order of that signal per step
  (:func:`generator_maps`). The critic is the same.
* **J weighted with its own Hessian** (``weights = "value"``, the default): J refitted twice,
  each step weighted by the inverse variance of its residual noise with K2 of J's previous
  fit (:func:`_noise_weights`), and time polynomials of degree 9 (``degree``): a problem whose
  K2(t) spans orders of magnitude over [0, T] no longer lets the times of large K2 decide J
  where K2 is small, and degree 5 could not hold such a J.
* **the improvement**: the Gibbs policy of q at every step time, N(-C_uu^{-1}(C_ux x + c_u),
  -lam C_uu^{-1}), tabulated on the steps' times (a
  :class:`~exploratory.model.policy.TimeVaryingPolicy`), within a trust region per step time
  (:func:`_trust_region`); at the times where C_uu(t) is not negative definite (q has no Gibbs
  maximiser there) the current policy is kept, and the event says at how many.

The defaults are the form that is at the information limit on a held-out split
(``docs/learning.md``, "J's weights with its own Hessian, and degree 9 in t"); until then they
were ``q_form = "fitted"``, ``weights = "noise"``, ``degree = 5``, which give that learner bit
for bit.

Each of ``rounds`` rounds collects ``steps / rounds`` environment steps of whole episodes with
the current mean and the covariance raised to at least ``explore_variance``, refits the
critic on all the data so far (off-policy) and improves, so that every step collected is used.
Every finite-horizon policy has a finite value, so there is no admissibility safeguard here.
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
from .dynamics import DynamicsFit, fit_dynamics
from .episodes import Episodes, collect_episodes, policy_tables
from .q_learning import ROUNDS, STEPS
from .result import Event, LearnResult, Progress
from .transitions import Transitions, check_budget, sym_features, sym_from

if TYPE_CHECKING:
    from .env import LQVectorEnv

__all__ = ["FiniteQConfig", "finite_horizon_q_learning"]

#: The trust region's default bound (``max_kl``).
MAXKL = 1.0


@dataclass
class FiniteQConfig:
    """The finite-horizon learner's settings; each field is also an ``exploratory learn``
    option."""

    steps: int = option(
        20_000, "total environment steps, over all copies of the environment", STEPS
    )
    rounds: int = option(
        9,
        "policy updates, each after a further steps / rounds steps (at most one round per "
        "episode of every copy: fewer when the budget holds fewer episodes, with an event)",
        ROUNDS,
    )
    degree: int = option(9, "the degree in t of the polynomial coefficients of J and q", ROUNDS)
    init_variance: float = option(
        1.0, "the variance of the first policy, N(0, init_variance I)", positive
    )
    explore_variance: float = option(
        1.0, "the behaviour policy's covariance is raised to at least this", positive
    )
    max_kl: float = option(
        MAXKL,
        "the trust region: the largest mean KL divergence between the behaviour policies before "
        "and after a step, over the data's x at each step time",
        positive,
    )
    q_form: str = option(
        "generator",
        "q's u-part maps: fitted from the increments (fitted), or read off the dynamics' fit "
        "(generator)",
        choices=("fitted", "generator"),
    )
    weights: str = option(
        "value",
        "the martingale conditions' weights: the increments' noise up to J's Hessian (noise), "
        "or with the Hessian of J's previous fit, J refitted twice (value)",
        choices=("noise", "value"),
    )
    seed: int = option(0, "seeds the environment and the action noise", SEED)

    def check(self, num_envs: int, episode: int) -> None:
        """Raise :class:`~exploratory.errors.ParameterError` naming a bad setting."""
        for name in ("rounds", "degree"):
            v = getattr(self, name)
            if not (isinstance(v, int) and v >= 1):
                raise ParameterError(name, f"must be an integer >= 1, got {v!r}")
        least = num_envs * episode
        if not (isinstance(self.steps, int) and self.steps >= least):
            raise ParameterError(
                "steps",
                f"must be an integer >= num_envs T/dt = {least} (one episode per copy), got "
                f"{self.steps!r}",
            )
        for name in ("init_variance", "explore_variance", "max_kl"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ParameterError(name, f"must be finite and > 0, got {v!r}")
        if not (isinstance(self.seed, int) and self.seed >= 0):
            raise ParameterError("seed", f"must be a non-negative integer, got {self.seed!r}")
        if self.q_form not in ("fitted", "generator"):
            raise ParameterError("q_form", f"must be fitted or generator, got {self.q_form!r}")
        if self.weights not in ("noise", "value"):
            raise ParameterError("weights", f"must be noise or value, got {self.weights!r}")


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


def _design(store: Episodes, fit, target_tables, env, lam: float, degree: int, h: np.ndarray):
    """(instruments, design, target, nv) of the martingale conditions, h(X_T) replaced by its
    control variate (module docstring)."""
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
    rdt = data.rdt.copy()  # h(X_T) -> h(x) + grad h'b_hat dt + 1/2 e'(Hess h)e
    rdt[last] += (fv[last] + lin[last] - value_features(data.xn[last])) @ h
    target = -(rdt + lam * ent * dt)
    Z = np.concatenate([_kron_rows(fv, P0), fq], axis=1)
    return Z, np.concatenate([inc, -dt * fq], axis=1), target, fv.shape[1] * (degree + 1)


def _solve(Z, design, target) -> np.ndarray:
    """The instrumental-variables solve Z'(design theta - target) = 0 (weights, if any, are in
    Z)."""
    A = Z.T @ design
    scale = np.max(np.abs(np.diag(A))) or 1.0
    return np.linalg.solve(A + 1e-10 * scale * np.eye(A.shape[0]), Z.T @ target)


def _noise_weights(fit, dt: float, K2: np.ndarray | None = None) -> np.ndarray:
    """Inverse variances of each step's increment noise with the control variates: the
    residual's part 1/2 e'K2 e - 1/2 tr(S K2) dt, e ~ N(0, S dt), has variance
    1/2 tr((S K2)^2) dt^2 (S = the noise fit at the step, K2 = J's Hessian there), floored at
    1e-2 times their median (as :mod:`.critic` weights). Without ``K2`` (per sample), K2 is
    left out (taken as I): a first fit's K2(t) near 0 at some times gave those steps up to 100
    times the others' weight, and on development problems J's refit then swung (K2 at -0.06
    for -0.55 at one time of one round). With it (``FiniteQConfig.weights = "value"``, K2
    from J's previous fit), a problem whose K2(t) spans orders of magnitude over [0, T] no
    longer lets the times of large K2, and large noise, decide J where K2 is small."""
    SK = fit.noise if K2 is None else np.einsum("pij,pjk->pik", fit.noise, K2)
    var = 0.5 * np.einsum("pij,pji->p", SK, SK) * dt**2
    return 1.0 / np.maximum(var, 1e-2 * np.median(var) + 1e-300)


def _reward_fits(store: Episodes, n: int, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """(r's coefficients on the value features of (x, u), h's on those of x): the running
    reward fitted on the steps before the last, h(X_T) as the last step's reward less it. Both
    are observed without noise, so both fits are exact to round-off for an LQ problem."""
    _, last = store.arrays()
    d = store.data
    F = value_features(np.concatenate([d.x, d.u], axis=1))
    r = np.linalg.lstsq(F[~last], d.rdt[~last] / dt, rcond=None)[0]
    hT = d.rdt[last] - dt * F[last] @ r
    return r, np.linalg.lstsq(value_features(d.xn[last]), hT, rcond=None)[0]


def _value_tables(theta_J, t, T: float, degree: int) -> np.ndarray:
    """J's coefficients (k0, k1, K2's upper triangle) at the times ``t``, one row each."""
    return _basis(t, T, degree) @ theta_J.reshape(-1, degree + 1).T


def _reward_u_part(r: np.ndarray, n: int, m: int) -> np.ndarray:
    """The reward's u-part in q's coordinates: (-N's upper triangle, -R' by rows, -Q)."""
    Hr = sym_from(r[1 + n + m :], n + m)
    iu, ju = np.triu_indices(m)
    return np.concatenate([Hr[n:, n:][iu, ju], Hr[n:, :n].reshape(-1), r[1 + n : 1 + n + m]])


def _structured(base: np.ndarray, coef: np.ndarray, n: int, m: int) -> np.ndarray:
    """The features of q's u-part beyond the reward's: the centred features ``base`` (uu, ux,
    u) times K2(t)'s upper triangle for C_uu and C_ux, times k1(t) for c_u (module docstring)."""
    nuu, nux = m * (m + 1) // 2, m * n
    tri, lin = coef[:, 1 + n :], coef[:, 1 : 1 + n]
    return np.concatenate(
        [
            _kron_rows(base[:, :nuu], tri),
            _kron_rows(base[:, nuu : nuu + nux], tri),
            _kron_rows(base[:, nuu + nux :], lin),
        ],
        axis=1,
    )


def generator_maps(fit: DynamicsFit, n: int, m: int) -> np.ndarray:
    """q's u-part maps (the layout :func:`_gibbs` reads) of the generator form, from the
    dynamics' fit instead of from the increments: for J's Hessian K2, the Hamiltonian's u-part
    u'B'(K2 x + k1) + 1/2 tr(S(x, u) K2), S_ab = w'W[a, :, b, :]w with w = (1, x, u), gives
    C_uu = 2 H_uu and C_ux = B'K2 + 2 H_ux with H the symmetric part of 1/2 sum_ab K2_ab W[a, :,
    b, :], and c_u = B'k1 (the class has no constant noise, so no K2 term in c_u)."""
    iu, ju = np.triu_indices(n)
    ium, jum = np.triu_indices(m)
    xs, us = slice(1, 1 + n), slice(1 + n, 1 + n + m)
    Muu, Mux = np.zeros((len(ium), len(iu))), np.zeros((m * n, len(iu)))
    for c, (a, b) in enumerate(zip(iu, ju)):
        E = np.zeros((n, n))
        E[a, b] = E[b, a] = 1.0
        H = 0.5 * np.einsum("ab,aibj->ij", E, fit.W)
        H = 0.5 * (H + H.T)
        Muu[:, c] = (2 * H[us, us])[ium, jum]
        Mux[:, c] = (fit.B.T @ E + 2 * H[us, xs]).reshape(-1)
    return np.concatenate([Muu.reshape(-1), Mux.reshape(-1), fit.B.T.reshape(-1)])


def _gibbs(psi, known, coef, n: int, m: int, times, lam: float, current):
    """The Gibbs policy of the structured q at ``times`` (J's coefficients ``coef`` there),
    and the number of times where q has none (C_uu(t) not negative definite), at which the
    current policy is kept."""
    nuu, nux, ntri = m * (m + 1) // 2, m * n, n * (n + 1) // 2
    a, b = nuu * ntri, nuu * ntri + nux * ntri
    tri, lin = coef[:, 1 + n :], coef[:, 1 : 1 + n]
    uu = tri @ psi[:a].reshape(nuu, ntri).T + known[:nuu]
    ux = tri @ psi[a:b].reshape(nux, ntri).T + known[nuu : nuu + nux]
    cu = lin @ psi[b:].reshape(m, n).T + known[nuu + nux :]
    K, k, S, kept = [], [], [], 0
    for t, ruu, rux, rcu in zip(times, uu, ux, cu):
        Cuu = sym_from(ruu, m)
        if np.max(np.linalg.eigvalsh(Cuu)) >= 0:
            Kc, kc, Sc = current.parts(min(t, current.horizon))
            K.append(Kc), k.append(kc), S.append(Sc)
            kept += 1
            continue
        inv = np.linalg.inv(Cuu)
        K.append(-inv @ rux.reshape(m, n))
        k.append(-inv @ rcu)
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
    rounds = min(cfg.rounds, cfg.steps // (env.num_envs * env.max_steps))
    if rounds < cfg.rounds:
        events.append(Event(0, "capped", f"{rounds} rounds, not {cfg.rounds}: the budget holds "
                            f"{rounds} episodes per copy", pol))  # fmt: skip
    store = Episodes(Transitions.empty(n, m), [], [])
    per_round = cfg.steps // rounds
    try:
        for r in range(rounds):
            budget = per_round if r < rounds - 1 else cfg.steps - done
            obs, escaped = collect_episodes(
                env, obs, rng, policy_tables(pol, env, cfg.explore_variance), budget, store
            )
            done += max(1, budget // env.num_envs) * env.num_envs
            if escaped:
                events.append(Event(done, "escape", f"{escaped} steps left the box", pol))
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
    gibbs, kept = improvement(store, pol, env, cfg.degree, cfg.q_form, cfg.weights)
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


def improvement(
    store: Episodes, pol: TimeVaryingPolicy, env: LQVectorEnv, degree: int,
    q_form: str = "generator", weights: str = "value",
) -> tuple[TimeVaryingPolicy, int]:  # fmt: skip
    """The Gibbs policy of the q-function of ``pol`` fitted on ``store`` (before the trust
    region), and the number of step times at which q has none and ``pol`` is kept there
    (module docstring: the rewards read off, the martingale conditions with the terminal
    control variate, weighted, then q's u-part in the class of LQ q-functions, its maps
    fitted or, in the generator form, :func:`generator_maps`; ``weights`` as
    ``FiniteQConfig.weights``)."""
    n, m = _sizes(env)
    fit = fit_dynamics(store.data, env.dt)
    reward, h = _reward_fits(store, n, env.dt)
    K, k, L = policy_tables(pol, env, None)
    target = (K, k, np.einsum("tij,tkj->tik", L, L))
    Z, design, y, nv = _design(store, fit, target, env, env.lam, degree, h)
    w = _noise_weights(fit, env.dt)
    theta = _solve(Z * w[:, None], design, y)
    ks, _ = store.arrays()
    for _ in range(2 if weights == "value" else 0):  # J refitted with its own Hessian
        tri = _value_tables(theta[:nv], ks * env.dt, env.episode, degree)[:, 1 + n :]
        w = _noise_weights(fit, env.dt, sym_from(tri, n))
        theta = _solve(Z * w[:, None], design, y)
    known = _reward_u_part(reward, n, m)
    if q_form == "generator":
        psi = generator_maps(fit, n, m)
    else:
        base = _q_features(store.data.x, store.data.u, *(a[ks] for a in target))
        F = _structured(base, _value_tables(theta[:nv], ks * env.dt, env.episode, degree), n, m)
        resid = y - design[:, :nv] @ theta[:nv] + env.dt * base @ known  # what q must explain
        psi = _solve(F * w[:, None], -env.dt * F, resid)
    times = np.arange(env.max_steps + 1) * env.dt
    coef = _value_tables(theta[:nv], times, env.episode, degree)
    return _gibbs(psi, known, coef, n, m, times, env.lam, pol)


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
