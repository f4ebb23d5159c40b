"""Continuous-time q-learning for the Gaussian family (the default learner).

After Jia & Zhou, "q-Learning in continuous time" (JMLR 2023), in batch least-squares form,
specialised to the structure the seed proves (Theorem 4): Gaussian policies
N(theta1 x + theta2, phi), and a value and q-function that are quadratic.

Loop, for each of ``rounds`` rounds:

1. **collect** ``steps/rounds`` environment steps with the current policy pi_k;
2. **critic**: fit (J, q) of pi_k on *all* transitions so far, by the martingale orthogonality
   conditions (:mod:`.critic`); the martingale condition for q holds under any behaviour policy,
   so old data remain valid;
3. **improve**: pi_{k+1}(u | x) proportional to exp(q(x, u)/lam), i.e. precision -C_uu/lam
   and mean -C_uu^{-1}(C_ux x + c_u), the Gibbs form (optimizer) of §3 (soft policy iteration),
   within a KL trust region (a noisy early critic cannot throw the policy far).

Step 3 is the exact Gibbs maximiser of the estimated Hamiltonian, so each round is a policy
iteration step, which is Newton-fast. That is why this learner needs few environment steps
(``docs/learning.md``). If C_uu is not negative definite (noise early on), the policy is kept.
"""

from __future__ import annotations

from dataclasses import dataclass

from .env import LQVectorEnv
from .rollout import LearnerConfig, LearnResult, Progress, learning_loop

__all__ = ["QLearningConfig", "q_learning"]


@dataclass
class QLearningConfig(LearnerConfig):
    """Configuration of :func:`q_learning`: the shared :class:`.rollout.LearnerConfig`
    (6 rounds by default)."""


def q_learning(
    env: LQVectorEnv, config: QLearningConfig | None = None, progress: Progress | None = None
) -> LearnResult:
    """Learn the optimal Gaussian policy from ``env`` (lam, rho, dt known; nothing else)."""
    cfg = config or QLearningConfig()
    return learning_loop(env, cfg, 1.0, "q-learning", progress)
