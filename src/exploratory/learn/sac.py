"""Stable-Baselines3 SAC on the same environment and objective: the generic deep-RL baseline.

Optional extra ``sac`` (``pip install 'exploratory[sac]'``, which pins the CPU wheel
``torch==2.13.0``; a loose ``torch`` pulls a multi-GB CUDA build).

The objective is matched to the exploratory one: ``gamma = exp(-rho dt)`` and a *fixed* entropy
coefficient ``ent_coef = lam dt``. SAC's reward is r dt, and its entropy bonus is per step, so
lam dt H per step sums to the continuous lam integral of H dt. One caveat: SAC's entropy is that
of the squashed action a = tanh(.) in [-1, 1], not of u = s a. The two differ by the constant
ln s only away from the squashing, so the optimum is the same as long as tanh stays near linear
(|a| << 1, the case at action scale 20). SAC's default automatic tuning optimises a different
objective, as shared/ANCHORS.md notes.

SAC's policy is a neural network, not in the Gaussian family. :func:`linear_gaussian_fit` fits
N(theta1 x + theta2, phi) to it on [-2, 2] (the mean by least squares, phi the mean of the
pointwise variances). The fit is what the exact scoring evaluates; the docs say so.
"""

from __future__ import annotations

import numpy as np

from ..policy import LinearGaussianPolicy
from ..problem import LQProblem
from .env import LQEnv
from .rollout import LearnResult

__all__ = ["sac_learn", "linear_gaussian_fit"]


def linear_gaussian_fit(
    model, env: LQEnv, n_states: int = 41, samples: int = 2000, seed: int = 0
) -> LinearGaussianPolicy:
    """Fit N(theta1 x + theta2, phi) to SB3's stochastic policy on a grid of [-2, 2] (scalar)."""
    import torch

    xs = np.linspace(-2.0, 2.0, n_states)
    torch.manual_seed(seed)
    obs = torch.as_tensor(np.repeat(xs, samples)[:, None], dtype=torch.float32)
    with torch.no_grad():
        a, _ = model.policy.actor.action_log_prob(obs)
    u = env.action_scale * a.numpy().reshape(n_states, samples)
    mean, var = u.mean(axis=1), u.var(axis=1)
    K, k = np.polyfit(xs, mean, 1)
    return LinearGaussianPolicy(float(K), float(k), float(np.mean(var)))


def sac_learn(
    problem: LQProblem,
    *,
    steps: int,
    dt: float = 0.05,
    seed: int = 0,
    horizon: float = 10.0,
    progress=None,
) -> LearnResult:
    """Train SB3 SAC (default MLP 256x256) for ``steps`` steps; return its linear-Gaussian fit."""
    try:
        from stable_baselines3 import SAC
        from stable_baselines3.common.callbacks import BaseCallback
    except ImportError as e:  # pragma: no cover - optional extra
        raise ImportError("SAC needs the 'sac' extra: pip install 'exploratory[sac]'") from e
    if not problem.is_scalar:
        raise ValueError("the SAC adapter's linear-Gaussian fit is for scalar problems")
    env = LQEnv(problem, dt=dt, horizon=horizon)
    model = SAC(
        "MlpPolicy",
        env,
        gamma=float(np.exp(-problem.rho * dt)),
        ent_coef=float(problem.lam * dt),
        seed=seed,
        verbose=0,
        device="cpu",
    )

    class _Progress(BaseCallback):
        def _on_step(self) -> bool:
            if progress and self.num_timesteps % 1000 == 0:
                progress(self.num_timesteps, steps)
            return True

    model.learn(total_timesteps=int(steps), callback=_Progress())
    pol = linear_gaussian_fit(model, env, seed=seed)
    return LearnResult(pol, int(steps), ((int(steps), pol),), "sac")
