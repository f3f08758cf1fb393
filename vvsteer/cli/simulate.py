"""``vvsteer simulate``: run the model and write results.json, timeseries.csv and simulation.png."""
from __future__ import annotations

from pathlib import Path

from ..model import SteeringConfig, simulate
from ..model.adaptation import MECHANISMS
from ..model.cueing import CUEING_KINDS, cueing_options_from_cli
from .common import check_memory, check_out_dir, emit_json, output_set, progress_enabled, say
from .motion import add_motion_arguments, motion_from_args
from .options import add_config_arguments, config_changes

__all__ = ["build_config", "register", "run"]


def register(sub):
    """Add the ``simulate`` sub-command: every option flag of ``SteeringConfig`` (``cli.options``) plus the
    cueing shortcuts, the mechanism, seed, runs, --config and --out."""
    p = sub.add_parser("simulate", help="simulate the driver-vehicle model on the slalom",
                       description="Simulate N runs; writes DIR/results.json, DIR/timeseries.csv "
                                   "(first run) and DIR/simulation.png. Every model option has a flag "
                                   "(docs/options.md); a flag not given keeps the --config file's value.")
    add_config_arguments(p)
    p.add_argument("--cueing", choices=list(CUEING_KINDS), default=None,
                   help="motion cueing of the yaw channel: linear scaling (default) or high-pass washout")
    p.add_argument("--washout-gain", type=float, default=None,
                   help="washout gain G (it is the motion gain α: do not combine with --alpha)")
    p.add_argument("--washout-break-hz", type=float, default=None, help="washout break frequency (Hz)")
    p.add_argument("--washout-order", type=int, default=None, help="washout order 1-3 (default 2)")
    add_motion_arguments(p)
    p.add_argument("--mechanism", default="none", choices=list(MECHANISMS),
                   help="behavioural adaptation mechanism (paper §2.1.5)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--runs", type=int, default=1)
    p.add_argument("--config", type=Path, default=None, help="JSON file of SteeringConfig options")
    p.add_argument("--out", type=Path, default=Path("out/simulate"),
                   help="output folder, replaced as a whole set with manifest.json (default out/simulate)")
    p.add_argument("--json", action="store_true", help="print results.json on stdout (no other text)")
    p.add_argument("--force", action="store_true",
                   help="run even when the memory estimate exceeds the available memory")
    p.set_defaults(func=run)
    return p


def build_config(args) -> SteeringConfig:
    """The ``SteeringConfig`` of the command line: the --config file, then the option flags and cueing.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed ``simulate`` arguments.

    Returns
    -------
    SteeringConfig
    """
    from . import load_config

    base = load_config(args.config)
    changes = config_changes(args)
    if args.cueing is not None:
        if args.washout_gain is not None and args.alpha is not None:
            raise ValueError("--washout-gain is the motion gain alpha: give --washout-gain or --alpha, not both")
        changes.update(cueing_options_from_cli(args.cueing, args.washout_gain, args.washout_break_hz,
                                               args.washout_order))
    elif any(v is not None for v in (args.washout_gain, args.washout_break_hz, args.washout_order)):
        raise ValueError("--washout-gain/--washout-break-hz/--washout-order need --cueing washout")
    return base.replace(**changes)


#: Runs per ``simulate`` call of the command (a progress bar counts them; Ctrl-C is seen between calls).
BATCH_RUNS = 4096


def _simulate_batches(config, args, motion):
    """``simulate(config, n_runs=args.runs, seed=args.seed, record=1)`` in batches of ``BATCH_RUNS`` runs,
    with a progress bar: run i has seed child i of ``args.seed`` in any batch, so the numbers are those
    of one call."""
    if args.runs <= BATCH_RUNS:
        return simulate(config, n_runs=args.runs, seed=args.seed, record=1, motion=motion)
    from tqdm.auto import tqdm

    from ..model.result import concat_results
    from ..model.simulator import run_seeds

    parts = []
    with tqdm(total=args.runs, desc="simulate", unit="run", leave=False, disable=not progress_enabled(args)) as bar:
        for start in range(0, args.runs, BATCH_RUNS):
            n = min(BATCH_RUNS, args.runs - start)
            parts.append(simulate(config, seeds=run_seeds(args.seed, n, offset=start), record=1 if start == 0 else 0,
                                  motion=motion))
            bar.update(n)
    return concat_results(parts)


def run(args) -> int:
    """Run ``simulate`` with the parsed ``args``: checks, simulation, the output set; returns the exit code."""
    import json

    if args.runs < 1:
        raise ValueError(f"--runs must be >= 1, got {args.runs}")
    out = check_out_dir(args.out)
    config = build_config(args)
    check_memory(config, args.runs, record=1, force=args.force)
    alpha = config.alpha
    motion = motion_from_args(args)  # recorded platform motion (cli.motion), or None
    if args.mechanism == "none":
        result = _simulate_batches(config, args, motion)
    else:
        from ..model.adaptation import run_mechanism

        mech = run_mechanism(config, args.mechanism, alpha=alpha, n_runs=args.runs, seed=args.seed, record=1)
        if mech.runs is None:
            raise ValueError(f"mechanism {args.mechanism} is not defined here: {mech.skipped}")
        result = mech.runs
        say(f"mechanism {args.mechanism}: k={mech.k:.0f}, K={mech.K_s:.3f} s, mean W_vis={mech.W_vis:.3f}")
    with output_set(out, config=config) as files:
        paths = files.finals(result.save(files.path))
    if args.json:
        emit_json(json.loads(Path(paths["results"]).read_text()))
        return 0
    s = result.summary()
    cue = f", cueing={config.cueing.to_dict()}" if config.cueing else ""
    say(f"{config.driver}, {config.manoeuvre}, alpha={alpha}{cue}, mechanism={args.mechanism}, {args.runs} run(s): "
        f"J_path={s['J_path']:.4f} m^2  J_steer={s['J_steer']:.4g}  J_tot={s['J_tot']:.4f}  "
        f"adjustments={s['n_adjustments']:.1f}  diverged={s['diverged']}")
    for p in paths.values():
        say(f"wrote {p}")
    return 0
