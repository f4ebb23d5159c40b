"""Problems beyond LQ given by expressions: the compiler refuses what is not arithmetic, the
problem it builds is the one the expressions say (against the problem built from callables
written out here), and the HJB solver gives the same solution by either route."""

from __future__ import annotations

import json

import numpy as np
import pytest

from exploratory.cli import main
from exploratory.errors import ParameterError
from exploratory.hjb import solve_hjb
from exploratory.model.diffusion import ControlledDiffusion, ControlLQProblem
from exploratory.model.expression_problem import problem_from_expressions
from exploratory.model.expressions import Expression
from exploratory.testing.examples import remark1_problem

REMARK1 = {
    "drift": "-x/2 + 0.3*sin(x) + u",
    "volatility": "0.2*x + 0.3*u",
    "reward": "(-0.5 - 0.3*tanh(x)**2)*u**2 - 0.1*x*u - (x**2/2 + 0.2*cos(x))",
    "structure": "control-affine",
    "rho": 1,
    "lam": 0.1,
}


@pytest.mark.parametrize(
    "text, needle",
    [("__import__('os').system('true')", "__import__"), ("x.real", "x.real"), ("x[0]", "x[0]"),
     ("y + 1", "'y'"), ("lambda: 1", "lambda"), ("x if x else 1", "if"), ("'s'", "'s'"),
     ("exp(x=1)", "exp(x=1)"), ("x +", "does not parse"), ("open('f')", "open")],
)  # fmt: skip
def test_the_compiler_refuses_all_but_arithmetic(text, needle):
    with pytest.raises(ParameterError, match="drift") as e:
        Expression(text, ("x", "u"), "drift[1]")
    assert needle in str(e.value)


def test_an_overflow_is_inf_not_an_error():
    assert Expression("9.0**9**9", (), "k")({}) == np.inf


def test_the_expression_problem_is_the_problem_written_out():
    """Remark 1's example from expressions against the same problem's callables (the
    library's test example): every coefficient at 201 states to round-off, and the HJB
    solutions by the two routes to 1e-12."""
    model, grid = problem_from_expressions(REMARK1)
    assert isinstance(model, ControlLQProblem) and grid is None
    ref = remark1_problem()
    x = np.linspace(-4, 4, 201)
    for k in ("A", "B", "C", "D", "r2", "r1", "r0"):
        np.testing.assert_allclose(getattr(model, k)(x), getattr(ref, k)(x), atol=1e-13, rtol=0)
    a = solve_hjb(model, domain=(-5, 5), points=401)
    b = solve_hjb(ref, domain=(-5, 5), points=401)
    assert np.max(np.abs(a.value - b.value)) < 1e-12


def test_a_bounded_problem_by_quadrature_is_the_one_written_out():
    """A reward quartic in u on U = [-3, 3]: the expression problem's HJB solution equals the
    one of the same ControlledDiffusion built from callables."""
    spec = {
        "drift": "u - x",
        "volatility": "0.3",
        "structure": "bounded",
        "U": [-3, 3],
        "reward": "-0.25*u**2 - 0.25*u**4 + 0.3*x*u - 0.5*x**2",
        "rho": 1,
        "lam": 0.5,
    }
    model, grid = problem_from_expressions(spec)
    assert isinstance(model, ControlledDiffusion) and grid[0] == -3 and grid[-1] == 3
    ref = ControlledDiffusion(
        drift=lambda x, u: u - x,
        diffusion=lambda x, u: (0.3 + 0 * x + 0 * u)[..., None],
        reward=lambda x, u: (-0.25 * u**2 - 0.25 * u**4 + 0.3 * x * u - 0.5 * x**2)[..., 0],
        rho=1.0, lam=0.5,
    )  # fmt: skip
    a = solve_hjb(model, domain=(-4, 4), points=201, u_grid=grid)
    b = solve_hjb(ref, domain=(-4, 4), points=201, u_grid=grid)
    assert np.max(np.abs(a.value - b.value)) < 1e-12


def test_two_states_have_the_shapes_of_section_2():
    """The pendulum-like example: b (k, 2), sigma (k, 2, 1), r (k,), with the values the
    expressions say."""
    spec = {
        "states": 2,
        "drift": ["x2", "-sin(x1) + u1"],
        "volatility": [["0.3"], ["0.2 + 0.1*u1"]],
        "reward": "-(x1**2 + u1**2)",
        "structure": "control-affine",
        "rho": 1,
        "lam": 0.1,
    }
    model, _ = problem_from_expressions(spec)
    x, u = np.array([[0.5, -1.0], [1.0, 2.0]]), np.array([[0.3], [-1.0]])
    np.testing.assert_allclose(
        model.drift(x, u), [[-1.0, -np.sin(0.5) + 0.3], [2.0, -np.sin(1) - 1]]
    )
    np.testing.assert_allclose(model.diffusion(x, u)[:, :, 0], [[0.3, 0.23], [0.3, 0.1]])
    np.testing.assert_allclose(model.reward(x, u), [-(0.25 + 0.09), -(1 + 1)])
    assert (model.n, model.m, model.d) == (2, 1, 1)


@pytest.mark.parametrize("command", [["simulate", "--x0", "1"], ["learn"], ["solve"]])
def test_the_lq_commands_point_an_expression_problem_to_hjb(tmp_path, capsys, command):
    f = tmp_path / "p.json"
    f.write_text(json.dumps(REMARK1))
    assert main([command[0], "--config", str(f), *command[1:]]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "exploratory hjb" in err[0]


@pytest.mark.parametrize("m, d, seed", [(1, 1, 3), (2, 1, 4), (1, 2, 5), (3, 2, 7)])
def test_the_two_state_solver_is_the_closed_form_on_lq(m, d, seed):
    """Central differences and the quadratic far field are exact on a quadratic, so on an LQ
    problem the grid solution is the Riccati closed form at every node (1e-10), and so are
    the Gibbs policy's mean and covariance at the interior nodes."""
    from exploratory import LQProblem, solve
    from exploratory.hjb import solve_hjb_2d

    p = LQProblem.random(2, m, d, seed=seed)
    h = solve_hjb_2d(p.as_diffusion(), ((-3, 3), (-3, 3)), 41)
    sol = solve(p)
    X = np.stack(np.meshgrid(*h.axes, indexing="ij"), -1)
    assert np.max(np.abs(h.value - sol.value(X.reshape(-1, 2)).reshape(41, 41))) < 1e-10
    mean = X[1:-1, 1:-1] @ sol.policy.mean_gain.T + sol.policy.mean_offset
    assert np.max(np.abs(h.mean[1:-1, 1:-1] - mean)) < 1e-9
    assert np.max(np.abs(h.covariance[1:-1, 1:-1] - sol.policy.covariance)) < 1e-9
    assert h.converged and h.error_estimate < 1e-10


def test_two_independent_states_are_the_sum_of_two_one_state_solutions():
    """Two independent nonlinear components (their own controls and Brownian motions, additive
    rewards): v(x1, x2) = v1(x1) + v2(x2), with v1 and v2 from the one-state solver on the same
    axes (the two schemes coincide on such a problem), to 1e-10; the means too."""
    from exploratory.hjb import solve_hjb_2d

    two = {
        "states": 2, "controls": 2, "structure": "control-affine", "rho": 1, "lam": 0.1,
        "drift": ["-x1/2 + 0.3*sin(x1) + u1", "-x2 + 0.2*x2**3/(1 + x2**2) + u2"],
        "volatility": [["0.2*x1 + 0.3*u1", "0"], ["0", "0.4 + 0.1*u2"]],
        "reward": "(-0.5 - 0.3*tanh(x1)**2)*u1**2 - 0.1*x1*u1 - (x1**2/2 + 0.2*cos(x1))"
                  " - 0.5*u2**2 - x2**2",
    }  # fmt: skip
    second = {
        "drift": "-x + 0.2*x**3/(1 + x**2) + u",
        "volatility": "0.4 + 0.1*u",
        "reward": "-0.5*u**2 - x**2",
        "structure": "control-affine",
        "rho": 1,
        "lam": 0.1,
    }
    h = solve_hjb_2d(problem_from_expressions(two)[0], ((-4, 4), (-4, 4)), 61, accuracy=None)
    a, b = (solve_hjb(problem_from_expressions(s)[0], domain=(-4, 4), points=61,
                      boundary="quadratic", accuracy=None) for s in (REMARK1, second))  # fmt: skip
    assert np.max(np.abs(h.value - (a.value[:, None] + b.value[None, :]))) < 1e-10
    assert np.max(np.abs(h.mean[1:-1, 1:-1, 0] - a.mean[1:-1, None])) < 1e-9
    assert np.max(np.abs(h.mean[1:-1, 1:-1, 1] - b.mean[None, 1:-1])) < 1e-9


def test_two_states_through_the_command(tmp_path, capsys):
    """The JSON of the issue's form: axes, a nested value, the mean and variance per node; a
    grid too coarse for the accuracy is refused with the advice; a structure without the
    Gaussian maximiser, or the equation boundary, is refused."""
    spec = {"states": 2, "drift": ["-x1 + 0.2*sin(x2) + u", "-x2"],
            "volatility": [["0.3"], ["0.2"]], "reward": "-(x1**2 + x2**2 + u**2)",
            "structure": "control-affine", "rho": 1, "lam": 0.1}  # fmt: skip
    f = tmp_path / "p.json"
    f.write_text(json.dumps(spec))
    assert main(["hjb", "--config", str(f), "--points", "41", "--accuracy", "0.05", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert [len(a) for a in out["axes"]] == [41, 41] and np.shape(out["value"]) == (41, 41)
    assert np.shape(out["mean"]) == (41, 41, 1) and np.shape(out["variance"]) == (41, 41, 1, 1)
    assert out["converged"] and out["seconds"] > 0
    assert main(["hjb", "--config", str(f), "--points", "21", "--accuracy", "1e-9"]) == 2
    assert "too coarse" in capsys.readouterr().err
    f.write_text(json.dumps({**spec, "structure": "general"}))
    assert main(["hjb", "--config", str(f)]) == 2
    assert "control-affine" in capsys.readouterr().err
    f.write_text(json.dumps(spec))
    assert main(["hjb", "--config", str(f), "--boundary", "equation"]) == 2
    assert "quadratic far field" in capsys.readouterr().err
