"""q-learning with function approximation (``learn/fa_q.py``): its critic recovers the value of
a known policy on a nonlinear problem, its runs are reproducible, and it refuses what it does
not take."""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest

from exploratory.errors import ParameterError
from exploratory.hjb import solve_hjb, solve_hjb_ergodic
from exploratory.learn.collect import collect, start
from exploratory.learn.env import LQVectorEnv
from exploratory.learn.fa_features import phi as _phi
from exploratory.learn.fa_features import psi as _psi
from exploratory.learn.fa_q import FAQConfig, _fit, _improve, fa_q_learning, free_coef
from exploratory.learn.transitions import Transitions
from exploratory.model.expression_problem import ergodic_from_expressions, problem_from_expressions
from exploratory.testing.examples import REMARK1_CONFIG
from exploratory.testing.nonlinear_family import KINDS, nonlinear_problem

REMARK1 = REMARK1_CONFIG


def _transitions_of(sol, config: dict, steps: int = 50_000):
    """``steps`` transitions at dt = 0.02 of the HJB solution's Gibbs policy on the config's
    environment: (env, transitions, the policy as x -> (mean, variance))."""

    def mv(z):
        return np.interp(z, sol.x, sol.mean), np.interp(z, sol.x, sol.variance)

    env = LQVectorEnv(10, config, dt=0.02)
    ro, data = start(env, 3), Transitions.empty(1, 1)

    def draw(x, rng):
        m, v = mv(x[:, 0])
        return m[:, None] + np.sqrt(v)[:, None] * rng.standard_normal((x.shape[0], 1))

    collect(ro, draw, steps, data)
    return env, data, mv


@pytest.mark.parametrize("q_form", ["free", "generator"])
def test_the_critic_recovers_the_value_of_a_known_policy(q_form):
    """Transitions of the HJB optimum (50 000 steps at dt = 0.02) and that policy as the
    target: the fitted J = theta'psi is the HJB value on [-2, 2] within 5 % of its scale (the
    martingale condition's O(dt) bias and the features' error; a sign error in the increment
    or in the discount would be off by the value itself)."""
    model, _ = problem_from_expressions(REMARK1)
    sol = solve_hjb(model, domain=(-6, 6), points=1201)
    env, data, mv = _transitions_of(sol, REMARK1)
    cfg = FAQConfig(q_form=q_form)
    theta = _fit(data, mv, env.dt, env.rho, env.lam, cfg).theta
    x = np.linspace(-2, 2, 81)
    J = np.interp(x, sol.x, sol.value)
    assert np.max(np.abs(_psi(x, cfg) @ theta - J)) < 0.05 * np.max(np.abs(J))


@pytest.mark.parametrize("q_form", ["free", "generator"])
def test_the_ergodic_critic_recovers_the_average_and_the_relative_value(q_form):
    """The same on the ergodic problem of the same terms (no rho): from transitions of the
    ergodic HJB optimum, theta[0] is the long-run average beta* within 2 % of |beta*| (the
    increment's O(dt) bias at dt = 0.02; it takes the place of J's constant, whose increment
    is 0), and J - J(0) is the relative value v - v(0) on [-2, 2] within 5 % of its scale."""
    cfg_e = {k: v for k, v in REMARK1.items() if k != "rho"} | {"objective": "ergodic"}
    model, _ = ergodic_from_expressions(cfg_e)
    sol = solve_hjb_ergodic(model)
    env, data, mv = _transitions_of(sol, cfg_e)
    assert env.objective == "ergodic" and env.rho == 0.0
    cfg = FAQConfig(q_form=q_form)
    theta = _fit(data, mv, env.dt, 0.0, env.lam, cfg, True).theta
    assert abs(theta[0] - sol.average) < 0.02 * abs(sol.average)
    x = np.linspace(-2, 2, 81)
    v = np.interp(x, sol.x, sol.value)
    J = _psi(x, cfg)[:, 1:] @ theta[1:]
    J0 = _psi(np.zeros(1), cfg)[:, 1:] @ theta[1:]
    assert np.max(np.abs((J - J0) - (v - np.interp(0.0, sol.x, sol.value)))) < 0.05 * np.ptp(v)


def test_a_run_is_reproducible_and_refuses_more_states():
    cfg = FAQConfig(steps=2000, rounds=2, seed=4)
    a = fa_q_learning(LQVectorEnv(10, REMARK1, dt=0.05), cfg)
    b = fa_q_learning(LQVectorEnv(10, REMARK1, dt=0.05), cfg)
    assert np.array_equal(a.theta, b.theta) and a.env_steps == b.env_steps
    two = {**REMARK1, "states": 2, "drift": ["-x1 + u", "-x2"], "volatility": [["0.3"], ["0.3"]],
           "reward": "-(x1**2 + x2**2 + u**2)"}  # fmt: skip
    with pytest.raises(ParameterError, match="env"):
        fa_q_learning(LQVectorEnv(4, two, dt=0.05), cfg)


def test_the_nonlinear_family_is_fixed_by_its_seeds_and_in_remark_1s_class():
    assert [nonlinear_problem(i)["kind"] for i in range(6)] == list(KINDS) * 2
    assert nonlinear_problem(7) == nonlinear_problem(7) != nonlinear_problem(8)
    for i in range(3):
        cfg = nonlinear_problem(i)
        cfg.pop("kind")
        model, _ = problem_from_expressions(cfg)  # the declared structure is checked there
        sol = solve_hjb(model, domain=(-6, 6), points=301)
        assert sol.converged and np.all(sol.variance > 0) and np.all(np.isfinite(sol.value))
    with pytest.raises(ParameterError, match="seed"):
        nonlinear_problem(-1)


def test_the_improvement_stays_in_its_trust_region():
    """A fitted q whose c(x) is barely negative asks for a far step (the mean moved by
    -b / (2c)); the improvement takes at most max_kl of KL divergence at every state, where the
    Gibbs step alone takes hundreds."""
    cfg = FAQConfig()
    xs = np.linspace(-2, 2, 201)
    j = _phi(xs[:1], cfg).shape[1]
    beta = np.zeros(j)
    beta[0] = 1.0  # b(x) = 1
    gamma = np.zeros(j)
    gamma[0] = -0.01  # c(x) = -0.01: the Gibbs mean moves by 50, its variance is lam / 0.02

    def mv(x):
        return 0.0 * x, 0.5 + 0.0 * x

    new, kept = _improve(mv, free_coef(beta, gamma, cfg, None), 0.1, cfg, xs)
    m, v = new(xs)
    kl = 0.5 * (v / 0.5 + m**2 / 0.5 - 1 + np.log(0.5 / v))
    assert kept == 0.0 and np.all(kl <= cfg.max_kl + 1e-12) and np.all(m > 0.1)
    gibbs_kl = 0.5 * (5.0 / 0.5 + 50.0**2 / 0.5 - 1 + np.log(0.5 / 5.0))
    assert gibbs_kl > 100 * cfg.max_kl


def test_the_improvement_is_held_beyond_the_data():
    """Beyond the data's coverage quantiles the improved policy is its value at the range's
    end, not the first policy N(0, init_variance): there the data are too few to fit q, and
    the first policy's mean can be far from the optimum's (where the held-out family's
    state-volatility runs lost most of their value)."""
    cfg = FAQConfig()
    xs = np.concatenate([np.linspace(-1, 1, 990), np.linspace(2, 3, 10)])
    j = _phi(xs[:1], cfg).shape[1]
    beta, gamma = np.zeros(j), np.zeros(j)
    beta[1], gamma[0] = -1.0, -1.0  # b(x) = -x, c = -1: the Gibbs mean -x/2, variance lam/2

    def mv(x):
        return 0.0 * x, 1.0 + 0.0 * x

    new, _ = _improve(mv, free_coef(beta, gamma, cfg, None), 0.1, cfg, xs)
    hi = np.quantile(xs, 1 - cfg.coverage)
    m_end, v_end = new(np.array([hi]))
    m, v = new(np.array([2.5, 3.0, 10.0]))
    np.testing.assert_array_equal(m, m_end[0])
    np.testing.assert_array_equal(v, v_end[0])
    assert m_end[0] < -0.2 and v_end[0] < 1.0  # a step was taken at the end


#: A Remark-1 problem whose u-parts lie in the generator form's features (1, x, x^2):
#: r1 = -0.1 x, r2 = -(0.5 + 0.1 x^2), b1 = 1, sigma^2 = 0.04 x^2 + 0.12 x u + 0.09 u^2.
GENERATOR = {**REMARK1, "reward": "-(0.5 + 0.1*x**2)*u**2 - 0.1*x*u - (x**2/2 + 0.2*cos(x))"}


@cache
def _generator_fit():
    """The generator form's fit from 200 000 transitions of the HJB optimum, once for the
    tests that read it (one xdist group)."""
    model, _ = problem_from_expressions(GENERATOR)
    sol = solve_hjb(model, domain=(-6, 6), points=1201)
    env, data, mv = _transitions_of(sol, GENERATOR, 200_000)
    cfg = FAQConfig(q_form="generator")
    return sol, env, mv, cfg, _fit(data, mv, env.dt, env.rho, env.lam, cfg)


@pytest.mark.xdist_group("fa_q_generator")
def test_the_generator_form_reads_the_rewards_and_fits_the_dynamics():
    """The reward's u-part is read off the noise-free rewards to round-off; the drift's
    u-slope and the noise's u-parts are the problem's within what 50 000 transitions allow (a
    slice of the wrong coefficients, or the reward's r0 taken for r1, is off by O(1)); the
    data are 200 000 transitions of the HJB optimum at dt = 0.02."""
    *_, cfg, fit = _generator_fit()
    x = np.linspace(-1, 1, 21)
    r1, r2, b1, a1, a2 = fit.generator.at(x, cfg)
    np.testing.assert_allclose(r1, -0.1 * x, atol=1e-9)
    np.testing.assert_allclose(r2, -(0.5 + 0.1 * x**2), atol=1e-9)
    assert np.max(np.abs(b1 - 1.0)) < 0.1
    assert np.max(np.abs(a1 - 0.12 * x)) < 0.03 and np.max(np.abs(a2 - 0.09)) < 0.03
    assert fit.beta.size == 0 and fit.gamma.size == 0


@pytest.mark.xdist_group("fa_q_generator")
def test_the_generator_forms_improvement_of_the_optimum_is_the_optimum():
    """Policy improvement leaves the optimum where it is: from 200 000 transitions of the HJB
    optimum, the Gibbs policy of the generator form's q is the optimum's on [-1.5, 1.5] (the
    data's 3 % and 97 % quantiles), its variance within 2 % (the free form's is off by up to
    4 % from the same data) and its mean within 6 % of the mean's largest value: the error of
    the drift's u-slope fitted from the data, largest at the edge (without J_x b1 in the slope
    the mean is off by the mean itself)."""
    sol, env, mv, cfg, fit = _generator_fit()
    x = np.linspace(-1.5, 1.5, 31)
    m0, _ = mv(x)
    b, c = fit.coef(x, (), m0)
    mean, var = m0 - b / (2 * c), -env.lam / (2 * c)
    v_star, m_star = np.interp(x, sol.x, sol.variance), np.interp(x, sol.x, sol.mean)
    assert np.max(np.abs(var / v_star - 1)) < 0.02
    assert np.max(np.abs(mean - m_star)) < 0.06 * np.max(np.abs(m_star))
