"""Monte Carlo value of any feedback policy, with honest error bars.

The estimated quantity is the discounted entropy-regularised reward of eq. (12),
truncated at T = steps * dt (the truncation of a discounted run; a finite horizon's own T, with
its terminal reward):

.. math:: \\hat V = \\frac1{P}\\sum_{p} \\sum_{k<K} e^{-\\rho k\\,dt}\\,g(X^p_{k\\,dt})\\,dt,
          \\qquad g = \\tilde r + \\lambda\\mathcal H(\\pi)

(entropy-free, g = r~, for a Dirac policy: the classical objective). Every result reports:

* ``stderr`` and ``estimator_ci``, the 95 % confidence interval of the estimator's own
  expectation E[V_hat] (antithetic pairs, or control-variate residuals, are the independent
  units). That is the value of the discretised scheme truncated at T, not V;
* ``value_ci``, a 95 % interval for what is asked for, the continuous-time value V(x0), around
  ``corrected``: the estimate with the discretisation bias and the truncation removed, exactly
  where they are known (linear policies on LQ problems, ``correction = "exact"``), or by
  Richardson extrapolation in dt with ``richardson=True`` (``correction = "richardson"``);
  None where neither applies. Richardson runs the scheme again at 2 dt and 4 dt, each on its
  own stream. With w = 2^p (p the scheme's weak order) and V_h the truncation-corrected
  estimate at step h, R_h = (w V_h - V_2h)/(w - 1) removes the O(h^p) bias and leaves
  r h^{p+1} + O(h^{p+2}) (Talay and Tubaro's expansion); as R_2dt carries 2^{p+1} times that
  remainder, ``remainder`` = (R_2dt - R_dt)/(2^{p+1} - 1) estimates R_dt - V, and
  ``corrected`` = R_dt - ``remainder`` (for the Euler scheme, (8 V_dt - 6 V_2dt + V_4dt)/3)
  is left with O(dt^{p+2}). ``value_ci`` is the hull of the 95 % intervals around R_dt and
  around ``corrected``, so that it is at least as wide as the estimated remainder;
* ``truncation_error`` = V - V_T. It is exact for linear-Gaussian and Dirac policies on LQ
  problems (moment equations). Otherwise it is an *estimate*, e^{-rho T} E[g(X_T)]/rho, with
  E[g(X_T)] estimated from the same paths, which treats the process as stationary after T;
* ``discretisation_bias`` = E[V_hat] - V_T. It is exact for linear-Gaussian and Dirac policies
  on LQ problems, from :func:`~exploratory.evaluate.discrete_value`, and O(dt) in general;
* ``discrete_exact`` = E[V_hat] itself where it is known. A correct simulator must match it
  within a few standard errors, whatever dt is.

**Seeding and parallelism.** The paths are cut into blocks of ``block_size``. Block b uses the
generator ``default_rng(SeedSequence(seed).spawn(n_blocks)[b])``, built when the block runs, so
its draws depend only on ``seed`` and b. Blocks run on a thread pool (the compiled kernels
release the GIL), at most twice as many in flight as there are threads, and their statistics
are merged in block order with Chan's parallel update. The results are therefore identical to
the bit for any number of threads, and memory is O(block_size x threads) whatever the number of
paths: only the running sums are kept, never the paths. Ctrl-C (KeyboardInterrupt) stops after
the blocks in flight, and the result holds the blocks done (``interrupted=True``).

**Variance reduction.** ``antithetic=True`` (the default) pairs each path with the one driven by
the negated normals. ``control_variate`` is a linear-Gaussian policy (``"auto"``: the problem's
optimal policy). It is simulated on the *same* normals, and the exact expectation of its
*discretised* estimator (not its continuous-time value, so the estimate stays unbiased) is
subtracted, with the regression coefficient beta fitted on the same paths. It pays off for
policies whose value is not known exactly and which are close to the control, such as an HJB
policy, a learned policy, or a state-dependent-variance Gaussian.

**Structure.** A run plan (:mod:`.plan`: validated arguments, blocks, streams, the backend and
its coefficients), a table of backends with one signature (:mod:`.backends`), and the merge of
the blocks' statistics with the exact references (here).

**Backends.** With the ``fast`` extra (numba), linear-Gaussian and Dirac policies on LQ problems
run in compiled kernels, in both modes and for scalar and matrix problems. Any other policy on a
scalar problem runs in exploratory mode through tables of b~, sigma~ and g: ``table_points``
nodes on ``domain``, linearly interpolated, with the interpolation error reported. A path that
leaves the domain sees the end cells' tables extrapolated linearly; the share of such paths is
reported (``outside_domain``), and more than 0.1 % is refused with a wider domain as the fix.
Everything else, and everything when numba is missing, runs in NumPy (:mod:`.generic`).
"""

from __future__ import annotations

import dataclasses
import math
import os
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._dask import dask_client
from ..errors import ParameterError
from ..evaluate import discrete_value
from ..evaluate.moments import regularisation
from ..model.policy import Policy
from ..model.seeds import SeedLike
from ..model.setting import Ergodic
from .backends import BACKENDS
from .generic import exploratory_sde
from .plan import Model, RunPlan, make_plan

__all__ = ["MCValue", "mc_value", "run_blocks", "run_blocks_dask", "block_stats", "check_threads"]

#: More paths than this outside the tabulated domain are refused (the tables are extrapolated).
OUTSIDE_LIMIT = 1e-3


@dataclass(frozen=True)
class MCValue:
    """A Monte Carlo value estimate and everything needed to judge it.

    Attributes:
        value: the estimate of the truncated value V_T(x0) (see the module docstring).
        stderr: its standard error.
        estimator_ci: the 95 % confidence interval of the estimator's expectation E[value]
            (value -/+ 1.96 stderr), the scheme's truncated value, not V.
        corrected, corrected_se: the estimate of V(x0) with the discretisation bias and the
            truncation removed, and its standard error (None where no correction applies).
        value_ci: the 95 % interval for V(x0) around ``corrected`` (None likewise).
        remainder: Richardson only: the estimate of the bias of the two-level extrapolation
            R_dt, (R_2dt - R_dt)/(2^{p+1} - 1), removed from ``corrected`` (the module
            docstring).
        correction: ``"exact"`` (the known bias removed), ``"richardson"`` (extrapolated in
            dt), or None.
        exact: V(x0) from the moment equations, if known (linear-Gaussian/Dirac on LQ).
        discrete_exact: E[estimate] exactly (same dt, steps, scheme, mode), if known.
        truncation_error: V(x0) - V_T(x0): exact if ``exact`` is known, else an estimate.
        truncation_exact: whether ``truncation_error`` is exact.
        discretisation_bias: E[estimate] - V_T(x0), if known.
        regularisation: ``"entropy-regularised"`` or ``"classical (entropy-free)"`` (a Dirac
            policy).
        terminal_mean, terminal_second: estimates of E[X_T] and E[X_T X_T'] (floats if scalar).
        terminal_mean_se, terminal_second_se: their standard errors.
        variance_reduction: Var(plain)/Var(control-variate residual), if a control was used.
        interpolation_error: max interpolation error of the tables (tabulated backend).
        outside_domain: the share of paths that left the tables' domain (tabulated backend).
        paths: the paths simulated (even with antithetic pairs; fewer than asked if
            interrupted).
        steps, dt, duration, mode, scheme, antithetic, backend, threads, seconds: the run
            (duration = steps * dt: the truncation of a discounted run, T on a finite horizon).
        control_variate: whether a control variate was used.
        interrupted: whether the run was stopped (Ctrl-C) before all blocks were done.
        reference: V(x0) by another route where there is no exact value, with its name and
            its own error estimate (e.g. ``{"route": "hjb", "value": ..., "error_estimate":
            ...}`` for an HJB policy), or None.
    """

    value: float
    stderr: float
    estimator_ci: tuple[float, float]
    exact: float | None
    discrete_exact: float | None
    truncation_error: float | None
    truncation_exact: bool
    discretisation_bias: float | None
    regularisation: str
    terminal_mean: Any
    terminal_mean_se: Any
    terminal_second: Any
    terminal_second_se: Any
    variance_reduction: float | None
    interpolation_error: float | None
    paths: int
    steps: int
    dt: float
    duration: float
    mode: str
    scheme: str
    antithetic: bool
    backend: str
    threads: int
    seconds: float
    control_variate: bool = field(default=False)
    outside_domain: float | None = field(default=None)
    interrupted: bool = field(default=False)
    corrected: float | None = field(default=None)
    corrected_se: float | None = field(default=None)
    value_ci: tuple[float, float] | None = field(default=None)
    correction: str | None = field(default=None)
    remainder: float | None = field(default=None)
    reference: dict[str, Any] | None = field(default=None)

    @property
    def ci(self) -> tuple[float, float]:
        """Deprecated name of :attr:`estimator_ci`."""
        return self.estimator_ci

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary (``exploratory simulate --json``)."""

        def conv(v):
            if isinstance(v, np.ndarray):
                return v.tolist()
            if isinstance(v, tuple):
                return list(v)
            return v

        out = {k: conv(getattr(self, k)) for k in self.__dataclass_fields__}
        out.update(objective=self.regularisation, horizon=self.duration)  # deprecated names
        out["ci"] = list(self.estimator_ci)
        return out


def mc_value(
    model: Model,
    policy: Policy,
    x0: Any,
    *,
    paths: int = 100_000,
    dt: float = 0.01,
    truncation: float | None = None,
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
    workers: int | None = None,
    scheduler: str | None = None,
    richardson: bool = False,
) -> MCValue:
    """Monte Carlo value of ``policy`` from ``x0`` (see the module docstring).

    Args:
        model: an :class:`LQProblem` or a :class:`ControlledDiffusion`.
        policy: any :class:`~exploratory.model.policy.Policy`.
        x0: initial state (a float for a scalar problem, else shape (n,)).
        paths: number of paths (rounded up to an even number with ``antithetic``).
        dt: time step.
        truncation: the truncation T of a discounted run (default 12 / rho, so that
            e^{-rho T} ~ 6e-6); a finite-horizon problem runs to its own T.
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
        workers, scheduler: shard the blocks across a Dask ``LocalCluster`` of ``workers``
            processes, or the Dask scheduler at ``scheduler`` (the ``sweep`` extra). Each block
            keeps its own stream and the statistics are merged in block order, so the estimate,
            its standard error and every figure are those of the local run, to the bit.
        richardson: where the bias is not known exactly, also run at 2 dt and 4 dt, each on
            its own stream, and extrapolate to dt -> 0 (``corrected``,
            ``remainder``, ``value_ci``; the module docstring); about 3/4 of the cost again.

    Raises:
        ParameterError: for invalid arguments (named), or more than 0.1 % of the paths
            outside the tabulated backend's domain.
        NotAdmissibleError: for a linear-Gaussian or Dirac policy on an LQ problem that the
            moment equations show is not admissible (its value is -inf).
        NotSolvableError: ``control_variate="auto"`` on a problem without an optimum.

    Example:
        At dt = 0.05 the estimator is far from V (its O(dt) bias), and the exact bias
        removed recovers the closed form to within a few standard errors (here 1.96: the
        edge of the 95 % interval):

        >>> from exploratory import LQProblem, solve
        >>> p = LQProblem(A=-0.5, B=1, C=0.2, D=0.3, M=1, R=0, N=1, P=0, Q=0, rho=1, lam=0.1)
        >>> sol = solve(p)
        >>> r = mc_value(p, sol.policy, 1.0, paths=20_000, dt=0.05, seed=0)
        >>> bool(r.estimator_ci[1] < sol.value(1.0)), r.correction
        (True, 'exact')
        >>> round((r.corrected - sol.value(1.0)) / r.corrected_se, 2)
        1.96
    """
    t_start = time.perf_counter()
    if isinstance(model.setting, Ergodic):
        raise ParameterError(
            "objective",
            "mc_value estimates a discounted or finite-horizon value; the long-run average of an "
            "ergodic problem is estimated by mc_average",
        )
    check_threads(threads)
    plan = make_plan(
        model,
        policy,
        x0,
        paths=paths,
        dt=dt,
        truncation=truncation,
        seed=seed,
        mode=mode,
        scheme=scheme,
        antithetic=antithetic,
        control_variate=control_variate,
        entropy=entropy,
        block_size=block_size,
        backend=backend,
        domain=domain,
        table_points=table_points,
    )
    nthreads = max(1, min(int(threads or os.cpu_count() or 1), plan.blocks))
    res = _run(plan, nthreads, progress, workers, scheduler, t_start)
    if not richardson or res.correction is not None or res.interrupted:
        return res
    return _richardson(plan, res, nthreads, workers, scheduler, t_start)


def _run(plan, nthreads, progress, workers, scheduler, t_start) -> MCValue:
    if workers is not None or scheduler is not None:
        stats, blocks, interrupted = run_blocks_dask(plan, workers, scheduler, progress)
    else:
        stats, blocks, interrupted = run_blocks(plan, nthreads, progress)
    return summarise(plan, stats, blocks, interrupted, nthreads, time.perf_counter() - t_start)


#: The spawn keys of the Richardson runs' streams (2 dt, 4 dt), apart from every block's.
_RICHARDSON_KEYS = {2: 2**32 - 1, 4: 2**32 - 2}


def _richardson(plan: RunPlan, res: MCValue, nthreads, workers, scheduler, t0) -> MCValue:
    """``res`` with ``corrected``, ``remainder`` and ``value_ci`` from runs at 2 dt and 4 dt
    (module docstring). Each extrapolation is a fixed combination of the three independent
    truncation-corrected estimates, so its standard error follows from theirs."""
    if plan.terminal is not None and plan.steps % 4:
        raise ParameterError(
            "richardson",
            f"needs 4 dt to divide T: T/dt = {plan.steps} steps is not a multiple of 4",
        )
    runs = [res, *(_coarse(plan, f, nthreads, workers, scheduler, t0) for f in (2, 4))]
    v = np.array([r.value + (r.truncation_error or 0.0) for r in runs])
    s = np.array([r.stderr for r in runs])
    w = 2.0**plan.scheme.weak_order
    two_level = np.array([w, -1.0, 0.0]) / (w - 1.0)  # R_dt
    coarse_two_level = np.array([0.0, w, -1.0]) / (w - 1.0)  # R_2dt
    rem = (coarse_two_level - two_level) / (2.0 * w - 1.0)
    three_level = two_level - rem
    R, se_R = float(two_level @ v), float(np.hypot.reduce(two_level * s))
    c, se_c = float(three_level @ v), float(np.hypot.reduce(three_level * s))
    lo = min(R - 1.96 * se_R, c - 1.96 * se_c)
    hi = max(R + 1.96 * se_R, c + 1.96 * se_c)
    return dataclasses.replace(
        res, corrected=c, corrected_se=se_c, correction="richardson",
        remainder=float(rem @ v), value_ci=(lo, hi), seconds=time.perf_counter() - t0,
    )  # fmt: skip


def _coarse(plan: RunPlan, factor: int, nthreads, workers, scheduler, t0) -> MCValue:
    """The run of ``plan`` at step ``factor`` dt on its own stream (same paths, same T)."""
    r = plan.root
    key = (*r.spawn_key, _RICHARDSON_KEYS[factor])
    root = np.random.SeedSequence(r.entropy, spawn_key=key)
    T = None if plan.terminal is not None else plan.duration
    coarse_plan = make_plan(
        plan.model, plan.policy, plan.x0 if not plan.scalar else float(plan.x0[0]),
        paths=plan.paths, dt=factor * plan.dt, truncation=T, seed=root, mode=plan.mode,
        scheme=plan.scheme.name, antithetic=plan.antithetic, control_variate=plan.control,
        entropy=plan.entropy, block_size=plan.block_size, backend="auto", domain=None,
        table_points=3 if plan.table is None else plan.table.drift.size,
    )  # fmt: skip
    return _run(coarse_plan, nthreads, None, workers, scheduler, t0)


def run_blocks_dask(
    plan: RunPlan,
    workers: int | None,
    scheduler: str | None,
    progress: Callable[[int, int], None] | None,
) -> tuple[Any, int, bool]:
    """:func:`run_blocks` with the blocks as Dask tasks (one each, retried if a worker is
    lost), merged in block order as they arrive in that order."""
    merged, done = None, 0
    with dask_client(workers, scheduler) as client:
        try:
            shared = client.scatter(plan, broadcast=True)
            futures = client.map(block, [shared] * plan.blocks, range(plan.blocks), retries=3,
                                 pure=False)  # fmt: skip
            for fut in futures:
                s = fut.result()
                merged, done = (s if merged is None else _merge(merged, s)), done + 1
                if progress:
                    progress(done, plan.blocks)
        except KeyboardInterrupt:
            if merged is None:
                raise
            return merged, done, True
    return merged, done, False


def check_threads(threads: Any) -> None:
    if threads is not None and not (
        isinstance(threads, (int, np.integer)) and not isinstance(threads, bool) and threads >= 1
    ):
        raise ParameterError("threads", f"must be a positive integer, got {threads!r}")


# -- the blocks ---------------------------------------------------------------------------------
def block_stats(units: np.ndarray) -> tuple[int, np.ndarray, np.ndarray]:
    n = units.shape[0]
    mean = units.mean(axis=0)
    c = units - mean
    return n, mean, c.T @ c


def _merge(a, b):
    """Chan's parallel update of (count, mean, sum of squared deviations)."""
    na, ma, Ma = a
    nb, mb, Mb = b
    n = na + nb
    delta = mb - ma
    return n, ma + delta * (nb / n), Ma + Mb + np.outer(delta, delta) * (na * nb / n)


def _columns(plan: RunPlan) -> dict[str, slice]:
    """Where each statistic sits among a block's unit columns."""
    n, at, out = plan.model.n, 0, {}
    for name, width, present in (
        ("reward", 1, True),
        ("control", 1, plan.control is not None),
        ("mean", n, True),
        ("second", n * n, True),
        ("terminal_running", 1, plan.evaluation is None),
        ("left", 1, True),
    ):
        if present:
            out[name] = slice(at, at + width)
            at += width
    return out


def block(plan: RunPlan, b: int) -> tuple[int, np.ndarray, np.ndarray]:
    """Run block b; its statistics (count, mean, sum of squared deviations) of the units: one
    per path, or per antithetic pair."""
    npaths = plan.block_paths(b)
    y, yc, xT, left = BACKENDS[plan.backend](plan, plan.block_generator(b), npaths)
    if plan.terminal is not None:  # the finite horizon's e^{-rho T} h(X_T)
        G, H = plan.terminal
        h = -(0.5 * np.einsum("pi,ij,pj->p", xT, G, xT) + xT @ H)
        y = y + math.exp(-plan.model.rho * plan.duration) * h
    cols = [y[:, None]] + ([yc[:, None]] if yc is not None else [])
    cols += [xT, np.einsum("pi,pj->pij", xT, xT).reshape(npaths, -1)]
    if plan.evaluation is None:  # E[g(X_T)] for the truncation estimate
        cols.append(np.asarray(exploratory_sde(plan.model, plan.policy).running(xT))[:, None])
    cols.append(np.full((npaths, 1), left / npaths))
    units = np.concatenate(cols, axis=1)
    if plan.antithetic:
        h = npaths // 2
        units = 0.5 * (units[:h] + units[h:])
    return block_stats(units)


def run_blocks(
    plan: RunPlan,
    threads: int,
    progress: Callable[[int, int], None] | None,
    block: Callable[[RunPlan, int], tuple] = block,
) -> tuple[Any, int, bool]:
    """The merged statistics of the blocks, in block order, the number of blocks merged, and
    whether Ctrl-C stopped the run (module docstring, "Seeding and parallelism"). ``block``
    runs one block and returns its (count, mean, sum of squared deviations)."""
    merged, done = None, 0
    try:
        if threads == 1:
            for b in range(plan.blocks):
                s = block(plan, b)
                merged, done = (s if merged is None else _merge(merged, s)), done + 1
                if progress:
                    progress(done, plan.blocks)
            return merged, done, False
        with ThreadPoolExecutor(max_workers=threads) as ex:
            pending: dict[int, Any] = {}
            try:
                while done < plan.blocks:
                    while len(pending) < 2 * threads and done + len(pending) < plan.blocks:
                        b = done + len(pending)
                        pending[b] = ex.submit(block, plan, b)
                    s = pending.pop(done).result()
                    merged, done = (s if merged is None else _merge(merged, s)), done + 1
                    if progress:
                        progress(done, plan.blocks)
            finally:
                for f in pending.values():
                    f.cancel()
        return merged, done, False
    except KeyboardInterrupt:
        if merged is None:
            raise
        return merged, done, True


# -- the result -----------------------------------------------------------------------------------
def summarise(plan: RunPlan, stats, blocks: int, interrupted: bool, threads: int, seconds: float):
    """The :class:`MCValue` of the merged statistics, with the exact references."""
    units, mean, M2 = stats
    cov = M2 / max(units - 1, 1)
    if not np.all(np.isfinite(mean)):
        raise ParameterError(
            "policy",
            "the simulation diverged (non-finite values): the policy may not be admissible, or "
            "dt is too large for the scheme's stability",
        )
    col = _columns(plan)
    paths = units * (2 if plan.antithetic else 1)
    outside = None
    if plan.table is not None:
        outside = float(mean[col["left"]][0])
        if outside > OUTSIDE_LIMIT:
            t = plan.table
            raise ParameterError(
                "domain",
                f"{outside:.2%} of the paths left the tables' domain [{t.lo:g}, {t.hi:g}], where "
                "b~, sigma~ and g are extrapolated; widen it (domain=(lo, hi))",
            )
    value, se, vr = _estimate(plan, mean, cov, units, col)
    refs = _references(plan, mean, col)
    terminal = _terminal(plan, mean, cov, units, col)
    exact_fix = {}
    if refs["exact"] is not None and refs["discrete_exact"] is not None:
        c = value + (refs["exact"] - refs["discrete_exact"])  # the known total bias removed
        exact_fix = dict(corrected=c, corrected_se=se, correction="exact",
                         value_ci=(c - 1.96 * se, c + 1.96 * se))  # fmt: skip
    return MCValue(
        value=value,
        stderr=se,
        estimator_ci=(value - 1.96 * se, value + 1.96 * se),
        **refs,
        **exact_fix,
        regularisation=regularisation(plan.policy, True),
        **terminal,
        variance_reduction=vr,
        interpolation_error=None if plan.table is None else plan.table.interpolation_error,
        paths=int(paths),
        steps=plan.steps,
        dt=plan.dt,
        duration=plan.duration,
        mode=plan.mode,
        scheme=plan.scheme.name,
        antithetic=plan.antithetic,
        backend=plan.backend,
        threads=threads,
        seconds=seconds,
        control_variate=plan.control is not None,
        outside_domain=outside,
        interrupted=interrupted,
    )


def _estimate(plan: RunPlan, mean, cov, units: int, col) -> tuple[float, float, float | None]:
    """(value, standard error, variance reduction) of the reward column, with the control
    variate's exact discrete expectation subtracted when there is one."""
    r = col["reward"].start
    value, var, vr = float(mean[r]), float(cov[r, r]), None
    if plan.control is not None:
        c = col["control"].start
        ec = discrete_value(
            plan.model, plan.control, float(plan.x0[0]), dt=plan.dt, steps=plan.steps
        )
        beta = cov[r, c] / cov[c, c] if cov[c, c] > 0 else 0.0
        value = float(mean[r] - beta * (mean[c] - ec))
        resid = float(cov[r, r] - beta * cov[r, c])
        vr = var / resid if resid > 0 else math.inf
        var = max(resid, 0.0)
    return value, math.sqrt(var / units), vr


def _references(plan: RunPlan, mean, col) -> dict[str, Any]:
    """The exact value, E[estimate] and the truncation and discretisation errors."""
    ev = plan.evaluation
    if ev is None and plan.terminal is not None:  # a finite horizon: nothing is truncated
        return dict(
            exact=None,
            discrete_exact=None,
            truncation_error=0.0,
            truncation_exact=True,
            discretisation_bias=None,
        )
    if ev is None:  # only the truncation is known, as an estimate from E[g(X_T)]
        gT = float(mean[col["terminal_running"]][0])
        trunc = math.exp(-plan.model.rho * plan.duration) * gT / plan.model.rho
        return dict(
            exact=None,
            discrete_exact=None,
            truncation_error=trunc,
            truncation_exact=False,
            discretisation_bias=None,
        )
    x = float(plan.x0[0]) if plan.scalar else plan.x0
    exact = float(ev.value(x))
    finite = plan.terminal is not None
    v_T = exact if finite else float(ev.value(x, truncation=plan.duration))
    expected = float(
        discrete_value(
            plan.model,
            plan.policy if plan.step_policies is None else plan.step_policies,
            x,
            dt=plan.dt,
            steps=plan.steps,
            scheme=plan.scheme.name,
            mode=plan.mode,
        )
    )
    return dict(
        exact=exact,
        discrete_exact=expected,
        truncation_error=exact - v_T,
        truncation_exact=True,
        discretisation_bias=expected - v_T,
    )


def _terminal(plan: RunPlan, mean, cov, units: int, col) -> dict[str, Any]:
    """E[X_T] and E[X_T X_T'] with their standard errors (floats for a scalar problem)."""
    n = plan.model.n
    se = np.sqrt(np.diag(cov) / units)
    m, m_se = mean[col["mean"]], se[col["mean"]]
    s, s_se = mean[col["second"]].reshape(n, n), se[col["second"]].reshape(n, n)
    if plan.scalar:
        m, m_se, s, s_se = float(m[0]), float(m_se[0]), float(s[0, 0]), float(s_se[0, 0])
    return dict(terminal_mean=m, terminal_mean_se=m_se, terminal_second=s, terminal_second_se=s_se)
