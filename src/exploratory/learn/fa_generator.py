"""The generator form of the function-approximation q-learner's q (``fa_q.py``,
``q_form = "generator"``): q's u-part written through J instead of with coefficients of its own.

In the seed's Remark-1 class, q = r + J_t + L^u J - rho J with b(x, u) = b0(x) + b1(x) u,
sigma^2(x, u) = a0(x) + a1(x) u + a2(x) u^2 and r = r0(x) + r1(x) u + r2(x) u^2, so the
u-part of q is

    Q(u) = r1 u + r2 u^2 + J_x b1 u + (1/2) J_xx (a1 u + a2 u^2),

and q(x, u) = B (u - mu) + C ((u - mu)^2 - s^2) - (lam / 2) ln(2 pi e s^2) with, at the
policy's mean mu,

    C = r2 + (1/2) J_xx a2,    B = r1 + 2 r2 mu + J_x b1 + (1/2) J_xx (a1 + 2 a2 mu).

Here r1 and r2 are read off the rewards, which the environment pays without noise (r dt
regressed on (1, x, x^2) (u, u^2) beside psi(x) for r0; a finite horizon's last step, which
carries h(X_T), left out), and b1, a1, a2 are the least-squares fits of the drift and the
noise (``fa_features.dynamics_fit``: the parts free of u on psi, the u-parts on (1, x, x^2),
whose few coefficients the data pin down far better than the bumps'). B and C are then
linear in J's coefficients theta, and so is the martingale increment

    delta = e^{-rho dt} J(x') - J(x) + r dt - q(x, u) dt,

so theta solves the TD(0) conditions E[psi(x) delta] = 0 alone, where the free form also
fits q's coefficients from the u-dependence of increments whose noise is of the order of that
signal. The Gibbs step then takes C, q's curvature, from the noise-free rewards and the noise's
fit (with r2 alone wherever sigma does not depend on u), and B from J's slope and the drift's
u-part, which the data identify along the noise to 1/sqrt(T). On the Euler chain the free
form's c also takes in (1/2) J_xx b1^2 dt; C does not. The form assumes that the drift, the
noise and r's u-part do not depend on t, and that their u-parts are quadratic in x (exactly,
or near enough on the data's states); it is the LQ finite-horizon learner's form (q's u-part
affine in J's derivatives with constant coefficients), for problems beyond LQ. The weights
of the conditions are then functions of the state alone (``fa_q._weights``): weights that
depend on u would bias J wherever the increment's u-dependence is not all in this fixed q
(the Euler chain's O(dt) terms, the fits' errors).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from .fa_features import Design, d2psi, dpsi, dynamics_fit, in_time, psi, quadratic
from .transitions import Transitions

__all__ = ["Generator", "generator_coef", "generator_system", "read_generator"]


@dataclass(frozen=True)
class Generator:
    """The u-parts of the reward, the drift and the noise, as coefficient vectors on
    (1, x, x^2): r1, r2 (reward), b1 (drift), a1, a2 (sigma^2)."""

    r1: np.ndarray
    r2: np.ndarray
    b1: np.ndarray
    a1: np.ndarray
    a2: np.ndarray

    def at(self, x: np.ndarray, cfg: Any) -> tuple[np.ndarray, ...]:
        """(r1, r2, b1, a1, a2) at the states ``x``."""
        f = quadratic(x)
        return tuple(f @ c for c in (self.r1, self.r2, self.b1, self.a1, self.a2))


def read_generator(data: Transitions, d: Design, dt: float, cfg: Any) -> Generator:
    """The :class:`Generator` of ``data``: the reward's u-part read off the rewards of the
    steps that are not a finite horizon's last (``d.live``), the drift's and the noise's from
    :func:`fa_features.dynamics_fit`."""
    x, u = data.x[d.live, 0], data.u[d.live, 0]
    ph = quadratic(x)
    R = np.hstack([psi(x, cfg), ph * u[:, None], ph * (u * u)[:, None]])
    r, *_ = np.linalg.lstsq(R, data.rdt[d.live] / dt, rcond=None)
    j, k = ph.shape[1], R.shape[1] - 2 * ph.shape[1]
    b, s = dynamics_fit(data, dt, cfg, psi, quadratic)
    return Generator(r[k : k + j], r[k + j :], b[k:], s[k : k + j], s[k + j :])


def generator_system(data: Transitions, d: Design, gen: Generator, m: np.ndarray,
                     s2: np.ndarray, dt: float, rho: float, lam: float,
                     cfg: Any) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """The increment as F theta + y at every transition, with q of the generator form for the
    policy of mean ``m`` and variance ``s2`` there (module docstring): (F, y)."""
    x, u = data.x[:, 0], data.u[:, 0]
    r1, r2, b1, a1, a2 = gen.at(x, cfg)
    dev, cen = u - m, (u - m) ** 2 - s2
    qJ = d.dps * (dev * b1)[:, None] + 0.5 * d.d2ps * (dev * (a1 + 2 * a2 * m) + cen * a2)[:, None]
    F = math.exp(-rho * dt) * d.psn - d.ps - dt * qJ
    y = data.rdt - dt * ((r1 + 2 * r2 * m) * dev + r2 * cen)
    return F, y + dt * 0.5 * lam * np.log(2 * math.pi * math.e * s2)


def generator_coef(
    theta: np.ndarray, gen: Generator, cfg: Any, horizon: float | None
) -> Callable[[np.ndarray, tuple, np.ndarray], tuple[np.ndarray, np.ndarray]]:
    """B and C of the generator form at states and times, as a function
    (x, t, mean) -> (B, C), ``t`` a tuple holding the times on a finite horizon (module
    docstring)."""

    def coef(x: np.ndarray, t: tuple, mean: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        r1, r2, b1, a1, a2 = gen.at(x, cfg)
        Jx = in_time(dpsi(x, cfg), t, horizon, cfg) @ theta
        Jxx = in_time(d2psi(x, cfg), t, horizon, cfg) @ theta
        c = r2 + 0.5 * Jxx * a2
        return r1 + 2 * r2 * mean + Jx * b1 + 0.5 * Jxx * (a1 + 2 * a2 * mean), c

    return coef
