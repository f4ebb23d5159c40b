"""The linear features of the function-approximation q-learner (``fa_q.py``), one state, and
their derivatives: psi for J, phi for q's u-part and for the fitted dynamics, each multiplied
on a finite horizon by the Legendre polynomials in t; and the least-squares fit of the drift
and the noise from the transitions, in the Remark-1 class of the seed (drift linear in u,
sigma^2 quadratic in u).

psi = (1, x, x^2, Gaussian bumps at ``centres`` equally spaced points of [lo, hi] with width
``width``), phi = (1, x, the same bumps). The configuration is any object with the fields
``centres``, ``lo``, ``hi``, ``width`` and ``time_degree`` (``fa_q.FAQConfig``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from .transitions import Transitions

#: A family of features: (states (k,), configuration) -> (k, features).
Features = Callable[[np.ndarray, Any], np.ndarray]

__all__ = ["Design", "design", "dpsi", "d2psi", "dynamics_fit", "in_time", "kron", "legendre",
           "phi", "psi", "quadratic"]  # fmt: skip


def _centres(cfg: Any) -> np.ndarray:
    return np.linspace(cfg.lo, cfg.hi, cfg.centres)


def bumps(x: np.ndarray, cfg: Any) -> np.ndarray:
    """The Gaussian bumps at the states ``x`` (k,), (k, centres)."""
    return np.exp(-0.5 * ((x[:, None] - _centres(cfg)[None, :]) / cfg.width) ** 2)


def psi(x: np.ndarray, cfg: Any) -> np.ndarray:
    """J's features (1, x, x^2, bumps)."""
    return np.column_stack([np.ones_like(x), x, x * x, bumps(x, cfg)])


def phi(x: np.ndarray, cfg: Any) -> np.ndarray:
    """q's and the dynamics' features (1, x, bumps)."""
    return np.column_stack([np.ones_like(x), x, bumps(x, cfg)])


def dpsi(x: np.ndarray, cfg: Any) -> np.ndarray:
    """d psi / dx."""
    b = bumps(x, cfg) * (-(x[:, None] - _centres(cfg)[None, :]) / cfg.width**2)
    return np.column_stack([np.zeros_like(x), np.ones_like(x), 2 * x, b])


def d2psi(x: np.ndarray, cfg: Any) -> np.ndarray:
    """d^2 psi / dx^2."""
    z = (x[:, None] - _centres(cfg)[None, :]) / cfg.width
    return np.column_stack([np.zeros_like(x), np.zeros_like(x), 2 + 0 * x,
                            bumps(x, cfg) * (z * z - 1) / cfg.width**2])  # fmt: skip


def legendre(t: np.ndarray, T: float, cfg: Any) -> np.ndarray:
    """The Legendre polynomials of degrees 0..``time_degree`` in t on [0, T], (k, degree + 1)."""
    return np.polynomial.legendre.legvander(2.0 * np.asarray(t, float) / T - 1.0, cfg.time_degree)


def kron(L: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Row by row, every product of a time polynomial and a state feature."""
    return (L[:, :, None] * F[:, None, :]).reshape(F.shape[0], -1)


def in_time(F: np.ndarray, t: tuple, horizon: float | None, cfg: Any) -> np.ndarray:
    """State features ``F`` at states and times: as they are, or on a finite ``horizon`` times
    the time polynomials at ``t[0]`` (``t`` the tuple of times the policies take)."""
    return F if horizon is None else kron(legendre(t[0], horizon, cfg), F)


@dataclass(frozen=True)
class Design:
    """The features at a batch of transitions: J's at x and at x' (``psn``, 0 after a finite
    horizon's last step), J's first and second derivatives at x, q's at x (each multiplied by
    the time polynomials on a finite horizon), and ``live``, the transitions that are not a
    finite horizon's last step."""

    ps: np.ndarray
    psn: np.ndarray
    dps: np.ndarray
    d2ps: np.ndarray
    ph: np.ndarray
    live: np.ndarray


def design(data: Transitions, dt: float, cfg: Any, horizon: float | None) -> Design:
    """The :class:`Design` of ``data``; on a finite ``horizon`` the observations carry t as
    their last entry."""
    x, xn = data.x[:, 0], data.xn[:, 0]
    if horizon is None:
        live = np.ones(x.shape, bool)
        return Design(psi(x, cfg), psi(xn, cfg), dpsi(x, cfg), d2psi(x, cfg), phi(x, cfg), live)
    t, tn = data.x[:, 1], data.xn[:, 1]
    L, live = legendre(t, horizon, cfg), tn < horizon - 0.5 * dt
    psn = kron(legendre(tn, horizon, cfg), psi(xn, cfg)) * live[:, None]
    return Design(kron(L, psi(x, cfg)), psn, kron(L, dpsi(x, cfg)), kron(L, d2psi(x, cfg)),
                  kron(L, phi(x, cfg)), live)  # fmt: skip


def quadratic(x: np.ndarray, cfg: Any = None) -> np.ndarray:
    """(1, x, x^2): the generator form's features of the u-parts (``fa_generator``)."""
    return np.column_stack([np.ones_like(x), x, x * x])


def dynamics_fit(data: Transitions, dt: float, cfg: Any, base: Features = phi,
                 ubase: Features = phi) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """The drift dx/dt regressed on (base(x), ubase(x) u), and the squared residual / dt on
    (base(x), ubase(x) u, ubase(x) u^2): their coefficient vectors, whose last j and 2j
    entries (j the length of ubase) are the u-parts; the Remark-1 class's drift is linear and
    its sigma^2 quadratic in u, both taken as not depending on t. The parts free of u are
    fitted on ``base`` (phi, or psi, which also holds x^2): where they are outside its span,
    the misfit leaks into the u-parts through the correlation of the actions with the
    states."""
    x, u, dx = data.x[:, 0], data.u[:, 0], data.xn[:, 0] - data.x[:, 0]
    ph, b0 = ubase(x, cfg), base(x, cfg)
    D = np.hstack([b0, ph * u[:, None]])
    b, *_ = np.linalg.lstsq(D, dx / dt, rcond=None)
    e = dx - dt * (D @ b)
    S = np.hstack([D, ph * (u * u)[:, None]])
    s, *_ = np.linalg.lstsq(S, e * e / dt, rcond=None)
    return b, s
