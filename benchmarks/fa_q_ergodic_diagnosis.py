"""Where the generator form misses on the ergodic split ``ergodic2`` (``docs/learning.md``):
its missed runs rerun in both forms of q, on their own streams.

Run:  python benchmarks/fa_q_ergodic_diagnosis.py
Writes benchmarks/results/fa_q_ergodic_diagnosis.{json,md}.

For every run of ``fa_q_family_ergodic2_generator.json`` whose gap is not within 2 %: the same
run (the same seed, 100 000 steps, 10 copies at dt = 0.05) with q's free form and with its
generator form, each scored as the split scores it; and, for the generator form, the fitted
u-parts r2 and b1 on the states -2, 0, 2 beside the problem's (the family's reward
-(m x^2 + n u^2) has r2 = -n, its drift's u-slope is B), and the learned and the optimal
mean there. Those runs are development since.
"""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _machine import code_commit, machine, save  # noqa: E402
from fa_q_family import _ergodic  # noqa: E402

from exploratory.learn.env import LQVectorEnv  # noqa: E402
from exploratory.learn.fa_q import FAQConfig, fa_q_learning  # noqa: E402
from exploratory.tasks.learn_diffusion import setting_of  # noqa: E402
from exploratory.testing.nonlinear_family import nonlinear_problem  # noqa: E402

RESULTS = Path(__file__).parent / "results"
XS = np.array([-2.0, 0.0, 2.0])


def _truth(cfg: dict) -> tuple[float, float]:
    """(r2, B) of a family problem from its expressions."""
    n = float(re.search(r"([0-9.]+)\*u\*\*2", cfg["reward"]).group(1))
    B = float(re.search(r"([-+]?\s*[0-9.]+)\*u", cfg["drift"].replace(" ", "")).group(1))
    return -n, B


def _run(i: int, r: int) -> dict:
    cfg = nonlinear_problem(i)
    cfg.pop("kind")
    cfg = _ergodic(cfg)
    how = setting_of(cfg)
    model, setting = how.read(cfg)
    sol, _ = how.optimum(model, setting)
    out = {"problem": i, "run": r, "optimal_mean": np.interp(XS, sol.x, sol.mean).tolist()}
    for form in ("free", "generator"):
        res = fa_q_learning(LQVectorEnv(10, cfg, dt=0.05),
                            FAQConfig(steps=100_000, seed=1000 * i + r, q_form=form))  # fmt: skip
        out[form] = {"gap": how.score(model, setting, sol, *how.policy(res)).gap_left,
                     "mean": res.mean(XS).tolist()}  # fmt: skip
        if res.generator is not None:
            _, r2, b1, _, _ = res.generator.at(XS, FAQConfig())
            out[form].update(r2=r2.tolist(), b1=b1.tolist())
    out["r2"], out["B"] = _truth(cfg)
    print(out, flush=True)
    return out


def main() -> None:
    split = json.loads((RESULTS / "fa_q_family_ergodic2_generator.json").read_text())
    missed = [(row["problem"], r) for row in split["rows"]
              for r, g in enumerate(row["gaps"]) if not 0 <= g <= 0.02]  # fmt: skip
    rows = [_run(i, r) for i, r in missed]
    data = {"code_commit": code_commit(), "machine": machine(), "rows": rows}
    f3 = ", ".join
    lines = [
        "# The generator form's misses on the ergodic split, rerun in both forms", "",
        f"`python benchmarks/fa_q_ergodic_diagnosis.py` at {data['code_commit']}, "
        f"{data['machine']['date']}. At x = -2, 0, 2.", "",
        "| problem | run | gap, free | gap, generator | r2 (fitted; true) | b1 (fitted; true B) "
        "| mean: optimal | free | generator |", "|---|---|---|---|---|---|---|---|---|",
    ]  # fmt: skip
    for w in rows:
        g = w["generator"]
        lines.append(
            f"| {w['problem']} | {w['run']} | {w['free']['gap']:.4f} | {g['gap']:.4f} | "
            f"{f3(f'{v:.3f}' for v in g['r2'])}; {w['r2']:.3f} | "
            f"{f3(f'{v:.3f}' for v in g['b1'])}; {w['B']:.3f} | "
            f"{f3(f'{v:.2f}' for v in w['optimal_mean'])} | "
            f"{f3(f'{v:.2f}' for v in w['free']['mean'])} | {f3(f'{v:.2f}' for v in g['mean'])} |"
        )
    save(RESULTS / "fa_q_ergodic_diagnosis", data, "\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
