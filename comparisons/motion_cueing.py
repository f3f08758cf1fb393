"""Which yaw-washout settings give behaviour closest to full motion? (docs/motion_cueing.md)

    python comparisons/motion_cueing.py [--quick] [--out DIR] [--yaw-limit-deg 3] [--order 2]

The same command as ``vvsteer motion-cueing``, with the same options (``--help``).
"""
import sys

from vvsteer.cli import main

if __name__ == "__main__":
    raise SystemExit(main(["motion-cueing", *sys.argv[1:]], program=True))
