"""Mutants: each test that asserts a fact must fail when the fact is broken.

``python tests/mutants.py`` applies one deliberate fault at a time to the working tree, runs
the test that should catch it, restores the file, and prints whether the test failed (it
must: "caught"). Run it on a clean tree; every file is restored even if a run is stopped.
"""

from __future__ import annotations

import os
import pathlib
import subprocess
import sys

root = pathlib.Path(__file__).resolve().parents[1]
MUTS = [
    (
        "finite-horizon q: the value weights without J's Hessian",
        "src/exploratory/learn/finite_q.py",
        "        w = _noise_weights(fit, env.dt, sym_from(tri, n))\n",
        "        w = _noise_weights(fit, env.dt)\n",
        "tests/test_finite_q.py::test_value_weights_keep_q_concave_on_a_value_spanning_four_decades",
        {},
    ),
    (
        "noise fit: the calibration check against n",
        "src/exploratory/learn/dynamics.py",
        "    expected = n - level * float(np.mean(np.trace(Sinv, axis1=1, axis2=2)))\n",
        "    expected = n\n",
        "tests/test_learn_family.py::test_a_right_fit_of_a_rank_one_noise_in_two_states_is_calibrated",
        {},
    ),
    (
        "noise fit: the tensor kept at full rank",
        "src/exploratory/learn/dynamics.py",
        "            W, S_new = _lowest_rank(W, F1, e, dt, level, S_new)\n",
        "            pass\n",
        "tests/test_learn_family.py::test_the_noise_fit_has_the_rank_of_the_noise",
        {},
    ),
    (
        "finite-horizon q: the terminal reward without its control variate",
        "src/exploratory/learn/finite_q.py",
        "    rdt[last] += (fv[last] + lin[last] - value_features(data.xn[last])) @ h\n",
        "",
        "tests/test_finite_q.py::test_the_learner_reaches_a_tenth_of_a_percent_on_a_development_problem",
        {},
    ),
    (
        "finite HJB: implicit Euler at every step (BDF2 dropped)",
        "src/exploratory/hjb/finite.py",
        "(1.5, 2.0 * v[-1] - 0.5 * v[-2])",
        "(1.0, v[-1])",
        "tests/test_hjb_finite.py::test_the_finite_horizon_solver_is_second_order_in_time_on_lq",
        {},
    ),
    (
        "vanishing: drop m ln(2 pi lam) from the finite-horizon ODE",
        "src/exploratory/lq/finite_horizon.py",
        "entropy_scale = m * math.log(2 * math.pi * lam)",
        "entropy_scale = m * math.log(2 * math.pi)",
        "tests/test_horizon.py::test_vanishing_exploration_over_the_horizon",
        {},
    ),
    (
        "near-critical: no stabilising step",
        "src/exploratory/learn/q_learning.py",
        "stable = None if confident else _stabilise(fit, pol, env.rho)",
        "stable = None",
        "tests/test_learn_family.py::test_near_critical_start_is_stabilised_and_learns",
        {},
    ),
    (
        "CLI learn JSON: value of the optimum reported",
        "src/exploratory/tasks/learn.py",
        '"value": sc.value if ok else None,',
        '"value": sc.optimal if ok else None,',
        "tests/test_learn_settings.py::test_cli_learn_json_in_both_settings",
        {},
    ),
    (
        "demo: the rising range shifted by one grid point",
        "src/exploratory/report/demo.py",
        '"D_where_variance_rises": rising,',
        '"D_where_variance_rises": [d + 0.01 for d in rising],',
        "tests/test_demo.py::test_numbers_agree_with_independent_routes",
        {},
    ),
    (
        "claims: a quoted figure edited",
        "docs/results.md",
        "<!--c:carex19-error-->1.3e-06<!--/c-->",
        "<!--c:carex19-error-->1.2e-06<!--/c-->",
        "tests/test_claims.py",
        {},
    ),
    (
        "CAREX: the problem not balanced before the solve (case 19 refused)",
        "src/exploratory/lq/riccati.py",
        "    sc = balancing(A, C)\n",
        "    sc = np.ones(A.shape[0])\n",
        "tests/test_riccati_scale.py::test_carex_against_scipy",
        {},
    ),
    (
        "learners: BLAS threads not limited",
        "src/exploratory/learn/determinism.py",
        'with threadpool_limits(limits=1, user_api="blas"):',
        'with threadpool_limits(limits=None, user_api="blas"):',
        "tests/test_learn.py::test_a_learners_bits_do_not_depend_on_the_blas_threads",
        {},
    ),
    (
        "Richardson: the two-level estimate as the corrected value",
        "src/exploratory/simulate/montecarlo.py",
        "three_level = two_level - rem",
        "three_level = two_level",
        "tests/test_simulate.py::test_richardson_intervals_cover_v_at_their_level",
        {},
    ),
    (
        "grid score: the plain mean over the nodes (first order) for the trapezoidal rule",
        "src/exploratory/learn/grid_scoring.py",
        "    w[[0, -1]] = 0.5  # the trapezoidal rule\n",
        "",
        "tests/test_learn_expression.py::test_the_grid_score_is_the_exact_gap_on_an_lq_problem",
        {},
    ),
    (
        "function-approximation q-learner: the Gibbs step taken whole (no trust region)",
        "src/exploratory/learn/fa_q.py",
        "take = (kl <= cfg.max_kl) & ~done",
        "take = ~done",
        "tests/test_fa_q.py::test_the_improvement_stays_in_its_trust_region",
        {},
    ),
    (
        "function-approximation q-learner: the first policy beyond the data's range",
        "src/exploratory/learn/fa_q.py",
        "x = np.clip(np.atleast_1d(np.asarray(x, float)), lo, hi)",
        "x = np.atleast_1d(np.asarray(x, float))",
        "tests/test_fa_q.py::test_the_improvement_is_held_beyond_the_data",
        {},
    ),
    (
        "Jia and Zhou's ergodic q-learning: q without its consistency constant",
        "src/exploratory/learn/jz_q_ergodic.py",
        "q = -gamma * dev * dev / (2.0 * var) - 0.5 * gamma * math.log(2.0 * math.pi * var)",
        "q = -gamma * dev * dev / (2.0 * var)",
        "tests/test_jz_q_ergodic.py::test_the_q_function_is_consistent_with_its_gibbs_policy",
        {},
    ),
    (
        "function-approximation q-learner, ergodic: no average in place of J's constant",
        "src/exploratory/learn/fa_q.py",
        "        dJ[:, 0] = -dt\n",
        "",
        "tests/test_fa_q.py::test_the_ergodic_critic_recovers_the_average_and_the_relative_value",
        {},
    ),
    (
        "function-approximation q-learner, finite horizon: J not ended at T",
        "src/exploratory/learn/fa_features.py",
        "psi(xn, cfg)) * live[:, None]",
        "psi(xn, cfg))",
        "tests/test_learn_expression.py::test_cli_learns_a_finite_horizon_expression_problem",
        {},
    ),
    (
        "function-approximation q-learner, generator form: the noise's part of q's curvature",
        "src/exploratory/learn/fa_generator.py",
        "c = r2 + 0.5 * Jxx * a2",
        "c = r2",
        "tests/test_fa_q.py::test_the_generator_forms_improvement_of_the_optimum_is_the_optimum",
        {},
    ),
    (
        "function-approximation q-learner, generator form: the drift's part of q's slope",
        "src/exploratory/learn/fa_generator.py",
        "Jx * b1 + 0.5 * Jxx",
        "0.5 * Jxx",
        "tests/test_fa_q.py::test_the_generator_forms_improvement_of_the_optimum_is_the_optimum",
        {},
    ),
]


def main() -> int:
    missed = 0
    for name, path, old, new, test, env in MUTS:
        f = root / path
        text = f.read_text()
        assert text.count(old) == 1, (name, text.count(old))
        f.write_text(text.replace(old, new))
        try:
            r = subprocess.run(
                [sys.executable, "-m", "pytest", "-q", "-n", "0", "-x", test],
                cwd=root,
                capture_output=True,
                text=True,
                env={**os.environ, **env},
            )
            caught = r.returncode != 0
            missed += not caught
            print(f"{'caught' if caught else 'MISSED'}: {name} ({test})", flush=True)
        finally:
            f.write_text(text)
    return 1 if missed else 0


if __name__ == "__main__":
    sys.exit(main())
