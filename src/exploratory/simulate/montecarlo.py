"""Monte Carlo value of any feedback policy, with honest error bars.

The estimated quantity is the discounted entropy-regularised reward of eq. (entropy_goal),
truncated at the horizon T = steps * dt:

.. math:: \\hat V = \\frac1{P}\\sum_{p} \\sum_{k<K} e^{-\\rho k\\,dt}\\,g(X^p_{k\\,dt})\\,dt,
          \\qquad g = \\tilde r + \\lambda\\mathcal H(\\pi)

(entropy-free, g = r~, for a Dirac policy: the classical objective). Every result reports:

* ``stderr`` and a 95 % confidence interval (antithetic pairs, or control-variate residuals, are
  the independent units);
* ``truncation_error`` = V - V_T. It is exact for linear-Gaussian and Dirac policies on LQ
  problems (moment equations). Otherwise it is an *estimate*, e^{-rho T} E[g(X_T)]/rho, which
  treats the process as stationary after T;
* ``discretisation_bias`` = E[V_hat] - V_T. It is exact for linear-Gaussian and Dirac policies
  on LQ problems, from :func:`~exploratory.evaluate.discrete_value`, and O(dt) in general;
* ``discrete_exact`` = E[V_hat] itself where it is known. A correct simulator must match it
  within a few standard errors, whatever dt is.

**Seeding and parallelism.** The paths are cut into blocks of ``block_size``. Block b uses the
generator ``default_rng(SeedSequence(seed).spawn(n_blocks)[b])``, so its draws depend only on
``seed`` and b. Blocks run on a thread pool (the compiled kernels release the GIL), and their
statistics are merged in block order with Chan's parallel update. The results are therefore
identical to the bit for any number of threads. Memory is O(block_size) per thread: only the
running sums are kept, never the paths.

**Variance reduction.** ``antithetic=True`` (the default) pairs each path with the one driven by
the negated normals. ``control_variate`` is a linear-Gaussian policy (``"auto"``: the problem's
optimal policy). It is simulated on the *same* normals, and the exact expectation of its
*discretised* estimator (not its continuous-time value, so the estimate stays unbiased) is
subtracted, with the regression coefficient beta fitted on the same paths. It pays off for
policies whose value is not known exactly and which are close to the control, such as an HJB
policy, a learned policy, or a state-dependent-variance Gaussian.

**Backends.** With the ``fast`` extra (numba), linear-Gaussian and Dirac policies on LQ problems
run in compiled kernels, in both modes and for scalar and matrix problems. Any other policy on a
scalar problem runs in exploratory mode through tables of b~, sigma~ and g: ``table_points``
nodes on ``domain``, linearly interpolated, with the interpolation error reported. Everything
else, and everything when numba is missing, runs in NumPy (:mod:`.generic`).
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import NotAdmissibleError, NotSolvableError, ParameterError
from ..evaluate import discrete_value, evaluate_policy, moment_system
from ..policy import DiracPolicy, LinearGaussianPolicy, Policy
from ..problem import ControlledDiffusion, LQProblem
from . import kernels
from .generic import exploratory_sde, simulate_block
from .schemes import get_scheme

__all__ = ["MCValue", "mc_value", "seed_sequence"]

Model = LQProblem | ControlledDiffusion
SeedLike = int | np.random.SeedSequence | np.random.Generator | None


def seed_sequence(seed: SeedLike) -> np.random.SeedSequence:
    """A SeedSequence from an int, a SeedSequence, a Generator (drawn from it) or None."""
    if isinstance(seed, np.random.SeedSequence):
        return seed
    if isinstance(seed, np.random.Generator):
        return np.random.SeedSequence(seed.integers(0, 2**63, size=4).tolist())
    if seed is None or (isinstance(seed, (int, np.integer)) and not isinstance(seed, bool)):
        return np.random.SeedSequence(seed)
    raise ParameterError("seed", f"must be an int, SeedSequence or Generator, got {seed!r}")


@dataclass(frozen=True)
class MCValue:
    """A Monte Carlo value estimate and everything needed to judge it.

    Attributes:
        value: the estimate of the truncated value V_T(x0) (see the module docstring).
        stderr: its standard error.
        ci: the 95 % confidence interval (value -/+ 1.96 stderr).
        exact: V(x0) from the moment equations, if known (linear-Gaussian/Dirac on LQ).
        discrete_exact: E[estimate] exactly (same dt, steps, scheme, mode), if known.
        truncation_error: V(x0) - V_T(x0): exact if ``exact`` is known, else an estimate.
        truncation_exact: whether ``truncation_error`` is exact.
        discretisation_bias: E[estimate] - V_T(x0), if known.
        objective: ``"entropy-regularised"`` or ``"classical (entropy-free)"`` (Dirac policy).
        terminal_mean, terminal_second: estimates of E[X_T] and E[X_T X_T'] (floats if scalar).
        terminal_mean_se, terminal_second_se: their standard errors.
        variance_reduction: Var(plain)/Var(control-variate residual), if a control was used.
        interpolation_error: max interpolation error of the tables (tabulated backend).
        paths, steps, dt, horizon, mode, scheme, antithetic, backend, threads, seconds: the run.
    """

    value: float
    stderr: float
    ci: tuple[float, float]
    exact: float | None
    discrete_exact: float | None
    truncation_error: float | None
    truncation_exact: bool
    discretisation_bias: float | None
    objective: str
    terminal_mean: Any
    terminal_mean_se: Any
    terminal_second: Any
    terminal_second_se: Any
    variance_reduction: float | None
    interpolation_error: float | None
    paths: int
    steps: int
    dt: float
    horizon: float
    mode: str
    scheme: str
    antithetic: bool
    backend: str
    threads: int
    seconds: float
    control_variate: bool = field(default=False)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary (``exploratory simulate --json``)."""

        def conv(v):
            if isinstance(v, np.ndarray):
                return v.tolist()
            if isinstance(v, tuple):
                return list(v)
            return v

        return {k: conv(getattr(self, k)) for k in self.__dataclass_fields__}


# -- statistics: Chan's parallel merge, in block order -------------------------------------------
def _block_stats(units: np.ndarray) -> tuple[int, np.ndarray, np.ndarray]:
    n = units.shape[0]
    mean = units.mean(axis=0)
    c = units - mean
    return n, mean, c.T @ c


def _merge(a, b):
    na, ma, Ma = a
    nb, mb, Mb = b
    n = na + nb
    delta = mb - ma
    return n, ma + delta * (nb / n), Ma + Mb + np.outer(delta, delta) * (na * nb / n)


# -- kernel dispatch ------------------------------------------------------------------------------
def _scalar_linear_coeffs(problem: LQProblem, policy: Policy) -> tuple[float, ...]:
    """(a, b, c1, c2, dd, q2, q1, q0) of the exploratory SDE under a linear-Gaussian policy."""
    if isinstance(policy, DiracPolicy):
        K, k, var = policy.gain[0, 0], policy.offset[0], 0.0
    else:
        K, k, var = policy.mean_gain[0, 0], policy.mean_offset[0], policy.covariance[0, 0]
    A, B, C, D = (float(getattr(problem, s).reshape(-1)[0]) for s in "ABCD")
    ell = moment_system(problem, policy).ell
    return (A + B * K, B * k, C + D * K, D * k, D * D * var, ell[2], ell[1], ell[0])


def _lamH(problem: LQProblem, policy: Policy) -> float:
    if isinstance(policy, DiracPolicy):
        return 0.0
    return float(problem.lam * np.asarray(policy._entropy(np.zeros((1, problem.n))))[0])


def _policy_lin(policy: Policy) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    if isinstance(policy, DiracPolicy):
        return policy.gain, policy.offset, np.zeros((policy.m, policy.m))
    return policy.mean_gain, policy.mean_offset, policy.covariance


def mc_value(
    model: Model,
    policy: Policy,
    x0: Any,
    *,
    paths: int = 100_000,
    dt: float = 0.01,
    horizon: float | None = None,
    seed: SeedLike = None,
    mode: str = "exploratory",
    scheme: str = "euler",
    antithetic: bool = True,
    control_variate: Policy | str | None = None,
    entropy: str = "exact",
    threads: int | None = None,
    block_size: int = 4096,
    backend: str = "auto",
    domain: tuple[float, float] | None = None,
    table_points: int = 16001,
    progress: Callable[[int, int], None] | None = None,
) -> MCValue:
    """Monte Carlo value of ``policy`` from ``x0`` (see the module docstring).

    Args:
        model: an :class:`LQProblem` or a :class:`ControlledDiffusion`.
        policy: any :class:`~exploratory.policy.Policy`.
        x0: initial state (a float for a scalar problem, else shape (n,)).
        paths: number of paths (rounded up to an even number with ``antithetic``).
        dt: time step.
        horizon: truncation horizon T (default 12 / rho, so that e^{-rho T} ~ 6e-6).
        seed: int, SeedSequence, Generator or None (SPEC 7).
        mode: ``"exploratory"`` (the relaxed SDE) or ``"sampled"`` (the §2 construction).
        scheme: ``"euler"`` or ``"milstein"`` (exploratory mode, scalar state).
        antithetic: pair every path with its negated-normal twin.
        control_variate: None, ``"auto"`` (the optimal policy of an LQ problem) or a
            :class:`LinearGaussianPolicy` (tabulated scalar backend).
        entropy: sampled mode only: ``"exact"`` adds lam H(pi(X)); ``"sampled"`` adds
            -lam log pi(u|X) at the sampled u.
        threads: worker threads (default: all cores). Results do not depend on it.
        block_size: paths per random stream (part of the stream definition; even).
        backend: ``"auto"``, ``"numba"`` or ``"numpy"``.
        domain, table_points: the table of the tabulated backend (scalar, non-linear policies).
        progress: called as progress(blocks_done, blocks_total).

    Raises:
        ParameterError: for invalid arguments (named).
        NotAdmissibleError: for a linear-Gaussian or Dirac policy on an LQ problem that the
            moment equations show is not admissible (its value is -inf).
    """
    t_start = time.perf_counter()
    sch = get_scheme(scheme)
    if mode not in ("exploratory", "sampled"):
        raise ParameterError("mode", f"must be 'exploratory' or 'sampled', got {mode!r}")
    if not (isinstance(paths, (int, np.integer)) and paths >= 2):
        raise ParameterError("paths", f"must be an integer >= 2, got {paths!r}")
    if not (np.isfinite(dt) and dt > 0):
        raise ParameterError("dt", f"must be finite and > 0, got {dt!r}")
    if block_size < 2 or block_size % 2:
        raise ParameterError("block_size", f"must be an even integer >= 2, got {block_size}")
    if mode == "sampled" and sch.name != "euler":
        raise ParameterError("scheme", "the sampled-action mode uses Euler-Maruyama only")
    if backend not in ("auto", "numba", "numpy"):
        raise ParameterError("backend", f"must be 'auto', 'numba' or 'numpy', got {backend!r}")
    if backend == "numba" and not kernels.HAVE_NUMBA:
        raise ParameterError("backend", "numba is not installed: pip install 'exploratory[fast]'")
    T = 12.0 / model.rho if horizon is None else float(horizon)
    if not (np.isfinite(T) and T > 0):
        raise ParameterError("horizon", f"must be finite and > 0, got {horizon!r}")
    steps = max(1, int(math.ceil(T / dt - 1e-9)))
    T = steps * dt
    n = model.n
    scalar = getattr(model, "is_scalar", n == 1 and policy.is_scalar)
    x0a = np.asarray(x0, dtype=float).reshape(-1)
    if x0a.shape != (n,) or not np.all(np.isfinite(x0a)):
        raise ParameterError("x0", f"must be a finite state of length {n}, got {x0!r}")
    if sch.name == "milstein" and n != 1:
        raise ParameterError("scheme", "Milstein is implemented for scalar states only")
    paths = int(paths) + (int(paths) % 2 if antithetic else 0)
    nblocks = -(-paths // block_size)
    sizes = [block_size] * (nblocks - 1) + [paths - block_size * (nblocks - 1)]
    if antithetic and sizes[-1] % 2:
        sizes[-1] += 1
    children = seed_sequence(seed).spawn(nblocks)

    is_lin = isinstance(model, LQProblem) and isinstance(
        policy, (LinearGaussianPolicy, DiracPolicy)
    )
    ev = evaluate_policy(model, policy) if is_lin else None
    if ev is not None and not ev.admissible:
        raise NotAdmissibleError(
            "policy",
            f"second moments grow at rate {ev.growth_rate:.6g} >= rho = {model.rho:g}, so "
            "its value is -inf and a Monte Carlo estimate (of the value truncated at T) "
            "would only measure T",
            "admissibility conditions (iv)-(v) of Section 4; the moment equations of App. C",
        )
    use_numba = backend != "numpy" and kernels.HAVE_NUMBA
    tabulated = (
        use_numba and not is_lin and n == 1 and mode == "exploratory" and sch.name == "euler"
    )
    if backend == "numba" and not (is_lin or tabulated):
        raise ParameterError(
            "backend", "no compiled kernel covers this model/policy/mode; use 'auto'"
        )
    kind = "numba" if (use_numba and (is_lin or tabulated)) else "numpy"
    disc = math.exp(-model.rho * dt)

    # control variate (tabulated scalar backend)
    control = None
    if control_variate is not None:
        if not tabulated:
            raise ParameterError(
                "control_variate",
                "is supported for non-linear policies on scalar problems with the numba backend",
            )
        if not isinstance(model, LQProblem):
            raise ParameterError("control_variate", "needs an LQProblem to define the control")
        if control_variate == "auto":
            from ..lq import solve

            try:
                control = solve(model).policy
            except NotSolvableError:
                control = None
        elif isinstance(control_variate, (LinearGaussianPolicy, DiracPolicy)):
            control = control_variate
        else:
            raise ParameterError(
                "control_variate", "must be None, 'auto' or a LinearGaussianPolicy"
            )

    interp_err = None
    if kind == "numba" and tabulated:
        lo, hi = domain if domain is not None else (min(x0a[0], 0) - 10.0, max(x0a[0], 0) + 10.0)
        if not (hi > lo):
            raise ParameterError("domain", f"must be (lo, hi) with hi > lo, got {domain!r}")
        grid = np.linspace(lo, hi, int(table_points))
        sde = exploratory_sde(model, policy)
        xs = grid[:, None]
        btab = np.ascontiguousarray(sde.drift(xs)[:, 0])
        stab = np.ascontiguousarray(sde.diffusion(xs)[:, 0, 0])
        gtab = np.ascontiguousarray(sde.running(xs))
        mids = 0.5 * (grid[1:] + grid[:-1])[:, None]
        interp_err = float(
            max(
                np.max(np.abs(sde.drift(mids)[:, 0] - 0.5 * (btab[1:] + btab[:-1]))),
                np.max(np.abs(sde.diffusion(mids)[:, 0, 0] - 0.5 * (stab[1:] + stab[:-1]))),
                np.max(np.abs(sde.running(mids) - 0.5 * (gtab[1:] + gtab[:-1]))),
            )
        )
        inv_h = 1.0 / (grid[1] - grid[0])
        cco = _scalar_linear_coeffs(model, control) if control is not None else (0.0,) * 8

    def run_block(b: int):
        rng = np.random.default_rng(children[b])
        npb = sizes[b]
        yc = None
        if kind == "numba":
            y = np.empty(npb)
            if is_lin and scalar:
                xT = np.empty(npb)
                if mode == "exploratory":
                    kernels.scalar_linear(
                        rng,
                        npb,
                        steps,
                        float(x0a[0]),
                        dt,
                        disc,
                        *_scalar_linear_coeffs(model, policy),
                        sch.name == "milstein",
                        antithetic,
                        y,
                        xT,
                    )
                else:
                    K, k, S = _policy_lin(policy)
                    cf = [float(getattr(model, s).reshape(-1)[0]) for s in "ABCDMRNPQ"]
                    kernels.scalar_sampled(
                        rng,
                        npb,
                        steps,
                        float(x0a[0]),
                        dt,
                        disc,
                        *cf,
                        float(K[0, 0]),
                        float(k[0]),
                        math.sqrt(S[0, 0]),
                        _lamH(model, policy),
                        antithetic,
                        y,
                        xT,
                    )
                xT = xT[:, None]
            elif is_lin:
                xT = np.empty((npb, n))
                K, k, S = _policy_lin(policy)
                L = np.linalg.cholesky(S) if np.any(S) else np.zeros_like(S)
                p = model
                if mode == "exploratory":
                    ell = moment_system(p, policy).ell
                    kernels.matrix_linear(
                        rng,
                        npb,
                        steps,
                        x0a,
                        dt,
                        disc,
                        p.A + p.B @ K,
                        p.B @ k,
                        p.C + p.D @ K,
                        np.einsum("jab,b->ja", p.D, k),
                        np.ascontiguousarray(p.D @ L),
                        ell[1 + n :].reshape(n, n),
                        ell[1 : 1 + n],
                        float(ell[0]),
                        antithetic,
                        y,
                        xT,
                    )
                else:
                    kernels.matrix_sampled(
                        rng,
                        npb,
                        steps,
                        x0a,
                        dt,
                        disc,
                        p.A,
                        p.B,
                        p.C,
                        p.D,
                        p.M,
                        p.R,
                        p.N,
                        p.P,
                        p.Q,
                        K,
                        k,
                        L,
                        _lamH(model, policy),
                        antithetic,
                        y,
                        xT,
                    )
            else:
                xT = np.empty(npb)
                yc = np.empty(npb)
                kernels.scalar_tabulated(
                    rng,
                    npb,
                    steps,
                    float(x0a[0]),
                    dt,
                    disc,
                    lo,
                    inv_h,
                    btab,
                    stab,
                    gtab,
                    control is not None,
                    *cco,
                    antithetic,
                    y,
                    yc,
                    xT,
                )
                xT = xT[:, None]
                if control is None:
                    yc = None
        else:
            y, xT, _ = simulate_block(
                model, policy, rng, npb, steps, x0a, dt, sch, mode, antithetic, entropy
            )
        cols = [y[:, None]] + ([yc[:, None]] if yc is not None else [])
        cols += [xT, np.einsum("pi,pj->pij", xT, xT).reshape(npb, n * n)]
        units = np.concatenate(cols, axis=1)
        if antithetic:
            h = npb // 2
            units = 0.5 * (units[:h] + units[h:])
        return _block_stats(units)

    nthreads = int(threads) if threads else (os.cpu_count() or 1)
    nthreads = max(1, min(nthreads, nblocks))
    results: list = [None] * nblocks
    done = 0
    if nthreads == 1:
        for b in range(nblocks):
            results[b] = run_block(b)
            done += 1
            if progress:
                progress(done, nblocks)
    else:
        with ThreadPoolExecutor(max_workers=nthreads) as ex:
            futs = {ex.submit(run_block, b): b for b in range(nblocks)}
            from concurrent.futures import as_completed

            for f in as_completed(futs):
                results[futs[f]] = f.result()
                done += 1
                if progress:
                    progress(done, nblocks)
    stats = results[0]
    for r in results[1:]:
        stats = _merge(stats, r)
    nu, mean, M2 = stats
    cov = M2 / max(nu - 1, 1)
    if not np.all(np.isfinite(mean)):
        raise ParameterError(
            "policy",
            "the simulation diverged (non-finite values): the policy may not be "
            "admissible, or dt is too large for the scheme's stability",
        )

    value, var = float(mean[0]), float(cov[0, 0])
    vr = None
    off = 1
    if control is not None:
        off = 2
        ec = discrete_value(model, control, float(x0a[0]), dt=dt, steps=steps)
        beta = cov[0, 1] / cov[1, 1] if cov[1, 1] > 0 else 0.0
        value = float(mean[0] - beta * (mean[1] - ec))
        resid = float(cov[0, 0] - beta * cov[0, 1])
        vr = var / resid if resid > 0 else math.inf
        var = max(resid, 0.0)
    se = math.sqrt(var / nu)

    exact = disc_exact = trunc = bias = None
    trunc_exact = False
    if ev is not None:  # admissible (checked above)
        xq = float(x0a[0]) if scalar else x0a
        exact = float(ev.value(xq))
        vT = float(ev.value(xq, horizon=T))
        disc_exact = float(
            discrete_value(model, policy, xq, dt=dt, steps=steps, scheme=sch.name, mode=mode)
        )
        trunc, bias, trunc_exact = exact - vT, disc_exact - vT, True
    if trunc is None:
        mT = mean[off : off + n]
        g = exploratory_sde(model, policy).running(mT[None, :])
        trunc = float(math.exp(-model.rho * T) * g[0] / model.rho)

    tm = mean[off : off + n]
    tmse = np.sqrt(np.diag(cov)[off : off + n] / nu)
    ts = mean[off + n :].reshape(n, n)
    tsse = np.sqrt(np.diag(cov)[off + n :] / nu).reshape(n, n)
    if scalar:
        tm, tmse, ts, tsse = float(tm[0]), float(tmse[0]), float(ts[0, 0]), float(tsse[0, 0])
    objective = (
        "classical (entropy-free)" if isinstance(policy, DiracPolicy) else "entropy-regularised"
    )
    return MCValue(
        value=value,
        stderr=se,
        ci=(value - 1.96 * se, value + 1.96 * se),
        exact=exact,
        discrete_exact=disc_exact,
        truncation_error=trunc,
        truncation_exact=trunc_exact,
        discretisation_bias=bias,
        objective=objective,
        terminal_mean=tm,
        terminal_mean_se=tmse,
        terminal_second=ts,
        terminal_second_se=tsse,
        variance_reduction=vr,
        interpolation_error=interp_err,
        paths=paths,
        steps=steps,
        dt=dt,
        horizon=T,
        mode=mode,
        scheme=sch.name,
        antithetic=antithetic,
        backend=kind,
        threads=nthreads,
        seconds=time.perf_counter() - t_start,
        control_variate=control is not None,
    )
