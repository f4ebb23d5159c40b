"""The learners against the information limit, in every setting: scalar discounted, matrix
discounted, finite horizon and ergodic.

Run:  python benchmarks/learning_limit.py --split limit [--settings scalar,finite] [--workers 2]
      [--learners "NAME;NAME"]
Writes benchmarks/results/learning_limit_<split>.{json,md} (``--from-json`` rewrites the .md;
``--settings`` and ``--learners`` add their names to the file's; ``--limits-from FILE`` takes
the limits from an earlier results file of the same split and settings, which the file then
names, instead of computing them again).
The splits, budgets, tolerances and the criterion are those of ``benchmarks/limit_splits.py``,
committed before any change they could prompt.

**The limit** (``exploratory.learn.limit``; ``docs/learning.md``, "The information limit").
The drift moved along the noise, (A, B) + sum_j a_j (C_j, D_j), is identified to 1/sqrt(T) by
any behaviour policy, T = steps * dt. The efficient plug-in knows every other coefficient,
estimates a as a + Z/sqrt(T) with Z ~ N(0, I_d) the run's own noise, and plays the estimated
problem's optimum. Per problem and budget this computes its expected share within each
tolerance, and per run its verdict at the run's own Z.

**The learners**, with default settings as ``exploratory learn`` runs them (10 environment
copies, dt = 0.01): ``q_learning`` (scalar, matrix, ergodic) and
``finite_horizon_q_learning``. Each run has its own stream (``limit_splits.run_seed``). Its Z
is recomputed from a replay of the environment on the same stream: the environment draws its
noise in the same order whatever the actions, except after a state leaves the observation box
(the replay counts those steps, ``escaped``).

**The test of "at the limit"**, per setting, budget and tolerance: the learner's share and its
binomial (Clopper-Pearson) 95 % interval against the plug-in's expected share; at the limit
when the share is within 3 points of it or the limit is inside the interval, or the share is
above it. Run by run: how often the learner's verdict is the plug-in's at the run's own Z.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
from scipy.stats import binomtest

sys.path.insert(0, str(Path(__file__).parent))
import limit_splits as S  # noqa: E402
from _machine import code_commit, machine, save  # noqa: E402

RESULTS = Path(__file__).parent / "results"
SETTINGS = ("scalar", "matrix", "finite", "ergodic")
#: The references among them: not learners (they read the model's noise), run beside them.
REFERENCES = ("plug-in, true noise", "plug-in, true-noise weights")
#: The learners judged in each setting, by their ``exploratory learn --algorithm`` names.
LEARNERS = {
    "scalar": ("q-learning", "plug-in"),
    "matrix": ("q-learning", "plug-in", "plug-in, true noise", "plug-in, true-noise weights"),
    "finite": (
        "q-learning",
        "plug-in",
        "q-learning, generator",
        "q-learning, generator, value-weighted",
    ),
    "ergodic": ("q-learning", "plug-in"),
}
#: Learners run as a named learner with settings changed: on the finite horizon, ``exploratory
#: learn --algorithm q-learning --q-form generator --weights noise --degree 5`` and the same with
#: ``--weights value --degree 9``. (The finite-horizon ``q-learning`` is the learner's default
#: at the run's code commit: ``--q-form fitted --weights noise --degree 5`` until the default
#: became the value-weighted generator form.)
VARIANTS = {
    "q-learning, generator": (
        "q-learning",
        {"q_form": "generator", "weights": "noise", "degree": 5},
    ),
    "q-learning, generator, value-weighted": (
        "q-learning",
        {"q_form": "generator", "weights": "value", "degree": 9},
    ),
}


def problem(setting: str, seed: int):
    from exploratory.testing import family

    return {
        "scalar": family.scalar_problem,
        "matrix": family.matrix_problem,
        "finite": family.finite_problem,
        "ergodic": family.ergodic_problem,
    }[setting](seed)


def limit_job(job: tuple) -> dict:
    """The plug-in's expected shares on one problem at one budget."""
    from exploratory.learn.limit import PlugIn

    setting, pseed, steps = job
    t0 = time.perf_counter()
    plug = PlugIn(problem(setting, pseed), steps * S.DT)
    share = plug.share(S.TOLERANCES, points=81, seed=pseed)
    return {
        "setting": setting, "problem": pseed, "steps": steps, "d": plug.d,
        "share": {f"{t:g}": v for t, v in share.items()}, "seconds": time.perf_counter() - t0,
    }  # fmt: skip


def _learn(learner: str, env, steps: int, seed: int):
    """The learner as ``exploratory learn`` runs it in the environment's setting."""
    from exploratory.tasks.learn import LEARNERS as TABLE

    if learner in REFERENCES:
        return _true_noise(env, steps, seed, weights=learner == "plug-in, true-noise weights")
    name, extra = VARIANTS.get(learner, (learner, {}))
    lr = TABLE[type(env.setting)][name]
    return lr.run(env, lr.config(steps=steps, seed=seed, **extra))


def _true_noise(env, steps: int, seed: int, weights: bool = False):
    """A reference, not a learner: the plug-in's estimate from ``steps`` steps at the
    optimum's mean (exploration variance 1, the learners' behaviour) on the run's stream, with
    the true noise C, D put in place of the estimated ones (continuing settings only). With
    ``weights``, the drift (A, B) is refitted by generalised least squares weighted by the
    true noise (:func:`_true_weights_drift`) instead of the fitted one."""
    from exploratory.learn.collect import collect, explore, start
    from exploratory.learn.plug_in import estimate_problem
    from exploratory.learn.result import LearnResult
    from exploratory.learn.transitions import Transitions
    from exploratory.lq import solve

    p = env._problem  # the benchmark's own reference may read the model
    ro, data = start(env, seed), Transitions.empty(p.n, p.m)
    collect(ro, explore(solve(p).policy, 1.0), steps, data)
    est = estimate_problem(data, env.dt, env.setting, env.lam).replace(C=p.C, D=p.D)
    if weights:
        A, B = _true_weights_drift(p, data, env.dt)
        est = est.replace(A=A, B=B)
    name = "plug-in, true-noise weights" if weights else "plug-in, true noise"
    return LearnResult(solve(est).policy, ro.steps, (), name)


def _true_weights_drift(p, data, dt: float, floor: float = 1e-3):
    """(A, B) by generalised least squares of dX/dt on (1, x, u), each transition weighted by
    dt (S + floor s I)^-1 with S = sum_j (C_j x + D_j u)(C_j x + D_j u)' the true noise and s
    its median trace / n: the drift fit of ``exploratory.learn.dynamics`` with the true noise
    in place of the fitted one (and a floor of the same relative size, since S is singular
    where d < n)."""
    x, u = data.x, data.u
    n = x.shape[1]
    sig = np.einsum("jab,kb->kaj", p.C, x) + np.einsum("jab,kb->kaj", p.D, u)
    Sn = np.einsum("kaj,kbj->kab", sig, sig)
    level = floor * float(np.median(np.trace(Sn, axis1=1, axis2=2))) / n
    W = dt * np.linalg.inv(Sn + level * np.eye(n))
    F = np.concatenate([np.ones((len(x), 1)), x, u], axis=1)
    y = (data.xn - x) / dt
    k = F.shape[1]
    # the normal equations of vec(coef) (row-major by state): sum_k (W_k kron F_k F_k')
    normal = np.einsum("kab,ki,kj->aibj", W, F, F).reshape(n * k, n * k)
    rhs = np.einsum("kab,kb,ki->ai", W, y, F).reshape(n * k)
    coef = np.linalg.solve(normal, rhs).reshape(n, k)
    return coef[:, 1 : 1 + n], coef[:, 1 + n :]


def run_job(job: tuple) -> dict:
    """One learner run, scored exactly, with its own noise and the plug-in's gap there."""
    from exploratory.errors import ExploratoryError
    from exploratory.learn.env import LQVectorEnv
    from exploratory.learn.limit import PlugIn, replay_noise
    from exploratory.learn.scoring import score_policy, worst_gap

    setting, pseed, steps, lseed, learner = job
    p = problem(setting, pseed)
    seed = S.run_seed(setting, pseed, lseed)
    row = {"setting": setting, "problem": pseed, "steps": steps, "seed": lseed,
           "learner": learner}  # fmt: skip
    t0 = time.perf_counter()
    try:
        res = _learn(learner, LQVectorEnv(S.COPIES, p, dt=S.DT), steps, seed)
        row.update(status="ok", worst=worst_gap(score_policy(p, res.policy)))
        row["env_steps"] = res.env_steps
    except ExploratoryError as e:
        row.update(status="refused", error=str(e), worst=float("inf"), env_steps=steps)
    row["seconds"] = time.perf_counter() - t0
    z, escaped = replay_noise(p, seed, row["env_steps"], copies=S.COPIES, dt=S.DT)
    row.update(z=z.tolist(), escaped=escaped)
    row["plug_in"] = PlugIn(p, row["env_steps"] * S.DT).gap(z)
    return row


def jobs(split: str, settings: tuple[str, ...], learners=None) -> tuple[list, list]:
    """The limit jobs and the runs, of every learner of each setting or of ``learners``."""
    sp = S.SPLITS[split]
    lim = [(s, k, b) for s in settings for k in sp[s] for b in S.BUDGETS[s]]
    runs = [
        (s, k, b, x, lr) for s, k, b in lim for x in sp["seeds"] for lr in LEARNERS[s]
        if learners is None or lr in learners
    ]  # fmt: skip
    return lim, runs


def interval(k: int, n: int) -> tuple[float, float]:
    """The Clopper-Pearson 95 % interval of a binomial share k / n."""
    ci = binomtest(k, n).proportion_ci(0.95, method="exact")
    return float(ci.low), float(ci.high)


def summary(res: dict) -> list[dict]:
    """Per setting, budget, learner and tolerance: the limit, the learner's share and interval,
    the verdict and the run-by-run agreement."""
    out = []
    for setting in res["settings"]:
        for steps in S.BUDGETS[setting]:
            lim = [r for r in res["limits"] if r["setting"] == setting and r["steps"] == steps]
            for learner in [x for x in LEARNERS[setting] if x in _names(res)]:
                runs = [
                    r for r in res["runs"]
                    if (r["setting"], r["steps"], r["learner"]) == (setting, steps, learner)
                ]  # fmt: skip
                for tol in S.TOLERANCES:
                    out.append(_row(setting, steps, learner, tol, lim, runs))
    return out


def _names(res: dict) -> set[str]:
    return {r["learner"] for r in res["runs"]}


def _row(setting: str, steps: int, learner: str, tol: float, lim: list, runs: list) -> dict:
    expected = float(np.mean([r["share"][f"{tol:g}"] for r in lim]))
    ok = [r["worst"] <= tol for r in runs]
    plug = [r["plug_in"] <= tol for r in runs]
    k, n = sum(ok), len(ok)
    lo, hi = interval(k, n)
    share = k / n
    return {
        "setting": setting, "steps": steps, "learner": learner, "tolerance": tol,
        "limit": expected, "k": k, "n": n, "share": share, "ci": [lo, hi],
        "at_limit": bool(share >= expected - 0.03 or lo <= expected <= hi),
        "agreement": float(np.mean([a == b for a, b in zip(ok, plug)])),
        "plug_in_at_own_z": float(np.mean(plug)),
        "median_gap": float(np.median([r["worst"] for r in runs])),
        "median_plug_in_gap": float(np.median([r["plug_in"] for r in runs])),
    }  # fmt: skip


def _pct(v: float) -> str:
    return "inf" if not np.isfinite(v) else f"{100 * v:.3g} %"


def markdown(res: dict) -> str:
    m = res["machine"]
    only = tuple(res["settings"]) != SETTINGS
    flag = f" --settings {','.join(res['settings'])}" if only else ""
    if res.get("learners"):
        flag += f' --learners "{";".join(res["learners"])}"'
    lines = [
        f"# The learners against the information limit: split `{res['split']}`",
        "",
        f"Command: `python benchmarks/learning_limit.py --split {res['split']}{flag}`. Split "
        f"fixed at commit `{res['split_commit']}` (benchmarks/limit_splits.py); "
        f"{res['status']}. Code `{res['code_commit']}`. Machine: {m['platform']}, "
        f"{m['cpus']} CPUs, numpy {m['numpy']}, {m['date']}. Wall time {res['seconds']:.0f} s.",
        "",
        "A run succeeds within a tolerance when the worst of its exact gaps (the gap left over "
        "X0 ~ U(-2, 2), the gaps at x0 = -1 and +1) is within it. The limit is the efficient "
        "plug-in's expected share (mean over the problems); at the limit when the learner's "
        "share is within 3 points of it, above it, or its 95 % interval holds it. Agreement: "
        "the share of runs where the learner's verdict is the plug-in's at the run's own noise.",
        "",
        "| setting | steps | learner | tolerance | limit | learner's share | 95 % interval | "
        "at the limit | agreement | median gap | plug-in's median gap at the runs' noise |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for s in res["summary"]:
        lines.append(
            f"| {s['setting']} | {s['steps']} | {s['learner']} | {s['tolerance']:.1%} | "
            f"{s['limit']:.1%} | "
            f"{s['k']}/{s['n']} ({s['share']:.1%}) | [{s['ci'][0]:.1%}, {s['ci'][1]:.1%}] | "
            f"{'yes' if s['at_limit'] else 'no'} | {s['agreement']:.1%} | "
            f"{_pct(s['median_gap'])} | {_pct(s['median_plug_in_gap'])} |"
        )
    lines += _per_problem(res)
    return "\n".join(lines) + "\n"


def _per_problem(res: dict) -> list[str]:
    """Per problem and budget: the limit at 1 %, each learner's share and median worst gap."""
    names = sorted({r["learner"] for r in res["runs"]})
    lines = ["", "## Per problem (at 1 %)", ""]
    lines += ["| setting | problem | steps | limit | " + " | ".join(names) + " |"]
    lines += ["|---|---|---|---|" + "---|" * len(names)]
    for r in res["limits"]:
        key = (r["setting"], r["problem"], r["steps"])
        cells = []
        for name in names:
            runs = [
                x for x in res["runs"]
                if (x["setting"], x["problem"], x["steps"]) == key and x["learner"] == name
            ]  # fmt: skip
            if not runs:
                cells.append("-")
                continue
            ok = sum(x["worst"] <= 0.01 for x in runs)
            med = float(np.median([x["worst"] for x in runs]))
            bad = sum(x["status"] != "ok" for x in runs)
            cells.append(
                f"{ok}/{len(runs)}, median {_pct(med)}" + (f", {bad} refused" if bad else "")
            )
        lines.append(
            f"| {r['setting']} | {r['problem']} | {r['steps']} | {r['share']['0.01']:.1%} | "
            + " | ".join(cells)
            + " |"
        )
    return lines


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--split", choices=sorted(S.SPLITS), default="limit-dev")
    ap.add_argument("--settings", default=",".join(SETTINGS))
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument(
        "--learners",
        default="",
        help="run only these learners or references (separated by ';'), into a file of their own",
    )
    ap.add_argument("--from-json", action="store_true", help="rewrite the .md from the .json")
    ap.add_argument(
        "--limits-from",
        default="",
        help="take the limits from this results file of the same split and settings (they "
        "depend on the problems and budgets alone) instead of computing them again",
    )
    args = ap.parse_args()
    settings = tuple(s for s in args.settings.split(",") if s)
    bad = [s for s in settings if s not in SETTINGS]
    if bad:
        raise SystemExit(f"error: --settings: unknown {bad}; the settings are {SETTINGS}")
    suffix = "" if settings == SETTINGS else "_" + "-".join(settings)
    learners = tuple(x.strip() for x in args.learners.split(";") if x.strip()) or None
    known = {x for s in settings for x in LEARNERS[s]}
    if learners and not set(learners) <= known:
        raise SystemExit(f"error: --learners: unknown {sorted(set(learners) - known)}")
    if learners:
        suffix += "_" + "-".join(x.replace(",", "").replace(" ", "-") for x in learners)
    stem = RESULTS / f"learning_limit_{args.split}{suffix}"
    if args.from_json:
        res = json.loads(stem.with_suffix(".json").read_text())
        save(stem, res, markdown(res))
        return
    t0 = time.perf_counter()
    lim, runs = jobs(args.split, settings, learners)
    with ProcessPoolExecutor(args.workers) as ex:
        if args.limits_from:
            limits = _reused_limits(Path(args.limits_from), args.split, lim)
        else:
            limits = _progress("limits", ex.map(limit_job, lim), len(lim))
        rows = _progress("runs", ex.map(run_job, runs, chunksize=4), len(runs))
    res = {
        "split": args.split, "settings": list(settings), "status": S.STATUS[args.split],
        "split_commit": _split_commit(), "code_commit": code_commit(), "machine": machine(),
        "seconds": time.perf_counter() - t0, "limits": limits, "runs": rows,
        "learners": list(learners or ()),
        "limits_from": Path(args.limits_from).name if args.limits_from else None,
    }  # fmt: skip
    res["summary"] = summary(res)
    save(stem, res, markdown(res))


def _reused_limits(path: Path, split: str, lim: list) -> list:
    """The limits of an earlier results file of ``split``, which must hold exactly the limit
    jobs ``lim`` (setting, problem, budget)."""
    old = json.loads(path.read_text())
    have = sorted((r["setting"], r["problem"], r["steps"]) for r in old["limits"])
    if old["split"] != split or have != sorted(lim):
        raise SystemExit(f"error: --limits-from: {path} does not hold the limits of this run")
    return old["limits"]


def _progress(what: str, results, total: int) -> list:
    """Collect ``results``, printing progress to stderr every tenth of ``total``."""
    out = []
    for i, r in enumerate(results, 1):
        out.append(r)
        if i == total or i % max(1, total // 10) == 0:
            print(f"{what}: {i}/{total}", file=sys.stderr, flush=True)
    return out


def _split_commit() -> str:
    """The last commit that changed the splits file (a split is fixed by the commit that adds
    it, and the splits file changes only to add one)."""
    import subprocess

    out = subprocess.run(
        ["git", "log", "-1", "--format=%h", "--", "benchmarks/limit_splits.py"],
        cwd=Path(__file__).parent.parent, capture_output=True, text=True, check=False,
    )  # fmt: skip
    return (out.stdout.split() or ["uncommitted"])[0]


if __name__ == "__main__":
    main()
