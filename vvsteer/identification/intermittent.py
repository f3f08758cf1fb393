"""Intermittent-driver fit (paper §2.1.2): adjustments, then K and c from amplitudes, k from timing.

1. **Decomposition.** The steering rate is a sum of bell-shaped motor primitives, δ̇(t) = Σ_j g_j Ġ(t − t_j)
   (Ġ: truncated Gaussian of duration ΔT, unit area; paper §2.1.2). Onsets t_j and amplitudes g_j [rad] are found
   by a forward scan of the forward-difference rate: where the unexplained rate departs from zero, a primitive
   is placed at the best-fitting recent onset and subtracted; all amplitudes are then refitted jointly
   (sparse least squares). Overlapping primitives are separated because each one starts from Ġ(0) = 0.
2. **Amplitudes.** At an adjustment the model sets g_j = ε̃_j, the (motor-noisy) prediction error
   ε_j = Δδ_j − P_p,j with Δδ = −K(c·r − ω*(T_P)) and P_p,j = Σ_{l<j} g_l H(t_j − t_l) (H: prediction primitive,
   paper §2.1.2, ``docs/model.md``). So g_j + P_p,j = −K(c·r_j − ω*_j) + motor noise, a nonlinear least-squares problem for K, c (and
   optionally T_P), solved with ``scipy.optimize.least_squares``.
3. **Timing.** Between adjustments the accumulator integrates A_i = A_{i−1} + k ε̃_i Δt from 0 to |A| = 1 (ε̃ the
   error with the sensory noise), so the reconstructed (noise-free) evidence S_j = Σ ε_i Δt over the interval
   before adjustment j satisfies k·|S_j| ≈ 1. ε(t) = Δδ(t) − P_p(t) is a small difference of large terms, so
   the timing also pins down K: amplitudes and timing are fitted jointly (``scipy.optimize.least_squares``,
   each block of residuals scaled to unit variance by re-weighting). Observation model: both blocks Gaussian,
   each with its own fitted σ, so this is the maximum-likelihood fit (``vvsteer.identification.likelihood``):
   log-likelihood, AIC/BIC, standard errors of K, c (T_P) and log k from the ``numdifftools`` Hessian of −ℓ,
   profile or bootstrap intervals. The timing block (``timing``):

   - ``"evidence"`` (default). The sensory noise enters the accumulator, so the scatter is in the evidence, not
     in k. The accumulator crosses the threshold within the last step, whose error ε̃_j is observed as the
     adjustment (g_j = ε̃_j up to motor noise), and so is the direction of the crossing, s_j = sign g_j: the
     evidence up to the sample before onset j plus half that step, s_j·S⁻_j + |g_j|Δt/2 = 1/k + e_j. Using the
     observed last step keeps the onset sample's noise (which the crossing selects) out of the residual, and
     the half step is the mean overshoot. The accumulated sensory noise is a random walk, Var(e_j) = σ_t²·T_j
     (T_j the interval); onset errors of a noisy decomposition add a part that does not grow with T_j, so
     Var(e_j) = σ_t²·(T_j + T_0), with T_0 ≥ 0 estimated by maximum likelihood between the re-weighting passes
     and then held fixed (for a Gaussian model the variance parameters are information-orthogonal to K, c, k,
     so the standard errors are unaffected to first order). Weighting by 1/T_j also removes the bias that the
     noise-determined interval lengths put on K.
   - ``"threshold"``: k·|S_j| − 1, in threshold units, unweighted: the scatter of |S_j| dilutes k (regression
     dilution, k̂ ≈ (1/mean|S|)/(1 + CV²)) and lets the timing block pull K up.

Measured over 100 simulated logs (``docs/lab_logs.md`` §8; K = 2.3 s, k = 250, c = 0.8): with ``"evidence"``
the 95 % intervals (Wald and profile) cover K, c and k at the nominal rate (92–97 %); with ``"threshold"`` k is
15 % low and covered once, K 2.4 % high (36 %). Remaining approximations: the amplitudes' onset-sample noise is
selected by the crossing (the amplitude block alone puts K about 6 % high; the timing block carries most of
the information on K), and the Gaussian timing model is not the exact first-passage distribution.

4. **Accumulator noise** (when ``config.sigma_n > 0``). At each onset k·S_j + σ_n W_j + (sensory-noise
   evidence) = ±1 with W_j a Wiener increment over the interval T_j, so the threshold residuals
   u_j = k|S_j| − 1 (k = 1/mean|S|, threshold units) have variance ≈ (σ_n² + (kKσ_eff)²Δt)·T_j,
   σ_eff² = W_vis²σ_vis² + W_ves²σ_ves² (per-sample cue noise): σ̂_n² = Var(u)/mean(T) − (kKσ_eff)²Δt, a
   moment estimate with a bootstrap standard error (``accumulator_noise``). With accumulator noise the
   crossings are partly noise-driven (in the noise's direction), which the Gaussian timing block does not
   describe: k is biased high with ``"evidence"`` (at most +6 % at σ_n = 0.5, +27 to +130 % at σ_n = 1–2 per
   √s) and low with ``"threshold"`` (−23 to −41 %); see ``docs/lab_logs.md`` §6.

Supports ``k_acts_on="delta_error"`` and ``H_scaling="normalised"`` (the ``SteeringConfig`` defaults).
"""
from __future__ import annotations

import math

import numpy as np
from scipy import optimize

from .continuous import (
    FitResult,
    PathModel,
    log_speed,
    omega_star_expr,
    parse_free,
    perceived_gain_alpha,
    vaf,
)
from .logs import LabLog

__all__ = ["INTERMITTENT_FREE", "accumulator_noise", "decompose_adjustments", "fit_intermittent",
           "predicted_adjustment"]

#: The parameters that may be free in :func:`fit_intermittent` (k is always fitted).
INTERMITTENT_FREE = ("K", "c", "T_P")


def accumulator_noise(evidence, T_s, K, W_vis, config, n_boot: int = 500, seed: int = 0):
    """Moment estimate of the accumulator noise σ_n [1/√s] and its bootstrap standard error.

    In threshold units (k|S_j| ≈ 1 on average, k = 1/mean|S|) the relative spread u = |S|/mean|S| − 1
    has variance ≈ (σ_n² + (kKσ_eff)²Δt)·T; the sensory noise's share is subtracted (clipped at 0).

    Parameters
    ----------
    evidence : array_like
        The reconstructed |S_j| of the intervals ending at adjustments.
    T_s : array_like
        The intervals' durations T_j [s].
    K : float
        Steering gain K [s].
    W_vis : float
        Visual cue weight W_vis (W_ves = 1 − W_vis).
    config : SteeringConfig
        Gives σ_vis, σ_ves, Δt and the noise mode.
    n_boot : int, optional
        Bootstrap resamples (default 500).
    seed : int, optional
        Seed of the bootstrap (default 0).

    Returns
    -------
    sigma_n : float
        The estimate [1/√s].
    stderr : float
        Its bootstrap standard error.
    """
    from vvsteer.model.perception import per_sample_std

    S, T_s = np.asarray(evidence, float), np.asarray(T_s, float)
    s_vis = per_sample_std(config.sigma_vis_rad_s, config.dt_s, config.noise_mode)
    s_ves = per_sample_std(config.sigma_ves_rad_s, config.dt_s, config.noise_mode)
    s_eff2 = W_vis ** 2 * s_vis ** 2 + (1 - W_vis) ** 2 * s_ves ** 2

    def est(SS, tt):
        k = 1.0 / float(np.mean(SS))
        sens = (k * K) ** 2 * s_eff2 * config.dt_s
        return math.sqrt(max(float(np.var(SS * k - 1.0)) / float(np.mean(tt)) - sens, 0.0))

    rng = np.random.default_rng(seed)
    boot = [est(S[i], T_s[i]) for i in (rng.integers(0, S.size, S.size) for _ in range(n_boot))]
    return est(S, T_s), float(np.std(boot, ddof=1))


def default_config():
    """``SteeringConfig(driver="intermittent")``: the paper's values for the parameters that are not free."""
    from vvsteer.model import SteeringConfig

    return SteeringConfig(driver="intermittent")


def decompose_adjustments(rate_rad_s, dt_s: float, Gdot, min_amplitude_rad: float = 1e-5,
                          tol_rad_s: float | None = None, window: int = 4, lookback: int | None = None,
                          refit: bool = True):
    """Onset indices and amplitudes [rad] of bell-shaped adjustments explaining a steering-rate signal.

    The signal is scanned forwards; where the residual (signal minus the primitives found so far) first
    exceeds ``tol_rad_s``, a primitive is placed at the onset among the last ``lookback`` samples that best
    fits the next ``window`` samples (least squares) and subtracted. Primitives smaller than
    ``min_amplitude_rad`` are then dropped and all amplitudes refitted jointly (sparse least squares).

    Parameters
    ----------
    rate_rad_s : array_like
        Steering rate δ̇ [rad/s], uniformly sampled, at least twice the primitive's length.
    dt_s : float
        Sample interval Δt [s].
    Gdot : array_like
        The motor primitive Ġ [1/s] sampled at ``dt_s`` (unit area, Ġ[0] = 0; paper §2.1.2).
    min_amplitude_rad : float, optional
        Smallest amplitude kept [rad] (default 1e-5).
    tol_rad_s : float, optional
        Residual rate that starts a new adjustment [rad/s]; default 1e-7 × max|δ̇|, right for noise-free
        (simulated) steering; for measured steering about 5× the rate-noise std.
    window : int, optional
        Samples after the onset used to place it (default 4; about 10 for measured steering).
    lookback : int, optional
        Samples before the detection searched for the onset (default half the primitive's length).
    refit : bool, optional
        Refit all amplitudes jointly at the end (default True).

    Returns
    -------
    onsets : numpy.ndarray
        Onset sample indices, ascending.
    amplitudes : numpy.ndarray
        Amplitudes g_j [rad].
    reconstructed : numpy.ndarray
        Σ_j g_j Ġ(t − t_j) at the samples of ``rate_rad_s``.
    """
    from scipy.sparse import csc_matrix
    from scipy.sparse.linalg import lsqr

    x = np.asarray(rate_rad_s, float)
    G = np.asarray(Gdot, float)
    L = G.size
    n = x.size
    if n < 2 * L:
        raise ValueError(f"steering signal has {n} samples; the decomposition needs at least {2 * L}")
    if not np.all(np.isfinite(x)):
        raise ValueError(f"steering rate, row {int(np.flatnonzero(~np.isfinite(x))[0])}: not finite")
    if tol_rad_s is None:
        tol_rad_s = 1e-7 * max(float(np.max(np.abs(x))), 1e-12)
    W = int(window)
    lookback = int(lookback or L // 2)
    resid = np.concatenate((x, np.zeros(L + W)))
    onsets: list[int] = []
    amps: list[float] = []
    m = 0
    while m < n:
        if abs(resid[m]) <= tol_rad_s:
            m += 1
            continue
        best = None
        lo_w = max(0, m - lookback)
        seg = resid[lo_w:m + W]
        for i in range(max(0, m - lookback), m):
            atom = np.zeros(seg.size)
            s0 = i - lo_w
            atom[s0:s0 + L] = G[: max(0, min(L, seg.size - s0))]
            aa = float(atom @ seg) / float(atom @ atom)
            sse = float(np.sum((seg - aa * atom) ** 2))
            if best is None or sse < best[0]:
                best = (sse, i, aa)
        if best is not None:  # always subtract, so a small primitive cannot leave a residual behind
            _, i, aa = best
            resid[i:i + L] -= aa * G
            onsets.append(i)
            amps.append(aa)
            # joint refit of the recent primitives on the data seen so far (up to m + W): errors of earlier
            # amplitudes are corrected instead of propagating into later picks
            near = [j for j in range(len(onsets)) if onsets[j] >= m - 2 * L]
            lo = min(onsets[j] for j in near)
            hi = m + W
            seg = resid[lo:hi].copy()
            M = np.zeros((hi - lo, len(near)))
            for col, j in enumerate(near):
                s0 = onsets[j] - lo
                seg_len = min(L, hi - onsets[j])
                M[s0:s0 + seg_len, col] = G[:seg_len]
                seg[s0:s0 + seg_len] += amps[j] * G[:seg_len]
            sol, *_ = np.linalg.lstsq(M, seg, rcond=None)
            for col, j in enumerate(near):
                resid[onsets[j]:onsets[j] + L] -= (sol[col] - amps[j]) * G
                amps[j] = float(sol[col])
        m += 1
    keep = np.abs(np.asarray(amps)) >= min_amplitude_rad
    order = np.argsort(np.asarray(onsets, int)[keep], kind="stable")
    on = np.asarray(onsets, int)[keep][order]
    amps = list(np.asarray(amps)[keep][order])
    if on.size and not refit:
        am = np.asarray(amps)
        recon = x - resid[:n]
    elif on.size:
        rows = (on[:, None] + np.arange(L)[None, :]).ravel()
        cols = np.repeat(np.arange(on.size), L)
        M = csc_matrix((np.tile(G, on.size), (rows, cols)), shape=(n + L, on.size))
        am = lsqr(M, np.concatenate((x, np.zeros(L))), x0=np.asarray(amps), atol=1e-14, btol=1e-14)[0]
        recon = (M @ am)[:n]
    else:
        am = np.zeros(0)
        recon = np.zeros(n)
    return on, am, recon


def _interval_variance_offset(residuals, T_s) -> float:
    """Maximum-likelihood T_0 ≥ 0 of residuals e_j ~ N(0, σ²·(T_j + T_0)), σ² profiled out.

    The timing residuals of :func:`fit_intermittent`: the sensory noise accumulated over an interval of length
    T_j has variance ∝ T_j; errors of the decomposed onset times add a part that does not grow with T_j.

    Parameters
    ----------
    residuals : array_like
        Residuals e_j (any unit).
    T_s : array_like
        Interval lengths T_j [s], positive.

    Returns
    -------
    float
        T_0 [s], in [0, 100·max T_j] (the upper end: the variance does not grow with T_j).
    """
    e2 = np.asarray(residuals, float) ** 2
    T = np.asarray(T_s, float)

    def nll(T0):
        v = T + T0
        return 0.5 * (float(np.sum(np.log(v))) + e2.size * math.log(max(float(np.mean(e2 / v)), 1e-300)))

    hi = 100.0 * float(np.max(T))
    best = optimize.minimize_scalar(nll, bounds=(0.0, hi), method="bounded", options={"xatol": 1e-6})
    cands = [(nll(0.0), 0.0), (nll(hi), hi)] + ([(float(best.fun), float(best.x))] if best.success else [])
    return min(cands)[1]


def _primitives(config):
    from vvsteer.model.primitives import motor_primitive_rate, prediction_primitive
    from vvsteer.model.vehicle import discretise, vehicle_from_config

    if config.k_acts_on != "delta_error":
        raise ValueError("intermittent fit: only k_acts_on='delta_error' is supported")
    if config.H_scaling != "normalised":
        raise ValueError("intermittent fit: only H_scaling='normalised' is supported")
    F, g = discretise(vehicle_from_config(config), config.dt_s, "euler")
    Gdot = motor_primitive_rate(config.delta_T_s, config.dt_s)
    H = prediction_primitive(F, g, config.delta_T_s, config.dt_s, config.H_duration_s)
    return Gdot, H


def predicted_adjustment(onsets, amps, H, n: int) -> np.ndarray:
    """Predicted adjustment P_p,i = Σ_{l: i_l < i} g_l H(i − i_l) at every sample.

    The value at an onset excludes that onset's own adjustment (H[0] = 0).

    Parameters
    ----------
    onsets : array_like of int
        Onset sample indices.
    amps : array_like
        Amplitudes g_l [rad].
    H : numpy.ndarray
        The prediction primitive H sampled at Δt (paper §2.1.2).
    n : int
        Number of samples.

    Returns
    -------
    numpy.ndarray
        P_p [rad], shape (n,).
    """
    Pp = np.zeros(n + H.size)
    for i, a in zip(onsets, amps):
        Pp[i + 1:i + H.size] += a * H[1:]  # H[0] = 0
    return Pp[:n]


def fit_intermittent(log: LabLog, free=("K", "c"), config=None, initial: dict | None = None,
                     path: str = "auto", omega_star_mode: str | None = None,
                     min_amplitude_rad: float = 1e-5, tol_rad_s: float | None = None,
                     window: int = 4, ci: str = "profile", level: float = 0.95, n_boot: int = 200,
                     seed: int = 0, timing: str = "evidence") -> FitResult:
    """Fit the intermittent driver (paper §2.1.2): K, c (and T_P) from adjustment amplitudes, k from timing.

    Parameters
    ----------
    log : LabLog
        The log, sampled at ``config.dt_s``.
    free : str or sequence of str, optional
        Some of K (K [s]), c (c [-]), T_P (T_P [s]); the accumulator gain k [1/(rad·s)] is always fitted
        (a ``"k"`` in the list is ignored). Default K, c.
    config : SteeringConfig, optional
        Values of the parameters that are not free, Δt, ΔT and the vehicle of the primitives
        (default ``SteeringConfig(driver="intermittent")``); with ``sigma_n > 0`` σ_n is estimated too.
    initial : dict, optional
        Start values per free parameter (short names, and ``"k"``).
    path : {"auto", "log", "slalom"}, optional
        Desired path from the log's y_target_m, the config's slalom, or the log's if present.
    omega_star_mode : {"arc", "arc_small_angle"}, optional
        Default ``config.omega_star_mode``.
    min_amplitude_rad, tol_rad_s, window
        Settings of :func:`decompose_adjustments`.
    ci : {"profile", "bootstrap", "wald", "none"}, optional
        Interval method (default profile likelihood; see :func:`vvsteer.identification.likelihood.analyse`);
        the interval of k is that of log k, transformed.
    level : float, optional
        Coverage of the intervals (default 0.95).
    n_boot, seed : int, optional
        Resamples and seed of ``ci="bootstrap"`` (default 200, 0).
    timing : {"evidence", "threshold"}, optional
        Residual of the timing block. ``"evidence"`` (default): s_j·S⁻_j + |g_j|Δt/2 − 1/k in evidence units
        [rad·s] (the noise-free evidence up to the sample before the onset, in the direction s_j = sign g_j of
        the crossing, plus half the observed last step), scaled by 1/√(T_j + T_0) (interval length T_j;
        T_0 ≥ 0 fitted, reported as ``quality["timing_T0_s"]``): the sensory noise enters the accumulator, so
        the scatter is in the evidence and grows with T_j.
        ``"threshold"``: k·|S_j| − 1 in threshold units, which biases k low (regression dilution) and K up
        (docs/lab_logs.md §8).

    Returns
    -------
    FitResult
        ``model="intermittent"``; ``vaf`` is the VAF of the adjustment amplitudes; also
        ``onsets_s`` and ``amplitudes_rad`` of the decomposition.

    Raises
    ------
    ValueError
        For bad free parameters, a sample interval other than ``config.dt_s``, irregular sampling,
        options the fit does not support, or fewer than 5 adjustments.

    Examples
    --------
    >>> from vvsteer import SteeringConfig
    >>> from vvsteer.identification.logs import read_log
    >>> from vvsteer.identification.intermittent import fit_intermittent
    >>> log = read_log("out/run/timeseries.csv")  # doctest: +SKIP
    >>> fit = fit_intermittent(log, "K,c", config=SteeringConfig(alpha=0.6))  # doctest: +SKIP
    >>> fit.values["K_s"], fit.values["k"], fit.quality["n_adjustments"]  # doctest: +SKIP
    """
    if isinstance(free, str):
        free = [f.strip() for f in free.split(",")]
    free = [f for f in free if f != "k"]  # k is always estimated (from the timing)
    free = parse_free(free, INTERMITTENT_FREE) if free else ()
    if timing not in ("threshold", "evidence"):
        raise ValueError(f"timing must be 'threshold' or 'evidence', got {timing!r}")
    config = config or default_config()
    mode = omega_star_mode or config.omega_star_mode
    if abs(log.dt_s - config.dt_s) > 1e-9 * config.dt_s:
        raise ValueError(f"the log's sample interval {log.dt_s:g} s differs from config.dt_s = {config.dt_s:g} s; "
                         "resample the log or set dt_s so that the primitives match the samples")
    if log.warnings and not log.resampled:
        raise ValueError("the log's sampling is irregular; read it with resample=True for the fit")
    Gdot, H = _primitives(config)
    alpha = perceived_gain_alpha(log, config)
    v = log_speed(log, config)
    pm = PathModel(log, config, path)
    t = log["t_s"]
    dt = log.dt_s
    delta = log["steering_wheel_angle_rad"]
    n = t.size
    rate = np.concatenate((np.diff(delta) / dt, [0.0]))
    onsets, amps, recon = decompose_adjustments(rate[:-1], dt, Gdot, min_amplitude_rad, tol_rad_s, window)
    if onsets.size < 5:
        raise ValueError(f"only {onsets.size} steering adjustments found; need at least 5 to fit")
    Pp = predicted_adjustment(onsets, amps, H, n)
    X, Y, psi, r = (log[c] for c in ("x_m", "y_m", "psi_rad", "yaw_rate_rad_s"))
    fixed = {"K": float(config.K_s), "c": config.W_vis + (1 - config.W_vis) * alpha, "T_P": float(config.T_P_s)}
    start = dict(fixed)
    start.update(initial or {})
    T_P_max = 5.0 if "T_P" in free else start["T_P"]
    use = np.flatnonzero(X[onsets] + v * T_P_max <= pm.x_max) if pm.x_max < math.inf else np.arange(onsets.size)
    if use.size < max(5, 3 * len(free)):
        raise ValueError(f"only {use.size} adjustments have the preview point inside the logged path")
    idx = onsets[use]
    target = amps[use] + Pp[idx]

    all_i = np.arange(n)
    bnd = np.concatenate(([0], onsets))

    def unpack(p):
        d = dict(fixed)
        d.update(dict(zip(free, p[:-1])))
        d["k"] = math.exp(p[-1])
        return d

    def model_dd(d, i):
        y_t = pm.numpy(X[i] + v * d["T_P"])
        om = omega_star_expr(np, X[i], Y[i], psi[i], y_t, v, d["T_P"], mode)
        return -d["K"] * (d["c"] * r[i] - om)

    def cum_evidence(d):
        eps = model_dd(d, all_i) - Pp
        return np.concatenate(([0.0], np.cumsum(eps[1:] * dt)))  # no accumulation at i = 0 (the engine's step order, docs/model.md)

    def evidence(d):
        S = cum_evidence(d)
        return np.abs(S[bnd[1:]] - S[bnd[:-1]])[use]  # intervals ending at adjustments with valid preview

    # timing="evidence": the noise-free evidence up to the sample before each onset, in the direction of the
    # crossing (the adjustment's sign), plus half of the observed last step (the accumulator crosses within that
    # step, and the error that made it cross is the adjustment, ε̃_j = g_j), against 1/k. The sensory noise
    # integrated over the interval is a random walk, variance ∝ T_j; errors of the decomposed onsets add a part
    # that does not grow with T_j: Var = σ_t²·(T_j + T_0), T_0 ≥ 0 estimated by maximum likelihood between the
    # passes below (docs/lab_logs.md §6, §8)
    half_step = 0.5 * amps[use] * dt
    T_int = np.maximum((t[bnd[1:]] - t[bnd[:-1]])[use], dt)  # an interval holds at least one sample
    T_0 = [0.0]

    def evidence_before(d):
        """s_j·S⁻_j + |g_j|Δt/2, s_j = sign g_j the observed direction of the crossing."""
        S = cum_evidence(d)
        return np.sign(half_step) * (S[bnd[1:] - 1] - S[bnd[:-1]])[use] + np.abs(half_step)

    def timing_prediction(d):
        """The timing block's prediction against zeros (residual −prediction)."""
        if timing == "evidence":
            return (1.0 / d["k"] - evidence_before(d)) / np.sqrt(T_int + T_0[0])
        return 1.0 - d["k"] * evidence(d)  # threshold units: the accumulator reaches 1 at each onset

    def resid(p, w_amp, w_time):
        d = unpack(p)
        r_amp = (model_dd(d, idx) - target) / w_amp
        return np.concatenate((r_amp, -timing_prediction(d) / w_time))

    lb = {"K": 0.05, "c": 0.0, "T_P": 0.2}
    ub = {"K": 20.0, "c": 3.0, "T_P": 5.0}
    d0 = dict(fixed)
    d0.update({f: min(max(start[f], lb[f]), ub[f]) for f in free})
    k0 = 1.0 / max(float(np.mean(evidence_before(d0) if timing == "evidence" else evidence(d0))), 1e-6)
    k0 = min(max(k0, 1e-2), 1e6)  # inside the search bounds of k
    x0 = [d0[f] for f in free] + [math.log(start.get("k", k0))]
    lo_b = [lb[f] for f in free] + [math.log(1e-2)]
    hi_b = [ub[f] for f in free] + [math.log(1e6)]
    w_amp = max(float(np.std(target)) * 0.3, 1e-6)
    w_time = 0.3 if timing == "threshold" else 0.3 / k0 / math.sqrt(float(np.mean(T_int)))
    for _ in range(2 if timing == "threshold" else 3):  # later passes: weights = residual scales of the first
        sol = optimize.least_squares(resid, x0, args=(w_amp, w_time), bounds=(lo_b, hi_b), x_scale="jac",
                                     xtol=1e-12, ftol=1e-12)
        na = idx.size
        w_amp = max(float(np.std(sol.fun[:na] * w_amp)), 1e-9)
        if timing == "evidence":  # the residuals' variance model σ_t²(T_j + T_0), T_0 by maximum likelihood
            T_0[0] = _interval_variance_offset(sol.fun[na:] * w_time * np.sqrt(T_int + T_0[0]), T_int)
            w_time = max(float(np.std(-timing_prediction(unpack(sol.x)))), 1e-12)
        else:
            w_time = max(float(np.std(sol.fun[na:] * w_time)), 1e-9)
        x0 = sol.x
    # Observation model: two Gaussian blocks, amplitudes and threshold residuals, each with its own σ
    # (profiled out); the re-weighted least squares above is its maximum-likelihood fit (docs/lab_logs.md).
    from .likelihood import GaussianBlocks, analyse

    rep = {"K": "K_s", "c": "c", "T_P": "T_P_s"}
    blocks = GaussianBlocks(
        names=tuple(rep[f] for f in free) + ("log_k",), theta=np.array(sol.x, float), lower=np.array(lo_b, float),
        upper=np.array(hi_b, float), predict=lambda th: [model_dd(unpack(th), idx), timing_prediction(unpack(th))],
        observed=[target.copy(), np.zeros(use.size)],
        block_names=("amplitude_rad", "threshold" if timing == "threshold" else "evidence"),
        description="adjustment amplitudes g_j + P_p,j [rad] = −K(c·r_j − ω*_j) + e_a, e_a iid N(0, σ_a²); " + (
            "threshold crossings k·|S_j| = 1 + e_t, e_t iid N(0, σ_t²); σ_a, σ_t fitted" if timing == "threshold"
            else "evidence at crossings s_j·S⁻_j + |g_j|·Δt/2 = 1/k + √(T_j + T_0)·e_t (S⁻_j up to the sample "
                 f"before onset j, s_j = sign g_j, T_j the interval, T_0 = {T_0[0]:.3g} s estimated and held fixed), e_t iid N(0, σ_t²) "
                 "[rad·√s]; σ_a, σ_t fitted"))
    lik = analyse(blocks, ci=ci, level=level, n_boot=n_boot, seed=seed)
    x_hat = lik.theta
    se = lik.stderr
    d = unpack(x_hat)
    evid = evidence(d)
    values = {"K_s": d["K"], "c": d["c"], "T_P_s": d["T_P"], "k": d["k"]}
    names = {"K": "K_s", "c": "c", "T_P": "T_P_s"}
    stderr = {"K_s": float("nan"), "c": float("nan"), "T_P_s": float("nan"), "k": d["k"] * float(se[-1])}
    cis = {"k": (math.exp(lik.ci[-1, 0]), math.exp(lik.ci[-1, 1])) if np.all(np.isfinite(lik.ci[-1]))
           else (float("nan"), float("nan"))}
    for i, f in enumerate(free):
        stderr[names[f]] = float(se[i])
        cis[names[f]] = (float(lik.ci[i, 0]), float(lik.ci[i, 1]))
    m = float(np.mean(evid))
    derived = {}
    notes = list(lik.notes)
    if "c" in free and abs(1 - alpha) > 1e-9:
        i = free.index("c")
        derived["W_vis"] = ((x_hat[i] - alpha) / (1 - alpha), se[i] / abs(1 - alpha))
        cis["W_vis"] = tuple(sorted((float((lik.ci[i, 0] - alpha) / (1 - alpha)),
                                     float((lik.ci[i, 1] - alpha) / (1 - alpha)))))
    elif "c" in free:
        notes.append("alpha = 1 (from the log's alpha column, or --alpha/--config, default 1): c = W_vis + W_ves = 1 "
                     "for any W_vis, so W_vis is not identifiable")
    if config.sigma_n > 0:  # accumulator noise enabled: estimate σ_n from the spread of the threshold residuals
        W_vis = derived["W_vis"][0] if "W_vis" in derived else config.W_vis
        T_int = (t[bnd[1:]] - t[bnd[:-1]])[use]
        sn, sn_se = accumulator_noise(evid, T_int, d["K"], W_vis, config)
        values["sigma_n"], stderr["sigma_n"] = sn, sn_se
    pred = model_dd(d, idx)
    duration = float(t[-1] - t[0])
    per_s = onsets.size / duration
    if per_s > 1.0 / config.delta_T_s * 2:
        notes.append(f"{per_s:.1f} adjustments/s found (more than 2 per ΔT): the steering signal is probably noisy; "
                     "set tol_rad_s to about 5x the rate-noise std and window to about 10")
    quality = {"vaf_amplitudes": vaf(target, pred), "vaf_decomposition": vaf(rate[:-1], recon),
               "n_adjustments": int(onsets.size), "adjustment_rate_per_min": onsets.size / (duration / 60),
               "evidence_cv": float(np.std(evid) / m), "alpha": alpha, "speed_m_s": v, "path_source": pm.source,
               "omega_star_mode": mode, "optimizer_status": str(sol.message)}
    if timing == "evidence":
        quality["timing_T0_s"] = T_0[0]
    cfg = config.to_dict() if hasattr(config, "to_dict") else dict(config)
    res = FitResult(model="intermittent", values=values, stderr=stderr, free=tuple(free) + ("k",),
                    vaf=quality["vaf_amplitudes"], n_samples=int(n), config=cfg, t_s=t[idx], measured=target,
                    predicted=pred, derived=derived, quality=quality, notes=notes, likelihood=lik, ci=cis)
    # the steering rate this fit predicts, for comparisons with other models on the same samples: the model's
    # amplitudes −K(c·r_j − ω*_j) − P_p,j at the decomposed onsets (observed ones where the preview point is
    # outside the logged path), each a primitive g_j Ġ(t − t_j) (paper §2.1.2)
    g_model = np.array(amps, float)
    g_model[use] = pred - Pp[idx]
    spikes = np.zeros(n - 1)
    spikes[onsets] = g_model
    rate_pred = np.convolve(spikes, Gdot)[:n - 1]
    res.rate_prediction = (np.arange(n - 1), rate[:-1].copy(), rate_pred, t[:-1].copy())
    res.onsets_s = t[onsets]
    res.amplitudes_rad = amps
    return res
