"""``python -m vvsteer.cli <command>``: the same as ``vvsteer <command>``."""
from . import main

if __name__ == "__main__":
    raise SystemExit(main())
