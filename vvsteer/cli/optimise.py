"""``vvsteer optimise``: casadi/ipopt optimum of driver parameters at one motion scaling α, next to the
reproduction's grid search.

Continuous driver: ipopt on the exact expected cost (no simulated runs). Intermittent driver: the
trust-region response-surface surrogate on common-random-number simulations. Both optima (and the
grid's) are then judged on the same ``--eval-runs`` fresh simulator runs.
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from .common import QualityError, check_input_file, check_out_file, emit_json, progress_enabled, say

__all__ = ["NAMES", "optimise_command", "parse_params", "register", "run"]

#: CLI parameter names → config/per-run names.
NAMES = {"K": "K_s", "K_s": "K_s", "W_vis": "W_vis", "k": "k", "T_P": "T_P_s", "T_P_s": "T_P_s"}


def register(subparsers) -> None:
    p = subparsers.add_parser("optimise", help="gradient-based (casadi/ipopt) optimum of K, W_vis, k at one α",
                              description=__doc__)
    p.add_argument("--model", choices=("continuous", "intermittent"), required=True, help="driver model")
    p.add_argument("--params", required=True,
                   help="comma-separated parameters to optimise: K, W_vis, k (intermittent), T_P (continuous)")
    p.add_argument("--alpha", type=float, required=True, help="motion scaling α (>= 0)")
    p.add_argument("--config", default=None, help="JSON file of SteeringConfig options (driver is set by --model)")
    p.add_argument("--small-angle", action="store_true",
                   help="kinematics=small_angle, omega_star_mode=arc_small_angle (continuous: exact expected cost)")
    p.add_argument("--no-grid", action="store_true", help="skip the reference grid search")
    p.add_argument("--eval-runs", type=int, default=200, help="fresh simulator runs to judge each optimum (200)")
    p.add_argument("--seed", type=int, default=0, help="root seed: grid uses it, search seed+1, evaluation seed+2")
    p.add_argument("--runs-per-point", type=int, default=20, help="intermittent surrogate: CRN runs per design point")
    p.add_argument("--out", default=None, help="result JSON path (default results/optimise/<model>_<params>_a<α>.json)")
    p.add_argument("--json", action="store_true", help="print the result as JSON (no other text)")
    p.add_argument("-v", "--verbose", dest="verbose", action="count", default=argparse.SUPPRESS,
                   help="more log output, and show ipopt's output")
    p.set_defaults(func=run)


def parse_params(text: str, model: str) -> tuple:
    names = []
    for raw in text.split(","):
        raw = raw.strip()
        if not raw:
            continue
        if raw not in NAMES:
            raise ValueError(f"--params: unknown parameter {raw!r}; expected some of K, W_vis, k, T_P")
        names.append(NAMES[raw])
    if not names:
        raise ValueError("--params: give at least one parameter, e.g. K,W_vis")
    if len(set(names)) != len(names):
        raise ValueError(f"--params: {text!r} repeats a parameter")
    if model == "continuous" and "k" in names:
        raise ValueError("--params: k (accumulator gain) exists only for --model intermittent")
    if model == "intermittent" and "T_P_s" in names:
        raise ValueError("--params: T_P is optimised only for --model continuous")
    return tuple(names)


def optimise_command(model: str, params: tuple, alpha: float, config=None, grid: bool = True,
                     eval_runs: int = 200, seed: int = 0, runs_per_point: int = 20, verbose: bool = False,
                     progress: bool = True) -> dict:
    """Run the optimisation, the grid and the fresh-run evaluation; returns the JSON-ready result."""
    from vvsteer.model import SteeringConfig, run_seeds, simulate
    from vvsteer.ocp import grid_search, optimise_continuous, surrogate_optimise
    from vvsteer.ocp.optimise import default_grid
    from vvsteer.model.simulator import seed_record

    if not np.isfinite(alpha) or alpha < 0:
        raise ValueError(f"--alpha must be a finite number >= 0, got {alpha}")
    if eval_runs < 2:
        raise ValueError(f"--eval-runs must be >= 2, got {eval_runs}")
    config = (config or SteeringConfig()).replace(driver=model, alpha=float(alpha))
    t0 = time.perf_counter()
    if model == "continuous":
        res = optimise_continuous(config, params, alpha=alpha, verbose=verbose)
    else:
        res = surrogate_optimise(config, params, alpha=alpha, seed=seed + 1, n_runs_per_point=runs_per_point,
                                 verbose=verbose)
    wall = time.perf_counter() - t0
    fresh = run_seeds(seed + 2, eval_runs)
    sim = simulate(config, seeds=fresh, **res.optimum)
    out = {"model": model, "params": list(params), "alpha": float(alpha), "optimum": res.optimum,
           "J_tot": float(np.mean(sim.J_tot)), "J_tot_se": float(np.std(sim.J_tot, ddof=1) / np.sqrt(eval_runs)),
           "J_tot_model": res.J_tot, "n_cost_evaluations": int(res.n_cost_evaluations),
           "n_simulated_runs": int(res.n_simulated_runs), "wall_s": wall, "iterations": res.n_iterations,
           "status": res.status, "method": res.method, "n_eval_runs": eval_runs,
           "eval_seeds": {"root": seed + 2, "first": seed_record(fresh[0])}, "search_seed": seed + 1,
           "grid_J_tot": None, "grid_J_tot_in_sample": None, "grid_optimum": None, "grid_n_simulated_runs": None,
           "grid_wall_s": None, "grid_seed": seed, "config": config.to_dict()}
    if grid:
        g = grid_search(config, {p: default_grid(p) for p in params}, n_runs=10, seed=seed, progress=progress)
        gs = simulate(config, seeds=fresh, **g.optimum)
        out.update(grid_J_tot=float(np.mean(gs.J_tot)), grid_J_tot_in_sample=g.J_opt, grid_optimum=g.optimum,
                   grid_n_simulated_runs=g.n_simulated_runs, grid_wall_s=g.wall_s,
                   grid_axes={k: list(v) for k, v in g.axes.items()},
                   paired_difference=float(np.mean(sim.J_tot - gs.J_tot)),
                   paired_se=float(np.std(sim.J_tot - gs.J_tot, ddof=1) / np.sqrt(eval_runs)))
    return out


def _at_bounds(out: dict) -> list:
    """The optimum's parameters that sit at a bound of their search box (``ocp.optimise.BOUNDS``): the box
    was too small, so the value is not an optimum. W_vis in [0, 1] is left out: its bounds are the
    parameter's own range, where an optimum may lie."""
    from vvsteer.ocp.optimise import BOUNDS

    found = []
    for name, value in (out.get("optimum") or {}).items():
        if name == "W_vis":
            continue
        lo, hi = BOUNDS.get(name, (-np.inf, np.inf))
        if np.isfinite(lo) and np.isfinite(hi) and min(value - lo, hi - value) <= 1e-6 * max(1.0, abs(hi)):
            found.append(f"{name} = {value:.4g} at its bound [{lo:g}, {hi:g}]")
    return found


def run(args) -> int:
    """Run ``optimise`` with the parsed ``args``; exit code 3 when the optimiser did not converge or the
    optimum is at a bound of its box (the result file is written first, so it can be inspected)."""
    from vvsteer.io import atomic_write_json
    from vvsteer.model import SteeringConfig

    params = parse_params(args.params, args.model)
    from vvsteer.cli import load_config

    if not np.isfinite(args.alpha) or args.alpha < 0:
        raise ValueError(f"--alpha must be a finite number >= 0, got {args.alpha}")
    if args.eval_runs < 2:
        raise ValueError(f"--eval-runs must be >= 2, got {args.eval_runs}")
    if args.runs_per_point < 2:
        raise ValueError(f"--runs-per-point must be >= 2, got {args.runs_per_point}")
    dest = Path(args.out) if args.out else Path("results/optimise") / (
        f"{args.model}_{'_'.join(params)}_a{args.alpha:g}.json")
    check_out_file(dest)
    if args.config:
        check_input_file(args.config, "--config")
    config = load_config(args.config) if args.config else None
    if args.small_angle:
        config = (config or SteeringConfig()).replace(kinematics="small_angle", omega_star_mode="arc_small_angle")
    out = optimise_command(args.model, params, args.alpha, config, grid=not args.no_grid,
                           eval_runs=args.eval_runs, seed=args.seed, runs_per_point=args.runs_per_point,
                           verbose=getattr(args, "verbose", 0) >= 1, progress=progress_enabled(args))
    atomic_write_json(dest, out)
    bounds = _at_bounds(out)
    from vvsteer.ocp.optimise import CONVERGED

    if out["status"] not in CONVERGED + ("radius_below_min",):
        bounds.insert(0, f"the optimiser did not converge (status {out['status']})")
    if args.json:
        emit_json(out)
    else:
        opt = ", ".join(f"{k} = {v:.4g}" for k, v in out["optimum"].items())
        say(f"{args.model} driver, α = {args.alpha:g}: optimum {opt}")
        say(f"  J_tot (mean of {out['n_eval_runs']} fresh runs) = {out['J_tot']:.5g} ± {out['J_tot_se']:.2g}; "
            f"model value {out['J_tot_model']:.5g}")
        say(f"  {out['iterations']} iterations, {out['n_cost_evaluations']} cost evaluations, "
            f"{out['n_simulated_runs']} simulated runs, {out['wall_s']:.2f} s ({out['method']})")
        if out["grid_J_tot"] is not None:
            gopt = ", ".join(f"{k} = {v:.4g}" for k, v in out["grid_optimum"].items())
            say(f"  grid: optimum {gopt}; J_tot on the same fresh runs {out['grid_J_tot']:.5g} "
                f"(in-sample {out['grid_J_tot_in_sample']:.5g}); {out['grid_n_simulated_runs']} simulated runs, "
                f"{out['grid_wall_s']:.1f} s")
        say(f"  written to {dest}")
    if bounds:
        raise QualityError(f"not an optimum: {'; '.join(bounds)}; result written to {dest}")
    return 0
