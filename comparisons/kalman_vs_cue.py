"""Kalman-filter perception and an optimal-control (LQG) driver versus the paper's cue integration.

    python comparisons/kalman_vs_cue.py [--quick] [--runs N] [--jobs N] [--seed S] [--out DIR]

Writes DIR/kalman_vs_cue.png, DIR/results.json (with config and seeds) and DIR/table.md, and prints
the table. See docs/kalman_vs_cue.md for what the numbers answer. The same command as
``vvsteer kalman-vs-cue``, with the same options (``--help``).
"""
import sys

from vvsteer.cli import main

if __name__ == "__main__":
    raise SystemExit(main(["kalman-vs-cue", *sys.argv[1:]], program=True))
