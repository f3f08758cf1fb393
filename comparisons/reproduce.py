"""Reproduce the paper's simulation study (figures 3-10, claims C1-C16), its stability or the calibration search.

    python comparisons/reproduce.py --quick --out out/quick
    python comparisons/reproduce.py --stability --jobs 2 --out out/stability
    python comparisons/reproduce.py --calibrate --jobs 2 --out out/calibration

The same command as ``vvsteer reproduce``, with the same options (``--help``).
"""
import sys

from vvsteer.cli import main

if __name__ == "__main__":
    raise SystemExit(main(["reproduce", *sys.argv[1:]], program=True))
