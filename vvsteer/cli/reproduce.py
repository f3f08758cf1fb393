"""``vvsteer reproduce``: run the paper's whole simulation study and say which of its claims hold.

Writes ``fig03_yaw_rate_estimation.png`` … ``fig10_continuous_model.png`` (plus two supplementary
figures), ``results.json``, ``claims.json`` and ``report.md`` into ``--out``. ``--stability`` repeats the
protocol over root seeds × grid offsets and writes ``stability.{json,md,png}``; ``--calibrate`` runs the
search over the model's readings and writes ``calibration.json`` and ``calibration.md``.
"""
from __future__ import annotations

import time

from .common import check_out_dir, emit_json, output_set, progress_enabled, say

__all__ = ["register", "run"]


def _floats(text: str, name: str) -> tuple:
    try:
        return tuple(float(x) for x in text.split(",") if x.strip())
    except ValueError:
        raise ValueError(f"{name} must be comma-separated numbers, got {text!r}") from None


def register(subparsers) -> None:
    p = subparsers.add_parser("reproduce", help="reproduce the paper's figures 3-10 and check claims C1-C16",
                              description=__doc__)
    p.add_argument("--quick", action="store_true",
                   help="reduced protocol (fewer runs, coarser grids; under a minute on 2 cores)")
    p.add_argument("--runs", type=int, default=None,
                   help="reported runs per condition (default: 50 full, 16 quick)")
    p.add_argument("--grid-runs", type=int, default=None,
                   help="runs per grid point of every search (default: 24 full, 6 quick)")
    p.add_argument("--jobs", type=int, default=1, help="parallel joblib workers (default 1; -1 = all cores)")
    p.add_argument("--out", default="reproduction", help="output folder (default ./reproduction)")
    p.add_argument("--optimiser", choices=("grid", "casadi"), default="grid",
                   help="grid: exhaustive grids over simulations (the paper's method); casadi: vvsteer.ocp — "
                        "ipopt on the exact expected cost for the continuous driver's K searches, the "
                        "trust-region surrogate for the intermittent mechanisms C, D, E, F (the alpha=1 "
                        "initial gains stay a grid)")
    p.add_argument("--seed", type=int, default=2018, help="root seed of the experiment (default 2018)")
    p.add_argument("--config", default=None,
                   help="JSON file of SteeringConfig options (fields, or a result file's \"config\"), replacing the "
                        "reproduction's default reading (vvsteer.comparisons.reproduce.default_config())")
    p.add_argument("--stability", action="store_true",
                   help="repeat the protocol over --seeds x --offsets and report per claim the fraction of "
                        "repetitions in which it holds")
    p.add_argument("--seeds", default="2018,1,7", help="root seeds of --stability (default 2018,1,7)")
    p.add_argument("--offsets", default="0,0.5",
                   help="grid offsets of --stability, in grid steps of k and K (default 0,0.5)")
    p.add_argument("--calibrate", action="store_true",
                   help="search the model's readings for the most claims held robustly (long: tens of minutes)")
    p.add_argument("--confirm", type=int, default=3,
                   help="--calibrate: readings confirmed by --stability on the protocol chosen by --quick/--runs/"
                        "--grid-runs (default 3)")
    p.add_argument("--no-progress", action="store_true", help="no progress bars (also off when stderr is not a terminal)")
    p.add_argument("--json", action="store_true",
                   help="print the claims' verdicts and counts (or the stability summary) as JSON on stdout")
    p.set_defaults(func=run)


def _settings(args):
    from vvsteer.comparisons.reproduce import ReproduceSettings

    make = ReproduceSettings.quick if args.quick else ReproduceSettings.full
    kw = dict(seed=args.seed, optimiser=args.optimiser)
    for opt, name, flag in ((args.runs, "n_runs", "--runs"), (args.grid_runs, "n_grid_runs", "--grid-runs")):
        if opt is not None:
            if opt < 2:
                raise ValueError(f"{flag} must be >= 2, got {opt}")
            kw[name] = opt
    return make(**kw)


def run(args) -> int:
    """Run ``reproduce`` with the parsed ``args`` (checks first, the set of files replaced as a whole)."""
    from vvsteer.comparisons.reproduce import default_config, reproduce

    if args.jobs == 0 or args.jobs < -1:
        raise ValueError(f"--jobs must be >= 1 or -1 (all cores), got {args.jobs}")
    check_out_dir(args.out)
    if args.optimiser == "casadi":
        try:
            from vvsteer.ocp.mechanisms import optimise_mechanism  # noqa: F401
            from vvsteer.ocp.optimise import optimise_continuous  # noqa: F401
        except ImportError as exc:
            raise ValueError("--optimiser casadi needs vvsteer.ocp.optimise.optimise_continuous, which is not "
                             f"available ({exc}); use --optimiser grid") from exc
    settings = _settings(args)
    if args.config:
        from . import load_config

        config = load_config(args.config)
    else:
        config = default_config()
    t = time.perf_counter()
    if args.calibrate:
        return _calibrate(args, settings)
    if args.stability:
        from vvsteer.comparisons.reproduce.calibration import stability

        seeds = tuple(int(s) for s in _floats(args.seeds, "--seeds"))
        offsets = _floats(args.offsets, "--offsets")
        st = stability(config, settings, seeds=seeds, offsets=offsets, n_jobs=args.jobs,
                       progress=progress_enabled(args))
        with output_set(args.out, config=config) as files:
            paths = files.finals(st.save(files.path))
        if args.json:
            emit_json({"settings": settings.name, "repetitions": len(st.repetitions), "robust_count": st.robust_count,
                       "fraction_holding": dict(st.fraction_holding), "files": paths})
            return 0
        say(f"vvsteer reproduce --stability ({settings.name}, {len(st.repetitions)} repetitions): "
            f"{st.robust_count}/16 claims hold in every repetition; {time.perf_counter() - t:.1f} s")
        for c, f in st.fraction_holding.items():
            say(f"  {c:>4} holds in {f:4.0%} of repetitions")
        say(f"results in {paths['json'].rsplit('/', 1)[0]}/ (stability.json, stability.md, stability.png)")
        return 0
    rep = reproduce(config, settings, n_jobs=args.jobs, progress=progress_enabled(args))
    with output_set(args.out, config=config) as files:
        paths = files.finals(rep.save(files.path))
    n = rep.counts()
    if args.json:
        emit_json({"settings": settings.name, "n_runs": settings.n_runs, "n_grid_runs": settings.n_grid_runs,
                   "counts": n, "claims": [{k: c[k] for k in ("id", "verdict", "statement") if k in c}
                                           for c in rep.claims],
                   "initial_optimum": {"k": rep.results["initial"]["k"], "K_s": rep.results["initial"]["K_s"]},
                   "wall_s": time.perf_counter() - t, "files": paths})
        return 0
    say(f"vvsteer reproduce ({settings.name}, {settings.n_runs} runs per condition, {settings.n_grid_runs} per grid "
        f"point): {n['holds']}/{len(rep.claims)} claims hold, {n['fails']} fail, {n['undecided']} undecided; "
        f"alpha=1 optimum k={rep.results['initial']['k']:g}, K={rep.results['initial']['K_s']:.2f} s; "
        f"{time.perf_counter() - t:.1f} s")
    for c in rep.claims:
        say(f"  {c['id']:>4} {c['verdict']:<9} {c['statement']}")
    say(f"results in {paths['report'].rsplit('/', 1)[0]}/ (report.md, claims.json, results.json, figures)")
    return 0


def _calibrate(args, settings) -> int:
    from pathlib import Path

    from vvsteer.comparisons.reproduce.calibration import calibration_report, calibration_search, screen_settings
    from vvsteer.io import atomic_write_text

    out = Path(args.out)
    screen = screen_settings(seed=args.seed)
    if args.confirm < 0:
        raise ValueError(f"--confirm must be >= 0, got {args.confirm}")
    seeds = tuple(int(s) for s in _floats(args.seeds, "--seeds"))
    res = calibration_search(settings=screen, confirm_settings=settings, n_confirm=args.confirm, confirm_seeds=seeds,
                             n_jobs=args.jobs, out_path=out / "calibration.json", progress=progress_enabled(args))
    atomic_write_text(out / "calibration.md", calibration_report(res))
    best = res["confirmed"][0] if res["confirmed"] else None
    if args.json:
        emit_json({"screened": len(res["candidates"]), "seconds": res["seconds"], "best": best,
                   "files": [str(out / "calibration.json"), str(out / "calibration.md")]})
        return 0
    say(f"vvsteer reproduce --calibrate: {len(res['candidates'])} readings screened in {res['seconds']:.0f} s; "
        + (f"best confirmed {best['robust_count']}/16 robust with {best['options']}" if best else "none confirmed"))
    say(f"results in {out}/ (calibration.json, calibration.md)")
    return 0
