"""Kalman-filter perception and an optimal-control (LQG) driver versus the paper's cue integration.

    python comparisons/kalman_vs_cue.py [--quick] [--jobs N] [--out DIR]

Writes DIR/kalman_vs_cue.png, DIR/results.json (with config and seeds) and DIR/table.md, and prints
the table. See docs/kalman_vs_cue.md for what the numbers answer.
"""
import argparse
import sys

from vvsteer.comparisons.kalman_vs_cue import run_study


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="5 runs per cell, coarse K grid (<= 30 s)")
    ap.add_argument("--jobs", type=int, default=1, help="joblib workers (-1: all cores)")
    ap.add_argument("--out", default="out/kalman_vs_cue", help="output folder (default: out/kalman_vs_cue)")
    ap.add_argument("--seed", type=int, default=2018, help="root seed of the experiment")
    args = ap.parse_args(argv)
    try:
        result = run_study(quick=args.quick, jobs=args.jobs, seed=args.seed)
    except ValueError as exc:
        print(f"kalman_vs_cue: error: {exc}", file=sys.stderr)
        return 2
    paths = result.save(args.out)
    print(result.table())
    print(f"{result.elapsed_s:.1f} s; wrote " + ", ".join(str(p) for p in paths.values()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
