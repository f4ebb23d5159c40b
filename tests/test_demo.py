"""The demo report: it runs on a small budget, writes every figure, and its numbers
agree with independent routes (Monte Carlo and the HJB solver against the closed forms)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from exploratory.cli import main
from exploratory.report import demo as demo_mod

pytest.importorskip("matplotlib")
pytest.importorskip("gymnasium")

#: The report is built once per worker; under ``--dist loadgroup`` every test of this module
#: goes to one worker, so it is built once.
pytestmark = pytest.mark.xdist_group("demo-report")


AXES: dict[str, list[tuple]] = {}  # per figure: (title, x label, y label, siblings) per axis


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    """The quick demo, run once; each figure's axes are recorded as it is drawn."""
    original = demo_mod._fig

    def recording_fig(out, name, draw, size=(6.4, 4.0), ncols=1):
        def record(ax):
            draw(ax)
            fig = next(iter(np.atleast_1d(ax))).figure
            AXES[name] = [
                (
                    a.get_title(),
                    a.get_xlabel(),
                    a.get_ylabel(),
                    len(a.get_shared_x_axes().get_siblings(a)),
                )
                for a in fig.axes
            ]

        return original(out, name, record, size, ncols)

    mp = pytest.MonkeyPatch()
    mp.setattr(demo_mod, "_fig", recording_fig)
    try:
        out = tmp_path_factory.mktemp("report")
        assert main(["demo", "--quick", "--out", str(out)]) == 0
    finally:
        mp.undo()
    return out, json.loads((out / "report.json").read_text())


def test_every_figure_exists(report):
    out, rep = report
    assert (out / "index.html").exists()
    for key, sec in rep.items():
        assert sec["figure"], key
        assert (out / sec["figure"]).stat().st_size > 10_000
    html = (out / "index.html").read_text()
    assert all(sec["figure"] in html for sec in rep.values())


def test_numbers_agree_with_independent_routes(report):
    _, rep = report
    cf = rep["closed_form"]["numbers"]
    assert cf["hjb_residual_max_relative"] < 1e-9
    assert cf["numerical_hjb_minus_closed_form_max_inner"] < 1e-6  # HJB solver vs closed form
    for mc in cf["monte_carlo"].values():  # Monte Carlo vs the exact estimator expectation
        assert abs(mc["z"]) < 4
    for row in rep["exploration_cost"]["numbers"]["rows"]:  # Theorem 8 by simulation
        assert abs(row["mc"] - row["exact_discrete"]) < 4 * row["ci95"] / 1.96
        assert abs(row["exact_discrete"] - row["theorem_8"]) < 3e-3
    sep = rep["separation"]["numbers"]
    assert sep["gain_spread"] < 1e-12 and sep["offset_spread"] < 1e-12
    assert sep["variance_slope"] == pytest.approx(sep["1/(N - k2 D^2)"], rel=1e-9)
    vd = rep["variance_vs_D"]["numbers"]
    # the report's curves against the closed form solved here, D by D, and the claims about
    # them recomputed from those (not the report's own verdicts)
    from exploratory import LQProblem, solve
    from exploratory.lq.discounted import seed_conditions
    from exploratory.testing.examples import COUNTEREXAMPLE, DEMO

    Ds = np.asarray(vd["D"])
    cx = [LQProblem.from_dict({**COUNTEREXAMPLE, "D": float(D)}) for D in Ds]
    var_cx = np.array([float(solve(q).policy.covariance[0, 0]) for q in cx])
    assert np.allclose(vd["variance_counterexample"], var_cx, rtol=1e-12)
    rises = Ds[1:][np.diff(var_cx) > 0]
    assert (
        rises.size and rises.min() >= 0.2 and np.isclose(vd["D_where_variance_rises"], rises).all()
    )
    assert all(seed_conditions(q).all_hold for q, D in zip(cx, Ds) if D >= 0.2)
    demo = [float(solve(LQProblem.from_dict({**DEMO, "D": float(D)})).policy.covariance[0, 0])
            for D in Ds[::40]]  # fmt: skip
    assert np.allclose(np.asarray(vd["variance_demo"])[::40], demo, rtol=1e-12)
    r6 = rep["remark6"]["numbers"]
    assert abs(r6["skewness"]) > 10 * r6["skewness_se"]  # not Gaussian
    hj = rep["hjb_nonlinear"]["numbers"]
    assert hj["variance_max"] > 1.2 * hj["variance_min"]  # state-dependent variance
    assert hj["quadrature_vs_gaussian_mean_max_inner"] < 1e-6
    gaps = rep["learning"]["numbers"]["gap_left"]
    assert all(g[-1] < 0.02 for g in gaps.values())
    for row in rep["relaxed_construction"]["numbers"]["rows"]:
        assert row["error"] < 4 * row["se"] + row["floor"]
    fh = rep["finite_horizon"]["numbers"]  # Monte Carlo with the terminal reward; the cost
    assert abs(fh["mc_z"]) < 4
    assert fh["exploration_cost_exact"] == pytest.approx(fh["exploration_cost_formula"], 1e-7)
    assert fh["learned_gap_left"] < 0.01
    eg = rep["ergodic"]["numbers"]  # the stationary law and the batch means
    assert abs(eg["simulated_mean"] - eg["euler_stationary_mean"]) < 4 * eg["simulated_mean_se"]
    se2 = eg["simulated_second_moment_se"]
    assert abs(eg["simulated_second_moment"] - eg["euler_stationary_second_moment"]) < 4 * se2
    for row in eg["batch_means"]:
        assert abs(row["mc"] - row["expected"]) < 4 * row["se"]
    mv = rep["mean_variance"]["numbers"]  # the closed form by Monte Carlo; the baseline
    assert abs(mv["mc_terminal_mean"] - mv["euler_terminal_mean"]) < 4 * mv["mc_terminal_mean_se"]
    se2 = mv["mc_terminal_second_se"]
    assert abs(mv["mc_terminal_second"] - mv["euler_terminal_second"]) < 4 * se2
    assert mv["euler_terminal_second"] - mv["euler_terminal_mean"] ** 2 == pytest.approx(
        mv["terminal_variance"], rel=0.02
    )  # the Euler scheme at dt = 1/252 against the closed form
    assert mv["learned_exact_sharpe"] > 0.9 * mv["omniscient_exact_sharpe"]
    assert abs(mv["learned_mean"] - mv["learned_exact_mean"]) < 4 * mv["learned_mean_se"]


def test_without_matplotlib_the_demo_writes_tables(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(demo_mod, "have_matplotlib", lambda: False)
    import exploratory.report as rep_mod

    monkeypatch.setattr(rep_mod, "have_matplotlib", lambda: False)
    monkeypatch.setattr(rep_mod, "SECTIONS", rep_mod.SECTIONS[:2])  # two sections suffice
    assert main(["demo", "--quick", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "no figures" in out and "exploratory[demo]" in out
    assert not list(tmp_path.glob("*.png"))
    assert "Figures are missing" in (tmp_path / "index.html").read_text()


def test_learning_figure_shows_committed_sac_results(report):
    """Run from the clone root (as the README does), the learning section picks up the SAC
    points of the committed benchmark and says where they come from."""
    _, rep = report
    num = rep["learning"]["numbers"]
    assert num["sac"] and "committed benchmark results" in num["sac_source"]


def test_learning_section_runs_on_the_reports_problem(report):
    """The report's problem is learned (the section used to run on ANCHORS whatever it was
    given): its first point is the learner's gap on that problem, recomputed here; ANCHORS,
    where SAC was measured, is drawn beside it."""
    from exploratory import LQProblem
    from exploratory.learn.env import LQVectorEnv
    from exploratory.learn.q_learning import QLearningConfig, q_learning
    from exploratory.learn.scoring import score_policy
    from exploratory.testing.examples import DEMO

    _, rep = report
    num = rep["learning"]["numbers"]
    p = LQProblem.from_dict(DEMO)
    first = score_policy(
        p, q_learning(LQVectorEnv(10, p, dt=0.05), QLearningConfig(steps=1000, seed=0)).policy
    ).gap_left
    assert num["gap_left"]["0"][0] == first
    assert num["gap_left"] != num["gap_left_anchors"]
    assert "ANCHORS problem of the SAC baseline" in rep["learning"]["text"]


def test_unreadable_sac_results_are_said_not_swallowed(tmp_path, monkeypatch):
    (tmp_path / "data").mkdir()
    (tmp_path / "data" / "sac_anchors.json").write_text("{not json")
    monkeypatch.setattr(demo_mod, "files", lambda package: tmp_path)
    points, note = demo_mod._sac_curve()
    assert points is None and "could not be read" in note


def test_sac_curve_found_outside_the_clone(tmp_path, monkeypatch):
    """The SAC points are package data: found whatever the working directory."""
    monkeypatch.chdir(tmp_path)
    points, note = demo_mod._sac_curve()
    assert points and "sac_runs.jsonl" in note


def test_shipped_sac_curve_is_the_committed_benchmarks(request):
    """The package's SAC curve is the median of the committed SAC runs, recomputed here."""
    import pathlib
    import statistics

    root = pathlib.Path(__file__).resolve().parents[1]
    res = json.loads((root / "benchmarks" / "results" / "learning_vs_sac.json").read_text())
    cell = res["sac"]["ANCHORS dt=0.05"]
    want = [
        (int(k), statistics.median(r["gap_fit"] for r in v))
        for k, v in sorted(cell.items(), key=lambda kv: int(kv[0]))
    ]
    points, _ = demo_mod._sac_curve()
    assert points == want


def test_report_tables_show_meaningful_digits(report):
    """No raw Python reprs in the HTML: numbers to 4 digits, the problem as a table."""
    import re

    out, _ = report
    page = (out / "index.html").read_text()
    cells = re.findall(r"<td>([^<]*)</td>", page)
    assert cells
    for c in cells:
        for num in re.findall(r"-?\d+\.\d+", c):
            assert len(num.lstrip("-").replace(".", "").lstrip("0")) <= 4, c
        assert "[" not in c and "values]" not in c, c
    assert "<th>rho</th>" in page and '{"A"' not in page


def test_every_figure_axis_is_labelled_and_holds_one_quantity(report):
    """Each plotting axis of every figure has both labels and no twin axis (one quantity per
    axis); the zoom inset of variance_vs_D is exempt."""
    _, rep = report
    assert set(AXES) == {sec["figure"][:-4] for sec in rep.values()}
    for name, axes in AXES.items():
        for title, xlabel, ylabel, siblings in axes:
            if title == "zoom":
                continue
            assert xlabel and ylabel, (name, title)
            assert siblings == 1, (name, title)  # a twinx axis shares x with another


def test_the_published_learners_benchmarks_are_the_closed_forms(report):
    """The ergodic actor-critic's section: the two benchmark lines are the classical ergodic
    optimum and that less the exploration cost gamma / 2 = 0.05 (one control); the learned
    average reward lies below the omniscient level."""
    _, rep = report
    pe = rep["published_ergodic"]["numbers"]
    assert pe["omniscient"] - pe["omniscient_less_exploration_cost"] == pytest.approx(0.05)
    assert pe["up_to_now_average"] < pe["omniscient"]
    assert pe["phi_star"] == [-0.354, -0.708, 0.0354]


def test_exploration_cost_points_are_independent_estimates(report):
    _, rep = report
    ratios = [r["mc"] / r["lam"] for r in rep["exploration_cost"]["numbers"]["rows"]]
    assert max(ratios) - min(ratios) > 1e-6  # not one estimate rescaled


def test_a_section_that_cannot_run_says_why(tmp_path, capsys, monkeypatch):
    """On A = 5 (solvable, but the trivial policy is inadmissible, and large D leaves the
    solvable class) the report is written: the learning section says why it is not shown,
    and the D sweep leaves gaps where there is no solution."""
    import exploratory.report as rep_mod
    from exploratory.testing.examples import DEMO

    keep = [demo_mod.variance_vs_D, demo_mod.learning]
    monkeypatch.setattr(rep_mod, "SECTIONS", keep)
    flags = [f"--{k}={v}" for k, v in {**DEMO, "A": 5}.items()]
    assert main(["demo", *flags, "--quick", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "not shown for this problem: learning" in out and "--initial-policy" in out
    rep = json.loads((tmp_path / "report.json").read_text())
    assert rep["variance_vs_D"]["numbers"]["D_without_solution"]
    assert rep["variance_vs_D"]["figure"]
