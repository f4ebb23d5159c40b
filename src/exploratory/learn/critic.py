"""The martingale critic shared by the learners: value v and q-function q of a Gaussian policy.

**Martingale condition** (Jia & Zhou, "q-Learning in continuous time", JMLR 2023, Thm. 6). For a
policy pi, its value J and its q-function q(x, u) = r(x, u) + L^u J(x) - rho J(x) make

    e^{-rho t} J(X_t) + int_0^t e^{-rho s} (r(X_s, u_s) - q(X_s, u_s)) ds

a martingale along the classical state driven by *any* behaviour policy. So data from earlier
policies remain usable (off-policy). The consistency condition
int (q(x, u) - lam ln pi(u|x)) pi(u|x) du = 0 fixes q's state-only part.

**Parametrisation for LQ problems.** J is quadratic, J(x) = k0 + k1'x + 1/2 x'K2 x, and q's
dependence on u is that of r + L^u J: a quadratic. Writing that u-part as
h(x, u) = 1/2 u'C_uu u + u'C_ux x + c_u'u, the consistency condition gives exactly

    q(x, u) = h(x, u) - E_pi[h(x, .)] - lam H(pi(. | x)).

The q-function of the *target* policy pi is therefore linear in theta = (k0, k1, K2, C_uu, C_ux,
c_u), whatever policy generated the data.

**Estimator.** This is the discrete form of the martingale orthogonality condition (Jia & Zhou,
"Policy evaluation and temporal-difference learning in continuous time and space: a martingale
approach", JMLR 2022), with the test functions equal to the features at the start of each step:

    E[ xi_t ( e^{-rho dt} J(X_{t+dt}) - J(X_t) + (r_t - q(X_t, u_t)) dt ) ] = 0,
    xi_t = (phi_J(X_t), phi_q(X_t, u_t)).

This is linear in theta, so it is solved as one least-squares system of instrumental variables
(LSTD). The instruments are F_t-measurable and the noise is a martingale increment, so the
estimator is consistent. r_t dt is the reward the environment returns, and the entropy term is
computed from the agent's own policy.

**Which problem it is consistent for.** Written with e^{-rho dt} J(X') - J(X), the condition
holds exactly for the environment's Euler chain, whose optimum is O(dt) away from the
continuous-time one: on the ANCHORS problem at dt = 0.05 the chain's own optimal policy leaves
0.11 % of the gap open (docs/learning.md, "the dt floor"). The default (``ito=True``) uses
the continuous-time increment (J(X') - J(X))_Ito - rho J(X) dt, whose conditional mean is
(L^u J - rho J) dt on the Euler chain up to a term second order in the drift fit's error
(:func:`continuous_increment_features`); the
estimator is then consistent for the continuous-time (J, q) at any dt. The correction needs a
least-squares drift fit dX/dt ~ (1, x, u), the same one the admissibility veto uses; no model
of the value or of the noise enters.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import NotAdmissibleError
from ..policy import LinearGaussianPolicy

__all__ = ["Transitions", "QCritic", "fit_critic", "fit_value", "value_features"]


class Transitions:
    """A growing buffer of transitions (x, u, r dt, x'), states (k, n) and actions (k, m).

    :meth:`add` appends a chunk in O(1); the arrays ``x``, ``u``, ``rdt``, ``xn`` are joined
    on first access after an addition (joining on every step would cost O(k^2) in all).
    """

    _names = ("x", "u", "rdt", "xn")

    def __init__(self, x: np.ndarray, u: np.ndarray, rdt: np.ndarray, xn: np.ndarray):
        self._chunks: dict[str, list[np.ndarray]] = {
            k: [np.asarray(a, float)] for k, a in zip(self._names, (x, u, rdt, xn))
        }

    @classmethod
    def empty(cls, n: int, m: int) -> Transitions:
        return cls(np.zeros((0, n)), np.zeros((0, m)), np.zeros(0), np.zeros((0, n)))

    def add(self, x, u, rdt, xn) -> None:
        for k, a in zip(self._names, (x, u, rdt, xn)):
            self._chunks[k].append(np.asarray(a, float))

    def _get(self, k: str) -> np.ndarray:
        c = self._chunks[k]
        if len(c) > 1:
            c[:] = [np.concatenate(c)]
        return c[0]

    x = property(lambda self: self._get("x"))
    u = property(lambda self: self._get("u"))
    rdt = property(lambda self: self._get("rdt"))
    xn = property(lambda self: self._get("xn"))

    def __len__(self) -> int:
        return sum(a.shape[0] for a in self._chunks["rdt"])


def _sym_features(a: np.ndarray) -> np.ndarray:
    """The features of 1/2 a'Ka for symmetric K: (a_i a_j, times 1/2 on the diagonal), i <= j."""
    k = a.shape[-1]
    iu, ju = np.triu_indices(k)
    f = a[..., iu] * a[..., ju]
    return np.where(iu == ju, 0.5, 1.0) * f


def _sym_from(theta: np.ndarray, k: int) -> np.ndarray:
    iu, ju = np.triu_indices(k)
    S = np.zeros((k, k))
    S[iu, ju] = theta
    S[ju, iu] = theta
    return S


def value_features(x: np.ndarray) -> np.ndarray:
    """phi_J(x) = (1, x, 1/2 x_i x_j (i <= j)) so that J = theta . phi_J = k0 + k1'x + x'K2x/2."""
    return np.concatenate([np.ones(x.shape[:-1] + (1,)), x, _sym_features(x)], axis=-1)


def _q_features(x, u, pol: LinearGaussianPolicy) -> np.ndarray:
    """Centred features of h(x, u) = 1/2 u'Cuu u + u'Cux x + cu'u under the target policy."""
    mu = x @ pol.mean_gain.T + pol.mean_offset
    S = pol.covariance
    m = u.shape[-1]
    iu, ju = np.triu_indices(m)
    w = np.where(iu == ju, 0.5, 1.0)
    uu = w * (u[..., iu] * u[..., ju] - (mu[..., iu] * mu[..., ju] + S[iu, ju]))
    ux = ((u - mu)[..., :, None] * x[..., None, :]).reshape(x.shape[0], -1)
    return np.concatenate([uu, ux, u - mu], axis=-1)


@dataclass(frozen=True)
class QCritic:
    """The fitted J and q of the target policy; ``greedy()`` is the Gibbs policy of q.

    Attributes:
        k0, k1, K2: the value's coefficients.
        Cuu, Cux, cu: q's u-part 1/2 u'Cuu u + u'Cux x + cu'u.
        samples: the number of transitions used.
    """

    k0: float
    k1: np.ndarray
    K2: np.ndarray
    Cuu: np.ndarray
    Cux: np.ndarray
    cu: np.ndarray
    samples: int

    def greedy(self, lam: float) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """(K, k, Sigma) of pi ~ exp(q/lam): precision -Cuu/lam, mean -Cuu^{-1}(Cux x + cu).
        None if Cuu is not negative definite (no Gibbs maximiser)."""
        ev = np.linalg.eigvalsh(self.Cuu)
        if np.max(ev) >= 0:
            return None
        inv = np.linalg.inv(self.Cuu)
        return -inv @ self.Cux, -inv @ self.cu, -lam * inv


def _entropy(pol: LinearGaussianPolicy) -> float:
    m = pol.m
    return 0.5 * (np.linalg.slogdet(pol.covariance)[1] + m * np.log(2 * np.pi * np.e))


def _quad_features(z: np.ndarray) -> np.ndarray:
    iu, ju = np.triu_indices(z.shape[1])
    return np.concatenate([np.ones((z.shape[0], 1)), z, z[:, iu] * z[:, ju]], axis=1)


def noise_weights(data: Transitions, grad: np.ndarray, dt: float, floor: float = 1.0) -> np.ndarray:
    """Inverse variances 1/(grad J' S(x, u) grad J dt) of the martingale increments.

    S(x, u) is the raw quadratic variation dX dX'/dt regressed on the quadratic monomials of
    (x, u). That is sigma sigma' + b b' dt, not sigma sigma' alone (:func:`sigma_sq_fit`): the
    weights only set the estimator's efficiency, not its consistency, and over 40 held-out seeds
    (ANCHORS, 20k steps, dt = 0.01) the raw form gave the better tail (90th percentile of the gap
    0.39 % against 0.68 % with the residual form). The variances are floored at ``floor`` times
    their median, so the weights only *down*-weight the noisiest steps. Lower floors (1e-2,
    5e-2) give smaller median errors but a heavy tail: a few near-zero-noise steps take over the
    fit. Over 40 held-out seeds on two test problems, 10-15 % of runs left a gap above 2 % with
    those floors, and none did with floor 1 (docs/learning.md).
    """
    S = _quadratic_fit(data, data.xn - data.x, dt).fitted
    var = np.einsum("ki,kij,kj->k", grad, S, grad) * dt
    var = np.maximum(var, floor * np.median(np.abs(var)) + 1e-300)
    return 1.0 / var


def continuous_increment_features(data: Transitions, dt: float) -> np.ndarray:
    """Features of J(X') - J(X) with the Ito (Euler) bias of the quadratic part removed.

    For quadratic J, J(X') - J(X) = grad J(X)'dX + 1/2 dX'K2 dX exactly, and on the Euler chain
    E[dX dX' | x, u] = sigma sigma' dt + b b' dt^2. The second term is not part of the
    generator L^u J dt: it is an O(dt) bias in q, and at dt = 0.05 it leaves the learned policy
    at the optimum of the Euler chain rather than of the continuous-time problem
    (docs/learning.md, "the dt floor"). Replacing dX dX' by e e', with e = dX - b_hat dt the
    residual of the fitted drift, gives E[features . theta | x, u] = L^u J(x) dt on the Euler
    chain, for any dt, up to 1/2 db'K2 db dt^2, with db = b_hat - b the drift's estimation error:
    second order in that error, and a factor dt smaller than the bias removed.
    """
    dX = data.xn - data.x
    e = dX - _drift_regression(data, dt)[1] * dt
    fvn = value_features(data.xn)
    q = 1 + data.x.shape[1]
    fvn[:, q:] += _sym_features(e) - _sym_features(dX)
    return fvn - value_features(data.x)


def _value_design(data: Transitions, rho: float, dt: float, ito: bool) -> np.ndarray:
    """The J-part of the martingale increment, as features.

    ``ito=True``: (J(X') - J(X))_Ito - rho J(X) dt, the continuous-time increment of
    e^{-rho t} J(X_t) over one step with its Euler bias removed
    (:func:`continuous_increment_features`); ``ito=False``: e^{-rho dt} J(X') - J(X), the
    plain discrete form, whose solution is the Euler chain's own O(dt)-biased value.
    """
    if ito:
        return continuous_increment_features(data, dt) - rho * dt * value_features(data.x)
    return np.exp(-rho * dt) * value_features(data.xn) - value_features(data.x)


def fit_critic(
    data: Transitions,
    pol: LinearGaussianPolicy,
    lam: float,
    rho: float,
    dt: float,
    efficient: bool = True,
    ridge: float = 1e-10,
    ito: bool = True,
) -> QCritic:
    """Solve the martingale orthogonality conditions for (J, q) of ``pol`` (module docstring).

    With ``efficient`` (the default) the conditions are solved twice. The second pass weights
    each step by the inverse variance of its martingale increment, using the first pass's grad J
    and the quadratic variation (:func:`noise_weights`). The noise J'(X) sigma(X, u) sqrt(dt) z is
    strongly heteroskedastic (its variance grows like x^4), and down-weighting the noisiest steps
    removes most of the estimate's variance.
    """
    n, m = data.x.shape[1], data.u.shape[1]
    fv = value_features(data.x)
    fq = _q_features(data.x, data.u, pol)
    design = np.concatenate([_value_design(data, rho, dt, ito), -dt * fq], axis=1)
    target = -(data.rdt + lam * _entropy(pol) * dt)  # -(r + lam H) dt; the -lam H of q moved
    Z = np.concatenate([fv, fq], axis=1)
    nv = fv.shape[1]
    nuu = m * (m + 1) // 2
    w = np.ones(len(data))
    for _ in range(2 if efficient else 1):
        Zw = Z * w[:, None]
        A = Zw.T @ design
        b = Zw.T @ target
        scale = np.max(np.abs(np.diag(A))) or 1.0
        theta = np.linalg.solve(A + ridge * scale * np.eye(A.shape[0]), b)
        tv, tq = theta[:nv], theta[nv:]
        k1, K2 = tv[1 : 1 + n], _sym_from(tv[1 + n :], n)
        w = noise_weights(data, data.x @ K2 + k1, dt)
    return QCritic(
        k0=float(tv[0]),
        k1=k1,
        K2=K2,
        Cuu=_sym_from(tq[:nuu], m),
        Cux=tq[nuu : nuu + m * n].reshape(m, n),
        cu=tq[nuu + m * n :],
        samples=len(data),
    )


def fit_value(
    data: Transitions,
    pol: LinearGaussianPolicy,
    lam: float,
    rho: float,
    dt: float,
    ito: bool = True,
) -> tuple[float, np.ndarray, np.ndarray]:
    """On-policy martingale TD (LSTD) for J alone: (k0, k1, K2) (Jia & Zhou 2022, ML2)."""
    n = data.x.shape[1]
    fv = value_features(data.x)
    design = _value_design(data, rho, dt, ito)
    target = -(data.rdt + lam * _entropy(pol) * dt)
    theta = np.linalg.solve(fv.T @ design, fv.T @ target)
    return float(theta[0]), theta[1 : 1 + n], _sym_from(theta[1 + n :], n)


def _drift_regression(data: Transitions, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Least squares of dX/dt on (1, x, u): the coefficients and the fitted drift per sample."""
    z = np.concatenate([data.x, data.u], axis=1)
    F1 = np.concatenate([np.ones((len(data), 1)), z], axis=1)
    coef, *_ = np.linalg.lstsq(F1, (data.xn - data.x) / dt, rcond=None)
    return coef, F1 @ coef


def drift_fit(data: Transitions, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) of the drift A x + B u (+ const), by least squares of dX/dt on (1, x, u)."""
    n = data.x.shape[1]
    coef, _ = _drift_regression(data, dt)
    return coef[1 : 1 + n].T, coef[1 + n :].T


@dataclass(frozen=True)
class SigmaSqFit:
    """sigma sigma'(x, u) fitted as a quadratic in z = (x, u).

    Attributes:
        coef: least-squares coefficients on the quadratic monomials of z, one column per (a, b).
        fitted: the fitted sigma sigma' at each sample, shape (samples, n, n).
    """

    coef: np.ndarray
    fitted: np.ndarray


def sigma_sq_fit(data: Transitions, dt: float) -> SigmaSqFit:
    """Regress the residual quadratic variation e e'/dt on the quadratic monomials of (x, u).

    e = dX - b_hat(x, u) dt, with b_hat the drift fitted by :func:`drift_fit`. On the
    environment's Euler chain E[e e' | x, u] = sigma sigma'(x, u) dt for any dt, up to
    db db' dt^2 from the drift fit's error db. The raw
    dX dX'/dt would add b b' dt: at dt = 0.05 and |b| ~ 1 that is as large as sigma sigma'
    itself on the seed's scale (docs/learning.md).
    """
    return _quadratic_fit(data, data.xn - data.x - _drift_regression(data, dt)[1] * dt, dt)


def _quadratic_fit(data: Transitions, e: np.ndarray, dt: float) -> SigmaSqFit:
    """Regress e e'/dt on the quadratic monomials of (x, u)."""
    n = data.x.shape[1]
    F = _quad_features(np.concatenate([data.x, data.u], axis=1))
    target = (e[:, :, None] * e[:, None, :]).reshape(len(data), n * n) / dt
    coef, *_ = np.linalg.lstsq(F, target, rcond=None)
    return SigmaSqFit(coef, (F @ coef).reshape(len(data), n, n))


def noise_tensor_fit(data: Transitions, dt: float) -> np.ndarray:
    """Q with sigma sigma'_ab(z) = z'Q_ab z + lower order, z = (x, u): shape (n, n, k, k),
    from :func:`sigma_sq_fit`."""
    n, m = data.x.shape[1], data.u.shape[1]
    k = n + m
    coef = sigma_sq_fit(data, dt).coef
    iu, ju = np.triu_indices(k)
    quad = coef[1 + k :]  # rows: monomials z_i z_j (i <= j); columns: (a, b)
    Q = np.zeros((n * n, k, k))
    for r, (i, j) in enumerate(zip(iu, ju)):
        if i == j:
            Q[:, i, i] = quad[r]
        else:
            Q[:, i, j] = Q[:, j, i] = 0.5 * quad[r]
    return Q.reshape(n, n, k, k)


@dataclass(frozen=True)
class StabilityCheck:
    """The admissibility condition of §4, estimated from data: a veto, not a model.

    The drift is linear in (x, u) and sigma sigma' quadratic. Both are fitted by least squares
    on the transitions: dX/dt on (1, x, u), and dX dX'/dt (quadratic variation) on the quadratic
    monomials of (x, u). :meth:`growth` is then the estimated mean-square growth rate of a
    linear-Gaussian policy, the spectral abscissa of S -> A_bar S + S A_bar' + E[sigma sigma']
    restricted to its x x' part. Admissibility needs it to be < rho.
    """

    A: np.ndarray
    B: np.ndarray
    Q: np.ndarray  # (n, n, n + m, n + m): sigma sigma'_ab(z) ~ z'Q_ab z + lower order

    @classmethod
    def fit(cls, data: Transitions, dt: float) -> StabilityCheck:
        A, B = drift_fit(data, dt)
        return cls(A=A, B=B, Q=noise_tensor_fit(data, dt))

    def growth(self, pol: LinearGaussianPolicy) -> float:
        n = self.A.shape[0]
        T = np.concatenate([np.eye(n), pol.mean_gain], axis=0)  # z = T x + (offset, noise)
        Ab = self.A + self.B @ pol.mean_gain
        L = np.kron(Ab, np.eye(n)) + np.kron(np.eye(n), Ab)
        TQT = np.einsum("ki,abkl,lj->abij", T, self.Q, T)  # x-quadratic part of sigma sigma'
        L = L + TQT.reshape(n * n, n * n)
        return float(np.max(np.linalg.eigvals(L).real))

    def require_admissible(self, pol: LinearGaussianPolicy, rho: float, why: str) -> None:
        """Raise :class:`~exploratory.errors.NotAdmissibleError` if ``pol``'s estimated growth
        rate is at least ``rho`` (its value is then -inf); ``why`` starts the message."""
        g = self.growth(pol)
        if g >= rho:
            raise NotAdmissibleError(
                "policy",
                f"{why}: the estimated second-moment growth rate (fitted on the data) of mean "
                f"gain {pol.mean_gain.ravel()} is {g:.3g} >= rho = {rho:g}, so its value is -inf",
                "admissibility conditions (iv)-(v) of Section 4",
            )


def _mean_kl(new: LinearGaussianPolicy, old: LinearGaussianPolicy, x: np.ndarray) -> float:
    """Mean over states x of KL(new(. | x) || old(. | x)) for Gaussian policies."""
    m = old.m
    Pinv = np.linalg.inv(old.covariance)
    dmu = x @ (new.mean_gain - old.mean_gain).T + (new.mean_offset - old.mean_offset)
    quad = np.einsum("ki,ij,kj->k", dmu, Pinv, dmu)
    tr = np.trace(Pinv @ new.covariance)
    ld = np.linalg.slogdet(old.covariance)[1] - np.linalg.slogdet(new.covariance)[1]
    return float(np.mean(0.5 * (tr + quad - m + ld)))


def natural_step(
    pol: LinearGaussianPolicy,
    critic: QCritic,
    lam: float,
    alpha: float,
    states: np.ndarray,
    max_kl: float,
    check: StabilityCheck | None = None,
    rho: float = np.inf,
) -> LinearGaussianPolicy:
    """pi' proportional to pi^{1-a} exp(a q/lam), with a <= alpha halved until the mean KL from
    pi over ``states`` is <= ``max_kl`` (a trust region; a = 1 is the Gibbs policy of q).

    In natural coordinates: P' = (1-a)P + a P*, P' mu' = (1-a) P mu + a P* mu*. Returns ``pol``
    unchanged if q has no Gibbs maximiser (C_uu not negative definite). With a ``check``, a step
    is also refused (and halved) while its estimated mean-square growth rate is >= 3/4 rho (a
    margin for the estimate's error) and higher than the current policy's
    (:class:`StabilityCheck`).
    """
    gibbs = critic.greedy(lam)
    if gibbs is None:
        return pol
    Ks, ks, Ss = gibbs
    P, Pstar = np.linalg.inv(pol.covariance), np.linalg.inv(Ss)
    a = alpha
    for _ in range(30):
        P_new = (1 - a) * P + a * Pstar
        S_new = np.linalg.inv(P_new)
        K_new = S_new @ ((1 - a) * P @ pol.mean_gain + a * Pstar @ Ks)
        k_new = S_new @ ((1 - a) * P @ pol.mean_offset + a * Pstar @ ks)
        new = LinearGaussianPolicy(K_new, k_new, 0.5 * (S_new + S_new.T))
        ok = _mean_kl(new, pol, states) <= max_kl
        if ok and check is not None:
            g = check.growth(new)  # estimated: keep a margin of a quarter of rho
            ok = g < 0.75 * rho or g <= check.growth(pol)
        if ok:
            return new
        a *= 0.5
    return pol
