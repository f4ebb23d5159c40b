"""Collecting transitions from the environment with a linear-Gaussian policy."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ..model.policy import LinearGaussianPolicy
from .transitions import Transitions

if TYPE_CHECKING:
    from .env import LQVectorEnv

__all__ = ["Collected", "Rollout", "collect", "explore", "start"]


@dataclass
class Rollout:
    """The environment's state between calls of :func:`collect` (for continuing episodes).

    Attributes:
        env: the batched environment.
        obs: the current observations, (num_envs, n).
        rng: the generator of the action noise.
        steps: environment steps taken so far (over all copies).
    """

    env: LQVectorEnv
    obs: np.ndarray
    rng: np.random.Generator
    steps: int = 0


def start(env: LQVectorEnv, seed: int) -> Rollout:
    """Reset ``env`` and pair it with an action-noise generator, both from ``seed``: two
    children of ``SeedSequence(seed)``, the first for the environment, the second for the
    actions."""
    env_seed, act_seed = np.random.SeedSequence(seed).spawn(2)
    obs, _ = env.reset(seed=int(env_seed.generate_state(1)[0]))
    return Rollout(env, obs, np.random.default_rng(act_seed))


def explore(pol: LinearGaussianPolicy, variance: float) -> LinearGaussianPolicy:
    """The behaviour policy: the same mean, covariance raised to at least ``variance`` I."""
    vals, vecs = np.linalg.eigh(pol.covariance)
    S = (vecs * np.maximum(vals, variance)) @ vecs.T
    return LinearGaussianPolicy(pol.mean_gain, pol.mean_offset, 0.5 * (S + S.T))


@dataclass(frozen=True)
class Collected:
    """What a call of :func:`collect` saw besides the transitions.

    Attributes:
        escaped: steps whose next state left the observation box (dropped from the data).
        clipped: actions clipped at the action bound +-action_scale.
    """

    escaped: int
    clipped: int

    def __bool__(self) -> bool:
        return bool(self.escaped)


def _linear_draw(pol: LinearGaussianPolicy) -> Callable[[np.ndarray, np.random.Generator], Any]:
    """u = K x + k + L z, z ~ N(0, I) from the rollout's generator (L L' the covariance)."""
    L = np.linalg.cholesky(pol.covariance)

    def draw(x: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        noise = rng.standard_normal((x.shape[0], pol.m)) @ L.T
        return x @ pol.mean_gain.T + pol.mean_offset + noise

    return draw


def collect(
    ro: Rollout,
    pol: LinearGaussianPolicy | Callable[[np.ndarray, np.random.Generator], np.ndarray],
    steps: int,
    data: Transitions,
) -> Collected:
    """Run ``steps`` environment steps (over all copies) with ``pol``, appending transitions:
    a linear-Gaussian policy, or any ``draw(x, rng)`` that gives the actions (num_envs, m) at
    the states x from the rollout's generator (a state-dependent policy).

    The action sent is a = u / action_scale; the u recorded is the one applied (after clipping),
    so the transitions stay those of the problem's dynamics. Steps that left the observation box
    are dropped: their next state was clipped.
    """
    env = ro.env
    escaped = clipped = 0
    draw = _linear_draw(pol) if isinstance(pol, LinearGaussianPolicy) else pol
    for _ in range(max(1, steps // env.num_envs)):
        x = ro.obs
        u = draw(x, ro.rng)
        obs, r, _, _, info = env.step(u / env.action_scale)
        xn = obs.copy()
        if "final_obs" in info:
            xn[info["_final_obs"]] = info["final_obs"][info["_final_obs"]]
        out = info["out_of_bounds"]
        clipped += int(info["clipped"].sum())
        if out.any():
            keep = ~out
            escaped += int(out.sum())
            data.add(x[keep], info["u"][keep], r[keep], xn[keep])
        else:
            data.add(x, info["u"], r, xn)
        ro.obs = obs
        ro.steps += env.num_envs
    return Collected(escaped, clipped)
