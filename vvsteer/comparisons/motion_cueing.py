"""Study: which yaw-washout settings give behaviour closest to full-motion driving (docs/motion_cueing.md).

For each manoeuvre (slalom, lane change, ISO 3888-1 double lane change) and each driver, sweep the
washout gain G (= ``alpha``, the one gain convention of ``vvsteer.model.cueing``) and break
frequency f_b of an order-n yaw washout, and compare every setting with full motion (α = 1, no
washout) simulated with the same seeds (common random numbers). Behavioural distance components:

    dJ_path = (J_path − J_path,ref)/J_path,ref ,   dJ_steer = (J_steer − J_steer,ref)/J_steer,ref
    trace   = RMS(δ̄ − δ̄_ref)/RMS(δ̄_ref)    (δ̄: mean steering-wheel angle over the runs, per sample)
    D       = √(dJ_path² + dJ_steer² + trace²)                       (the distance minimised)

A simulator's yaw envelope is limited, so the settings are compared under a budget: the platform
yaw ψ_p (the integral of the cued yaw rate G·W(r)) may span at most ±``yaw_limit_deg`` about its
best centre. Without a budget, full motion itself is the trivial optimum (D = 0).

The best setting is found by casadi/ipopt on the continuous driver's linear loop
(``cueing_loop.CueingLoop``: exact expected costs and mean steering trace, derivatives by AD), with
the envelope as a constraint on every sample, and then confirmed by simulation of the full
(nonlinear-kinematics) model for both drivers, against (i) pure scaling with the same gain and
(ii) the best pure scaling that fits the envelope.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np
from tqdm.auto import tqdm

from ..model import SteeringConfig, per_run_values, prepare, run_prepared, run_seeds, simulate
from ..model.cueing import platform_yaw_rad
from ..model.simulator import seed_record
from .cueing_loop import CueingLoop

__all__ = [
    "BREAKS_HZ", "BREAKS_QUICK_HZ", "COMPONENTS", "DRIVERS", "GAINS", "GAINS_QUICK", "GridSweep",
    "LATERAL_BREAKS_HZ", "LATERAL_GAINS", "MANOEUVRES", "MotionCueingResult", "PURE_SCALING_HZ", "best_settings",
    "cueing_config", "distance_components", "envelope_front", "lateral_closed_loop", "lateral_fidelity",
    "linear_config", "linear_grid", "mean_trace", "optimise_cueing", "plot_front", "plot_heatmaps",
    "plot_manoeuvres", "run_study", "simulate_quiet", "simulate_setting", "simulated_grid",
    "simulated_reference", "table_md",
]

MANOEUVRES = ("slalom", "lane_change", "double_lane_change", "curve")
DRIVERS = ("continuous", "intermittent")
GAINS = tuple(np.round(np.arange(0.2, 1.001, 0.1), 2))
BREAKS_HZ = (0.0, 0.005, 0.01, 0.02, 0.03, 0.05, 0.07, 0.1, 0.15, 0.2, 0.3, 0.5)
GAINS_QUICK = (0.2, 0.4, 0.6, 0.8, 1.0)
BREAKS_QUICK_HZ = (0.0, 0.01, 0.03, 0.1, 0.3)
COMPONENTS = ("dJ_path", "dJ_steer", "trace")


# ----------------------------------------------------------------------------- measures
def cueing_config(base: SteeringConfig, gain: float, break_hz: float, order: int = 2) -> SteeringConfig:
    """The config of one setting: gain G in ``alpha``; f_b = 0 is pure linear scaling (no filter)."""
    cue = {"kind": "washout", "washout_break_hz": float(break_hz), "washout_order": int(order)} if break_hz > 0 else {}
    return base.replace(alpha=float(gain), cueing=cue)


def mean_trace(traces) -> np.ndarray:
    """Mean over runs per sample, over the samples all runs reached (δ̄, rad)."""
    n = min(len(t) for t in traces)
    return np.mean([np.asarray(t[:n], float) for t in traces], axis=0)


def distance_components(J_path: float, J_steer: float, trace, ref: dict) -> dict:
    """dJ_path, dJ_steer (relative, signed), trace (relative RMS of δ̄ − δ̄_ref) and D (their RSS)."""
    n = min(len(trace), len(ref["trace"]))
    diff = np.asarray(trace[:n]) - np.asarray(ref["trace"][:n])
    out = {"dJ_path": (J_path - ref["J_path"]) / ref["J_path"],
           "dJ_steer": (J_steer - ref["J_steer"]) / ref["J_steer"],
           "trace": float(np.sqrt(np.mean(diff ** 2)) / np.sqrt(np.mean(np.asarray(ref["trace"][:n]) ** 2)))}
    out["D"] = float(math.sqrt(sum(out[k] ** 2 for k in COMPONENTS)))
    return {k: float(v) for k, v in out.items()}


def _batch(base, gains, break_hz, order, seeds):
    """Simulate every gain with the same seeds (one prepared config per break frequency)."""
    cfg = cueing_config(base, 1.0, break_hz, order)
    prep = prepare(cfg)
    n = len(seeds)
    alphas = np.repeat(np.asarray(gains, float), n)
    values = per_run_values(cfg, alphas.size, {"alpha": alphas})
    res = run_prepared(prep, list(seeds) * len(gains), values, record=True)
    out = []
    for j, G in enumerate(gains):
        runs = range(j * n, (j + 1) * n)
        ts = [res.timeseries[i] for i in runs]
        env = max(_envelope(t["yaw_rate_rad_s"], cfg, G) for t in ts)
        out.append({"J_path": float(np.mean(res.J_path[list(runs)])),
                    "J_steer": float(np.mean(res.J_steer[list(runs)])),
                    "diverged": float(np.mean(res.diverged[list(runs)])),
                    "trace": mean_trace([t["steering_wheel_angle_rad"] for t in ts]),
                    "envelope_deg": env})
    return out


def _envelope(r, cfg, G):
    psi = platform_yaw_rad(r, cfg, alpha=G)
    return math.degrees((psi.max() - psi.min()) / 2.0) if psi.size else 0.0


def simulated_reference(base, n_runs, seed, offset=0):
    """Full motion (α = 1, no washout) with runs ``offset…`` of the experiment ``seed``."""
    return _batch(base, [1.0], 0.0, 1, run_seeds(seed, n_runs, offset))[0]


def simulate_setting(base, gain, break_hz, order, n_runs, seed, ref):
    """Simulated measures of one setting against ``ref`` (same seeds)."""
    m = _batch(base, [gain], break_hz, order, run_seeds(seed, n_runs))[0]
    return _summary(m, ref, gain, break_hz)


def _summary(m, ref, G, f_b):
    out = {"gain": float(G), "break_hz": float(f_b), "J_path": m["J_path"], "J_steer": m["J_steer"],
           "envelope_deg": m["envelope_deg"], "diverged_fraction": m.get("diverged", 0.0)}
    out.update(distance_components(m["J_path"], m["J_steer"], m["trace"], ref))
    return out


# ----------------------------------------------------------------------------- grid sweep
@dataclass
class GridSweep:
    """Measures over the (gain, break frequency) grid for one manoeuvre and driver; arrays [gain, break]."""

    manoeuvre: str
    driver: str
    source: str  # "simulation" or "linear_model"
    gains: np.ndarray
    breaks_hz: np.ndarray
    J_path: np.ndarray
    J_steer: np.ndarray
    envelope_deg: np.ndarray
    dJ_path: np.ndarray
    dJ_steer: np.ndarray
    trace: np.ndarray
    D: np.ndarray
    diverged_fraction: np.ndarray
    reference: dict
    noise_floor: dict | None = None

    def best_feasible(self, yaw_limit_deg: float, pure_scaling: bool = False) -> dict | None:
        D = np.where(self.envelope_deg <= yaw_limit_deg, self.D, np.inf)
        if pure_scaling:
            D[:, self.breaks_hz > 0] = np.inf
        if not np.isfinite(D).any():
            return None
        i, j = np.unravel_index(np.argmin(D), D.shape)
        keys = ("J_path", "J_steer", "envelope_deg", *COMPONENTS, "D", "diverged_fraction")
        return {k: float(getattr(self, k)[i, j]) for k in keys} | {
            "gain": float(self.gains[i]), "break_hz": float(self.breaks_hz[j])}

    def to_dict(self) -> dict:
        out = {k: getattr(self, k) for k in ("manoeuvre", "driver", "source")}
        for k in ("gains", "breaks_hz", "J_path", "J_steer", "envelope_deg", *COMPONENTS, "D", "diverged_fraction"):
            out[k] = np.asarray(getattr(self, k)).tolist()
        out["reference"] = {k: v for k, v in self.reference.items() if k != "trace"}
        out["noise_floor"] = self.noise_floor
        return out


def _grid(manoeuvre, driver, source, gains, breaks, rows, ref, floor=None):
    shape = (len(gains), len(breaks))
    arr = {k: np.full(shape, np.nan) for k in ("J_path", "J_steer", "envelope_deg", *COMPONENTS, "D",
                                               "diverged_fraction")}
    for (i, j), row in rows.items():
        for k in arr:
            arr[k][i, j] = row[k]
    return GridSweep(manoeuvre, driver, source, np.asarray(gains, float), np.asarray(breaks, float), **arr,
                     reference={k: (v if k == "trace" else float(v)) for k, v in ref.items()
                                if k in ("J_path", "J_steer", "envelope_deg", "trace")},
                     noise_floor=floor)


def simulated_grid(base, manoeuvre, driver, gains, breaks, order, n_runs, seed, progress=None) -> GridSweep:
    """Simulate the grid (common random numbers) and the full-motion reference; noise floor from a
    second, independent reference (runs n_runs…2n_runs−1)."""
    cfg = base.replace(manoeuvre=manoeuvre, driver=driver)
    ref = simulated_reference(cfg, n_runs, seed)
    ref2 = simulated_reference(cfg, n_runs, seed, offset=n_runs)
    floor = distance_components(ref2["J_path"], ref2["J_steer"], ref2["trace"], ref)
    rows = {}
    for j, f_b in enumerate(breaks):
        for i, m in enumerate(_batch(cfg, gains, f_b, order, run_seeds(seed, n_runs))):
            rows[(i, j)] = _summary(m, ref, gains[i], f_b)
        if progress is not None:
            progress.update(1)
    return _grid(manoeuvre, driver, "simulation", gains, breaks, rows, ref, floor)


def linear_config(base: SteeringConfig, manoeuvre: str) -> SteeringConfig:
    """The continuous driver with the small-angle loop that ``CueingLoop`` models exactly."""
    return base.replace(manoeuvre=manoeuvre, driver="continuous", kinematics="small_angle",
                        omega_star_mode="arc_small_angle", sideslip=False)


def _loop_measures(loop: CueingLoop, G, f_b, ref):
    e = loop.evaluate(G, f_b)
    psi = e["psi_platform"]
    m = {"J_path": e["J_path"], "J_steer": e["J_steer"], "trace": e["delta"],
         "envelope_deg": math.degrees((psi.max() - psi.min()) / 2.0)}
    return _summary(m, ref, G, f_b)


def linear_grid(loop: CueingLoop, manoeuvre, gains, breaks) -> GridSweep:
    e = loop.evaluate(1.0, 0.0)
    ref = {"J_path": e["J_path"], "J_steer": e["J_steer"], "trace": e["delta"],
           "envelope_deg": math.degrees(np.ptp(e["psi_platform"]) / 2)}
    rows = {(i, j): _loop_measures(loop, G, f, ref) for i, G in enumerate(gains) for j, f in enumerate(breaks)}
    return _grid(manoeuvre, "continuous", "linear_model", gains, breaks, rows, ref)


# ----------------------------------------------------------------------------- casadi optimum
def optimise_cueing(loop: CueingLoop, yaw_limit_deg: float, starts, pure_scaling: bool = False,
                    max_break_hz: float = 1.0) -> dict:
    """min D²(G, f_b) s.t. |ψ_p,i − c| ≤ yaw_limit for every sample i (c: the envelope centre, free);
    0.05 ≤ G ≤ 1, 0 ≤ f_b ≤ max_break_hz (f_b = 0 when ``pure_scaling``). ipopt, exact gradients,
    limited-memory Hessian, from each start; returns the best local optimum."""
    e = loop.evaluate(1.0, 0.0)
    Jp_r, Js_r, d_r = e["J_path"], e["J_steer"], e["delta"]
    x = ca.MX.sym("x", 3)  # G, f_b, c
    out = loop.function(p=x[:2])
    dd = out["delta"] - ca.DM(d_r).T
    f = ((out["J_path"] - Jp_r) / Jp_r) ** 2 + ((out["J_steer"] - Js_r) / Js_r) ** 2 + \
        ca.sumsqr(dd) / float(np.sum(d_r ** 2))
    g = (out["psi_platform"] - x[2]).T
    solver = ca.nlpsol("cueing", "ipopt", {"x": x, "f": f, "g": g},
                       {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes",
                        "ipopt.hessian_approximation": "limited-memory", "ipopt.max_iter": 150,
                        "ipopt.tol": 1e-8})
    lim = math.radians(yaw_limit_deg)
    best, tried = None, []
    for G0, f0 in starts:
        f0 = 0.0 if pure_scaling else f0
        psi = loop.evaluate(G0, f0)["psi_platform"]
        sol = solver(x0=[G0, f0, 0.5 * (psi.max() + psi.min())], lbx=[0.05, 0.0, -ca.inf],
                     ubx=[1.0, 0.0 if pure_scaling else max_break_hz, ca.inf], lbg=-lim, ubg=lim)
        stats = solver.stats()
        xs = np.asarray(sol["x"]).ravel()
        gmax = float(np.max(np.abs(np.asarray(sol["g"]).ravel())))
        row = {"gain": float(np.clip(xs[0], 0.05, 1.0)), "break_hz": float(max(xs[1], 0.0)), "D": float(math.sqrt(max(float(sol["f"]), 0.0))),
               "status": stats["return_status"], "start": [float(G0), float(f0)],
               "feasible": gmax <= lim * (1 + 1e-6)}
        tried.append(row)
        if row["feasible"] and (best is None or row["D"] < best["D"]):
            best = row
    if best is None:
        return {"found": False, "tried": tried}
    ref = {"J_path": Jp_r, "J_steer": Js_r, "trace": d_r}
    res = _loop_measures(loop, best["gain"], best["break_hz"], ref)
    res.update(found=True, status=best["status"], tried=tried)
    return res


def _starts(grid: GridSweep, yaw_limit_deg, n=2, n_columns=3):
    """ipopt starts: the n best feasible grid points of the linear model, plus the best feasible point
    of up to ``n_columns`` washout break-frequency columns spread over the grid (lowest, middle, highest
    feasible), so the washout regions are explored; or a low-gain fallback."""
    D = np.where(grid.envelope_deg <= yaw_limit_deg, grid.D, np.inf)
    starts = []
    for k in np.argsort(D, axis=None)[:n]:
        if np.isfinite(D.flat[k]):
            i, j = np.unravel_index(k, D.shape)
            starts.append((float(grid.gains[i]), float(grid.breaks_hz[j])))
    cols = [j for j in range(D.shape[1]) if grid.breaks_hz[j] > 0 and np.isfinite(D[:, j]).any()]
    if cols:
        pick = sorted({cols[0], cols[len(cols) // 2], cols[-1]})[:n_columns]
        for j in pick:
            start = (float(grid.gains[int(np.argmin(D[:, j]))]), float(grid.breaks_hz[j]))
            if start not in starts:
                starts.append(start)
    return starts or [(0.2, 0.0)]


def best_settings(loop: CueingLoop, grid: GridSweep, yaw_limit_deg: float) -> tuple[dict, dict]:
    """(best washout, best pure scaling) under the envelope. ipopt is local, so the washout search is
    started from several grid points and from the pure-scaling optimum (a feasible washout setting
    with f_b = 0); the better solution is kept."""
    starts = _starts(grid, yaw_limit_deg)
    scal = optimise_cueing(loop, yaw_limit_deg, sorted({(g, 0.0) for g, _ in starts}) + [(0.5, 0.0)],
                           pure_scaling=True)
    if scal.get("found"):
        starts = [(scal["gain"], 0.0)] + starts
    wash = optimise_cueing(loop, yaw_limit_deg, starts)
    if scal.get("found") and (not wash.get("found") or scal["D"] < wash["D"]):
        tried = wash.get("tried", [])
        wash = dict(scal, tried=tried, note="the pure-scaling optimum is better than every washout local optimum")
    return wash, scal


def envelope_front(loop: CueingLoop, grid: GridSweep, limits_deg) -> list:
    """Smallest distance D for each yaw-envelope limit: best washout vs best pure scaling (linear model)."""
    rows = []
    for lim in limits_deg:
        w, sc = best_settings(loop, grid, lim)
        rows.append({"yaw_limit_deg": float(lim),
                     "washout": {k: w.get(k) for k in ("found", "gain", "break_hz", "D", "envelope_deg")},
                     "pure_scaling": {k: sc.get(k) for k in ("found", "gain", "break_hz", "D", "envelope_deg")}})
    return rows


def plot_manoeuvres(config: SteeringConfig | None = None, fig=None):
    """The desired paths y*(x), with the ISO 3888-1 cone lanes (vehicle width 1.9 m) for the lane changes."""
    import matplotlib.pyplot as plt

    from ..model.manoeuvres import lane_boundaries
    from ..model.manoeuvres import path_from_config

    config = config or SteeringConfig()
    if fig is None:
        fig, axes = plt.subplots(len(MANOEUVRES), 1, figsize=(9, 2.2 * len(MANOEUVRES)))
    else:
        axes = fig.subplots(len(MANOEUVRES), 1)
    for ax, m in zip(axes, MANOEUVRES):
        path = path_from_config(config.replace(manoeuvre=m))
        x = np.linspace(0, path.length_m, 4000)
        ax.plot(x, path.y(x), "k-", lw=1.2, label="desired path y*")
        if m in ("lane_change", "double_lane_change"):
            for x0, x1, yc, w in lane_boundaries(m):
                for side in (-1, 1):
                    ax.plot([x0, x1], [yc + side * w / 2] * 2, "o-", color="tab:orange", ms=3, lw=0.8)
        ax.set_title(m, fontsize=9)
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
    fig.tight_layout()
    return fig


def plot_front(result: "MotionCueingResult", fig=None):
    """D_min against the yaw envelope, best washout vs best pure scaling, one panel per manoeuvre."""
    import matplotlib.pyplot as plt

    ms = [m for m in result.optima if result.optima[m].get("front")]
    if fig is None:
        fig, axes = plt.subplots(1, len(ms), figsize=(4.2 * len(ms), 3.4), squeeze=False)
    else:
        axes = np.array(fig.subplots(1, len(ms), squeeze=False))
    for ax, m in zip(axes[0], ms):
        front = result.optima[m]["front"]
        lim = [r["yaw_limit_deg"] for r in front]
        for key, style, label in (("pure_scaling", "o-", "pure scaling"), ("washout", "s--", "washout (G, f_b)")):
            ax.plot(lim, [r[key]["D"] if r[key]["found"] else np.nan for r in front], style, label=label, mfc="none")
        ax.axvline(result.optima[m]["full_motion_envelope_deg"], color="0.6", lw=0.8)
        ax.set_xlabel("platform yaw envelope ± [deg]")
        ax.set_ylabel("smallest distance D to full motion [–]")
        ax.set_title(f"{m} (continuous driver, linear model)", fontsize=9)
        ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


# ----------------------------------------------------------------------------- lateral channel (open loop)
LATERAL_GAINS = (0.5, 1.0)
LATERAL_BREAKS_HZ = (0.0, 0.1, 0.3, 1.0)


def lateral_fidelity(base: SteeringConfig, manoeuvre: str, gains=LATERAL_GAINS, breaks_hz=LATERAL_BREAKS_HZ,
                     tilt_rate_limit_deg_s: float = 3.0) -> list:
    """Open-loop check of the lateral cueing chain on the full-motion (noise-free) trajectory.

    a_y = v̇_y + u r from the simulated run; for each (G_a, f_a, tilt on/off; tilt low-pass break
    = f_a, rate limit θ̇_max): the otolith error RMS(oto(f_y) − oto(a_y))/RMS(oto(a_y)), the lateral
    platform travel (half-range of ∫∫ a_platform) and the peak tilt. The closed-loop effect, through
    the Kalman estimator's otolith channel, is :func:`lateral_closed_loop`.
    """
    from ..model.cueing import lateral_cue

    cfg = base.replace(manoeuvre=manoeuvre, driver="continuous", sigma_vis_rad_s=0.0, sigma_ves_rad_s=0.0)
    ts = simulate_quiet(cfg)
    dt = cfg.dt_s
    vy, r = ts["v_y_m_s"], ts["yaw_rate_rad_s"]
    a_y = np.append(np.diff(vy) / dt, 0.0) + cfg.speed_m_s * r
    rows = []
    for G in gains:
        for f_a in breaks_hz:
            for tilt in ((False, True) if f_a > 0 else (False,)):
                cue = lateral_cue(a_y, dt, {"lateral_gain": G, "lateral_break_hz": f_a, "tilt": tilt,
                                            "tilt_break_hz": f_a if f_a > 0 else 0.2,
                                            "tilt_rate_limit_deg_s": tilt_rate_limit_deg_s})
                err = cue["otolith"] - cue["otolith_vehicle"]
                y_p = np.cumsum(np.cumsum(cue["a_platform_m_s2"]) * dt) * dt
                rows.append({"lateral_gain": G, "lateral_break_hz": f_a, "tilt": tilt,
                             "otolith_error": float(np.sqrt(np.mean(err ** 2)) /
                                                    np.sqrt(np.mean(cue["otolith_vehicle"] ** 2))),
                             "lateral_travel_m": float(np.ptp(y_p) / 2),
                             "peak_tilt_deg": float(np.degrees(np.max(np.abs(cue["tilt_rad"])))),
                             "peak_a_y_m_s2": float(np.max(np.abs(a_y)))})
    return rows


def lateral_closed_loop(manoeuvre: str = "slalom", settings=((1.0, 0.1), (1.0, 0.3), (0.5, 0.0), (0.5, 0.1),
                                                               (0.5, 0.3)),
                        n_runs: int = 10, seed: int = 11, sigma_u_deg: float = 3.0) -> list:
    """Lateral cueing in the loop: the continuous driver with a Kalman estimator that has an otolith
    channel (``kalman otolith``), for lateral washout settings (G_a, f_a) (tilt coordination at 3 °/s
    whenever f_a > 0). Returns rows {G_a, f_a_hz, J_path, J_steer, dJ_path, dJ_path_se} with paired
    differences to full lateral motion (same seeds)."""
    base = SteeringConfig(driver="continuous", perception="kalman", manoeuvre=manoeuvre,
                          kalman={"sigma_u_deg": sigma_u_deg, "otolith": True})
    ref = simulate(base, n_runs=n_runs, seed=seed)
    rows = [{"G_a": 1.0, "f_a_hz": 0.0, "J_path": float(ref.J_path.mean()), "J_steer": float(ref.J_steer.mean()),
             "dJ_path": 0.0, "dJ_path_se": 0.0}]
    for G, f in settings:
        r = simulate(base.replace(cueing={"lateral_gain": G, "lateral_break_hz": f}), n_runs=n_runs, seed=seed)
        d = r.J_path - ref.J_path
        rows.append({"G_a": G, "f_a_hz": f, "J_path": float(r.J_path.mean()), "J_steer": float(r.J_steer.mean()),
                     "dJ_path": float(d.mean()), "dJ_path_se": float(d.std(ddof=1) / np.sqrt(n_runs))})
    return rows


def simulate_quiet(cfg: SteeringConfig) -> dict:
    """Time series of one run (whatever noise the config has)."""
    from ..model import simulate

    return simulate(cfg, n_runs=1, record=True).timeseries[0]


# ----------------------------------------------------------------------------- study
@dataclass
class MotionCueingResult:
    """Grids, optima and confirmations per manoeuvre; ``.plot(manoeuvre)``, ``.save(dir)``."""

    config: SteeringConfig
    options: dict
    grids: dict  # (manoeuvre, driver, source) -> GridSweep
    optima: dict  # manoeuvre -> {"washout": ..., "pure_scaling": ..., "same_gain_scaling": ...}
    confirmation: dict  # manoeuvre -> driver -> {"best": ..., "same_gain_scaling": ..., "best_scaling": ...}
    verdicts: dict  # manoeuvre -> driver -> {"beats_same_gain_scaling": bool, "why_not": str | None, ...}
    timing_s: dict = field(default_factory=dict)
    seeds: dict = field(default_factory=dict)
    lateral: dict = field(default_factory=dict)  # manoeuvre -> lateral_fidelity rows

    def plot(self, manoeuvre: str, fig=None):
        return plot_heatmaps(self, manoeuvre, fig=fig)

    def to_dict(self) -> dict:
        return {"config": self.config.to_dict(), "options": self.options, "seeds": self.seeds,
                "grids": [g.to_dict() for g in self.grids.values()], "optima": self.optima,
                "confirmation": self.confirmation, "verdicts": self.verdicts, "timing_s": self.timing_s,
                "lateral": self.lateral}

    def table_md(self) -> str:
        return table_md(self)

    def save(self, out_dir) -> dict:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        from pathlib import Path

        from ..io import atomic_savefig, atomic_write_json, atomic_write_text, json_ready

        out = Path(out_dir)
        paths = {"results": atomic_write_json(out / "results.json", json_ready(self.to_dict())),
                 "table": atomic_write_text(out / "table.md", self.table_md())}
        for m in self.optima:
            fig = self.plot(m)
            paths[f"heatmap_{m}"] = atomic_savefig(fig, out / f"heatmap_{m}.png")
            plt.close(fig)
        fig = plot_manoeuvres(self.config)
        paths["manoeuvres"] = atomic_savefig(fig, out / "manoeuvres.png")
        plt.close(fig)
        if any(o.get("front") for o in self.optima.values()):
            fig = plot_front(self)
            paths["front"] = atomic_savefig(fig, out / "envelope_front.png")
            plt.close(fig)
        return paths


#: Break frequencies below this count as pure scaling when judging the optimum (Hz).
PURE_SCALING_HZ = 1e-3


def _verdict(best: dict, same: dict, best_scaling: dict | None, floor: dict | None, yaw_limit_deg: float,
             full_motion_envelope_deg: float) -> dict:
    """Does the best setting beat pure scaling with the same gain (by more than the noise floor)?"""
    tol = max(1e-3, floor["D"] if floor else 0.0)
    beats = same["D"] - best["D"] > tol and best["break_hz"] >= PURE_SCALING_HZ
    out = {"beats_same_gain_scaling": bool(beats), "D_best": best["D"], "D_same_gain_scaling": same["D"],
           "D_best_scaling": None if best_scaling is None else best_scaling["D"],
           "noise_floor_D": None if floor is None else floor["D"], "tolerance_D": tol, "why_not": None}
    if beats:
        return out
    if best["break_hz"] < PURE_SCALING_HZ:
        if best["gain"] >= 0.999 and full_motion_envelope_deg <= yaw_limit_deg:
            why = (f"full motion fits the ±{yaw_limit_deg:g}° yaw envelope (it needs ±{full_motion_envelope_deg:.1f}°), "
                   "so the best setting is full motion itself (D = 0) and there is nothing for a washout to improve")
        else:
            why = (f"the optimum is pure scaling (f_b = {best['break_hz']:.4f} Hz ≈ 0, G = {best['gain']:.2f}): a "
                   "washout removes cue at the manoeuvre's own frequencies but hardly shrinks the yaw envelope "
                   "(the manoeuvre has no net heading change, so there is little low-frequency yaw to remove); "
                   "lowering the gain uses the envelope better")
    else:
        why = (f"at the same gain G = {best['gain']:.2f}, pure scaling is as close or closer to full motion "
               f"(D = {same['D']:.3f} vs {best['D']:.3f}) but needs a ±{same['envelope_deg']:.1f}° yaw "
               f"envelope (limit ±{yaw_limit_deg:g}°): the washout buys envelope, not fidelity")
        if best_scaling is not None:
            rel = "better" if best["D"] < best_scaling["D"] else "not better"
            why += (f"; against the best pure scaling that fits the envelope (G = {best_scaling['gain']:.2f}, "
                    f"D = {best_scaling['D']:.3f}) the washout setting is {rel}")
    if abs(best["D"] - same["D"]) <= tol:
        why += f" (|ΔD| = {abs(best['D'] - same['D']):.4f} is within the tolerance {tol:.3f}: noise floor or 1e-3)"
    out["why_not"] = why
    return out


def run_study(base: SteeringConfig | None = None, manoeuvres=MANOEUVRES, gains=GAINS, breaks_hz=BREAKS_HZ,
              order: int = 2, yaw_limit_deg: float = 3.0, n_runs: int = 20, n_confirm: int = 50,
              seed: int = 2018, quick: bool = False, front_limits_deg=(1.0, 2.0, 3.0, 4.0, 6.0, 8.0),
              progress: bool = True) -> MotionCueingResult:
    """Run the whole study (see the module docstring).

    Parameters
    ----------
    base : SteeringConfig, optional
        Model options (default ``SteeringConfig()``); manoeuvre and driver are set per cell.
    manoeuvres : sequence of str
        Some of ``MANOEUVRES``.
    gains, breaks_hz : sequence of float
        The grid of washout gains G (-) and break frequencies f_b (Hz).
    order : int
        Washout order n.
    yaw_limit_deg : float
        Platform yaw envelope ± (deg).
    n_runs, n_confirm : int
        Runs per grid point and per confirmation.
    seed : int
        Root seed (the confirmations use ``seed + 1``).
    quick : bool
        Small grid and few runs (5 per grid point, 10 per confirmation, no envelope front).
    front_limits_deg : sequence of float
        Yaw envelopes (deg) of the envelope front.
    progress : bool
        Show the progress bar.

    Returns
    -------
    MotionCueingResult
        Grids, optima, confirmations and verdicts per manoeuvre.
    """
    base = base or SteeringConfig()
    if quick:
        gains, breaks_hz, n_runs, n_confirm = GAINS_QUICK, BREAKS_QUICK_HZ, 5, 10
        front_limits_deg = ()
    gains, breaks_hz = tuple(float(g) for g in gains), tuple(float(f) for f in breaks_hz)
    if not yaw_limit_deg > 0:
        raise ValueError(f"yaw_limit_deg must be > 0, got {yaw_limit_deg!r}")
    if any(not 0 < g <= 1.5 for g in gains) or any(f < 0 for f in breaks_hz):
        raise ValueError("gains must be in (0, 1.5] and breaks_hz >= 0")
    for m in manoeuvres:
        if m not in MANOEUVRES:
            raise ValueError(f"manoeuvre {m!r}; expected some of {MANOEUVRES}")
    grids, optima, confirmation, verdicts, timing, lateral = {}, {}, {}, {}, {}, {}
    bar = tqdm(total=len(manoeuvres) * (len(DRIVERS) * len(breaks_hz) + 1), desc="motion cueing", unit="step",
               disable=not progress)
    for m in manoeuvres:
        t0 = time.perf_counter()
        loop = CueingLoop(linear_config(base, m), order)
        lin = linear_grid(loop, m, gains, breaks_hz)
        grids[(m, "continuous", "linear_model")] = lin
        wash, scal = best_settings(loop, lin, yaw_limit_deg)
        ref = {"J_path": lin.reference["J_path"], "J_steer": lin.reference["J_steer"], "trace": lin.reference["trace"]}
        same = _loop_measures(loop, wash["gain"], 0.0, ref) if wash.get("found") else None
        optima[m] = {"washout": wash, "pure_scaling": scal, "same_gain_scaling": same,
                     "full_motion_envelope_deg": lin.reference["envelope_deg"],
                     "front": envelope_front(loop, lin, front_limits_deg)}
        timing[f"{m}_casadi"] = time.perf_counter() - t0
        bar.update(1)
        confirmation[m], verdicts[m] = {}, {}
        for d in DRIVERS:
            t0 = time.perf_counter()
            grid = simulated_grid(base, m, d, gains, breaks_hz, order, n_runs, seed, progress=bar)
            grids[(m, d, "simulation")] = grid
            cfg = base.replace(manoeuvre=m, driver=d)
            ref = simulated_reference(cfg, n_confirm, seed + 1)
            ref2 = simulated_reference(cfg, n_confirm, seed + 1, offset=n_confirm)
            floor = distance_components(ref2["J_path"], ref2["J_steer"], ref2["trace"], ref)
            conf = {"noise_floor": floor}
            if wash.get("found"):
                conf["best"] = simulate_setting(cfg, wash["gain"], wash["break_hz"], order, n_confirm, seed + 1, ref)
                conf["same_gain_scaling"] = simulate_setting(cfg, wash["gain"], 0.0, order, n_confirm, seed + 1, ref)
            if scal.get("found"):
                conf["best_scaling"] = simulate_setting(cfg, scal["gain"], 0.0, order, n_confirm, seed + 1, ref)
            conf["grid_best"] = grid.best_feasible(yaw_limit_deg)
            conf["grid_best_scaling"] = grid.best_feasible(yaw_limit_deg, pure_scaling=True)
            confirmation[m][d] = conf
            if "best" in conf:
                verdicts[m][d] = _verdict(conf["best"], conf["same_gain_scaling"], conf.get("best_scaling"),
                                          floor, yaw_limit_deg, optima[m]["full_motion_envelope_deg"])
            else:
                verdicts[m][d] = {"beats_same_gain_scaling": False,
                                  "why_not": "ipopt found no setting within the yaw envelope"}
            timing[f"{m}_{d}_simulation"] = time.perf_counter() - t0
        if wash.get("found"):
            verdicts[m]["linear_model"] = _verdict(wash, same, scal if scal.get("found") else None, None,
                                                   yaw_limit_deg, optima[m]["full_motion_envelope_deg"])
        lateral[m] = lateral_fidelity(base, m)
    bar.close()
    options = {"manoeuvres": list(manoeuvres), "gains": list(gains), "breaks_hz": list(breaks_hz),
               "washout_order": order, "yaw_limit_deg": yaw_limit_deg, "n_runs_grid": n_runs,
               "n_runs_confirm": n_confirm, "quick": quick, "front_limits_deg": [float(x) for x in front_limits_deg],
               "distance": "D = sqrt(dJ_path^2 + dJ_steer^2 + trace^2), relative to full motion (alpha=1, no washout)",
               "gain_convention": "washout gain G = config.alpha; config.cueing holds only the filter shape"}
    seeds = {"grid": {"root": seed, "runs": [seed_record(s) for s in run_seeds(seed, 2 * n_runs)]},
             "confirmation": {"root": seed + 1, "runs": [seed_record(s) for s in run_seeds(seed + 1, 2 * n_confirm)]},
             "note": "grid settings use runs 0..n-1 of root 'grid' (the second reference n..2n-1); confirmations "
                     "likewise with root 'confirmation'"}
    return MotionCueingResult(base, options, grids, optima, confirmation, verdicts, timing, seeds, lateral)


# ----------------------------------------------------------------------------- figures and table
def plot_heatmaps(result: MotionCueingResult, manoeuvre: str, fig=None):
    """Rows: continuous (linear model), continuous (simulated), intermittent (simulated); columns:
    J_path, J_steer, distance D over (break frequency, gain); the yaw-envelope limit as a contour
    (settings right/below it fit), the ipopt optimum (star) and the best feasible pure scaling (circle)."""
    import matplotlib.pyplot as plt

    rows = [k for k in (("continuous", "linear_model"), ("continuous", "simulation"), ("intermittent", "simulation"))
            if (manoeuvre, *k) in result.grids]
    if fig is None:
        fig, axes = plt.subplots(len(rows), 3, figsize=(13, 3.3 * len(rows)), squeeze=False)
    else:
        axes = np.array(fig.subplots(len(rows), 3, squeeze=False))
    lim = result.options["yaw_limit_deg"]
    opt = result.optima.get(manoeuvre, {})
    for r, (driver, source) in enumerate(rows):
        g = result.grids[(manoeuvre, driver, source)]
        xb = np.arange(g.breaks_hz.size)
        for c, (name, label) in enumerate((("J_path", "J_path [m²]"),
                                           ("J_steer", "J_steer [rad²/s]" if driver == "intermittent" else "J_steer [rad²/s³]"),
                                           ("D", "distance D to full motion [–]"))):
            ax = axes[r, c]
            z = getattr(g, name)
            im = ax.pcolormesh(xb, g.gains, np.log10(np.maximum(z, 1e-3)), shading="nearest", cmap="viridis")
            cb = fig.colorbar(im, ax=ax)
            cb.set_label("log10 " + label)
            ax.contour(xb, g.gains, g.envelope_deg, levels=[lim], colors="w", linestyles="--")
            ax.set_xticks(xb)
            ax.set_xticklabels([f"{f:g}" for f in g.breaks_hz], rotation=60, fontsize=7)
            ax.set_xlabel("washout break frequency f_b [Hz] (0 = pure scaling)")
            ax.set_ylabel("gain G = α [–]")
            ax.set_title(f"{manoeuvre}, {driver} ({source.replace('_', ' ')})", fontsize=9)
            w, s_ = opt.get("washout", {}), opt.get("pure_scaling", {})
            if w.get("found"):
                ax.plot(np.interp(w["break_hz"], g.breaks_hz, xb), w["gain"], "r*", ms=12)
            if s_.get("found"):
                ax.plot(0, s_["gain"], "o", mfc="none", mec="r", ms=10)
    fig.suptitle(f"Yaw washout (order {result.options['washout_order']}) vs full motion, {manoeuvre}: dashed = "
                 f"±{lim:g}° platform-yaw envelope, * ipopt optimum, o best pure scaling", fontsize=10)
    fig.tight_layout()
    return fig


def _fmt(x, nd=3):
    return "–" if x is None else (f"{x:.{nd}f}" if isinstance(x, float) else str(x))


def table_md(result: MotionCueingResult) -> str:
    """Markdown summary: per manoeuvre the ipopt optimum and its confirmation on both drivers."""
    o = result.options
    lines = [f"# Motion cueing: yaw washout closest to full motion (order {o['washout_order']}, "
             f"yaw envelope ±{o['yaw_limit_deg']:g}°)", "",
             f"Distance D = √(dJ_path² + dJ_steer² + trace²) to full motion (α = 1, no washout); "
             f"grid {len(o['gains'])}×{len(o['breaks_hz'])}, {o['n_runs_grid']} runs per point, confirmations "
             f"{o['n_runs_confirm']} runs (common random numbers).", "",
             "| manoeuvre | full-motion envelope [°] | source | setting | G | f_b [Hz] | envelope [°] | "
             "dJ_path | dJ_steer | trace | D | noise floor D |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for m, opt in result.optima.items():
        env = opt["full_motion_envelope_deg"]
        rows = [("linear model (casadi)", name, opt.get(key), None)
                for name, key in (("washout optimum", "washout"), ("pure scaling, same G", "same_gain_scaling"),
                                  ("best pure scaling", "pure_scaling"))]
        for d in DRIVERS:
            conf = result.confirmation[m][d]
            fl = conf["noise_floor"]["D"]
            rows += [(f"{d} (simulated)", name, conf.get(key), fl)
                     for name, key in (("washout optimum", "best"), ("pure scaling, same G", "same_gain_scaling"),
                                       ("best pure scaling", "best_scaling"), ("grid best", "grid_best"))]
        for src, name, row, fl in rows:
            if not row or not row.get("found", True):
                continue
            lines.append(f"| {m} | {env:.1f} | {src} | {name} | {row['gain']:.3f} | {row['break_hz']:.4f} | "
                         f"{row['envelope_deg']:.2f} | {row['dJ_path']:+.3f} | {row['dJ_steer']:+.3f} | "
                         f"{row['trace']:.3f} | {row['D']:.3f} | {_fmt(fl)} |")
    lines += ["", "## Does the best setting beat pure scaling with the same gain?", ""]
    for m, v in result.verdicts.items():
        for d, x in v.items():
            ans = "yes" if x["beats_same_gain_scaling"] else f"no — {x['why_not']}"
            lines.append(f"- **{m}, {d}**: {ans}")
    fronts = {m: o["front"] for m, o in result.optima.items() if o.get("front")}
    if fronts:
        lines += ["", "## Smallest distance against the yaw envelope (continuous driver, linear model)", "",
                  "| manoeuvre | envelope ± [°] | pure scaling G | D | washout G | f_b [Hz] | D |", "|---|---|---|---|---|---|---|"]
        for m, front in fronts.items():
            for r in front:
                s_, w = r["pure_scaling"], r["washout"]
                lines.append(f"| {m} | {r['yaw_limit_deg']:g} | " +
                             (f"{s_['gain']:.3f} | {s_['D']:.3f}" if s_["found"] else "– | –") + " | " +
                             (f"{w['gain']:.3f} | {w['break_hz']:.4f} | {w['D']:.3f}" if w["found"] else "– | – | –") + " |")
    if result.lateral:
        lines += ["", "## Lateral channel (open loop, on the full-motion trajectory; not fed back to the driver)", "",
                  "| manoeuvre | G_a | f_a [Hz] | tilt | otolith error [–] | lateral travel [m] | peak tilt [°] |",
                  "|---|---|---|---|---|---|---|"]
        for m, rows in result.lateral.items():
            for x in rows:
                lines.append(f"| {m} | {x['lateral_gain']:.2f} | {x['lateral_break_hz']:g} | "
                             f"{'on' if x['tilt'] else 'off'} | {x['otolith_error']:.3f} | "
                             f"{x['lateral_travel_m']:.2f} | {x['peak_tilt_deg']:.2f} |")
    return "\n".join(lines) + "\n"
