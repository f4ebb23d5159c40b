"""q-learning with function approximation (``learn/fa_q.py``) on two one-state problems beyond
LQ, scored exactly against the HJB optimum: a development run, not a held-out one.

Run:  python benchmarks/fa_q_dev.py
Writes benchmarks/results/fa_q_dev.{json,md}.

q's free form (``FAQConfig.q_form = "free"``), the form these runs measured; the learner's
default is the generator form since. The problems (both development: the learner's safeguards
were set while looking at them): the Remark-1 example of ``tests/test_expressions.py`` and a
double well, dx = (x - x^3 + u) dt + 0.5 dW with r = -(x^2 + u^2)/2, rho = 1, lam = 0.1. Per
run (10 copies of the environment at dt = 0.05, seeds 0-5, 30 000 and 100 000 steps) the gap
left E[V* - J] / E[V* - J0] over X0 ~ U(-2, 2) (``learn.grid_scoring.grid_score``, the
trapezoidal rule on the grid): V* the HJB solution on 1 201 points of [-6, 6], J the learned
policy's value and J0 the trivial policy's (mean 0, the optimal variance), both by
``hjb.gaussian_policy_value`` on the same grid.
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from _machine import code_commit, machine, save  # noqa: E402

from exploratory.hjb import solve_hjb  # noqa: E402
from exploratory.learn.env import LQVectorEnv  # noqa: E402
from exploratory.learn.fa_q import FAQConfig, fa_q_learning  # noqa: E402
from exploratory.learn.grid_scoring import grid_score  # noqa: E402
from exploratory.model.expression_problem import problem_from_expressions  # noqa: E402
from exploratory.testing.examples import REMARK1_CONFIG  # noqa: E402

RESULTS = Path(__file__).parent / "results"
PROBLEMS = {
    "remark1": REMARK1_CONFIG,
    "double-well": {"drift": "x - x**3 + u", "volatility": "0.5",
                    "reward": "-(0.5*x**2 + 0.5*u**2)", "structure": "control-affine",
                    "rho": 1, "lam": 0.1},
}  # fmt: skip
BUDGETS, SEEDS = (30_000, 100_000), range(6)


def _gaps(spec: dict) -> list[dict]:
    model, _ = problem_from_expressions(spec)
    sol = solve_hjb(model, domain=(-6, 6), points=1201)
    rows = []
    for steps in BUDGETS:
        for seed in SEEDS:
            cfg = FAQConfig(steps=steps, seed=seed, q_form="free")  # the form it measured
            res = fa_q_learning(LQVectorEnv(10, spec, dt=0.05), cfg)
            gap = grid_score(model, sol, res.mean, res.variance).gap_left
            rows.append({"steps": steps, "seed": seed, "gap": gap})
            print(steps, seed, f"{gap:.4f}", flush=True)
    return rows


def main() -> None:
    data = {"code_commit": code_commit(), "machine": machine(),
            "problems": {k: _gaps(v) for k, v in PROBLEMS.items()}}  # fmt: skip
    lines = ["# q-learning with function approximation: a development run", "",
             f"`python benchmarks/fa_q_dev.py` at {data['code_commit']}, "
             f"{data['machine']['date']}. Gap left per run (seeds 0-5).", "",
             "| problem | steps | gaps | within 2 % |", "|---|---|---|---|"]  # fmt: skip
    for name, rows in data["problems"].items():
        for steps in BUDGETS:
            g = [r["gap"] for r in rows if r["steps"] == steps]
            ok = sum(0 <= v <= 0.02 for v in g)
            lines.append(f"| {name} | {steps} | {', '.join(f'{v:.4f}' for v in g)} | "
                         f"{ok} of {len(g)} |")  # fmt: skip
    save(RESULTS / "fa_q_dev", data, "\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
