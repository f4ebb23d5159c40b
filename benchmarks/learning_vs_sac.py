"""Learning benchmark: our learners against Stable-Baselines3 SAC, on the same objective.

Run:  python benchmarks/learning_vs_sac.py [--seeds 5] [--sac-steps 0] [--sac-seeds 1]
Writes benchmarks/results/learning_vs_sac.{json,md}.

Protocol (issue 4):
* problems: the ANCHORS problem, and two with non-zero P, Q and R;
* dt = 0.05 (the dt of the ANCHORS figures) and dt = 0.01; episodes of 10 time units, with
  X0 ~ U(-2, 2);
* ours: budgets 1k ... 100k environment steps; for each seed the smallest budget whose learned
  policy has gap left <= 1 % ("steps to 1 %"), and the gap at the full budget of 100k;
* every value is exact, from the moment equations (gap left, relative regret at x0 = +-1,
  parameter errors);
* SAC (``--sac-steps K``): SB3 SAC with gamma = exp(-rho dt) and the fixed ent_coef = lam dt,
  scored through its linear-Gaussian fit on [-2, 2] (learn/sac.py). SAC runs at about 55
  environment steps per second, so the full protocol (5 seeds x 100k x 2 dt) takes about 5
  hours. Without a live run, the SAC figures quoted are those of shared/ANCHORS.md (same
  machine kind, same problem and objective), labelled as such.
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import sys
import time
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

import exploratory
from exploratory import LQProblem
from exploratory.examples import ANCHORS, learning_problems
from exploratory.learn.actor_critic import ActorCriticConfig, actor_critic
from exploratory.learn.env import LQVectorEnv
from exploratory.learn.q_learning import QLearningConfig, q_learning
from exploratory.learn.scoring import score_policy

PROBLEMS = {
    k: p.to_dict() for k, p in learning_problems().items() if k in ("ANCHORS", "P1", "P3")
}  # P1 and P3 have non-zero P, Q and R
BUDGETS = (1_000, 2_000, 5_000, 10_000, 20_000, 50_000, 100_000)
ANCHORS_SAC = {  # shared/ANCHORS.md: SAC on the ANCHORS problem, dt = 0.05
    "10k": {"regret_pm1": 0.0014, "gain": -0.35, "cpu_s": 170},
    "30k": {"regret_pm1": 0.0011, "gain": -0.39, "cpu_s": 530},
    "100k": {"regret_pm1": 0.0011, "gain": -0.445, "cpu_s": 1900, "gap_left_open": "24-31 %"},
}


def run_ours(name, c, dt, seeds, learner):
    p = LQProblem(**c)
    rows = []
    for seed in range(seeds):
        per = {}
        for K in BUDGETS:
            env = LQVectorEnv(10, p, dt=dt)
            t = time.perf_counter()
            if learner == "q-learning":
                res = q_learning(env, QLearningConfig(steps=K, seed=seed))
            else:
                res = actor_critic(env, ActorCriticConfig(steps=K, seed=seed))
            sec = time.perf_counter() - t
            sc = score_policy(p, res.policy)
            per[K] = {
                "gap_left": sc.gap_left,
                "seconds": sec,
                "regret": sc.regret,
                "gain_error": sc.gain_error,
                "offset_error": sc.offset_error,
                "variance_ratio": sc.variance_ratio,
            }
        hit = [K for K in BUDGETS if per[K]["gap_left"] <= 0.01]
        rows.append({"seed": seed, "steps_to_1pct": hit[0] if hit else None, "budgets": per})
    return rows


def summarise(rows):
    hits = [r["steps_to_1pct"] for r in rows]
    reached = [h for h in hits if h is not None]
    full = [r["budgets"][BUDGETS[-1]] for r in rows]
    t1 = [r["budgets"][r["steps_to_1pct"]]["seconds"] for r in rows if r["steps_to_1pct"]]
    return {
        "steps_to_1pct_median": statistics.median(reached) if reached else None,
        "steps_to_1pct_all": hits,
        "not_reached": sum(h is None for h in hits),
        "seconds_to_1pct_median": statistics.median(t1) if t1 else None,
        "gap_full_budget_median": statistics.median(f["gap_left"] for f in full),
        "gap_full_budget_max": max(f["gap_left"] for f in full),
        "regret_pm1_full_median": statistics.median(
            max(abs(v) for v in f["regret"].values()) for f in full
        ),
        "gain_error_full_median": statistics.median(f["gain_error"] for f in full),
        "variance_ratio_full_median": statistics.median(f["variance_ratio"] for f in full),
    }


def run_sac(c, dt, steps, seeds):
    from exploratory.learn.sac import sac_learn

    p = LQProblem(**c)
    out = []
    for seed in range(seeds):
        t = time.perf_counter()
        res = sac_learn(p, steps=steps, dt=dt, seed=seed)
        sc = score_policy(p, res.policy)
        out.append(
            {
                "seed": seed,
                "steps": steps,
                "seconds": time.perf_counter() - t,
                "gap_left_of_fit": sc.gap_left,
                "gain": float(res.policy.mean_gain[0, 0]),
                "variance": float(res.policy.covariance[0, 0]),
            }
        )
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--sac-steps", type=int, default=0)
    ap.add_argument("--sac-seeds", type=int, default=1)
    args = ap.parse_args()
    res = {"budgets": BUDGETS, "ours": {}, "sac_live": {}, "sac_anchors": ANCHORS_SAC}
    for name, c in PROBLEMS.items():
        for dt in (0.05, 0.01):
            for learner in ("q-learning", "actor-critic"):
                rows = run_ours(name, c, dt, args.seeds, learner)
                res["ours"][f"{name} dt={dt} {learner}"] = {
                    "summary": summarise(rows),
                    "runs": rows,
                }
                print(name, dt, learner, summarise(rows), flush=True)
    if args.sac_steps:
        for dt in (0.05,):
            res["sac_live"][f"ANCHORS dt={dt}"] = run_sac(
                ANCHORS, dt, args.sac_steps, args.sac_seeds
            )
            print("SAC", res["sac_live"], flush=True)
    res["machine"] = {
        "platform": platform.platform(),
        "python": sys.version.split()[0],
        "numpy": np.__version__,
        "exploratory": exploratory.__version__,
        "date": datetime.now(timezone.utc).isoformat(timespec="seconds"),
    }
    out = Path(__file__).parent / "results"
    out.mkdir(exist_ok=True)
    (out / "learning_vs_sac.json").write_text(json.dumps(res, indent=1, default=str))
    lines = [
        f"# Learning: ours against SAC ({res['machine']['date']})",
        "",
        f"{args.seeds} seeds per row; exact scores (moment equations). Gap left = "
        "E[V*-J]/E[V*-J0], X0 ~ U(-2,2).",
        "",
        "| problem, dt, learner | steps to gap <= 1 % (median; per seed) | seconds to 1 % | "
        "gap at 100k (median / max) | regret at +-1, 100k | gain error, 100k |",
        "|---|---|---|---|---|---|",
    ]
    for key, v in res["ours"].items():
        s = v["summary"]
        nr = f", not reached at 100k: {s['not_reached']}" if s["not_reached"] else ""
        lines.append(
            f"| {key} | {s['steps_to_1pct_median']} ({s['steps_to_1pct_all']}{nr}) | "
            f"{s['seconds_to_1pct_median']:.2f} | {s['gap_full_budget_median']:.2e} / "
            f"{s['gap_full_budget_max']:.2e} | {s['regret_pm1_full_median']:.1e} | "
            f"{s['gain_error_full_median']:.1e} |"
        )
    lines += ["", "SAC (SB3, ent_coef = lam dt, gamma = exp(-rho dt)):", ""]
    if res["sac_live"]:
        for key, runs in res["sac_live"].items():
            for r in runs:
                lines.append(
                    f"- live, {key}, seed {r['seed']}: {r['steps']} steps in "
                    f"{r['seconds']:.0f} s; linear-Gaussian fit: gain {r['gain']:.3f}, "
                    f"gap left {r['gap_left_of_fit']:.2%}"
                )
    lines.append(
        "- from shared/ANCHORS.md (not measured in this run; same problem, dt = 0.05): "
        "regret 0.0014 at 10k steps (170 s), 0.0011 at 30k (530 s), 0.0011 at 100k "
        "(1900 s), 24-31 % of the gap still open at 100k."
    )
    (out / "learning_vs_sac.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
