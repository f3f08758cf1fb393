"""Steering-onset timing: an evidence accumulator fitted by maximum likelihood to first-steering times.

Model (drift diffusion to a single threshold, the intermittent model's accumulator with constant input):

    dA = k·h dt + σ dW,   A(0) = 0,   onset T = t0 + inf{t : A(t) ≥ 1}

with h the heading offset [rad], k the accumulator gain [1/(rad·s)], σ the accumulator noise [1/√s] and t0 a
non-decision (sensory + motor) time [s]. The first-passage time is inverse-Gaussian (Wald) with mean 1/(k h) and
shape 1/σ²; here ``scipy.stats.invgauss(mu=σ²/(k h), scale=1/σ², loc=t0)``. Times in the data are quantised to
the 60 Hz frame rate, so the likelihood of a trial is the model probability of its frame bin, F(t + b/2) −
F(t − b/2). Standard errors come from the observed information (central-difference Hessian)
in (log k, log σ, t0) and the delta method.

Data: ``steering_onsets/magnitudedata.csv`` of Goodridge et al. (2022): ``heading`` in degrees (1 or 2),
``FirstSteeringTime`` in seconds, ``pNum`` the participant, ``EarlyResponses`` flags anticipatory responses
(all at ≤ 0.15 s), which are excluded and counted.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy import optimize, stats

__all__ = ["PARAMS", "TRACKSIM_HEADINGS_DEG", "OnsetData", "OnsetFit", "accumulator_cdf", "first_passage_cdf",
           "fit_accumulator", "fit_all", "fit_wald", "load_onsets", "load_tracksim", "plot_cdf_comparison", "plot_fit",
           "wald_distribution"]

#: Fitted parameters: accumulator gain k [1/(rad·s)], noise σ [1/√s], non-decision time t0 [s].
PARAMS = ("k_per_rad_s", "sigma_per_sqrt_s", "t0_s")


@dataclass(frozen=True)
class OnsetData:
    """Steering-onset trials.

    Parameters
    ----------
    heading_rad : numpy.ndarray
        |Heading offset| h per trial [rad].
    onset_s : numpy.ndarray
        Time to first steering per trial [s].
    participant : numpy.ndarray
        Participant id per trial.
    n_excluded_early : int, optional
        Early (anticipatory) responses excluded.
    source : str, optional
        The file read.
    notes : tuple of str, optional
        What was excluded, and why.
    """

    heading_rad: np.ndarray   # |heading offset| per trial, rad
    onset_s: np.ndarray       # time to first steering, s
    participant: np.ndarray   # participant id per trial
    n_excluded_early: int = 0
    source: str = ""
    notes: tuple[str, ...] = ()


@dataclass
class OnsetFit:
    """Maximum-likelihood estimates of (k, σ, t0) with standard errors, and the fit's diagnostics.

    Parameters
    ----------
    values : dict
        :data:`PARAMS` name -> estimate.
    stderr : dict
        :data:`PARAMS` name -> standard error (NaN if the information matrix is not positive definite).
    neg_log_likelihood : float
        −log L at the estimate.
    n_trials : int
        Trials fitted.
    converged : bool
        Whether an optimiser reported success.
    t0_at_bound : bool
        Whether t0 ended at a bound (0, or just below the earliest onset).
    bin_s : float
        Width of the time bins of the likelihood [s] (0: density).
    group : str, optional
        ``"pooled"`` or ``"participant N"``.
    extra : dict, optional
        Inputs of an accumulator fit (for :func:`accumulator_cdf`).
    """

    values: dict
    stderr: dict
    neg_log_likelihood: float
    n_trials: int
    converged: bool
    t0_at_bound: bool
    bin_s: float
    group: str = "pooled"
    extra: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        """The fit as JSON-ready data (without ``extra``)."""
        return {"group": self.group, "n_trials": self.n_trials, "neg_log_likelihood": self.neg_log_likelihood,
                "converged": self.converged, "t0_at_bound": self.t0_at_bound, "bin_s": self.bin_s,
                "parameters": {p: {"value": self.values[p], "stderr": self.stderr[p]} for p in PARAMS}}


def load_onsets(path: str | Path, exclude_early: bool = True) -> OnsetData:
    """Read ``magnitudedata.csv``; check columns and units; convert headings from degrees to radians.

    Parameters
    ----------
    path : str or pathlib.Path
        The CSV file (columns heading [deg], FirstSteeringTime [s], pNum, optionally EarlyResponses).
    exclude_early : bool, optional
        Drop trials flagged in EarlyResponses (default True).

    Returns
    -------
    OnsetData
        The trials.

    Raises
    ------
    ValueError
        For a missing file or column, non-numbers, or implausible units.
    """
    import pandas as pd

    path = Path(path)
    if not path.exists():
        raise ValueError(f"onset data file {str(path)!r} does not exist")
    frame = pd.read_csv(path)
    for col in ("heading", "FirstSteeringTime", "pNum"):
        if col not in frame.columns:
            raise ValueError(f"{str(path)!r}: missing column {col!r}")
    for col in ("heading", "FirstSteeringTime", "pNum"):
        v = pd.to_numeric(frame[col], errors="coerce").to_numpy(float)
        bad = np.flatnonzero(~np.isfinite(v))
        if bad.size:
            raise ValueError(f"{str(path)!r}: column {col!r}, row {bad[0]}: not a finite number")
    heading_deg = np.abs(frame["heading"].to_numpy(float))
    onset = frame["FirstSteeringTime"].to_numpy(float)
    notes = []
    if heading_deg.max() < 0.2:
        raise ValueError("column 'heading': values below 0.2 look like radians; the published unit is degrees")
    if onset.max() > 30 or np.any(onset <= 0):
        i = int(np.flatnonzero((onset > 30) | (onset <= 0))[0])
        raise ValueError(f"column 'FirstSteeringTime', row {i}: {onset[i]} is not a plausible onset in seconds")
    keep = np.ones(onset.size, bool)
    n_early = 0
    if exclude_early and "EarlyResponses" in frame.columns:
        early = frame["EarlyResponses"].astype(str).str.upper().eq("TRUE").to_numpy()
        n_early = int(early.sum())
        if n_early:
            notes.append(f"excluded {n_early} early (anticipatory) responses, onset "
                         f"{onset[early].min():.3f}–{onset[early].max():.3f} s")
        keep &= ~early
    return OnsetData(heading_rad=np.radians(heading_deg[keep]), onset_s=onset[keep],
                     participant=frame["pNum"].to_numpy()[keep], n_excluded_early=n_early, source=str(path),
                     notes=tuple(notes))


def wald_distribution(k: float, sigma: float, t0: float, heading_rad):
    """Onset-time distribution: shifted Wald (inverse Gaussian) for drift k·h, noise σ, threshold 1.

    Parameters
    ----------
    k : float
        Accumulator gain k [1/(rad·s)].
    sigma : float
        Accumulator noise σ [1/√s].
    t0 : float
        Non-decision time [s].
    heading_rad : float or array_like
        Heading offset h [rad].

    Returns
    -------
    scipy.stats.rv_continuous
        A frozen ``scipy.stats.invgauss`` (mean 1/(k h) + t0).
    """
    h = np.asarray(heading_rad, float)
    lam = 1.0 / sigma**2
    mean = 1.0 / (k * h)
    return stats.invgauss(mu=mean / lam, scale=lam, loc=t0)


def _nll(theta, h, t, bin_s):
    logk, logs, t0 = theta
    d = wald_distribution(math.exp(logk), math.exp(logs), t0, h)
    if bin_s > 0:
        p = d.cdf(t + bin_s / 2) - d.cdf(t - bin_s / 2)
    else:
        p = d.pdf(t)
    return -float(np.sum(np.log(np.maximum(p, 1e-300))))


def _hessian(f, x, step):
    """Observed information: central-difference Hessian of a scalar function, steps ``step`` per coordinate."""
    x = np.asarray(x, float)
    n = x.size
    e = np.diag(np.broadcast_to(np.asarray(step, float), (n,)))
    H = np.empty((n, n))
    f0 = f(x)
    for i in range(n):
        H[i, i] = (f(x + e[i]) - 2 * f0 + f(x - e[i])) / e[i, i] ** 2
        for j in range(i):
            H[i, j] = H[j, i] = (f(x + e[i] + e[j]) - f(x + e[i] - e[j]) - f(x - e[i] + e[j])
                                 + f(x - e[i] - e[j])) / (4 * e[i, i] * e[j, j])
    return H


def _values_and_stderr(f, xhat, step):
    """Parameters (k, σ, t0) from θ = (log k, log σ, t0) and their standard errors from the inverse
    numerical Hessian of the negative log-likelihood (delta method for the log-parameters; NaN when
    the Hessian is not positive definite)."""
    k, s = math.exp(xhat[0]), math.exp(xhat[1])
    values = {"k_per_rad_s": k, "sigma_per_sqrt_s": s, "t0_s": float(xhat[2])}
    se = {p: float("nan") for p in PARAMS}
    try:
        cov = np.linalg.inv(_hessian(f, xhat, step=step))
        if np.all(np.isfinite(cov)) and np.all(np.diag(cov) > 0):
            se = {"k_per_rad_s": k * math.sqrt(cov[0, 0]), "sigma_per_sqrt_s": s * math.sqrt(cov[1, 1]),
                  "t0_s": math.sqrt(cov[2, 2])}
    except np.linalg.LinAlgError:
        pass
    return values, se


def fit_wald(heading_rad, onset_s, bin_s: float = 1 / 60, group: str = "pooled") -> OnsetFit:
    """Maximum-likelihood (k, σ, t0) of the shifted-Wald accumulator for trials (h_i, T_i).

    Parameters
    ----------
    heading_rad : array_like
        |Heading offset| h_i [rad], positive.
    onset_s : array_like
        Onset times T_i [s], positive; at least 5 trials.
    bin_s : float, optional
        Time quantisation of the data [s] (default one 60 Hz frame); 0 for the density.
    group : str, optional
        Label of the fit (default ``"pooled"``).

    Returns
    -------
    OnsetFit
        Estimates with standard errors from the observed information.

    Examples
    --------
    >>> from vvsteer.identification.onsets import fit_wald, load_onsets
    >>> data = load_onsets("steering_onsets/magnitudedata.csv")  # doctest: +SKIP
    >>> fit_wald(data.heading_rad, data.onset_s).values  # doctest: +SKIP
    """
    h = np.asarray(heading_rad, float).reshape(-1)
    t = np.asarray(onset_s, float).reshape(-1)
    if h.size != t.size or h.size < 5:
        raise ValueError(f"need at least 5 trials with one heading each; got {t.size} onsets, {h.size} headings")
    if np.any(h <= 0) or np.any(~np.isfinite(h)):
        raise ValueError("heading_rad must be positive and finite (use |heading offset|)")
    if np.any(~np.isfinite(t)) or np.any(t <= 0):
        raise ValueError("onset_s must be positive and finite")
    t0_max = float(t.min()) - bin_s / 2 - 1e-6
    # moment-based start: FPT mean 1/(k h) and variance σ²/(k h)³, with t0 a bit below the earliest onset
    t0_init = max(0.0, min(t0_max - 0.01, float(np.quantile(t, 0.01)) - 0.05))
    fpt = t - t0_init
    kh = 1.0 / np.mean(fpt)
    k0 = kh / np.mean(h)
    s0 = math.sqrt(max(np.var(fpt) * kh**3, 1e-6))
    x0 = np.array([math.log(k0), math.log(s0), t0_init])
    bounds = [(math.log(k0) - 8, math.log(k0) + 8), (math.log(s0) - 8, math.log(s0) + 8), (0.0, t0_max)]
    f = lambda th: _nll(th, h, t, bin_s)  # noqa: E731
    res = optimize.minimize(f, x0, method="L-BFGS-B", bounds=bounds)
    res2 = optimize.minimize(f, res.x, method="Nelder-Mead", options={"xatol": 1e-7, "fatol": 1e-9,
                                                                        "maxiter": 4000})
    xhat = res2.x if res2.fun <= res.fun and bounds[2][0] <= res2.x[2] <= t0_max else res.x
    at_bound = bool(xhat[2] > t0_max - 1e-4 or xhat[2] < 1e-4)
    step = np.array([1e-3, 1e-3, min(1e-3, max(1e-5, (t0_max - xhat[2]) / 4))])
    values, se = _values_and_stderr(f, xhat, step)
    return OnsetFit(values=values, stderr=se, neg_log_likelihood=float(f(xhat)), n_trials=int(t.size),
                    converged=bool(res.success or res2.success), t0_at_bound=at_bound, bin_s=bin_s, group=group)


def fit_all(data: OnsetData, bin_s: float = 1 / 60) -> tuple[OnsetFit, list[OnsetFit]]:
    """Pooled shifted-Wald fit and one fit per participant.

    Parameters
    ----------
    data : OnsetData
        The trials.
    bin_s : float, optional
        Time quantisation [s] (default 1/60).

    Returns
    -------
    pooled : OnsetFit
        The fit to all trials.
    per_participant : list of OnsetFit
        One fit per participant, in ascending id order.
    """
    pooled = fit_wald(data.heading_rad, data.onset_s, bin_s, "pooled")
    per = []
    for pid in np.unique(data.participant):
        m = data.participant == pid
        per.append(fit_wald(data.heading_rad[m], data.onset_s[m], bin_s, f"participant {int(pid)}"))
    return pooled, per


def plot_fit(data: OnsetData, pooled: OnsetFit, per: list[OnsetFit] | None = None, path=None):
    """Observed onset-time histograms and CDFs per heading with the pooled and per-participant predictions.

    Parameters
    ----------
    data : OnsetData
        The trials.
    pooled : OnsetFit
        The pooled fit.
    per : list of OnsetFit, optional
        Per-participant fits (drawn as their mixture).
    path : str or os.PathLike, optional
        Save the figure there, atomically.

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    headings = np.unique(np.round(data.heading_rad, 9))
    fig, axes = plt.subplots(2, headings.size, figsize=(5 * headings.size, 7), squeeze=False)
    edges = (np.arange(-0.5, 73.0, 2.0)) / 60  # two 60 Hz frames per bin, centred on the frame times
    grid = np.linspace(0.0, 1.2, 600)
    pids = np.unique(data.participant)
    for j, hr in enumerate(headings):
        m = np.isclose(data.heading_rad, hr)
        t = data.onset_s[m]
        ax = axes[0, j]
        ax.hist(t, bins=edges, density=True, color="0.75", label=f"observed (n = {t.size})")
        v = pooled.values
        ax.plot(grid, wald_distribution(v["k_per_rad_s"], v["sigma_per_sqrt_s"], v["t0_s"], hr).pdf(grid),
                "k-", lw=2, label="pooled fit")
        if per:
            mix = np.zeros_like(grid)
            cdf_mix = np.zeros_like(grid)
            for fit, pid in zip(per, pids):
                w = np.sum(m & (data.participant == pid)) / m.sum()
                d = wald_distribution(fit.values["k_per_rad_s"], fit.values["sigma_per_sqrt_s"],
                                      fit.values["t0_s"], hr)
                mix += w * d.pdf(grid)
                cdf_mix += w * d.cdf(grid)
            ax.plot(grid, mix, "C1--", lw=2, label="per-participant fits (mixture)")
        ax.set_title(f"heading offset {math.degrees(hr):.1f}°")
        ax.set_xlabel("time to first steering (s)")
        ax.set_ylabel("density (1/s)")
        ax.legend(fontsize=8)
        ax = axes[1, j]
        ts = np.sort(t)
        ax.step(ts, np.arange(1, ts.size + 1) / ts.size, where="post", color="0.4", label="observed")
        ax.plot(grid, wald_distribution(v["k_per_rad_s"], v["sigma_per_sqrt_s"], v["t0_s"], hr).cdf(grid),
                "k-", label="pooled fit")
        if per:
            ax.plot(grid, cdf_mix, "C1--", label="per-participant mixture")
        ax.set_xlabel("time to first steering (s)")
        ax.set_ylabel("cumulative probability")
        ax.set_xlim(0, 1.2)
        ax.legend(fontsize=8)
    fig.suptitle("Shifted-Wald accumulator fitted to Goodridge et al. (2022) first-steering times")
    fig.tight_layout()
    if path is not None:
        from ..io import atomic_savefig

        atomic_savefig(fig, path, dpi=110)
    return fig


# ------------------------------------------------------------------------------ time-varying input (model's own)

TRACKSIM_HEADINGS_DEG = (0.5, 1.0, 1.5, 2.0)


def load_tracksim(path: str | Path, frame_hz: float = 60.0) -> tuple[np.ndarray, dict]:
    """Read a ``TrackSim*.csv`` perceptual input, one column per heading offset.

    The files hold no header; columns are the offsets 0.5, 1.0, 1.5, 2.0° and values are visual angles in degrees,
    sampled at the 60 Hz frame rate (240 rows = 4 s: the lateral drift at 8 m/s gives 0.4°/s per 0.5° of heading
    for a point 10 m ahead, which is what the corrected angle grows by per 60 rows).

    Parameters
    ----------
    path : str or pathlib.Path
        The CSV file.
    frame_hz : float, optional
        Sample rate of the rows [Hz] (default 60).

    Returns
    -------
    t_s : numpy.ndarray
        Sample times [s].
    inputs : dict of float to numpy.ndarray
        Heading offset [deg] -> θ(t) [rad].
    """
    path = Path(path)
    if not path.exists():
        raise ValueError(f"perceptual-input file {str(path)!r} does not exist")
    arr = np.loadtxt(path, delimiter=",")
    if arr.ndim != 2 or arr.shape[1] != len(TRACKSIM_HEADINGS_DEG):
        raise ValueError(f"{str(path)!r}: expected {len(TRACKSIM_HEADINGS_DEG)} columns (headings "
                         f"{TRACKSIM_HEADINGS_DEG} deg), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        i = int(np.flatnonzero(~np.all(np.isfinite(arr), axis=1))[0])
        raise ValueError(f"{str(path)!r}, row {i}: not finite")
    t = np.arange(arr.shape[0]) / frame_hz
    return t, {h: np.radians(arr[:, j]) for j, h in enumerate(TRACKSIM_HEADINGS_DEG)}


def first_passage_cdf(drift_per_s, sigma: float, dt_s: float, threshold: float = 1.0, n_grid: int = 2048,
                      lower: float = -8.0):
    """First-passage CDF of the model's discrete accumulator: P(passage by t_i), t_i = iΔt.

    A_i = A_{i−1} + μ_i Δt + σ√Δt n_i from A_0 = 0; reaching the threshold absorbs.

    The model's own discrete accumulator (paper §2.1.2, upper threshold; the lower one at −1 is ignored, which is
    exact while the drift is positive and the lower crossings are negligible). The density of A is propagated on a
    grid by FFT convolution with the Gaussian step kernel (``scipy.fft``); mass at or above the
    threshold is absorbed each step.

    Parameters
    ----------
    drift_per_s : array_like
        Drift μ_i per step [1/s] (k times the input).
    sigma : float
        Noise σ [1/√s].
    dt_s : float
        Step Δt [s].
    threshold : float, optional
        Threshold (default 1).
    n_grid : int, optional
        Points of the density grid (default 2048).
    lower : float, optional
        Lower end of the grid (default −8).

    Returns
    -------
    numpy.ndarray
        CDF at t_0 = 0, ..., t_n, shape (len(drift_per_s) + 1,).
    """
    from scipy import fft

    mu = np.asarray(drift_per_s, float)
    sd = sigma * math.sqrt(dt_s)
    # room for one step's overshoot; a fixed grid (unless a step could overshoot more) keeps the likelihood
    # smooth in σ and k
    upper = threshold + max(1.0, 6 * sd + float(np.max(np.abs(mu))) * dt_s)
    da = (upper - lower) / (n_grid - 1)
    a = lower + da * np.arange(n_grid)
    p = np.zeros(n_grid)
    p[int(np.argmin(np.abs(a)))] = 1.0
    half = int(math.ceil((upper - threshold) / da)) + 1
    offs = da * np.arange(-half, half + 1)
    # exact step kernel of every step (no quantisation of the drift: the likelihood stays smooth), normalised on
    # the grid, and its spectrum: the linear convolution of each step is one real FFT pair of length nfft
    m_u, inv = np.unique(mu, return_inverse=True)
    if sd > 0:
        ker = np.exp(-0.5 * ((offs[None, :] - m_u[:, None] * dt_s) / sd) ** 2)
    else:
        ker = (np.abs(offs[None, :] - m_u[:, None] * dt_s) < da / 2) * 1.0
    ker /= ker.sum(axis=1, keepdims=True)
    nfft = fft.next_fast_len(n_grid + offs.size - 1, real=True)
    K = fft.rfft(ker, nfft, axis=1)
    over = a >= threshold - 1e-12
    cdf = np.zeros(mu.size + 1)
    absorbed = 0.0
    for i, j in enumerate(inv.ravel(), start=1):
        p = fft.irfft(fft.rfft(p, nfft) * K[j], nfft)[half:half + n_grid]  # the "same" part of the convolution
        absorbed += float(p[over].sum())
        p[over] = 0.0
        np.maximum(p, 0.0, out=p)
        cdf[i] = absorbed
    return cdf


def _smooth_cdf(cdf, dt_s):
    """Monotone C¹ interpolant (PCHIP) of a CDF sampled at iΔt; 0 before 0 and constant after the end, so the
    likelihood is smooth in t0 (needed for the Hessian)."""
    from scipy.interpolate import PchipInterpolator

    tg = np.arange(cdf.size) * dt_s
    f = PchipInterpolator(tg, cdf, extrapolate=False)

    def F(t):
        t = np.asarray(t, float)
        out = f(np.clip(t, 0.0, tg[-1]))
        return np.where(t <= 0, 0.0, out)
    return F


def _accumulator_nll(theta, h_levels, counts_lo, counts_hi, inputs, dt_s):
    """−log L of binned onsets for every heading level; counts_* hold the bin edges of each trial."""
    logk, logs, t0 = theta
    k, s = math.exp(logk), math.exp(logs)
    total = 0.0
    for hl in h_levels:
        F = _smooth_cdf(first_passage_cdf(k * inputs[hl], s, dt_s), dt_s)
        lo = F(counts_lo[hl] - t0)
        hi = F(counts_hi[hl] - t0)
        total -= float(np.sum(np.log(np.maximum(hi - lo, 1e-300))))
    return total


def fit_accumulator(data: OnsetData, inputs_t_s, inputs: dict, bin_s: float = 1 / 60, dt_s: float = 0.01,
                    group: str = "pooled", x0=None) -> OnsetFit:
    """Maximum-likelihood (k, σ, t0) of the model's own accumulator driven by a time-varying input θ_h(t).

    The accumulator runs at ``dt_s`` (the model's Δt) with drift k·θ(t) from the perturbation; the
    onset is t0 plus the first passage (:func:`first_passage_cdf`).

    Parameters
    ----------
    data : OnsetData
        The trials; their headings must be keys of ``inputs``.
    inputs_t_s : numpy.ndarray
        Sample times of the inputs [s].
    inputs : dict of float to numpy.ndarray
        Heading offset [deg] -> θ(t) [rad] (e.g. from :func:`load_tracksim`).
    bin_s : float, optional
        Time quantisation of the data [s] (default 1/60).
    dt_s : float, optional
        Accumulator step Δt [s] (default 0.01).
    group : str, optional
        Label of the fit.
    x0 : array_like, optional
        Start (log k, log σ, t0); default the best of a small grid.

    Returns
    -------
    OnsetFit
        Estimates with standard errors; ``extra`` holds the resampled inputs.
    """
    h_deg = np.round(np.degrees(data.heading_rad), 6)
    levels = tuple(sorted(set(h_deg.tolist())))
    missing = [h for h in levels if h not in inputs]
    if missing:
        raise ValueError(f"no perceptual input for heading(s) {missing} deg; inputs have {sorted(inputs)}")
    t_max = float(data.onset_s.max()) + bin_s
    n = int(math.ceil(t_max / dt_s)) + 1
    tg = np.arange(n) * dt_s
    if tg[-1] > inputs_t_s[-1]:
        raise ValueError(f"perceptual input ends at {inputs_t_s[-1]:.3f} s but onsets reach {t_max:.3f} s")
    res_inputs = {h: np.interp(tg[:-1], inputs_t_s, inputs[h]) for h in levels}
    lo = {h: data.onset_s[h_deg == h] - bin_s / 2 for h in levels}
    hi = {h: data.onset_s[h_deg == h] + bin_s / 2 for h in levels}
    t0_max = float(data.onset_s.min()) - bin_s / 2 - 1e-6
    f = lambda th: _accumulator_nll(th, levels, lo, hi, res_inputs, dt_s)  # noqa: E731
    if x0 is None:
        best = None
        for lk in np.log([50.0, 150.0, 500.0, 1500.0]):
            for t0 in (0.05, min(0.15, t0_max - 0.01)):
                val = f((lk, math.log(0.9), t0))
                if best is None or val < best[0]:
                    best = (val, np.array([lk, math.log(0.9), t0]))
        x0 = best[1]
    bounds = [(x0[0] - 6, x0[0] + 6), (math.log(0.05), math.log(20.0)), (0.0, t0_max)]
    # The numerical first-passage likelihood is only piecewise smooth at the 1e-5 scale, so gradient steps can stall
    # (L-BFGS-B "ABNORMAL"); derivative-free Powell and Nelder-Mead polish, and the best point is kept.
    res = optimize.minimize(f, x0, method="L-BFGS-B", bounds=bounds, options={"eps": 1e-5})
    tries = [res]
    for _ in range(2):
        best = min(tries, key=lambda r: r.fun)
        tries.append(optimize.minimize(f, best.x, method="Powell", bounds=bounds, options={"xtol": 1e-5,
                                                                                              "ftol": 1e-9}))
    best = min(tries, key=lambda r: r.fun)
    res2 = optimize.minimize(f, best.x, method="Nelder-Mead", options={"xatol": 1e-5, "fatol": 1e-6,
                                                                         "maxiter": 800})
    if res2.fun <= best.fun and 0 <= res2.x[2] <= t0_max:
        best = res2
    xhat = np.clip(best.x, [b[0] for b in bounds], [b[1] for b in bounds])
    res2 = best
    values, se = _values_and_stderr(f, xhat, np.array([2e-3, 2e-3, min(4e-3, max(1e-5, (t0_max - xhat[2]) / 4))]))
    fit = OnsetFit(values=values, stderr=se, neg_log_likelihood=float(f(xhat)), n_trials=int(data.onset_s.size),
                   converged=bool(res.success or res2.success), t0_at_bound=bool(xhat[2] > t0_max - 1e-4),
                   bin_s=bin_s, group=group)
    fit.extra = {"dt_s": dt_s, "inputs_t_s": inputs_t_s, "inputs": res_inputs}
    return fit


def accumulator_cdf(fit: OnsetFit, heading_deg: float, t_s):
    """Predicted onset CDF of a :func:`fit_accumulator` fit.

    Parameters
    ----------
    fit : OnsetFit
        An accumulator fit.
    heading_deg : float
        A heading offset of the fit's inputs [deg].
    t_s : array_like
        Times [s].

    Returns
    -------
    numpy.ndarray
        P(onset ≤ t) at ``t_s``.
    """
    dt = fit.extra["dt_s"]
    theta = fit.extra["inputs"][heading_deg]
    cdf = first_passage_cdf(fit.values["k_per_rad_s"] * theta, fit.values["sigma_per_sqrt_s"], dt)
    return _smooth_cdf(cdf, dt)(np.asarray(t_s) - fit.values["t0_s"])


def plot_cdf_comparison(data: OnsetData, curves: dict, path=None, title: str | None = None):
    """Observed onset CDFs and densities per heading against model curves.

    Parameters
    ----------
    data : OnsetData
        The trials.
    curves : dict
        Label -> ``cdf(heading_deg, t_s)``.
    path : str or os.PathLike, optional
        Save the figure there, atomically, and close it.
    title : str, optional
        Figure title.

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    h_deg = np.round(np.degrees(data.heading_rad), 6)
    levels = sorted(set(h_deg.tolist()))
    fig, axes = plt.subplots(2, len(levels), figsize=(5 * len(levels), 7), squeeze=False)
    grid = np.linspace(0.0, 1.2, 481)
    edges = np.arange(-0.5, 73.0, 2.0) / 60
    for j, h in enumerate(levels):
        t = np.sort(data.onset_s[h_deg == h])
        ax = axes[0, j]
        ax.hist(t, bins=edges, density=True, color="0.8", label=f"observed (n = {t.size})")
        ax2 = axes[1, j]
        ax2.step(t, np.arange(1, t.size + 1) / t.size, where="post", color="0.3", lw=2, label="observed")
        for c, (label, cdf) in enumerate(curves.items()):
            F = np.asarray(cdf(h, grid))
            ax.plot(grid[1:] - np.diff(grid) / 2, np.diff(F) / np.diff(grid), color=f"C{c}", label=label)
            ax2.plot(grid, F, color=f"C{c}", label=label)
        ax.set_title(f"heading offset {h:g}°")
        ax.set_ylabel("density (1/s)")
        ax2.set_ylabel("cumulative probability")
        for a in (ax, ax2):
            a.set_xlabel("time to first steering (s)")
            a.set_xlim(0, 1.2)
            a.legend(fontsize=7)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    if path is not None:
        from ..io import atomic_savefig

        atomic_savefig(fig, path, dpi=110)
        plt.close(fig)
    return fig
