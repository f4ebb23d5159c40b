"""Policy evaluation in continuous time: the martingale TD (LSTD) estimate of a fixed policy's
value (Jia & Zhou, "Policy evaluation and temporal-difference learning in continuous time and
space: a martingale approach", JMLR 2022, the martingale orthogonality condition ML2).

For the policy pi and J(x) = k0 + k1'x + 1/2 x'K2x, the process
e^{-rho t} J(X_t) + int_0^t e^{-rho s} (r + lam H(pi)) ds is a martingale under pi. With
test functions xi_t = phi_J(X_t), the discrete condition

    sum_t xi_t ( e^{-rho dt} J(X_{t+dt}) - J(X_t) + (r_t + lam H) dt ) = 0

is linear in (k0, k1, K2) and is solved exactly. This is on-policy: the data must come from pi.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..policy import LinearGaussianPolicy
from .critic import Transitions, fit_value
from .env import LQVectorEnv
from .rollout import Rollout, collect

__all__ = ["PolicyEvaluationResult", "evaluate_policy_td"]


@dataclass(frozen=True)
class PolicyEvaluationResult:
    """The estimated value J(x) = k0 + k1'x + 1/2 x'K2x, from ``env_steps`` steps."""

    k0: float
    k1: np.ndarray
    K2: np.ndarray
    env_steps: int

    def value(self, x) -> np.ndarray:
        x = np.atleast_1d(np.asarray(x, float))
        return self.k0 + x @ self.k1 + 0.5 * x @ self.K2 @ x


def evaluate_policy_td(
    env: LQVectorEnv, policy: LinearGaussianPolicy, steps: int = 20_000, seed: int = 0
) -> PolicyEvaluationResult:
    """Estimate the value of ``policy`` from ``steps`` environment steps."""
    n, m = env.single_observation_space.shape[0], env.single_action_space.shape[0]
    env_seed, act_seed = np.random.SeedSequence(seed).spawn(2)
    obs, _ = env.reset(seed=int(env_seed.generate_state(1)[0]))
    ro = Rollout(env, obs, np.random.default_rng(act_seed))
    data = Transitions.empty(n, m)
    collect(ro, policy, steps, data)
    k0, k1, K2 = fit_value(data, policy, env.lam, env.rho, env.dt)
    return PolicyEvaluationResult(k0, k1, K2, ro.steps)
