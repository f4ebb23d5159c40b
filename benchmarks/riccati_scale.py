"""The stochastic Riccati solver at scale: CAREX against SciPy, and time against n.

Run:  python benchmarks/riccati_scale.py [--sizes 25 50 100 200]
Writes benchmarks/results/riccati_scale.{json,md} (and riccati_scale.png with matplotlib).

* CAREX: the real cases of SciPy's ``TestSolveContinuousAre.cases`` (the benchmark collection
  of Benner, Laub and Mehrmann), posed with C = D = 0, R = 0 and rho = 1e-10; the classical
  K2 must be -X of ``scipy.linalg.solve_continuous_are``. Relative error, both residuals
  (``relative_residual``, both in the balanced coordinates of ``riccati.balancing``: of a
  badly scaled case the residual in the given coordinates is round-off in forming A'K2), both
  times.
* Scale: random problems with m = 10 and d = 3 (open loop unstable at rate 0.5, noise scaled
  by 1/sqrt(n d) so that a stabilising gain exists), and the same without noise against SciPy.
  The log-log slope of time against n is fitted over the sizes measured.
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from datetime import datetime, timezone
from pathlib import Path

import numpy as np
import scipy
import scipy.linalg as sla

sys.path.insert(0, str(Path(__file__).parents[1] / "tests"))
from test_riccati_scale import _random, _real_cases  # noqa: E402  (the tests' own problems)

from exploratory import LinearGaussianPolicy, LQProblem, NotSolvableError, evaluate_policy  # noqa: E402
from exploratory.lq.riccati import (  # noqa: E402
    balancing,
    relative_residual,
    solve_stochastic_are,
)

RESULTS = Path(__file__).parent / "results"
RHO = 1e-10


def _balanced_residual(K2, a, b, C, D, q, R, r) -> float:
    """The relative residual of K2 in the coordinates x = diag(s) y that balance a."""
    s = balancing(a, C)
    T, Ti = np.diag(s), np.diag(1 / s)
    return relative_residual(T @ K2 @ T, Ti @ a @ T, Ti @ b, C, D, T @ q @ T, R, r, RHO)


def _timed(f, *args):
    t0 = time.perf_counter()
    out = f(*args)
    return out, time.perf_counter() - t0


def carex() -> list[dict]:
    rows = []
    for i, a, b, q, r, known in _real_cases():
        n, m = b.shape
        C, D, R = np.zeros((1, n, n)), np.zeros((1, n, m)), np.zeros((n, m))
        row = {"case": i, "n": n, "m": m, "scipy_known_failure": known}
        try:
            X, row["scipy_s"] = _timed(sla.solve_continuous_are, a, b, q, r)
            row["scipy_residual"] = _balanced_residual(-X, a, b, C, D, q, R, r)
            K = -np.linalg.solve(r, b.T @ X)
            row["scipy_abscissa"] = float(np.max(np.linalg.eigvals(a + b @ K).real))
        except (np.linalg.LinAlgError, ValueError) as e:
            X, row["scipy_error"] = None, str(e)[:80]
        try:
            sol, row["ours_s"] = _timed(solve_stochastic_are, a, b, C, D, q, R, r, RHO)
            row["ours_residual"] = _balanced_residual(sol.K2, a, b, C, D, q, R, r)
            if X is not None:
                row["error"] = float(np.max(np.abs(-sol.K2 - X)) / max(1.0, np.max(np.abs(X))))
        except NotSolvableError as e:
            row["ours_error"] = str(e)[:80]
        rows.append(row)
        print(row, flush=True)
    return rows


def scale(sizes: list[int]) -> list[dict]:
    rows = []
    for n in sizes:
        A, B, C, D, M, R, N, rho = _random(n, 10, 3, n)
        sol, t = _timed(solve_stochastic_are, A, B, C, D, M, R, N, rho)
        Z = np.zeros_like
        _, t0 = _timed(solve_stochastic_are, A, B, Z(C), Z(D), M, R, N, rho)
        _, ts = _timed(sla.solve_continuous_are, A - 0.5 * rho * np.eye(n), B, M, N, None, R)
        pol = LinearGaussianPolicy(sol.gain, np.zeros(10), np.eye(10))
        prob = LQProblem(A=A, B=B, C=C, D=D, M=M, R=R, N=N, P=np.zeros(n), Q=np.zeros(10),
                         rho=rho, lam=0.1)  # fmt: skip
        _, te = _timed(evaluate_policy, prob, pol)
        rows.append(
            {"n": n, "m": 10, "d": 3, "noise_s": t, "noise_residual": sol.residual,
             "iterations": sol.iterations, "noise_free_s": t0, "scipy_s": ts,
             "evaluation_s": te}
        )  # fmt: skip
        print(rows[-1], flush=True)
    return rows


def _slope(rows, key):
    ns = np.log([r["n"] for r in rows])
    return float(np.polyfit(ns, np.log([r[key] for r in rows]), 1)[0])


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", type=int, nargs="+", default=[25, 50, 100, 200])
    args = ap.parse_args()
    data = {
        "machine": {
            "platform": platform.platform(),
            "numpy": np.__version__,
            "scipy": scipy.__version__,
            "date": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        },
        "carex": carex(),
        "scale": scale(args.sizes),
    }
    data["slope_noise"] = _slope(data["scale"], "noise_s")
    data["slope_noise_free"] = _slope(data["scale"], "noise_free_s")
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "riccati_scale.json").write_text(json.dumps(data, indent=1, default=str))
    _render(data)
    _plot(data)


def _render(data: dict) -> None:
    m = data["machine"]
    lines = [
        f"# The stochastic Riccati solver at scale ({m['date']})",
        "",
        f"`python benchmarks/riccati_scale.py`: {m['platform']}; numpy {m['numpy']}, scipy "
        f"{m['scipy']}.",
        "",
        "## CAREX (SciPy's real cases; C = D = 0, R = 0, rho = 1e-10; -K2 against SciPy's X)",
        "",
        "| case | n | m | SciPy: known failure | SciPy closed-loop abscissa | error vs SciPy | "
        "residual, ours / SciPy | seconds, ours / SciPy |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in data["carex"]:
        err = f"{r['error']:.1e}" if "error" in r else r.get("ours_error", "-")
        nan = float("nan")
        res = f"{r.get('ours_residual', nan):.1e} / {r.get('scipy_residual', nan):.1e}"
        sec = f"{r.get('ours_s', nan):.3f} / {r.get('scipy_s', nan):.4f}"
        ab = f"{r['scipy_abscissa']:.2g}" if "scipy_abscissa" in r else r.get("scipy_error", "")
        lines.append(
            f"| {r['case']} | {r['n']} | {r['m']} | {r['scipy_known_failure'] or ''} | {ab} | "
            f"{err} | {res} | {sec} |"
        )
    lines += [
        "",
        "## Time against n (m = 10, d = 3; one solve each)",
        "",
        "| n | with noise: seconds | residual | Newton steps | without noise: seconds | SciPy "
        "CARE: seconds | ratio to SciPy (no noise) | exact evaluation of the optimal gain: "
        "seconds |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in data["scale"]:
        lines.append(
            f"| {r['n']} | {r['noise_s']:.2f} | {r['noise_residual']:.1e} | {r['iterations']} | "
            f"{r['noise_free_s']:.3f} | {r['scipy_s']:.4f} | "
            f"{r['noise_free_s'] / r['scipy_s']:.1f} | {r['evaluation_s']:.2f} |"
        )
    lines += [
        "",
        f"Log-log slope of time against n: {data['slope_noise']:.2f} with noise, "
        f"{data['slope_noise_free']:.2f} without.",
        "",
    ]
    (RESULTS / "riccati_scale.md").write_text("\n".join(lines))


def _plot(data: dict) -> None:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return
    rows = data["scale"]
    ns = [r["n"] for r in rows]
    fig, ax = plt.subplots(figsize=(6.4, 4.0), constrained_layout=True)
    ax.loglog(ns, [r["noise_s"] for r in rows], "o-", label="ours, d = 3 noise")
    ax.loglog(ns, [r["noise_free_s"] for r in rows], "s-", label="ours, no noise")
    ax.loglog(ns, [r["scipy_s"] for r in rows], "^-", label="SciPy CARE (no noise)")
    ref = np.array(ns, float)
    ax.loglog(ns, rows[0]["noise_s"] * (ref / ref[0]) ** 3, "k:", label="slope 3")
    ax.set_xlabel("states n")
    ax.set_ylabel("seconds")
    ax.set_title("Stochastic Riccati solver: time against n")
    ax.legend(fontsize=8)
    fig.savefig(RESULTS / "riccati_scale.png", dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    main()
