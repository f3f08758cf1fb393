"""``vvsteer simulate``: run the model and write results.json, timeseries.csv and simulation.png."""
from __future__ import annotations

from pathlib import Path

from ..model import DEG, SteeringConfig, simulate


def register(sub):
    p = sub.add_parser("simulate", help="simulate the driver-vehicle model on the slalom",
                       description="Simulate N runs; writes DIR/results.json, DIR/timeseries.csv "
                                   "(first run) and DIR/simulation.png.")
    p.add_argument("--model", choices=["intermittent", "continuous"], default="intermittent")
    p.add_argument("--alpha", type=float, default=None, help="motion scaling α (default 1)")
    p.add_argument("--w-vis", type=float, default=None, help="visual cue weight W_vis (default 0.5)")
    p.add_argument("--k", dest="k_acc", type=float, default=None, help="accumulator gain k (default 300)")
    p.add_argument("--K", dest="K_s", type=float, default=None, help="steering gain K in s (default 2.04)")
    p.add_argument("--sigma-ves-deg-s", type=float, default=None, help="vestibular noise σ_ves (°/s)")
    p.add_argument("--cone-spacing-m", type=float, default=None, help="slalom cone spacing D (m)")
    p.add_argument("--manoeuvre", choices=["slalom", "lane_change", "double_lane_change", "curve"],
                   default=None, help="desired path (default slalom; see docs/motion_cueing.md)")
    p.add_argument("--cueing", choices=["scaling", "washout"], default=None,
                   help="motion cueing of the yaw channel: linear scaling (default) or high-pass washout")
    p.add_argument("--washout-gain", type=float, default=None,
                   help="washout gain G (it is the motion gain α: do not combine with --alpha)")
    p.add_argument("--washout-break-hz", type=float, default=None, help="washout break frequency (Hz)")
    p.add_argument("--washout-order", type=int, default=None, help="washout order 1-3 (default 2)")
    p.add_argument("--mechanism", default="none", choices=["none", "A", "B", "C", "D", "E", "F"],
                   help="behavioural adaptation mechanism (paper §2.1.5)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--runs", type=int, default=1)
    p.add_argument("--config", type=Path, default=None, help="JSON file of SteeringConfig options")
    p.add_argument("--out", type=Path, default=Path("out/simulate"))
    p.set_defaults(func=run)
    return p


def build_config(args) -> SteeringConfig:
    from . import load_config

    base = load_config(args.config)
    changes = {"driver": args.model}
    if args.alpha is not None:
        changes["alpha"] = args.alpha
    if args.manoeuvre is not None:
        changes["manoeuvre"] = args.manoeuvre
    if args.cueing is not None:
        from ..model.cueing import cueing_options_from_cli

        if args.washout_gain is not None and args.alpha is not None:
            raise ValueError("--washout-gain is the motion gain alpha: give --washout-gain or --alpha, not both")
        changes.update(cueing_options_from_cli(args.cueing, args.washout_gain, args.washout_break_hz,
                                               args.washout_order))
    elif any(v is not None for v in (args.washout_gain, args.washout_break_hz, args.washout_order)):
        raise ValueError("--washout-gain/--washout-break-hz/--washout-order need --cueing washout")
    if args.w_vis is not None:
        changes["W_vis"] = args.w_vis
    if args.k_acc is not None:
        changes["k"] = args.k_acc
    if args.K_s is not None:
        changes["K_s"] = args.K_s
    if args.sigma_ves_deg_s is not None:
        changes["sigma_ves_rad_s"] = args.sigma_ves_deg_s * DEG
    if args.cone_spacing_m is not None:
        changes["cone_spacing_m"] = args.cone_spacing_m
    return base.replace(**changes)


def run(args) -> int:
    if args.runs < 1:
        raise ValueError(f"--runs must be >= 1, got {args.runs}")
    config = build_config(args)
    alpha = config.alpha
    if args.mechanism == "none":
        result = simulate(config, n_runs=args.runs, seed=args.seed, record=1)
    else:
        from ..model.adaptation import run_mechanism

        mech = run_mechanism(config, args.mechanism, alpha=alpha, n_runs=args.runs, seed=args.seed, record=1)
        if mech.runs is None:
            raise ValueError(f"mechanism {args.mechanism} is not defined here: {mech.skipped}")
        result = mech.runs
        print(f"mechanism {args.mechanism}: k={mech.k:.0f}, K={mech.K_s:.3f} s, mean W_vis={mech.W_vis:.3f}")
    paths = result.save(args.out)
    s = result.summary()
    cue = f", cueing={config.cueing}" if config.cueing else ""
    print(f"{config.driver}, {config.manoeuvre}, alpha={alpha}{cue}, mechanism={args.mechanism}, {args.runs} run(s): "
          f"J_path={s['J_path']:.4f} m^2  J_steer={s['J_steer']:.4g}  J_tot={s['J_tot']:.4f}  "
          f"adjustments={s['n_adjustments']:.1f}  diverged={s['diverged']}")
    for p in paths.values():
        print(f"wrote {p}")
    return 0
