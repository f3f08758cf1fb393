"""The paper's checkable claims C1–C16 (docs/reproduction.md §2) as statistical sub-tests.

Every claim is a list of sub-tests. A sub-test is a statistic of condition means (a paired cost
difference, a dip, an α optimum, a selected gain …) with its point estimate (``effect``), a paired
bootstrap standard error and a 95 % interval (``ci_low``, ``ci_high``), and a decision against a stated
threshold. The interval is the union of the percentile and the basic (percentile reflected about the
estimate) bootstrap intervals: minima and argmins of noisy means are biased low and their percentile
interval inherits the bias, which the basic interval corrects; ranges are biased high and the basic
interval over-corrects them; with the union neither bias alone can make a sub-test hold. Decisions:

- ``">" t``: holds if ci_low > t, fails if ci_high ≤ t, otherwise undecided (``">="``: ≥ / <);
- ``"<" t``: holds if ci_high < t, fails if ci_low ≥ t, otherwise undecided (``"<="``: ≤ / >);
- ``"within" (a, b)``: holds if a ≤ ci_low and ci_high ≤ b, fails if the interval lies wholly outside
  [a, b], otherwise undecided.

The bootstrap resamples *runs*: one resampling of run indices per seed set, shared by every condition
simulated on that set (so common random numbers stay paired), e.g. all reported runs of the main study,
or the selection runs of one study's grid searches. A selected parameter (an argmin over a grid) is
bootstrapped by re-selecting it on the resampled grid means. A claim ``holds`` if all its counted
sub-tests hold, ``fails`` if any fails, and is ``undecided`` otherwise. Where the specification words a
claim more strictly than the paper, the extra condition is a separate sub-test with ``spec_extra=True``,
reported but not counted. There is no correction for multiple sub-tests: each is decided at the 95 % level.
"""
from __future__ import annotations

import math
import zlib
from dataclasses import dataclass
from typing import Callable

import numpy as np
from numpy.random import SeedSequence

__all__ = ["CLAIMS", "LEVEL", "N_BOOT", "Claim", "Resampler", "decide", "evaluate_claims", "interpolated_argmin",
           "rules_table"]

#: Two-sided level of every interval.
LEVEL = 0.95
#: Bootstrap resamples per seed set.
N_BOOT = 2000
#: "close to zero effect": relative range (max − min)/mean over α.
CLOSE_TO_ZERO_REL_RANGE = 0.2
#: "similar magnitude": |log10 ratio| ≤ 0.5 (within a factor √10).
SIMILAR_MAGNITUDE_LOG10 = 0.5
#: C1 tolerances: one k grid step, two K grid steps.
C1_K_TOL, C1_KS_TOL = 50.0, 0.08
#: C3 thresholds on the estimate's gain Σω̂ω/Σω² (first 10 s).
C3_UNBIASED_TOL, C3_BIASED_MAX, C3_ALL_BUT_GONE_MIN, C3_NOISE_FACTOR = 0.05, 0.8, 0.9, 2.0
#: C4 "apexes align almost perfectly": |path lead| ≤ 0.05 s (≈ 1 m of travel at 70 km/h).
C4_ALIGNED_S = 0.05
#: C9 "relatively close": the J_tot of (F)'s grid at W_A exceeds its minimum by < 5 %.
C9_REGRET_MAX = 0.05
C9_W1_TOL = 0.05
C9_SPEC_W_TOL = 0.15
#: C10: the weight after the convergence runs within ±0.05 of the mean reported W_vis. The weight after
#: the convergence runs is one draw whose run-to-run spread (≈ 0.01 at α = 1) does not shrink with more
#: runs, so a tolerance near 2 × 0.01 could never be decided.
C10_TOL = 0.05
#: C11, C13: a shift of the interpolated J_path optimum α* smaller than 0.02 (a tenth of the α grid step)
#: counts as no shift.
ALPHA_SHIFT_MIN = 0.02
#: C12: shape deviation of log-cost curves (max over α of the log ratio less its α-mean) < 0.2.
C12_SHAPE_LOG = 0.2
#: C15 "no sub-unity optimum" for (B): its relative dip below 5 %.
C15_NO_DIP = 0.05


# ----------------------------------------------------------------------------------- statistics
class Resampler:
    """Paired bootstrap over runs: one fixed resampling of run indices per (seed set, n).

    ``mean(x, set_name)`` returns the mean of per-run values ``x`` (last axis = runs) and its ``N_BOOT``
    resampled means (last axis = resamples). Non-finite values are left out of both. The resampling of
    a set depends only on ``seed``, the set's name and n, never on the order of the calls.
    """

    def __init__(self, seed: int = 0, n_boot: int = N_BOOT):
        self.seed, self.n_boot, self._w = int(seed), int(n_boot), {}

    def weights(self, set_name: str, n: int) -> np.ndarray:
        key = (set_name, n)
        if key not in self._w:
            ss = SeedSequence(self.seed, spawn_key=(zlib.crc32(set_name.encode()), n))
            rng = np.random.default_rng(ss)
            self._w[key] = rng.multinomial(n, np.full(n, 1.0 / n), size=self.n_boot).T / n  # (n, B)
        return self._w[key]

    def mean(self, x, set_name: str):
        x = np.asarray(x, float)
        if x.shape[-1] < 2:
            raise ValueError(f"{set_name}: at least 2 runs are needed, got {x.shape[-1]}")
        ok = np.isfinite(x)
        x0 = np.where(ok, x, 0.0)
        W = self.weights(set_name, x.shape[-1])
        with np.errstate(invalid="ignore", divide="ignore"):
            point = x0.sum(-1) / ok.sum(-1)
            boot = (x0 @ W) / (ok.astype(float) @ W)
        return point, boot


def decide(op: str, threshold, lo: float, hi: float) -> str:
    """Verdict of one sub-test from its interval [lo, hi] (see the module docstring)."""
    if not (math.isfinite(lo) and math.isfinite(hi)):
        return "undecided"
    if op == "within":
        a, b = threshold
        return "holds" if a <= lo and hi <= b else "fails" if hi < a or lo > b else "undecided"
    t = threshold
    rules = {">": (lo > t, hi <= t), ">=": (lo >= t, hi < t), "<": (hi < t, lo >= t), "<=": (hi <= t, lo > t)}
    if op not in rules:
        raise ValueError(f"unknown comparison {op!r}")
    holds, fails = rules[op]
    return "holds" if holds else "fails" if fails else "undecided"


def subtest(name: str, point, boot, op: str, threshold, spec_extra: bool = False, unit: str = "") -> dict:
    """A decided sub-test from a point estimate and its bootstrap replicates."""
    boot = np.asarray(boot, float)
    fin = boot[np.isfinite(boot)]
    q = (1 - LEVEL) / 2
    if fin.size > 0.9 * boot.size and math.isfinite(point):  # percentile ∪ basic (reflected) interval
        q_lo, q_hi = np.quantile(fin, [q, 1 - q])
        lo, hi = min(q_lo, 2 * point - q_hi), max(q_hi, 2 * point - q_lo)
    else:
        lo = hi = np.nan
    se = float(np.std(fin, ddof=1)) if fin.size > 1 else float("nan")
    thr = list(threshold) if isinstance(threshold, tuple) else threshold
    return {"name": name, "effect": float(point), "se": se, "ci_low": float(lo), "ci_high": float(hi),
            "test": f"effect {op} {thr}", "threshold": thr, "unit": unit,
            "verdict": decide(op, threshold, float(lo), float(hi)), "spec_extra": bool(spec_extra)}


def claim_verdict(subtests: list[dict]) -> str:
    """fails if a counted sub-test fails, holds if all hold, undecided otherwise."""
    counted = [s["verdict"] for s in subtests if not s["spec_extra"]]
    if not counted:
        return "undecided"
    return "fails" if "fails" in counted else "holds" if all(v == "holds" for v in counted) else "undecided"


def interpolated_argmin(alphas, values, axis: int = 0):
    """α of the minimum of curves on a uniform grid, refined by the parabola through the best point and its
    neighbours (the grid end when the minimum is there). ``values``: grid along ``axis``, any other axes
    are independent curves (e.g. bootstrap replicates)."""
    a = np.asarray(alphas, float)
    v = np.moveaxis(np.asarray(values, float), axis, 0)
    n = a.size
    i = np.argmin(v, axis=0)
    inner = np.clip(i, 1, n - 2)
    take = lambda j: np.take_along_axis(v, j[None], 0)[0]  # noqa: E731
    ym, y0, yp = take(inner - 1), take(inner), take(inner + 1)
    curv = ym - 2 * y0 + yp
    h = a[1] - a[0]
    with np.errstate(invalid="ignore", divide="ignore"):
        shift = np.where(curv > 0, 0.5 * h * (ym - yp) / curv, 0.0)
    x = a[inner] + np.clip(shift, -h, h)
    return np.where((i == 0) | (i == n - 1), a[i], x)


def _grid_argmin(J_runs, values, rs: Resampler, set_name: str):
    """Selected grid value (point, bootstrap) for per-run costs (points, runs) at the grid ``values``."""
    p, b = rs.mean(np.asarray(J_runs, float), set_name)
    vals = np.asarray(values)
    return vals[int(np.argmin(p))], vals[np.argmin(b, axis=0)]


# ----------------------------------------------------------------------------------- data access
class _Data:
    """Per-run arrays of a reproduction's results, resampled per seed set."""

    def __init__(self, results: dict, rs: Resampler):
        self.R, self.rs = results, rs
        self.alphas = sorted(float(a) for a in results["settings"]["alphas"])
        self.below1 = [a for a in self.alphas if a < 1.0]

    def row(self, study, mech, alpha, key="-"):
        for r in self.R["studies"][study][key].get(mech, []):
            if abs(r["alpha"] - alpha) < 1e-9:
                if r.get("skipped"):
                    raise KeyError(f"{study}/{key}/{mech}@{alpha:g} was skipped")
                return r
        raise KeyError(f"{study}/{key}/{mech}@{alpha:g} was not run")

    def mean(self, study, mech, alpha, metric, key="-"):
        """(point, bootstrap) of the mean of ``metric`` over the reported runs of one condition."""
        return self.rs.mean(self.row(study, mech, alpha, key)[f"{metric}_runs"], f"report:{study}")

    def curve(self, study, mech, metric, key="-", alphas=None):
        """(alphas, point (nα,), bootstrap (nα, B)) of a cost curve; skipped conditions are left out."""
        al, pts, bts = [], [], []
        for a in alphas or self.alphas:
            try:
                p, b = self.mean(study, mech, a, metric, key)
            except KeyError:
                continue
            al.append(a)
            pts.append(p)
            bts.append(b)
        if len(al) < 2:
            raise KeyError(f"{study}/{key}/{mech}: fewer than two conditions")
        return np.array(al), np.array(pts), np.array(bts)

    def n_runs(self) -> int:
        return int(self.R["settings"]["n_runs"])

    def n_grid_runs(self) -> int:
        return int(self.R["settings"]["n_grid_runs"])


def _rel(a, b):
    """a/b − 1 for (point, bootstrap) pairs."""
    return a[0] / b[0] - 1.0, a[1] / b[1] - 1.0


def _dip(d: _Data, study, mech, key="-"):
    """Relative depth of the J_path dip: min(J(0.4), J(1)) / min(J(0.6), J(0.8)) − 1."""
    J = {a: d.mean(study, mech, a, "J_path", key) for a in (0.4, 0.6, 0.8, 1.0)}
    out = []
    for i in (0, 1):
        best = np.minimum(J[0.6][i], J[0.8][i])
        out.append(np.minimum(J[0.4][i], J[1.0][i]) / best - 1.0)
    return tuple(out)


def _interior_optimum(d: _Data, study, mech, key="-"):
    """Relative depth of an interior J_path optimum: min(J(α_min), J(α_max)) / min over interior α − 1."""
    al, p, b = d.curve(study, mech, "J_path", key)
    return (min(p[0], p[-1]) / p[1:-1].min() - 1.0,
            np.minimum(b[0], b[-1]) / b[1:-1].min(axis=0) - 1.0)


def _subunity_optimum(d: _Data, study, mech, key="-"):
    """J(1) / min over α < 1 of J(α) − 1 (> 0: the J_path optimum lies below α = 1)."""
    al, p, b = d.curve(study, mech, "J_path", key)
    return p[-1] / p[:-1].min() - 1.0, b[-1] / b[:-1].min(axis=0) - 1.0


def _alpha_star(d: _Data, study, mech, key="-"):
    al, p, b = d.curve(study, mech, "J_path", key)
    return float(interpolated_argmin(al, p)), interpolated_argmin(al, b)


def _rel_range(p, b):
    return (p.max() - p.min()) / p.mean(), (b.max(axis=0) - b.min(axis=0)) / b.mean(axis=0)


def _slope(al, p, b, relative: bool = True):
    """Least-squares slope over α of a curve (per unit α), relative to its mean unless ``relative=False``."""
    x = al - al.mean()
    w = x / np.sum(x * x)
    if not relative:
        return float(w @ p), w @ b
    return float(w @ p / p.mean()), (w @ b) / b.mean(axis=0)


# ----------------------------------------------------------------------------------- the claims
def evaluate_claims(results: dict, seed: int | None = None, n_boot: int = N_BOOT, ids=None) -> list[dict]:
    """Decide the claims C1–C16 (``CLAIMS``) on a reproduction's results.

    A claim whose conditions were not run is ``undecided`` with the reason in ``measured``.

    Parameters
    ----------
    results : dict
        ``Reproduction.results`` (or its JSON).
    seed : int, optional
        Seed of the bootstrap (default: the experiment's root seed).
    n_boot : int
        Bootstrap resamples per seed set.
    ids : sequence of str, optional
        Only these claims (e.g. ``["C6"]``), in table order; the verdicts do not depend on the selection.

    Returns
    -------
    list of dict
        One per claim: {"id", "statement", "rule", "verdict", "holds", "subtests", "n_runs",
        "n_select_runs", "margin", "measured"}.
    """
    seed = int(results["seed"]["entropy"]) if seed is None else int(seed)
    if ids is not None:
        unknown = sorted(set(ids) - set(CLAIMS))
        if unknown:
            raise ValueError(f"unknown claim id(s) {unknown}; expected some of {list(CLAIMS)}")
    d = _Data(results, Resampler(seed, n_boot))
    out = []
    for claim in CLAIMS.values():
        if ids is not None and claim.id not in ids:
            continue
        try:
            subtests, measured = claim.evaluate(d)
        except (KeyError, ValueError, IndexError) as exc:
            subtests, measured = [], {"error": f"not evaluable: {exc}"}
        verdict = claim_verdict(subtests)
        out.append({"id": claim.id, "statement": claim.statement, "rule": claim.rule, "verdict": verdict,
                    "holds": verdict == "holds", "subtests": subtests, "n_runs": d.n_runs(),
                    "n_select_runs": d.n_grid_runs(), "margin": claim.margin, "measured": measured})
    return out


def _c1(d):
    init = _initial_selected(d)
    k, K = init["k"], init["K_s"]
    return [subtest("k0 - 300 (accumulator gain at the alpha = 1 optimum)", k[0] - 300, k[1] - 300, "within",
                    (-C1_K_TOL, C1_K_TOL)),
            subtest("K0 - 2.04 s (steering gain at the alpha = 1 optimum)", K[0] - 2.04, K[1] - 2.04, "within",
                    (-C1_KS_TOL, C1_KS_TOL), unit="s")], {"k0": float(k[0]), "K0_s": float(K[0]),
                                                         "paper": {"k": 300, "K_s": 2.04}}


def _k_steer(d, cfg_key):
    from ...model import SteeringConfig

    return SteeringConfig.from_dict(d.R[cfg_key]).k_steer_effective


def _c2(d):
    subs, meas = [], {}
    for study, cfg_key, label in (("main", "config", "intermittent"), ("continuous", "config_continuous", "continuous")):
        ks = _k_steer(d, cfg_key)
        js, jp = d.mean(study, "none", 1.0, "J_steer"), d.mean(study, "none", 1.0, "J_path")
        r = (np.log10(ks * js[0] / jp[0]), np.log10(ks * js[1] / jp[1]))
        subs.append(subtest(f"{label}: log10(k_steer * J_steer / J_path) at alpha = 1, k_steer = {ks:g}", *r,
                            "within", (-SIMILAR_MAGNITUDE_LOG10, SIMILAR_MAGNITUDE_LOG10)))
        meas[label] = {"k_steer": ks, "J_path": jp[0], "J_steer": js[0]}
    return subs, meas


def _c3(d):
    g = {c: d.mean("main", m, a, "yaw_gain") for c, (m, a) in
         {"none@1": ("none", 1.0), "none@0.4": ("none", 0.4), "A@0.4": ("A", 0.4), "B@0.4": ("B", 0.4)}.items()}
    n1 = d.mean("main", "none", 1.0, "ves_noise_deg_s")
    nB = d.mean("main", "B", 0.4, "ves_noise_deg_s")
    t = C3_UNBIASED_TOL
    subs = [subtest("gain(none, 1) - 1: unbiased at alpha = 1", g["none@1"][0] - 1, g["none@1"][1] - 1, "within", (-t, t)),
            subtest("gain(none, 0.4): strongly biased towards zero", *g["none@0.4"], "<", C3_BIASED_MAX),
            subtest("gain(A, 0.4): the bias all but disappears", *g["A@0.4"], ">", C3_ALL_BUT_GONE_MIN),
            subtest("gain(B, 0.4) - 1: completely non-biased", g["B@0.4"][0] - 1, g["B@0.4"][1] - 1, "within", (-t, t)),
            subtest("vestibular noise std (B, 0.4) / (none, 1): visibly noisier", nB[0] / n1[0], nB[1] / n1[1], ">",
                    C3_NOISE_FACTOR)]
    return subs, {"gain": {k: v[0] for k, v in g.items()}, "ves_noise_deg_s": {"none@1": n1[0], "B@0.4": nB[0]}}


def _c4(d):
    m = lambda mech, a, metric: d.mean("main", mech, a, metric)  # noqa: E731
    subs = []
    for metric in ("J_path", "J_steer"):
        subs.append(subtest(f"none: {metric}(0.4) / {metric}(1) - 1 > 0", *_rel(m("none", 0.4, metric), m("none", 1.0, metric)),
                            ">", 0.0))
    for mech in ("A", "B"):
        for metric in ("J_path", "J_steer"):
            subs.append(subtest(f"{mech} counteracts: 1 - {metric}({mech}, 0.4) / {metric}(none, 0.4) > 0",
                                *[-x for x in _rel(m(mech, 0.4, metric), m("none", 0.4, metric))], ">", 0.0))
        subs.append(subtest(f"{mech}: J_steer({mech}, 0.4) / J_steer(none, 1) - 1 > 0 (steering stays above alpha = 1)",
                            *_rel(m(mech, 0.4, "J_steer"), m("none", 1.0, "J_steer")), ">", 0.0))
    for other in (("none", 1.0), ("B", 0.4)):
        subs.append(subtest(f"lowest J_path with A at 0.4: 1 - J_path(A, 0.4) / J_path({other[0]}, {other[1]:g}) > 0",
                            *[-x for x in _rel(m("A", 0.4, "J_path"), m(*other, "J_path"))], ">", 0.0))
    l1, lA = m("none", 1.0, "lead_s"), m("A", 0.4, "lead_s")
    subs.append(subtest("path lead (none, 1) < 0: apexes reached late", *l1, "<", 0.0, unit="s"))
    subs.append(subtest("|lead(none, 1)| - |lead(A, 0.4)| > 0: better aligned with A at 0.4",
                        abs(l1[0]) - abs(lA[0]), np.abs(l1[1]) - np.abs(lA[1]), ">", 0.0, unit="s"))
    subs.append(subtest(f"lead(A, 0.4) within +-{C4_ALIGNED_S} s: apexes align almost perfectly", *lA, "within",
                        (-C4_ALIGNED_S, C4_ALIGNED_S), unit="s"))
    return subs, {"lead_s": {"none@1": l1[0], "A@0.4": lA[0]}}


def _c5(d):
    subs = []
    al, p, b = d.curve("main", "none", "J_steer")
    subs.append(subtest("none: relative slope of J_steer over alpha < 0 (J_steer rises as alpha falls)",
                        *_slope(al, p, b), "<", 0.0, unit="1/alpha"))
    rise = {}
    for mech in ("none", "A", "B", "C", "D", "E"):
        j0, j1 = d.mean("main", mech, d.alphas[0], "J_steer"), d.mean("main", mech, 1.0, "J_steer")
        rise[mech] = (j0[0] - j1[0], j0[1] - j1[1])
    for mech in ("A", "B", "C", "D", "E"):
        subs.append(subtest(f"rise J_steer(0) - J_steer(1) of none minus that of {mech} > 0 (especially without adaptation)",
                            rise["none"][0] - rise[mech][0], rise["none"][1] - rise[mech][1], ">", 0.0))
    for mech in ("A", "B", "C", "D", "E"):
        for metric, extra in (("J_tot", False), ("J_steer", True)):
            a, pm, bm = d.curve("main", mech, metric, alphas=d.below1)
            _, pn, bn = d.curve("main", "none", metric, alphas=list(a))
            subs.append(subtest(f"{mech} lowers mean {metric} over alpha < 1: 1 - mean {metric}({mech}) / mean "
                                f"{metric}(none) > 0", 1 - pm.mean() / pn.mean(), 1 - bm.mean(0) / bn.mean(0), ">", 0.0,
                                spec_extra=extra))
    for a in d.below1:
        subs.append(subtest(f"none: J_steer({a:g}) / J_steer(1) - 1 > 0", *_rel(d.mean("main", "none", a, "J_steer"),
                                                                              d.mean("main", "none", 1.0, "J_steer")),
                            ">", 0.0, spec_extra=True))
    return subs, {"rise_J_steer_0_to_1": {k: v[0] for k, v in rise.items()}}


def _c6(d):
    subs = [subtest(f"{m}: J_path dip, min(J(0.4), J(1)) / min(J(0.6), J(0.8)) - 1 > 0", *_dip(d, "main", m), ">", 0.0)
            for m in ("none", "A", "C", "D", "E")]
    return subs, {}


def _c7(d):
    al, p, b = d.curve("main", "B", "J_path")
    return [subtest("B: relative range of J_path over alpha", *_rel_range(p, b), "<", CLOSE_TO_ZERO_REL_RANGE)], \
        {"J_path_B": dict(zip([f"{a:g}" for a in al], p.tolist()))}


def _selected(d, mech, name, alphas):
    """{α: (point, bootstrap)} of the gain selected by ``mech``'s grid at each of ``alphas``."""
    out = {}
    for a in alphas:
        g = d.row("main", mech, a)["grid"]
        out[a] = _grid_argmin(g["J_tot_runs"], g["values"][name], d.rs, "select:main")
    return out


def _initial_selected(d):
    """(point, bootstrap) of the (k0, K0) selected by the α = 1 grid."""
    ini = d.R["initial"]["grid"]
    J = np.asarray(ini["J_tot_runs"], float)
    i, ib = _grid_argmin(J.reshape(-1, J.shape[-1]), np.arange(J.shape[0] * J.shape[1]), d.rs, "select:initial_grid")
    kv, Kv = (m.ravel() for m in np.meshgrid(ini["values"]["k"], ini["values"]["K_s"], indexing="ij"))
    return {"k": (kv[i], kv[ib]), "K_s": (Kv[i], Kv[ib])}


def _c8(d):
    """Gains selected at α < 1 against the same search at α = 1 (same grid, same selection runs), so a
    grid that carries no information gives no effect."""
    subs, meas = [], {}
    for mech, name, paper in (("C", "K_s", 2.04), ("D", "k", 300.0)):
        sel = _selected(d, mech, name, d.alphas)
        ref = sel.pop(1.0)
        p = np.mean([v[0] for v in sel.values()]) - ref[0]
        b = np.mean([v[1] for v in sel.values()], axis=0) - ref[1]
        subs.append(subtest(f"{mech}: mean over alpha < 1 of the adapted {name} minus the one adapted at alpha = 1 > 0",
                            p, b, ">", 0.0))
        subs.append(subtest(f"{mech}: min over alpha < 1 of the adapted {name} - {paper:g} >= 0 (spec: >= the paper's "
                            "value at every alpha)", min(v[0] for v in sel.values()) - paper,
                            np.min([v[1] for v in sel.values()], axis=0) - paper, ">=", 0.0, spec_extra=True))
        meas[f"{name}_{mech}"] = {f"{a:g}": float(v[0]) for a, v in {**sel, 1.0: ref}.items()}
    init = _initial_selected(d)
    meas["k0"], meas["K0_s"] = float(init["k"][0]), float(init["K_s"][0])
    return subs, meas


def _interp_columns(x, grid, Y):
    """np.interp(x[b], grid, Y[:, b]) for every column b (x: (B,), Y: (n, B))."""
    g = np.asarray(grid, float)
    i = np.clip(np.searchsorted(g, x) - 1, 0, g.size - 2)
    t = np.clip((x - g[i]) / (g[i + 1] - g[i]), 0.0, 1.0)
    cols = np.arange(Y.shape[1])
    return Y[i, cols] * (1 - t) + Y[i + 1, cols] * t


def _c9(d):
    subs, meas = [], {"W_A": {}, "W_F": {}}
    for a in d.alphas:
        g = d.row("main", "F", a)["grid"]
        Wg = np.asarray(g["values"]["W_vis"], float)
        p, b = d.rs.mean(np.asarray(g["J_tot_runs"], float), "select:main")
        WA = d.mean("main", "A", a, "W_vis")
        regret_p = float(np.interp(WA[0], Wg, p)) / p.min() - 1
        regret_b = _interp_columns(WA[1], Wg, b) / b.min(axis=0) - 1
        subs.append(subtest(f"alpha = {a:g}: J_tot(F grid at W_A) / min J_tot(F grid) - 1 < {C9_REGRET_MAX}",
                            regret_p, regret_b, "<", C9_REGRET_MAX))
        WF = (Wg[int(np.argmin(p))], Wg[np.argmin(b, axis=0)])
        subs.append(subtest(f"alpha = {a:g}: W_A - W_F within +-{C9_SPEC_W_TOL} (spec reading)", WA[0] - WF[0],
                            WA[1] - WF[1], "within", (-C9_SPEC_W_TOL, C9_SPEC_W_TOL), spec_extra=True))
        meas["W_A"][f"{a:g}"], meas["W_F"][f"{a:g}"] = float(WA[0]), float(WF[0])
    w1 = d.mean("main", "A", 1.0, "W_vis")
    w0 = d.mean("main", "A", d.alphas[0], "W_vis")
    subs.append(subtest("W_A(1) - 0.5", w1[0] - 0.5, w1[1] - 0.5, "within", (-C9_W1_TOL, C9_W1_TOL)))
    subs.append(subtest(f"W_A({d.alphas[0]:g}) - W_A(1) > 0: W_vis rises as alpha falls", w0[0] - w1[0], w0[1] - w1[1],
                        ">", 0.0))
    return subs, meas


def _c10(d):
    subs = []
    n_conv = int(d.R["settings"]["n_convergence_runs"])
    for a in d.alphas:
        r = d.row("main", "A", a)
        w_conv = float(r["W_vis_history"][n_conv])
        p, b = d.rs.mean(r["W_vis_runs"], "report:main")
        # the post-convergence weight is one draw: give it the run-to-run spread of the reported weights
        sd = float(np.std(r["W_vis_runs"], ddof=1))
        z = np.random.default_rng(SeedSequence(d.rs.seed, spawn_key=(10, int(round(100 * a))))).standard_normal(b.size)
        subs.append(subtest(f"alpha = {a:g}: mean reported W_vis - W_vis after {n_conv} convergence runs", p - w_conv,
                            b - (w_conv + sd * z), "within", (-C10_TOL, C10_TOL)))
    return subs, {}


def _c11(d):
    keys = [f"{D:g}" for D in sorted(d.R["settings"]["cone_spacings_m"])]
    subs, meas = [], {}
    for m in ("none", "A"):
        for key in keys:
            subs.append(subtest(f"{m}, D = {key} m: J_path(1) / min over alpha < 1 - 1 > 0 (sub-unity optimum)",
                                *_subunity_optimum(d, "cone_spacing", m, key), ">", 0.0))
            if m == "none":
                subs.append(subtest(f"none, D = {key} m: J_steer(0) / J_steer(1) - 1 > 0",
                                    *_rel(d.mean("cone_spacing", m, d.alphas[0], "J_steer", key),
                                          d.mean("cone_spacing", m, 1.0, "J_steer", key)), ">", 0.0, spec_extra=True))
        st = {key: _alpha_star(d, "cone_spacing", m, key) for key in keys}
        meas[m] = {key: v[0] for key, v in st.items()}
        lo, hi = st[keys[0]], st[keys[-1]]
        subs.append(subtest(f"{m}: alpha*({keys[-1]} m) - alpha*({keys[0]} m) > {ALPHA_SHIFT_MIN} (optimum lower for "
                            "shorter spacing)", hi[0] - lo[0], hi[1] - lo[1], ">", ALPHA_SHIFT_MIN))
        for k1, k2 in zip(keys[:-1], keys[1:]):
            subs.append(subtest(f"{m}: alpha*({k2} m) - alpha*({k1} m) >= 0 (spec: monotone in spacing)",
                                st[k2][0] - st[k1][0], st[k2][1] - st[k1][1], ">=", 0.0, spec_extra=True))
    return subs, {"alpha_star": meas}


def _log_curve(d, study, m, metric, key):
    al, p, b = d.curve(study, m, metric, key)
    return np.log(p), np.log(b)


def _c12(d):
    keys = [f"{s:g}" for s in sorted(d.R["settings"]["sigma_both_deg_s"])]
    ref = "0.5" if "0.5" in keys else keys[len(keys) // 2]
    subs = []
    for m in ("none", "A"):
        for metric in ("J_path", "J_steer"):
            curves = {k: _log_curve(d, "sigma_both", m, metric, k) for k in keys}
            for k in keys:
                if k == ref:
                    continue
                dp, db = curves[k][0] - curves[ref][0], curves[k][1] - curves[ref][1]
                dev_p = np.max(np.abs(dp - dp.mean()))
                dev_b = np.max(np.abs(db - db.mean(axis=0)), axis=0)
                subs.append(subtest(f"{m}, {metric}: shape deviation of sigma = {k} from {ref} deg/s (max over alpha of "
                                    "the log ratio less its mean)", dev_p, dev_b, "<", C12_SHAPE_LOG))
            for k1, k2 in zip(keys[:-1], keys[1:]):
                subs.append(subtest(f"{m}, {metric}: alpha-mean of log {metric} at sigma {k2} minus at {k1} > 0 "
                                    "(moves with the noise)", curves[k2][0].mean() - curves[k1][0].mean(),
                                    curves[k2][1].mean(0) - curves[k1][1].mean(0), ">", 0.0))
    return subs, {}


def _c13(d):
    keys = [f"{s:g}" for s in sorted(d.R["settings"]["sigma_ves_deg_s"])]
    subs, meas = [], {}
    for m in ("none", "A"):
        rng, st = {}, {}
        for key in keys:
            subs.append(subtest(f"{m}, sigma_ves = {key}: interior J_path optimum, min(J(0), J(1)) / min over interior "
                                "alpha - 1 > 0 (qualitative effect kept)", *_interior_optimum(d, "sigma_ves", m, key),
                                ">", 0.0))
            al, p, b = d.curve("sigma_ves", m, "J_path", key)
            rng[key] = (p.max() - p.min(), b.max(0) - b.min(0))
            st[key] = _alpha_star(d, "sigma_ves", m, key)
        lo, hi = keys[0], keys[-1]
        subs.append(subtest(f"{m}: 1 - range(J_path, sigma_ves {hi}) / range(sigma_ves {lo}) > 0 (impact of alpha reduced)",
                            1 - rng[hi][0] / rng[lo][0], 1 - rng[hi][1] / rng[lo][1], ">", 0.0))
        subs.append(subtest(f"{m}: alpha*({lo}) - alpha*({hi}) > {ALPHA_SHIFT_MIN} (optimum shifts lower)",
                            st[lo][0] - st[hi][0], st[lo][1] - st[hi][1], ">", ALPHA_SHIFT_MIN))
        for k1, k2 in zip(keys[:-1], keys[1:]):
            subs.append(subtest(f"{m}: range(J_path) at {k1} minus at {k2} > 0 (spec: strictly decreasing)",
                                rng[k1][0] - rng[k2][0], rng[k1][1] - rng[k2][1], ">", 0.0, spec_extra=True))
            subs.append(subtest(f"{m}: alpha*({k1}) - alpha*({k2}) >= 0 (spec: non-increasing)", st[k1][0] - st[k2][0],
                                st[k1][1] - st[k2][1], ">=", 0.0, spec_extra=True))
        meas[m] = {"alpha_star": {k: v[0] for k, v in st.items()}, "J_path_range": {k: v[0] for k, v in rng.items()}}
    return subs, meas


def _c14(d):
    subs = []
    al, p, b = d.curve("continuous", "none", "J_steer")
    subs.append(subtest("none: relative slope of J_steer over alpha < 0 (rises for alpha < 1)", *_slope(al, p, b), "<",
                        0.0, unit="1/alpha"))
    for a in d.below1:
        subs.append(subtest(f"none: J_steer({a:g}) / J_steer(1) - 1 > 0", *_rel(d.mean("continuous", "none", a, "J_steer"),
                                                                              d.mean("continuous", "none", 1.0, "J_steer")),
                            ">", 0.0, spec_extra=True))
    subs.append(subtest("none: interior J_path optimum, min(J(0), J(1)) / min over interior alpha - 1 > 0",
                        *_interior_optimum(d, "continuous", "none"), ">", 0.0))
    for m in ("A", "B", "C", "E"):
        al, p, b = d.curve("continuous", m, "J_steer")
        subs.append(subtest(f"{m}: relative range of J_steer over alpha (close to zero effect)", *_rel_range(p, b), "<",
                            CLOSE_TO_ZERO_REL_RANGE))
    return subs, {}


def _c15(d):
    subs = [subtest(f"B: J_path dip below {C15_NO_DIP} (no sub-unity optimum)", *_dip(d, "main", "B"), "<", C15_NO_DIP)]
    for m in ("A", "C", "D"):
        subs.append(subtest(f"{m}: J_path dip > 0", *_dip(d, "main", m), ">", 0.0))
        a, pm, bm = d.curve("main", m, "J_tot", alphas=d.below1)
        _, pn, bn = d.curve("main", "none", "J_tot", alphas=list(a))
        subs.append(subtest(f"{m} lowers mean J_tot over alpha < 1: 1 - mean J_tot({m}) / mean J_tot(none) > 0",
                            1 - pm.mean() / pn.mean(), 1 - bm.mean(0) / bn.mean(0), ">", 0.0))
    return subs, {}


def _c16(d):
    al, p, b = d.curve("main", "none", "lead_s")
    lead = {f"{a:g}": float(v) for a, v in zip(al, p)}
    return [subtest("none: slope of the path lead over alpha < 0 (phase earlier as alpha falls)",
                    *_slope(al, p, b, relative=False), "<", 0.0, unit="s per unit alpha")], {"lead_s": lead}


@dataclass(frozen=True)
class Claim:
    """One checkable claim: ``evaluate(data) -> (subtests, measured)`` decides it on a reproduction's data."""

    id: str
    statement: str
    rule: str
    margin: object
    evaluate: Callable


#: The claims in order, id → ``Claim`` (statement as in the paper, rule as decided here, thresholds, rule function).
CLAIMS: dict = {c.id: c for c in (
    Claim("C1", "The alpha = 1 grid optimum is k = 300, K = 2.04 s.",
          f"bootstrap of the selected (k0, K0) over the grid's selection runs: k0 - 300 within +-{C1_K_TOL:g} and "
          f"K0 - 2.04 s within +-{C1_KS_TOL:g} s", {"k": C1_K_TOL, "K_s": C1_KS_TOL}, _c1),
    Claim("C2", "k_path = 1 and k_steer = 10 (0.1 continuous) give J_path and k_steer*J_steer of similar magnitude.",
          f"alpha = 1, no adaptation, each driver with its configured k_steer: log10(k_steer*J_steer/J_path) within "
          f"+-{SIMILAR_MAGNITUDE_LOG10}", SIMILAR_MAGNITUDE_LOG10, _c2),
    Claim("C3", "Fig. 3: unbiased at alpha=1; strongly biased towards zero at 0.4 without adaptation; bias all but gone with "
          "(A); unbiased but noisier with (B).",
          "per reported run, first 10 s, gain = sum(omega_hat*omega)/sum(omega^2): gain(none,1)-1 and gain(B,0.4)-1 within "
          f"+-{C3_UNBIASED_TOL}; gain(none,0.4) < {C3_BIASED_MAX}; gain(A,0.4) > {C3_ALL_BUT_GONE_MIN}; vestibular noise "
          f"std (B,0.4)/(none,1) > {C3_NOISE_FACTOR}",
          {"unbiased": C3_UNBIASED_TOL, "biased_max": C3_BIASED_MAX, "all_but_gone_min": C3_ALL_BUT_GONE_MIN,
           "noise_factor": C3_NOISE_FACTOR}, _c3),
    Claim("C4", "Fig. 4: without adaptation costs rise at alpha=0.4; (A) and (B) counteract it but steering stays above "
          "alpha=1; lowest J_path with (A) at 0.4; apex late at alpha=1, aligned with (A) at 0.4.",
          "paired relative differences of condition means > 0 for each ordering; lead(none,1) < 0; |lead(none,1)| - "
          f"|lead(A,0.4)| > 0; lead(A,0.4) within +-{C4_ALIGNED_S} s", {"ordering": 0.0, "aligned_s": C4_ALIGNED_S}, _c4),
    Claim("C5", "J_steer increases as alpha decreases, especially without adaptation; every mechanism (A)-(E) lowers the "
          "costs relative to non-adapted.",
          "none: relative slope of J_steer over alpha < 0; the rise J_steer(0) - J_steer(1) of none exceeds that of each of "
          "A-E; each of A-E lowers the mean J_tot over alpha < 1 (held-out runs). Spec extras: J_steer lowered too, "
          "none's J_steer(alpha) > J_steer(1) at every alpha < 1", 0.0, _c5),
    Claim("C6", "J_path has a local minimum at alpha in [0.6, 0.8] for none, A, C, D and E.",
          "for each: min(J_path(0.4), J_path(1)) / min(J_path(0.6), J_path(0.8)) - 1 > 0", 0.0, _c6),
    Claim("C7", "With (B) there is close to zero effect of motion scaling on J_path.",
          f"(max - min)/mean of J_path(B, alpha) over alpha < {CLOSE_TO_ZERO_REL_RANGE}", CLOSE_TO_ZERO_REL_RANGE, _c7),
    Claim("C8", "Adapted optimal gains increase for alpha < 1: k_opt >= 300 and K_opt >= 2.04 s.",
          "bootstrap over the selection runs: mean over alpha < 1 of K(C) minus K(C) at alpha = 1 > 0, and the same for "
          "k(D). Spec extra: the adapted gains >= 2.04 s / 300 at every alpha < 1", 0.0, _c8),
    Claim("C9", "W_vis from (A) is relatively close to the J_tot-optimal W_vis of (F) at every alpha; W_vis(1) ~ 0.5 and "
          "W_vis rises as alpha falls.",
          f"at every alpha: J_tot of (F)'s selection grid at W_A exceeds its minimum by < {C9_REGRET_MAX:.0%}; W_A(1) - 0.5 "
          f"within +-{C9_W1_TOL}; W_A(0) - W_A(1) > 0. Spec extra: |W_A - W_F| <= {C9_SPEC_W_TOL}",
          {"regret": C9_REGRET_MAX, "W1": C9_W1_TOL}, _c9),
    Claim("C10", "Two reweighting runs are enough for convergence.",
          f"(A), every alpha: mean reported W_vis - W_vis after the convergence runs within +-{C10_TOL}", C10_TOL, _c10),
    Claim("C11", "Cone spacing: same qualitative pattern for 42.5/52.5/62.5 m, and the J_path optimum in alpha moves lower "
          "for shorter spacing (none and A).",
          "none and A, every spacing: J_path(1) / min over alpha < 1 - 1 > 0; alpha*(62.5) - alpha*(42.5) > "
          f"{ALPHA_SHIFT_MIN} (interpolated argmin). Spec extras: none's J_steer(0) > J_steer(1); alpha* monotone through "
          "52.5 m", {"subunity": 0.0, "alpha_shift": ALPHA_SHIFT_MIN}, _c11),
    Claim("C12", "With sigma_vis = sigma_ves, scaling both leaves the shape of J_path(alpha) and J_steer(alpha) unchanged; "
          "the curves move up or down with the noise.",
          f"none and A, J_path and J_steer: shape deviation of the log curve from sigma = 0.5 deg/s < {C12_SHAPE_LOG}; the "
          "alpha-mean of the log cost rises with sigma", C12_SHAPE_LOG, _c12),
    Claim("C13", "sigma_ves in {0.5, 1, 1.5} deg/s (sigma_vis = 0.5): qualitative effects kept, impact of alpha reduced, "
          "J_path optimum shifts to lower alpha as sigma_ves rises (none and A).",
          "none and A: an interior J_path optimum at every sigma_ves; range of J_path over alpha smaller at 1.5 than at 0.5; "
          f"alpha*(0.5) - alpha*(1.5) > {ALPHA_SHIFT_MIN}. Spec extras: both monotone through 1 deg/s",
          {"interior": 0.0, "range": 0.0, "alpha_shift": ALPHA_SHIFT_MIN}, _c13),
    Claim("C14", "Continuous model: non-adapted J_steer rises for alpha < 1 and the sub-unity J_path optimum persists; after "
          "any adaptation (A, B, C, E) alpha has close to zero effect on steering costs.",
          f"none: relative slope of J_steer < 0, interior J_path optimum; A, B, C, E: relative range of J_steer < "
          f"{CLOSE_TO_ZERO_REL_RANGE}. Spec extra: J_steer(alpha) > J_steer(1) at every alpha < 1", CLOSE_TO_ZERO_REL_RANGE,
          _c14),
    Claim("C15", "(B) alone does not reproduce the sub-unity optimum; (A), (C) and (D) are promising individually.",
          f"B's relative J_path dip < {C15_NO_DIP}; A, C, D: dip > 0 and lower mean J_tot over alpha < 1 than none",
          {"no_dip": C15_NO_DIP, "dip": 0.0}, _c15),
    Claim("C16", "The vehicle's path phase shifts earlier as alpha decreases (none).",
          "none: least-squares slope of the path lead (s, sinusoid fit, positive = early) over alpha < 0", 0.0, _c16),
)}


def rules_table() -> str:
    """Markdown table of every claim's rule (as in docs/reproduction.md)."""
    esc = lambda t: t.replace("|", "\\|")  # noqa: E731
    return "\n".join(["| id | rule |", "|---|---|"] + [f"| {c.id} | {esc(c.rule)} |" for c in CLAIMS.values()])
