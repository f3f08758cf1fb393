"""Study: Kalman-filter perception (Nash & Cole style) versus the paper's static cue integration,
plus an optimal-control (LQG) driver — does an optimal driver show the sub-unity motion-scaling optimum?

Grid (docs/kalman_vs_cue.md): α ∈ {0, 0.2, …, 1} × perception {static cue
integration (Eqs. 2–3), KF σ_u ∈ {0.3, 1, 3}°, KF α̂ = α (mechanism-B analogue), KF with R adapted
from residuals (mechanism-A analogue)} × driver {intermittent, continuous}, plus the LQG driver with
the same Kalman filter (α̂ = 1 and α̂ = α) and, as a control, a short-preview LQG. Every cell uses the
same run seeds (common random numbers), so differences between α are paired.

Each (driver, perception) pair comes to the task "with gains preset" (paper §2.2): K is chosen on a
grid at α = 1 by mean J_tot (k = 300 kept for the intermittent driver); the LQG driver is optimal
for J_tot by construction. A row has a *sub-unity J_path optimum* when its lowest mean J_path is at
α < 1 and lower than at α = 1 by a paired t-test at p < 0.05.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..model.config import DEG, SteeringConfig
from ..model.adaptation import simulate_R_adapted
from ..model.kalman import estimate_noise_sd, perceived_gain
from ..model.simulator import run_seeds, seed_record, simulate

__all__ = ["ALPHAS", "EXAMPLE_ALPHA", "K_GRID", "K_GRID_QUICK", "LQG_VARIANTS", "PERCEPTIONS", "KalmanVsCueResult",
           "run_engine_condition", "run_lqg_condition", "run_study", "sub_unity_test", "tune_K"]

ALPHAS = (0.0, 0.2, 0.4, 0.6, 0.8, 1.0)
#: Perception strategies of the engine drivers: key → (label, SteeringConfig changes).
PERCEPTIONS = {
    "static": ("static cue integration", dict(perception="cue_integration")),
    "kf_su0.3": ("KF σ_u=0.3°", dict(perception="kalman", kalman={"sigma_u_deg": 0.3})),
    "kf_su1": ("KF σ_u=1°", dict(perception="kalman", kalman={"sigma_u_deg": 1.0})),
    "kf_su3": ("KF σ_u=3°", dict(perception="kalman", kalman={"sigma_u_deg": 3.0})),
    "kf_ahat": ("KF α̂=α (σ_u=1°)", dict(perception="kalman", kalman={"sigma_u_deg": 1.0, "alpha_hat": "alpha"})),
    "kf_Radapt": ("KF σ_u=1°, R adapted", dict(perception="kalman", kalman={"sigma_u_deg": 1.0})),
}
#: LQG variants: key → (label, SteeringConfig changes, LQG options).
LQG_VARIANTS = {
    "static": ("LQG, static cue integration", dict(perception="cue_integration"), {}),
    "kf_su1": ("LQG, KF σ_u=1°", dict(perception="kalman", kalman={"sigma_u_deg": 1.0}), {}),
    "kf_ahat": ("LQG, KF α̂=α", dict(perception="kalman", kalman={"sigma_u_deg": 1.0, "alpha_hat": "alpha"}), {}),
    "kf_Radapt": ("LQG, KF σ_u=1°, R adapted", dict(perception="kalman", kalman={"sigma_u_deg": 1.0}), {}),
    "kf_su1_short": ("LQG, KF σ_u=1°, 2 s preview", dict(perception="kalman", kalman={"sigma_u_deg": 1.0}),
                     {"preview_s": 2.0}),
}
K_GRID = tuple(np.round(np.arange(1.0, 3.0001, 0.1), 2))
K_GRID_QUICK = tuple(np.round(np.arange(1.0, 3.0001, 0.25), 2))
EXAMPLE_ALPHA = 0.4
EXAMPLE_T_S = 10.0


def _closed_loop_gain(ts: dict) -> float:
    """Least-squares gain of ω̂ on the true yaw rate r over a recorded run (Σ ω̂ r / Σ r²)."""
    r, w = ts["yaw_rate_rad_s"], ts["omega_hat_rad_s"]
    return float(np.dot(w, r) / np.dot(r, r)) if np.dot(r, r) > 0 else float("nan")


def _example(ts: dict, t_max_s: float = EXAMPLE_T_S, every: int = 5) -> dict:
    keep = ts["t_s"] <= t_max_s
    return {k: [float(x) for x in ts[k][keep][::every]] for k in ("t_s", "yaw_rate_rad_s", "omega_hat_rad_s")}


def _cell(res, alpha, perceived=None, noise_sd=None) -> dict:
    out = {"alpha": float(alpha)}
    for name in ("J_path", "J_steer", "J_tot"):
        arr = np.asarray(getattr(res, name), float)
        out[name] = float(np.mean(arr))
        out[f"{name}_runs"] = [float(x) for x in arr]
    out["n_diverged"] = int(np.sum(res.diverged))
    out["peak_yaw_rate_deg_s"] = float(np.degrees(np.mean(res.peak_yaw_rate_rad_s)))
    out["closed_loop_gain"] = _closed_loop_gain(res.timeseries[0]) if res.timeseries else None
    if perceived is not None:
        out["perceived_gain_abs"] = float(abs(perceived))
        out["perceived_gain_phase_deg"] = float(np.degrees(np.angle(perceived)))
    if noise_sd is not None:
        out["estimate_noise_sd_deg_s"] = float(noise_sd / DEG)
    return out


def tune_K(config: SteeringConfig, seeds, K_grid) -> tuple[float, list]:
    """K (s) minimising mean J_tot at α = 1 over ``K_grid``, same seeds for every K (paper §2.2)."""
    n = len(seeds)
    res = simulate(config, seeds=list(seeds) * len(K_grid), alpha=1.0, K_s=np.repeat(np.asarray(K_grid, float), n))
    J = res.J_tot.reshape(len(K_grid), n).mean(axis=1)
    J = np.where(np.isfinite(J), J, np.inf)
    return float(K_grid[int(np.argmin(J))]), [float(x) for x in J]


def run_engine_condition(driver: str, perception: str, alphas, n_runs: int, seed: int, K_grid,
                         K_s: float | None = None) -> dict:
    """One row: a perception strategy with the intermittent or continuous driver across α.

    K is tuned on ``K_grid`` at α = 1 unless ``K_s`` (s) is given.
    """
    label, changes = PERCEPTIONS[perception]
    t0 = time.perf_counter()
    base = SteeringConfig(driver=driver, **changes)
    seeds = run_seeds(seed, n_runs)
    if K_s is None:
        K_opt, J_K = tune_K(base, seeds, K_grid)
    else:
        K_opt, J_K = float(K_s), None
    cfg = base.replace(K_s=K_opt)
    cells, example = [], None
    for a in alphas:
        if perception == "kf_Radapt":
            res, used = simulate_R_adapted(cfg, n_runs=n_runs, seed=seed, alpha=a)
            # a recorded run with the R reached at the end, for the closed-loop gain
            last = cfg.replace(kalman=dict(cfg.kalman, R_adaptation="paper", sigma_vis_hat_rad_s=used[-1][0],
                                           sigma_ves_hat_rad_s=used[-1][1]))
            rec = simulate(last, seeds=seeds[:1], alpha=a, record=1)
            res.timeseries = rec.timeseries
            cell = _cell(res, a, perceived_gain(last, a), estimate_noise_sd(last, a))
            cell["sigma_ves_hat_deg_s"] = [float(s[1] / DEG) for s in used]
        else:
            res = simulate(cfg, seeds=seeds, alpha=a, record=1)
            cell = _cell(res, a, perceived_gain(cfg, a), estimate_noise_sd(cfg, a))
        cells.append(cell)
        if abs(a - EXAMPLE_ALPHA) < 1e-9 and res.timeseries:
            example = _example(res.timeseries[0])
    return {"driver": driver, "perception": perception, "label": label, "K_s": K_opt,
            "K_grid": [float(k) for k in K_grid], "J_tot_vs_K_at_alpha1": J_K, "config": cfg.to_dict(),
            "cells": cells, "example": example, "time_s": time.perf_counter() - t0}


def run_lqg_condition(variant: str, alphas, n_runs: int, seed: int) -> dict:
    """One row of the LQG driver across α."""
    from ..model.lqg import LQGDriver

    label, changes, options = LQG_VARIANTS[variant]
    t0 = time.perf_counter()
    drv = LQGDriver(SteeringConfig(driver="continuous", **changes), **options)
    seeds = run_seeds(seed, n_runs)
    cells, example = [], None
    for a in alphas:
        if variant == "kf_Radapt":
            def lqg_fn(c, ss, a=a):
                return drv.with_perception(c).simulate(seeds=ss, alpha=a)

            res, used = simulate_R_adapted(drv.config, n_runs=n_runs, seed=seed, simulate_fn=lqg_fn)
            last = drv.config.replace(kalman=dict(drv.config.kalman, R_adaptation="paper",
                                                  sigma_vis_hat_rad_s=used[-1][0], sigma_ves_hat_rad_s=used[-1][1]))
            res.timeseries = drv.with_perception(last).simulate(seeds=seeds[:1], alpha=a, record=1).timeseries
            cell = _cell(res, a, perceived_gain(last, a, prep=drv.prep), estimate_noise_sd(last, a, drv.prep))
            cell["sigma_ves_hat_deg_s"] = [float(s_[1] / DEG) for s_ in used]
        else:
            res = drv.simulate(seeds=seeds, alpha=a, record=1)
            cell = _cell(res, a, perceived_gain(drv.config, a, prep=drv.prep),
                         estimate_noise_sd(drv.config, a, drv.prep))
        cells.append(cell)
        if abs(a - EXAMPLE_ALPHA) < 1e-9:
            example = _example(res.timeseries[0])
    opts = {k: v for k, v in drv.options.items()}
    return {"driver": "lqg", "perception": variant, "label": label, "K_s": None, "lqg": opts,
            "config": drv.config.to_dict(), "cells": cells, "example": example,
            "time_s": time.perf_counter() - t0}


def _task(kind: str, **kw):
    return run_engine_condition(**kw) if kind == "engine" else run_lqg_condition(**kw)


def sub_unity_test(row: dict) -> dict:
    """Where mean J_path is lowest, and whether it is below J_path(α = 1) (paired t-test, CRN runs)."""
    from scipy.stats import ttest_rel

    alphas = [c["alpha"] for c in row["cells"]]
    means = np.array([c["J_path"] for c in row["cells"]])
    i_best = int(np.argmin(means))
    i_one = int(np.argmin(np.abs(np.asarray(alphas) - 1.0)))
    out = {"alpha_best": alphas[i_best], "J_path_best": float(means[i_best]), "J_path_alpha1": float(means[i_one])}
    if i_best == i_one or abs(alphas[i_one] - 1.0) > 1e-9:
        out.update(p_value=None, sub_unity_optimum=False, interior=False)
        return out
    a = np.array(row["cells"][i_best]["J_path_runs"])
    b = np.array(row["cells"][i_one]["J_path_runs"])
    p = float(ttest_rel(a, b).pvalue) if a.size > 1 and np.any(a != b) else 1.0
    out.update(p_value=p, sub_unity_optimum=bool(p < 0.05), interior=bool(0 < i_best < i_one and p < 0.05))
    return out


@dataclass
class KalmanVsCueResult:
    """Rows of the study (one per driver × perception), with settings, seeds and timing."""

    rows: list
    alphas: tuple
    n_runs: int
    seed: int
    quick: bool
    elapsed_s: float
    seeds: list = field(default_factory=list)

    def row(self, driver: str, perception: str) -> dict:
        for r in self.rows:
            if r["driver"] == driver and r["perception"] == perception:
                return r
        raise ValueError(f"no row for driver={driver!r}, perception={perception!r}")

    def to_dict(self) -> dict:
        return {"study": "kalman_vs_cue", "alphas": list(self.alphas), "n_runs": self.n_runs, "seed": self.seed,
                "quick": self.quick, "elapsed_s": self.elapsed_s,
                "seeds_note": "every cell uses the same run seeds (common random numbers): run i = run_seeds(seed, n)[i]",
                "seeds": self.seeds, "rows": [dict(r, sub_unity=sub_unity_test(r)) for r in self.rows]}

    def table(self) -> str:
        """Markdown: per row K, J_path by α, the best α and its paired p-value, J_steer(0)/J_steer(1), g(0.4)."""
        head = ("| driver | perception | K (s) | " + " | ".join(f"J_path α={a:g}" for a in self.alphas)
                + " | best α | p (best vs α=1) | lower than α=1 | interior optimum | J_steer(0)/J_steer(1) "
                "| \\|g\\|(α=0.4) | diverged |")
        sep = "|" + "---|" * (head.count(" | ") + 1)
        lines = [head, sep]
        for r in self.rows:
            t = sub_unity_test(r)
            cells = r["cells"]
            js = {c["alpha"]: c["J_steer"] for c in cells}
            ratio = js[0.0] / js[1.0] if (0.0 in js and 1.0 in js and js[1.0] > 0) else float("nan")
            g = next((c.get("perceived_gain_abs") for c in cells if abs(c["alpha"] - 0.4) < 1e-9), None)
            p = "–" if t["p_value"] is None else f"{t['p_value']:.2g}"
            K = "LQR" if r["K_s"] is None else f"{r['K_s']:.2f}"
            lines.append(f"| {r['driver']} | {r['label']} | {K} | " + " | ".join(f"{c['J_path']:.3f}" for c in cells)
                         + f" | {t['alpha_best']:g} | {p} | {'yes' if t['sub_unity_optimum'] else 'no'} | "
                         f"{'yes' if t['interior'] else 'no'} | {ratio:.2f} | {'–' if g is None else f'{g:.3f}'} | "
                         f"{sum(c['n_diverged'] for c in cells)} |")
        return "\n".join(lines) + "\n"

    def plot(self, fig=None):
        """J_path and J_steer against α (per driver family), perceived gain against α, example estimates."""
        import matplotlib

        if fig is None:
            matplotlib.use("Agg", force=False)
            import matplotlib.pyplot as plt

            fig, axes = plt.subplots(2, 4, figsize=(20, 8.5))
        else:
            axes = np.array(fig.subplots(2, 4))
        styles = {"static": "k", "kf_su0.3": "tab:blue", "kf_su1": "tab:orange", "kf_su3": "tab:green",
                  "kf_ahat": "tab:red", "kf_Radapt": "tab:purple", "kf_su1_short": "tab:brown"}
        for r in self.rows:
            a = [c["alpha"] for c in r["cells"]]
            col = {"intermittent": 0, "continuous": 1, "lqg": 2}[r["driver"]]
            ls = "--" if r["driver"] == "lqg" else "-"
            lab = r["label"] if r["driver"] != "lqg" else r["label"]
            kw = dict(color=styles.get(r["perception"], None), ls=ls, marker="o", ms=3, label=lab)
            jp = np.array([c["J_path"] for c in r["cells"]])
            js = np.array([c["J_steer"] for c in r["cells"]])
            if r["driver"] == "lqg":  # relative to α = 1, so the small α effects of the LQG rows show
                i1 = int(np.argmin(np.abs(np.asarray(a) - 1.0)))
                jp, js = jp / jp[i1], js / js[i1]
            axes[0, col].plot(a, jp, **kw)
            axes[1, col].plot(a, js, **kw)
            if r["driver"] == "continuous":
                axes[0, 3].plot(a, [c.get("perceived_gain_abs", np.nan) for c in r["cells"]],
                                color=styles.get(r["perception"]), marker="o", ms=3, label=r["label"])
                axes[0, 3].plot(a, [np.nan if c["closed_loop_gain"] is None else c["closed_loop_gain"]
                                    for c in r["cells"]], color=styles.get(r["perception"]), ls="none", marker="x")
        aa = np.linspace(0, 1, 11)
        axes[0, 3].plot(aa, (1 + aa) / 2, "k:", lw=1, label="(1+α)/2 (static)")
        axes[0, 3].set(xlabel="motion scaling α (–)", ylabel="perceived gain r̂/r (–)",
                       title="perceived yaw-rate gain: |g| open loop at 0.156 Hz (o),\n"
                             "closed-loop regression, continuous driver (x)")
        axes[0, 0].set(title="intermittent driver", ylabel="J_path (m²)")
        axes[0, 1].set(title="continuous driver", ylabel="J_path (m²)")
        axes[0, 2].set(title="LQG driver (preview LQR + filter)", ylabel="J_path(α) / J_path(α=1) (–)")
        axes[1, 0].set(ylabel="J_steer (rad²/s)", xlabel="motion scaling α (–)")
        axes[1, 1].set(ylabel="J_steer,cont (rad²/s³)", xlabel="motion scaling α (–)")
        axes[1, 2].set(ylabel="J_steer,cont(α) / J_steer,cont(α=1) (–)", xlabel="motion scaling α (–)")
        for ax in (axes[0, 0], axes[0, 1], axes[1, 0], axes[1, 1]):
            ax.set_yscale("log")
        for ax in (axes[0, 1], axes[0, 2], axes[0, 3]):
            if ax.get_legend_handles_labels()[0]:
                ax.legend(fontsize=7)
        ax = axes[1, 3]
        for r in self.rows:
            if r["driver"] in ("continuous", "lqg") and r["perception"] in ("static", "kf_su1") and r["example"]:
                ex = r["example"]
                col = styles.get(r["perception"])
                ls = "--" if r["driver"] == "lqg" else "-"
                ax.plot(ex["t_s"], np.degrees(ex["yaw_rate_rad_s"]), color=col, ls=ls, lw=3, alpha=0.3)
                ax.plot(ex["t_s"], np.degrees(ex["omega_hat_rad_s"]), lw=1, color=col, ls=ls,
                        label=f"{r['driver']}, {r['label']}")
        ax.plot([], [], color="0.5", lw=3, alpha=0.3, label="true r of each run (thick)")
        ax.set(xlabel="time (s)", ylabel="yaw rate (°/s)", title=f"example estimates ω̂ (thin), α = {EXAMPLE_ALPHA}, run 0")
        ax.legend(fontsize=7)
        for axr in axes:
            for a_ in axr:
                a_.grid(alpha=0.3)
        fig.tight_layout()
        return fig

    def save(self, out_dir) -> dict:
        """Write kalman_vs_cue.png, results.json and table.md into ``out_dir`` (atomically)."""
        from pathlib import Path

        import matplotlib.pyplot as plt

        from ..io import atomic_savefig, atomic_write_json, atomic_write_text, json_ready

        out = Path(out_dir)
        fig = self.plot()
        paths = {"figure": atomic_savefig(fig, out / "kalman_vs_cue.png"),
                 "results": atomic_write_json(out / "results.json", json_ready(self.to_dict())),
                 "table": atomic_write_text(out / "table.md", self.table())}
        plt.close(fig)
        return paths


def run_study(quick: bool = False, jobs: int = 1, seed: int = 2018, n_runs: int | None = None, alphas=ALPHAS,
              progress: bool = True, lqg: bool = True, K_s: float | None = None) -> KalmanVsCueResult:
    """Run the whole comparison (``vvsteer kalman-vs-cue``, ``python comparisons/kalman_vs_cue.py``).

    Parameters
    ----------
    quick : bool
        5 runs per cell and a coarse K grid (≤ 30 s).
    jobs : int
        Parallel joblib workers (-1: all cores).
    seed : int
        Root seed; every cell uses the same runs ``run_seeds(seed, n_runs)`` (common random numbers).
    n_runs : int, optional
        Runs per cell (default 10, 5 with ``quick``; at least 2).
    alphas : sequence of float
        Motion scalings α (-).
    progress : bool
        Show the progress bar.
    lqg : bool
        Include the LQG driver's rows.
    K_s : float, optional
        Steering gain K (s) of every engine row instead of tuning it at α = 1 (e.g. the paper's 2.04 s).

    Returns
    -------
    KalmanVsCueResult
        One row per driver × perception, with settings, seeds and timing.
    """
    if K_s is not None and (isinstance(K_s, bool) or not isinstance(K_s, (int, float)) or not K_s > 0):
        raise ValueError(f"K_s must be None or a number > 0 (s), got {K_s!r}")
    from ..model.sweep import run_tasks

    if not isinstance(jobs, (int, np.integer)) or jobs == 0 or jobs < -1:
        raise ValueError(f"jobs must be a whole number >= 1 or -1 (all cores), got {jobs!r}")
    n_runs = (5 if quick else 10) if n_runs is None else int(n_runs)
    if n_runs < 2:
        raise ValueError(f"n_runs must be >= 2 (paired tests need two runs), got {n_runs}")
    alphas = tuple(float(a) for a in alphas)
    if not alphas or any(not (0 <= a) or not math.isfinite(a) for a in alphas):
        raise ValueError(f"alphas must be finite numbers >= 0, got {alphas}")
    K_grid = K_GRID_QUICK if quick else K_GRID
    t0 = time.perf_counter()
    tasks = []
    if lqg:  # the slowest tasks first, so they overlap with the rest
        tasks += [dict(kind="lqg", variant=v, alphas=alphas, n_runs=n_runs, seed=seed) for v in LQG_VARIANTS]
    tasks += [dict(kind="engine", driver=d, perception=p, alphas=alphas, n_runs=n_runs, seed=seed, K_grid=K_grid,
                   K_s=K_s) for d in ("intermittent", "continuous") for p in PERCEPTIONS]
    rows = run_tasks(_task, tasks, n_jobs=jobs, progress=progress, desc="kalman_vs_cue")
    order = {"intermittent": 0, "continuous": 1, "lqg": 2}
    rows.sort(key=lambda r: order[r["driver"]])
    return KalmanVsCueResult(rows=rows, alphas=alphas, n_runs=n_runs, seed=seed, quick=quick,
                             elapsed_s=time.perf_counter() - t0,
                             seeds=[seed_record(s) for s in run_seeds(seed, n_runs)])
