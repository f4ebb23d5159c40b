"""The transitions a learner has seen, and the polynomial features of states and actions."""

from __future__ import annotations

from functools import cache

import numpy as np

from ..errors import ParameterError

__all__ = [
    "MAX_TRANSITIONS",
    "Transitions",
    "check_budget",
    "quadratic_monomials",
    "sym_features",
    "sym_from",
]

#: The most environment steps a learner that keeps every transition may be asked for.
MAX_TRANSITIONS = 10**7


def check_budget(steps: int, n: int, m: int) -> None:
    """Refuse a budget whose transitions would not fit in memory in a reasonable way."""
    if steps > MAX_TRANSITIONS:
        gb = steps * (2 * n + m + 1) * 8 / 1e9
        raise ParameterError(
            "steps",
            f"must be at most {MAX_TRANSITIONS:.0e}: the learner keeps every transition, and "
            f"{steps:.3g} of them need {gb:.3g} GB; the learners reach the information bound's "
            "accuracy in far fewer (docs/learning.md)",
        )


class Transitions:
    """A growing buffer of transitions (x, u, r dt, x'), states (k, n) and actions (k, m).

    :meth:`add` appends a chunk in O(1); the arrays ``x``, ``u``, ``rdt``, ``xn`` are joined
    on first access after an addition (joining on every step would cost O(k^2) in all).
    """

    _names = ("x", "u", "rdt", "xn")

    def __init__(self, x: np.ndarray, u: np.ndarray, rdt: np.ndarray, xn: np.ndarray) -> None:
        self._chunks: dict[str, list[np.ndarray]] = {
            k: [np.asarray(a, float)] for k, a in zip(self._names, (x, u, rdt, xn))
        }

    @classmethod
    def empty(cls, n: int, m: int) -> Transitions:
        """An empty buffer for n states and m controls."""
        return cls(np.zeros((0, n)), np.zeros((0, m)), np.zeros(0), np.zeros((0, n)))

    def add(self, x: np.ndarray, u: np.ndarray, rdt: np.ndarray, xn: np.ndarray) -> None:
        """Append transitions: states (k, n), actions (k, m), rewards r dt (k,), next states."""
        for k, a in zip(self._names, (x, u, rdt, xn)):
            self._chunks[k].append(np.asarray(a, float))

    def _get(self, k: str) -> np.ndarray:
        c = self._chunks[k]
        if len(c) > 1:
            c[:] = [np.concatenate(c)]
        return c[0]

    x = property(lambda self: self._get("x"))
    u = property(lambda self: self._get("u"))
    rdt = property(lambda self: self._get("rdt"))
    xn = property(lambda self: self._get("xn"))

    def __len__(self) -> int:
        return sum(a.shape[0] for a in self._chunks["rdt"])


def sym_features(a: np.ndarray) -> np.ndarray:
    """The features of 1/2 a'Ka for symmetric K: (a_i a_j, times 1/2 on the diagonal), i <= j."""
    k = a.shape[-1]
    iu, ju = np.triu_indices(k)
    f = a[..., iu] * a[..., ju]
    return np.where(iu == ju, 0.5, 1.0) * f


def sym_from(theta: np.ndarray, k: int) -> np.ndarray:
    """The symmetric k x k matrix whose upper triangle (row by row) is ``theta`` (the last
    axis; leading axes give a stack of matrices)."""
    iu, ju = _triu(k)
    theta = np.asarray(theta, dtype=float)
    S = np.zeros(theta.shape[:-1] + (k, k))
    S[..., iu, ju] = theta
    S[..., ju, iu] = theta
    return S


@cache
def _triu(k: int) -> tuple[np.ndarray, np.ndarray]:
    iu, ju = np.triu_indices(k)
    iu.flags.writeable = ju.flags.writeable = False
    return iu, ju


def quadratic_monomials(z: np.ndarray) -> np.ndarray:
    """(1, z_i, z_i z_j for i <= j): the monomials of degree <= 2 of the rows of z (k, p)."""
    iu, ju = np.triu_indices(z.shape[1])
    return np.concatenate([np.ones((z.shape[0], 1)), z, z[:, iu] * z[:, ju]], axis=1)
