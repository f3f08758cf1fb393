"""``vvsteer srr FILE``: steering-wheel reversal rate (Markkula & Engström 2006; SAE J2944) of logged sequences."""
from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from vvsteer.identification.logs import UNITS, read_mat_vectors, unit_of
from vvsteer.identification.metrics import reversal_rate

from .common import check_input_file, emit_json, say

__all__ = ["register", "run"]

_STEER_HINTS = ("steer", "swa", "sw_angle", "wheel")


def register(subparsers) -> None:
    p = subparsers.add_parser("srr", help="steering-wheel reversal rate of .mat or CSV steering sequences",
                              description=__doc__)
    p.add_argument("file", help=".mat (every steering vector, or --variable) or .csv log")
    p.add_argument("--gap-deg", type=float, default=3.0, help="reversal gap, degrees (default 3; 0.1 for small)")
    p.add_argument("--cutoff-hz", type=float, default=0.6,
                   help="Butterworth low-pass cut-off, Hz (default 0.6; 2 with the 0.1 deg gap); 0 = no filter")
    p.add_argument("--variable", default=None, help="analyse only this variable/column")
    p.add_argument("--rate-hz", type=float, default=None,
                   help="sample rate, Hz (default: SampleRate_Hz in a .mat, or the t_s column of a CSV)")
    p.add_argument("--unit", choices=("deg", "rad"), default=None,
                   help="angle unit for names without a _deg/_rad suffix")
    p.add_argument("--json", action="store_true", help="print JSON: [{name, reversal_rate_per_min, n_reversals}]")
    p.set_defaults(func=run)


def _angle_factor(name: str, unit: str | None) -> float:
    u = unit or unit_of(name)
    if u not in ("deg", "rad"):
        raise ValueError(f"variable {name!r}: cannot tell whether it is in degrees or radians (no _deg/_rad "
                         "suffix); pass --unit deg or --unit rad")
    return UNITS[u][1]


def _sequences(path: Path, variable: str | None, rate_hz: float | None):
    """Yield (name, raw values, rate_hz)."""
    suffix = path.suffix.lower()
    if suffix == ".mat":
        data = read_mat_vectors(path)
        rate = rate_hz
        if rate is None:
            for key in ("SampleRate_Hz", "sample_rate_hz", "rate_hz", "fs_hz"):
                if key in data and data[key].ndim == 0:
                    rate = float(data[key])
                    break
        names = [variable] if variable else [k for k, v in data.items() if v.ndim == 1 and v.size > 1]
    elif suffix in (".csv", ".txt", ".parquet", ".pq"):
        import pandas as pd

        frame = pd.read_csv(path) if suffix in (".csv", ".txt") else pd.read_parquet(path)
        data = {str(c): frame[c].to_numpy() for c in frame.columns}
        rate = rate_hz
        if rate is None:
            tcol = "t_s" if "t_s" in data else None
            if tcol is None:
                raise ValueError(f"{str(path)!r} has no t_s column; pass --rate-hz")
            t = np.asarray(data[tcol], dtype=float)
            dt = np.diff(t)
            if t.size < 2 or not np.all(np.isfinite(dt)) or np.any(dt <= 0):
                bad = int(np.flatnonzero(~(dt > 0))[0]) + 1 if t.size >= 2 else 0
                raise ValueError(f"column 't_s', row {bad}: time must increase strictly")
            med = float(np.median(dt))
            spread = float(np.max(np.abs(dt - med)) / med)
            if spread > 0.01:
                raise ValueError(f"column 't_s': sampling is irregular (intervals deviate up to {spread:.1%} "
                                 "from the median); the reversal rate needs uniform samples: resample first")
            rate = 1.0 / med
        if variable:
            names = [variable]
        elif "steering_wheel_angle_rad" in data:
            names = ["steering_wheel_angle_rad"]
        else:
            names = [k for k in data if any(h in k.lower() for h in _STEER_HINTS)]
    else:
        raise ValueError(f"{str(path)!r}: expected a .mat, .csv or .parquet file")
    if not names:
        raise ValueError(f"no steering variable found in {str(path)!r}; name one with --variable "
                         f"(available: {sorted(data)})")
    if rate is None:
        raise ValueError(f"{str(path)!r} has no SampleRate_Hz; pass --rate-hz")
    for name in names:
        if name not in data:
            raise ValueError(f"--variable {name!r} not found in {str(path)!r}; available: {sorted(data)}")
        yield name, data[name], rate


def run(args: argparse.Namespace) -> int:
    path = check_input_file(Path(args.file), "FILE")
    if args.rate_hz is not None and not (math.isfinite(args.rate_hz) and args.rate_hz > 0):
        raise ValueError(f"--rate-hz must be a positive number of samples per second, got {args.rate_hz}")
    if not (math.isfinite(args.cutoff_hz) and args.cutoff_hz >= 0):
        raise ValueError(f"--cutoff-hz must be >= 0 (0: no filter), got {args.cutoff_hz}")
    if not (math.isfinite(args.gap_deg) and args.gap_deg > 0):
        raise ValueError(f"--gap-deg must be positive, got {args.gap_deg}")
    cutoff = None if args.cutoff_hz == 0 else args.cutoff_hz
    results = []
    for name, values, rate in _sequences(path, args.variable, args.rate_hz):
        arr = np.asarray(values)
        if arr.dtype.kind not in "biuf":
            raise ValueError(f"variable {name!r} is not numeric")
        angle_rad = arr.astype(float).reshape(-1) * _angle_factor(name, args.unit)
        try:
            r = reversal_rate(angle_rad, rate, math.radians(args.gap_deg), cutoff)
        except ValueError as exc:
            raise ValueError(f"variable {name!r}: {exc}") from None
        results.append({"name": name, "reversal_rate_per_min": r.reversal_rate_per_min,
                        "n_reversals": r.n_reversals, "n_upward": r.n_upward, "n_downward": r.n_downward,
                        "duration_s": r.duration_min * 60.0, "rate_hz": rate, "gap_deg": args.gap_deg,
                        "cutoff_hz": cutoff})
    if args.json:
        emit_json(results)
    else:
        say(f"gap {args.gap_deg:g} deg, low-pass {'none' if cutoff is None else f'{cutoff:g} Hz'}")
        for r in results:
            say(f"{r['name']}: {r['reversal_rate_per_min']:.2f} reversals/min ({r['n_reversals']} in "
                  f"{r['duration_s']:.2f} s; up {r['n_upward']}, down {r['n_downward']})")
    return 0
