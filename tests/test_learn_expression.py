"""``exploratory learn`` on a problem beyond LQ: the one-state expression problems of Remark 1's
class, learned by q-learning with function approximation and scored on the HJB grid."""

from __future__ import annotations

import json

import numpy as np
import pytest

from exploratory import LQProblem
from exploratory.cli import main
from exploratory.learn.grid_scoring import grid_average_score, grid_score
from exploratory.learn.scoring import score_policy
from exploratory.lq import solve
from exploratory.model.expression_problem import ergodic_from_expressions, problem_from_expressions
from exploratory.model.policy import LinearGaussianPolicy
from exploratory.tasks.learn import LearnSpec, run_learn
from exploratory.tasks.learn_diffusion import _discounted_optimum, _ergodic_optimum
from exploratory.testing.nonlinear_family import nonlinear_problem

pytest.importorskip("gymnasium")

#: The LQ problem dX = (-0.5 X + u) dt + (0.2 X + 0.3 u) dW, r = -(X^2 + u^2)/2, as expressions.
LQ = LQProblem(A=-0.5, B=1, C=0.2, D=0.3, M=1, R=0, N=1, P=0, Q=0, rho=1, lam=0.1)
CONFIG = {"drift": "-0.5*x + u", "volatility": "0.2*x + 0.3*u", "reward": "-(x**2 + u**2)/2",
          "structure": "control-affine", "rho": 1, "lam": 0.1}  # fmt: skip


@pytest.mark.parametrize("gain,offset,var", [(-0.3, 0.1, 0.2), (-0.6, -0.2, 0.05)])
def test_the_grid_score_is_the_exact_gap_on_an_lq_problem(gain, offset, var):
    """On an LQ problem written as expressions, the gap on the HJB grid is the moment equations'
    exact gap (an independent route) to the grid's second-order error; the plain mean over the
    nodes would be off by about 2e-3 of it."""
    model, _ = problem_from_expressions(CONFIG)
    opt, _ = _discounted_optimum(model)
    exact = score_policy(LQ, LinearGaussianPolicy(gain, offset, var)).gap_left
    got = grid_score(model, opt, lambda z: gain * z + offset, lambda z: var + 0 * z).gap_left
    assert got == pytest.approx(exact, rel=2e-5)


ERGODIC = {k: v for k, v in CONFIG.items() if k != "rho"} | {"objective": "ergodic"}


@pytest.mark.parametrize("gain,offset,var", [(-0.3, 0.1, 0.2), (-0.6, -0.2, 0.05)])
def test_the_ergodic_grid_score_is_the_exact_gap_on_an_lq_problem(gain, offset, var):
    """The ergodic problem of the same terms: the gap of the long-run average on the ergodic
    HJB grid is the stationary law's exact gap (an independent route) to round-off, the grid's
    differences being exact on a quadratic value; the optimum's own error estimate is below
    1e-9."""
    model, _ = ergodic_from_expressions(ERGODIC)
    opt, err = _ergodic_optimum(model)
    lq = LQProblem(**{k: v for k, v in LQ.to_dict().items() if k in "ABCDMRNPQ"}, lam=0.1,
                   objective="ergodic")  # fmt: skip
    exact = score_policy(lq, LinearGaussianPolicy(gain, offset, var)).gap_left
    got = grid_average_score(model, opt, lambda z: gain * z + offset, lambda z: var + 0 * z)
    assert got.gap_left == pytest.approx(exact, rel=1e-7)
    assert got.optimal == pytest.approx(solve(lq).average_reward, rel=1e-9) and err < 1e-9


def test_cli_learns_an_ergodic_expression_problem(tmp_path, capsys):
    """``objective = "ergodic"``: a double well of the nonlinear family (its problem 0, a
    development problem) without rho. The JSON has the ergodic setting and the long-run
    averages of the learned, the optimal and the trivial policy, with the gap left their ratio;
    at 30 000 steps (seed 0) the gap is below 2 %."""
    cfg = nonlinear_problem(0)
    cfg.pop("kind"), cfg.pop("rho")
    f = tmp_path / "p.json"
    f.write_text(json.dumps({**cfg, "objective": "ergodic"}))
    assert main(["learn", "--config", str(f), "--steps", "30000", "--dt", "0.05", "--seed", "0",
                 "--json"]) == 0  # fmt: skip
    out = json.loads(capsys.readouterr().out)
    assert out["setting"] == {"kind": "ergodic"}
    av = out["average"]
    assert av["reference"] < av["learned"] <= av["optimal"] + 1e-12
    assert out["gap_left"] == pytest.approx((av["optimal"] - av["learned"])
                                            / (av["optimal"] - av["reference"]))  # fmt: skip
    assert 0 <= out["gap_left"] < 0.02 and np.array(out["policy"]["x"]).shape == (41, 1)


FINITE = {**CONFIG, "rho": 0.5, "horizon": 1.0, "terminal": "-(0.4*x**2 + 0.1*x)"}


def test_the_finite_horizon_grid_score_is_the_exact_gap_on_an_lq_problem():
    """On a finite horizon (T = 1, rho = 0.5, h = -(0.4 x^2 + 0.1 x), the LQ problem's G = 0.8,
    H = 0.1): the gap at t = 0 on the finite-horizon grid is the moment ODEs' exact gap (an
    independent route) to 1e-4 of it, the BDF2 scheme's time error at 200 steps."""
    from exploratory.learn.grid_scoring import grid_finite_score
    from exploratory.tasks.learn_diffusion import SETTINGS

    how = SETTINGS["finite-horizon"]
    model, setting = how.read(FINITE)
    opt, err = how.optimum(model, setting)
    lq = LQProblem(**{k: v for k, v in LQ.to_dict().items() if k in "ABCDMRNPQ"}, lam=0.1,
                   rho=0.5, horizon=1.0, G=0.8, H=0.1)  # fmt: skip
    exact = score_policy(lq, LinearGaussianPolicy(-0.3, 0.1, 0.2)).gap_left
    got = grid_finite_score(model, setting, opt, lambda t, z: -0.3 * z + 0.1,
                            lambda t, z: 0.2 + 0 * z)  # fmt: skip
    assert got.gap_left == pytest.approx(exact, rel=1e-4) and err < 1e-4


def test_cli_learns_a_finite_horizon_expression_problem(tmp_path, capsys):
    """``horizon`` and ``terminal``: a double well of the nonlinear family (its problem 0, a
    development problem) on [0, 1] with h = -x^2 / 2. The environment's clock and terminal
    reward, the learner's time polynomials; the JSON has the setting, the policy at t = 0
    beside the optimum's, and at 30 000 steps (seed 0) a gap below 2 %."""
    cfg = nonlinear_problem(0)
    cfg.pop("kind")
    f = tmp_path / "p.json"
    f.write_text(json.dumps({**cfg, "horizon": 1.0, "terminal": "-0.5*x**2"}))
    assert main(["learn", "--config", str(f), "--steps", "30000", "--dt", "0.05", "--seed", "0",
                 "--json"]) == 0  # fmt: skip
    out = json.loads(capsys.readouterr().out)
    assert out["setting"]["kind"] == "finite-horizon" and out["setting"]["horizon"] == 1.0
    assert 0 <= out["gap_left"] < 0.02 and np.array(out["optimal"]["mean"]).shape == (41, 1)


def test_cli_learns_an_expression_problem_and_prints_its_policy(tmp_path, capsys):
    """The JSON's policy has the shapes points x n, points x m, points x m x m; the optimum
    beside it is the closed form's; the CLI and the API give the same bits for a seed."""
    f = tmp_path / "p.json"
    f.write_text(json.dumps(CONFIG))
    flags = ["--steps", "3000", "--dt", "0.05", "--seed", "7"]
    assert main(["learn", "--config", str(f), *flags, "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    x = np.array(out["policy"]["x"])
    assert x.shape == (41, 1) and np.array(out["policy"]["mean"]).shape == (41, 1)
    assert np.array(out["policy"]["variance"]).shape == (41, 1, 1)
    star = solve(LQ).policy
    gain, offset, var = (float(np.squeeze(v)) for v in (star.mean_gain, star.mean_offset,
                                                        star.covariance))  # fmt: skip
    mean = np.array(out["optimal"]["mean"])[:, 0]
    np.testing.assert_allclose(mean, gain * x[:, 0] + offset, atol=1e-6)
    np.testing.assert_allclose(np.array(out["optimal"]["variance"]).ravel(), var, rtol=1e-6)
    api = run_learn(LearnSpec(problem=CONFIG, steps=3000, dt=0.05, seed=7)).to_dict()
    assert api == out


@pytest.mark.parametrize(
    "change,flags,says",
    [
        ({}, ["--algorithm", "plug-in"], "learned by q-learning"),
        ({"structure": "general", "U": [-3, 3]}, [], "structure"),
        (
            {
                "states": 2,
                "drift": ["x2", "-x1 + u"],
                "volatility": [["0.3"], ["0.2"]],
                "reward": "-(x1**2 + u**2)",
            },
            [],
            "one state",
        ),  # fmt: skip
    ],
)
def test_cli_refuses_what_the_learner_does_not_take(tmp_path, capsys, change, flags, says):
    f = tmp_path / "p.json"
    f.write_text(json.dumps({**CONFIG, **change}))
    code = main(["learn", "--config", str(f), "--steps", "1000", *flags])
    err = capsys.readouterr().err
    assert code == 2 and says in err and "Traceback" not in err


def test_a_finite_horizon_expression_environment_pays_h_at_the_end():
    """The environment of a finite-horizon expression config: the clock in the observation,
    episodes of T / dt steps, and h(X_T) paid once, with the last step's running reward."""
    from exploratory.learn.env import LQVectorEnv

    env = LQVectorEnv(3, FINITE, dt=0.25)
    assert env.objective == "finite-horizon" and env.rho == 0.5 and env.max_steps == 4
    assert env.single_observation_space.shape == (2,)
    obs, _ = env.reset(seed=2)
    for k in range(4):
        running = -(obs[:, 0] ** 2) / 2 * 0.25  # u = 0: r dt at the step's start state
        obs, r, _, trunc, info = env.step(np.zeros((3, 1)))
        assert np.all(trunc == (k == 3))
        h = 0.0
        if k == 3:
            end = info["final_obs"]
            assert np.all(end[:, 1] == 1.0)
            h = -(0.4 * end[:, 0] ** 2 + 0.1 * end[:, 0])
        assert np.all(np.abs(r - running - h) < 1e-12)


def test_one_q_form_flag_serves_both_learners_and_each_checks_its_own(tmp_path, capsys):
    """``--q-form`` is an option of the function-approximation learner (free or generator)
    and of the finite-horizon LQ q-learner (fitted or generator): the flag takes either's
    values, the expression problem runs with ``free``, and the LQ learner refuses ``free``
    with exit code 2 and a line that names the option and its values."""
    f = tmp_path / "p.json"
    f.write_text(json.dumps(CONFIG))
    assert main(["learn", "--config", str(f), "--steps", "1000", "--q-form", "free"]) == 0
    capsys.readouterr()
    lq = tmp_path / "lq.json"
    lq.write_text(json.dumps({**LQ.to_dict(), "rho": 0.0, "horizon": 1.0}))
    code = main(["learn", "--config", str(lq), "--steps", "2000", "--q-form", "free"])
    err = capsys.readouterr().err
    assert code == 2 and "--q-form" in err and "fitted, generator" in err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1
