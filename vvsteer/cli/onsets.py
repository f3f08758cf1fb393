"""``vvsteer onsets FILE``: fit a family of accumulator models to first-steering times and compare them.

Reads a ``magnitudedata.csv``-style file (heading [deg], FirstSteeringTime [s], pNum, EarlyResponses), excludes the
early responses, fits each model of :mod:`vvsteer.identification.onset_models` by maximum likelihood (pooled), picks
the lowest BIC, fits that model per participant, and writes ``onsets.json``, ``comparison.json``/``.md``/``.png`` and
``onset_models_best3.png`` into ``--out``. The perceptual inputs ``TrackSim*.csv`` are read from the file's folder.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import time
from pathlib import Path

import numpy as np

__all__ = ["DEFAULT_MODELS", "comparison_markdown", "per_participant_markdown", "register", "run", "run_onsets"]

#: Models fitted by default (``discrete_constant`` and ``discrete_corrected`` on request: see docs/real_data.md).
DEFAULT_MODELS = ("wald", "discrete_egocentric", "ddm_egocentric", "leaky", "gated", "collapsing", "t0_spread",
                  "collapsing_t0_spread")


def register(subparsers) -> None:
    p = subparsers.add_parser("onsets", help="fit accumulator models to steering-onset times",
                              description=__doc__)
    p.add_argument("file", help="onset CSV (heading, FirstSteeringTime, pNum, EarlyResponses)")
    p.add_argument("--models", default=",".join(DEFAULT_MODELS),
                   help=f"comma-separated models (default {','.join(DEFAULT_MODELS)})")
    p.add_argument("--ci", choices=("auto", "wald", "profile", "bootstrap", "none"), default="auto",
                   help="95%% interval method of the pooled fits: auto (default) is each model's method whose coverage "
                        "was measured nominal (profile for leaky, collapsing and discrete_corrected, Wald otherwise); "
                        "bootstrap resamples trials within heading")
    p.add_argument("--n-boot", type=int, default=200, help="bootstrap resamples B (--ci bootstrap; default 200)")
    p.add_argument("--seed", type=int, default=0, help="root seed of the bootstrap (default 0)")
    p.add_argument("--per-participant", choices=("best", "none", "all"), default="best",
                   help="per-participant fits of the best model (default), none, or every model")
    p.add_argument("--participant-ci", choices=("wald", "profile"), default="wald",
                   help="95%% intervals of the per-participant fits: wald (default; at about 350 trials they cover "
                        "80-92 %% for collapsing_t0_spread) or profile (92-98 %%, 25-41 s per participant instead of 2 s)")
    p.add_argument("--jobs", type=int, default=2, help="parallel fits (default 2)")
    p.add_argument("--out", default=None, help="folder for onsets.json, the comparison table and figures")
    p.add_argument("--json", action="store_true", help="print the result JSON")
    p.set_defaults(func=run)


def _fit_one(path, name, data_dir, ci, group_pid=None, start=None, maxiter=300, n_boot=200, seed=0, boot_jobs=1,
             progress=False):
    from vvsteer.identification import onset_models as M
    from vvsteer.identification.onsets import OnsetData, load_onsets

    d = load_onsets(path)
    if group_pid is not None:
        m = d.participant == group_pid
        d = OnsetData(heading_rad=d.heading_rad[m], onset_s=d.onset_s[m], participant=d.participant[m],
                      n_excluded_early=d.n_excluded_early, source=d.source)
    headings = sorted(set(np.round(np.degrees(d.heading_rad), 6).tolist()))
    model = M.build_models([name], data_dir, headings)[name]
    group = "pooled" if group_pid is None else f"participant {int(group_pid)}"
    fit = M.fit_model(model, d, ci=M.default_ci(name) if ci == "auto" else ci, start=start, group=group,
                      maxiter=maxiter, n_boot=n_boot, seed=seed, n_jobs=boot_jobs, progress=progress)
    out = fit.to_dict()
    out["description"] = model.description
    out["engine"] = model.engine
    if group_pid is not None:
        out["observed"] = M.observed_summary(d)
        out["meets_goal"] = M.meets_goal(fit.predicted, out["observed"])
    return out


def run_onsets(path, models=DEFAULT_MODELS, ci="auto", per_participant="best", jobs=2, out=None, n_boot=200,
               seed=0, progress=False, participant_ci="wald") -> dict:
    """Fit the models (pooled, then per participant) and write the tables and figures.

    Parameters
    ----------
    path : str or pathlib.Path
        The onset CSV.
    models : sequence of str, optional
        Model names (:data:`vvsteer.identification.onset_models.MODEL_NAMES`).
    ci : {"auto", "wald", "profile", "bootstrap", "none"}, optional
        Interval method of the pooled fits (the per-participant fits use ``participant_ci``); ``"auto"`` (default) is
        :func:`vvsteer.identification.onset_models.default_ci` of each model.
    per_participant : {"best", "none", "all"}, optional
        Which models to fit per participant.
    jobs : int, optional
        Parallel fits (joblib).
    out : str or pathlib.Path, optional
        Output folder.
    n_boot, seed : int, optional
        Resamples B and root seed of ``ci="bootstrap"`` (default 200, 0); with one model the B refits run on
        ``jobs`` workers, otherwise the models do.
    progress : bool, optional
        Progress bars of the pooled and per-participant fits.
    participant_ci : {"wald", "profile"}, optional
        Interval method of the per-participant fits (default ``"wald"``; docs/real_data.md §2c: at a participant's
        ~350 trials the Wald intervals of ``collapsing_t0_spread`` cover 80–92 %, the profile intervals 92–98 %, at
        25–41 s per participant instead of about 2 s).

    Returns
    -------
    dict
        ``models``, ``observed``, ``best``, ``comparison``, ``per_participant``, ``goal``, ``config``.
    """
    from vvsteer.identification import onset_models as M
    from vvsteer.identification.onsets import load_onsets
    from vvsteer.model.sweep import run_tasks

    if participant_ci not in ("wald", "profile"):
        raise ValueError(f"participant_ci must be 'wald' or 'profile', got {participant_ci!r}")
    path = Path(path)
    data = load_onsets(path)
    M.build_models(models, path.parent)  # validates names and inputs before any work
    t_start = time.perf_counter()
    boot_jobs = jobs if len(models) == 1 else 1
    common = {"path": str(path), "data_dir": str(path.parent)}
    fits = run_tasks(_fit_one, [dict(common, name=n, ci=ci, n_boot=n_boot, seed=seed, boot_jobs=boot_jobs,
                                     progress=progress and len(models) == 1)
                                for n in models], n_jobs=jobs, progress=progress, desc="pooled fits")
    observed = M.observed_summary(data)
    for f in fits:
        f["meets_goal"] = M.meets_goal(f["predicted"], observed)
    best = min(fits, key=lambda f: f["bic"])["name"]
    table = _comparison(fits)
    pids = [int(p) for p in np.unique(data.participant)]
    chosen = {"best": [best], "none": [], "all": list(models)}[per_participant]
    per = {}
    tasks = []
    for name in chosen:
        start = {p: v["value"] for p, v in next(f for f in fits if f["name"] == name)["parameters"].items()}
        for pid in pids:
            st = dict(start)
            tmin = float(data.onset_s[data.participant == pid].min())
            st["t0_s"] = min(st["t0_s"], tmin - 0.03)
            tasks.append((name, pid, st))
    if tasks:
        rows = run_tasks(_fit_one, [dict(common, name=n, ci=participant_ci, group_pid=pid, start=st, maxiter=200)
                                    for n, pid, st in tasks], n_jobs=jobs, progress=progress,
                         desc="per-participant fits")
        for (n, pid, _), r in zip(tasks, rows):
            per.setdefault(n, []).append(r)
    result = {
        "source": str(path), "n_trials": int(data.onset_s.size), "n_excluded_early": data.n_excluded_early,
        "exclusion": list(data.notes) + [f"likelihood conditioned on T > {M.truncation_s(data):.4f} s "
                                         "(the excluded early responses are the onsets <= 0.150 s)"],
        "observed": observed, "models": fits, "best": best, "comparison": table,
        "goal": {"median_tol_s": 0.030, "tail_tol_s": 0.060,
                 "pooled_best_meets": next(f for f in fits if f["name"] == best)["meets_goal"],
                 "per_participant": {n: {"n_meet": int(sum(r["meets_goal"] for r in rows_)),
                                         "n_participants": len(rows_)} for n, rows_ in per.items()}},
        "per_participant": per,
        "config": {"models": list(models), "ci": ci, "per_participant": per_participant,
                   "participant_ci": participant_ci, "jobs": jobs,
                   "frame_s": M.FRAME_S, "solver_window_s": M.T_DUR_S, "seed": None,
                   "note": "deterministic (no random numbers); Nelder–Mead from fixed starts",
                   "wall_time_s": None, "cpu_count": os.cpu_count()},
    }
    if ci == "bootstrap":
        result["config"].update(seed=seed, n_boot=n_boot,
                                note="Nelder–Mead from fixed starts; bootstrap resamples from SeedSequence(seed)")
    result["config"]["wall_time_s"] = time.perf_counter() - t_start
    if out is not None:
        _write(result, data, Path(out), path.parent)
    return result


def _comparison(fits):
    amin = min(f["aic"] for f in fits)
    bmin = min(f["bic"] for f in fits)
    w = np.array([math.exp(-0.5 * (f["aic"] - amin)) for f in fits])
    w = w / w.sum()
    rows = [{"name": f["name"], "n_params": f["n_params"], "loglik": f["loglik"], "aic": f["aic"], "bic": f["bic"],
             "delta_aic": f["aic"] - amin, "delta_bic": f["bic"] - bmin, "akaike_weight": float(wi),
             "meets_goal": f["meets_goal"]} for f, wi in zip(fits, w)]
    return sorted(rows, key=lambda r: r["bic"])


def comparison_markdown(table, observed, fits) -> str:
    """The comparison table and predicted quantiles as Markdown."""
    lines = ["| model | k | log L | ΔAIC | ΔBIC | Akaike weight | meets goal |", "|---|---|---|---|---|---|---|"]
    for r in table:
        lines.append(f"| {r['name']} | {r['n_params']} | {r['loglik']:.1f} | {r['delta_aic']:.1f} | "
                     f"{r['delta_bic']:.1f} | {r['akaike_weight']:.3g} | {'yes' if r['meets_goal'] else 'no'} |")
    hs = list(observed)
    lines += ["", "| model | " + " | ".join(f"{h}°: 10 / 50 / 90 % (s)" for h in hs) + " |",
              "|---|" + "---|" * len(hs)]
    lines.append("| observed | " + " | ".join(f"{observed[h]['q10']:.3f} / {observed[h]['q50']:.3f} / "
                                             f"{observed[h]['q90']:.3f}" for h in hs) + " |")
    by = {f["name"]: f for f in fits}
    for r in table:
        p = by[r["name"]]["predicted"]
        lines.append(f"| {r['name']} | " + " | ".join(f"{p[h]['q10']:.3f} / {p[h]['q50']:.3f} / {p[h]['q90']:.3f}"
                                                       for h in hs) + " |")
    return "\n".join(lines) + "\n"


def per_participant_markdown(per: dict) -> str:
    """Per-participant fits (one table per model): parameters ± s.e., predicted and observed quantiles, goal."""
    lines = []
    for name, rows in per.items():
        if not rows:
            continue
        params = list(rows[0]["parameters"])
        hs = list(rows[0]["observed"])
        lines += [f"**{name}**, per participant ({sum(r['meets_goal'] for r in rows)} of {len(rows)} meet the goal)",
                  "", "| participant | trials | " + " | ".join(params) + " | "
                  + " | ".join(f"{h}°: obs. / pred. 10-50-90 % (s)" for h in hs) + " | goal |",
                  "|---|---|" + "---|" * (len(params) + len(hs) + 1)]
        for r in rows:
            cells = []
            for p in params:
                v = r["parameters"][p]
                se = "" if v["stderr"] is None else f" ± {v['stderr']:.3g}"
                cells.append(f"{v['value']:.4g}{se}{' (bound)' if v['at_bound'] else ''}")
            q = []
            for h in hs:
                o, pr = r["observed"][h], r["predicted"][h]
                q.append(f"{o['q10']:.3f}-{o['q50']:.3f}-{o['q90']:.3f} / "
                         f"{pr['q10']:.3f}-{pr['q50']:.3f}-{pr['q90']:.3f}")
            lines.append(f"| {r['group'].split()[-1]} | {r['n_trials']} | " + " | ".join(cells) + " | "
                         + " | ".join(q) + f" | {'yes' if r['meets_goal'] else 'no'} |")
        lines.append("")
    return "\n".join(lines)


def _write(result, data, out: Path, data_dir: Path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from vvsteer.identification import onset_models as M
    from vvsteer.identification.onsets import plot_cdf_comparison
    from vvsteer.io import atomic_savefig, atomic_write_json

    out.mkdir(parents=True, exist_ok=True)
    atomic_write_json(out / "onsets.json", result)
    atomic_write_json(out / "comparison.json", result["comparison"])
    (out / "comparison.md").write_text(comparison_markdown(result["comparison"], result["observed"],
                                                           result["models"]))
    (out / "per_participant.md").write_text(per_participant_markdown(result["per_participant"]))
    table = result["comparison"]
    fig, axes = plt.subplots(1, 2, figsize=(10, 0.45 * len(table) + 1.5))
    names = [r["name"] for r in table][::-1]
    axes[0].barh(names, [r["delta_bic"] for r in table][::-1], color="C0")
    axes[0].set_xlabel("ΔBIC (to the best)")
    axes[1].barh(names, [r["akaike_weight"] for r in table][::-1], color="C1")
    axes[1].set_xlabel("Akaike weight")
    axes[1].set_yticklabels([])
    fig.suptitle("Onset models: comparison on the pooled data")
    fig.tight_layout()
    atomic_savefig(fig, out / "onset_comparison.png", dpi=110)
    plt.close(fig)
    headings = [float(h) for h in result["observed"]]
    models = M.build_models([r["name"] for r in table[:3]], data_dir, headings)
    by = {f["name"]: f for f in result["models"]}
    curves = {}
    for r in table[:3]:
        vals = {p: v["value"] for p, v in by[r["name"]]["parameters"].items()}
        curves[f"{r['name']} (ΔBIC {r['delta_bic']:.0f})"] = (
            lambda m_, v_: lambda h, t: m_.onset_cdf(v_, float(h))(t))(models[r["name"]], vals)
    plot_cdf_comparison(data, curves, out / "onset_models_best3.png",
                        "Best three onset models (lowest BIC), pooled fits, against the observed onsets")


def run(args: argparse.Namespace) -> int:
    """Run ``vvsteer onsets``: the input checked first, ``--out`` written as a whole output set."""
    from .common import check_input_file, in_output_set

    check_input_file(args.file, "FILE")
    return in_output_set(args, _run) if args.out is not None else _run(args)


def _run(args: argparse.Namespace) -> int:
    from .common import progress_enabled, say

    models = tuple(m.strip() for m in args.models.split(",") if m.strip())
    if not models:
        raise ValueError("--models is empty")
    if args.jobs < 1:
        raise ValueError(f"--jobs must be at least 1, got {args.jobs}")
    if args.n_boot < 2:
        raise ValueError(f"--n-boot must be at least 2, got {args.n_boot}")
    res = run_onsets(args.file, models, args.ci, args.per_participant, args.jobs, args.out, args.n_boot, args.seed,
                     progress=progress_enabled(args), participant_ci=args.participant_ci)
    if args.json:
        print(json.dumps(res, indent=1))
    else:
        say(comparison_markdown(res["comparison"], res["observed"], res["models"]))
        say(f"best (lowest BIC): {res['best']}; meets the goal pooled: {res['goal']['pooled_best_meets']}")
        for n, g in res["goal"]["per_participant"].items():
            say(f"{n}: {g['n_meet']} of {g['n_participants']} participants meet the goal")
    return 0
