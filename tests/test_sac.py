"""The SAC adapter (extra ``sac``; skipped without torch; CI installs it).

A short real SB3 run through the learn task, and :func:`sac_policy_gap` driven by a stand-in
actor of SB3's interface whose policy is known in closed form."""

from __future__ import annotations

from importlib.util import find_spec
from types import SimpleNamespace

import numpy as np
import pytest

from exploratory import LinearGaussianPolicy
from exploratory.evaluate import discrete_value
from exploratory.learn.scoring import gap_ends, score_policy
from exploratory.testing.examples import learning_problems

# torch is imported by the tests that run, not at collection (every pytest-xdist worker
# collects every module, and importing torch costs seconds)
pytestmark = pytest.mark.skipif(
    find_spec("torch") is None or find_spec("gymnasium") is None,
    reason="the sac extra (torch) and the learn extra (gymnasium) are needed",
)


class _LinearActor:
    """SB3's actor interface for u = s tanh(g), g ~ N((K x + k)/s, phi/s^2). With s large,
    tanh is linear to 1e-6 on the states visited, so u ~ N(K x + k, phi)."""

    def __init__(self, K: float, k: float, phi: float, s: float):
        self.K, self.k, self.phi, self.s = K, k, phi, s

    def get_action_dist_params(self, obs):
        import torch

        mu = (self.K * obs + self.k) / self.s
        return mu, torch.full_like(mu, float(np.log(np.sqrt(self.phi) / self.s))), {}

    def action_log_prob(self, obs):
        import torch

        mu, log_std, _ = self.get_action_dist_params(obs)
        return torch.tanh(mu + log_std.exp() * torch.randn_like(mu)), None


def test_network_gap_is_the_exact_gap_of_the_policy_it_plays():
    """The control variate is the fit, which is sampled and so slightly off; the Monte Carlo
    difference must correct it to the exact gap of the policy actually played (moment
    equations), within 4 standard errors: the two O(dt) biases cancel to O(dt |fit - played|)."""
    p = learning_problems()["ANCHORS"]
    K, k, phi, s = -0.6, 0.15, 0.05, 1e3
    model = SimpleNamespace(policy=SimpleNamespace(actor=_LinearActor(K, k, phi, s)))
    from exploratory.learn.sac import sac_policy_gap

    g = sac_policy_gap(model, p, action_scale=s, paths=2000, dt=0.01, horizon=12.0, seed=3)
    exact = score_policy(p, LinearGaussianPolicy(K, k, phi)).gap_left
    assert abs(g.gap_left - exact) < 4 * g.se
    assert g.se < 0.01 * exact  # the control variate removes almost all the noise


def test_plain_monte_carlo_of_the_fit_matches_the_exact_chain():
    """The simulator check on every call: the plain Monte Carlo of the fit equals the exact
    expectation of the same Euler estimator (``discrete_value``, mode "sampled") averaged over
    X0 ~ U(-2, 2) (3-point Gauss-Legendre, exact for a quadratic), within 4 standard errors."""
    p = learning_problems()["ANCHORS"]
    K, k, phi, s = -0.6, 0.15, 0.05, 1e3
    model = SimpleNamespace(policy=SimpleNamespace(actor=_LinearActor(K, k, phi, s)))
    dt, T = 0.01, 12.0
    from exploratory.learn.sac import sac_policy_gap

    g = sac_policy_gap(model, p, action_scale=s, paths=2000, dt=dt, horizon=T, seed=5)
    from exploratory.learn.env import LQEnv
    from exploratory.learn.sac import linear_gaussian_fit

    fit = linear_gaussian_fit(model, LQEnv(p, dt=0.01, action_scale=s))  # the same fit (seeded)
    nodes, weights = np.polynomial.legendre.leggauss(3)
    chain = (
        np.sum(
            weights * discrete_value(p, fit, 2 * nodes, dt=dt, steps=int(T / dt), mode="sampled")
        )
        / 2
    )
    ends = gap_ends(p)
    exact_fit = ends.optimal - g.gap_left_of_fit * (ends.optimal - ends.trivial)
    bias = (chain - exact_fit) / (ends.optimal - ends.trivial)
    assert abs(g.fit_mc_error - bias) < 4 * g.fit_mc_se


def test_a_short_sac_run_through_the_learn_task_is_scored_exactly(tmp_path, capsys):
    """SB3 SAC for 150 steps on ANCHORS (the matched objective: gamma = e^{-rho dt}, a fixed
    entropy weight lam dt), through ``exploratory learn --algorithm sac``: the JSON's gap is
    the exact gap of the linear-Gaussian fit it prints (the network's own score, by Monte
    Carlo, is the test above's; skipped here with --network-paths 0)."""
    pytest.importorskip("stable_baselines3")
    import json

    from exploratory.cli import main
    from exploratory.testing.examples import ANCHORS

    cfg = tmp_path / "p.json"
    cfg.write_text(json.dumps(ANCHORS))
    argv = ["learn", "--config", str(cfg), "--algorithm", "sac", "--steps", "150"]
    assert main([*argv, "--dt", "0.05", "--network-paths", "0", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    fit = LinearGaussianPolicy.from_dict(out)
    p = learning_problems()["ANCHORS"]
    assert out["algorithm"] == "sac" and out["env_steps"] == 150
    assert out["gap_left"] == pytest.approx(score_policy(p, fit).gap_left, rel=1e-12)
    assert "network_gap_left" not in out
