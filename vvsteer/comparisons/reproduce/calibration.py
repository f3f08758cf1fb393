"""How robust the reproduction's verdicts are, and which reading of the model reproduces most claims.

- ``stability``: the whole protocol repeated over root seeds × grid offsets (the k and K grids shifted
  by half a step); per claim, the fraction of repetitions in which it holds. A claim counts as
  *reproduced* only if it holds in every repetition.
- ``calibration_search``: a search over the model's open readings (the discrete options of
  ``READINGS`` crossed with the continuous ambiguities of ``AMBIGUITIES``): a screen of every
  one-option change, then coordinate ascent from the best, then random combinations, each scored on a
  reduced protocol; the best candidates are confirmed with ``stability``. Candidates are ranked by the
  robust claim count first and the summed margins second (``score``).
- ``pareto_front``: the candidates not dominated in (closeness to the paper's α = 1 gains, claim C1)
  against (the α-pattern claims C6, C8, C15).
"""
from __future__ import annotations

import itertools
import math
import time
from pathlib import Path
from dataclasses import dataclass, field, replace

import numpy as np

from ...model import SteeringConfig
from ...model.sweep import run_tasks
from .protocol import ReproduceSettings, default_config, reproduce

__all__ = ["AMBIGUITIES", "LEADS", "READINGS", "Stability", "calibration_report", "calibration_search", "claim_margin",
           "incompatible_claims", "pareto_front", "score", "screen_settings", "stability"]

#: Discrete readings of the model the paper leaves open (docs/reproduction.md §4), with their choices.
READINGS: dict = {
    "omega_star_mode": ("arc", "arc_small_angle", "bearing"),
    "omega_star_reference": ("heading", "course"),
    "H_scaling": ("normalised", "scaled_K_Gss", "scaled_K_Gss_persist"),
    "sideslip": (False, True),
    "start_state": ("tangent", "straight", "apex"),
    "k_acts_on": ("delta_error", "yaw_rate_error"),
    "noise_mode": ("per_sample", "density", "evidence_step"),
    "kinematics": ("exact", "small_angle"),
}
#: Continuous ambiguities: motor noise σ_m, accumulator leak λ and gating ε₀, and the path amplitude
#: reading (3 m literal, 1.5 m peak-to-peak).
AMBIGUITIES: dict = {
    "sigma_m": (0.0, 0.1, 0.3),
    "leak": (0.0, 0.5, 2.0),
    "gating": (0.0, 0.02, 0.05),
    "path_amplitude_m": (3.0, 1.5),
}
#: Readings another study reported as promising (checked by the search, not assumed): sideslip with the
#: course-referenced ω*, and that with the scaled H and k acting on the yaw-rate error.
LEADS = ({"sideslip": True, "omega_star_reference": "course"},
         {"sideslip": True, "omega_star_reference": "course", "H_scaling": "scaled_K_Gss", "k_acts_on": "yaw_rate_error"})
ALPHA_PATTERN = ("C6", "C8", "C15")
IDS = tuple(f"C{i}" for i in range(1, 17))


def screen_settings(**kw) -> ReproduceSettings:
    """The search's reduced protocol: coarse grids, few runs (about 10 s a reading on 2 cores).

    Parameters
    ----------
    **kw
        ``ReproduceSettings`` fields to change.

    Returns
    -------
    ReproduceSettings
        The screen protocol.
    """
    base = dict(name="screen", n_runs=12, n_grid_runs=6,
                grid_k=(5.0, 10.0, 20.0, 40.0, 70.0, 100.0, 200.0, 300.0, 500.0, 800.0, 1200.0),
                grid_K=tuple(float(x) for x in np.round(np.arange(1.0, 3.6 + 1e-9, 0.1), 2)),
                grid_W=tuple(float(x) for x in np.round(np.arange(0.0, 1.0 + 1e-9, 0.1), 2)))
    base.update(kw)
    return ReproduceSettings(**base)


# ----------------------------------------------------------------------------------- scoring
def claim_margin(claim: dict) -> float:
    """The claim's weakest counted sub-test, as the distance of its interval from the decision in
    standard errors (> 0: on the holding side, < 0: on the failing side), clipped to ±5.

    Parameters
    ----------
    claim : dict
        One claim of ``evaluate_claims``.

    Returns
    -------
    float
        The margin in standard errors, in [−5, 5].
    """
    zs = []
    for t in claim["subtests"]:
        if t["spec_extra"]:
            continue
        se = t["se"] if t["se"] and math.isfinite(t["se"]) and t["se"] > 0 else float("nan")
        e, thr, op = t["effect"], t["threshold"], t["test"].split()[1]
        if op == "within":
            dist = min(e - thr[0], thr[1] - e)
        elif op.startswith(">"):
            dist = e - thr
        else:
            dist = thr - e
        zs.append(dist / se if math.isfinite(se) else (5.0 if dist > 0 else -5.0))
    return float(np.clip(min(zs), -5.0, 5.0)) if zs else -5.0


def score(verdicts: dict, margins: dict) -> tuple:
    """Ranking key of a reading: (claims held, summed claim margins).

    Parameters
    ----------
    verdicts, margins : dict
        Claim id → verdict, claim id → ``claim_margin``.

    Returns
    -------
    tuple
        (number of claims holding, summed margins); larger is better.
    """
    return (sum(v == "holds" for v in verdicts.values()), float(sum(margins.values())))


# ----------------------------------------------------------------------------------- stability
@dataclass
class Stability:
    """Verdicts of the protocol repeated over root seeds × grid offsets."""

    options: dict
    settings: dict
    repetitions: list = field(default_factory=list)  # {"seed", "offset", "verdicts", "margins", "k0", "K0_s"}

    @property
    def fraction_holding(self) -> dict:
        n = len(self.repetitions)
        return {c: sum(r["verdicts"][c] == "holds" for r in self.repetitions) / n for c in IDS}

    @property
    def reproduced(self) -> list:
        """Claims that hold in every repetition."""
        return [c for c, f in self.fraction_holding.items() if f == 1.0]

    @property
    def robust_count(self) -> int:
        return len(self.reproduced)

    def mean_margins(self) -> dict:
        return {c: float(np.mean([r["margins"][c] for r in self.repetitions])) for c in IDS}

    def to_dict(self) -> dict:
        return {"options": self.options, "settings": self.settings, "repetitions": self.repetitions,
                "fraction_holding": self.fraction_holding, "reproduced": self.reproduced,
                "robust_count": self.robust_count}

    def table(self) -> str:
        """Markdown: one row per claim, the verdict of every repetition and the fraction holding."""
        heads = [f"seed {r['seed']}, offset {r['offset']:g}" for r in self.repetitions]
        lines = ["| claim | " + " | ".join(heads) + " | fraction holding | reproduced |",
                 "|---|" + "---|" * (len(heads) + 2)]
        frac = self.fraction_holding
        for c in IDS:
            cells = " | ".join(r["verdicts"][c] for r in self.repetitions)
            lines.append(f"| {c} | {cells} | {frac[c]:.2f} | {'yes' if frac[c] == 1.0 else 'no'} |")
        return "\n".join(lines)

    def plot(self):
        """Claims × repetitions, coloured by verdict."""
        import matplotlib.pyplot as plt
        from matplotlib.colors import ListedColormap

        code = {"fails": 0, "undecided": 1, "holds": 2}
        M = np.array([[code[r["verdicts"][c]] for r in self.repetitions] for c in IDS])
        fig, ax = plt.subplots(figsize=(1.2 + 0.9 * len(self.repetitions), 6))
        ax.imshow(M, cmap=ListedColormap(["tab:red", "0.8", "tab:green"]), vmin=0, vmax=2, aspect="auto")
        ax.set_yticks(range(len(IDS)), IDS)
        ax.set_xticks(range(len(self.repetitions)),
                      [f"{r['seed']}\n+{r['offset']:g}" for r in self.repetitions], fontsize=7)
        ax.set_xlabel("root seed / grid offset (steps)")
        ax.set_title(f"verdicts: green holds, grey undecided, red fails\nreproduced {self.robust_count}/16",
                     fontsize=9)
        fig.tight_layout()
        return fig

    def save(self, out_dir) -> dict:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        from ...io import atomic_savefig, atomic_write_json, atomic_write_text, json_ready

        out = Path(out_dir)
        fig = self.plot()
        paths = {"figure": str(atomic_savefig(fig, out / "stability.png"))}
        plt.close(fig)
        paths["json"] = str(atomic_write_json(out / "stability.json", json_ready(self.to_dict())))
        paths["table"] = str(atomic_write_text(out / "stability.md", self.table() + "\n"))
        return paths


def _summary(rep) -> dict:
    return {"verdicts": {c["id"]: c["verdict"] for c in rep.claims},
            "margins": {c["id"]: claim_margin(c) for c in rep.claims},
            "k0": rep.results["initial"]["k"], "K0_s": rep.results["initial"]["K_s"],
            "K0_continuous_s": rep.results["continuous_initial"]["K_s"],
            "seconds": rep.results["timings_s"]["total_s"]}


def stability(config: SteeringConfig | None = None, settings: ReproduceSettings | None = None,
              seeds=(2018, 1, 7), offsets=(0.0, 0.5), n_jobs: int | None = 1, progress: bool = True) -> Stability:
    """Repeat the protocol over ``seeds`` × ``offsets`` (fractions of a grid step by which the k and K
    grids are shifted) and collect every claim's verdict. With ``n_jobs`` ≠ 1 the repetitions run in
    parallel, one protocol per worker (the numbers do not depend on it).

    Parameters
    ----------
    config : SteeringConfig, optional
        The reading (default ``default_config()``).
    settings : ReproduceSettings, optional
        The protocol of every repetition (default ``ReproduceSettings.full()``).
    seeds : sequence of int
        Root seeds.
    offsets : sequence of float
        Grid offsets, in steps of the k and K grids.
    n_jobs : int or None
        Parallel joblib workers (-1: all cores).
    progress : bool
        Show progress bars.

    Returns
    -------
    Stability
        Every repetition's verdicts and margins.
    """
    config = config or default_config()
    settings = settings or ReproduceSettings.full()
    if len(seeds) < 1 or len(offsets) < 1:
        raise ValueError("stability needs at least one seed and one grid offset")
    st = Stability(options=_changes(config), settings=settings.to_dict())
    reps = list(itertools.product(seeds, offsets))
    tasks = [dict(config=config, settings=replace(settings.shifted(off) if off else settings, seed=int(seed)),
                  n_jobs=1 if n_jobs not in (1, None) and len(reps) > 1 else n_jobs) for seed, off in reps]
    outs = run_tasks(_repetition, tasks, n_jobs=n_jobs if len(reps) > 1 else 1, progress=progress, desc="stability")
    for (seed, off), o in zip(reps, outs):
        st.repetitions.append(dict(o, seed=int(seed), offset=float(off)))
    return st


def _repetition(config, settings, n_jobs) -> dict:
    return _summary(reproduce(config, settings, n_jobs=n_jobs, progress=False))


def _changes(config: SteeringConfig) -> dict:
    """The options of ``config`` that differ from ``SteeringConfig()``."""
    dflt = SteeringConfig().to_dict()
    return {k: v for k, v in config.to_dict().items() if v != dflt[k]}


# ----------------------------------------------------------------------------------- search
def _evaluate(options: dict, settings: ReproduceSettings, n_jobs) -> dict:
    t = time.perf_counter()
    try:
        rep = reproduce(SteeringConfig(**options), settings, n_jobs=n_jobs, progress=False)
    except ValueError as exc:
        return {"options": options, "error": str(exc)}
    out = dict(_summary(rep), options=options)
    out["score"] = list(score(out["verdicts"], out["margins"]))
    out["wall_s"] = time.perf_counter() - t
    return out


def calibration_search(start: dict | None = None, settings: ReproduceSettings | None = None, n_random: int = 40,
                       n_confirm: int = 4, confirm_settings: ReproduceSettings | None = None,
                       confirm_seeds=(2018, 1, 7), n_jobs: int | None = 1, seed: int = 2018, out_path=None,
                       progress: bool = True, readings: dict | None = None, ambiguities: dict | None = None,
                       leads=LEADS) -> dict:
    """Search the readings for the most claims held robustly.

    1. screen: ``start`` (options as changes to ``SteeringConfig()``; default the reproduction's), every
       one-option change of it and the ``leads`` (option sets), on ``settings`` (default ``screen_settings()``);
    2. coordinate ascent: from the best, change one option at a time to its best value until no change
       improves ``score``;
    3. ``n_random`` random combinations of all options (drawn from ``seed``);
    4. confirm: the ``n_confirm`` best by score, each by ``stability`` over ``confirm_seeds`` × offsets
       (0, ½ step) on ``confirm_settings`` (default the screen's settings); ranked by robust count, then
       mean summed margins.

    Every evaluated candidate is kept (``candidates``); ``out_path``: JSON rewritten after each.

    Parameters
    ----------
    start : dict, optional
        Options of the starting reading, as changes to ``SteeringConfig()``.
    settings : ReproduceSettings, optional
        The screen protocol (default ``screen_settings()``).
    n_random : int
        Random combinations in stage 3.
    n_confirm : int
        Best candidates confirmed by ``stability``.
    confirm_settings : ReproduceSettings, optional
        Protocol of the confirmations (default ``settings``).
    confirm_seeds : sequence of int
        Root seeds of the confirmations.
    n_jobs : int or None
        Parallel joblib workers (-1: all cores).
    seed : int
        Seed of the random combinations.
    out_path : str or Path, optional
        JSON file rewritten after every batch of candidates.
    progress : bool
        Show progress bars.
    readings, ambiguities : dict, optional
        Option → choices searched (default ``READINGS`` and ``AMBIGUITIES``).
    leads : sequence of dict
        Option sets screened as candidates.

    Returns
    -------
    dict
        ``settings``, ``space``, ``start``, ``candidates``, ``confirmed``, ``pareto``, ``incompatible``, ``seconds``.
    """
    from tqdm.auto import tqdm

    from ...io import atomic_write_json, json_ready

    settings = settings or screen_settings()
    space = dict(READINGS if readings is None else readings, **(AMBIGUITIES if ambiguities is None else ambiguities))
    dflt = SteeringConfig().to_dict()
    start = dict(default_config_options() if start is None else start)
    seen: dict = {}
    t0 = time.perf_counter()
    bar = tqdm(desc="calibration search", disable=not progress)

    def key(opts):
        full = {k: opts.get(k, dflt[k]) for k in space}
        return tuple(sorted((k, v) for k, v in full.items() if v != dflt[k]))

    def run_many(option_sets, stage):
        """Evaluate the unseen option sets, one protocol per joblib worker; return all of them."""
        todo = {}
        for opts in option_sets:
            k = key(opts)
            if k not in seen and k not in todo:
                todo[k] = dict(k) | {o: v for o, v in opts.items() if o not in space}
        if todo:
            outs = run_tasks(_evaluate, [dict(options=o, settings=settings, n_jobs=1) for o in todo.values()],
                             n_jobs=n_jobs, progress=False)
            for k, r in zip(todo, outs):
                seen[k] = dict(r, stage=stage)
            bar.update(len(todo))
            if out_path is not None:
                atomic_write_json(out_path, json_ready({"candidates": list(seen.values())}))
        return [seen[key(o)] for o in option_sets]

    def sc(r):
        return tuple(r["score"]) if "score" in r else (-1, -1e9)

    base = run_many([start], "start")[0]
    run_many([dict(start, **{name: v}) for name, choices in space.items() for v in choices], "screen")  # 1. screen
    run_many([dict(lead) for lead in leads], "lead")
    best = max(seen.values(), key=sc)
    improved = True
    while improved:  # 2. coordinate ascent
        improved = False
        for name, choices in space.items():
            for r in run_many([dict(best["options"], **{name: v}) for v in choices], "ascent"):
                if sc(r) > sc(best):
                    best, improved = r, True
    rng = np.random.default_rng(seed)  # 3. random combinations
    run_many([{name: choices[rng.integers(len(choices))] for name, choices in space.items()} for _ in range(n_random)],
             "random")
    bar.close()
    ranked = sorted((r for r in seen.values() if "score" in r), key=sc, reverse=True)
    confirmed = []
    for r in ranked[:n_confirm]:  # 4. confirm
        st = stability(SteeringConfig(**r["options"]), confirm_settings or settings, seeds=confirm_seeds,
                       n_jobs=n_jobs, progress=progress)
        confirmed.append(dict(st.to_dict(), screen_score=r["score"],
                              mean_summed_margin=float(sum(st.mean_margins().values()))))
    confirmed.sort(key=lambda c: (c["robust_count"], c["mean_summed_margin"]), reverse=True)
    out = {"settings": settings.to_dict(), "space": {k: list(v) for k, v in space.items()}, "start": base["options"],
           "candidates": list(seen.values()), "confirmed": confirmed,
           "pareto": pareto_front(list(seen.values())), "incompatible": incompatible_claims(list(seen.values())),
           "seconds": time.perf_counter() - t0}
    if out_path is not None:
        atomic_write_json(out_path, json_ready(out))
    return out


def default_config_options() -> dict:
    return _changes(default_config())


def _c1_distance(r: dict) -> float:
    """Distance of a candidate's α = 1 optimum from the paper's (k = 300, K = 2.04 s), relative."""
    return math.hypot(math.log(max(r["k0"], 1e-9) / 300.0), (r["K0_s"] - 2.04) / 2.04)


def _pattern_score(r: dict) -> float:
    return sum(r["verdicts"][c] == "holds" for c in ALPHA_PATTERN) + sum(
        np.clip(r["margins"][c], -5, 5) / 10.0 for c in ALPHA_PATTERN)


def pareto_front(candidates: list) -> list:
    """Candidates not dominated in (smaller C1 distance, larger α-pattern score), by C1 distance."""
    pts = [dict(options=r["options"], c1_distance=_c1_distance(r), pattern_score=float(_pattern_score(r)),
                k0=r["k0"], K0_s=r["K0_s"], verdicts={c: r["verdicts"][c] for c in ("C1",) + ALPHA_PATTERN})
           for r in candidates if "verdicts" in r]
    front = [p for p in pts if not any(q["c1_distance"] <= p["c1_distance"] and q["pattern_score"] >= p["pattern_score"]
                                       and (q["c1_distance"] < p["c1_distance"] or q["pattern_score"] > p["pattern_score"])
                                       for q in pts)]
    return sorted(front, key=lambda p: p["c1_distance"])


def incompatible_claims(candidates: list) -> dict:
    """Over every candidate: how often each claim holds, and the claims never held together with C1."""
    ok = [r for r in candidates if "verdicts" in r]
    held = {c: sum(r["verdicts"][c] == "holds" for r in ok) for c in IDS}
    never = [c for c, n in held.items() if n == 0]
    with_c1 = {c: sum(r["verdicts"][c] == "holds" and r["verdicts"]["C1"] == "holds" for r in ok) for c in IDS}
    return {"n_candidates": len(ok), "times_held": held, "never_held": never,
            "held_together_with_C1": with_c1}


def _opts(o: dict) -> str:
    return ", ".join(f"{k}={v}" for k, v in sorted(o.items())) or "(SteeringConfig defaults)"


def calibration_report(res: dict) -> str:
    """Markdown summary of ``calibration_search``: confirmed readings, the screen, the Pareto front,
    the claims no reading reproduced.

    Parameters
    ----------
    res : dict
        The result of ``calibration_search``.

    Returns
    -------
    str
        Markdown (``calibration.md``).
    """
    mark = {"holds": "✓", "fails": "✗", "undecided": "?"}
    lines = ["# Calibration search", "",
             f"{len(res['candidates'])} readings evaluated on the `{res['settings']['name']}` protocol "
             f"({res['settings']['n_runs']} runs per condition, {res['settings']['n_grid_runs']} per grid point) in "
             f"{res['seconds']:.0f} s.", "", "## Confirmed (stability over seeds × grid offsets)", "",
             "| options | robust | mean summed margin | claims holding in every repetition |", "|---|---|---|---|"]
    for c in res["confirmed"]:
        lines.append(f"| {_opts(c['options'])} | {c['robust_count']} | {c['mean_summed_margin']:.1f} | "
                     f"{', '.join(c['reproduced'])} |")
    lines += ["", "## Screen (one repetition each; ✓ holds, ✗ fails, ? undecided)", "",
              "| stage | options | k0 | K0 (s) | # | " + " | ".join(i[1:] for i in IDS) + " |",
              "|---|---|---|---|---|" + "---|" * len(IDS)]
    ok = sorted((r for r in res["candidates"] if "verdicts" in r), key=lambda r: tuple(r["score"]), reverse=True)
    for r in ok:
        lines.append(f"| {r['stage']} | {_opts(r['options'])} | {r['k0']:g} | {r['K0_s']:.2f} | {r['score'][0]} | "
                     + " | ".join(mark[r["verdicts"][c]] for c in IDS) + " |")
    for r in res["candidates"]:
        if "error" in r:
            lines.append(f"| {r['stage']} | {_opts(r['options'])} | error: {r['error']} |")
    lines += ["", "## Pareto front: C1 (α = 1 gains) against the α-pattern claims C6, C8, C15", "",
              "| options | k0 | K0 (s) | distance from (300, 2.04 s) | pattern score | C1 | C6 | C8 | C15 |",
              "|---|---|---|---|---|---|---|---|---|"]
    for p in res["pareto"]:
        v = p["verdicts"]
        lines.append(f"| {_opts(p['options'])} | {p['k0']:g} | {p['K0_s']:.2f} | {p['c1_distance']:.2f} | "
                     f"{p['pattern_score']:.2f} | " + " | ".join(mark[v[c]] for c in ("C1",) + ALPHA_PATTERN) + " |")
    inc = res["incompatible"]
    lines += ["", "## Claims against every reading", "",
              f"Of {inc['n_candidates']} readings: " + ", ".join(f"{c} held in {n}" for c, n in inc["times_held"].items())
              + ".", "",
              "Never held: " + (", ".join(inc["never_held"]) or "none") + ". Held together with C1: "
              + ", ".join(f"{c} {n}" for c, n in inc["held_together_with_C1"].items() if c != "C1") + "."]
    return "\n".join(lines) + "\n"
