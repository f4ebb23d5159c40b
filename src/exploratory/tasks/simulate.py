"""The ``simulate`` task: the Monte Carlo value of a policy (its long-run average in the
ergodic setting), with the exact references where they exist."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

from ..errors import ParameterError
from ..hjb import solve_hjb
from ..model.expression_problem import is_expression_config, problem_from_expressions
from ..model.problem import LQProblem
from ..model.setting import Discounted, Ergodic, FiniteHorizon, registered
from ..options import SEED, count, option, positive, switch
from ..simulate import MCAverage, MCValue, mc_average, mc_value
from .config import load_policy, parse_state, problem_from

__all__ = ["SimulateSpec", "run_simulate"]

PATHS = count(1, "a whole number >= 1")


@dataclass
class SimulateSpec:
    """What ``exploratory simulate`` is given."""

    problem: dict[str, Any] = field(default_factory=dict)
    x0: str | None = option(None, "initial state (comma-separated for n > 1)")
    paths: int | None = option(
        None,
        "Monte Carlo paths (antithetic pairs: an even number; default 100000, or 1000 for an "
        "ergodic problem)",
        PATHS,
    )
    dt: float = option(0.01, "time step", positive)
    truncation: float | None = option(
        None,
        "the truncation T of a discounted problem's run (default: 12/rho); a finite-horizon "
        "problem runs to its own T",
        positive,
    )
    seed: int = option(0, "seed of the random streams (>= 0)", SEED)
    policy: str = option("optimal", "optimal | classical | POLICY.json")
    mode: str = option(
        "exploratory",
        "the exploratory SDE, or the sampled-action construction of Section 2",
        choices=("exploratory", "sampled"),
    )
    scheme: str = option("euler", "the time-stepping scheme", choices=("euler", "milstein"))
    threads: int | None = option(
        None, "threads (default: all cores; the result does not depend on it)", PATHS
    )
    no_antithetic: bool = option(False, "plain Monte Carlo (no antithetic pairs)", switch)
    workers: int | None = option(
        None,
        "shard the blocks over a Dask LocalCluster of this many workers (the same bits as the "
        "local run)",
        PATHS,
    )
    scheduler: str | None = option(None, "shard the blocks over this Dask scheduler")
    batches: int | None = option(
        None, "ergodic: batches per path (default 20)", count(2, "a whole number >= 2")
    )
    batch_time: float | None = option(
        None, "ergodic: batch length (default 10 relaxation times)", positive
    )
    burn_in: float | None = option(
        None, "ergodic: discarded start (default 20 relaxation times)", positive
    )
    richardson: bool = option(
        False,
        "where the discretisation bias is not known exactly, also run at 2 dt and extrapolate "
        "to dt -> 0 for an interval for V(x0)",
        switch,
    )
    horizon: float | None = option(None, "deprecated name of --truncation", positive)


def _value(p: Any, pol: Any, x0: Any, spec: SimulateSpec, progress: Any, domain=None) -> MCValue:
    for name in ("batches", "batch_time", "burn_in"):
        if getattr(spec, name) is not None:
            raise ParameterError(name, "is for an ergodic problem")
    if spec.horizon is not None and spec.truncation is not None:
        raise ParameterError("horizon", "is the deprecated name of truncation; give one of them")
    return mc_value(
        p, pol, x0,
        paths=100_000 if spec.paths is None else spec.paths,
        dt=spec.dt,
        truncation=spec.truncation if spec.horizon is None else spec.horizon,
        seed=spec.seed, mode=spec.mode, scheme=spec.scheme,
        antithetic=not spec.no_antithetic, threads=spec.threads, progress=progress,
        workers=spec.workers, scheduler=spec.scheduler, richardson=spec.richardson,
        **({} if domain is None else {"domain": domain}),
    )  # fmt: skip


def _average(p: LQProblem, pol: Any, x0: Any, spec: SimulateSpec, progress: Any) -> MCAverage:
    if spec.truncation is not None or spec.horizon is not None:
        given = "horizon" if spec.horizon is not None else "truncation"
        raise ParameterError(given, "an ergodic problem has none (see batch_time, burn_in)")
    if spec.workers is not None or spec.scheduler is not None:
        raise ParameterError("workers", "shard a discounted or finite-horizon estimate")
    return mc_average(
        p, pol, x0,
        paths=1000 if spec.paths is None else spec.paths,
        batches=20 if spec.batches is None else spec.batches,
        batch_time=spec.batch_time, burn_in=spec.burn_in, dt=spec.dt, seed=spec.seed,
        mode=spec.mode, scheme=spec.scheme, threads=spec.threads, progress=progress,
    )  # fmt: skip


#: The Monte Carlo estimate of each setting.
_SIMULATORS = {Discounted: _value, FiniteHorizon: _value, Ergodic: _average}


def _expression(spec: SimulateSpec, progress: Any) -> MCValue:
    """An expression problem of one state: its HJB optimum (``exploratory hjb``'s defaults)
    simulated, the HJB's v(x0) beside the estimate as the reference."""
    model, u = problem_from_expressions(spec.problem)
    if (model.n, model.m, model.d) != (1, 1, 1):
        raise ParameterError("states", "simulate takes an expression problem of one state, one "
                             "control and one Brownian motion (the HJB policy's)")  # fmt: skip
    if spec.policy != "optimal":
        raise ParameterError("policy", "an expression problem is simulated under its HJB "
                             "optimum: give optimal")  # fmt: skip
    if spec.x0 is None:
        raise ParameterError("x0", "missing: the initial state (--x0)")
    x0 = parse_state(spec.x0, model)
    sol = solve_hjb(model, u_grid=u)
    if not sol.x[0] < x0 < sol.x[-1]:
        raise ParameterError("x0", f"must lie in the HJB domain ({sol.x[0]:g}, {sol.x[-1]:g})")
    res = _value(model, sol.policy, x0, spec, progress, domain=(sol.x[0], sol.x[-1]))
    ref = {"route": "hjb", "value": sol.value_at(x0), "error_estimate": sol.error_estimate}
    return replace(res, reference=ref)


def run_simulate(spec: SimulateSpec, progress: Any = None) -> MCValue | MCAverage:
    """The Monte Carlo estimate; its ``to_dict()`` is the JSON output. An expression problem
    of one state is simulated under its HJB optimum (:func:`_expression`).

    Raises:
        ParameterError: a bad problem, policy, state or option (named).
        NotAdmissibleError: the policy's value is not finite.
    """
    if isinstance(spec.problem, dict) and is_expression_config(spec.problem):
        return _expression(spec, progress)
    p = problem_from(spec.problem)
    if spec.x0 is None:
        raise ParameterError("x0", "missing: the initial state (--x0)")
    pol = load_policy(spec.policy, p)
    x0 = parse_state(spec.x0, p)
    simulate = registered(_SIMULATORS, p.setting, "simulate")
    return simulate(p, pol, x0, spec, progress)
