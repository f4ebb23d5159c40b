"""The numerical HJB floor: the exploratory HJB equation solved on a grid (§3, Remark 1)."""

from .ergodic import ErgodicHJBSolution, gaussian_policy_average, solve_hjb_ergodic
from .ergodic2d import ErgodicHJB2DSolution, solve_hjb_2d_ergodic
from .finite import FiniteHJBSolution, gaussian_policy_value_finite, solve_hjb_finite
from .finite2d import FiniteHJB2DSolution, solve_hjb_2d_finite
from .solver import (
    HJBSolution,
    default_domain,
    gaussian_hamiltonian,
    gaussian_policy_value,
    quadrature_hamiltonian,
    solve_hjb,
)
from .solver2d import HJB2DSolution, gaussian_policy_value_2d, solve_hjb_2d

__all__ = [
    "HJBSolution",
    "ErgodicHJBSolution",
    "FiniteHJBSolution",
    "default_domain",
    "gaussian_hamiltonian",
    "gaussian_policy_value",
    "gaussian_policy_average",
    "gaussian_policy_value_finite",
    "gaussian_policy_value_2d",
    "quadrature_hamiltonian",
    "solve_hjb",
    "solve_hjb_ergodic",
    "solve_hjb_finite",
    "HJB2DSolution",
    "ErgodicHJB2DSolution",
    "FiniteHJB2DSolution",
    "solve_hjb_2d",
    "solve_hjb_2d_ergodic",
    "solve_hjb_2d_finite",
]
