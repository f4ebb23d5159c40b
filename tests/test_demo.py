"""The demo report: it runs on a small budget, writes every figure, and its numbers
agree with independent routes (Monte Carlo and the HJB solver against the closed forms)."""

from __future__ import annotations

import json

import pytest

from exploratory.cli import main
from exploratory.report import demo as demo_mod

pytest.importorskip("matplotlib")
pytest.importorskip("gymnasium")


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    assert main(["demo", "--quick", "--out", str(out)]) == 0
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
    assert vd["demo_monotone"] and vd["D_where_variance_rises"]
    assert vd["counterexample_hypotheses_hold_for_D>=0.2"]
    r6 = rep["remark6"]["numbers"]
    assert abs(r6["skewness"]) > 10 * r6["skewness_se"]  # not Gaussian
    hj = rep["hjb_nonlinear"]["numbers"]
    assert hj["variance_max"] > 1.2 * hj["variance_min"]  # state-dependent variance
    assert hj["quadrature_vs_gaussian_mean_max_inner"] < 1e-6
    gaps = rep["learning"]["numbers"]["gap_left"]
    assert all(g[-1] < 0.02 for g in gaps.values())
    for row in rep["relaxed_construction"]["numbers"]["rows"]:
        assert row["error"] < 4 * row["se"] + row["floor"]


def test_without_matplotlib_the_demo_writes_tables(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(demo_mod, "have_matplotlib", lambda: False)
    import exploratory.report as rep_mod

    monkeypatch.setattr(rep_mod, "have_matplotlib", lambda: False)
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


def test_learning_section_runs_on_the_reports_problem(tmp_path):
    """--config's problem is learned (the section used to run on ANCHORS whatever it was
    given); ANCHORS, where SAC was measured, is drawn beside it."""
    from exploratory import LQProblem
    from exploratory.examples import DEMO
    from exploratory.learn.env import LQVectorEnv
    from exploratory.learn.q_learning import QLearningConfig, q_learning
    from exploratory.learn.scoring import score_policy

    p = LQProblem.from_dict(DEMO)
    sec = demo_mod.learning(p, tmp_path, quick=True)
    first = score_policy(
        p, q_learning(LQVectorEnv(10, p, dt=0.05), QLearningConfig(steps=1000, seed=0)).policy
    ).gap_left
    assert sec.numbers["gap_left"]["0"][0] == first
    assert sec.numbers["gap_left"] != sec.numbers["gap_left_anchors"]
    assert "ANCHORS problem of the SAC baseline" in sec.text


def test_unreadable_sac_results_are_said_not_swallowed(tmp_path, monkeypatch):
    bad = tmp_path / "benchmarks" / "results"
    bad.mkdir(parents=True)
    (bad / "learning_vs_sac.json").write_text("{not json")
    monkeypatch.chdir(tmp_path)
    points, note = demo_mod._sac_curve()
    assert points is None and "could not be read" in note
