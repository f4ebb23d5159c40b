"""Resumable SAC runs for the learning benchmark: one (problem, dt, seed, steps) per line.

Run:  python benchmarks/sac_runs.py --dt 0.05 --seeds 0 1 2 3 4 --steps 100000
Appends to benchmarks/results/sac_runs.jsonl, and skips runs already recorded there. SAC
runs at about 55 environment steps per second on this machine, so the full protocol
(5 seeds x 100k steps x 2 dt, about 5 CPU-hours) is meant to accumulate over several sessions.
Each line holds SAC's linear-Gaussian fit, scored exactly (gap left, regret at +-1, gain,
variance), and the wall time.
"""

from __future__ import annotations

import argparse
import json
import time
from datetime import datetime, timezone
from pathlib import Path

from exploratory.examples import learning_problems
from exploratory.learn.sac import sac_learn
from exploratory.learn.scoring import score_policy

OUT = Path(__file__).parent / "results" / "sac_runs.jsonl"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--problem", default="ANCHORS")
    ap.add_argument("--dt", type=float, default=0.05)
    ap.add_argument("--seeds", type=int, nargs="+", default=[0])
    ap.add_argument("--steps", type=int, default=100_000)
    args = ap.parse_args()
    p = learning_problems()[args.problem]
    done = set()
    if OUT.exists():
        for line in OUT.read_text().splitlines():
            r = json.loads(line)
            done.add((r["problem"], r["dt"], r["seed"], r["steps"]))
    OUT.parent.mkdir(exist_ok=True)
    for seed in args.seeds:
        key = (args.problem, args.dt, seed, args.steps)
        if key in done:
            print("skip", key)
            continue
        t = time.perf_counter()
        res = sac_learn(p, steps=args.steps, dt=args.dt, seed=seed)
        sc = score_policy(p, res.policy)
        row = {
            "problem": args.problem,
            "dt": args.dt,
            "seed": seed,
            "steps": args.steps,
            "seconds": time.perf_counter() - t,
            "gap_left_of_fit": sc.gap_left,
            "regret_pm1": sc.regret and max(abs(v) for v in sc.regret.values()),
            "gain": float(res.policy.mean_gain[0, 0]),
            "variance": float(res.policy.covariance[0, 0]),
            "date": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        }
        with OUT.open("a") as fh:
            fh.write(json.dumps(row) + "\n")
        print(row, flush=True)


if __name__ == "__main__":
    main()
