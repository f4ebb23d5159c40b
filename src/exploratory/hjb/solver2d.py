"""The stationary exploratory HJB equation of a two-state problem, control-affine with a reward
quadratic in the control (the seed's §3 and Remark 1 in two dimensions).

For dx = (b0(x) + B(x) u) dt + (S0(x) + sum_j S1_j(x) u_j) dW and
r = r0(x) + r1(x)'u + 1/2 u'R2(x)u, the integrand of the Hamiltonian at a gradient p and a
Hessian P is c0 + c1'u + 1/2 u'c2 u with

    c0 = b0'p + 1/2 tr(S0 S0' P) + r0,   c1_j = B_j'p + tr(S1_j S0' P) + r1_j,
    c2_jk = R2_jk + 1/2 tr((S1_j S1_k' + S1_k S1_j') P),

so that when c2 is negative definite the Gibbs maximiser is N((-c2)^-1 c1, lam (-c2)^-1) and
the supremum is c0 + 1/2 c1'(-c2)^-1 c1 + (lam/2) ln det(2 pi lam (-c2)^-1); a node where c2 is
not negative definite has no Gibbs maximiser, which is an error. The coefficients b0..R2 are
read from the model at u = 0, e_j, -e_j and e_j + e_k: exact for a problem of this class.

**Discretisation** (as the one-dimensional solver's, :mod:`.solver`): a tensor grid, central
differences at the interior nodes (v_x, v_xx, and the four-point v_xy), exact on quadratics;
at the edge nodes the value is quadratic far out along the inward axis, a vanishing third
difference over a macroscopic spacing q = (K - 1)/8 (exact for every LQ problem).

**Solver**: policy iteration, globalised by pseudo-transient continuation from v = 0: each
step solves (rho + 1/tau - L_pi) v_new = r~_pi + v/tau by sparse LU, L_pi the generator of the
current policy, then improves the policy to the Gibbs maximiser of v_new; tau starts at
1e-3/rho and grows by the residual's fall, two- to tenfold per accepted step (a step that
leaves no Gibbs maximiser, or whose residual grows tenfold, is
rejected and tau quartered; a residual at 1e-10 ends the continuation), and once
tau rho >= 1e10 the step is plain policy iteration, which stops when the update is below
``tol`` relative to max(1, max |v|).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ..errors import NotSolvableError, ParameterError
from ..model.diffusion import ControlledDiffusion

__all__ = ["HJB2DSolution", "solve_hjb_2d", "gaussian_hamiltonian_2d", "gaussian_policy_value_2d"]

_REF = "the exploratory HJB equation (14) with the Gibbs maximiser (17), in two states"


@dataclass(frozen=True)
class HJB2DSolution:
    """The grid solution of a two-state problem.

    Attributes:
        axes: the grid's two axes.
        value: v at the nodes, (K1, K2).
        mean, covariance: the Gibbs policy's mean (K1, K2, m) and covariance (K1, K2, m, m)
            at the nodes (the edge nodes' from their nearest interior node).
        iterations: the steps taken.
        converged: whether the update fell below the tolerance.
        seconds: the wall time.
        error_estimate: the estimated error of v against the continuous problem (the
            ``accuracy`` check of :func:`solve_hjb_2d`), or None.
    """

    axes: tuple[np.ndarray, np.ndarray]
    value: np.ndarray
    mean: np.ndarray
    covariance: np.ndarray
    iterations: int
    converged: bool
    seconds: float
    error_estimate: float | None = None

    def to_dict(self) -> dict[str, Any]:
        """The JSON form of ``exploratory hjb --json`` for two states."""
        return {"axes": [a.tolist() for a in self.axes], "value": self.value.tolist(),
                "mean": self.mean.tolist(), "variance": self.covariance.tolist(),
                "iterations": self.iterations, "converged": self.converged,
                "hamiltonian": "gaussian", "error_estimate": self.error_estimate,
                "seconds": self.seconds}  # fmt: skip


class _Coefficients:
    """b0, B, S0, S1, r0, r1, R2 of the model at the grid's nodes (module docstring)."""

    def __init__(self, model: ControlledDiffusion, X: np.ndarray) -> None:
        m = model.m
        e = np.eye(m)

        def at(u):
            U = np.broadcast_to(u, X.shape[:-1] + (m,))
            return model.drift(X, U), model.diffusion(X, U), model.reward(X, U)

        self.b0, self.S0, self.r0 = at(np.zeros(m))
        plus = [at(e[j]) for j in range(m)]
        minus = [at(-e[j]) for j in range(m)]
        self.B = np.stack([plus[j][0] - self.b0 for j in range(m)], axis=-1)  # (..., n, m)
        self.S1 = np.stack([plus[j][1] - self.S0 for j in range(m)], axis=-1)  # (..., n, d, m)
        self.r1 = np.stack([(plus[j][2] - minus[j][2]) / 2 for j in range(m)], axis=-1)
        R2 = np.zeros(X.shape[:-1] + (m, m))
        for j in range(m):
            R2[..., j, j] = plus[j][2] + minus[j][2] - 2 * self.r0
        for j in range(m):  # the diagonal first: each off-diagonal entry needs two of it
            for k in range(j + 1, m):
                both = at(e[j] + e[k])[2]
                R2[..., j, k] = R2[..., k, j] = (
                    both - self.r0 - self.r1[..., j] - self.r1[..., k]
                    - 0.5 * (R2[..., j, j] + R2[..., k, k])
                )  # fmt: skip
        self.R2 = R2

    def gibbs(self, p: np.ndarray, P: np.ndarray, lam: float):
        """(mean, covariance, ok) of the Gibbs maximiser at gradients p (..., n) and Hessians
        P (..., n, n); ok is False where c2 is not negative definite."""
        S1P = np.einsum("...adj,...ab->...bdj", self.S1, P)
        c1 = np.einsum("...aj,...a->...j", self.B, p)
        c1 = c1 + np.einsum("...bdj,...bd->...j", S1P, self.S0) + self.r1
        M = np.einsum("...bdj,...bdk->...jk", S1P, self.S1)
        c2 = self.R2 + 0.5 * (M + np.swapaxes(M, -1, -2))
        neg = -c2
        ok = np.all(np.linalg.eigvalsh(neg) > 0, axis=-1)
        neg = np.where(ok[..., None, None], neg, np.eye(neg.shape[-1]))
        inv = np.linalg.inv(neg)
        return np.einsum("...jk,...k->...j", inv, c1), lam * inv, ok

    def under(self, mean: np.ndarray, cov: np.ndarray, lam: float):
        """(b~, a~ = E[sigma sigma'], r~ + lam H) of the Gaussian policy at the nodes."""
        b = self.b0 + np.einsum("...aj,...j->...a", self.B, mean)
        S = self.S0 + np.einsum("...adj,...j->...ad", self.S1, mean)
        a = np.einsum("...ad,...bd->...ab", S, S)
        a = a + np.einsum("...adj,...jk,...bdk->...ab", self.S1, cov, self.S1)
        r = (self.r0 + np.einsum("...j,...j->...", self.r1, mean)
             + 0.5 * np.einsum("...j,...jk,...k->...", mean, self.R2, mean)
             + 0.5 * np.einsum("...jk,...kj->...", self.R2, cov))  # fmt: skip
        _, logdet = np.linalg.slogdet(2 * math.pi * math.e * cov)
        return b, a, r + 0.5 * lam * logdet


def gaussian_hamiltonian_2d(
    model: ControlledDiffusion, x: np.ndarray, p: np.ndarray, P: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(H, mean, covariance) at states x (k, 2), gradients p (k, 2) and Hessians P (k, 2, 2):
    the supremum of the Hamiltonian over the policies, and its Gibbs maximiser (module
    docstring); NaN where c2 is not negative definite."""
    coef = _Coefficients(model, np.asarray(x, dtype=float))
    mean, cov, ok = coef.gibbs(np.asarray(p, float), np.asarray(P, float), model.lam)
    b, a, r = coef.under(mean, cov, model.lam)
    H = np.einsum("ka,ka->k", b, p) + 0.5 * np.einsum("kab,kab->k", a, P) + r
    return np.where(ok, H, np.nan), mean, cov


def _operators(K1: int, K2: int, h1: float, h2: float):
    """Central-difference operators on the interior of the K1 x K2 grid, as sparse matrices
    from the flattened grid (row-major) to the interior nodes: d1, d2, d11, d22, d12."""
    idx = np.arange(K1 * K2).reshape(K1, K2)
    inner = idx[1:-1, 1:-1].ravel()
    rows = np.arange(inner.size)
    ops = {}

    def op(terms):
        data, cols, rr = [], [], []
        for (di, dj), w in terms:
            cols.append(idx[1 + di : K1 - 1 + di, 1 + dj : K2 - 1 + dj].ravel())
            rr.append(rows)
            data.append(np.full(inner.size, w))
        return sp.csr_matrix((np.concatenate(data), (np.concatenate(rr), np.concatenate(cols))),
                             shape=(inner.size, K1 * K2))  # fmt: skip

    ops["d1"] = op([((1, 0), 1 / (2 * h1)), ((-1, 0), -1 / (2 * h1))])
    ops["d2"] = op([((0, 1), 1 / (2 * h2)), ((0, -1), -1 / (2 * h2))])
    ops["d11"] = op([((1, 0), 1 / h1**2), ((0, 0), -2 / h1**2), ((-1, 0), 1 / h1**2)])
    ops["d22"] = op([((0, 1), 1 / h2**2), ((0, 0), -2 / h2**2), ((0, -1), 1 / h2**2)])
    w = 1 / (4 * h1 * h2)
    ops["d12"] = op([((1, 1), w), ((1, -1), -w), ((-1, 1), -w), ((-1, -1), w)])
    return inner, ops


def _edges(K1: int, K2: int) -> sp.csr_matrix:
    """The edge rows: a vanishing third difference v_0 - 3 v_q + 3 v_2q - v_3q along the
    inward axis (axis 1 first; the corners too), q = (K - 1) // 8 of that axis."""
    idx = np.arange(K1 * K2).reshape(K1, K2)
    q1, q2 = max((K1 - 1) // 8, 1), max((K2 - 1) // 8, 1)
    rows, cols, data = [], [], []
    r = 0
    for i in range(K1):
        for j in range(K2):
            if 0 < i < K1 - 1 and 0 < j < K2 - 1:
                continue
            if i in (0, K1 - 1):
                s = 1 if i == 0 else -1
                nodes = [idx[i + s * k * q1, j] for k in range(4)]
            else:
                s = 1 if j == 0 else -1
                nodes = [idx[i, j + s * k * q2] for k in range(4)]
            rows += [r] * 4
            cols += nodes
            data += [1.0, -3.0, 3.0, -1.0]
            r += 1
    return sp.csr_matrix((data, (rows, cols)), shape=(r, K1 * K2))


def check_2d(model: Any, domain: Any, points: Any) -> tuple[tuple, tuple]:
    """((lo1, hi1), (lo2, hi2)) and (K1, K2) of a two-state solve, checked
    (:class:`ParameterError` naming the bad argument)."""
    if not isinstance(model, ControlledDiffusion) or model.n != 2:
        raise ParameterError("model", "must be a ControlledDiffusion with two states", _REF)
    try:
        (a1, b1), (a2, b2) = ((float(lo), float(hi)) for lo, hi in domain)
    except (TypeError, ValueError):
        raise ParameterError("domain", "must be ((lo1, hi1), (lo2, hi2))", _REF) from None
    if not all(map(math.isfinite, (a1, b1, a2, b2))) or not (a1 < b1 and a2 < b2):
        raise ParameterError("domain", f"must have lo < hi on each axis, got {domain!r}", _REF)
    K = (points, points) if isinstance(points, (int, np.integer)) else tuple(points)
    if len(K) != 2 or not all(isinstance(k, (int, np.integer)) and k >= 17 for k in K):
        raise ParameterError("points", f"must be whole numbers >= 17 per axis, got {points!r}",
                             _REF)  # fmt: skip
    if K[0] * K[1] > 250_000:
        raise ParameterError("points", f"{K[0]} x {K[1]} nodes: at most 250 000 (memory)", _REF)
    return ((a1, b1), (a2, b2)), (int(K[0]), int(K[1]))


def solve_hjb_2d(
    model: ControlledDiffusion,
    domain: Any = ((-4.0, 4.0), (-4.0, 4.0)),
    points: Any = 101,
    *,
    tol: float = 1e-10,
    max_iter: int = 100,
    accuracy: float | None = 1e-4,
    progress: Any = None,
) -> HJB2DSolution:
    """Solve rho v = H(x, grad v, hess v) on the box ``domain`` with ``points`` nodes per axis
    (module docstring), for a control-affine two-state ``model`` with a reward quadratic in u.

    ``accuracy``: the largest estimated error of v against the continuous problem, relative to
    max(1, max |v|) on the inner half of each axis: the solution on the grid of (K + 1) // 2
    nodes per axis (2K - 1 below 33 nodes) is compared with this one at the common nodes,
    Richardson's |v_h - v_2h| / 3 for the finer of the two (second order; conservative on a
    grid too coarse to be in the asymptotic range); a grid too coarse for it is refused.
    None skips the estimate.

    Raises:
        ParameterError: a model of another size, a bad domain or grid.
        NotSolvableError: no Gibbs maximiser at some node (c2 not negative definite), no
            convergence in ``max_iter`` steps, or a grid too coarse for ``accuracy``.
    """
    t0 = time.perf_counter()
    sol = _solve(model, domain, points, tol, max_iter, progress, t0)
    if accuracy is None:
        return sol
    half = tuple((a.size + 1) // 2 for a in sol.axes)
    try:
        if min(half) >= 17:
            err = _estimate(sol, _solve(model, domain, half, tol, max_iter, None, t0))
        else:  # below 33 nodes: the grid doubled, whose error is a quarter of this one's
            finer = _solve(model, domain, tuple(2 * a.size - 1 for a in sol.axes), tol,
                           max_iter, None, t0)  # fmt: skip
            err = 4 * _estimate(finer, sol)
    except NotSolvableError:  # the other grid has no solution: no estimate of this one
        err = np.inf
    if err > accuracy:
        raise NotSolvableError(
            "points", f"the grid of {sol.value.shape} nodes is too coarse: an estimated "
            f"relative error of {err:.2g} > accuracy = {accuracy:g} on the inner half (give "
            "more points)", _REF,
        )  # fmt: skip
    return replace(sol, error_estimate=err, seconds=time.perf_counter() - t0)


def gaussian_policy_value_2d(
    model: ControlledDiffusion,
    mean: Callable[[np.ndarray], np.ndarray],
    covariance: Callable[[np.ndarray], np.ndarray],
    domain: Any = ((-4.0, 4.0), (-4.0, 4.0)),
    points: Any = 101,
) -> tuple[tuple[np.ndarray, np.ndarray], np.ndarray]:
    """(axes, J) of the Gaussian policy N(mean(x), covariance(x)) of a two-state model of the
    solver's class on the grid: rho J = L_pi J + r~_pi + lam H(pi) at the interior nodes and
    the solver's quadratic far field at the edges, one linear solve (the solver's
    policy-evaluation step, :meth:`Grid2D.step` with no shift). ``mean`` maps states (k, 2) to
    (k, m) and ``covariance`` to (k, m, m); J has shape (K1, K2). On an LQ problem a linear
    policy's value is quadratic, which the discretisation holds exactly.

    Raises:
        ParameterError: a model of another size, a bad domain or grid, or a covariance that
            is not symmetric positive definite (or a mean not finite) at an interior node.
    """
    (d1, d2), (K1, K2) = check_2d(model, domain, points)
    g = Grid2D(model, d1, d2, K1, K2)
    X = np.stack(np.meshgrid(*g.axes, indexing="ij"), axis=-1).reshape(-1, 2)[g.inner]
    mu = np.asarray(mean(X), float).reshape(len(X), model.m)
    cov = np.asarray(covariance(X), float).reshape(len(X), model.m, model.m)
    sym = np.allclose(cov, np.swapaxes(cov, -1, -2))
    if not (
        np.all(np.isfinite(mu))
        and np.all(np.isfinite(cov))
        and sym
        and np.all(np.linalg.eigvalsh(0.5 * (cov + np.swapaxes(cov, -1, -2))) > 0)
    ):
        raise ParameterError("covariance", "must be symmetric positive definite at every "
                             "interior node (and the mean finite)", _REF)  # fmt: skip
    v = g.step(np.zeros(K1 * K2), mu, cov, 0.0)
    return g.axes, v.reshape(K1, K2)


def _estimate(fine: HJB2DSolution, coarse: HJB2DSolution) -> float:
    """Richardson's |v_h - v_2h| / 3 at the coarse nodes of the inner half of each axis."""
    from scipy.interpolate import RegularGridInterpolator

    at = RegularGridInterpolator(fine.axes, fine.value)
    C1, C2 = np.meshgrid(*coarse.axes, indexing="ij")
    diff = np.abs(at(np.stack([C1, C2], axis=-1)) - coarse.value)
    keep = np.ones_like(diff, dtype=bool)
    for ax, C in zip(coarse.axes, (C1, C2)):
        lo, hi = ax[0] + 0.25 * (ax[-1] - ax[0]), ax[-1] - 0.25 * (ax[-1] - ax[0])
        keep &= (C >= lo) & (C <= hi)
    return float(np.max(diff[keep])) / 3.0 / max(1.0, float(np.max(np.abs(coarse.value[keep]))))


class Grid2D:
    """The discrete problem on the grid: the operators, the model's coefficients at the
    interior nodes, and the three moves of the iteration. ``rho`` overrides the model's
    discount rate (a finite horizon's may be 0)."""

    def __init__(
        self, model: ControlledDiffusion, d1, d2, K1: int, K2: int, rho: float | None = None
    ) -> None:
        self.axes = (np.linspace(*d1, K1), np.linspace(*d2, K2))
        X = np.stack(np.meshgrid(*self.axes, indexing="ij"), axis=-1).reshape(-1, 2)
        h = (self.axes[0][1] - self.axes[0][0], self.axes[1][1] - self.axes[1][0])
        self.inner, self.ops = _operators(K1, K2, *h)
        self.coef = _Coefficients(model, X[self.inner])
        self.edges = _edges(K1, K2)
        self.I = sp.csr_matrix((np.ones(self.inner.size), (np.arange(self.inner.size),
                                self.inner)), shape=(self.inner.size, K1 * K2))  # fmt: skip
        self.rho, self.lam = (model.rho if rho is None else rho), model.lam

    def _generator(self, mean, cov):
        b, a, r = self.coef.under(mean, cov, self.lam)
        o = self.ops
        L = (sp.diags(b[:, 0]) @ o["d1"] + sp.diags(b[:, 1]) @ o["d2"]
             + sp.diags(0.5 * a[:, 0, 0]) @ o["d11"] + sp.diags(0.5 * a[:, 1, 1]) @ o["d22"]
             + sp.diags(a[:, 0, 1]) @ o["d12"])  # fmt: skip
        return L, r

    def step(self, v, mean, cov, shift: float) -> np.ndarray:
        """(rho + shift - L_pi) v_new = r~_pi + shift v at the interior; the edge rows."""
        L, r = self._generator(mean, cov)
        system = sp.vstack([(self.rho + shift) * self.I - L, self.edges]).tocsc()
        rhs = np.concatenate([r + shift * v[self.inner], np.zeros(self.edges.shape[0])])
        return spla.spsolve(system, rhs)

    def average_step(self, mean, cov, pin: int):
        """(v, beta) of the current policy in the long-run average form: -L_pi v + beta = r~_pi
        at the interior, the edge rows, and v = 0 at the node ``pin``."""
        L, r = self._generator(mean, cov)
        n = self.I.shape[1]
        ones = sp.csr_matrix(np.ones((self.inner.size, 1)))
        row = sp.csr_matrix(([1.0], ([0], [pin])), shape=(1, n))
        system = sp.bmat([[-L, ones], [self.edges, None], [row, None]], format="csc")
        rhs = np.concatenate([r, np.zeros(self.edges.shape[0] + 1)])
        sol = spla.spsolve(system, rhs)
        return sol[:n], float(sol[n])

    def improve(self, v):
        """(mean, covariance, ok, residual) of the Gibbs policy of v: ok where it exists, and
        max |rho v - H(x, grad v, hess v)| / max(1, max |rho v|) at the interior nodes."""
        o = self.ops
        p = np.stack([o["d1"] @ v, o["d2"] @ v], axis=-1)
        P = np.empty((self.inner.size, 2, 2))
        P[:, 0, 0], P[:, 1, 1] = o["d11"] @ v, o["d22"] @ v
        P[:, 0, 1] = P[:, 1, 0] = o["d12"] @ v
        mean, cov, ok = self.coef.gibbs(p, P, self.lam)
        if not (np.all(ok) and np.all(np.isfinite(v))):
            return mean, cov, False, np.inf
        L, r = self._generator(mean, cov)
        rv = self.rho * v[self.inner]
        res = float(np.max(np.abs(rv - L @ v - r))) / max(1.0, float(np.max(np.abs(rv))))
        return mean, cov, True, res


def _solve(model, domain, points, tol, max_iter, progress, t0) -> HJB2DSolution:
    """Policy iteration with pseudo-transient continuation (module docstring): tau grows by
    the residual's fall, two- to tenfold, and a step whose residual grows tenfold or that
    leaves no Gibbs maximiser is rejected and tau quartered."""
    (d1, d2), (K1, K2) = check_2d(model, domain, points)
    g = Grid2D(model, d1, d2, K1, K2)
    v = np.zeros(K1 * K2)
    mean, cov, ok, res = g.improve(v)
    if not ok:
        raise NotSolvableError("model", _NO_MAXIMISER + " (at v = 0: the reward's)", _REF)
    tau, rho, last = 1e-3 / model.rho, model.rho, np.inf
    for it in range(1, max_iter + 1):
        shift = 0.0 if tau * rho >= 1e10 else 1.0 / tau
        new = g.step(v, mean, cov, shift)
        nm, nc, ok, nres = g.improve(new)
        if not ok or nres > 10 * res:
            if tau * rho < 1e-12:
                why = _NO_MAXIMISER if not ok else "the iteration diverges (a smaller domain)"
                raise NotSolvableError("model", why, _REF)
            tau = min(tau, 1e10 / rho) / 4
            continue
        update = float(np.max(np.abs(new - v))) / max(1.0, float(np.max(np.abs(new))))
        tau *= float(np.clip(res / nres, 2.0, 10.0)) if nres > 0 else 10.0
        if nres <= 1e-10:  # the iterate solves the equation: no continuation is needed
            tau = max(tau, 1e10 / rho)
        v, mean, cov, res = new, nm, nc, nres
        if progress:
            progress(it, max_iter)
        floor = update < 1e-8 and update > 0.5 * last  # the round-off floor of the grid
        if shift == 0.0 and (update <= tol or floor):
            return _solution(g.axes, v, mean, cov, g.inner, it, True, t0)
        last = update if shift == 0.0 else np.inf
    raise NotSolvableError("max_iter", f"policy iteration did not converge in {max_iter} steps "
                           "(a larger max_iter, or a smaller domain)", _REF)  # fmt: skip


_NO_MAXIMISER = ("no Gibbs maximiser: the curvature in u of the reward and the noise is not "
                 "negative definite at some node")  # fmt: skip


def _solution(axes, v, mean, cov, inner, iterations, converged, t0) -> HJB2DSolution:
    """The solution, the policy extended to the edge nodes from the nearest interior node."""
    K1, K2 = axes[0].size, axes[1].size
    M, C = policy_on_grid(axes, mean, cov, inner)
    return HJB2DSolution(axes, v.reshape(K1, K2), M, C, iterations, converged,
                         time.perf_counter() - t0)  # fmt: skip


def policy_on_grid(axes, mean: np.ndarray, cov: np.ndarray, inner: np.ndarray):
    """(mean (K1, K2, m), covariance (K1, K2, m, m)) on the whole grid from their values at
    the interior nodes, the edge nodes taking the nearest interior node's."""
    K1, K2 = axes[0].size, axes[1].size
    m = mean.shape[-1]
    M = np.full((K1 * K2, m), np.nan)
    C = np.full((K1 * K2, m, m), np.nan)
    M[inner], C[inner] = mean, cov
    M, C = M.reshape(K1, K2, m), C.reshape(K1, K2, m, m)
    for arr in (M, C):
        arr[0], arr[-1] = arr[1], arr[-2]
        arr[:, 0], arr[:, -1] = arr[:, 1], arr[:, -2]
    return M, C
