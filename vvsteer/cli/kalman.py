"""``vvsteer kalman-vs-cue``: Kalman-filter perception and an optimal-control (LQG) driver against the
paper's static cue integration, over the motion scaling α (docs/kalman_vs_cue.md).

Writes ``kalman_vs_cue.png``, ``results.json`` (every run's costs, the configs and the seeds) and
``table.md`` into ``--out``, and prints the table. ``python comparisons/kalman_vs_cue.py`` is the same
command.
"""
from __future__ import annotations

from .common import check_out_dir, progress_enabled, save_study

__all__ = ["register", "run"]


def register(subparsers) -> None:
    """Add the ``kalman-vs-cue`` sub-command to ``subparsers``."""
    p = subparsers.add_parser("kalman-vs-cue", help="Kalman filter and LQG driver against the paper's cue integration",
                              description=__doc__)
    p.add_argument("--quick", action="store_true", help="5 runs per cell, coarse K grid (<= 30 s)")
    p.add_argument("--runs", type=int, default=None, help="runs per cell (default: 10, 5 with --quick)")
    p.add_argument("--jobs", type=int, default=1, help="joblib workers (default 1; -1 = all cores)")
    p.add_argument("--out", default="out/kalman_vs_cue", help="output folder (default: out/kalman_vs_cue)")
    p.add_argument("--seed", type=int, default=2018, help="root seed of the experiment (default 2018)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar (also off when stderr is not a terminal)")
    p.add_argument("--json", action="store_true", help="print results.json on stdout (no other text)")
    p.set_defaults(func=run)


def run(args) -> int:
    """Run the study with the parsed ``args``, save it and print its table; returns the exit code."""
    from vvsteer.comparisons.kalman_vs_cue import run_study

    if args.jobs == 0 or args.jobs < -1:
        raise ValueError(f"--jobs must be >= 1 or -1 (all cores), got {args.jobs}")
    if args.runs is not None and args.runs < 2:
        raise ValueError(f"--runs must be >= 2 (paired tests need two runs), got {args.runs}")
    check_out_dir(args.out)
    result = run_study(quick=args.quick, jobs=args.jobs, seed=args.seed, n_runs=args.runs,
                       progress=progress_enabled(args))
    return save_study(args, result, result.table(), prefix=f"{result.elapsed_s:.1f} s; ")
