"""The information bound of the scalar problem family: how often any learner can be within a
tolerance of the gap, at a given number of environment steps.

Run:  python benchmarks/information_bound.py --split test [--workers 2]
Writes benchmarks/results/information_bound_<split>.{json,md} (``--from-json`` rewrites the
.md from the .json). The split is one of
``problem_family.SPLIT``; the learners' shares are read from
``results/problem_family_<split>.json``, which ``problem_family.py`` writes.

**The fact it rests on** (derived in docs/learning.md, "The information bound"). A scalar
problem has one Brownian motion, and its drift is A x + B u and its noise sigma = C x + D u.
Move (A, B) along (C, D): (A, B) -> (A + a C, B + a D). The drift changes by a * sigma, so each
Euler transition's log-likelihood changes by a (dx - b dt) / sigma - a^2 dt / 2, whatever the
state and the action were. Over N transitions the log-likelihood in a is a S - a^2 T / 2 with
T = N dt: the Fisher information about a is T (dt per transition, 0 where sigma = 0), for every
behaviour policy, adaptive or not, and S - a T is exactly N(0, T). The data say nothing about a
that a Gaussian observation of a with variance 1 / T does not say, and no experiment design
changes that.

**What it computes**, per problem p of the split, at T = steps * dt:

* *plug-in*: the efficient estimate of a is a + Z / sqrt(T) with Z ~ N(0, 1), everything else
  known exactly; the share of Z for which the optimum of the estimated problem is within the
  tolerance on p. It is what an agent gets that knows every coefficient but a and uses the data
  efficiently; and, given each run's own Z (computed from the run's noise), which runs it fails.
* *Bayes estimate* (named a bound in earlier versions; it is not one): with a locally flat
  prior on a, the posterior after any data is
  N(a_hat, 1 / T), so no learner's chance of success exceeds
  E over a_hat of max over policies pi of P(a ~ N(a_hat, 1 / T): pi within the tolerance on
  p_a). The inner maximum is over every linear-Gaussian policy (mean gain, offset, variance),
  by Nelder-Mead from the three best of 21 estimated problems' optima; the outer mean is a
  three-node Gauss-Hermite rule in a_hat - a. A policy's success on p_a is the criterion of
  ``problem_family.py``: the gap left over X0 ~ U(-2, 2) and the gaps at x0 = -1 and +1 all
  within the tolerance. Where the trivial policy of p_a is not admissible (its gap undefined),
  the estimate counts a success. The maximum is local (Nelder-Mead from three starts) and the
  outer mean a three-node rule, so the figure approximates the best posterior rule's share
  from below and above; it is not a bound (the learners exceed it on the test split at 10k
  steps, 84.3 % against 79.8 %).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
from scipy.optimize import minimize

from exploratory.learn.limit import success_mass

sys.path.insert(0, str(Path(__file__).parent))
from _streams import run_seed  # noqa: E402
from problem_family import (  # noqa: E402
    DT,
    RESULTS,
    SCALAR_BUDGETS,
    SPLIT,
    _gap,
    _num,
    split_commit,
)

TOLERANCES = (1e-2, 2e-3)
#: The learning targets (docs/learning.md): the tolerance at each budget, where the Bayes
#: bound is computed.
TARGETS = {SCALAR_BUDGETS[0]: 1e-2, SCALAR_BUDGETS[1]: 2e-3}
Z_GRID = np.linspace(-5.0, 5.0, 201)  # a - a0 in units of 1 / sqrt(T): the plug-in's curve
BAYES_GRID = np.linspace(-6.0, 6.0, 81)  # the same, for the Bayes estimate's inner maximum
OUTER = np.polynomial.hermite_e.hermegauss(3)  # a_hat - a0, in the same units
X0_LOW, X0_HIGH = -2.0, 2.0


def shifted(p, a: float):
    """p with (A, B) moved by a (C, D): the direction the data identify least."""
    A, B, C, D = (float(np.ravel(getattr(p, k))[0]) for k in "ABCD")
    return p.replace(A=A + a * C, B=B + a * D)


class Scorer:
    """The worst of the three gaps of any policy on p_a, for a fixed set of shifts a: the gaps
    of ``exploratory.learn.scoring.score_policy`` (the same formulas, and equal to its result),
    with each p_a's optimum and trivial policy computed once instead of on every call."""

    def __init__(self, p, shifts: np.ndarray):
        from exploratory.errors import ExploratoryError
        from exploratory.learn.scoring import gap_ends
        from exploratory.lq import solve

        self.problems, self.ends = [], []
        self.cache: dict[bytes, np.ndarray] = {}  # worst gaps by policy, across searches
        for a in shifts:
            q = shifted(p, float(a))
            try:
                opt, ends = solve(q), gap_ends(q, X0_LOW, X0_HIGH)
            except ExploratoryError:  # no optimum, or no defined gap: counted as a success
                self.problems.append(None)
                self.ends.append(None)
                continue
            at = [(float(opt.value(x)), float(ends.evaluation.value(x))) for x in (-1.0, 1.0)]
            self.problems.append(q)
            self.ends.append((ends.optimal, ends.trivial, at))

    def worst(self, policy) -> np.ndarray:
        """The worst gap of ``policy`` on each p_a (0 where the gap is undefined)."""
        from exploratory.evaluate import evaluate_policy
        from exploratory.learn.scoring import uniform_moments

        out = np.zeros(len(self.problems))
        for i, (q, e) in enumerate(zip(self.problems, self.ends)):
            if q is None:
                continue
            ev = evaluate_policy(q, policy)
            if not ev.admissible:
                out[i] = np.inf
                continue
            vstar, j0, at = e
            j = ev.mean_value(*uniform_moments(q.n, X0_LOW, X0_HIGH))
            gaps = [(vstar - j) / (vstar - j0)]
            gaps += [(v - float(ev.value(x))) / (v - v0) for x, (v, v0) in zip((-1.0, 1.0), at)]
            out[i] = max(gaps)
        return out


def _policy(v: np.ndarray):
    from exploratory.model.policy import LinearGaussianPolicy

    return LinearGaussianPolicy(float(v[0]), float(v[1]), float(np.exp(v[2])))


def _vector(pol) -> np.ndarray:
    return np.array([pol.mean_gain.item(), pol.mean_offset.item(), np.log(pol.covariance.item())])


def best_policy_mass(scorer: Scorer, z: np.ndarray, tol: float, centre: float, starts) -> float:
    """max over linear-Gaussian policies of the N(centre, 1) mass of their success set."""
    cache: dict[bytes, np.ndarray] = scorer.cache

    def mass(v: np.ndarray) -> float:
        key = np.round(v, 12).tobytes()
        if key not in cache:
            cache[key] = scorer.worst(_policy(v))
        return success_mass(z, cache[key], tol, centre)

    best = 0.0
    for first in sorted(starts, key=mass)[-3:]:  # Nelder-Mead from the three best starts
        res = minimize(
            lambda v: -mass(v),
            first,
            method="Nelder-Mead",
            options={"xatol": 1e-4, "fatol": 1e-5, "maxiter": 200},
        )
        best = max(best, mass(first), -float(res.fun))
    return best


def problem_bound(job: tuple[int, int]) -> dict:
    """The plug-in curve and the Bayes estimate of one problem at one budget."""
    from exploratory.errors import ExploratoryError
    from exploratory.lq import solve
    from exploratory.testing.family import scalar_problem

    pseed, steps = job
    p = scalar_problem(pseed)
    T = steps * DT
    t0 = time.perf_counter()
    scorer = Scorer(p, BAYES_GRID / np.sqrt(T))
    # the plug-in: the optimum of p_{z / sqrt(T)}, scored on p
    truth = Scorer(p, np.zeros(1))
    optima, plug = [], []
    for z in Z_GRID:
        try:
            pol = solve(shifted(p, z / np.sqrt(T))).policy
        except ExploratoryError:
            optima.append(None)
            plug.append(np.inf)
            continue
        optima.append(pol)
        plug.append(float(truth.worst(pol)[0]))
    plug = np.array(plug)
    starts = [_vector(pol) for pol in optima[::10] if pol is not None]
    row: dict = {"problem": pseed, "steps": steps, "plug_in_curve": [_num(g) for g in plug]}
    for tol in TOLERANCES:
        row[f"plug_in_{tol:g}"] = success_mass(Z_GRID, plug, tol)
    nodes, weights = OUTER
    bound = [best_policy_mass(scorer, BAYES_GRID, TARGETS[steps], c, starts) for c in nodes]
    row["bayes"] = float(np.dot(weights, bound) / weights.sum())
    row["seconds"] = time.perf_counter() - t0
    return row


def run_z(job: tuple[int, int, int, bool]) -> dict:
    """The noise of a learner run: Z = sum of its normalised increments / sqrt(N), for the
    environment stream of (problem, learner seed, steps). The environment draws its noise in
    the same order whatever the policy, so this is the learners' Z too, up to the steps that
    left the observation box."""
    from exploratory.learn.collect import collect, explore, start
    from exploratory.learn.env import LQVectorEnv
    from exploratory.learn.transitions import Transitions
    from exploratory.lq import solve
    from exploratory.testing.family import scalar_problem

    pseed, seed, steps, own = job
    p = scalar_problem(pseed)
    env = LQVectorEnv(10, p, dt=DT)
    # the stream problem_family.py ran: the run's own (_streams), or the learner seed alone
    run = run_seed("problem_family", "scalar", pseed, seed) if own else seed
    ro, data = start(env, run), Transitions.empty(1, 1)
    collect(ro, explore(solve(p).policy, 1.0), steps, data)
    sig = p.diffusion(data.x, data.u)[:, 0, 0]
    xi = ((data.xn - data.x)[:, 0] - p.drift(data.x, data.u)[:, 0] * DT) / (sig * np.sqrt(DT))
    return {"problem": pseed, "seed": seed, "steps": steps, "z": float(xi.sum() / np.sqrt(xi.size))}


def _plug_in_at(data: dict) -> dict[tuple[int, int, int], float]:
    """The plug-in's worst gap at each run's own noise: (problem, seed, steps) -> gap."""
    curves = {(b["problem"], b["steps"]): b["plug_in_curve"] for b in data["bounds"]}
    out = {}
    for r in data["z"]:
        g = np.array([1e9 if v is None else v for v in curves[(r["problem"], r["steps"])]])
        out[(r["problem"], r["seed"], r["steps"])] = float(np.interp(r["z"], Z_GRID, g))
    return out


def share_table(data: dict, learned: list[dict]) -> list[str]:
    """Expected shares within each tolerance against the measured ones."""
    lines = [
        "| steps, tolerance | plug-in, expected share | Bayes estimate | q-learning, "
        "measured | actor-critic, measured | oracle, measured | target |",
        "|---|---|---|---|---|---|---|",
    ]
    for steps in SCALAR_BUDGETS:
        sel = [b for b in data["bounds"] if b["steps"] == steps]
        for tol in TOLERANCES:
            target = TARGETS[steps] == tol
            cells = [f"{np.mean([b[f'plug_in_{tol:g}'] for b in sel]):.1%}"]
            cells.append(f"{np.mean([b['bayes'] for b in sel]):.1%}" if target else "-")
            for alg in ("q-learning", "actor-critic", "oracle"):
                runs = [r for r in learned if r["learner"] == alg and r["steps"] == steps]
                ok = sum(_gap(r) <= tol for r in runs)
                cells.append(f"{ok}/{len(runs)} ({ok / max(1, len(runs)):.1%})")
            cells.append("≥ 99 %" if target else "-")
            lines.append(f"| {steps}, {tol:.1%} | " + " | ".join(cells) + " |")
    return lines


def run_table(data: dict, learned: list[dict]) -> list[str]:
    """Run by run at 1 %: the plug-in's verdict at the run's own Z against the learner's."""
    plug = _plug_in_at(data)
    lines = [
        "| steps | learner | both within | both outside | only the plug-in within | only the "
        "learner within |",
        "|---|---|---|---|---|---|",
    ]
    for steps in SCALAR_BUDGETS:
        for alg in ("q-learning", "actor-critic"):
            counts = np.zeros(4, int)
            for r in learned:
                if r["learner"] == alg and r["steps"] == steps:
                    plug_ok = plug[(r["problem"], r["seed"], steps)] <= 1e-2
                    counts[2 * (not plug_ok) + (not _gap(r) <= 1e-2)] += 1
            both, only_plug, only_learner, neither = counts
            lines.append(f"| {steps} | {alg} | {both} | {neither} | {only_plug} | {only_learner} |")
    return lines


def _rose(small: float, big: float) -> bool:
    """problem_family.py's criterion: more than 2x and more than 0.1 point worse."""
    return bool(big > 2 * small and big - small > 1e-3)


def more_data_table(data: dict, learned: list[dict]) -> list[str]:
    """Runs whose worst gap rose from the small to the large budget (same problem and seed),
    and how many of them the plug-in at the runs' own noise also rose on."""
    small, big = SCALAR_BUDGETS
    plug = _plug_in_at(data)
    pairs = sorted({(q, seed) for q, seed, _ in plug})
    plug_up = sum(_rose(plug[(*k, small)], plug[(*k, big)]) for k in pairs)
    lines = [
        f"| learner | runs that rose, {small} to {big} steps | of them, the plug-in at the same "
        "noise rose too |",
        "|---|---|---|",
        f"| plug-in at the runs' own noise | {plug_up} | - |",
    ]
    for alg in ("q-learning", "actor-critic", "oracle"):
        gap = {
            (r["problem"], r["seed"], r["steps"]): _gap(r) for r in learned if r["learner"] == alg
        }
        up = [k for k in pairs if _rose(gap[(*k, small)], gap[(*k, big)])]
        also = sum(_rose(plug[(*k, small)], plug[(*k, big)]) for k in up)
        lines.append(f"| {alg} | {len(up)} | {also} |")
    return lines


def z_table(data: dict) -> list[str]:
    """The runs' noise Z by learner seed (median over the problems)."""
    by_seed: dict[tuple[int, int], list[float]] = {}
    for r in data["z"]:
        by_seed.setdefault((r["seed"], r["steps"]), []).append(r["z"])
    lines = ["| seed | " + " | ".join(f"{s} steps" for s in SCALAR_BUDGETS) + " |"]
    lines.append("|---" * (1 + len(SCALAR_BUDGETS)) + "|")
    for seed in sorted({s for s, _ in by_seed}):
        cells = [f"{np.median(by_seed[(seed, st)]):+.2f}" for st in SCALAR_BUDGETS]
        lines.append(f"| {seed} | " + " | ".join(cells) + " |")
    return lines


def tables(data: dict, learned: list[dict]) -> list[str]:
    """The results file's tables."""
    return [
        *share_table(data, learned),
        "",
        "Run by run, at 1 %: the plug-in's verdict at each run's own noise Z against each "
        "learner's.",
        "",
        *run_table(data, learned),
        "",
        "More data: the runs whose worst gap rose by more than 2x and 0.1 point from "
        f"{SCALAR_BUDGETS[0]} to {SCALAR_BUDGETS[1]} steps (the same problem and seed), and "
        "how many of them the plug-in at the same runs' noise rose on too.",
        "",
        *more_data_table(data, learned),
        "",
        "The runs' noise Z by learner seed (median over the split's problems; the environment "
        "draws its normals in the same order on every problem, so a seed's Z is nearly the "
        "same on all of them):",
        "",
        *z_table(data),
    ]


def compute(split: str, workers: int) -> dict:
    """Every problem's bounds and every run's Z, with the machine stamp."""
    from _machine import machine

    from exploratory._progress import ProgressBar

    s = SPLIT[split]
    t0 = time.perf_counter()
    bjobs = [(q, st) for st in SCALAR_BUDGETS for q in s["scalar"]]
    family = RESULTS / f"problem_family_{split}.json"
    own = family.exists() and json.loads(family.read_text()).get("streams") == "run_seed"
    zjobs = [
        (q, seed, st, own) for st in SCALAR_BUDGETS for q in s["scalar"] for seed in s["seeds"]
    ]
    bounds = []
    with ProcessPoolExecutor(workers) as ex, ProgressBar("bounds", unit="problem") as bar:
        for row in ex.map(problem_bound, bjobs):
            bounds.append(row)
            bar(len(bounds), len(bjobs))
        zs = list(ex.map(run_z, zjobs, chunksize=8))
    return {
        "machine": machine(),
        "split": split,
        "split_commit": split_commit(split),
        "seconds": time.perf_counter() - t0,
        "bounds": bounds,
        "z": zs,
    }


def write(data: dict) -> str:
    """The results file's text, from the computed data and the learners' results file."""
    split, m, s = data["split"], data["machine"], SPLIT[data["split"]]
    learned_file = RESULTS / f"problem_family_{split}.json"
    learned = json.loads(learned_file.read_text())["learning"]
    learned = [r for r in learned if r["kind"] == "scalar" and r.get("variant") == "default"]
    head = [
        f"# The information bound, {split} split",
        "",
        f"`python benchmarks/information_bound.py --split {split}`: {m['platform']}, "
        f"{m['cpus']} CPUs, numpy {m['numpy']}, {m['date']}, {data['seconds']:.0f} s. Problems: "
        f"scalar seeds {s['scalar'].start}-{s['scalar'].stop - 1} of "
        f"`exploratory.testing.family` (the "
        f"split fixed at commit {data['split_commit'][:12]}); dt = {DT}; the learners' rows "
        f"from `{learned_file.name}` (learner seeds {', '.join(map(str, s['seeds']))}). A "
        "run is within a tolerance when the gap left over X0 ~ U(-2, 2) and the gaps at "
        "x0 = -1 and +1 all are. The plug-in and the Bayes estimate are expectations over the "
        "noise, exact up to the quadrature; the measured shares are over three learner seeds, "
        "whose noise every problem of the split shares (last table).",
        "",
    ]
    return "\n".join(head + tables(data, learned)) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--split", default="test", choices=sorted(SPLIT))
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument(
        "--from-json", action="store_true", help="rewrite the .md from the committed .json only"
    )
    args = ap.parse_args()
    out = RESULTS / f"information_bound_{args.split}.json"
    if args.from_json:
        data = json.loads(out.read_text())
    else:
        data = compute(args.split, args.workers)
        RESULTS.mkdir(exist_ok=True)
        out.write_text(json.dumps(data, indent=1))
    text = write(data)
    out.with_suffix(".md").write_text(text)
    print(text)


if __name__ == "__main__":
    main()
