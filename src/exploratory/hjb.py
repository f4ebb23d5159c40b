"""Numerical solver of the stationary exploratory HJB equation for scalar problems (§3).

The equation (HJB) with the Gibbs maximiser (optimizer) substituted is the "soft-max" form

.. math:: \\rho v(x) = \\lambda \\ln \\int_U \\exp\\big((r(x,u) + \\tfrac12\\sigma^2(x,u) v''(x)
          + b(x,u) v'(x))/\\lambda\\big)\\,du =: H(x, v', v'').

**Hamiltonians.**

* For problems linear-quadratic in the control (:class:`~exploratory.problem.ControlLQProblem`,
  Remark 1, and scalar :class:`~exploratory.problem.LQProblem`), the integrand is
  a2 u^2 + a1 u + a0 with a2 = r2 + D^2 v''/2 < 0, a1 = r1 + C D v'' + B v' and
  a0 = r0 + C^2 v''/2 + A v'. Then H = a0 + a1^2/(4|a2|) + (lam/2) ln(pi lam/|a2|), and pi* is
  N(-a1/(2 a2), lam/(2|a2|)). A node with a2 >= 0 is an error: there is no Gibbs maximiser.
* General :class:`~exploratory.problem.ControlledDiffusion`: quadrature on a control grid (U
  bounded, or R truncated to the grid's range), H = lam logsumexp(f/lam + ln w), with
  trapezoidal weights w. The nodal Gibbs weights p_j give b~ = sum p_j b_j,
  sigma~^2 = sum p_j sigma_j^2, and the entropy H(pi) = -sum p_j ln(p_j/w_j). With these,
  r~ + lam H + ... = lam ln Z holds exactly in the discrete sense.

**Discretisation.** Uniform grid x_0..x_{K-1} on the domain. Interior nodes use central
differences for v' and v''. Where the central scheme would not be monotone (cell Peclet number
Pe = |b~| h / sigma~^2 > 1, drift-dominated cells), the diffusion sigma~^2/2 is raised by the
factor max(1, Pe), the least artificial diffusion that makes the row monotone. This is the
"minimal upwinding" of the upwind/central family, and it tends to first-order upwinding as
Pe grows. Where Pe <= 1 the scheme is plain central differencing: second order, and exact on
quadratics. The factor is continuous in Pe, with no discrete switching between stencils, so
policy iteration does not cycle. The Gibbs step uses the plain central v'': feeding the
fitted one back into it would inflate the mean through the C D v'' term, then the drift, then the
Peclet number, then the fit. Where Pe <= 1 the two coincide and the discrete equation is solved
exactly. Where the fit is active, the reported residual (central derivatives) shows the O(h)
artificial diffusion honestly.

**Boundary:** no boundary data are imposed. The HJB equation itself holds at the two end nodes,
with one-sided second-order differences v' = (-3v_0 + 4v_1 - v_2)/(2h) and
v'' = (2v_0 - 5v_1 + 4v_2 - v_3)/h^2 (mirrored at the right end). These are exact for
quadratics. The treatment assumes v is smooth up to the boundary, which holds when the problem
is asymptotically LQ, for example with bounded nonlinearities. The accuracy claims, and the
convergence-order test, concern the inner half of the domain. At the end nodes, round-off in
the one-sided stencils (condition ~ h^-2) sets a floor near 1e-7 once K is a few thousand.

**Solver.** Policy iteration. Given the policy, the equation is linear,
(rho - b~ D1 - 1/2 sigma~^2 D2) v = r~ + lam H(pi), and it is solved with sparse LU; the
policy is then improved to the Gibbs maximiser of the new v. By the envelope theorem,
dH/dv' = b~(pi*) and dH/dv'' = 1/2 sigma~^2(pi*), so each step is a Newton step on the discrete
HJB equation. (The fitting factor is frozen within a step, so where it is active convergence
is fast but not strictly quadratic.) The iteration stops when the update is below ``tol``
(relative to max |v|), or when it has fallen below 1e-7 relative and stopped halving: that is
the round-off floor of the grid (fine grids, condition ~ h^-2).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from .errors import NotSolvableError, ParameterError
from .policy import GaussianPolicy, GridPolicy, Policy
from .problem import ControlledDiffusion, ControlLQProblem, LQProblem

__all__ = ["HJBSolution", "solve_hjb", "gaussian_hamiltonian", "quadrature_hamiltonian"]

_REF = "Section 3, eq. (HJB)"


@dataclass(frozen=True)
class HJBSolution:
    """A numerical solution of the exploratory HJB equation.

    Attributes:
        x: the grid (K,).
        value, dv, d2v: v and its discrete first and second derivatives on the grid.
        policy: the feedback policy. A :class:`GaussianPolicy`, with mean and variance
            interpolated linearly between the nodes (and held constant outside the domain), for
            the Gaussian Hamiltonian; a :class:`GridPolicy` (nodal log-densities interpolated
            in x) for the quadrature one.
        mean, variance: the policy's mean and variance at the nodes.
        hamiltonian: ``"gaussian"`` or ``"quadrature"``.
        residual: max |rho v - H(x, v', v'')| / max(1, max |rho v|) at the solution, with
            central (and one-sided end) differences for v', v''.
        iterations: policy-iteration steps.
        history: (update size, residual) after each step.
        converged: whether the update fell below ``tol``.
        max_peclet: the largest cell Peclet number |b~| h / sigma~^2 (the fitting matters
            where it exceeds about 1).
    """

    x: np.ndarray
    value: np.ndarray
    dv: np.ndarray
    d2v: np.ndarray
    policy: Policy
    mean: np.ndarray
    variance: np.ndarray
    hamiltonian: str
    residual: float
    iterations: int
    history: tuple[tuple[float, float], ...]
    converged: bool
    max_peclet: float

    def value_at(self, x: Any) -> Any:
        """v at arbitrary states, by linear interpolation on the grid."""
        out = np.interp(np.asarray(x, float), self.x, self.value)
        return float(out) if np.ndim(out) == 0 else out


# -- Hamiltonians -----------------------------------------------------------------------------
def gaussian_hamiltonian(model: ControlLQProblem, x, dv, d2v):
    """(H, mean, variance, b~, sigma~^2, r~ + lam H(pi)) for the Gaussian case, at nodes x."""
    A, B, C, D = model.A(x), model.B(x), model.C(x), model.D(x)
    r2, r1, r0 = model.r2(x), model.r1(x), model.r0(x)
    a2 = r2 + 0.5 * D * D * d2v
    if np.any(a2 >= 0):
        i = int(np.argmax(a2 >= 0))
        raise NotSolvableError(
            "r2 + D^2 v''/2",
            f"must be < 0 for the Gibbs maximiser to be Gaussian; it is {a2[i]:.3g} at x = "
            f"{np.atleast_1d(x)[i]:.4g}",
            "Remark 1, eq. (pi_new_add_2)",
        )
    a1 = r1 + C * D * d2v + B * dv
    a0 = r0 + 0.5 * C * C * d2v + A * dv
    lam = model.lam
    mean = -a1 / (2 * a2)
    var = -lam / (2 * a2)
    H = a0 - a1 * a1 / (4 * a2) + 0.5 * lam * np.log(np.pi * lam / -a2)
    b = A + B * mean
    s2 = (C + D * mean) ** 2 + D * D * var
    g = r2 * (mean * mean + var) + r1 * mean + r0 + 0.5 * lam * np.log(2 * np.pi * np.e * var)
    return H, mean, var, b, s2, g


def _trapz_weights(u: np.ndarray) -> np.ndarray:
    w = np.zeros_like(u)
    du = np.diff(u)
    w[:-1] += 0.5 * du
    w[1:] += 0.5 * du
    return w


def quadrature_hamiltonian(model: ControlledDiffusion, u: np.ndarray, x, dv, d2v):
    """(H, mean, variance, b~, sigma~^2, r~ + lam H(pi), log-density) by control-grid quadrature."""
    lam = model.lam
    X = np.broadcast_to(x[:, None, None], (x.size, u.size, 1))
    U = np.broadcast_to(u[None, :, None], (x.size, u.size, 1))
    b = model.drift(X, U)[..., 0]
    s = model.diffusion(X, U)[..., 0, :]
    s2u = np.sum(s * s, axis=-1)
    r = model.reward(X, U)
    f = r + 0.5 * s2u * d2v[:, None] + b * dv[:, None]
    w = _trapz_weights(u)
    logw = np.log(np.where(w > 0, w, 1e-300))
    z = f / lam + logw
    zmax = np.max(z, axis=1, keepdims=True)
    lse = zmax[:, 0] + np.log(np.sum(np.exp(z - zmax), axis=1))
    H = lam * lse
    p = np.exp(z - lse[:, None])  # nodal probabilities p_j = w_j pi_j, summing to one
    mean = p @ u
    var = np.sum(p * (u[None, :] - mean[:, None]) ** 2, axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        ent = -np.sum(np.where(p > 0, p * (np.log(p) - logw), 0.0), axis=1)
    bt = np.sum(p * b, axis=1)
    s2t = np.sum(p * s2u, axis=1)
    g = np.sum(p * r, axis=1) + lam * ent
    logdens = f / lam - (lse[:, None] - 0.0)  # log pi_j up to the normalisation of w
    return H, mean, var, bt, s2t, g, logdens


# -- discretisation ---------------------------------------------------------------------------
def _fit(b: np.ndarray, s2: np.ndarray, h: float) -> np.ndarray:
    """The diffusion factor max(1, Pe), Pe = |b~| h / sigma~^2: the least added diffusion that
    makes the central scheme monotone (central, and second order, wherever Pe <= 1)."""
    return np.maximum(1.0, np.abs(b) * h / np.maximum(s2, 1e-300))


def _derivatives(v: np.ndarray, h: float):
    """Central v' and v'' inside; one-sided second-order stencils (exact on quadratics) at the
    two end nodes."""
    dv = np.empty_like(v)
    d2v = np.empty_like(v)
    dv[1:-1] = (v[2:] - v[:-2]) / (2 * h)
    d2v[1:-1] = (v[2:] - 2 * v[1:-1] + v[:-2]) / (h * h)
    dv[0] = (-3 * v[0] + 4 * v[1] - v[2]) / (2 * h)
    dv[-1] = (3 * v[-1] - 4 * v[-2] + v[-3]) / (2 * h)
    d2v[0] = (2 * v[0] - 5 * v[1] + 4 * v[2] - v[3]) / (h * h)
    d2v[-1] = (2 * v[-1] - 5 * v[-2] + 4 * v[-3] - v[-4]) / (h * h)
    return dv, d2v


def _operator(K: int, h: float, rho: float, b: np.ndarray, s2: np.ndarray, fit: np.ndarray):
    """The matrix of v -> rho v - b~ v' - 1/2 sigma~^2 v'' with the stencils of _derivatives.

    Inside, the off-diagonal entries are -(eps_f/h^2 -+ b/(2h)) with eps_f = fit sigma~^2/2 >=
    |b| h/2, so they are non-positive: the interior rows are monotone for every Peclet number.
    """
    i = np.arange(1, K - 1)
    eps = 0.5 * s2[i] * fit[i]
    bi = b[i]
    rows = [i, i, i]
    cols = [i - 1, i, i + 1]
    vals = [-eps / h**2 + bi / (2 * h), rho + 2 * eps / h**2, -eps / h**2 - bi / (2 * h)]
    c1 = np.array([-3.0, 4.0, -1.0, 0.0]) / (2 * h)
    c2 = np.array([2.0, -5.0, 4.0, -1.0]) / (h * h)
    for end, sgn, idx in ((0, 1.0, [0, 1, 2, 3]), (K - 1, -1.0, [K - 1, K - 2, K - 3, K - 4])):
        coef = -b[end] * sgn * c1 - 0.5 * s2[end] * c2
        coef[0] += rho
        rows.append(np.full(4, end))
        cols.append(np.array(idx))
        vals.append(coef)
    return sp.csc_matrix(
        (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(K, K)
    )


def _as_model(model: Any, u_grid: Any, hamiltonian: str):
    if isinstance(model, LQProblem):
        model = ControlLQProblem.from_lq(model)
    if hamiltonian not in ("auto", "gaussian", "quadrature"):
        raise ParameterError(
            "hamiltonian", f"must be 'auto', 'gaussian' or 'quadrature', got {hamiltonian!r}"
        )
    if isinstance(model, ControlLQProblem):
        if hamiltonian == "quadrature":
            if u_grid is None:
                raise ParameterError(
                    "u_grid", "the quadrature Hamiltonian needs a control grid", _REF
                )
            return model.as_diffusion(), "quadrature"
        return model, "gaussian"
    if isinstance(model, ControlledDiffusion):
        if model.n != 1 or model.m != 1:
            raise ParameterError("model", "the HJB solver handles one state and one control", _REF)
        if hamiltonian == "gaussian":
            raise ParameterError(
                "hamiltonian", "'gaussian' needs a ControlLQProblem (linear-quadratic in u)", _REF
            )
        if u_grid is None:
            raise ParameterError(
                "u_grid", "a general ControlledDiffusion needs a control grid", _REF
            )
        return model, "quadrature"
    raise ParameterError("model", f"unsupported model type {type(model).__name__}", _REF)


def solve_hjb(
    model: LQProblem | ControlLQProblem | ControlledDiffusion,
    *,
    domain: tuple[float, float],
    points: int,
    u_grid: Any = None,
    hamiltonian: str = "auto",
    tol: float = 1e-10,
    max_iter: int = 200,
    require_convergence: bool = True,
) -> HJBSolution:
    """Solve rho v = H(x, v', v'') on ``domain`` with ``points`` nodes (see the module docstring).

    Args:
        model: a scalar :class:`LQProblem`, a :class:`ControlLQProblem` (Gaussian Hamiltonian),
            or a :class:`ControlledDiffusion` with n = m = 1 (quadrature on ``u_grid``).
        domain: (lo, hi), the truncated state domain.
        points: number of grid nodes (>= 5).
        u_grid: increasing control nodes (U = [u_grid[0], u_grid[-1]]), for quadrature.
        hamiltonian: ``"auto"``, or force ``"gaussian"`` / ``"quadrature"``. A
            ControlLQProblem can be solved with quadrature, to check that the Gaussian emerges.
        tol: stop when max |v_new - v| <= tol * max(1, max |v|).
        max_iter: at most this many policy-iteration steps.
        require_convergence: raise if the iteration has not converged (otherwise return the
            last iterate with ``converged=False``).

    Raises:
        ParameterError: bad arguments.
        NotSolvableError: no Gaussian maximiser at some node (r2 + D^2 v''/2 >= 0), or a
            singular linear system.
    """
    m, kind = _as_model(model, u_grid, hamiltonian)
    try:
        lo, hi = (float(domain[0]), float(domain[1]))
    except (TypeError, ValueError, IndexError):
        raise ParameterError("domain", f"must be (lo, hi), got {domain!r}") from None
    if not (np.isfinite(lo) and np.isfinite(hi) and hi > lo):
        raise ParameterError("domain", f"needs finite lo < hi, got {domain!r}")
    if not isinstance(points, (int, np.integer)) or points < 5:
        raise ParameterError("points", f"must be an integer >= 5, got {points!r}")
    u = None
    if kind == "quadrature":
        u = np.asarray(u_grid, float)
        if u.ndim != 1 or u.size < 3 or not np.all(np.diff(u) > 0) or not np.all(np.isfinite(u)):
            raise ParameterError("u_grid", "must be a finite increasing grid of >= 3 controls")
    K = int(points)
    x = np.linspace(lo, hi, K)
    h = x[1] - x[0]
    v = np.zeros(K)
    fit = np.ones(K)
    history = []
    converged = False
    for _ in range(max_iter):
        dv, d2v = _derivatives(v, h)
        if kind == "gaussian":
            _, mean, var, b, s2, g = gaussian_hamiltonian(m, x, dv, d2v)
        else:
            _, mean, var, b, s2, g, _ = quadrature_hamiltonian(m, u, x, dv, d2v)
        fit = _fit(b, s2, h)
        L = _operator(K, h, m.rho, b, s2, fit)
        v_new = spla.spsolve(L, g)
        if not np.all(np.isfinite(v_new)):
            raise NotSolvableError(
                "linear system", "policy evaluation gave non-finite values", _REF
            )
        step = float(np.max(np.abs(v_new - v)))
        v = v_new
        history.append((step, _residual(m, kind, u, x, v, h)))
        scale = max(1.0, float(np.max(np.abs(v))))
        stalled = len(history) > 2 and step > 0.5 * history[-2][0] and step <= 1e-7 * scale
        if step <= tol * scale or stalled:  # converged, or at the round-off floor of the grid
            converged = True
            break
    if not converged and require_convergence:
        raise NotSolvableError(
            "policy iteration",
            f"did not converge in {max_iter} steps (last update {history[-1][0]:.2g}). Try "
            "increasing `points` (the grid may be too coarse for the drift) or `max_iter`",
            _REF,
        )
    dv, d2v = _derivatives(v, h)
    if kind == "gaussian":
        _, mean, var, *_ = gaussian_hamiltonian(m, x, dv, d2v)
        xs, mu_n, var_n = x.copy(), mean.copy(), var.copy()
        policy: Policy = GaussianPolicy(
            lambda z: np.interp(z[..., 0], xs, mu_n)[..., None],
            lambda z: np.interp(z[..., 0], xs, var_n)[..., None, None],
            n=1,
            m=1,
            is_scalar=True,
        )
    else:
        _, mean, var, _, _, _, logd = quadrature_hamiltonian(m, u, x, dv, d2v)
        policy = GridPolicy(u, _interp_rows(x, logd), n=1, is_scalar=True)
    return HJBSolution(
        x=x,
        value=v,
        dv=dv,
        d2v=d2v,
        policy=policy,
        mean=mean,
        variance=var,
        hamiltonian=kind,
        residual=history[-1][1],
        iterations=len(history),
        history=tuple(history),
        converged=converged,
        max_peclet=float(np.max(np.abs(b) * h / np.maximum(s2, 1e-300))),
    )


def _residual(m, kind, u, x, v, h) -> float:
    dv, d2v = _derivatives(v, h)
    if kind == "gaussian":
        H = gaussian_hamiltonian(m, x, dv, d2v)[0]
    else:
        H = quadrature_hamiltonian(m, u, x, dv, d2v)[0]
    return float(np.max(np.abs(m.rho * v - H)) / max(1.0, float(np.max(np.abs(m.rho * v)))))


def _interp_rows(x: np.ndarray, table: np.ndarray):
    """z (..., 1) -> rows of ``table`` linearly interpolated in x (clamped outside)."""

    def f(z: np.ndarray) -> np.ndarray:
        s = np.clip((z[..., 0] - x[0]) / (x[1] - x[0]), 0.0, x.size - 1.0)
        i = np.minimum(np.floor(s).astype(int), x.size - 2)
        t = (s - i)[..., None]
        return (1 - t) * table[i] + t * table[i + 1]

    return f
