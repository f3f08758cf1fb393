"""The protocol of the paper's whole simulation study (docs/reproduction.md): settings, seeds, ``reproduce``.

``reproduce(config, settings, n_jobs)`` runs the protocol and returns a ``Reproduction`` (``.result``)
holding every number (``.results``), the claims (``.claims``, decided by ``.claims``), ``.plot(name)``
for figures 3–10 (plus two supplementary figures, ``.figures``) and ``.save(dir)`` writing the figures,
``results.json``, ``claims.json`` and ``report.md`` (``.report``).

Protocol: (1) grid over (k, K) at α = 1, W from r = σ⁻², ``n_grid_runs`` runs per point; (2) for each
mechanism none, A–F and α ∈ {0, 0.2, …, 1}: ``n_runs`` reported runs (``run_mechanism``; searches
select on ``n_grid_runs`` runs of their own seeds); (3) the sensitivity studies: cone spacing (none, A),
σ_ves with σ_vis = 0.5 °/s (none, A), σ_vis = σ_ves scaled together (none, A; for C12) and the
continuous driver (none, A, B, C, E) with its own α = 1 optimum of K. Seeds: one root
``SeedSequence``; each study is a child; with common random numbers (default) every (mechanism, α)
task of a study gets the study's seed, so all conditions see the same noise in run i; otherwise each
task gets its own child. Selection and reporting never share seeds (``HELD_OUT``).
"""
from __future__ import annotations

import os
import platform
import time
from dataclasses import asdict, dataclass, replace

import numpy as np
from numpy.random import SeedSequence

from ...model import DEG, SteeringConfig
from ...model.adaptation import GRID_K, GRID_W, GRID_k, MECHANISMS, initial_W_vis, run_mechanism
from ...model.sweep import grid_sweep, run_tasks
from .analysis import path_phase, yaw_estimation_stats
from .claims import evaluate_claims
from .figures import FIG_CONDITIONS
from .result import Reproduction

__all__ = ["ALPHAS", "DEFAULT_OPTIONS", "HELD_OUT", "REPRO_GRID_k", "STUDIES", "ReproduceSettings", "default_config",
           "reproduce", "shift_grid"]

ALPHAS = (0.0, 0.2, 0.4, 0.6, 0.8, 1.0)
#: The reproduction's k grid: the paper's grid (``GRID_k``, 50 … 2000) extended down to 5, so a low optimum is interior.
REPRO_GRID_k = (5.0, 10.0, 20.0, 30.0, 40.0) + GRID_k


@dataclass(frozen=True)
class ReproduceSettings:
    """Sizes and grids of the protocol. ``full()``: the paper's grids (k extended down to 5) with more runs than
    the paper's 10, so that the claims' intervals decide (docs/reproduction.md); ``quick()``: a reduced one."""

    name: str = "full"
    n_runs: int = 50
    n_grid_runs: int = 24
    n_convergence_runs: int = 2
    alphas: tuple = ALPHAS
    grid_k: tuple = REPRO_GRID_k
    grid_K: tuple = GRID_K
    grid_W: tuple = GRID_W
    cone_spacings_m: tuple = (42.5, 52.5, 62.5)
    sigma_ves_deg_s: tuple = (0.5, 1.0, 1.5)
    sigma_both_deg_s: tuple = (0.25, 0.5, 1.0)
    mechanisms: tuple = MECHANISMS
    continuous_mechanisms: tuple = ("none", "A", "B", "C", "E")
    seed: int = 2018
    common_random_numbers: bool = True
    optimiser: str = "grid"

    @classmethod
    def full(cls, **kw) -> "ReproduceSettings":
        """The default protocol, with fields ``kw`` changed."""
        return cls(**kw)

    @classmethod
    def quick(cls, **kw) -> "ReproduceSettings":
        """The reduced protocol (16 reported runs, 6 per grid point, coarser grids), with fields ``kw`` changed."""
        base = dict(name="quick", n_runs=16, n_grid_runs=6,
                    grid_k=tuple(float(x) for x in (5, 10, 20, 40, 50, 100, 200, 300, 400, 500, 600, 800, 1000, 1600)),
                    grid_K=tuple(float(x) for x in np.round(np.arange(1.0, 3.0 + 1e-9, 0.08), 2)),
                    grid_W=tuple(float(x) for x in np.round(np.arange(0.0, 1.0 + 1e-9, 0.1), 2)))
        base.update(kw)
        return cls(**base)

    def __post_init__(self):
        for name in ("n_runs", "n_grid_runs"):
            v = getattr(self, name)
            if not isinstance(v, (int, np.integer)) or v < 2:
                raise ValueError(f"{name} must be a whole number >= 2, got {v!r}")
        if self.optimiser not in ("grid", "casadi"):
            raise ValueError(f"optimiser={self.optimiser!r}; expected 'grid' or 'casadi'")
        if 1.0 not in self.alphas:
            raise ValueError("alphas must include 1.0 (the reference condition)")
        bad = [m for m in self.mechanisms if m not in MECHANISMS]
        if bad:
            raise ValueError(f"unknown mechanism(s) {bad}; expected some of {MECHANISMS}")

    def grids(self) -> dict:
        return {"k": self.grid_k, "K_s": self.grid_K, "W_vis": self.grid_W}

    def shifted(self, fraction: float = 0.5) -> "ReproduceSettings":
        """The same protocol with the k and K grids shifted by ``fraction`` of their local step."""
        return replace(self, name=f"{self.name}, grids shifted {fraction:g} step", grid_k=shift_grid(self.grid_k, fraction),
                       grid_K=shift_grid(self.grid_K, fraction))

    def to_dict(self) -> dict:
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(self).items()}


def shift_grid(values, fraction: float = 0.5) -> tuple:
    """Each grid value moved towards the next by ``fraction`` of the step (the last by its step below).

    Parameters
    ----------
    values : sequence of float
        An ascending grid.
    fraction : float
        Fraction of the local step (-).

    Returns
    -------
    tuple of float
        The shifted grid, rounded to 6 decimals.
    """
    v = np.asarray(values, float)
    steps = np.diff(v)
    steps = np.append(steps, steps[-1]) if steps.size else np.zeros(1)
    return tuple(float(x) for x in np.round(v + fraction * steps, 6))


_TS_KEEP = ("t_s", "x_m", "y_m", "y_target_m", "yaw_rate_rad_s", "omega_vis_rad_s", "omega_ves_rad_s",
            "omega_hat_rad_s", "omega_star_rad_s", "steering_wheel_angle_rad")


def _mechanism_task(config, mechanism, alpha, n_runs, seed, k0, K0, grids, n_conv, keep_timeseries, study,
                    W0=None, n_select=None):
    """One (study, mechanism, α) condition: summary, path phase and yaw-rate estimation statistics of every
    reported run, the first run's signals. Searches select on ``n_select`` runs of the selection seeds."""
    kw = dict(k0=k0, K0=K0, W0=W0, grids=grids, n_convergence_runs=n_conv, n_select_runs=n_select)
    if mechanism == "B" and alpha == 0.0 and config.B_alpha0 == "skip":
        return {"study": study, "summary": run_mechanism(config, mechanism, alpha, n_runs, seed, **kw).summary()}
    res = run_mechanism(config, mechanism, alpha, n_runs, seed, record=n_runs, **kw)
    out = {"study": study, "summary": res.summary()}
    yaw = [yaw_estimation_stats(ts) for ts in res.runs.timeseries]
    out["summary"]["yaw_gain_runs"] = [y["gain"] for y in yaw]
    out["summary"]["ves_noise_deg_s_runs"] = [y["ves_noise_deg_s"] for y in yaw]
    phases = [path_phase(ts, config.cone_spacing_m, config.speed_m_s) for ts in res.runs.timeseries]
    out["summary"]["phase_rad_runs"] = [p["phase_rad"] for p in phases]
    out["summary"]["lead_s_runs"] = [p["lead_s"] for p in phases]
    out["summary"]["phase_rad"] = float(np.nanmean([p["phase_rad"] for p in phases]))
    out["summary"]["lead_s"] = float(np.nanmean([p["lead_s"] for p in phases]))
    out["summary"]["amplitude_ratio"] = float(np.nanmean([p["amplitude_m"] for p in phases])
                                              / config.path_amplitude_m)
    ts0 = res.runs.timeseries[0]
    out["summary"]["yaw_estimation"] = yaw[0]
    if keep_timeseries:
        out["timeseries"] = {k: np.asarray(ts0[k]).tolist() for k in _TS_KEEP}
    return out


def _casadi_task(config, alpha, params, reweighting):
    try:
        from ...ocp.optimise import optimise_continuous
    except ImportError as exc:  # pragma: no cover - depends on the ocp package
        raise ValueError(f"--optimiser casadi needs vvsteer.ocp.optimise.optimise_continuous ({exc})") from exc
    return optimise_continuous(config, params=params, alpha=alpha, reweighting=reweighting).to_dict()


def _casadi_mechanism(config, mechanism, alpha, seed, n_select):
    """Adapted parameters of an intermittent mechanism by ``vvsteer.ocp.optimise_mechanism`` (surrogate)."""
    from ...ocp.mechanisms import optimise_mechanism

    optimum, result = optimise_mechanism(config, mechanism, alpha, seed=seed, return_result=True,
                                         n_runs_per_point=n_select)
    info = result.to_dict() if hasattr(result, "to_dict") else {}
    info["optimum"] = {k: float(v) for k, v in optimum.items()}
    info["seed"] = seed
    return info


def _study_seed(root: SeedSequence, study: int, index: int, crn: bool) -> SeedSequence:
    key = tuple(root.spawn_key) + ((study,) if crn else (study, index))
    return SeedSequence(root.entropy, spawn_key=key)


#: How selection and reporting are kept apart (recorded in results.json → seed).
HELD_OUT = ("every optimisation selects on seeds that no reported run uses: the alpha = 1 (k, K) grid and the "
            "continuous driver's alpha = 1 K grid on studies 0 and 1 (their reported runs are in studies 2 and 6); "
            "C, D, E, F select on child keys 2 (convergence) and 3 (runs) of each condition's seed and report fresh "
            "runs on child keys 0 and 1, the keys of 'none' and A, so common random numbers hold within each set")
STUDIES = {"initial_grid": 0, "continuous_grid": 1, "main": 2, "cone_spacing": 3, "sigma_ves": 4,
           "sigma_both": 5, "continuous": 6}


def _sweep_record(sweep) -> dict:
    """A grid sweep's JSON record plus its per-run J_tot (the selection runs, for the claims' bootstrap)."""
    return dict(sweep.to_dict(), J_tot_runs=np.asarray(sweep.metrics["J_tot"]).tolist())


def _grid_optimum(sweep: dict) -> tuple[float, float]:
    best = sweep["argmin_J_tot"]
    return float(best["k"]), float(best["K_s"])


def reproduce(config: SteeringConfig | None = None, settings: ReproduceSettings | None = None,
              n_jobs: int | None = 1, progress: bool = True) -> "Reproduction":
    """Run the whole protocol.

    Parameters
    ----------
    config : SteeringConfig, optional
        The model options, intermittent driver (default ``default_config()``).
    settings : ReproduceSettings, optional
        Sizes, grids and seed (default ``ReproduceSettings.full()``).
    n_jobs : int or None
        Parallel joblib workers (-1: all cores); the numbers do not depend on it.
    progress : bool
        Show progress bars.

    Returns
    -------
    Reproduction
        The results, the claims C1–C16 and the figure time series.

    Examples
    --------
    The quick protocol takes a few minutes on two workers (not run here):

    >>> from vvsteer.comparisons.reproduce import ReproduceSettings, reproduce
    >>> quick = ReproduceSettings.quick()
    >>> quick.n_runs, quick.alphas, quick.mechanisms
    (16, (0.0, 0.2, 0.4, 0.6, 0.8, 1.0), ('none', 'A', 'B', 'C', 'D', 'E', 'F'))
    >>> rep = reproduce(settings=quick, n_jobs=2)  # doctest: +SKIP
    >>> rep.counts()  # doctest: +SKIP
    {'holds': 8, 'fails': 7, 'undecided': 1}
    >>> paths = rep.save("out/quick")  # doctest: +SKIP
    """
    config = config or default_config()
    settings = settings or ReproduceSettings.full()
    if config.driver != "intermittent":
        raise ValueError("reproduce needs the intermittent driver in config (the continuous study is derived)")
    t0 = time.perf_counter()
    root = SeedSequence(settings.seed)
    crn = settings.common_random_numbers
    grids = settings.grids()
    W0 = initial_W_vis(config)
    base = config.replace(alpha=1.0, W_vis=W0, n_convergence_runs=settings.n_convergence_runs)
    cont = base.replace(driver="continuous", k_steer=None)
    timings = {}

    # ---- stage 1: α = 1 optima (intermittent (k, K); continuous K) ---------------------------
    t = time.perf_counter()
    init = _sweep_record(grid_sweep(base, {"k": grids["k"], "K_s": grids["K_s"]}, settings.n_grid_runs,
                                    _study_seed(root, STUDIES["initial_grid"], 0, True), n_jobs=n_jobs,
                                    progress=progress, desc="α=1 (k, K) grid"))
    k0, K0 = _grid_optimum(init)
    casadi_info = {}
    if config.K_continuous == "reuse_2.04":
        K0c = K0
        cgrid = None
    elif settings.optimiser == "casadi":
        opt = _casadi_task(cont, 1.0, ("K_s",), False)
        K0c = float(opt["optimum"]["K_s"])
        casadi_info["alpha1_K"] = opt
        cgrid = None
    else:
        cgrid = _sweep_record(grid_sweep(cont, {"K_s": grids["K_s"]}, settings.n_grid_runs,
                                         _study_seed(root, STUDIES["continuous_grid"], 0, True), n_jobs=n_jobs,
                                         progress=progress, desc="continuous α=1 K grid"))
        K0c = float(cgrid["argmin_J_tot"]["K_s"])
    timings["stage1_s"] = time.perf_counter() - t

    # ---- stage 2: every (study, mechanism, α) condition -----------------------------------
    tasks = []

    def add(study, cfg, mech, alpha, k_, K_, keep=False):
        index = len(tasks) + 1  # the task's own child when common random numbers are off
        tasks.append(dict(config=cfg, mechanism=mech, alpha=float(alpha), n_runs=settings.n_runs,
                          seed=_study_seed(root, STUDIES[study], index, crn), k0=k_, K0=K_, grids=grids,
                          n_conv=settings.n_convergence_runs, keep_timeseries=keep, study=study,
                          n_select=settings.n_grid_runs))

    searched = ("C", "D", "E", "F") if settings.optimiser == "casadi" else ()
    for m in settings.mechanisms:
        if m in searched:  # found by vvsteer.ocp below instead of the grids
            continue
        for a in settings.alphas:
            add("main", base, m, a, k0, K0, keep=(m, a) in FIG_CONDITIONS)
    for D in settings.cone_spacings_m:
        for m in ("none", "A"):
            for a in settings.alphas:
                add("cone_spacing", base.replace(cone_spacing_m=float(D)), m, a, k0, K0)
    for s in settings.sigma_ves_deg_s:
        for m in ("none", "A"):
            for a in settings.alphas:
                add("sigma_ves", base.replace(sigma_ves_rad_s=float(s) * DEG, W_vis=float(initial_W_vis(
                    base.replace(sigma_ves_rad_s=float(s) * DEG)))), m, a, k0, K0)
    for s in settings.sigma_both_deg_s:
        for m in ("none", "A"):
            for a in settings.alphas:
                add("sigma_both", base.replace(sigma_vis_rad_s=float(s) * DEG, sigma_ves_rad_s=float(s) * DEG),
                    m, a, k0, K0)
    cont_casadi = settings.optimiser == "casadi"
    for m in settings.continuous_mechanisms:
        if cont_casadi and m in ("C", "E"):
            continue
        for a in settings.alphas:
            add("continuous", cont, m, a, k0, K0c)
    # heavy tasks (E grids) first for load balance; results are keyed, so order does not matter
    order = sorted(range(len(tasks)), key=lambda i: 0 if tasks[i]["mechanism"] == "E" else 1)
    t = time.perf_counter()
    outs_sorted = run_tasks(_mechanism_task, [tasks[i] for i in order], n_jobs=n_jobs, progress=progress,
                            desc="conditions")
    outs = [None] * len(tasks)
    for i, o in zip(order, outs_sorted):
        outs[i] = o
    timings["stage2_s"] = time.perf_counter() - t

    studies: dict = {}
    timeseries: dict = {}
    for task, o in zip(tasks, outs):
        st = task["study"]
        cfg = task["config"]
        if st == "cone_spacing":
            key = f"{cfg.cone_spacing_m:g}"
        elif st == "sigma_ves":
            key = f"{cfg.sigma_ves_rad_s / DEG:g}"
        elif st == "sigma_both":
            key = f"{cfg.sigma_vis_rad_s / DEG:g}"
        else:
            key = "-"
        studies.setdefault(st, {}).setdefault(key, {}).setdefault(task["mechanism"], []).append(o["summary"])
        if "timeseries" in o:
            timeseries[f"{task['mechanism']}@{task['alpha']:g}"] = o["timeseries"]

    if cont_casadi:  # continuous C and E by ipopt on the exact expected cost, then simulated runs
        t = time.perf_counter()
        for m, rew in (("C", False), ("E", True)):
            if m not in settings.continuous_mechanisms:
                continue
            rows = []
            for a in settings.alphas:
                opt = _casadi_task(cont, a, ("K_s",), rew)
                casadi_info[f"{m}@{a:g}"] = opt
                K_opt = float(opt["optimum"]["K_s"])
                res = run_mechanism(cont, "A" if rew else "none", a, settings.n_runs,
                                    _study_seed(root, STUDIES["continuous"], 0, crn), k0=k0, K0=K_opt,
                                    n_convergence_runs=settings.n_convergence_runs)  # no simulated selection
                s = res.summary()
                s["mechanism"] = m
                rows.append(s)
            studies["continuous"]["-"][m] = rows
        timings["casadi_s"] = time.perf_counter() - t

    if searched:  # intermittent C, D, E, F: casadi surrogate optimum, then the reported runs with it
        t = time.perf_counter()
        # the surrogate's runs come from their own entropy, disjoint from every reported run
        sel_seed = int(SeedSequence(settings.seed, spawn_key=(99, STUDIES["main"])).generate_state(1)[0])
        for m in (m for m in settings.mechanisms if m in searched):
            rows = []
            for a in settings.alphas:
                opt = _casadi_mechanism(base, m, a, sel_seed, settings.n_grid_runs)
                casadi_info[f"intermittent {m}@{a:g}"] = opt
                p = opt["optimum"]
                o = _mechanism_task(base, "A" if m == "E" else "none", a, settings.n_runs,
                                    _study_seed(root, STUDIES["main"], 0, crn), p.get("k", k0), p.get("K_s", K0),
                                    grids, settings.n_convergence_runs, False, "main",
                                    W0=p["W_vis"] if m == "F" else None, n_select=settings.n_grid_runs)
                o["summary"]["mechanism"] = m
                rows.append(o["summary"])
            studies["main"]["-"][m] = rows
        timings["casadi_intermittent_s"] = time.perf_counter() - t

    timings["total_s"] = time.perf_counter() - t0
    results = {
        "paper": "Markkula et al. (2018), DSC: visual-vestibular integration and behavioural adaptation",
        "settings": settings.to_dict(), "config": base.to_dict(), "config_continuous": cont.to_dict(),
        "seed": {"entropy": int(root.entropy), "spawn_key": list(root.spawn_key), "studies": STUDIES,
                 "common_random_numbers": crn, "held_out": HELD_OUT},
        "initial": {"k": k0, "K_s": K0, "W_vis": W0, "grid": init},
        "continuous_initial": {"K_s": K0c, "grid": cgrid, "K_continuous": config.K_continuous},
        "studies": studies, "casadi": casadi_info, "timings_s": timings,
        "environment": {"n_jobs": n_jobs, "cpu_count": os.cpu_count(), "platform": platform.platform(),
                        "load_average": list(os.getloadavg()) if hasattr(os, "getloadavg") else None},
    }
    return Reproduction(results, evaluate_claims(results), timeseries)


def default_config() -> SteeringConfig:
    """The reading ``vvsteer reproduce`` uses: ``SteeringConfig()`` with ``DEFAULT_OPTIONS`` (chosen by the
    calibration search, docs/reproduction.md).

    Returns
    -------
    SteeringConfig
        The reproduction's default model options.
    """
    return SteeringConfig(**DEFAULT_OPTIONS)


#: Deviations of the reproduction's default from ``SteeringConfig()``: the reading with the most claims
#: holding in every repetition of the full protocol (3 root seeds × 2 grid offsets) among the calibration
#: search's confirmed readings (docs/reproduction.md §4): the prediction primitive scaled by K·G_ss with
#: its residual 1 − K·G_ss persisting after T_H, and a start on the slalom's inflection heading straight.
DEFAULT_OPTIONS: dict = {"H_scaling": "scaled_K_Gss_persist", "start_state": "straight"}
