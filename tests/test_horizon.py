"""The finite-horizon problem: Riccati ODEs, the time-dependent optimum, its exact evaluation by
the moment ODEs, and Monte Carlo with a terminal reward."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import PERTURBATIONS, random_scalar_problem

from exploratory import LQProblem, NotSolvableError, ParameterError, evaluate_policy, solve
from exploratory.lq.finite_horizon import _rhs, _unpack, solve_finite_horizon
from exploratory.model.policy import DiracPolicy, LinearGaussianPolicy, TimeVaryingPolicy
from exploratory.model.relaxed import lq_hamiltonian
from exploratory.simulate import mc_value
from exploratory.simulate.kernels import HAVE_NUMBA

#: every coefficient non-zero, open loop mean-square unstable (2A + C^2 > 0), rho = 0
FINITE = dict(A=0.3, B=1.0, C=0.4, D=0.5, M=1.0, R=0.3, N=1.0, P=0.4, Q=0.2, rho=0.0, lam=0.2)
FINITE.update(horizon=2.0, G=0.5, H=-0.3)


def _scalar_problems(count: int, seed: int) -> list[LQProblem]:
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(count):
        p = random_scalar_problem(rng)
        G, H = rng.uniform(0.0, 2.0), rng.normal()
        out.append(p.replace(horizon=float(rng.uniform(0.5, 3.0)), G=G, H=H))
    return out


def _hjb_residual(sol, t: float, xs: np.ndarray) -> np.ndarray:
    """d_t v - rho v + sup_pi H(x, v_x, v_xx), relative: the time derivative is the ODE's
    right-hand side at the solution, the supremum the Gaussian Hamiltonian of relaxed.py."""
    p = sol.problem
    K2, k1, k0 = sol.coefficients(t)
    y = np.concatenate([K2.reshape(-1), k1, [k0, 0.0]])
    dK2, dk1, dk0, _ = _unpack(_rhs(p)(t, y), p.n)
    X = xs if not p.is_scalar else xs[:, None]
    v = 0.5 * np.einsum("pi,ij,pj->p", X, K2, X) + X @ k1 + k0
    vt = 0.5 * np.einsum("pi,ij,pj->p", X, dK2, X) + X @ dk1 + dk0
    grad = X @ K2 + k1
    hess = np.broadcast_to(K2, (len(X), p.n, p.n))
    if p.is_scalar:
        H = lq_hamiltonian(p, xs, grad[:, 0], hess[:, 0, 0]).value
    else:
        H = lq_hamiltonian(p, X, grad, hess).value
    return (vt - p.rho * v + H) / np.maximum(1.0, np.abs(v))


@pytest.mark.parametrize("p", [LQProblem(**FINITE)] + _scalar_problems(5, 150))
def test_hjb_residual_at_round_off(p):
    sol = solve(p)
    xs = np.linspace(-3, 3, 13)
    worst = max(np.max(np.abs(_hjb_residual(sol, t, xs))) for t in np.linspace(0, p.horizon, 9))
    assert worst < 1e-12


def test_terminal_condition_and_ode_accuracy():
    """v(T, x) = h(x); and the dense output's time derivative (fourth-order differences) is the
    right-hand side, so the integration, not only the formula, is right."""
    p = LQProblem(**FINITE)
    sol = solve(p)
    xs = np.linspace(-2, 2, 5)
    assert np.allclose(sol.value(xs, p.horizon), -(0.5 * 0.5 * xs**2 - 0.3 * xs), atol=1e-14)
    h = 1e-3
    for t in (0.3, 1.0, 1.7):
        ys = [sol.dense(t + j * h) for j in (-2, -1, 1, 2)]
        fd = (ys[0] - 8 * ys[1] + 8 * ys[2] - ys[3]) / (12 * h)
        assert np.allclose(fd, _rhs(p)(t, sol.dense(t)), rtol=0, atol=1e-8)


def test_no_noise_matches_the_riccati_closed_form():
    """D = 0: dk2/dt = a k2^2 + b k2 + c with constant coefficients, solved by separation:
    (k2 - r1)/(k2 - r2) = (k2(T) - r1)/(k2(T) - r2) e^{a (r1 - r2)(t - T)}."""
    A, B, C, M, R, N, rho, G, T = 0.2, 0.8, 0.5, 1.5, 0.4, 0.7, 0.3, 0.6, 3.0
    p = LQProblem(
        A=A, B=B, C=C, D=0.0, M=M, R=R, N=N, P=0.1, Q=0.2, rho=rho, lam=0.3, horizon=T, G=G
    )
    a, b, c = -B * B / N, rho - 2 * A - C * C + 2 * B * R / N, M - R * R / N
    r1, r2 = np.roots([a, b, c])
    sol = solve(p)
    for t in np.linspace(0, T, 7):
        q = (-G - r1) / (-G - r2) * math.exp(a * (r1 - r2) * (t - T))
        exact = (r1 - q * r2) / (1 - q)
        assert float(sol.coefficients(t)[0][0, 0]) == pytest.approx(exact, rel=1e-10)


@pytest.mark.parametrize("i", range(4))
def test_long_horizon_recovers_the_discounted_closed_form(i):
    p = _scalar_problems(4, 151)[i].replace(horizon=None, G=None, H=None)
    disc = solve(p)
    rate = abs(disc.closed_loop_rate)
    T = 40.0 / min(rate, p.rho)
    sol = solve(p.replace(horizon=T, G=0.0, H=0.0))
    K2, k1, k0 = sol.coefficients(0.0)
    w0 = sol.classical.coefficients(0.0)[2]
    assert float(K2[0, 0]) == pytest.approx(disc.k2, rel=1e-8, abs=1e-10)
    assert float(k1[0]) == pytest.approx(disc.k1, rel=1e-8, abs=1e-10)
    assert k0 == pytest.approx(disc.k0, rel=1e-7, abs=1e-9)
    assert w0 == pytest.approx(disc.classical.k0, rel=1e-7, abs=1e-9)
    pol = sol.policy.at(0.0)
    assert float(pol.mean_gain[0, 0]) == pytest.approx(float(disc.policy.mean_gain[0, 0]), 1e-8)
    assert pol.cov(0.0) == pytest.approx(disc.policy.cov(0.0), rel=1e-8)


@pytest.mark.parametrize("p", [LQProblem(**FINITE)] + _scalar_problems(3, 152))
def test_exact_value_of_the_optimum_is_v0_and_perturbations_lower_it(p):
    sol = solve(p)
    xs = np.array([-1.5, 0.0, 0.7, 2.0])
    ev = evaluate_policy(p, sol.policy)
    assert np.allclose(ev.value(xs), sol.value(xs), rtol=1e-8, atol=1e-10)
    base = ev.value(xs)
    grid = sol.t
    K, k, S = (
        np.asarray(sol.policy.to_dict()[c]) for c in ("mean_gain", "mean_offset", "covariance")
    )
    for dK, dk, fS in PERTURBATIONS:
        pert = TimeVaryingPolicy(grid, K + dK, k + dk, S * fS)
        worse = evaluate_policy(p, pert).value(xs)
        assert np.all(worse < base - 1e-7)


def test_classical_problem_and_exploration_cost_over_the_horizon():
    """Theorem 7's analogue: the classical optimum has the mean of the exploratory one and the
    value w = v minus an entropy integral; Theorem 8's: w(0, x) - (v(0, x) minus the entropy
    part) = m lam (1 - e^{-rho T}) / (2 rho), by the moment ODEs of both optima."""
    for p in [LQProblem(**FINITE), *(_scalar_problems(2, 153))]:
        sol = solve(p)
        x = np.array([-1.0, 0.5, 1.5])
        cl = evaluate_policy(p, sol.classical.policy)
        assert cl.objective == "classical (entropy-free)"
        assert np.allclose(cl.value(x), sol.classical.value(x), rtol=1e-8, atol=1e-10)
        reward_only = evaluate_policy(p, sol.policy, include_entropy=False).value(x)
        weight = p.horizon if p.rho == 0 else -math.expm1(-p.rho * p.horizon) / p.rho
        assert np.allclose(cl.value(x) - reward_only, p.lam / 2 * weight, rtol=1e-7, atol=1e-10)
        assert sol.exploration_cost == pytest.approx(p.lam / 2 * weight, rel=1e-14)


def test_vanishing_exploration_over_the_horizon():
    """Theorem 9's analogue: v - w = lam/2 int_0^T e^{-rho s}(m ln(2 pi lam) - ln det N(s)) ds
    with N(s) free of lam, so (v - w)/lam is affine in ln lam with slope exactly
    (m/2) int_0^T e^{-rho s} ds: v -> w like lam |ln lam|, not like lam (slope 0). The variance
    is lam N(t)^{-1}, linear in lam."""
    p = LQProblem(**FINITE)
    lams = np.array([1e-2, 1e-3, 1e-4, 1e-5])
    x = np.linspace(-2, 2, 5)
    per_lam, variances = [], []
    for lam in lams:
        sol = solve(p.replace(lam=float(lam)))
        v = sol.value(x)
        gap = v - sol.classical.value(x)
        assert np.ptp(gap) < 1e-12 * max(1.0, np.max(np.abs(v)))  # the same at every state
        per_lam.append(gap[0] / lam)
        variances.append(sol.policy.at(0.0).cov(0.0) / lam)
    slope, _ = np.polyfit(np.log(lams), per_lam, 1)
    T, rho = p.horizon, p.rho
    weight = T if rho == 0 else -math.expm1(-rho * T) / rho  # int_0^T e^{-rho s} ds
    assert slope == pytest.approx(0.5 * weight, rel=1e-8)
    assert np.allclose(variances, variances[0], rtol=1e-9)


@pytest.mark.skipif(not HAVE_NUMBA, reason="the compiled kernels need the fast extra")
@pytest.mark.parametrize("mode", ["exploratory", "sampled"])
def test_monte_carlo_with_terminal_reward_matches_the_exact_discrete_expectation(mode):
    p = LQProblem(**FINITE)
    sol = solve(p)
    res = mc_value(p, sol.policy, 1.0, paths=100_000, dt=0.02, seed=7, mode=mode)
    assert res.truncation_error == 0.0 and res.duration == p.horizon
    assert abs(res.value - res.discrete_exact) < 4 * res.stderr
    assert res.exact == pytest.approx(sol.value(1.0), rel=1e-8)


def test_discrete_expectation_converges_at_order_one():
    from exploratory.evaluate import discrete_value

    p = LQProblem(**FINITE)
    sol = solve(p)
    exact = sol.value(1.0)
    dts = [0.04, 0.02, 0.01, 0.005]
    errs = [
        abs(discrete_value(p, sol.policy, 1.0, dt=dt, steps=round(2 / dt)) - exact) for dt in dts
    ]
    slope = np.polyfit(np.log(dts), np.log(errs), 1)[0]
    assert slope == pytest.approx(1.0, abs=0.1)


@pytest.mark.skipif(not HAVE_NUMBA, reason="the compiled kernels need the fast extra")
def test_numpy_and_compiled_backends_agree_for_a_time_dependent_policy():
    """The same estimate within the two runs' standard errors (different streams)."""
    p = LQProblem(**FINITE)
    pol = solve(p).policy
    a = mc_value(p, pol, 0.5, paths=20_000, dt=0.02, seed=1, backend="numba")
    b = mc_value(p, pol, 0.5, paths=20_000, dt=0.02, seed=2, backend="numpy")
    assert abs(a.value - b.value) < 4 * math.hypot(a.stderr, b.stderr)
    assert abs(b.value - b.discrete_exact) < 4 * b.stderr


def test_matrix_finite_horizon_residual_value_and_monte_carlo():
    p = LQProblem.random(3, 2, 2, seed=11).replace(
        rho=0.2, horizon=1.5, G=np.diag([0.5, 0.2, 0.1]), H=[0.1, -0.2, 0.3]
    )
    sol = solve(p)
    rng = np.random.default_rng(0)
    xs = rng.normal(size=(6, 3))
    for t in (0.0, 0.7, 1.5):
        assert np.max(np.abs(_hjb_residual(sol, t, xs))) < 1e-12
    ev = evaluate_policy(p, sol.policy)
    assert np.allclose(ev.value(xs), sol.value(xs), rtol=1e-8, atol=1e-10)
    assert sol.k2.shape == (101, 3, 3) and sol.k1.shape == (101, 3)
    if HAVE_NUMBA:
        res = mc_value(p, sol.policy, xs[0], paths=40_000, dt=0.015, seed=3)
        assert abs(res.value - res.discrete_exact) < 4 * res.stderr


def test_time_invariant_policy_on_a_finite_horizon():
    """A stationary policy is evaluated over [0, T]: with rho > 0 and T long its value tends to
    the discounted one, and the terminal reward enters at e^{-rho T}."""
    p = LQProblem(**{**FINITE, "rho": 1.0})
    pol = LinearGaussianPolicy(-0.8, 0.1, 0.2)
    disc = evaluate_policy(p.replace(horizon=None, G=None, H=None), pol)
    long = evaluate_policy(p.replace(horizon=25.0, G=0.0, H=0.0), pol)
    assert long.value(1.0) == pytest.approx(disc.value(1.0), rel=1e-9)
    assert long.value(1.0) == pytest.approx(disc.value(1.0, truncation=25.0), rel=1e-9)
    dirac = evaluate_policy(p, DiracPolicy(-0.8, 0.1))
    assert dirac.objective == "classical (entropy-free)"


def test_a_blow_up_is_refused_with_the_reason():
    """N_eff = N - k2 D^2 must stay > 0: a terminal reward G < 0 large enough breaks it."""
    p = LQProblem(**{**FINITE, "G": -5.0})
    with pytest.raises(NotSolvableError, match="positive definite"):
        solve_finite_horizon(p)


@pytest.mark.parametrize(
    "change, match",
    [
        (dict(horizon=0.0), "horizon"),
        (dict(horizon=-1.0), "horizon"),
        (dict(horizon=float("inf")), "horizon"),
        (dict(rho=-0.1), "rho"),
        (dict(G=[[1.0]]), "G"),
        (dict(objective="discounted"), "horizon"),
    ],
)
def test_bad_settings_are_refused(change, match):
    with pytest.raises(ParameterError, match=match):
        LQProblem(**{**FINITE, **change})


def test_terminal_reward_without_a_horizon_is_refused():
    spec = {k: v for k, v in FINITE.items() if k != "horizon"}
    with pytest.raises(ParameterError, match="G: is a terminal reward"):
        LQProblem(**{**spec, "rho": 1.0})


def test_monte_carlo_refuses_a_truncation_horizon_and_a_dt_that_does_not_divide_t():
    p = LQProblem(**FINITE)
    pol = solve(p).policy
    with pytest.raises(ParameterError, match="its own T"):
        mc_value(p, pol, 1.0, paths=100, dt=0.01, truncation=1.0)
    with pytest.raises(ParameterError, match="dt: must divide"):
        mc_value(p, pol, 1.0, paths=100, dt=0.03)


@pytest.mark.parametrize("include_entropy", [True, False])
def test_piecewise_linear_policy_value_equals_the_pointwise_moment_odes(include_entropy):
    """Between grid times the evaluator rebuilds the moment ODE from three points (quadratic in
    time) and log det Sigma from one eigen-decomposition; the same policy given as a callable
    interpolant is integrated with the moment system recomputed at every time."""
    p = LQProblem.random(3, 2, 2, seed=11).replace(
        rho=0.2, horizon=1.5, G=np.diag([0.5, 0.2, 0.1]), H=[0.1, -0.2, 0.3]
    )
    rng = np.random.default_rng(4)
    t = np.array([0.0, 0.2, 0.5, 0.6, 1.1, 1.5])
    K = rng.normal(scale=0.5, size=(t.size, 2, 3))
    k = rng.normal(scale=0.3, size=(t.size, 2))
    L = rng.normal(scale=0.6, size=(t.size, 2, 2))
    S = L @ L.transpose(0, 2, 1) + 0.05 * np.eye(2)
    linear = TimeVaryingPolicy(t, K, k, S)
    pointwise = TimeVaryingPolicy(t, K, k, S, interpolant=linear.parts)
    xs = rng.normal(size=(4, 3))
    a = evaluate_policy(p, linear, include_entropy=include_entropy).value(xs)
    b = evaluate_policy(p, pointwise, include_entropy=include_entropy).value(xs)
    assert np.allclose(a, b, rtol=1e-8, atol=1e-10)
