"""The failure mechanisms the problem family exposed, one test each (train-split problems only).

Each of these failed before the learners were rebuilt: the episodes carried admissible policies
out of the observation box, the growth-rate estimate was off by many times its error (false
refusals), more data made runs worse, and a run could return its start policy untouched.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("gymnasium")

from exploratory import (  # noqa: E402
    LinearGaussianPolicy,
    LQProblem,
    NotAdmissibleError,
    ParameterError,
    evaluate_policy,
    solve,
)
from exploratory.learn import q_learning as ql  # noqa: E402
from exploratory.learn.collect import collect, explore, start  # noqa: E402
from exploratory.learn.critic import fit_critic  # noqa: E402
from exploratory.learn.dynamics import fit_dynamics  # noqa: E402
from exploratory.learn.env import LQVectorEnv  # noqa: E402
from exploratory.learn.q_learning import QLearningConfig, q_learning  # noqa: E402
from exploratory.learn.scoring import score_policy  # noqa: E402
from exploratory.learn.transitions import Transitions  # noqa: E402
from exploratory.testing.family import scalar_problem  # noqa: E402

ZERO = LinearGaussianPolicy(np.zeros((1, 1)), np.zeros(1), np.eye(1))


def _data(p: LQProblem, pol: LinearGaussianPolicy, steps: int, seed: int) -> Transitions:
    ro = start(LQVectorEnv(10, p, dt=0.01), seed)
    data = Transitions.empty(p.n, p.m)
    collect(ro, pol, steps, data)
    return data


def test_default_episodes_keep_an_admissible_growing_policy_in_the_box():
    """Problem 9: the optimum is admissible (growth rate 1.53 < rho = 2.66) but its second
    moments grow. Over 10-unit episodes they grow by e^15 and leave the +-100 box; over the
    default 1/rho they grow by at most e, and 20k steps never leave it."""
    p = scalar_problem(9)
    star = solve(p).policy
    g = evaluate_policy(p, star).growth_rate
    assert 1.0 < g < p.rho
    env = LQVectorEnv(10, p)
    assert env.horizon == pytest.approx(1 / p.rho)
    ro, data = start(env, 0), Transitions.empty(1, 1)
    assert collect(ro, star, 20_000, data).escaped == 0
    long = start(LQVectorEnv(10, p, horizon=10.0), 0)
    assert collect(long, star, 20_000, Transitions.empty(1, 1)).escaped > 0


@pytest.mark.parametrize("problem", [0, 1, 41])
def test_growth_estimate_is_within_its_standard_error(problem):
    """The growth rate of N(0, 1), estimated from 2000 steps, against the exact one over 10
    seeds: every error within 3.5 standard errors. These problems have multiplicative noise
    (|C| > 0.8) and a small |D|, where the noise vanishes along a line of (x, u); unweighted fits,
    or weights that let that line take over, were off by up to 25 standard errors."""
    p = scalar_problem(problem)
    g = evaluate_policy(p, ZERO).growth_rate
    z = []
    for seed in range(10):
        fit = fit_dynamics(_data(p, explore(ZERO, 1.0), 2000, seed), 0.01)
        z.append((fit.growth(ZERO) - g) / fit.growth_se(ZERO))
    assert np.max(np.abs(z)) < 3.5


def test_noise_model_is_positive_semidefinite():
    """The fitted sigma sigma'(x, u) is a PSD quadratic form, so that no transition gets a
    negative or vanishing variance (which had sent the weighted fits astray)."""
    fit = fit_dynamics(_data(scalar_problem(41), explore(ZERO, 1.0), 2000, 4), 0.01)
    M = fit.W.reshape(fit.W.shape[0] * fit.W.shape[1], -1)
    assert np.min(np.linalg.eigvalsh(M)) >= -1e-12
    assert np.all(fit.noise > 0)


@pytest.mark.parametrize("problem", [41, 51])
def test_admissible_near_critical_start_is_not_refused(problem):
    """Problems 41 and 51: the start policy is admissible but only just (2A + C^2 is within
    0.16 of rho). The learner must not refuse it, and what it returns is admissible and leaves
    a fraction of the gap its start N(0, 1) leaves."""
    p = scalar_problem(problem)
    assert evaluate_policy(p, ZERO).growth_rate < p.rho
    start = score_policy(p, ZERO).gap_left
    for seed in range(3):
        res = q_learning(LQVectorEnv(10, p, dt=0.01), QLearningConfig(steps=10_000, seed=seed))
        sc = score_policy(p, res.policy)
        assert sc.admissible and sc.gap_left < 0.25 * start, (seed, sc.gap_left, start)


@pytest.mark.parametrize("seed", [0, 2])
def test_more_data_is_not_worse(seed):
    """Problem 0, where 50k steps used to leave 92 % and 102 % of the gap after 0.1 % at 10k:
    50k steps now leave at most 0.2 %, and no more than 10k steps plus 0.1 point."""
    p = scalar_problem(0)
    gaps = [
        score_policy(p, q_learning(LQVectorEnv(10, p), QLearningConfig(steps=s, seed=seed)).policy)
        for s in (10_000, 50_000)
    ]
    assert gaps[1].gap_left < 2e-3 and gaps[1].gap_left < gaps[0].gap_left + 1e-3
    assert max(gaps[1].gap_at.values()) < 2e-3


def test_control_variate_critic_is_several_times_more_precise():
    """Problem 31, 20k steps from N(0, 1), 8 seeds: the improved gain from the control-variate
    critic is at least 3 times closer (RMSE) to the exact policy-improvement step than from the
    model-free Ito critic (docs/learning.md measures 2 to 10 times)."""
    p = scalar_problem(31)
    ev = evaluate_policy(p, ZERO)
    A, B, C, D, M, R, N, P, Q = (getattr(p, k).item() for k in "ABCDMRNPQ")
    exact = (ev.k2 * (B + C * D) - R) / (N - ev.k2 * D * D)  # the Gibbs gain of J^pi's q
    err = {"control-variate": [], "ito": []}
    for seed in range(8):
        data = _data(p, explore(ZERO, 1.0), 20_000, seed)
        fit = fit_dynamics(data, 0.01)
        for inc in err:
            K, _, _ = fit_critic(data, ZERO, p.lam, p.setting, 0.01, fit, inc).greedy(p.lam)
            err[inc].append(K.item() - exact)
    rmse = {k: float(np.sqrt(np.mean(np.square(v)))) for k, v in err.items()}
    assert rmse["ito"] > 3 * rmse["control-variate"]


def test_a_run_that_takes_no_step_raises(monkeypatch):
    """If every step is refused the learner ends where it started: it must say so (exit 2 from
    the command line), not return the start policy as if it had learned it."""
    monkeypatch.setattr(ql, "natural_step", lambda pol, *a, **k: (pol, 0.0, "trust region"))
    with pytest.raises(ParameterError, match="ended where it started.*trust region"):
        q_learning(LQVectorEnv(10, scalar_problem(6)), QLearningConfig(steps=5000))


class _StubFit:
    """A dynamics fit whose growth estimates are given per policy."""

    def __init__(self, rates: dict[int, float], se: float = 0.1):
        self.rates, self.se = rates, se
        self.residual = np.zeros((5000, 1))  # the transitions the estimates came from

    def growth(self, pol):
        return self.rates[id(pol)]

    def growth_se(self, pol):
        return self.se


def _policies(k: int) -> list[LinearGaussianPolicy]:
    return [
        LinearGaussianPolicy(np.full((1, 1), float(i)), np.zeros(1), np.eye(1)) for i in range(k)
    ]


def test_retreat_goes_only_to_a_policy_estimated_admissible():
    a, b, c = _policies(3)
    events: list = []
    fit = _StubFit({id(a): 0.5, id(b): 2.0, id(c): 3.0})
    assert ql._safeguard(fit, c, [a, b, c], 1.0, 100, events) is a
    assert events[-1].kind == "retreat"
    fit = _StubFit({id(a): 1.5, id(b): 2.0, id(c): 3.0})  # nothing estimated admissible
    assert ql._safeguard(fit, c, [a, b, c], 1.0, 100, events) is c
    assert len(events) == 1


def test_returned_policy_admissibility_uncertain_or_refused():
    from exploratory.learn.result import LearnResult

    first, pol = _policies(2)
    res = LearnResult(pol, 1000, (), "q-learning")
    out = ql._returned(pol, first, _StubFit({id(pol): 1.1}), 1.0, res)  # within 2 s.e.
    assert out.history[-1].kind == "uncertain" and out.policy is pol
    with pytest.raises(NotAdmissibleError, match=r"1\.5 \+- 0\.1.*more than two standard errors"):
        ql._returned(pol, first, _StubFit({id(pol): 1.5}), 1.0, res)


def test_inadmissible_start_is_refused_with_the_fix_and_an_initial_policy_learns():
    """A = 5: the start N(0, 1) has a value of -inf (2A + C^2 > rho). The learner refuses it,
    naming --initial-policy; from a stabilising initial policy it learns the optimum, leaving
    under 2 % of the initial policy's gap at 20k steps. The optimal gain is -8.5, so the
    actions must be allowed beyond the default bound of 20 (action_scale)."""
    p = LQProblem(A=5.0, B=1.0, C=0.2, D=0.3, M=1.0, R=0.1, N=1.0, P=0.2, Q=-0.1, rho=1.0, lam=0.1)
    with pytest.raises(NotAdmissibleError, match="initial_policy.*--initial-policy"):
        q_learning(LQVectorEnv(10, p), QLearningConfig(steps=10_000))
    init = LinearGaussianPolicy(np.full((1, 1), -8.0), np.zeros(1), np.eye(1))
    assert evaluate_policy(p, init).admissible
    for seed in range(3):
        env = LQVectorEnv(10, p, action_scale=200.0)
        res = q_learning(env, QLearningConfig(seed=seed), initial_policy=init)
        assert score_policy(p, res.policy, reference=init).gap_left < 0.02


def test_history_records_every_update_and_is_json():
    res = q_learning(LQVectorEnv(10, scalar_problem(6)), QLearningConfig(steps=10_000, seed=0))
    kinds = [e.kind for e in res.history]
    assert kinds.count("update") >= 1 and res.count("update") == kinds.count("update")
    steps = [e.env_steps for e in res.history]
    assert steps == sorted(steps) and steps[-1] <= res.env_steps
    json.dumps([e.to_dict() for e in res.history])


def test_near_critical_start_is_stabilised_and_learns():
    """The start N(0, 1) is admissible by only 0.03 (2A + C^2 = rho - 0.03), and the optimum is
    far from it (gain 2.19). Near the boundary the critic's value, of order 1/(rho - rate), has
    the wrong sign as often as not, and its steps are refused: without the stabilising step one
    seed in six ended where it started. With it, every seed reaches a gap below 1 % in 10k
    steps, and the history says where it stabilised."""
    A, C = 0.3, -1.3
    p = LQProblem(
        A=A, B=-0.8, C=C, D=-0.07, M=1.5, R=0.2, N=0.3, P=-0.1, Q=-0.8,
        rho=2 * A + C * C + 0.03, lam=0.02,
    )  # fmt: skip
    kinds = []
    for seed in range(6):
        res = q_learning(LQVectorEnv(10, p), QLearningConfig(steps=10_000, seed=seed))
        assert score_policy(p, res.policy).gap_left < 0.01
        kinds += [e.kind for e in res.history]
    assert "stabilise" in kinds


def test_stabilising_step_brings_the_estimated_rate_below_rho():
    """_stabilise moves the gain down the gradient of the estimated growth rate until the rate
    is below rho by two standard errors, and does not touch the offset or the covariance."""

    class Fit:
        def growth(self, pol):  # a quadratic rate in the gain, minimal at K = -2
            return 3.0 + 0.5 * (pol.mean_gain.item() + 2.0) ** 2 - 2.0

        def growth_se(self, pol):
            return 0.1

    pol = LinearGaussianPolicy(np.zeros((1, 1)), np.full(1, 0.3), np.full((1, 1), 0.2))
    fit = Fit()
    assert fit.growth(pol) + 2 * 0.1 >= 2.5  # rate 3.0 against rho = 2.5: not admissible
    new = ql._stabilise(fit, pol, 2.5)
    assert fit.growth(new) + 2 * 0.1 < 2.5
    assert new.mean_offset.item() == 0.3 and new.covariance.item() == 0.2
    assert ql._stabilise(fit, pol, 0.5) is None  # the minimum 1.0 + 0.2 is above rho = 0.5


def test_runaway_reweighting_of_the_noise_fit_is_discarded():
    """With D = -0.004 the noise nearly vanishes along a line of (x, u), and the reweighted noise
    fit of 10k steps ran away to a noise 70 times too large (growth rate 100 against the true
    -0.43). A reweighting step whose noise no longer matches the residuals is now discarded:
    the noise coefficient C^2 is within 10 % and the rate within 3.5 standard errors."""
    p = LQProblem(
        A=-0.934, B=-0.306, C=-1.198, D=-0.004, M=1.288, R=-0.949, N=2.941, P=-0.48, Q=0.648,
        rho=0.257, lam=0.037,
    )  # fmt: skip
    fit = fit_dynamics(_data(p, explore(ZERO, 1.0), 10_000, 202), 0.01)
    assert abs(fit.Q[0, 0, 0, 0] / 1.198**2 - 1) < 0.1
    g = evaluate_policy(p, ZERO).growth_rate
    assert abs(fit.growth(ZERO) - g) < 3.5 * fit.growth_se(ZERO)


def test_no_behaviour_identifies_the_drift_along_the_noise_better_than_one_over_T():
    """Moving (A, B) by a (C, D) changes the drift by a sigma(x, u), so each transition's
    log-likelihood changes by a (dx - b dt) / sigma - a^2 dt / 2: the Fisher information about a
    is T = N dt whatever the behaviour (docs/learning.md, "The information bound"). The maximum
    likelihood estimate of (A, B) from the true noise, over independent seeds, has T Var(a_hat)
    at 1 under two behaviours, the optimum's mean and a gain that cancels the closed loop's
    state noise (C + D theta = 0), although the second tells the other direction of (A, B)
    several times better. Train-split problem 5; four standard errors of a sample variance."""
    p = scalar_problem(5)
    A, B, C, D = (float(np.ravel(getattr(p, k))[0]) for k in "ABCD")
    steps, dt, seeds = 1000, 0.01, 200
    T = steps * dt
    spread = {}
    for name, gain in (("optimum", float(solve(p).policy.mean_gain.item())), ("quiet", -C / D)):
        est = []
        for seed in range(seeds):
            data = _data(p, LinearGaussianPolicy(gain, 0.0, 1.0), steps, seed)
            x, u = data.x[:, 0], data.u[:, 0]
            s = C * x + D * u  # the true noise: the generalised least squares is the MLE
            F = np.stack([x, u], axis=1) / s[:, None]
            (a_hat, b_hat), *_ = np.linalg.lstsq(F, (data.xn[:, 0] - x) / (s * dt), rcond=None)
            dA, dB = a_hat - A, b_hat - B
            est.append(((dA * C + dB * D) / (C * C + D * D), (dB * C - dA * D) / (C * C + D * D)))
        spread[name] = T * np.var(np.array(est), axis=0, ddof=1)
    tol = 4 * np.sqrt(2 / (seeds - 1))
    for name in spread:
        assert abs(spread[name][0] - 1) < tol, (name, spread[name])
    assert spread["quiet"][1] < spread["optimum"][1] / 3, spread


def _euler_transitions(p, k: int, dt: float, seed: int):
    """k Euler transitions of p from states and actions drawn at random (not a policy's)."""
    from exploratory.learn.transitions import Transitions

    rng = np.random.default_rng(seed)
    x = 1.5 * rng.standard_normal((k, p.n))
    u = rng.standard_normal((k, p.m))
    z = rng.standard_normal((k, p.C.shape[0]))
    sig = np.einsum("jab,kb->kaj", p.C, x) + np.einsum("jab,kb->kaj", p.D, u)
    xn = x + (x @ p.A.T + u @ p.B.T) * dt + np.einsum("kaj,kj->ka", sig, z) * np.sqrt(dt)
    return Transitions(x, u, np.zeros(k), xn)


def test_the_noise_fit_keeps_its_forms_with_fewer_brownian_motions_than_states():
    """Three states, two Brownian motions: the true noise tensor sum_j G_j (x) G_j is not
    symmetric in its two (x, u)-indices, so the symmetric tensor of the fitted forms is
    indefinite, and raising its eigenvalues to 0 moved the forms S_ab(z) by 17 % of the
    largest coefficient (a held-out shortfall of both matrix learners, docs/learning.md). The
    fitted forms are within 3 % of the truth, and the tensor is positive semi-definite."""
    from exploratory.learn.dynamics import fit_dynamics
    from exploratory.testing.family import matrix_problem

    p = matrix_problem(9503)
    assert (p.n, p.C.shape[0]) == (3, 2)
    fit = fit_dynamics(_euler_transitions(p, 50_000, 0.01, 1), 0.01)
    G = np.concatenate([p.C, p.D], axis=2)
    true = np.einsum("jai,jbl->aibl", G, G)
    Q = fit.Q.transpose(0, 2, 1, 3)  # (a, i, b, l)
    forms = lambda W: 0.5 * (W + W.transpose(0, 3, 2, 1))  # noqa: E731
    assert np.max(np.abs(forms(Q) - forms(true))) < 0.03 * np.max(np.abs(true))
    k = p.n * (p.n + p.m + 1)
    assert np.min(np.linalg.eigvalsh(fit.W.reshape(k, k))) > -1e-10


def test_a_right_fit_of_a_rank_one_noise_in_two_states_is_calibrated():
    """Two states, one Brownian motion (development problem 9504 of the limit's splits, 50k
    steps at the optimum's mean with exploration variance 1, one development run seed). The
    residuals' e'S^{-1}e/dt has mean tr(S^{-1}(S - floor I)), near the noise's rank 1, not
    n = 2; against n, a right fit scored 0.499 against the threshold 0.5, the reweighting was
    stopped after its first pass, and the drift's error was 16 times that of the generalised
    least squares with the true noise (0.071 against 0.0044). It is now within 20 % of it."""
    from exploratory.testing.family import matrix_problem

    p = matrix_problem(9504)
    assert (p.n, p.C.shape[0]) == (2, 1)
    data = _data(p, explore(solve(p).policy, 1.0), 50_000, 6669070552978787213)
    fit = fit_dynamics(data, 0.01)
    err = np.linalg.norm(np.concatenate([fit.A - p.A, fit.B - p.B], axis=1))
    assert err < 1.2 * _true_noise_drift_error(p, data, 0.01)


def _true_noise_drift_error(p, data, dt: float) -> float:
    """The error of (A, B) fitted by the limit benchmark's reference, "plug-in, true-noise
    weights": generalised least squares of dX/dt on (1, x, u) weighted by the true noise,
    floored as the learners' fit is (a rank-one noise is singular)."""
    import pathlib
    import sys

    sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "benchmarks"))
    from learning_limit import _true_weights_drift

    A, B = _true_weights_drift(p, data, dt)
    return float(np.linalg.norm(np.concatenate([A - p.A, B - p.B], axis=1)))


@pytest.mark.parametrize("seed", [9503, 9808])
def test_the_noise_fit_has_the_rank_of_the_noise(seed):
    """A noise sum_j (G_j w)(G_j w)' with d Brownian motions is a tensor of rank d (as an
    n(1 + n + m) square); the fit of 50k transitions has that rank (three states, d = 2 and
    d = 1), and its drift is as precise as the generalised least squares with the true noise
    (within 20 %). Before, the fitted tensor had full rank (7 and 6 eigenvalues above 1e-9 of
    the largest on these runs): on the rank-one problem (9808 of the split limit-matrix-3) its
    estimation noise sat in the noise's two null directions far above the floor, and the
    drift's error on this run was 49 times the reference's (0.047 against 0.00094)."""
    from exploratory.testing.family import matrix_problem

    p = matrix_problem(seed)
    d = p.C.shape[0]
    assert (p.n, d) in ((3, 2), (3, 1))
    data = _data(p, explore(solve(p).policy, 1.0), 50_000, 4242)
    fit = fit_dynamics(data, 0.01)
    k = fit.W.shape[0] * fit.W.shape[1]
    vals = np.linalg.eigvalsh(fit.W.reshape(k, k))
    assert np.sum(vals > 1e-9 * vals[-1]) == d
    err = np.linalg.norm(np.concatenate([fit.A - p.A, fit.B - p.B], axis=1))
    assert err < 1.2 * _true_noise_drift_error(p, data, 0.01)
