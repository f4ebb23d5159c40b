"""The stochastic Riccati solver at scale: CAREX (SciPy's copy of the benchmark collection of
Benner, Laub and Mehrmann) against SciPy's own CARE, residuals at n = 50 with noise, and a
small Kronecker reference kept here as the independent check of the O(n^3) solves."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla

from exploratory import NotSolvableError
from exploratory.lq.riccati import (
    balancing,
    generalised_lyapunov,
    ms_growth_rate,
    solve_stochastic_are,
)

RHO = 1e-10  # the discounted problem tends to the undiscounted CARE as rho -> 0


def _carex_cases() -> list:
    """``TestSolveContinuousAre.cases`` of the installed SciPy's ``test_solvers.py``, read from
    its source (importing it under our pytest would load SciPy's conftest)."""
    import ast
    import importlib.util
    import pathlib

    spec = importlib.util.find_spec("scipy.linalg")
    path = pathlib.Path(spec.origin).parent / "tests" / "test_solvers.py"
    if not path.exists():
        pytest.skip("this SciPy ships without its tests")
    tree = ast.parse(path.read_text())
    cls = next(n for n in tree.body if getattr(n, "name", "") == "TestSolveContinuousAre")

    def load(name):
        with np.load(path.parent / "data" / name) as f:
            return dict(f.items())

    ns = {"np": np, "block_diag": sla.block_diag, "_load_data": load}
    for node in cls.body:
        if isinstance(node, ast.Assign) and isinstance(node.targets[0], ast.Name):
            code = compile(ast.Expression(node.value), str(path), "eval")
            ns[node.targets[0].id] = eval(code, ns)  # noqa: S307 (SciPy's own test data)
            if node.targets[0].id == "cases":
                return ns["cases"]
    raise AssertionError("no cases in SciPy's test_solvers.py")


def _real_cases():
    out = []
    for i, (a, b, q, r, known) in enumerate(_carex_cases()):
        arrs = [np.atleast_2d(np.asarray(v)) for v in (a, b, q, r)]
        if any(np.iscomplexobj(v) for v in arrs):
            continue
        a, b, q, r = (v.astype(float) for v in arrs)
        b = b if b.shape[0] == a.shape[0] else b.T
        out.append((i, a, b, q, r, known))
    return out


def _noise_free(a, b):
    n, m = b.shape
    return np.zeros((1, n, n)), np.zeros((1, n, m)), np.zeros((n, m))


def _scipy(a, b, q, r):
    """SciPy's stabilising solution, and the margin of its closed loop (None if SciPy fails,
    with its balancing and without: with two BLAS threads the QZ reordering of case 19's
    balanced pencil can fail)."""
    for balanced in (True, False):
        try:
            X = sla.solve_continuous_are(a, b, q, r, balanced=balanced)
            break
        except (np.linalg.LinAlgError, ValueError):
            continue
    else:
        return None, None
    K = -np.linalg.solve(r, b.T @ X)
    return X, float(np.max(np.linalg.eigvals(a + b @ K).real))


@pytest.mark.parametrize("case", _real_cases(), ids=lambda c: f"carex-case-{c[0]}")
def test_carex_against_scipy(case):
    """Every real case whose stabilising solution has a closed-loop margin (spectral abscissa
    below -1e-10; case 10 has -3.8e-8) is matched to SciPy's to 1e-6 relative. The cases that
    SciPy's own test flags "Bad Residual Accuracy" (6, 11, 16, 18, 19) are checked instead by
    their CARE residual, formed here from the equation (not the solver's own measure), in the
    coordinates that balance A (of case 19, |A| ~ 6e11: in the given ones the residual of any
    K2 is round-off in A'K2), below 1e-8 relative, with a stable closed loop; the benchmark
    (benchmarks/riccati_scale.py) compares those residuals with SciPy's. Case 13, at the
    stability boundary (-5e-13: no strictly stabilising solution to the precision of the
    data), is skipped, and says so. No case is refused (the benchmark runs them at the
    machine's BLAS threads, the suite at one per worker)."""
    _check_carex(case)


def _care_residual(K2, a, b, q, r) -> float:
    """|A_rho'X + XA_rho - XBN^-1B'X + M| / the largest term, X = -K2, A_rho = A - rho/2, in the
    coordinates x = diag(s) y that balance a: the noise-free CARE written out here."""
    s = balancing(a, np.zeros((1, *a.shape)))
    T, Ti = np.diag(s), np.diag(1 / s)
    X, A, B, M = -(T @ K2 @ T), Ti @ a @ T - RHO / 2 * np.eye(len(a)), Ti @ b, T @ q @ T
    lin, quad = A.T @ X + X @ A, (X @ B) @ np.linalg.solve(r, B.T @ X)
    scale = max(np.max(np.abs(lin)), np.max(np.abs(quad)), np.max(np.abs(M)))
    return float(np.max(np.abs(lin - quad + M)) / scale)


def _check_carex(case) -> None:
    i, a, b, q, r, flagged = case
    C, D, R = _noise_free(a, b)
    if flagged:  # SciPy's own test: "Bad Residual Accuracy"
        sol = solve_stochastic_are(a, b, C, D, q, R, r, RHO)  # a refusal is a failure
        K = np.linalg.solve(r, b.T @ sol.K2)  # the CARE's gain -N^-1 B'X, formed here
        assert _care_residual(sol.K2, a, b, q, r) < 1e-8
        assert np.max(np.linalg.eigvals(a + b @ K).real) < 0
        return
    X, abscissa = _scipy(a, b, q, r)
    if X is None:
        pytest.skip(f"case {i}: SciPy finds no solution")
    if abscissa > -1e-10:
        pytest.skip(f"case {i}: SciPy's closed loop is at the boundary ({abscissa:.1e})")
    sol = solve_stochastic_are(a, b, C, D, q, R, r, RHO)  # a refusal is a failure
    assert np.max(np.abs(-sol.K2 - X)) <= 1e-6 * max(1.0, np.max(np.abs(X)))


def test_ill_conditioned_N_at_tiny_rho_is_solved():
    """A stable A, N of condition number 4e6, closed-loop eigenvalues -100 and -0.7: it was
    refused at rho = 1e-10 (a stopping rule that did not scale) and solved at 1e-9."""
    cases = {c[0]: c[1:5] for c in _real_cases()}
    a, b, q, r = cases[7]
    assert np.linalg.cond(r) > 1e6
    X, _ = _scipy(a, b, q, r)
    C, D, R = _noise_free(a, b)
    for rho in (1e-10, 1e-9):
        sol = solve_stochastic_are(a, b, C, D, q, R, r, rho)
        assert np.max(np.abs(-sol.K2 - X)) <= 1e-6 * np.max(np.abs(X))


def _random(n, m, d, seed):
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(n, n)) / np.sqrt(n)
    A -= (np.max(np.linalg.eigvals(A).real) - 0.5) * np.eye(n)  # open loop unstable
    B = rng.normal(size=(n, m)) / np.sqrt(n)
    C = rng.normal(size=(d, n, n)) * 0.5 / np.sqrt(n * d)
    D = rng.normal(size=(d, n, m)) * 0.5 / np.sqrt(n * d)
    G = rng.normal(size=(n, n))
    H = rng.normal(size=(m, m))
    M, N = G @ G.T / n + 0.1 * np.eye(n), H @ H.T / m + 0.5 * np.eye(m)
    R = rng.normal(size=(n, m)) * 0.05 / np.sqrt(n)
    return A, B, C, D, M, R, N, 1.0


def test_residual_of_the_stochastic_equation_at_n_50():
    A, B, C, D, M, R, N, rho = _random(50, 5, 3, 0)
    sol = solve_stochastic_are(A, B, C, D, M, R, N, rho)
    # the residual recomputed here from its definition, not the solver's own report
    S = B.T @ sol.K2 + sum(Dj.T @ sol.K2 @ Cj for Cj, Dj in zip(C, D)) - R.T
    Ne = N - sum(Dj.T @ sol.K2 @ Dj for Dj in D)
    rhs = A.T @ sol.K2 + sol.K2 @ A + sum(Cj.T @ sol.K2 @ Cj for Cj in C) - M
    res = rho * sol.K2 - rhs - S.T @ np.linalg.solve(Ne, S)
    assert np.max(np.abs(res)) < 1e-10 * max(1.0, np.max(np.abs(sol.K2)))
    assert sol.closed_loop_rate < 0 and np.all(np.linalg.eigvalsh(Ne) > 0)


def _kron_lyapunov(A, C, W):
    """The reference: A'P + PA + sum C'PC = W solved on the n^2 x n^2 Kronecker system."""
    n = A.shape[0]
    eye = np.eye(n)
    L = np.kron(A.T, eye) + np.kron(eye, A.T) + sum(np.kron(Cj.T, Cj.T) for Cj in C)
    return np.linalg.solve(L, W.reshape(-1)).reshape(n, n)


def _kron_rate(A, C):
    n = A.shape[0]
    eye = np.eye(n)
    L = np.kron(A, eye) + np.kron(eye, A) + sum(np.kron(Cj, Cj) for Cj in C)
    return float(np.max(np.linalg.eigvals(L).real))


@pytest.mark.parametrize("seed", range(4))
def test_o_n3_solves_agree_with_the_kronecker_reference(seed):
    n = 15  # above the dense threshold, so the operator paths are the ones checked
    A, _, C, _, M, _, _, _ = _random(n, 2, 3, seed)
    A = A - 1.0 * np.eye(n)  # stable, with margin
    P = generalised_lyapunov(A, C, M)
    ref = _kron_lyapunov(A, C, M)
    assert np.max(np.abs(P - ref)) <= 1e-12 * np.max(np.abs(ref))
    assert ms_growth_rate(A, C) == pytest.approx(_kron_rate(A, C), abs=1e-8)


def test_not_stabilisable_is_refused_with_the_reason():
    A, B, C, D, M, R, N, rho = _random(20, 2, 3, 1)
    with pytest.raises(NotSolvableError, match="Riccati"):
        solve_stochastic_are(A, B, 30 * C, 30 * D, M, R, N, rho)  # noise no gain can beat


@pytest.mark.parametrize("seed", range(3))
def test_o_n3_policy_evaluation_agrees_with_the_moment_ode(seed):
    """k2, k1, k0 from the Lyapunov route against the (1 + n + n^2)-dimensional moment ODE
    solved densely: (rho - G)' w = l, J(x) = w'z(x)."""
    from exploratory import LinearGaussianPolicy, LQProblem, evaluate_policy, moment_system

    rng = np.random.default_rng(seed)
    p = LQProblem.random(3, 2, 2, seed=rng)
    pol = LinearGaussianPolicy(
        0.1 * rng.normal(size=(2, 3)), rng.normal(size=2), np.diag(rng.uniform(0.1, 1, 2))
    )
    ev = evaluate_policy(p, pol)
    assert ev.admissible
    sysm = moment_system(p, pol)
    w = np.linalg.solve((p.rho * np.eye(len(sysm.ell)) - sysm.G).T, sysm.ell)
    for x in rng.normal(size=(5, 3)):
        assert ev.value(x) == pytest.approx(float(sysm.z0(x) @ w), rel=1e-12, abs=1e-12)
