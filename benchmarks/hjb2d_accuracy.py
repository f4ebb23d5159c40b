"""The two-state HJB solver: error and time against the grid (a refinement table).

Run:  python benchmarks/hjb2d_accuracy.py
Writes benchmarks/results/hjb2d_accuracy.{json,md}.

Problems, each against its exact value function on the inner half of each axis:

* the coupled manufactured problem of ``testing.examples.manufactured_problem_2d`` (v* a
  quadratic plus a Gaussian bump times a sine; state- and control-dependent noise), on
  [-5, 5]^2; the error relative to max |v*| on the inner half;
* the two-state learning problem of ``testing.examples.learning_problems`` and a random LQ
  problem with two controls and two Brownian motions, on [-3, 3]^2, against the Riccati closed
  form (central differences and the quadratic far field are exact on a quadratic, so this is
  the solver's round-off).

Per grid: the relative error, the solver's own error estimate (``accuracy``'s second grid),
the steps and the wall time (one solve, without the estimate's second solve); per problem the
observed order, the slope of log error against log h over the grids.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _machine import code_commit, machine, save  # noqa: E402

from exploratory import LQProblem, solve  # noqa: E402
from exploratory.hjb import solve_hjb_2d  # noqa: E402
from exploratory.testing.examples import learning_problems, manufactured_problem_2d  # noqa: E402

RESULTS = Path(__file__).parent / "results"
GRIDS = (41, 61, 81, 121, 161)


def _row(model, box, K, exact) -> dict:
    t0 = time.perf_counter()
    sol = solve_hjb_2d(model, box, K, accuracy=None)
    seconds = time.perf_counter() - t0
    est = solve_hjb_2d(model, box, K, accuracy=np.inf).error_estimate
    X = np.stack(np.meshgrid(*sol.axes, indexing="ij"), -1)
    (a, b), (c, d) = box
    inner = (np.abs(X[..., 0] - (a + b) / 2) <= (b - a) / 4) & (
        np.abs(X[..., 1] - (c + d) / 2) <= (d - c) / 4
    )
    ex = exact(X)
    err = float(np.max(np.abs(sol.value - ex)[inner]) / max(1.0, np.max(np.abs(ex[inner]))))
    return {"points": K, "rel_error_inner": err, "error_estimate": est,
            "iterations": sol.iterations, "seconds": seconds}  # fmt: skip


def _lq_exact(p: LQProblem):
    sol = solve(p)
    return lambda X: sol.value(X.reshape(-1, 2)).reshape(X.shape[:-1])


def main() -> None:
    man, v_star = manufactured_problem_2d()
    lq1 = learning_problems()["2-state"]
    lq2 = LQProblem.random(2, 2, 2, seed=6)
    problems = {
        "manufactured": (man, ((-5.0, 5.0), (-5.0, 5.0)), v_star),
        "LQ, the 2-state learning problem": (
            lq1.as_diffusion(),
            ((-3.0, 3.0),) * 2,
            _lq_exact(lq1),
        ),
        "LQ, random, m = d = 2": (lq2.as_diffusion(), ((-3.0, 3.0),) * 2, _lq_exact(lq2)),
    }
    data: dict = {"code_commit": code_commit(), "machine": machine(), "problems": {}}
    for name, (model, box, exact) in problems.items():
        rows = [_row(model, box, K, exact) for K in GRIDS]
        h = [(box[0][1] - box[0][0]) / (r["points"] - 1) for r in rows]
        e = [max(r["rel_error_inner"], 1e-300) for r in rows]
        order = float(np.polyfit(np.log(h), np.log(e), 1)[0])
        data["problems"][name] = {"rows": rows, "order": order}
        print(name, f"order {order:.2f}", [f"{r['rel_error_inner']:.1e}" for r in rows], flush=True)
    lines = ["# The two-state HJB solver: error and time against the grid", "",
             f"`python benchmarks/hjb2d_accuracy.py` at {data['code_commit']}, "
             f"{data['machine']['date']}, {data['machine']['cpus']} CPUs.", ""]  # fmt: skip
    for name, d in data["problems"].items():
        lines += [f"## {name} (observed order {d['order']:.2f})", "",
                  "| points per axis | relative error, inner half | its estimate | steps "
                  "| seconds |",
                  "|---|---|---|---|---|"]  # fmt: skip
        lines += [f"| {r['points']} | {r['rel_error_inner']:.2e} | {r['error_estimate']:.2e} | "
                  f"{r['iterations']} | {r['seconds']:.2f} |" for r in d["rows"]]  # fmt: skip
        lines.append("")
    save(RESULTS / "hjb2d_accuracy", data, "\n".join(lines))


if __name__ == "__main__":
    main()
