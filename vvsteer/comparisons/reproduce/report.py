"""The Markdown report of a reproduction (``report.md``)."""
from __future__ import annotations

import math

from ...model import SteeringConfig
from .figures import FIGURES
from .rows import row

__all__ = ["report"]


def report(results: dict, claims: list) -> str:
    """The Markdown report of a reproduction.

    Parameters
    ----------
    results : dict
        The reproduction's results.
    claims : list of dict
        Its claims (``evaluate_claims``).

    Returns
    -------
    str
        Markdown: protocol, options, α = 1 optimum, the claims with their rules and sub-tests, figures, run time.
    """
    R = results
    counts = {v: sum(c["verdict"] == v for c in claims) for v in ("holds", "fails", "undecided")}
    n_holding = sum(c["holds"] for c in claims)
    cfg = R["config"]
    dflt = SteeringConfig().to_dict()
    lines = ["# vvsteer reproduction of Markkula et al. (2018)", "",
             f"Protocol: **{R['settings']['name']}** ({R['settings']['n_runs']} reported runs per condition, "
             f"{R['settings']['n_grid_runs']} runs per grid point, {R['settings']['n_convergence_runs']} "
             f"convergence runs); optimiser: {R['settings']['optimiser']}; seed {R['seed']['entropy']} "
             f"(common random numbers: {R['seed']['common_random_numbers']}). Held-out evaluation: "
             f"{R['seed']['held_out']}.", "",
             f"**Claims holding: {n_holding} / {len(claims)}** (failing: {counts['fails']}, "
             f"undecided: {counts['undecided']}).", "",
             "## Model options", "",
             "Options that differ from `SteeringConfig()` defaults: " +
             (", ".join(f"`{k}={cfg[k]!r}`" for k in cfg if k not in ("alpha", "W_vis", "n_convergence_runs")
                        and cfg[k] != dflt[k]) or "none") + ".", "",
             "| option | value |", "|---|---|"]
    for k in ("dt_s", "path_amplitude_m", "vehicle_model", "sideslip", "kinematics", "omega_star_mode",
              "omega_star_reference", "start_state", "leak", "gating", "noise_mode", "k_acts_on", "H_scaling", "sigma_m", "steer_cost_amplitude", "steer_cost_units",
              "steer_cost_cont_sum", "reliability_inputs", "reweight_during_report", "B_alpha0", "K_continuous",
              "E_search", "mechanism_labels"):
        lines.append(f"| `{k}` | `{cfg[k]!r}` |")
    st = R["settings"]
    fmt = lambda v: f"{len(v)} values {v[0]:g} … {v[-1]:g}"  # noqa: E731
    lines += ["", "The full configuration (every option) is in `results.json` (`config`, `config_continuous`).", "",
              f"Grids: k {fmt(st['grid_k'])}; K {fmt(st['grid_K'])} s; W_vis {fmt(st['grid_W'])} "
              f"(exact values in `results.json` → `settings`); α ∈ {{{', '.join(f'{a:g}' for a in st['alphas'])}}}."]
    ini = R["initial"]
    lines += ["", "## α = 1 optimum", "",
              f"Intermittent: k = {ini['k']:g}, K = {ini['K_s']:.2f} s (paper: k = 300, K = 2.04 s); W_vis = "
              f"{ini['W_vis']:.2f}. Continuous: K = {R['continuous_initial']['K_s']:.2f} s "
              f"(`K_continuous={R['continuous_initial']['K_continuous']}`).", "",
              f"Simulated peak yaw rate at α = 1 (no adaptation): "
              f"{row(R, 'main', 'none', 1.0)['peak_yaw_rate_deg_s']:.2f} °/s (paper: about 5 °/s; path peak "
              f"{math.degrees(cfg['speed_m_s'] * cfg['path_amplitude_m'] * (math.pi / cfg['cone_spacing_m']) ** 2):.2f} °/s).",
              "", "## Claims", "",
              "Each claim is a set of sub-tests: a paired effect over the reported runs (or over the selection runs "
              "for a selected gain), its bootstrap standard error and 95 % interval, and a decision against the "
              "stated threshold (`vvsteer.comparisons.reproduce.claims`). Sub-tests marked *spec* test a condition the "
              "specification adds to the paper's wording; they are reported, not counted.", "",
              "| id | verdict | rule | statement |", "|---|---|---|---|"]
    esc = lambda t: str(t).replace("|", "\\|")  # noqa: E731
    for c in claims:
        lines.append(f"| {c['id']} | {c['verdict'] if c['holds'] else '**' + c['verdict'] + '**'} | {esc(c['rule'])} "
                     f"| {esc(c['statement'])} |")
    lines += ["", "### Sub-tests", "", "| claim | sub-test | effect | SE | 95 % interval | test | verdict |",
              "|---|---|---|---|---|---|---|"]
    for c in claims:
        for t in c["subtests"]:
            lines.append(f"| {c['id']}{' (spec)' if t['spec_extra'] else ''} | {esc(t['name'])} | {t['effect']:.4g} | "
                         f"{t['se']:.2g} | [{t['ci_low']:.4g}, {t['ci_high']:.4g}] | {esc(t['test'])} | "
                         f"{t['verdict']} |")
        if "error" in c["measured"]:
            lines.append(f"| {c['id']} | {esc(c['measured']['error'])} | | | | | undecided |")
    lines += ["", "The measured numbers behind each claim are in `claims.json`; every number behind each figure "
              "is in `results.json`.", "", "## Figures", ""]
    lines += [f"- `{n}.png`" for n in FIGURES]
    t = R["timings_s"]
    env = R["environment"]
    lines += ["", "## Run time", "",
              f"Total {t['total_s']:.1f} s (stage 1 grids {t['stage1_s']:.1f} s, conditions {t['stage2_s']:.1f} s) "
              f"with n_jobs = {env['n_jobs']} on {env['cpu_count']} CPUs (load average at the end: "
              f"{', '.join(f'{x:.2f}' for x in env['load_average'] or [])}).", ""]
    return "\n".join(lines)
