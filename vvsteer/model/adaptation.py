"""Behavioural adaptation mechanisms (A)–(F) of the paper (§2.1.5; ``docs/model.md``).

All mechanisms start from the pre-exposure driver (gains ``k0``, ``K0`` from the α = 1 grid search and
cue weights from r = σ⁻², Eq. 3) and report ``n_runs`` consecutive runs at one motion scaling α:

- ``none``: no change.
- ``A``: reliability-based reweighting. After every run, Eq. 4 reliabilities are estimated from the
  perceived cues against the true yaw rate and Eq. 3 gives the weights of the next run. The reported
  runs are preceded by ``n_convergence_runs`` (2) runs from the initial weights, and reweighting goes
  on during the reported runs.
- ``B``: vestibular rescaling ω̂_ves = (αω + ν_ves)/α plus reweighting as in (A). At α = 0 the
  rescaling is undefined: ``B_alpha0="vis_only"`` uses W_vis = 1, ``"skip"`` returns no result.
- ``C``: grid search over the steering gain K (k = k0), minimising the mean J_tot of ``n_runs`` runs.
- ``D``: grid search over the accumulator gain k (K = K0). Intermittent driver only.
- ``E``: (A) + (C) + (D). ``E_search="nested"``: at every (k, K) grid point, the convergence runs then
  the reported runs with continued reweighting; the point with the lowest mean J_tot of the reported
  runs wins. ``"sequential"``: the weights are first converged at (k0, K0), then every grid point runs
  the reported runs with continued reweighting starting from those weights. For the continuous driver
  (no k) E is (A) + (C).
- ``F``: grid search over W_vis (W_ves = 1 − W_vis), no reliability estimation.

Randomness and held-out evaluation: a mechanism at one α takes one ``SeedSequence``. The runs it
*reports* use child keys 0 (convergence runs) and 1 (reported runs) of it (``run_seeds``); a search
(C, D, E, F) *selects* its optimum on a disjoint set, child keys 2 (convergence) and 3 (runs), and then
reports fresh runs at the optimum on the report set. So the reported costs of a searched mechanism are
not biased low by the selection (no winner's curse), and the same seed given to every (mechanism, α)
gives common random numbers across conditions within each set. Every grid point of a search uses the
same selection seeds, so the argmin is not driven by noise differences between points.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.random import SeedSequence

from .config import SteeringConfig
from .perception import optimal_weights, weights_from_noise
from .result import concat_results
from .simulator import SimulationResult, per_run_values, prepare, run_prepared, run_seeds

__all__ = ["GRID_K", "GRID_W", "GRID_k", "MECHANISMS", "REPORT_KEYS", "REWEIGHTING", "SELECT_KEYS", "ChainRuns",
           "MechanismResult", "adapt_R", "default_grids", "initial_W_vis", "reweighted_W_vis", "reweighting_chains",
           "run_mechanism", "simulate_R_adapted"]

MECHANISMS = ("none", "A", "B", "C", "D", "E", "F")
#: Mechanisms that re-estimate the cue weights after every run (the corrected labels).
REWEIGHTING = ("A", "B", "E")

#: Default search grids; the grids actually used are recorded in every result.
GRID_k = tuple(float(x) for x in np.r_[np.arange(50.0, 1000.0 + 1, 50.0), [1200.0, 1600.0, 2000.0]])
GRID_K = tuple(float(x) for x in np.round(np.arange(1.0, 3.0 + 1e-9, 0.04), 2))
GRID_W = tuple(float(x) for x in np.round(np.arange(0.0, 1.0 + 1e-9, 0.05), 2))


def default_grids() -> dict:
    """The default search grids: ``{"k": …, "K_s": …, "W_vis": …}``."""
    return {"k": GRID_k, "K_s": GRID_K, "W_vis": GRID_W}


#: Child keys of a condition's seed: (convergence, runs) of the report set and of the selection set.
REPORT_KEYS = (0, 1)
SELECT_KEYS = (2, 3)


def _as_seed(seed) -> SeedSequence:
    return seed if isinstance(seed, SeedSequence) else SeedSequence(seed)


def _child(seed: SeedSequence, key: int) -> SeedSequence:
    return SeedSequence(seed.entropy, spawn_key=tuple(seed.spawn_key) + (key,))


def reweighted_W_vis(result: SimulationResult, previous_W_vis) -> np.ndarray:
    """Mechanism (A): next-run W_vis from Eq. 4 reliabilities of ``result`` fed into Eq. 3.

    Where Eq. 3 is undefined (both reliabilities infinite, ``reliability_inputs="literal"`` at α = 1)
    the previous weight is kept.
    """
    r_vis, r_ves = result.reliabilities()
    with np.errstate(invalid="ignore", divide="ignore"):
        w = np.where(np.isinf(r_vis) & np.isfinite(r_ves), 1.0,
                     np.where(np.isinf(r_ves) & np.isfinite(r_vis), 0.0, optimal_weights(r_vis, r_ves)[0]))
    w = np.where(np.isfinite(w), w, np.asarray(previous_W_vis, float))
    return np.clip(w, 0.0, 1.0)


def initial_W_vis(config: SteeringConfig) -> float:
    """Pre-exposure W_vis from the true reliabilities r = σ⁻² (paper §2.1.4; 0.5 when σ_vis = σ_ves)."""
    return float(weights_from_noise(config.sigma_vis_rad_s, config.sigma_ves_rad_s)[0])


def _take(result: SimulationResult, idx) -> SimulationResult:
    idx = np.asarray(idx, int)
    arr = lambda name: getattr(result, name)[idx]  # noqa: E731
    return SimulationResult(
        config=result.config, seeds=[result.seeds[i] for i in idx],
        params={k: v[idx] for k, v in result.params.items()},
        J_path=arr("J_path"), J_steer=arr("J_steer"), J_tot=arr("J_tot"),
        n_adjustments=arr("n_adjustments"), diverged=arr("diverged"), n_samples=arr("n_samples"),
        peak_yaw_rate_rad_s=arr("peak_yaw_rate_rad_s"), ssq_vis=arr("ssq_vis"), ssq_ves=arr("ssq_ves"),
        sum_r2=arr("sum_r2"), adjustments=[result.adjustments[i] for i in idx],
        timeseries=[result.timeseries[i] for i in idx if i < len(result.timeseries)])


class ChainRuns:
    """Reported runs of P reweighting chains run in lock step: ``steps[j]`` holds run j of all chains."""

    def __init__(self, steps: list[SimulationResult], history: np.ndarray):
        self.steps = steps
        self.history = history  # (P, n_convergence + n_report + 1) W_vis before each run (+ final)

    @property
    def J_tot_mean(self) -> np.ndarray:
        """Mean J_tot over the reported runs, per chain."""
        return np.mean([s.J_tot for s in self.steps], axis=0)

    def chain(self, p: int) -> SimulationResult:
        """The reported runs of chain ``p`` as one result."""
        return concat_results([_take(s, [p]) for s in self.steps])


def reweighting_chains(prep, W0, n_convergence: int, n_report: int, seed, record: int = 0,
                       keys: tuple = REPORT_KEYS, **per_chain) -> ChainRuns:
    """Run P independent reweighting chains (mechanism A) in lock step, one batched call per run index.

    W0 and every ``per_chain`` value (any per-run parameter) are scalars or arrays of length P. Run j
    of every chain uses the same seed (convergence runs: child ``keys[0]`` of ``seed``; reported:
    child ``keys[1]``). After every run, Eq. 4 → Eq. 3 gives each chain's next W_vis; with
    ``reweight_during_report=False`` the weights stay at their value after the convergence runs.
    ``record``: keep time series of the first ``record`` reported runs of chain 0.
    """
    seed = _as_seed(seed)
    P = max([np.size(W0)] + [np.size(v) for v in per_chain.values()])
    W = np.broadcast_to(np.asarray(W0, float), (P,)).copy()
    conv_seeds = run_seeds(_child(seed, keys[0]), n_convergence)
    rep_seeds = run_seeds(_child(seed, keys[1]), n_report)
    keep_reweighting = prep.config.reweight_during_report
    history = [W.copy()]
    steps: list[SimulationResult] = []
    for j, ss in enumerate(conv_seeds + rep_seeds):
        is_report = j >= n_convergence
        rec = 1 if (is_report and j - n_convergence < record) else 0
        values = per_run_values(prep.config, P, dict(per_chain, W_vis=W))
        res = run_prepared(prep, [ss] * P, values, record=rec)
        if is_report:
            steps.append(res)
        if keep_reweighting or not is_report:
            W = reweighted_W_vis(res, res.params["W_vis"])
        history.append(W.copy())
    return ChainRuns(steps, np.array(history).T)


@dataclass
class MechanismResult:
    """The reported runs of one mechanism at one α, the adapted parameters and any grid search.

    ``runs``: the ``n_runs`` reported runs; ``k``, ``K_s``: gains used; ``W_vis_runs``: W_vis of each
    reported run; ``W_vis_history``: every weight from the initial one (reweighting mechanisms);
    ``grid``: {"names": [...], "values": {name: list}, "J_tot_mean": nested list} when searched.
    """

    mechanism: str
    alpha: float
    k: float
    K_s: float
    runs: SimulationResult | None
    W_vis_runs: np.ndarray
    W_vis_history: np.ndarray | None = None
    grid: dict | None = None
    skipped: str | None = None

    def mean(self, name: str) -> float:
        if self.runs is None:
            return float("nan")
        return float(np.mean(getattr(self.runs, name)))

    @property
    def W_vis(self) -> float:
        return float(np.mean(self.W_vis_runs)) if self.W_vis_runs.size else float("nan")

    def plot(self, kind: str = "both", run: int = 0, **kw):
        """Figure of reported run ``run`` (needs ``record``); see ``SimulationResult.plot``."""
        if self.runs is None:
            raise ValueError(f"mechanism {self.mechanism} at alpha={self.alpha} was skipped: {self.skipped}")
        return self.runs.plot(kind=kind, run=run, **kw)

    def save(self, out_dir) -> dict:
        """Write mechanism.json (summary incl. grid, weights, config, seeds) and the runs' files."""
        from pathlib import Path

        from ..io import atomic_write_json

        out = {"mechanism": atomic_write_json(Path(out_dir) / "mechanism.json",
                                              dict(self.summary(), config=self.runs.config.to_dict()
                                                   if self.runs is not None else None))}
        if self.runs is not None:
            out.update(self.runs.save(out_dir))
        return out

    def summary(self, per_run: bool = True) -> dict:
        out = {"mechanism": self.mechanism, "alpha": self.alpha, "k": self.k, "K_s": self.K_s,
               "skipped": self.skipped}
        if self.runs is not None:
            for name in ("J_path", "J_steer", "J_tot", "n_adjustments"):
                out[name] = self.mean(name)
                if per_run:
                    out[f"{name}_runs"] = [float(x) for x in getattr(self.runs, name)]
            out["n_diverged"] = int(np.sum(self.runs.diverged))
            out["peak_yaw_rate_deg_s"] = float(np.degrees(np.mean(self.runs.peak_yaw_rate_rad_s)))
            out["W_vis"] = self.W_vis
            out["W_vis_runs"] = [float(x) for x in self.W_vis_runs]
            out["W_vis_min"] = float(np.min(self.W_vis_runs))
            out["W_vis_max"] = float(np.max(self.W_vis_runs))
            if per_run:
                out["seeds"] = self.runs.seeds
        if self.W_vis_history is not None:
            out["W_vis_history"] = [float(x) for x in np.ravel(self.W_vis_history)]
        if self.grid is not None:
            out["grid"] = self.grid
        return out


def _grid_search(prep, names, axes, n_runs, seed, fixed: dict):
    """Exhaustive grid over per-run parameters on the selection seeds; every point uses the same runs.

    Returns the best point and the grid record (``J_tot_mean`` per point, ``J_tot_runs`` per point and
    run, the selection seed).
    """
    mesh = np.meshgrid(*[np.asarray(a, float) for a in axes], indexing="ij")
    n_pts = mesh[0].size
    select = _child(seed, SELECT_KEYS[1])
    seeds = run_seeds(select, n_runs) * n_pts
    over = {name: np.repeat(m.ravel(), n_runs) for name, m in zip(names, mesh)}
    over.update({k: v for k, v in fixed.items() if k not in over})
    res = run_prepared(prep, seeds, per_run_values(prep.config, len(seeds), over))
    J_runs = res.J_tot.reshape(n_pts, n_runs)
    J = J_runs.mean(axis=1)
    best = int(np.argmin(J))
    grid = {"names": list(names), "values": {n: [float(x) for x in a] for n, a in zip(names, axes)},
            "J_tot_mean": J.reshape(mesh[0].shape).tolist(),
            "J_tot_runs": J_runs.reshape(mesh[0].shape + (n_runs,)).tolist(),
            "n_select_runs": int(n_runs), "select_seed": {"entropy": select.entropy,
                                                          "spawn_key": list(select.spawn_key)}}
    point = {name: float(m.ravel()[best]) for name, m in zip(names, mesh)}
    return point, grid


def run_mechanism(config: SteeringConfig, mechanism: str, alpha: float, n_runs: int = 10, seed=0,
                  k0: float | None = None, K0: float | None = None, W0: float | None = None,
                  grids: dict | None = None, n_convergence_runs: int | None = None,
                  record: int = 0, prep=None, n_select_runs: int | None = None) -> MechanismResult:
    """Mechanism ``mechanism`` (none, A–F) at motion scaling ``alpha``: ``n_runs`` reported runs.

    The mechanisms of the paper's §2.1.5 (this module's docstring; ``docs/model.md``). A search (C, D,
    E, F) selects its optimum on the selection seeds and reports fresh runs on the report seeds.

    Parameters
    ----------
    config : SteeringConfig
        The driver and task; ``config.driver`` decides whether the accumulator gain k exists (D needs the
        intermittent driver).
    mechanism : str
        One of ``MECHANISMS``: ``"none"``, ``"A"`` … ``"F"``.
    alpha : float
        Motion scaling α (≥ 0) of the exposure.
    n_runs : int
        Number of reported runs.
    seed : int or SeedSequence
        Root seed of the condition; its child keys ``REPORT_KEYS`` and ``SELECT_KEYS`` give the report and
        selection run sets.
    k0, K0 : float or None
        Pre-exposure gains k and K [s] (default ``config.k``, ``config.K_s``).
    W0 : float or None
        Initial visual weight W_vis (default from r = σ⁻², Eq. 3; ``initial_W_vis``).
    grids : dict or None
        Replacements of ``default_grids()`` entries, ``{"k" | "K_s" | "W_vis": values}``.
    n_convergence_runs : int or None
        Runs before the reported ones in (A), (B), (E) (default ``config.n_convergence_runs``).
    record : int
        Keep the time series of the first ``record`` reported runs.
    prep : Prepared or None
        ``prepare(config)``, to share the precomputed inputs between calls (built when None).
    n_select_runs : int or None
        Runs per grid point of a search (C, D, E, F; default ``n_runs``), on the selection seeds.

    Returns
    -------
    MechanismResult
        The reported runs (``runs``), the gains used (``k``, ``K_s``), W_vis of each reported run, the
        weight history of a reweighting mechanism and the grid of a search; ``skipped`` (and ``runs``
        None) for (B) at α = 0 under ``B_alpha0="skip"``.

    Examples
    --------
    >>> from vvsteer import SteeringConfig, run_mechanism
    >>> res = run_mechanism(SteeringConfig(n_cones=4), "A", alpha=0.5, n_runs=3, seed=1)
    >>> res.runs.n_runs, res.W_vis_runs.shape, res.W_vis > 0.5  # vision weighted up at α = 0.5
    (3, (3,), True)
    >>> res = run_mechanism(SteeringConfig(n_cones=4), "C", alpha=0.5, n_runs=2, grids={"K_s": (1.5, 2.0, 2.5)})
    >>> res.K_s in (1.5, 2.0, 2.5), res.grid["names"]
    (True, ['K_s'])
    """
    if mechanism not in MECHANISMS:
        raise ValueError(f"mechanism={mechanism!r}; expected one of {MECHANISMS}")
    if not isinstance(n_runs, (int, np.integer)) or n_runs < 1:
        raise ValueError(f"n_runs must be a whole number >= 1, got {n_runs!r}")
    alpha = float(alpha)
    if not np.isfinite(alpha) or alpha < 0:
        raise ValueError(f"alpha must be a finite number >= 0, got {alpha!r}")
    if config.mechanism_labels == "literal":
        raise ValueError("mechanism_labels='literal' is not implemented: the literal labels contradict "
                         "the mechanism definitions; use 'corrected'")
    continuous = config.driver == "continuous"
    if mechanism == "D" and continuous:
        raise ValueError("mechanism D (accumulator gain k) is not applicable to the continuous driver")
    g = default_grids()
    for name, values in (grids or {}).items():
        if name not in g:
            raise ValueError(f"unknown grid {name!r}; grids are {sorted(g)}")
        if len(values) < 1:
            raise ValueError(f"grid {name!r} is empty")
        g[name] = tuple(float(x) for x in values)
    k0 = float(config.k if k0 is None else k0)
    K0 = float(config.K_s if K0 is None else K0)
    W0 = initial_W_vis(config) if W0 is None else float(W0)
    n_conv = config.n_convergence_runs if n_convergence_runs is None else int(n_convergence_runs)
    n_sel = n_runs if n_select_runs is None else n_select_runs
    if not isinstance(n_sel, (int, np.integer)) or n_sel < 1:
        raise ValueError(f"n_select_runs must be a whole number >= 1, got {n_select_runs!r}")
    seed = _as_seed(seed)
    rescale = mechanism == "B"
    if rescale and alpha == 0.0 and config.B_alpha0 == "skip":
        return MechanismResult(mechanism, alpha, k0, K0, None, np.zeros(0),
                               skipped="B undefined at alpha=0 (B_alpha0='skip')")
    prep = prep if prep is not None else prepare(config)
    fixed = dict(alpha=alpha, k=k0, K_s=K0, W_vis=W0, vestibular_rescaling=rescale)

    if mechanism in ("none", "C", "D", "F"):
        grid, point = None, {}
        if mechanism != "none":
            name = {"C": "K_s", "D": "k", "F": "W_vis"}[mechanism]
            point, grid = _grid_search(prep, [name], [g[name]], n_sel, seed, fixed)
        p = dict(fixed, **point)
        res = run_prepared(prep, run_seeds(_child(seed, REPORT_KEYS[1]), n_runs), per_run_values(config, n_runs, p),
                           record=record)
        return MechanismResult(mechanism, alpha, p["k"], p["K_s"], res, res.params["W_vis"].copy(), grid=grid)

    if mechanism in ("A", "B"):
        ch = reweighting_chains(prep, W0, n_conv, n_runs, seed, record=record, alpha=alpha, k=k0,
                                K_s=K0, vestibular_rescaling=rescale)
        res = ch.chain(0)
        return MechanismResult(mechanism, alpha, k0, K0, res, res.params["W_vis"].copy(), ch.history[0])

    # (E) = (A) + (C) + (D): select on the selection seeds, then report fresh chains at the optimum
    names = ["K_s"] if continuous else ["k", "K_s"]
    axes = [g[n] for n in names]
    mesh = np.meshgrid(*[np.asarray(a, float) for a in axes], indexing="ij")
    chain_params = {n: m.ravel() for n, m in zip(names, mesh)}
    if continuous:
        chain_params["k"] = k0
    nested = config.E_search == "nested"

    def start_weight(keys):  # sequential: the weights converged at (k0, K0) first
        return float(reweighting_chains(prep, W0, n_conv, 0, seed, keys=keys, alpha=alpha, k=k0,
                                        K_s=K0).history[0, -1])

    W_sel = W0 if nested else start_weight(SELECT_KEYS)
    ch = reweighting_chains(prep, W_sel, n_conv if nested else 0, n_sel, seed, keys=SELECT_KEYS, alpha=alpha,
                            **chain_params)
    J = ch.J_tot_mean
    best = int(np.argmin(J))
    grid = {"names": names, "values": {n: [float(x) for x in a] for n, a in zip(names, axes)},
            "J_tot_mean": J.reshape(mesh[0].shape).tolist(), "E_search": config.E_search,
            "n_select_runs": int(n_sel)}
    k_best = float(chain_params["k"][best]) if not continuous else k0
    K_best = float(chain_params["K_s"][best])
    W_rep = W0 if nested else start_weight(REPORT_KEYS)
    rep = reweighting_chains(prep, W_rep, n_conv if nested else 0, n_runs, seed, record=record, alpha=alpha,
                             k=k_best, K_s=K_best)
    res = rep.chain(0)
    return MechanismResult(mechanism, alpha, k_best, K_best, res, res.params["W_vis"].copy(),
                           rep.history[0], grid=grid)


# ------------------------------------------------------------------ R adaptation of the Kalman filter

def adapt_R(config: SteeringConfig, result) -> SteeringConfig:
    """Next run's config with the Kalman filter's R from the last run's residuals (the mechanism-(A)
    analogue, ``kalman R_adaptation="paper"``, Eq. 4).

    σ̂²_cue = (1/(N−1)) Σ_i (z_cue,i − r_i)², with the true r standing in for the prediction, as in
    the paper; uses the mean over the runs of ``result``.

    Parameters
    ----------
    config : SteeringConfig
        With ``perception="kalman"``.
    result : SimulationResult
        The last run(s): ``ssq_vis``, ``ssq_ves``, ``n_samples``.

    Returns
    -------
    SteeringConfig
        ``config`` with kalman ``R_adaptation="paper"`` and ``sigma_vis_hat_rad_s``, ``sigma_ves_hat_rad_s``
        (rad/s per sample) set.
    """
    dof = np.asarray(result.n_samples, float) - 1.0
    s_vis = float(np.sqrt(np.mean(result.ssq_vis / dof)))
    s_ves = float(np.sqrt(np.mean(result.ssq_ves / dof)))
    if not (s_vis > 0 and s_ves > 0 and math.isfinite(s_vis) and math.isfinite(s_ves)):
        raise ValueError("adapt_R: the run gave no usable residuals (did it diverge at once?)")
    kal = config.kalman.replace(R_adaptation="paper", sigma_vis_hat_rad_s=s_vis, sigma_ves_hat_rad_s=s_ves)
    return config.replace(kalman=kal)


def simulate_R_adapted(config: SteeringConfig, n_runs: int = 10, seed=0, n_convergence_runs: int | None = None,
                       simulate_fn=None, **per_run):
    """Consecutive runs of the Kalman driver with R re-estimated after every run (``adapt_R``).

    Parameters
    ----------
    config : SteeringConfig
        With ``perception="kalman"``.
    n_runs : int
        Reported runs, after ``n_convergence_runs`` (default ``config.n_convergence_runs``) runs.
    seed : int or SeedSequence
        Run j uses ``run_seeds(seed, n_conv + n_runs)[j]``.
    simulate_fn : callable, optional
        ``simulate_fn(config, seeds) -> SimulationResult``; default the simulator with ``per_run``.
    **per_run
        Per-run parameters (``PER_RUN``) of the default ``simulate_fn``.

    Returns
    -------
    (SimulationResult, list)
        The last ``n_runs`` runs as one result (config of the last), and the (σ̂_vis, σ̂_ves) (rad/s per
        sample) used in each of them.
    """
    import dataclasses

    from .kalman import kalman_options

    if simulate_fn is None:
        prep = prepare(config)  # R only changes the estimator, so the rest is built once

        def simulate_fn(c, seeds):
            fresh = dataclasses.replace(prep, config=c, estimators={}) if hasattr(prep, "estimators") else \
                dataclasses.replace(prep, config=c)
            return run_prepared(fresh, seeds, per_run_values(c, len(seeds), per_run))
    n_conv = config.n_convergence_runs if n_convergence_runs is None else int(n_convergence_runs)
    seeds = run_seeds(seed, n_conv + n_runs)
    cfg = config.replace(kalman=config.kalman.replace(R_adaptation="paper"))
    kept, used = [], []
    for j, ss in enumerate(seeds):
        res = simulate_fn(cfg, [ss])
        if j >= n_conv:
            kept.append(res)
            o = kalman_options(cfg)
            used.append((o["sigma_vis_hat_rad_s"], o["sigma_ves_hat_rad_s"]))
        if not res.diverged[0]:
            cfg = adapt_R(cfg, res)
    return concat_results(kept), used
