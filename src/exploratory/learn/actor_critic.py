"""Natural actor-critic for the Gaussian family: entropy-regularised natural policy gradient.

The critic is the martingale critic of :mod:`.critic`: a quadratic value plus the q-function
features, which are exactly the *compatible* features grad_theta ln pi for Gaussian policies
(Kakade 2001; Peters & Schaal 2008). The actor takes the entropy-regularised natural policy
gradient step (Cen, Cheng, Chen, Wei & Chi, Oper. Res. 2022), in continuous time (Jia & Zhou,
"Policy gradient and actor-critic learning in continuous time and space", JMLR 2022):

    pi_{k+1}(u | x) proportional to pi_k(u | x)^{1 - alpha} exp(alpha q_k(x, u) / lam),
    0 < alpha <= 1.

For Gaussians the step stays in the family. In natural coordinates it is a convex combination
of the precision P = Sigma^{-1} and of the precision-weighted mean P mu:

    P' = (1 - alpha) P + alpha P*,    P' mu'(x) = (1 - alpha) P mu(x) + alpha P* mu*(x),

where (mu*, P*) is the Gibbs policy of q (so mu' stays linear in x). alpha = 1 is soft policy
iteration, which :mod:`.q_learning` implements. alpha < 1 damps the step, which makes it more
robust to a noisy critic and slower when the critic is good.

Loop, per round: collect with pi_k; fit the critic on all data; take the natural step.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..errors import ParameterError
from .env import LQVectorEnv
from .rollout import LearnerConfig, LearnResult, Progress, learning_loop

__all__ = ["ActorCriticConfig", "actor_critic"]


@dataclass
class ActorCriticConfig(LearnerConfig):
    """Configuration of :func:`actor_critic`: :class:`.rollout.LearnerConfig`, 8 rounds, and

    Attributes:
        alpha: natural-gradient step in (0, 1] (the product of the step size and lam).
    """

    rounds: int = 8
    alpha: float = 0.7


def actor_critic(
    env: LQVectorEnv, config: ActorCriticConfig | None = None, progress: Progress | None = None
) -> LearnResult:
    """Learn the optimal Gaussian policy from ``env`` (lam, rho, dt known; nothing else)."""
    cfg = config or ActorCriticConfig()
    if not 0 < cfg.alpha <= 1:
        raise ParameterError("alpha", f"must be in (0, 1], got {cfg.alpha}")
    return learning_loop(env, cfg, cfg.alpha, "actor-critic", progress)
