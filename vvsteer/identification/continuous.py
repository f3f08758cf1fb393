"""Continuous-driver fit (paper §2.2, Eq. 1) by prediction error with casadi.

The continuous driver steers at the rate

    δ̇(t) = g · Δδ(t − τ),    Δδ = −K (c·r − ω*(T_P)),    c = W_vis + W_ves·α

with rate gain g = 1/ΔT [1/s] and delay τ = ΔT/2 [s] in the paper (2.5 1/s, 0.2 s), steering response gain K [s],
preview time T_P [s] and perceived-yaw-rate gain c [-] (ω̂ = c·r plus noise). ω* is the arc (or small-angle arc)
yaw rate through the path point v·T_P ahead (paper §2.1.3). Given a log of the vehicle states (X, Y, ψ, r) and the
steering-wheel angle δ, the measured rate is the forward difference (δ_{i+1} − δ_i)/Δt — exactly the model's
δ̇_i under its Euler update — and the residual is the one-step prediction error of δ. The free parameters are
chosen explicitly; the rest stay at the values of the ``SteeringConfig``. Estimates minimise the residual sum of
squares (the model, residuals and exact Jacobians in casadi, solved by ``scipy.optimize.least_squares``;
a free delay by a bounded scalar search over τ with the other parameters re-optimised, the delayed states from
cubic splines of the log).

Observation model (``vvsteer.identification.likelihood``): the rate residuals are independent Gaussian with
one variance σ² (fitted, profiled out), so the estimate is the maximum-likelihood one; the fit reports the
log-likelihood, AIC, BIC (σ counted as a parameter), standard errors from the exact Hessian of −ℓ (casadi; with
a free delay from ``numdifftools``) and profile-likelihood, bootstrap or Wald 95 % intervals.

K and g enter only as the product g·K, so they cannot both be free.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .logs import LabLog

__all__ = ["DEFAULT_BOUNDS", "PARAMETERS", "FitResult", "PathModel", "fit_continuous", "gauss_newton_stderr",
           "log_speed", "omega_star_expr", "parse_free", "perceived_gain_alpha", "plot_fit", "vaf"]

#: Free-parameter short names -> reported names.
PARAMETERS = {"K": "K_s", "T_P": "T_P_s", "c": "c", "delay": "delay_s", "rate_gain": "rate_gain_per_s"}
#: Search bounds (lower, upper) of each free parameter, in its reported unit.
DEFAULT_BOUNDS = {"K": (0.05, 20.0), "T_P": (0.2, 5.0), "c": (0.0, 3.0), "delay": (0.0, 1.0),
                  "rate_gain": (0.05, 50.0)}


def parse_free(spec, allowed=tuple(PARAMETERS)) -> tuple[str, ...]:
    """Validated tuple of free-parameter names from ``"K,T_P,c"`` or a sequence.

    Parameters
    ----------
    spec : str or sequence of str or None
        Comma-separated names or a sequence; reported names (``K_s``) are accepted as aliases.
    allowed : tuple of str, optional
        The names that may be free (default: the keys of :data:`PARAMETERS`).

    Returns
    -------
    tuple of str
        Short names, in the given order; () for None.

    Raises
    ------
    ValueError
        For an unknown or repeated name, or an empty list.
    """
    if spec is None:
        return ()
    items = [s.strip() for s in (spec.split(",") if isinstance(spec, str) else spec)]
    items = [s for s in items if s]
    aliases = {v: k for k, v in PARAMETERS.items()}
    out = []
    for s in items:
        s = aliases.get(s, s)
        if s not in allowed:
            raise ValueError(f"free parameter {s!r} is not known; expected some of {list(allowed)}")
        if s in out:
            raise ValueError(f"free parameter {s!r} given twice")
        out.append(s)
    if not out:
        raise ValueError(f"no free parameters given; choose some of {list(allowed)}")
    return tuple(out)


@dataclass
class FitResult:
    """Estimates, standard errors, fit quality and the data behind a model fit.

    Parameters
    ----------
    model : str
        ``"continuous"`` or ``"intermittent"``.
    values : dict
        Reported name (``K_s``, ``T_P_s``, ``c``, ...) -> estimate or fixed value.
    stderr : dict
        Reported name -> standard error (NaN for fixed parameters).
    free : tuple
        Short names of the free parameters.
    vaf : float
        Variance accounted for by the model (see :func:`vaf`).
    n_samples : int
        Samples used.
    config : dict
        The ``SteeringConfig`` of the fixed values, as a dict.
    t_s, measured, predicted : numpy.ndarray, optional
        Times, measured and predicted signal of the residuals.
    derived : dict, optional
        Name -> (value, standard error) of derived quantities (``W_vis`` from c and α).
    quality : dict, optional
        Further quality measures and settings of the fit.
    notes : list, optional
        Warnings about the fit (parameters at bounds, non-identifiable quantities).
    likelihood : LikelihoodSummary, optional
        Observation model, log-likelihood, AIC/BIC, Hessian errors and intervals
        (:mod:`vvsteer.identification.likelihood`).
    ci : dict, optional
        Reported name -> (lower, upper) interval of each free (and derived) parameter.
    rate_prediction : tuple, optional
        (sample indices i, measured forward-difference rate δ̇_i [rad/s], the model's predicted rate [rad/s],
        times t_i [s]): the
        common ground on which :func:`vvsteer.identification.batch.compare_fits` compares models.
    """

    model: str
    values: dict
    stderr: dict
    free: tuple
    vaf: float
    n_samples: int
    config: dict
    t_s: np.ndarray = field(repr=False, default=None)
    measured: np.ndarray = field(repr=False, default=None)
    predicted: np.ndarray = field(repr=False, default=None)
    derived: dict = field(default_factory=dict)
    quality: dict = field(default_factory=dict)
    notes: list = field(default_factory=list)
    likelihood: object = field(repr=False, default=None)
    ci: dict = field(default_factory=dict)
    rate_prediction: tuple = field(repr=False, default=None)

    @property
    def loglik(self) -> float:
        """Maximised log-likelihood ℓ̂ of the observation model."""
        return self.likelihood.loglik

    @property
    def n_params(self) -> int:
        """Free parameters k, the residual σ's included."""
        return self.likelihood.n_params

    @property
    def aic(self) -> float:
        """AIC = 2k − 2ℓ̂."""
        return self.likelihood.criteria["aic"]

    @property
    def bic(self) -> float:
        """BIC = k·log n − 2ℓ̂."""
        return self.likelihood.criteria["bic"]

    @property
    def at_bound(self) -> tuple:
        """Reported names of the free parameters at a bound of the search (the CLI exits 3 on any)."""
        if self.likelihood is None:
            return ()
        return tuple("k" if n == "log_k" else n for n in self.likelihood.at_bound)  # k is fitted as log k

    @property
    def converged(self) -> bool:
        """Whether the optimiser converged to the maximum of the likelihood."""
        return bool(self.likelihood.converged) if self.likelihood is not None else True

    @property
    def residuals(self) -> np.ndarray:
        """Measured minus predicted signal."""
        return self.measured - self.predicted

    def to_json_dict(self) -> dict:
        """The fit as JSON-ready data (``fit.json`` of ``vvsteer fit``; non-finite numbers as None)."""
        def num(x):
            x = float(x)
            return x if math.isfinite(x) else None

        params = {n: {"value": num(self.values[n]), "stderr": num(self.stderr.get(n, float("nan"))),
                      "free": n in self.free_names} for n in self.values}
        for n, (v, s) in self.derived.items():
            params[n] = {"value": num(v), "stderr": num(s), "free": False, "derived": True}
        for n, iv in self.ci.items():
            if n in params:
                params[n]["ci"] = [num(iv[0]), num(iv[1])]
                params[n]["at_bound"] = n in self.at_bound
        lik = {}
        if self.likelihood is not None:
            L = self.likelihood
            lik = {"observation_model": L.description, "loglik": num(L.loglik), "n_params": int(L.n_params),
                   "n_obs": int(L.n_obs), **{k: num(v) for k, v in L.criteria.items()},
                   "sigma": {k: num(v) for k, v in L.sigma.items()}, "hessian": L.hessian, "ci_method": L.ci_method,
                   "ci_level": L.level, "converged": bool(L.converged), "at_bound": list(self.at_bound)}
        return {"model": self.model, "parameters": params, **lik, "vaf": num(self.vaf),
                "n_samples": int(self.n_samples),
                "quality": {k: num(v) if isinstance(v, (int, float, np.floating)) else v
                            for k, v in self.quality.items()},
                "notes": list(self.notes), "config": self.config}

    @property
    def free_names(self) -> tuple:
        """Reported names of the free parameters."""
        return tuple(PARAMETERS.get(f, f) for f in self.free)

    def plot(self, path=None, title=None):
        """Measured and predicted signal, residuals over time, residual histogram; saved atomically if ``path``."""
        return plot_fit(self, path, title)


def plot_fit(fit: FitResult, path=None, title=None):
    """Figure of a fit: measured and predicted signal, residuals over time, residual histogram.

    Parameters
    ----------
    fit : FitResult
        A continuous or intermittent fit.
    path : str or os.PathLike, optional
        Save the figure there, atomically, and close it.
    title : str, optional
        Title of the first panel (default: model, VAF and sample count).

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 1, figsize=(9, 8))
    cont = fit.model == "continuous"
    unit = "deg/s" if cont else "deg"
    style = {} if cont else {"marker": ".", "ms": 4}
    ax = axes[0]
    ax.plot(fit.t_s, np.degrees(fit.measured), color="0.5", lw=1,
            label="measured δ̇ (forward difference)" if cont else "g_j + P_p,j from the decomposed steering", **style)
    ax.plot(fit.t_s, np.degrees(fit.predicted), "C0", lw=1,
            label="model g·Δδ(t − τ)" if cont else "model Δδ = −K(c·r − ω*) at onsets", **style)
    ax.set_ylabel("steering rate (deg/s)" if cont else "Δδ at adjustment onsets (deg)")
    ax.legend(fontsize=8)
    n_txt = f"n = {fit.n_samples} samples" if cont else f"{fit.measured.size} adjustments"
    ax.set_title(title or f"{fit.model} fit: VAF = {fit.vaf:.3f}, {n_txt}")
    ax = axes[1]
    ax.plot(fit.t_s, np.degrees(fit.residuals), "C3", lw=0.8, **style)
    ax.axhline(0, color="k", lw=0.5)
    ax.set_ylabel(f"residual ({unit})")
    ax.set_xlabel("time (s)")
    ax = axes[2]
    ax.hist(np.degrees(fit.residuals), bins=60, color="C3", alpha=0.7)
    ax.set_xlabel(f"residual ({unit})")
    ax.set_ylabel("count")
    fig.tight_layout()
    if path is not None:
        from ..io import atomic_savefig

        atomic_savefig(fig, path, dpi=100)
        plt.close(fig)
    return fig


# ------------------------------------------------------------------------------------------- helpers

def default_config():
    """``SteeringConfig(driver="continuous")``: the paper's values for the parameters that are not free."""
    from vvsteer.model import SteeringConfig

    return SteeringConfig(driver="continuous")


def log_speed(log: LabLog, config) -> float:
    """Constant forward speed v [m/s]: the log's speed_m_s (within 5 % of its mean) or the config's.

    Parameters
    ----------
    log : LabLog
        The log.
    config : SteeringConfig
        Gives ``speed_m_s`` when the log has no speed column.

    Returns
    -------
    float
        v [m/s].

    Raises
    ------
    ValueError
        If the logged speed is not positive or not near constant.
    """
    if log.has("speed_m_s"):
        v = log["speed_m_s"]
        vm = float(np.mean(v))
        if vm <= 0:
            raise ValueError("column 'speed_m_s': mean speed must be positive")
        dev = np.abs(v - vm) / vm
        if np.any(dev > 0.05):
            i = int(np.flatnonzero(dev > 0.05)[0])
            raise ValueError(f"column 'speed_m_s', row {i}: speed {v[i]:.3f} m/s differs from the mean "
                             f"{vm:.3f} m/s by more than 5 %; the model assumes a constant speed")
        return vm
    return float(config.speed_m_s)


def perceived_gain_alpha(log: LabLog, config) -> float:
    """Motion scaling α of the log (constant alpha column) or of the config.

    Parameters
    ----------
    log : LabLog
        The log.
    config : SteeringConfig
        Gives ``alpha`` when the log has no alpha column.

    Returns
    -------
    float
        α [-].

    Raises
    ------
    ValueError
        If α changes within the log.
    """
    if log.has("alpha"):
        a = log["alpha"]
        if np.ptp(a) > 1e-9:
            i = int(np.flatnonzero(np.abs(a - a[0]) > 1e-9)[0])
            raise ValueError(f"column 'alpha', row {i}: α changes within the log ({a[0]} -> {a[i]}); fit "
                             "constant-α segments separately")
        return float(a[0])
    return float(config.alpha)


class PathModel:
    """The desired path y*(x) of a fit: the log's y_target_m against x_m, or the config's slalom.

    Parameters
    ----------
    log : LabLog
        The log.
    config : SteeringConfig
        Gives the slalom (amplitude A, cone spacing D: y* = A sin(πx/D), paper §2.1.1).
    source : {"auto", "log", "slalom"}, optional
        Where the path comes from; ``"auto"`` takes the log's if it has y_target_m.
    """

    def __init__(self, log: LabLog, config, source: str = "auto"):
        if source not in ("auto", "log", "slalom"):
            raise ValueError(f"path source must be 'auto', 'log' or 'slalom', got {source!r}")
        if source == "auto":
            source = "log" if log.has("y_target_m") else "slalom"
        self.source = source
        if source == "log":
            if not log.has("y_target_m"):
                raise ValueError("path source 'log' needs a y_target_m column (desired path at the vehicle's x)")
            x = log["x_m"]
            dx = np.diff(x)
            if np.any(dx <= 0):
                i = int(np.flatnonzero(dx <= 0)[0]) + 1
                raise ValueError(f"column 'x_m', row {i}: x must increase strictly to use y_target_m as the "
                                 "desired path y*(x); give a slalom spec instead (path source 'slalom')")
            self.x = np.asarray(x, float)
            self.y = np.asarray(log["y_target_m"], float)
            self.x_max = float(self.x[-1])
        else:
            if config.manoeuvre != "slalom":
                raise ValueError(f"path source 'slalom' needs config.manoeuvre='slalom', got {config.manoeuvre!r}")
            self.A = float(config.path_amplitude_m)
            self.D = float(config.cone_spacing_m)
            self.x_max = math.inf

    def numpy(self, x):
        """y*(x) [m] of an array of x [m]."""
        if self.source == "log":
            return np.interp(x, self.x, self.y)
        return self.A * np.sin(np.pi * np.asarray(x) / self.D)

    def casadi(self, x):
        """y*(x) [m] of a casadi column vector of x [m]."""
        import casadi as ca

        if self.source == "log":
            f = ca.interpolant("y_star", "linear", [self.x], self.y)
            n = x.shape[0]
            return f.map(n)(x.T).T
        return self.A * ca.sin(math.pi * x / self.D)


def omega_star_expr(lib, X, Y, psi, y_t, v, T_P, mode: str):
    """Desired yaw rate ω* [rad/s] (paper §2.1.3) for numpy arrays or casadi expressions.

    Parameters
    ----------
    lib : module
        ``numpy`` or ``casadi`` (provides ``cos``, ``sin``).
    X, Y, psi : array_like or casadi expression
        Vehicle position [m] and heading ψ [rad].
    y_t : array_like or casadi expression
        Desired lateral position y* at the preview point x + v·T_P [m].
    v : float
        Forward speed [m/s].
    T_P : float or casadi expression
        Preview time [s].
    mode : {"arc", "arc_small_angle"}
        The ``omega_star_mode``: the arc through the preview point, or its small-angle form.

    Returns
    -------
    array_like or casadi expression
        ω* [rad/s].
    """
    dxw = v * T_P
    dyw = y_t - Y
    if mode == "arc":
        c, s = lib.cos(psi), lib.sin(psi)
        dx = c * dxw + s * dyw
        dy = -s * dxw + c * dyw
        return 2.0 * v * dy / (dx * dx + dy * dy)
    if mode == "arc_small_angle":
        return 2.0 * (dyw - dxw * psi) / (v * T_P * T_P)
    raise ValueError(f"omega_star_mode {mode!r} is not supported by the fit; use 'arc' or 'arc_small_angle'")


def gauss_newton_stderr(J: np.ndarray, residuals: np.ndarray) -> tuple[np.ndarray, float]:
    """Gauss–Newton standard errors sqrt(diag(s²(JᵀJ)⁻¹)), s² = RSS/(n − p).

    Parameters
    ----------
    J : numpy.ndarray
        Residual Jacobian, shape (n, p).
    residuals : numpy.ndarray
        Residuals at the estimate, shape (n,).

    Returns
    -------
    stderr : numpy.ndarray
        Shape (p,); NaN where JᵀJ is singular (condition number above 1e14).
    s2 : float
        Residual variance s².
    """
    n, p = J.shape
    s2 = float(residuals @ residuals) / max(n - p, 1)
    JTJ = J.T @ J
    try:
        if np.linalg.cond(JTJ) > 1e14:
            raise np.linalg.LinAlgError
        cov = s2 * np.linalg.inv(JTJ)
        return np.sqrt(np.maximum(np.diag(cov), 0.0)), s2
    except np.linalg.LinAlgError:
        return np.full(p, np.nan), s2


def vaf(measured, predicted) -> float:
    """Variance accounted for: 1 − var(measured − predicted)/var(measured).

    Parameters
    ----------
    measured, predicted : array_like
        Signals of the same shape.

    Returns
    -------
    float
        VAF (1 for a perfect fit; NaN if ``measured`` is constant).
    """
    measured = np.asarray(measured)
    v = float(np.var(measured))
    return float("nan") if v == 0 else 1.0 - float(np.var(measured - np.asarray(predicted))) / v


# ----------------------------------------------------------------------------------------------- fit

def fit_continuous(log: LabLog, free=("K", "T_P", "c"), config=None, initial: dict | None = None,
                   bounds: dict | None = None, path: str = "auto", omega_star_mode: str | None = None,
                   t_range_s: tuple[float, float] | None = None, ci: str = "profile", level: float = 0.95,
                   n_boot: int = 200, seed: int = 0) -> FitResult:
    """Fit the continuous driver δ̇ = g·Δδ(t − τ), Δδ = −K(c·r − ω*) (paper §2.2, Eq. 1) to a log.

    Parameters
    ----------
    log : LabLog
        The log (uniformly sampled; read irregular logs with ``resample=True``).
    free : str or sequence of str, optional
        Free parameters: any of K (K [s]), T_P (T_P [s]), c (c [-]), delay (τ [s]), rate_gain (g [1/s]);
        not both K and rate_gain (only g·K is identifiable). Default K, T_P, c.
    config : SteeringConfig, optional
        Values of the parameters that are not free (default the paper's: K = 2.04 s, T_P = 1.8 s,
        c = W_vis + W_ves·α, τ = ΔT/2, g = 1/ΔT).
    initial : dict, optional
        Start values per free parameter (short names).
    bounds : dict, optional
        (lower, upper) per free parameter, overriding :data:`DEFAULT_BOUNDS`.
    path : {"auto", "log", "slalom"}, optional
        Desired path from the log's y_target_m, the config's slalom, or the log's if present.
    omega_star_mode : {"arc", "arc_small_angle"}, optional
        Default ``config.omega_star_mode``.
    t_range_s : (float, float), optional
        Use only samples with t in this range [s].
    ci : {"profile", "bootstrap", "wald", "none"}, optional
        Interval method (default profile likelihood; see :func:`vvsteer.identification.likelihood.analyse`).
    level : float, optional
        Coverage of the intervals (default 0.95).
    n_boot, seed : int, optional
        Resamples and seed of ``ci="bootstrap"`` (default 200, 0).

    Returns
    -------
    FitResult
        ``model="continuous"``; ``vaf`` is the VAF of the steering rate.

    Raises
    ------
    ValueError
        For bad free parameters or bounds, an unsupported ``omega_star_mode``, or a log too short.

    Examples
    --------
    >>> from vvsteer import SteeringConfig
    >>> from vvsteer.identification.logs import read_log
    >>> from vvsteer.identification.continuous import fit_continuous
    >>> log = read_log("out/run/timeseries.csv")  # doctest: +SKIP
    >>> fit = fit_continuous(log, "K,T_P,c", config=SteeringConfig(driver="continuous", alpha=0.6))  # doctest: +SKIP
    >>> fit.values["K_s"], fit.derived["W_vis"]  # doctest: +SKIP
    """
    import casadi as ca

    free = parse_free(free)
    if "K" in free and "rate_gain" in free:
        raise ValueError("free parameters K and rate_gain: only their product g·K is identifiable; fix one")
    config = config or default_config()
    mode = omega_star_mode or config.omega_star_mode
    if mode not in ("arc", "arc_small_angle"):
        raise ValueError(f"omega_star_mode {mode!r}: the fit supports 'arc' and 'arc_small_angle'")
    dt = log.dt_s
    if log.resampled is False and log.warnings:
        raise ValueError("the log's sampling is irregular; read it with resample=True for the fit")
    alpha = perceived_gain_alpha(log, config)
    v = log_speed(log, config)
    fixed = {"K": float(config.K_s), "T_P": float(config.T_P_s), "c": config.W_vis + (1 - config.W_vis) * alpha,
             "delay": config.delta_T_s / 2, "rate_gain": 1.0 / config.delta_T_s}
    start = dict(fixed)
    start.update(initial or {})
    bnds = dict(DEFAULT_BOUNDS)
    bnds.update(bounds or {})
    for f in free:
        lo, hi = bnds[f]
        if not lo < hi:
            raise ValueError(f"bounds for {f}: lower {lo} must be below upper {hi}")
        start[f] = min(max(start[f], lo), hi)
    pm = PathModel(log, config, path)

    t = log["t_s"]
    delta = log["steering_wheel_angle_rad"]
    n = t.size
    rate = np.diff(delta) / np.diff(t)  # forward difference at samples 0..n-2
    tau_max = bnds["delay"][1] if "delay" in free else fixed["delay"]
    T_P_max = bnds["T_P"][1] if "T_P" in free else start["T_P"]
    use = np.arange(n - 1)
    use = use[t[use] - t[0] >= tau_max - 1e-9]
    if pm.x_max < math.inf:
        use = use[log["x_m"][use] + v * T_P_max <= pm.x_max]
    if t_range_s is not None:
        use = use[(t[use] >= t_range_s[0]) & (t[use] <= t_range_s[1])]
    n_p = len(free)
    if use.size < max(20, 5 * n_p):
        raise ValueError(f"log too short for the continuous fit: {use.size} usable samples after the delay "
                         f"({tau_max:g} s) and preview ({T_P_max:g} s at {v:.2f} m/s) margins; need at least "
                         f"{max(20, 5 * n_p)}")

    # Inner problem: the non-delay parameters (casadi residuals and exact Jacobians, scipy least squares),
    # with the delayed states X, Y, ψ, r as inputs. A free delay τ is an outer bounded scalar search on the
    # inner optimum (profile likelihood); the states at t − τ come from cubic splines of the log (smooth in τ,
    # exact at the samples).
    from scipy import optimize
    from scipy.interpolate import CubicSpline

    inner = tuple(f for f in free if f != "delay")
    n_use = use.size
    tq = t[use]
    names4 = ("x_m", "y_m", "psi_rad", "yaw_rate_rad_s")
    splines = {c: CubicSpline(t, log[c]) for c in names4}

    def states_at(tau):
        if abs(tau / dt - round(tau / dt)) < 1e-9:  # on the grid: the logged samples themselves
            k = int(round(tau / dt))
            return np.concatenate([log[c][use - k] for c in names4])
        return np.concatenate([splines[c](tq - tau) for c in names4])

    def states_dtau(tau):
        return np.concatenate([-splines[c](tq - tau, 1) for c in names4])

    p = ca.MX.sym("p", len(inner))
    tau_sym = ca.MX.sym("tau")
    d = ca.MX.sym("d", 4 * n_use)
    X, Y, psi, r = (d[j * n_use:(j + 1) * n_use] for j in range(4))
    sym = {f: p[i] for i, f in enumerate(inner)}
    sym["delay"] = tau_sym
    val = {k: sym.get(k, fixed[k]) for k in PARAMETERS}
    y_t = pm.casadi(X + v * val["T_P"])
    om_star = omega_star_expr(ca, X, Y, psi, y_t, v, val["T_P"], mode)
    pred = val["rate_gain"] * (-val["K"] * (val["c"] * r - om_star))
    meas = ca.DM(rate[use])
    e = pred - meas
    lbx = [bnds[f][0] for f in inner]
    ubx = [bnds[f][1] for f in inner]
    stats = {"success": True, "return_status": "no inner parameters"}
    f_res = ca.Function("res", [p, d, tau_sym], [e, ca.jacobian(e, p)])
    x_start = [start[f] for f in inner]

    def solve_inner(tau, x0):
        """Gauss–Newton/trust-region least squares on casadi's residual and exact Jacobian."""
        nonlocal stats
        par = states_at(tau)
        if not inner:
            ev = np.asarray(f_res(np.zeros(0), par, tau)[0]).reshape(-1)
            return np.zeros(0), 0.5 * float(ev @ ev)
        sol = optimize.least_squares(lambda x: np.asarray(f_res(x, par, tau)[0]).reshape(-1), x0,
                                     jac=lambda x: np.asarray(f_res(x, par, tau)[1]), bounds=(lbx, ubx),
                                     method="trf", x_scale="jac", xtol=1e-12, ftol=1e-12, gtol=1e-12)
        stats = {"success": bool(sol.success), "return_status": str(sol.message)}
        return sol.x, 0.5 * float(sol.fun @ sol.fun)

    if "delay" in free:
        lo_t, hi_t = bnds["delay"]
        prof = optimize.minimize_scalar(lambda tau: solve_inner(tau, x_start)[1], bounds=(lo_t, hi_t), method="bounded",
                               options={"xatol": 1e-6})
        tau_hat = float(prof.x)
    else:
        tau_hat = fixed["delay"]
    p_inner, _ = solve_inner(tau_hat, x_start)

    # Observation model: rate residuals iid N(0, σ²), σ profiled out (docs/lab_logs.md). Predictions and their
    # Jacobian in the order of ``free``: casadi for the inner parameters, the chain rule through the spline
    # derivatives of the delayed states for τ.
    from .likelihood import GaussianBlocks, analyse

    ddir = ca.MX.sym("ddir", 4 * n_use)
    f_pred = ca.Function("pred_rate", [p, d, tau_sym], [pred])
    f_jac = ca.Function("pred_jac", [p, d, tau_sym], [ca.jacobian(pred, p)])
    f_jtau = ca.Function("jtau", [p, d, tau_sym, ddir], [ca.jacobian(pred, tau_sym) + ca.jtimes(pred, d, ddir)])
    i_delay = free.index("delay") if "delay" in free else None
    i_inner = [free.index(f) for f in inner]

    def split(theta):
        theta = np.asarray(theta, float)
        return theta[i_inner], (float(theta[i_delay]) if i_delay is not None else tau_hat)

    def predict(theta):
        pin, tau = split(theta)
        return [np.asarray(f_pred(pin, states_at(tau), tau)).reshape(-1)]

    def jacobian(theta):
        pin, tau = split(theta)
        par = states_at(tau)
        J = np.zeros((n_use, len(free)))
        if inner:
            J[:, i_inner] = np.asarray(f_jac(pin, par, tau)).reshape(n_use, -1)
        if i_delay is not None:
            J[:, i_delay] = np.asarray(f_jtau(pin, par, tau, states_dtau(tau))).reshape(-1)
        return J

    exact = None
    if i_delay is None and inner:  # −ℓ = n/2·log(RSS/n) + const: its exact Hessian from casadi's of RSS
        y_sym = ca.MX.sym("y", n_use)
        rss = ca.sumsqr(y_sym - pred)
        f_h = ca.Function("rss_hess", [p, d, y_sym], [rss, ca.gradient(rss, p), ca.hessian(rss, p)[0]])
        par_hat = states_at(tau_hat)

        def exact(theta, observed):
            R, g_, H_ = (np.asarray(v, float) for v in f_h(np.asarray(theta, float), par_hat, observed[0]))
            R = float(R.item())
            g_ = g_.reshape(-1, 1)
            return n_use / (2 * R) * H_ - n_use / (2 * R * R) * (g_ @ g_.T)

    phat0 = np.array([tau_hat if f == "delay" else p_inner[inner.index(f)] for f in free], float)
    blocks = GaussianBlocks(
        names=tuple(PARAMETERS[f] for f in free), theta=phat0, lower=np.array([bnds[f][0] for f in free], float),
        upper=np.array([bnds[f][1] for f in free], float), predict=predict, observed=[rate[use].copy()],
        block_names=("steering_rate_rad_s",), jacobian=jacobian, exact_hessian=exact,
        description="steering rate: forward-difference δ̇ [rad/s] = g·Δδ(t − τ) + e, e iid N(0, σ²), σ fitted")
    lik = analyse(blocks, ci=ci, level=level, n_boot=n_boot, seed=seed)
    phat = lik.theta
    se = lik.stderr
    pr = predict(phat)[0]
    res = rate[use] - pr
    s2 = float(res @ res) / max(n_use - len(free), 1)
    notes = list(lik.notes)
    if not stats.get("success", False) and not any(n.startswith("optimizer:") for n in notes):
        notes.append(f"optimizer: {stats.get('return_status')}")
    values, stderr, cis = {}, {}, {}
    for k, name in PARAMETERS.items():
        if k in free:
            i = free.index(k)
            values[name], stderr[name] = float(phat[i]), float(se[i])
            cis[name] = (float(lik.ci[i, 0]), float(lik.ci[i, 1]))
        else:
            values[name], stderr[name] = float(fixed[k]), float("nan")
    derived = {}
    if "c" in free and abs(1 - alpha) > 1e-9:
        i = free.index("c")
        derived["W_vis"] = ((phat[i] - alpha) / (1 - alpha), se[i] / abs(1 - alpha))
        cis["W_vis"] = tuple(sorted((float((lik.ci[i, 0] - alpha) / (1 - alpha)),
                                     float((lik.ci[i, 1] - alpha) / (1 - alpha)))))
    elif "c" in free:
        notes.append("alpha = 1 (from the log's alpha column, or --alpha/--config, default 1): c = W_vis + W_ves = 1 "
                     "for any W_vis, so W_vis is not identifiable")
    # open-loop angle reconstruction from the first used sample, for a second quality figure
    ang = delta[use[0]] + np.concatenate(([0.0], np.cumsum(pr[:-1] * np.diff(t[use]))))
    quality = {"vaf_rate": vaf(rate[use], pr), "vaf_angle_open_loop": vaf(delta[use], ang),
               "residual_std_rad_s": math.sqrt(s2), "optimizer_status": str(stats.get("return_status")),
               "alpha": alpha, "speed_m_s": v, "path_source": pm.source, "omega_star_mode": mode}
    cfg = config.to_dict() if hasattr(config, "to_dict") else dict(config)
    return FitResult(model="continuous", values=values, stderr=stderr, free=free, vaf=quality["vaf_rate"],
                     n_samples=int(use.size), config=cfg, t_s=t[use], measured=rate[use], predicted=pr,
                     derived=derived, quality=quality, notes=notes, likelihood=lik, ci=cis,
                     rate_prediction=(use.copy(), rate[use].copy(), pr.copy(), t[use].copy()))
