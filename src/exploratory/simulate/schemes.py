"""Time-stepping schemes for SDEs, each declaring its orders (diffrax style).

A scheme advances dX = b(X) dt + sigma(X) dW by one step, given the Brownian increment. The
library's schemes:

=====================  ==========  ============  =================================================
scheme                 weak order  strong order  noise
=====================  ==========  ============  =================================================
:class:`EulerMaruyama`  1           0.5 (1.0 for  any
                                    additive)
:class:`Milstein`       1           1.0           scalar state, one Brownian motion (the seed's
                                                  sigma~ = sqrt(int sigma^2 pi du)); needs sigma'
=====================  ==========  ============  =================================================
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable

import numpy as np

from ..errors import ParameterError

__all__ = ["Scheme", "EulerMaruyama", "Milstein", "get_scheme"]

Field = Callable[[np.ndarray], np.ndarray]


class Scheme(ABC):
    """One step X_{k+1} = step(X_k, dt, dW) of a discretisation of dX = b dt + sigma dW."""

    name: str
    weak_order: float
    strong_order: float

    @abstractmethod
    def step(
        self,
        x: np.ndarray,
        dt: float,
        dW: np.ndarray,
        drift: Field,
        diffusion: Field,
        diffusion_dx: Field | None = None,
    ) -> np.ndarray:
        """Advance states ``x`` (paths, n) by ``dt`` with increments ``dW`` (paths, k).

        ``diffusion(x)`` returns (paths, n, k); ``diffusion_dx(x)`` (Milstein only, n = k = 1)
        returns d sigma / dx, shape (paths, 1, 1).
        """


class EulerMaruyama(Scheme):
    """X + b(X) dt + sigma(X) dW: weak order 1, strong order 0.5 (1.0 for additive noise)."""

    name = "euler"
    weak_order = 1.0
    strong_order = 0.5

    def step(
        self,
        x: np.ndarray,
        dt: float,
        dW: np.ndarray,
        drift: Field,
        diffusion: Field,
        diffusion_dx: Field | None = None,
    ) -> np.ndarray:
        return x + drift(x) * dt + np.einsum("...ij,...j->...i", diffusion(x), dW)


class Milstein(Scheme):
    """Euler plus 1/2 sigma sigma' (dW^2 - dt): weak order 1, strong order 1 (scalar noise)."""

    name = "milstein"
    weak_order = 1.0
    strong_order = 1.0

    def step(
        self,
        x: np.ndarray,
        dt: float,
        dW: np.ndarray,
        drift: Field,
        diffusion: Field,
        diffusion_dx: Field | None = None,
    ) -> np.ndarray:
        if x.shape[-1] != 1 or dW.shape[-1] != 1:
            raise ParameterError("scheme", "Milstein needs a scalar state and one Brownian motion")
        if diffusion_dx is None:
            raise ParameterError("scheme", "Milstein needs the derivative of the diffusion")
        s = diffusion(x)[..., 0, 0]
        ds = diffusion_dx(x)[..., 0, 0]
        w = dW[..., 0]
        return x + drift(x) * dt + (s * w + 0.5 * s * ds * (w * w - dt))[..., None]


_SCHEMES = {"euler": EulerMaruyama(), "milstein": Milstein()}


def get_scheme(scheme: str | Scheme) -> Scheme:
    """The scheme object for a name (``"euler"`` or ``"milstein"``) or a :class:`Scheme`."""
    if isinstance(scheme, Scheme):
        return scheme
    try:
        return _SCHEMES[scheme]
    except (KeyError, TypeError):
        raise ParameterError("scheme", f"must be 'euler' or 'milstein', got {scheme!r}") from None
