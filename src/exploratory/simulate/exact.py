"""Exact (pathwise) solutions of the optimal exploratory state SDEs, used as references.

All take a Brownian path sampled on a grid, ``t`` of shape (K+1,) with t[0] = 0, and ``W`` of
shape (K+1, paths) with W[0] = 0. They return X on the same grid, shape (K+1, paths). Each
formula was derived here, and none is copied from the seed: Appendix A and Remark 5 contain
misprints (see ``docs/departures.md``).

* :func:`gbm_solution`: dX = aX dt + cX dW. This is Appendix A with D = 0 and Q = 0; for x > 0,
  |C||X| = |C|X. It is exact.
* :func:`linear_sde_solution`: dX = (aX + b) dt + (cX + e) dW. With
  Phi_t = exp((a - c^2/2)t + cW_t),
  X_t = Phi_t [x + (b - c e) I_t + e J_t], where I_t = int_0^t Phi_s^{-1} ds. The stochastic
  integral is J_t = int_0^t Phi_s^{-1} dW_s. By Ito's formula for Phi^{-1},
  J_t = (1 - Phi_t^{-1})/c + ((c^2 - a)/c) I_t when c != 0, and for c = 0 (the C = 0 case of
  Appendix A, an Ornstein-Uhlenbeck process) J_t = e^{-at}W_t + a int_0^t e^{-as} W_s ds by
  parts. Only Riemann integrals of the path remain. They are computed by the trapezoidal rule
  on the grid, whose error is O(h) in L^2 (a test measures it).
* :func:`doss_sussmann_solution`: Remark 5. dX = (A~X + B~) dt + sqrt((C1 X + C2)^2 + D~) dW,
  with D~ > 0 and C1 != 0, is X_t = F(W_t, Y_t), where F solves dF/dz = sigma(F) with F(0, y) = y:
  F(z, y) = k sinh(|C1| z + asinh((y + C2/C1)/k)) - C2/C1, k = sqrt(D~)/|C1|. Y solves the
  random ODE dY/dt = (b - 1/2 sigma sigma')(F)/dF/dy (Ito to Stratonovich). It is integrated by
  RK4, with W linear between grid nodes (Wong-Zakai). The error is O(h) in L^2, since W is known
  only at the nodes; a test measures it.
"""

from __future__ import annotations

import numpy as np

from ..errors import ParameterError

__all__ = ["gbm_solution", "linear_sde_solution", "ou_solution", "doss_sussmann_solution"]


def _check(t: np.ndarray, W: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    t = np.asarray(t, float)
    W = np.asarray(W, float)
    if t.ndim != 1 or W.shape[0] != t.shape[0] or t[0] != 0.0:
        raise ParameterError("t, W", "need t of shape (K+1,) from 0 and W of shape (K+1, ...)")
    return t, W


def _cumtrapz(f: np.ndarray, t: np.ndarray) -> np.ndarray:
    dt = np.diff(t).reshape((-1,) + (1,) * (f.ndim - 1))
    out = np.zeros_like(f)
    out[1:] = np.cumsum(0.5 * (f[1:] + f[:-1]) * dt, axis=0)
    return out


def gbm_solution(x0: float, a: float, c: float, t: np.ndarray, W: np.ndarray) -> np.ndarray:
    """dX = aX dt + cX dW: X_t = x0 exp((a - c^2/2) t + c W_t), exactly."""
    t, W = _check(t, W)
    return x0 * np.exp((a - 0.5 * c * c) * t.reshape((-1,) + (1,) * (W.ndim - 1)) + c * W)


def linear_sde_solution(
    x0: float, a: float, b: float, c: float, e: float, t: np.ndarray, W: np.ndarray
) -> np.ndarray:
    """dX = (aX + b) dt + (cX + e) dW (see the module docstring)."""
    t, W = _check(t, W)
    tt = t.reshape((-1,) + (1,) * (W.ndim - 1))
    if c == 0.0:
        ea = np.exp(-a * tt)
        J = ea * W + a * _cumtrapz(np.exp(-a * tt) * W, t)
        integral = (1 - ea) / a if a != 0.0 else tt + 0 * W
        return np.exp(a * tt) * (x0 + b * integral + e * J)
    phi_inv = np.exp(-((a - 0.5 * c * c) * tt + c * W))
    integral = _cumtrapz(phi_inv, t)
    J = (1 - phi_inv) / c + (c * c - a) / c * integral
    return (x0 + (b - c * e) * integral + e * J) / phi_inv


def ou_solution(
    x0: float, a: float, b: float, s: float, t: np.ndarray, W: np.ndarray
) -> np.ndarray:
    """dX = (aX + b) dt + s dW (Appendix A, C = 0, with s = |D| sqrt(Q^2 + lam N)/N)."""
    return linear_sde_solution(x0, a, b, 0.0, s, t, W)


def doss_sussmann_solution(
    x0: float,
    A_t: float,
    B_t: float,
    C1: float,
    C2: float,
    D_t: float,
    t: np.ndarray,
    W: np.ndarray,
    substeps: int = 4,
) -> np.ndarray:
    """Remark 5: X = F(W, Y) with Y from the random ODE (RK4, ``substeps`` per grid interval)."""
    t, W = _check(t, W)
    if not D_t > 0 or C1 == 0.0:
        raise ParameterError("D_t, C1", "Doss-Sussmann (Remark 5) needs D~ > 0 and C~1 != 0")
    k = np.sqrt(D_t) / abs(C1)
    shift = C2 / C1
    aC = abs(C1)

    def F(z, y):
        return k * np.sinh(aC * z + np.arcsinh((y + shift) / k)) - shift

    def G(z, y):
        s = (y + shift) / k
        th = aC * z + np.arcsinh(s)
        f = k * np.sinh(th) - shift
        dFdy = np.cosh(th) / np.sqrt(1 + s * s)
        return (A_t * f + B_t - 0.5 * C1 * (C1 * f + C2)) / dFdy

    Y = np.empty_like(W)
    Y[0] = x0
    y = np.full(W.shape[1:], float(x0))
    for i in range(len(t) - 1):
        h = (t[i + 1] - t[i]) / substeps
        w0, w1 = W[i], W[i + 1]
        for j in range(substeps):
            s0 = j / substeps
            zs = [w0 + (w1 - w0) * (s0 + f / substeps) for f in (0.0, 0.5, 1.0)]
            k1 = G(zs[0], y)
            k2 = G(zs[1], y + 0.5 * h * k1)
            k3 = G(zs[1], y + 0.5 * h * k2)
            k4 = G(zs[2], y + h * k3)
            y = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        Y[i + 1] = y
    return F(W, Y)
