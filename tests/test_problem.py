"""Validation of problem specifications: every invalid input names its parameter."""

from __future__ import annotations

import numpy as np
import pytest

from exploratory import LQ_KEYS, ControlledDiffusion, LQProblem, ParameterError

GOOD = dict(A=-0.5, B=1.0, C=0.2, D=0.3, M=1.0, R=0.1, N=1.0, P=0.2, Q=-0.1, rho=1.0, lam=0.1)


def matrix_spec():
    return dict(
        A=[[-1.0, 0.2], [0.0, -0.5]],
        B=[[1.0], [0.5]],
        C=[[[0.1, 0.0], [0.0, 0.1]]],
        D=[[[0.2], [0.1]]],
        M=[[1.0, 0.0], [0.0, 1.0]],
        R=[[0.0], [0.1]],
        N=[[1.0]],
        P=[0.1, 0.2],
        Q=[0.3],
        rho=1.0,
        lam=0.2,
    )


def test_scalar_and_matrix_forms():
    p = LQProblem(**GOOD)
    assert p.is_scalar and (p.n, p.m, p.d) == (1, 1, 1)
    q = LQProblem.from_dict(matrix_spec())
    assert not q.is_scalar and (q.n, q.m, q.d) == (2, 1, 1)
    assert q.C.shape == (1, 2, 2) and q.D.shape == (1, 2, 1)


def test_single_matrix_C_D_means_one_brownian_motion():
    s = matrix_spec()
    s["C"], s["D"] = s["C"][0], s["D"][0]
    assert LQProblem.from_dict(s).d == 1


@pytest.mark.parametrize("key", LQ_KEYS)
def test_missing_key_is_named(key):
    spec = dict(GOOD)
    del spec[key]
    with pytest.raises(ParameterError, match=f"{key}: missing"):
        LQProblem.from_dict(spec)


def test_unknown_key_is_named():
    with pytest.raises(ParameterError, match="gamma: unknown"):
        LQProblem.from_dict({**GOOD, "gamma": 0.9})


@pytest.mark.parametrize("key", ["rho", "lam"])
@pytest.mark.parametrize("bad", [0.0, -1.0])
def test_rho_and_lam_must_be_positive(key, bad):
    with pytest.raises(ParameterError, match=f"{key}: must be > 0"):
        LQProblem(**{**GOOD, key: bad})


@pytest.mark.parametrize("key", ["A", "D", "Q", "rho", "lam"])
@pytest.mark.parametrize("bad", [float("nan"), float("inf")])
def test_non_finite_rejected(key, bad):
    with pytest.raises(ParameterError, match=f"{key}: must be finite"):
        LQProblem(**{**GOOD, key: bad})


def test_non_finite_matrix_entry_rejected():
    s = matrix_spec()
    s["B"] = [[np.nan], [0.5]]
    with pytest.raises(ParameterError, match="B: must be finite"):
        LQProblem.from_dict(s)


@pytest.mark.parametrize(
    "key, value, pattern",
    [
        ("A", [[1.0, 0.0]], "A: must have shape"),
        ("B", [[1.0], [0.5], [0.1]], "B: must have shape"),
        ("C", [[[0.1, 0.0]]], "C: must have shape"),
        ("D", [[[0.2], [0.1]], [[0.2], [0.1]]], "D: must have shape"),
        ("M", [[1.0]], "M: must have shape"),
        ("R", [[0.0, 1.0], [0.1, 0.0]], "R: must have shape"),
        ("N", [[1.0, 0.0], [0.0, 1.0]], "N: must have shape"),
        ("P", [0.1], "P: must have shape"),
        ("Q", [0.3, 0.1], "Q: must have shape"),
        ("A", "abc", "A: must be"),
    ],
)
def test_wrong_shapes_named(key, value, pattern):
    s = matrix_spec()
    s[key] = value
    with pytest.raises(ParameterError, match=pattern):
        LQProblem.from_dict(s)


def test_non_symmetric_M_and_N():
    s = matrix_spec()
    s["M"] = [[1.0, 0.5], [0.0, 1.0]]
    with pytest.raises(ParameterError, match="M: must be symmetric"):
        LQProblem.from_dict(s)
    s = matrix_spec()
    s["B"] = [[1.0, 0.0], [0.5, 1.0]]
    s["D"] = [[[0.2, 0.0], [0.1, 0.0]]]
    s["R"] = [[0.0, 0.0], [0.1, 0.0]]
    s["Q"] = [0.3, 0.0]
    s["N"] = [[1.0, 0.3], [0.0, 1.0]]
    with pytest.raises(ParameterError, match="N: must be symmetric"):
        LQProblem.from_dict(s)


def test_mixing_numbers_and_arrays_rejected():
    s = matrix_spec()
    s["rho"] = 1.0
    s["Q"] = 0.3
    msg = "Q: is a plain number, while A, B, C, D, M, R, N, P are arrays"
    with pytest.raises(ParameterError, match=msg):
        LQProblem.from_dict(s)


def test_bool_is_not_a_number():
    with pytest.raises(ParameterError, match="rho"):
        LQProblem(**{**GOOD, "rho": True})


def test_unknown_keyword_raises():
    with pytest.raises(TypeError):
        LQProblem(**GOOD, gamma=1.0)


def test_replace_and_to_dict_round_trip():
    p = LQProblem(**GOOD)
    assert p.replace(lam=0.5).lam == 0.5
    assert LQProblem.from_dict(p.to_dict()).to_dict() == p.to_dict()


def test_lq_model_functions_match_definitions():
    p = LQProblem.from_dict(matrix_spec())
    x, u = np.array([0.3, -1.2]), np.array([0.7])
    r = -(0.5 * x @ p.M @ x + x @ p.R @ u + 0.5 * u @ p.N @ u + p.P @ x + p.Q @ u)
    assert np.isclose(p.reward(x, u), r)
    assert np.allclose(p.drift(x, u), p.A @ x + p.B @ u)
    assert np.allclose(p.diffusion(x, u)[:, 0], p.C[0] @ x + p.D[0] @ u)


def test_controlled_diffusion_validation():
    f = lambda x, u: x  # noqa: E731
    with pytest.raises(ParameterError, match="drift"):
        ControlledDiffusion(drift=1.0, diffusion=f, reward=f)
    with pytest.raises(ParameterError, match="n: must be a positive integer"):
        ControlledDiffusion(drift=f, diffusion=f, reward=f, n=0)
    with pytest.raises(ParameterError, match="lam: must be > 0"):
        ControlledDiffusion(drift=f, diffusion=f, reward=f, lam=0.0)
