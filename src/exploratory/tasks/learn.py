"""The ``learn`` task: a learner on the black-box environment of an LQ problem, scored exactly.

The learners of each setting (:data:`LEARNERS`): q-learning (and its damped form, the natural
actor-critic), the model-based plug-in and SAC in the discounted setting; q-learning with the
average reward in the ergodic one; the episodic q-learner on a finite horizon. Each takes an
environment and its config dataclass, whose fields are the command line's learner options.
The learned policy is then scored by :func:`~exploratory.learn.scoring.score_policy`, the same
figures in every setting.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from ..errors import ParameterError
from ..evaluate import evaluate_policy
from ..learn.fa_q import FAQConfig, fa_q_learning
from ..learn.finite_q import FiniteQConfig, finite_horizon_q_learning
from ..learn.plug_in import PlugInConfig, plug_in
from ..learn.q_learning import QLearningConfig, q_learning
from ..learn.result import LearnResult
from ..learn.sac import SACConfig, sac_learn, sac_policy_gap
from ..learn.scoring import Score, gap_ends, score_policy, trivial_policy
from ..lq import solve
from ..lq.solution import Solution, setting_dict
from ..model.expression_problem import is_expression_config
from ..model.policy import LinearGaussianPolicy, TimeVaryingPolicy
from ..model.problem import LQProblem
from ..model.setting import Discounted, Ergodic, FiniteHorizon, registered
from ..options import SEED, count, option, options_of, positive
from .config import load_policy, problem_from
from .learn_diffusion import DiffusionLearnReport, run_learn_diffusion

__all__ = ["LearnSpec", "LearnReport", "Learner", "LEARNERS", "run_learn", "learner_options"]

try:  # the environments need gymnasium (the learn extra)
    from ..learn.env import LQEnv, LQVectorEnv
except ModuleNotFoundError as _e:  # pragma: no cover - exercised without the extra
    if _e.name != "gymnasium":
        raise
    LQEnv = LQVectorEnv = None  # type: ignore[assignment,misc]


@dataclass(frozen=True)
class Learner:
    """A learner as the task runs it: its config dataclass, the function, whether it takes the
    batched environment (or a single one) and an initial policy, and whether its policy is a
    network scored by Monte Carlo beside its linear-Gaussian fit."""

    config: type
    run: Callable[..., LearnResult]
    batched: bool = True
    initial_policy: bool = False
    scores_network: bool = False


_Q = Learner(QLearningConfig, q_learning, initial_policy=True)

#: The learners of each setting, by their ``--algorithm`` name.
LEARNERS: dict[type, dict[str, Learner]] = {
    Discounted: {
        "q-learning": _Q,
        "plug-in": Learner(PlugInConfig, plug_in),
        "sac": Learner(SACConfig, sac_learn, batched=False, scores_network=True),
    },
    Ergodic: {"q-learning": _Q, "plug-in": Learner(PlugInConfig, plug_in)},
    FiniteHorizon: {
        "q-learning": Learner(FiniteQConfig, finite_horizon_q_learning, initial_policy=True),
        "plug-in": Learner(PlugInConfig, plug_in),
    },
}

#: The learners of a one-state expression problem (Remark 1's class), by ``--algorithm``.
EXPRESSION_LEARNERS: dict[str, Learner] = {"q-learning": Learner(FAQConfig, fa_q_learning)}

ALGORITHMS = ("q-learning", "plug-in", "sac")


def learner_options() -> dict[str, tuple[Any, str]]:
    """Every learner option (but steps and seed) of every learner: name -> (the option, its
    help for each learner config that has it, with the default), for the command line."""
    out: dict[str, tuple[Any, dict[str, list[str]]]] = {}
    choices: dict[str, dict[Any, None]] = {}
    tables = [(kind.name, table) for kind, table in LEARNERS.items()]
    for where, table in [*tables, ("expression problem", EXPRESSION_LEARNERS)]:
        for name, lr in table.items():
            for o in options_of(lr.config):
                if o.name in ("steps", "seed"):
                    continue
                text = f"{o.help} (default: {o.default})"
                out.setdefault(o.name, (o, {}))[1].setdefault(text, []).append(f"{name}, {where}")
                choices.setdefault(o.name, {}).update(dict.fromkeys(o.choices or ()))
    # one flag serves every learner that has the option: it takes any learner's choice, and
    # the learner run checks its own (``_config``)
    return {
        k: (replace(o, choices=tuple(choices[k]) or None),
            "; ".join(f"{'/'.join(who)}: {text}" for text, who in helps.items()))
        for k, (o, helps) in out.items()
    }  # fmt: skip


@dataclass
class LearnSpec:
    """What ``exploratory learn`` is given; ``options`` holds the learner's own settings (the
    fields of its config dataclass, e.g. ``alpha``)."""

    problem: dict[str, Any] = field(default_factory=dict)
    seed: int = option(0, "seed of the run (>= 0)", SEED)
    steps: int = option(20_000, "environment steps", count(100, "a whole number >= 100"))
    dt: float = option(0.01, "the environment's time step", positive)
    algorithm: str = option(
        "q-learning",
        "q-learning (with --alpha < 1, the natural actor-critic), plug-in or sac; docs/learning.md",
        choices=ALGORITHMS,
    )
    initial_policy: str | None = option(
        None,
        "the first policy, a policy file (e.g. solve --json); it must be admissible, as "
        "Kleinman's policy iteration needs (default: N(0, init_variance))",
        metavar="FILE",
    )
    episode: float | None = option(
        None,
        "the environment's episode length (default: 1/rho; 10 for an ergodic problem or SAC; a "
        "finite-horizon problem's own T)",
        positive,
        metavar="T",
    )
    action_scale: float = option(
        20.0, "the environment's action bound: u is clipped to [-S, S]", positive, metavar="S"
    )
    network_paths: int = option(
        4000,
        "SAC: Monte Carlo paths of the network's own score beside its linear-Gaussian fit's "
        "exact one (0 skips it)",
        count(0, "a whole number >= 0"),
    )
    horizon: float | None = option(None, "deprecated name of --episode", positive)
    options: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class LearnReport:
    """A learner's result and its exact score (``to_dict()`` is the JSON output)."""

    problem: LQProblem
    result: LearnResult
    score: Score
    optimum: Solution
    network: Any = None

    @property
    def policy(self) -> Any:
        """The learned policy in the problem's form (plain numbers for a scalar problem)."""
        return in_form(self.result.policy, self.problem)

    def to_dict(self) -> dict[str, Any]:
        """The same keys in every setting."""
        sc, ok = self.score, self.score.admissible
        out = {
            "setting": setting_dict(self.problem),
            **self.policy.to_dict(),
            "env_steps": self.result.env_steps,
            "algorithm": self.result.algorithm,
            "admissible": ok,
            "gap_left": sc.gap_left if ok else None,  # inf is not JSON
            "gap_reference": sc.reference,
            "gap_at": {str(k): (v if ok else None) for k, v in sc.gap_at.items()},
            "relative_regret": {str(k): v for k, v in sc.regret.items()},
            "gain_error": sc.gain_error,
            "offset_error": sc.offset_error,
            "variance_ratio": sc.variance_ratio,
            "value": sc.value if ok else None,
            "optimal_value": sc.optimal,
            "reference_value": sc.reference_value,
            "optimal": self.optimum.policy.to_dict(),
            "history": [e.to_dict() for e in self.result.history],
        }
        if self.network is not None:  # SAC: the network itself, beside its fit
            out["network_gap_left"] = self.network.gap_left
            out["network_gap_left_se"] = self.network.se
        return out


def in_form(policy: Any, problem: LQProblem) -> Any:
    """A learner's policy (matrix form: the environment's spaces have shape (1,) even for a
    scalar problem) in the problem's form."""
    if not problem.is_scalar:
        return policy
    if isinstance(policy, TimeVaryingPolicy):
        return TimeVaryingPolicy(
            policy.t, policy.mean_gain[:, 0, 0], policy.mean_offset[:, 0],
            policy.covariance[:, 0, 0],
        )  # fmt: skip
    return LinearGaussianPolicy(
        float(policy.mean_gain[0, 0]), float(policy.mean_offset[0]), float(policy.covariance[0, 0])
    )


def _matrix_form(policy: Any) -> Any:
    """A scalar policy as the learners see it: (1, 1) gains, shape-(1,) offsets."""
    if policy is None or isinstance(policy, TimeVaryingPolicy):
        return policy
    return LinearGaussianPolicy(
        np.atleast_2d(policy.mean_gain), np.atleast_1d(policy.mean_offset),
        np.atleast_2d(policy.covariance),
    )  # fmt: skip


def _initial(spec: LearnSpec, p: LQProblem, learner: Learner) -> Any:
    if spec.initial_policy is None:
        return None
    if not learner.initial_policy:
        raise ParameterError(
            "initial_policy", f"--algorithm {spec.algorithm} takes no initial policy"
        )
    pol = load_policy(spec.initial_policy, p, "initial_policy")
    time_varying = isinstance(p.setting, FiniteHorizon)
    if time_varying != isinstance(pol, TimeVaryingPolicy):
        need = "a time-dependent" if time_varying else "a stationary"
        raise ParameterError("initial_policy", f"the {p.setting.name} learner needs {need} policy")
    return pol


def _config(spec: LearnSpec, learner: Learner) -> Any:
    known = {o.name: o for o in options_of(learner.config)}
    extra = sorted(set(spec.options) - set(known) | ({"steps", "seed"} & set(spec.options)))
    if extra:
        raise ParameterError(
            ",".join(extra), f"is not an option of --algorithm {spec.algorithm} here"
        )
    values = {}
    for k, raw in spec.options.items():
        try:
            values[k] = known[k].value(raw)
        except ValueError as e:
            raise ParameterError(k, str(e)) from None
    return learner.config(steps=spec.steps, seed=spec.seed, **values)


def _reference(p: LQProblem, initial: Any) -> Any:
    """The gap's reference: N(0, Sigma*), or the initial policy where N(0, Sigma*) has no
    finite value."""
    if initial is None:
        return None
    return None if evaluate_policy(p, trivial_policy(solve(p).policy)).admissible else initial


def _env_kwargs(spec: LearnSpec) -> dict[str, Any]:
    if LQVectorEnv is None:
        raise ParameterError(
            "algorithm", "learning needs the 'learn' extra: pip install 'exploratory[learn]'"
        )
    if spec.horizon is not None and spec.episode is not None:
        raise ParameterError("horizon", "is the deprecated name of episode; give one of them")
    episode = spec.episode if spec.horizon is None else spec.horizon
    return {"dt": spec.dt, "episode": episode, "action_scale": spec.action_scale}


def _environment(spec: LearnSpec, p: LQProblem, learner: Learner) -> Any:
    kw = _env_kwargs(spec)
    episode = kw["episode"]
    if learner.batched:
        return LQVectorEnv(10, p, **kw)
    return LQEnv(p, **{**kw, "episode": 10.0 if episode is None else episode})


def run_learn(spec: LearnSpec, progress: Any = None) -> LearnReport:
    """Learn, then score exactly (module docstring).

    Raises:
        ParameterError: a bad problem, learner, option or budget (named); a learner's extra
            missing.
        NotAdmissibleError: the start, or every policy visited, is inadmissible.
    """
    if isinstance(spec.problem, dict) and is_expression_config(spec.problem):
        return _learn_expression(spec, progress)
    p = problem_from(spec.problem)
    table = registered(LEARNERS, p.setting, "learn")
    if spec.algorithm not in table:
        raise ParameterError(
            "algorithm",
            f"the {p.setting.name} problem is learned by {', '.join(table)}; got {spec.algorithm}",
        )
    learner = table[spec.algorithm]
    initial = _initial(spec, p, learner)
    cfg = _config(spec, learner)
    reference = _reference(p, initial)
    gap_ends(p, reference=reference)  # the scores must exist before learning
    env = _environment(spec, p, learner)
    kwargs = {"initial_policy": _matrix_form(initial)} if learner.initial_policy else {}
    try:
        res = learner.run(env, cfg, progress, **kwargs)
    except ImportError as e:  # SAC's extra
        raise ParameterError("algorithm", str(e)) from None
    policy = in_form(res.policy, p)
    score = score_policy(p, policy, reference=reference)
    net = None
    if learner.scores_network and spec.network_paths:
        net = sac_policy_gap(res.model, p, action_scale=env.action_scale, paths=spec.network_paths)
    return LearnReport(p, res, score, solve(p), net)


def _learn_expression(spec: LearnSpec, progress: Any) -> DiffusionLearnReport:
    """An expression problem: its learner (:data:`EXPRESSION_LEARNERS`), scored on the HJB
    grid (:mod:`.learn_diffusion`)."""
    if spec.algorithm not in EXPRESSION_LEARNERS:
        raise ParameterError(
            "algorithm", f"an expression problem is learned by {', '.join(EXPRESSION_LEARNERS)} "
            f"(function approximation); got {spec.algorithm}",
        )  # fmt: skip
    if spec.initial_policy is not None:
        raise ParameterError("initial_policy", "an expression problem's learner takes no "
                             "initial policy")  # fmt: skip
    learner = EXPRESSION_LEARNERS[spec.algorithm]
    cfg = _config(spec, learner)
    kw = _env_kwargs(spec)
    return run_learn_diffusion(
        spec.problem, learner.run, cfg, lambda c: LQVectorEnv(10, c, **kw), progress
    )
