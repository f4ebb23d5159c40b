"""The figures the README and docs/ quote, each computed from its committed results file.

A document quotes a figure between two markers, ``<!--c:NAME-->91 %<!--/c-->``, and
``tests/test_claims.py`` checks that the text between them is exactly what :data:`CLAIMS`
computes from ``benchmarks/results/``. A figure that drifts from its results file, or a
results file rerun without its figures updated, fails the test.

Each claim names its file and how the figure is read from it (a key path into the JSON, or a
function of the JSON), and its format.
"""

from __future__ import annotations

import json
import math
import pathlib
from collections.abc import Callable
from functools import cache, partial
from typing import Any

RESULTS = pathlib.Path(__file__).resolve().parents[1] / "benchmarks" / "results"


@cache
def load(name: str) -> Any:
    return json.loads((RESULTS / name).read_text())


def key(name: str, *path: str | int) -> Callable[[], Any]:
    """The value at the key path ``path`` (keys and list indices) of a results file."""

    def read() -> Any:
        v = load(name)
        for part in path:
            v = v[part]
        return v

    return read


def pct(digits: int = 0) -> Callable[[float], str]:
    return lambda v: f"{100 * v:.{digits}f} %"


def sci(digits: int = 1) -> Callable[[float], str]:
    return lambda v: f"{v:.{digits}e}"


def fixed(digits: int) -> Callable[[float], str]:
    return lambda v: f"{v:.{digits}f}"


def share(rows: Callable[[], list], keep: Callable[[dict], bool], ok: Callable[[dict], bool]):
    """'k of n' over the rows that ``keep`` selects, k those where ``ok`` holds."""

    def read() -> str:
        sel = [r for r in rows() if keep(r)]
        return f"{sum(ok(r) for r in sel)} of {len(sel)}"

    return read


def _carex(case: int, field: str) -> Callable[[], Any]:
    return lambda: next(r for r in load("riccati_scale.json")["carex"] if r["case"] == case)[field]


def _carex_worst() -> float:
    """The largest distance to SciPy's X over the cases SciPy solves accurately (not flagged
    by its own test) that have a closed-loop margin (not case 13)."""
    rows = load("riccati_scale.json")["carex"]
    return max(r["error"] for r in rows
               if not r["scipy_known_failure"] and r["scipy_abscissa"] < -1e-10)  # fmt: skip


def _riccati_times() -> tuple[float, float, float]:
    data = load("riccati_scale.json")
    by_n = {r["n"]: r["noise_s"] for r in data["scale"]}
    return by_n[100], by_n[400], data["slope_noise"]


def _hjb_worst() -> float:
    worst = 0.0
    for split in ("train", "test", "confirm", "confirm2", "confirm3", "confirm4", "hjb-dev"):
        for r in load(f"problem_family_{split}.json")["hjb"]:
            worst = max(worst, r["value_error"], r["mean_error"], r["variance_error"])
    return worst


def _hjb_count() -> int:
    splits = ("train", "test", "confirm", "confirm2", "confirm3", "confirm4", "hjb-dev")
    return sum(len(load(f"problem_family_{s}.json")["hjb"]) for s in splits)


def _emv_rows(learner: str, split: str = "test") -> Callable[[], list]:
    name = f"emv_grid_{split}.json"
    return lambda: [r for r in load(name)["rows"] if r["learner"] == learner]


def _within(r: dict, tol: float) -> bool:
    """A learning run within ``tol`` of the gap, over X0 and at x0 = -1 and +1."""
    if r["status"] != "ok" or r["gap"] is None:
        return False
    return r["gap"] <= tol and all(g is not None and g <= tol for g in r["gap_at"].values())


def _ablation(variant: str, steps: int, within: bool, form: str) -> Callable[[], str]:
    def read() -> str:
        rows = [r for r in load("problem_family_train_ablation.json")["learning"]
                if r["variant"] == variant and r["steps"] == steps]  # fmt: skip
        k = sum(_within(r, 0.01) == within for r in rows)
        return f"{k} of {len(rows)}" if form == "count" else f"{100 * k / len(rows):.1f} %"

    return read


_EPISODES10 = "episodes of 10 time units (the earlier default)"
_ITO = "critic without the control variate (increment = ito)"

_HJB_SPLITS = (
    ("train", "train (development)"),
    ("test", "test"),
    ("confirm", "confirm"),
    ("confirm2", "confirm2 (development: prompted a change of the solver)"),
    ("confirm3", "confirm3"),
    ("hjb-dev", "hjb-dev (development: the refinement developed on it)"),
    ("confirm4", "confirm4 (held out for the refinement)"),
)


def _hjb_table() -> str:
    """The HJB solver on the family's splits, the table of docs/hjb.md."""
    keys = ("value_error", "mean_error", "variance_error")
    lines = [
        "| split | problems | converged | value, mean and variance within 1e-6 | worst value / "
        "mean / variance error | seconds, median / max |",
        "|---|---|---|---|---|---|",
    ]
    for split, label in _HJB_SPLITS:
        rows = load(f"problem_family_{split}.json")["hjb"]
        ok = [r for r in rows if r["status"] == "ok"]
        good = [r for r in ok if max(r[k] for k in keys) <= 1e-6]
        worst = " / ".join(f"{max(r[k] for r in ok):.1e}" for k in keys)
        secs = sorted(r["seconds"] for r in ok)
        med = secs[len(secs) // 2] if len(secs) % 2 else 0.5 * sum(secs[len(secs) // 2 - 1 :][:2])
        lines.append(
            f"| {label} | {len(rows)} | {len(ok)} | {len(good)} | {worst} | "
            f"{med:.2f} / {max(secs):.2f} |"
        )
    return "\n" + "\n".join(lines) + "\n"


def _hjb_lq_worst() -> float:
    rows = load("hjb_accuracy.json")["rows"]
    return max(r["rel_error_inner"] for k in ("LQ-1", "LQ-2") for r in rows[k])


#: name -> (read the value from its results file, format it)
#: The limit benchmark's settings, each run (and its results file written) on its own.
LIMIT_SETTINGS = ("scalar", "matrix", "finite", "ergodic")


_HS = "hjb_settings_accuracy.json"
#: The settings of the splits that hold fewer than all four.
LIMIT_SPLIT_SETTINGS = {"limit-finite-2": ("finite",), "limit-dev": ("finite",)}
#: Per setting, the results files of references run on their own (``--learners``).
LIMIT_REFERENCES = {"matrix": ("plug-in-true-noise-weights",)}
#: The references' names in the summaries (not learners).
LIMIT_REFERENCE_NAMES = ("plug-in, true noise", "plug-in, true-noise weights")


#: Result sets of the limit benchmark read from files of their own (``--learners``), by a key
#: of their own: the finite-horizon q-learner's generator form.
LIMIT_FILES = {
    "limit-dev-generator": ("learning_limit_limit-dev_finite_q-learning-generator.json",),
    "limit-finite-3": ("learning_limit_limit-finite-3_finite_q-learning-generator.json",),
    "limit-finite-4": (
        "learning_limit_limit-finite-4_finite_q-learning-generator-value-weighted.json",
    ),
    "limit-matrix-4": ("learning_limit_limit-matrix-4_matrix_q-learning-plug-in.json",),
    "limit-finite-4-noise": ("learning_limit_limit-finite-4_finite_q-learning-generator.json",),
}
#: The learner of each of ``LIMIT_FILES`` (the generator form where not named), and its
#: setting (the finite horizon where not named).
LIMIT_FILE_LEARNER = {
    "limit-finite-4": "q-learning, generator, value-weighted",
    "limit-matrix-4": "q-learning",
}
LIMIT_FILE_SETTING = {"limit-matrix-4": "matrix"}


def _file_setting(key: str) -> str:
    """The setting of the result set ``key`` of ``LIMIT_FILES``."""
    return LIMIT_FILE_SETTING.get(key, "finite")


def _file_learner(key: str) -> str:
    """The learner of the result set ``key`` of ``LIMIT_FILES``."""
    return LIMIT_FILE_LEARNER.get(key, "q-learning, generator")


def _limit_rows(split: str) -> list[dict]:
    """The summary rows of the limit benchmark's per-setting results files of ``split``, each
    setting's references after its learners (or of the files of ``LIMIT_FILES[split]``)."""
    if split in LIMIT_FILES:
        return [r for f in LIMIT_FILES[split] for r in load(f)["summary"]]
    rows = []
    for s in LIMIT_SPLIT_SETTINGS.get(split, LIMIT_SETTINGS):
        rows += load(f"learning_limit_{split}_{s}.json")["summary"]
        for ref in LIMIT_REFERENCES.get(s, ()):
            rows += load(f"learning_limit_{split}_{s}_{ref}.json")["summary"]
    return rows


def _limit_table(split: str) -> Callable[[], str]:
    """The limit benchmark's summary as a markdown table: per setting, budget, learner and
    tolerance, the limit, the learner's share with its interval, and the agreement with the
    plug-in at each run's own noise."""

    def read() -> str:
        rows = _limit_rows(split)
        lines = [
            "| setting | steps | learner | tolerance | limit | share (runs) | 95 % interval | "
            "at the limit | agreement |",
            "|---|---|---|---|---|---|---|---|---|",
        ]
        for r in rows:
            lo, hi = r["ci"]
            lines.append(
                f"| {r['setting']} | {r['steps'] // 1000}k | {r['learner']} | "
                f"{100 * r['tolerance']:g} % | {100 * r['limit']:.1f} % | "
                f"{100 * r['share']:.1f} % ({r['k']}/{r['n']}) | "
                f"{100 * lo:.1f}–{100 * hi:.1f} % | {'yes' if r['at_limit'] else '**no**'} | "
                f"{100 * r['agreement']:.0f} % |"
            )
        return "\n".join(lines)

    return read


def _limit_medians(split: str, setting: str, learner: str) -> Callable[[], str]:
    """The learner's median worst gap and the plug-in's at the runs' own noise, per budget."""

    def read() -> str:
        rows = [
            r for r in _limit_rows(split)
            if r["setting"] == setting and r["learner"] == learner and r["tolerance"] == 0.01
        ]  # fmt: skip
        return "; ".join(
            f"{r['steps'] // 1000}k: {100 * r['median_gap']:.3g} % against "
            f"{100 * r['median_plug_in_gap']:.3g} %"
            for r in rows
        )

    return read


def _limit_share(split: str, setting: str, learner: str, steps: int, tol: float):
    """'share (limit L)' of one row of the limit benchmark's summary."""

    def read() -> str:
        want = (setting, learner, steps, tol)
        (r,) = [
            r for r in _limit_rows(split)
            if (r["setting"], r["learner"], r["steps"], r["tolerance"]) == want
        ]  # fmt: skip
        return f"{100 * r['share']:.1f} % (limit {100 * r['limit']:.1f} %)"

    return read


def _limit_cells(split: str, setting: str, learner: str) -> Callable[[], str]:
    """'at the limit in k of n cells (...)': the (budget, tolerance) cells where the learner is
    at the limit, and those where it is not."""

    def read() -> str:
        rows = [
            r for r in _limit_rows(split) if (r["setting"], r["learner"]) == (setting, learner)
        ]  # fmt: skip
        name = {True: "at", False: "not at"}
        cells = [
            f"{r['steps'] // 1000}k steps within {100 * r['tolerance']:g} %: "
            f"{name[r['at_limit']]} the limit"
            for r in rows
        ]
        k = sum(r["at_limit"] for r in rows)
        return f"at the limit in {k} of {len(rows)} cells ({'; '.join(cells)})"

    return read


def _limit_misses(key: str, steps: int, tol: float, problems: tuple[int, ...]):
    """'p: k of n (the efficient plug-in j)' per problem: the runs of the result set ``key`` of
    ``LIMIT_FILES`` beyond ``tol`` at ``steps``, and the efficient plug-in's at their noise."""

    def read() -> str:
        runs = [r for f in LIMIT_FILES[key] for r in load(f)["runs"] if r["steps"] == steps]
        out = []
        for p in problems:
            sel = [r for r in runs if r["problem"] == p]
            k = sum(r["worst"] > tol for r in sel)
            j = sum(r["plug_in"] > tol for r in sel)
            out.append(f"{p}: {k} of {len(sel)} (the efficient plug-in {j})")
        return "; ".join(out)

    return read


def _limit_agreement(split: str, setting: str, learner: str, steps: int):
    """'a % and b %': the run-by-run agreement with the plug-in at 1 % and at 0.2 %."""

    def read() -> str:
        rows = [
            r for r in _limit_rows(split)
            if (r["setting"], r["learner"], r["steps"]) == (setting, learner, steps)
        ]  # fmt: skip
        by = {r["tolerance"]: r["agreement"] for r in rows}
        return f"{100 * by[0.01]:.0f} % and {100 * by[0.002]:.0f} %"

    return read


def _limit_disagreements(split: str, setting: str, learner: str, steps: int, tol: float):
    """'k of n': of the runs whose verdict differs from the plug-in's at the run's own noise,
    those where that plug-in's gap is within a factor of two of the tolerance."""

    def read() -> str:
        runs = load(f"learning_limit_{split}_{setting}.json")["runs"]
        sel = [r for r in runs if (r["learner"], r["steps"]) == (learner, steps)]
        dis = [r for r in sel if (r["worst"] <= tol) != (r["plug_in"] <= tol)]
        near = [r for r in dis if tol / 2 <= r["plug_in"] <= 2 * tol]
        return f"{len(near)} of {len(dis)}"

    return read


def _limit_problems_over(split: str, setting: str, learner: str, steps: int, tol: float):
    """'k of n': the problems on which the learner's median worst gap exceeds the tolerance."""

    def read() -> str:
        runs = load(f"learning_limit_{split}_{setting}.json")["runs"]
        by: dict[int, list[float]] = {}
        for r in runs:
            if (r["learner"], r["steps"]) == (learner, steps):
                by.setdefault(r["problem"], []).append(r["worst"])
        over = sum(sorted(v)[len(v) // 2] > tol for v in by.values())  # the upper median
        return f"{over} of {len(by)}"

    return read


_SETTING_NAMES = {"scalar": "scalar discounted", "matrix": "matrix discounted",
                  "finite": "finite horizon", "ergodic": "ergodic"}  # fmt: skip


def _matrix_share(learner: str, tol: float, split: str = "limit-matrix-2") -> Callable[[], str]:
    """'share (limit L)' of a learner on a held-out matrix split of its own (the second, or
    ``split``)."""

    def read() -> str:
        rows = load(f"learning_limit_{split}_matrix_q-learning-plug-in.json")["summary"]
        (r,) = [x for x in rows if x["learner"] == learner and x["tolerance"] == tol]
        return f"{100 * r['share']:.1f} % (limit {100 * r['limit']:.1f} %)"

    return read


def _matrix3_rank_one() -> str:
    """On limit-matrix-3's problems of three states and one Brownian motion: 'k of n runs'
    beyond 0.2 % for each learner and for the efficient plug-in at the runs' own noise."""
    from exploratory.testing.family import matrix_problem

    res = load("learning_limit_limit-matrix-3_matrix_q-learning-plug-in.json")
    probs = sorted({r["problem"] for r in res["runs"]})
    sel = [p for p in probs if (matrix_problem(p).n, matrix_problem(p).d) == (3, 1)]
    out = []
    for name in ("q-learning", "plug-in"):
        runs = [r for r in res["runs"] if r["learner"] == name and r["problem"] in sel]
        out.append(f"{name} {sum(r['worst'] > 0.002 for r in runs)} of {len(runs)}")
    runs = [r for r in res["runs"] if r["learner"] == "q-learning" and r["problem"] in sel]
    eff = sum(r["plug_in"] > 0.002 for r in runs)
    return f"problems {', '.join(map(str, sel))}: {'; '.join(out)}; the efficient plug-in {eff}"


def _limit_where(split: str) -> Callable[[], str]:
    """Per setting, the learners at the limit at every budget and tolerance of the split
    (the references, which read the model's noise, excluded: they are not learners)."""

    def read() -> str:
        rows = [r for r in _limit_rows(split) if r["learner"] not in LIMIT_REFERENCE_NAMES]
        parts = []
        for s in LIMIT_SETTINGS:
            mine = [r for r in rows if r["setting"] == s]
            names = list(dict.fromkeys(r["learner"] for r in mine))
            at = [n for n in names if all(r["at_limit"] for r in mine if r["learner"] == n)]
            parts.append(f"{_SETTING_NAMES[s]}: {', '.join(at) if at else 'none'}")
        return "; ".join(parts)

    return read


def _reproduce_table() -> str:
    """The reproductions as a markdown table: per experiment, variant and cell, ours beside the
    published figures and the verdict (``reproduce.json``)."""
    lines = [
        "| experiment | variant | μ, σ | mean (sd) | variance | Sharpe ratio (sd) | published "
        "mean / variance / Sharpe | verdict |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for run in load("reproduce.json")["runs"]:
        for c in run.get("cells", ()):
            pub = c["published"]
            p = f"{pub['mean']:.3f} / {pub['variance']:.3f} / {pub['sharpe']:.3f}"
            if c["mean"] is None:
                ours = f"diverged on {c['diverged']} of {c['experiments']} | – | –"
            else:
                ours = (f"{c['mean']:.3f} ({c['mean_sd']:.3f}) | {c['variance']:.3f} | "
                        f"{c['sharpe']:.3f} ({c['sharpe_sd']:.3f})")  # fmt: skip
            lines.append(f"| {run['name']} | {run['variant']} | {c['mu']:g}, {c['sigma']:g} | "
                         f"{ours} | {p} | {c['verdict']} |")  # fmt: skip
    return "\n".join(lines)


def _reproduce_ergodic(
    name: str = "jia-zhou-2022-ergodic", file: str = "reproduce.json", variant: str = "paper"
) -> Any:
    (run,) = [r for r in load(file)["runs"] if r["name"] == name and r["variant"] == variant]
    return run


_JZ23 = "reproduce_jia_zhou_2023.json"


def _reproduce_ergodic_table(*where: str) -> Callable[[], str]:
    """An ergodic reproduction: the mean learned parameters (sd over repeats), V and the
    up-to-now average, beside the published phi* and the closed-form benchmarks."""

    def read() -> str:
        run = _reproduce_ergodic(*where)
        b = run["benchmarks"]
        sd = [f" ({v:.2g})" for v in run["phi_sd"]]
        return "\n".join([
            "| | φ₁ | φ₂ | e^φ₃ | learned V | up-to-now average reward |",
            "|---|---|---|---|---|---|",
            "| ours, mean (sd) | " + " | ".join(f"{v:.4f}{e}" for v, e in zip(run["phi"], sd))
            + f" | {run['V']:.4f} | {run['average_reward']:.4f} |",
            "| published φ*; the benchmarks | " + " | ".join(f"{v:g}" for v in run["phi_star"])
            + f" | {b['optimum_with_entropy']:.4f} | {b['omniscient_less_exploration_cost']:.4f} |",
        ])  # fmt: skip

    return read


def _diverged(*where: str) -> str:
    """'k of n repeats, at t from a to b (median m)': the repeats that left the range."""
    run = _reproduce_ergodic(*where)
    t = sorted(d[1] for d in run["diverged"])
    return (f"{len(t)} of {run['protocol']['repeats']} repeats, at t from {t[0]:.3g} to "
            f"{t[-1]:.3g} (median {t[len(t) // 2]:.3g})")  # fmt: skip


def _ode_variance(learner: str, at: float) -> str:
    """The mean ODE's e^phi3 at time ``at`` (ergodic_variance_ode.json)."""
    res = load("ergodic_variance_ode.json")
    return f"{res['variance'][learner][res['times'].index(at)]:.4f}"


def _ergodic_steps_named(name: str) -> Callable[[], str]:
    """A trajectory learner's steps to 1 % of the gap, per trajectory (ergodic_steps.json)."""

    def read() -> str:
        out = []
        for a in load("ergodic_steps.json")["trajectories"][name]:
            out.append(f"{a['steps']:,}" if a["steps"] is not None
                       else f"not within 1 % ({100 * a['gap_at_end']:.1f} % left)")  # fmt: skip
        return ", ".join(out)

    return read


def _reproduce_ergodic_errors() -> str:
    """'a %, b % and c %': the mean learned parameters' relative errors from phi*."""
    run = _reproduce_ergodic()
    e = [abs(m - s) / abs(s) for m, s in zip(run["phi"], run["phi_star"])]
    return f"{100 * e[0]:.1f} %, {100 * e[1]:.1f} % and {100 * e[2]:.1f} %"


def _reproduce_met(variant: str) -> Callable[[], str]:
    """'k of n cells' that the variant's reproduction met."""

    def read() -> str:
        (run,) = [
            r for r in load("reproduce.json")["runs"]
            if r["variant"] == variant and r["name"] == "wang-zhou-2020-table1"
        ]  # fmt: skip
        return f"{run['met']} of {run['of']} cells"

    return read


_JZ = "reproduce_jia_zhou_tables.json"


def _jz_runs() -> dict[str, Any]:
    return {r["name"][-6:]: r for r in load(_JZ)["runs"]}


def _jz_met() -> str:
    """'a, b and c of 28 cells' met, Tables 1, 2 and 3."""
    runs = _jz_runs()
    k = [runs[t]["met"] for t in ("table1", "table2", "table3")]
    return f"{k[0]}, {k[1]} and {k[2]} of {runs['table1']['of']} cells"


def _jz_diverged() -> str:
    """Cells with a diverged experiment, Tables 1 and 2."""
    runs = _jz_runs()
    k = [sum(c["diverged"] > 0 for c in runs[t]["cells"]) for t in ("table1", "table2")]
    return f"{k[0]} and {k[1]} of 28"


def _jz_above(who: str) -> str:
    """Cells where ``who`` (beside, on the same samples) has at least the published offline
    Sharpe ratio (Table 2)."""
    cells = _jz_runs()["table2"]["cells"]
    k = sum(c["beside"][who]["sharpe"] >= c["published"]["sharpe"] for c in cells)
    return f"{k} of {len(cells)}"


def _jz_below() -> str:
    """The markets where the martingale learner's Sharpe ratio is below the published offline
    one."""
    cells = _jz_runs()["table2"]["cells"]
    return ", ".join(f"({c['mu']:g}, {c['sigma']:g})" for c in cells
                     if c["beside"]["martingale"]["sharpe"] < c["published"]["sharpe"])  # fmt: skip


def _jz_mean_near() -> str:
    """Cells whose mean terminal wealth is within 0.03 of z = 1.4: the martingale learner's,
    and the published offline one's."""
    cells = _jz_runs()["table2"]["cells"]
    ours = sum(abs(c["beside"]["martingale"]["mean"] - 1.4) <= 0.03 for c in cells)
    theirs = sum(abs(c["published"]["mean"] - 1.4) <= 0.03 for c in cells)
    return f"{ours} of {len(cells)} (the published offline figures: {theirs})"


def _jz_cell(mu: float, sigma: float) -> str:
    """One cell's Sharpe ratios: Table 2 ours, published, the martingale learner, the limit,
    the omniscient optimum."""
    runs = _jz_runs()
    (c,) = [c for c in runs["table2"]["cells"] if (c["mu"], c["sigma"]) == (mu, sigma)]
    b = c["beside"]
    return (
        f"{c['sharpe']:.2f} (published {c['published']['sharpe']:.2f}); the martingale "
        f"learner {b['martingale']['sharpe']:.2f}, the sample's limit "
        f"{b['limit_sharpe']:.2f}, the omniscient optimum {b['omniscient']['sharpe']:.2f}"
    )


def _hjb2d(name: str) -> dict[str, Any]:
    return load("hjb2d_accuracy.json")["problems"][name]


def _hjb2d_lq_worst() -> float:
    probs = load("hjb2d_accuracy.json")["problems"]
    return max(r["rel_error_inner"] for k, d in probs.items() if k.startswith("LQ")
               for r in d["rows"])  # fmt: skip


def _hjb2d_row(points: int) -> str:
    (r,) = [r for r in _hjb2d("manufactured")["rows"] if r["points"] == points]
    return (
        f"{r['rel_error_inner']:.1e} at {points} x {points} points in {r['seconds']:.1f} s "
        f"(its estimate {r['error_estimate']:.1e})"
    )


def _faq_family(split: str) -> str:
    """Runs within 2 % of the gap on a split of the nonlinear family, overall and per kind."""
    d = load(f"fa_q_family_{split}.json")
    per: dict[str, list[float]] = {}
    for r in d["rows"]:
        per.setdefault(r["kind"], []).extend(r["gaps"])
    kinds = "; ".join(f"{sum(0 <= g <= 0.02 for g in v)} of {len(v)} on the {k} problems"
                      for k, v in per.items())  # fmt: skip
    return f"{d['within_2pct']} of {d['total']} runs ({kinds})"


def _faq_family_share(split: str) -> str:
    """'S % (k of n runs)' within 2 % of the gap on a split of the nonlinear family."""
    d = load(f"fa_q_family_{split}.json")
    return f"{100 * d['within_2pct'] / d['total']:.0f} % ({d['within_2pct']} of {d['total']} runs)"


def _faq_family_worst(split: str) -> str:
    """The largest gap and the largest reference error on the split."""
    d = load(f"fa_q_family_{split}.json")
    worst = max(max(r["gaps"]) for r in d["rows"])
    ref = max(r["reference_error"] for r in d["rows"])
    return f"{worst:.3g} (the reference's own error at most {ref:.1e})"


def _faq_family_misses(split: str) -> str:
    """The range of the gaps left by the runs not within 2 % on a split."""
    d = load(f"fa_q_family_{split}.json")
    miss = [g for r in d["rows"] for g in r["gaps"] if not 0 <= g <= 0.02]
    if not miss:
        return "no run missed"
    return f"{100 * min(miss):.1f} % to {100 * max(miss):.1f} %"


def _faq_family_verdict(split: str) -> str:
    """The share within 2 % on a split against the 90 % target."""
    d = load(f"fa_q_family_{split}.json")
    k, n, z = d["within_2pct"], d["total"], 1.959964
    share = k / n
    mid = (share + z * z / (2 * n)) / (1 + z * z / n)  # Wilson's interval
    half = z * math.sqrt(share * (1 - share) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    lo, hi = mid - half, mid + half
    whole = lo >= 0.9 if share >= 0.9 else hi < 0.9
    side = "below" if share >= 0.9 else "above"
    verdict = (
        ("meeting" if share >= 0.9 else "short of")
        + " the target "
        + ("across the interval" if whole else f"in its estimate, the interval reaching {side} it")
    )
    return (f"{100 * share:.0f} % of the runs (Wilson's 95 % interval {100 * lo:.0f} "
            f"to {100 * hi:.0f} %), {verdict}")  # fmt: skip


def _finite_diagnosis(key: str, form: str, file: str = "fa_q_finite_diagnosis.json") -> str:
    """Over the diagnosis's problems: the discounted fit's largest error, then the finite
    fit's largest at each time (fa_q_finite_diagnosis.json, or the generator form's file)."""
    probs = load(file)["problems"].values()
    disc = max(r["discounted"][0][key] for r in probs)
    times = [row["t"] for row in next(iter(probs))["finite"]]
    fin = [max(r["finite"][i][key] for r in probs) for i in range(len(times))]
    at = ", ".join(f"{form.format(v)} at t = {t:g}" for v, t in zip(fin, times))
    return f"{form.format(disc)} discounted; finite horizon {at}"


_GEN_DIAG = "fa_q_finite_diagnosis_generator.json"


def _thousands(v: int) -> str:
    """A whole number with thin groups of three digits: 20 000."""
    return f"{v:,}".replace(",", " ")


def _sac_nonlinear() -> str:
    """Per problem: SAC's gap at its budget, and the fewest budget steps at which both runs of
    each form of fa_q leave at most it (sac_nonlinear.json)."""
    d = load("sac_nonlinear.json")
    parts = []
    for r in d["rows"]:
        few = {f: "more than the largest budget" if v is None else f"{_thousands(v)} steps"
               for f, v in r["fewest"].items()}  # fmt: skip
        parts.append(f"{r['kind']} (problem {r['problem']}): SAC {100 * r['sac']['gap']:.1f} %; "
                     f"generator form {few['generator']}, free form {few['free']}")  # fmt: skip
    return "; ".join(parts)


def _ergodic_diagnosis() -> str:
    """How many of the generator form's missed ergodic runs the free form misses too, and the
    largest error of the fitted u-parts r2 and b1 there (fa_q_ergodic_diagnosis.json)."""
    rows = load("fa_q_ergodic_diagnosis.json")["rows"]
    free = sum(not 0 <= w["free"]["gap"] <= 0.02 for w in rows)
    r2 = max(abs(v / w["r2"] - 1) for w in rows for v in w["generator"]["r2"])
    b1 = max(abs(v / w["B"] - 1) for w in rows for v in w["generator"]["b1"])
    return (
        f"the free form misses {free} of these {len(rows)} runs too; the fitted u-parts are "
        f"the problem's, r2 to round-off ({r2:.0e} relative) and b1 within {100 * b1:.0f} %"
    )


def _faq(steps: int) -> str:
    """Per development problem, the runs within 2 % of the gap at ``steps``."""
    probs = load("fa_q_dev.json")["problems"]
    parts = []
    for name, rows in probs.items():
        g = [r["gap"] for r in rows if r["steps"] == steps]
        parts.append(f"{sum(0 <= v <= 0.02 for v in g)} of {len(g)} on {name}")
    return " and ".join(parts)


def _faq_misses(steps: int) -> str:
    """The range of the gaps left by the development runs not within 2 % at ``steps``."""
    probs = load("fa_q_dev.json")["problems"]
    miss = [r["gap"] for rows in probs.values() for r in rows
            if r["steps"] == steps and not 0 <= r["gap"] <= 0.02]  # fmt: skip
    return f"{100 * min(miss):.1f} % to {100 * max(miss):.1f} %"


def _ergodic_steps_ac() -> str:
    """Algorithm 3's steps to 1 % of the gap, per trajectory (or 'not within' and its gap)."""
    out = []
    for a in load("ergodic_steps.json")["algorithm3"]:
        out.append(f"{a['steps']:,}" if a["steps"] is not None
                   else f"not within 1 % ({100 * a['gap_at_end']:.1f} % left)")  # fmt: skip
    return ", ".join(out)


def _ergodic_steps_q(steps: int) -> str:
    g = [r["gap"] for r in load("ergodic_steps.json")["q_learning"] if r["steps"] == steps]
    return f"{sum(v <= 0.01 for v in g)} of {len(g)}"


_RH = "regret_hjz.json"
_RF = "regret_family.json"
_RH_NAMES = {"huang-jia-zhou": "their actor-critic", "huang-jia-zhou-plug-in":
             "their model-based benchmark", "plug-in": "the library's plug-in",
             "q-learning": "the library's q-learner"}  # fmt: skip


def _regret_hjz_table() -> str:
    """The published study's table: per learner, regret at N, both slopes with their
    bootstrap standard errors, the published slopes and the seconds per seed."""
    d = load(_RH)
    head = (f"\n| learner | regret at N = {d['episodes']:,} | regret slope | parameter-MSE "
            "slope | published slopes (paper; code README) | seconds per seed |\n"
            "|---|---|---|---|---|---|\n")  # fmt: skip
    rows = []
    for alg, r in d["runs"].items():
        pub = d["published"].get(alg)
        p = (f"{pub['paper'][0]:.2f}, {pub['paper'][1]:.2f}; {pub['code_readme'][0]:.2f}, "
             f"{pub['code_readme'][1]:.2f}") if pub else "-"  # fmt: skip
        rows.append(f"| {_RH_NAMES[alg]} | {r['regret']['mean'][-1]:,.0f} | "
                    f"{r['slope']:.3f} ± {r['slope_se']:.3f} | "
                    f"{r['parameter_mse_slope']:.2f} ± {r['parameter_mse_slope_se']:.2f} | "
                    f"{p} | {r['seconds_per_seed']:.1f} |")  # fmt: skip
    return head + "\n".join(rows) + "\n"


def _slope_against(v: float, ref: float) -> str:
    return f"{v:.3f} against {ref:.2f} ({'within' if abs(v - ref) <= 0.05 else 'not within'} 0.05)"


def _regret_hjz_verdict() -> str:
    d = load(_RH)
    out = []
    for alg in ("huang-jia-zhou", "huang-jia-zhou-plug-in"):
        r, pub = d["runs"][alg], d["published"][alg]
        mse = r["parameter_mse_slope"]
        out.append(
            f"- {_RH_NAMES[alg]}: regret slope {_slope_against(r['slope'], pub['paper'][0])} "
            f"of the paper's (bootstrap s.e. {r['slope_se']:.3f}); parameter-MSE slope "
            f"{_slope_against(mse, pub['paper'][1])} of the paper's, "
            f"{_slope_against(mse, pub['code_readme'][1])} of the code README's (s.e. "
            f"{r['parameter_mse_slope_se']:.3f});"
        )
    ac = d["runs"]["huang-jia-zhou"]
    for alg in ("plug-in", "q-learning"):
        ours = d["runs"].get(alg)
        if ours is None:
            continue
        ratio = ac["regret"]["mean"][-1] / ours["regret"]["mean"][-1]
        out.append(f"- {_RH_NAMES[alg]}: regret at N {ratio:.1f} times below the actor-critic's, "
                   f"slope {ours['slope']:.3f} against its {ac['slope']:.3f};")  # fmt: skip
    return "\n" + "\n".join(out) + "\n"


def _regret_hjz_slopes(alg: str) -> str:
    r = load(_RH)["runs"][alg]
    return f"{r['slope']:.3f} and {r['parameter_mse_slope']:.2f}"


def _regret_hjz_ratio() -> str:
    runs = load(_RH)["runs"]
    ac, ours = (runs[k]["regret"]["mean"][-1] for k in ("huang-jia-zhou", "plug-in"))
    return f"{ac / ours:.0f}"


def _regret_family_ten() -> str:
    rows = load(_RF)["rows"]
    ten = sum(r["huang-jia-zhou"]["regret"] >= 10 * r["plug-in"]["regret"] for r in rows)
    return f"{ten} of {len(rows)}"


def _regret_hjz_band(alg: str) -> str:
    r = load(_RH)["runs"][alg]["regret"]
    return (
        f"{r['mean'][-1]:,.0f} (25th to 75th percentile {r['lo'][-1]:,.0f} to {r['hi'][-1]:,.0f})"
    )


def _regret_hjz_max_z() -> str:
    """The largest distance, in bootstrap standard errors, of a published learner's fitted
    slope from a published figure (the paper's or the code README's)."""
    d, z = load(_RH), []
    for alg, pub in d["published"].items():
        r = d["runs"][alg]
        for ref in (pub["paper"], pub["code_readme"]):
            z.append(abs(r["slope"] - ref[0]) / r["slope_se"])
            z.append(abs(r["parameter_mse_slope"] - ref[1]) / r["parameter_mse_slope_se"])
    return f"{max(z):.1f}"


def _regret_hjz_seconds() -> str:
    d = load(_RH)
    return f"{sum(r['seconds_per_seed'] for r in d['runs'].values()):.1f} s"


def _regret_family_summary() -> str:
    rows = load(_RF)["rows"]
    n = len(rows)
    out = []
    for alg in ("plug-in", "q-learning"):
        if alg not in rows[0]:
            continue
        ac = [r["huang-jia-zhou"] for r in rows]
        mb = [r["huang-jia-zhou-plug-in"] for r in rows]
        us = [r[alg] for r in rows]
        ten = sum(a["regret"] >= 10 * u["regret"] for a, u in zip(ac, us))
        below = sum(u["regret"] < a["regret"] for a, u in zip(ac, us))
        below_mb = sum(u["regret"] < m["regret"] for m, u in zip(mb, us))
        flat = sum(u["slope"] <= a["slope"] for a, u in zip(ac, us))
        ratio = sorted(a["regret"] / u["regret"] for a, u in zip(ac, us))
        slopes = sorted(u["slope"] for u in us)
        out.append(
            f"- {_RH_NAMES[alg]}: regret at N below the actor-critic's on {below} of {n} "
            f"problems, at least 10 times below on {ten} (the ratio from {ratio[0]:.1f} to "
            f"{ratio[-1]:.0f}, median {ratio[n // 2]:.1f}), with a slope no larger on {flat}; "
            f"below the model-based benchmark's on {below_mb}; slopes from {slopes[0]:.2f} to "
            f"{slopes[-1]:.2f} (median {slopes[n // 2]:.2f})."
        )
    return "\n" + "\n".join(out) + "\n"


_RE = "regret_ergodic.json"
_REQ = "regret_ergodic_jzq.json"
_RE_NAMES = {"jia-zhou": "Jia & Zhou's actor-critic", "plug-in": "the library's plug-in",
             "jia-zhou-q": "Jia & Zhou's q-learning, on policy"}  # fmt: skip


def _regret_ergodic_table() -> str:
    """Per learner (both results files, the same protocol): regret at T, both slopes with
    their standard errors, the gain's MSE at T and the seconds per seed."""
    d = load(_RE)
    rows = [
        f"\n| learner | regret at T = {d['time']:.0e} | regret slope | gain-MSE slope "
        "| gain MSE at T | seconds per seed |",
        "|---|---|---|---|---|---|",
    ]
    runs = {**d["runs"], **load(_REQ)["runs"]}
    for alg, r in runs.items():
        rows.append(
            f"| {_RE_NAMES[alg]} | {r['regret']['mean'][-1]:,.1f} | {r['slope']:.3f} ± "
            f"{r['slope_se']:.3f} | {r['parameter_mse_slope']:.2f} ± "
            f"{r['parameter_mse_slope_se']:.2f} | {r['parameter_mse'][-1]:.2e} | "
            f"{r['seconds_per_seed']:.1f} |"
        )
    return "\n".join(rows) + "\n"


CLAIMS: dict[str, tuple[Callable[[], Any], Callable[[Any], str]]] = {
    # the Riccati solver (riccati_scale.json)
    "carex19-error": (_carex(19, "error"), sci(1)),
    "carex19-residual": (_carex(19, "ours_residual"), sci(1)),
    "carex19-scipy-residual": (_carex(19, "scipy_residual"), fixed(2)),
    "carex19-seconds": (lambda: (_carex(19, "ours_s")(), _carex(19, "scipy_s")()),
                        lambda v: f"{v[0]:.1f} s (SciPy {v[1]:.1f} s)"),
    "carex-worst-error": (_carex_worst, lambda v: f"{v:.1e}"),
    "riccati-noise-times": (_riccati_times, lambda v: (
        f"{v[0]:.1f} s at n = 100 and {v[1]:.0f} s at n = 400 (slope {v[2]:.1f})")),
    # Monte Carlo throughput (mc_throughput.json)
    "mc-rate-2-threads": (key("mc_throughput.json", "rates_Mps", "ours, plain, 2 threads"),
                          lambda v: f"{v:.0f} M"),
    "mc-over-numpy": (key("mc_throughput.json", "ratios", "ours / numpy loop"), fixed(1)),
    "mc-over-limit": (key("mc_throughput.json", "ratios",
                          "ours / limit (same generator, 2 threads)"), fixed(2)),
    # the HJB solver (hjb_accuracy.json, problem_family_*.json)
    "hjb-1601-error": (key("hjb_accuracy.json", "first_point_count_meeting_target",
                           "rel_error_inner"), sci(1)),
    "hjb-family-count": (_hjb_count, str),
    "hjb-family-table": (_hjb_table, str),
    "hjb-lq-worst": (_hjb_lq_worst, sci(1)),
    "hjb-family-worst": (_hjb_worst, sci(1)),
    # learning in the other settings (settings_learning_test.json)
    "settings-ergodic-50k": (key("settings_learning_test.json", "summary", "ergodic@50000",
                                 "within_1pct"), pct(0)),
    "settings-finite-50k": (key("settings_learning_test.json", "summary", "finite@50000",
                                "within_1pct"), pct(0)),
    # the learner's settings, on the train split (problem_family_train_ablation.json)
    "ablation-10-units-over-1pct": (_ablation(_EPISODES10, 50000, False, "count"), str),
    "ablation-default-over-1pct": (_ablation("default", 50000, False, "count"), str),
    "ablation-default-10k": (_ablation("default", 10000, True, "pct"), str),
    "ablation-ito-10k": (_ablation(_ITO, 10000, True, "pct"), str),
    "ablation-default-50k": (_ablation("default", 50000, True, "pct"), str),
    "ablation-ito-50k": (_ablation(_ITO, 50000, True, "pct"), str),
    # mean-variance (emv_grid_test.json)
    "emv-martingale-mean": (share(_emv_rows("martingale"), lambda r: True,
                                  lambda r: r["status"] == "ok" and abs(r["mean"] - 1.4) <= 0.02),
                            str),
    "emv-wz-diverged": (share(_emv_rows("emv"), lambda r: True,
                              lambda r: r["status"] != "ok"), str),
    # mean-variance, held out (emv_grid_heldout.json)
    "emv-heldout-martingale-mean": (share(_emv_rows("martingale", "heldout"), lambda r: True,
                                          lambda r: r["status"] == "ok"
                                          and abs(r["mean"] - 1.4) <= 0.02), str),
    "emv-heldout-plug-in-mean": (share(_emv_rows("plug-in", "heldout"), lambda r: True,
                                       lambda r: r["status"] == "ok"
                                       and abs(r["mean"] - 1.4) <= 0.02), str),
    "emv-heldout-wz-diverged": (share(_emv_rows("emv", "heldout"), lambda r: True,
                                      lambda r: r["status"] != "ok"), str),
    # the test suite's wall time (suite_time.json)
    "suite-seconds": (key("suite_time.json", "suite_seconds"), lambda v: f"{v} s"),
    "suite-baseline": (lambda: load("suite_time.json")["baseline"],
                       lambda b: f"{b['suite_seconds']} s at {b['commit']}"),
    "suite-ratio": (key("suite_time.json", "ratio"), fixed(2)),
    # published experiments, reproduced (reproduce.json)
    "reproduce-table": (_reproduce_table, str),
    "reproduce-paper-met": (_reproduce_met("paper"), str),
    "reproduce-public-met": (_reproduce_met("public"), str),
    "reproduce-experiments": (key("reproduce.json", "experiments"), str),
    "reproduce-repeats": (key("reproduce.json", "repeats"), str),
    "reproduce-ergodic-table": (_reproduce_ergodic_table(), str),
    "jz23-on-table": (_reproduce_ergodic_table("jia-zhou-2023-ergodic", _JZ23), str),
    "jz23-on-verdict": (lambda: _reproduce_ergodic("jia-zhou-2023-ergodic", _JZ23)["verdict"],
                        str),
    "jz23-off-diverged": (lambda: _diverged("jia-zhou-2023-offline", _JZ23), str),
    "jz23-off-count": (lambda: (lambda r: f"{len(r['diverged'])} of {r['protocol']['repeats']}")(
        _reproduce_ergodic("jia-zhou-2023-offline", _JZ23)), str),
    "jz23-free-table": (_reproduce_ergodic_table("jia-zhou-2023-offline", _JZ23, "state-free"),
                        str),
    "jz23-free-verdict": (lambda: _reproduce_ergodic("jia-zhou-2023-offline", _JZ23,
                                                     "state-free")["verdict"], str),
    "jz23-seconds": (lambda: (lambda r: r["seconds"] / r["protocol"]["repeats"])(
        _reproduce_ergodic("jia-zhou-2023-ergodic", _JZ23)), lambda v: f"{v:.0f} s"),
    "ode-ac-1e6": (lambda: _ode_variance("Jia & Zhou (2022), Algorithm 3", 1e6), str),
    "ode-q-1e6": (lambda: _ode_variance("Jia & Zhou (2023), q-learning on policy", 1e6), str),
    "ode-q-1e4": (lambda: _ode_variance("Jia & Zhou (2023), q-learning on policy", 1e4), str),
    "ode-v-star": (key("ergodic_variance_ode.json", "v_star"), lambda v: f"{v:.4f}"),
    "ergodic-steps-jzq-on": (_ergodic_steps_named("Jia & Zhou q-learning, on policy"), str),
    "ergodic-steps-jzq-free": (
        _ergodic_steps_named("Jia & Zhou q-learning, off policy from N(1, 1)"), str
    ),
    "reproduce-ergodic-errors": (_reproduce_ergodic_errors, str),
    "reproduce-ergodic-verdict": (lambda: _reproduce_ergodic()["verdict"], str),
    # Huang, Jia & Zhou's regret study and the held-out family (regret_hjz, regret_family)
    "regret-hjz-seeds": (key(_RH, "seeds"), str),
    "regret-hjz-table": (_regret_hjz_table, str),
    "regret-hjz-verdict": (_regret_hjz_verdict, str),
    "regret-hjz-seconds": (_regret_hjz_seconds, str),
    "regret-family-summary": (_regret_family_summary, str),
    "regret-hjz-ac-slopes": (lambda: _regret_hjz_slopes("huang-jia-zhou"), str),
    "regret-hjz-mb-slopes": (lambda: _regret_hjz_slopes("huang-jia-zhou-plug-in"), str),
    "regret-hjz-ratio": (_regret_hjz_ratio, str),
    "regret-hjz-band-mb": (lambda: _regret_hjz_band("huang-jia-zhou-plug-in"), str),
    "regret-hjz-band-ours": (lambda: _regret_hjz_band("plug-in"), str),
    "regret-hjz-max-z": (_regret_hjz_max_z, str),
    "regret-family-ten": (_regret_family_ten, str),
    "regret-ergodic-table": (_regret_ergodic_table, str),
    "regret-ergodic-seeds": (key(_RE, "seeds"), str),
    "regret-ergodic-q-ratio": (lambda: load(_REQ)["runs"]["jia-zhou-q"]["regret"]["mean"][-1]
                               / load(_RE)["runs"]["plug-in"]["regret"]["mean"][-1],
                               lambda v: f"{v:,.0f}"),
    "regret-ergodic-q-seeds": (key(_REQ, "seeds"), str),
    "regret-ergodic-ratio": (key(_RE, "ratio_at_T"), lambda v: f"{v:,.0f}"),
    "regret-ergodic-kept": (lambda: sum(r["kept"] for r in load(_RE)["runs"].values()), str),
    "regret-ergodic-diverged": (lambda: load(_RE)["runs"]["jia-zhou"]["diverged"],
                                lambda v: f"{len(v)} of " + str(load(_RE)["seeds"]) + (
                                    " (" + ", ".join(f"run {i} at t = {t:,.0f}" for i, t in v)
                                    + ")" if v else "")),
    "regret-ergodic-ac-mse": (lambda: load(_RE)["runs"]["jia-zhou"]["parameter_mse"][-1],
                              lambda v: f"{v ** 0.5:.3f}"),
    # steps to 1 % of the gap on Jia & Zhou's ergodic problem (ergodic_steps.json)
    "ergodic-steps-ac": (_ergodic_steps_ac, str),
    "ergodic-steps-q-2000": (lambda: _ergodic_steps_q(2000), str),
    # q-learning with function approximation, development (fa_q_dev.json)
    "faq-100k": (lambda: _faq(100_000), str),
    "faq-30k": (lambda: _faq(30_000), str),
    "faq-30k-misses": (lambda: _faq_misses(30_000), str),
    "faq-family-test": (lambda: _faq_family("test_first"), str),
    "faq-family-test-worst": (lambda: _faq_family_worst("test_first"), str),
    "faq-family-test-second": (lambda: _faq_family("test_second"), str),
    "faq-family-test-second-worst": (lambda: _faq_family_worst("test_second"), str),
    "faq-family-test-rerun": (lambda: _faq_family("test"), str),
    "faq-family-test-rerun-worst": (lambda: _faq_family_worst("test"), str),
    "faq-family-confirm-first": (lambda: _faq_family("confirm_first"), str),
    "faq-family-confirm-first-worst": (lambda: _faq_family_worst("confirm_first"), str),
    "faq-family-confirm-first-misses": (lambda: _faq_family_misses("confirm_first"), str),
    "faq-family-confirm-rerun": (lambda: _faq_family("confirm"), str),
    "faq-family-confirm-rerun-worst": (lambda: _faq_family_worst("confirm"), str),
    "faq-family-confirm2": (lambda: _faq_family("confirm2"), str),
    "faq-family-confirm2-worst": (lambda: _faq_family_worst("confirm2"), str),
    "faq-family-confirm2-verdict": (lambda: _faq_family_verdict("confirm2"), str),
    "faq-family-confirm2-misses": (lambda: _faq_family_misses("confirm2"), str),
    "faq-family-ergodic": (lambda: _faq_family("ergodic"), str),
    "faq-family-ergodic-worst": (lambda: _faq_family_worst("ergodic"), str),
    "faq-family-ergodic-verdict": (lambda: _faq_family_verdict("ergodic"), str),
    "faq-family-ergodic-misses": (lambda: _faq_family_misses("ergodic"), str),
    "faq-family-finite": (lambda: _faq_family("finite"), str),
    "faq-finite-diag-critic": (lambda: _finite_diagnosis("critic_error", "{:.2f}"), str),
    "faq-finite-diag-data-critic": (lambda: _finite_diagnosis("data_critic_error", "{:.2f}"),
                                    str),
    "faq-finite-diag-data-curvature": (
        lambda: _finite_diagnosis("data_curvature_error", "{:.2f}"), str
    ),
    "faq-family-finite-worst": (lambda: _faq_family_worst("finite"), str),
    "faq-family-finite-verdict": (lambda: _faq_family_verdict("finite"), str),
    # the generator form of q (fa_q_finite_diagnosis_generator.json, fa_q_family_*_generator)
    "faq-gen-ergodic-diag": (_ergodic_diagnosis, str),
    "sac-nl-summary": (_sac_nonlinear, str),
    "sac-nl-steps": (lambda: load("sac_nonlinear.json")["sac_steps"], _thousands),
    "faq-gen-diag-data-curvature": (
        lambda: _finite_diagnosis("data_curvature_error", "{:.2f}", _GEN_DIAG), str
    ),
    "faq-gen-diag-data-critic": (
        lambda: _finite_diagnosis("data_critic_error", "{:.2f}", _GEN_DIAG), str
    ),
    **{f"faq-gen-{split}{part}": (partial(fn, f"{split}_generator"), str)
       for split in ("confirm3", "finite2", "ergodic2")
       for part, fn in (("", _faq_family), ("-worst", _faq_family_worst),
                        ("-verdict", _faq_family_verdict), ("-misses", _faq_family_misses),
                        ("-share", _faq_family_share))},
    # the two-state HJB solver (hjb2d_accuracy.json)
    "hjb2d-order": (lambda: _hjb2d("manufactured")["order"], fixed(2)),
    "hjb2d-121": (lambda: _hjb2d_row(121), str),
    "hjb2d-161": (lambda: _hjb2d_row(161), str),
    "hjb2d-lq-worst": (_hjb2d_lq_worst, sci(1)),
    "hjb2d-mc": (
        lambda: (lambda d: f"{d['extrapolated']:.4f} ± {d['stderr']:.4f} against "
                 f"v*(x0) = {d['v_star']:.4f} (z = {d['z']:.2f})")(load("hjb2d_monte_carlo.json")),
        str,
    ),
    # the finite-horizon and ergodic HJB solvers (hjb_settings_accuracy.json)
    "hjb-finite-order": (lambda: load(_HS)["finite_one"]["order_value"], fixed(2)),
    "hjb-finite-400": (lambda: load(_HS)["finite_one"]["rows"][-1]["value"], sci(2)),
    "hjb-finite2d-order": (lambda: load(_HS)["finite_two"]["order_value"], fixed(2)),
    "hjb-ergodic-worst": (
        lambda: max(max(r["average"], r["value"], r["mean"]) for r in load(_HS)["ergodic"]),
        sci(0),
    ),
    # Jia & Zhou's mean-variance tables (reproduce_jia_zhou_tables.json)
    "jz-met": (_jz_met, str),
    "jz-diverged": (_jz_diverged, str),
    "jz-experiments": (key(_JZ, "experiments"), str),
    "jz-seconds": (key(_JZ, "seconds"), lambda v: f"{v / 60:.0f} minutes"),
    "jz-martingale-above": (lambda: _jz_above("martingale"), str),
    "jz-plugin-above": (lambda: _jz_above("plug_in"), str),
    "jz-cell-03-02": (lambda: _jz_cell(0.3, 0.2), str),
    "jz-mean-near": (_jz_mean_near, str),
    "jz-martingale-below": (_jz_below, str),
    "reproduce-ergodic-seconds": (lambda: _reproduce_ergodic()["seconds"]
                                  / _reproduce_ergodic()["protocol"]["repeats"],
                                  lambda v: f"{v:.0f} s"),
    # learning against the information limit, held out (learning_limit_limit_*.json)
    "limit-table": (_limit_table("limit"), str),
    "limit-where": (_limit_where("limit"), str),
    "limit-ergodic-medians": (_limit_medians("limit", "ergodic", "q-learning"), str),
    "limit-scalar-near": (_limit_disagreements("limit", "scalar", "q-learning", 10000, 0.01), str),
    "limit-scalar-q-50k": (_limit_share("limit", "scalar", "q-learning", 50000, 0.01), str),
    "limit-ergodic-q-50k": (_limit_share("limit", "ergodic", "q-learning", 50000, 0.01), str),
    "limit-matrix-q-50k": (_limit_share("limit", "matrix", "q-learning", 50000, 0.01), str),
    "limit-finite-plug-50k": (_limit_share("limit", "finite", "plug-in", 50000, 0.01), str),
    "limit-matrix-q-02": (_limit_share("limit", "matrix", "q-learning", 50000, 0.002), str),
    "limit-matrix-plug-02": (_limit_share("limit", "matrix", "plug-in", 50000, 0.002), str),
    "limit-matrix-weights-1": (_limit_share("limit", "matrix", "plug-in, true-noise weights",
                                            50000, 0.01), str),
    "limit-matrix-weights-02": (_limit_share("limit", "matrix", "plug-in, true-noise weights",
                                             50000, 0.002), str),
    "limit-matrix4-q-02": (_matrix_share("q-learning", 0.002, "limit-matrix-4"), str),
    "limit-matrix4-q-1": (_matrix_share("q-learning", 0.01, "limit-matrix-4"), str),
    "limit-matrix3-q-1": (_matrix_share("q-learning", 0.01, "limit-matrix-3"), str),
    "limit-matrix3-q-02": (_matrix_share("q-learning", 0.002, "limit-matrix-3"), str),
    "limit-matrix3-plug-1": (_matrix_share("plug-in", 0.01, "limit-matrix-3"), str),
    "limit-matrix3-plug-02": (_matrix_share("plug-in", 0.002, "limit-matrix-3"), str),
    "limit-matrix3-rank-one": (_matrix3_rank_one, str),
    "limit-matrix2-q-1": (_matrix_share("q-learning", 0.01), str),
    "limit-matrix2-q-02": (_matrix_share("q-learning", 0.002), str),
    "limit-matrix2-plug-1": (_matrix_share("plug-in", 0.01), str),
    "limit-matrix2-plug-02": (_matrix_share("plug-in", 0.002), str),
    "limit-matrix-weights-agree": (_limit_agreement("limit", "matrix",
                                                    "plug-in, true-noise weights", 50000), str),
    "limit-matrix-truenoise-1": (_limit_share("limit", "matrix", "plug-in, true noise", 50000,
                                              0.01), str),
    "limit-matrix-truenoise-02": (_limit_share("limit", "matrix", "plug-in, true noise", 50000,
                                               0.002), str),
    "limit-finite-q-50k": (_limit_share("limit", "finite", "q-learning", 50000, 0.01), str),
    "limit-finite-q-medians": (_limit_medians("limit", "finite", "q-learning"), str),
    "limit-finite2-table": (_limit_table("limit-finite-2"), str),
    "limit-dev-finite-q-cells": (_limit_cells("limit-dev", "finite", "q-learning"), str),
    "limit-dev-finite-q-50k": (_limit_share("limit-dev", "finite", "q-learning", 50000, 0.01), str),
    "limit-dev-finite-q-medians": (_limit_medians("limit-dev", "finite", "q-learning"), str),
    "limit-finite2-q-cells": (_limit_cells("limit-finite-2", "finite", "q-learning"), str),
    "limit-finite2-q-50k": (
        _limit_share("limit-finite-2", "finite", "q-learning", 50000, 0.01), str
    ),
    "limit-finite2-q-medians": (_limit_medians("limit-finite-2", "finite", "q-learning"), str),
    "limit-finite3-gen-50k": (
        _limit_share("limit-finite-3", "finite", "q-learning, generator", 50000, 0.01), str
    ),
    **{f"{key}-table": (_limit_table(key), str) for key in LIMIT_FILES},
    **{f"{key}-cells": (_limit_cells(key, _file_setting(key), _file_learner(key)), str)
       for key in LIMIT_FILES},
    **{f"{key}-medians": (_limit_medians(key, _file_setting(key), _file_learner(key)), str)
       for key in LIMIT_FILES},
    "limit-matrix-4-plug-cells": (_limit_cells("limit-matrix-4", "matrix", "plug-in"), str),
    "limit-matrix-4-agree": (_limit_agreement("limit-matrix-4", "matrix", "q-learning", 50000),
                             str),
    "limit-finite4-noise-50k": (
        _limit_share("limit-finite-4-noise", "finite", "q-learning, generator", 50000, 0.01), str
    ),
    "limit-finite4-vw-50k": (
        _limit_share("limit-finite-4", "finite", _file_learner("limit-finite-4"), 50000, 0.01),
        str,
    ),
    "limit-finite-3-misses": (_limit_misses("limit-finite-3", 50000, 0.01, (9604, 9605, 9621)),
                              str),
    "limit-finite-4-agree": (
        _limit_agreement("limit-finite-4", "finite", _file_learner("limit-finite-4"), 50000), str
    ),
    "limit-finite2-q-agree": (
        _limit_agreement("limit-finite-2", "finite", "q-learning", 50000), str
    ),
    "limit-finite-q-over": (_limit_problems_over("limit", "finite", "q-learning", 50000, 0.01),
                            str),
    "limit-finite-plug-over": (_limit_problems_over("limit", "finite", "plug-in", 50000, 0.01),
                               str),
}  # fmt: skip


def value(name: str) -> str:
    """The claim's figure, as the documents must print it."""
    read, form = CLAIMS[name]
    return form(read())
