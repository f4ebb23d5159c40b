"""Stable-Baselines3 SAC on the same environment and objective: the generic deep-RL baseline.

Optional extra ``sac`` (``pip install 'exploratory[sac]'``, which pins the CPU wheel
``torch==2.13.0``; a loose ``torch`` pulls a multi-GB CUDA build).

The objective is matched to the exploratory one: ``gamma = exp(-rho dt)`` and a *fixed* entropy
coefficient ``ent_coef = lam dt``. SAC's reward is r dt, and its entropy bonus is per step, so
lam dt H per step sums to the continuous lam integral of H dt. One caveat: SAC's entropy is that
of the squashed action a = tanh(.) in [-1, 1], not of u = s a. The two differ by the constant
ln s only away from the squashing, so the optimum is the same as long as tanh stays near linear
(|a| << 1, the case at action scale 20). SAC's default automatic tuning of the entropy weight
optimises a different objective (a target entropy, not the weight lam).

SAC's policy is a neural network, not in the Gaussian family. :func:`linear_gaussian_fit` fits
N(theta1 x + theta2, phi) to it on [-2, 2] (the mean by least squares, phi the mean of the
pointwise variances), and the exact scoring evaluates the fit. :func:`sac_policy_gap` scores
the network itself, by Monte Carlo with the fit as a control variate.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import NotAdmissibleError, ParameterError
from ..model.policy import LinearGaussianPolicy
from ..model.problem import LQProblem
from ..model.seeds import as_generator
from ..options import SEED, count, option
from .env import LQEnv
from .result import Event, LearnResult, Progress
from .scoring import gap_ends, mean_value

__all__ = [
    "sac_learn",
    "linear_gaussian_fit",
    "network_moments",
    "sac_policy_gap",
    "SACPolicyGap",
    "SACResult",
]


def network_moments(
    model: Any, xs: np.ndarray, action_scale: float, samples: int = 2000, seed: int = 0
) -> tuple[np.ndarray, np.ndarray]:
    """The mean and the variance of the action u = s tanh(g) of SB3's stochastic policy at
    each state of ``xs`` (scalar), from ``samples`` draws per state."""
    import torch

    xs = np.asarray(xs, float)
    obs = torch.as_tensor(np.repeat(xs, samples)[:, None], dtype=torch.float32)
    # fork_rng: scoring a checkpoint mid-training must not move SAC's own random stream
    with torch.random.fork_rng(), torch.no_grad():
        torch.manual_seed(seed)
        a, _ = model.policy.actor.action_log_prob(obs)
    u = action_scale * a.numpy().reshape(xs.size, samples)
    return u.mean(axis=1), u.var(axis=1)


def linear_gaussian_fit(
    model: Any, env: LQEnv, n_states: int = 41, samples: int = 2000, seed: int = 0
) -> LinearGaussianPolicy:
    """Fit N(theta1 x + theta2, phi) to SB3's stochastic policy on a grid of [-2, 2] (scalar)."""
    xs = np.linspace(-2.0, 2.0, n_states)
    mean, var = network_moments(model, xs, env.action_scale, samples, seed)
    K, k = np.polyfit(xs, mean, 1)
    return LinearGaussianPolicy(float(K), float(k), float(np.mean(var)))


@dataclass(frozen=True)
class SACResult(LearnResult):
    """:class:`.result.LearnResult` for SAC: ``policy`` is the linear-Gaussian fit and
    ``model`` SB3's trained model."""

    model: object = None


@dataclass
class SACConfig:
    """SAC's settings (SB3's defaults otherwise); each field is also an ``exploratory learn``
    option."""

    steps: int = option(20_000, "environment steps", count(100, "a whole number >= 100"))
    seed: int = option(0, "seeds SAC (torch), the environment and the fit's sampling", SEED)


def sac_learn(
    env: LQEnv,
    config: SACConfig | None = None,
    progress: Progress | None = None,
    *,
    checkpoints: tuple[int, ...] = (),
    on_checkpoint: Callable[[int, Any, LQEnv], None] | None = None,
    resume_from: str | None = None,
) -> SACResult:
    """Train SB3 SAC (default MLP 256x256) on ``env`` (a single :class:`~.env.LQEnv`, scalar)
    for ``config.steps`` steps, with the matched objective (module docstring); return its
    linear-Gaussian fit.

    ``on_checkpoint(n, model, env)`` is called when the step count reaches each of
    ``checkpoints`` (SB3's ``model`` itself, to save or score). ``resume_from`` names a zip saved
    by ``model.save`` (with its replay buffer at the same stem + ``_buffer.pkl``) to continue
    from; a resumed run is not bit-identical to an uninterrupted one, because torch's random
    state is not part of SB3's checkpoint. The network itself is scored by
    :func:`sac_policy_gap`.

    Raises:
        ImportError: the ``sac`` extra is missing.
        ParameterError: the environment is not scalar (n = m = 1).
    """
    cfg = config or SACConfig()
    try:
        from stable_baselines3 import SAC
        from stable_baselines3.common.callbacks import BaseCallback
    except ImportError as e:  # pragma: no cover - optional extra
        raise ImportError("SAC needs the 'sac' extra: pip install 'exploratory[sac]'") from e
    if env.observation_space.shape != (1,) or env.action_space.shape != (1,):
        raise ParameterError(
            "env", "the SAC adapter's linear-Gaussian fit is for scalar problems (n = m = 1)"
        )
    if resume_from is not None:
        model = SAC.load(resume_from, env=env, device="cpu")
        model.load_replay_buffer(str(resume_from).removesuffix(".zip") + "_buffer.pkl")
    else:
        model = SAC(
            "MlpPolicy",
            env,
            gamma=float(np.exp(-env.rho * env.dt)),
            ent_coef=float(env.lam * env.dt),
            seed=cfg.seed,
            verbose=0,
            device="cpu",
        )
    marks = {int(c) for c in checkpoints}
    steps = int(cfg.steps)

    class _Progress(BaseCallback):
        def _on_step(self) -> bool:
            n = self.num_timesteps
            if progress and n % 1000 == 0:
                progress(n, steps)
            if on_checkpoint is not None and n in marks:
                on_checkpoint(n, self.model, env)
            return True

    remaining = steps - int(model.num_timesteps)
    model.learn(
        total_timesteps=remaining, callback=_Progress(), reset_num_timesteps=resume_from is None
    )
    pol = linear_gaussian_fit(model, env, seed=cfg.seed)
    fitted = Event(steps, "estimate", "the linear-Gaussian fit of the network", pol)
    return SACResult(pol, steps, (fitted,), "sac", model=model)


@dataclass(frozen=True)
class SACPolicyGap:
    """The gap left by SAC's network policy itself, with its Monte Carlo standard error.

    Attributes:
        gap_left: E[V* - J_sac(X0)] / E[V* - J0(X0)], X0 ~ U(-2, 2).
        se: its standard error (Monte Carlo, over paths).
        gap_left_of_fit: the same for the linear-Gaussian fit, exact (moment equations).
        fit_mc_error: the plain Monte Carlo value of the fit minus its exact value, in units of
            the gap's denominator: the scheme's discretisation bias plus noise, which the
            control variate removes from ``gap_left`` to first order; ``fit_mc_se`` its
            standard error. A check of the simulator on every call.
        paths: Monte Carlo paths; dt: step of the simulation; horizon: its length.
    """

    gap_left: float
    se: float
    gap_left_of_fit: float
    fit_mc_error: float
    fit_mc_se: float
    paths: int
    dt: float
    horizon: float


def sac_policy_gap(
    model: Any,
    problem: LQProblem,
    *,
    action_scale: float = 20.0,
    paths: int = 4000,
    dt: float = 0.005,
    horizon: float = 15.0,
    seed: int | np.random.Generator = 0,
) -> SACPolicyGap:
    """Monte Carlo gap left of SAC's squashed-Gaussian network policy on the continuous-time
    problem (scalar).

    The policy is u = s tanh(g), g ~ N(mu(x), std(x)^2), s = ``action_scale``, redrawn every
    ``dt`` (the sampled-action construction of §2, which converges to the exploratory dynamics
    as dt -> 0). Its density is pi_u(u|x) = pi_a(a|x)/s, so the running objective is
    r(x, u) - lam ln pi_u(u|x). Each path starts at X0 ~ U(-2, 2), and
    J = E int_0^T e^{-rho t} (r - lam ln pi_u) dt by Euler over ``horizon``.

    **Control variate.** The linear-Gaussian fit f (:func:`linear_gaussian_fit`) is simulated
    with the same normals (its action K x + k + sqrt(phi) xi against SAC's s tanh(mu + std xi),
    and the same Brownian increments), and its exact value is known, so
    J_sac = J_f,exact + E[J_sac,MC - J_f,MC]. The difference cancels most of the Monte Carlo
    noise and of the O(dt) bias of the scheme.
    """
    import torch

    if not problem.is_scalar:
        raise ParameterError("problem", "sac_policy_gap is for scalar problems (n = m = 1)")
    env = LQEnv(problem, dt=0.01, action_scale=action_scale)
    fit = linear_gaussian_fit(model, env)
    j_fit = mean_value(problem, fit)
    if not np.isfinite(j_fit):
        raise NotAdmissibleError(
            "policy",
            "the network's linear-Gaussian fit is not admissible, so it cannot serve as the "
            "control variate of the network's Monte Carlo value",
            "admissibility conditions (iv)-(v) of Section 4",
        )
    rng = as_generator(seed)
    p = problem
    A, B, C, D = p.A[0, 0], p.B[0, 0], p.C[0, 0, 0], p.D[0, 0, 0]
    K, k, phi = fit.mean_gain[0, 0], fit.mean_offset[0], fit.covariance[0, 0]
    x = rng.uniform(-2.0, 2.0, paths)
    y = x.copy()
    acc_s, acc_f = np.zeros(paths), np.zeros(paths)
    steps = int(round(horizon / dt))
    half_log_2pi = 0.5 * np.log(2 * np.pi)
    actor = model.policy.actor
    for i in range(steps):
        xi = rng.standard_normal(paths)
        dw = np.sqrt(dt) * rng.standard_normal(paths)
        with torch.no_grad():
            mu, log_std, _ = actor.get_action_dist_params(
                torch.as_tensor(x[:, None], dtype=torch.float32)
            )
        mu, log_std = mu.numpy()[:, 0].astype(float), log_std.numpy()[:, 0].astype(float)
        g = mu + np.exp(log_std) * xi
        a = np.tanh(g)
        # ln pi_a(a) = ln N(g) - ln(1 - tanh(g)^2), the latter = 2 (ln 2 - g - softplus(-2 g))
        log_pa = -0.5 * xi**2 - log_std - half_log_2pi
        log_pa -= 2.0 * (np.log(2.0) - g - np.logaddexp(0.0, -2.0 * g))
        u = action_scale * a
        v = K * y + k + np.sqrt(phi) * xi
        log_pv = -0.5 * xi**2 - 0.5 * np.log(phi) - half_log_2pi
        disc = np.exp(-p.rho * i * dt) * dt
        acc_s += disc * (p.reward(x[:, None], u[:, None]) - p.lam * (log_pa - np.log(action_scale)))
        acc_f += disc * (p.reward(y[:, None], v[:, None]) - p.lam * log_pv)
        x = x + (A * x + B * u) * dt + (C * x + D * u) * dw
        y = y + (A * y + B * v) * dt + (C * y + D * v) * dw
    ends = gap_ends(problem)
    denom = ends.optimal - ends.trivial
    diff = acc_s - acc_f
    j_sac = j_fit + diff.mean()
    return SACPolicyGap(
        gap_left=float((ends.optimal - j_sac) / denom),
        se=float(diff.std(ddof=1) / np.sqrt(paths) / denom),
        gap_left_of_fit=float((ends.optimal - j_fit) / denom),
        fit_mc_error=float((acc_f.mean() - j_fit) / denom),
        fit_mc_se=float(acc_f.std(ddof=1) / np.sqrt(paths) / denom),
        paths=int(paths),
        dt=float(dt),
        horizon=float(horizon),
    )
