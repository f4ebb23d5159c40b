"""SB3 SAC against the function-approximation q-learner (``learn/fa_q.py``) on problems beyond
LQ, with the matched objective, scored exactly on the HJB grid.

Run:  python benchmarks/sac_nonlinear.py [--problems 30,31,32] [--sac-steps 20000]
Writes benchmarks/results/sac_nonlinear.{json,md}.

Protocol. Problems 30, 31 and 32 of the nonlinear family (``testing.nonlinear_family``; one
double well, one cubic drift with control-dependent noise, one state-dependent volatility),
of the held-out ``confirm2`` split of ``fa_q_family.py``; neither learner was changed after
a run on them.

* **SAC** (``learn.sac.sac_learn``, extra ``sac``): SB3's SAC with its default MLP, on the
  single environment of the problem (``LQEnv(config, dt=0.05)``, episodes of 10 time units,
  X0 ~ U(-2, 2), action scale 20), gamma = e^{-rho dt} and the fixed entropy weight
  ent_coef = lam dt; one run per problem (seed = the problem), ``--sac-steps`` steps. Scored
  on the grid by the Gaussian policy with the network's pointwise mean and variance of
  u = 20 tanh(g) (``learn.sac.network_moments``, 2 000 draws at each grid node): its Gaussian
  projection, which is the network's policy where tanh is near linear.
* **fa_q**, both forms of q (``FAQConfig.q_form``), at 1 000, 2 000, 5 000, 10 000 and
  20 000 steps, 10 copies at dt = 0.05, two runs per budget (seeds 1000 * problem + 700 +
  run), the other settings the defaults.

Each policy's gap left is ``learn.grid_scoring.grid_score``'s E[V* - J] / E[V* - J0] over
X0 ~ U(-2, 2), V* the HJB optimum on 1 201 points of [-6, 6]. Per problem: SAC's gap at its
budget, each form's mean gap per budget, and the fewest steps of the budgets at which both of
a form's runs leave at most SAC's gap.

The issue's comparison is against SAC's gap at 500 000 steps. At the 55 steps per second
measured for SB3's SAC on this machine, that is 2.5 hours per run, beyond what this benchmark
runs; ``--sac-steps`` sets the budget, and the results file records it.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _machine import code_commit, machine, save  # noqa: E402

from exploratory.hjb import solve_hjb  # noqa: E402
from exploratory.learn.env import LQEnv, LQVectorEnv  # noqa: E402
from exploratory.learn.fa_q import FAQConfig, fa_q_learning  # noqa: E402
from exploratory.learn.grid_scoring import grid_score  # noqa: E402
from exploratory.learn.sac import SACConfig, network_moments, sac_learn  # noqa: E402
from exploratory.model.expression_problem import problem_from_expressions  # noqa: E402
from exploratory.testing.nonlinear_family import nonlinear_problem  # noqa: E402

RESULTS = Path(__file__).parent / "results"
BUDGETS = (1_000, 2_000, 5_000, 10_000, 20_000)
FORMS = ("free", "generator")


def _sac(cfg: dict, model, sol, seed: int, steps: int) -> dict:
    """SAC's run on the problem, scored by its Gaussian projection on the grid."""
    env = LQEnv(cfg, dt=0.05)
    t0 = time.process_time()
    res = sac_learn(env, SACConfig(steps=steps, seed=seed))
    cpu = time.process_time() - t0
    mean, var = network_moments(res.model, sol.x, env.action_scale, seed=seed)

    def m(x):
        return np.interp(x, sol.x, mean)

    def v(x):
        return np.interp(x, sol.x, var)

    score = grid_score(model, sol, m, v)
    return {"steps": steps, "gap": score.gap_left, "cpu_seconds": cpu,
            "variance_range": [float(var.min()), float(var.max())]}  # fmt: skip


def _fa_q(cfg: dict, model, sol, i: int) -> dict:
    """Both forms' gaps per budget, two runs each."""
    out: dict[str, dict[str, list[float]]] = {}
    for form in FORMS:
        out[form] = {}
        for steps in BUDGETS:
            gaps = []
            for r in range(2):
                fc = FAQConfig(steps=steps, seed=1000 * i + 700 + r, q_form=form)
                res = fa_q_learning(LQVectorEnv(10, cfg, dt=0.05), fc)
                gaps.append(grid_score(model, sol, res.mean, res.variance).gap_left)
            out[form][str(steps)] = gaps
            print(i, form, steps, [f"{g:.4f}" for g in gaps], flush=True)
    return out


def _fewest(per_budget: dict[str, list[float]], target: float) -> int | None:
    """The fewest budget steps at which every run's gap is in [0, target]."""
    ok = [int(s) for s, g in per_budget.items() if all(0 <= v <= target for v in g)]
    return min(ok) if ok else None


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--problems", default="30,31,32")
    ap.add_argument("--sac-steps", type=int, default=20_000)
    a = ap.parse_args()
    rows = []
    for i in (int(v) for v in a.problems.split(",")):
        cfg = nonlinear_problem(i)
        kind = cfg.pop("kind")
        model, _ = problem_from_expressions(cfg)
        sol = solve_hjb(model, domain=(-6, 6), points=1201)
        sac = _sac(cfg, model, sol, i, a.sac_steps)
        print(i, kind, "sac", sac, flush=True)
        fa = _fa_q(cfg, model, sol, i)
        fewest = {f: _fewest(fa[f], sac["gap"]) for f in FORMS}
        rows.append({"problem": i, "kind": kind, "sac": sac, "fa_q": fa, "fewest": fewest})
    data = {"code_commit": code_commit(), "machine": machine(), "sac_steps": a.sac_steps,
            "budgets": list(BUDGETS), "rows": rows}  # fmt: skip
    lines = [
        "# SAC against the function-approximation q-learner, problems beyond LQ", "",
        f"`python benchmarks/sac_nonlinear.py --problems {a.problems} --sac-steps {a.sac_steps}`"
        f" at {data['code_commit']}, {data['machine']['date']}. Gap left (exact, on the HJB "
        "grid); fa_q's is the mean of two runs; 'fewest' is the fewest of the budgets at "
        "which both runs leave at most SAC's gap.", "",
        "| problem | kind | SAC steps | SAC gap | SAC CPU s | form | "
        + " | ".join(f"{b // 1000}k" for b in BUDGETS) + " | fewest |",
        "|---|---|---|---|---|---|" + "---|" * len(BUDGETS) + "---|",
    ]  # fmt: skip
    for r in rows:
        for f in FORMS:
            gaps = " | ".join(f"{np.mean(r['fa_q'][f][str(b)]):.4f}" for b in BUDGETS)
            s = r["sac"]
            lines.append(f"| {r['problem']} | {r['kind']} | {s['steps']} | {s['gap']:.4f} | "
                         f"{s['cpu_seconds']:.0f} | {f} | {gaps} | {r['fewest'][f]} |")  # fmt: skip
    save(RESULTS / "sac_nonlinear", data, "\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
