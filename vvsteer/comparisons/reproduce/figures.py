"""The reproduction's figures: the paper's Figs. 3–10 and two supplementary figures, one builder each.

``FIGURES`` maps a figure's name (its file name without ``.png``) to its builder; every builder takes
a reproduction's ``results`` and the figure time series (the first reported run of each of
``FIG_CONDITIONS``) and returns a matplotlib figure. A new figure is one function and one table entry.
"""
from __future__ import annotations

import math

import numpy as np

from .rows import curve, row

__all__ = ["FIGURES", "FIG_CONDITIONS", "plot_figure"]

#: (mechanism, α) conditions whose first reported run is kept for Figs. 3 and 4.
FIG_CONDITIONS = (("none", 1.0), ("none", 0.4), ("A", 0.4), ("B", 0.4))

_MCOL = {"none": "k", "A": "tab:blue", "B": "tab:orange", "C": "tab:green", "D": "tab:red", "E": "tab:purple",
         "F": "tab:brown"}


def _cost_axes(ax_p, ax_s, results, study, mechs, key="-", style="-", label_fmt="{m}", colors=None, steer_unit="rad²/s"):
    """J_path and J_steer against α (mean ± SE of the reported runs) of ``mechs`` on two axes."""
    for m in mechs:
        if m not in results["studies"][study][key]:
            continue
        al, jp, rows = curve(results, study, m, "J_path", key)
        _, js, _ = curve(results, study, m, "J_steer", key)
        se_p = [np.std(r["J_path_runs"], ddof=1) / math.sqrt(len(r["J_path_runs"])) if "J_path_runs" in r else 0 for r in rows]
        se_s = [np.std(r["J_steer_runs"], ddof=1) / math.sqrt(len(r["J_steer_runs"])) if "J_steer_runs" in r else 0 for r in rows]
        c = (colors or _MCOL).get(m, None)
        lab = label_fmt.format(m=m if m != "none" else "no adaptation", key=key)
        ax_p.errorbar(al, jp, yerr=se_p, fmt=style, marker="o", ms=3, color=c, label=lab, capsize=2)
        ax_s.errorbar(al, js, yerr=se_s, fmt=style, marker="o", ms=3, color=c, label=lab, capsize=2)
    ax_p.set_xlabel("motion scaling α (-)")
    ax_s.set_xlabel("motion scaling α (-)")
    ax_p.set_ylabel("path cost J_path (m²)")
    ax_s.set_ylabel(f"steering cost J_steer ({steer_unit})")


def fig03_yaw_rate_estimation(R: dict, timeseries: dict):
    """Fig. 3: visual, vestibular and integrated yaw-rate estimates against ω, first 10 s."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(4, 1, figsize=(7, 9), sharex=True)
    for ax, (m, a) in zip(axes, FIG_CONDITIONS):
        ts = timeseries.get(f"{m}@{a:g}")
        if ts is None:
            continue
        t = np.asarray(ts["t_s"])
        sel = t <= 10.0
        ax.plot(t[sel], np.degrees(ts["omega_vis_rad_s"])[sel], color="tab:blue", lw=0.5, alpha=0.6,
                label="visual estimate ω̂_vis")
        ax.plot(t[sel], np.degrees(ts["omega_ves_rad_s"])[sel], color="tab:red", lw=0.5, alpha=0.6,
                label="vestibular estimate ω̂_ves")
        ax.plot(t[sel], np.degrees(ts["yaw_rate_rad_s"])[sel], color="0.75", lw=3, label="true yaw rate ω")
        ax.plot(t[sel], np.degrees(ts["omega_hat_rad_s"])[sel], color="k", lw=1, label="integrated estimate ω̂")
        lab = {"none": "no adaptation", "A": "(A) reweighting", "B": "(B) rescaling + reweighting"}[m]
        ax.set_title(f"α = {a:g}, {lab}", fontsize=9)
        ax.set_ylabel("yaw rate (°/s)")
    axes[0].legend(fontsize=7, ncol=2, loc="upper right")
    axes[-1].set_xlabel("time (s)")
    fig.suptitle("Fig. 3: yaw-rate estimation, first 10 s")
    fig.tight_layout()
    return fig


def fig04_time_series(R: dict, timeseries: dict):
    """Fig. 4: lateral position and steering wheel angle of the first reported run of each condition."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 4, figsize=(14, 5), sharex=True, sharey="row")
    for j, (m, a) in enumerate(FIG_CONDITIONS):
        ts = timeseries.get(f"{m}@{a:g}")
        if ts is None:
            continue
        r = row(R, "main", m, a)
        x = np.asarray(ts["x_m"])
        axes[0, j].plot(x, ts["y_target_m"], color="0.6", lw=2, label="desired path y*")
        axes[0, j].plot(x, ts["y_m"], color="k", lw=1, label="vehicle y")
        axes[1, j].plot(x, np.degrees(ts["steering_wheel_angle_rad"]), color="k", lw=1)
        lab = {"none": "no adaptation", "A": "(A)", "B": "(B)"}[m]
        axes[0, j].set_title(f"α = {a:g}, {lab}\nJ_path = {r['J_path']:.3f} m², "
                             f"J_steer = {r['J_steer']:.4f} rad²/s", fontsize=8)
        axes[1, j].set_xlabel("longitudinal position x (m)")
    axes[0, 0].set_ylabel("lateral position y (m)")
    axes[1, 0].set_ylabel("steering wheel angle (°)")
    axes[0, 0].legend(fontsize=7)
    fig.suptitle("Fig. 4: example time series (first reported run)")
    fig.tight_layout()
    return fig


def fig05_adaptation_costs(R: dict, timeseries: dict):
    """Fig. 5: J_path and J_steer against α for no adaptation and mechanisms (A)–(E)."""
    import matplotlib.pyplot as plt

    fig, (ap, as_) = plt.subplots(1, 2, figsize=(11, 4))
    _cost_axes(ap, as_, R, "main", ("none", "A", "B", "C", "D", "E"))
    ap.legend(fontsize=7)
    fig.suptitle("Fig. 5: costs vs motion scaling, mean ± SE of the reported runs")
    fig.tight_layout()
    return fig


def fig06_adapted_gains(R: dict, timeseries: dict):
    """Fig. 6: the adapted accumulator gain k (D, E) and steering gain K (C, E) against α."""
    import matplotlib.pyplot as plt

    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4))
    for m, mk in (("D", "o-"), ("E", "s--")):
        if m in R["studies"]["main"]["-"]:
            al, kv, _ = curve(R, "main", m, "k")
            a1.plot(al, kv, mk, color=_MCOL[m], label=f"({m})")
    for m, mk in (("C", "o-"), ("E", "s--")):
        if m in R["studies"]["main"]["-"]:
            al, Kv, _ = curve(R, "main", m, "K_s")
            a2.plot(al, Kv, mk, color=_MCOL[m], label=f"({m})")
    a1.axhline(R["initial"]["k"], ls=":", color="k", label="α = 1 optimum")
    a2.axhline(R["initial"]["K_s"], ls=":", color="k", label="α = 1 optimum")
    a1.set_ylabel("accumulator gain k (a.u.)")
    a2.set_ylabel("steering response gain K (s)")
    for ax in (a1, a2):
        ax.set_xlabel("motion scaling α (-)")
        ax.legend(fontsize=7)
    fig.suptitle("Fig. 6: adapted optimal gains")
    fig.tight_layout()
    return fig


def fig07_adapted_visual_weights(R: dict, timeseries: dict):
    """Fig. 7: the visual cue weight W_vis of (A) (mean and spread) and of (F) against α."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    al, w, rows = curve(R, "main", "A", "W_vis")
    lo = [r["W_vis_min"] for r in rows]
    hi = [r["W_vis_max"] for r in rows]
    ax.fill_between(al, lo, hi, color=_MCOL["A"], alpha=0.25, label="(A) spread over reported runs")
    ax.plot(al, w, "o-", color=_MCOL["A"], label="(A) prediction-based reliabilities, mean")
    if "F" in R["studies"]["main"]["-"]:
        alf, wf, _ = curve(R, "main", "F", "W_vis")
        ax.plot(alf, wf, "s--", color=_MCOL["F"], label="(F) J_tot-optimal")
    ax.set_xlabel("motion scaling α (-)")
    ax.set_ylabel("visual cue weight W_vis (-)")
    ax.set_ylim(0, 1.05)
    ax.legend(fontsize=7)
    ax.set_title("Fig. 7: adapted visual weights (W_ves = 1 − W_vis)")
    fig.tight_layout()
    return fig


def _sensitivity(R: dict, study: str, keys, unit: str, title: str):
    """Costs against α for every value of a sensitivity study; solid: no adaptation, dashed: (A)."""
    import matplotlib.pyplot as plt

    fig, (ap, as_) = plt.subplots(1, 2, figsize=(11, 4))
    cols = dict(zip([f"{k:g}" for k in keys], ["tab:blue", "tab:orange", "tab:green", "tab:red"]))
    for key in cols:
        for m, st in (("none", "-"), ("A", "--")):
            _cost_axes(ap, as_, R, study, (m,), key=key, style=st, colors={m: cols[key]},
                       label_fmt=f"{key} {unit}, " + "{m}")
    ap.legend(fontsize=6)
    fig.suptitle(title + " — solid: no adaptation, dashed: (A)")
    fig.tight_layout()
    return fig


def fig08_cone_spacing(R: dict, timeseries: dict):
    """Fig. 8: costs against α for each cone spacing D."""
    return _sensitivity(R, "cone_spacing", R["settings"]["cone_spacings_m"], "m", "Fig. 8: cone spacing")


def fig09_vestibular_noise(R: dict, timeseries: dict):
    """Fig. 9: costs against α for each vestibular noise σ_ves (σ_vis = 0.5 °/s)."""
    return _sensitivity(R, "sigma_ves", R["settings"]["sigma_ves_deg_s"], "°/s",
                        "Fig. 9: vestibular noise σ_ves (σ_vis = 0.5 °/s)")


def figS1_equal_noise_scaling(R: dict, timeseries: dict):
    """Supplement: costs against α with σ_vis = σ_ves scaled together (claim C12)."""
    return _sensitivity(R, "sigma_both", R["settings"]["sigma_both_deg_s"], "°/s",
                        "Supplement: σ_vis = σ_ves scaled together (claim C12)")


def fig10_continuous_model(R: dict, timeseries: dict):
    """Fig. 10: costs against α of the continuous driver, J_path on the scale of Fig. 5."""
    import matplotlib.pyplot as plt

    fig, (ap, as_) = plt.subplots(1, 2, figsize=(11, 4))
    _cost_axes(ap, as_, R, "continuous", R["settings"]["continuous_mechanisms"], steer_unit="rad²/s³")
    ylim_main = 1.05 * max(r["J_path"] for m, rows in R["studies"]["main"]["-"].items() for r in rows
                           if r.get("skipped") is None and m != "F")
    ap.set_ylim(0, ylim_main)  # the scale of Fig. 5's left panel (paper's caption)
    off = [f"{m} α={r['alpha']:g}: {r['J_path']:.2f} m²" for m, rows in
           R["studies"]["continuous"]["-"].items() for r in rows
           if r.get("skipped") is None and r["J_path"] > ylim_main]
    if off:
        ap.text(0.02, 0.98, "off scale: " + "; ".join(off), transform=ap.transAxes, va="top", fontsize=7)
    ap.legend(fontsize=7)
    fig.suptitle(f"Fig. 10: continuous model (K at α = 1: {R['continuous_initial']['K_s']:.2f} s; "
                 "left panel on the scale of Fig. 5)")
    fig.tight_layout()
    return fig


def figS2_path_phase(R: dict, timeseries: dict):
    """Supplement: the path lead over the desired path against α (claim C16)."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    for m in R["studies"]["main"]["-"]:
        al, lead, _ = curve(R, "main", m, "lead_s")
        ax.plot(al, lead, "o-", color=_MCOL[m], label=m if m != "none" else "no adaptation")
    ax.axhline(0, color="0.5", lw=0.5)
    ax.set_xlabel("motion scaling α (-)")
    ax.set_ylabel("path lead over desired path (s)")
    ax.set_title("Supplement: path phase (claim C16), positive = early")
    ax.legend(fontsize=7)
    fig.tight_layout()
    return fig


#: Figure name (file name without ``.png``) → builder ``(results, timeseries) -> matplotlib figure``.
FIGURES = {
    "fig03_yaw_rate_estimation": fig03_yaw_rate_estimation,
    "fig04_time_series": fig04_time_series,
    "fig05_adaptation_costs": fig05_adaptation_costs,
    "fig06_adapted_gains": fig06_adapted_gains,
    "fig07_adapted_visual_weights": fig07_adapted_visual_weights,
    "fig08_cone_spacing": fig08_cone_spacing,
    "fig09_vestibular_noise": fig09_vestibular_noise,
    "fig10_continuous_model": fig10_continuous_model,
    "figS1_equal_noise_scaling": figS1_equal_noise_scaling,
    "figS2_path_phase": figS2_path_phase,
}


def plot_figure(name: str, results: dict, timeseries: dict):
    """One figure of a reproduction.

    Parameters
    ----------
    name : str
        A key of ``FIGURES``.
    results : dict
        The reproduction's results.
    timeseries : dict
        Figure time series, ``"<mechanism>@<α>"`` → signals of the first reported run.

    Returns
    -------
    matplotlib.figure.Figure
        The figure (the caller closes it).
    """
    try:
        build = FIGURES[name]
    except KeyError:
        raise ValueError(f"unknown figure {name!r}; expected one of {tuple(FIGURES)}") from None
    return build(results, timeseries)
