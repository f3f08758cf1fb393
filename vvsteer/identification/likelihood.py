"""Gaussian likelihoods of the driver-model fits: log-likelihood, AIC/BIC, Hessian errors, 95 % intervals.

Every fit in :func:`vvsteer.identification.fit` states its **observation model** as one or more blocks of
residuals e_b = y_b − ŷ_b(θ), each independent Gaussian with its own variance σ_b² (see ``docs/lab_logs.md``):

- continuous: one block, the forward-difference steering rate δ̇ [rad/s] minus the model's g·Δδ(t − τ);
- intermittent: two blocks, the adjustment amplitudes g_j + P_p,j [rad] minus −K(c·r_j − ω*_j), and the
  timing residuals of the accumulator at each adjustment onset: by default in evidence units,
  (s_j·S⁻_j + |g_j|Δt/2 − 1/k)/√(T_j + T_0) [s^½], or, with ``timing="threshold"``, k·|S_j| − 1 [-]
  (:mod:`vvsteer.identification.intermittent`).

The σ_b are profiled out (σ̂_b² = RSS_b/n_b), so the profile log-likelihood of θ is

    ℓ(θ) = Σ_b −n_b/2 · (log(2π·RSS_b(θ)/n_b) + 1),

and each σ_b counts as a free parameter: k = dim θ + (number of blocks), AIC = 2k − 2ℓ̂, BIC = k·log n − 2ℓ̂
with n = Σ n_b. The maximum over θ is found by least squares on the residuals scaled by σ̂_b, re-weighted until
the weights settle (with one block: plain least squares). Standard errors come from the inverse Hessian of −ℓ
at the estimate (the profile Hessian equals the θ block of the full inverse information): exact when the
model supplies it (casadi for the continuous model), otherwise from ``numdifftools``. Intervals: Wald
(θ̂ ± z·se), profile likelihood (2·(ℓ̂ − max ℓ | θ_j = b) = χ²₁(level)), or residual bootstrap
(percentiles of refits to ŷ(θ̂) plus resampled centred residuals, per block).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np

__all__ = ["CI_METHODS", "GaussianBlocks", "LikelihoodSummary", "akaike_weights", "analyse", "bootstrap_intervals",
           "information_criteria", "maximise", "profile_interval", "profile_loglik"]

#: Interval methods of :func:`analyse`.
CI_METHODS = ("profile", "bootstrap", "wald", "none")


@dataclass
class GaussianBlocks:
    """A model's Gaussian observation model: predictions ŷ_b(θ) and observations y_b per residual block.

    Parameters
    ----------
    names : tuple of str
        Names of the components of θ (reported names, e.g. ``"K_s"``; ``"log_k"`` for log k).
    theta : numpy.ndarray
        The estimate θ̂.
    lower, upper : numpy.ndarray
        Bounds of θ.
    predict : callable
        θ -> list of predicted arrays ŷ_b(θ), one per block.
    observed : list of numpy.ndarray
        The observations y_b.
    block_names : tuple of str
        What each block is (e.g. ``"steering rate [rad/s]"``).
    jacobian : callable, optional
        θ -> Jacobian of the stacked predictions, shape (Σ n_b, dim θ); default finite differences.
    exact_hessian : callable, optional
        (θ, observed) -> exact Hessian of −ℓ at θ; default ``numdifftools``.
    description : str, optional
        The observation model in words (reported).
    """

    names: tuple
    theta: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    predict: Callable
    observed: list
    block_names: tuple
    jacobian: Callable | None = None
    exact_hessian: Callable | None = None
    description: str = ""

    @property
    def n_obs(self) -> int:
        """Number of observations n = Σ n_b."""
        return int(sum(np.size(y) for y in self.observed))

    @property
    def n_params(self) -> int:
        """Free parameters k = dim θ + one σ_b per block."""
        return len(self.names) + len(self.observed)

    def residuals(self, theta, observed=None) -> list:
        """Residual blocks y_b − ŷ_b(θ)."""
        observed = self.observed if observed is None else observed
        return [np.asarray(y, float) - np.asarray(p, float) for y, p in zip(observed, self.predict(theta))]


def profile_loglik(model: GaussianBlocks, theta, observed=None) -> float:
    """Profile log-likelihood ℓ(θ) = Σ_b −n_b/2 (log(2π RSS_b/n_b) + 1), σ_b profiled out.

    Parameters
    ----------
    model : GaussianBlocks
        The observation model.
    theta : array_like
        Parameters θ.
    observed : list of numpy.ndarray, optional
        Observations (default the model's).

    Returns
    -------
    float
        ℓ(θ) (−inf when a block fits exactly or a residual is not finite).
    """
    ll = 0.0
    for e in model.residuals(np.asarray(theta, float), observed):
        n = e.size
        rss = float(e @ e)
        if not (rss > 0 and math.isfinite(rss)):
            return -math.inf
        ll += -0.5 * n * (math.log(2 * math.pi * rss / n) + 1.0)
    return ll


def information_criteria(loglik: float, n_params: int, n_obs: int) -> dict:
    """AIC = 2k − 2ℓ, BIC = k·log n − 2ℓ (and AICc) of a maximised log-likelihood.

    Parameters
    ----------
    loglik : float
        Maximised log-likelihood ℓ̂.
    n_params : int
        Free parameters k (including the σ_b).
    n_obs : int
        Observations n.

    Returns
    -------
    dict
        ``aic``, ``bic``, ``aicc``.
    """
    aic = 2 * n_params - 2 * loglik
    bic = n_params * math.log(n_obs) - 2 * loglik
    aicc = aic + (2 * n_params * (n_params + 1) / (n_obs - n_params - 1) if n_obs > n_params + 1 else math.inf)
    return {"aic": aic, "bic": bic, "aicc": aicc}


def maximise(model: GaussianBlocks, x0=None, fixed: dict | None = None, observed=None, max_passes: int = 8):
    """Maximise ℓ(θ) over the parameters not in ``fixed``: weighted least squares, weights σ̂_b, re-weighted.

    Parameters
    ----------
    model : GaussianBlocks
        The observation model.
    x0 : array_like, optional
        Start (default θ̂); fixed components are overwritten.
    fixed : dict, optional
        Index of θ -> value held fixed (for the profile likelihood).
    observed : list of numpy.ndarray, optional
        Observations (default the model's; the bootstrap passes resampled ones).
    max_passes : int, optional
        Re-weighting passes at most (one block needs one).

    Returns
    -------
    theta : numpy.ndarray
        The maximiser (full vector).
    loglik : float
        ℓ at it.
    success : bool
        Whether the optimiser reported success and the weights settled.
    """
    from scipy import optimize

    fixed = fixed or {}
    theta = np.array(model.theta if x0 is None else x0, float)
    for j, v in fixed.items():
        theta[j] = v
    free = [j for j in range(theta.size) if j not in fixed]
    if not free:
        return theta, profile_loglik(model, theta, observed), True
    observed = model.observed if observed is None else observed
    obs = np.concatenate([np.asarray(y, float).reshape(-1) for y in observed])
    sizes = [np.size(y) for y in observed]
    lo = np.asarray(model.lower, float)[free]
    hi = np.asarray(model.upper, float)[free]

    def full(x):
        th = theta.copy()
        th[free] = x
        return th

    w = np.ones(obs.size)
    success = True
    passes = 1 if len(sizes) == 1 else max_passes
    ll_prev = -math.inf
    for _ in range(passes):
        def res(x):
            return (np.concatenate([np.asarray(p, float).reshape(-1) for p in model.predict(full(x))]) - obs) / w

        jac = "2-point"
        if model.jacobian is not None:
            def jac(x):
                return np.asarray(model.jacobian(full(x)))[:, free] / w[:, None]
        x = np.clip(theta[free], lo, hi)
        sol = optimize.least_squares(res, x, jac=jac, bounds=(lo, hi), x_scale="jac", xtol=1e-10, ftol=1e-12,
                                     gtol=1e-10, method="trf")
        success = bool(sol.success)
        theta = full(sol.x)
        ll = profile_loglik(model, theta, observed)
        if len(sizes) == 1 or abs(ll - ll_prev) < 1e-9 * max(1.0, abs(ll)):
            break
        ll_prev = ll
        e = np.concatenate([r.reshape(-1) for r in model.residuals(theta, observed)])
        parts = np.split(e, np.cumsum(sizes)[:-1])
        w = np.concatenate([np.full(n, max(math.sqrt(float(p @ p) / n), 1e-300)) for p, n in zip(parts, sizes)])
    return theta, profile_loglik(model, theta, observed), success


def _hessian(model: GaussianBlocks, theta) -> np.ndarray:
    if model.exact_hessian is not None:
        return np.asarray(model.exact_hessian(theta, model.observed), float)
    import numdifftools as nd

    theta = np.asarray(theta, float)
    # small steps (relative 10⁻⁴, Richardson-extrapolated): the default first step is too wide for sharply
    # curved directions (e.g. the perceived-yaw-rate gain c)
    step = nd.MinStepGenerator(base_step=1e-4 * np.maximum(1.0, np.abs(theta)), step_ratio=2.0, num_steps=4)
    return np.atleast_2d(nd.Hessian(lambda th: -profile_loglik(model, th), step=step)(theta))


def profile_interval(model: GaussianBlocks, j: int, loglik_hat: float, stderr: float = math.nan,
                     level: float = 0.95, seen: list | None = None) -> tuple[float, float]:
    """Profile-likelihood interval of θ_j: {b : 2(ℓ̂ − max ℓ | θ_j = b) ≤ χ²₁(level)}.

    Parameters
    ----------
    model : GaussianBlocks
        The observation model (``theta`` the estimate).
    j : int
        Index of the parameter.
    loglik_hat : float
        ℓ̂ at the estimate.
    stderr : float, optional
        Standard error of θ_j (sets the first step; default 5 % of |θ_j|).
    level : float, optional
        Coverage (default 0.95).
    seen : list, optional
        Appended with every profile maximum (θ, ℓ) evaluated (a check that ℓ̂ is the maximum).

    Returns
    -------
    (float, float)
        The interval; an end that reaches a bound of θ_j before the deviance does is that bound.
    """
    from scipy import optimize, stats

    crit = float(stats.chi2.ppf(level, 1))
    th0 = float(model.theta[j])
    step0 = stderr if math.isfinite(stderr) and stderr > 0 else max(abs(th0) * 0.05, 1e-3)
    ends = []
    for direction, bound in ((-1, float(model.lower[j])), (1, float(model.upper[j]))):
        start = [np.array(model.theta, float)]

        def dev(b):
            th, ll, _ = maximise(model, start[0], {j: b})
            start[0] = th
            if seen is not None:
                seen.append((th, ll))
            return 2.0 * (loglik_hat - ll) - crit

        prev = th0
        step = 2.0 * step0
        end = bound
        for _ in range(40):
            b = th0 + direction * step
            at = (b <= bound) if direction < 0 else (b >= bound)
            if at:
                b = bound
            d = dev(b)
            if d >= 0:
                start[0] = np.array(model.theta, float)
                lo_b, hi_b = sorted((prev, b))
                end = optimize.brentq(dev, lo_b, hi_b, xtol=0.01 * step0)
                break
            if at:
                break
            prev = b
            step *= 2.0
        ends.append(end)
    return ends[0], ends[1]


def bootstrap_intervals(model: GaussianBlocks, n_boot: int = 200, seed: int = 0, level: float = 0.95):
    """Residual-bootstrap percentile intervals: refits to ŷ_b(θ̂) plus resampled centred residuals per block.

    Parameters
    ----------
    model : GaussianBlocks
        The observation model (``theta`` the estimate).
    n_boot : int, optional
        Resamples (default 200).
    seed : int, optional
        Seed of the resampling (default 0).
    level : float, optional
        Coverage (default 0.95).

    Returns
    -------
    intervals : numpy.ndarray
        Shape (dim θ, 2).
    draws : numpy.ndarray
        The refitted θ*, shape (n_boot, dim θ).
    """
    rng = np.random.default_rng(seed)
    pred = [np.asarray(p, float) for p in model.predict(model.theta)]
    res = [r - r.mean() for r in model.residuals(model.theta)]
    draws = []
    for _ in range(int(n_boot)):
        obs = [p + r[rng.integers(0, r.size, r.size)] for p, r in zip(pred, res)]
        th, _, _ = maximise(model, model.theta, observed=obs)
        draws.append(th)
    draws = np.asarray(draws)
    a = (1 - level) / 2
    return np.column_stack([np.quantile(draws, a, axis=0), np.quantile(draws, 1 - a, axis=0)]), draws


@dataclass
class LikelihoodSummary:
    """Log-likelihood, information criteria, Hessian standard errors and intervals of a fit.

    Parameters
    ----------
    names : tuple of str
        Names of θ.
    theta : numpy.ndarray
        The estimate θ̂.
    stderr : numpy.ndarray
        sqrt(diag(H⁻¹)) (NaN if the Hessian H of −ℓ is not positive definite).
    ci : numpy.ndarray
        (dim θ, 2) intervals of the method ``ci_method``.
    ci_method : str
        ``"profile"``, ``"bootstrap"``, ``"wald"`` or ``"none"`` (NaN intervals).
    loglik : float
        ℓ̂.
    n_params, n_obs : int
        k (θ and the σ_b) and n.
    sigma : dict
        Block name -> σ̂_b.
    at_bound : tuple of str
        Names of parameters within 10⁻⁶ (relative) of a bound.
    converged : bool
        The optimiser succeeded and no profile found a higher likelihood than ℓ̂.
    hessian : str
        ``"exact"`` (casadi) or ``"numdifftools"``.
    """

    names: tuple
    theta: np.ndarray
    stderr: np.ndarray
    ci: np.ndarray
    ci_method: str
    loglik: float
    n_params: int
    n_obs: int
    sigma: dict
    at_bound: tuple
    converged: bool
    hessian: str
    level: float = 0.95
    description: str = ""
    notes: list = field(default_factory=list)

    @property
    def criteria(self) -> dict:
        """``aic``, ``bic``, ``aicc`` (see :func:`information_criteria`)."""
        return information_criteria(self.loglik, self.n_params, self.n_obs)


def analyse(model: GaussianBlocks, ci: str = "profile", level: float = 0.95, n_boot: int = 200, seed: int = 0,
            polish: bool = True) -> LikelihoodSummary:
    """Maximum likelihood, Hessian standard errors and intervals of a Gaussian observation model.

    Parameters
    ----------
    model : GaussianBlocks
        The observation model; ``theta`` the fitter's estimate (replaced by the polished maximiser).
    ci : {"profile", "bootstrap", "wald", "none"}, optional
        Interval method (default profile likelihood).
    level : float, optional
        Coverage of the intervals (default 0.95).
    n_boot : int, optional
        Bootstrap resamples (``ci="bootstrap"``).
    seed : int, optional
        Bootstrap seed.
    polish : bool, optional
        Re-maximise ℓ from the fitter's estimate first (default True).

    Returns
    -------
    LikelihoodSummary
        The summary; ``model.theta`` is set to its ``theta``.

    Raises
    ------
    ValueError
        For an unknown ``ci``.
    """
    from scipy import stats

    if ci not in CI_METHODS:
        raise ValueError(f"ci={ci!r}; expected one of {list(CI_METHODS)}")
    notes = []
    converged = True
    if polish:
        th, ll, ok = maximise(model)
        if ll >= profile_loglik(model, model.theta):
            model.theta = th
        converged = ok
    ll_hat = profile_loglik(model, model.theta)
    p = len(model.names)
    scale = np.maximum(1.0, np.abs(np.asarray(model.upper, float)))
    scale = np.where(np.isfinite(scale), scale, np.maximum(1.0, np.abs(model.theta)))
    at = [(model.theta[i] - model.lower[i] < 1e-6 * scale[i]) or (model.upper[i] - model.theta[i] < 1e-6 * scale[i])
          for i in range(p)]
    at_bound = tuple(n for n, a in zip(model.names, at) if a)
    H = _hessian(model, model.theta)
    se = np.full(p, np.nan)
    try:
        np.linalg.cholesky(H)
        cov = np.linalg.inv(H)
        se = np.sqrt(np.maximum(np.diag(cov), 0.0))
    except np.linalg.LinAlgError:
        notes.append("the Hessian of −log-likelihood is not positive definite at the estimate: no standard errors "
                     "(a parameter at a bound, or not identifiable)")
    for i in range(p):  # a parameter at a bound has no Hessian-based error
        if at[i]:
            se[i] = np.nan
    z = float(stats.norm.ppf(0.5 + level / 2))
    ci_arr = np.full((p, 2), np.nan)
    if ci == "wald":
        ci_arr = np.column_stack([model.theta - z * se, model.theta + z * se])
    elif ci == "profile":
        seen = []
        for i in range(p):
            ci_arr[i] = profile_interval(model, i, ll_hat, se[i], level, seen)
        # a profile point that fits better than the estimate: the estimate was not the maximum
        better = [ll for _, ll in seen if ll > ll_hat + 1e-6 * max(1.0, abs(ll_hat))]
        if better:
            converged = False
            notes.append(f"a profile point has a higher log-likelihood than the estimate (by {max(better) - ll_hat:.3g}): "
                         "the optimiser did not reach the maximum")
    elif ci == "bootstrap":
        ci_arr, _ = bootstrap_intervals(model, n_boot, seed, level)
    sigma = {b: math.sqrt(float(e @ e) / e.size) for b, e in zip(model.block_names, model.residuals(model.theta))}
    for i, n in enumerate(model.names):
        if at[i]:
            notes.append(f"{n} at its bound [{model.lower[i]:g}, {model.upper[i]:g}]: standard error not meaningful")
    if not converged and not any(n.startswith("optimizer:") for n in notes):
        notes.append("optimizer: the maximum-likelihood search did not report convergence")
    return LikelihoodSummary(names=tuple(model.names), theta=np.array(model.theta, float), stderr=se, ci=ci_arr,
                             ci_method=ci, loglik=ll_hat, n_params=model.n_params, n_obs=model.n_obs, sigma=sigma,
                             at_bound=at_bound, converged=converged,
                             hessian="exact" if model.exact_hessian is not None else "numdifftools", level=level,
                             description=model.description, notes=notes)


def akaike_weights(values: Sequence[float]) -> np.ndarray:
    """Akaike weights exp(−Δ_i/2)/Σ exp(−Δ_j/2) of AIC (or BIC) values.

    Parameters
    ----------
    values : sequence of float
        AIC (or BIC) of each model.

    Returns
    -------
    numpy.ndarray
        Weights summing to 1.
    """
    a = np.asarray(values, float)
    d = a - np.min(a)
    w = np.exp(-0.5 * d)
    return w / w.sum()

