"""The finite-horizon q-learner's critic and improvement (``exploratory.learn.finite_q``),
against independent routes: the problem's own coefficients, and the exact value of the
policy improved by the moment ODEs."""

from __future__ import annotations

import numpy as np
import pytest

from exploratory import LQProblem
from exploratory.evaluate.finite_horizon import evaluate_finite_horizon
from exploratory.learn.env import LQVectorEnv
from exploratory.learn.episodes import Episodes, collect_episodes, policy_tables
from exploratory.learn.finite_q import (
    FiniteQConfig,
    _reward_fits,
    _reward_u_part,
    finite_horizon_q_learning,
    generator_maps,
    improvement,
)
from exploratory.learn.transitions import Transitions
from exploratory.model.policy import LinearGaussianPolicy, TimeVaryingPolicy
from exploratory.testing.family import finite_problem

#: The development problem of the settings' tests: every coefficient non-zero, rho = 0.
FINITE = dict(A=0.3, B=1.0, C=0.4, D=0.5, M=1.0, R=0.3, N=1.0, P=0.4, Q=0.2, rho=0.0, lam=0.2)
FINITE.update(horizon=2.0, G=0.5, H=-0.3)


def _episodes(p: LQProblem, steps: int, seed: int):
    """(env, the constant policy N(0, 1) as a time-varying one, its data)."""
    env = LQVectorEnv(10, p)
    T = env.episode
    pi = TimeVaryingPolicy(np.array([0.0, T]), np.zeros((2, 1, 1)), np.zeros((2, 1)),
                           np.ones((2, 1, 1)))  # fmt: skip
    store = Episodes(Transitions.empty(1, 1), [], [])
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(seed + 1)
    collect_episodes(env, obs, rng, policy_tables(pi, env, 1.0), steps, store)
    return env, pi, store


def test_the_rewards_are_read_off_exactly():
    """The running and terminal rewards are observed without noise: q's reward part
    (-N, -R', -Q) and h's coefficients (0, -H, -G) come out to round-off."""
    p = finite_problem(7)
    d = p.to_dict()
    _, _, store = _episodes(p, 3000, 0)
    r, h = _reward_fits(store, 1, 0.01)
    assert np.allclose(_reward_u_part(r, 1, 1), [-d["N"], -d["R"], -d["Q"]], atol=1e-9)
    assert np.allclose(h, [0.0, -d["H"], -d["G"]], atol=1e-9)


def _exact_step(p: LQProblem, t: float) -> tuple[float, float]:
    """The exact policy-improvement step from N(0, 1) at time t: the Gibbs policy of the true
    q, whose u-part is the Hamiltonian's, 1/2 (D^2 K2 - N) u^2 + ((B + C D) K2 - R) x u +
    (B k1 - Q) u, with (K2, k1) the value's coefficients at t. The value of the constant policy
    at t is its value over the horizon T - t from time 0, evaluated exactly (moment ODEs) at
    x = -1, 0, 1."""
    d = p.to_dict()
    T = d.pop("horizon")
    rest = LQProblem(**{**d, "horizon": T - t})
    pi = LinearGaussianPolicy(np.zeros((1, 1)), np.zeros(1), np.ones((1, 1)))
    ev = evaluate_finite_horizon(rest, pi)
    J = [float(np.ravel(ev.value(np.array([[x]])))[0]) for x in (-1.0, 0.0, 1.0)]
    K2, k1 = J[0] + J[2] - 2 * J[1], (J[2] - J[0]) / 2
    Cuu = d["D"] ** 2 * K2 - d["N"]
    return -((d["B"] + d["C"] * d["D"]) * K2 - d["R"]) / Cuu, -(d["B"] * k1 - d["Q"]) / Cuu


@pytest.mark.parametrize("q_form", ["fitted", "generator"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_improvement_is_the_exact_policy_improvement_step(seed, q_form):
    """From 20k steps of N(0, 1) on the development problem, the Gibbs policy of the fitted q
    has the exact improvement's offset within 0.05 at t = 0, T/4, T/2, 3T/4 (measured at the
    defaults, degree 9 and the value weights: at most 0.018 over these seeds and both forms;
    0.016 at degree 5 with the noise weights) and its gain within 10 % (measured: at most
    8.9 %; the gains are -3.2 to -1.4). With q's
    coefficients free polynomials in t and h(X_T) without its control variate (the learner
    before its redesign) the offset was off by 0.12 to 0.16 on the same data. The same for q's
    maps read off the dynamics' fit (the generator form)."""
    p = LQProblem(**FINITE)
    env, pi, store = _episodes(p, 20_000, seed)
    gibbs, kept = improvement(store, pi, env, FiniteQConfig().degree, q_form)
    assert kept == 0
    for t in (0.0, 0.5, 1.0, 1.5):
        K, k = _exact_step(p, t)
        Kl, kl, _ = gibbs.parts(t)
        assert abs(float(kl[0]) - k) < 0.05, (t, float(kl[0]), k)
        assert abs(float(Kl[0, 0]) - K) < 0.1 * abs(K), (t, float(Kl[0, 0]), K)


def test_the_generator_maps_are_the_hamiltonians():
    """Read off the dynamics' fit of 20k steps of N(0, 1), the generator form's maps are the
    Hamiltonian's coefficients of the development problem: C_uu = D^2 K2, C_ux = (B + C D) K2
    and c_u = B k1 (each per unit of K2 or k1), within 5 % on this seed (the drift's B, from
    20 000 steps, moves by up to 6 % from seed to seed; the noise's D^2 far less). A map
    without the noise's cross term C D is off by 17 %, one without B by 100 %."""
    from exploratory.learn.dynamics import fit_dynamics

    p = LQProblem(**FINITE)
    _, _, store = _episodes(p, 20_000, 0)
    maps = generator_maps(fit_dynamics(store.data, 0.01), 1, 1)
    B, C, D = (float(np.ravel(getattr(p, k))[0]) for k in "BCD")
    np.testing.assert_allclose(maps, [D * D, B + C * D, B], rtol=0.05)


def test_the_rounds_are_capped_by_the_episodes_the_budget_holds():
    """On a horizon of 2 (200 steps) with 10 copies, 6 000 steps hold 3 episodes per copy:
    3 rounds instead of the 9 asked, each updating, with an event that says so."""
    p = LQProblem(**FINITE)
    res = finite_horizon_q_learning(LQVectorEnv(10, p), FiniteQConfig(steps=6_000, seed=0))
    assert res.count("capped") == 1
    assert res.count("update") + res.count("refused") + res.count("no-gibbs") == 3
    assert res.env_steps == 6_000


def _projected_optimum(seed: int, degree: int) -> tuple[bool, float]:
    """The optimum's own q-coefficients C_uu(t) = D^2 K2(t) - N, C_ux(t) = (B + C D) K2(t) - R
    and c_u(t) = B k1(t) - Q (the Hamiltonian's u-part at the optimal value), each projected by
    least squares on Legendre polynomials of ``degree`` in t over the step times: whether the
    projected C_uu is negative at every step time, and if so the exact worst gap of the Gibbs
    policy they give (inf if not)."""
    from numpy.polynomial import legendre

    from exploratory.learn.scoring import score_policy, worst_gap
    from exploratory.lq import solve

    p = finite_problem(seed)
    d = p.to_dict()
    sol = solve(p)
    T = p.horizon
    t = np.arange(round(T / 0.01) + 1) * 0.01
    K2 = np.array([float(sol.coefficients(s)[0][0, 0]) for s in t])
    k1 = np.array([float(sol.coefficients(s)[1][0]) for s in t])
    V = legendre.legvander(2 * t / T - 1, degree)

    def proj(y: np.ndarray) -> np.ndarray:
        return V @ np.linalg.lstsq(V, y, rcond=None)[0]

    Cuu = proj(d["D"] ** 2 * K2 - d["N"])
    Cux = proj((d["B"] + d["C"] * d["D"]) * K2 - d["R"])
    cu = proj(d["B"] * k1 - d["Q"])
    if not np.all(Cuu < 0):
        return False, float("inf")
    pol = TimeVaryingPolicy(t, (-Cux / Cuu)[:, None, None], (-cu / Cuu)[:, None],
                            (-p.lam / Cuu)[:, None, None])  # fmt: skip
    return True, worst_gap(score_policy(p, pol))


@pytest.mark.parametrize("seed", [9500, 9501, 9506, 9508, 9509])
def test_degree_five_time_polynomials_represent_the_optimum_q(seed):
    """On development problems of the limit's splits (among them the stiffest, 9501, where
    C_uu runs from -203 to -4), the optimum's q-coefficients projected on polynomials of
    degree 5 in t (the default until the value weights) give a Gibbs policy within 1e-3 of the
    gap."""
    negative, gap = _projected_optimum(seed, 5)
    assert negative and gap < 1e-3


def test_degree_five_does_not_represent_a_value_whose_curvature_spans_four_decades():
    """Problem 9621 of the family (T = 2.62, K2(t) from -187 at t = 0 to -0.016 at T): on
    polynomials of degree 5 in t the optimum's C_uu is not negative at every step time, so q
    has no Gibbs policy at some; on degree 9, the degree of the value-weighted variant, the
    Gibbs policy is within 1e-6 of the gap (measured 5e-8)."""
    assert not _projected_optimum(9621, 5)[0]
    negative, gap = _projected_optimum(9621, 9)
    assert negative and gap < 1e-6


def test_value_weights_are_the_inverse_variance_of_the_residual_part():
    """The increment's residual part 1/2 e'K2 e - 1/2 tr(S K2) dt, e ~ N(0, S dt), has variance
    1/2 tr((S K2)^2) dt^2: the weights with J's Hessian are its inverse, checked by Monte Carlo
    (400 000 draws, within 2 %), and without it they are those with K2 = I."""
    from types import SimpleNamespace

    from exploratory.learn.finite_q import _noise_weights

    rng = np.random.default_rng(7)
    S = np.array([[0.5, 0.2], [0.2, 0.3]])
    K2 = np.array([[-3.0, 1.0], [1.0, -0.5]])
    dt = 0.01
    e = rng.multivariate_normal(np.zeros(2), S * dt, size=400_000)
    part = 0.5 * np.einsum("pi,ij,pj->p", e, K2, e) - 0.5 * np.trace(S @ K2) * dt
    fit = SimpleNamespace(noise=np.broadcast_to(S, (4, 2, 2)))
    w = _noise_weights(fit, dt, np.broadcast_to(K2, (4, 2, 2)))
    assert np.allclose(w, w[0])
    assert abs(1 / w[0] / np.var(part) - 1) < 0.02
    eye = _noise_weights(fit, dt, np.broadcast_to(np.eye(2), (4, 2, 2)))
    assert np.allclose(_noise_weights(fit, dt), eye)


def test_value_weights_keep_q_concave_on_a_value_spanning_four_decades():
    """Problem 9621, 50k steps, one run seed of the split on which the change was developed:
    with the noise weights (K2 left out), J's fitted Hessian changed sign and q had no Gibbs
    policy at any time in one round of nine at degree 5 (measured worst gap 180 %) and in five
    at degree 9 (9.2 %); with J's own Hessian in the weights and degree 9, q is concave at
    every time of every round and the worst gap is below 5 % (measured 1.1 %; the efficient
    plug-in's at the run's own noise is 0.03 %)."""
    from exploratory.learn.scoring import score_policy, worst_gap

    p = finite_problem(9621)
    cfg = FiniteQConfig(steps=50_000, seed=6012817772211748563, q_form="generator",
                        weights="value", degree=9)  # fmt: skip
    res = finite_horizon_q_learning(LQVectorEnv(10, p), cfg)
    assert res.count("no-gibbs") == 0
    assert worst_gap(score_policy(p, res.policy)) < 0.05


@pytest.mark.parametrize("seed", [5432022789369079976, 6963636962138936198])
def test_the_learner_reaches_a_tenth_of_a_percent_on_a_development_problem(seed):
    """Development problem 9502 of the limit's splits (T = 0.69), 50k steps, two of the
    development split's run seeds, the fitted form (the default until the value weights): the
    exact worst gap is below 0.1 % (measured: 8.6e-5 and
    4.0e-4). Without the terminal reward's control variate, the weights treat the last steps'
    noise of order sqrt(dt) as of order dt, and the gaps on these runs were 3.3e-3 and 1.4e-3."""
    from exploratory.learn.scoring import score_policy, worst_gap

    p = finite_problem(9502)
    cfg = FiniteQConfig(steps=50_000, seed=seed, q_form="fitted", weights="noise", degree=5)
    res = finite_horizon_q_learning(LQVectorEnv(10, p), cfg)
    assert worst_gap(score_policy(p, res.policy)) < 1e-3
