"""Exact evaluation of linear policies on a finite horizon: the moment ODEs integrated forwards.

Under pi(t, x) = N(K(t)x + k(t), Sigma(t)) the moments of the exploratory state solve the
moment ODE of :mod:`.moments` with the coefficients at time t, and

    J(x) = int_0^T e^{-rho t} E[r~ + lam H] dt - e^{-rho T}(tr(G S_T)/2 + H'mu_T),

integrated forwards with the moments from X_0 = x (DOP853, relative tolerance 1e-11, piece by
piece between the policy's grid times, where a linearly interpolated policy has kinks). The
moment ODE is linear in the initial moments, so a random X_0 needs only its first two.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.integrate import solve_ivp

from ..errors import ParameterError
from ..model.arrays import plain, states
from ..model.policy import Policy, TimeVaryingPolicy
from ..model.problem import LQProblem
from ..model.setting import FiniteHorizon, require_setting
from .moments import MomentSystem, linear_parts, moment_system, regularisation

__all__ = ["FiniteHorizonEvaluation", "evaluate_finite_horizon"]


@dataclass(frozen=True)
class FiniteHorizonEvaluation:
    """The exact finite-horizon value J(x) of a (time-dependent) linear policy.

    Attributes:
        problem: the problem (the finite-horizon setting).
        regularisation: ``"entropy-regularised"``, ``"classical (entropy-free)"`` (a
            classical policy), or ``"reward only (entropy excluded)"``.
        admissible: always True (every linear policy has a finite value on [0, T]).
        growth_rate: None (the setting needs no stability).
    """

    problem: LQProblem
    regularisation: str
    policy: TimeVaryingPolicy
    include_entropy: bool
    admissible: bool = True
    growth_rate: float | None = None

    @property
    def objective(self) -> str:
        """Deprecated name of :attr:`regularisation`."""
        return self.regularisation

    def _run(self, xs: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self._run_moments(xs, np.einsum("ia,ib->iab", xs, xs))

    def _run_moments(self, mu0: np.ndarray, S0: np.ndarray):
        """(E X_T, E X_T X_T', the discounted running reward) from initial moments (b, n),
        (b, n, n): the moment ODE is linear in them, so a random X_0 needs only its moments.

        With z = (1, mu, vec S) per initial state, dz/dt = G(t) z and the running reward is
        int e^{-rho t} l(t)'z dt (:func:`.moments.moment_system`). Between two grid times of
        a linearly interpolated policy, G and the entropy-free part of l are quadratic in the
        interpolation weight s, so three evaluations give them exactly, and
        log det Sigma(s) = log det Sigma_0 + sum_i log(1 + s e_i) with e_i the eigenvalues of
        L^{-1}(Sigma_1 - Sigma_0)L^{-T}, L L' = Sigma_0."""
        p, pol = self.problem, self.policy
        b, n = mu0.shape
        dim = 1 + n + n * n
        z = np.concatenate([np.ones((1, b)), mu0.T, S0.reshape(b, n * n).T])
        y = np.concatenate([z.ravel(), np.zeros(b)])
        T = p.setting.T
        if pol.smooth:
            pieces = [((0.0, T), self._pointwise)]
        else:
            grid = np.append(pol.t[pol.t < T * (1 - 1e-12)], T)
            ends = [self._entropy_free(t) for t in grid]  # each grid time ends two pieces
            pieces = [
                ((t0, t1), self._quadratic(t0, t1, e0, e1))
                for t0, t1, e0, e1 in zip(grid, grid[1:], ends, ends[1:])
            ]
        for (t0, t1), coeffs in pieces:

            def rhs(t: float, y: np.ndarray, coeffs=coeffs) -> np.ndarray:
                G, ell = coeffs(t)
                zt = y[: dim * b].reshape(dim, b)
                return np.concatenate([(G @ zt).ravel(), math.exp(-p.rho * t) * (ell @ zt)])

            sol = solve_ivp(rhs, (t0, t1), y, method="DOP853", rtol=1e-11, atol=1e-13)
            y = sol.y[:, -1]
        z = y[: dim * b].reshape(dim, b)
        return z[1 : 1 + n].T, z[1 + n :].T.reshape(b, n, n), y[dim * b :]

    def _pointwise(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(G(t), l(t)) of the feedback in force at time t."""
        ms = moment_system(self.problem, self.policy.at(t), include_entropy=self.include_entropy)
        return ms.G, ms.ell

    def _entropy_free(self, t: float) -> MomentSystem:
        return moment_system(self.problem, self.policy.at(t), include_entropy=False)

    def _quadratic(self, t0: float, t1: float, e0: MomentSystem, e1: MomentSystem):
        """(G(t), l(t)) on [t0, t1], where the policy is linear in t (see :meth:`_run_moments`);
        ``e0``, ``e1``: the entropy-free moment systems at t0 and t1."""
        p, pol = self.problem, self.policy
        ends = (e0, self._entropy_free(0.5 * (t0 + t1)), e1)
        G0, Gm, G1 = (e.G for e in ends)
        l0, lm, l1 = (e.ell for e in ends)
        G_1, G_2 = 4 * Gm - 3 * G0 - G1, 2 * (G0 + G1) - 4 * Gm
        l_1, l_2 = 4 * lm - 3 * l0 - l1, 2 * (l0 + l1) - 4 * lm
        entropy = self.include_entropy and not pol.classical
        if entropy:
            S0, S1 = pol.parts(t0)[2], pol.parts(t1)[2]
            L = np.linalg.cholesky(S0)
            Li = np.linalg.inv(L)
            e = np.linalg.eigvalsh(Li @ (S1 - S0) @ Li.T)
            base = np.linalg.slogdet(S0)[1] + p.m * math.log(2 * math.pi * math.e)
        h = t1 - t0

        def coeffs(t: float) -> tuple[np.ndarray, np.ndarray]:
            s = (t - t0) / h
            ell = l0 + s * (l_1 + s * l_2)
            if entropy:
                ell = ell.copy()
                ell[0] += 0.5 * p.lam * (base + float(np.sum(np.log1p(s * e))))
            return G0 + s * (G_1 + s * G_2), ell

        return coeffs

    def value(self, x: Any) -> Any:
        """J(x) = E[int_0^T e^{-rho t}(r + lam H) dt + e^{-rho T} h(X_T)] from X_0 = x."""
        xs, shape = _states(self.problem, x)
        mu, S, running = self._run(xs)
        p = self.problem
        G, H = p.setting.G, p.setting.H
        terminal = -(0.5 * np.einsum("ab,iab->i", G, S) + mu @ H)
        return plain((running + math.exp(-p.rho * p.setting.T) * terminal).reshape(shape))

    def mean_value(self, mean: Any, second: Any) -> float:
        """E J(X_0) for a random X_0 with E X_0 = ``mean`` (n,) and E X_0X_0' = ``second``
        (n, n) (floats for a scalar problem): J is linear in the initial moments."""
        n = self.problem.n
        mu0 = np.asarray(mean, float).reshape(1, n)
        S0 = np.asarray(second, float).reshape(1, n, n)
        mu, S, running = self._run_moments(mu0, S0)
        p = self.problem
        G, H = p.setting.G, p.setting.H
        terminal = -(0.5 * np.einsum("ab,iab->i", G, S) + mu @ H)
        return float(running[0] + math.exp(-p.rho * p.setting.T) * terminal[0])

    def moments(self, x: Any) -> tuple[Any, Any]:
        """(E[X_T], E[X_T X_T']) from X_0 = x (floats for a scalar problem)."""
        xs, _ = _states(self.problem, np.asarray(x, float))
        mu, S, _ = self._run(xs[:1])
        if self.problem.is_scalar:
            return float(mu[0, 0]), float(S[0, 0, 0])
        return mu[0], S[0]


def _states(p: LQProblem, x: Any) -> tuple[np.ndarray, tuple[int, ...]]:
    xs = states(x, p.n, p.is_scalar)
    return xs.reshape(-1, p.n), xs.shape[:-1]


def _as_time_varying(p: LQProblem, policy: Policy | TimeVaryingPolicy) -> TimeVaryingPolicy:
    if isinstance(policy, TimeVaryingPolicy):
        T = p.setting.T
        if policy.horizon < T * (1 - 1e-12):
            raise ParameterError(
                "policy", f"is defined on [0, {policy.horizon:g}], shorter than T = {T:g}"
            )
        if (policy.m, policy.n) != (p.m, p.n):
            raise ParameterError("policy", f"is for n={policy.n}, m={policy.m}")
        return policy
    K, k, Sig, _ = linear_parts(p, policy)
    t = [0.0, p.setting.T]
    return TimeVaryingPolicy(t, np.array([K, K]), np.array([k, k]), np.array([Sig, Sig]))


def evaluate_finite_horizon(
    problem: LQProblem, policy: Policy | TimeVaryingPolicy, *, include_entropy: bool = True
) -> FiniteHorizonEvaluation:
    """Exact finite-horizon evaluation of a linear policy, by the moment ODEs.

    Args:
        problem: a finite-horizon problem.
        policy: a :class:`TimeVaryingPolicy` on [0, T], or a time-invariant
            :class:`LinearGaussianPolicy` / :class:`DiracPolicy`.
        include_entropy: False gives the reward-only part of a Gaussian policy's value.
    """
    require_setting(problem, FiniteHorizon, "evaluate_finite_horizon")
    pol = _as_time_varying(problem, policy)
    return FiniteHorizonEvaluation(
        problem, regularisation(pol, include_entropy), pol, include_entropy
    )
