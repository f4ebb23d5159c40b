"""The two-state HJB solver's policy simulated (``docs/hjb.md``): Monte Carlo of the returned
Gibbs policy on the coupled manufactured problem, against its known value, an independent
route to the solver's value.

Run:  python benchmarks/hjb2d_monte_carlo.py
Writes benchmarks/results/hjb2d_monte_carlo.{json,md}.

The problem is ``testing.examples.manufactured_problem_2d`` (v* known in closed form). The
solver runs on 121 x 121 points of [-5, 5]^2. Its policy N(mean(x), covariance(x)) is
interpolated linearly between the nodes, and simulated by ``simulate.mc_value`` from
x0 = (0.5, -0.3): 20 000 paths at dt = 0.02 and 0.01, each on its own seed. The O(dt) bias is
removed by Richardson's extrapolation 2 V(dt/2) - V(dt), whose standard error is
sqrt(4 se(dt/2)^2 + se(dt)^2). The check passes when the extrapolation is within four
standard errors of v*(x0), with the truncation error added.
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import numpy as np
from scipy.interpolate import RegularGridInterpolator

sys.path.insert(0, str(Path(__file__).parent))
from _machine import code_commit, machine, save  # noqa: E402

from exploratory.hjb import solve_hjb_2d  # noqa: E402
from exploratory.model.policy import GaussianPolicy  # noqa: E402
from exploratory.simulate import mc_value  # noqa: E402
from exploratory.testing.examples import manufactured_problem_2d  # noqa: E402

RESULTS = Path(__file__).parent / "results"
X0 = np.array([0.5, -0.3])
DTS, PATHS, POINTS = (0.02, 0.01), 20_000, 121


def _policy(sol) -> GaussianPolicy:
    """The solver's Gibbs policy, interpolated linearly between the grid's nodes."""
    M = RegularGridInterpolator(sol.axes, sol.mean, bounds_error=False, fill_value=None)
    C = RegularGridInterpolator(sol.axes, sol.covariance, bounds_error=False, fill_value=None)

    def mean(x):
        x = np.asarray(x, float)
        return M(x.reshape(-1, 2)).reshape(x.shape[:-1] + (1,))

    def cov(x):
        x = np.asarray(x, float)
        return C(x.reshape(-1, 2)).reshape(x.shape[:-1] + (1, 1))

    return GaussianPolicy(mean, cov, n=2, m=1, is_scalar=False)


def main() -> None:
    prob, v_star = manufactured_problem_2d()
    sol = solve_hjb_2d(prob, ((-5, 5), (-5, 5)), POINTS, accuracy=None)
    pol = _policy(sol)
    runs = []
    for k, dt in enumerate(DTS):
        t0 = time.perf_counter()
        r = mc_value(prob, pol, X0, paths=PATHS, dt=dt, seed=10 + k)
        runs.append({"dt": dt, "value": r.value, "stderr": r.stderr,
                     "truncation_error": r.truncation_error,
                     "seconds": time.perf_counter() - t0})  # fmt: skip
        print(runs[-1], flush=True)
    coarse, fine = runs
    extrap = 2 * fine["value"] - coarse["value"]
    se = math.hypot(2 * fine["stderr"], coarse["stderr"])
    exact = float(v_star(X0[None])[0])
    grid = float(RegularGridInterpolator(sol.axes, sol.value)(X0[None])[0])
    allowance = abs(fine["truncation_error"])
    data = {
        "code_commit": code_commit(), "machine": machine(), "x0": X0.tolist(), "points": POINTS,
        "paths": PATHS, "runs": runs, "extrapolated": extrap, "stderr": se, "v_star": exact,
        "grid_value": grid, "z": (extrap - exact) / se,
        "within": abs(extrap - exact) < 4 * se + allowance,
    }  # fmt: skip
    lines = [
        "# Monte Carlo of the two-state HJB solver's policy", "",
        f"`python benchmarks/hjb2d_monte_carlo.py` at {data['code_commit']}, "
        f"{data['machine']['date']}. Manufactured problem, x0 = (0.5, -0.3), {PATHS} paths.", "",
        "| dt | value | standard error | seconds |", "|---|---|---|---|",
        *(f"| {r['dt']} | {r['value']:.5f} | {r['stderr']:.5f} | {r['seconds']:.0f} |"
          for r in runs),
        "", f"Richardson: {extrap:.5f} ± {se:.5f}; v*(x0) = {exact:.5f}; the grid's value "
        f"{grid:.5f}; z = {data['z']:.2f}; within 4 standard errors: {data['within']}.",
    ]  # fmt: skip
    save(RESULTS / "hjb2d_monte_carlo", data, "\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
