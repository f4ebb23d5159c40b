"""The numerical HJB solver: order of convergence on a manufactured solution, LQ
against the closed form, the quadrature Hamiltonian producing the Gaussian by itself, a
non-Gaussian Gibbs policy, bounded controls, and Monte Carlo confirmation of the value."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy import integrate
from scipy.interpolate import CubicSpline

from exploratory import LQProblem, NotSolvableError, ParameterError, solve
from exploratory.hjb import solve_hjb
from exploratory.model.diffusion import ControlledDiffusion
from exploratory.simulate import mc_value
from exploratory.testing.examples import manufactured_problem, remark1_problem

NONLINEAR = remark1_problem()
MANUFACTURED, v_star = manufactured_problem()


def inner_error(sol, exact, half):
    inner = np.abs(sol.x) <= half
    return np.max(np.abs(sol.value - exact)[inner]) / np.max(np.abs(exact[inner]))


def test_order_of_convergence_manufactured_solution():
    """Central differences once every cell has Pe <= 1: order 2 on the inner half (fitted
    slope within 0.3 of 2)."""
    prob = MANUFACTURED
    errs, hs = [], []
    for K in (1601, 3201, 6401):
        sol = solve_hjb(prob, domain=(-6, 6), points=K)
        assert sol.converged and sol.max_peclet <= 1.0
        errs.append(inner_error(sol, v_star(sol.x), 3.0))
        hs.append(sol.x[1] - sol.x[0])
    slope = np.polyfit(np.log(hs), np.log(errs), 1)[0]
    assert abs(slope - 2.0) < 0.3
    sol = solve_hjb(prob, domain=(-6, 6), points=1601)
    assert inner_error(sol, v_star(sol.x), 3.0) < 1e-6  # the benchmark's target accuracy


@pytest.mark.parametrize(
    "coef",
    [
        dict(A=-0.3, B=0.8, C=0.4, D=0.5, M=1.2, R=0.2, N=1.1, P=0.3, Q=-0.4, rho=1.0, lam=0.2),
        dict(A=0.2, B=-1.1, C=-0.3, D=0.6, M=0.7, R=-0.25, N=0.8, P=-0.5, Q=0.35, rho=0.9, lam=0.5),
    ],
)
def test_lq_matches_closed_form(coef):
    """Central differences and the quadratic end condition are exact on quadratics: the value,
    mean and variance of Theorem 4 to round-off (1e-9 relative), not to a discretisation
    error."""
    p = LQProblem(**coef)
    cf = solve(p)
    sol = solve_hjb(p, domain=(-8, 8), points=1601)
    inner = np.abs(sol.x) <= 4
    V = cf.value(sol.x)
    assert inner_error(sol, V, 4.0) <= 1e-9
    assert np.max(np.abs(sol.mean - cf.policy.mean(sol.x))[inner]) < 1e-9
    assert np.max(np.abs(sol.variance - cf.policy.cov(0.0))[inner]) < 1e-9


def test_quadrature_path_produces_the_gaussian_itself():
    g = solve_hjb(NONLINEAR, domain=(-6, 6), points=801)
    u = np.linspace(-8, 8, 801)
    q = solve_hjb(NONLINEAR, domain=(-6, 6), points=801, u_grid=u, hamiltonian="quadrature")
    assert g.hamiltonian == "gaussian" and q.hamiltonian == "quadrature"
    inner = np.abs(g.x) <= 3
    assert np.max(np.abs(g.value - q.value)[inner]) < 1e-8
    assert np.max(np.abs(g.mean - q.mean)[inner]) < 1e-8
    assert np.max(np.abs(g.variance - q.variance)[inner]) < 1e-8
    # the variance is state-dependent, as Remark 1 says (here through r2(x))
    assert np.ptp(g.variance[inner]) > 0.2 * np.mean(g.variance[inner])
    # the quadrature policy is Gaussian: KL from the fitted Gaussian is tiny at every state
    X = g.x[inner][::25]
    W = q.policy.weights(X)
    mu, var = q.policy.mean(X), q.policy.cov(X)
    logN = -0.5 * (u - mu[:, None]) ** 2 / var[:, None] - 0.5 * np.log(2 * np.pi * var[:, None])
    kl = np.sum(W * (np.log(np.maximum(W / q.policy.widths, 1e-300)) - logN), axis=1)
    assert np.max(kl) < 1e-6


def test_monte_carlo_confirms_the_nonlinear_value():
    """The returned policy simulated: Richardson in dt removes the O(dt) bias; agreement within
    4 standard errors plus the stated truncation and interpolation allowances."""
    sol = solve_hjb(NONLINEAR, domain=(-8, 8), points=3201)
    x0 = 1.0
    runs = [
        mc_value(NONLINEAR, sol.policy, x0, paths=100_000, dt=dt, seed=5, domain=(-8, 8))
        for dt in (0.02, 0.01)
    ]
    extrap = 2 * runs[1].value - runs[0].value
    se = math.hypot(2 * runs[1].stderr, runs[0].stderr)
    allowance = abs(runs[1].truncation_error) + runs[1].interpolation_error / NONLINEAR.rho
    assert abs(extrap - sol.value_at(x0)) < 4 * se + allowance


def _quartic():
    """Not quadratic in u: r = -(x^2/2 + u^4/4 + u^2/4) + 0.3 x u; dx = (-x + u) dt + 0.3 dW."""
    return ControlledDiffusion(
        drift=lambda x, u: -x + u,
        diffusion=lambda x, u: (0.3 + 0 * x + 0 * u)[..., None],
        reward=lambda x, u: (-(0.5 * x**2 + 0.25 * u**4 + 0.25 * u**2) + 0.3 * x * u)[..., 0],
        rho=1.0,
        lam=0.5,
    )


def test_non_gaussian_gibbs_policy_and_independent_residual():
    model = _quartic()
    u = np.linspace(-5, 5, 1001)
    sol = solve_hjb(model, domain=(-5, 5), points=801, u_grid=u)
    assert sol.residual < 1e-10
    # non-Gaussian: the Gibbs density has negative excess kurtosis (a quartic cost)
    X = np.array([-1.0, 0.0, 1.5])
    W = sol.policy.weights(X)
    mu = W @ u
    m2 = np.sum(W * (u - mu[:, None]) ** 2, axis=1)
    m4 = np.sum(W * (u - mu[:, None]) ** 4, axis=1)
    assert np.all(m4 / m2**2 - 3 < -0.2)
    # independent residual: spline derivatives of v and adaptive quadrature of the soft-max
    spl = CubicSpline(sol.x, sol.value)
    worst = 0.0
    for x in np.linspace(-2.5, 2.5, 11):
        g, h = float(spl(x, 1)), float(spl(x, 2))

        def f(uu):
            return (
                -(0.5 * x * x + 0.25 * uu**4 + 0.25 * uu * uu)
                + 0.3 * x * uu
                + 0.5 * 0.09 * h
                + (-x + uu) * g
            )

        umax = u[np.argmax(f(u))]
        val, _ = integrate.quad(lambda uu: np.exp((f(uu) - f(umax)) / model.lam), -np.inf, np.inf)
        H = f(umax) + model.lam * math.log(val)
        worst = max(worst, abs(model.rho * float(spl(x)) - H))
    assert worst / max(1.0, np.max(np.abs(sol.value))) < 1e-4


def test_bounded_control_set_limits():
    """U = [-1, 1]: uniform as lam grows (the seed's pure-exploration footnote); the classical
    maximiser of the Hamiltonian as lam -> 0."""

    def model(lam):
        return ControlledDiffusion(
            drift=lambda x, u: -0.5 * x + u,
            diffusion=lambda x, u: (0.2 + 0.1 * u)[..., None] + 0 * x[..., None],
            reward=lambda x, u: (-(0.5 * x**2 + 0.5 * u**2))[..., 0],
            rho=1.0,
            lam=lam,
        )

    u = np.linspace(-1, 1, 801)
    X = np.array([-2.0, -0.5, 0.0, 1.0, 2.5])
    big = solve_hjb(model(1e3), domain=(-4, 4), points=201, u_grid=u)
    W = big.policy.weights(X)
    uniform = big.policy.widths / np.sum(big.policy.widths)
    assert np.max(np.abs(W - uniform)) < 1e-5
    assert np.allclose(big.policy.cov(X), 1 / 3, atol=1e-3)  # variance of U[-1, 1]
    small = solve_hjb(model(1e-4), domain=(-4, 4), points=401, u_grid=u)
    i = [int(np.argmin(np.abs(small.x - x))) for x in X]
    g, h = small.dv[i], small.d2v[i]
    f = (
        -(0.5 * X[:, None] ** 2 + 0.5 * u**2)
        + 0.5 * (0.2 + 0.1 * u) ** 2 * h[:, None]
        + (-0.5 * X[:, None] + u) * g[:, None]
    )
    argmax = u[np.argmax(f, axis=1)]
    assert np.max(np.abs(small.mean[i] - argmax)) < 5e-3
    assert np.all(small.variance[i] < 1e-3)
    assert np.any(np.abs(argmax) == 1.0)  # the bound is active at some states


def test_errors_named():
    with pytest.raises(ParameterError, match="domain"):
        solve_hjb(NONLINEAR, domain=(1, 0), points=101)
    with pytest.raises(ParameterError, match="points"):
        solve_hjb(NONLINEAR, domain=(-1, 1), points=3)
    with pytest.raises(ParameterError, match="u_grid"):
        solve_hjb(_quartic(), domain=(-1, 1), points=101)
    with pytest.raises(ParameterError, match="hamiltonian"):
        solve_hjb(_quartic(), domain=(-1, 1), points=101, u_grid=[0, 1, 2], hamiltonian="gaussian")
    convex = dataclasses.replace(NONLINEAR, r2=lambda x: 0.5 + 0 * x)
    with pytest.raises(NotSolvableError, match="r2 \\+ D\\^2 v''/2"):
        solve_hjb(convex, domain=(-2, 2), points=101)
    with pytest.raises(NotSolvableError, match="did not converge"):
        solve_hjb(NONLINEAR, domain=(-6, 6), points=801, max_iter=2)


@pytest.mark.parametrize("boundary", ["quadratic", "equation"])
def test_boundary_rows_are_exact_on_quadratics(boundary):
    """Both end conditions are exact on quadratics (the quadratic far field by construction,
    the equation at the end nodes by its one-sided second-order stencils): on an LQ problem with
    moderate noise the error over the *whole* domain, boundary nodes included, is at round-off,
    even on a small domain."""
    p = LQProblem(A=-0.3, B=0.8, C=0.4, D=0.5, M=1.2, R=0.2, N=1.1, P=0.3, Q=-0.4, rho=1.0, lam=0.2)
    V = solve(p).value
    for dom in ((-8, 8), (-2, 3)):
        sol = solve_hjb(p, domain=dom, points=1601, boundary=boundary)
        assert sol.max_peclet <= 1.0
        assert np.max(np.abs(sol.value - V(sol.x))) < 1e-9 * max(1, np.max(np.abs(V(sol.x))))


# -- the problem family (train split): the mechanisms that failed before ------------------------
def _inner(sol):
    lo, hi = sol.x[0], sol.x[-1]
    return np.abs(sol.x - 0.5 * (lo + hi)) <= 0.25 * (hi - lo)


@pytest.mark.parametrize("problem", [0, 1, 5, 10, 13, 40, 41])
def test_strong_multiplicative_noise_converges_on_the_default_grid(problem):
    """|C + D theta1| from 0.8 to 1.7 in the closed loop: the end-node closure used to oscillate
    there for 200 steps. On the default grid the solver converges, and the value, mean and
    variance match the closed form to 1e-6 on the inner half."""
    from exploratory.testing.family import scalar_problem

    p = scalar_problem(problem)
    cf = solve(p)
    sol = solve_hjb(p)
    assert sol.converged and sol.boundary == "quadratic" and sol.x.size == 1601
    i = _inner(sol)
    V, mu = cf.value(sol.x[i]), cf.policy.mean(sol.x[i])
    assert np.max(np.abs(sol.value[i] - V)) <= 1e-6 * max(1.0, np.max(np.abs(V)))
    assert np.max(np.abs(sol.mean[i] - mu)) <= 1e-6 * max(1.0, np.max(np.abs(mu)))
    assert np.max(np.abs(sol.variance[i] / float(cf.policy.cov(0.0)) - 1)) <= 1e-6
    assert sol.x[0] <= -4 and sol.x[-1] >= 4  # the inner half holds [-2, 2]


def test_more_points_is_not_worse():
    """Problem 0 failed to converge, and more points made it worse. Now 401 to 6401 points all
    converge to the closed form."""
    from exploratory.testing.family import scalar_problem

    p = scalar_problem(0)
    V = solve(p).value
    for K in (401, 1601, 6401):
        sol = solve_hjb(p, domain=(-4, 4), points=K)
        assert sol.converged
        assert np.max(np.abs(sol.value - V(sol.x))) < 1e-8 * np.max(np.abs(V(sol.x)))


def test_second_order_where_the_peclet_number_exceeds_one():
    """The manufactured solution on 201, 401 and 801 points has cells with Pe from 2 to 8, where
    the fitted (upwinded) scheme was first order; central differences are second order there:
    fitted slope within 0.3 of 2. And an LQ problem with Pe = 1.9 (family problem 23) is exact
    to round-off, where the fitted scheme left 8e-3."""
    from exploratory.testing.family import scalar_problem

    errs, hs = [], []
    for K in (201, 401, 801):
        sol = solve_hjb(MANUFACTURED, domain=(-6, 6), points=K)
        assert sol.converged and sol.max_peclet > 1.0
        errs.append(inner_error(sol, v_star(sol.x), 3.0))
        hs.append(sol.x[1] - sol.x[0])
    assert abs(np.polyfit(np.log(hs), np.log(errs), 1)[0] - 2.0) < 0.3
    p = scalar_problem(23)
    sol = solve_hjb(p, domain=(-4, 4), points=801)
    assert sol.max_peclet > 1.0
    assert inner_error(sol, solve(p).value(sol.x), 2.0) < 1e-10


def test_failed_equation_boundary_names_the_fix_that_works():
    """As a ControlLQProblem (Remark-1 class), family problem 1 gets the equation at the end
    nodes, which does not constrain its far field: the solver refuses, naming
    boundary="quadratic"; with it, the solution matches the closed form."""
    from exploratory.model.diffusion import ControlLQProblem
    from exploratory.testing.family import scalar_problem

    p = scalar_problem(1)
    model = ControlLQProblem.from_lq(p)
    with pytest.raises(NotSolvableError, match='boundary="quadratic"'):
        solve_hjb(model, domain=(-4, 4), points=801)
    sol = solve_hjb(model, domain=(-4, 4), points=801, boundary="quadratic")
    assert inner_error(sol, solve(p).value(sol.x), 2.0) < 1e-8


def test_a_solution_with_an_inadmissible_policy_is_refused(monkeypatch):
    """The HJB has a second quadratic solution whose policy has infinite value (Theorem 4); it
    solves the discrete equation too. Should the iteration land on it, the solver refuses."""
    import exploratory.hjb.solver as H
    from exploratory import k2_roots

    p = LQProblem(A=-0.3, B=0.8, C=0.4, D=0.5, M=1.2, R=0.2, N=1.1, P=0.3, Q=-0.4, rho=1.0, lam=0.2)
    other = [r for r in k2_roots(p) if not r.admissible][0]
    assert other.N_eff > 0  # so its Gibbs policy exists: only admissibility rules it out
    monkeypatch.setattr(
        H, "_iterate", lambda m, kind, u, x, *a: (0.5 * other.k2 * x**2, [(0.0, 0.0)], "converged")
    )
    with pytest.raises(NotSolvableError, match="not admissible"):
        solve_hjb(p, domain=(-4, 4), points=401)


def test_a_stall_above_the_tol_asked_is_not_called_converged():
    """With tol = 1e-15 the update cannot fall that low on a fine grid (round-off in v'' grows
    like h^-2): the solver stops at that floor and says so (stalled), instead of reporting
    converged = True, as it did. Without a tol, the floor is as far as the grid allows, and
    reaching it is convergence."""
    sol = solve_hjb(MANUFACTURED, domain=(-6, 6), points=6401, tol=1e-15)
    assert sol.stalled and not sol.converged
    default = solve_hjb(MANUFACTURED, domain=(-6, 6), points=6401)
    assert default.converged and not default.stalled


def test_round_off_floor_with_a_wandering_update_is_converged():
    """A family problem whose update wanders at 1e-7 with the residual at 1e-10 (strong
    multiplicative noise) ends at the round-off floor, accurate, instead of being refused."""
    from exploratory.testing.family import scalar_problem

    p = scalar_problem(3041)
    sol = solve_hjb(p)
    exact = solve(p)
    inner = np.abs(sol.x) <= 4
    assert sol.converged and sol.iterations < 100 and sol.residual < 1e-9
    assert np.max(np.abs(sol.value - exact.value(sol.x))[inner]) < 1e-5
    assert np.max(np.abs(sol.variance - exact.policy.cov(0.0))[inner]) < 1e-8


def test_the_variance_does_not_inherit_the_linear_solves_round_off():
    """Family problem 5209: a wide default grid (about [-28, 22]) where |v| reaches 3e2 at the
    ends. Unrefined, the sparse LU's round-off (eps h^-2 |v|), amplified by v'''s second
    difference, put a spike of 1.6e-6 into the variance on the inner half; the extended-
    precision refinement takes it to round-off, on the default grid and on finer ones."""
    from exploratory.testing.family import scalar_problem

    p = scalar_problem(5209)
    var = float(solve(p).policy.cov(0.0))
    sol = solve_hjb(p)
    for points in (None, 3201):
        s = sol if points is None else solve_hjb(p, domain=(sol.x[0], sol.x[-1]), points=points)
        lo, hi = s.x[0], s.x[-1]
        inner = np.abs(s.x - 0.5 * (lo + hi)) <= 0.25 * (hi - lo)
        assert np.max(np.abs(s.variance[inner] - var)) / var < 1e-8


def test_the_error_estimate_is_the_true_error():
    """Against the manufactured solution (known v): the estimate from the grid halved is the
    true error of the finer solution on the inner half, to 1 % at 201 and 401 points (second
    order: the two grids' difference is 3 times the error of the finer)."""
    from exploratory.testing.examples import manufactured_problem

    m, v_star = manufactured_problem()
    for K in (201, 401):
        sol = solve_hjb(m, domain=(-4.0, 4.0), points=K)
        inner = np.abs(sol.x) <= 2.0
        true = np.max(np.abs(sol.value - v_star(sol.x))[inner])
        true /= max(1.0, np.max(np.abs(v_star(sol.x)[inner])))
        assert sol.error_estimate == pytest.approx(true, rel=0.01)


def test_a_grid_too_coarse_is_refused_with_the_points_it_needs(tmp_path, capsys):
    """The Remark-1 problem on 5 points has a tiny discrete residual and a value far from v:
    refused, naming the points needed; following that advice (the second-order estimate, rough
    on very coarse grids) reaches a grid that is solved within the accuracy in a few rounds."""
    import re

    from exploratory.testing.examples import remark1_problem

    points = 5
    for _ in range(4):
        try:
            sol = solve_hjb(remark1_problem(), points=points)
            break
        except NotSolvableError as e:
            assert "too coarse" in str(e)
            need = int(re.search(r"give about (\d+) points", str(e)).group(1))
            assert need > points
            points = need + (need % 2 == 0)
    assert points > 5 and sol.error_estimate < 1e-4


def test_the_value_of_a_gaussian_policy_on_the_grid():
    """hjb.gaussian_policy_value: the HJB optimum's own value is v (one policy-evaluation step
    at the fixed point), and a linear policy's on an LQ problem is the moment equations'."""
    from exploratory import LinearGaussianPolicy, LQProblem, evaluate_policy
    from exploratory.hjb import gaussian_policy_value
    from exploratory.testing.examples import remark1_problem

    m = remark1_problem()
    sol = solve_hjb(m, domain=(-6, 6), points=1601)
    J = gaussian_policy_value(m, lambda x: np.interp(x, sol.x, sol.mean),
                              lambda x: np.interp(x, sol.x, sol.variance), sol.x)  # fmt: skip
    assert np.max(np.abs(J - sol.value)[np.abs(sol.x) <= 3]) < 1e-10
    p = LQProblem(A=-0.5, B=1, C=0.2, D=0.3, M=1, R=0, N=1, P=0, Q=0, rho=1, lam=0.1)
    x = np.linspace(-6, 6, 801)
    J = gaussian_policy_value(p, lambda x: -0.3 * x + 0.1, lambda x: 0.2 + 0 * x, x)
    assert (
        np.max(np.abs(J - evaluate_policy(p, LinearGaussianPolicy(-0.3, 0.1, 0.2)).value(x)))
        < 1e-10
    )
