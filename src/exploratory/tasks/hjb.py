"""The ``hjb`` task: the exploratory HJB equation of a scalar problem, solved on a grid."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import ParameterError
from ..hjb import HJBSolution, solve_hjb
from ..model.expression_problem import is_expression_config, problem_from_expressions
from ..model.problem import LQProblem
from ..options import count, number, option, positive

__all__ = ["HJBSpec", "run_hjb", "hjb_model"]


@dataclass
class HJBSpec:
    """What ``exploratory hjb`` is given: the model's configuration and the grid."""

    config: dict[str, Any] = field(default_factory=dict)
    domain: tuple[float, float] | None = option(
        None,
        "the truncated state domain (default: from a first pass, covering the optimal state's "
        "stationary law; docs/hjb.md)",
        number,
        nargs=2,
        metavar="LO HI",
    )
    points: int = option(1601, "grid nodes", count(5, "a whole number >= 5"))
    max_iter: int = option(
        200, "at most this many policy-iteration steps", count(1, "a whole number >= 1")
    )
    accuracy: float = option(
        1e-4,
        "the largest estimated error of v against the continuous problem (relative to "
        "max(1, max |v|) on the inner half, from a second grid); a coarser grid is refused",
        positive,
    )
    boundary: str = option(
        "auto",
        "the end condition: quadratic far field, or the equation at the end nodes (auto: "
        "quadratic for LQ keys, equation otherwise)",
        choices=("auto", "quadratic", "equation"),
    )


def hjb_model(spec: dict[str, Any]) -> tuple[Any, np.ndarray | None]:
    """(model, control grid) from an ``exploratory hjb`` config (``docs/hjb.md``): the LQ keys,
    or an expression problem (:mod:`~exploratory.model.expression_problem`) of one state.

    Raises:
        ParameterError: a config of no known form, LQ and expression keys mixed, or more than
            one state, control or Brownian motion.
    """
    if is_expression_config(spec):
        model, u = problem_from_expressions(spec)
        for key, v in (("states", model.n), ("controls", model.m), ("volatility", model.d)):
            if v != 1:
                raise ParameterError(
                    key, f"is {v}: the HJB solver takes one state, one control and one "
                    "Brownian motion (a two-dimensional solver is not built yet)",
                )  # fmt: skip
        return model, u
    p = LQProblem.from_dict(spec)
    if not p.is_scalar:
        raise ParameterError(
            "config", "the HJB solver takes scalar problems (one state, one control)"
        )
    return p, None


def run_hjb(spec: HJBSpec, progress: Any = None) -> HJBSolution:
    """The HJB solution; its ``to_dict()`` is the JSON output.

    Raises:
        ParameterError: no config, or a bad one.
        NotSolvableError: the iteration did not converge (the message says what to change).
    """
    if not spec.config:
        raise ParameterError("config", "--config FILE is required")
    model, u = hjb_model(spec.config)
    return solve_hjb(
        model, domain=spec.domain, points=spec.points, u_grid=u, boundary=spec.boundary,
        max_iter=spec.max_iter, progress=progress, accuracy=spec.accuracy,
    )  # fmt: skip
