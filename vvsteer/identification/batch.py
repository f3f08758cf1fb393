"""Several models on one log, and many logs at once: model comparison and per-participant tables.

- :func:`compare_fits`: ΔAIC, ΔBIC and Akaike weights of fits of different models to the same log. The models'
  own observation models use different data (the continuous fit the steering rate at every sample, the
  intermittent one the adjustment amplitudes and timing), so their own log-likelihoods cannot be compared.
  The comparison puts every model on one common ground: the forward-difference steering rate δ̇_i at the
  samples all models predict, with iid Gaussian residuals (σ fitted). The intermittent model predicts the rate
  as its primitives Σ_j g_j Ġ(t − t_j) with the model's amplitudes at the decomposed onsets: it is given the
  observed onset times, which are not counted as parameters, so the comparison favours it (stated in the
  table's ``basis``).
- :func:`fit_logs`: every log × model through :func:`vvsteer.model.sweep.run_tasks` (joblib, progress bar);
  a log that fails is kept in the result with its error, never dropped.
- :func:`participant_table`, :func:`pooled_estimates`: one row per participant (CSV and parquet) and the
  pooled estimate of every parameter with its between-participant spread (standard deviation, and the
  DerSimonian–Laird τ beyond the fits' own standard errors).
"""
from __future__ import annotations

import glob
import math
import os
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

__all__ = ["LOG_SUFFIXES", "BatchResult", "compare_fits", "comparison_markdown", "expand_logs", "fit_logs",
           "participant_of", "participant_table", "plot_comparison", "plot_participants", "pooled_estimates"]

#: File endings taken from a folder.
LOG_SUFFIXES = (".csv", ".parquet", ".pq", ".mat")


# ------------------------------------------------------------------------------------------- comparison

def compare_fits(fits: dict) -> dict:
    """Comparison table of fits of several models to one log: common-ground log-likelihood, ΔAIC, ΔBIC, weights.

    Parameters
    ----------
    fits : dict
        Model name -> :class:`~vvsteer.identification.continuous.FitResult` (each with ``rate_prediction``).

    Returns
    -------
    dict
        ``basis`` (the common observation model in words), ``n_common`` (samples), ``rows`` (one per model:
        ``model``, ``n_params``, ``loglik``, ``aic``, ``bic``, ``delta_aic``, ``delta_bic``, ``akaike_weight``,
        ``bic_weight``, and the model's own ``own_loglik``, ``own_aic``, ``own_bic``, ``own_n_obs``), ``best_aic``,
        ``best_bic``.

    Raises
    ------
    ValueError
        If fewer than 1 fit is given or the fits share too few samples.
    """
    from .likelihood import akaike_weights, information_criteria

    if not fits:
        raise ValueError("compare_fits needs at least one fit")
    common = None
    for f in fits.values():
        idx = np.asarray(f.rate_prediction[0])
        common = idx if common is None else np.intersect1d(common, idx)
    if common.size < 10:
        raise ValueError(f"the fits share only {common.size} samples; they cannot be compared")
    rows = []
    for name, f in fits.items():
        idx, meas, pred = (np.asarray(a) for a in f.rate_prediction[:3])
        sel = np.searchsorted(idx, common)
        e = meas[sel] - pred[sel]
        n = e.size
        rss = float(e @ e)
        ll = -0.5 * n * (math.log(2 * math.pi * rss / n) + 1.0)
        k = len(f.likelihood.names) + 1
        ic = information_criteria(ll, k, n)
        own = f.likelihood.criteria
        rows.append({"model": name, "n_params": k, "loglik": ll, "aic": ic["aic"], "bic": ic["bic"],
                     "sigma_rate_rad_s": math.sqrt(rss / n), "own_loglik": f.likelihood.loglik,
                     "own_aic": own["aic"], "own_bic": own["bic"], "own_n_obs": f.likelihood.n_obs,
                     "own_n_params": f.likelihood.n_params, "at_bound": list(f.at_bound),
                     "converged": bool(f.converged)})
    aic = [r["aic"] for r in rows]
    bic = [r["bic"] for r in rows]
    wa, wb = akaike_weights(aic), akaike_weights(bic)
    for r, a_w, b_w in zip(rows, wa, wb):
        r["delta_aic"] = r["aic"] - min(aic)
        r["delta_bic"] = r["bic"] - min(bic)
        r["akaike_weight"] = float(a_w)
        r["bic_weight"] = float(b_w)
    basis = ("forward-difference steering rate δ̇_i [rad/s] at the samples every model predicts, iid Gaussian "
             "residuals with a fitted σ (counted as a parameter)")
    if "intermittent" in fits:
        basis += ("; the intermittent model's rate is its primitives at the decomposed (observed) onset times, "
                  "which are not counted as parameters, so the comparison favours it")
    return {"basis": basis, "n_common": int(common.size), "rows": rows,
            "best_aic": rows[int(np.argmin(aic))]["model"], "best_bic": rows[int(np.argmin(bic))]["model"]}


def comparison_markdown(table: dict) -> str:
    """The comparison table of :func:`compare_fits` as Markdown.

    Parameters
    ----------
    table : dict
        From :func:`compare_fits`.

    Returns
    -------
    str
        A Markdown table and a line stating the common ground.
    """
    lines = ["| model | k | log-lik | AIC | ΔAIC | Akaike weight | BIC | ΔBIC | BIC weight | own log-lik (n) |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for r in table["rows"]:
        lines.append(f"| {r['model']} | {r['n_params']} | {r['loglik']:.1f} | {r['aic']:.1f} | {r['delta_aic']:.1f} | "
                     f"{r['akaike_weight']:.3g} | {r['bic']:.1f} | {r['delta_bic']:.1f} | {r['bic_weight']:.3g} | "
                     f"{r['own_loglik']:.1f} ({r['own_n_obs']}) |")
    lines.append("")
    lines.append(f"Common ground ({table['n_common']} samples): {table['basis']}. Own log-likelihoods use each "
                 "model's own observation model and are not comparable across models.")
    return "\n".join(lines) + "\n"


def plot_comparison(table: dict, fits: dict, path=None):
    """Figure of a model comparison: measured and predicted steering rates, and ΔAIC/ΔBIC bars.

    Parameters
    ----------
    table : dict
        From :func:`compare_fits`.
    fits : dict
        The fits compared.
    path : str or os.PathLike, optional
        Save there atomically and close.

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax0, ax1) = plt.subplots(1, 2, figsize=(11, 3.8), gridspec_kw={"width_ratios": [2.2, 1]})
    first = True
    for i, (name, f) in enumerate(fits.items()):
        _, meas, pred, t = f.rate_prediction
        if first:
            ax0.plot(t, np.degrees(meas), color="0.6", lw=0.8, label="measured δ̇")
            first = False
        ax0.plot(t, np.degrees(pred), f"C{i}", lw=0.8, label=f"{name}")
    ax0.set_xlabel("time (s)")
    ax0.set_ylabel("steering rate (deg/s)")
    ax0.legend(fontsize=8)
    names = [r["model"] for r in table["rows"]]
    x = np.arange(len(names))
    ax1.bar(x - 0.2, [r["delta_aic"] for r in table["rows"]], 0.4, label="ΔAIC")
    ax1.bar(x + 0.2, [r["delta_bic"] for r in table["rows"]], 0.4, label="ΔBIC")
    ax1.set_xticks(x, names)
    ax1.set_ylabel("Δ (common ground)")
    ax1.legend(fontsize=8)
    ax1.set_title(f"best: {table['best_bic']} (BIC)", fontsize=9)
    fig.tight_layout()
    if path is not None:
        from ..io import atomic_savefig

        atomic_savefig(fig, path, dpi=100)
        plt.close(fig)
    return fig


# ----------------------------------------------------------------------------------------------- many logs

def expand_logs(specs) -> list:
    """Log files named by paths, folders (their .csv/.parquet/.mat files) or glob patterns, sorted, unique.

    Parameters
    ----------
    specs : str or sequence of str
        Files, folders or patterns (``"data/P*/drive_*.csv"``).

    Returns
    -------
    list of pathlib.Path

    Raises
    ------
    ValueError
        For a spec that names nothing.
    """
    if isinstance(specs, (str, os.PathLike)):
        specs = [specs]
    out = []
    for spec in specs:
        p = Path(spec)
        if p.is_dir():
            found = sorted(q for q in p.iterdir() if q.is_file() and q.suffix.lower() in LOG_SUFFIXES)
        elif p.is_file():
            found = [p]
        else:
            found = sorted(Path(q) for q in glob.glob(str(spec), recursive=True) if Path(q).is_file())
        if not found:
            raise ValueError(f"log {str(spec)!r}: no such file, and no log file in a folder or pattern of that name")
        out.extend(found)
    seen, unique = set(), []
    for p in out:
        key = str(p.resolve())
        if key not in seen:
            seen.add(key)
            unique.append(p)
    return unique


def participant_of(path, regex: str | None = None) -> str:
    """The participant a log belongs to: a regex's ``participant`` (or first) group on the path, else the stem.

    Parameters
    ----------
    path : str or os.PathLike
        The log file.
    regex : str, optional
        Searched in the path (forward slashes), e.g. ``"P(?P<participant>\\d+)"``.

    Returns
    -------
    str

    Raises
    ------
    ValueError
        If the regex does not match the path.
    """
    s = Path(path).as_posix()
    if not regex:
        return Path(path).stem
    m = re.search(regex, s)
    if not m:
        raise ValueError(f"--participant-regex {regex!r} does not match the log path {s!r}")
    if "participant" in m.groupdict():
        return m.group("participant")
    return m.group(1) if m.groups() else m.group(0)


def _fit_one(path, model, free, config, read_kw, fit_kw):
    """One log, one model (a task of :func:`fit_logs`): the fit's JSON dict, or the error that stopped it."""
    from . import fit
    from .logs import read_log

    try:
        log = read_log(path, **read_kw)
        kw = dict(fit_kw.get(model, {}))
        result = fit(log, model=model, free=free.get(model) if free else None, config=config, **kw)
        doc = result.to_json_dict()
        doc.pop("config", None)
        return {"ok": True, "path": str(path), "model": model, "fit": doc, "at_bound": list(result.at_bound),
                "converged": bool(result.converged)}
    except Exception as exc:  # noqa: BLE001 - a failed log is reported, never dropped
        return {"ok": False, "path": str(path), "model": model, "error": f"{type(exc).__name__}: {exc}"}


@dataclass
class BatchResult:
    """Fits of every log × model: successes, failures and the participant of every log.

    Parameters
    ----------
    results : list of dict
        One per log × model, in task order (``ok``, ``path``, ``model``, and ``fit`` or ``error``).
    participants : dict
        Log path -> participant.
    models : tuple of str
        The models fitted.
    """

    results: list
    participants: dict
    models: tuple
    extra: dict = field(default_factory=dict)

    @property
    def failed(self) -> list:
        """The failed log × model tasks (``path``, ``model``, ``error``)."""
        return [r for r in self.results if not r["ok"]]

    @property
    def succeeded(self) -> list:
        """The successful tasks."""
        return [r for r in self.results if r["ok"]]


def fit_logs(paths, models=("continuous",), free=None, config=None, read_kw=None, fit_kw=None, n_jobs: int = 1,
             progress: bool = True, participant_regex: str | None = None) -> BatchResult:
    """Fit every log with every model in parallel (``vvsteer.model.sweep.run_tasks``); failures are kept.

    Parameters
    ----------
    paths : sequence of path
        Log files (see :func:`expand_logs`).
    models : sequence of str, optional
        Models of :data:`vvsteer.identification.FIT_MODELS`.
    free : dict, optional
        Model -> free parameters (default each model's).
    config : SteeringConfig, optional
        Fixed values (its ``driver`` is set per model).
    read_kw : dict, optional
        Passed to :func:`vvsteer.identification.logs.read_log`.
    fit_kw : dict, optional
        Model -> options of the fit (``ci``, ``n_boot``, ...).
    n_jobs : int, optional
        joblib workers (default 1; -1 all cores).
    progress : bool, optional
        tqdm bar of finished fits.
    participant_regex : str, optional
        See :func:`participant_of`.

    Returns
    -------
    BatchResult
    """
    paths = [Path(p) for p in paths]
    parts = {str(p): participant_of(p, participant_regex) for p in paths}
    tasks = [{"path": str(p), "model": m, "free": free or {}, "config": config, "read_kw": read_kw or {},
              "fit_kw": fit_kw or {}} for p in paths for m in models]
    from vvsteer.model.sweep import run_tasks

    results = run_tasks(_fit_one, tasks, n_jobs=n_jobs, progress=progress, desc="fits")
    return BatchResult(results=results, participants=parts, models=tuple(models))


def participant_table(batch: BatchResult):
    """One row per participant and model: estimates, standard errors and intervals of the free parameters.

    Columns: ``participant``, ``model``, ``n_logs``, and per free parameter ``NAME``, ``NAME_stderr``,
    ``NAME_ci_low``, ``NAME_ci_high`` (one log: its fit; several: the inverse-variance weighted mean and its
    standard error, the interval ± 1.96 se), then ``loglik``, ``aic``, ``bic``, ``n_obs`` (summed over logs),
    ``at_bound``.

    Parameters
    ----------
    batch : BatchResult
        From :func:`fit_logs`.

    Returns
    -------
    pandas.DataFrame
    """
    import pandas as pd

    groups = {}
    for r in batch.succeeded:
        groups.setdefault((batch.participants[r["path"]], r["model"]), []).append(r)
    rows = []
    for (part, model), rs in sorted(groups.items()):
        row = {"participant": part, "model": model, "n_logs": len(rs)}
        names = [n for n, p in rs[0]["fit"]["parameters"].items() if p.get("free")]
        for n in names:
            vals = np.array([x["fit"]["parameters"][n]["value"] for x in rs], float)
            ses = np.array([x["fit"]["parameters"][n]["stderr"] if x["fit"]["parameters"][n]["stderr"] is not None
                            else np.nan for x in rs], float)
            if len(rs) == 1:
                ci = rs[0]["fit"]["parameters"][n].get("ci") or [None, None]
                row[n], row[f"{n}_stderr"] = vals[0], ses[0]
                row[f"{n}_ci_low"] = np.nan if ci[0] is None else ci[0]
                row[f"{n}_ci_high"] = np.nan if ci[1] is None else ci[1]
            else:
                ok = np.isfinite(ses) & (ses > 0)
                if ok.any():
                    w = 1 / ses[ok] ** 2
                    m, s = float(np.sum(w * vals[ok]) / w.sum()), float(1 / math.sqrt(w.sum()))
                else:
                    m, s = float(np.mean(vals)), float("nan")
                row[n], row[f"{n}_stderr"] = m, s
                row[f"{n}_ci_low"], row[f"{n}_ci_high"] = m - 1.96 * s, m + 1.96 * s
        for key in ("loglik", "aic", "bic", "n_obs"):
            vals = [x["fit"].get(key) for x in rs]
            row[key] = float(np.sum([v for v in vals if v is not None])) if all(v is not None for v in vals) \
                else np.nan
        row["at_bound"] = ";".join(sorted({b for x in rs for b in x["at_bound"]}))
        rows.append(row)
    return pd.DataFrame(rows)


def pooled_estimates(table) -> dict:
    """Pooled estimate of every parameter across participants, with the between-participant spread.

    Per model and free parameter: ``n`` participants, ``mean``, ``sd`` (between participants), ``se_mean``
    (sd/√n), ``median``, ``min``, ``max``, and the random-effects (DerSimonian–Laird) ``pooled`` estimate with
    its ``pooled_se`` and the between-participant standard deviation ``tau`` beyond the fits' own errors.

    Parameters
    ----------
    table : pandas.DataFrame
        From :func:`participant_table`.

    Returns
    -------
    dict
        Model -> parameter -> statistics.
    """
    out = {}
    for model, sub in table.groupby("model"):
        stats = {}
        names = [c for c in sub.columns if f"{c}_stderr" in sub.columns]
        for n in names:
            y = sub[n].to_numpy(float)
            s = sub[f"{n}_stderr"].to_numpy(float)
            k = y.size
            st = {"n": int(k), "mean": float(np.mean(y)), "sd": float(np.std(y, ddof=1)) if k > 1 else float("nan"),
                  "median": float(np.median(y)), "min": float(np.min(y)), "max": float(np.max(y))}
            st["se_mean"] = st["sd"] / math.sqrt(k) if k > 1 else float("nan")
            ok = np.isfinite(s) & (s > 0)
            if ok.sum() >= 2:
                w = 1 / s[ok] ** 2
                yw = float(np.sum(w * y[ok]) / w.sum())
                q = float(np.sum(w * (y[ok] - yw) ** 2))
                c = float(w.sum() - np.sum(w ** 2) / w.sum())
                tau2 = max(0.0, (q - (ok.sum() - 1)) / c) if c > 0 else 0.0
                wr = 1 / (s[ok] ** 2 + tau2)
                st["pooled"] = float(np.sum(wr * y[ok]) / wr.sum())
                st["pooled_se"] = float(1 / math.sqrt(wr.sum()))
                st["tau"] = math.sqrt(tau2)
            else:
                st["pooled"], st["pooled_se"], st["tau"] = st["mean"], st["se_mean"], float("nan")
            stats[n] = st
        out[model] = stats
    return out


def plot_participants(table, pooled: dict, path=None):
    """One figure: every free parameter's estimate with its interval per participant, and the pooled estimate.

    Parameters
    ----------
    table : pandas.DataFrame
        From :func:`participant_table`.
    pooled : dict
        From :func:`pooled_estimates`.
    path : str or os.PathLike, optional
        Save there atomically and close.

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = [(m, n) for m in pooled for n in pooled[m]]
    ncol = min(3, max(1, len(panels)))
    nrow = max(1, math.ceil(len(panels) / ncol))
    fig, axes = plt.subplots(nrow, ncol, figsize=(4.2 * ncol, 0.35 * max(8, len(table)) + 1.5 * nrow), squeeze=False)
    for ax, (model, name) in zip(axes.ravel(), panels):
        sub = table[table["model"] == model].reset_index(drop=True)
        y = np.arange(len(sub))
        v = sub[name].to_numpy(float)
        lo = sub[f"{name}_ci_low"].to_numpy(float)
        hi = sub[f"{name}_ci_high"].to_numpy(float)
        err = np.vstack([np.where(np.isfinite(lo), v - lo, 0), np.where(np.isfinite(hi), hi - v, 0)])
        ax.errorbar(v, y, xerr=np.maximum(err, 0), fmt="o", ms=4, color="C0", capsize=2)
        st = pooled[model][name]
        ax.axvline(st["pooled"], color="C3", lw=1, label=f"pooled {st['pooled']:.3g} (τ {st['tau']:.2g})")
        if math.isfinite(st["sd"]):
            ax.axvspan(st["mean"] - st["sd"], st["mean"] + st["sd"], color="C3", alpha=0.12, label="mean ± sd")
        ax.set_yticks(y, sub["participant"].astype(str))
        ax.set_title(f"{model}: {name}", fontsize=9)
        ax.legend(fontsize=7)
    for ax in axes.ravel()[len(panels):]:
        ax.set_visible(False)
    fig.tight_layout()
    if path is not None:
        from ..io import atomic_savefig

        atomic_savefig(fig, path, dpi=100)
        plt.close(fig)
    return fig
