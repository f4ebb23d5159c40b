"""What the transitions say about the dynamics: weighted regressions of the drift and the noise.

The environment is the Euler chain dX = b(x, u) dt + sigma(x, u) sqrt(dt) z of a problem whose
drift is linear and whose noise covariance sigma sigma' is quadratic in z = (x, u). The agent
does not know the coefficients, but it sees (x, u, dX). Two regressions recover what the
learners need from those transitions:

* **the drift**, dX/dt on (1, x, u). Given (x, u), dX/dt has covariance S(x, u)/dt with
  S = sigma sigma', so the efficient estimator is generalised least squares with the weights
  S(x, u)^{-1} (for n = 1, weights 1/sigma^2). With multiplicative noise (C, D != 0) S grows
  like |z|^2, and ordinary least squares lets the few largest states decide the fit;
* **the noise**, e e'/dt on the quadratic monomials of z, with e = dX - b_hat dt the drift
  residual. On the Euler chain E[e e' | x, u] = S dt for any dt (up to the drift fit's error);
  the raw dX dX' would add b b' dt^2. For Gaussian e, Var(e_a e_b / dt) = S_aa S_bb + S_ab^2,
  which gives each output its weights.

The two are solved alternately (iteratively reweighted least squares), four times, from a first
pass that assumes S proportional to 1 + |z|^2. The fitted S is projected onto the positive
semi-definite forms (:func:`_psd_forms`: for n > 1, a positive semi-definite tensor with the
fitted forms, not the symmetric one made positive), truncated for n > 1 to the lowest rank
the residuals allow (:func:`_lowest_rank`: a noise of d Brownian motions has rank d, and
exact null directions, in which the increments carry no noise), and floored at ``floor``
times the residuals' median level, so that the
points where the noise vanishes (C x + D u = 0) cannot take over the fits; and a reweighting
step whose S no longer matches the residuals as a whole (:func:`_calibrated`) is discarded for
the last one that did: where the noise nearly vanishes (D near 0), an unguarded reweighting can
run to a noise many times too large, and so to a growth rate far from the truth.

**The growth rate.** With the drift (A, B) and the x-quadratic part of S under u = K x + k, the
second moments of the state under a linear-Gaussian policy grow at the spectral abscissa of
X -> A_bar X + X A_bar' + sum_j C_bar_j X C_bar_j' (A_bar = A + B K), the rate that
admissibility ((iv)-(v) of the seed's §4) needs below rho. :meth:`DynamicsFit.growth` is that
rate for the fitted dynamics, and :meth:`DynamicsFit.growth_se` its standard error from the
drift's (the noise fit is far more precise: it uses the squared increments, whose relative
error is O(sqrt(dt)) of the drift's).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import NotAdmissibleError
from ..model.policy import LinearGaussianPolicy
from .transitions import Transitions, quadratic_monomials

__all__ = ["DynamicsFit", "fit_dynamics"]

_ADMISSIBILITY = "admissibility conditions (iv)-(v) of Section 4"


@dataclass(frozen=True)
class DynamicsFit:
    """The fitted drift and noise of the transitions (module docstring).

    Attributes:
        A, B: the drift's state and control coefficients, (n, n) and (n, m).
        drift_cov: the covariance of the drift coefficients vec(A, B), row-major by state,
            from the generalised least squares.
        W: the noise model: S_ab(z) = w'W[a, :, b, :]w with w = (1, z), shape
            (n, 1 + n + m, n, 1 + n + m), positive semi-definite as an n(1 + n + m) square.
        drift: the fitted drift b_hat(x, u) at each transition, (k, n).
        residual: e = dX - b_hat dt at each transition, (k, n).
        noise: the fitted S(x, u) at each transition (floored as in the weights), (k, n, n).
    """

    A: np.ndarray
    B: np.ndarray
    drift_cov: np.ndarray
    W: np.ndarray
    drift: np.ndarray
    residual: np.ndarray
    noise: np.ndarray

    @property
    def Q(self) -> np.ndarray:
        """The quadratic part of S: S_ab(z) = z'Q_ab z + lower order, shape (n, n, k, k)."""
        return self.W[:, 1:, :, 1:].transpose(0, 2, 1, 3)

    def noise_under(self, pol: LinearGaussianPolicy, x: np.ndarray) -> np.ndarray:
        """E[S(x, u)] over u ~ pol(. | x) at each state of x (k, n): (k, n, n)."""
        mu = x @ pol.mean_gain.T + pol.mean_offset
        w = np.concatenate([np.ones((len(x), 1)), x, mu], axis=1)
        m = pol.m
        cov = np.zeros((self.W.shape[1],) * 2)
        cov[-m:, -m:] = pol.covariance
        mean_part = _quadratic_form(w, self.W)
        return mean_part + np.einsum("il,aibl->ab", cov, self.W)[None]

    def growth(
        self,
        pol: LinearGaussianPolicy,
        A: np.ndarray | None = None,
        B: np.ndarray | None = None,
    ) -> float:
        """The second-moment growth rate of ``pol`` under the fitted dynamics (or under the
        drift (A, B) with the fitted noise)."""
        A = self.A if A is None else A
        B = self.B if B is None else B
        n = A.shape[0]
        T = np.concatenate([np.eye(n), pol.mean_gain], axis=0)  # z = T x + (offset, noise)
        Ab = A + B @ pol.mean_gain
        L = np.kron(Ab, np.eye(n)) + np.kron(np.eye(n), Ab)
        TQT = np.einsum("ki,abkl,lj->abij", T, self.Q, T)  # the x-quadratic part of S
        L = L + TQT.reshape(n * n, n * n)
        return float(np.max(np.linalg.eigvals(L).real))

    def growth_se(self, pol: LinearGaussianPolicy) -> float:
        """The standard error of :meth:`growth` from the drift's covariance (delta method)."""
        n, m = self.B.shape
        theta = np.concatenate([self.A, self.B], axis=1)
        g0 = self.growth(pol)
        grad = np.zeros(theta.size)
        h = 1e-6 * max(1.0, float(np.max(np.abs(theta))))
        for i in range(theta.size):
            t = theta.copy().reshape(-1)
            t[i] += h
            t = t.reshape(n, n + m)
            grad[i] = (self.growth(pol, t[:, :n], t[:, n:]) - g0) / h
        return float(np.sqrt(max(grad @ self.drift_cov @ grad, 0.0)))

    def require_admissible(self, pol: LinearGaussianPolicy, rho: float, why: str) -> None:
        """Raise :class:`~exploratory.errors.NotAdmissibleError` if ``pol``'s estimated growth
        rate is at least ``rho`` (its value is then -inf); ``why`` starts the message."""
        g = self.growth(pol)
        if g >= rho:
            raise NotAdmissibleError(
                "policy",
                f"{why}: the second-moment growth rate of mean gain {pol.mean_gain.ravel()}, "
                f"estimated from the data, is {g:.3g} +- {self.growth_se(pol):.2g} >= rho = "
                f"{rho:g}, so its value is -inf",
                _ADMISSIBILITY,
            )


def _drift_gls(F: np.ndarray, y: np.ndarray, W: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Generalised least squares of y (k, n) on F (k, p) with per-row weight matrices
    W (k, n, n), the inverse covariances of the rows of y: the coefficients (n, p) and the
    covariance of their row-major vec."""
    k, p = F.shape
    n = y.shape[1]
    FF = (F[:, :, None] * F[:, None, :]).reshape(k, p * p)
    normal = (FF.T @ W.reshape(k, n * n)).reshape(p, p, n, n).transpose(2, 0, 3, 1)
    normal = normal.reshape(n * p, n * p)
    Wy = np.einsum("kab,kb->ka", W, y)
    rhs = (Wy.T @ F).reshape(n * p)
    # A ridge relative to each coefficient's own information: one relative to the largest
    # would bias the weakly identified directions when a few nearly noise-free transitions
    # (sigma(x, u) ~ 0) carry most of the weight, as with the true noise of multiplicative
    # models.
    d = np.diag(normal)
    cov = np.linalg.inv(normal + np.diag(1e-12 * d + 1e-300))
    return (cov @ rhs).reshape(n, p), cov


def _to_tensor(coef: np.ndarray, kz: int) -> np.ndarray:
    """Monomial coefficients (p2, n, n) -> the symmetric tensor W (n, 1 + kz, n, 1 + kz) with
    S_ab(z) = w'W[a, :, b, :]w, w = (1, z)."""
    n = coef.shape[1]
    W = np.zeros((n, 1 + kz, n, 1 + kz))
    W[:, 0, :, 0] = coef[0]
    for i in range(kz):
        W[:, 0, :, 1 + i] = W[:, 1 + i, :, 0] = 0.5 * coef[1 + i]
    for r, (i, j) in enumerate(zip(*np.triu_indices(kz))):
        c = coef[1 + kz + r] if i == j else 0.5 * coef[1 + kz + r]
        W[:, 1 + i, :, 1 + j] = W[:, 1 + j, :, 1 + i] = c
    return W


def _psd(W: np.ndarray) -> np.ndarray:
    """The nearest tensor that makes S(z) positive semi-definite for every z: the eigenvalues
    of W as an n(1 + kz) square matrix raised to 0. (S = sum_j (G_j w)(G_j w)' has exactly
    such a W.)"""
    n, p = W.shape[:2]
    M = W.reshape(n * p, n * p)
    vals, vecs = np.linalg.eigh(0.5 * (M + M.T))
    return ((vecs * np.maximum(vals, 0.0)) @ vecs.T).reshape(n, p, n, p)


def _swap(W: np.ndarray) -> np.ndarray:
    """The part of W that the forms S_ab(w) = w'W[a, :, b, :]w see: W symmetrised over its two
    w-indices, (W[a, i, b, l] + W[a, l, b, i]) / 2."""
    return 0.5 * (W + W.transpose(0, 3, 2, 1))


def _psd_forms(W: np.ndarray, max_iter: int = 300, tol: float = 1e-10) -> np.ndarray:
    """A positive semi-definite tensor with (nearly) the forms of W, for n > 1.

    The forms fix W only up to its antisymmetric part in the two w-indices (for a != b), and
    :func:`_to_tensor` returns the symmetric representative. A true noise tensor
    sum_j G_j (x) G_j is not symmetric there, and the symmetric representative of its forms is
    indefinite, so raising its eigenvalues to 0 (:func:`_psd`) changes the forms themselves: on
    a three-state problem with two Brownian motions, by 17 % of the largest coefficient, where
    the fitted forms were within 1.3 %. Here Dykstra's alternating projections, between the
    positive semi-definite cone and the affine set of tensors with W's forms, find the nearest
    positive semi-definite tensor with those forms (the last cone iterate, within ``tol``
    relative, is returned; where no tensor has exactly those forms, one close to them). For
    n = 1 the forms fix W, and this is :func:`_psd`."""
    if W.shape[0] == 1:
        return _psd(W)
    target = _swap(W)
    scale = float(np.max(np.abs(W))) or 1.0
    X, Q, Y = W.copy(), np.zeros_like(W), W
    for _ in range(max_iter):
        Y_new = _psd(X + Q)
        Q = X + Q - Y_new
        X = Y_new - _swap(Y_new) + target
        done = float(np.max(np.abs(Y_new - Y))) <= tol * scale
        Y = Y_new
        if done:
            break
    return Y


def _quadratic_form(w: np.ndarray, W: np.ndarray) -> np.ndarray:
    """S_ab = w_k'W[a, :, b, :]w_k at each row w_k of w (k, p): (k, n, n)."""
    n, p = W.shape[:2]
    W2 = W.transpose(0, 2, 1, 3).reshape(n * n, p, p)
    S = np.sum((w @ W2) * w[None], axis=2)  # (n n, k)
    return S.T.reshape(len(w), n, n)


def _lstsq(F: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Least squares by column-scaled normal equations (the columns are monomials whose sizes
    differ by orders of magnitude), with a relative ridge of 1e-12."""
    scale = np.sqrt(np.sum(F * F, axis=0)) + 1e-300
    G = F / scale
    normal = G.T @ G
    return np.linalg.solve(normal + 1e-12 * np.eye(len(normal)), G.T @ t) / scale


def _noise_fit(F2, w1, e, dt, S) -> tuple[np.ndarray, np.ndarray]:
    """Weighted least squares of e_a e_b / dt on the monomials F2, weights 1/Var(e_a e_b / dt),
    made positive semi-definite: the tensor W and S(z) at each transition."""
    n = e.shape[1]
    kz = w1.shape[1] - 1
    coef = np.zeros((F2.shape[1], n, n))
    for a in range(n):
        for b in range(a, n):
            t = e[:, a] * e[:, b] / dt
            w = 1.0 / (S[:, a, a] * S[:, b, b] + S[:, a, b] ** 2)
            sw = np.sqrt(w)
            c = _lstsq(F2 * sw[:, None], t * sw)
            coef[:, a, b] = coef[:, b, a] = c
    W = _psd_forms(_to_tensor(coef, kz))
    return W, _quadratic_form(w1, W)


def _lowest_rank(W: np.ndarray, w: np.ndarray, e: np.ndarray, dt: float, level: float,
                 S: np.ndarray) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """The noise tensor of the lowest rank that the residuals allow, for n > 1: W truncated to
    its r largest eigen-components (as an n(1 + kz) square), for the least r at which the
    floored S(z) it gives is :func:`_calibrated` against ``e``; W itself (and ``S``, its forms
    at the rows ``w``) if none is. A true noise sum_j (G_j w)(G_j w)' with d Brownian motions
    has rank d, and S(z) a null space of n - d dimensions at every z, in which the Euler
    chain's increments carry no noise; the fitted tensor, positive semi-definite but of full
    rank, left estimation noise in those directions far above the floor, and the drift's
    generalised least squares weighted them accordingly. A rank too low leaves a direction
    with noise at the floor's level, which the check refuses (e'S^{-1}e/dt far above its
    mean)."""
    n, p = W.shape[:2]
    vals, vecs = np.linalg.eigh(W.reshape(n * p, n * p))
    for r in range(1, n * p):
        top = vecs[:, -r:]
        Wr = ((top * np.maximum(vals[-r:], 0.0)) @ top.T).reshape(n, p, n, p)
        Sr = _quadratic_form(w, Wr)
        if _calibrated(e, _floored(Sr, level), dt, level):
            return Wr, Sr
    return W, S


def _floored(S: np.ndarray, level: float) -> np.ndarray:
    """S + level I: every eigenvalue at least ``level`` (S is positive semi-definite)."""
    return S + level * np.eye(S.shape[1])


def _calibrated(e: np.ndarray, S: np.ndarray, dt: float, level: float = 0.0) -> bool:
    """Whether the noise model S (floored at ``level``) matches the residuals e as a whole:
    the mean of |e|^2/dt against that of tr S, and the mean of e'S^{-1}e/dt against that of
    tr(S^{-1}(S - level I)) = n - level tr S^{-1}, both within a factor 2. For a right S both
    ratios are 1 up to sampling noise of order 1/sqrt(transitions): e has covariance
    (S - level I) dt, so the second mean is n where the noise has full rank, and near the
    noise's rank where it is singular (fewer Brownian motions than states), whose null
    directions the floor alone fills. (Against n alone, a right fit of a noise of rank 1 in
    two states scored 1/2, at the threshold, and on some runs the reweighting was stopped
    after its first pass, with a drift several times less precise.)"""
    n = e.shape[1]
    raw = float(np.mean(np.sum(e * e, axis=1)) / dt) / float(np.mean(np.trace(S, axis1=1, axis2=2)))
    Sinv = np.linalg.inv(S)
    expected = n - level * float(np.mean(np.trace(Sinv, axis1=1, axis2=2)))
    z = float(np.mean(np.einsum("ka,kab,kb->k", e, Sinv, e))) / (dt * expected)
    return 0.5 < raw < 2.0 and 0.5 < z < 2.0


def fit_dynamics(data: Transitions, dt: float, floor: float = 1e-3) -> DynamicsFit:
    """Fit the drift and the noise of ``data`` (module docstring)."""
    k, n = data.x.shape
    z = np.concatenate([data.x, data.u], axis=1)
    F1 = np.concatenate([np.ones((k, 1)), z], axis=1)
    F2 = quadratic_monomials(z)
    dX = data.xn - data.x
    y = dX / dt
    # The first pass assumes noise that grows like |z|^2 (multiplicative noise of any size)
    S = (1.0 + np.sum(z * z, axis=1))[:, None, None] * np.eye(n)
    level, kept = 0.0, None
    for i in range(4):
        coef, cov = _drift_gls(F1, y, dt * np.linalg.inv(S))  # Var(dX/dt | x, u) = S / dt
        bhat = F1 @ coef.T
        e = dX - bhat * dt
        if i == 0:  # the floor: a share of the typical noise level, from the raw residuals
            level = max(floor * float(np.median(np.sum(e * e, axis=1))) / (n * dt), 1e-300)
        W, S_new = _noise_fit(F2, F1, e, dt, S)
        if n > 1:
            W, S_new = _lowest_rank(W, F1, e, dt, level, S_new)
        S_new = _floored(S_new, level)
        if kept is not None and not _calibrated(e, S_new, dt, level):
            break  # the reweighting ran away: keep the last calibrated fit
        kept, S = (coef, cov, bhat, e, W, S_new), S_new
    coef, cov, bhat, e, W, S = kept
    idx = np.array([a * F1.shape[1] + j for a in range(n) for j in range(1, F1.shape[1])])
    return DynamicsFit(
        A=coef[:, 1 : 1 + n],
        B=coef[:, 1 + n :],
        drift_cov=cov[np.ix_(idx, idx)],
        W=W,
        drift=bhat,
        residual=e,
        noise=S,
    )
