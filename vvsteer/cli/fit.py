"""``vvsteer fit LOG``: fit the continuous or intermittent driver model to a lab log (docs/lab_logs.md)."""
from __future__ import annotations

import argparse
import json
import math
from pathlib import Path


def register(subparsers) -> None:
    p = subparsers.add_parser("fit", help="fit driver-model parameters (K, T_P, c, k, ...) to a lab log",
                              description=__doc__)
    p.add_argument("log", help="lab log: .csv, .parquet or .mat (canonical columns, or map them with --columns)")
    p.add_argument("--model", choices=("continuous", "intermittent"), default="continuous")
    p.add_argument("--free", default=None,
                   help="free parameters, comma-separated: continuous K,T_P,c,delay,rate_gain (default K,T_P,c); "
                        "intermittent K,c,T_P (default K,c; k is always fitted)")
    p.add_argument("--columns", default=None,
                   help="column map TARGET=SOURCE[,...], units from the source suffix (e.g. "
                        "steering_wheel_angle_rad=SWA_deg) or TARGET=SOURCE:unit")
    p.add_argument("--alpha", type=float, default=None,
                   help="motion scaling α of the drive, when the log has no alpha column (default 1)")
    p.add_argument("--config", default=None, help="JSON file with SteeringConfig fields (fixed parameter values)")
    p.add_argument("--path", choices=("auto", "log", "slalom"), default="auto",
                   help="desired path: the log's y_target_m, the config's slalom, or auto (log if present)")
    p.add_argument("--resample", action="store_true", help="interpolate irregular samples onto a uniform grid")
    p.add_argument("--rate-hz", type=float, default=None, help="build t_s from the row index if the log has none")
    p.add_argument("--adjust-tol-deg-s", type=float, default=None,
                   help="intermittent: rate residual that starts a new adjustment, deg/s (default: exact-data "
                        "setting; for measured steering about 5x the rate noise std)")
    p.add_argument("--adjust-window", type=int, default=4,
                   help="intermittent: samples used to place each adjustment (default 4; about 10 for noisy data)")
    p.add_argument("--out", default="fit_out", help="output folder for fit.json and fit.png (default fit_out)")
    p.add_argument("--json", action="store_true", help="print fit.json to stdout")
    p.set_defaults(func=run)


def _config(args):
    from vvsteer.cli import load_config

    changes = {"driver": args.model}
    if args.alpha is not None:
        changes["alpha"] = args.alpha
    return load_config(args.config, **changes)


def run(args: argparse.Namespace) -> int:
    from vvsteer.identification.logs import read_log
    from vvsteer.io import atomic_write_json

    config = _config(args)
    log = read_log(args.log, args.columns, resample=args.resample, rate_hz=args.rate_hz, min_samples=50)
    if args.model == "continuous":
        from vvsteer.identification.continuous import fit_continuous

        fit = fit_continuous(log, args.free or ("K", "T_P", "c"), config=config, path=args.path)
    else:
        from vvsteer.identification.intermittent import fit_intermittent

        tol = None if args.adjust_tol_deg_s is None else math.radians(args.adjust_tol_deg_s)
        if tol is not None and not tol > 0:
            raise ValueError(f"--adjust-tol-deg-s must be positive, got {args.adjust_tol_deg_s}")
        if args.adjust_window < 1:
            raise ValueError(f"--adjust-window must be at least 1, got {args.adjust_window}")
        fit = fit_intermittent(log, args.free or ("K", "c"), config=config, path=args.path, tol_rad_s=tol,
                               window=args.adjust_window, min_amplitude_rad=1e-5 if tol is None else 1e-3)
    out = Path(args.out)
    doc = fit.to_json_dict()
    doc["log"] = {"source": str(args.log), "columns": log.sources, "n_rows": log.n_samples,
                  "dt_s": log.dt_s, "resampled": log.resampled, "warnings": list(log.warnings)}
    atomic_write_json(out / "fit.json", doc)
    fit.plot(out / "fit.png")
    if args.json:
        print(json.dumps(doc, indent=2, allow_nan=False))
    else:
        print(f"{args.model} fit of {args.log}: {fit.n_samples} samples, VAF {fit.vaf:.4f}")
        for name, p in doc["parameters"].items():
            se = p["stderr"]
            tag = "free" if p.get("free") else ("derived" if p.get("derived") else "fixed")
            se_txt = f" ± {se:.4g}" if se is not None and not math.isnan(se) else ""
            print(f"  {name:18s} {p['value']:.6g}{se_txt}  ({tag})")
        for note in fit.notes:
            print(f"  note: {note}")
        print(f"wrote {out / 'fit.json'} and {out / 'fit.png'}")
    return 0
