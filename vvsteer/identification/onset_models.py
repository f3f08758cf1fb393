"""A family of accumulator models of steering-onset times, fitted by maximum likelihood and compared.

Every model is "onset T = non-decision time + first passage of an evidence accumulator to a threshold" and differs
only in how the first-passage (decision-time) distribution G(τ) is produced:

- ``wald``: constant drift k·h, one threshold at 1, noise σ (continuous; the shifted-Wald of :mod:`.onsets`).
- ``discrete_<input>``: the model's own discrete accumulator (paper §2.1.2; docs/model.md)
  A_i = A_{i−1} + k θ_i Δt + σ√Δt n_i, threshold 1, Δt = 0.01 s, fed θ(t) = the heading offset (``constant``), the
  egocentric visual angle or the corrected visual angle of ``TrackSim*.csv``; the project's exact discrete
  first-passage solver (:func:`.onsets.first_passage_cdf`) gives G. This is the reference.
- ``ddm_egocentric`` (PyDDM, Fokker–Planck on a grid): dA = k θ_ego(t) dt + σ dW between the two thresholds ±1 of
  the model (a first steering in either direction is an onset), the continuous counterpart of
  ``discrete_egocentric``;
- ``leaky``: dA = (k θ_ego(t) − λ A) dt + σ dW (leak λ ≥ 0);
- ``gated``: dA = k max(θ_ego(t) − ε₀, 0) dt + σ dW (gate ε₀ ≥ 0, rad);
- ``collapsing``: thresholds ±exp(−t/τ_b) (a collapsing bound, time constant τ_b);
- ``t0_spread``: ``ddm_egocentric`` with a between-trial uniform spread of the non-decision time, width s_t0;
- ``collapsing_t0_spread``: both.

**Observation model** (all models). Non-decision time: T = t0 + τ (or t0 + u + τ, u ~ U(−s_t0/2, s_t0/2)), applied
here to G by interpolation (so the likelihood is smooth in t0). Onsets are quantised to the 60 Hz frames, so a trial
at frame time t_j contributes P(t_j − b/2 < T ≤ t_j + b/2), b = 1/60 s. Early (anticipatory) responses are excluded
from the data (``EarlyResponses`` = TRUE, exactly the onsets ≤ 0.150 s), so the likelihood is conditioned on
T > c, c = 0.150 s + b/2, and on a passage within the solver's 2-s decision window (a "no onset" outcome no trial
has; the latest onset in the data is 1.75 s), mixed with a fixed 0.5 % of "lapse" onsets uniform on (c, 2 s]
(:data:`LAPSE`; it keeps single far-tail trials from dominating where the numerical densities are below their
accuracy): log L = Σ_j log[(1 − ε)(F(t_j + b/2) − F(t_j − b/2)) / (F(∞) − F(c)) + ε b / (2 s − c)]. The predicted quantiles and means are
those of the same truncated distribution, so they compare with the observed statistics after the exclusion.

Estimates maximise log L (Nelder–Mead, then Nelder–Mead restarted in coordinates whitened by the local Hessian;
log coordinates for the positive scale parameters, and t0 − s_t0/2 in place of t0 for a t0 spread);
standard errors are those of the observed information (``numdifftools`` Hessian of −log L at the estimate, delta
method back to the natural units); 95 % intervals are Wald intervals in the fitted coordinates (asymmetric in natural
units for log-coordinates) or, with ``ci="profile"``, profile-likelihood intervals (−2 Δlog L = 3.84), or, with
``ci="bootstrap"``, nonparametric bootstrap percentile intervals (:func:`bootstrap_ci`: trials resampled with
replacement within each heading, each resample refitted from the estimate). Parameters within 10⁻³ (fitted
coordinates) of a bound are flagged and get no standard error; at a lower bound 0 of the non-decision time, leak or
gate, the others' errors come from the Hessian of the likelihood extended below the bound, and the bounded parameter
gets a one-sided interval.
"""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy import optimize, stats

from .onsets import OnsetData, _smooth_cdf, first_passage_cdf, load_tracksim

__all__ = ["FRAME_S", "LAPSE", "MODEL_NAMES", "PROFILE_CI_MODELS", "ModelFit", "OnsetModel", "Param", "bootstrap_ci",
           "build_models", "comparison_table", "default_ci", "fit_model", "interval_coverage", "loglik", "meets_goal",
           "observed_summary", "predicted_summary", "simulate_onsets", "truncation_s"]

#: Frame period of the onset data [s] (60 Hz).
FRAME_S = 1.0 / 60.0
#: Decision-time window of the numerical solvers [s].
T_DUR_S = 2.0
#: The models :func:`build_models` can make, in the order they are reported.
MODEL_NAMES = ("wald", "discrete_constant", "discrete_egocentric", "discrete_corrected", "ddm_egocentric", "leaky",
               "gated", "collapsing", "t0_spread", "collapsing_t0_spread")
_INPUT_FILES = {"egocentric": "TrackSimEgoVisAngle.csv", "corrected": "TrackSimVisAngleCorrected.csv"}


@dataclass(frozen=True)
class Param:
    """A free parameter: name (with unit suffix), bounds in natural units, start, and whether it is fitted in log."""

    name: str
    lower: float
    upper: float
    start: float
    log: bool = False

    def to_x(self, v):
        return math.log(v) if self.log else float(v)

    def from_x(self, x):
        return math.exp(x) if self.log else float(x)

    @property
    def x_bounds(self):
        return (self.to_x(self.lower), self.to_x(self.upper))


@dataclass
class OnsetModel:
    """One accumulator model: its parameters and its decision-time CDF G(τ) per heading.

    Parameters
    ----------
    name : str
        Model name (:data:`MODEL_NAMES`).
    description : str
        The process and the solver, in words.
    params : tuple of Param
        Free parameters; ``t0_s`` (and ``st0_s`` for a t0 spread) are the non-decision parameters.
    decision_cdf : callable
        ``(values: dict, heading_deg: float) -> (tau_s, G)``: the first-passage CDF on a grid τ (s) from 0.
    engine : str
        What computes G (``scipy.stats.invgauss``, ``first_passage_cdf``, ``pyddm``).
    smooth : bool, optional
        Interpolate G between its grid points by a monotone cubic (PCHIP) instead of linearly (default False):
        for the discrete accumulator's 10-ms grid, where linear interpolation puts a kink in the likelihood at
        every grid crossing of a frame edge − t0.
    """

    name: str
    description: str
    params: tuple
    decision_cdf: object
    engine: str
    smooth: bool = False

    @property
    def names(self):
        return tuple(p.name for p in self.params)

    def onset_cdf(self, values: dict, heading_deg: float):
        """The onset CDF F(t) = P(T ≤ t) as a callable of t [s] (non-decision time applied to G)."""
        tau, G = self.decision_cdf(values, heading_deg)
        t0 = values["t0_s"]
        st0 = values.get("st0_s", 0.0)
        if st0 <= 1e-9:
            if self.smooth:
                F = _smooth_cdf(G, float(tau[1] - tau[0]))
                return lambda t: F(np.asarray(t, float) - t0)
            return lambda t: np.interp(np.asarray(t, float) - t0, tau, G, left=0.0, right=G[-1])
        # uniform spread of t0 on [t0 − s/2, t0 + s/2]: F(t) = (H(t − t0 + s/2) − H(t − t0 − s/2)) / s, H = ∫G
        dtau = np.diff(tau)
        H = np.concatenate(([0.0], np.cumsum(0.5 * (G[1:] + G[:-1]) * dtau)))

        def Hx(u):
            u = np.asarray(u, float)
            inside = np.interp(u, tau, H, left=0.0)
            return np.where(u > tau[-1], H[-1] + G[-1] * (u - tau[-1]), inside)
        return lambda t: (Hx(np.asarray(t, float) - t0 + st0 / 2) - Hx(np.asarray(t, float) - t0 - st0 / 2)) / st0


@dataclass
class ModelFit:
    """Maximum-likelihood fit of one :class:`OnsetModel`.

    Parameters
    ----------
    name : str
        The model.
    values, stderr : dict
        Parameter -> estimate, standard error (NaN at a bound or with a non-positive-definite Hessian).
    ci : dict
        Parameter -> [lower, upper] 95 % interval (None where not available).
    at_bound : dict
        Parameter -> whether the estimate is at a bound.
    loglik : float
        log L at the estimate (the truncated, frame-binned likelihood of the module docstring).
    n_params, n_trials : int
        Free parameters and trials.
    converged : bool
        Whether an optimiser reported success.
    ci_method : str
        ``"wald"``, ``"profile"``, ``"bootstrap"`` or ``"none"``.
    group : str
        ``"pooled"`` or ``"participant N"``.
    predicted : dict
        :func:`predicted_summary` at the estimate.
    profile_deviance : dict
        Parameter -> profile deviance D at the values of ``fit_model(profile_at=…)`` (the value lies in the 95 %
        profile interval when D ≤ 3.84).
    """

    name: str
    values: dict
    stderr: dict
    ci: dict
    at_bound: dict
    loglik: float
    n_params: int
    n_trials: int
    converged: bool
    ci_method: str
    group: str = "pooled"
    predicted: dict = field(default_factory=dict)
    profile_deviance: dict = field(default_factory=dict)

    @property
    def aic(self):
        return 2 * self.n_params - 2 * self.loglik

    @property
    def bic(self):
        return self.n_params * math.log(self.n_trials) - 2 * self.loglik

    def to_dict(self) -> dict:
        """JSON-ready: name, n_params, loglik, aic, bic, parameters {p: value, stderr, ci, at_bound}, predicted."""
        def num(x):
            return None if x is None or not math.isfinite(x) else float(x)
        return {"name": self.name, "group": self.group, "n_params": self.n_params, "n_trials": self.n_trials,
                "loglik": self.loglik, "aic": self.aic, "bic": self.bic, "converged": self.converged,
                "ci_method": self.ci_method,
                "parameters": {p: {"value": self.values[p], "stderr": num(self.stderr[p]),
                                   "ci": None if self.ci[p] is None else [num(c) for c in self.ci[p]],
                                   "at_bound": self.at_bound[p]} for p in self.values},
                "predicted": self.predicted}


# ------------------------------------------------------------------------------------------------ the models

def _wald_G(values, h_deg):
    tau = np.linspace(0.0, T_DUR_S, 2001)
    k, s = values["k_per_rad_s"], values["sigma_per_sqrt_s"]
    v = k * math.radians(h_deg)
    return tau, stats.invgauss(mu=s**2 / v, scale=1.0 / s**2).cdf(tau)


def _discrete_G(inputs, dt_s=0.01):
    n = int(round(T_DUR_S / dt_s))
    tg = np.arange(n) * dt_s
    res = {h: (np.interp(tg, inputs[0], inputs[1][h]) if inputs[1] is not None else np.full(n, math.radians(h)))
           for h in (inputs[2])}

    def G(values, h_deg):
        cdf = first_passage_cdf(values["k_per_rad_s"] * res[h_deg], values["sigma_per_sqrt_s"], dt_s)
        return np.arange(cdf.size) * dt_s, cdf
    return G


def _pyddm_G(kind, t_in, theta, headings, dx=0.01, dt=0.002, via_model=False):
    """G from PyDDM (implicit Fokker–Planck on a grid, PyDDM's compiled solver), two thresholds ±B(t), start 0; an
    onset is a passage of either threshold (so G is the sum of both first-passage densities). With dt = 5 ms the
    log-likelihood of the 6,000 onsets is rough at the 1-unit level between nearby σ; 2 ms makes it smooth.

    ``Model.solve`` evaluates the drift and the bound through Python calls per time step (60–70 % of its time
    here); by default the same arrays are computed vectorised and passed to the compiled solver that ``solve`` calls
    (``pyddm.csolve.implicit_time``), which gives the same G (tested) 2.4–3 times faster. ``via_model=True`` solves
    through ``Model.solve``."""
    import pyddm

    inputs = {h: theta[h] for h in headings}
    memo = {h: {} for h in headings}  # θ(t) at the solver's time steps, the same for every likelihood evaluation

    def ego(h, t):
        known = memo[h]
        if t not in known:
            known[t] = float(np.interp(t, t_in, inputs[h]))
        return known[t]
    drift = {"plain": lambda k, h, t: k * ego(h, t),
             "leaky": lambda k, lam, h, t, x: k * ego(h, t) - lam * x,
             "gated": lambda k, eps0, h, t: k * max(ego(h, t) - eps0, 0.0),
             "collapsing": lambda k, h, t: k * ego(h, t)}[kind]
    params = {"k": (1.0, 5000.0), "s": (0.05, 20.0)}
    if kind == "leaky":
        params["lam"] = (0.0, 50.0)
    if kind == "gated":
        params["eps0"] = (0.0, 0.05)
    bound = 1.0
    if kind == "collapsing":
        params["taub"] = (0.01, 100.0)
        bound = lambda taub, t: math.exp(-t / taub)  # noqa: E731
    model = pyddm.gddm(drift=drift, noise="s", bound=bound, nondecision=0, mixture_coef=0, parameters=params,
                       conditions=["h"], dx=dx, dt=dt, T_dur=T_DUR_S)
    order = model.get_model_parameter_names()
    key = {"k": "k_per_rad_s", "noise": "sigma_per_sqrt_s", "s": "sigma_per_sqrt_s", "lam": "leak_per_s",
           "eps0": "gate_rad", "taub": "bound_tau_s"}
    tau = model.t_domain()

    def G_model(values, h_deg):
        model.set_model_parameters([values[key[n]] for n in order])
        sol = model.solve({"h": h_deg})
        # the density can dip below zero by ~1e-6 in the far tail: clip, so G is monotone
        pdf = np.maximum(sol.pdf("correct") + sol.pdf("error"), 0.0)
        return tau, np.clip(np.cumsum(pdf) * dt, 0.0, 1.0)
    if via_model:
        return G_model

    try:
        from pyddm import csolve
    except ImportError:  # a PyDDM without its compiled solver
        return G_model

    th = {h: np.interp(tau, t_in, inputs[h]) for h in headings}  # = ego(h, t) at every t of the solver
    B0 = 1.0  # B(0) = max B(t): the grid spans ±1 for every kind
    x = np.arange(-B0, B0 + 0.1 * dx, dx)  # PyDDM's x domain
    ic = np.zeros(x.size)
    ic[x.size // 2] = 1.0  # point source at 0 (PyDDM's default initial condition)

    def G(values, h_deg):
        k, s = values["k_per_rad_s"], values["sigma_per_sqrt_s"]
        if kind == "leaky":
            mu, mutype = (k * th[h_deg][:, None] - values["leak_per_s"] * x[None, :]).ravel(), 3
        elif kind == "gated":
            mu, mutype = k * np.maximum(th[h_deg] - values["gate_rad"], 0.0), 1
        else:
            mu, mutype = k * th[h_deg], 1
        if kind == "collapsing":
            taub = values["bound_tau_s"]
            b, btype = np.exp(-tau / taub), 1
        else:
            b, btype = np.array([1.0]), 0
        res = csolve.implicit_time(mu, mutype, np.array([float(s)]), 0, b, btype, ic, T_DUR_S, dt, dx, tau.size)
        up, lo = res[0] * dt, res[1] * dt
        pdf = np.maximum(np.maximum(up, 0.0) / dt + np.maximum(lo, 0.0) / dt, 0.0)
        return tau, np.clip(np.cumsum(pdf) * dt, 0.0, 1.0)

    # the compiled solver's calling convention is PyDDM's internal one: check it against Model.solve once
    probe = {"k_per_rad_s": 120.0, "sigma_per_sqrt_s": 0.9, "leak_per_s": 0.5, "gate_rad": 0.002, "bound_tau_s": 1.0}
    try:
        same = np.allclose(G(probe, headings[0])[1], G_model(probe, headings[0])[1], rtol=0, atol=1e-10)
    except (TypeError, ValueError, IndexError):
        same = False
    if not same:
        warnings.warn(f"this PyDDM's compiled solver does not match Model.solve for the {kind!r} onset model; "
                      "solving through Model.solve (slower)", RuntimeWarning, stacklevel=2)
        return G_model
    return G


def build_models(names=None, data_dir: str | Path | None = None, headings_deg=(1.0, 2.0)) -> dict:
    """Make the requested models (default all of :data:`MODEL_NAMES` whose inputs are available).

    Parameters
    ----------
    names : sequence of str, optional
        Models to build.
    data_dir : str or pathlib.Path, optional
        Folder with ``TrackSimEgoVisAngle.csv`` and ``TrackSimVisAngleCorrected.csv`` (the perceptual inputs θ(t),
        degrees at 60 Hz); without it only ``wald`` and ``discrete_constant`` can be built.
    headings_deg : sequence of float, optional
        Heading offsets of the data [deg].

    Returns
    -------
    dict of str to OnsetModel
        In :data:`MODEL_NAMES` order.

    Raises
    ------
    ValueError
        For an unknown name, or a model whose input file is missing.
    """
    want = list(MODEL_NAMES) if names is None else list(names)
    unknown = [n for n in want if n not in MODEL_NAMES]
    if unknown:
        raise ValueError(f"unknown onset model(s) {unknown}; choose from {list(MODEL_NAMES)}")
    headings = tuple(float(h) for h in headings_deg)
    inputs = {}
    for key, fname in _INPUT_FILES.items():
        if data_dir is not None and (Path(data_dir) / fname).is_file():
            inputs[key] = load_tracksim(Path(data_dir) / fname)
    t0 = Param("t0_s", 0.0, 0.5, 0.10)
    k = Param("k_per_rad_s", 1.0, 5000.0, 120.0, log=True)
    s = Param("sigma_per_sqrt_s", 0.05, 20.0, 0.9, log=True)
    st0 = Param("st0_s", 0.0, 0.3, 0.08)
    out = {}
    for n in MODEL_NAMES:
        if n not in want:
            continue
        needs = "corrected" if n == "discrete_corrected" else (
            None if n in ("wald", "discrete_constant") else "egocentric")
        if needs and needs not in inputs:
            raise ValueError(f"model {n!r} needs {_INPUT_FILES[needs]} beside the onset file")
        if n == "wald":
            out[n] = OnsetModel(n, "dA = k·h dt + σ dW, one threshold 1 (shifted Wald)", (k, s, t0), _wald_G,
                                "scipy.stats.invgauss")
        elif n.startswith("discrete_"):
            src = n.split("_", 1)[1]
            inp = (None, None, headings) if src == "constant" else (*inputs[src], headings)
            label = {"constant": "θ = h", "egocentric": "θ = egocentric visual angle",
                     "corrected": "θ = corrected visual angle"}[src]
            kk = Param("k_per_rad_s", 1.0, 5000.0, 500.0 if src == "corrected" else 120.0, log=True)
            out[n] = OnsetModel(n, f"discrete accumulator A_i = A_(i−1) + kθ_iΔt + σ√Δt n_i, Δt = 0.01 s, {label}",
                                (kk, s, t0), _discrete_G(inp), "vvsteer first_passage_cdf", smooth=True)
        else:
            t_in, theta = inputs["egocentric"]
            kind = {"ddm_egocentric": "plain", "leaky": "leaky", "gated": "gated", "collapsing": "collapsing",
                    "t0_spread": "plain", "collapsing_t0_spread": "collapsing"}[n]
            extra = {"plain": (), "leaky": (Param("leak_per_s", 0.0, 50.0, 1.0),),
                     "gated": (Param("gate_rad", 0.0, 0.05, 0.002),),
                     "collapsing": (Param("bound_tau_s", 0.01, 100.0, 1.0, log=True),)}[kind]
            ps = (k, s, *extra, t0) + ((st0,) if n.endswith("t0_spread") else ())
            desc = {"plain": "dA = kθ_ego(t) dt + σ dW, thresholds ±1",
                    "leaky": "dA = (kθ_ego(t) − λA) dt + σ dW, thresholds ±1",
                    "gated": "dA = k·max(θ_ego(t) − ε₀, 0) dt + σ dW, thresholds ±1",
                    "collapsing": "dA = kθ_ego(t) dt + σ dW, thresholds ±exp(−t/τ_b)"}[kind]
            if n.endswith("t0_spread"):
                desc += ", t0 ~ U(t0 − s_t0/2, t0 + s_t0/2)"
            out[n] = OnsetModel(n, desc, ps, _pyddm_G(kind, t_in, theta, headings), "pyddm")
    return out


# --------------------------------------------------------------------------------------------- likelihood

def _cells(data: OnsetData):
    """(heading_deg, frame index j, count) cells of the binned data."""
    h = np.round(np.degrees(data.heading_rad), 6)
    j = np.round(np.asarray(data.onset_s) / FRAME_S).astype(int)
    out = {}
    for hl in sorted(set(h.tolist())):
        jj, cnt = np.unique(j[h == hl], return_counts=True)
        out[hl] = (jj, cnt)
    return out


def truncation_s(data: OnsetData) -> float:
    """Left truncation point c of the likelihood [s]: half a frame above the latest excluded early response
    (0.150 s in the published data), 0 when nothing was excluded."""
    if data.n_excluded_early == 0:
        return 0.0
    return 0.150 + FRAME_S / 2


#: Parameters whose lower bound 0 the models extend smoothly below (shifts and rates that stay computable), used for
#: the standard errors of a fit on that bound (:func:`fit_model`).
_EXTENDS_BELOW_ZERO = ("t0_s", "leak_per_s", "gate_rad")

#: Interval method per model whose 95 % intervals covered the truth at about the nominal rate in the coverage
#: measurement of docs/real_data.md §2c (50 simulated data sets with the real design): Wald intervals unless listed.
#: The Wald intervals of these models covered 54–82 % there, their profile-likelihood intervals 88–100 %.
PROFILE_CI_MODELS = ("discrete_corrected", "leaky", "collapsing")


def default_ci(name: str) -> str:
    """The interval method of model ``name`` whose coverage was measured nominal: ``"profile"`` for
    :data:`PROFILE_CI_MODELS`, ``"wald"`` otherwise (``vvsteer onsets --ci auto``)."""
    return "profile" if name in PROFILE_CI_MODELS else "wald"


#: Fixed probability of a "lapse" trial, an onset uniform on (c, 2 s] unrelated to the accumulator (not fitted).
#: It bounds the cost of single far-tail trials whose model probability is below the solvers' accuracy (~1e-6).
LAPSE = 0.005


def loglik(model: OnsetModel, values: dict, cells: dict, c_s: float) -> float:
    """log L of binned onsets under ``model`` (module docstring), conditioned on T > c_s, with the fixed
    :data:`LAPSE` mixture."""
    total = 0.0
    u = LAPSE * FRAME_S / (T_DUR_S - c_s)
    for hl, (jj, cnt) in cells.items():
        F = model.onset_cdf(values, hl)
        lo, hi = F((jj - 0.5) * FRAME_S), F((jj + 0.5) * FRAME_S)
        p = hi - lo
        # conditioned on c_s < T and on a passage within the solver window (the data have no "no onset" trials)
        norm = float(F(T_DUR_S + 10.0)) - (float(F(c_s)) if c_s > 0 else 0.0)
        p = (1.0 - LAPSE) * np.maximum(p, 0.0) / max(norm, 1e-300) + u
        total += float(np.sum(cnt * np.log(p)))
    return total


# ------------------------------------------------------------------------------------------------ fitting

def _spread_index(model):
    """(index of t0_s, index of st0_s) for a model with a t0 spread, else None."""
    names = model.names
    return (names.index("t0_s"), names.index("st0_s")) if "st0_s" in names else None


def _x_of(model, values):
    """Fitted coordinates: log for scale parameters; with a t0 spread, t0 is replaced by the earliest
    non-decision time t0 − s_t0/2 (so the constraint t0 − s_t0/2 ≥ 0 is a plain bound)."""
    x = np.array([p.to_x(values[p.name]) for p in model.params])
    sp = _spread_index(model)
    if sp:
        x[sp[0]] = values["t0_s"] - values["st0_s"] / 2
    return x


def _values_of(model, x):
    v = {p.name: p.from_x(xi) for p, xi in zip(model.params, x)}
    if _spread_index(model):
        v["t0_s"] = v["t0_s"] + v["st0_s"] / 2
    return v


def _jacobian(model, x):
    """d(natural values)/d(fitted coordinates) at x (the delta method's matrix)."""
    J = np.diag([math.exp(xi) if p.log else 1.0 for p, xi in zip(model.params, x)])
    sp = _spread_index(model)
    if sp:
        J[sp[0], sp[1]] = 0.5
    return J


def fit_model(model: OnsetModel, data: OnsetData, ci: str = "wald", start: dict | None = None,
              group: str = "pooled", maxiter: int = 400, n_boot: int = 200, seed: int = 0,
              n_jobs: int | None = 1, polish: int = 3, profile_at: dict | None = None, progress: bool = True,
              _hessian: bool = True) -> ModelFit:
    """Maximum-likelihood fit of ``model`` to the onsets, with standard errors and 95 % intervals.

    Parameters
    ----------
    model : OnsetModel
        From :func:`build_models`.
    data : OnsetData
        Trials (from :func:`.onsets.load_onsets`; the exclusion it records sets the truncation).
    ci : {"wald", "profile", "bootstrap", "none"}, optional
        Interval method (module docstring).
    start : dict, optional
        Starting values (natural units); default each parameter's start.
    group : str, optional
        Label.
    maxiter : int, optional
        Nelder–Mead iteration cap of the first search (from ``start``).
    n_boot, seed, n_jobs : int, optional
        Resamples B, seed and parallel refits of ``ci="bootstrap"`` (:func:`bootstrap_ci`; default 200, 0, 1).
    polish : int, optional
        Maximum number of Nelder–Mead restarts in Hessian-whitened coordinates after the first search (default 3;
        they stop when one gains less than 0.01 in log L).
    profile_at : dict, optional
        Parameter -> value (natural units) at which to evaluate that parameter's profile deviance (stored in
        ``profile_deviance``; :func:`interval_coverage` measures the profile intervals' coverage with it).
    progress : bool, optional
        Progress bar of the bootstrap refits (default True).

    Returns
    -------
    ModelFit
        With ``predicted`` filled by :func:`predicted_summary`.
    """
    if ci not in ("wald", "profile", "bootstrap", "none"):
        raise ValueError(f"ci must be 'wald', 'profile', 'bootstrap' or 'none', got {ci!r}")
    cells = _cells(data)
    c_s = truncation_s(data)
    params = list(model.params)
    names = model.names
    sp = _spread_index(model)
    # The earliest non-decision time (t0, or t0 − s_t0/2 with a spread) keeps t0's own bounds [0, 0.5 s]. A bound at
    # the data's earliest onset trapped the search: beyond a bound the clipped likelihood is flat, and for t0_spread
    # at its real-data estimate 14 of 150 simulated fits stopped there, 19–38 log-L units below the optimum inside.
    xb = [p.x_bounds for p in params]
    lo, hi = np.array([b[0] for b in xb]), np.array([b[1] for b in xb])
    vals0 = {p.name: p.start for p in params}
    vals0.update(start or {})
    x0 = np.clip(_x_of(model, vals0), lo + 1e-6, hi - 1e-6)

    def nll(x):
        return -loglik(model, _values_of(model, np.clip(x, lo, hi)), cells, c_s)

    steps = np.array([0.1 if p.log else (0.01 if p.name.endswith("_s") else 0.1 * (p.upper - p.lower))
                      for p in params])
    # Nelder–Mead from the start (robust from a poor start; steps of ~10 %, 0.01 s for times) ...
    simplex = np.vstack([x0, x0 + np.diag(np.where(x0 + steps <= hi, steps, -steps))])
    r = optimize.minimize(nll, x0, method="Nelder-Mead",
                          options={"xatol": 1e-4, "fatol": 1e-2, "maxiter": maxiter, "maxfev": 2 * maxiter,
                                   "initial_simplex": simplex})
    xhat, f_best, converged = np.clip(r.x, lo, hi), float(r.fun), bool(r.success)
    # ... then restarted in coordinates whitened by the local Hessian, where the long, narrow ridges of these
    # likelihoods (k, σ, τ_b and t0 trade off) are round: a simplex in the original coordinates collapses across
    # such a ridge and stops short of the optimum. Gradient-based polishing does not help: finite-difference
    # gradients of the solvers' slightly rough likelihoods are mostly noise.
    for _ in range(polish):
        Hm = _numerical_hessian(nll, xhat, np.arange(xhat.size), params, lo, hi)
        if Hm is None:
            break
        x_new, f_new, ok = _whitened_search(nll, xhat, Hm, lo, hi)
        gain = f_best - f_new
        if gain > 0:
            xhat, f_best, converged = x_new, f_new, converged or ok
        if gain < 0.01:
            break
    f_hat = f_best  # −log L at x̂ (nll clips, so nll(clip(x)) is nll(x))
    at = (xhat - lo < 1e-3) | (hi - xhat < 1e-3)
    # A lower bound 0 of the (earliest) non-decision time, the leak or the gate is a limit of the parameter, not of
    # the model, which extends smoothly below it. At such a bound the others' uncertainty is that of the extended
    # likelihood (its Hessian over them and the bounded coordinate together): a Hessian with the bounded coordinate
    # held fixed ignores the ridge along it and gives far too narrow intervals. The bounded parameter keeps no
    # standard error and gets the one-sided Wald interval [bound, x̂ + 1.96 s].
    ext = np.array([n in _EXTENDS_BELOW_ZERO and lo[i] == 0.0 for i, n in enumerate(names)]) & (xhat - lo < 1e-3)
    lo_ext = np.where(ext, -np.inf, lo)

    def nll_ext(x):
        return -loglik(model, _values_of(model, np.clip(x, lo_ext, hi)), cells, c_s)
    use = np.flatnonzero(~at | ext)
    values = _values_of(model, xhat)
    stderr = {n: float("nan") for n in names}
    cis = {n: None for n in names}
    cov = _hessian_cov(nll_ext, xhat, use, params, lo_ext, hi) if use.size and _hessian else None
    if cov is not None:
        J = _jacobian(model, xhat)[:, use]
        cov_nat = J @ cov @ J.T  # delta method, natural units
        for a, i in enumerate(use):
            p = params[i]
            if not at[i]:
                stderr[p.name] = math.sqrt(cov_nat[i, i])
            if ci != "wald":
                continue
            if sp and i == sp[0]:  # t0 = (t0 − s_t0/2) + s_t0/2, a linear combination: symmetric interval
                se = math.sqrt(cov_nat[i, i])
                low = values["st0_s"] / 2 if at[i] else values[p.name] - 1.959964 * se
                cis[p.name] = [low, values[p.name] + 1.959964 * se]
            else:
                sx = math.sqrt(cov[a, a])
                cis[p.name] = [p.from_x(max(xhat[i] - 1.959964 * sx, lo[i])), p.from_x(xhat[i] + 1.959964 * sx)]
    deviance_at = {}
    if ci == "profile" or profile_at:
        for i in use:  # free, and at a lower bound 0 of t0, leak or gate (then one-sided: [bound, upper end])
            p = params[i]
            a = np.zeros(xhat.size)
            a[i] = 1.0
            if sp and i == sp[0]:
                a[sp[1]] = 0.5  # t0 = (t0 − s_t0/2) + s_t0/2
            prof = _Profile(nll, xhat, f_hat, a, cov, use, lo, hi)
            if ci == "profile":
                cis[p.name] = [None if y is None else p.from_x(y) for y in prof.interval()]
            if profile_at and p.name in profile_at:
                deviance_at[p.name] = prof.deviance(p.to_x(profile_at[p.name]))
    fit = ModelFit(name=model.name, values=values, stderr=stderr, ci=cis,
                   at_bound={n: bool(at[i]) for i, n in enumerate(names)}, loglik=-f_hat, n_params=len(params),
                   n_trials=int(data.onset_s.size), converged=converged, ci_method=ci,
                   group=group, profile_deviance=deviance_at)
    fit.predicted = predicted_summary(model, values, sorted(cells), c_s)
    if ci == "bootstrap":
        fit.ci = bootstrap_ci(model, data, values, n_boot=n_boot, seed=seed, n_jobs=n_jobs, maxiter=maxiter,
                              progress=progress)
    return fit


def _boot_refit(model, data, start, seed, maxiter):
    """One bootstrap replicate: trials resampled with replacement within each heading, refitted (no Hessian)."""
    rng = np.random.default_rng(seed)
    h = np.round(np.degrees(data.heading_rad), 6)
    idx = np.concatenate([rng.choice(np.flatnonzero(h == hl), size=int(np.sum(h == hl)), replace=True)
                          for hl in sorted(set(h.tolist()))])
    d = OnsetData(heading_rad=data.heading_rad[idx], onset_s=np.asarray(data.onset_s)[idx],
                  participant=np.asarray(data.participant)[idx], n_excluded_early=data.n_excluded_early,
                  source=data.source)
    f = fit_model(model, d, ci="none", start=start, maxiter=maxiter, _hessian=False)
    return [f.values[n] for n in model.names]


def bootstrap_ci(model: OnsetModel, data: OnsetData, values: dict, n_boot: int = 200, seed: int = 0,
                 n_jobs: int | None = 1, level: float = 0.95, maxiter: int = 400, progress: bool = True) -> dict:
    """Nonparametric bootstrap percentile intervals: trials resampled within heading, each resample refitted.

    Replicate b draws, for each heading, as many trials as the data have at that heading (with replacement),
    with a generator seeded from ``SeedSequence(seed).spawn(n_boot)[b]`` (so the result does not depend on
    ``n_jobs``), and refits the model by maximum likelihood from ``values``. The early-response truncation of the
    data is kept.

    Parameters
    ----------
    model : OnsetModel
        The model.
    data : OnsetData
        The trials the estimate was fitted to.
    values : dict
        The estimate (natural units), the start of every refit.
    n_boot : int, optional
        Resamples B (default 200; at least 2).
    seed : int, optional
        Root seed (default 0).
    n_jobs : int or None, optional
        Parallel refits through :func:`vvsteer.model.sweep.run_tasks` (default 1).
    level : float, optional
        Interval coverage (default 0.95): the (1 − level)/2 and (1 + level)/2 percentiles.
    maxiter : int, optional
        Nelder–Mead iteration cap of each refit.
    progress : bool, optional
        Progress bar (default True).

    Returns
    -------
    dict
        Parameter -> [lower, upper] in natural units.
    """
    from vvsteer.model.sweep import run_tasks

    if n_boot < 2:
        raise ValueError(f"n_boot must be at least 2, got {n_boot}")
    seeds = [int(s.generate_state(1)[0]) for s in np.random.SeedSequence(seed).spawn(n_boot)]
    tasks = [{"model": model, "data": data, "start": dict(values), "seed": s, "maxiter": maxiter} for s in seeds]
    reps = np.asarray(run_tasks(_boot_refit, tasks, n_jobs=n_jobs, progress=progress, desc=f"bootstrap {model.name}"),
                      float)
    q = np.quantile(reps, [(1 - level) / 2, (1 + level) / 2], axis=0)
    return {n: [float(q[0, i]), float(q[1, i])] for i, n in enumerate(model.names)}


def _base_steps(params, idx):
    """Finite-difference steps of the numerical Hessian: 10⁻² in log coordinates, 2 ms for times, 1 % of the range
    otherwise (large against the solvers' fine-scale roughness, small against the curvature)."""
    return np.array([1e-2 if params[i].log else (2e-3 if params[i].name.endswith("_s") else 1e-2 * (
        params[i].upper - params[i].lower)) for i in idx])


def _numerical_hessian(nll, xhat, idx, params, lo, hi, step=None):
    """Central-difference Hessian of ``nll`` over coordinates ``idx`` at ``xhat`` (``numdifftools``), each step at
    most half the distance to the nearest bound (``nll`` is flat beyond a bound); None if not finite."""
    import numdifftools as nd

    def sub(z):
        x = xhat.copy()
        x[idx] = z
        return nll(x)
    step = _base_steps(params, idx) if step is None else step
    room = np.minimum(xhat[idx] - lo[idx], hi[idx] - xhat[idx])
    step = np.minimum(step, np.maximum(0.5 * room, 1e-9))
    try:
        Hm = nd.Hessian(sub, step=step, method="central")(xhat[idx])
    except (ValueError, FloatingPointError):
        return None
    return Hm if np.all(np.isfinite(Hm)) else None


def _whitened_search(nll, x, Hm, lo, hi):
    """Nelder–Mead from ``x`` in coordinates z = Λ^½ Vᵀ(x' − x) whitened by the Hessian ``Hm`` = V Λ Vᵀ (|λ|
    floored at 10⁻⁶ of the largest), a unit simplex, at most 100 evaluations per coordinate: (x̂, −log L, success)."""
    lam, V = np.linalg.eigh(Hm)
    T = V / np.sqrt(np.maximum(np.abs(lam), 1e-6 * max(np.abs(lam).max(), 1e-12)))
    r = optimize.minimize(lambda z: nll(x + T @ z), np.zeros(x.size), method="Nelder-Mead",
                          options={"xatol": 1e-2, "fatol": 1e-3, "maxfev": 100 * x.size,
                                   "initial_simplex": np.vstack([np.zeros(x.size), np.eye(x.size)])})
    return np.clip(x + T @ r.x, lo, hi), float(r.fun), bool(r.success)


def _hessian_cov(nll, xhat, free, params, lo, hi):
    """Inverse of the numerical Hessian of −log L over the free coordinates, or None when no positive-definite
    Hessian is found.

    A first pass uses :func:`_base_steps`; a positive-definite result is refined once with steps of half a standard
    error (never below the first steps, at most ten times them); a failed first pass is retried with steps three
    and nine times larger."""
    def cov_at(step):
        return _inverse(_numerical_hessian(nll, xhat, free, params, lo, hi, step))

    base = _base_steps(params, free)
    cov = cov_at(base)
    if cov is None:
        for factor in (3.0, 9.0):
            cov = cov_at(factor * base)
            if cov is not None:
                return cov
        return None
    step = np.clip(0.5 * np.sqrt(np.diag(cov)), base, 10 * base)
    if np.all(step == base):
        return cov
    refined = cov_at(step)
    return refined if refined is not None else cov


def _inverse(Hm):
    """Inverse of a positive-definite Hessian, or None (None given, not positive definite, or not finite)."""
    if Hm is None:
        return None
    try:
        np.linalg.cholesky(Hm)
        cov = np.linalg.inv(Hm)
    except np.linalg.LinAlgError:
        return None
    return cov if np.all(np.isfinite(cov)) and np.all(np.diag(cov) > 0) else None


class _Profile:
    """Profile deviance of y = aᵀx (a = e_i, or e_i + e_j/2 for t0 = (t0 − s_t0/2) + s_t0/2 with a spread):
    D(y) = 2 (min over the other directions of −log L − (−log L at x̂)).

    The minimum is searched by Nelder–Mead from the ridge the Hessian predicts, x̂ + Σa(y − ŷ)/(aᵀΣa), in the other
    directions whitened by the Hessian restricted to them (Σ = ``cov`` over the coordinates ``use``; others stay at
    x̂), warm-started from the previous y's solution on the same side; points outside the bounds are penalised."""

    def __init__(self, nll, xhat, f_hat, a, cov, use, lo, hi):
        from scipy.linalg import null_space

        self.nll, self.xhat, self.f_hat, self.lo, self.hi, self.use = nll, xhat, f_hat, lo, hi, use
        au = a[use]
        S = cov if cov is not None else np.diag((0.05 * np.maximum(np.abs(xhat[use]), 0.1)) ** 2)
        self.yhat, self.sy = float(a @ xhat), float(math.sqrt(au @ S @ au))
        self.d = S @ au / self.sy**2
        N = null_space(au[None, :])
        lam, V = np.linalg.eigh(N.T @ np.linalg.inv(S) @ N)
        self.T = N @ (V / np.sqrt(np.maximum(lam, 1e-9 * lam.max())))
        self.z = {-1: np.zeros(self.T.shape[1]), 1: np.zeros(self.T.shape[1])}
        self.edges = (float(a @ lo), float(a @ hi))

    def _x(self, y, z):
        x = self.xhat.copy()
        x[self.use] += self.d * (y - self.yhat) + self.T @ z
        return x

    def deviance(self, y: float) -> float:
        side = 1 if y >= self.yhat else -1

        def g(z):
            x = self._x(y, z)
            outside = float(np.sum(np.maximum(self.lo - x, 0.0) + np.maximum(x - self.hi, 0.0)))
            return self.nll(x) + (1e3 + 1e6 * outside if outside > 0 else 0.0)
        z0 = self.z[side]
        if z0.size == 0:
            return 2.0 * (g(z0) - self.f_hat)
        r = optimize.minimize(g, z0, method="Nelder-Mead",
                              options={"xatol": 1e-2, "fatol": 1e-3, "maxfev": 60 * z0.size,
                                       "initial_simplex": np.vstack([z0, z0 + np.eye(z0.size)])})
        if float(r.fun) < 1e3:
            self.z[side] = r.x
        return 2.0 * (float(r.fun) - self.f_hat)

    def interval(self, level_deviance: float = 3.841459):
        """[lower, upper] in y where D(y) = ``level_deviance`` (a bound when D stays below it up to the bound; None
        when it does not reach it within 64 standard errors)."""
        out = []
        for sgn, edge in ((-1, self.edges[0]), (1, self.edges[1])):
            inner, d_inner, step = self.yhat, 0.0, 2.0 * self.sy
            while True:
                b = self.yhat + sgn * step
                b = max(b, edge) if sgn < 0 else min(b, edge)
                d_b = self.deviance(b)
                if d_b >= level_deviance:
                    # the bracket's ends keep the deviances found for them: a warm-started inner search need not
                    # return the same value twice, and a re-evaluated end could lose the sign change
                    ends = {inner: d_inner - level_deviance, b: d_b - level_deviance}
                    lo_, hi_ = sorted((inner, b))
                    out.append(optimize.brentq(lambda y: ends[y] if y in ends else self.deviance(y) - level_deviance,
                                               lo_, hi_, xtol=1e-3 * self.sy))
                    break
                if b == edge:
                    out.append(edge)
                    break
                if step > 64 * self.sy:
                    out.append(None)
                    break
                inner, d_inner, step = b, d_b, 2.0 * step
        return out


# ------------------------------------------------------------------------------------------- summaries

def observed_summary(data: OnsetData) -> dict:
    """Observed mean and 10/50/90 % points of the onsets per heading (numpy's linear quantiles), in s.

    Parameters
    ----------
    data : OnsetData
        Trials after the exclusion.

    Returns
    -------
    dict
        ``{heading_deg: {"n", "mean", "q10", "q50", "q90"}}`` with keys as strings like ``"1"``.
    """
    h = np.round(np.degrees(data.heading_rad), 6)
    out = {}
    for hl in sorted(set(h.tolist())):
        t = np.asarray(data.onset_s)[h == hl]
        q = np.quantile(t, [0.1, 0.5, 0.9])
        out[f"{hl:g}"] = {"n": int(t.size), "mean": float(t.mean()), "q10": float(q[0]), "q50": float(q[1]),
                          "q90": float(q[2])}
    return out


def predicted_summary(model: OnsetModel, values: dict, headings_deg, c_s: float) -> dict:
    """Model mean and 10/50/90 % points of T given T > c_s (as the observed after the exclusion), in s.

    The model's continuous quantiles are compared with the observed frame-quantised ones (a 1/120 s rounding
    difference at most). Probability beyond the solver window counts as "no onset" and is left out.

    Parameters
    ----------
    model : OnsetModel
        The model.
    values : dict
        Its parameters.
    headings_deg : iterable of float
        Headings [deg].
    c_s : float
        Truncation [s].

    Returns
    -------
    dict
        ``{heading_deg: {"mean", "q10", "q50", "q90", "p_no_onset"}}``.
    """
    out = {}
    t = np.arange(0.0, T_DUR_S + 0.5, 0.0005)
    for hl in headings_deg:
        F = np.maximum.accumulate(np.asarray(model.onset_cdf(values, hl)(t), float))
        Fc = float(np.interp(c_s, t, F))
        top = F[-1]
        G = np.clip((F - Fc) / max(top - Fc, 1e-300), 0.0, 1.0)
        G[t < c_s] = 0.0
        q = [float(np.interp(p, G, t)) for p in (0.1, 0.5, 0.9)]
        mean = float(c_s + np.trapezoid(1.0 - G[t >= c_s], t[t >= c_s]))
        out[f"{hl:g}"] = {"mean": mean, "q10": q[0], "q50": q[1], "q90": q[2], "p_no_onset": float(1 - top)}
    return out


def meets_goal(predicted: dict, observed: dict, median_tol_s: float = 0.030, tail_tol_s: float = 0.060) -> bool:
    """Whether predictions are within ``median_tol_s`` of the observed median and ``tail_tol_s`` of the 10 % and 90 %
    points at every heading.

    Parameters
    ----------
    predicted, observed : dict
        ``{heading: {"q10", "q50", "q90"}}`` (:func:`predicted_summary`, :func:`observed_summary`).
    median_tol_s, tail_tol_s : float, optional
        Tolerances [s] (default 0.030 and 0.060).

    Returns
    -------
    bool
        True if every heading meets all three.
    """
    for h, o in observed.items():
        p = predicted[h]
        if abs(p["q50"] - o["q50"]) > median_tol_s:
            return False
        if abs(p["q10"] - o["q10"]) > tail_tol_s or abs(p["q90"] - o["q90"]) > tail_tol_s:
            return False
    return True


def comparison_table(fits) -> list[dict]:
    """ΔAIC, ΔBIC (to the best) and Akaike weights of fitted models, sorted by BIC.

    Parameters
    ----------
    fits : iterable of ModelFit
        Fits to the same data.

    Returns
    -------
    list of dict
        ``name, n_params, loglik, aic, bic, delta_aic, delta_bic, akaike_weight``.
    """
    fits = list(fits)
    amin = min(f.aic for f in fits)
    bmin = min(f.bic for f in fits)
    w = np.array([math.exp(-0.5 * (f.aic - amin)) for f in fits])
    w = w / w.sum()
    rows = [{"name": f.name, "n_params": f.n_params, "loglik": f.loglik, "aic": f.aic, "bic": f.bic,
             "delta_aic": f.aic - amin, "delta_bic": f.bic - bmin, "akaike_weight": float(wi)}
            for f, wi in zip(fits, w)]
    return sorted(rows, key=lambda r: r["bic"])


def _simulate_design(model, truth, counts, seed):
    """One synthetic data set with ``counts[h]`` trials per heading h before the exclusion; heading j's draws are
    seeded from ``SeedSequence(seed).spawn(len(counts))[j]``."""
    ss = np.random.SeedSequence(seed).spawn(len(counts))
    parts = [simulate_onsets(model, truth, int(c), headings_deg=(float(h),), seed=int(s.generate_state(1)[0]))
             for (h, c), s in zip(counts.items(), ss)]
    return OnsetData(heading_rad=np.concatenate([p.heading_rad for p in parts]),
                     onset_s=np.concatenate([p.onset_s for p in parts]),
                     participant=np.zeros(sum(p.onset_s.size for p in parts)),
                     n_excluded_early=sum(p.n_excluded_early for p in parts), source="simulated")


def _coverage_fit(model, truth, counts, seed, start, profile=False):
    d = _simulate_design(model, truth, counts, seed)
    f = fit_model(model, d, start=start, profile_at=truth if profile else None)
    return {"values": f.values, "stderr": f.stderr, "ci": f.ci, "at_bound": f.at_bound, "loglik": f.loglik,
            "converged": f.converged, "profile_deviance": f.profile_deviance}


def interval_coverage(model: OnsetModel, truth: dict, counts: dict, n_fits: int = 50, seed: int = 2026,
                      start: dict | None = None, n_jobs: int | None = 1, progress: bool = True,
                      profile: bool = False) -> dict:
    """How often the 95 % Wald (and profile-likelihood) intervals of :func:`fit_model` cover the truth, over
    simulated data sets.

    Data set i has ``counts[h]`` trials per heading h (before the early-response exclusion), drawn by
    :func:`simulate_onsets` (lapses included) from seeds spawned from ``SeedSequence([seed, i])``, so the result
    does not depend on ``n_jobs``; each is fitted from ``start`` (default: the model's own starts, as for real data).
    A fit without an interval for a parameter (at a bound, or no positive-definite Hessian) counts as a miss. With
    ``profile``, the profile interval {θ : D(θ) ≤ 3.84} of each parameter covers the truth when the profile deviance
    D at the true value is at most 3.84 (evaluated directly, without locating the interval's ends).

    Parameters
    ----------
    model : OnsetModel
        The model.
    truth : dict
        True parameters (natural units).
    counts : dict
        Heading [deg] -> trials.
    n_fits : int, optional
        Data sets (default 50).
    seed : int, optional
        Root seed (default 2026).
    start : dict, optional
        Starting values of every fit.
    n_jobs : int or None, optional
        Parallel fits (:func:`vvsteer.model.sweep.run_tasks`).
    progress : bool, optional
        Progress bar.
    profile : bool, optional
        Also measure the profile intervals' coverage (default False).

    Returns
    -------
    dict
        ``n_fits``, ``truth``, ``counts``, ``seed``, ``per_parameter`` {p: ``covered``, ``rate``, ``rate_ci95``
        (Clopper–Pearson), ``no_interval``, ``at_bound``, ``mean``, ``sd``, ``median_stderr``}, ``binom_p``
        {p: two-sided binomial test of the count against 0.95} and ``fits`` (each fit's values, s.e., intervals);
        with ``profile`` also ``profile`` {p: ``covered``, ``rate``, ``rate_ci95``} and ``profile_binom_p``.
    """
    from vvsteer.model.sweep import run_tasks

    if n_fits < 1:
        raise ValueError(f"n_fits must be at least 1, got {n_fits}")
    missing = [p for p in model.names if p not in truth]
    if missing:
        raise ValueError(f"truth lacks parameter(s) {missing} of model {model.name!r}")
    tasks = [{"model": model, "truth": dict(truth), "counts": dict(counts), "seed": [seed, i], "start": start,
              "profile": profile} for i in range(n_fits)]
    fits = run_tasks(_coverage_fit, tasks, n_jobs=n_jobs, progress=progress, desc=f"coverage {model.name}")

    def rate(covered):  # count, rate, Clopper–Pearson interval and the binomial test against 0.95
        n_cov = int(sum(covered))
        test = stats.binomtest(n_cov, n_fits, 0.95)
        ci95 = test.proportion_ci(0.95, method="exact")
        return {"covered": n_cov, "rate": n_cov / n_fits, "rate_ci95": [ci95.low, ci95.high]}, float(test.pvalue)

    per, binom = {}, {}
    for p in model.names:
        est = np.array([f["values"][p] for f in fits])
        se = np.array([f["stderr"][p] for f in fits], float)
        per[p], binom[p] = rate(f["ci"][p] is not None and f["ci"][p][0] <= truth[p] <= f["ci"][p][1] for f in fits)
        per[p].update({"no_interval": int(sum(f["ci"][p] is None for f in fits)),
                       "at_bound": int(sum(f["at_bound"][p] for f in fits)), "mean": float(est.mean()),
                       "sd": float(est.std(ddof=1)) if n_fits > 1 else float("nan"),
                       "median_stderr": float(np.nanmedian(se)) if np.isfinite(se).any() else float("nan")})
    out = {"model": model.name, "n_fits": n_fits, "truth": dict(truth), "counts": {f"{h:g}": int(c) for h, c in
           counts.items()}, "seed": seed, "start": start, "per_parameter": per, "binom_p": binom, "fits": fits}
    if profile:
        out["profile"], out["profile_binom_p"] = {}, {}
        for p in model.names:
            out["profile"][p], out["profile_binom_p"][p] = rate(
                f["profile_deviance"].get(p, math.inf) <= 3.841459 for f in fits)
    return out


def simulate_onsets(model: OnsetModel, values: dict, n_per_heading: int, headings_deg=(1.0, 2.0), seed: int = 0,
                    early_cut_s: float | None = 0.150, lapse: float = LAPSE) -> OnsetData:
    """Draw frame-quantised onsets from a model's CDF (inverse-CDF sampling), with the early-response exclusion.

    The draw follows the likelihood's observation model: with probability ``lapse`` a trial is a lapse, an onset
    uniform on (c, 2 s] (c the truncation point of :func:`truncation_s`), otherwise a draw of the accumulator model.

    Parameters
    ----------
    model : OnsetModel
        The model.
    values : dict
        True parameters.
    n_per_heading : int
        Trials per heading before the exclusion.
    headings_deg : sequence of float, optional
        Headings [deg].
    seed : int, optional
        Random seed.
    early_cut_s : float or None, optional
        Drop (and count) onsets at or below this [s], like ``EarlyResponses``; None keeps all.
    lapse : float, optional
        Lapse probability ε (default :data:`LAPSE`, the value the likelihood assumes).

    Returns
    -------
    OnsetData
        The synthetic trials (no-onset draws are dropped).
    """
    if not 0.0 <= lapse < 1.0:
        raise ValueError(f"lapse must be in [0, 1), got {lapse!r}")
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, T_DUR_S + 0.5, 0.0005)
    c_s = 0.0 if early_cut_s is None else early_cut_s + FRAME_S / 2
    hs, ts = [], []
    for hl in headings_deg:
        F = np.maximum.accumulate(np.asarray(model.onset_cdf(values, hl)(t), float))
        u = rng.random(n_per_heading)
        is_lapse = rng.random(n_per_heading) < lapse
        t_lapse = c_s + (T_DUR_S - c_s) * rng.random(n_per_heading)
        keep = is_lapse | (u < F[-1])
        x = np.where(is_lapse, t_lapse, np.interp(u, F, t))[keep]
        x = np.maximum(np.round(x / FRAME_S), 1) * FRAME_S
        hs.append(np.full(x.size, math.radians(hl)))
        ts.append(x)
    h, x = np.concatenate(hs), np.concatenate(ts)
    n_early = 0
    if early_cut_s is not None:
        keep = x > early_cut_s + 1e-9
        n_early = int((~keep).sum())
        h, x = h[keep], x[keep]
    return OnsetData(heading_rad=h, onset_s=x, participant=np.zeros(x.size), n_excluded_early=n_early,
                     source="simulated")
