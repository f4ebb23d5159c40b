"""The discounted stochastic algebraic Riccati equation with state- and control-dependent noise.

For the matrix LQ problem (the multi-dimensional Theorem 4, see ``docs/theory.md``) the value
function is v(x) = 1/2 x'K2 x + k1'x + k0, and K2 solves

.. math::

    \\rho K_2 = A'K_2 + K_2A + \\sum_j C_j'K_2C_j - M + S'\\mathcal N^{-1}S,\\qquad
    S = B'K_2 + \\sum_j D_j'K_2C_j - R',\\quad \\mathcal N = N - \\sum_j D_j'K_2D_j \\succ 0,

with the optimal mean gain K = N_eff^{-1} S. The same K2 solves the classical problem (§5.1).
Neither SciPy (``solve_continuous_are``: no noise, no discount) nor python-control (``care``)
covers it.

Method: Newton-Kleinman policy iteration. For a gain K the quadratic coefficient P_K of the
policy's value solves the generalised Lyapunov equation

.. math::

    (\\bar A - \\tfrac{\\rho}{2}I)'P + P(\\bar A - \\tfrac{\\rho}{2}I)
    + \\sum_j \\bar C_j'P\\bar C_j
    = M + RK + K'R' + K'NK,\\qquad \\bar A = A + BK,\\ \\bar C_j = C_j + D_jK,

solved exactly by vectorisation; the gain is then improved to N_eff(P)^{-1} S(P). Each step is a
Newton step on the Riccati residual, so convergence is quadratic near the solution. The
iteration needs a first gain that is *mean-square stabilising at rate rho* (the spectral
abscissa of X -> (A_bar - rho/2)X + X(A_bar - rho/2)' + sum_j C_bar_j X C_bar_j' is negative).
Without one from the caller, the solver starts from the noise-free discounted LQR gain
(``scipy.linalg.solve_continuous_are``) and continues in the noise scale s in [0, 1]
(C_j, D_j -> s C_j, s D_j), halving the step when a gain stops stabilising.

Supported weights: N > 0 and M - R N^{-1} R' >= 0 (the standard definite case, where policy
iteration converges monotonically). Indefinite weights are attempted, and the answer is kept
only if it passes the final checks (Riccati residual, N_eff > 0, mean-square stability);
otherwise :class:`~exploratory.errors.NotSolvableError` says so.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from .errors import NotSolvableError, ParameterError

__all__ = ["RiccatiSolution", "solve_stochastic_are", "ms_growth_rate", "riccati_residual"]

_REF = "multi-dimensional Theorem 4 (docs/theory.md)"


@dataclass(frozen=True)
class RiccatiSolution:
    """The stabilising solution of the discounted stochastic Riccati equation.

    Attributes:
        K2: the value Hessian (n, n), symmetric.
        gain: the optimal mean gain K = N_eff^{-1} S, shape (m, n).
        N_eff: N - sum_j D_j' K2 D_j, positive definite (m, m).
        residual: max-abs Riccati residual divided by max(1, max |K2|).
        closed_loop_rate: the mean-square growth rate of the closed loop minus rho (< 0).
        iterations: Newton-Kleinman steps taken (over all continuation stages).
        history: the relative residual after each step.
    """

    K2: np.ndarray
    gain: np.ndarray
    N_eff: np.ndarray
    residual: float
    closed_loop_rate: float
    iterations: int
    history: tuple[float, ...]


def ms_growth_rate(A_bar: np.ndarray, C_bar: np.ndarray) -> float:
    """Spectral abscissa of X -> A_bar X + X A_bar' + sum_j C_bar_j X C_bar_j'.

    The second moments E[XX'] of dx = A_bar x dt + sum_j C_bar_j x dW_j grow like e^{rate t}.
    """
    n = A_bar.shape[0]
    eye = np.eye(n)
    L = np.kron(A_bar, eye) + np.kron(eye, A_bar)
    for Cj in C_bar:
        L = L + np.kron(Cj, Cj)
    return float(np.max(np.linalg.eigvals(L).real))


def _parts(K2, A, B, C, D, M, R, N):
    S = B.T @ K2 + np.einsum("jai,ab,jbc->ic", D, K2, C) - R.T
    N_eff = N - np.einsum("jai,ab,jbc->ic", D, K2, D)
    return S, N_eff


def riccati_residual(
    K2: np.ndarray,
    A: np.ndarray,
    B: np.ndarray,
    C: np.ndarray,
    D: np.ndarray,
    M: np.ndarray,
    R: np.ndarray,
    N: np.ndarray,
    rho: float,
) -> np.ndarray:
    """rho K2 - (A'K2 + K2A + sum C'K2C - M + S'N_eff^{-1}S), the Riccati residual matrix."""
    S, N_eff = _parts(K2, A, B, C, D, M, R, N)
    rhs = A.T @ K2 + K2 @ A + np.einsum("jai,ab,jbc->ic", C, K2, C) - M
    rhs = rhs + S.T @ np.linalg.solve(N_eff, S)
    return rho * K2 - rhs


def _evaluate_gain(K, A, B, C, D, M, R, N, rho) -> np.ndarray:
    """Quadratic coefficient of the value of the feedback gain K (generalised Lyapunov)."""
    n = A.shape[0]
    eye = np.eye(n)
    Ah = (A + B @ K - 0.5 * rho * eye).T
    L = np.kron(Ah, eye) + np.kron(eye, Ah)
    for Cj, Dj in zip(C, D):
        Cb = (Cj + Dj @ K).T
        L = L + np.kron(Cb, Cb)
    W = M + R @ K + K.T @ R.T + K.T @ N @ K
    P = np.linalg.solve(L, W.reshape(-1)).reshape(n, n)
    return 0.5 * (P + P.T)


def _rate(K, A, B, C, D, rho) -> float:
    return ms_growth_rate(A + B @ K, C + D @ K) - rho


def _kleinman(K, A, B, C, D, M, R, N, rho, tol, max_iter, history):
    scale_ref = 1.0
    K2 = None
    for _ in range(max_iter):
        K2 = _evaluate_gain(K, A, B, C, D, M, R, N, rho)
        S, N_eff = _parts(K2, A, B, C, D, M, R, N)
        try:
            np.linalg.cholesky(N_eff)
        except np.linalg.LinAlgError:
            return K2, K, False
        K = np.linalg.solve(N_eff, S)
        scale_ref = max(1.0, float(np.max(np.abs(K2))))
        res = float(np.max(np.abs(riccati_residual(K2, A, B, C, D, M, R, N, rho)))) / scale_ref
        history.append(res)
        if res < tol:
            return K2, K, True
        if _rate(K, A, B, C, D, rho) >= 0:
            return K2, K, False
    return K2, K, False


def solve_stochastic_are(
    A: np.ndarray,
    B: np.ndarray,
    C: np.ndarray,
    D: np.ndarray,
    M: np.ndarray,
    R: np.ndarray,
    N: np.ndarray,
    rho: float,
    *,
    initial_gain: np.ndarray | None = None,
    tol: float = 1e-13,
    max_iter: int = 60,
) -> RiccatiSolution:
    """Solve the discounted stochastic ARE for the stabilising K2 (see the module docstring).

    Args:
        A, B, C, D, M, R, N: the coefficients, with C (d, n, n) and D (d, n, m).
        rho: the discount rate.
        initial_gain: optional (m, n) gain, mean-square stabilising at rate rho.
        tol: target relative Riccati residual.
        max_iter: Newton-Kleinman steps per continuation stage.

    Raises:
        ParameterError: a wrongly shaped or non-finite ``initial_gain``.
        NotSolvableError: if no stabilising solution with N_eff > 0 was found, or
            ``initial_gain`` is not stabilising.
    """
    n, m = B.shape
    history: list[float] = []
    if initial_gain is not None:
        K0 = np.asarray(initial_gain, dtype=float)
        if K0.shape != (m, n) or not np.all(np.isfinite(K0)):
            raise ParameterError(
                "initial_gain", f"must be a finite ({m}, {n}) matrix, got shape {K0.shape}", _REF
            )
        if _rate(K0, A, B, C, D, rho) >= 0:
            raise NotSolvableError(
                "initial_gain", "is not mean-square stabilising at rate rho", _REF
            )
        K2, K, ok = _kleinman(K0, A, B, C, D, M, R, N, rho, tol, max_iter, history)
    else:
        K2, K, ok = _continuation(A, B, C, D, M, R, N, rho, tol, max_iter, history)
    if not ok:
        raise NotSolvableError(
            "Riccati equation",
            "no solution K2 with N - sum_j D_j'K2 D_j > 0 and a mean-square stable closed loop at "
            "rate rho was found (the solver supports N > 0 and M - R N^-1 R' >= 0; for indefinite "
            "weights pass a stabilising initial_gain)",
            _REF,
        )
    S, N_eff = _parts(K2, A, B, C, D, M, R, N)
    K = np.linalg.solve(N_eff, S)
    res = float(np.max(np.abs(riccati_residual(K2, A, B, C, D, M, R, N, rho))))
    return RiccatiSolution(
        K2=K2,
        gain=K,
        N_eff=N_eff,
        residual=res / max(1.0, float(np.max(np.abs(K2)))),
        closed_loop_rate=_rate(K, A, B, C, D, rho),
        iterations=len(history),
        history=tuple(history),
    )


def _continuation(A, B, C, D, M, R, N, rho, tol, max_iter, history):
    """Homotopy in the noise scale s from 0 (discounted LQR) to 1."""
    n, m = B.shape
    K = np.zeros((m, n))
    if _rate(K, A, B, C, D, rho) < 0:
        K2, K, ok = _kleinman(K, A, B, C, D, M, R, N, rho, tol, max_iter, history)
        if ok:
            return K2, K, ok
    try:
        X = sla.solve_continuous_are(A - 0.5 * rho * np.eye(n), B, M, N, s=R)
        K = -np.linalg.solve(N, B.T @ X + R.T)
    except (np.linalg.LinAlgError, ValueError):
        return None, None, False
    s, step = 0.0, 1.0
    K2 = None
    while s < 1.0:
        s_new = min(1.0, s + step)
        Cs, Ds = s_new * C, s_new * D
        if _rate(K, A, B, Cs, Ds, rho) < 0:
            K2_try, K_try, ok = _kleinman(K, A, B, Cs, Ds, M, R, N, rho, tol, max_iter, history)
            if ok:
                s, K2, K = s_new, K2_try, K_try
                step = min(1.0, 2 * step)
                continue
        step *= 0.5
        if step < 1e-4:
            return K2, K, False
    return K2, K, K2 is not None
