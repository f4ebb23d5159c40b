"""The learning loop both policy learners share, and the collection of transitions from the
environment with a linear-Gaussian policy in control units."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..errors import NotAdmissibleError, ParameterError
from ..policy import LinearGaussianPolicy
from .critic import StabilityCheck, Transitions, fit_critic, natural_step
from .env import LQVectorEnv

_START = (
    "It starts from mean 0, so the uncontrolled system must not outgrow the discount "
    "(2A + C^2 < rho for a scalar problem)"
)

Progress = Callable[[int, int], None]
"""A progress callback: ``progress(env_steps_done, env_steps_total)`` after each update."""

__all__ = [
    "Progress",
    "Rollout",
    "collect",
    "explore",
    "LearnResult",
    "LearnerConfig",
    "learning_loop",
]


@dataclass
class LearnerConfig:
    """The settings every policy learner shares.

    Attributes:
        steps: total environment steps (over all copies).
        rounds: policy updates; the first follows a warm-up of ``warmup * steps`` steps.
        init_variance: the first policy's variance (its mean is 0); the agent knows no model.
        explore_variance: the behaviour policy collects with the current mean and covariance
            max(Sigma, explore_variance I) (off-policy, which the martingale condition of q
            allows); more action noise identifies q's u-dependence better.
        max_kl: trust region: a step is halved until the mean KL divergence from the current
            policy over the last round's states is at most this.
        warmup: the share of the budget collected before the first update.
        validate: the share of the budget spent rolling out the final policy, which is
            returned only if it stays in the observation box (else the previous one is).
        seed: seeds the environment and the action noise (two SeedSequence children).
        ito: the critic's increment. True (default): the continuous-time increment with the
            Euler chain's O(dt) bias removed, so the learner targets the continuous-time
            optimum at any dt (:func:`.critic.continuous_increment_features`). False: the plain
            discrete form, which converges to the optimum of the Euler chain itself.
    """

    steps: int = 20_000
    rounds: int = 6
    init_variance: float = 1.0
    explore_variance: float = 1.0
    max_kl: float = 1.0
    warmup: float = 0.2
    validate: float = 0.05
    seed: int = 0
    ito: bool = True


def explore(pol: LinearGaussianPolicy, variance: float) -> LinearGaussianPolicy:
    """The behaviour policy: the same mean, covariance raised to at least ``variance`` I."""
    vals, vecs = np.linalg.eigh(pol.covariance)
    S = (vecs * np.maximum(vals, variance)) @ vecs.T
    return LinearGaussianPolicy(pol.mean_gain, pol.mean_offset, 0.5 * (S + S.T))


@dataclass
class Rollout:
    """The environment's state between calls of :func:`collect` (for continuing episodes)."""

    env: LQVectorEnv
    obs: np.ndarray
    rng: np.random.Generator
    steps: int = 0


def collect(ro: Rollout, pol: LinearGaussianPolicy, steps: int, data: Transitions) -> int:
    """Run ``steps`` environment steps (over all copies) with ``pol``, appending transitions.

    The action sent is a = u / action_scale; the u recorded is the one applied (after clipping).
    Steps that left the observation box are dropped: their next state was clipped. Returns how
    many steps left the box (the agent sees this: a diverging policy).
    """
    env = ro.env
    escaped = 0
    L = np.linalg.cholesky(pol.covariance)
    for _ in range(max(1, steps // env.num_envs)):
        x = ro.obs
        u = (
            x @ pol.mean_gain.T
            + pol.mean_offset
            + ro.rng.standard_normal((env.num_envs, pol.m)) @ L.T
        )
        obs, r, _, trunc, info = env.step(u / env.action_scale)
        xn = obs.copy()
        if "final_obs" in info:
            xn[info["_final_obs"]] = info["final_obs"][info["_final_obs"]]
        keep = ~info["out_of_bounds"]
        escaped += int(np.sum(~keep))
        data.add(x[keep], info["u"][keep], r[keep], xn[keep])
        ro.obs = obs
        ro.steps += env.num_envs
    return escaped


def learning_loop(
    env: LQVectorEnv,
    cfg: LearnerConfig,
    alpha: float,
    name: str,
    progress: Progress | None = None,
) -> LearnResult:
    """The loop both policy learners share (their modules document it):

    1. collect a round of steps with the behaviour policy (the current mean, exploration
       covariance at least ``cfg.explore_variance``); the first round, a warm-up, is
       ``cfg.warmup`` of the budget and the others share the rest;
    2. if states left the observation box during the round, the last update destabilised the
       system: revert it and shrink the trust region four-fold;
    3. fit the martingale critic of the current policy on all data and take the natural step
       towards the Gibbs policy of q (``alpha = 1``: q-learning), within the KL trust region
       and the estimated admissibility condition (:class:`.critic.StabilityCheck`, a veto fitted
       on the same data).

    The last round (``cfg.validate`` of the budget) is a validation rollout of the final
    policy: if it escapes the box, the previous policy is returned instead. The agent returns
    only a policy it has seen stay inside the box. Without a model it cannot certify
    admissibility, but this rules out the diverging policies it can observe.

    Raises:
        NotAdmissibleError: if no round with the policy it would return stayed in the box, or
            that policy's growth rate, estimated on all the data, is at least rho.
    """
    if cfg.rounds < 1 or cfg.steps < 2 * (cfg.rounds + 1) * env.num_envs:
        raise ParameterError(
            "steps, rounds", "need rounds >= 1 and steps >= 2 (rounds + 1) num_envs"
        )
    n, m = env.single_observation_space.shape[0], env.single_action_space.shape[0]
    env_seed, act_seed = np.random.SeedSequence(cfg.seed).spawn(2)
    obs, _ = env.reset(seed=int(env_seed.generate_state(1)[0]))
    ro = Rollout(env, obs, np.random.default_rng(act_seed))
    pol = LinearGaussianPolicy(np.zeros((m, n)), np.zeros(m), cfg.init_variance * np.eye(m))
    previous, max_kl = pol, cfg.max_kl
    visited = [pol]
    stayed_in: list[LinearGaussianPolicy] = []  # policies a whole round stayed in the box with
    data = Transitions.empty(n, m)
    history = []
    first = int(cfg.warmup * cfg.steps)
    last = max(2 * env.num_envs, int(cfg.validate * cfg.steps))
    per_round = (cfg.steps - first - last) // max(cfg.rounds - 1, 1)
    for k in range(cfg.rounds + 1):
        budget = first if k == 0 else (per_round if k < cfg.rounds else cfg.steps - ro.steps)
        if k == cfg.rounds - 1:  # the last learning round leaves room for the validation
            budget = cfg.steps - last - ro.steps
        escaped = collect(ro, explore(pol, cfg.explore_variance), budget, data)
        if not escaped:
            stayed_in.append(pol)
        if escaped and k > 0:
            # The last update destabilised the system: undo it and strike the policy from the
            # fallbacks. If that step had been refused, `previous` is the same policy: go back
            # to the latest other one.
            bad = pol
            visited = [v for v in visited if v is not bad] or [bad]
            pol, max_kl = (previous if previous is not bad else visited[-1]), 0.25 * max_kl
        check = StabilityCheck.fit(data, env.dt)
        if check.growth(pol) >= env.rho:  # estimated inadmissible: its critic is meaningless
            pol = _retreat(visited, check, env.rho)
        if k == cfg.rounds:  # the final rollout only validates the policy returned
            break
        critic = fit_critic(data, pol, env.lam, env.rho, env.dt, ito=cfg.ito)
        previous = pol
        pol = natural_step(pol, critic, env.lam, alpha, data.x[-budget:], max_kl, check, env.rho)
        visited.append(pol)
        history.append((ro.steps, pol))
        if progress:
            progress(ro.steps, cfg.steps)
    if not any(pol is v for v in stayed_in):  # e.g. the first policy, if its warm-up escaped
        raise NotAdmissibleError(
            "policy",
            "no round with the policy the learner would return stayed in the observation box: "
            f"it found no stabilising policy. {_START}",
            "admissibility conditions (iv)-(v) of Section 4",
        )
    StabilityCheck.fit(data, env.dt).require_admissible(
        pol, env.rho, f"the learner found no admissible policy. {_START}"
    )
    return LearnResult(pol, ro.steps, tuple(history), name)


def _retreat(
    visited: list[LinearGaussianPolicy], check: StabilityCheck, rho: float
) -> LinearGaussianPolicy:
    """The policy to fall back to when the current one is estimated inadmissible (growth >= rho
    on all data so far): the latest visited policy estimated inside 3/4 rho, else the one with
    the lowest estimated growth. An inadmissible policy has an infinite value, so the quadratic
    critic fitted to its data points anywhere; the learner must first return to one whose
    value exists (docs/learning.md, "Safeguards")."""
    g = [check.growth(v) for v in visited]
    inside = [i for i, gi in enumerate(g) if gi < 0.75 * rho]
    return visited[inside[-1]] if inside else visited[int(np.argmin(g))]


@dataclass(frozen=True)
class LearnResult:
    """What a learner returns.

    Attributes:
        policy: the learned policy N(K x + k, Sigma).
        env_steps: environment steps actually used.
        history: (env_steps, policy) after each update.
        algorithm: the learner's name.
    """

    policy: LinearGaussianPolicy
    env_steps: int
    history: tuple[tuple[int, LinearGaussianPolicy], ...]
    algorithm: str
