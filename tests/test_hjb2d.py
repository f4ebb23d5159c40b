"""The two-state HJB solver (``hjb/solver2d.py``): exact on LQ problems, the sum of one-state
solutions on independent components, second order on a coupled manufactured problem, and its
Gaussian Hamiltonian against quadrature over the control."""

from __future__ import annotations

import numpy as np
import pytest

from exploratory.hjb import solve_hjb, solve_hjb_2d
from exploratory.hjb.solver2d import gaussian_hamiltonian_2d
from exploratory.model.expression_problem import problem_from_expressions
from exploratory.testing.examples import (
    REMARK1_CONFIG,
    manufactured_derivatives_2d,
    manufactured_problem_2d,
)

REMARK1 = REMARK1_CONFIG


@pytest.mark.parametrize("m, d, seed", [(1, 1, 3), (2, 1, 4), (1, 2, 5), (3, 2, 7)])
def test_the_two_state_solver_is_the_closed_form_on_lq(m, d, seed):
    """Central differences and the quadratic far field are exact on a quadratic, so on an LQ
    problem the grid solution is the Riccati closed form at every node (1e-10), and so are
    the Gibbs policy's mean and covariance at the interior nodes."""
    from exploratory import LQProblem, solve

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


def test_second_order_on_a_coupled_manufactured_problem():
    """v_star = quadratic + a Gaussian bump times a sine, coupled dynamics with state- and
    control-dependent noise (testing.examples.manufactured_problem_2d): the error on the inner
    half at 41, 61 and 81 nodes per axis falls at a fitted order within 0.4 of 2."""
    prob, v_star = manufactured_problem_2d()
    hs, errs = [], []
    for K in (41, 61, 81):
        s = solve_hjb_2d(prob, ((-5, 5), (-5, 5)), K, accuracy=None)
        X = np.stack(np.meshgrid(*s.axes, indexing="ij"), -1)
        inner = (np.abs(X[..., 0]) <= 2.5) & (np.abs(X[..., 1]) <= 2.5)
        errs.append(np.max(np.abs(s.value - v_star(X))[inner]))
        hs.append(10 / (K - 1))
    order = np.polyfit(np.log(hs), np.log(errs), 1)[0]
    assert abs(order - 2) < 0.4, (order, errs)
    assert errs[-1] < 2e-3


def test_the_gaussian_hamiltonian_is_the_quadrature_over_u():
    """At the manufactured v_star's derivatives, lam ln int exp(f(u) / lam) du by quadrature on
    a fine control grid (no Gaussian formula) is rho v_star: the closed form of the supremum,
    which built the problem's source, agrees with the integral it stands for."""
    prob, v_star = manufactured_problem_2d()
    x = np.random.default_rng(4).uniform(-3, 3, size=(6, 2))
    v, p, P = manufactured_derivatives_2d(x)
    u = np.linspace(-40, 40, 160_001)[:, None]
    for k in range(len(x)):
        X = np.broadcast_to(x[k], (u.shape[0], 2))
        b, S, r = prob.drift(X, u), prob.diffusion(X, u), prob.reward(X, u)
        a = np.einsum("kad,kbd->kab", S, S)
        f = b @ p[k] + 0.5 * np.einsum("kab,ab->k", a, P[k]) + r
        top = f.max()
        H = top + prob.lam * np.log(np.trapezoid(np.exp((f - top) / prob.lam), u[:, 0]))
        assert H == pytest.approx(prob.rho * v[k], abs=1e-8)
    assert np.allclose(gaussian_hamiltonian_2d(prob, x, p, P)[0], prob.rho * v, atol=1e-10)


@pytest.mark.parametrize("m, seed", [(1, 3), (2, 4)])
def test_the_two_state_policy_value_is_the_moment_equations_on_lq(m, seed):
    """A linear-Gaussian policy that is not the optimum (its gain 0.7 times the optimum's,
    offset 0.3, the covariance doubled) has a quadratic value on an LQ problem, which the
    grid holds exactly: the policy-evaluation solve is the moment equations' value
    (``evaluate_policy``) at every node to 1e-9 of its scale; with the optimum's own policy
    it is the closed form's value."""
    from exploratory import LQProblem, evaluate_policy, solve
    from exploratory.hjb import gaussian_policy_value_2d
    from exploratory.model.policy import LinearGaussianPolicy

    p = LQProblem.random(2, m, 1, seed=seed)
    star = solve(p).policy
    pol = LinearGaussianPolicy(0.7 * star.mean_gain, 0.3 + 0 * star.mean_offset,
                               2 * star.covariance)  # fmt: skip
    ev = evaluate_policy(p, pol)
    assert ev.admissible
    for policy, exact in ((pol, ev.value), (star, solve(p).value)):
        axes, J = gaussian_policy_value_2d(
            p.as_diffusion(), lambda X, q=policy: X @ q.mean_gain.T + q.mean_offset,
            lambda X, q=policy: np.broadcast_to(q.covariance, (len(X), m, m)),
            ((-3, 3), (-3, 3)), 41,
        )  # fmt: skip
        X = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 2)
        ref = np.asarray(exact(X), float).reshape(41, 41)
        assert np.max(np.abs(J - ref)) < 1e-9 * max(1.0, np.max(np.abs(ref)))


def test_the_two_state_policy_value_refuses_a_covariance_that_is_not_positive():
    from exploratory import LQProblem
    from exploratory.errors import ParameterError
    from exploratory.hjb import gaussian_policy_value_2d

    p = LQProblem.random(2, 1, 1, seed=3)
    with pytest.raises(ParameterError, match="covariance"):
        gaussian_policy_value_2d(
            p.as_diffusion(), lambda X: np.zeros((len(X), 1)),
            lambda X: np.zeros((len(X), 1, 1)), ((-3, 3), (-3, 3)), 21,
        )  # fmt: skip


def test_the_two_state_policy_value_of_the_solvers_optimum_is_its_value():
    """On the coupled manufactured problem (nonlinear in the state), the solver's own Gibbs
    policy, read at the grid's nodes, has the solver's value there to the solver's tolerance
    (1e-8 of the value's scale): policy evaluation is the solver's fixed point."""
    from scipy.interpolate import RegularGridInterpolator

    from exploratory.hjb import gaussian_policy_value_2d

    prob, _ = manufactured_problem_2d()
    s = solve_hjb_2d(prob, ((-5, 5), (-5, 5)), 41, accuracy=None)
    mean = RegularGridInterpolator(s.axes, s.mean, method="nearest")
    cov = RegularGridInterpolator(s.axes, s.covariance, method="nearest")
    axes, J = gaussian_policy_value_2d(prob, mean, cov, ((-5, 5), (-5, 5)), 41)
    assert np.max(np.abs(J - s.value)) < 1e-8 * np.max(np.abs(s.value))
