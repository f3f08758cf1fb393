"""The optimisation study behind ``docs/optimisation.md``: expected cost vs Monte Carlo, ipopt vs the
grid search (continuous driver), the intermittent surrogate vs a 3-D grid, and the lower-bound gaps.

``python -m vvsteer.ocp.study --out docs/figures [--quick]`` writes ``optimisation_study.json`` and
figures (atomic writes; config and seeds recorded). Every part is also a function.
"""
from __future__ import annotations

import argparse
import json
import logging
import time

import numpy as np

from ..model import SteeringConfig, run_seeds, simulate
from .expected_cost import ExpectedCost
from .optimal_steering import optimal_steering
from .optimise import GRID_K, GRID_W, GRID_k, grid_search, optimise_continuous
from .surrogate import surrogate_optimise

log = logging.getLogger(__name__)

__all__ = ["ALPHAS", "EXACT", "GRID_K_FINE", "GRID_W_FINE", "MECHS", "continuous_comparison", "continuous_rate_cost",
           "expected_vs_montecarlo", "intermittent_comparison", "intermittent_mechanisms",
           "intermittent_seed_robustness", "lower_bound_gaps", "main", "markdown_tables", "plot_continuous_C",
           "plot_lower_bound", "run_study"]

#: Motion scalings α of the study.
ALPHAS = (0.0, 0.2, 0.4, 0.6, 0.8, 1.0)
#: Options under which the expected-cost model is exact (small-angle kinematics and desired yaw rate).
EXACT = dict(driver="continuous", kinematics="small_angle", omega_star_mode="arc_small_angle")
#: Continuous-driver mechanisms compared: C (K_s), F (W_vis) and both together.
MECHS = {"C": ("K_s",), "F": ("W_vis",), "K+W_vis": ("K_s", "W_vis")}


def _se(x):
    x = np.asarray(x, float)
    return float(x.std(ddof=1) / np.sqrt(x.size))


def expected_vs_montecarlo(config: SteeringConfig, alphas=ALPHAS, n_runs: int = 1000, seed: int = 2024) -> list:
    """E[J] from ``ExpectedCost`` against the simulator's mean of ``n_runs`` runs at each α.

    Parameters
    ----------
    config : SteeringConfig
        A continuous-driver config.
    alphas : sequence of float, optional
        Motion scalings α (default :data:`ALPHAS`).
    n_runs : int, optional
        Simulated runs per α (default 1000).
    seed : int, optional
        Root seed (default 2024).

    Returns
    -------
    list of dict
        Per α: expected and Monte Carlo J_path, J_steer, J_tot with standard errors and z-scores.
    """
    ec = ExpectedCost(config)
    rows = []
    for a in alphas:
        t0 = time.perf_counter()
        e = ec(alpha=a)
        t_model = time.perf_counter() - t0
        r = simulate(config, n_runs, seed=seed, alpha=a)
        row = {"alpha": a, "n_runs": n_runs, "seed": seed, "model_s": t_model,
               "n_diverged": int(np.sum(r.diverged))}
        for k in ("J_path", "J_steer", "J_tot"):
            x = getattr(r, k)
            row[k] = {"expected": e[k], "mc_mean": float(x.mean()), "mc_se": _se(x),
                      "z": (float(x.mean()) - e[k]) / _se(x)}
        rows.append(row)
    return rows


#: K_s [s] from 1 to 3 in steps of 0.02 (finer than the reproduction's grid).
GRID_K_FINE = tuple(float(x) for x in np.round(np.arange(1.0, 3.0 + 1e-9, 0.02), 2))
#: W_vis from 0 to 1 in steps of 0.01.
GRID_W_FINE = tuple(float(x) for x in np.round(np.arange(0.0, 1.0 + 1e-9, 0.01), 2))


def continuous_comparison(config: SteeringConfig, alphas=ALPHAS, grid_runs: int = 10, grid_seed: int = 0,
                          eval_runs: int = 1000, eval_seed: int = 777, progress: bool = True,
                          fine: bool = False) -> list:
    """ipopt (exact expected cost) against the reproduction's grids for C, F and K+W_vis at each α.

    Both optima are evaluated with the exact model and with ``eval_runs`` fresh common-random-number
    simulations (seeds disjoint from the grid's).

    Parameters
    ----------
    config : SteeringConfig
        A continuous-driver config, optimised at each α of ``alphas``.
    alphas : sequence of float, optional
        Motion scalings α (default :data:`ALPHAS`).
    grid_runs, grid_seed : int, optional
        Runs per grid point and their root seed (defaults 10 and 0).
    eval_runs, eval_seed : int, optional
        Fresh runs judging both optima and their root seed (defaults 1000 and 777).
    progress : bool, optional
        Show progress bars.
    fine : bool, optional
        Use :data:`GRID_K_FINE` and :data:`GRID_W_FINE`, one-parameter mechanisms only.

    Returns
    -------
    list of dict
        Per α and mechanism: both optima, their costs, evaluation counts and wall times.
    """
    ec = ExpectedCost(config)
    rows = []
    grids = {"K_s": GRID_K_FINE, "W_vis": GRID_W_FINE} if fine else {"K_s": GRID_K, "W_vis": GRID_W}
    mechs = {m: p for m, p in MECHS.items() if not (fine and len(p) > 1)}
    for a in alphas:
        for mech, params in mechs.items():
            res = optimise_continuous(config, params, alpha=a, expected_cost=ec)
            grid = grid_search(config, {p: grids[p] for p in params}, alpha=a, n_runs=grid_runs,
                               seed=grid_seed, progress=progress)
            ev, sims = {}, {}
            for label, opt in (("ipopt", res.optimum), ("grid", grid.optimum)):
                s = sims[label] = simulate(config.replace(alpha=a), eval_runs, seed=eval_seed, **opt)
                ev[label] = {"optimum": opt, "expected_J_tot": ec(alpha=a, **opt)["J_tot"],
                             "mc_J_tot": float(s.J_tot.mean()), "mc_se": _se(s.J_tot),
                             "n_diverged": int(np.sum(s.diverged))}
            d = ev["ipopt"]
            paired = sims["ipopt"].J_tot - sims["grid"].J_tot
            rows.append({
                "alpha": a, "mechanism": mech, "params": list(params), "exact_model": ec.exact,
                "ipopt": {"optimum": res.optimum, "J_tot_model": res.J_tot, "iterations": res.n_iterations,
                          "evaluations": res.details["evaluations"], "n_cost_evaluations": res.n_cost_evaluations,
                          "wall_s": res.wall_s, "solve_s": res.details["ipopt_solve_s"]},
                "grid": {"optimum": grid.optimum, "J_tot_in_sample": grid.J_opt, "n_points": grid.n_points,
                         "n_simulated_runs": grid.n_simulated_runs, "wall_s": grid.wall_s,
                         "resolution": {p: float(np.diff(grids[p])[0]) for p in params}},
                "evaluation": ev, "paired_mc_difference": float(paired.mean()), "paired_mc_se": _se(paired),
                "evaluation_ratio": grid.n_simulated_runs / max(res.n_cost_evaluations, 1),
                "ipopt_J_le_grid_J_model": d["expected_J_tot"] <= ev["grid"]["expected_J_tot"] + 1e-12,
            })
    return rows


def intermittent_comparison(config: SteeringConfig, alphas=(1.0, 0.4), eval_runs: int = 200,
                            eval_seed: int = 4242, grid_seed: int = 0, search_seed: int = 12345,
                            grids: dict | None = None, progress: bool = True) -> list:
    """The (k, K, W_vis) surrogate optimum against the exhaustive 3-D grid, both judged on fresh runs.

    Parameters
    ----------
    config : SteeringConfig
        An intermittent-driver config.
    alphas : sequence of float, optional
        Motion scalings α (default 1.0 and 0.4).
    eval_runs : int, optional
        Fresh runs judging both optima (default 200).
    eval_seed : int, optional
        Root seed of the fresh runs (default 4242).
    grid_seed : int, optional
        Root seed of the grid's runs (default 0).
    search_seed : int, optional
        Root seed of the surrogate search (default 12345).
    grids : dict, optional
        Name -> grid (default the reproduction's k, K_s, W_vis grids).
    progress : bool, optional
        Show progress bars.

    Returns
    -------
    list of dict
        Per α: both optima, their fresh-run costs, run counts and wall times.
    """
    grids = grids or {"k": GRID_k, "K_s": GRID_K, "W_vis": GRID_W}
    rows = []
    for a in alphas:
        res = surrogate_optimise(config, tuple(grids), alpha=a, seed=search_seed)
        grid = grid_search(config, grids, alpha=a, n_runs=10, seed=grid_seed, progress=progress)
        fresh = run_seeds(eval_seed, eval_runs)
        c = config.replace(alpha=a)
        s_sur = simulate(c, seeds=fresh, **res.optimum)
        s_grid = simulate(c, seeds=fresh, **grid.optimum)
        s_pre = simulate(c, seeds=fresh)
        diff = s_sur.J_tot - s_grid.J_tot
        rows.append({
            "alpha": a,
            "surrogate": {"optimum": res.optimum, "n_simulated_runs": res.n_simulated_runs,
                          "iterations": res.n_iterations, "wall_s": res.wall_s, "status": res.status,
                          "warm_start": res.details["warm_start"], "fresh_J_tot": float(s_sur.J_tot.mean()),
                          "fresh_se": _se(s_sur.J_tot), "history": res.details["history"]},
            "grid": {"optimum": grid.optimum, "J_tot_in_sample": grid.J_opt, "n_points": grid.n_points,
                     "n_simulated_runs": grid.n_simulated_runs, "wall_s": grid.wall_s,
                     "fresh_J_tot": float(s_grid.J_tot.mean()), "fresh_se": _se(s_grid.J_tot)},
            "pre_exposure_fresh_J_tot": float(s_pre.J_tot.mean()),
            "paired_difference": float(diff.mean()), "paired_se": _se(diff),
            "relative_to_grid_fresh": float(s_sur.J_tot.mean() / s_grid.J_tot.mean() - 1),
            "relative_to_grid_in_sample": float(s_sur.J_tot.mean() / grid.J_opt - 1),
            "run_ratio": grid.n_simulated_runs / res.n_simulated_runs,
            "eval_runs": eval_runs, "eval_seed": eval_seed,
        })
    return rows


def continuous_rate_cost(result, k_path: float = 1.0, k_steer: float = 0.1) -> np.ndarray:
    """Per-run k_path·J_path + k_steer·Σδ̇²/T of recorded runs (the lower bound's cost).

    Parameters
    ----------
    result : SimulationResult
        Runs simulated with ``record=True``.
    k_path : float, optional
        Path-cost weight (default 1).
    k_steer : float, optional
        Weight of the continuous-rate steering cost (default 0.1).

    Returns
    -------
    numpy.ndarray
        One cost per run.
    """
    out = []
    dt = result.config.dt_s
    for j, ts in enumerate(result.timeseries):
        n = ts["t_s"].size
        rate = ts["steering_rate_rad_s"]
        out.append(k_path * result.J_path[j] + k_steer * float(np.sum(rate ** 2)) / (n * dt))
    return np.array(out)


def lower_bound_gaps(config: SteeringConfig = None, spacings=(42.5, 52.5, 62.5), alphas=ALPHAS,
                     n_runs: int = 100, seed: int = 99) -> list:
    """Per cone spacing: the optimal-steering floor and each driver's mean cost (continuous-rate form).

    Parameters
    ----------
    config : SteeringConfig, optional
        The base config (default ``SteeringConfig()``).
    spacings : sequence of float, optional
        Cone spacings D [m] (default 42.5, 52.5, 62.5).
    alphas : sequence of float, optional
        Motion scalings α (default :data:`ALPHAS`).
    n_runs : int, optional
        Runs per driver and α (default 100).
    seed : int, optional
        Root seed (default 99).

    Returns
    -------
    list of dict
        Per spacing: the floor and, per α, each driver's cost, gap and ratio to the floor.
    """
    base = config or SteeringConfig()
    rows = []
    for D in spacings:
        cfg_i = base.replace(driver="intermittent", cone_spacing_m=D)
        cfg_c = base.replace(driver="continuous", cone_spacing_m=D)
        ec_c = ExpectedCost(cfg_c)
        K0 = optimise_continuous(cfg_c, ("K_s",), alpha=1.0, expected_cost=ec_c).optimum["K_s"]  # reoptimise
        probe = simulate(cfg_c, 5, seed=seed, K_s=K0)
        n_samples = int(np.median(probe.n_samples))
        ocp = optimal_steering(cfg_c, n_samples=n_samples)
        row = {"cone_spacing_m": D, "lower_bound": ocp.to_dict(), "K0_continuous": K0, "per_alpha": []}
        for a in alphas:
            sc = simulate(cfg_c, n_runs, seed=seed, alpha=a, K_s=K0, record=True)
            opt = optimise_continuous(cfg_c, ("K_s", "W_vis"), alpha=a, expected_cost=ec_c)
            sca = simulate(cfg_c, n_runs, seed=seed, alpha=a, record=True, **opt.optimum)
            si = simulate(cfg_i, n_runs, seed=seed, alpha=a, record=True)
            entry = {"alpha": a}
            for label, s in (("continuous", sc), ("continuous_adapted_K_Wvis", sca), ("intermittent", si)):
                J = continuous_rate_cost(s, base.k_path, ocp.k_steer)
                entry[label] = {"J_cont_rate": float(J.mean()), "se": _se(J),
                                "gap": float(J.mean() - ocp.J_tot), "ratio": float(J.mean() / ocp.J_tot),
                                "J_path": float(s.J_path.mean()), "n_diverged": int(np.sum(s.diverged))}
            entry["continuous_adapted_K_Wvis"]["optimum"] = opt.optimum
            row["per_alpha"].append(entry)
        rows.append(row)
    return rows


def plot_continuous_C(config: SteeringConfig, alpha: float = 0.4, grid_runs: int = 10, seed: int = 0):
    """Figure: E[J_tot](K) from the exact model, the grid's means, and the ipopt optimum (mechanism C).

    Parameters
    ----------
    config : SteeringConfig
        A continuous-driver config.
    alpha : float, optional
        Motion scaling α (default 0.4).
    grid_runs : int, optional
        Runs per grid point (default 10).
    seed : int, optional
        Root seed of the grid (default 0).

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ec = ExpectedCost(config)
    Ks = np.linspace(1.0, 3.0, 201)
    J = [ec(alpha=alpha, K_s=K)["J_tot"] for K in Ks]
    grid = grid_search(config, {"K_s": GRID_K}, alpha=alpha, n_runs=grid_runs, seed=seed, progress=False)
    res = optimise_continuous(config, ("K_s",), alpha=alpha, expected_cost=ec)
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(Ks, J, label="exact E[J_tot] (casadi)")
    ax.plot(grid.axes["K_s"], grid.J_tot, ".", label=f"grid: mean of {grid_runs} runs (same seeds)")
    ax.axvline(res.optimum["K_s"], color="k", ls="--", label=f"ipopt K = {res.optimum['K_s']:.3f} s")
    ax.axvline(grid.optimum["K_s"], color="C1", ls=":", label=f"grid K = {grid.optimum['K_s']:.2f} s")
    ax.set_ylim(0.97 * min(J), 1.5 * min(J))  # the cost rises steeply for small K; show the optimum region
    ax.set_xlabel("steering gain K (s)")
    ax.set_ylabel("J_tot (m² + 0.1·rad²/s³)")
    ax.set_title(f"continuous driver, mechanism C, α = {alpha}")
    ax.legend(fontsize=8)
    return fig


def plot_lower_bound(config: SteeringConfig = None, alpha: float = 1.0, seed: int = 99):
    """Figure: lateral position and steering of the optimal-steering floor and of both drivers, first 15 s.

    Parameters
    ----------
    config : SteeringConfig, optional
        The base config (default ``SteeringConfig()``).
    alpha : float, optional
        Motion scaling α of the drivers (default 1).
    seed : int, optional
        Root seed (default 99).

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    base = config or SteeringConfig()
    cfg_c = base.replace(driver="continuous")
    K0 = optimise_continuous(cfg_c, ("K_s",), alpha=1.0).optimum["K_s"]
    sc = simulate(cfg_c, 1, seed=seed, alpha=alpha, K_s=K0, record=True)
    si = simulate(base.replace(driver="intermittent"), 1, seed=seed, alpha=alpha, record=True)
    ocp = optimal_steering(cfg_c, n_samples=int(sc.n_samples[0]))
    fig, axes = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    ts = sc.timeseries[0]
    axes[0].plot(ts["t_s"], ts["y_target_m"], "k:", label="desired path y*")
    axes[0].plot(ocp.t_s, ocp.y_m, label="optimal steering (perfect knowledge)")
    axes[0].plot(ts["t_s"], ts["y_m"], label=f"continuous driver, K = {K0:.2f} s")
    axes[0].plot(si.timeseries[0]["t_s"], si.timeseries[0]["y_m"], label="intermittent driver")
    axes[0].set_ylabel("lateral position y (m)")
    axes[0].legend(fontsize=7)
    axes[1].plot(ocp.t_s, np.degrees(ocp.steering_wheel_angle_rad), label="optimal")
    axes[1].plot(ts["t_s"], np.degrees(ts["steering_wheel_angle_rad"]), label="continuous")
    axes[1].plot(si.timeseries[0]["t_s"], np.degrees(si.timeseries[0]["steering_wheel_angle_rad"]),
                 label="intermittent")
    axes[1].set_ylabel("steering-wheel angle δ (deg)")
    axes[1].set_xlabel("time t (s)")
    axes[1].set_xlim(0, 15)
    axes[0].set_title(f"slalom, α = {alpha}")
    return fig


def run_study(out_dir="docs/figures", quick: bool = False, progress: bool = True, only=None,
              resume: bool = False, figures: bool = True) -> dict:
    """Run the optimisation study of ``docs/optimisation.md``, writing its JSON after each part.

    Parameters
    ----------
    out_dir : str or os.PathLike, optional
        Folder of ``optimisation_study.json`` and the figures (default ``docs/figures``).
    quick : bool, optional
        Fewer α values, spacings and runs.
    progress : bool, optional
        Show progress bars.
    only : sequence of str, optional
        Run only these parts (``expected_vs_mc``, ``continuous_exact``, ``continuous_exact_fine_grid``,
        ``continuous_default_config``, ``intermittent``, ``intermittent_mechanisms``,
        ``intermittent_seeds``, ``lower_bound``).
    resume : bool, optional
        Start from an existing JSON in ``out_dir`` and keep its parts.
    figures : bool, optional
        Write the figures (default True).

    Returns
    -------
    dict
        The study, as written to ``optimisation_study.json``.

    Examples
    --------
    >>> from vvsteer.ocp.study import run_study, markdown_tables
    >>> study = run_study("out/optimisation", quick=True, only=["expected_vs_mc"])  # doctest: +SKIP
    >>> print(markdown_tables(study))  # doctest: +SKIP
    """
    from pathlib import Path

    from ..io import atomic_savefig, atomic_write_json

    out = Path(out_dir)
    t0 = time.perf_counter()
    alphas = (0.4, 1.0) if quick else ALPHAS
    exact = SteeringConfig(**EXACT)
    default_c = SteeringConfig(driver="continuous")
    existing = out / "optimisation_study.json"
    study = json.loads(existing.read_text()) if resume and existing.is_file() else {}
    study |= {"alphas": list(alphas), "configs": {"exact": exact.to_dict(), "default_continuous": default_c.to_dict(),
                                                 "intermittent": SteeringConfig().to_dict()}}
    parts = {
        "expected_vs_mc": lambda: expected_vs_montecarlo(exact, alphas),
        "continuous_exact": lambda: continuous_comparison(exact, alphas, progress=progress),
        "continuous_exact_fine_grid": lambda: continuous_comparison(exact, alphas, progress=progress, fine=True),
        "continuous_default_config": lambda: continuous_comparison(default_c, alphas, progress=progress),
        "intermittent": lambda: intermittent_comparison(SteeringConfig(), (1.0,) if quick else (1.0, 0.6, 0.4, 0.0),
                                                        progress=progress),
        "intermittent_mechanisms": lambda: intermittent_mechanisms(SteeringConfig(), (0.4,) if quick else (1.0, 0.4),
                                                                   progress=progress),
        "intermittent_seeds": lambda: intermittent_seed_robustness(
            SteeringConfig(), {r["alpha"]: r["grid"]["optimum"] for r in study["intermittent"]}),
        "lower_bound": lambda: lower_bound_gaps(SteeringConfig(), spacings=(62.5,) if quick else (42.5, 52.5, 62.5),
                                                alphas=alphas, n_runs=20 if quick else 100),
    }
    path = out / "optimisation_study.json"
    for name, part in parts.items():
        if only and name not in only:
            continue
        tp = time.perf_counter()
        study[name] = part()
        study.setdefault("wall_s_parts", {})[name] = time.perf_counter() - tp
        study["wall_s"] = time.perf_counter() - t0
        atomic_write_json(path, study)  # after every part, so an interruption keeps the finished parts
    if figures:
        atomic_savefig(plot_continuous_C(exact, 0.4), out / "optimisation_continuous_C.png")
        atomic_savefig(plot_lower_bound(), out / "optimisation_lower_bound.png")
    return study


def main(argv=None) -> int:
    """Command line ``python -m vvsteer.ocp.study``; returns the exit status 0."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", default="docs/figures")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--only", default=None, help="comma-separated parts to run")
    ap.add_argument("--resume", action="store_true", help="keep the parts of an existing JSON")
    ap.add_argument("--no-figures", action="store_true")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    s = run_study(args.out, args.quick, only=args.only.split(",") if args.only else None, resume=args.resume,
                  figures=not args.no_figures)
    log.info("study written to %s/optimisation_study.json in %.0f s", args.out, s["wall_s"])
    return 0



def intermittent_mechanisms(config: SteeringConfig = None, alphas=(0.4,), mechanisms=("C", "D", "F", "E"),
                            eval_runs: int = 200, eval_seed: int = 4242, grid_seed: int = 0,
                            progress: bool = True) -> list:
    """``optimise_mechanism`` (surrogate) for the intermittent mechanisms against their grids.

    C: K, D: k, F: W_vis; E: (k, K) with reweighting, compared with a fixed-W grid at the surrogate's
    converged W; all judged on the same fresh runs.

    Parameters
    ----------
    config : SteeringConfig, optional
        An intermittent-driver config (default ``SteeringConfig()``).
    alphas : sequence of float, optional
        Motion scalings α (default 0.4).
    mechanisms : sequence of str, optional
        Mechanisms (default C, D, F, E).
    eval_runs : int, optional
        Fresh runs judging both optima (default 200).
    eval_seed : int, optional
        Root seed of the fresh runs (default 4242).
    grid_seed : int, optional
        Root seed of the grids' runs (default 0).
    progress : bool, optional
        Show progress bars.

    Returns
    -------
    list of dict
        Per α and mechanism: both optima, run counts, wall times and fresh-run costs.
    """
    from .mechanisms import MECHANISM_PARAMS, optimise_mechanism

    base = config or SteeringConfig()
    grids = {"k": GRID_k, "K_s": GRID_K, "W_vis": GRID_W}
    rows = []
    for a in alphas:
        c = base.replace(alpha=a)
        fresh = run_seeds(eval_seed, eval_runs)
        for m in mechanisms:
            params = MECHANISM_PARAMS["intermittent"][m]
            adapted, res = optimise_mechanism(c, m, a, return_result=True)
            fixed = {"W_vis": adapted["W_vis"]} if m == "E" else None
            grid = grid_search(c, {p: grids[p] for p in params}, n_runs=10, seed=grid_seed, progress=progress,
                               fixed=fixed)
            s_sur = simulate(c, seeds=fresh, **adapted)
            s_grid = simulate(c, seeds=fresh, **grid.optimum, **(fixed or {}))
            diff = s_sur.J_tot - s_grid.J_tot
            rows.append({"alpha": a, "mechanism": m, "surrogate_optimum": adapted,
                         "surrogate_runs": res.n_simulated_runs, "surrogate_wall_s": res.wall_s,
                         "grid_optimum": grid.optimum, "grid_runs": grid.n_simulated_runs,
                         "grid_wall_s": grid.wall_s, "fresh_J_surrogate": float(s_sur.J_tot.mean()),
                         "fresh_J_grid": float(s_grid.J_tot.mean()), "grid_J_in_sample": grid.J_opt,
                         "paired_difference": float(diff.mean()), "paired_se": _se(diff),
                         "relative": float(s_sur.J_tot.mean() / s_grid.J_tot.mean() - 1)})
    return rows


def markdown_tables(study: dict, sections: bool = False):
    """The comparison tables of ``docs/optimisation.md`` from a study result.

    Parameters
    ----------
    study : dict
        What :func:`run_study` returned (or its JSON).
    sections : bool, optional
        Return the tables by section instead of one string.

    Returns
    -------
    str or dict
        Markdown; with ``sections=True`` {section name: markdown} for the sections ``expected``,
        ``continuous``, ``intermittent``, ``intermittent_mech`` and ``bound``.
    """
    out = []
    marks = {}
    out.append("| α | E[J_path] | MC J_path (± SE) | z | E[J_steer] | MC J_steer (± SE) | z | E[J_tot] | MC J_tot (± SE) | z |")
    out.append("|---|---|---|---|---|---|---|---|---|---|")
    for r in study["expected_vs_mc"]:
        cells = [f"{r['alpha']:g}"]
        for k in ("J_path", "J_steer", "J_tot"):
            d = r[k]
            cells += [f"{d['expected']:.5f}", f"{d['mc_mean']:.5f} ± {d['mc_se']:.5f}", f"{d['z']:+.2f}"]
        out.append("| " + " | ".join(cells) + " |")
    marks["expected"] = len(out)
    for key, title in (("continuous_exact", "exact linear loop (small-angle config), reproduction grids"),
                       ("continuous_exact_fine_grid", "exact linear loop, finer grids (K 0.02 s, W_vis 0.01)"),
                       ("continuous_default_config", "default config (exact kinematics and arc; surrogate)")):
        if key not in study:
            continue
        out.append("")
        out.append(f"**Continuous driver, {title}.** Both optima judged on the exact/surrogate E[J_tot] "
                   "and on the same 1000 fresh simulator runs (paired difference ipopt − grid).")
        out.append("")
        out.append("| α | mech. | ipopt optimum | ipopt evals (f+∇f+∇²f) | ipopt wall s (solve) | grid optimum | grid runs | "
                   "ratio | E[J] ipopt | E[J] grid | grid J in-sample | MC paired Δ (± SE) |")
        out.append("|---|---|---|---|---|---|---|---|---|---|---|---|")
        for r in study[key]:
            ip, gr, ev = r["ipopt"], r["grid"], r["evaluation"]
            fmt = lambda d: ", ".join(f"{k}={v:.3f}" if k != "k" else f"k={v:.0f}" for k, v in d.items())
            e = ip["evaluations"]
            out.append(f"| {r['alpha']:g} | {r['mechanism']} | {fmt(ip['optimum'])} | "
                       f"{e['n_f']}+{e['n_grad_f']}+{e['n_hess']} = {ip['n_cost_evaluations']} | "
                       f"{ip['wall_s']:.2f} ({ip['solve_s']:.3f}) | {fmt(gr['optimum'])} | {gr['n_simulated_runs']} | "
                       f"{r['evaluation_ratio']:.0f}× | {ev['ipopt']['expected_J_tot']:.5f} | "
                       f"{ev['grid']['expected_J_tot']:.5f} | {gr['J_tot_in_sample']:.5f} | "
                       f"{r['paired_mc_difference']:+.5f} ± {r['paired_mc_se']:.5f} |")
    marks["continuous"] = len(out)
    if "intermittent" in study:
        out.append("")
        out.append("| α | surrogate optimum (k, K, W_vis) | runs | wall s | grid optimum | grid runs | grid wall s | "
                   "run ratio | fresh J surrogate | fresh J grid | grid J in-sample | vs grid (fresh) | vs grid (in-sample) |")
        out.append("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
        for r in study["intermittent"]:
            s, g = r["surrogate"], r["grid"]
            so = s["optimum"]
            go = g["optimum"]
            out.append(f"| {r['alpha']:g} | {so['k']:.0f}, {so['K_s']:.3f}, {so['W_vis']:.3f} | {s['n_simulated_runs']} | "
                       f"{s['wall_s']:.1f} | {go['k']:.0f}, {go['K_s']:.2f}, {go['W_vis']:.2f} | {g['n_simulated_runs']} | "
                       f"{g['wall_s']:.0f} | {r['run_ratio']:.0f}× | {s['fresh_J_tot']:.5f} ± {s['fresh_se']:.5f} | "
                       f"{g['fresh_J_tot']:.5f} ± {g['fresh_se']:.5f} | {g['J_tot_in_sample']:.5f} | "
                       f"{100 * r['relative_to_grid_fresh']:+.2f} % | {100 * r['relative_to_grid_in_sample']:+.2f} % |")
    if "intermittent_seeds" in study:
        out.append("")
        out.append("Repeated searches (search seeds 1–5, same 200 fresh evaluation runs):")
        out.append("")
        out.append("| α | relative to grid optimum (fresh runs), per seed | min | max | simulated runs |")
        out.append("|---|---|---|---|---|")
        by = {}
        for r in study["intermittent_seeds"]:
            by.setdefault(r["alpha"], []).append(r)
        for a, rs in by.items():
            rel = [100 * r["relative"] for r in rs]
            runs = [r["n_simulated_runs"] for r in rs]
            out.append(f"| {a:g} | {', '.join(f'{x:+.2f} %' for x in rel)} | {min(rel):+.2f} % | {max(rel):+.2f} % | "
                       f"{min(runs)}–{max(runs)} |")
    marks["intermittent"] = len(out)
    if "intermittent_mechanisms" in study:
        out.append("")
        out.append("| α | mech. | surrogate optimum | runs | grid optimum | grid runs | fresh J surrogate | fresh J grid | "
                   "paired Δ (± SE) | relative |")
        out.append("|---|---|---|---|---|---|---|---|---|---|")
        for r in study["intermittent_mechanisms"]:
            fmt = lambda d: ", ".join(f"{k}={v:.3f}" if k != "k" else f"k={v:.0f}" for k, v in d.items())
            out.append(f"| {r['alpha']:g} | {r['mechanism']} | {fmt(r['surrogate_optimum'])} | {r['surrogate_runs']} | "
                       f"{fmt(r['grid_optimum'])} | {r['grid_runs']} | {r['fresh_J_surrogate']:.5f} | "
                       f"{r['fresh_J_grid']:.5f} | {r['paired_difference']:+.5f} ± {r['paired_se']:.5f} | "
                       f"{100 * r['relative']:+.2f} % |")
    marks["intermittent_mech"] = len(out)
    if "lower_bound" in study:
        out.append("")
        out.append("| D (m) | floor J (J_path, J_steer) | α | continuous (K0) | gap | continuous adapted (K, W_vis) | gap | "
                   "intermittent (k=300, K=2.04) | gap |")
        out.append("|---|---|---|---|---|---|---|---|---|")
        for row in study["lower_bound"]:
            lb = row["lower_bound"]
            for e in row["per_alpha"]:
                c, ca_, i = e["continuous"], e["continuous_adapted_K_Wvis"], e["intermittent"]
                out.append(f"| {row['cone_spacing_m']:g} | {lb['J_tot']:.4f} ({lb['J_path']:.4f}, {lb['J_steer']:.3f}) | "
                           f"{e['alpha']:g} | {c['J_cont_rate']:.4f} | {c['ratio']:.2f}× | {ca_['J_cont_rate']:.4f} | "
                           f"{ca_['ratio']:.2f}× | {i['J_cont_rate']:.4f} | {i['ratio']:.2f}× |")
    marks["bound"] = len(out)
    if not sections:
        return "\n".join(out)
    res, start = {}, 0
    for name, end in marks.items():
        res[name] = "\n".join(out[start:end]).strip("\n")
        start = end
    return res


def intermittent_seed_robustness(config: SteeringConfig, grid_optima: dict, seeds=(1, 2, 3, 4, 5),
                                 eval_runs: int = 200, eval_seed: int = 4242) -> list:
    """Repeat the (k, K, W_vis) surrogate search with other search seeds; each optimum against the grid's.

    Parameters
    ----------
    config : SteeringConfig
        An intermittent-driver config.
    grid_optima : dict
        α -> the grid optimum {name: value}.
    seeds : sequence of int, optional
        Search seeds (default 1 to 5).
    eval_runs : int, optional
        Fresh runs judging each optimum (default 200).
    eval_seed : int, optional
        Root seed of the fresh runs (default 4242).

    Returns
    -------
    list of dict
        Per α and search seed: the optimum, its run count, fresh-run costs and the ratio to the grid's.
    """
    fresh = run_seeds(eval_seed, eval_runs)
    rows = []
    for a, gopt in grid_optima.items():
        c = config.replace(alpha=float(a))
        Jg = simulate(c, seeds=fresh, **gopt).J_tot.mean()
        for sd in seeds:
            r = surrogate_optimise(config, ("k", "K_s", "W_vis"), alpha=float(a), seed=sd)
            Js = simulate(c, seeds=fresh, **r.optimum).J_tot.mean()
            rows.append({"alpha": float(a), "search_seed": sd, "optimum": r.optimum, "n_simulated_runs": r.n_simulated_runs,
                         "fresh_J": float(Js), "grid_fresh_J": float(Jg), "relative": float(Js / Jg - 1)})
    return rows


if __name__ == "__main__":
    raise SystemExit(main())
