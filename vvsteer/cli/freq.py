"""``vvsteer freq``: frequency responses of the vehicle and of the driver loop against motion scaling α.

Writes DIR/bode_vehicle.png, DIR/loop_bode.png, DIR/nyquist.png, DIR/frf_intermittent.png,
DIR/margins.json (one entry per α: alpha, crossover_rad_s, phase_margin_deg, gain_margin_db, stable,
plus details, the config and the seed) and DIR/frequency.json (everything).
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from .common import check_out_dir, emit_json, output_set, progress_enabled, say

__all__ = ["register", "run"]


def _floats(text: str, name: str) -> tuple:
    try:
        vals = tuple(float(x) for x in text.split(",") if x.strip())
    except ValueError:
        raise ValueError(f"{name} must be a comma-separated list of numbers, got {text!r}") from None
    if not vals or not all(math.isfinite(v) and v >= 0 for v in vals):
        raise ValueError(f"{name} must list finite numbers >= 0, got {text!r}")
    return vals


def register(subparsers) -> None:
    p = subparsers.add_parser("freq", help="vehicle and driver-loop frequency responses, margins vs motion scaling",
                              description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", default="freq_results", help="output folder (default: freq_results)")
    p.add_argument("--json", action="store_true", help="print the margins list as JSON on stdout (no other text)")
    p.add_argument("--config", default=None, help="SteeringConfig JSON file (default: the paper's defaults)")
    p.add_argument("--W-vis", dest="W_vis", type=float, default=None,
                   help="visual weight W_vis for the α sweep (default: the config's, 0.5); c = W_vis + (1-W_vis)α")
    p.add_argument("--alphas", default="0,0.2,0.4,0.6,0.8,1", help="motion scalings α (default 0,0.2,...,1)")
    p.add_argument("--intermittent-alphas", default="0,0.2,0.4,0.6,0.8,1",
                   help="α values of the empirical intermittent-driver responses (default: all of --alphas' "
                        "defaults; '' for none)")
    p.add_argument("--vehicle", choices=("fitted_2state", "single_track"), default=None,
                   help="vehicle model of the loop (default: the config's)")
    p.add_argument("--n-runs", type=int, default=10, help="simulator runs per α for the divergence cross-check")
    p.add_argument("--n-runs-frf", type=int, default=8, help="simulator runs per empirical frequency response")
    p.add_argument("--seed", type=int, default=0, help="root seed (default 0)")
    p.add_argument("--no-progress", action="store_true", help="hide the progress bar (also off when stderr is not a terminal)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from vvsteer.comparisons.frequency import frequency_study
    from vvsteer.cli import load_config

    config = load_config(args.config)
    if args.vehicle:
        config = config.replace(vehicle_model=args.vehicle)
    if args.W_vis is not None and not (0.0 <= args.W_vis <= 1.0):
        raise ValueError(f"--W-vis must be in [0, 1], got {args.W_vis}")
    if args.n_runs < 1 or args.n_runs_frf < 1:
        raise ValueError(f"--n-runs and --n-runs-frf must be >= 1, got {args.n_runs}, {args.n_runs_frf}")
    alphas = _floats(args.alphas, "--alphas")
    inter = _floats(args.intermittent_alphas, "--intermittent-alphas") if args.intermittent_alphas.strip() else ()
    check_out_dir(args.out)
    study = frequency_study(config, alphas=alphas, W_vis=args.W_vis, n_runs=args.n_runs,
                            n_runs_frf=args.n_runs_frf, seed=args.seed, intermittent_alphas=inter,
                            progress=progress_enabled(args))
    with output_set(args.out, config=config) as files:
        paths = files.finals(study.save(files.path))
    rows = json.loads(Path(paths["margins"]).read_text())
    if args.json:
        emit_json(rows)
    else:
        say(f"W_vis = {study.sweep.config.W_vis:g}; continuous driver loop, exact delay "
              f"{study.sweep.loops()[0].delay_s:g} s; {study.elapsed_s:.1f} s")
        say("alpha  crossover rad/s  PM deg  GM dB  stable  sim.diverged (lin.) | intermittent (empirical): "
              "crossover rad/s  PM deg  driver gain 1/s, delay s")
        for r in rows:
            def f(x, fmt):
                return "   -" if x is None else format(x, fmt)
            e = r.get("intermittent_empirical") or {}
            say(f" {r['alpha']:4.2f}  {f(r['crossover_rad_s'], '15.3f')}  {f(r['phase_margin_deg'], '6.1f')}  "
                  f"{f(r['gain_margin_db'], '5.1f')}  {str(r['stable']):6s}  "
                  f"{f(r.get('sim_diverged_fraction_linearised'), '18.0%')} | "
                  f"{f(e.get('crossover_rad_s'), '15.3f')}  {f(e.get('phase_margin_deg'), '6.1f')}  "
                  f"{f(e.get('driver_gain_1_s'), '.2f')}, {f(e.get('driver_delay_s'), '.3f')}")
        for name, p in paths.items():
            say(f"wrote {p}", file=sys.stderr)
    return 0
