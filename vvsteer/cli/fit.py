"""``vvsteer fit LOG... [--model a,b] [--group-by participant]``: fit driver models to lab logs (docs/lab_logs.md).

One log and one model: ``DIR/fit.json`` and ``DIR/fit.png``. One log and several models: ``DIR/fit.json`` with
every fit and the comparison table, ``DIR/comparison.{json,md,png}`` and ``DIR/MODEL/fit.png``. Several logs
(files, folders, globs) or ``--group-by participant``: every log × model in parallel, ``DIR/participants.csv``
and ``.parquet``, ``DIR/pooled.json``, ``DIR/participants.png``, ``DIR/fits.json`` (every fit and every failure).
"""
from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

__all__ = ["register", "run"]


def register(subparsers) -> None:
    """Add the ``fit`` sub-command."""
    p = subparsers.add_parser("fit", help="fit driver-model parameters (K, T_P, c, k, ...) to lab logs",
                              description=__doc__)
    p.add_argument("log", nargs="+", metavar="LOG",
                   help="lab log(s): .csv, .parquet or .mat (v4-v7.3) files, folders of them, or glob patterns")
    p.add_argument("--model", default="continuous",
                   help="model(s), comma-separated: continuous, intermittent (default continuous); several are "
                        "compared (ΔAIC, ΔBIC, Akaike weights)")
    p.add_argument("--free", action="append", default=None,
                   help="free parameters, comma-separated: continuous K,T_P,c,delay,rate_gain (default K,T_P,c); "
                        "intermittent K,c,T_P (default K,c; k is always fitted). With several models: "
                        "MODEL=LIST, repeatable")
    p.add_argument("--ci", choices=("profile", "bootstrap", "wald", "none"), default="profile",
                   help="95%% intervals: profile likelihood (default), residual bootstrap, Wald (Hessian), none")
    p.add_argument("--n-boot", type=int, default=200, help="bootstrap resamples (--ci bootstrap; default 200)")
    p.add_argument("--seed", type=int, default=0, help="bootstrap seed (default 0)")
    p.add_argument("--columns", default=None,
                   help="column map TARGET=SOURCE[,...], units from the source suffix (e.g. "
                        "steering_wheel_angle_rad=SWA_deg) or TARGET=SOURCE:unit; or a column-map file "
                        "(.toml/.json, see docs/lab_logs.md)")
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
    p.add_argument("--timing", choices=("threshold", "evidence"), default="evidence",
                   help="intermittent: timing residual in evidence units, the noise-free evidence before each onset "
                        "plus half the last step minus 1/k, scaled by 1/sqrt(T_j) (evidence, default: where the "
                        "sensory noise enters), or k|S_j| - 1 (threshold: k biased low; docs/lab_logs.md)")
    p.add_argument("--group-by", choices=("participant",), default=None,
                   help="fit every log and tabulate per participant (also the default with several logs)")
    p.add_argument("--participant-regex", default=None,
                   help="regex on each log's path whose 'participant' (or first) group names the participant "
                        "(default: the file name without suffix)")
    p.add_argument("--jobs", type=int, default=1, help="parallel fits for several logs (default 1; -1 all cores)")
    p.add_argument("--out", default="fit_out", help="output folder (default fit_out)")
    p.add_argument("--json", action="store_true", help="print the result JSON to stdout")
    p.set_defaults(func=run)


def _config(args, model):
    from vvsteer.cli import load_config

    changes = {"driver": model}
    if args.alpha is not None:
        changes["alpha"] = args.alpha
    return load_config(args.config, **changes)


def _models(spec: str) -> tuple:
    from vvsteer.identification import FIT_MODELS

    models = tuple(m.strip() for m in spec.split(",") if m.strip())
    if not models:
        raise ValueError("--model: no model given; expected some of " + ", ".join(FIT_MODELS))
    for m in models:
        if m not in FIT_MODELS:
            raise ValueError(f"--model {m!r} is not known; expected some of {', '.join(FIT_MODELS)}")
    if len(set(models)) != len(models):
        raise ValueError(f"--model {spec!r} names a model twice")
    return models


def _free(args, models) -> dict:
    out = {}
    for item in args.free or ():
        if "=" in item.split(",")[0]:
            m, spec = item.split("=", 1)
            if m.strip() not in models:
                raise ValueError(f"--free {item!r}: model {m.strip()!r} is not among --model {','.join(models)}")
            out[m.strip()] = spec
        elif len(models) == 1:
            out[models[0]] = item
        else:
            raise ValueError(f"--free {item!r}: with several models write MODEL=LIST (e.g. continuous=K,T_P)")
    return out


def _fit_kw(args) -> dict:
    if args.n_boot < 10:
        raise ValueError(f"--n-boot must be at least 10, got {args.n_boot}")
    common = {"path": args.path, "ci": args.ci, "n_boot": args.n_boot, "seed": args.seed}
    tol = None if args.adjust_tol_deg_s is None else math.radians(args.adjust_tol_deg_s)
    if tol is not None and not tol > 0:
        raise ValueError(f"--adjust-tol-deg-s must be positive, got {args.adjust_tol_deg_s}")
    if args.adjust_window < 1:
        raise ValueError(f"--adjust-window must be at least 1, got {args.adjust_window}")
    return {"continuous": dict(common),
            "intermittent": dict(common, tol_rad_s=tol, window=args.adjust_window,
                                 min_amplitude_rad=1e-5 if tol is None else 1e-3,
                                 timing=getattr(args, "timing", "evidence"))}


def _say(text):
    try:
        from vvsteer.cli.common import say
    except ImportError:  # pragma: no cover - older layout
        print(text)
        return
    say(text)


def _print_fit(fit, label):
    _say(f"{label}: {fit.n_samples} samples, VAF {fit.vaf:.4f}, log-lik {fit.loglik:.2f} (k = {fit.n_params}, "
         f"n = {fit.likelihood.n_obs}), AIC {fit.aic:.1f}, BIC {fit.bic:.1f}")
    doc = fit.to_json_dict()
    for name, p in doc["parameters"].items():
        se = p["stderr"]
        tag = "free" if p.get("free") else ("derived" if p.get("derived") else "fixed")
        se_txt = f" ± {se:.4g}" if se is not None and not math.isnan(se) else ""
        ci = p.get("ci")
        ci_txt = f"  95% [{ci[0]:.4g}, {ci[1]:.4g}]" if ci and ci[0] is not None and ci[1] is not None else ""
        _say(f"  {name:18s} {p['value']:.6g}{se_txt}{ci_txt}  ({tag})")
    for note in fit.notes:
        _say(f"  note: {note}")


def _problems(fit) -> list:
    try:
        from vvsteer.cli.common import fit_problems
    except ImportError:  # pragma: no cover
        return [f"{n} at a bound" for n in fit.at_bound]
    return fit_problems(fit)


def _quality_exit(problems):
    if not problems:
        return 0
    try:
        from vvsteer.cli.common import QualityError
    except ImportError:  # pragma: no cover
        return 3
    raise QualityError("; ".join(problems))


def run(args: argparse.Namespace) -> int:
    """Run ``vvsteer fit`` writing into a whole output set (``--out`` replaced as a whole, manifest.json)."""
    from vvsteer.cli.common import in_output_set

    return in_output_set(args, _run)


def _run(args: argparse.Namespace) -> int:
    """Run ``vvsteer fit``; returns the exit code (quality problems raise the exit-3 error after writing)."""
    from vvsteer.identification import fit as fit_model
    from vvsteer.identification.batch import expand_logs
    from vvsteer.identification.logs import read_log
    from vvsteer.io import atomic_write_json

    models = _models(args.model)
    free = _free(args, models)
    fit_kw = _fit_kw(args)
    paths = expand_logs(args.log)
    out = Path(args.out)
    read_kw = {"columns": args.columns, "resample": args.resample, "rate_hz": args.rate_hz, "min_samples": 50}
    if len(paths) > 1 or args.group_by:
        return _run_many(args, paths, models, free, fit_kw, read_kw, out)

    log = read_log(paths[0], **read_kw)
    log_doc = {"source": str(paths[0]), "columns": log.sources, "n_rows": log.n_samples,
               "dt_s": log.dt_s, "resampled": log.resampled, "warnings": list(log.warnings)}
    fits = {}
    for m in models:
        fits[m] = fit_model(log, model=m, free=free.get(m), config=_config(args, m), **fit_kw[m])
    problems = [f"{m}: {p}" for m, f in fits.items() for p in _problems(f)]
    if len(models) == 1:
        fit = fits[models[0]]
        doc = fit.to_json_dict()
        doc["log"] = log_doc
        atomic_write_json(out / "fit.json", doc)
        fit.plot(out / "fit.png")
        if args.json:
            print(json.dumps(doc, indent=2, allow_nan=False))
        else:
            _print_fit(fit, f"{models[0]} fit of {paths[0]}")
            _say(f"wrote {out / 'fit.json'} and {out / 'fit.png'}")
        return _quality_exit(problems)

    from vvsteer.identification.batch import (
        compare_fits,
        comparison_markdown,
        plot_comparison,
    )
    from vvsteer.io import atomic_write_bytes

    table = compare_fits(fits)
    docs = []
    for m, f in fits.items():
        d = f.to_json_dict()
        docs.append(d)
        f.plot(out / m / "fit.png")
    doc = {"log": log_doc, "models": docs, "comparison": table}
    doc = _ready(doc)
    atomic_write_json(out / "fit.json", doc)
    atomic_write_json(out / "comparison.json", doc["comparison"])
    atomic_write_bytes(out / "comparison.md", comparison_markdown(table).encode("utf-8"))
    plot_comparison(table, fits, out / "comparison.png")
    if args.json:
        print(json.dumps(doc, indent=2, allow_nan=False))
    else:
        for m, f in fits.items():
            _print_fit(f, f"{m} fit of {paths[0]}")
        _say(comparison_markdown(table))
        _say(f"wrote {out / 'fit.json'}, {out / 'comparison.md'}, {out / 'comparison.png'}")
    return _quality_exit(problems)


def _ready(doc):
    """JSON-ready: numpy types converted, non-finite numbers as null."""
    try:
        from vvsteer.io import json_ready
    except ImportError:  # pragma: no cover
        return json.loads(json.dumps(doc, default=float))
    return json_ready(doc)


def _fmt(x, spec=".4g"):
    return "n/a" if x is None else format(x, spec)


def _run_many(args, paths, models, free, fit_kw, read_kw, out) -> int:
    from vvsteer.identification.batch import (
        fit_logs,
        participant_table,
        plot_participants,
        pooled_estimates,
    )
    from vvsteer.io import atomic_write_bytes, atomic_write_json

    try:
        from vvsteer.cli.common import progress_enabled

        progress = progress_enabled(args)
    except ImportError:  # pragma: no cover
        progress = False
    base = _config(args, models[0])
    batch = fit_logs(paths, models, free=free, config=base, read_kw=read_kw, fit_kw=fit_kw, n_jobs=args.jobs,
                     progress=progress, participant_regex=args.participant_regex)
    failed = batch.failed
    doc = {"n_logs": len(paths), "models": list(models), "n_fits": len(batch.results),
           "n_failed": len(failed), "failed": failed,
           "participants": {p: batch.participants[p] for p in batch.participants}}
    if batch.succeeded:
        import io

        table = participant_table(batch)
        pooled = pooled_estimates(table)
        out.mkdir(parents=True, exist_ok=True)
        atomic_write_bytes(out / "participants.csv", table.to_csv(index=False, float_format="%.10g").encode())
        buf = io.BytesIO()
        table.to_parquet(buf, index=False)
        atomic_write_bytes(out / "participants.parquet", buf.getvalue())
        plot_participants(table, pooled, out / "participants.png")
        doc["pooled"] = pooled
        doc["table"] = json.loads(table.to_json(orient="records"))
    else:
        doc["pooled"] = {}
        doc["table"] = []
    doc = _ready(doc)
    atomic_write_json(out / "pooled.json", {k: doc[k] for k in ("models", "n_logs", "n_failed", "pooled")})
    atomic_write_json(out / "fits.json", _ready({**doc, "fits": batch.results}))
    if args.json:
        print(json.dumps(doc, indent=2, allow_nan=False))
    else:
        _say(f"{len(batch.succeeded)} of {len(batch.results)} fits succeeded ({len(paths)} logs × {len(models)} "
             f"model(s)); {len(failed)} failed")
        for f in failed:
            _say(f"  FAILED {f['path']} ({f['model']}): {f['error']}")
        for m, params in doc["pooled"].items():
            for n, st in params.items():
                _say(f"  {m:12s} {n:16s} pooled {_fmt(st['pooled'])} ± {_fmt(st['pooled_se'], '.2g')}, mean "
                     f"{_fmt(st['mean'])}, sd between participants {_fmt(st['sd'], '.3g')} (n = {st['n']})")
        _say(f"wrote {out / 'participants.csv'}, .parquet, {out / 'participants.png'}, {out / 'pooled.json'}")
    problems = [f"{len(failed)} of {len(batch.results)} fits failed"] if failed else []
    bound = [f"{r['path']} ({r['model']}): {', '.join(r['at_bound'])} at a bound" for r in batch.succeeded
             if r["at_bound"]]
    problems += bound
    if failed and not batch.succeeded:
        raise ValueError(f"every fit failed; first: {failed[0]['path']}: {failed[0]['error']}")
    return _quality_exit(problems)
