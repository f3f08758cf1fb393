"""``vvsteer motion-cueing``: which yaw-washout settings give behaviour closest to full motion within a
simulator's yaw envelope (docs/motion_cueing.md).

Writes ``results.json`` (config, options, seeds, every grid and confirmation), ``table.md``, a heat map
per manoeuvre, ``manoeuvres.png`` and (full run) ``envelope_front.png`` into ``--out``, and prints the
table. ``python comparisons/motion_cueing.py`` is the same command.
"""
from __future__ import annotations

from .common import check_out_dir, progress_enabled, save_study

__all__ = ["register", "run"]


def register(subparsers) -> None:
    """Add the ``motion-cueing`` sub-command to ``subparsers``."""
    p = subparsers.add_parser("motion-cueing", help="yaw-washout settings closest to full motion within a yaw envelope",
                              description=__doc__)
    p.add_argument("--quick", action="store_true", help="small grid, few runs (about a minute)")
    p.add_argument("--out", default="results/motion_cueing", help="output folder (default: results/motion_cueing)")
    p.add_argument("--yaw-limit-deg", type=float, default=3.0, help="platform yaw envelope ± (deg, default 3)")
    p.add_argument("--order", type=int, default=2, choices=(1, 2, 3), help="washout order (default 2)")
    p.add_argument("--n-runs", type=int, default=20, help="runs per grid point (default 20; 5 with --quick)")
    p.add_argument("--n-confirm", type=int, default=50, help="runs per confirmation (default 50; 10 with --quick)")
    p.add_argument("--seed", type=int, default=2018, help="root seed of the experiment (default 2018)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar (also off when stderr is not a terminal)")
    p.add_argument("--json", action="store_true", help="print results.json on stdout (no other text)")
    p.set_defaults(func=run)


def run(args) -> int:
    """Run the study with the parsed ``args``, save it and print its table; returns the exit code."""
    from vvsteer.comparisons.motion_cueing import run_study

    for value, flag in ((args.n_runs, "--n-runs"), (args.n_confirm, "--n-confirm")):
        if value < 2:
            raise ValueError(f"{flag} must be >= 2, got {value}")
    if not args.yaw_limit_deg > 0:
        raise ValueError(f"--yaw-limit-deg must be > 0, got {args.yaw_limit_deg}")
    check_out_dir(args.out)
    result = run_study(order=args.order, yaw_limit_deg=args.yaw_limit_deg, n_runs=args.n_runs,
                       n_confirm=args.n_confirm, seed=args.seed, quick=args.quick, progress=progress_enabled(args))
    return save_study(args, result, result.table_md())
