"""Command line: ``exploratory solve | simulate | hjb | learn | emv | sweep | demo``.

Any bad input exits with code 2 and a one-line reason on stderr, never a traceback.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ._progress import ProgressBar
from .ergodic import ErgodicSolution
from .errors import ExploratoryError
from .evaluate import evaluate_policy
from .examples import DEMO
from .horizon import FiniteHorizonSolution
from .lq import ExploratorySolution, solve
from .policy import LinearGaussianPolicy, Policy, TimeVaryingPolicy
from .problem import LQ_KEYS, OBJECTIVES, SETTING_KEYS, LQProblem


class UsageError(Exception):
    """Bad command-line input: reported in one line, exit code 2."""


def load_config(path: str) -> dict[str, Any]:
    """Read a JSON or TOML problem file (by extension; otherwise JSON, then TOML)."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as e:
        raise UsageError(f"--config: cannot read {path}: {e.strerror}") from None
    if p.suffix.lower() == ".toml":
        return _toml(text, path)
    try:
        data = json.loads(text)
    except json.JSONDecodeError as e:
        if p.suffix.lower() == ".json":
            raise UsageError(f"--config: {path} is not valid JSON: {e}") from None
        data = _toml(text, path)
    if not isinstance(data, dict):
        raise UsageError(f"--config: {path} must hold one object of keys {', '.join(LQ_KEYS)}")
    return data


def _toml(text: str, path: str) -> dict[str, Any]:
    try:
        import tomllib
    except ModuleNotFoundError:  # Python 3.10
        import tomli as tomllib  # type: ignore[no-redef]
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise UsageError(f"--config: {path} is not valid TOML or JSON: {e}") from None


def problem_from_args(args: argparse.Namespace, default: dict[str, Any] | None = None) -> LQProblem:
    """The problem from --config and/or the scalar flags (flags override the file)."""
    spec: dict[str, Any] = dict(default or {})
    if args.config:
        spec = load_config(args.config)
    for k in LQ_KEYS + SETTING_KEYS:
        v = getattr(args, f"coef_{k}", None)
        if v is not None:
            spec[k] = v
    if not spec:
        raise UsageError("give --config FILE or every one of the flags --A ... --lam")
    return LQProblem.from_dict(spec)


def _add_problem_args(sp: argparse.ArgumentParser) -> None:
    sp.add_argument(
        "--config",
        metavar="FILE",
        help="JSON or TOML file with keys "
        + ", ".join(LQ_KEYS)
        + " and optionally objective, horizon, G, H",
    )
    g = sp.add_argument_group("scalar coefficients (override the file's values)")
    for k in LQ_KEYS:
        g.add_argument(f"--{k}", dest=f"coef_{k}", type=float, metavar="X", help=f"the scalar {k}")
    s = sp.add_argument_group("the setting (default: the discounted infinite horizon)")
    s.add_argument(
        "--objective",
        dest="coef_objective",
        choices=OBJECTIVES,
        help="discounted, finite-horizon (needs --T) or ergodic (no --rho)",
    )
    s.add_argument(
        "--T",
        dest="coef_horizon",
        type=float,
        metavar="T",
        help="the finite horizon T > 0 (the config key horizon)",
    )
    s.add_argument(
        "--G", dest="coef_G", type=float, metavar="X", help="terminal reward -(G x^2/2 + H x)"
    )
    s.add_argument("--H", dest="coef_H", type=float, metavar="X", help="see --G")


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.10g}"
    return np.array2string(np.asarray(v), precision=6, suppress_small=False)


def _solution_table(sol: ExploratorySolution) -> str:
    p = sol.problem
    rows = [
        ("problem", f"n={p.n}, m={p.m}, d={p.d}, rho={p.rho:g}, lam={p.lam:g}"),
        ("solved by", sol.theorem),
        ("k2", _fmt(sol.k2)),
        ("k1", _fmt(sol.k1)),
        ("k0", _fmt(sol.k0)),
        ("mean gain", _fmt(sol.policy.to_dict()["mean_gain"])),
        ("mean offset", _fmt(sol.policy.to_dict()["mean_offset"])),
        ("covariance", _fmt(sol.policy.to_dict()["covariance"])),
        ("exploration cost", _fmt(sol.exploration_cost)),
        ("closed-loop rate", _fmt(sol.closed_loop_rate) + "  (E|X|^2 growth rate - rho; < 0)"),
        ("classical k0", _fmt(sol.classical.k0)),
    ]
    c = sol.conditions
    rows.append(
        (
            "seed conditions",
            f"M>=0: {c.M_nonnegative}, N>0: {c.N_positive}, R^2<MN: {c.R2_below_MN}, "
            f"Assumption 3: {c.assumption_3}",
        )
    )
    for i, r in enumerate(sol.roots):
        mark = "taken" if i == sol.root_index else "     "
        rows.append((f"root {i + 1} ({mark})", f"k2 = {r.k2:.10g}: {r.status}"))
    return _table(rows)


def _table(rows: list[tuple[str, Any]]) -> str:
    """Two columns, the second's extra lines indented under its first."""
    w = max(len(a) for a, _ in rows)
    lines = []
    for a, b in rows:
        b_lines = str(b).splitlines() or [""]
        lines.append(f"{a:<{w}}  {b_lines[0]}")
        lines.extend(" " * (w + 2) + x for x in b_lines[1:])
    return "\n".join(lines)


def _ergodic_table(sol: ErgodicSolution) -> str:
    p, pol = sol.problem, sol.policy.to_dict()
    return _table(
        [
            ("problem", f"n={p.n}, m={p.m}, d={p.d}, ergodic (long-run average), lam={p.lam:g}"),
            ("average reward", _fmt(sol.average_reward) + "  (of r + lam H)"),
            ("bias k2", _fmt(sol.k2)),
            ("bias k1", _fmt(sol.k1)),
            ("mean gain", _fmt(pol["mean_gain"])),
            ("mean offset", _fmt(pol["mean_offset"])),
            ("covariance", _fmt(pol["covariance"])),
            ("exploration cost", _fmt(sol.exploration_cost) + "  (m lam / 2 per unit time)"),
            ("closed-loop rate", _fmt(sol.closed_loop_rate) + "  (E|X|^2 growth rate; < 0)"),
            ("classical average", _fmt(sol.classical.average_reward)),
        ]
    )


def _finite_table(sol: FiniteHorizonSolution) -> str:
    p = sol.problem
    head = _table(
        [
            (
                "problem",
                f"n={p.n}, m={p.m}, d={p.d}, T={p.horizon:g}, rho={p.rho:g}, lam={p.lam:g}",
            ),
            ("exploration cost", _fmt(sol.exploration_cost) + "  (over [0, T])"),
            (
                "v(0, x)",
                f"1/2 x'k2 x + k1'x + k0 with the t = 0 row; k0 classical "
                f"{sol.classical_k0[0]:.10g}",
            ),
        ]
    )
    rows = np.unique(np.linspace(0, len(sol.t) - 1, 6).round().astype(int))
    if p.is_scalar:
        cols = ("t", "k2", "k1", "k0", "mean gain", "mean offset", "variance")
        pol = sol.policy.to_dict()
        data = [sol.t, sol.k2, sol.k1, sol.k0]
        data += [np.asarray(pol[k]) for k in ("mean_gain", "mean_offset", "covariance")]
        lines = ["  ".join(f"{c:>12}" for c in cols)]
        lines += ["  ".join(f"{float(v[i]):>12.6g}" for v in data) for i in rows]
        return head + "\n" + "\n".join(lines)
    blocks = []
    for i in rows:
        pol = sol.policy.at(float(sol.t[i]))
        blocks.append(
            _table(
                [
                    (f"t = {sol.t[i]:.6g}: k2", _fmt(sol.k2[i])),
                    ("k1", _fmt(sol.k1[i])),
                    ("k0", _fmt(float(sol.k0[i]))),
                    ("mean gain", _fmt(pol.mean_gain)),
                    ("mean offset", _fmt(pol.mean_offset)),
                    ("covariance", _fmt(pol.covariance)),
                ]
            )
        )
    return head + "\n" + "\n".join(blocks)


def cmd_solve(args: argparse.Namespace) -> int:
    sol = solve(problem_from_args(args), points=args.points)
    if args.json:
        print(json.dumps(sol.to_dict(), indent=2))
    elif isinstance(sol, FiniteHorizonSolution):
        print(_finite_table(sol))
    elif isinstance(sol, ErgodicSolution):
        print(_ergodic_table(sol))
    else:
        print(_solution_table(sol))
    return 0


def _demo_states(p: LQProblem) -> np.ndarray:
    if p.is_scalar:
        return np.linspace(-3.0, 3.0, 13)
    rng = np.random.default_rng(0)
    return rng.uniform(-2.0, 2.0, size=(13, p.n))


def cmd_demo(args: argparse.Namespace) -> int:
    p = problem_from_args(args, DEMO)
    if not p.is_scalar:
        raise UsageError(
            "demo: the report is built for scalar problems; use `solve` for matrix ones"
        )
    sol = solve(p)
    xs = _demo_states(p)
    v = np.asarray(sol.value(xs))
    res = np.asarray(sol.hjb_residual(xs)) / np.maximum(1.0, np.abs(p.rho * v))
    ev = evaluate_policy(p, sol.policy)
    gap = np.asarray(ev.value(xs)) - v
    cl = evaluate_policy(p, sol.classical.policy)
    reward_only = evaluate_policy(p, sol.policy, include_entropy=False)
    cost = np.asarray(cl.value(xs)) - np.asarray(reward_only.value(xs))
    checks = {
        "hjb_residual_max_relative": float(np.max(np.abs(res))),
        "moment_value_minus_closed_form_max": float(np.max(np.abs(gap))),
        "exploration_cost_from_moments": [float(np.min(cost)), float(np.max(cost))],
        "exploration_cost_theorem_8": sol.exploration_cost,
    }
    report = None
    if not args.no_report:
        from .report import build_report

        with ProgressBar("demo", enabled=None if not args.json else False, unit="section") as bar:
            report = build_report(p, args.out, quick=args.quick, progress=bar)
    if args.json:
        out = {"problem": p.to_dict(), "solution": sol.to_dict(), "checks": checks}
        if report:
            out["report"] = str(report.path)
            out["figures"] = report.figures
            out["skipped"] = {
                sec.key: sec.numbers["skipped"]
                for sec in report.sections
                if "skipped" in sec.numbers
            }
        print(json.dumps(out, indent=2))
        return 0
    print("exploratory demo: the exploratory LQ problem of the seed, solved and checked\n")
    print(_solution_table(sol))
    print("\nchecks, at 13 states:")
    print(f"  HJB residual |rho v - sup_pi H| / max(1, |rho v|) <= {np.max(np.abs(res)):.2e}")
    print(f"  exact value of pi* from the moment equations - V(x): <= {np.max(np.abs(gap)):.2e}")
    print(
        f"  exploration cost V_cl - (V - entropy part), from the moment equations: "
        f"{np.min(cost):.12f} .. {np.max(cost):.12f}"
    )
    print(
        f"  Theorem 8 (m lam / (2 rho)):                                          "
        f"{sol.exploration_cost:.12f}"
    )
    if report:
        print(f"\nreport: {report.path.resolve()} ({report.seconds:.1f} s)")
        if not report.figures:
            print("  (no figures: matplotlib is missing; pip install 'exploratory[demo]')")
        for sec in report.sections:
            if "skipped" in sec.numbers:
                print(f"  not shown for this problem: {sec.key}: {sec.numbers['skipped']}")
    return 0


def _load_policy(arg: str, problem: LQProblem) -> Policy | TimeVaryingPolicy:
    if arg == "optimal":
        return solve(problem).policy
    if arg == "classical":
        sol = solve(problem)
        if isinstance(sol, FiniteHorizonSolution):
            return sol.classical_policy
        return sol.classical.policy
    try:
        with open(arg, encoding="utf-8") as fh:
            data = json.load(fh)
    except OSError as e:
        raise UsageError(f"--policy: cannot read {arg}: {e.strerror}") from None
    except json.JSONDecodeError as e:
        raise UsageError(f"--policy: {arg} is not valid JSON: {e}") from None
    if not isinstance(data, dict):
        raise UsageError(f"--policy: {arg} must hold a JSON object")
    if "t" in data:  # a time-dependent policy (the finite horizon's solve --json)
        if problem.objective != "finite-horizon":
            raise UsageError(f"--policy: {arg} is time-dependent; the problem has no horizon")
        tv = TimeVaryingPolicy.from_dict(data)
        if (tv.n, tv.m) != (problem.n, problem.m):
            raise UsageError(
                f"--policy: the policy is for n={tv.n}, m={tv.m}; the problem has n={problem.n}, "
                f"m={problem.m}"
            )
        return tv
    pol = LinearGaussianPolicy.from_dict(data)
    if (pol.n, pol.m) != (problem.n, problem.m) or pol.is_scalar != problem.is_scalar:
        raise UsageError(
            f"--policy: the policy is for n={pol.n}, m={pol.m}; the problem has n={problem.n}, "
            f"m={problem.m}"
        )
    return pol


def _parse_x0(text: str, problem: LQProblem) -> Any:
    try:
        vals = [float(v) for v in text.split(",")]
    except ValueError:
        raise UsageError(
            f"--x0: expected a number or comma-separated numbers, got {text!r}"
        ) from None
    if len(vals) != problem.n:
        raise UsageError(f"--x0: the problem has n = {problem.n} states, got {len(vals)} values")
    return vals[0] if problem.is_scalar else np.array(vals)


def cmd_simulate(args: argparse.Namespace) -> int:
    from .simulate import mc_value

    p = problem_from_args(args)
    pol = _load_policy(args.policy, p)
    x0 = _parse_x0(args.x0, p)
    if p.objective == "ergodic":
        return _simulate_ergodic(p, pol, x0, args)
    _only_ergodic(args)
    bar = ProgressBar("simulate", enabled=None if not args.json else False, unit="block")
    res = mc_value(
        p,
        pol,
        x0,
        paths=100_000 if args.paths is None else args.paths,
        dt=args.dt,
        horizon=args.horizon,
        seed=args.seed,
        mode=args.mode,
        scheme=args.scheme,
        antithetic=not args.no_antithetic,
        threads=args.threads,
        progress=bar,
        workers=args.workers,
        scheduler=args.scheduler,
    )
    bar.close()
    code = 130 if res.interrupted else 0  # Ctrl-C: the paths done are reported, then 130
    if args.json:
        print(json.dumps(res.to_dict(), indent=2))
        return code
    rows = [
        ("objective", res.objective),
        ("value (MC)", f"{res.value:.8g}  +/- {res.stderr:.2g} (1 s.e.)"),
        ("95% CI", f"[{res.ci[0]:.8g}, {res.ci[1]:.8g}]"),
        ("exact V(x0)", "n/a" if res.exact is None else f"{res.exact:.8g}  (moment equations)"),
        (
            "E[estimator]",
            "n/a"
            if res.discrete_exact is None
            else f"{res.discrete_exact:.8g}  (exact, same dt and scheme)",
        ),
        (
            "truncation",
            f"{res.truncation_error:.3g}  ({'exact' if res.truncation_exact else 'estimate'}"
            f", T = {res.horizon:g})",
        ),
        (
            "discretisation",
            "n/a"
            if res.discretisation_bias is None
            else f"{res.discretisation_bias:.3g}  (dt = {res.dt:g}, {res.scheme})",
        ),
        (
            "run",
            f"{res.paths} paths x {res.steps} steps, mode {res.mode}, backend {res.backend}, "
            f"{res.threads} threads, {res.seconds:.2f} s",
        ),
    ]
    if res.interrupted:
        rows.append(("interrupted", "by Ctrl-C: the figures above are of the paths done"))
    w = max(len(a) for a, _ in rows)
    print("\n".join(f"{a:<{w}}  {b}" for a, b in rows))
    return code


def _only_ergodic(args: argparse.Namespace) -> None:
    for flag in ("batches", "batch_time", "burn_in"):
        if getattr(args, flag) is not None:
            raise UsageError(f"--{flag.replace('_', '-')}: is for an ergodic problem")


def _simulate_ergodic(p: LQProblem, pol: Any, x0: Any, args: argparse.Namespace) -> int:
    from .simulate import mc_average

    if args.horizon is not None:
        raise UsageError("--horizon: an ergodic problem has none (see --batch-time, --burn-in)")
    if args.workers is not None or args.scheduler is not None:
        raise UsageError("--workers, --scheduler: shard a discounted or finite-horizon estimate")
    bar = ProgressBar("simulate", enabled=None if not args.json else False, unit="block")
    res = mc_average(
        p,
        pol,
        x0,
        paths=1000 if args.paths is None else args.paths,
        batches=20 if args.batches is None else args.batches,
        batch_time=args.batch_time,
        burn_in=args.burn_in,
        dt=args.dt,
        seed=args.seed,
        mode=args.mode,
        scheme=args.scheme,
        threads=args.threads,
        progress=bar,
    )
    bar.close()
    code = 130 if res.interrupted else 0
    if args.json:
        print(json.dumps(res.to_dict(), indent=2))
        return code
    rows = [
        ("objective", f"long-run average, {res.objective}"),
        ("average (MC)", f"{res.value:.8g}  +/- {res.stderr:.2g} (1 s.e., batch means)"),
        ("95% CI", f"[{res.ci[0]:.8g}, {res.ci[1]:.8g}]"),
        ("exact average", f"{res.exact:.8g}  (stationary moments)"),
        ("E[estimator]", f"{res.discrete_exact:.8g}  (exact, same dt and scheme)"),
        ("discretisation", f"{res.discretisation_bias:.3g}  (dt = {res.dt:g}, {res.scheme})"),
        (
            "batches",
            f"{res.batches} of {res.batch_time:.4g} per path after a burn-in of "
            f"{res.burn_in:.4g}; lag-1 correlation {res.lag1_correlation:.2f}",
        ),
        (
            "run",
            f"{res.paths} paths, mode {res.mode}, backend {res.backend}, {res.threads} "
            f"threads, {res.seconds:.2f} s",
        ),
    ]
    if res.interrupted:
        rows.append(("interrupted", "by Ctrl-C: the figures above are of the blocks done"))
    print(_table(rows))
    return code


def _hjb_model(spec: dict[str, Any]):
    """(model, u_grid) from an ``exploratory hjb`` config (see docs/hjb.md)."""
    from .problem import ControlLQProblem, diffusion_from_polynomials

    if {"r2", "r1", "r0"} & set(spec):
        return ControlLQProblem.from_polynomials(spec), None
    if "reward" in spec:
        spec = dict(spec)
        U = spec.pop("U", None)
        k = spec.pop("u_points", 801)
        if U is None:
            raise UsageError("config: a non-quadratic reward needs the control set 'U': [lo, hi]")
        if U == "R":
            U = [-10.0, 10.0]
        if not (isinstance(U, list) and len(U) == 2 and U[1] > U[0]):
            raise UsageError(f"config: 'U' must be [lo, hi] with lo < hi, or \"R\"; got {U!r}")
        return diffusion_from_polynomials(spec), np.linspace(float(U[0]), float(U[1]), int(k))
    p = LQProblem.from_dict(spec)
    if not p.is_scalar:
        raise UsageError("config: the HJB solver takes scalar problems (one state, one control)")
    return p, None


def cmd_hjb(args: argparse.Namespace) -> int:
    from .hjb import solve_hjb

    if not args.config:
        raise UsageError("--config FILE is required")
    model, u = _hjb_model(load_config(args.config))
    domain = None if args.domain is None else (args.domain[0], args.domain[1])
    bar = ProgressBar("hjb", enabled=None if not args.json else False, unit="step")
    try:
        sol = solve_hjb(
            model,
            domain=domain,
            points=args.points,
            u_grid=u,
            boundary=args.boundary,
            max_iter=args.max_iter,
            progress=bar,
        )
    finally:
        bar.close()
    if args.json:
        print(
            json.dumps(
                {
                    "x": sol.x.tolist(),
                    "value": sol.value.tolist(),
                    "mean": sol.mean.tolist(),
                    "variance": sol.variance.tolist(),
                    "residual": sol.residual,
                    "iterations": sol.iterations,
                    "hamiltonian": sol.hamiltonian,
                    "boundary": sol.boundary,
                    "max_peclet": sol.max_peclet,
                }
            )
        )
        return 0
    print(
        f"HJB solved on [{sol.x[0]:g}, {sol.x[-1]:g}] with {sol.x.size} points "
        f"({sol.hamiltonian} Hamiltonian, {sol.boundary} boundary): {sol.iterations} steps, "
        f"residual {sol.residual:.2e}, max Peclet {sol.max_peclet:.2f}"
    )
    print(f"{'x':>10} {'v(x)':>14} {'mean':>12} {'variance':>12}")
    for i in np.linspace(0, sol.x.size - 1, 11).astype(int):
        print(f"{sol.x[i]:10.4g} {sol.value[i]:14.8g} {sol.mean[i]:12.6g} {sol.variance[i]:12.6g}")
    return 0


ALGORITHMS = ("q-learning", "plug-in", "sac")


def _learner_options(args: argparse.Namespace) -> dict[str, Any]:
    """The q-learning settings given on the command line (``--rounds`` ... ``--increment``)."""
    from .learn.q_learning import config_fields

    given = {}
    for name, _, _ in config_fields():
        v = getattr(args, f"learner_{name}", None)
        if v is not None:
            given[name] = v
    return given


def _run_learner(p: LQProblem, args: argparse.Namespace, initial: LinearGaussianPolicy | None):
    """Run the learner ``--algorithm`` names, with a progress bar; returns its LearnResult."""
    with ProgressBar("learn", enabled=None if not args.json else False, unit="step") as bar:
        return _dispatch(p, args, initial, bar)


def _dispatch(p: LQProblem, args: argparse.Namespace, initial, bar: ProgressBar) -> Any:
    from .learn.env import LQVectorEnv
    from .learn.q_learning import QLearningConfig, q_learning

    options = _learner_options(args)
    if args.algorithm != "q-learning" and (options or initial is not None):
        given = [f"--{k.replace('_', '-')}" for k in options] + (
            ["--initial-policy"] if initial is not None else []
        )
        raise UsageError(f"{', '.join(given)}: only --algorithm q-learning takes these options")
    if args.algorithm == "sac":
        from .learn.sac import sac_learn

        try:
            return sac_learn(
                p, steps=args.steps, dt=args.dt, seed=args.seed, progress=bar, score_network=True
            )
        except ImportError as e:  # the 'sac' extra is missing
            raise UsageError(f"--algorithm sac: {e}") from None
    env = LQVectorEnv(10, p, dt=args.dt, horizon=args.horizon, action_scale=args.action_scale)
    if args.algorithm == "plug-in":
        from .learn.plug_in import PlugInConfig, plug_in

        return plug_in(env, PlugInConfig(steps=args.steps, seed=args.seed), progress=bar)
    cfg = QLearningConfig(steps=args.steps, seed=args.seed, **options)
    return q_learning(env, cfg, progress=bar, initial_policy=_as_matrix_policy(initial))


def _as_matrix_policy(pol: LinearGaussianPolicy | None) -> LinearGaussianPolicy | None:
    """The learners see shape-(1,) spaces also for a scalar problem: matrix-form policies."""
    if pol is None:
        return None
    return LinearGaussianPolicy(
        np.atleast_2d(pol.mean_gain), np.atleast_1d(pol.mean_offset), np.atleast_2d(pol.covariance)
    )


def _learn_report(p: LQProblem, res: Any, initial: LinearGaussianPolicy | None) -> dict[str, Any]:
    """The learned policy, its exact scores, and the learner's history, as JSON-ready data."""
    from .learn.scoring import score_policy

    pol = res.policy
    if p.is_scalar:  # the learner saw shape-(1,) spaces; report the scalar policy
        pol = LinearGaussianPolicy(
            float(pol.mean_gain[0, 0]), float(pol.mean_offset[0]), float(pol.covariance[0, 0])
        )
    sc = score_policy(p, pol, reference=_reference(p, initial))
    out = {
        **pol.to_dict(),
        "env_steps": res.env_steps,
        "algorithm": res.algorithm,
        "admissible": sc.admissible,
        "gap_left": sc.gap_left if sc.admissible else None,  # inf is not JSON
        "gap_reference": sc.reference,
        "gap_at": {str(k): (v if sc.admissible else None) for k, v in sc.gap_at.items()},
        "relative_regret": {str(k): v for k, v in sc.regret.items()},
        "gain_error": sc.gain_error,
        "offset_error": sc.offset_error,
        "variance_ratio": sc.variance_ratio,
        "optimal": solve(p).policy.to_dict(),
        "history": [e.to_dict() for e in res.history],
    }
    net = getattr(res, "network", None)  # SAC: the network itself, beside its fit
    if net is not None:
        out["network_gap_left"] = net.gap_left
        out["network_gap_left_se"] = net.se
    return out


def _reference(p: LQProblem, initial: LinearGaussianPolicy | None) -> LinearGaussianPolicy | None:
    """The gap's reference: N(0, Sigma*), or the initial policy where N(0, Sigma*) has no
    finite value."""
    if initial is None:
        return None
    from .learn.scoring import trivial_policy

    return None if evaluate_policy(p, trivial_policy(solve(p).policy)).admissible else initial


def cmd_learn(args: argparse.Namespace) -> int:
    try:
        from .learn.scoring import gap_ends
    except ImportError as e:  # gymnasium missing
        raise UsageError(
            f"learning needs the 'learn' extra ({e.name} is missing): "
            "pip install 'exploratory[learn]'"
        ) from None
    p = problem_from_args(args)
    if p.objective != "discounted":
        return _learn_setting(p, args)
    initial = None if args.initial_policy is None else _load_policy(args.initial_policy, p)
    if initial is not None and not isinstance(initial, LinearGaussianPolicy):
        raise UsageError("--initial-policy: must be a policy file (mean_gain, mean_offset, ...)")
    gap_ends(p, reference=_reference(p, initial))  # the scores must exist before learning
    res = _run_learner(p, args, initial)
    out = _learn_report(p, res, initial)
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        _print_learn(p, res, out, args.dt)
    return 0


#: The q-learning options the finite-horizon learner shares (FiniteQConfig's fields).
_FINITE_OPTIONS = ("rounds", "init_variance", "explore_variance", "max_kl")


def _learn_setting(p: LQProblem, args: argparse.Namespace) -> int:
    """``learn`` on a finite-horizon problem (finite_horizon_q_learning) or an ergodic one
    (q_learning with the average reward), scored exactly (score_setting)."""
    from .learn.env import LQVectorEnv
    from .learn.scoring import score_setting

    if args.algorithm != "q-learning":
        raise UsageError(
            f"--algorithm {args.algorithm}: the {p.objective} problem is learned by q-learning only"
        )
    options = _learner_options(args)
    initial = None if args.initial_policy is None else _load_policy(args.initial_policy, p)
    env = LQVectorEnv(10, p, dt=args.dt, horizon=args.horizon, action_scale=args.action_scale)
    score_setting(p, solve(p).policy, reference=_setting_reference(p, initial))  # defined?
    with ProgressBar("learn", enabled=None if not args.json else False, unit="step") as bar:
        res = _setting_learner(p, env, args, options, initial, bar)
    sc = score_setting(p, res.policy, reference=_setting_reference(p, initial))
    out = {
        "objective": p.objective,
        **res.policy.to_dict(),
        "env_steps": res.env_steps,
        "algorithm": res.algorithm,
        "gap_left": sc.gap_left if np.isfinite(sc.gap_left) else None,
        "gap_reference": sc.reference,
        ("value" if p.objective == "finite-horizon" else "average_reward"): sc.value,
        "optimal": sc.optimal,
        "history": [e.to_dict() for e in res.history],
    }
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    what = "E J(0, X0), X0 ~ U(-2, 2)" if p.objective == "finite-horizon" else "average reward"
    gap = "inf (not mean-square stable)" if out["gap_left"] is None else f"{sc.gap_left:.4%}"
    print(f"{res.algorithm}: {res.env_steps} environment steps at dt = {args.dt:g}")
    print(
        f"{what}: learned {sc.value:.8g}, optimal {sc.optimal:.8g}, reference "
        f"{sc.reference_value:.8g} ({sc.reference})"
    )
    print(f"gap left (optimal - learned)/(optimal - reference): {gap}")
    for e in res.history:
        if e.kind in ("growing", "no-gibbs", "refused", "escape", "uncertain", "interrupted"):
            print(f"  at {e.env_steps} steps, {e.kind}: {e.message}")
    return 0


def _setting_reference(p: LQProblem, initial: Any) -> Any:
    """The gap's reference: the trivial policy, or the initial policy of an ergodic problem
    whose trivial policy leaves the state mean-square unstable."""
    if initial is None or p.objective != "ergodic":
        return None
    from .learn.scoring import trivial_policy

    triv = trivial_policy(solve(p).policy)
    return None if evaluate_policy(p, triv).admissible else initial


def _setting_learner(p, env, args, options, initial, bar) -> Any:
    if p.objective == "ergodic":
        from .learn.q_learning import QLearningConfig, q_learning

        if initial is not None and not isinstance(initial, LinearGaussianPolicy):
            raise UsageError("--initial-policy: must be a stationary policy file")
        cfg = QLearningConfig(steps=args.steps, seed=args.seed, **options)
        return q_learning(env, cfg, progress=bar, initial_policy=_as_matrix_policy(initial))
    from .learn.finite_q import FiniteQConfig, finite_horizon_q_learning

    extra = sorted(set(options) - set(_FINITE_OPTIONS))
    if extra:
        flags = ", ".join(f"--{k.replace('_', '-')}" for k in extra)
        raise UsageError(f"{flags}: not a setting of the finite-horizon learner")
    if initial is not None and not isinstance(initial, TimeVaryingPolicy):
        raise UsageError("--initial-policy: a finite horizon needs a time-dependent policy file")
    cfg = FiniteQConfig(steps=args.steps, seed=args.seed, degree=args.degree, **options)
    return finite_horizon_q_learning(env, cfg, progress=bar, initial_policy=initial)


def _print_learn(p: LQProblem, res: Any, out: dict[str, Any], dt: float) -> None:
    """The human-readable form of ``exploratory learn``."""
    sol = solve(p)
    pol = LinearGaussianPolicy.from_dict(out)
    ev = evaluate_policy(p, pol)
    counts = (
        ", ".join(f"{k} {res.count(k)}" for k in sorted({e.kind for e in res.history})) or "none"
    )
    print(f"{res.algorithm}: {res.env_steps} environment steps at dt = {dt:g}; events: {counts}")
    for name, q in (("learned", pol), ("optimal", sol.policy)):
        if p.is_scalar:
            print(f"{name}  {q}")
            continue
        for part in ("mean_gain", "mean_offset", "covariance"):
            text = _fmt(q.to_dict()[part]).splitlines()
            print(f"{name}  {part:<12} {text[0]}")
            for line in text[1:]:
                print(" " * 22 + line)
    xs = [-2.0, -1.0, 0.0, 1.0, 2.0] if p.is_scalar else [np.full(p.n, v) for v in (-1.0, 0.0, 1.0)]
    print(f"{'x0':>12} {'J (learned, exact)':>20} {'V* (optimal)':>14} {'gap':>10}")
    for x in xs:
        j = ev.value(x) if ev.admissible else float("-inf")
        v = sol.value(x)
        label = f"{x:g}" if p.is_scalar else ",".join(f"{t:g}" for t in x)
        print(f"{label:>12} {j:20.8g} {v:14.8g} {v - j:10.3g}")
    gap = out["gap_left"]
    ref = out["gap_reference"]
    print(
        "gap left E[V* - J]/E[V* - J0] over X0 ~ U(-2, 2), J0 the value of "
        f"{ref}: {'inf (not admissible)' if gap is None else f'{gap:.4%}'}"
    )
    at = ", ".join(
        ("inf" if v is None else f"{v:.3%}") + f" at x0 = {float(k):+g}"
        for k, v in out["gap_at"].items()
    )
    print(f"gap at a state (V* - J)/(V* - J0): {at}")
    regret = ", ".join(
        f"{v:.3e} at x0 = {float(k):+g}" for k, v in out["relative_regret"].items()
    ) or ("undefined (the policy is not admissible: its value is -inf)")
    print(f"relative regret (V* - J)/|V*|: {regret}")
    print(
        f"parameter errors: |theta1 - theta1*| = {out['gain_error']:.3e}, "
        f"|theta2 - theta2*| = {out['offset_error']:.3e}, phi/phi* = {out['variance_ratio']:.4f}"
    )
    for e in res.history:
        if e.kind in (
            "retreat", "refused", "no-gibbs", "uncertain", "escape", "clipped", "interrupted"
        ):  # fmt: skip
            print(f"  at {e.env_steps} steps, {e.kind}: {e.message}")
    if "network_gap_left" in out:
        print(
            "SAC's policy is a network: the figures above are for its linear-Gaussian fit. "
            f"The network itself (Monte Carlo): gap left {out['network_gap_left']:.2%} +- "
            f"{out['network_gap_left_se']:.2%}"
        )


def _add_learner_options(lp: argparse.ArgumentParser) -> None:
    """One option per QLearningConfig field (but steps and seed), its help the field's
    docstring: the config is the command line, as in CleanRL."""
    from .learn.q_learning import config_fields

    g = lp.add_argument_group("q-learning settings (QLearningConfig)")
    for name, default, text in config_fields():
        if name in ("steps", "seed"):
            continue
        kw: dict[str, Any] = {"type": type(default), "metavar": "X"}
        if name == "increment":
            from .learn.critic import INCREMENTS

            kw = {"choices": INCREMENTS}
        g.add_argument(
            f"--{name.replace('_', '-')}",
            dest=f"learner_{name}",
            default=argparse.SUPPRESS,  # absent unless given; the default is the config's
            help=f"{text} (default: {default})",
            **kw,
        )


# argparse reads "-5e-1" as an option; a number in scientific notation is a value here
_NEGATIVE_NUMBER = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$")


class _Parser(argparse.ArgumentParser):
    """argparse with a one-line error (``prog: error: reason (see --help)``), exit code 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


class _Help(argparse.ArgumentDefaultsHelpFormatter):
    """Defaults shown after the help, unless the help states its own or there is none
    (``None``, or ``False`` for a switch)."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        d = action.default
        if "default" in text or d is None or d is False or d == argparse.SUPPRESS:
            return text
        return super()._get_help_string(action) or text


def _parser(parent: Any, name: str | None = None, **kw: Any) -> argparse.ArgumentParser:
    kw.setdefault("formatter_class", _Help)
    if parent is None:
        p = _Parser(**kw)
    else:
        p = parent.add_parser(name, **kw)
    p._negative_number_matcher = _NEGATIVE_NUMBER  # type: ignore[attr-defined]
    return p


def _count(least: int, what: str):
    """An argparse type: an integer >= least, also written 1e6 or 1_000_000."""

    def parse(text: str) -> int:
        try:
            v = float(text.replace("_", ""))
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
        if not (np.isfinite(v) and v == int(v) and v >= least):
            raise argparse.ArgumentTypeError(f"must be {what}, got {text!r}")
        return int(v)

    return parse


def _positive(text: str) -> float:
    """An argparse type: a finite number > 0."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (np.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text!r}")
    return v


SEED = _count(0, "an integer >= 0")


def _solve_parser(sub: Any) -> None:
    sp = _parser(sub, "solve", help="solve an LQ problem in closed form (Theorems 2, 4, 7, 8)")
    _add_problem_args(sp)
    sp.add_argument(
        "--points",
        type=_count(2, "a whole number >= 2"),
        default=101,
        help="points of the finite horizon's time grid (default 101)",
    )
    sp.add_argument("--json", action="store_true", help="print one JSON object")
    sp.set_defaults(func=cmd_solve)


def _simulate_parser(sub: Any) -> None:
    mp = _parser(sub, "simulate", help="Monte Carlo value of a policy, with error bars")
    _add_problem_args(mp)
    mp.add_argument("--x0", required=True, help="initial state (comma-separated for n > 1)")
    mp.add_argument(
        "--paths",
        type=_count(1, "a whole number >= 1"),
        default=None,
        help="Monte Carlo paths (antithetic pairs: an even number; default 100000, or 1000 "
        "for an ergodic problem)",
    )
    eg = mp.add_argument_group("an ergodic problem's long-run average")
    eg.add_argument("--batches", type=_count(2, "a whole number >= 2"), help="per path (20)")
    eg.add_argument("--batch-time", type=_positive, help="batch length (10 relaxation times)")
    eg.add_argument("--burn-in", type=_positive, help="discarded start (20 relaxation times)")
    mp.add_argument("--dt", type=_positive, default=0.01, help="time step")
    mp.add_argument(
        "--horizon",
        type=_positive,
        default=None,
        help="truncation horizon of a discounted problem (default: 12/rho); a finite-horizon "
        "problem runs to its --T",
    )
    mp.add_argument("--seed", type=SEED, default=0, help="seed of the random streams (>= 0)")
    mp.add_argument("--policy", default="optimal", help="optimal | classical | POLICY.json")
    mp.add_argument(
        "--mode",
        default="exploratory",
        choices=["exploratory", "sampled"],
        help="the exploratory SDE, or the sampled-action construction of Section 2",
    )
    mp.add_argument("--scheme", default="euler", choices=["euler", "milstein"], help="scheme")
    mp.add_argument(
        "--threads",
        type=_count(1, "a whole number >= 1"),
        default=None,
        help="threads (default: all cores; the result does not depend on it)",
    )
    mp.add_argument("--no-antithetic", action="store_true", help="plain Monte Carlo")
    dk = mp.add_mutually_exclusive_group()
    dk.add_argument("--workers", type=_count(1, "a whole number >= 1"), default=None,
                    help="shard the blocks over a Dask LocalCluster of this many workers (the "
                    "same bits as the local run)")  # fmt: skip
    dk.add_argument("--scheduler", metavar="ADDRESS", default=None,
                    help="shard the blocks over this Dask scheduler")  # fmt: skip
    mp.add_argument("--json", action="store_true", help="print one JSON object")
    mp.set_defaults(func=cmd_simulate)


def _hjb_parser(sub: Any) -> None:
    hp = _parser(sub, "hjb", help="solve the exploratory HJB equation numerically (1-D)")
    hp.add_argument(
        "--config",
        metavar="FILE",
        help="LQ keys, Remark-1 polynomials, or a polynomial (x, u) reward with a control set U "
        "(docs/hjb.md)",
    )
    hp.add_argument(
        "--domain",
        nargs=2,
        type=float,
        metavar=("LO", "HI"),
        default=None,
        help="the truncated state domain (default: from a first pass, covering the optimal "
        "state's stationary law; docs/hjb.md)",
    )
    hp.add_argument(
        "--points", type=_count(5, "a whole number >= 5"), default=1601, help="grid nodes"
    )
    hp.add_argument(
        "--max-iter",
        type=_count(1, "a whole number >= 1"),
        default=200,
        help="at most this many policy-iteration steps",
    )
    hp.add_argument(
        "--boundary",
        choices=("auto", "quadratic", "equation"),
        default="auto",
        help="the end condition: quadratic far field, or the equation at the end nodes "
        "(auto: quadratic for LQ keys, equation otherwise)",
    )
    hp.add_argument("--json", action="store_true", help="print x, value, mean, variance arrays")
    hp.set_defaults(func=cmd_hjb)


def _learn_parser(sub: Any) -> None:
    lp = _parser(sub, "learn", help="learn the optimal policy from the black-box environment")
    _add_problem_args(lp)
    lp.add_argument("--seed", type=SEED, default=0, help="seed of the run (>= 0)")
    lp.add_argument(
        "--steps", type=_count(100, "a whole number >= 100"), default=20_000,
        help="environment steps",
    )  # fmt: skip
    lp.add_argument("--dt", type=_positive, default=0.01, help="the environment's time step")
    lp.add_argument(
        "--algorithm",
        default="q-learning",
        choices=ALGORITHMS,
        help="q-learning (with --alpha < 1, the natural actor-critic; docs/learning.md)",
    )
    lp.add_argument(
        "--initial-policy",
        metavar="FILE",
        help="the first policy, a policy file (e.g. solve --json); it must be admissible, as "
        "Kleinman's policy iteration needs (default: N(0, init_variance))",
    )
    lp.add_argument(
        "--horizon", type=_positive, default=None, metavar="T",
        help="the environment's episode length (default: 1/rho; 10 for an ergodic problem; a "
        "finite-horizon problem's own T)",
    )  # fmt: skip
    lp.add_argument(
        "--degree", type=_count(1, "a whole number >= 1"), default=5,
        help="finite horizon: the degree in t of the critic's coefficients",
    )  # fmt: skip
    lp.add_argument(
        "--action-scale", type=_positive, default=20.0, metavar="S",
        help="the environment's action bound: u is clipped to [-S, S]",
    )  # fmt: skip
    _add_learner_options(lp)
    lp.add_argument("--json", action="store_true", help="print one JSON object")
    lp.set_defaults(func=cmd_learn)


def _demo_parser(sub: Any) -> None:
    dp = _parser(sub, "demo", help="solve and check the built-in problem (or --config FILE)")
    _add_problem_args(dp)
    dp.add_argument("--json", action="store_true", help="print the checks as JSON")
    dp.add_argument("--out", default="exploratory-report", help="folder of the HTML report")
    dp.add_argument("--quick", action="store_true", help="small budgets (for tests)")
    dp.add_argument("--no-report", action="store_true", help="only solve and check")
    dp.set_defaults(func=cmd_demo)


#: The mean-variance learners ``exploratory emv --algorithm`` runs.
EMV_ALGORITHMS = ("martingale", "plug-in", "emv")


def cmd_emv(args: argparse.Namespace) -> int:
    """Exploratory mean-variance portfolio selection: the closed form, a learner trained on
    ``--episodes`` market episodes, and both judged out of sample."""
    import time

    from .applications.emv import EMVProblem, solve_emv
    from .applications.emv_learn import out_of_sample
    from .applications.market import Market

    t0 = time.perf_counter()
    p = EMVProblem(mu=args.mu, sigma=args.sigma, r=args.r, x0=args.x0, z=args.z, T=args.T,
                   lam=args.lam)  # fmt: skip
    sol = solve_emv(p)
    market = Market(args.mu, args.sigma, args.r)
    train, test = np.random.SeedSequence(args.seed).spawn(2)
    learned, note = _emv_learner(p, market, args, np.random.default_rng(train))
    if learned is None:
        raise UsageError(f"--algorithm emv: {note}")
    oos = out_of_sample(p, market, learned, dt=args.dt, seed=np.random.default_rng(test))
    res = oos.to_dict()
    out = {
        "closed_form": {k: sol.to_dict()[k] for k in ("w", "terminal_mean", "terminal_variance")},
        "learned": {"w": learned.w, "gain": learned.gain, **res["learned"]},
        "omniscient": res["omniscient"],
        "exact": res["exact"],
        "algorithm": args.algorithm,
        "episodes": args.episodes,
        "test_episodes": res["test_episodes"],
        "seconds": time.perf_counter() - t0,
    }
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    cf, le, om = out["closed_form"], out["learned"], out["omniscient"]
    print(_table([
        ("market", f"mu={p.mu:g}, sigma={p.sigma:g}, r={p.r:g} (Sharpe ratio {p.sharpe:.4g})"),
        ("target", f"E[x_T] = z = {p.z:g} from x0 = {p.x0:g} over T = {p.T:g}, lam = {p.lam:g}"),
        ("closed form", f"w = {cf['w']:.6g}, Var(x_T) = {cf['terminal_variance']:.6g} "
         f"(frontier {sol.frontier_variance:.6g} + lam T/2)"),
        (f"learned ({args.algorithm})", f"w = {le['w']:.6g}, gain = {le['gain']:.6g}"),
        ("out of sample", f"E[x_T] = {le['terminal_mean']:.6g} +- {le['terminal_mean_se']:.2g}, "
         f"Var = {le['terminal_variance']:.4g}, Sharpe = {le['sharpe']:.4g}"),
        ("omniscient", f"E[x_T] = {om['terminal_mean']:.6g}, Var = {om['terminal_variance']:.4g}, "
         f"Sharpe = {om['sharpe']:.4g}  (same test paths)"),
        ("exact, learned", _moments_line(out["exact"]["learned"])),
        ("exact, omniscient", _moments_line(out["exact"]["omniscient"])),
        ("run", f"{args.episodes} training episodes, {res['test_episodes']} test episodes, "
         f"{out['seconds']:.2f} s"),
    ]))  # fmt: skip
    return 0


def _moments_line(m: dict[str, float]) -> str:
    return (
        f"E[x_T] = {m['terminal_mean']:.6g}, Var = {m['terminal_variance']:.4g}, "
        f"Sharpe = {m['sharpe']:.4g}  (exact, on the grid of dt)"
    )


def _emv_learner(p, market, args: argparse.Namespace, rng) -> tuple[Any, str]:
    """(the learned LinearPortfolio or None, why not)."""
    from .applications.emv_learn import plug_in
    from .applications.emv_martingale import martingale_learner
    from .applications.emv_wang_zhou import emv_algorithm

    kw = {"episodes": args.episodes, "dt": args.dt, "seed": rng}
    if args.algorithm == "martingale":
        return martingale_learner(p, market, half_life=args.half_life, **kw).policy, ""
    if args.algorithm == "plug-in":
        return plug_in(p, market, half_life=args.half_life, **kw), ""
    if args.half_life is not None:
        raise UsageError("--half-life: the EMV algorithm has no recency weighting; drop it")
    run = emv_algorithm(p, market, episodes=args.episodes, dt=args.dt, seed=rng)
    if run.policy is None:
        return None, (
            f"the EMV algorithm diverged at training episode {run.diverged} (phi = "
            f"{run.phi[0]:.3g}, {run.phi[1]:.3g}; its mean gain needs phi2 >= 0, and it cannot "
            "take the positive gain a market with mu < r needs; docs/emv.md)"
        )
    return run.policy, ""


def _emv_parser(sub: Any) -> None:
    ep = _parser(sub, "emv", help="exploratory mean-variance portfolio selection (Wang & Zhou)")
    for name, default, text in (
        ("mu", None, "the risky asset's drift"),
        ("sigma", None, "its volatility (> 0)"),
        ("r", None, "the riskless rate"),
        ("x0", 1.0, "initial wealth"),
        ("z", 1.4, "the target E[x_T]"),
        ("T", 1.0, "the horizon (> 0)"),
        ("lam", 2.0, "the temperature (> 0)"),
        ("dt", 1 / 252, "the rebalancing step (<= T)"),
    ):
        ep.add_argument(f"--{name}", type=float, required=default is None, default=default,
                        help=text)  # fmt: skip
    ep.add_argument("--episodes", type=_count(1, "a whole number >= 1"), default=20_000,
                    help="training episodes")  # fmt: skip
    ep.add_argument("--seed", type=SEED, default=0, help="seed of the training and test paths")
    ep.add_argument(
        "--algorithm",
        choices=EMV_ALGORITHMS,
        default="martingale",
        help="martingale (the library's q-learner with the Gaussian structure), plug-in "
        "(estimate mu, sigma; the classical optimum) or emv (Wang and Zhou's EMV algorithm); "
        "docs/emv.md",
    )
    ep.add_argument(
        "--half-life",
        type=_positive,
        default=None,
        help="weight training episode e by 2^(-(E - 1 - e)/half-life) (martingale, plug-in; "
        "for a drifting market); default: all episodes alike",
    )
    ep.add_argument("--json", action="store_true", help="print one JSON object")
    ep.set_defaults(func=cmd_emv)


def cmd_sweep(args: argparse.Namespace) -> int:
    """Run a sweep file's grid of commands into one CSV table (``exploratory.sweep``)."""
    from .sweep import load_sweep, run_sweep

    sweep = load_sweep(load_config(args.config))
    with ProgressBar("sweep", unit="run", delay=0.0) as bar:
        rows = run_sweep(sweep, args.out, workers=args.workers, scheduler=args.scheduler,
                         progress=bar)  # fmt: skip
    failed = sum(r.get("status") != "ok" for r in rows)
    print(f"{len(rows)} runs in {args.out}: {len(rows) - failed} ok, {failed} failed")
    return 0


def _sweep_parser(sub: Any) -> None:
    sp = _parser(sub, "sweep", help="run a grid of commands into one table (docs/sweeps.md)")
    sp.add_argument("--config", required=True, metavar="SWEEP", help="the sweep file (TOML or "
                    "JSON: command, [base], [grid])")  # fmt: skip
    sp.add_argument("--out", required=True, metavar="FILE.csv|FILE.parquet",
                    help="the table (.parquet needs the parquet extra); an existing one is "
                    "resumed: its finished rows are kept")  # fmt: skip
    g = sp.add_mutually_exclusive_group()
    g.add_argument("--workers", type=_count(1, "a whole number >= 1"), default=None,
                   help="run on a Dask LocalCluster of this many workers")  # fmt: skip
    g.add_argument("--scheduler", metavar="ADDRESS", default=None,
                   help="run on this Dask scheduler (e.g. tcp://head:8786)")  # fmt: skip
    sp.set_defaults(func=cmd_sweep)


def build_parser() -> argparse.ArgumentParser:
    """The ``exploratory`` command line: one sub-command per task."""
    from . import __version__

    ap = _parser(
        None,
        prog="exploratory",
        description="Exploratory (entropy-regularised) stochastic control: solve, check, demo.",
    )
    ap.add_argument("--version", action="version", version=f"exploratory {__version__}")
    sub = ap.add_subparsers(dest="command", required=True)
    for add in (
        _solve_parser, _simulate_parser, _hjb_parser, _learn_parser, _emv_parser,
        _sweep_parser, _demo_parser,
    ):  # fmt: skip
        add(sub)
    return ap


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``exploratory`` command; returns the exit code."""
    ap = build_parser()
    try:
        args = ap.parse_args(argv)
    except SystemExit as e:  # argparse already printed a one-line usage error
        return int(e.code or 0)
    try:
        return int(args.func(args))
    except BrokenPipeError:  # e.g. `exploratory hjb ... | head`: stop quietly
        sys.stdout = open(os.devnull, "w")  # noqa: SIM115
        return 0
    except (ExploratoryError, UsageError) as e:
        print(f"exploratory {args.command}: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:  # Ctrl-C where no partial result can be given
        print(f"\nexploratory {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
