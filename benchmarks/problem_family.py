"""Robustness on the problem family: learners and the HJB solver on problems nobody tuned them to.

Run:  python benchmarks/problem_family.py --split train|test [--part learn|matrix|hjb|all]
Writes benchmarks/results/problem_family_<split>.{json,md}.

**The pre-registered split.** The problems come from :mod:`exploratory.family` (seeded draws
across the admissible class). ``SPLIT`` below fixes which problem seeds and learner seeds are
used for tuning ("train") and which only for reporting ("test"). It was committed with the
generator before any method was changed in response to it; the results record that commit
(the one that added this file). Tune on train only; report test.

**What is measured** (default settings, as ``exploratory learn`` and ``exploratory hjb`` run):

* learning, scalar: q-learning (alpha = 1) and the natural actor-critic (alpha = 0.7) at 10k
  and 50k environment steps, dt = 0.01;
  the gap left over X0 ~ U(-2, 2), and the gap at x0 = -1 and +1, i.e. the regret
  V*(x0) - J(x0) over the trivial policy N(0, phi*)'s regret there; all scored exactly (moment
  equations). The relative regret (V* - J)/|V*| is reported, not targeted: it is
  ill-conditioned wherever V*(x0) is near 0;
* learning, matrix (n <= 3): both learners at 50k steps, the gap left;
* HJB, scalar: ``solve_hjb`` on its default grid, against the closed form: relative error on
  the inner half of the domain of the value, mean and variance, and the time.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

SPLIT = {
    "train": {"scalar": range(0, 60), "matrix": range(0, 15), "seeds": (0, 1, 2)},
    "test": {"scalar": range(1000, 1100), "matrix": range(1000, 1020), "seeds": (100, 101, 102)},
}
LEARNERS = {"q-learning": 1.0, "actor-critic": 0.7}  # the actor's step alpha
SCALAR_BUDGETS = (10_000, 50_000)
MATRIX_BUDGET = 50_000
DT = 0.01
RESULTS = Path(__file__).parent / "results"


def split_commit() -> str:
    """The commit that fixed the split: the one that added this file."""
    out = subprocess.run(
        ["git", "log", "--diff-filter=A", "--format=%H", "--", "benchmarks/problem_family.py"],
        cwd=Path(__file__).parent.parent,
        capture_output=True,
        text=True,
        check=False,
    )
    lines = out.stdout.split()
    return lines[-1] if lines else "uncommitted"


def learn_run(job: tuple[str, int, str, int, int]) -> dict:
    """One learning run, scored exactly: (kind, problem seed, learner, steps, learner seed)."""
    from exploratory.errors import ExploratoryError
    from exploratory.family import matrix_problem, scalar_problem
    from exploratory.learn.env import LQVectorEnv
    from exploratory.learn.q_learning import QLearningConfig, q_learning
    from exploratory.learn.scoring import score_policy

    kind, pseed, alg, steps, seed = job
    p = scalar_problem(pseed) if kind == "scalar" else matrix_problem(pseed)
    row = {"kind": kind, "problem": pseed, "learner": alg, "steps": steps, "seed": seed}
    t0 = time.perf_counter()
    env = LQVectorEnv(10, p, dt=DT)
    try:
        res = q_learning(env, QLearningConfig(steps=steps, seed=seed, alpha=LEARNERS[alg]))
    except ExploratoryError as e:
        row.update(status="refused", error=str(e), seconds=time.perf_counter() - t0)
        return row
    row["seconds"] = time.perf_counter() - t0
    sc = score_policy(p, res.policy)
    row.update(status="ok", gap=_num(sc.gap_left), admissible=sc.admissible)
    row["regret"] = {str(k): _num(v) for k, v in sc.regret.items()}
    row["gap_at"] = {str(x): _num(v) for x, v in sc.gap_at.items()}
    row["unchanged"] = bool(
        np.allclose(res.policy.mean_gain, 0)
        and np.allclose(res.policy.mean_offset, 0)
        and np.allclose(res.policy.covariance, np.eye(p.m))
    )
    return row


def hjb_run(job: tuple[int, tuple | None]) -> dict:
    """The HJB solver against the closed form, on the inner half of the domain: (problem seed,
    None for the default grid or (lo, hi, points))."""
    from exploratory.errors import ExploratoryError
    from exploratory.family import scalar_problem
    from exploratory.hjb import solve_hjb
    from exploratory.lq import solve

    pseed, grid = job
    p = scalar_problem(pseed)
    row: dict = {"problem": pseed}
    t0 = time.perf_counter()
    try:
        if grid is None:
            sol = solve_hjb(p)
        else:
            sol = solve_hjb(p, domain=grid[:2], points=grid[2])
    except ExploratoryError as e:
        row.update(status="failed", error=str(e), seconds=time.perf_counter() - t0)
        return row
    row["seconds"] = time.perf_counter() - t0
    exact = solve(p)
    lo, hi = sol.x[0], sol.x[-1]
    inner = np.abs(sol.x - 0.5 * (lo + hi)) <= 0.25 * (hi - lo)
    x = sol.x[inner]
    v = np.asarray(exact.value(x))
    mu = np.asarray(exact.policy.mean(x)).reshape(-1)
    var = float(exact.policy.cov(0.0))
    row.update(
        status="ok",
        domain=[float(lo), float(hi)],
        points=int(sol.x.size),
        value_error=float(np.max(np.abs(sol.value[inner] - v)) / max(1.0, np.max(np.abs(v)))),
        mean_error=float(np.max(np.abs(sol.mean[inner] - mu)) / max(1.0, np.max(np.abs(mu)))),
        variance_error=float(np.max(np.abs(sol.variance[inner] - var)) / var),
        max_peclet=sol.max_peclet,
    )
    return row


def _num(v: float) -> float | None:
    return float(v) if np.isfinite(v) else None


def jobs(split: str, part: str) -> tuple[list, list]:
    s = SPLIT[split]
    learn = []
    if part in ("learn", "all"):
        learn += [
            ("scalar", ps, alg, steps, seed)
            for ps in s["scalar"]
            for alg in LEARNERS
            for steps in SCALAR_BUDGETS
            for seed in s["seeds"]
        ]
    if part in ("matrix", "all"):
        learn += [
            ("matrix", ps, alg, MATRIX_BUDGET, seed)
            for ps in s["matrix"]
            for alg in LEARNERS
            for seed in s["seeds"]
        ]
    hjb = list(s["scalar"]) if part in ("hjb", "all") else []
    return learn, hjb


def _share(rows: list[dict], ok) -> str:
    if not rows:
        return "-"
    k = sum(1 for r in rows if ok(r))
    return f"{k}/{len(rows)} ({k / len(rows):.1%})"


def _good(r: dict, tol: float) -> bool:
    if r["status"] != "ok" or r["gap"] is None:
        return False
    at = [r["gap_at"][k] for k in ("-1.0", "1.0")]
    return r["gap"] <= tol and all(a is not None and a <= tol for a in at)


def _quantiles(vals: list[float]) -> str:
    a = np.array([np.inf if v is None else v for v in vals])
    if a.size == 0:
        return "-"
    q = np.quantile(a, [0.5, 0.9]) if np.all(np.isfinite(a)) else [np.median(a), np.inf]
    return f"{q[0]:.3%} / {q[1]:.3%} / {np.max(a):.3%}"


def learn_table(rows: list[dict]) -> list[str]:
    lines = [
        "| problems | learner | steps | runs | ≤ 1 % (mean and ±1) | ≤ 0.2 % (mean and ±1) "
        "| gap: median / 90th pct / max | refused | start policy returned |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for kind in ("scalar", "matrix"):
        for alg in LEARNERS:
            for steps in sorted({r["steps"] for r in rows if r["kind"] == kind}):
                sel = [
                    r
                    for r in rows
                    if r["kind"] == kind and r["learner"] == alg and r["steps"] == steps
                ]
                if not sel:
                    continue
                gaps = [r.get("gap") if r["status"] == "ok" else None for r in sel]
                within_1, within_02 = (
                    _share(sel, lambda r, t=t: _good(r, t)) for t in (0.01, 2e-3)
                )
                lines.append(
                    f"| {kind} | {alg} | {steps} | {len(sel)} | {within_1}"
                    f" | {within_02} | {_quantiles(gaps)} | "
                    f"{sum(r['status'] == 'refused' for r in sel)} | "
                    f"{sum(bool(r.get('unchanged')) for r in sel)} |"
                )
    return lines


def more_data_worse(rows: list[dict]) -> list[str]:
    """Scalar runs whose 50k gap exceeds the 10k gap by more than 2x and 0.1 point."""
    by = {
        (r["problem"], r["learner"], r["seed"], r["steps"]): r
        for r in rows
        if r["kind"] == "scalar"
    }
    worse = []
    for (ps, alg, seed, steps), r in by.items():
        if steps != SCALAR_BUDGETS[1]:
            continue
        r10 = by.get((ps, alg, seed, SCALAR_BUDGETS[0]))
        g10 = r10.get("gap") if r10 and r10["status"] == "ok" else None
        g50 = r.get("gap") if r["status"] == "ok" else None
        if g10 is None:
            continue
        if g50 is None or (g50 > 2 * g10 and g50 - g10 > 1e-3):
            worse.append(
                f"problem {ps}, {alg}, seed {seed}: {g10:.3%} at 10k, "
                f"{'refused/inf' if g50 is None else f'{g50:.3%}'} at 50k"
            )
    return worse


def hjb_table(rows: list[dict]) -> list[str]:
    ok = [r for r in rows if r["status"] == "ok"]
    lines = [
        "| problems | converged | value, mean, variance error ≤ 1e-6 | worst value / mean / "
        "variance error | median / max seconds |",
        "|---|---|---|---|---|",
    ]
    if not rows:
        return lines
    good = [r for r in ok if max(r["value_error"], r["mean_error"], r["variance_error"]) <= 1e-6]
    worst = (
        " / ".join(
            f"{max(r[k] for r in ok):.1e}" for k in ("value_error", "mean_error", "variance_error")
        )
        if ok
        else "-"
    )
    secs = [r["seconds"] for r in ok]
    lines.append(
        f"| {len(rows)} | {len(ok)} | {len(good)} | {worst} | "
        + (f"{np.median(secs):.2f} / {max(secs):.2f} |" if secs else "- |")
    )
    return lines


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--split", choices=tuple(SPLIT), required=True)
    ap.add_argument("--part", choices=("learn", "matrix", "hjb", "all"), default="all")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument(
        "--hjb-grid",
        nargs=3,
        type=float,
        metavar=("LO", "HI", "POINTS"),
        help="a fixed HJB grid instead of the solver's default",
    )
    args = ap.parse_args()
    import sys

    sys.path.insert(0, str(Path(__file__).parent))
    from _machine import machine

    learn, hjb = jobs(args.split, args.part)
    t0 = time.perf_counter()
    with ProcessPoolExecutor(args.workers) as ex:
        lrows = list(ex.map(learn_run, learn, chunksize=4))
        grid = None if args.hjb_grid is None else (*args.hjb_grid[:2], int(args.hjb_grid[2]))
        hrows = list(ex.map(hjb_run, [(ps, grid) for ps in hjb]))
    out_json = RESULTS / f"problem_family_{args.split}.json"
    old = json.loads(out_json.read_text()) if out_json.exists() else {}
    if args.part != "all":  # keep the other parts of an earlier run
        keep_kinds = {"learn": ("matrix",), "matrix": ("scalar",), "hjb": ("scalar", "matrix")}
        lrows = [r for r in old.get("learning", []) if r["kind"] in keep_kinds[args.part]] + lrows
        if args.part != "hjb":
            hrows = old.get("hjb", [])
    data = {
        "machine": machine(),
        "split": args.split,
        "split_commit": split_commit(),
        "seconds": time.perf_counter() - t0,
        "hjb_grid": "default" if args.hjb_grid is None else list(args.hjb_grid),
        "learning": lrows,
        "hjb": hrows,
    }
    RESULTS.mkdir(exist_ok=True)
    out_json.write_text(json.dumps(data, indent=1))
    s = SPLIT[args.split]
    lines = [
        f"# Problem family, {args.split} split",
        "",
        f"Machine: {data['machine']['platform']}, {data['machine']['cpus']} CPUs, numpy "
        f"{data['machine']['numpy']}, {data['machine']['date']}. Split fixed at commit "
        f"{data['split_commit'][:12]}.",
        "",
        f"Problems: scalar seeds {s['scalar'].start}-{s['scalar'].stop - 1}, matrix seeds "
        f"{s['matrix'].start}-{s['matrix'].stop - 1} (exploratory.family); learner seeds "
        f"{', '.join(map(str, s['seeds']))}; dt = {DT}, 10 environment copies, default "
        "settings; exact scores. A run counts as reaching a tolerance when the gap left over "
        "X0 ~ U(-2, 2) and the gaps at x0 = -1 and +1 are all within it.",
        "",
        "## Learning",
        "",
        *learn_table(lrows),
        "",
        "Scalar runs where 50k steps did worse than 10k (more than 2x and 0.1 point):",
        "",
        *([f"- {w}" for w in more_data_worse(lrows)] or ["- none"]),
        "",
        "## HJB (default grid, inner half of the domain, against the closed form)",
        "",
        *hjb_table(hrows),
        "",
    ]
    (RESULTS / f"problem_family_{args.split}.md").write_text("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
