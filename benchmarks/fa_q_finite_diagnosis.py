"""Why the finite-horizon function-approximation learner misses (``docs/learning.md``): its fit
from the optimum's own transitions, on development problems, against the HJB optimum.

Run:  python benchmarks/fa_q_finite_diagnosis.py [--q-form free|generator]
Writes benchmarks/results/fa_q_finite_diagnosis.{json,md} (the free form, the learner's
default), or fa_q_finite_diagnosis_generator.{json,md}.

For problems 1, 2, 4 and 5 of the nonlinear family (development problems of its test split),
in the finite-horizon form of the ``finite`` split (T = 1, h = -x^2 / 2) and in their own
discounted form: 50 000 transitions at dt = 0.05 of the HJB optimum's Gibbs policy (10 copies
of the environment, seed 3), and the learner's fit (``learn.fa_q._fit``) with that policy as
the target. On [-2, 2] (81 states), at t = 0, 0.5 and 0.9 on the finite horizon:

* the critic's error, max |J - v*| / max |v*|;
* the q-function's curvature error, max |c - c*| / |c*|, with c* = -lam / (2 v*(x)) the
  curvature whose Gibbs variance is the optimum's;
* the same two on the data's own states at that time (the transitions within dt / 2 of t on
  the finite horizon, all of them otherwise), as root mean squares relative to v*'s and to
  |c*|, and the range of those states (their 3 % and 97 % quantiles).

A fit that recovers the optimum's q has both small; the improvement's variance is -lam / (2c),
and its mean step is -b / (2c).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _machine import code_commit, machine, save  # noqa: E402

from exploratory.learn.collect import collect, start  # noqa: E402
from exploratory.learn.env import LQVectorEnv  # noqa: E402
from exploratory.learn.fa_features import kron, legendre, psi  # noqa: E402
from exploratory.learn.fa_q import FAQConfig, _fit  # noqa: E402
from exploratory.learn.transitions import Transitions  # noqa: E402
from exploratory.tasks.learn_diffusion import setting_of  # noqa: E402
from exploratory.testing.nonlinear_family import nonlinear_problem  # noqa: E402

RESULTS = Path(__file__).parent / "results"
PROBLEMS, TIMES = (1, 2, 4, 5), (0.0, 0.5, 0.9)
XS = np.linspace(-2, 2, 81)


def _policy(opt, finite: bool):
    """The optimum's Gibbs policy as the learner's mv: of (x) or of (x, t)."""
    if not finite:
        return lambda x: (np.interp(x, opt.x, opt.mean), np.interp(x, opt.x, opt.variance))
    steps = opt.t.size - 1

    def mv(x, t):
        k = np.clip(np.rint(np.asarray(t) / opt.t[-1] * steps).astype(int), 0, steps)
        mean, var = np.empty_like(x), np.empty_like(x)
        for j in np.unique(k):
            at = k == j
            mean[at] = np.interp(x[at], opt.x, opt.mean[j])
            var[at] = np.interp(x[at], opt.x, opt.variance[j])
        return mean, var

    return mv


def _errors(cfg: dict, finite: bool, q_form: str) -> list[dict]:
    how = setting_of(cfg)
    model, setting = how.read(cfg)
    opt, _ = how.optimum(model, setting)
    mv = _policy(opt, finite)
    env = LQVectorEnv(10, cfg, dt=0.05)
    ro, data = start(env, 3), Transitions.empty(2 if finite else 1, 1)

    def draw(x, rng):
        m, v = mv(x[:, 0], x[:, 1]) if finite else mv(x[:, 0])
        return m[:, None] + np.sqrt(v)[:, None] * rng.standard_normal((x.shape[0], 1))

    collect(ro, draw, 50_000, data)
    fc = FAQConfig(q_form=q_form)
    fit = _fit(data, mv, env.dt, env.rho, env.lam, fc, False, 1.0 if finite else None)
    rows = []
    for t in TIMES if finite else (None,):
        at = np.abs(data.x[:, 1] - t) < 0.5 * env.dt if finite else slice(None)
        seen = data.x[at, 0]
        grid = _slice_errors(fc, fit, mv, opt, env.lam, t, XS)
        on = _slice_errors(fc, fit, mv, opt, env.lam, t, seen, "data_")
        span = [float(q) for q in np.quantile(seen, [0.03, 0.97])]
        rows.append({"t": t, **grid, **on, "data_range": span})
    return rows


def _slice_errors(fc, fit, mv, opt, lam, t, xs, prefix: str = "") -> dict:
    """The critic's and the curvature's relative errors at the states ``xs`` (at time t on a
    finite horizon, t None otherwise): the largest on the grid of [-2, 2]; root mean square
    over the data's states (``prefix`` "data_")."""
    if t is None:
        J, (_, c) = psi(xs, fc) @ fit.theta, fit.coef(xs, (), mv(xs)[0])
        v, var = np.interp(xs, opt.x, opt.value), np.interp(xs, opt.x, opt.variance)
    else:
        ts = np.full(xs.shape, t)
        J = kron(legendre(ts, 1.0, fc), psi(xs, fc)) @ fit.theta
        _, c = fit.coef(xs, (ts,), mv(xs, ts)[0])
        k = int(round(t / opt.t[-1] * (opt.t.size - 1)))
        v, var = np.interp(xs, opt.x, opt.value[k]), np.interp(xs, opt.x, opt.variance[k])
    cstar = -lam / (2 * var)
    if prefix:
        critic = float(np.sqrt(np.mean((J - v) ** 2) / np.mean(v**2)))
        curvature = float(np.sqrt(np.mean(((c - cstar) / cstar) ** 2)))
    else:
        critic = float(np.max(np.abs(J - v)) / np.max(np.abs(v)))
        curvature = float(np.max(np.abs(c - cstar) / np.abs(cstar)))
    return {f"{prefix}critic_error": critic, f"{prefix}curvature_error": curvature}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--q-form", default="free", choices=("free", "generator"))
    q_form = ap.parse_args().q_form
    out = {}
    for i in PROBLEMS:
        cfg = nonlinear_problem(i)
        kind = cfg.pop("kind")
        finite = {**cfg, "horizon": 1.0, "terminal": "-0.5*x**2"}
        out[str(i)] = {"kind": kind, "finite": _errors(finite, True, q_form),
                       "discounted": _errors(cfg, False, q_form)}  # fmt: skip
        print(i, out[str(i)], flush=True)
    data = {"code_commit": code_commit(), "machine": machine(), "q_form": q_form,
            "problems": out}  # fmt: skip
    flag = "" if q_form == "free" else f" --q-form {q_form}"
    lines = [
        "# The function-approximation learner's fit from the optimum's transitions", "",
        f"`python benchmarks/fa_q_finite_diagnosis.py{flag}` at {data['code_commit']}, "
        f"{data['machine']['date']}. q's {q_form} form. Relative errors on [-2, 2].", "",
        "| problem | kind | setting | t | critic error | curvature error | on the data: critic "
        "| curvature | the data's states (3-97 %) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]  # fmt: skip
    for i, r in out.items():
        for setting in ("discounted", "finite"):
            for row in r[setting]:
                t = "–" if row["t"] is None else f"{row['t']:g}"
                err = f"{row['critic_error']:.3f} | {row['curvature_error']:.2f}"
                on = (f"{row['data_critic_error']:.3f} | {row['data_curvature_error']:.2f} | "
                      f"[{row['data_range'][0]:.2f}, {row['data_range'][1]:.2f}]")  # fmt: skip
                lines.append(f"| {i} | {r['kind']} | {setting} | {t} | {err} | {on} |")
    name = "fa_q_finite_diagnosis" + ("" if q_form == "free" else f"_{q_form}")
    save(RESULTS / name, data, "\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
