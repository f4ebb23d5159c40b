"""The EMV algorithm of Wang & Zhou, *Continuous-time mean-variance portfolio selection: a
reinforcement learning framework* (Mathematical Finance 30(4), 2020, §5, Algorithm 1), read
top to bottom against the paper's algorithm box (``docs/reproductions.md``).

Per episode of ``steps`` rebalancing times t_i = i dt on [0, T]:

1. **act**: the wealth runs under actions sampled from the Gaussian policy
   pi^phi(. | t, x) = N(-s sqrt(2 phi2 / (lam pi)) e^{phi1 - 1/2} (x - w),
   e^{2 phi2 (T - t) + 2 phi1 - 1} / (2 pi)), whose entropy is phi1 + phi2 (T - t); s = 1 in
   the paper (the mean gain is negative, as the optimum's when mu > r);
2. **evaluate**: the critic V^theta(t, x) = (x - w)^2 e^{-theta3 (T - t)} + theta2 t^2 +
   theta1 t + theta0 and the loss
   C(theta, phi) = 1/2 sum_i (Vdot_i - lam (phi1 + phi2 (T - t_i)))^2 dt, with
   Vdot_i = (V^theta(t_{i+1}, x_{i+1}) - V^theta(t_i, x_i)) / dt along the episode and
   theta3 = 2 phi2 inside V (the paper's relation), give one gradient step on theta1, theta2
   (rate eta_theta) and phi1, phi2 (rate eta_phi) (:func:`wang_zhou_gradients`);
3. **impose**: theta0 = -theta2 T^2 - theta1 T - (w - z)^2 and theta3 = 2 phi2;
4. **Lagrange multiplier**: after every ``n_average`` episodes,
   w <- w - alpha (mean of their terminal wealths - z).

**What the paper leaves open, as named options** (none is tuned here; each is someone's
published choice):

* ``init``: the initial (theta1, theta2, phi1, phi2). The paper gives none. ``"zeros"``: all
  zero, as Jia & Zhou (2022) rerun it; ``"phi2=0.01"``: phi2 = 0.01 and the rest zero, as public
  implementations start. w starts at z.
* ``sign``: ``"paper"`` keeps s = 1, so that a market with mu < r, whose optimal gain is
  positive, is out of reach; ``"estimated"`` sets s to the sign of the running sum of
  u_i (x_{i+1} - x_i) = u_i^2 R_i over all past steps, an estimate of the sign of mu - r (a
  public implementation's addition).
* ``clip``: None, or clip each of the four gradient components to [-clip, clip] before the step
  (a public implementation clips at 10; whether per component or by norm is not stated: here
  per component).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError
from ..model.seeds import SeedLike, as_generator
from ..simulate.kernels import jit
from .emv import EMVProblem
from .emv_learn import EMVResult, LinearPortfolio, steps_of
from .market import Market, RegimeMarket, check_sample, random_window

__all__ = [
    "INITS",
    "SIGNS",
    "WangZhouState",
    "emv_algorithm",
    "wang_zhou_gradients",
    "wang_zhou_resampled",
    "multiplier_step",
]

_REF = "Wang & Zhou (2020), Algorithm 1"
#: The named initial values (theta1, theta2, phi1, phi2) (module docstring).
INITS = {"zeros": (0.0, 0.0, 0.0, 0.0), "phi2=0.01": (0.0, 0.0, 0.0, 0.01)}
#: The named rules for the sign of the mean gain (module docstring).
SIGNS = ("paper", "estimated")


@dataclass
class WangZhouState:
    """The learned parameters: the critic's theta1, theta2, the policy's phi1, phi2, the
    Lagrange multiplier w, and the running sum of u (x' - x) behind the ``estimated`` sign."""

    th1: float
    th2: float
    ph1: float
    ph2: float
    w: float
    sign_sum: float = 0.0

    def sign(self, rule: str) -> float:
        """s of the mean gain: 1 under the paper's rule, the sign of ``sign_sum`` estimated."""
        return -1.0 if rule == "estimated" and self.sign_sum < 0 else 1.0

    def gain(self, rule: str, lam: float) -> float:
        """The policy's mean gain -s sqrt(2 phi2 / (lam pi)) e^{phi1 - 1/2}."""
        root = math.sqrt(2 * self.ph2 / (lam * math.pi))
        return -self.sign(rule) * root * math.exp(self.ph1 - 0.5)

    def in_domain(self) -> bool:
        """phi2 >= 0 (the gain's square root), |phi1| and phi2 small enough for exp, all
        finite."""
        v = (self.th1, self.th2, self.ph1, self.ph2, self.w)
        bounded = 0 <= self.ph2 < 300 and abs(self.ph1) < 300
        return all(map(math.isfinite, v)) and bounded


def wang_zhou_gradients(
    x: np.ndarray, dt: float, T: float, lam: float, st: WangZhouState
) -> tuple[float, float, float, float]:
    """dC/d(theta1, theta2, phi1, phi2) of one episode's loss (module docstring, step 2), for
    the wealth x at t_i = i dt, i = 0..steps: with err_i = (Vdot_i - lam (phi1 + phi2 (T - t_i)))
    dt, dC/dtheta1 = sum err_i, dC/dtheta2 = sum err_i (t_{i+1}^2 - t_i^2) / dt,
    dC/dphi1 = -lam sum err_i, dC/dphi2 = sum err_i (d Vdot_i / d phi2 - lam (T - t_i)), with
    dV/dphi2 = -2 (T - t) (x - w)^2 e^{-2 phi2 (T - t)} through theta3 = 2 phi2."""
    t = np.arange(x.size) * dt
    decay = np.exp(-2 * st.ph2 * (T - t))
    V = (x - st.w) ** 2 * decay + st.th2 * t**2 + st.th1 * t
    err = (np.diff(V) / dt - lam * (st.ph1 + st.ph2 * (T - t[:-1]))) * dt
    dV_dph2 = -2 * (T - t) * (x - st.w) ** 2 * decay
    return (
        float(np.sum(err)),
        float(np.sum(err * np.diff(t**2) / dt)),
        float(-lam * np.sum(err)),
        float(np.sum(err * (np.diff(dV_dph2) / dt - lam * (T - t[:-1])))),
    )


def _episode(st: WangZhouState, returns: np.ndarray, z: np.ndarray, x0: float, p, dt, sign):
    """Step 1: the wealth x_0..x_steps under actions of pi^phi, given the episode's discounted
    returns and standard normals; and the episode's sum of u_i (x_{i+1} - x_i)."""
    T, lam = p.T, p.lam
    gain = st.gain(sign, lam)
    t = np.arange(returns.size) * dt
    sd = np.sqrt(np.exp(2 * st.ph2 * (T - t) + 2 * st.ph1 - 1) / (2 * math.pi))
    noise = (z * sd).tolist()
    x, xs, flow = x0, [x0], 0.0
    for k, R in enumerate(returns.tolist()):
        u = gain * (x - st.w) + noise[k]
        x += u * R
        flow += u * u * R
        xs.append(x)
    return np.asarray(xs), flow


def emv_algorithm(
    problem: EMVProblem,
    market: Market | RegimeMarket,
    *,
    episodes: int = 20_000,
    dt: float = 1 / 252,
    seed: SeedLike = None,
    alpha: float = 0.05,
    eta_theta: float = 0.0005,
    eta_phi: float = 0.0005,
    n_average: int = 10,
    init: str = "zeros",
    sign: str = "paper",
    clip: float | None = None,
) -> EMVResult:
    """Wang & Zhou's EMV algorithm (module docstring), the paper's settings by default
    (x0 = 1, z = 1.4, T = 1 on the problem; dt = 1/252, lam = 2, 20 000 episodes, N = 10,
    alpha = 0.05, eta_theta = eta_phi = 0.0005).

    The result's ``parameters`` are theta (theta0..theta3), phi (phi1, phi2), w, the mean
    terminal wealth of the last ``n_average`` training episodes, and ``terminal_wealth``, every
    training episode's (in sample, with exploration: the statistic of the paper's Table 1);
    ``diverged`` is the episode at which phi2 < 0 (the gain's square root is undefined) or a
    parameter or the wealth became non-finite.

    Raises:
        ParameterError: an unknown ``init`` or ``sign``, or a ``clip`` that is not > 0.
    """
    if init not in INITS:
        raise ParameterError("init", f"must be one of {sorted(INITS)}, got {init!r}", _REF)
    if sign not in SIGNS:
        raise ParameterError("sign", f"must be one of {SIGNS}, got {sign!r}", _REF)
    if clip is not None and not (math.isfinite(clip) and clip > 0):
        raise ParameterError("clip", f"must be None or finite and > 0, got {clip!r}", _REF)
    steps = steps_of(problem, dt)
    p = problem
    rng = as_generator(seed)
    paths = market.paths(episodes, steps, dt, seed=rng)
    st = WangZhouState(*INITS[init], w=p.z)
    wealth, recent, diverged, last = np.full(episodes, np.nan), [], None, math.nan
    for e in range(episodes):
        if not st.in_domain():
            diverged = e
            break
        z = rng.standard_normal(steps)
        with np.errstate(over="ignore", invalid="ignore"):
            x, flow = _episode(st, paths.returns[e], z, p.x0, p, dt, sign)
            grads = wang_zhou_gradients(x, dt, p.T, p.lam, st) if np.all(np.isfinite(x)) else None
        if grads is None or not all(map(math.isfinite, grads)):
            diverged = e
            break
        if clip is not None:
            grads = tuple(min(max(g, -clip), clip) for g in grads)
        st.th1 -= eta_theta * grads[0]
        st.th2 -= eta_theta * grads[1]
        st.ph1 -= eta_phi * grads[2]
        st.ph2 -= eta_phi * grads[3]
        st.sign_sum += flow
        wealth[e] = x[-1]
        recent.append(x[-1])
        if len(recent) == n_average:
            st.w -= alpha * (float(np.mean(recent)) - p.z)
            last, recent = float(np.mean(recent)), []
    if diverged is None and not st.in_domain():
        diverged = episodes - 1
    theta0 = -st.th2 * p.T**2 - st.th1 * p.T - (st.w - p.z) ** 2
    policy = None
    if diverged is None:
        policy = LinearPortfolio(st.gain(sign, p.lam), st.w)
    params = {"theta": (theta0, st.th1, st.th2, 2 * st.ph2), "phi": (st.ph1, st.ph2),
              "w": st.w, "last_terminal_mean": last, "terminal_wealth": tuple(wealth.tolist()),
              "options": {"init": init, "sign": sign, "clip": clip}}  # fmt: skip
    return EMVResult(policy, "emv", episodes, diverged, None, params)


@jit
def multiplier_step(j: int, m: int, w: float, acc: float, alpha: float, z: float):
    """Step 4 in a loop of iterations j = 1, 2, ...: after every m-th, w <- w - alpha (acc / m
    - z), acc the sum of their mean terminal wealths, which restarts; returns (w, acc)."""
    if j % m == 0:
        return w - alpha * (acc / m - z), 0.0
    return w, acc


@jit
def _wz_episode(st, w, returns, start, steps, x0, dt, T, lam, s, tab, rng, g):
    """One episode of pi^phi on returns[start : start + steps] (steps 1-2), adding the loss's
    gradient (:func:`wang_zhou_gradients`, streamed) to g; st = [theta1, theta2, phi1, phi2],
    tab[0] = e^{-2 phi2 (T - t_k)} and tab[1] the policy's sd on the grid; returns (the
    terminal wealth, the episode's sum of u (x' - x))."""
    th1, th2, ph1, ph2 = st[0], st[1], st[2], st[3]
    gain = -s * math.sqrt(2 * ph2 / (lam * math.pi)) * math.exp(ph1 - 0.5)
    x, flow = x0, 0.0
    V = (x - w) ** 2 * tab[0, 0]
    dV = -2 * T * (x - w) ** 2 * tab[0, 0]
    for k in range(steps):
        t, tn = k * dt, (k + 1) * dt
        u = gain * (x - w) + tab[1, k] * rng.standard_normal()
        R = returns[start + k]
        x += u * R
        flow += u * u * R
        Vn = (x - w) ** 2 * tab[0, k + 1] + th2 * tn * tn + th1 * tn
        dVn = -2 * (T - tn) * (x - w) ** 2 * tab[0, k + 1]
        err = ((Vn - V) / dt - lam * (ph1 + ph2 * (T - t))) * dt
        g[0] += err
        g[1] += err * (tn * tn - t * t) / dt
        g[2] += -lam * err
        g[3] += err * ((dVn - dV) / dt - lam * (T - t))
        V, dV = Vn, dVn
    return x, flow


@jit
def _wz_resampled(st, w0, sample, steps, x0, dt, T, z, cfg, rng, hist):
    """The batch loop of :func:`wang_zhou_resampled`; returns (w, the iteration at which the
    run left the domain, or 0)."""
    lam, eta, a_w, decay, clip = cfg[0], cfg[1], cfg[2], cfg[3], cfg[4]
    iterations, batch, m, estimated = int(cfg[5]), int(cfg[6]), int(cfg[7]), cfg[8] > 0
    windows = sample.size - steps + 1
    g, tab = np.zeros(4), np.zeros((2, steps + 1))
    w, acc, sign_sum = w0, 0.0, 0.0
    for j in range(1, iterations + 1):
        lr = j ** (-decay)
        if not (0.0 <= st[3] < 300.0 and abs(st[2]) < 300.0):
            return w, j
        s = -1.0 if estimated and sign_sum < 0 else 1.0
        for k in range(steps + 1):
            tab[0, k] = math.exp(-2 * st[3] * (T - k * dt))
            tab[1, k] = math.sqrt(
                math.exp(2 * st[3] * (T - k * dt) + 2 * st[2] - 1) / (2 * math.pi)
            )
        g[:] = 0.0
        xT = 0.0
        for _ in range(batch):
            start = random_window(rng, windows)
            x, flow = _wz_episode(st, w, sample, start, steps, x0, dt, T, lam, s, tab, rng, g)
            xT += x
            sign_sum += flow
        for i in range(4):
            step = g[i] / batch
            if clip > 0:
                step = min(max(step, -clip), clip)
            st[i] -= lr * eta * step
        w, acc = multiplier_step(j, m, w, acc + xT / batch, a_w, z)
        hist[j - 1, :4] = st
        hist[j - 1, 4] = w
        hist[j - 1, 5] = -1.0 if estimated and sign_sum < 0 else 1.0  # the next one's sign
        if not (math.isfinite(xT) and math.isfinite(w)):
            return w, j
    return w, 0


def wang_zhou_resampled(
    problem: EMVProblem,
    sample: np.ndarray,
    *,
    dt: float = 1 / 252,
    seed: SeedLike = None,
    iterations: int = 20_000,
    batch: int = 128,
    n_average: int = 10,
    alpha: float = 0.05,
    eta: float = 0.0005,
    decay: float = 0.51,
    sign: str = "estimated",
    clip: float | None = None,
) -> EMVResult:
    """Wang & Zhou's algorithm under Jia & Zhou's 20-year protocol (their 2022 rerun, the
    paper's Table 1; ``docs/reproductions.md``): on one training ``sample`` of daily discounted
    returns, each of ``iterations`` iterations draws ``batch`` one-year windows at uniformly
    random start days, and takes one step of rate eta l(j), l(j) = j^-decay, along the batch's
    mean gradient of the loss (steps 1-3 of the module docstring); every ``n_average``
    iterations w <- w - alpha (their mean terminal wealth - z), at a constant rate (the rerun
    decays the rates of theta and phi only). Jia & Zhou's settings are
    the defaults (eta_theta = eta_phi = 0.0005, alpha = 0.05, all-zero parameters, w = z);
    ``problem.lam`` is their gamma. ``sign="estimated"`` by default: under the paper's sign a
    market with mu < r cannot be learned, yet Jia & Zhou's rerun reports such markets, so their
    version must have let the gain change sign; the public estimate is the one named here.

    Raises:
        ParameterError: an unknown ``sign``, a bad ``clip``, or a sample shorter than a year.
    """
    if sign not in SIGNS:
        raise ParameterError("sign", f"must be one of {SIGNS}, got {sign!r}", _REF)
    if clip is not None and not (math.isfinite(clip) and clip > 0):
        raise ParameterError("clip", f"must be None or finite and > 0, got {clip!r}", _REF)
    for name, v in (("iterations", iterations), ("batch", batch), ("n_average", n_average)):
        if not (isinstance(v, (int, np.integer)) and v >= 1):
            raise ParameterError(name, f"must be a whole number >= 1, got {v!r}", _REF)
    steps = steps_of(problem, dt)
    sample = check_sample(sample, steps, _REF)
    st = np.zeros(4)
    hist = np.full((iterations, 6), np.nan)
    cfg = np.array([problem.lam, eta, alpha, decay, clip or 0.0, iterations, batch, n_average,
                    1.0 if sign == "estimated" else 0.0])  # fmt: skip
    w, bad = _wz_resampled(st, problem.z, sample, steps, problem.x0, dt, problem.T, problem.z,
                           cfg, as_generator(seed), hist)  # fmt: skip
    diverged = None if bad == 0 else int(bad)
    last = WangZhouState(*st.tolist(), w=float(w))
    policy = None
    if diverged is None and last.in_domain():
        s = float(hist[-1, 5])
        policy = LinearPortfolio(s * last.gain("paper", problem.lam), float(w))
    elif diverged is None:
        diverged = iterations
    tau = problem.T - np.arange(steps) * dt
    with np.errstate(over="ignore"):  # a run that left the domain: inf, and no policy
        variances = np.exp(2 * st[3] * tau + 2 * st[2] - 1) / (2 * math.pi)
    params = {"theta": (float(st[0]), float(st[1])), "phi": (float(st[2]), float(st[3])),
              "w": float(w), "path": hist, "variances": variances,
              "options": {"sign": sign, "clip": clip, "batch": batch}}  # fmt: skip
    return EMVResult(policy, "emv-resampled", iterations, diverged, None, params)
