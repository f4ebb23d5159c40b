"""The information limit: how well any learner can do from a run's own transitions, in every
setting (``docs/learning.md``, "The information limit").

**The fact.** The state moves by the Euler step of the environment,

    x' = x + (A x + B u) dt + sigma(x, u) xi,   sigma(x, u) = [C_1 x + D_1 u, ..., C_d x + D_d u],

with xi ~ N(0, dt I_d). Move the drift along the noise: (A, B) -> (A + sum_j a_j C_j,
B + sum_j a_j D_j) for a in R^d. The drift changes by sigma(x, u) a, so each transition's
log-likelihood changes by a' xi - |a|^2 dt / 2, whatever the state and the action were, with
xi = sigma^+ (x' - x - b dt) the transition's Brownian increment (sigma of full column rank).
Over transitions of total time T (environment steps times dt, over every copy and episode) the
log-likelihood in a is a' S - |a|^2 T / 2, with S the sum of the increments: the Fisher
information about a is T I_d for every behaviour policy, adaptive or not, and S ~ N(0, T I_d)
exactly. The data say nothing about a that a Gaussian observation of a with covariance I / T
does not say. The same holds over the episodes of a finite horizon and in the ergodic setting:
the argument is about transitions, not about the objective.

**The efficient plug-in** knows every coefficient but a and estimates a efficiently: its
estimate is a + Z / sqrt(T) with Z = S / sqrt(T) ~ N(0, I_d), the run's *own noise*, and it
plays the optimum of the estimated problem. Its worst gap (:func:`~exploratory.learn.scoring.
worst_gap`) on the true problem is a function g(Z); its expected share within a tolerance is the
N(0, I_d) mass of {g <= tol}. That share is what a learner that uses the data efficiently can
expect to reach; a learner may beat it by a rule that is robust to the estimate's error (a Bayes
rule), which the share does not bound. Where the estimated problem has no optimum, the plug-in
counts as a failure.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.stats import norm, qmc

from ..errors import ExploratoryError
from ..lq import solve
from ..model.policy import LinearGaussianPolicy, TimeVaryingPolicy
from ..model.problem import LQProblem
from .collect import collect, start
from .env import LQVectorEnv
from .scoring import Scorer, worst_gap
from .transitions import Transitions

__all__ = [
    "shifted",
    "brownian_increments",
    "run_noise",
    "replay_noise",
    "log_likelihood_shift",
    "PlugIn",
    "success_mass",
]


def shifted(problem: LQProblem, a: Any) -> LQProblem:
    """``problem`` with (A, B) moved by sum_j a_j (C_j, D_j): the directions no behaviour
    policy identifies faster than 1/sqrt(T) (module docstring). ``a`` has d entries."""
    a = np.atleast_1d(np.asarray(a, dtype=float))
    A = problem.A + np.einsum("j,jab->ab", a, problem.C)
    B = problem.B + np.einsum("j,jab->ab", a, problem.D)
    if problem.is_scalar:
        return problem.replace(A=float(A[0, 0]), B=float(B[0, 0]))
    return problem.replace(A=A, B=B)


def brownian_increments(
    problem: LQProblem, x: np.ndarray, u: np.ndarray, xn: np.ndarray, dt: float
) -> np.ndarray:
    """The Brownian increments xi (k, d) of Euler transitions (x, u) -> xn of ``problem``:
    sigma^+ (xn - x - (A x + B u) dt), exact where sigma(x, u) has full column rank."""
    x, u, xn = (np.atleast_2d(np.asarray(v, dtype=float)) for v in (x, u, xn))
    res = xn - x - problem.drift(x, u) * dt  # (k, n)
    sig = problem.diffusion(x, u)  # (k, n, d)
    return _solve_columns(sig, res)


def _solve_columns(sig: np.ndarray, res: np.ndarray) -> np.ndarray:
    """Least squares sig[k] xi[k] = res[k] for every k (the normal equations, d <= 3)."""
    gram = np.einsum("kni,knj->kij", sig, sig)
    rhs = np.einsum("kni,kn->ki", sig, res)
    return np.linalg.solve(gram, rhs[..., None])[..., 0]


def run_noise(
    problem: LQProblem, x: np.ndarray, u: np.ndarray, xn: np.ndarray, dt: float
) -> np.ndarray:
    """A run's own noise Z = sum of its Brownian increments / sqrt(T), T = k dt (d,): the
    efficient estimate of the shift is Z / sqrt(T) (module docstring)."""
    xi = brownian_increments(problem, x, u, xn, dt)
    return xi.sum(axis=0) / np.sqrt(xi.shape[0] * dt)


def replay_noise(
    problem: LQProblem, seed: int, steps: int, *, copies: int = 10, dt: float = 0.01
) -> tuple[np.ndarray, int]:
    """The run noise Z (d,) of a learner run of ``steps`` environment steps on the stream
    ``seed`` (the learners seed the environment through :func:`~.collect.start`), and the
    number of steps that escaped the observation box. The environment draws its noise in the
    same order whatever the actions, so a replay with the optimum's mean feedback (at t = 0 on
    a finite horizon) sees the learner's noise, up to the steps after an escape, whose resets
    shift the stream."""
    env = LQVectorEnv(copies, problem, dt=dt)
    star = solve(problem).policy
    star = star.at(0.0) if isinstance(star, TimeVaryingPolicy) else star
    obs, n = env.single_observation_space.shape[0], problem.n
    gain = np.zeros((problem.m, obs))
    gain[:, :n] = np.atleast_2d(star.mean_gain)
    pol = LinearGaussianPolicy(gain, np.atleast_1d(star.mean_offset), 1e-6 * np.eye(problem.m))
    ro, data = start(env, seed), Transitions.empty(obs, problem.m)
    escaped = collect(ro, pol, steps, data).escaped
    return run_noise(problem, data.x[:, :n], data.u, data.xn[:, :n], dt), escaped


def log_likelihood_shift(
    problem: LQProblem, a: Any, x: np.ndarray, u: np.ndarray, xn: np.ndarray, dt: float
) -> float:
    """The Euler log-likelihood of the transitions under ``shifted(problem, a)`` minus that
    under ``problem``, from the Gaussian transition densities themselves (n = d, so that they
    have one): the module docstring's a' S - |a|^2 T / 2, computed independently of it."""
    x, u, xn = (np.atleast_2d(np.asarray(v, dtype=float)) for v in (x, u, xn))
    q = shifted(problem, a)
    sig = problem.diffusion(x, u)
    cov = np.einsum("kni,kmi->knm", sig, sig) * dt

    def loglik(p: LQProblem) -> float:
        r = xn - x - p.drift(x, u) * dt
        return float(-0.5 * np.einsum("kn,kn->", r, np.linalg.solve(cov, r[..., None])[..., 0]))

    return loglik(q) - loglik(problem)


def success_mass(z: np.ndarray, g: np.ndarray, tol: float, centre: float = 0.0) -> float:
    """The N(centre, 1) mass of {z : g(z) <= tol}, g linear between the grid points ``z`` (the
    crossings interpolated, so that the mass is continuous in g); inf or nan counts as a
    failure."""
    h = np.where(np.isfinite(g), g - tol, 1.0)
    mass = 0.0
    for i in range(len(z) - 1):
        lo, hi, hl, hh = z[i], z[i + 1], h[i], h[i + 1]
        if hl <= 0 and hh <= 0:
            a, b = lo, hi
        elif hl <= 0 < hh:
            a, b = lo, lo + (hi - lo) * hl / (hl - hh)
        elif hh <= 0 < hl:
            a, b = hi - (hi - lo) * hh / (hh - hl), hi
        else:
            continue
        mass += norm.cdf(b - centre) - norm.cdf(a - centre)
    return float(mass)


@dataclass
class PlugIn:
    """The efficient plug-in on one problem with T time units of data (module docstring).

    Args:
        problem: the true problem (any setting).
        T: the data's total time, environment steps times dt.
    """

    problem: LQProblem
    T: float

    def __post_init__(self) -> None:
        self.scorer = Scorer(self.problem)

    @property
    def d(self) -> int:
        """The number of unidentified directions (Brownian motions)."""
        return self.problem.d

    def gap(self, z: Any) -> float:
        """The plug-in's worst gap on the true problem at the run noise ``z`` (d,); inf where
        the estimated problem has no optimum or its optimum is not admissible on the true one."""
        q = shifted(self.problem, np.asarray(z, dtype=float) / np.sqrt(self.T))
        try:
            policy = solve(q).policy
        except ExploratoryError:
            return np.inf
        return worst_gap(self.scorer(policy))

    def share(self, tolerances: tuple[float, ...], points: int = 201, seed: int = 0) -> dict:
        """The expected share of runs within each tolerance: for d = 1, the N(0, 1) mass of
        {g <= tol} with g on ``points`` nodes of [-5, 5] (:func:`success_mass`); for d > 1,
        the mean over 1024 scrambled Sobol points mapped to N(0, I_d) (``seed`` scrambles)."""
        if self.d == 1:
            z = np.linspace(-5.0, 5.0, points)
            g = np.array([self.gap([v]) for v in z])
            return {tol: success_mass(z, g, tol) for tol in tolerances}
        u = qmc.Sobol(self.d, scramble=True, seed=seed).random(1024)
        g = np.array([self.gap(z) for z in norm.ppf(u)])
        return {tol: float(np.mean(g <= tol)) for tol in tolerances}
