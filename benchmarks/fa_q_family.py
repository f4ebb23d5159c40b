"""q-learning with function approximation (``learn/fa_q.py``) on a family of one-state problems
beyond LQ that it never saw (``testing/nonlinear_family.py``), scored exactly against the HJB
optimum.

Run:  python benchmarks/fa_q_family.py [--split test|confirm|confirm2|ergodic|finite|confirm3|
          finite2|ergodic2] [--runs 4] [--steps 100000] [--q-form free|generator]
Writes benchmarks/results/fa_q_family_<split>.{json,md}, or fa_q_family_<split>_generator
with ``--q-form generator``.

The splits, five problems of each kind (double well, cubic drift with control-dependent noise,
state-dependent volatility): ``test``, problems 0-14, fixed at the commit that added this
script, before its first run; its first run (with the development run's learner) prompted the
learner's weighted conditions and trust region, so it is development since. ``confirm``,
problems 15-29, fixed with that change, before the changed learner's first run on any split
(that first run was stopped half-way to change the score's quadrature, below, from the plain
mean over the nodes, first order, found by the check against the LQ moment equations; the
learner is unchanged, and the rerun gives every run its same stream). Its state-volatility
runs missed the target; the test split's (development) showed why: the policy beyond the
states the data cover stayed the first one. Holding the improvement constant beyond the
data's 3 % and 97 % quantiles (``FAQConfig.coverage``, chosen on the test split between 0.01
and 0.03: 59 of 60 runs within 2 % with each, the worst gap 0.081 with 0.01 and 0.024 with
0.03) changed the learner, so ``confirm`` is development too, and ``confirm2``, problems 30-44,
was fixed with that change, before the changed learner's first run on it.
Per problem, ``--runs`` runs (each its own stream: the learner's
seed 1000 * problem + run), 10 copies of the environment at dt = 0.05. The gap left per run is
``learn.grid_scoring.grid_score``'s E[V* - J] / E[V* - J0] over X0 ~ U(-2, 2) (the trapezoidal
rule on the grid): V* the HJB solution on 1 201 points of [-6, 6], J the learned policy's value
and J0 the trivial policy's (mean 0, the optimal variance), both by
``hjb.gaussian_policy_value`` on the same grid. The reference's own error is
the largest relative change of V* on [-2, 2] when the grid is doubled (2 401 points).

**The ergodic split**, ``ergodic``: problems 60-74, the family's terms without rho and with
``objective = "ergodic"``, fixed with the ergodic learner (the average in place of J's
constant), before its first run on any problem of the split; its development was on problems
0-5 of the (development) test split in their ergodic form. The protocol is the discounted
splits' (10 copies, dt = 0.05, the environment's default episodes, 10 time units in the ergodic
setting). The gap left per run is ``learn.grid_scoring.grid_average_score``'s
(beta* - beta) / (beta* - beta0) of the long-run average, against the ergodic HJB optimum on
801 points of [-8, 8], whose own error is the change of beta* when the grid is halved
(``exploratory learn``'s scoring, ``tasks.learn_diffusion.SETTINGS``).

**The finite-horizon split**, ``finite``: problems 75-89, the family's terms and rho on the
horizon T = 1 with the terminal reward h(x) = -x^2 / 2, fixed with the finite-horizon learner
(every feature times Legendre polynomials in t of degree 3), before its first run on any
problem of the split. Development was on problem 0 in that form (three seeds at 30 000 steps)
and on one hand-written double well (one run at 100 000), and changed nothing. The same
protocol; the gap left per run is that of the value at t = 0 over X0 ~ U(-2, 2)
(``learn.grid_scoring.grid_finite_score``), against the finite-horizon HJB optimum on 801
points of [-8, 8] and 200 time steps, whose own error is the largest change of v(0, .) on
[-2, 2] when the grid and the time step are both halved.

**The generator form's splits** (``--q-form generator``, q's u-part written through J's
derivatives, the rewards' u-part read off and the dynamics' fitted; ``learn/fa_generator.py``):
``confirm3``, problems 45-59 (discounted, kept unused for the next change of the discounted
learner), ``finite2``, problems 90-104 (the finite split's form), and ``ergodic2``, problems
105-119 (the ergodic split's form), all three fixed with the generator form, before its first
run on any of them. Its development: the fit from the optimum's own transitions on problems 1,
2, 4 and 5 (``fa_q_finite_diagnosis.py --q-form generator``), which prompted fitting the
dynamics' parts free of u on psi and their u-parts on (1, x, x^2), and problems 0-14 of the
(development) test split in the finite split's form, two runs each (seeds 1000 * problem + 500
+ run), beside the free form on the same streams. The same protocol.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _machine import code_commit, machine, save  # noqa: E402

from exploratory.hjb import solve_hjb  # noqa: E402
from exploratory.learn.env import LQVectorEnv  # noqa: E402
from exploratory.learn.fa_q import FAQConfig, fa_q_learning  # noqa: E402
from exploratory.learn.grid_scoring import grid_score  # noqa: E402
from exploratory.model.expression_problem import problem_from_expressions  # noqa: E402
from exploratory.tasks.learn_diffusion import setting_of  # noqa: E402
from exploratory.testing.nonlinear_family import nonlinear_problem  # noqa: E402

RESULTS = Path(__file__).parent / "results"
SPLITS = {"test": range(0, 15), "confirm": range(15, 30), "confirm2": range(30, 45),
          "ergodic": range(60, 75), "finite": range(75, 90), "confirm3": range(45, 60),
          "finite2": range(90, 105), "ergodic2": range(105, 120)}  # fmt: skip


def _ergodic(cfg: dict) -> dict:
    """The family's terms without rho, for the long-run average."""
    cfg = dict(cfg)
    cfg.pop("rho")
    return {**cfg, "objective": "ergodic"}


def _finite(cfg: dict) -> dict:
    """The family's terms and rho on [0, 1], with the terminal reward h(x) = -x^2 / 2."""
    return {**cfg, "horizon": 1.0, "terminal": "-0.5*x**2"}


#: The splits whose problems are the family's in another setting (module docstring).
SETTING_OF_SPLIT = {"ergodic": _ergodic, "finite": _finite, "ergodic2": _ergodic,
                    "finite2": _finite}  # fmt: skip


def _setting_rows(i: int, runs: int, steps: int, split: str, q_form: str) -> dict:
    """A problem's runs in the split's setting, scored as ``exploratory learn`` scores it
    (``tasks.learn_diffusion.SETTINGS``)."""
    cfg = nonlinear_problem(i)
    kind = cfg.pop("kind")
    cfg = SETTING_OF_SPLIT[split](cfg)
    how = setting_of(cfg)
    model, setting = how.read(cfg)
    sol, ref_err = how.optimum(model, setting)
    gaps = []
    for r in range(runs):
        res = fa_q_learning(LQVectorEnv(10, cfg, dt=0.05),
                            FAQConfig(steps=steps, seed=1000 * i + r, q_form=q_form))  # fmt: skip
        score = how.score(model, setting, sol, *how.policy(res))
        gaps.append(score.gap_left)
        print(i, kind, r, f"{gaps[-1]:.4f}", flush=True)
    return {"problem": i, "kind": kind, "config": cfg, "reference_error": ref_err,
            "trivial_gap": score.reference_regret, "gaps": gaps}  # fmt: skip


def _problem_rows(i: int, runs: int, steps: int, q_form: str) -> dict:
    cfg = nonlinear_problem(i)
    kind = cfg.pop("kind")
    model, _ = problem_from_expressions(cfg)
    sol = solve_hjb(model, domain=(-6, 6), points=1201)
    fine = solve_hjb(model, domain=(-6, 6), points=2401)
    x, inner = sol.x, np.abs(sol.x) <= 2
    ref_err = float(np.max(np.abs(np.interp(x, fine.x, fine.value) - sol.value)[inner])
                    / np.max(np.abs(sol.value[inner])))  # fmt: skip
    gaps = []
    for r in range(runs):
        res = fa_q_learning(LQVectorEnv(10, cfg, dt=0.05),
                            FAQConfig(steps=steps, seed=1000 * i + r, q_form=q_form))  # fmt: skip
        score = grid_score(model, sol, res.mean, res.variance)
        gaps.append(score.gap_left)
        print(i, kind, r, f"{gaps[-1]:.4f}", flush=True)
    return {"problem": i, "kind": kind, "config": cfg, "reference_error": ref_err,
            "trivial_gap": score.reference_regret, "gaps": gaps}  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--split", default="test", choices=tuple(SPLITS))
    ap.add_argument("--runs", type=int, default=4)
    ap.add_argument("--steps", type=int, default=100_000)
    ap.add_argument("--q-form", default="free", choices=("free", "generator"))
    a = ap.parse_args()
    if a.split in SETTING_OF_SPLIT:
        rows = [_setting_rows(i, a.runs, a.steps, a.split, a.q_form) for i in SPLITS[a.split]]
    else:
        rows = [_problem_rows(i, a.runs, a.steps, a.q_form) for i in SPLITS[a.split]]
    gaps = [g for r in rows for g in r["gaps"]]
    within = sum(0 <= g <= 0.02 for g in gaps)
    data = {"code_commit": code_commit(), "machine": machine(), "split": a.split,
            "q_form": a.q_form, "runs": a.runs, "steps": a.steps, "rows": rows,
            "within_2pct": within, "total": len(gaps)}  # fmt: skip
    flag = "" if a.q_form == "free" else f" --q-form {a.q_form}"
    lines = [
        f"# q-learning with function approximation on the nonlinear family, split {a.split}", "",
        f"`python benchmarks/fa_q_family.py --split {a.split} --runs {a.runs} --steps {a.steps}"
        f"{flag}` (q's {a.q_form} form) "
        f"at {data['code_commit']}, {data['machine']['date']}. Gap left per run; a run is "
        "within 2 % when its gap is in [0, 0.02] (a negative gap, which no policy has, is the "
        "grid evaluation failing and counts as a miss).", "",
        "| problem | kind | reference error | gaps | within 2 % |", "|---|---|---|---|---|",
    ]  # fmt: skip
    for r in rows:
        ok = sum(0 <= g <= 0.02 for g in r["gaps"])
        lines.append(
            f"| {r['problem']} | {r['kind']} | {r['reference_error']:.1e} | "
            + ", ".join(f"{g:.4f}" for g in r["gaps"])
            + f" | {ok} of {len(r['gaps'])} |"
        )
    lines += ["", f"Within 2 %: {within} of {len(gaps)} runs."]
    tag = "" if a.q_form == "free" else f"_{a.q_form}"
    save(RESULTS / f"fa_q_family_{a.split}{tag}", data, "\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
