"""``vvsteer bench``: engine runs per second against the plain per-step Python loop and the numpy peers."""
from __future__ import annotations

import os
import platform
from pathlib import Path

from .common import check_out_file, emit_json, progress_enabled, say

__all__ = ["cpu_model", "register", "run"]


def cpu_model() -> str:
    """The CPU's name: /proc/cpuinfo's "model name", else what ``platform`` knows."""
    try:
        with open("/proc/cpuinfo", encoding="utf-8", errors="replace") as f:
            for line in f:
                if line.lower().startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown"


def register(sub):
    p = sub.add_parser("bench", help="benchmark the engine against a plain Python loop and vectorised numpy")
    p.add_argument("--runs", type=int, default=1000,
                   help="engine and numpy-peer runs per measurement (default 1000)")
    p.add_argument("--plain-runs", type=int, default=10, help="plain-loop runs per measurement (default 10)")
    p.add_argument("--json", action="store_true", help="print the results as JSON")
    p.add_argument("--out", type=Path, default=None, help="also write the JSON to this file")
    p.set_defaults(func=run)
    return p


def run(args) -> int:
    from ..bench import benchmark, format_benchmark
    from ..io import atomic_write_json

    if args.runs < 1 or args.plain_runs < 1:
        raise ValueError("--runs and --plain-runs must be >= 1")
    if args.out:
        check_out_file(args.out)
    load_before = os.getloadavg()[0]
    b = benchmark(args.runs, args.plain_runs, progress=progress_enabled(args))
    b["cpu_count"] = os.cpu_count()
    b["cpu_model"] = cpu_model()
    b["load_average_1min"] = [load_before, os.getloadavg()[0]]  # before and after
    if args.out:
        atomic_write_json(args.out, b)
    if args.json:
        emit_json(b)
    else:
        say(format_benchmark(b))
    return 0
