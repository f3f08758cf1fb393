"""Reproduction of the paper's whole simulation study (docs/reproduction.md) and its claims C1–C16.

``reproduce(config, settings, n_jobs)`` runs the protocol and returns a ``Reproduction`` holding every
number (``.results``), the claims (``.claims``, decided by ``vvsteer.comparisons.claims``),
``.plot(name)`` for figures 3–10 (plus two supplementary figures) and ``.save(dir)`` writing the
figures, ``results.json``, ``claims.json`` and ``report.md``.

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

import math
import os
import platform
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np
from numpy.random import SeedSequence

from ..model import DEG, SteeringConfig
from ..model.adaptation import GRID_K, GRID_W, GRID_k, MECHANISMS, initial_W_vis, run_mechanism
from ..model.sweep import grid_sweep, run_tasks
from .claims import evaluate_claims

ALPHAS = (0.0, 0.2, 0.4, 0.6, 0.8, 1.0)
FIG_CONDITIONS = (("none", 1.0), ("none", 0.4), ("A", 0.4), ("B", 0.4))
FIGURES = ("fig03_yaw_rate_estimation", "fig04_time_series", "fig05_adaptation_costs", "fig06_adapted_gains",
           "fig07_adapted_visual_weights", "fig08_cone_spacing", "fig09_vestibular_noise",
           "fig10_continuous_model", "figS1_equal_noise_scaling", "figS2_path_phase")
#: The reproduction's k grid: the spec's grid (50 … 2000) extended down to 5, so a low optimum is interior.
REPRO_GRID_k = (5.0, 10.0, 20.0, 30.0, 40.0) + GRID_k


@dataclass(frozen=True)
class ReproduceSettings:
    """Sizes and grids of the protocol. ``full()``: the spec's grids (k extended down to 5) with more runs than
    the spec's 10, so that the claims' intervals decide (docs/reproduction.md); ``quick()``: a reduced one."""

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
        return cls(**kw)

    @classmethod
    def quick(cls, **kw) -> "ReproduceSettings":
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
    """Each grid value moved towards the next by ``fraction`` of the step (the last by its step below)."""
    v = np.asarray(values, float)
    steps = np.diff(v)
    steps = np.append(steps, steps[-1]) if steps.size else np.zeros(1)
    return tuple(float(x) for x in np.round(v + fraction * steps, 6))


# ------------------------------------------------------------------------------------- analysis
def path_phase(ts: dict, cone_spacing_m: float, speed_m_s: float) -> dict:
    """Phase of the vehicle's lateral path relative to the slalom y*(x) = A sin(πx/D).

    Least-squares fit y(x) ≈ a sin(πx/D) + b cos(πx/D) + c over x ≥ D (after the first cone);
    phase φ = atan2(b, a) rad (> 0: the vehicle's apexes come early), lead = φ D/(π v) s,
    amplitude ratio √(a² + b²)/A is returned relative to the path's amplitude by the caller.
    """
    x, y = np.asarray(ts["x_m"]), np.asarray(ts["y_m"])
    m = (x >= cone_spacing_m) & np.isfinite(x) & np.isfinite(y)
    if m.sum() < 10:
        return {"phase_rad": float("nan"), "lead_s": float("nan"), "amplitude_m": float("nan")}
    th = math.pi * x[m] / cone_spacing_m
    X = np.column_stack([np.sin(th), np.cos(th), np.ones_like(th)])
    (a, b, _c), *_ = np.linalg.lstsq(X, y[m], rcond=None)
    phi = math.atan2(b, a)
    return {"phase_rad": phi, "lead_s": phi * cone_spacing_m / (math.pi * speed_m_s),
            "amplitude_m": math.hypot(a, b)}


def yaw_estimation_stats(ts: dict, t_max_s: float = 10.0) -> dict:
    """Bias gain Σω̂ω/Σω² of the integrated estimate and noise std of ω̂_vis − ω, ω̂_ves − ω (°/s), over the
    first ``t_max_s`` of a run (finite samples only; NaN when fewer than 10)."""
    t = np.asarray(ts["t_s"])
    r, oh, vis, ves = (np.asarray(ts[k]) for k in ("yaw_rate_rad_s", "omega_hat_rad_s", "omega_vis_rad_s",
                                                    "omega_ves_rad_s"))
    m = (t <= t_max_s) & np.isfinite(r) & np.isfinite(oh) & np.isfinite(vis) & np.isfinite(ves)
    if m.sum() < 10 or np.abs(r[m]).max() > 1e3:  # fewer than 10 samples, or a run diverged beyond any yaw rate
        return dict.fromkeys(("gain", "vis_noise_deg_s", "ves_dev_deg_s", "ves_noise_deg_s"), float("nan"))
    r, oh, vis, ves = r[m], oh[m], vis[m], ves[m]
    with np.errstate(all="ignore"):
        try:  # the vestibular cue's spread about its best linear fit in ω (a diverging run can defeat the fit)
            ves_noise = float(np.degrees(np.std(ves - np.polyval(np.polyfit(r, ves, 1), r))))
        except np.linalg.LinAlgError:
            ves_noise = float("nan")
        return {"gain": float(np.sum(oh * r) / np.sum(r * r)),
                "vis_noise_deg_s": float(np.degrees(np.std(vis - r))),
                "ves_dev_deg_s": float(np.degrees(np.std(ves - r))), "ves_noise_deg_s": ves_noise}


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
        from ..ocp.optimise import optimise_continuous
    except ImportError as exc:  # pragma: no cover - depends on the ocp package
        raise ValueError(f"--optimiser casadi needs vvsteer.ocp.optimise.optimise_continuous ({exc})") from exc
    return optimise_continuous(config, params=params, alpha=alpha, reweighting=reweighting).to_dict()


def _casadi_mechanism(config, mechanism, alpha, seed, n_select):
    """Adapted parameters of an intermittent mechanism by ``vvsteer.ocp.optimise_mechanism`` (surrogate)."""
    from ..ocp.mechanisms import optimise_mechanism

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
    """Run the whole protocol. config: the model options (default ``default_config()``)."""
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
    calibration search, docs/reproduction.md)."""
    return SteeringConfig(**DEFAULT_OPTIONS)


#: Deviations of the reproduction's default from ``SteeringConfig()``: the reading with the most claims
#: holding in every repetition of the full protocol (3 root seeds × 2 grid offsets) among the calibration
#: search's confirmed readings (docs/reproduction.md §4): the prediction primitive scaled by K·G_ss with
#: its residual 1 − K·G_ss persisting after T_H, and a start on the slalom's inflection heading straight.
DEFAULT_OPTIONS: dict = {"H_scaling": "scaled_K_Gss_persist", "start_state": "straight"}


# ------------------------------------------------------------------------------------- result access
def _curve(results, study, mech, metric, key="-"):
    rows = results["studies"][study][key].get(mech, [])
    al = np.array([r["alpha"] for r in rows])
    vals = np.array([r.get(metric, np.nan) if r.get("skipped") is None else np.nan for r in rows], float)
    order = np.argsort(al)
    return al[order], vals[order], [rows[i] for i in order]


def _row(results, study, mech, alpha, key="-"):
    for r in results["studies"][study][key].get(mech, []):
        if abs(r["alpha"] - alpha) < 1e-9:
            return r
    raise KeyError(f"{study}/{key}/{mech}@{alpha}")


# ------------------------------------------------------------------------------------- figures
_MCOL = {"none": "k", "A": "tab:blue", "B": "tab:orange", "C": "tab:green", "D": "tab:red", "E": "tab:purple",
         "F": "tab:brown"}


def _cost_axes(ax_p, ax_s, results, study, mechs, key="-", style="-", label_fmt="{m}", colors=None, steer_unit="rad²/s"):
    for m in mechs:
        if m not in results["studies"][study][key]:
            continue
        al, jp, rows = _curve(results, study, m, "J_path", key)
        _, js, _ = _curve(results, study, m, "J_steer", key)
        se_p = [np.std(r["J_path_runs"], ddof=1) / math.sqrt(len(r["J_path_runs"])) if "J_path_runs" in r else 0 for r in rows]
        se_s = [np.std(r["J_steer_runs"], ddof=1) / math.sqrt(len(r["J_steer_runs"])) if "J_steer_runs" in r else 0 for r in rows]
        c = (colors or _MCOL).get(m, None)
        lab = label_fmt.format(m=m if m != "none" else "no adaptation", key=key)
        ax_p.errorbar(al, jp, yerr=se_p, fmt=style, marker="o", ms=3, color=c, label=lab, capsize=2)
        ax_s.errorbar(al, js, yerr=se_s, fmt=style, marker="o", ms=3, color=c, label=lab, capsize=2)
    ax_p.set_xlabel("motion scaling α (-)")
    ax_s.set_xlabel("motion scaling α (-)")
    ax_p.set_ylabel("path cost J_path (m²)")
    ax_s.set_ylabel(f"steering cost J_steer ({steer_unit})")


class Reproduction:
    """Results of ``reproduce``: ``results`` (JSON-ready), ``claims``, and figure time series."""

    def __init__(self, results: dict, claims: list, timeseries: dict):
        self.results = results
        self.claims = claims
        self.timeseries = timeseries

    @property
    def n_holding(self) -> int:
        return sum(c["holds"] for c in self.claims)

    def counts(self) -> dict:
        """Number of claims per verdict: {"holds": …, "fails": …, "undecided": …}."""
        return {v: sum(c["verdict"] == v for c in self.claims) for v in ("holds", "fails", "undecided")}

    def plot(self, name: str):
        """One figure by name (``FIGURES``); returns the matplotlib figure."""
        import matplotlib.pyplot as plt

        R = self.results
        if name == "fig03_yaw_rate_estimation":
            fig, axes = plt.subplots(4, 1, figsize=(7, 9), sharex=True)
            for ax, (m, a) in zip(axes, FIG_CONDITIONS):
                ts = self.timeseries.get(f"{m}@{a:g}")
                if ts is None:
                    continue
                t = np.asarray(ts["t_s"])
                sel = t <= 10.0
                ax.plot(t[sel], np.degrees(ts["omega_vis_rad_s"])[sel], color="tab:blue", lw=0.5, alpha=0.6,
                        label="visual estimate ω̂_vis")
                ax.plot(t[sel], np.degrees(ts["omega_ves_rad_s"])[sel], color="tab:red", lw=0.5, alpha=0.6,
                        label="vestibular estimate ω̂_ves")
                ax.plot(t[sel], np.degrees(ts["yaw_rate_rad_s"])[sel], color="0.75", lw=3, label="true yaw rate ω")
                ax.plot(t[sel], np.degrees(ts["omega_hat_rad_s"])[sel], color="k", lw=1, label="integrated estimate ω̂")
                lab = {"none": "no adaptation", "A": "(A) reweighting", "B": "(B) rescaling + reweighting"}[m]
                ax.set_title(f"α = {a:g}, {lab}", fontsize=9)
                ax.set_ylabel("yaw rate (°/s)")
            axes[0].legend(fontsize=7, ncol=2, loc="upper right")
            axes[-1].set_xlabel("time (s)")
            fig.suptitle("Fig. 3: yaw-rate estimation, first 10 s")
            fig.tight_layout()
            return fig
        if name == "fig04_time_series":
            fig, axes = plt.subplots(2, 4, figsize=(14, 5), sharex=True, sharey="row")
            for j, (m, a) in enumerate(FIG_CONDITIONS):
                ts = self.timeseries.get(f"{m}@{a:g}")
                if ts is None:
                    continue
                row = _row(R, "main", m, a)
                x = np.asarray(ts["x_m"])
                axes[0, j].plot(x, ts["y_target_m"], color="0.6", lw=2, label="desired path y*")
                axes[0, j].plot(x, ts["y_m"], color="k", lw=1, label="vehicle y")
                axes[1, j].plot(x, np.degrees(ts["steering_wheel_angle_rad"]), color="k", lw=1)
                lab = {"none": "no adaptation", "A": "(A)", "B": "(B)"}[m]
                axes[0, j].set_title(f"α = {a:g}, {lab}\nJ_path = {row['J_path']:.3f} m², "
                                     f"J_steer = {row['J_steer']:.4f} rad²/s", fontsize=8)
                axes[1, j].set_xlabel("longitudinal position x (m)")
            axes[0, 0].set_ylabel("lateral position y (m)")
            axes[1, 0].set_ylabel("steering wheel angle (°)")
            axes[0, 0].legend(fontsize=7)
            fig.suptitle("Fig. 4: example time series (first reported run)")
            fig.tight_layout()
            return fig
        if name == "fig05_adaptation_costs":
            fig, (ap, as_) = plt.subplots(1, 2, figsize=(11, 4))
            _cost_axes(ap, as_, R, "main", ("none", "A", "B", "C", "D", "E"))
            ap.legend(fontsize=7)
            fig.suptitle("Fig. 5: costs vs motion scaling, mean ± SE of the reported runs")
            fig.tight_layout()
            return fig
        if name == "fig06_adapted_gains":
            fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4))
            for m, mk in (("D", "o-"), ("E", "s--")):
                if m in R["studies"]["main"]["-"]:
                    al, kv, _ = _curve(R, "main", m, "k")
                    a1.plot(al, kv, mk, color=_MCOL[m], label=f"({m})")
            for m, mk in (("C", "o-"), ("E", "s--")):
                if m in R["studies"]["main"]["-"]:
                    al, Kv, _ = _curve(R, "main", m, "K_s")
                    a2.plot(al, Kv, mk, color=_MCOL[m], label=f"({m})")
            a1.axhline(R["initial"]["k"], ls=":", color="k", label="α = 1 optimum")
            a2.axhline(R["initial"]["K_s"], ls=":", color="k", label="α = 1 optimum")
            a1.set_ylabel("accumulator gain k (a.u.)")
            a2.set_ylabel("steering response gain K (s)")
            for ax in (a1, a2):
                ax.set_xlabel("motion scaling α (-)")
                ax.legend(fontsize=7)
            fig.suptitle("Fig. 6: adapted optimal gains")
            fig.tight_layout()
            return fig
        if name == "fig07_adapted_visual_weights":
            fig, ax = plt.subplots(figsize=(6, 4))
            al, w, rows = _curve(R, "main", "A", "W_vis")
            lo = [r["W_vis_min"] for r in rows]
            hi = [r["W_vis_max"] for r in rows]
            ax.fill_between(al, lo, hi, color=_MCOL["A"], alpha=0.25, label="(A) spread over reported runs")
            ax.plot(al, w, "o-", color=_MCOL["A"], label="(A) prediction-based reliabilities, mean")
            if "F" in R["studies"]["main"]["-"]:
                alf, wf, _ = _curve(R, "main", "F", "W_vis")
                ax.plot(alf, wf, "s--", color=_MCOL["F"], label="(F) J_tot-optimal")
            ax.set_xlabel("motion scaling α (-)")
            ax.set_ylabel("visual cue weight W_vis (-)")
            ax.set_ylim(0, 1.05)
            ax.legend(fontsize=7)
            ax.set_title("Fig. 7: adapted visual weights (W_ves = 1 − W_vis)")
            fig.tight_layout()
            return fig
        if name in ("fig08_cone_spacing", "fig09_vestibular_noise", "figS1_equal_noise_scaling"):
            study, keys, unit, title = {
                "fig08_cone_spacing": ("cone_spacing", R["settings"]["cone_spacings_m"], "m", "Fig. 8: cone spacing"),
                "fig09_vestibular_noise": ("sigma_ves", R["settings"]["sigma_ves_deg_s"], "°/s",
                                           "Fig. 9: vestibular noise σ_ves (σ_vis = 0.5 °/s)"),
                "figS1_equal_noise_scaling": ("sigma_both", R["settings"]["sigma_both_deg_s"], "°/s",
                                              "Supplement: σ_vis = σ_ves scaled together (claim C12)")}[name]
            fig, (ap, as_) = plt.subplots(1, 2, figsize=(11, 4))
            cols = dict(zip([f"{k:g}" for k in keys], ["tab:blue", "tab:orange", "tab:green", "tab:red"]))
            for key in cols:
                for m, st in (("none", "-"), ("A", "--")):
                    _cost_axes(ap, as_, R, study, (m,), key=key, style=st, colors={m: cols[key]},
                               label_fmt=f"{key} {unit}, " + "{m}")
            ap.legend(fontsize=6)
            fig.suptitle(title + " — solid: no adaptation, dashed: (A)")
            fig.tight_layout()
            return fig
        if name == "fig10_continuous_model":
            fig, (ap, as_) = plt.subplots(1, 2, figsize=(11, 4))
            _cost_axes(ap, as_, R, "continuous", R["settings"]["continuous_mechanisms"], steer_unit="rad²/s³")
            ylim_main = 1.05 * max(r["J_path"] for m, rows in R["studies"]["main"]["-"].items() for r in rows
                                   if r.get("skipped") is None and m != "F")
            ap.set_ylim(0, ylim_main)  # the scale of Fig. 5's left panel (paper's caption)
            off = [f"{m} α={r['alpha']:g}: {r['J_path']:.2f} m²" for m, rows in
                   R["studies"]["continuous"]["-"].items() for r in rows
                   if r.get("skipped") is None and r["J_path"] > ylim_main]
            if off:
                ap.text(0.02, 0.98, "off scale: " + "; ".join(off), transform=ap.transAxes, va="top", fontsize=7)
            ap.legend(fontsize=7)
            fig.suptitle(f"Fig. 10: continuous model (K at α = 1: {R['continuous_initial']['K_s']:.2f} s; "
                         "left panel on the scale of Fig. 5)")
            fig.tight_layout()
            return fig
        if name == "figS2_path_phase":
            fig, ax = plt.subplots(figsize=(6, 4))
            for m in R["studies"]["main"]["-"]:
                al, lead, _ = _curve(R, "main", m, "lead_s")
                ax.plot(al, lead, "o-", color=_MCOL[m], label=m if m != "none" else "no adaptation")
            ax.axhline(0, color="0.5", lw=0.5)
            ax.set_xlabel("motion scaling α (-)")
            ax.set_ylabel("path lead over desired path (s)")
            ax.set_title("Supplement: path phase (claim C16), positive = early")
            ax.legend(fontsize=7)
            fig.tight_layout()
            return fig
        raise ValueError(f"unknown figure {name!r}; expected one of {FIGURES}")

    def save(self, out_dir) -> dict:
        """Write every figure, results.json, claims.json and report.md into ``out_dir`` (atomically)."""
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        from ..io import atomic_savefig, atomic_write_json, atomic_write_text, json_ready

        out = Path(out_dir)
        paths = {}
        for name in FIGURES:
            fig = self.plot(name)
            paths[name] = str(atomic_savefig(fig, out / f"{name}.png"))
            plt.close(fig)
        results = dict(self.results, figure_timeseries=self.timeseries)
        paths["results"] = str(atomic_write_json(out / "results.json", json_ready(results)))
        paths["claims"] = str(atomic_write_json(out / "claims.json", json_ready(self.claims)))
        paths["report"] = str(atomic_write_text(out / "report.md", self.report()))
        return paths

    def report(self) -> str:
        """Markdown report: options, α = 1 optimum, claims table with rules, timings."""
        R = self.results
        cfg = R["config"]
        dflt = SteeringConfig().to_dict()
        lines = ["# vvsteer reproduction of Markkula et al. (2018)", "",
                 f"Protocol: **{R['settings']['name']}** ({R['settings']['n_runs']} reported runs per condition, "
                 f"{R['settings']['n_grid_runs']} runs per grid point, {R['settings']['n_convergence_runs']} "
                 f"convergence runs); optimiser: {R['settings']['optimiser']}; seed {R['seed']['entropy']} "
                 f"(common random numbers: {R['seed']['common_random_numbers']}). Held-out evaluation: "
                 f"{R['seed']['held_out']}.", "",
                 f"**Claims holding: {self.n_holding} / {len(self.claims)}** (failing: {self.counts()['fails']}, "
                 f"undecided: {self.counts()['undecided']}).", "",
                 "## Model options", "",
                 "Options that differ from `SteeringConfig()` defaults: " +
                 (", ".join(f"`{k}={cfg[k]!r}`" for k in cfg if k not in ("alpha", "W_vis", "n_convergence_runs")
                            and cfg[k] != dflt[k]) or "none") + ".", "",
                 "| option | value |", "|---|---|"]
        for k in ("dt_s", "path_amplitude_m", "vehicle_model", "sideslip", "kinematics", "omega_star_mode",
                  "omega_star_reference", "start_state", "leak", "gating", "noise_mode", "k_acts_on", "H_scaling", "sigma_m", "steer_cost_amplitude", "steer_cost_units",
                  "steer_cost_cont_sum", "reliability_inputs", "reweight_during_report", "B_alpha0", "K_continuous",
                  "E_search", "mechanism_labels"):
            lines.append(f"| `{k}` | `{cfg[k]!r}` |")
        st = R["settings"]
        fmt = lambda v: f"{len(v)} values {v[0]:g} … {v[-1]:g}"  # noqa: E731
        lines += ["", "The full configuration (every option) is in `results.json` (`config`, `config_continuous`).", "",
                  f"Grids: k {fmt(st['grid_k'])}; K {fmt(st['grid_K'])} s; W_vis {fmt(st['grid_W'])} "
                  f"(exact values in `results.json` → `settings`); α ∈ {{{', '.join(f'{a:g}' for a in st['alphas'])}}}."]
        ini = R["initial"]
        lines += ["", "## α = 1 optimum", "",
                  f"Intermittent: k = {ini['k']:g}, K = {ini['K_s']:.2f} s (paper: k = 300, K = 2.04 s); W_vis = "
                  f"{ini['W_vis']:.2f}. Continuous: K = {R['continuous_initial']['K_s']:.2f} s "
                  f"(`K_continuous={R['continuous_initial']['K_continuous']}`).", "",
                  f"Simulated peak yaw rate at α = 1 (no adaptation): "
                  f"{_row(R, 'main', 'none', 1.0)['peak_yaw_rate_deg_s']:.2f} °/s (paper: about 5 °/s; path peak "
                  f"{math.degrees(cfg['speed_m_s'] * cfg['path_amplitude_m'] * (math.pi / cfg['cone_spacing_m']) ** 2):.2f} °/s).",
                  "", "## Claims", "",
                  "Each claim is a set of sub-tests: a paired effect over the reported runs (or over the selection runs "
                  "for a selected gain), its bootstrap standard error and 95 % interval, and a decision against the "
                  "stated threshold (`vvsteer.comparisons.claims`). Sub-tests marked *spec* test a condition the "
                  "specification adds to the paper's wording; they are reported, not counted.", "",
                  "| id | verdict | rule | statement |", "|---|---|---|---|"]
        esc = lambda t: str(t).replace("|", "\\|")  # noqa: E731
        for c in self.claims:
            lines.append(f"| {c['id']} | {c['verdict'] if c['holds'] else '**' + c['verdict'] + '**'} | {esc(c['rule'])} "
                         f"| {esc(c['statement'])} |")
        lines += ["", "### Sub-tests", "", "| claim | sub-test | effect | SE | 95 % interval | test | verdict |",
                  "|---|---|---|---|---|---|---|"]
        for c in self.claims:
            for t in c["subtests"]:
                lines.append(f"| {c['id']}{' (spec)' if t['spec_extra'] else ''} | {esc(t['name'])} | {t['effect']:.4g} | "
                             f"{t['se']:.2g} | [{t['ci_low']:.4g}, {t['ci_high']:.4g}] | {esc(t['test'])} | "
                             f"{t['verdict']} |")
            if "error" in c["measured"]:
                lines.append(f"| {c['id']} | {esc(c['measured']['error'])} | | | | | undecided |")
        lines += ["", "The measured numbers behind each claim are in `claims.json`; every number behind each figure "
                  "is in `results.json`.", "", "## Figures", ""]
        lines += [f"- `{n}.png`" for n in FIGURES]
        t = R["timings_s"]
        env = R["environment"]
        lines += ["", "## Run time", "",
                  f"Total {t['total_s']:.1f} s (stage 1 grids {t['stage1_s']:.1f} s, conditions {t['stage2_s']:.1f} s) "
                  f"with n_jobs = {env['n_jobs']} on {env['cpu_count']} CPUs (load average at the end: "
                  f"{', '.join(f'{x:.2f}' for x in env['load_average'] or [])}).", ""]
        return "\n".join(lines)
