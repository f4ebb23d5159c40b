"""The moment equations of a linear policy: the shared core of exact evaluation.

Under the feedback pi(. ; x) = N(K x + k, Sigma) (or the Dirac measure at K x + k) the
exploratory state (eq. (22), and its matrix form) is a linear SDE with drift A_bar x + B k,
A_bar = A + B K, and sigma~ sigma~' = sum_j (C_bar_j x + d_j)(C_bar_j x + d_j)' + D_j Sigma D_j',
with C_bar_j = C_j + D_j K, d_j = D_j k. Its first and second moments mu(t) = E[X_t] and
S(t) = E[X_t X_t'] solve the closed linear ODE (Appendix C, Lemma; the matrix case is the same
computation)

.. math::

    \\dot\\mu = \\bar A\\mu + Bk,\\qquad
    \\dot S = \\bar AS + S\\bar A' + \\sum_j\\big(\\bar C_jS\\bar C_j' + \\bar C_j\\mu d_j'
    + d_j\\mu'\\bar C_j' + d_jd_j' + D_j\\Sigma D_j'\\big) + Bk\\mu' + \\mu k'B',

and the expected running reward E[r~ + lam H] = -(tr(W S) + w1'mu + c0) is linear in (mu, S).
With z = (1, mu, vec S) this reads dz/dt = G z and E[r~ + lam H] = l'z. The settings use it in
three ways (:mod:`.discounted`, :mod:`.finite_horizon`, :mod:`.ergodic`); none of them touches
the Riccati equations of :mod:`exploratory.lq`, which is why the tests use these routes to
check the closed forms.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError
from ..model.policy import DiracPolicy, LinearGaussianPolicy, Policy
from ..model.problem import LQProblem

__all__ = [
    "MomentSystem",
    "linear_parts",
    "moment_system",
    "reward_parts",
    "reward_vector",
    "noise_terms",
    "regularisation",
]


def regularisation(policy: Policy, include_entropy: bool) -> str:
    """What a policy's value measures: ``"entropy-regularised"`` (eq. (23)), ``"classical
    (entropy-free)"`` for a deterministic policy (eq. (44)), or ``"reward only (entropy
    excluded)"``."""
    if isinstance(policy, DiracPolicy) or getattr(policy, "classical", False):
        return "classical (entropy-free)"
    return "entropy-regularised" if include_entropy else "reward only (entropy excluded)"


@dataclass(frozen=True)
class MomentSystem:
    """dz/dt = G z with z = (1, mu, vec S), and the reward vector l (E[reward] = l'z)."""

    G: np.ndarray
    ell: np.ndarray
    n: int

    def z0(self, x: np.ndarray) -> np.ndarray:
        """Initial moment vector(s) for state(s) x of shape (..., n) -> (..., 1 + n + n^2)."""
        x = np.asarray(x, dtype=float)
        outer = np.einsum("...i,...j->...ij", x, x).reshape(x.shape[:-1] + (self.n * self.n,))
        return np.concatenate([np.ones(x.shape[:-1] + (1,)), x, outer], axis=-1)


def linear_parts(
    problem: LQProblem, policy: Policy
) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool]:
    """(K, k, Sigma, entropy): a linear-Gaussian policy's, or a Dirac policy's with Sigma = 0
    and no entropy.

    Raises:
        ParameterError: another policy type, or a gain of the wrong shape.
    """
    if isinstance(policy, LinearGaussianPolicy):
        K, k, Sig, entropy = policy.mean_gain, policy.mean_offset, policy.covariance, True
    elif isinstance(policy, DiracPolicy):
        K, k, Sig, entropy = policy.gain, policy.offset, np.zeros((policy.m, policy.m)), False
    else:
        raise ParameterError(
            "policy",
            "exact evaluation needs a LinearGaussianPolicy or DiracPolicy, got "
            f"{type(policy).__name__}"
            " (use Monte Carlo for other policies)",
        )
    if K.shape != (problem.m, problem.n):
        raise ParameterError(
            "policy", f"mean gain must have shape ({problem.m}, {problem.n}), got {K.shape}"
        )
    return K, k, Sig, entropy


def moment_system(
    problem: LQProblem, policy: Policy, *, include_entropy: bool = True
) -> MomentSystem:
    """The moment ODE matrix G and reward vector l of a linear-Gaussian or Dirac policy."""
    K, k, Sig, has_entropy = linear_parts(problem, policy)
    p = problem
    n = p.n
    eye = np.eye(n)
    Ab = p.A + p.B @ K
    Bk = p.B @ k
    dim = 1 + n + n * n
    G = np.zeros((dim, dim))
    mu, S = slice(1, 1 + n), slice(1 + n, dim)
    G[mu, 0] = Bk
    G[mu, mu] = Ab
    LS = _kron(Ab, eye) + _kron(eye, Ab)
    Tmu = _kron(Bk[:, None], eye) + _kron(eye, Bk[:, None])
    const = np.zeros((n, n))
    for Cj, Dj in zip(p.C, p.D):
        Cb = Cj + Dj @ K
        dj = Dj @ k
        LS += _kron(Cb, Cb)
        Tmu += _kron(Cb, dj[:, None]) + _kron(dj[:, None], Cb)
        const += np.outer(dj, dj) + Dj @ Sig @ Dj.T
    G[S, S] = LS
    G[S, mu] = Tmu
    G[S, 0] = const.reshape(-1)
    return MomentSystem(G=G, ell=reward_vector(problem, policy, include_entropy), n=n)


def _kron(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The Kronecker product of two matrices (numpy's ``kron`` without its generality, which
    costs more than the product itself at these sizes)."""
    (p, q), (r, s) = a.shape, b.shape
    return (a[:, None, :, None] * b[None, :, None, :]).reshape(p * r, q * s)


def reward_parts(
    problem: LQProblem, policy: Policy, include_entropy: bool
) -> tuple[np.ndarray, np.ndarray, float]:
    """(W, w1, c0): E[r~ + lam H] = -(x'Wx + w1'x + c0) under the policy at state x."""
    K, k, Sig, has_entropy = linear_parts(problem, policy)
    p = problem
    W = 0.5 * p.M + p.R @ K + 0.5 * K.T @ p.N @ K
    w1 = p.R @ k + K.T @ p.N @ k + p.P + K.T @ p.Q
    c0 = 0.5 * k @ p.N @ k + 0.5 * np.trace(p.N @ Sig) + p.Q @ k
    if include_entropy and has_entropy:
        _, logdet = np.linalg.slogdet(Sig)
        c0 = c0 - p.lam * 0.5 * (logdet + p.m * np.log(2 * np.pi * np.e))
    return 0.5 * (W + W.T), w1, float(c0)


def reward_vector(problem: LQProblem, policy: Policy, include_entropy: bool = True) -> np.ndarray:
    """l with E[r~ + lam H] = l'z, z = (1, E[X], vec E[XX']) (length 1 + n + n^2)."""
    W, w1, c0 = reward_parts(problem, policy, include_entropy)
    return np.concatenate([[-c0], -w1, -W.reshape(-1)])


def noise_terms(
    p: LQProblem, K: np.ndarray, k: np.ndarray, Sig: np.ndarray, mu: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """sum_j (C_bar_j mu d_j' + d_j mu'C_bar_j' + d_j d_j' + D_j Sig D_j') + Bk mu' + mu k'B'
    (batched over mu of shape (b, n)), and the C_bar_j."""
    Cb = p.C + p.D @ K
    d = np.einsum("jab,b->ja", p.D, k)
    Bk = p.B @ k
    out = np.einsum("a,ib->iab", Bk, mu)
    out = out + out.transpose(0, 2, 1)
    for Cj, dj, Dj in zip(Cb, d, p.D):
        cross = np.einsum("ab,ib,c->iac", Cj, mu, dj)
        out += cross + cross.transpose(0, 2, 1) + np.outer(dj, dj) + Dj @ Sig @ Dj.T
    return out, Cb
